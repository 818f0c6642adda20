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

In the solvers (`WinklerContact`) the bed is in series with the rail's residual flexibility c, as the
Hertz law is (`cvts_mbs.elements.contact`): the approach d of the modal coordinates splits into the
bed's approach u and c F(u). Linearised at a smooth static contact the bed is a spring of k dx times
the compressed cells (Hertz's 1.5 C_H delta0^(1/2) up to the discretisation) fed with the profile
averaged over its static zone [-X0, X0]: the contact filter sin(k X0) / (k X0)
(`cvts_mbs.excitation.trajectory.contact_filter_gain`) with X0 = sqrt(2 R delta0), sqrt(2) times the
circular Hertz patch's sqrt(R delta0) (a Winkler bed matched to Hertz's force is longer than Hertz's
patch: Johnson 1985, §5.8).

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
from .contact import HertzContact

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


def winkler_static_zone_half_length_m(approach_m, wheel_radius_m):
    """Half-length X = sqrt(2 R delta) (m) of a smooth Winkler contact at the approach delta (m),
    Eq. (2) of the module notes: the edge of the compressed cells."""
    return np.sqrt(2 * checks.positive("wheel_radius_m", wheel_radius_m) * checks.positive("approach_m", approach_m))


class WinklerContact:
    """Winkler beds (Eq. 1 of the module notes) of the 8 contacts, each in series with the rail's
    residual flexibility c (m/N), for the solvers; the interface of `HertzContact`.

    Parameters
    ----------
    G : (n,) Hertz coefficients, m/N^(2/3) (the modulus by `winkler_bedding_modulus`)
    wheel_radius_m : rolling radius R, m
    zone_half_length_m, n_cells : the cells (`winkler_cells`)
    compliance : (n,) series compliance c, m/N (>= 0)

    The linearisation (`linear_stiffness`, `static_approach`) is Hertz's with the same G and c: the
    bed's tangent at a smooth static approach is Hertz's up to its discretisation (module notes).
    """

    #: Newton steps at most for u + c F(u) = d: u + c F(u) is convex and piecewise linear in u, so
    #: Newton from u = d converges from above and ends exactly once the compressed cells stop changing.
    ITERATIONS = 60

    def __init__(self, G, wheel_radius_m, zone_half_length_m, n_cells, compliance=0.0):
        self.hertz = HertzContact(G, compliance)
        self.G, self.compliance = self.hertz.G, self.hertz.compliance
        self.wheel_radius_m = float(checks.positive("wheel_radius_m", wheel_radius_m))
        self.cell_positions_m, self.cell_width_m = winkler_cells(zone_half_length_m, n_cells)
        self.zone_half_length_m = float(zone_half_length_m)
        self.cell_gap_m = self.cell_positions_m**2 / (2 * self.wheel_radius_m)
        self.cell_stiffness_N_m = winkler_bedding_modulus(self.G, self.wheel_radius_m) * self.cell_width_m

    def _bed(self, approach, cell_profile):
        """Force (N) and tangent (N/m) of the beds alone at their approaches u (m)."""
        deflection = np.asarray(approach)[..., None] + cell_profile - self.cell_gap_m
        compressed = deflection > 0
        return (self.cell_stiffness_N_m * np.sum(np.where(compressed, deflection, 0.0), axis=-1),
                self.cell_stiffness_N_m * np.count_nonzero(compressed, axis=-1))

    def _solve(self, approach, cell_profile):
        """Bed approach u with u + c F(u) = d (Newton, see `ITERATIONS`), its force and tangent."""
        d = np.asarray(approach, dtype=float)
        profile = np.zeros(self.cell_gap_m.size) if cell_profile is None else np.asarray(cell_profile, dtype=float)
        u = d
        force, tangent = self._bed(u, profile)
        tolerance = 1e-13 * np.maximum(np.abs(d), 1e-12)
        for _ in range(self.ITERATIONS):
            residual = u + self.compliance * force - d
            if np.all(np.abs(residual) <= tolerance):
                break
            u = u - residual / (1 + self.compliance * tangent)
            force, tangent = self._bed(u, profile)
        return force, tangent

    def force(self, approach, cell_profile=None):
        """Contact forces (N, compression positive) at the approaches d (m, (n,)) of the contact points with
        the combined profile ``cell_profile`` (m, (n, n_cells); None: smooth)."""
        return self._solve(approach, cell_profile)[0]

    def tangent(self, approach, cell_profile=None):
        """dF/dd (N/m): the beds' tangent in series with the compliance."""
        k_bed = self._solve(approach, cell_profile)[1]
        return k_bed / (1 + self.compliance * k_bed)

    def static_approach(self, P0):
        """Hertz's static approach (m) at the loads P0 (N), `HertzContact.static_approach`."""
        return self.hertz.static_approach(P0)

    def linear_stiffness(self, P0):
        """Hertz's linearised stiffness (N/m) at the loads P0 (N), `HertzContact.linear_stiffness`."""
        return self.hertz.linear_stiffness(P0)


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
