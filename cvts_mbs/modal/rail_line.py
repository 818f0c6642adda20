"""The rail's running line: mode-shape rows and residual flexibility at any position along a rail
basis, evaluated exactly from what the basis stores (moving contacts, issue #18).

Two kinds of rail store their axial field (`cvts_mbs.modal.basis.ModalBasis.rows_at`):

- ``"sine"``, the waveguide rail (`cvts_mbs.modal.waveguide`), pinned or periodic ends: mode m is a
  section shape times a harmonic of x, u_x = U_x cos(k_m x + phi_m), (u_y, u_z) = (U_y, U_z)
  sin(k_m x + phi_m) (pinned: k = n pi / L, phi = 0; ring: k = 2 pi n / L, phi = 0 or pi / 2). The
  basis keeps the section amplitudes U at the section points, k and phi: rows are exact at any x.
- ``"beam"``, the Timoshenko FE rail (`cvts_mbs.modal.beam`): nodal deflections w and rotations psi;
  between nodes the element's own shape functions (the exact Timoshenko element: its cubic/quadratic
  interpolation is the FE model's displacement field, and the exact static field between nodal loads).

Residual flexibility (static compliance of the discarded modes under a vertical unit load at x, m/N):

- sine: R(x) = sum_j t_j sin^2(k_j x + phi_j) with t_j the residual of one axial order and family
  (`cvts_mbs.modal.waveguide.WaveguideModes.residual_terms`): exact at any x.
- beam: the load at x is the element's consistent load N(xi) on its four DOFs (work-conjugate to the
  rows) plus the static field inside the element, so R(x) = N(xi)^T C_e N(xi) + c(xi) with C_e the
  4 x 4 block of the residual compliance K^-1 - Phi Omega^-2 Phi^T on element e's DOFs and c the
  compliance of the element clamped at both nodes (`element_residual`): exact at any x for the
  continuous Timoshenko rail (the exact element reproduces its static response). Only the diagonal
  R(x, x) is available this way (a contact's own compliance; the terms between two contacts are not
  stored).
"""

import numpy as np

from .. import checks
from ..errors import InputError

#: Kinds of rail line a basis may store (``metadata["rail_line"]["kind"]``).
RAIL_LINE_KINDS = ("sine", "beam")


def _positions(x_m):
    x = np.atleast_1d(checks.as_finite_array("x_m", x_m))
    if x.ndim != 1:
        raise InputError(f"x_m: must be a scalar or 1-D positions, got shape {x.shape}")
    return x


def distinct_harmonics(wavenumbers_rad_m, phases_rad):
    """The distinct (k, phi) of harmonic mode shapes, (n_h, 2), and each mode's entry there, (n_modes,): the section
    families share the axial orders (the refined rail: 344 harmonics for 1009 modes)."""
    harmonics, inverse = np.unique(np.column_stack([wavenumbers_rad_m, phases_rad]), axis=0, return_inverse=True)
    return harmonics, inverse.ravel()


def harmonic_values(x_m, harmonics, axial=False):
    """sin(k x + phi) (or cos for ``axial``) of the distinct harmonics (n_h, 2) [k, phi] (`distinct_harmonics`) at
    positions x (n_x,), (n_x, n_h)."""
    phase = _positions(x_m)[:, None] * harmonics[None, :, 0] + harmonics[None, :, 1]
    return np.cos(phase) if axial else np.sin(phase)


def sine_rows(x_m, wavenumbers_rad_m, phases_rad, amplitudes, axial=False, harmonics=None, values=None):
    """Rows of harmonic mode shapes at positions x (exact).

    Parameters
    ----------
    x_m : (n_x,) positions along the rail, m
    wavenumbers_rad_m, phases_rad : (n_modes,) k_m (rad/m) and phi_m (rad)
    amplitudes : (n_modes,) section amplitudes at one section point and direction, m/sqrt(kg), or (n_points, n_modes)
        at several points (the harmonics evaluated once for all)
    axial : the u_x component (cos(k x + phi)) instead of u_y, u_z (sin(k x + phi))
    harmonics : `distinct_harmonics` of the wavenumbers and phases, if the caller keeps them (default: found here)
    values : their `harmonic_values` at x, if the caller has them

    Returns
    -------
    (n_x, n_modes), or (n_points, n_x, n_modes), m/sqrt(kg)

    Each distinct harmonic is evaluated once (`distinct_harmonics`).
    """
    harmonics, inverse = distinct_harmonics(wavenumbers_rad_m, phases_rad) if harmonics is None else harmonics
    values = harmonic_values(x_m, harmonics, axial) if values is None else values
    return np.asarray(amplitudes)[..., None, :] * values[:, inverse]


def sine_residual(x_m, wavenumbers_rad_m, phases_rad, terms_m_N, harmonics=None, values=None):
    """R(x) = sum_j t_j sin^2(k_j x + phi_j), m/N, (n_x,): the residual flexibility of a waveguide rail
    (``harmonics``, ``values`` as `sine_rows`)."""
    rows = sine_rows(x_m, wavenumbers_rad_m, phases_rad, np.ones(len(terms_m_N)), harmonics=harmonics, values=values)
    return rows**2 @ np.asarray(terms_m_N)


def sine_residual_matrix(x_m, wavenumbers_rad_m, phases_rad, terms_m_N):
    """R(x_i, x_j) = sum_j t_j sin(k_j x_i + phi_j) sin(k_j x_j + phi_j), m/N, (n_x, n_x), symmetric."""
    sines = sine_rows(x_m, wavenumbers_rad_m, phases_rad, np.ones(len(terms_m_N)))
    matrix = (sines * np.asarray(terms_m_N)) @ sines.T
    return (matrix + matrix.T) / 2


def locate_elements(x_m, node_x_m, periodic=False):
    """Element and local coordinate of positions on a uniform beam mesh.

    Parameters
    ----------
    x_m : (n_x,) positions, m: in [node_x[0], node_x[-1]], or any value for a periodic rail (wrapped)
    node_x_m : (n_nodes,) equally spaced node positions, m (periodic: x = j h, j = 0..n-1, the last
        element joins node n-1 to node 0 over [L - h, L))
    periodic : ring rail of length n_nodes h

    Returns
    -------
    element : (n_x,) int, element e joins nodes e and (e + 1) mod n_nodes
    xi : (n_x,) local coordinate in [0, 1]
    """
    nodes = np.asarray(node_x_m, dtype=float)
    x = _positions(x_m)
    size = nodes[1] - nodes[0]
    n_elements = nodes.size if periodic else nodes.size - 1
    if periodic:
        x = np.mod(x - nodes[0], n_elements * size)
    else:
        tolerance = 1e-9 * (nodes[-1] - nodes[0])
        if np.any((x < nodes[0] - tolerance) | (x > nodes[-1] + tolerance)):
            raise InputError(f"x_m: positions must lie on the rail [{nodes[0]:g}, {nodes[-1]:g}] m")
        x = x - nodes[0]
    scaled = x / size
    element = np.clip(np.floor(scaled).astype(np.int64), 0, n_elements - 1)
    return element, np.clip(scaled - element, 0.0, 1.0)


def _element_shape_rows(x_m, node_x_m, bending_stiffness_N_m2, shear_stiffness_N, periodic):
    """Element start and end nodes (n_x,), (n_x,), N_w (n_x, 4) and xi (n_x,) at positions x."""
    from .beam import deflection_shape_functions

    nodes = np.asarray(node_x_m, dtype=float)
    element, xi = locate_elements(x_m, nodes, periodic)
    size = nodes[1] - nodes[0]
    phi = 12 * bending_stiffness_N_m2 / (shear_stiffness_N * size**2)
    # a uniform mesh: one element length and shear parameter for all
    n_w = deflection_shape_functions(xi, np.array([size]), np.array([phi]))[0].T
    return element, (element + 1) % nodes.size, n_w, xi


def element_rows(x_m, node_x_m, deflection, rotation, bending_stiffness_N_m2, shear_stiffness_N, periodic=False):
    """Rows of FE beam mode shapes at positions x, from the element shape functions (exact for the FE model).

    Parameters
    ----------
    x_m : (n_x,) positions, m (see `locate_elements`)
    node_x_m : (n_nodes,) uniform node positions, m
    deflection, rotation : (n_nodes, n_modes) nodal w (m/sqrt(kg)) and psi (rad/sqrt(kg)) of each mode
    bending_stiffness_N_m2, shear_stiffness_N : EI (N m^2) and kappa G A (N) of the elements
    periodic : ring rail (see `locate_elements`)

    Returns
    -------
    (n_x, n_modes) w(x), m/sqrt(kg): N_w(xi) . (w_a, psi_a, w_b, psi_b) of the element holding x
    """
    element, following, n_w, _ = _element_shape_rows(x_m, node_x_m, bending_stiffness_N_m2, shear_stiffness_N,
                                                     periodic)
    deflection, rotation = np.asarray(deflection), np.asarray(rotation)
    return (n_w[:, 0, None] * deflection[element] + n_w[:, 1, None] * rotation[element]
            + n_w[:, 2, None] * deflection[following] + n_w[:, 3, None] * rotation[following])


def clamped_element_compliance(xi, element_length_m, bending_stiffness_N_m2, shear_stiffness_N):
    """Deflection per unit force at the load point of a Timoshenko element clamped at both ends (w = psi
    = 0), the load at xi h, m/N, (n_x,): the static field a point load inside an element adds to the
    FE interpolation of the nodal solution (the element's shape functions are the unloaded solutions).

    Exact: the two parts of lengths a = xi h and b = (1 - xi) h as exact static Timoshenko elements,
    condensed to the load point (w, psi). The end blocks of an exact element of length l are
    s_l [[12, -+6 l], [-+6 l, (4 + phi_l) l^2]], s_l = EI / (l^3 (1 + phi_l)), phi_l = 12 EI / (kappa G A l^2)
    (the closed form of `cvts_mbs.modal.beam.timoshenko_element_matrices`' K, Przemieniecki 1968), so
    c = J_psipsi / det J with J = the end block of a plus the start block of b. 0 at xi = 0 and 1;
    Euler-Bernoulli limit a^3 b^3 / (3 EI h^3).
    """
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    inside = (xi > 1e-12) & (xi < 1 - 1e-12)
    compliance = np.zeros(xi.size)
    a, b = xi[inside] * element_length_m, (1 - xi[inside]) * element_length_m
    ei, kga = float(bending_stiffness_N_m2), float(shear_stiffness_N)
    s_a, s_b = (ei / (l**3 * (1 + 12 * ei / (kga * l**2))) for l in (a, b))
    phi_a, phi_b = 12 * ei / (kga * a**2), 12 * ei / (kga * b**2)
    j_ww, j_wpsi = 12 * (s_a + s_b), -6 * (s_a * a - s_b * b)
    j_psipsi = s_a * (4 + phi_a) * a**2 + s_b * (4 + phi_b) * b**2
    compliance[inside] = j_psipsi / (j_ww * j_psipsi - j_wpsi**2)
    return compliance


def element_residual(x_m, node_x_m, blocks_m_N, bending_stiffness_N_m2, shear_stiffness_N, periodic=False):
    """Residual flexibility of an FE beam rail at positions x, m/N, (n_x,):
    R(x) = N_w(xi)^T C_e N_w(xi) + c(xi), exact for the continuous Timoshenko rail.

    ``blocks_m_N`` (n_elements, 4, 4) holds C_e, the residual compliance of the discarded modes on element
    e's DOFs (w_a, psi_a, w_b, psi_b) in m/N, 1/N and rad/(N m); c(xi) is the clamped-element compliance
    (`clamped_element_compliance`), the static field within the element that no FE mode carries. With
    all FE modes retained R = c and rows + R give the exact static compliance of the continuous beam
    (the exact element is exact for nodal loads, and a load inside an element is its consistent nodal
    load plus the clamped-element field). Without c a contact moving through the mesh would see its
    compliance dip between the nodes (by ~9e-12 m/N of the 1.3e-10 m/N residual of a CHN60 rail with
    26 mm elements, near a node) at the element-passing frequency V / h.
    """
    element, _, n_w, xi = _element_shape_rows(x_m, node_x_m, bending_stiffness_N_m2, shear_stiffness_N, periodic)
    nodes = np.asarray(node_x_m, dtype=float)
    local = clamped_element_compliance(xi, nodes[1] - nodes[0], bending_stiffness_N_m2, shear_stiffness_N)
    return np.einsum("xi,xij,xj->x", n_w, np.asarray(blocks_m_N)[element], n_w) + local
