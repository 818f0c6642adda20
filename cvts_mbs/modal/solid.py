"""Solid (3D continuum) finite-element rail and its modal basis (paper §2.2.2, Eq. 18-25, Fig. 4-5).

The cross-section mesh of `cvts_mbs.modal.profiles` (QUAD_9) is extruded along x into 27-node
hexahedra (triquadratic Lagrange: quadratic elements do not lock in bending; linear 8-node
hexahedra do). One element layer is assembled with scikit-fem (`MeshHex2`, `ElementHex2`, linear
elasticity) and the rail matrices are stacked from it (the rail is prismatic, so every layer is the
same).

Symmetry families. The section is symmetric about y = 0 and the mesh, the ends and the material are
symmetric about the midspan x = L/2 (for an even number of elements), so every mode is symmetric
or antisymmetric about each plane. `solid_rail_basis` solves each family on the y >= 0 half section
(and on the half rail x <= L/2) with the plane conditions that select it, and mirrors the shapes:

    about y = 0:     symmetric: u_y = 0 on the plane      antisymmetric: u_x = u_z = 0
    about x = L/2:   symmetric: u_x = 0 (u_y, u_z even)   antisymmetric: u_y = u_z = 0 (u_x even)

This is exact, the same discrete model restricted to each family (checked against the unsplit
model in the tests), and cuts the work of the eigen solution several times: four quarter problems
for the full rail, two for the half model (``half=True``, the symmetric family about y = 0: the
modes that vertical loads on the centre line excite).

Eigen solution: shift-invert block Lanczos (`block_lanczos`) about a small negative shift, so that
the shifted matrix is positive definite; blocks of right-hand sides make each direct solve several
times cheaper per vector than ARPACK's one at a time (3 m CHN60 rail, 8 mm section, 500 modes:
~2.5 min and ~3 GB on one core; benchmarks/modal_bases.py). The upper triangle of the shifted
matrix is factorised by MKL PARDISO (`pypardiso`) where installed, else by SciPy's SuperLU.

Loads on the running surface: `solid_rail_basis` ``load_patches`` adds patch node sets with the
weights of a uniform pressure and their residual flexibility (static correction for the modes left
out), since a point load on a solid has no converged truncated modal response.

Stored points: a basis keeps its shapes only where forces act or outputs are read. A point between node
layers (pad stations, output positions) or between the head-top nodes (an off-centre contact) takes the
elements' own shape functions (quadratic along x and along the outline edge), so its values are the FE
field there; `track_rail_basis` is the basis of the coupled model (``rail_model = "fe3d"``).

DOF numbering of the unreduced model (`solid_rail_matrices`): node = layer * n_section_nodes +
section_node, with the node layers at x = j * element_size / 2 (j = 0 .. 2 n_elements);
dof = 3 * node + component (x, y, z).
"""

import dataclasses
import time

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from .. import checks
from ..errors import InputError, SolverError
from . import basis as basis_module
from . import profiles
from .classify import classify_modes
from .rails import load_rail

ENDS = ("fixed", "pinned", "free")
SUPPORTS = ("surface", "point", "patch")
#: Shift of the shift-invert eigen solution, as a frequency: sigma = -(2 pi f)^2 keeps K - sigma M
#: positive definite (also for free ends) while the lowest modes stay nearest to it.
SHIFT_HZ = 10.0
#: Modes below this frequency of a free rail are rigid-body modes, Hz.
RIGID_BODY_HZ = 1.0
#: Default upper frequency when neither ``n_modes`` nor ``f_max_hz`` is given, Hz.
DEFAULT_F_MAX_HZ = 6000.0
#: Block size of the Lanczos solver: 32 right-hand sides per direct solve (PARDISO's time per
#: vector falls ~5x from 1 to 32; larger blocks need more vectors to converge).
LANCZOS_BLOCK = 32
#: A Ritz pair (theta, y) of T = (K - sigma M)^-1 M is converged when ||T y - theta y||_M <= this
#: times theta. The eigenvalue error is then ~ residual^2 / gap: ~1e-12 relative for separated
#: modes (measured against ARPACK: 1e-12 to 2e-9, the latter PARDISO's solve round-off), up to the
#: tolerance itself for nearly coincident pairs (measured 2e-7 in frequency near 17 kHz, 500 modes);
#: the shape residual ||K y - w^2 M y|| / ||K y|| is <= ~1e-4 for the highest wanted mode.
LANCZOS_TOLERANCE = 1e-6
#: Block Lanczos repeats the Gram-Schmidt pass when the new block's components along the basis exceed
#: this times its norm (M inner product), keeping the basis orthonormal to ~1e-12.
_REORTHOGONALISE_ABOVE = 1e-12
#: Problems with at most this many free DOFs are solved dense (LAPACK).
DENSE_MAX_DOFS = 1200
#: With ``n_modes`` each symmetry family first gets this times its expected share of the modes.
FAMILY_MARGIN = 1.2
#: Expected share of the modes in the y-antisymmetric families of a full model (lateral bending,
#: torsion, web bending outnumber vertical bending, longitudinal and foot flapping): CHN60, 3 m,
#: measured 0.58 of 500 modes and 0.71 of 100. A family that runs short is solved again.
ANTISYMMETRIC_SHARE = 0.6
#: Component sets held by each end condition.
_END_COMPONENTS = {"fixed": (0, 1, 2), "pinned": (1, 2), "free": ()}
#: Components held on a symmetry plane, and the sign of the mirror image of each component, for
#: the symmetric / antisymmetric family about y = 0 ("y") and about x = L/2 ("x").
_PLANE_HELD = {("y", "symmetric"): (1,), ("y", "antisymmetric"): (0, 2),
               ("x", "symmetric"): (0,), ("x", "antisymmetric"): (1, 2)}
_MIRROR_SIGN = {("y", "symmetric"): (1.0, -1.0, 1.0), ("y", "antisymmetric"): (-1.0, 1.0, -1.0),
                ("x", "symmetric"): (-1.0, 1.0, 1.0), ("x", "antisymmetric"): (1.0, -1.0, -1.0)}


@dataclasses.dataclass
class SolidRailMatrices:
    """Unreduced solid rail model.

    Attributes
    ----------
    stiffness, mass : (n_dof, n_dof) csr_matrix, all DOFs (constraints not applied), N/m and kg
    nodes : (n_nodes, 3) node coordinates (x, y, z), m
    free_dofs : (n_free,) indices of the unconstrained DOFs (end conditions, symmetry plane)
    section : `profiles.SectionMesh` extruded along x
    n_layers : number of node layers (2 n_elements + 1)
    layer_x_m : (n_layers,) x of the node layers, m
    density_kg_m3 : density used (scaled to the rail file's mass per length), kg/m^3
    youngs_modulus_Pa, poisson_ratio : material
    """

    stiffness: sp.csr_matrix
    mass: sp.csr_matrix
    nodes: np.ndarray
    free_dofs: np.ndarray
    section: profiles.SectionMesh
    n_layers: int
    layer_x_m: np.ndarray
    density_kg_m3: float
    youngs_modulus_Pa: float
    poisson_ratio: float

    @property
    def n_dof(self):
        return self.stiffness.shape[0]

    def node_index(self, layer, section_node):
        """Global node index of ``section_node`` in node layer ``layer`` (arrays broadcast)."""
        return np.asarray(layer) * self.section.n_nodes + np.asarray(section_node)


def _hex27_connectivity(section):
    """(27, n_elements) nodes of one extruded element layer (3 node layers) in ElementHex2 order."""
    reference = _meshhex2_reference()
    quad = {tuple(rs): k for k, rs in enumerate(profiles.QUAD9_REFERENCE.astype(int))}
    rows = []
    for a, b, c in reference.T:                   # (xi_x, xi_r, xi_s) in {0, 1/2, 1}
        local = quad[(int(round(2 * b - 1)), int(round(2 * c - 1)))]
        rows.append(int(round(2 * a)) * section.n_nodes + section.elements[:, local])
    return np.array(rows)


def _meshhex2_reference():
    """(3, 27) reference coordinates in [0, 1]^3 of the ElementHex2 nodes, in the order in which
    `MeshHex2` expects the rows of its connectivity (the element's DOF order)."""
    from skfem import ElementHex2

    return ElementHex2.doflocs.T


def _slab_mesh(section, element_length_m, n_elements):
    """scikit-fem `MeshHex2` of ``n_elements`` extruded layers and its node coordinates (n, 3)."""
    from skfem import MeshHex2

    n_sec, n_layers = section.n_nodes, 2 * n_elements + 1
    x = np.repeat(np.arange(n_layers) * element_length_m / 2, n_sec)
    nodes = np.column_stack([x, np.tile(section.nodes, (n_layers, 1))])
    layer_t = _hex27_connectivity(section)
    t = np.hstack([layer_t + 2 * e * n_sec for e in range(n_elements)])
    return MeshHex2(nodes.T.copy(), t), nodes


def _to_node_order(mesh, nodes):
    """Permutation taking scikit-fem's scalar DOF numbering (``mesh.doflocs``) to the node order."""
    from scipy.spatial import cKDTree

    distance, mine = cKDTree(nodes).query(mesh.doflocs.T)
    if distance.max() > 1e-12 * max(1.0, np.abs(nodes).max()):
        raise SolverError("solid rail: scikit-fem DOF locations do not match the mesh nodes")
    return sp.csr_matrix((np.ones(mine.size), (mine, np.arange(mine.size))), shape=(mine.size,) * 2)


def assemble_slab(section, element_length_m, n_elements, youngs_modulus_Pa, poisson_ratio, density_kg_m3):
    """Stiffness and mass of a prismatic slab of ``n_elements`` hex27 layers, assembled by scikit-fem.

    Isotropic linear elasticity, K^(ab)_ij = int lambda d_a phi_i d_b phi_j
    + mu (delta_ab grad phi_i . grad phi_j + d_b phi_i d_a phi_j) dV, from the six scalar matrices
    G_ab = int d_a phi_i d_b phi_j dV (scikit-fem, scalar ElementHex2, full 3x3x3 Gauss integration);
    this is the same matrix as ``skfem.models.elasticity.linear_elasticity`` on the vector element
    (checked in the tests) at a tenth of the cost. Consistent mass M^(ab) = delta_ab int rho phi_i phi_j.

    Returns
    -------
    K, M : csr_matrix, (3 n, 3 n) with n = (2 n_elements + 1) * section.n_nodes, in this module's
        DOF numbering (dof = 3 node + component)
    """
    from skfem import Basis, BilinearForm, ElementHex2, asm
    from skfem.models.elasticity import lame_parameters

    mesh, nodes = _slab_mesh(section, element_length_m, n_elements)
    scalar = Basis(mesh, ElementHex2())
    perm = _to_node_order(mesh, nodes)
    lam, mu = lame_parameters(youngs_modulus_Pa, poisson_ratio)

    def gradient_product(a, b):
        form = BilinearForm(lambda u, v, w: v.grad[a] * u.grad[b])     # row i: test v, column j: u
        return perm @ asm(form, scalar) @ perm.T

    g = {(a, b): gradient_product(a, b) for a in range(3) for b in range(a, 3)}
    g.update({(b, a): g[a, b].T for a, b in list(g) if a != b})
    laplace = g[0, 0] + g[1, 1] + g[2, 2]
    unit = lambda a, b: sp.csr_matrix(([1.0], ([a], [b])), shape=(3, 3))      # noqa: E731
    stiffness = sum(sp.kron(lam * g[a, b] + mu * (g[b, a] + (laplace if a == b else 0)), unit(a, b))
                    for a in range(3) for b in range(3))
    mass_scalar = perm @ asm(BilinearForm(lambda u, v, w: density_kg_m3 * u * v), scalar) @ perm.T
    mass = sp.kron(mass_scalar, sp.identity(3))
    return sp.csr_matrix(stiffness), sp.csr_matrix(mass)


def _stack_layers(layer_matrix, n_section_dofs, n_elements, kept=None, upper=False):
    """Rail matrix from one element layer's matrix (3 node layers) repeated ``n_elements`` times.

    The layer matrix is split into 3 x 3 node-layer blocks B_pq; node layers J, J' of the rail couple
    through the sum of B_(J - 2e, J' - 2e) over the elements e that hold both.

    Parameters
    ----------
    layer_matrix : (3 n, 3 n) sparse, n = ``n_section_dofs``
    n_section_dofs : DOFs per node layer
    n_elements : element layers along the rail
    kept : (first, interior, last) index arrays, optional
        DOFs of a node layer kept in the result, for the first node layer, the interior ones and the
        last (constraints removed while stacking); None keeps all.
    upper : bool
        Return only the upper triangle (of a symmetric layer matrix).

    Returns
    -------
    csr_matrix, rows and columns node layer by node layer (each in ``kept`` order)
    """
    n = n_section_dofs
    n_layers = 2 * n_elements + 1
    kept = (np.arange(n),) * 3 if kept is None else kept
    kind = lambda layer: 0 if layer == 0 else (2 if layer == n_layers - 1 else 1)      # noqa: E731
    blocks = {}

    def block(terms, row, col):
        key = (terms, kind(row), kind(col))
        if key not in blocks:
            total = sum(layer_matrix[p * n:(p + 1) * n, q * n:(q + 1) * n] for p, q in terms)
            restricted = sp.csr_matrix(total)[kept[kind(row)]][:, kept[kind(col)]]
            blocks[key] = sp.triu(restricted, format="csr") if upper and row == col else restricted
        return blocks[key]

    grid = [[None] * n_layers for _ in range(n_layers)]
    for row in range(n_layers):
        for col in range(row if upper else max(0, row - 2), min(n_layers, row + 3)):
            terms = tuple((row - 2 * e, col - 2 * e) for e in (row // 2 - 1, row // 2)
                          if 0 <= e < n_elements and row - 2 * e <= 2 and 0 <= col - 2 * e <= 2)
            if terms:
                grid[row][col] = block(terms, row, col)
    return sp.bmat(grid, format="csr")


def _check_inputs(length_m, element_size_m, section_size_m, ends, half):
    length_m = float(checks.positive("length_m", length_m))
    element_size_m = float(checks.positive("element_size_m", element_size_m))
    checks.positive("section_size_m", section_size_m)
    if element_size_m > length_m:
        raise InputError(f"element_size_m: must not exceed length_m {length_m:g} m, got {element_size_m:g}")
    checks.choice("ends", ends, ENDS)
    if not isinstance(half, bool):
        raise InputError(f"half: must be True or False, got {half!r}")
    return length_m, element_size_m


def _material(profile, rail, section):
    """(rail data, density scaled so that the mesh area times it is the mass per length)."""
    rail_data = load_rail(profile if rail is None else rail)
    return rail_data, rail_data.mass_per_length_kg_m / section.properties().area_m2


def solid_rail_matrices(profile="chn60", length_m=3.0, ends="fixed", element_size_m=0.03,
                        section_size_m=0.008, half=False, rail=None):
    """Assemble the unreduced solid rail model (no modal reduction, no symmetry split).

    Parameters
    ----------
    profile : str or path
        Cross-section outline (`profiles.rail_outline`).
    length_m : float
        Rail length, m.
    ends : {"fixed", "pinned", "free"}
        End faces x = 0, L: fixed (all DOFs held, as the paper), pinned (shear diaphragm: u_y, u_z
        held, u_x free; the waveguide model is exact for it), or free.
    element_size_m : float
        Target element length along the rail, m (rounded so that the elements fit the length).
    section_size_m : float
        Target element size of the cross-section mesh, m.
    half : bool
        Model only y >= 0 with u_y = 0 on the symmetry plane (the y-symmetric mode family, the one
        that vertical loads on the centre line excite).
    rail : str or path, optional
        Rail file for material and mass per length (`rails.load_rail`); default: the profile name.

    Returns
    -------
    SolidRailMatrices
    """
    length_m, element_size_m = _check_inputs(length_m, element_size_m, section_size_m, ends, half)
    section = profiles.section_mesh(profile, section_size_m, half=half)
    rail_data, density = _material(profile, rail, section)
    n_elements = max(1, int(round(length_m / element_size_m)))
    dx = length_m / n_elements
    layer_k, layer_m = assemble_slab(section, dx, 1, rail_data.youngs_modulus_Pa, rail_data.poisson_ratio, density)
    n_sec_dof = 3 * section.n_nodes
    stiffness = _stack_layers(layer_k, n_sec_dof, n_elements)
    mass = _stack_layers(layer_m, n_sec_dof, n_elements)
    n_layers = 2 * n_elements + 1
    layer_x = np.arange(n_layers) * dx / 2
    nodes = np.column_stack([np.repeat(layer_x, section.n_nodes), np.tile(section.nodes, (n_layers, 1))])
    held = np.zeros((n_layers, section.n_nodes, 3), dtype=bool)
    held[np.ix_([0, n_layers - 1], np.arange(section.n_nodes), _END_COMPONENTS[ends])] = True
    if half:
        held[:, section.node_sets["symmetry"], 1] = True
    return SolidRailMatrices(stiffness=stiffness, mass=mass, nodes=nodes,
                             free_dofs=np.flatnonzero(~held.ravel()), section=section, n_layers=n_layers,
                             layer_x_m=layer_x, density_kg_m3=density,
                             youngs_modulus_Pa=rail_data.youngs_modulus_Pa,
                             poisson_ratio=rail_data.poisson_ratio)


class _PardisoFactor:
    """Cholesky-type factorisation of a symmetric positive definite matrix, given by its upper
    triangle, by MKL PARDISO (mtype 2).

    Uses pypardiso's loaded MKL routine and its state arrays; the solve phase is called directly
    with the index arrays prepared once (pypardiso's own ``solve`` re-hashes and re-copies the matrix
    on every call, which dominates for many right-hand sides).
    """

    def __init__(self, upper):
        import ctypes

        import pypardiso

        self._ctypes = ctypes
        upper = sp.csr_matrix(upper)
        upper.sort_indices()
        self._upper = upper
        self._solver = pypardiso.PyPardisoSolver(mtype=2)
        # own settings (0-based iparm): METIS ordering, no iterative refinement (the default's two
        # refinement steps make each solve ~5x slower)
        for index, value in ((0, 1), (1, 2), (7, 0), (9, 8), (17, -1)):
            self._solver.iparm[index] = value
        self._ia = (upper.indptr + 1).astype(np.int32)
        self._ja = (upper.indices + 1).astype(np.int32)
        self._call(12, np.zeros((upper.shape[0], 1)))

    def _call(self, phase, rhs):
        ctypes, s = self._ctypes, self._solver
        rhs = np.asfortranarray(rhs, dtype=float)
        out = np.zeros_like(rhs)
        error = ctypes.c_int32(0)
        int_p, dbl_p = ctypes.POINTER(ctypes.c_int32), ctypes.POINTER(ctypes.c_double)
        s._mkl_pardiso(s.pt.ctypes.data_as(ctypes.POINTER(s._pt_type[0])), ctypes.byref(ctypes.c_int32(1)),
                       ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(2)),
                       ctypes.byref(ctypes.c_int32(phase)), ctypes.byref(ctypes.c_int32(self._upper.shape[0])),
                       self._upper.data.ctypes.data_as(dbl_p), self._ia.ctypes.data_as(int_p),
                       self._ja.ctypes.data_as(int_p), s.perm.ctypes.data_as(int_p),
                       ctypes.byref(ctypes.c_int32(rhs.shape[1])), s.iparm.ctypes.data_as(int_p),
                       ctypes.byref(ctypes.c_int32(0)), rhs.ctypes.data_as(dbl_p), out.ctypes.data_as(dbl_p),
                       ctypes.byref(error))
        if error.value != 0:
            raise SolverError(f"PARDISO failed in phase {phase} with error {error.value}")
        return out

    def solve(self, rhs):
        rhs = np.asarray(rhs, dtype=float)
        return self._call(33, rhs.reshape(rhs.shape[0], -1)).reshape(rhs.shape)

    def release(self):
        self._call(-1, np.zeros((self._upper.shape[0], 1)))


class _SuperLUFactor:
    """SciPy SuperLU factorisation of a symmetric matrix given by its upper triangle (the fallback
    when pypardiso is not installed)."""

    def __init__(self, upper):
        from scipy.sparse.linalg import splu

        self._lu = splu(sp.csc_matrix(_symmetric(upper)), permc_spec="MMD_AT_PLUS_A")

    def solve(self, rhs):
        return self._lu.solve(np.asarray(rhs, dtype=float))

    def release(self):
        self._lu = None


def _symmetric(upper):
    """The symmetric matrix whose upper triangle is ``upper`` (sparse)."""
    return (upper + sp.triu(upper, k=1).T).tocsr()


def factorise(upper, method="auto"):
    """Factorisation of a symmetric positive definite matrix given by its upper triangle (csr).

    Returns an object with ``solve(rhs)`` (rhs (n,) or (n, b)) and ``release()``: PARDISO
    ("pardiso"), SuperLU ("superlu") or, for "auto", PARDISO where pypardiso imports."""
    checks.choice("factorisation", method, ("auto", "pardiso", "superlu"))
    if method == "auto":
        try:
            import pypardiso  # noqa: F401
            method = "pardiso"
        except ImportError:
            method = "superlu"
    return _PardisoFactor(upper) if method == "pardiso" else _SuperLUFactor(upper)


def _mass_orthonormal(block, mass, mass_block=None):
    """Q, R with block = Q R, Q^T M Q = I (Cholesky QR, twice for round-off), and M Q.

    ``mass_block``: M block if already known (saves one product with M)."""
    factor = np.eye(block.shape[1])
    for sweep in range(2):
        if sweep or mass_block is None:
            mass_block = mass @ block
        gram = block.T @ mass_block
        try:
            upper = scipy.linalg.cholesky((gram + gram.T) / 2)
        except np.linalg.LinAlgError:
            raise SolverError("block Lanczos: the Krylov space stopped growing (breakdown)") from None
        inverse = scipy.linalg.solve_triangular(upper, np.eye(upper.shape[0]))
        block, mass_block = block @ inverse, mass_block @ inverse
        factor = upper @ factor
    return block, factor, mass_block


class _KrylovBasis:
    """Columns of a growing M-orthonormal basis, stored in chunks of ``chunk`` columns (no copies as it
    grows); blocks are appended whole (their width divides ``chunk``)."""

    def __init__(self, n, chunk):
        self._n, self._chunk, self._chunks, self.size = n, chunk, [], 0

    def append(self, block):
        offset = self.size % self._chunk
        if offset == 0:
            self._chunks.append(np.empty((self._n, self._chunk)))
        self._chunks[-1][:, offset:offset + block.shape[1]] = block
        self.size += block.shape[1]

    def _filled(self):
        for index, chunk in enumerate(self._chunks):
            yield chunk[:, :min(self._chunk, self.size - index * self._chunk)]

    def coefficients(self, mass_vectors):
        """Q^T (M X) for X given as M X, (size, b)."""
        return np.vstack([chunk.T @ mass_vectors for chunk in self._filled()])

    def combine(self, coefficients):
        """Q C, (n, c)."""
        out = np.zeros((self._n, coefficients.shape[1]))
        start = 0
        for chunk in self._filled():
            out += chunk @ coefficients[start:start + chunk.shape[1]]
            start += chunk.shape[1]
        return out


def block_lanczos(operator, mass, n_wanted=None, theta_min=None, block_size=LANCZOS_BLOCK,
                  tolerance=None, seed=0):
    """Largest eigenvalues of T = A^-1 M, self-adjoint in the M inner product (block Lanczos).

    For the shift-invert problem A = K - sigma M: T phi = theta phi with theta = 1 / (omega^2 - sigma),
    so the largest theta are the lowest modes. Block Lanczos in the M inner product with full
    reorthogonalisation (classical Gram-Schmidt, repeated where needed): the Krylov blocks Q_j give the block
    tridiagonal projection Q^T M T Q, whose eigenpairs (Ritz pairs) converge to the largest theta
    first. The residual of a Ritz pair is ||B_j s_last||_2 (= ||T y - theta y||_M), B_j the next
    block's factor and s_last the last block of the Ritz vector's coefficients; iteration stops when
    all wanted Ritz pairs, the largest first and none skipped, have residual <= ``tolerance`` theta.

    Parameters
    ----------
    operator : callable, (n, b) array -> (n, b) array, X -> A^-1 X
    mass : (n, n) sparse, M
    n_wanted : int, optional
        Number of eigenpairs (at most, if ``theta_min`` is given too).
    theta_min : float, optional
        All eigenpairs with theta >= theta_min; the largest Ritz value below must converge too
        (so that none above it is still missing).
    block_size : int, vectors per block
    tolerance : float, relative residual of a converged Ritz pair, or None for `LANCZOS_TOLERANCE` (read at
        the call)
    seed : int, seed of the random start block

    Returns
    -------
    theta : (k,) descending
    vectors : (n, k) M-orthonormal
    """
    if n_wanted is None and theta_min is None:
        raise InputError("n_wanted / theta_min: give at least one")
    tolerance = LANCZOS_TOLERANCE if tolerance is None else tolerance
    n = mass.shape[0]
    b = max(1, min(block_size, n // 4))
    basis = _KrylovBasis(n, 8 * b)
    diagonal_blocks, off_diagonal_blocks = [], []
    block, _, mass_block = _mass_orthonormal(np.random.default_rng(seed).standard_normal((n, b)), mass)
    n_above = np.inf if theta_min is None else 0
    while True:
        if basis.size + 2 * b > n:
            raise SolverError(f"block Lanczos: no convergence within the space of {n} DOFs")
        basis.append(block)
        residual = operator(mass_block)
        coefficients = basis.coefficients(mass @ residual)
        residual -= basis.combine(coefficients)
        mass_residual = mass @ residual
        correction = basis.coefficients(mass_residual)
        norms = np.sqrt(np.einsum("ij,ij->j", residual, mass_residual))
        if np.abs(correction).max() > _REORTHOGONALISE_ABOVE * norms.min():      # second Gram-Schmidt pass
            residual -= basis.combine(correction)
            mass_residual = mass @ residual
            coefficients += correction
        diagonal = coefficients[-b:]
        diagonal_blocks.append((diagonal + diagonal.T) / 2)
        block, off_diagonal, mass_block = _mass_orthonormal(residual, mass, mass_residual)
        off_diagonal_blocks.append(off_diagonal)
        if basis.size < 2 * min(n_wanted or np.inf, n_above + 1):   # Ritz pairs converge from ~2k vectors on
            continue
        projection = scipy.linalg.block_diag(*diagonal_blocks)
        for j, beta in enumerate(off_diagonal_blocks[:-1]):
            projection[(j + 1) * b:(j + 2) * b, j * b:(j + 1) * b] = beta
            projection[j * b:(j + 1) * b, (j + 1) * b:(j + 2) * b] = beta.T
        theta, ritz = scipy.linalg.eigh(projection)
        theta, ritz = theta[::-1], ritz[:, ::-1]
        converged = np.linalg.norm(off_diagonal @ ritz[-b:], axis=0) <= tolerance * np.abs(theta)
        n_converged = converged.size if converged.all() else int(np.argmin(converged))
        n_above = np.inf if theta_min is None else int(np.count_nonzero(theta >= theta_min))
        if n_wanted is not None and n_wanted <= n_above:
            n_keep, n_needed = n_wanted, n_wanted
        else:
            n_keep, n_needed = n_above, n_above + 1
        if n_converged >= n_needed:
            return theta[:n_keep], basis.combine(ritz[:, :n_keep])


def _shifted_modes(shifted, mass, sigma, n_modes=None, f_max_hz=None, factorisation="auto", loads=None):
    """Lowest modes of K phi = omega^2 M phi given the upper triangle of the shifted matrix
    A = K - sigma M (positive definite) and M.

    Returns frequencies (k,) ascending, Hz, mass-normalised shapes (n, k) and A^-1 ``loads`` ((n, p)
    or None); dense LAPACK up to `DENSE_MAX_DOFS` free DOFs, else `block_lanczos` on a
    factorisation of A.
    """
    n = shifted.shape[0]
    if n_modes is not None and n_modes >= n:
        raise InputError(f"n_modes: must be below the number of free DOFs {n}, got {n_modes}")
    eigenvalue_max = None if f_max_hz is None else (2 * np.pi * f_max_hz) ** 2
    if n <= DENSE_MAX_DOFS:
        dense_mass = mass.toarray()
        subset = dict(subset_by_index=(0, n_modes - 1)) if f_max_hz is None else dict(
            subset_by_value=(-np.inf, eigenvalue_max))
        dense_shifted = _symmetric(shifted).toarray()
        values, vectors = scipy.linalg.eigh(dense_shifted + sigma * dense_mass, dense_mass, **subset)
        values, vectors = values[:n_modes], vectors[:, :n_modes]
        static = None if loads is None else scipy.linalg.solve(dense_shifted, loads, assume_a="pos")
    else:
        factor = factorise(shifted.tocsr(), factorisation)
        try:
            theta_min = None if f_max_hz is None else 1.0 / (eigenvalue_max - sigma)
            theta, vectors = block_lanczos(factor.solve, mass, n_modes, theta_min)
            static = None if loads is None else factor.solve(loads)
        finally:
            factor.release()
        if n_modes is not None and f_max_hz is not None:
            theta, vectors = theta[:n_modes], vectors[:, :n_modes]
        values = sigma + 1.0 / theta
    frequencies = np.sqrt(np.clip(values, 0.0, None)) / (2 * np.pi)
    order = np.argsort(frequencies, kind="stable")
    return frequencies[order], vectors[:, order], static


def static_correction(loads, static, shapes, frequencies_hz):
    """Residual flexibility of the modes left out under unit loads F (static correction), (p,), m/N.

    F^T A^-1 F - sum_r (F^T phi_r)^2 / (omega_r^2 - sigma) over the kept modes, A = K - sigma M the shifted
    matrix of `_shifted_modes` (sigma = -(2 pi `SHIFT_HZ`)^2): the compliance of all modes at the shift less the
    kept ones' (|sigma| << omega_r^2 for the modes left out: static to ~1e-6).

    Parameters
    ----------
    loads : (n, p) load vectors F on the free DOFs (unit total force each), N
    static : (n, p) A^-1 F, m
    shapes : (n, k) mass-normalised kept modes on the same DOFs, m/sqrt(kg)
    frequencies_hz : (k,) their frequencies, Hz
    """
    sigma = -(2 * np.pi * SHIFT_HZ) ** 2
    participation = loads.T @ shapes
    omega2 = (2 * np.pi * np.asarray(frequencies_hz)) ** 2
    return np.einsum("ip,ip->p", loads, static) - (participation ** 2 / (omega2 - sigma)).sum(1)


def solve_modes(stiffness, mass, n_modes=None, f_max_hz=None, factorisation="auto", loads=None):
    """Lowest natural modes of K phi = omega^2 M phi (shift-invert block Lanczos, `block_lanczos`).

    Parameters
    ----------
    stiffness, mass : (n, n) sparse, constraints applied (K positive semi-definite, M definite)
    n_modes : int, optional
        Number of modes; with ``f_max_hz`` too, at most this many.
    f_max_hz : float, optional
        Keep the modes up to this frequency, Hz.
    factorisation : {"auto", "pardiso", "superlu"}
    loads : (n, p) load vectors F, optional

    Returns
    -------
    frequencies_hz : (k,) ascending, Hz
    shapes : (n, k) mass-normalised, phi^T M phi = I
    static : (n, p) A^-1 F, A = K - sigma M the shifted matrix (`static_correction`); only with ``loads``
    """
    if n_modes is None and f_max_hz is None:
        raise InputError("n_modes / f_max_hz: give at least one")
    sigma = -(2 * np.pi * SHIFT_HZ) ** 2
    solution = _shifted_modes(sp.triu(stiffness - sigma * mass, format="csr"), sp.csr_matrix(mass), sigma, n_modes,
                              f_max_hz, factorisation, loads)
    return solution if loads is not None else solution[:2]


@dataclasses.dataclass(frozen=True)
class _Family:
    """A symmetry family: parity about y = 0 and about x = L/2 (None: the rail is not split)."""

    y: str
    x: str | None

    def label(self):
        return f"y {self.y}" + ("" if self.x is None else f", x {self.x}")


def _family_problem(layer_shifted, layer_mass, section, n_elements, ends, family):
    """Upper triangle of the shifted matrix A = K - sigma M, and M, on the free DOFs of one family's
    sub-model.

    The sub-model is the half section (y >= 0) over ``n_elements`` element layers: the whole rail,
    or x <= L/2 when ``family.x`` is set. Returns A, M (csr, free DOFs) and the free DOFs' indices
    in the sub-model's unreduced numbering (layer-major, dof = 3 node + component).
    """
    n_sec = section.n_nodes
    plane = section.node_sets["symmetry"]

    def kept(held_components):
        held = np.zeros((n_sec, 3), dtype=bool)
        held[:, list(held_components)] = True
        held[np.ix_(plane, _PLANE_HELD["y", family.y])] = True
        return np.flatnonzero(~held.ravel())

    far_end = _END_COMPONENTS[ends] if family.x is None else _PLANE_HELD["x", family.x]
    kept_sets = (kept(_END_COMPONENTS[ends]), kept(()), kept(far_end))
    n_layers = 2 * n_elements + 1
    kinds = np.minimum(np.arange(n_layers), 1)
    kinds[-1] = 2
    free = np.concatenate([3 * n_sec * layer + kept_sets[kind] for layer, kind in enumerate(kinds)])
    return (_stack_layers(layer_shifted, 3 * n_sec, n_elements, kept_sets, upper=True),
            _stack_layers(layer_mass, 3 * n_sec, n_elements, kept_sets), free)


def _solve_families(build, families, n_modes, f_max_hz, factorisation, loads=None):
    """Modes of each family; with ``n_modes``, enough of each that the union's lowest n_modes are complete.

    ``build(family)`` gives (upper triangle of A, M, free DOFs); ``loads(family, free)`` gives load
    vectors (n_free, p) to solve A x = F for, or None. With ``n_modes``, each family first gets
    `FAMILY_MARGIN` times its expected share (`ANTISYMMETRIC_SHARE` to the y-antisymmetric families
    of a full model, the rest to the symmetric ones, split evenly about x = L/2); the union is
    complete up to the lowest top frequency of the families cut by their count, and a family that
    limits it is solved again with 1.5 times as many modes until the complete part holds n_modes.
    Returns {family: (frequencies, vectors, free, seconds, F, A^-1 F)}.
    """
    sigma = -(2 * np.pi * SHIFT_HZ) ** 2
    both = len({f.y for f in families}) == 2
    share = {"symmetric": 1.0 - ANTISYMMETRIC_SHARE if both else 1.0, "antisymmetric": ANTISYMMETRIC_SHARE}
    requests = {}
    for f in families:
        siblings = sum(g.y == f.y for g in families)
        requests[f] = None if n_modes is None else int(np.ceil(FAMILY_MARGIN * share[f.y] * n_modes / siblings)) + 4
    solutions, truncated = {}, {}
    while True:
        for family in families:
            if family in solutions and solutions[family][-1] == requests[family]:
                continue
            started = time.perf_counter()
            shifted, mass, free = build(family)
            request = None if requests[family] is None else min(requests[family], free.size - 1)
            family_loads = None if loads is None else loads(family, free)
            frequencies, vectors, static = _shifted_modes(shifted, mass, sigma, request, f_max_hz, factorisation,
                                                          family_loads)
            del shifted, mass
            truncated[family] = request is not None and request < free.size - 1 and frequencies.size == request
            solutions[family] = (frequencies, vectors, free, time.perf_counter() - started, family_loads, static,
                                 requests[family])
        if n_modes is None:
            break
        complete_hz = min([solutions[f][0][-1] for f in families if truncated[f]] + [np.inf])
        if sum(np.count_nonzero(solutions[f][0] <= complete_hz) for f in families) >= n_modes:
            break
        for family in families:
            if truncated[family] and solutions[family][0][-1] <= complete_hz:
                requests[family] = int(np.ceil(1.5 * requests[family]))
    return {f: solution[:6] for f, solution in solutions.items()}


def solid_rail_basis(profile="chn60", length_m=3.0, ends="fixed", element_size_m=0.03, section_size_m=0.008,
                     n_modes=None, f_max_hz=None, half=False, pad_positions_m=None, pad_length_m=0.15,
                     support="surface", rail=None, factorisation="auto", load_patches=None, output_positions_m=None,
                     pad_stations=None, contact_points=None, consistent_patches=False, pad_patch_m=None):
    """Modal basis of the solid rail (paper §2.2.2, Eq. 18-25; the modes of Fig. 4).

    Parameters
    ----------
    profile, length_m, ends, element_size_m, section_size_m, half, rail
        As `solid_rail_matrices`.
    n_modes, f_max_hz : optional
        Number of modes and/or upper frequency, Hz; neither: all modes up to `DEFAULT_F_MAX_HZ`.
    pad_positions_m : sequence of float, optional
        Railpad centres along the rail, m (0 <= x <= length_m); node sets ``pad_0``, ``pad_1``, ...
    pad_length_m : float
        Railpad length along the rail (surface support), m.
    support : {"surface", "point", "patch"}
        Surface: all foot-bottom nodes with |x - x_k| <= pad_length_m / 2 (paper Eq. 31-32), or with
        ``pad_stations`` the foot-bottom line at stations; point: the foot-bottom centre node nearest
        to x_k (at x_k itself with ``pad_stations``); patch: one point per pad, the pressure-weighted
        mean vertical displacement of a ``pad_patch_m`` rectangle of the foot bottom centred on x_k
        (`foot_patch_weights`), on which the pad acts as one spring (a uniform pressure on the patch).
    pad_patch_m : (length_m, width_m), optional
        Size of the patch of support "patch" along the rail (at most ``pad_length_m``) and across (at most
        the foot width), m; required for it and only for it.
    factorisation : {"auto", "pardiso", "superlu"}
    output_positions_m : sequence of float, optional
        Further positions along the rail, m, at which the five section points are stored (added to
        their line node sets), interpolated within their element by its quadratic shape functions
        along x (the FE field itself, not a fit).
    pad_stations : int, optional
        Surface support at the layout of `cvts_mbs.modal.waveguide.WaveguideModes.basis`: the
        foot-bottom nodes over the full width at ``pad_stations`` x-stations, the midpoints of equal
        parts of each pad (interpolated along x as ``output_positions_m``), station by station, nodes
        by ascending y; metadata ``pad_layout`` gives each pad node's share of a uniform pad pressure
        (the consistent weights 1/6, 4/6, 1/6 of the quadratic foot-bottom edges over y, times
        1 / pad_stations). Point support: the foot-bottom centre at x_k.
    contact_points : dict, optional
        name -> (x_m, y_m): a point of the running surface (the head-top outline at lateral position
        y_m, interpolated along its quadratic edge and along x), stored as a one-node set ``name``.
    load_patches : dict, optional
        name -> (x_m, half_length_m, half_width_m) or (x_m, half_length_m, half_width_m, y_m): a
        uniform vertical pressure on the running surface, on the ``head_top`` nodes
        (`profiles.HEAD_TOP_BAND_M`) with |x - x_m| <= half_length_m and |y - y_m| <= half_width_m
        (y_m = 0 if not given), as nodal weights (sum 1; trapezoid rule over their distinct x, and over
        their distinct y per x; with ``consistent_patches`` the consistent load of the pressure on the
        head-top element faces: it converges as the mesh is refined, and the nodes of faces the patch
        covers in part carry weights too, some negative). A point load on a solid has a singular displacement that no
        truncated modal sum converges to; a patch load does, and its residual flexibility (the
        static compliance, weighted u_z per unit total force, of the modes the basis leaves out:
        F^T K^-1 F - sum_r (F^T phi_r)^2 / omega_r^2, from one more solve per family with the
        factorisation of the eigen solution) completes the truncated sum (static correction).

    Returns
    -------
    ModalBasis
        Shapes at the stored points: every node layer's five Fig. 8a section points (and those at
        ``output_positions_m``), the pad points, the contact points and the patch nodes. Node sets
        ``running_surface`` (= ``railhead``), ``railhead_edge``, ``railhead``, ``web``, ``foot``,
        ``foot_edge`` (one point per node layer and output position, ascending x), ``pad_<k>``, one per
        contact point and one per load patch. Solved by symmetry families (module docstring); shapes are
        mirrored onto y < 0 (and x > L/2) and normalised over the full rail. ``half=True`` keeps the
        y-symmetric family only. Metadata: ``mode_symmetry`` (about y = 0), ``families`` (per
        family: free DOFs, modes, seconds), ``pad_layout`` (with ``pad_stations``: station offsets and
        the pad points' shares ``node_weights``; else None), ``pad_patch_m`` and ``load_patches`` (per patch: centre,
        size, weights, ``residual_flexibility_m_per_N``).
    """
    if n_modes is not None:
        if isinstance(n_modes, bool) or not float(n_modes).is_integer() or n_modes < 1:
            raise InputError(f"n_modes: must be a positive integer, got {n_modes!r}")
        n_modes = int(n_modes)
    if f_max_hz is not None:
        f_max_hz = float(checks.positive("f_max_hz", f_max_hz))
    if n_modes is None and f_max_hz is None:
        f_max_hz = DEFAULT_F_MAX_HZ
    checks.choice("support", support, SUPPORTS)
    checks.choice("factorisation", factorisation, ("auto", "pardiso", "superlu"))
    length_m, element_size_m = _check_inputs(length_m, element_size_m, section_size_m, ends, half)
    points = stored_points(profile, length_m, element_size_m, section_size_m, pad_positions_m, pad_length_m, support,
                           load_patches, output_positions_m, pad_stations, contact_points, consistent_patches,
                           pad_patch_m)
    pads, pad_length_m, patches, contacts, outputs = (points.pads, points.pad_length_m, points.patches, points.contacts,
                                                      points.outputs)
    pad_stations, section, pad_patch_m, layer_x = points.pad_stations, points.section, points.pad_patch_m, points.layer_x
    stored, interpolation, node_sets, patch_weights, pad_layout = (points.stored, points.interpolation, points.node_sets,
                                                                   points.patch_weights, points.pad_layout)
    rail_data, density = _material(profile, rail, section)
    n_elements = points.n_elements
    dx = length_m / n_elements
    split_x = n_elements % 2 == 0
    n_sub = n_elements // 2 if split_x else n_elements
    n_layers, n_sub_layers, n_sec = 2 * n_elements + 1, 2 * n_sub + 1, section.n_nodes
    n_dof = 3 * n_layers * (n_sec if half else 2 * n_sec - section.node_sets["symmetry"].size)
    if n_modes is not None and n_modes >= n_dof:
        raise InputError(f"n_modes: must be below the number of DOFs {n_dof}, got {n_modes}")
    layer, sec, mirrored_y = stored.T
    mirrored_x = split_x & (layer >= n_sub_layers)
    sub_layer = np.where(mirrored_x, n_layers - 1 - layer, layer)

    def mirror_sign(family):
        """(n_stored, 3) sign of each stored value relative to the family's sub-model value."""
        sign = np.where(mirrored_y[:, None] == 1, _MIRROR_SIGN["y", family.y], 1.0)
        return sign * np.where(mirrored_x[:, None], _MIRROR_SIGN["x", family.x], 1.0) if family.x else sign

    def patch_loads(family, free):
        """Unit vertical patch loads on the family's free DOFs, (n_free, n_patches), or None."""
        if not patches:
            return None
        position = np.full(3 * n_sub_layers * n_sec, -1)
        position[free] = np.arange(free.size)
        loads = np.zeros((free.size, len(patches)))
        for column, name in enumerate(patches):
            row_weights = interpolation[node_sets[name]].T @ patch_weights[name]
            rows = np.flatnonzero(row_weights)
            target = position[3 * (sub_layer[rows] * n_sec + sec[rows]) + 2]
            held = target < 0
            np.add.at(loads[:, column], target[~held], (row_weights[rows] * mirror_sign(family)[rows, 2])[~held])
        return loads

    layer_k, layer_m = assemble_slab(section, dx, 1, rail_data.youngs_modulus_Pa, rail_data.poisson_ratio, density)
    layer_shifted = (layer_k + (2 * np.pi * SHIFT_HZ) ** 2 * layer_m).tocsr()
    del layer_k
    families = [_Family(y, x) for y in (("symmetric",) if half else ("symmetric", "antisymmetric"))
                for x in (("symmetric", "antisymmetric") if split_x else (None,))]
    solutions = _solve_families(lambda f: _family_problem(layer_shifted, layer_m, section, n_sub, ends, f),
                                families, n_modes, f_max_hz, factorisation, patch_loads)

    members = sorted((freq, k, i) for k, f in enumerate(families) for i, freq in enumerate(solutions[f][0]))
    members = members[:n_modes]
    section_mass = layer_m[0:3 * n_sec:3, 0:3 * n_sec:3]
    layer_weights = np.zeros(n_sub_layers)
    for offset, share in enumerate((1.0, 4.0, 1.0)):
        np.add.at(layer_weights, 2 * np.arange(n_sub) + offset, share / 6)
    frequencies = np.array([m[0] for m in members])
    shapes = np.zeros((stored.shape[0], 3, frequencies.size))
    classes, symmetry, family_summary = [None] * frequencies.size, [None] * frequencies.size, []
    residual = np.zeros(len(patches))
    for k, family in enumerate(families):
        family_freqs, vectors, free, seconds, loads, static = solutions[family]
        columns = np.array([position for position, m in enumerate(members) if m[1] == k], dtype=int)
        picked = np.array([m[2] for m in members if m[1] == k], dtype=int)
        copies = 2.0 if family.x is None else 4.0                    # the sub-model and its mirror images
        if patches:     # divided by the copies for the full rail
            residual += static_correction(loads, static, vectors[:, picked], family_freqs[picked]) / copies
        fields = np.zeros((3 * n_sub_layers * n_sec, picked.size))
        fields[free] = vectors[:, picked]
        del vectors
        fields = fields.reshape(n_sub_layers, n_sec, 3, picked.size)
        shapes[:, :, columns] = fields[sub_layer, sec] * (mirror_sign(family) / np.sqrt(copies))[:, :, None]
        family_classes = classify_modes(fields, section.nodes, section_mass, parity=family.y,
                                        layer_weights=layer_weights).classes
        for column, name in zip(columns, family_classes):
            classes[column], symmetry[column] = name, family.y
        family_summary.append(dict(family=family.label(), n_free_dof=int(free.size), n_modes_solved=int(
            family_freqs.size), n_modes_kept=int(picked.size), solve_s=float(seconds)))
        del fields
    if ends != "fixed":                  # free: 6 rigid modes; pinned: the axial translation
        classes = ["rigid_body" if f < RIGID_BODY_HZ else c for f, c in zip(frequencies, classes)]
    coordinates = np.column_stack([layer_x[layer], section.nodes[sec]])
    coordinates[mirrored_y == 1, 1] *= -1.0
    coordinates = interpolation @ coordinates
    shapes = (interpolation @ shapes.reshape(stored.shape[0], -1)).reshape(-1, 3, frequencies.size)

    inputs = dict(profile=str(profile), outline=profiles.rail_outline(profile).round(10).tolist(),
                  rail=dataclasses.asdict(rail_data) | {"source_file": None}, length_m=length_m,
                  ends=ends, element_size_m=element_size_m, section_size_m=float(section_size_m),
                  n_modes=n_modes, f_max_hz=f_max_hz, half=half, pad_positions_m=pads.tolist(),
                  pad_length_m=pad_length_m, support=support, load_patches=patches, model="solid hex27 v2",
                  output_positions_m=outputs.tolist(), pad_stations=pad_stations, contact_points=contacts,
                  consistent_patches=bool(consistent_patches))
    if pad_patch_m is not None:
        inputs["pad_patch_m"] = list(pad_patch_m)
    metadata = dict(body="rail", model="solid", profile=str(profile), length_m=length_m, ends=ends,
                    element_size_m=float(dx), section_size_m=float(section_size_m),
                    element_type="hex27 (triquadratic Lagrange), section QUAD_9", n_dof=int(n_dof),
                    n_free_dof=int(sum(s["n_free_dof"] for s in family_summary)),
                    half=half, families=family_summary,
                    material=dict(youngs_modulus_Pa=rail_data.youngs_modulus_Pa, poisson_ratio=rail_data.poisson_ratio,
                                  density_kg_m3=density, mass_per_length_kg_m=rail_data.mass_per_length_kg_m),
                    section=dataclasses.asdict(section.properties()), support=support, pad_length_m=pad_length_m,
                    pad_patch_m=None if pad_patch_m is None else list(pad_patch_m),
                    pad_positions_m=pads.tolist(), pad_layout=pad_layout, mode_symmetry=symmetry,
                    load_patches={name: dict(x_m=x, half_length_m=a, half_width_m=b, y_m=y,
                                             weights=patch_weights[name].tolist(),
                                             residual_flexibility_m_per_N=float(r))
                                  for (name, (x, a, b, y)), r in zip(patches.items(), residual)},
                    input_hash=basis_module.input_hash(inputs))
    return basis_module.ModalBasis(frequencies_hz=frequencies, shapes=shapes, coordinates=coordinates,
                                   node_sets=node_sets, mode_classes=classes, metadata=metadata)


def stored_points(profile, length_m, element_size_m, section_size_m, pad_positions_m=None, pad_length_m=0.15,
                  support="surface", load_patches=None, output_positions_m=None, pad_stations=None, contact_points=None,
                  consistent_patches=False, pad_patch_m=None):
    """The stored points of `solid_rail_basis` (its parameters, checked there too; ``length_m`` and
    ``element_size_m`` already checked) as combinations of mesh nodes, before any solution.

    Returns
    -------
    types.SimpleNamespace with the checked inputs (``pads``, ``pad_length_m``, ``patches``, ``contacts``,
    ``outputs``, ``pad_stations``, ``pad_patch_m``), the half ``section``, ``n_elements``, ``layer_x`` (m) and
    `_stored_nodes`' ``stored`` rows (node layer, half-section node, mirrored), ``interpolation`` (n_points,
    n_rows), ``node_sets``, ``patch_weights`` and ``pad_layout``
    """
    import types

    pad_length_m = float(checks.positive("pad_length_m", pad_length_m))
    pads = np.atleast_1d(checks.as_finite_array("pad_positions_m", [] if pad_positions_m is None
                                                 else pad_positions_m)).astype(float)
    if np.any((pads < 0) | (pads > length_m)):
        raise InputError(f"pad_positions_m: must lie in [0, length_m = {length_m:g}] m")
    patches = _check_patches(load_patches, length_m)
    contacts = _check_contact_points(contact_points, length_m)
    if set(contacts) & set(patches):
        raise InputError(f"contact_points: names must differ from the load patches', got {sorted(set(contacts) & set(patches))}")
    outputs = np.atleast_1d(checks.as_finite_array("output_positions_m", [] if output_positions_m is None
                                                   else output_positions_m)).astype(float)
    if np.any((outputs < 0) | (outputs > length_m)):
        raise InputError(f"output_positions_m: must lie in [0, length_m = {length_m:g}] m")
    if pad_stations is not None:
        pad_stations = int(checks.positive("pad_stations", pad_stations))
        if support == "surface" and (np.any(pads - pad_length_m / 2 < 0) or np.any(pads + pad_length_m / 2 > length_m)):
            raise InputError(f"pad_positions_m: each pad (length {pad_length_m:g} m) must lie on the rail "
                             f"[0, {length_m:g}] m")
    section = profiles.section_mesh(profile, section_size_m, half=True)
    pad_patch_m = _check_pad_patch(pad_patch_m, support, section, pads, length_m, pad_length_m)
    n_elements = max(1, int(round(length_m / element_size_m)))
    layer_x = np.arange(2 * n_elements + 1) * (length_m / n_elements) / 2
    stored, interpolation, node_sets, patch_weights, pad_layout = _stored_nodes(
        section, layer_x, pads, pad_length_m, support, patches, outputs, pad_stations, contacts, consistent_patches,
        pad_patch_m)
    return types.SimpleNamespace(pads=pads, pad_length_m=pad_length_m, patches=patches, contacts=contacts,
                                 outputs=outputs, pad_stations=pad_stations, pad_patch_m=pad_patch_m, section=section,
                                 n_elements=n_elements, layer_x=layer_x, stored=stored, interpolation=interpolation,
                                 node_sets=node_sets, patch_weights=patch_weights, pad_layout=pad_layout)


def _check_patches(load_patches, length_m):
    """{name: (x_m, half_length_m, half_width_m)} as floats; InputError naming the field."""
    patches = {}
    for name, value in (load_patches or {}).items():
        field = f"load_patches[{name!r}]"
        taken = (*profiles.SECTION_POINTS, "running_surface")
        if not isinstance(name, str) or name in taken or name.startswith("pad_"):
            raise InputError(f"load_patches: names must be strings other than the basis's node sets, got {name!r}")
        values = np.atleast_1d(checks.as_finite_array(field, value)).astype(float)
        if values.shape not in ((3,), (4,)) or np.any(values[:3] < 0) or values[0] > length_m:
            raise InputError(f"{field}: must be (x_m, half_length_m, half_width_m[, y_m]) with 0 <= x_m <= "
                             f"{length_m:g} m and half sizes >= 0, got {value!r}")
        patches[name] = (*(float(v) for v in values[:3]), float(values[3]) if values.size == 4 else 0.0)
    return patches


def _check_contact_points(contact_points, length_m):
    """{name: (x_m, y_m)} as floats; InputError naming the field."""
    points = {}
    for name, value in (contact_points or {}).items():
        field = f"contact_points[{name!r}]"
        if not isinstance(name, str) or name in (*profiles.SECTION_POINTS, "running_surface") or name.startswith("pad_"):
            raise InputError(f"contact_points: names must be strings other than the basis's node sets, got {name!r}")
        values = np.atleast_1d(checks.as_finite_array(field, value)).astype(float)
        if values.shape != (2,) or not 0 <= values[0] <= length_m:
            raise InputError(f"{field}: must be (x_m, y_m) with 0 <= x_m <= {length_m:g} m, got {value!r}")
        points[name] = (float(values[0]), float(values[1]))
    return points


def _trapezoid_shares(values):
    """Trapezoid-rule shares (sum 1) of the distinct ``values``: {value: share}."""
    unique = np.unique(np.round(values, 9))
    if unique.size == 1:
        return {unique[0]: 1.0}
    gaps = np.diff(unique)
    share = np.concatenate([[gaps[0]], gaps[:-1] + gaps[1:], [gaps[-1]]]) / 2
    return dict(zip(unique, share / share.sum()))


def _full_width_rows(section, layers, nodes):
    """Rows (layer, node, mirrored) of half-section ``nodes`` and the mirror images of those off
    y = 0, at each of ``layers``: layer by layer, the nodes first, then their images."""
    images = nodes[section.nodes[nodes, 0] > 0]
    per_layer = np.concatenate([np.column_stack([nodes, np.zeros(nodes.size, int)]),
                                np.column_stack([images, np.ones(images.size, int)])])
    return np.column_stack([np.repeat(layers, per_layer.shape[0]), np.tile(per_layer, (len(layers), 1))])


def _along_x(layer_x_m, x_m):
    """Node layers and weights (3,) of the quadratic shape functions along x at ``x_m`` (the element's
    three node layers; one layer with weight 1 where ``x_m`` is on a layer)."""
    on_layer = np.flatnonzero(np.abs(layer_x_m - x_m) <= 1e-9)
    if on_layer.size:
        return on_layer[:1], np.ones(1)
    n_elements = (layer_x_m.size - 1) // 2
    element = min(int(x_m // (2 * layer_x_m[1])), n_elements - 1)
    xi = (x_m - layer_x_m[2 * element]) / (2 * layer_x_m[1])
    return 2 * element + np.arange(3), np.array([(1 - xi) * (1 - 2 * xi), 4 * xi * (1 - xi), xi * (2 * xi - 1)])


def _surface_edges(section, surface="head_top"):
    """The quadratic outline edges of a section surface (node set ``head_top`` or ``foot_bottom``) over the full
    width: (nodes (3,), mirrored 0/1, y (3,)) each, the nodes in edge order (end, mid-side, end)."""
    top = set(section.node_sets[surface].tolist())
    reference = profiles.QUAD9_REFERENCE
    sides = [np.flatnonzero(reference[:, axis] == value)[np.argsort(reference[reference[:, axis] == value, 1 - axis])]
             for axis in (0, 1) for value in (-1, 1)]
    edges = []
    for element in section.elements:
        for side in sides:
            nodes = element[side]
            if all(n in top for n in nodes):
                y = section.nodes[nodes, 0]
                edges.append((nodes, 0, y))
                if np.max(y) > 1e-12:
                    edges.append((nodes, 1, -y))
    return edges


def _edge_weights(y_ends, y_m):
    """Shape-function weights (3,) at lateral position ``y_m`` on a quadratic edge whose nodes lie at
    ``y_ends`` (end, mid-side, end; y(s) = sum_a L_a(s) y_a on s in [-1, 1], solved for s)."""
    a, b, c = (y_ends[0] + y_ends[2]) / 2 - y_ends[1], (y_ends[2] - y_ends[0]) / 2, y_ends[1] - y_m
    roots = np.roots([a, b, c]) if abs(a) > 1e-12 * abs(b) else np.array([-c / b])
    s = float(np.real(roots[np.argmin(np.abs(np.real(roots)) + np.abs(np.imag(roots)))]))
    return np.array([s * (s - 1) / 2, 1 - s * s, s * (s + 1) / 2])


def _head_top_weights(section, y_m):
    """Half-section nodes, mirrored flag and weights (3,) of the head-top outline at lateral position y_m
    (the quadratic outline edge through it)."""
    for nodes, mirrored, y in _surface_edges(section):
        if min(y) - 1e-12 <= y_m <= max(y) + 1e-12:
            return nodes, mirrored, _edge_weights(y, y_m)
    raise InputError(f"contact_points: y_m = {y_m:g} m is not on the head top (the outline band "
                     f"{profiles.HEAD_TOP_BAND_M:g} m below the top)")


#: Gauss-Legendre points and weights on [0, 1] (3 points: exact for the quadratic shape functions times a
#: uniform pressure, and for the quadratic edge geometry to within its curvature).
_GAUSS_POINTS = (1 + np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])) / 2
_GAUSS_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18


def _consistent_strip(section, layer_x_m, x_m, half_length_m, y_m, half_width_m, surface="head_top"):
    """Rows (layer, half-section node, mirrored) and weights (sum 1) of the consistent nodal load of a
    uniform vertical pressure (unit total force) on the head top (or the section surface ``surface``, see
    `_surface_edges`) over |x - x_m| <= half_length_m, |y - y_m| <= half_width_m (y as the surface's
    projection): 3-point Gauss quadrature of the shape functions over each element's covered part along x
    and each outline edge's covered part across."""
    along = {}
    x0, x1 = max(x_m - half_length_m, 0.0), min(x_m + half_length_m, layer_x_m[-1])
    dx = 2 * layer_x_m[1]
    for element in range(int(x0 // dx), min(int(np.ceil(x1 / dx)), (layer_x_m.size - 1) // 2)):
        lo, hi = max(x0, element * dx), min(x1, (element + 1) * dx)
        for point, weight in zip(lo + (hi - lo) * _GAUSS_POINTS, (hi - lo) * _GAUSS_WEIGHTS):
            layers, shape = _along_x(layer_x_m, point)
            for layer, value in zip(layers, shape):
                along[layer] = along.get(layer, 0.0) + weight * value
    across = {}
    for nodes, mirrored, y in _surface_edges(section, surface):
        lo, hi = max(y_m - half_width_m, min(y)), min(y_m + half_width_m, max(y))
        if hi <= lo:
            continue
        for point, weight in zip(lo + (hi - lo) * _GAUSS_POINTS, (hi - lo) * _GAUSS_WEIGHTS):
            for node, value in zip(nodes, _edge_weights(y, point)):
                key = (int(node), mirrored if section.nodes[node, 0] > 1e-12 else 0)
                across[key] = across.get(key, 0.0) + weight * value
    if not along or not across:
        raise InputError(f"load_patches: the strip at x = {x_m:g}, y = {y_m:g} m covers no {surface.replace('_', '-')} "
                         f"surface")
    rows = np.array([(layer, node, mirrored) for layer in along for node, mirrored in across])
    weights = np.array([a * c for a in along.values() for c in across.values()])
    return rows, weights / weights.sum()


def foot_patch_weights(section, layer_x_m, x_m, length_m, width_m):
    """A pad patch on the foot bottom: the consistent nodal load of a uniform vertical pressure (unit total
    force) on the rectangle |x - x_m| <= length_m / 2, |y| <= width_m / 2 (`_consistent_strip` on the
    ``foot_bottom`` surface). Its weights are also those of the pressure-weighted mean displacement of the
    rectangle (u = sum_i w_i u_z,i), on which the patch pad acts as one spring.

    Parameters
    ----------
    section : `profiles.SectionMesh`, half section
    layer_x_m : (n_layers,) x of the node layers, m
    x_m : patch centre along the rail, m
    length_m, width_m : patch size along the rail and across, m

    Returns
    -------
    rows : (n, 3) int, (node layer, half-section node, mirrored onto y < 0: 0/1)
    weights : (n,) sum 1 (nodes of element faces the patch covers in part may carry negative weights)
    """
    return _consistent_strip(section, layer_x_m, x_m, length_m / 2, 0.0, width_m / 2, surface="foot_bottom")


def _check_pad_patch(pad_patch_m, support, section, pads, length_m, pad_length_m):
    """(length_m, width_m) of the patch pad as floats for support "patch", else None; InputError naming the field."""
    if support != "patch":
        if pad_patch_m is not None:
            raise InputError(f"pad_patch_m: only with support = 'patch', got support = {support!r}")
        return None
    if pad_patch_m is None:
        raise InputError("pad_patch_m: required for support = 'patch' (length_m, width_m of the patch)")
    values = np.atleast_1d(checks.as_finite_array("pad_patch_m", pad_patch_m)).astype(float)
    foot_width = 2 * float(section.nodes[section.node_sets["foot_bottom"], 0].max())
    if values.shape != (2,) or np.any(values <= 0) or values[0] > pad_length_m or values[1] > foot_width:
        raise InputError(f"pad_patch_m: must be (length_m, width_m) with 0 < length_m <= pad_length_m = "
                         f"{pad_length_m:g} m and 0 < width_m <= the foot width {foot_width:g} m, got {pad_patch_m!r}")
    if np.any(pads - values[0] / 2 < 0) or np.any(pads + values[0] / 2 > length_m):
        raise InputError(f"pad_patch_m: each patch (length {values[0]:g} m) must lie on the rail [0, {length_m:g}] m")
    return float(values[0]), float(values[1])


def _foot_bottom_line(section):
    """Half-section nodes of the foot bottom over the full width by ascending y, whether each is the
    mirror image (y < 0), and their shares of a uniform line pressure (consistent weights of the
    quadratic edges: 1/6, 4/6, 1/6 of each edge's width; sum 1)."""
    nodes = section.node_sets["foot_bottom"]
    nodes = nodes[np.argsort(section.nodes[nodes, 0])]
    images = nodes[section.nodes[nodes, 0] > 0][::-1]
    line = np.concatenate([images, nodes])
    mirrored = np.concatenate([np.ones(images.size, int), np.zeros(nodes.size, int)])
    y = section.nodes[line, 0] * np.where(mirrored == 1, -1.0, 1.0)
    if y.size % 2 != 1:
        raise SolverError("section mesh: the foot bottom is not a chain of quadratic edges")
    widths = y[2::2] - y[:-2:2]
    weights = np.zeros(y.size)
    for offset, share in enumerate((1 / 6, 4 / 6, 1 / 6)):
        np.add.at(weights, np.arange(offset, y.size - 2 + offset, 2), share * widths)
    return line, mirrored, weights / weights.sum()


def _point(layers, along, nodes, mirrored, across):
    """A stored point as rows (layer, half-section node, mirrored) and weights: the products of the
    weights ``along`` x (per layer) and ``across`` the section (per node)."""
    rows = np.array([(layer, node, mirrored) for layer in layers for node in nodes])
    return rows, np.outer(along, across).ravel()


def _stored_nodes(section, layer_x_m, pads, pad_length_m, support, patches, output_positions_m=(),
                  pad_stations=None, contact_points=None, consistent_patches=False, pad_patch_m=None):
    """The stored points and their node sets.

    Returns
    -------
    rows : (n_rows, 3) mesh nodes (node layer, half-section node, mirrored onto y < 0: 0/1) whose values
        the stored points combine
    interpolation : (n_points, n_rows) csr_matrix, each stored point's weights on the rows (one 1 for a
        mesh node)
    node_sets : name -> (k,) indices into the stored points
    patch_weights : name -> (k,) weights of each load patch's points
    pad_layout : dict or None, ``node_weights`` of each pad's points with ``pad_stations``
    """
    n_layers = layer_x_m.size
    requests = {}

    def node(layer, section_node, mirrored=0):
        return np.array([[layer, section_node, mirrored]]), np.ones(1)

    extra_x = [x for x in np.unique(np.atleast_1d(output_positions_m).astype(float))
               if np.min(np.abs(layer_x_m - x)) > 1e-9]
    line_x = np.concatenate([layer_x_m, extra_x])
    for name in profiles.SECTION_POINTS:
        points = [node(layer, section.points[name]) for layer in range(n_layers)]
        points += [_point(*_along_x(layer_x_m, x), [section.points[name]], 0, [1.0]) for x in extra_x]
        requests[name] = [points[k] for k in np.argsort(line_x, kind="stable")]
    pad_layout = None
    if pad_stations is not None and support == "surface":
        line, mirrored, shares = _foot_bottom_line(section)
        offsets = (np.arange(pad_stations) + 0.5) / pad_stations * pad_length_m - pad_length_m / 2
        for k, x in enumerate(pads):
            requests[f"pad_{k}"] = [_point(*_along_x(layer_x_m, x + offset), [n], m, [1.0])
                                    for offset in offsets for n, m in zip(line, mirrored)]
        pad_layout = dict(station_offsets_m=offsets.tolist(), nodes_per_pad=int(line.size * pad_stations),
                          node_weights=np.tile(shares / pad_stations, pad_stations).tolist())
    for k, x in enumerate(pads):
        if f"pad_{k}" in requests:
            continue
        if support == "patch":
            rows, weights = foot_patch_weights(section, layer_x_m, x, *pad_patch_m)
            requests[f"pad_{k}"] = [(rows, weights)]
        elif support == "point":
            requests[f"pad_{k}"] = ([_point(*_along_x(layer_x_m, x), [section.points["foot"]], 0, [1.0])]
                                    if pad_stations is not None else
                                    [node(np.argmin(np.abs(layer_x_m - x)), section.points["foot"])])
        else:
            near = np.flatnonzero(np.abs(layer_x_m - x) <= pad_length_m / 2 + 1e-9)
            if near.size == 0:
                near = np.array([np.argmin(np.abs(layer_x_m - x))])
            requests[f"pad_{k}"] = [node(*row) for row in _full_width_rows(section, near,
                                                                            section.node_sets["foot_bottom"])]
    for name, (x, y) in (contact_points or {}).items():
        nodes, mirrored, across = ([section.points["railhead"]], 0, [1.0]) if y == 0 else _head_top_weights(section, y)
        requests[name] = [_point(*_along_x(layer_x_m, x), nodes, mirrored, across)]
    weights = {}
    for name, (x, half_length, half_width, y_centre) in patches.items():
        if consistent_patches:
            rows, weights[name] = _consistent_strip(section, layer_x_m, x, half_length, y_centre, half_width)
            requests[name] = [node(*row) for row in rows]
            continue
        near = np.flatnonzero(np.abs(layer_x_m - x) <= half_length + 1e-9)
        top = section.node_sets["head_top"]
        rows = _full_width_rows(section, near, top)
        y = section.nodes[rows[:, 1], 0] * np.where(rows[:, 2] == 1, -1.0, 1.0)
        inside = np.abs(y - y_centre) <= half_width + 1e-9
        rows, y = rows[inside], y[inside]
        if rows.shape[0] == 0:
            raise InputError(f"load_patches[{name!r}]: covers no node (node layers {layer_x_m[1]:g} m apart)")
        along = _trapezoid_shares(layer_x_m[rows[:, 0]])
        weights[name] = np.zeros(rows.shape[0])
        for x_layer, share in along.items():
            on_layer = np.flatnonzero(np.round(layer_x_m[rows[:, 0]], 9) == x_layer)
            across = _trapezoid_shares(y[on_layer])
            weights[name][on_layer] = share * np.array([across[v] for v in np.round(y[on_layer], 9)])
        requests[name] = [node(*row) for row in rows]
    all_rows = np.vstack([rows for points in requests.values() for rows, _ in points])
    stored, inverse = np.unique(all_rows, axis=0, return_inverse=True)
    point_of_row = np.concatenate([np.full(rows.shape[0], k) for k, (rows, _) in
                                   enumerate(p for points in requests.values() for p in points)])
    row_weights = np.concatenate([w for points in requests.values() for _, w in points])
    n_points = int(point_of_row[-1]) + 1
    interpolation = sp.csr_matrix((row_weights, (point_of_row, inverse.ravel())), shape=(n_points, stored.shape[0]))
    node_sets, start = {}, 0
    for name, points in requests.items():
        node_sets[name] = np.arange(start, start + len(points))
        start += len(points)
    node_sets["running_surface"] = node_sets["railhead"]
    return stored, interpolation, node_sets, weights, pad_layout


def axial_orders(basis, length_m):
    """Axial order n of each mode of a pinned prismatic rail's basis, (n_modes,) int.

    The FE rail's modes are standing Bloch waves (the mesh is uniform along x and the ends are symmetry planes):
    u_y, u_z ~ sin(k_n x), u_x ~ cos(k_n x) at every section point, k_n = n pi / L, to the FE's own small
    difference between corner and mid-side node layers. The order is the n whose waves carry the largest part
    of the mode along the five section lines (those the basis has; least-squares projection of its values at
    their points onto sin and cos of each order, n = 0 .. the points' resolution)."""
    points = np.concatenate([basis.node_sets[name] for name in profiles.SECTION_POINTS if name in basis.node_sets])
    x = basis.coordinates[points, 0]
    n_orders = np.unique(np.round(x, 9)).size
    wavenumbers = np.arange(n_orders) * np.pi / length_m
    sines, cosines = np.sin(np.outer(x, wavenumbers)), np.cos(np.outer(x, wavenumbers))
    captured = np.zeros((n_orders, basis.n_modes))
    for component, waves in ((0, cosines), (1, sines), (2, sines)):
        values = basis.shapes[points, component, :]                          # (n_points, n_modes)
        norms = np.maximum(np.einsum("pn,pn->n", waves, waves), 1e-300)
        captured += (waves.T @ values) ** 2 / norms[:, None]
    return np.argmax(captured, axis=0)


#: Half-width (m) of the running-surface strip whose static correction is the contact's residual
#: flexibility in `track_rail_basis` (its length is half the rail height; notes there). CHN60, 5.04 m,
#: 16 mm section, 63 mm elements: half-widths 15 and 25 mm give 1.01 / 1.06 and 0.96 / 0.99 of the
#: waveguide rail's residual at f_max 3 / 5 kHz; 20 mm lies between (the ratios of the cases of
#: validation/rail_models.py are in its table).
RESIDUAL_STRIP_HALF_WIDTH_M = 0.02


def track_rail_basis(profile="chn60", length_m=30.24, element_size_m=0.03, section_size_m=0.008, f_max_hz=7500.0,
                     pad_positions_m=None, pad_length_m=0.15, support="surface", pad_stations=5,
                     output_positions_m=None, residual_positions_m=None, contact_lateral_offset_m=0.0,
                     shortest_wavelength_m=None, factorisation="auto"):
    """The solid FE rail as the rail of the coupled model (`cvts_mbs.model`, rail model ``fe3d``).

    `solid_rail_basis` of the full section (both symmetry families about y = 0, so that an off-centre
    contact excites lateral bending and torsion) with pinned ends (u_y, u_z held on the end faces: the
    ends of the waveguide rail, `cvts_mbs.modal.waveguide`), the pads at the waveguide's stations
    (``pad_stations``), the five section points at ``output_positions_m`` and, per contact at
    ``residual_positions_m``, the running-surface point at lateral position +offset (``contacts_0``,
    rail 0) and -offset (``contacts_1``, rail 1: the mirror image; ``contact_lateral_offset_m`` is
    positive towards the track centre on both rails). The axial rigid translation of the pinned rail
    (0 Hz, no vertical motion) is left out, and so are the modes of axial orders n > N =
    floor(2 L / lambda_min) (`axial_orders`; lambda_min = ``shortest_wavelength_m``, default the rail height
    H): waves shorter than lambda_min belong to the contact zone, whose deformation the Hertz spring carries
    (the waveguide rail's convention, `cvts_mbs.modal.waveguide.axial_cutoff`). A point of the running surface
    would pick up their static compliance, which grows as the mesh resolves shorter waves.

    Residual flexibility at the contacts (``metadata["residual_flexibility"]``, the diagonal): the
    static correction of a uniform pressure on a running-surface strip H / 2 long (H the rail height)
    and 2 `RESIDUAL_STRIP_HALF_WIDTH_M` wide centred on the contact, as its consistent nodal load
    (`solid_rail_basis` ``load_patches``, ``consistent_patches``). A point load on a solid has no
    finite residual (it grows as the mesh is refined); the Hertz spring carries the contact zone's own
    deformation. The waveguide rail leaves it out by its shortest wavelength H (axial orders up to
    2 pi / H, `cvts_mbs.modal.waveguide`); the strip's length H / 2 passes the same band of axial
    wavenumbers in the mean (int sinc^2(k a / 2) dk = pi / a = 2 pi / H), its width is chosen so that
    the residual matches the waveguide rail's (`RESIDUAL_STRIP_HALF_WIDTH_M`).

    Parameters
    ----------
    profile : str, rail name (outline and rail file)
    length_m, element_size_m, section_size_m : rail length, element size along the rail and section
        element size, m
    f_max_hz : modes up to this frequency, Hz
    pad_positions_m, pad_length_m, support, pad_stations : the pads (`solid_rail_basis`)
    output_positions_m : (n_out,) positions of the section points' extra nodes, m
    residual_positions_m : (n_c,) contact positions, m, or None (no contact points, no residual)
    contact_lateral_offset_m : lateral offset of the contacts from the centre line, m
    shortest_wavelength_m : lambda_min, m, or None for the rail height
    factorisation : {"auto", "pardiso", "superlu"}

    Returns
    -------
    ModalBasis
        As `solid_rail_basis`, with node sets ``contacts_0``, ``contacts_1`` (one point per contact)
        and metadata ``axial_orders`` (per mode), ``max_order`` (N), ``shortest_wavelength_m``,
        ``n_modes_above_max_order`` and ``residual_flexibility`` = {``node_set``, ``positions_m``,
        ``matrix_m_N`` (n_c x n_c, diagonal), ``strip_half_length_m``, ``strip_half_width_m``}.
    """
    layout = track_layout(float(np.ptp(profiles.rail_outline(profile)[:, 1])), length_m, residual_positions_m,
                          contact_lateral_offset_m, shortest_wavelength_m)
    solid = solid_rail_basis(profile, length_m, "pinned", element_size_m, section_size_m, f_max_hz=f_max_hz, half=False,
                             pad_positions_m=pad_positions_m, pad_length_m=pad_length_m, support=support,
                             factorisation=factorisation, load_patches=layout.strips, output_positions_m=output_positions_m,
                             pad_stations=pad_stations, contact_points=layout.points, consistent_patches=True)
    return track_modes(solid, length_m, layout, "fe3d")


@dataclasses.dataclass(frozen=True)
class TrackLayout:
    """Where a solid rail of the coupled model stores its contacts (`track_layout`).

    Attributes
    ----------
    contact_lateral_offset_m : lateral offset of the contacts, m (positive towards the track centre)
    shortest_wavelength_m : lambda_min, m; max_order : N = floor(2 L / lambda_min)
    contacts_m : contact positions along the rail, m
    points : ``contact_<j>_<side>`` -> (x_m, y_m) of the contact points (side 0: +offset, 1: -offset)
    strips : ``residual_<j>`` -> (x_m, half_length_m, half_width_m, y_m) of the residual's load strips
    """

    contact_lateral_offset_m: float
    shortest_wavelength_m: float
    max_order: int
    contacts_m: tuple
    points: dict
    strips: dict


def track_layout(height_m, length_m, residual_positions_m=None, contact_lateral_offset_m=0.0,
                 shortest_wavelength_m=None):
    """The contact points, residual strips and axial cut-off of `track_rail_basis` (its notes) for a rail of
    height ``height_m`` and length ``length_m``, m; ``shortest_wavelength_m`` None: the rail height."""
    offset = float(checks.as_finite_array("contact_lateral_offset_m", contact_lateral_offset_m))
    wavelength = float(height_m) if shortest_wavelength_m is None else float(
        checks.positive("shortest_wavelength_m", shortest_wavelength_m))
    max_order = int(np.floor(2 * float(checks.positive("length_m", length_m)) / wavelength))
    contacts = () if residual_positions_m is None else tuple(float(x) for x in np.atleast_1d(residual_positions_m))
    strip = (height_m / 4, RESIDUAL_STRIP_HALF_WIDTH_M)
    points = {f"contact_{j}_{side}": (x, offset if side == 0 else -offset) for side in (0, 1)
              for j, x in enumerate(contacts)}
    strips = {f"residual_{j}": (x, *strip, offset) for j, x in enumerate(contacts)}
    return TrackLayout(offset, wavelength, max_order, contacts, points, strips)


def track_modes(solid, length_m, layout, model):
    """The rail basis of the coupled model from a solved pinned rail ``solid`` (`track_rail_basis`; the imported
    rail, `cvts_mbs.modal.imported`): the modes below `RIGID_BODY_HZ` and above the axial order
    ``layout.max_order`` left out, the contact points gathered into ``contacts_0`` / ``contacts_1`` and the
    residual flexibility at the contacts (the strips' static correction, ``metadata["load_patches"]``, plus the
    modes left out here).

    Parameters
    ----------
    solid : ModalBasis with the section lines, node sets ``contact_<j>_<side>`` and ``residual_<j>`` of
        ``layout`` and ``metadata["load_patches"][residual_<j>]`` = {``weights`` of the set's points,
        ``residual_flexibility_m_per_N`` against every mode solved}
    length_m : rail length, m
    layout : `TrackLayout`
    model : the basis' ``metadata["model"]``
    """
    orders = axial_orders(solid, length_m)
    elastic = (solid.frequencies_hz >= RIGID_BODY_HZ) & (orders <= layout.max_order)
    node_sets = {name: nodes for name, nodes in solid.node_sets.items() if name not in layout.points}
    metadata = dict(solid.metadata, model=model, contact_lateral_offset_m=layout.contact_lateral_offset_m,
                    n_rigid_body_modes_left_out=int(np.count_nonzero(solid.frequencies_hz < RIGID_BODY_HZ)),
                    axial_orders=orders[elastic].tolist(), max_order=layout.max_order,
                    shortest_wavelength_m=layout.shortest_wavelength_m,
                    n_modes_above_max_order=int(np.count_nonzero(orders > layout.max_order)))
    if layout.contacts_m:
        for side in (0, 1):
            node_sets[f"contacts_{side}"] = np.concatenate([solid.node_sets[f"contact_{j}_{side}"]
                                                            for j in range(len(layout.contacts_m))])
        # the strips' static correction was taken against every mode solved: the modes left out add theirs
        dropped = ~elastic & (solid.frequencies_hz >= RIGID_BODY_HZ)
        residual = [solid.metadata["load_patches"][name]["residual_flexibility_m_per_N"] + float(np.sum(
            (np.asarray(solid.metadata["load_patches"][name]["weights"]) @ solid.shapes[solid.node_sets[name], 2][:, dropped])
            ** 2 / solid.omega_rad_s[dropped] ** 2)) for name in layout.strips]
        strip = next(iter(layout.strips.values()))
        metadata["residual_flexibility"] = dict(node_set="contacts_0", positions_m=list(layout.contacts_m),
                                                matrix_m_N=np.diag(residual).tolist(), strip_half_length_m=float(strip[1]),
                                                strip_half_width_m=float(strip[2]))
    return basis_module.ModalBasis(frequencies_hz=solid.frequencies_hz[elastic], shapes=solid.shapes[:, :, elastic],
                                   coordinates=solid.coordinates, node_sets=node_sets,
                                   mode_classes=[c for c, keep in zip(solid.mode_classes, elastic) if keep],
                                   metadata=metadata)
