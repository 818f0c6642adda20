"""Contact laws for nonlinear contact studies (issue #19): the Winkler bedding of the contact zone and
the Hertz contact patch.

Profiles follow `cvts_mbs.excitation.defects`: positive = material added, which adds to the
approach (as the irregularity does in the solvers' point Hertz law, `cvts_mbs.elements.contact`).

Winkler bedding (2D along the rail; Pieringer, Kropp & Nielsen 2014). Independent springs of modulus
k (N/m^2, force per length of rail per m of deflection) on N cells of width dx at x_i (m, from the
contact point, along the rail); the wheel surface is the cylinder x^2 / (2R) (R the rolling radius),
so cell i is compressed by

    delta_i = delta + r_i - x_i^2 / (2R),   F = k dx sum_i max(delta_i, 0),           (1)

delta the approach and r_i the combined profile at x_i; a cell under tension carries nothing (loss of
contact per spring). Left out: the lateral curvature and extent of the patch (folded into k), any
coupling between the springs (a Winkler bed has no shear: a local dent does not spread to its
neighbours) and tangential forces. k follows from the Hertz law F = C_H delta^(3/2),
C_H = G^(-3/2): in the continuum limit, with X = sqrt(2 R delta),

    int_{-X}^{X} k (delta - x^2 / 2R) dx = (4/3) k X delta = (4/3) k sqrt(2R) delta^(3/2),
    so k = 3 C_H / (4 sqrt(2R)).                                                       (2)

Midpoint rule on (1): the integrand is a truncated parabola, continuous with a kink (slope X / R) at
the edges +-X, not a square-root edge. The whole cells overestimate by h^2 / (8 X^2) (concave
integrand), each edge cell underestimates by (X / R) c^2 / 2 (c the edge's distance to the nearest
cell boundary, <= h / 2), so the relative force error lies in [-h^2 / (4 X^2), h^2 / (8 X^2)]:
second order in h = dx, at most 1 / n_c^2 with n_c = 2X / h cells across the contact.

Contact patch (Hertz; Johnson 1985, ch. 3-4). The ellipse of a wheel of rolling radius R_w on a rail
of crown radius R_r, the tread straight laterally (conical) and the rail straight along x: the gap
is A x^2 + B y^2 with A = 1 / (2 R_w), B = 1 / (2 R_r). For the ellipsoidal pressure on the semi-axes
a >= b (a along the smaller of the curvatures), e^2 = m = 1 - b^2 / a^2, the surface displacement
gives (Carlson's R_D for the differences of the complete elliptic integrals K, E; stable as m -> 0)

    B / A = R_D(0, 1, 1 - m) / R_D(0, 1 - m, 1),   delta = 3 A a^2 K(m) / R_D(0, 1 - m, 1),   (3)

so the eccentricity follows from the radii alone and the size from the approach; with the package's
Hertz law the static approach is G P0^(2/3), so a is consistent with G (no elastic constants).
Circle (R_w = R_r): a^2 = R delta.
"""

import numpy as np
from scipy.special import ellipk, elliprd

from .. import checks
from ..errors import InputError

#: Bisection steps of the eccentricity in Eq. (3): m to 2^-60.
_ECCENTRICITY_STEPS = 60


def winkler_bedding_modulus(hertz_coefficient_m_N, wheel_radius_m):
    """Bedding modulus k = 3 C_H / (4 sqrt(2R)) (N/m^2), C_H = G^(-3/2), Eq. (2) of the module
    notes: the Winkler bed's continuum force-approach curve is Hertz's F = (delta / G)^(3/2)."""
    c_hertz = checks.positive("hertz_coefficient_m_N", hertz_coefficient_m_N) ** -1.5
    return 3 * c_hertz / (4 * np.sqrt(2 * checks.positive("wheel_radius_m", wheel_radius_m)))


def winkler_cells(half_length_m, n_cells):
    """Cell centres x_i (m, (n_cells,)) and width dx (m) of the contact zone [-L, L].

    Choose L >= sqrt(2 R delta_max), delta_max the largest approach plus profile rise expected
    (cells beyond L are missing), and n_cells for the error bound of the module notes."""
    half = float(checks.positive("half_length_m", half_length_m))
    if isinstance(n_cells, bool) or not isinstance(n_cells, (int, np.integer)) or n_cells < 1:
        raise InputError(f"n_cells: must be an integer >= 1, got {n_cells!r}")
    width = 2 * half / n_cells
    return (np.arange(n_cells) + 0.5) * width - half, width


def winkler_contact_force(approach_m, cell_profile_m, cell_positions_m, cell_width_m, wheel_radius_m,
                          bedding_modulus_N_m2):
    """Force F (N, compression positive) and tangent dF/d(approach) (N/m) of Winkler beds, Eq. (1).

    approach_m : (n,) approaches delta (m), one per contact
    cell_profile_m : (n, N) or (N,) combined profile r_i at the cells (m, positive = material added)
    cell_positions_m, cell_width_m : the cells (`winkler_cells`)
    wheel_radius_m, bedding_modulus_N_m2 : R (m) and k (`winkler_bedding_modulus`), scalars or (n,)

    The parameters are not checked here (the solvers' hot path): build them with the functions
    above. The tangent is k dx times the number of compressed cells: piecewise constant in delta, and
    within h / X of Hertz's 1.5 C_H delta^(1/2) on a smooth contact (first order: the cells counted).
    """
    delta = np.asarray(approach_m, dtype=float)[..., None]
    radius = np.asarray(wheel_radius_m, dtype=float)[..., None]
    gap = np.asarray(cell_positions_m) ** 2 / (2 * radius)
    deflection = delta + cell_profile_m - gap
    cell_stiffness = np.asarray(bedding_modulus_N_m2) * cell_width_m
    compressed = deflection > 0
    force = cell_stiffness * np.sum(np.where(compressed, deflection, 0.0), axis=-1)
    return force, cell_stiffness * np.count_nonzero(compressed, axis=-1)


def contact_ellipse_semi_axes_m(approach_m, wheel_radius_m, rail_crown_radius_m):
    """Semi-axes (m) of the Hertz contact ellipse along the rail and across it, Eq. (3) of the module
    notes, for the Hertz approach delta (m) of a wheel of rolling radius R_w on a rail crown of
    radius R_r (m); vectorised, shapes broadcast."""
    delta = checks.positive("approach_m", approach_m)
    along = 0.5 / checks.positive("wheel_radius_m", wheel_radius_m)
    across = 0.5 / checks.positive("rail_crown_radius_m", rail_crown_radius_m)
    delta, along, across = np.broadcast_arrays(delta, along, across)
    smaller, ratio = np.minimum(along, across), np.maximum(along, across) / np.minimum(along, across)
    low, high = np.zeros_like(ratio), np.ones_like(ratio)
    for _ in range(_ECCENTRICITY_STEPS):
        m = (low + high) / 2
        too_round = elliprd(0.0, 1.0, 1 - m) / elliprd(0.0, 1 - m, 1.0) < ratio
        low, high = np.where(too_round, m, low), np.where(too_round, high, m)
    m = (low + high) / 2
    major = np.sqrt(delta * elliprd(0.0, 1 - m, 1.0) / (3 * smaller * ellipk(m)))
    minor = major * np.sqrt(1 - m)
    rolling_major = along <= across
    return np.where(rolling_major, major, minor), np.where(rolling_major, minor, major)


def contact_patch_half_length_m(static_load_N, hertz_coefficient_m_N, wheel_radius_m, rail_crown_radius_m):
    """Half-length a (m) of the Hertz contact patch along the rail at the static load P0 (N): the
    semi-axis of `contact_ellipse_semi_axes_m` at the approach G P0^(2/3) of the package's Hertz law
    (G in m/N^(2/3), `cvts_mbs.elements.contact.hertz_coefficient`); the half-length of the contact
    filter (`cvts_mbs.excitation.trajectory.contact_filter_gain`)."""
    approach = (checks.positive("hertz_coefficient_m_N", hertz_coefficient_m_N)
                * checks.positive("static_load_N", static_load_N) ** (2 / 3))
    return contact_ellipse_semi_axes_m(approach, wheel_radius_m, rail_crown_radius_m)[0]
