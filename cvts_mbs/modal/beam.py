"""Timoshenko beam models: the planar element, the modal solver, and the beam rail (paper §2.2.2, §3.1).

The element is the exact two-node Timoshenko element ("interdependent interpolation element",
Friedman & Kosmatka, Comput. Struct. 47 (1993) 473): its cubic deflection and quadratic rotation
shape functions solve the static Timoshenko equations, so the stiffness matrix is exact for nodal
loads and the element cannot lock (the shear strain is constant per element and takes the value the
static solution requires, whatever the slenderness). The consistent mass matrix uses the same shape
functions and includes rotary inertia. Natural frequencies converge as h^2 (the constant shear strain
per element), the Euler-Bernoulli limit as h^4 (cubic Hermite).

Per node a planar beam carries the deflection ``w`` (m) and the section rotation ``psi`` (rad), with
``psi`` positive in the sense of the slope ``dw/ds`` along the beam axis ``s``. For the rail
(axis x): vertical plane ``w = u_z``, ``psi = -theta_y``; lateral plane ``w = u_y``,
``psi = theta_z``. Displacements are ``u = Phi q`` (no sign flip; paper Eq. 12 writes ``Z = -Phi q``
with z downward, this package has z upward).
"""

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from .. import checks
from ..errors import InputError, SolverError
from .basis import ModalBasis, input_hash, rail_blocks
from .rails import load_rail
from .waveguide import count_below

#: Gauss-Legendre points on [0, 1]: four integrate the degree-6 products of the cubic shape functions exactly.
_GAUSS_XI, _GAUSS_WEIGHT = (lambda p, w: ((p + 1) / 2, w / 2))(*np.polynomial.legendre.leggauss(4))

#: Shift for shift-invert (rad/s)^2: slightly below 0 so that rigid-body (zero) modes are found and
#: K - sigma M stays regular.
_SHIFT_RAD2_S2 = -(2 * np.pi * 1.0) ** 2

#: A supplied rigid mode's eigenvalue must lie below this fraction of the first elastic one, or below the
#: eigensolver's round-off (`eigenvalue_roundoff`).
_RIGID_TOLERANCE = 1e-8

#: The eigensolver's round-off in omega^2 relative to ||K||_F / ||M||_F (measured 5e-17 for the zero mode of beam
#: rings of 48-192 bays, where it exceeds 1e-8 of the first elastic omega^2 from 96 bays on).
_EIGEN_ROUNDOFF = 1e-14


def eigenvalue_roundoff(stiffness, mass):
    """Absolute round-off level of the eigenvalues omega^2 of ``K phi = omega^2 M phi``, (rad/s)^2: `_EIGEN_ROUNDOFF`
    times ||K||_F / ||M||_F."""
    return _EIGEN_ROUNDOFF * scipy.sparse.linalg.norm(stiffness) / scipy.sparse.linalg.norm(mass)

#: "periodic": a ring rail, the end x = L joined to x = 0 (a closed rail that a vehicle can circle).
END_CONDITIONS = ("fixed", "free", "pinned", "periodic")
PLANES = ("vertical", "lateral")
#: Translation component (0 x, 1 y, 2 z) that the deflection of each bending plane is.
PLANE_DIRECTION = {"vertical": 2, "lateral": 1}
SUPPORTS = ("point", "surface")

#: Cross-section points of paper Fig. 8a, in storage order, with their (y, z) position as a function
#: of the section: head top edge, head top centre (= running surface), mid-height of the web, foot
#: bottom centre, foot bottom edge. Frame of the rail outline files: y = 0 on the symmetry plane,
#: z = 0 at the foot bottom.
SECTION_POINTS = {
    "railhead_edge": lambda s: (s.head_width_m / 2, s.height_m),
    "railhead": lambda s: (0.0, s.height_m),
    "web": lambda s: (0.0, s.height_m / 2),
    "foot": lambda s: (0.0, 0.0),
    "foot_edge": lambda s: (s.foot_width_m / 2, 0.0),
}


# --------------------------------------------------------------------------------------------------
# Planar Timoshenko element and assembly
# --------------------------------------------------------------------------------------------------

def _shape_functions(xi, length, phi):
    """Shape functions of the exact Timoshenko element at ``xi`` in [0, 1].

    Returns ``(N_w, N_psi, dN_w/ds, dN_psi/ds)``, each of shape (n_el, 4, n_xi), for the element DOFs
    ``(w1, psi1, w2, psi2)``; ``phi = 12 EI / (kappa G A l^2)`` is the shear parameter.
    """
    x = xi[None, :]
    ell, ph = length[:, None], phi[:, None]
    n_psi = [6 * (x**2 - x) / ell,
             1 - 4 * x + 3 * x**2 + ph * (1 - x),
             -6 * (x**2 - x) / ell,
             -2 * x + 3 * x**2 + ph * x]
    dn_w = [(-6 * x + 6 * x**2 - ph) / ell,
            1 - 4 * x + 3 * x**2 + ph * (1 - 2 * x) / 2,
            (6 * x - 6 * x**2 + ph) / ell,
            -2 * x + 3 * x**2 + ph * (2 * x - 1) / 2]
    dn_psi = [6 * (2 * x - 1) / ell**2,
              (-4 + 6 * x - ph) / ell,
              -6 * (2 * x - 1) / ell**2,
              (-2 + 6 * x + ph) / ell]
    return (deflection_shape_functions(xi, length, phi),
            *(_scaled_set(f, length, phi, xi) for f in (n_psi, dn_w, dn_psi)))


def deflection_shape_functions(xi, length, phi):
    """Deflection shape functions N_w of the exact Timoshenko element at ``xi`` in [0, 1], (n_el, 4, n_xi):
    w(xi) = N_w . (w1, psi1, w2, psi2) (the first set of `_shape_functions`; alone, for evaluations of the
    field at moving points, `cvts_mbs.modal.rail_line`)."""
    x = xi[None, :]
    ell, ph = length[:, None], phi[:, None]
    n_w = [1 - 3 * x**2 + 2 * x**3 + ph * (1 - x),
           ell * (x - 2 * x**2 + x**3 + ph * (x - x**2) / 2),
           3 * x**2 - 2 * x**3 + ph * x,
           ell * (-x**2 + x**3 + ph * (x**2 - x) / 2)]
    return _scaled_set(n_w, length, phi, xi)


def _scaled_set(functions, length, phi, xi):
    """Four shape-function expressions stacked to (n_el, 4, n_xi) and scaled by 1 / (1 + phi)."""
    shape = (length.size, 4, xi.size)
    return (1.0 / (1.0 + phi))[:, None, None] * np.broadcast_to(np.stack(np.broadcast_arrays(*functions), axis=1),
                                                               shape)


def timoshenko_element_matrices(length_m, bending_stiffness_N_m2, shear_stiffness_N, mass_per_length_kg_m,
                                rotary_inertia_kg_m):
    """Stiffness and consistent mass matrices of exact two-node Timoshenko elements.

    Parameters
    ----------
    length_m, bending_stiffness_N_m2 (EI), shear_stiffness_N (kappa G A), mass_per_length_kg_m (rho A),
    rotary_inertia_kg_m (rho I) : scalars or (n_el,) arrays, SI units

    Returns
    -------
    K, M : (n_el, 4, 4) arrays for the DOFs ``(w1, psi1, w2, psi2)``; N/m, N, N m (K) and kg, kg m,
        kg m^2 (M). ``K = int EI psi'^2 + kappa G A (w' - psi)^2 ds``,
        ``M = int rho A N_w N_w^T + rho I N_psi N_psi^T ds`` (4-point Gauss, exact).
    """
    length, ei, kga, rho_a, rho_i = checks.broadcast(length=length_m, EI=bending_stiffness_N_m2,
                                                     kappa_GA=shear_stiffness_N, rho_A=mass_per_length_kg_m,
                                                     rho_I=rotary_inertia_kg_m)
    phi = 12 * ei / (kga * length**2)
    n_w, n_psi, dn_w, dn_psi = _shape_functions(_GAUSS_XI, length, phi)
    gamma = dn_w - n_psi
    weight = _GAUSS_WEIGHT[None, :] * length[:, None]
    integral = lambda a, b: np.einsum("eiq,ejq,eq->eij", a, b, weight)  # noqa: E731
    stiffness = ei[:, None, None] * integral(dn_psi, dn_psi) + kga[:, None, None] * integral(gamma, gamma)
    mass = rho_a[:, None, None] * integral(n_w, n_w) + rho_i[:, None, None] * integral(n_psi, n_psi)
    return stiffness, mass


def assemble_planar_beam(node_positions_m, bending_stiffness_N_m2, shear_stiffness_N, mass_per_length_kg_m,
                         rotary_inertia_kg_m, lumped_mass_kg=None, lumped_rotary_inertia_kg_m2=None):
    """Assemble K and M of a planar Timoshenko beam with optional lumped masses at the nodes.

    Parameters
    ----------
    node_positions_m : (n_nodes,) increasing positions along the axis, m
    bending_stiffness_N_m2, shear_stiffness_N, mass_per_length_kg_m, rotary_inertia_kg_m :
        scalars or (n_nodes - 1,) per-element values (EI, kappa G A, rho A, rho I)
    lumped_mass_kg, lumped_rotary_inertia_kg_m2 : (n_nodes,) point masses on ``w`` and rotary
        inertias on ``psi``, or None

    Returns
    -------
    K, M : (2 n_nodes, 2 n_nodes) scipy CSR matrices, DOFs ``(w_0, psi_0, w_1, psi_1, ...)``
    """
    positions = np.asarray(node_positions_m, dtype=float)
    n_nodes = positions.size
    k_el, m_el = timoshenko_element_matrices(np.diff(positions), bending_stiffness_N_m2, shear_stiffness_N,
                                             mass_per_length_kg_m, rotary_inertia_kg_m)
    element_dofs = 2 * np.arange(n_nodes - 1)[:, None] + np.arange(4)[None, :]
    rows = np.repeat(element_dofs, 4, axis=1).ravel()
    cols = np.tile(element_dofs, (1, 4)).ravel()
    shape = (2 * n_nodes, 2 * n_nodes)
    stiffness = scipy.sparse.csr_matrix((k_el.ravel(), (rows, cols)), shape=shape)
    mass = scipy.sparse.csr_matrix((m_el.ravel(), (rows, cols)), shape=shape)
    lumped = np.zeros(2 * n_nodes)
    if lumped_mass_kg is not None:
        lumped[0::2] = lumped_mass_kg
    if lumped_rotary_inertia_kg_m2 is not None:
        lumped[1::2] = lumped_rotary_inertia_kg_m2
    return stiffness, (mass + scipy.sparse.diags(lumped)).tocsr()


def rigid_planar_modes(node_positions_m, mass_matrix, centre_m=0.0):
    """Mass-orthonormal rigid-body modes of a free planar beam: translation, then rotation.

    Parameters
    ----------
    node_positions_m : (n_nodes,) positions along the axis, m
    mass_matrix : (2 n_nodes, 2 n_nodes) mass matrix for the DOFs ``(w, psi)`` per node
    centre_m : position of the rotation axis (Gram-Schmidt makes the modes orthogonal anyway)

    Returns
    -------
    (2 n_nodes, 2) array, ``Phi^T M Phi = I``; column 0 ``w = c_0``, column 1 ``w = c_1 (s - s_c)``,
    ``psi = c_1`` after orthogonalisation (so ``1/c_0^2`` is the total mass and ``1/c_1^2`` the
    inertia about the centre of mass).
    """
    positions = np.asarray(node_positions_m, dtype=float)
    translation = np.zeros(2 * positions.size)
    translation[0::2] = 1.0
    rotation = np.zeros_like(translation)
    rotation[0::2] = positions - centre_m
    rotation[1::2] = 1.0
    modes = np.column_stack([translation, rotation])
    for j in range(2):
        for i in range(j):
            modes[:, j] -= (modes[:, i] @ (mass_matrix @ modes[:, j])) * modes[:, i]
        modes[:, j] /= math.sqrt(modes[:, j] @ (mass_matrix @ modes[:, j]))
    return modes


# --------------------------------------------------------------------------------------------------
# Modal solution
# --------------------------------------------------------------------------------------------------

def check_mode_request(n_modes, f_max_hz, n_dof):
    """Validate 'n_modes or f_max_hz' (exactly one) against the free DOFs; return (n_modes, f_max_hz)."""
    if (n_modes is None) == (f_max_hz is None):
        raise InputError(f"n_modes / f_max_hz: give exactly one, got n_modes={n_modes!r}, f_max_hz={f_max_hz!r}")
    if n_modes is not None:
        if isinstance(n_modes, bool) or not float(checks.positive("n_modes", n_modes)).is_integer():
            raise InputError(f"n_modes: must be a positive integer, got {n_modes!r}")
        n_modes = int(n_modes)
        if n_modes > n_dof:
            raise InputError(f"n_modes: must not exceed the model's {n_dof} free DOFs, got {n_modes}")
        return n_modes, None
    return None, float(checks.positive("f_max_hz", f_max_hz))


def _eigen_lowest(stiffness, mass, k, seed=0):
    """Lowest ``k`` eigenpairs of ``K x = lambda M x``; shift-invert Lanczos, dense for large ``k/n``."""
    n = stiffness.shape[0]
    if 2 * k + 1 > n:  # ARPACK needs ncv > k Lanczos vectors (<= n); for such requests dense is cheaper
        return scipy.linalg.eigh(stiffness.toarray(), mass.toarray(), subset_by_index=[0, k - 1])
    start = np.random.default_rng(seed).standard_normal(n)  # random: a symmetric start misses modes
    values, vectors = scipy.sparse.linalg.eigsh(stiffness.tocsc(), k=k, M=mass.tocsc(), sigma=_SHIFT_RAD2_S2,
                                                which="LM", v0=start)
    order = np.argsort(values)
    return values[order], vectors[:, order]


def lowest_modes(stiffness, mass, n_modes=None, f_max_hz=None, rigid_modes=None):
    """Lowest natural modes of ``K phi = omega^2 M phi``, mass-normalised, ascending.

    Parameters
    ----------
    stiffness, mass : (n, n) sparse symmetric matrices (constraints already removed)
    n_modes : number of modes, or
    f_max_hz : all modes with f <= f_max_hz (their number from a Sturm count, `count_below`, then
        one eigen solution)
    rigid_modes : (n, r) mass-orthonormal basis of the null space of K, or None; it replaces the
        eigensolver's (arbitrarily mixed) zero modes so that rigid modes are reproducible, and their
        omega^2 is set to 0 (after checking that the solver found r modes with omega^2 below
        1e-8 of the first elastic one or below the round-off, `eigenvalue_roundoff`, else `SolverError`)

    Returns
    -------
    omega2 : (m,) squared circular frequencies, (rad/s)^2, ascending
    modes : (n, m) array, ``modes^T M modes = I``; each mode's largest entry is positive (rigid
        modes keep the sign given)
    """
    n = stiffness.shape[0]
    n_modes, f_max_hz = check_mode_request(n_modes, f_max_hz, n)
    if n_modes is None:
        n_modes = count_below(stiffness, mass, (2 * np.pi * f_max_hz) ** 2)
    omega2, modes = _eigen_lowest(stiffness, mass, n_modes) if n_modes else (np.zeros(0), np.zeros((n, 0)))
    modes = modes / np.sqrt(np.einsum("ij,ij->j", modes, mass @ modes))
    modes *= np.sign(modes[np.argmax(np.abs(modes), axis=0), np.arange(modes.shape[1])])
    if rigid_modes is not None:
        r = min(rigid_modes.shape[1], modes.shape[1])
        # scale: the first elastic eigenvalue, else an estimate of the largest one
        scale = omega2[r] if omega2.size > r else scipy.sparse.linalg.norm(stiffness) / scipy.sparse.linalg.norm(mass)
        if np.any(np.abs(omega2[:r]) > max(_RIGID_TOLERANCE * scale, eigenvalue_roundoff(stiffness, mass))):
            raise SolverError(f"rigid_modes: the model has fewer than {r} zero modes "
                              f"(lowest omega^2 {omega2[:r].tolist()} vs {scale:.3g})")
        modes[:, :r] = rigid_modes[:, :r]
        omega2[:r] = 0.0
    return omega2, modes


def frequencies_hz(omega2):
    """Natural frequencies in Hz from squared circular frequencies (round-off negatives -> 0)."""
    return np.sqrt(np.maximum(omega2, 0.0)) / (2 * np.pi)


# --------------------------------------------------------------------------------------------------
# Beam rail
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class BeamRailMatrices:
    """Unreduced FE model of a Timoshenko beam rail (both planes in one system).

    Attributes
    ----------
    stiffness, mass : (n_dof, n_dof) scipy CSR matrices over *all* DOFs (constraints not removed)
    node_x_m : (n_nodes,) node positions along the rail, m (periodic: x = 0 .. L - h; the last element
        joins the last node to node 0)
    dofs : plane -> {"displacement": (n_nodes,), "rotation": (n_nodes,)} global DOF indices;
        ``displacement`` is u_z (vertical) or u_y (lateral); ``rotation`` is psi (see module doc)
    free_dofs : (n_free,) sorted global DOF indices left free by the end conditions
    section : the `RailSection` the matrices were built from
    ends : "fixed", "free", "pinned" or "periodic"
    """

    stiffness: scipy.sparse.csr_matrix
    mass: scipy.sparse.csr_matrix
    node_x_m: np.ndarray
    dofs: dict
    free_dofs: np.ndarray
    section: object
    ends: str

    @property
    def element_size_m(self):
        return float(self.node_x_m[1] - self.node_x_m[0])

    @property
    def length_m(self):
        """Rail length L, m (a ring: its circumference)."""
        return float(self.node_x_m[-1] + (self.element_size_m if self.ends == "periodic" else 0.0))

    @property
    def element_nodes(self):
        """(n_elements, 2) start and end node of each element (a ring: the last element ends at node 0)."""
        start = np.arange(self.node_x_m.size if self.ends == "periodic" else self.node_x_m.size - 1)
        return np.column_stack([start, (start + 1) % self.node_x_m.size])


def _plane_section(section, plane):
    """(EI, kappa G A, rho A, rho I) of one bending plane; rho = mass per length / area."""
    second_moment = section.second_moment_vertical_m4 if plane == "vertical" else section.second_moment_lateral_m4
    kappa = section.shear_coefficient_vertical if plane == "vertical" else section.shear_coefficient_lateral
    density = section.mass_per_length_kg_m / section.area_m2
    return (section.youngs_modulus_Pa * second_moment, kappa * section.shear_modulus_Pa * section.area_m2,
            section.mass_per_length_kg_m, density * second_moment)


def _validate_rail_geometry(length_m, element_size_m, ends, planes):
    length = float(checks.positive("length_m", length_m))
    size = float(checks.positive("element_size_m", element_size_m))
    if size > length:
        raise InputError(f"element_size_m: must not exceed length_m ({length:g} m), got {size:g}")
    checks.choice("ends", ends, END_CONDITIONS)
    planes = tuple(planes)
    if not planes or len(set(planes)) != len(planes):
        raise InputError(f"planes: must be distinct names from {', '.join(PLANES)}, got {planes!r}")
    for plane in planes:
        checks.choice("planes", plane, PLANES)
    return length, size, planes


def beam_rail_matrices(profile="chn60", length_m=3.0, ends="fixed", element_size_m=0.03,
                       planes=("vertical", "lateral")):
    """Assemble the Timoshenko beam rail: vertical and/or lateral bending, uniform mesh.

    Parameters
    ----------
    profile : rail name in ``models/rails`` or path of a rail file (see `load_rail`)
    length_m : rail length, m
    ends : "fixed" (clamped: w = psi = 0), "pinned" (w = 0) or "free", both ends alike, or "periodic"
        (a ring: the node at x = L is node 0, so w and psi are continuous around it)
    element_size_m : largest element length, m; the mesh has ``ceil(length / size)`` equal elements
    planes : bending planes to include, subset of ("vertical", "lateral")

    Returns
    -------
    BeamRailMatrices
    """
    length, size, planes = _validate_rail_geometry(length_m, element_size_m, ends, planes)
    section = load_rail(profile)
    n_elements = math.ceil(length / size - 1e-9)
    node_x = np.linspace(0.0, length, n_elements + 1)
    fold = None
    if ends == "periodic":      # node n_elements (x = L) is node 0: K -> T^T K T, T maps its DOFs onto node 0's
        fold = scipy.sparse.csr_matrix((np.ones(2 * node_x.size), (np.arange(2 * node_x.size),
                                        np.r_[np.arange(2 * n_elements), 0, 1])))
        node_x = node_x[:-1]
    n_nodes = node_x.size
    blocks, dofs, free = [], {}, []
    end_nodes = np.array([0, n_nodes - 1])
    constrained = {"fixed": (0, 1), "pinned": (0,), "free": (), "periodic": ()}[ends]
    for index, plane in enumerate(planes):
        stiffness, mass = assemble_planar_beam(np.linspace(0.0, length, n_elements + 1), *_plane_section(section, plane))
        if fold is not None:
            stiffness, mass = ((fold.T @ matrix @ fold).tocsr() for matrix in (stiffness, mass))
        blocks.append((stiffness, mass))
        offset = 2 * n_nodes * index
        dofs[plane] = {"displacement": offset + 2 * np.arange(n_nodes), "rotation": offset + 2 * np.arange(n_nodes) + 1}
        fixed = {offset + 2 * node + local for node in end_nodes for local in constrained}
        free.extend(d for d in range(offset, offset + 2 * n_nodes) if d not in fixed)
    stiffness = scipy.sparse.block_diag([k for k, _ in blocks], format="csr")
    mass = scipy.sparse.block_diag([m for _, m in blocks], format="csr")
    return BeamRailMatrices(stiffness=stiffness, mass=mass, node_x_m=node_x, dofs=dofs,
                            free_dofs=np.array(sorted(free), dtype=np.int64), section=section, ends=ends)


def _pad_node_sets(node_x, pad_positions_m, support, pad_length_m, length, periodic=False):
    """node index arrays per pad: nearest node (point) or all nodes within the pad length (surface).
    On a ring (``periodic``) distances are taken around it, and a pad may straddle x = 0."""
    positions = np.atleast_1d(checks.as_finite_array("pad_positions_m", pad_positions_m))
    if positions.ndim != 1 or np.any(positions < 0) or np.any(positions > length):
        raise InputError(f"pad_positions_m: must lie in [0, {length:g}] m, got {pad_positions_m!r}")
    half = float(checks.positive("pad_length_m", pad_length_m)) / 2
    sets = {}
    for k, x_pad in enumerate(positions):
        distance = node_x - x_pad
        if periodic:
            distance = np.mod(distance + length / 2, length) - length / 2
        if support == "point":
            sets[f"pad_{k}"] = np.array([np.argmin(np.abs(distance))])
            continue
        if not periodic and (x_pad - half < -1e-9 * length or x_pad + half > length * (1 + 1e-9)):
            raise InputError(f"pad_positions_m: pad {k} at {x_pad:g} m extends beyond the rail [0, {length:g}] m")
        nodes = np.flatnonzero(np.abs(distance) <= half + 1e-9 * length)
        if nodes.size == 0:
            raise InputError(f"pad_length_m: pad {k} at {x_pad:g} m covers no node (element size "
                             f"{node_x[1] - node_x[0]:g} m > pad length {2 * half:g} m)")
        sets[f"pad_{k}"] = nodes
    return sets


def running_surface_load(node_x_m, positions_m):
    """Nodal weights of unit vertical loads at ``positions_m``, consistent with `ModalBasis.shapes_along`.

    ``shapes_along`` evaluates a field between the nodes of a line set by the cubic spline (scipy's
    not-a-knot `CubicSpline`) through its nodal values, a linear functional of them: the weights are
    that spline applied to the unit vectors. A load with these weights does work ``w(x)`` on the field
    that ``shapes_along`` reads, so modal rows and loads stay work-conjugate. At a node the load is
    the nodal point load; between nodes it is spread over neighbouring nodes (the spline weights
    decay by ~0.27 per node).

    Parameters
    ----------
    node_x_m : (n_nodes,) increasing node positions of the line, m
    positions_m : (n_c,) load positions within the line, m

    Returns
    -------
    (n_c, n_nodes) array of weights (each row sums to 1)
    """
    from scipy.interpolate import CubicSpline

    nodes = np.asarray(node_x_m, dtype=float)
    weights = CubicSpline(nodes, np.eye(nodes.size), axis=0)(np.asarray(positions_m, dtype=float))
    return np.atleast_2d(weights)


def _vertical_static_setup(model, field):
    """Free DOFs of the vertical plane and a static solver of its K, for the residual computations.

    ``field`` names the input that asked for them (free ends leave K singular: no static solve). A ring
    (periodic) has one zero mode per plane, the rigid translation r: its loads, stripped of the retained
    modes (r among them), are orthogonal to r, and the solver returns K^+ f, the solution with
    r^T M x = 0, from the bordered system [[K, M r], [(M r)^T, 0]] (`_BorderedSolver`).
    """
    if model.ends == "free":
        raise InputError(f"{field}: needs ends 'pinned', 'fixed' or 'periodic' (free ends leave K singular)")
    if "vertical" not in model.dofs:
        raise InputError(f"{field}: needs the vertical plane in planes")
    plane = model.dofs["vertical"]
    free = np.intersect1d(model.free_dofs, np.concatenate(list(plane.values())))
    stiffness = model.stiffness[free][:, free]
    if model.ends != "periodic":
        return free, scipy.sparse.linalg.splu(stiffness.tocsc())
    translation = np.isin(free, plane["displacement"]).astype(float)
    return free, _BorderedSolver(stiffness, model.mass[free][:, free] @ translation)


class _BorderedSolver:
    """x = K^+ f for loads f with r^T f = 0, r spanning the null space of K (``border`` = M r up to scale):
    the bordered system [[K, M r], [(M r)^T, 0]] [x, lambda] = [f, 0] (lambda = 0 for such f)."""

    def __init__(self, stiffness, border):
        column = scipy.sparse.csc_matrix(border[:, None])
        system = scipy.sparse.bmat([[stiffness, column], [column.T, None]], format="csc")
        self._factor = scipy.sparse.linalg.splu(system)

    def solve(self, load):
        load = np.asarray(load, dtype=float)
        padded = np.concatenate([load, np.zeros((1,) + load.shape[1:])], axis=0)
        return self._factor.solve(padded)[:-1]


def _residual_flexibility(model, modes, omega2, positions_m):
    """Static residual flexibility of the vertical plane at running-surface positions (see `beam_rail_basis`).

    ``modes`` (n_dof, m) over all DOFs are mass-normalised with ``modes^T K modes = diag(omega2)``:
    natural modes, or natural modes plus the Ritz vectors of `_pad_residual_vectors`.
    ``R = L^T K^-1 L - L^T Phi diag(omega2)^-1 Phi^T L`` is evaluated as ``f^T K^-1 f`` with
    ``f = (I - K Phi diag(omega2)^-1 Phi^T) L``, the loads without the part the basis carries
    (``(I - P)^T K^-1 (I - P) = K^-1 - Phi Omega^-2 Phi^T`` for ``P = K Phi Omega^-2 Phi^T``; for
    natural modes ``K Phi Omega^-2 = M Phi``): no cancellation of the large static compliance of
    the low modes (~1e6 times R for a 30 m rail). R is the flexibility the basis misses (the static
    flexibility minus its K-orthogonal projection on the basis): symmetric positive semi-definite.

    Returns (positions (n_c,), R (n_c, n_c)), m and m/N.
    """
    setup = _vertical_static_setup(model, "residual_positions_m")
    length = float(model.node_x_m[-1])
    positions = np.atleast_1d(checks.as_finite_array("residual_positions_m", positions_m)).astype(float)
    if positions.ndim != 1 or np.any(positions < 0) or np.any(positions > length):
        raise InputError(f"residual_positions_m: must lie in [0, {length:g}] m, got {positions_m!r}")
    load = np.zeros((model.stiffness.shape[0], positions.size))
    load[model.dofs["vertical"]["displacement"]] = running_surface_load(model.node_x_m, positions).T
    projected, static = _residual_static(model, modes, omega2, load, setup)
    residual = projected.T @ static
    return positions, (residual + residual.T) / 2


def _residual_static(model, modes, omega2, load, setup):
    """The loads without the part the basis carries, f = (I - K Phi Omega^-2 Phi^T) L on the free
    DOFs, and K^-1 f (see `_residual_flexibility`): f^T K^-1 f is the residual compliance of L.

    ``load`` (n_dof, n_l) over all DOFs (held DOFs do no work: their rows are dropped); ``setup`` the
    (free DOFs, LU factors) of `_vertical_static_setup`. Returns two (n_free, n_l) arrays.
    """
    free, factor = setup
    # K Phi Omega^-2 (held rows unused); a rigid mode (omega = 0, K phi = 0) carries M phi, as a natural
    # mode's K phi / omega^2 = M phi
    rigid = omega2 == 0
    carried = model.stiffness @ modes / np.where(rigid, 1.0, omega2)[None, :]
    carried[:, rigid] = model.mass @ modes[:, rigid]
    projected = (load - carried @ (modes.T @ load))[free]
    return projected, factor.solve(projected)


def _residual_element_blocks(model, modes, omega2, batch=256):
    """Residual compliance blocks C_e (n_elements, 4, 4) of the vertical plane on each element's DOFs
    (w_a, psi_a, w_b, psi_b), m/N, 1/N, rad/(N m): the diagonal blocks of K^-1 - Phi Omega^-2 Phi^T
    (held DOFs: zero rows and columns). With the element's consistent load N_w(xi) of a unit vertical
    force at xi, R(x) = N_w^T C_e N_w is the residual flexibility at any x, exact for the FE model
    (`cvts_mbs.modal.rail_line.element_residual`); at a node it is `_residual_flexibility`'s diagonal.
    One static solve per DOF of the plane; the blocks are taken ``batch`` elements at a time.
    """
    plane = model.dofs["vertical"]
    nodal = np.stack([plane["displacement"], plane["rotation"]], axis=1)        # (n_nodes, 2)
    element_dofs = nodal[model.element_nodes].reshape(-1, 4)                    # (n_el, 4)
    load = np.zeros((model.stiffness.shape[0], nodal.size))
    load[nodal.ravel(), np.arange(nodal.size)] = 1.0
    projected, static = _residual_static(model, modes, omega2, load,
                                         _vertical_static_setup(model, "residual_positions_m"))
    column = np.empty(model.stiffness.shape[0], dtype=np.int64)
    column[nodal.ravel()] = np.arange(nodal.size)
    columns = column[element_dofs]
    blocks = np.empty((columns.shape[0], 4, 4))
    for start in range(0, columns.shape[0], batch):
        chosen = columns[start:start + batch]
        blocks[start:start + batch] = np.einsum("fei,fej->eij", projected[:, chosen], static[:, chosen])
    return (blocks + blocks.swapaxes(1, 2)) / 2


def _pad_load_patterns(pad_rows, shares, tolerance):
    """Orthonormal pad-node load patterns that follow the retained modes' pad-coupling blocks.

    Parameters
    ----------
    pad_rows : (n_p, m) retained vertical shapes at the pad nodes
    shares : (n_p,) share of each node in its pad (the pad law acts as k_pad w_i at node i)
    tolerance : singular values below ``tolerance`` times the largest count as zero

    Returns
    -------
    (n_p, n_p) orthogonal array: per block of modes coupled by ``G = pad_rows^T W pad_rows``
    (`rail_blocks`) an orthonormal basis of the range of the pad forces ``W pad_rows[:, block]`` those
    modes exert (for point pads at the bay centres one sampled sine per block), then one of the rest of
    R^n_p (the pad-force directions no retained mode exerts, if any).
    """
    forces = shares[:, None] * pad_rows
    scale = np.linalg.norm(forces, ord=2)
    groups = []
    for block in rail_blocks(pad_rows.T @ forces):
        left, singular, _ = np.linalg.svd(forces[:, block], full_matrices=False)
        if singular.size and singular[0] > tolerance * scale:
            groups.append(left[:, singular > tolerance * scale])
    covered = np.hstack(groups) if groups else np.zeros((pad_rows.shape[0], 0))
    rest = scipy.linalg.null_space(covered.T, rcond=tolerance) if covered.size else np.eye(pad_rows.shape[0])
    return np.hstack([covered, rest])


def _pad_residual_vectors(model, modes, pad_sets, tolerance=1e-8):
    """Residual attachment vectors of the discarded vertical modes for the pad loads, as Ritz "modes".

    For each load pattern ``u`` of `_pad_load_patterns` (pad nodes' vertical forces, DOF loads
    ``F = B u``) the static response of the discarded modes ``x = K^-1 (I - M Phi Phi^T) F`` (the
    loads without their retained-mode content; ``= (K^-1 - Phi Omega^-2 Phi^T) F``), M-orthogonal to
    the retained modes ``Phi``. The vectors are M-orthonormalised and diagonalised by a Ritz step
    (``X^T K X z = lambda X^T M X z``) separately within each group of vectors that ``X^T M X`` or
    ``X^T K X`` couples (connected components; one group per coupling block of the retained modes
    when the pads are periodic): the result is mass-normalised with diagonal K, and each vector's
    pad rows stay within its block's pad-force range, so ``G`` keeps its block structure.

    Parameters
    ----------
    model : `BeamRailMatrices` with pinned, fixed or periodic ends and the vertical plane
    modes : (n_dof, m) retained natural modes over all DOFs, mass-normalised
    pad_sets : pad name -> beam node indices
    tolerance : relative rank tolerance of the load patterns and the Ritz step, and the relative size
        below which an entry of ``X^T M X`` / ``X^T K X`` counts as no coupling

    Returns
    -------
    omega2 : (r,) Rayleigh quotients of the vectors, (rad/s)^2, ascending
    vectors : (n_dof, r), ``vectors^T M vectors = I``, ``vectors^T K vectors = diag(omega2)``,
        M-orthogonal to ``modes``; each vector's largest entry positive
    """
    from scipy.sparse.csgraph import connected_components

    free, factor = _vertical_static_setup(model, "pad_residual")
    if not pad_sets:
        raise InputError("pad_residual: needs pad_positions_m")
    where = np.full(model.stiffness.shape[0], -1)
    where[free] = np.arange(free.size)
    nodes = [np.asarray(pad_sets[name]) for name in pad_sets]
    shares = np.concatenate([np.full(n.size, 1.0 / n.size) for n in nodes])
    pad_dofs = where[model.dofs["vertical"]["displacement"][np.concatenate(nodes)]]
    shares, pad_dofs = shares[pad_dofs >= 0], pad_dofs[pad_dofs >= 0]      # a pad on a held end node: no work
    stiffness, mass = model.stiffness[free][:, free], model.mass[free][:, free]
    retained = modes[free]
    patterns = _pad_load_patterns(retained[pad_dofs], shares, tolerance)
    loads = np.zeros((free.size, patterns.shape[1]))
    np.add.at(loads, pad_dofs, patterns)
    projected = loads - mass @ (retained @ (retained.T @ loads))
    # a pattern that the retained modes carry entirely (all modes of its class kept) has nothing left
    projected = projected[:, np.linalg.norm(projected, axis=0) > tolerance * np.linalg.norm(loads, axis=0)]
    if projected.shape[1] == 0:
        return np.zeros(0), np.zeros((model.stiffness.shape[0], 0))
    static = factor.solve(projected)
    static -= retained @ (retained.T @ (mass @ static))         # round-off of the retained modes
    gram, energy = static.T @ (mass @ static), static.T @ (stiffness @ static)
    scale = np.sqrt(np.outer(np.diag(gram), np.diag(gram)))
    coupled = (np.abs(gram) > tolerance * scale) | (np.abs(energy) > tolerance * np.sqrt(
        np.outer(np.diag(energy), np.diag(energy))))
    _, labels = connected_components(scipy.sparse.csr_matrix(coupled), directed=False)
    omega2, vectors = [], []
    for label in np.unique(labels):
        members = np.flatnonzero(labels == label)
        mu, basis = np.linalg.eigh(gram[np.ix_(members, members)])
        keep = mu > tolerance * mu.max()
        transform = basis[:, keep] / np.sqrt(mu[keep])          # X T is M-orthonormal
        values, rotation = np.linalg.eigh(transform.T @ energy[np.ix_(members, members)] @ transform)
        omega2.append(values)
        vectors.append(static[:, members] @ (transform @ rotation))
    omega2, vectors = np.concatenate(omega2), np.hstack(vectors)
    order = np.argsort(omega2)
    full = np.zeros((model.stiffness.shape[0], order.size))
    full[free] = vectors[:, order]
    full *= np.sign(full[np.argmax(np.abs(full), axis=0), np.arange(order.size)])
    return omega2[order], full


def _ring_pairs_in_phase(omega2, modes, tolerance=1e-8, roundoff=0.0):
    """Rotate each degenerate pair of ring modes (DOFs (w, psi) per node, node 0 at x = 0) to the sine and
    cosine phases: the FE ring is circulant, so a pair spans w = cos(k x_j + phi); the rotation makes the
    first w(0) = 0 (w ~ sin k x) and the second the cosine. Pads placed symmetrically about x = 0 then
    couple the sine and the cosine modes in separate blocks. Pairs: consecutive omega^2 within
    ``tolerance`` (relative) or ``roundoff`` ((rad/s)^2, `eigenvalue_roundoff`: a long ring's lowest pairs
    differ by it). Each mode's largest entry is made positive again."""
    modes = modes.copy()
    j = 0
    while j < omega2.size - 1:
        if omega2[j] > 0 and abs(omega2[j + 1] - omega2[j]) <= max(tolerance * omega2[j], roundoff):
            angle = math.atan2(modes[0, j], modes[0, j + 1])       # cos(a) m_j - sin(a) m_j+1 has w(0) = 0
            first, second = modes[:, j].copy(), modes[:, j + 1].copy()
            modes[:, j] = math.cos(angle) * first - math.sin(angle) * second
            modes[:, j + 1] = math.sin(angle) * first + math.cos(angle) * second
            j += 2
        else:
            j += 1
    return modes * np.sign(modes[np.argmax(np.abs(modes), axis=0), np.arange(modes.shape[1])])


def beam_rail_basis(profile="chn60", length_m=3.0, ends="fixed", element_size_m=0.03, n_modes=None,
                    f_max_hz=None, pad_positions_m=None, support="point", pad_length_m=0.15,
                    planes=("vertical", "lateral"), residual_positions_m=None, pad_residual=False):
    """Modal basis of a Timoshenko beam rail (paper §3.1: the beam model compared with the solid).

    Parameters
    ----------
    profile, length_m, ends, element_size_m, planes : see `beam_rail_matrices`; ``ends="periodic"`` gives the
        modes of a ring rail of circumference ``length_m`` (harmonics k = 2 pi n / L, each n >= 1 a
        degenerate pair, in an arbitrary rotation within the pair; one rigid translation per plane, class
        ``rigid_body``); with pads every L / N the pad coupling G splits into the blocks of the harmonics
        {n, N - n, N + n, ...} (`rail_blocks`)
    n_modes : number of modes (lowest over both planes), or
    f_max_hz : all modes up to this frequency, Hz
    pad_positions_m : (n_pads,) railpad centres along the rail, m, or None (no pad node sets)
    support : "point" (pad set = the nearest node) or "surface" (all nodes within the pad length)
    pad_length_m : railpad length along the rail for surface support, m
    residual_positions_m : (n_c,) positions along the rail, m, or None (nothing computed)
        Where to compute the static residual flexibility of the vertical plane (pinned, fixed or periodic
        ends, vertical plane included):
        ``R = L^T K^-1 L - sum_r phi_r(x_i) phi_r(x_j) / omega_r^2`` (m/N), the static compliance
        of the modes the basis leaves out under vertical unit loads on the running surface, ``L``
        the loads of `running_surface_load` (work-conjugate to ``shapes_along``; nodal point loads
        where x is a node) and ``phi_r(x) = shapes_along("running_surface", x)``. Added to the
        truncated modal receptance it makes the reduced model exact at omega = 0 (static
        correction); it is symmetric positive semi-definite and falls to 0 as modes are added.
        With ``pad_residual`` the sum runs over the enriched basis (natural modes and the pad
        residual vectors; ``omega_r^2`` their diagonal stiffness), so R is what that basis misses.
    pad_residual : bool
        Enrich the basis with the static residual of the discarded vertical modes under the pad
        loads (pinned, fixed or periodic ends, vertical plane, ``pad_positions_m`` given): residual attachment
        vectors ``K^-1 (I - M Phi Phi^T) F`` for the pad-force patterns ``F`` of the retained modes'
        pad-coupling blocks (for point pads at the bay centres of a pinned rail with P pads one
        pattern ``sin(n0 pi (p + 1/2) / P)`` per class of axial orders ``{n0, 2P - n0, 2P + n0, ...}``),
        M-orthonormalised against the retained modes and diagonalised by a Ritz step within each
        block (`_pad_residual_vectors`). They are mass-normalised "modes" with diagonal stiffness,
        pseudo-frequencies above the retained ones, so a modal solver takes them unchanged, and the
        pad coupling ``G = Phi_p^T W Phi_p`` keeps its blocks. The discarded modes' static response
        to the pad forces, left out by truncation, is then in the basis (the contact residual, a
        static correction in series, cannot carry it: the pad forces are unknowns of the coupled
        solve).

    Returns
    -------
    ModalBasis
        Stored nodes: the five cross-section points of Fig. 8a at every beam node, in blocks of
        ``n_nodes`` (order of `SECTION_POINTS`), coordinates (x, y, z) with z = 0 at the foot bottom.
        A beam section is rigid, so all five carry the same translations: u_z from vertical, u_y from
        lateral bending; u_x = 0 (no axial DOF). Node sets: ``running_surface`` (= ``railhead``),
        ``railhead_edge``, ``railhead``, ``web``, ``foot``, ``foot_edge`` (each all beam nodes) and
        ``pad_<k>`` (foot points, k from 0). Mode classes ``vertical_bending``, ``lateral_bending``,
        ``rigid_body`` (free ends: translation and rotation of each plane, from
        `rigid_planar_modes`). With ``residual_positions_m``: ``metadata["residual_flexibility"]``
        = {``node_set``: "running_surface", ``positions_m``: [n_c], ``matrix_m_N``: [[n_c] * n_c],
        ``load``: how L is defined}. With ``pad_residual``: the pad residual vectors follow the
        natural modes (class ``vertical_bending``), ``metadata["pad_residual_vectors"]`` = {``first_mode``:
        their first index, ``n_vectors``, ``note``}. The rail line (`ModalBasis.rows_at`,
        `ModalBasis.residual_at`): ``metadata["rail_line"]`` = {``kind``: "beam", ``length_m``, ``ends``,
        ``points``, ``planes``: {plane: {``bending_stiffness_N_m2``, ``shear_stiffness_N``}}, ``residual``},
        ``arrays["line_rotation_<plane>"]`` (n_nodes, n_modes) the nodal rotations psi, and with
        ``residual_positions_m`` ``arrays["line_residual_element_blocks_m_N"]`` (n_elements, 4, 4)
        (`_residual_element_blocks`).
    """
    checks.choice("support", support, SUPPORTS)
    model = beam_rail_matrices(profile, length_m, ends, element_size_m, planes)
    length = model.length_m
    pad_sets = {} if pad_positions_m is None else _pad_node_sets(model.node_x_m, pad_positions_m, support,
                                                                 pad_length_m, length, ends == "periodic")
    n_modes, f_max_hz = check_mode_request(n_modes, f_max_hz, model.free_dofs.size)
    n_nodes = model.node_x_m.size
    if pad_residual not in (True, False):
        raise InputError(f"pad_residual: must be true or false, got {pad_residual!r}")
    omega2_all, modes_all, classes_all = [], [], []
    for plane in planes:
        free = np.intersect1d(model.free_dofs, np.concatenate(list(model.dofs[plane].values())))
        stiffness, mass = model.stiffness[free][:, free], model.mass[free][:, free]
        # free ends and a ring: all DOFs of the plane are free, in node order (w, psi), as rigid_planar_modes
        # wants; a ring has the translation only
        rigid = None
        if ends in ("free", "periodic"):
            rigid = rigid_planar_modes(model.node_x_m, mass, centre_m=length / 2)[:, :2 if ends == "free" else 1]
        request = None if n_modes is None else min(n_modes, free.size)
        omega2, modes = lowest_modes(stiffness, mass, request, f_max_hz, rigid_modes=rigid)
        if ends == "periodic":
            modes = _ring_pairs_in_phase(omega2, modes, roundoff=eigenvalue_roundoff(stiffness, mass))
        full = np.zeros((model.stiffness.shape[0], omega2.size))
        full[free] = modes
        modes_all.append(full)
        n_rigid = 0 if rigid is None else min(rigid.shape[1], omega2.size)
        omega2_all.append(omega2)
        classes_all += ["rigid_body"] * n_rigid + [f"{plane}_bending"] * (omega2.size - n_rigid)
    order = np.argsort(np.concatenate(omega2_all), kind="stable")[:n_modes]  # n_modes None: all up to f_max
    omega2, modes = np.concatenate(omega2_all)[order], np.concatenate(modes_all, axis=1)[:, order]
    classes = [classes_all[i] for i in order]
    n_natural = omega2.size
    if pad_residual:
        omega2_pad, vectors = _pad_residual_vectors(model, modes, pad_sets)
        omega2, modes = np.concatenate([omega2, omega2_pad]), np.hstack([modes, vectors])
        classes += ["vertical_bending"] * omega2_pad.size
    per_node = np.zeros((n_nodes, 3, omega2.size))
    for plane in planes:
        per_node[:, PLANE_DIRECTION[plane], :] = modes[model.dofs[plane]["displacement"]]
    section = model.section
    points = [(name, *position(section)) for name, position in SECTION_POINTS.items()]
    coordinates = np.concatenate([np.column_stack([model.node_x_m, np.full(n_nodes, y), np.full(n_nodes, z)])
                                  for _, y, z in points])
    node_sets = {name: k * n_nodes + np.arange(n_nodes) for k, (name, _, _) in enumerate(points)}
    node_sets["running_surface"] = node_sets["railhead"]
    foot = list(SECTION_POINTS).index("foot") * n_nodes
    node_sets.update({name: foot + nodes for name, nodes in pad_sets.items()})
    section_summary = {
        "A": section.area_m2, "Iy": section.second_moment_vertical_m4, "Iz": section.second_moment_lateral_m4,
        "E": section.youngs_modulus_Pa, "nu": section.poisson_ratio,
        "rho": section.mass_per_length_kg_m / section.area_m2, "mass_per_length": section.mass_per_length_kg_m,
        "kappa": {"vertical": section.shear_coefficient_vertical, "lateral": section.shear_coefficient_lateral},
        "height": section.height_m, "head_width": section.head_width_m, "foot_width": section.foot_width_m,
    }
    inputs = {"builder": "beam_rail_basis", "profile": str(profile), "section": section_summary,
              "length_m": length, "ends": ends, "element_size_m": model.element_size_m, "planes": list(planes),
              "n_modes": n_modes, "f_max_hz": f_max_hz, "support": support, "pad_length_m": pad_length_m,
              "pad_positions_m": None if pad_positions_m is None else np.atleast_1d(pad_positions_m).tolist(),
              "residual_positions_m": (None if residual_positions_m is None
                                       else np.atleast_1d(residual_positions_m).astype(float).tolist()),
              "pad_residual": bool(pad_residual)}
    metadata = {**inputs, "body": "rail", "model": "beam", "profile": section.name, "source_file": section.source_file,
                "n_elements": n_nodes - 1, "n_dof": int(model.stiffness.shape[0]),
                "n_free_dof": int(model.free_dofs.size),
                "section_units": "SI (m, m^2, m^4, Pa, kg/m^3, kg/m)", "input_hash": input_hash(inputs)}
    if pad_residual:
        metadata["pad_residual_vectors"] = {
            "first_mode": n_natural, "n_vectors": int(omega2.size - n_natural),
            "note": "modes from first_mode on are not natural modes: static residual attachment vectors of the "
                    "discarded vertical modes for the pad-force patterns, M-orthonormal, Ritz-diagonalised per "
                    "pad-coupling block; their frequencies are Rayleigh quotients"}
    metadata["rail_line"] = {"kind": "beam", "length_m": length, "ends": ends, "points": list(SECTION_POINTS),
                             "planes": {plane: dict(zip(("bending_stiffness_N_m2", "shear_stiffness_N"),
                                                        map(float, _plane_section(section, plane)[:2])))
                                        for plane in planes},
                             "residual": residual_positions_m is not None}
    arrays = {f"line_rotation_{plane}": modes[model.dofs[plane]["rotation"]] for plane in planes}
    if residual_positions_m is not None:
        positions, residual = _residual_flexibility(model, modes, omega2, residual_positions_m)
        metadata["residual_flexibility"] = {
            "node_set": "running_surface", "positions_m": positions.tolist(), "matrix_m_N": residual.tolist(),
            "load": "unit vertical loads with the cubic-spline weights of shapes_along over the beam nodes "
                    "(nodal point loads at nodes)"}
        arrays["line_residual_element_blocks_m_N"] = _residual_element_blocks(model, modes, omega2)
    return ModalBasis(frequencies_hz=frequencies_hz(omega2), shapes=np.tile(per_node, (len(points), 1, 1)),
                      coordinates=coordinates, node_sets=node_sets, mode_classes=classes, metadata=metadata,
                      arrays=arrays)

