"""Static influence line of the rail on periodic point supports: the deflection at a unit vertical load as
the load moves along a bay (pad, quarter span, mid-span, ...), exact.

The rail is the infinite Timoshenko rail on identical supports every d (`PeriodicRail` at 0 Hz: the bay
transfer matrices are exact at omega = 0, and every static Floquet wave decays). The receptance at the
load point, w(x_F) / F, varies with x_F over a bay: this is the parametric stiffness variation that a
wheel rolling over discrete supports sees (at the pad-passing frequency V / d and its harmonics).
`moving_load_harmonics` gives the same line for a load moving at speed V (steady state, exact): its harmonics
at V / d, which at speed include the supports' frequency dependence (the FD pads stiffen with frequency).
"""

import numpy as np

from .. import checks
from ..errors import InputError
from .dynamic_stiffness import PeriodicRail


def static_influence_line(beam, spacing_m, support_stiffness_N_m, load_positions_m):
    """Static deflection at a unit load, as a function of the load position in its bay, m/N.

    Parameters
    ----------
    beam : `TimoshenkoBeam` (its loss factor does not matter at 0 Hz)
    spacing_m : d, support spacing, m
    support_stiffness_N_m : static stiffness of one support, N/m (> 0, real)
    load_positions_m : (n_x,) load positions measured from a support, m (any real values; 0 = on a
        support, d / 2 = mid-span)

    Returns
    -------
    (n_x,) w(x_F) / F at the load point, m/N, periodic in x_F with period d and even about the supports
    """
    stiffness = float(checks.positive("support_stiffness_N_m", support_stiffness_N_m))
    positions = np.atleast_1d(checks.as_finite_array("load_positions_m", load_positions_m))
    if positions.ndim != 1:
        raise InputError(f"load_positions_m: must be a scalar or 1-D, got shape {positions.shape}")
    rail = PeriodicRail(beam, [0.0], spacing_m, stiffness)
    return np.array([rail.receptance(x, [x])[0, 0].real for x in positions])


def moving_load_harmonics(beam, spacing_m, support_stiffness, speed_m_s, orders=(1,), max_wavenumber_rad_m=300.0,
                          n_wavenumbers=200001, n_images=40):
    """Deflection under a constant unit load moving at speed V over the infinite rail on supports every d: its
    Fourier coefficients c_n (m/N) in w(V t, t) = sum_n c_n e^(i n 2 pi V t / d), the load passing a support at
    t = 0 (the dynamic influence line at the support-passing frequency V / d and its harmonics).

    Steady state, exact for the Timoshenko rail: every support sees the same reaction history, delayed by d / V, so
    that (Poisson's sum over the supports) the support deflection is
    W0(omega) = (1/V) / (D(kappa) + (K/d) (1 + D(kappa) sum_{m != 0} 1 / D(2 pi m / d - kappa))), kappa = omega / V,
    and c_n = -(1/d) int K W0 / D(2 pi n / d - kappa) d omega / 2 pi (n != 0), with D(k, omega) the free rail's
    dynamic stiffness per length, kappa G A k^2 (EI k^2 - rho I omega^2) / (EI k^2 + kappa G A - rho I omega^2)
    - rho A omega^2 (E, G with the beam's loss factor). As V -> 0 it is the Fourier series of
    `static_influence_line` (with the supports' K(0)).

    Parameters
    ----------
    beam : `TimoshenkoBeam`
    spacing_m : d, m
    support_stiffness : complex stiffness of one support, N/m: a callable of the frequency (Hz, >= 0; e.g.
        ``FractionalZener.complex_stiffness``) or a number; at negative frequencies its conjugate
    speed_m_s : V, m/s (> 0)
    orders : the harmonics n (whole numbers != 0)
    max_wavenumber_rad_m, n_wavenumbers, n_images : the trapezoid grid of kappa over +-max, and the images m summed
        (|m| <= n_images)

    Returns
    -------
    (len(orders),) complex c_n, m/N
    """
    d = float(checks.positive("spacing_m", spacing_m))
    speed = float(checks.positive("speed_m_s", speed_m_s))
    orders = [int(n) for n in np.atleast_1d(orders)]
    if 0 in orders:
        raise InputError("orders: the mean (n = 0) is not computed; give whole numbers != 0")
    kappa = np.linspace(-max_wavenumber_rad_m, max_wavenumber_rad_m, int(n_wavenumbers)) + 1e-9 * d
    omega = speed * kappa
    loss = 1 + 1j * beam.loss_factor * np.sign(omega)
    bending, shear = beam.bending_stiffness_N_m2 * loss, beam.shear_stiffness_N * loss

    def dynamic_stiffness(k):
        return (shear * k**2 * (bending * k**2 - beam.rotary_inertia_kg_m * omega**2)
                / (bending * k**2 + shear - beam.rotary_inertia_kg_m * omega**2) - beam.mass_per_length_kg_m * omega**2)

    if callable(support_stiffness):
        values = np.asarray(support_stiffness(np.abs(omega) / (2 * np.pi)), dtype=complex).reshape(omega.shape)
        stiffness = np.where(omega >= 0, values, np.conj(values))
    else:
        stiffness = np.full(omega.shape, complex(support_stiffness))
    direct = dynamic_stiffness(kappa)
    images = sum(1 / dynamic_stiffness(2 * np.pi * m / d - kappa) for m in range(-n_images, n_images + 1) if m != 0)
    support = stiffness / (direct + stiffness / d * (1 + direct * images))         # K W0 V
    return np.array([-np.trapezoid(support / dynamic_stiffness(2 * np.pi * n / d - kappa), kappa) / (2 * np.pi * d)
                     for n in orders])
