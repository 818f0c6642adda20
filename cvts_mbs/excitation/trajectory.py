"""Geometric contact inputs: the wheel-centre trajectory of a rigid wheel and the contact filter.

Sign convention, that of `cvts_mbs.excitation.defects` and the solvers: a profile is the vertical
geometry in m, positive = material added (it pushes the wheel up and adds to the contact approach),
negative = a dip. The combined profile at a contact is the rail profile plus the wheel's radial
profile. Every function here returns an equivalent profile in the same convention, the input of the
point Hertz law (`cvts_mbs.elements.contact.HertzContact`) in place of the raw profile.

Wheel-centre trajectory (Wu & Thompson 2002; Pieringer, Kropp & Nielsen 2014). A rigid wheel of
radius R rolling over the profile p touches it first where the circle meets it; its centre then
sits above the smooth-rail level by

    z_c(x) = max_{|u| <= R} [p(x + u) + sqrt(R^2 - u^2)] - R.                         (1)

On a profile smooth on the scale of the contact z_c = p + R p'^2 / 2 + ... (exactly
p + R (sqrt(1 + s^2) - 1) on a straight slope s), z_c = p at crests and at troughs of curvature
below 1 / R, and a dip narrower than the wheel can enter is bridged. A point u can only be the
maximiser when its rise over the point below the centre pays for the circle's drop there:
R - sqrt(R^2 - u^2) <= p(x + u) - p(x) <= D(x), D(x) = max_{|u| <= R} p(x + u) - p(x), so

    |u| <= sqrt(D (2R - D))                                                           (2)

bounds the window at each x; the grid offsets up to its largest value over the profile are searched,
so the maximum is exact (no truncation).

Wheel flats. A fresh flat is a chord on the wheel: the wheel pivots on its edges,
`fresh_flat_trajectory` in closed form. Added as its radial profile (`FreshWheelFlat.profile`) to a
combined profile, the circle pivots on the flat arc's ends instead, R theta_0 from its centre
against the chord's R sin(theta_0): the trajectory is then within R theta_0^4 / 6 (0.7 um for 50 mm
on R = 0.46 m) plus the sampling error at the edges' kinks.

Contact filter (Remington 1987; Thompson 2009, ch. 5). The roughness averaged over the contact patch
of half-length a in the rolling direction (plain average over [x - a, x + a]) has the wavenumber
gain H(k) = sin(k a) / (k a): |H|^2 on the irregularity PSD in the frequency domain, the moving
average on a sampled profile in the time domain. Lateral averaging over the patch width is left out
(one rail line, a 2D contact).
"""

import dataclasses

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d

from .. import checks
from ..errors import InputError
from .spectra import Spectrum


def _uniform_spacing(x, profile):
    """Spacing h (m) of the uniform grid x, checked against the profile's shape."""
    if x.ndim != 1 or x.size < 2 or profile.shape != x.shape:
        raise InputError("profile_m: must be one value per position of x_m (1-D, at least two)")
    spacing = (x[-1] - x[0]) / (x.size - 1)
    if not spacing > 0 or np.any(np.abs(np.diff(x) - spacing) > 1e-6 * spacing):
        raise InputError("x_m: must be a uniform, increasing grid")
    return spacing


def _circle_drop(u, radius):
    """R - sqrt(R^2 - u^2) (m), |u| <= R, without cancellation: u^2 / (R + sqrt(R^2 - u^2))."""
    return u * u / (radius + np.sqrt(radius * radius - u * u))


def wheel_centre_trajectory(x_m, profile_m, wheel_radius_m, periodic=False):
    """Centre height z_c (m) of a rigid wheel of radius R (m) rolling over ``profile_m`` (m, on the
    uniform grid ``x_m``), Eq. (1) of the module notes, at the grid positions.

    Exact for the piecewise-linear interpolant of the samples. The circle's height over a segment is
    concave, so its maximum there is at an end (a sample within the window of Eq. (2): one shifted
    copy of the profile per grid offset) or where the circle is tangent to the segment, u = R s /
    sqrt(1 + s^2) from the centre for the slope s: one target point per segment. (1) is
    non-expansive in the sup norm, so the error against the true profile is at most the
    interpolant's, h^2 max|p''| / 8 on smooth parts and h |jump of p'| / 4 at a kink (a flat's or a
    joint's edge): sample kinks finely or use a closed form (`fresh_flat_trajectory`).

    ``periodic``: the profile repeats with period n h. Otherwise the wheel can only rest on sampled
    points: within the window of either end the profile beyond the range counts as absent.
    """
    x = checks.as_finite_array("x_m", x_m)
    profile = checks.as_finite_array("profile_m", profile_m)
    radius = float(checks.positive("wheel_radius_m", wheel_radius_m))
    spacing = _uniform_spacing(x, profile)
    n = profile.size
    reach = int(np.ceil(radius / spacing))
    # ends: wrapped, or far enough below that no circle over the profile reaches them
    padded = (np.pad(profile, reach, mode="wrap") if periodic
              else np.pad(profile, reach, constant_values=profile.min() - 2 * radius))
    rise = np.minimum(maximum_filter1d(padded, 2 * reach + 1)[reach:reach + n] - profile, radius)
    n_offsets = min(int(np.ceil(np.max(np.sqrt(rise * (2 * radius - rise))) / spacing)),
                    int(np.floor(radius / spacing)))
    height = profile.copy()
    for j in range(-n_offsets, n_offsets + 1):
        np.maximum(height, padded[reach + j:reach + j + n] - _circle_drop(j * spacing, radius), out=height)
    right = np.roll(profile, -1) if periodic else profile[1:]
    left = profile[:right.size]
    slope = (right - left) / spacing
    touch = radius * slope / np.sqrt(1 + slope * slope)
    segment = np.arange(right.size)
    shift = np.ceil(-touch / spacing).astype(int)  # target = segment + shift: x_target + touch on it
    along = np.clip(touch + shift * spacing, 0.0, spacing)
    offset = np.clip(along - shift * spacing, -radius, radius)
    candidate = left + slope * along - _circle_drop(offset, radius)
    target = segment + shift
    if periodic:
        np.maximum.at(height, target % n, candidate)
    else:
        inside = (target >= 0) & (target < n)
        np.maximum.at(height, target[inside], candidate[inside])
    return height


def fresh_flat_trajectory(rolling_distance_m, flat):
    """Centre height (m, <= 0) of the wheel with the fresh flat ``flat`` (a
    `cvts_mbs.excitation.defects.FreshWheelFlat`: chord of length l on a tread of radius R) rolling on
    a smooth rail, in closed form; periodic in the circumference 2 pi R.

    Geometry: the chord's ends stay at distance R from the centre, every point of the chord is
    nearer, so the wheel pivots on the edge it is passing over. With u the travel from the flat's
    centre (``start_m`` + R theta_0, the minimum of the flat's radial profile) and the edges at
    u = -l/2 and +l/2, the centre turns about the nearer edge at horizontal distance l/2 - |u|:
    z = sqrt(R^2 - (l/2 - |u|)^2) - R for |u| < l/2, 0 elsewhere; -d = -(R - sqrt(R^2 - l^2/4)) at
    u = 0, where the slope jumps by l / sqrt(R^2 - l^2/4) (the flat lands).

    The travel is the horizontal one (V t): over the flat the centre travels the chord l while the
    tread turns the arc 2 R theta_0, a lag of 2 R theta_0 - l ~ l^3 / (24 R^2) per passage (25 um for
    a 50 mm flat on R = 0.46 m) that the period 2 pi R leaves out.
    """
    s = checks.as_finite_array("rolling_distance_m", rolling_distance_m)
    radius, half_chord = flat.wheel_radius_m, flat.length_m / 2
    circumference = flat.circumference_m
    centre = flat.start_m + radius * flat.half_angle_rad
    travel = np.abs(np.mod(s - centre + circumference / 2, circumference) - circumference / 2)
    to_pivot = np.maximum(half_chord - travel, 0.0)
    return -_circle_drop(to_pivot, radius)


def contact_filter_gain(wavenumber_rad_m, half_length_m):
    """Gain H(k) = sin(k a) / (k a) of the plain average over the contact patch [x - a, x + a]
    (half-length a in m, wavenumber k in rad/m; H(0) = 1, H = 1 - (k a)^2 / 6 + ... for k a << 1)."""
    k = checks.as_finite_array("wavenumber_rad_m", wavenumber_rad_m)
    a = checks.positive("half_length_m", half_length_m)
    return np.sinc(k * a / np.pi)


def filter_profile(x_m, profile_m, half_length_m, period_m=None):
    """The profile averaged over the contact patch [x - a, x + a] (m) at the positions ``x_m``.

    The average is that of the cubic spline through the samples (the interpolant the time domain
    evaluates, `cvts_mbs.excitation.samples.ProfileSample`), exact by its antiderivative P:
    (P(x + a) - P(x - a)) / 2a, so its gain is `contact_filter_gain` up to the spline's own
    interpolation error (2e-3 at 10 samples per wavelength). ``period_m``: the profile repeats with
    that period (the FFT samples); otherwise the window is clipped to the sampled range (the average
    over the part inside, within a of either end).
    """
    x = checks.as_finite_array("x_m", x_m)
    profile = checks.as_finite_array("profile_m", profile_m)
    half = float(checks.positive("half_length_m", half_length_m))
    if x.ndim != 1 or x.size < 2 or profile.shape != x.shape or np.any(np.diff(x) <= 0):
        raise InputError("x_m: must be strictly increasing, at least two, one per profile_m value")
    if period_m is None:
        integral = CubicSpline(x, profile).antiderivative()
        low, high = np.maximum(x - half, x[0]), np.minimum(x + half, x[-1])
        return (integral(high) - integral(low)) / (high - low)
    period = float(checks.positive("period_m", period_m))
    if period <= x[-1] - x[0]:
        raise InputError("period_m: must exceed the span of x_m")
    integral = CubicSpline(np.append(x, x[0] + period), np.append(profile, profile[0]),
                           bc_type="periodic").antiderivative()
    per_period = integral(x[0] + period)

    def unwrapped(s):
        turns = np.floor((s - x[0]) / period)
        return integral(s - turns * period) + turns * per_period

    return (unwrapped(x + half) - unwrapped(x - half)) / (2 * half)


@dataclasses.dataclass(frozen=True)
class ContactFilteredSpectrum(Spectrum):
    """The spectrum ``spectrum`` seen through the contact filter of half-length ``half_length_m``:
    S_f(k) = |H(k)|^2 S(k) (`contact_filter_gain`), same units and band."""

    spectrum: Spectrum
    half_length_m: float

    def __post_init__(self):
        checks.positive("half_length_m", self.half_length_m)

    @property
    def band_rad_m(self):
        return self.spectrum.band_rad_m

    def psd_spatial(self, omega_rad_m):
        return contact_filter_gain(omega_rad_m, self.half_length_m) ** 2 * self.spectrum.psd_spatial(omega_rad_m)
