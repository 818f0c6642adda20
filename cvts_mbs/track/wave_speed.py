"""Group velocity of vertical bending waves in a rail: free Timoshenko rail (closed form) and rail on
periodic point supports (exact, from the Floquet waves of `cvts_mbs.track.dynamic_stiffness.PeriodicRail`).

The group velocity c_g = d omega / d k is the speed of the wave packet's energy (for a lossless
waveguide the energy velocity equals it), so the earliest arrival of significant bending energy at a
distance D from an impact is D / max c_g over the impact's frequency content (`earliest_arrival_s`).
"""

import math

import numpy as np

from .. import checks
from ..errors import InputError
from .dynamic_stiffness import PeriodicRail, _frequencies

#: Relative frequency step of the central difference of the Floquet phase (error ~ step^2 ~ 1e-8).
_RELATIVE_STEP = 1e-4


def free_rail_group_velocity(beam, freq_hz):
    """Group velocity of the propagating bending wave of a free (unsupported) Timoshenko rail, m/s, (n_f,).

    The dispersion relation F(omega, k) = rho A rho I omega^4 - (kappa G A rho I + rho A EI) k^2 omega^2
    - rho A kappa G A omega^2 + kappa G A EI k^4 = 0 (lossless values; `simply_supported_frequency_hz`
    is it at k = n pi / L) gives, for the lower (bending) branch, k^2 = [(kappa G A rho I + rho A EI)
    omega^2 + sqrt(D)] / (2 kappa G A EI) and c_g = -F_k / F_omega. Euler-Bernoulli limit
    2 sqrt(omega) (EI / rho A)^(1/4); high-frequency limit of the branch sqrt(kappa G A / rho A) (the
    shear speed) or sqrt(EI / rho I), the smaller.
    """
    omega = 2 * np.pi * _frequencies(freq_hz, positive=True)
    ei, kga, rho_a, rho_i = (beam.bending_stiffness_N_m2, beam.shear_stiffness_N, beam.mass_per_length_kg_m,
                             beam.rotary_inertia_kg_m)
    mixed = kga * rho_i + rho_a * ei
    discriminant = (mixed * omega**2) ** 2 - 4 * kga * ei * (rho_a * rho_i * omega**4 - rho_a * kga * omega**2)
    k2 = (mixed * omega**2 + np.sqrt(discriminant)) / (2 * kga * ei)
    k = np.sqrt(k2)
    d_k = -2 * k * mixed * omega**2 + 4 * kga * ei * k**3
    d_omega = 4 * rho_a * rho_i * omega**3 - 2 * (mixed * k2 + rho_a * kga) * omega
    return -d_k / d_omega


def periodic_rail_group_velocity(beam, freq_hz, spacing_m, support_stiffness):
    """Group velocity of the propagating bending wave of an infinite rail on periodic point supports, m/s, (n_f,).

    Floquet: a free wave changes by rho = e^gamma per bay d; in a pass band of the lossless track one wave
    to +x has gamma = -i q d (|rho| = 1), and c_g = d omega / d q = d / |d Im(gamma) / d omega| (the
    Brillouin folding of q d changes Im gamma by 2 pi or its sign only). The derivative is a central
    difference over +-1e-4 f of the exact Floquet exponents (`PeriodicRail.bloch_exponents`, the wave
    with the smallest |Re gamma|). NaN in stop bands (|Re gamma| > 1e-6 for both waves).

    Parameters
    ----------
    beam : `TimoshenkoBeam`, lossless (loss_factor 0)
    freq_hz : (n_f,), Hz, > 0
    spacing_m : d, m
    support_stiffness : real support stiffness per support, N/m: a callable of ``freq_hz``, an array (n_f,)
        or a scalar (a frequency-dependent real part of a pad law is fine: it is evaluated at f +- step)
    """
    freq = _frequencies(freq_hz, positive=True)
    if beam.loss_factor != 0:
        raise InputError(f"beam: loss_factor must be 0 for a group velocity (lossless track), got {beam.loss_factor:g}")
    if not callable(support_stiffness):
        values = np.broadcast_to(np.asarray(checks.as_finite_array("support_stiffness", support_stiffness)),
                                 freq.shape)
        support_stiffness = _interpolated(freq, values)
    step = _RELATIVE_STEP * freq
    phases = []
    for shifted in (freq - step, freq + step):
        stiffness = np.real(np.asarray(support_stiffness(shifted), dtype=complex))
        gamma = PeriodicRail(beam, shifted, spacing_m, stiffness).bloch_exponents()
        wave = np.argmin(np.abs(gamma.real), axis=1)
        chosen = gamma[np.arange(freq.size), wave]
        phases.append(np.where(np.abs(chosen.real) <= 1e-6, chosen.imag, np.nan))
    jump = np.mod(phases[1] - phases[0] + math.pi, 2 * math.pi) - math.pi     # across a fold of q d
    return float(spacing_m) * 2 * (2 * np.pi * step) / np.abs(jump)


def _interpolated(freq, values):
    """A callable of frequency through (freq, values) (constant beyond the ends): stiffness given as an array."""
    order = np.argsort(freq)
    return lambda f: np.interp(f, freq[order], np.asarray(values, dtype=float)[order])


def earliest_arrival_s(distance_m, group_velocity_m_s):
    """Arrival time of the fastest energy over a distance, s: D / max c_g (NaN entries ignored)."""
    fastest = np.nanmax(np.asarray(group_velocity_m_s, dtype=float))
    return float(checks.positive("distance_m", distance_m)) / fastest
