"""Contact models of issue #19: wheel-centre trajectory, Winkler bedding, contact patch and filter."""

import numpy as np
import pytest
from scipy.signal import welch
from scipy.stats import chi2

from cvts_mbs.elements.contact import hertz_coefficient
from cvts_mbs.elements.contact_models import (contact_ellipse_semi_axes_m, contact_patch_half_length_m,
                                              winkler_bedding_modulus, winkler_cells, winkler_contact_force)
from cvts_mbs.errors import InputError
from cvts_mbs.excitation.defects import FreshWheelFlat
from cvts_mbs.excitation.samples import sample_profile
from cvts_mbs.excitation.spectra import german_high_speed_spectrum
from cvts_mbs.excitation.trajectory import (ContactFilteredSpectrum, contact_filter_gain, filter_profile,
                                            fresh_flat_trajectory, wheel_centre_trajectory)

RADIUS = 0.4575  # m, the high-speed wheelset
G = hertz_coefficient(RADIUS)


# --- wheel-centre trajectory ------------------------------------------------------------------------

def test_straight_slope_lifts_the_centre_by_the_circle_geometry():
    # on a line of slope s the circle touches at the foot of the normal: z = s x + R (sqrt(1 + s^2) - 1)
    x = np.arange(0.0, 1.0, 1e-4)
    slope = 0.01
    z = wheel_centre_trajectory(x, slope * x, RADIUS)
    inside = (x > 0.1) & (x < 0.9)
    expected = slope * x + RADIUS * (np.sqrt(1 + slope**2) - 1)
    assert np.max(np.abs(z - expected)[inside]) < 1e-15


def test_smooth_long_wave_trajectory_equals_the_profile():
    # wavelength 200 m >> contact, curvature 1e-6 / m << 1 / R; z - p = R p'^2 / 2 <= 2.3e-10 m
    x = np.arange(0.0, 400.0, 1e-3)
    profile = 1e-3 * np.sin(2 * np.pi * x / 200.0)
    assert np.max(np.abs(wheel_centre_trajectory(x, profile, RADIUS, periodic=True) - profile)) < 1e-9


def test_narrow_dip_is_bridged_by_the_wheel():
    # a 1 mm deep gap between the grid points x_a and x_b: the wheel turns about its edges and drops
    # only the circle's sagitta over the gap, R - sqrt(R^2 - (x_b - x_a)^2 / 4) = 1.1 um
    spacing = 1e-4
    x = np.arange(0.0, 0.2, spacing)
    edge_a, edge_b = 1000, 1020
    profile = np.zeros_like(x)
    profile[edge_a + 1:edge_b] = -1e-3
    z = wheel_centre_trajectory(x, profile, RADIUS)
    pivots = np.maximum(np.sqrt(RADIUS**2 - (x - x[edge_a])**2), np.sqrt(RADIUS**2 - (x - x[edge_b])**2))
    expected = np.where((x > x[edge_a]) & (x < x[edge_b]), pivots - RADIUS, 0.0)
    assert np.max(np.abs(z - expected)) < 1e-15
    sagitta = RADIUS - np.sqrt(RADIUS**2 - ((x[edge_b] - x[edge_a]) / 2)**2)
    assert z.min() == pytest.approx(-sagitta, rel=1e-12) and sagitta < 1.2e-6


def test_window_from_the_depth_is_exact():
    # against the maximum of Eq. (1) over every segment within R, on a rough profile with a spike
    rng = np.random.default_rng(7)
    spacing = 1e-3
    x = np.arange(0.0, 0.5, spacing)
    profile = np.convolve(rng.normal(scale=5e-5, size=x.size), np.ones(5) / 5, mode="same")
    profile[200] += 3e-4
    reach = int(np.ceil(RADIUS / spacing))
    point, offset = np.meshgrid(np.arange(x.size), np.arange(-reach, reach), indexing="ij")
    valid = (point + offset >= 0) & (point + offset + 1 < x.size)
    left = profile[np.clip(point + offset, 0, x.size - 1)]
    slope = (profile[np.clip(point + offset + 1, 0, x.size - 1)] - left) / spacing
    start = offset * spacing
    u = np.clip(RADIUS * slope / np.sqrt(1 + slope**2), np.maximum(start, -RADIUS),
                np.minimum(start + spacing, RADIUS))
    candidate = np.where(valid, left + slope * (u - start) + np.sqrt(RADIUS**2 - u**2) - RADIUS, -np.inf)
    brute = np.maximum(profile, candidate.max(axis=1))
    z = wheel_centre_trajectory(x, profile, RADIUS)
    assert np.max(np.abs(z - brute)) < 1e-15
    assert np.all(z >= profile)
    assert np.max(z - profile) > 1e-5  # the spike and the roughness's slopes lift the wheel


def _rotated_wheel_centre_height(flat, rotation_rad, n_outline=400_001):
    """Height of the centre above a flat rail of the wheel outline (circle with the chord), the flat's
    centre turned ``rotation_rad`` from the downward vertical (> 0: ahead, towards the direction of
    travel, before the flat reaches the rail),
    and the horizontal offset of the lowest outline point from the centre: the outline point of
    largest depth r(alpha) cos(alpha) below the centre, alpha from the downward vertical."""
    radius, theta0 = flat.wheel_radius_m, flat.half_angle_rad
    alpha = np.linspace(-np.pi, np.pi, n_outline)
    alpha = np.concatenate([alpha, rotation_rad + np.array([-theta0, theta0])])  # the chord's ends
    on_flat = np.abs(alpha - rotation_rad) <= theta0
    r = np.where(on_flat, radius * np.cos(theta0) / np.cos(np.where(on_flat, alpha - rotation_rad, 0.0)), radius)
    depth = r * np.cos(alpha)
    lowest = np.argmax(depth)
    return depth[lowest], r[lowest] * np.sin(alpha[lowest])


@pytest.mark.parametrize("length_m", [0.05, 0.02])
def test_fresh_flat_trajectory_against_the_rotated_wheel(length_m):
    # The wheel rolls on its circle until the flat's first edge reaches the rail below the centre,
    # then turns about that edge (fixed on the rail at travel -l/2 from the flat's centre position)
    # until the flat lies on the rail, then about the other edge (+l/2); the centre's travel is the
    # pivot's minus the horizontal offset of the rail contact point (the lowest outline point).
    # The flat lying on the rail (rotation 0) leaves the contact point undefined: 40 rotations miss it.
    flat = FreshWheelFlat(length_m=length_m, wheel_radius_m=RADIUS, start_m=0.1)
    theta0 = flat.half_angle_rad
    centre = flat.start_m + RADIUS * theta0
    for rotation in np.linspace(-theta0, theta0, 40):
        height, offset = _rotated_wheel_centre_height(flat, rotation)
        pivot = -length_m / 2 if rotation > 0 else length_m / 2
        travel = pivot - offset
        assert fresh_flat_trajectory(centre + travel, flat) == pytest.approx(height - RADIUS, abs=1e-12)
    assert fresh_flat_trajectory(centre, flat) == pytest.approx(-flat.depth_m, rel=1e-12)
    edges = centre + np.array([-length_m / 2, length_m / 2, 2 * np.pi * RADIUS - length_m / 2])
    assert np.max(np.abs(fresh_flat_trajectory(edges, flat))) < 1e-18  # next period included
    assert fresh_flat_trajectory(centre + 0.3, flat) == 0.0


@pytest.mark.parametrize("length_m", [0.05, 0.02])
def test_trajectory_over_the_flats_radial_profile_is_the_chord_geometry(length_m):
    # Over the unrolled radial profile the circle pivots on the arc's ends, R theta_0 from the centre,
    # against the chord's R sin(theta_0): a shift of R theta_0^3 / 6 at the slope theta_0, plus the
    # sampling error h theta_0 / 4 at the edges' kinks (the trajectory's docstring).
    flat = FreshWheelFlat(length_m=length_m, wheel_radius_m=RADIUS, start_m=0.3)
    spacing = 1e-4
    x = np.linspace(0.0, flat.circumference_m, int(round(flat.circumference_m / spacing)), endpoint=False)
    z = wheel_centre_trajectory(x, flat.profile(x), RADIUS, periodic=True)
    theta0 = flat.half_angle_rad
    tolerance = RADIUS * theta0**4 / 6 + theta0 * spacing / 4
    assert np.max(np.abs(z - fresh_flat_trajectory(x, flat))) < tolerance
    # the raw radial profile, the point Hertz input of today, is deeper over most of the flat
    assert np.sum(flat.profile(x) < z - tolerance) > 0.5 * np.sum(z < 0)


def test_trajectory_rejects_bad_input():
    x = np.arange(0.0, 0.1, 1e-3)
    with pytest.raises(InputError, match="wheel_radius_m"):
        wheel_centre_trajectory(x, np.zeros_like(x), 0.0)
    with pytest.raises(InputError, match="x_m"):
        wheel_centre_trajectory(x**2, np.zeros_like(x), RADIUS)
    with pytest.raises(InputError, match="profile_m"):
        wheel_centre_trajectory(x, np.zeros(3), RADIUS)


# --- Winkler bedding ---------------------------------------------------------------------------------

def _hertz_force(approach):
    return (np.maximum(approach, 0.0) / G) ** 1.5


def test_bedding_modulus_gives_hertz_in_the_continuum():
    # int k (delta - x^2 / 2R)_+ dx = k (4/3) sqrt(2R) delta^(3/2) = C_H delta^(3/2)
    k = winkler_bedding_modulus(G, RADIUS)
    assert k * 4 / 3 * np.sqrt(2 * RADIUS) == pytest.approx(G**-1.5, rel=1e-14)


def test_smooth_winkler_contact_follows_hertz_within_the_midpoint_bound():
    half_length, n_cells = 0.012, 64
    positions, width = winkler_cells(half_length, n_cells)
    k = winkler_bedding_modulus(G, RADIUS)
    # contact half-lengths X from 3 mm to 11.5 mm (approach 10 um to 145 um; 70 kN is 87 um)
    half_contact = np.linspace(0.003, 0.0115, 300)
    approach = half_contact**2 / (2 * RADIUS)
    force, tangent = winkler_contact_force(approach, np.zeros(n_cells), positions, width, RADIUS, k)
    error = force / _hertz_force(approach) - 1
    # module notes: error in [-h^2 / (4 X^2), h^2 / (8 X^2)] to leading order (h^3 terms: 2 %)
    bound = width**2 / (4 * half_contact**2)
    assert np.all(error <= 0.5 * bound * 1.02) and np.all(error >= -bound * 1.02)
    # tangent: k h (cells inside) = k (2X + O(h)): first order, within h / X
    hertz_tangent = 1.5 * np.sqrt(approach) / G**1.5
    assert np.all(np.abs(tangent / hertz_tangent - 1) <= width / half_contact)


def test_winkler_convergence_is_second_order_in_the_cell_width():
    half_length, half_contact = 0.012, 0.008
    k = winkler_bedding_modulus(G, RADIUS)
    widths, worst = [], []
    for n_cells in (16, 32, 64, 128, 256):
        positions, width = winkler_cells(half_length, n_cells)
        # the error oscillates with the edge's place in its cell: sweep the edge over one cell
        contact = half_contact + np.linspace(0.0, width, 201)
        approach = contact**2 / (2 * RADIUS)
        force, _ = winkler_contact_force(approach, np.zeros(n_cells), positions, width, RADIUS, k)
        # error per unit of the leading-order bound h^2 / (4 X^2): lowest -1 (edge at a cell centre),
        # highest 1/2 (edge on a cell boundary)
        scaled = (force / _hertz_force(approach) - 1) / (width**2 / (4 * contact**2))
        assert -1.01 <= scaled.min() < -0.97 and 0.49 < scaled.max() <= 0.51
        widths.append(width)
        worst.append(np.max(np.abs(scaled)) * width**2)
    rate = np.polyfit(np.log(widths), np.log(worst), 1)[0]
    assert 1.98 < rate < 2.02  # measured 2.0001


def test_winkler_loses_contact_per_spring():
    positions, width = winkler_cells(0.01, 40)
    k = winkler_bedding_modulus(G, RADIUS)
    gap = positions**2 / (2 * RADIUS)
    profile = np.zeros_like(positions)
    profile[5] = 2e-4  # a bump ahead of the contact point
    clearance = np.min(gap - profile)  # the bump's cell is the first to touch
    force, tangent = winkler_contact_force(np.array([clearance - 1e-9, clearance + 1e-9]), profile, positions,
                                           width, RADIUS, k)
    assert force[0] == 0.0 and tangent[0] == 0.0
    assert force[1] == pytest.approx(k * width * 1e-9, rel=1e-6) and tangent[1] == pytest.approx(k * width)
    # lifted off everywhere: a negative approach
    assert winkler_contact_force(-1e-6, np.zeros_like(positions), positions, width, RADIUS, k)[0] == 0.0


def test_profile_step_reduces_the_force_as_the_geometry_says():
    # a step down of s = 20 um at x0 = 2 mm ahead of the contact point (a cell boundary): the cells
    # beyond x0 are compressed s less, F = k [Q(x0) - Q(-X) + (Q_s(X_s) - Q_s(x0))_+],
    # Q(x) = delta x - x^3 / 6R, Q_s the same with delta - s, X_s = sqrt(2R (delta - s))
    half_length, n_cells = 0.012, 240
    positions, width = winkler_cells(half_length, n_cells)
    k = winkler_bedding_modulus(G, RADIUS)
    step_at, step = 0.002, 2e-5
    assert np.min(np.abs(positions - width / 2 - step_at)) < 1e-12
    profile = np.where(positions > step_at, -step, 0.0)
    approach = np.linspace(4e-5, 1.4e-4, 9)

    def primitive(x, delta):
        return delta * x - x**3 / (6 * RADIUS)

    edge, edge_step = np.sqrt(2 * RADIUS * approach), np.sqrt(2 * RADIUS * (approach - step))
    expected = k * (primitive(step_at, approach) - primitive(-edge, approach)
                    + primitive(edge_step, approach - step) - primitive(step_at, approach - step))
    force, _ = winkler_contact_force(approach, profile, positions, width, RADIUS, k)
    # midpoint bound on each of the three edges and the two smooth pieces, as for the smooth contact
    assert np.all(np.abs(force / expected - 1) <= width**2 / (4 * edge_step**2))
    assert np.all(force < _hertz_force(approach))
    # vectorised: one row per contact gives the same forces as one contact at a time
    rows, _ = winkler_contact_force(approach, np.tile(profile, (approach.size, 1)), positions, width, RADIUS, k)
    assert np.array_equal(rows, force)


def test_winkler_cells_reject_bad_input():
    with pytest.raises(InputError, match="n_cells"):
        winkler_cells(0.01, 0)
    with pytest.raises(InputError, match="half_length_m"):
        winkler_cells(-0.01, 10)
    with pytest.raises(InputError, match="wheel_radius_m"):
        winkler_bedding_modulus(G, 0.0)


# --- contact patch -----------------------------------------------------------------------------------

def _boussinesq_displacement(x, y, semi_major, semi_minor, n_angles=4096):
    """Surface displacement (per p0 / (pi E*)) at (x, y) inside the ellipse under the ellipsoidal
    pressure p0 sqrt(1 - x^2/a^2 - y^2/b^2): int over the angle of int p dr along rays from the point
    (1 / r kernel in polar coordinates), the ray integral of sqrt(alpha - 2 beta r - gamma r^2) in
    closed form."""
    angle = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    c, s = np.cos(angle), np.sin(angle)
    alpha = 1 - x**2 / semi_major**2 - y**2 / semi_minor**2
    beta = x * c / semi_major**2 + y * s / semi_minor**2
    gamma = c**2 / semi_major**2 + s**2 / semi_minor**2
    q = alpha / gamma + beta**2 / gamma**2
    t0 = beta / gamma
    ray = np.sqrt(gamma) / 2 * (q * np.pi / 2 - t0 * np.sqrt(q - t0**2) - q * np.arcsin(t0 / np.sqrt(q)))
    return np.mean(ray) * 2 * np.pi


@pytest.mark.parametrize("rail_crown_radius_m", [0.3, 0.08, 1.2])
def test_contact_ellipse_fits_the_gap_under_the_hertz_pressure(rail_crown_radius_m):
    # the elastic displacement under the ellipsoidal pressure, by quadrature, is delta - A x^2 - B y^2
    # with B / A the gap's and delta / A the approach's
    approach = 8.7e-5
    along, across = contact_ellipse_semi_axes_m(approach, RADIUS, rail_crown_radius_m)
    major, minor = max(along, across), min(along, across)
    swap = across > along
    u0 = _boussinesq_displacement(0.0, 0.0, major, minor)
    curvature_major = (u0 - _boussinesq_displacement(0.4 * major, 0.0, major, minor)) / (0.4 * major) ** 2
    curvature_minor = (u0 - _boussinesq_displacement(0.0, 0.4 * minor, major, minor)) / (0.4 * minor) ** 2
    gap_along, gap_across = 0.5 / RADIUS, 0.5 / rail_crown_radius_m
    curvature_along, curvature_across = ((curvature_minor, curvature_major) if swap
                                         else (curvature_major, curvature_minor))
    assert curvature_across / curvature_along == pytest.approx(gap_across / gap_along, rel=1e-9)
    assert u0 / curvature_along == pytest.approx(approach / gap_along, rel=1e-9)


def test_contact_patch_limits_and_size():
    approach = G * 70e3 ** (2 / 3)
    # circle: a^2 = R delta
    along, across = contact_ellipse_semi_axes_m(approach, RADIUS, RADIUS)
    assert along == pytest.approx(np.sqrt(RADIUS * approach), rel=1e-12) and across == pytest.approx(along)
    # 70 kN on an R300 crown: 6.5 mm along the rail (a 13 mm patch); b / a near (A / B)^(2/3)
    a = contact_patch_half_length_m(70e3, G, RADIUS, 0.3)
    assert a == pytest.approx(contact_ellipse_semi_axes_m(approach, RADIUS, 0.3)[0], rel=1e-15)
    assert 6.4e-3 < a < 6.7e-3
    across = contact_ellipse_semi_axes_m(approach, RADIUS, 0.3)[1]
    assert across / a == pytest.approx((0.3 / RADIUS) ** (2 / 3), rel=5e-3)
    # vectorised over contacts
    loads = np.array([50e3, 70e3, 90e3])
    assert np.allclose(contact_patch_half_length_m(loads, G, RADIUS, 0.3), a * (loads / 70e3) ** (1 / 3), rtol=1e-12)


def test_contact_patch_rejects_bad_input():
    with pytest.raises(InputError, match="wheel_radius_m"):
        contact_patch_half_length_m(70e3, G, 0.0, 0.3)
    with pytest.raises(InputError, match="rail_crown_radius_m"):
        contact_patch_half_length_m(70e3, G, RADIUS, -0.3)
    with pytest.raises(InputError, match="static_load_N"):
        contact_patch_half_length_m(-1.0, G, RADIUS, 0.3)


# --- contact filter ----------------------------------------------------------------------------------

def test_filter_gain_closed_form_and_long_wave_limit():
    a = 0.0065
    k = np.array([1.0, 100.0, 300.0, np.pi / a, 1000.0])
    assert np.allclose(contact_filter_gain(k, a), np.sin(k * a) / (k * a), rtol=1e-14, atol=1e-16)
    assert contact_filter_gain(0.0, a) == 1.0
    small = np.array([1e-3, 1e-2]) / a
    assert np.allclose(contact_filter_gain(small, a), 1 - (small * a) ** 2 / 6, rtol=0, atol=1e-9)


@pytest.mark.parametrize("period", [True, False])
def test_moving_average_of_a_cosine_has_the_filter_gain(period):
    # average of cos(k x) over [x - a, x + a] = sin(k a) / (k a) cos(k x); spline error (5/384)(k h)^4
    a, spacing, wavelength = 0.0065, 2e-3, 0.025
    x = np.arange(0.0, 2.0, spacing)  # 80 whole wavelengths: periodic with period 2 m
    k = 2 * np.pi / wavelength
    filtered = filter_profile(x, np.cos(k * x), a, period_m=2.0 if period else None)
    inside = slice(None) if period else slice(10, -10)
    error = filtered[inside] - contact_filter_gain(k, a) * np.cos(k * x[inside])
    assert np.max(np.abs(error)) < 5 / 384 * (k * spacing) ** 4 + 1e-12


def test_filtered_sample_has_the_filtered_spectrum():
    # A seeded FFT sample of the German spectrum (0.02-1 m) filtered in space, against |H|^2 S: Welch
    # with 2048-sample Hann segments at 50 % overlap, K = 194 averages, nu = 2K / (1 + 2 (1/6)^2) = 368
    # degrees of freedom (Welch 1967), so each bin lies in the chi^2_nu 99 % band [0.82, 1.20]; bins
    # from 20 to 300 rad/m (clear of the band edge), the filter there 0.99 to 0.17 in power.
    spectrum = german_high_speed_spectrum("vertical", "low", wavelength_band_m=(0.02, 1.0))
    spacing, a, n_segment = 1e-3, 0.0065, 2048
    sample = sample_profile(spectrum, 200.0, spacing, seed=19)
    filtered = filter_profile(sample.positions_m, sample.profile_m, a, period_m=sample.period_m)
    freq, psd = welch(filtered, fs=1 / spacing, nperseg=n_segment)
    k = 2 * np.pi * freq
    band = (k >= 20) & (k <= 300)
    expected = 2 * np.pi * ContactFilteredSpectrum(spectrum, a).psd_spatial(k[band])
    averages = (sample.profile_m.size - n_segment // 2) // (n_segment // 2)
    dof = 2 * averages / (1 + 2 * (1 / 6) ** 2)
    low, high = chi2.ppf([0.005, 0.995], dof) / dof
    ratio = psd[band] / expected
    assert np.mean((ratio < low) | (ratio > high)) <= 0.05
    # the mean over the bins (adjacent Hann bins correlated: half as many independent) within 4 sigma
    assert abs(ratio.mean() - 1) < 4 * np.sqrt(2 / dof) / np.sqrt(band.sum() / 2)
    # the unfiltered sample does not fit the filtered spectrum: the test can tell
    assert np.mean(welch(sample.profile_m, fs=1 / spacing, nperseg=n_segment)[1][band] / expected) > 1.5


def test_filtered_spectrum_is_the_spectrum_times_the_squared_gain():
    spectrum = german_high_speed_spectrum("vertical", "low")
    filtered = ContactFilteredSpectrum(spectrum, 0.0065)
    k = np.geomspace(0.05, 300.0, 50)
    assert np.allclose(filtered.psd_spatial(k), np.sinc(k * 0.0065 / np.pi) ** 2 * spectrum.psd_spatial(k),
                       rtol=1e-14, atol=0)
    assert filtered.band_rad_m == spectrum.band_rad_m
    assert filtered.variance() < spectrum.variance()


def test_filter_rejects_a_negative_patch():
    with pytest.raises(InputError, match="half_length_m"):
        contact_filter_gain(10.0, -0.006)
    with pytest.raises(InputError, match="half_length_m"):
        filter_profile(np.arange(10.0), np.zeros(10), -0.006)
    with pytest.raises(InputError, match="half_length_m"):
        ContactFilteredSpectrum(german_high_speed_spectrum("vertical", "low"), 0.0)
