"""Semi-analytical (waveguide, "2.5D") model of a long prismatic rail with shear-diaphragm ends.

The 3D rail of the paper (§2.2.2, Eq. 18-25) is prismatic, so its displacement separates. With end
faces x = 0, L that hold u_y, u_z and leave u_x free ("pinned", shear diaphragm), the 3D modes are
exactly

    u_x = U_x(y, z) cos(k x),   u_y = U_y(y, z) sin(k x),   u_z = U_z(y, z) sin(k x),   k = n pi / L,

n = 0, 1, 2, ...: u_y = u_z = 0 and sigma_xx = 0 (it carries only sin(k x) terms) hold on both ends.
Inserting the ansatz into the 3D strain energy, the strains split into a sin(k x) group and a
cos(k x) group (Voigt order xx, yy, zz, yz, xz, xy):

    eps_xx = -k U_x,  eps_yy = dU_y/dy,  eps_zz = dU_z/dz,  gam_yz = dU_y/dz + dU_z/dy     (x sin)
    gam_xz = dU_x/dz + k U_z,  gam_xy = dU_x/dy + k U_y                                     (x cos)

An isotropic material does not couple the groups, and sin^2 and cos^2 both integrate to L/2 over
the rail (n >= 1), so the 3D energies are L/2 times section energies of the real amplitude
eps0(U) + k eps1(U). This is the usual "i-scaling" of the axial DOF (u_x ~ i U_x for waves
exp(i k x)) done with real standing waves: K1 comes out real and symmetric. Per order n,

    (K0 + k K1 + k^2 K2 - omega^2 M) U = 0,

    K0 = int eps0^T C eps0 dA,  K1 = int (eps0^T C eps1 + eps1^T C eps0) dA,  K2 = int eps1^T C eps1 dA,
    M = int rho N^T N dA,

assembled with scikit-fem on quadratic section elements. The same matrices give the free waves
of the infinite rail (`dispersion`). n = 0 keeps only U_x (sin 0 = 0): the anti-plane problem of
the section (Laplacian, free boundary). Its first solution, U_x = const, is the rigid axial
translation of the pinned rail at 0 Hz; it is excluded by default (vertical loads do not excite
it, and the paper's fixed rail has no such mode). The other n = 0 solutions are 3D modes too (the
lowest is the cut-on of the vertical thickness-shear branch, Timoshenko's second spectrum) and are
kept.

Modes are M-orthonormal over the whole rail: the 3D mass of a mode is (L/2) U^T M U for n >= 1 and
L U^T M U for n = 0, doubled for a half section.

Half section (``half=True``): u_y = 0 on y = 0, the symmetric family (u_x, u_z even in y, u_y odd),
which is all that vertical loads on the centre line excite. Values at y < 0 are mirrored.

Rail and contact zone: the rail basis (`WaveguideModes.basis`, `waveguide_rail_basis`) and its contact
residual flexibility (`WaveguideModes.residual_flexibility`) split the rail's response to a wheel load
from the contact-zone deformation that the Hertz spring carries by one length lambda_min (default the
rail height H), the same for every f_max:

- along x: only the axial orders n <= N = floor(2 L / lambda_min) belong to the rail. Shorter waves
  are the contact zone's; the basis keeps no mode of a higher order, whatever f_max.
- in the section: the section modes above f_near = c_s / lambda_min (c_s = sqrt(G / rho), the shear
  wave speed: these modes vary over lengths shorter than lambda_min in the section too) are the near
  field of the load; their static response (the mesh-regularised line-load field, growing as log(1/h)
  with the element size h) is left out of the residual.

The residual is then the static response of the section modes of orders n <= N between f_max and
f_near: it vanishes at f_max = f_near and falls monotonically to it, and modes + residual converge as
f_max grows (validation/solid_truncation.py).

Ring rail (``ends="periodic"``, issue #18): a closed rail of circumference L, for runs that a vehicle
circles. The same section problems at k = 2 pi n / L; each order n >= 1 carries two modes per section
mode, u ~ (U_x cos(k x + phi), U_y, U_z sin(k x + phi)) with phi = 0 and pi / 2 (any phi solves the
same problem: a shift in x), and n = 0 the axial problem (phi = 0) and the transverse plane-strain
problem (phi = pi / 2, with the rigid section motions at 0 Hz). Ring order n is pinned order 2 n of the
same length; with N pads every L / N the pad coupling splits into the harmonic classes n mod N.

Use: `waveguide_rail_basis` returns the `ModalBasis` for the coupled model (node sets at requested
x positions, pads); `waveguide_modes` returns the `WaveguideModes` behind it, whose `shapes_at`
evaluates the shapes at any (x, section point), e.g. under moving wheels. The per-order problems are
small (1.5-6 k unknowns): multi-threaded BLAS only adds overhead on a few shared cores, so runs
are fastest with ``OPENBLAS_NUM_THREADS=1`` (30 m CHN60 rail to 7.5 kHz, half 8 mm section:
~12 s with one thread on a loaded 2-core machine, ~60 s with the default threads).
"""

import dataclasses
import time

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from .. import checks
from ..errors import InputError, SolverError
from .basis import ModalBasis, input_hash
from .classify import classify_modes
from .profiles import SECTION_POINTS
from .rail_line import sine_residual_matrix

#: Section problems with at most this many unknowns are solved dense (LAPACK), larger ones sparse.
DENSE_MAX_DOFS = 600

#: Default x-stations per pad (surface support): 0.03 m apart on a 0.15 m pad, the paper's
#: solid-rail element size (§3.1).
PAD_STATIONS = 5

#: A section point closer than this to a node takes that node's values, m.
_NODE_MATCH_M = 1e-9

#: Guard against an endless order loop (a 30 m rail to 7.5 kHz needs a few hundred orders).
_ORDER_LIMIT = 100_000

SUPPORTS = ("surface", "point")

#: End conditions of the waveguide rail: shear diaphragms, or a ring (closed rail, `waveguide_modes`).
WAVEGUIDE_ENDS = ("pinned", "periodic")

#: Treatments of the section near field in the residual flexibility (`WaveguideModes.residual_flexibility`).
NEAR_FIELD = ("exclude", "include")

#: Relative tolerance on the eigenvalues of the retained modes when they are found again in the
#: solution to the near-field frequency (same matrices, another ARPACK run: relative to |lambda - shift|).
_SAME_MODE_RTOL = 1e-6


# --------------------------------------------------------------------------------------------
# section matrices


def _strain_parts(u):
    """Section strain amplitudes eps = eps0 + k eps1 (Voigt xx, yy, zz, yz, xz, xy; module docstring).

    ``u`` holds (U_x, U_y, U_z); ``u.grad[c, 0]`` is d/dy and ``u.grad[c, 1]`` d/dz of component c.
    """
    value, grad = np.asarray(u), u.grad
    zero = np.zeros_like(value[0])
    eps0 = (zero, grad[1, 0], grad[2, 1], grad[1, 1] + grad[2, 0], grad[0, 1], grad[0, 0])
    eps1 = (-value[0], zero, zero, zero, value[2], value[1])
    return eps0, eps1


def _energy(a, b, lame, shear):
    """Isotropic bilinear strain-energy density a^T C b of two Voigt strains (engineering shears)."""
    return (lame * (a[0] + a[1] + a[2]) * (b[0] + b[1] + b[2])
            + 2 * shear * (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
            + shear * (a[3] * b[3] + a[4] * b[4] + a[5] * b[5]))


@dataclasses.dataclass(frozen=True, eq=False)
class SectionMatrices:
    """Waveguide matrices of one rail cross-section (module docstring).

    Attributes
    ----------
    stiffness : (K0, K1, K2), each (n_dof, n_dof) sparse: strain energy per unit rail length of unit
        section amplitudes, N/m^2 (K0), N/m (K1), N (K2)
    mass : (n_dof, n_dof) sparse, kg/m
    coordinates : (n_nodes, 2) section node coordinates (y, z), m
    element_nodes : (n_elements, n_local) node indices of each element
    free_dofs : (n_free,) DOFs not held by the symmetry plane (all DOFs of a full section);
        node j carries the DOFs 3j, 3j+1, 3j+2 = (U_x, U_y, U_z)
    half : True for the y >= 0 half section (symmetric family)
    node_sets : name -> (k,) section node indices (``foot_bottom``, ``head_top``, ..., and one-node
        sets for the Fig. 8a points ``railhead_edge``, ``railhead``, ``web``, ``foot``, ``foot_edge``)
    youngs_modulus_Pa, poisson_ratio, density_kg_m3 : the isotropic material
    mesh : the skfem mesh (locates arbitrary section points)
    metadata : JSON-serialisable description (profile, element size, counts)
    """

    stiffness: tuple
    mass: scipy.sparse.csr_matrix
    coordinates: np.ndarray
    element_nodes: np.ndarray
    free_dofs: np.ndarray
    half: bool
    node_sets: dict
    youngs_modulus_Pa: float
    poisson_ratio: float
    density_kg_m3: float
    mesh: object
    metadata: dict

    @property
    def n_nodes(self):
        return self.coordinates.shape[0]

    @property
    def node_dofs(self):
        """(n_nodes, 3) DOF indices of (U_x, U_y, U_z) per node."""
        return 3 * np.arange(self.n_nodes)[:, None] + np.arange(3)

    def order_problem(self, wavenumber_rad_m, axial_only=False, transverse_only=False):
        """K(k) = K0 + k K1 + k^2 K2 and M on the active DOFs, and those DOFs.

        ``axial_only`` keeps only U_x: the n = 0 problem of the pinned rail (u_y, u_z ~ sin 0 = 0).
        ``transverse_only`` keeps only U_y, U_z: the n = 0 cosine family of a ring (u_x ~ -sin 0 = 0).
        Returns (stiffness, mass) as CSC matrices (n_active, n_active) and the (n_active,) DOFs.
        """
        dofs = self.free_dofs
        if axial_only:
            dofs = self.node_dofs[:, 0]
        elif transverse_only:
            dofs = dofs[dofs % 3 != 0]
        k0, k1, k2 = (matrix[dofs][:, dofs] for matrix in self.stiffness)
        k = float(wavenumber_rad_m)
        return (k0 + k * k1 + k * k * k2).tocsc(), self.mass[dofs][:, dofs].tocsc(), dofs

    def fields(self, vectors, dofs):
        """Section fields (n_nodes, 3, m) of DOF vectors (len(dofs), m); held DOFs are zero."""
        full = np.zeros((self.mass.shape[0], vectors.shape[1]))
        full[dofs] = vectors
        return full[self.node_dofs]

    def classify(self, shapes):
        """Mode classes of section shapes (n_nodes, 3, m): `cvts_mbs.modal.classify.classify_modes`
        with the consistent section mass (a half section carries the symmetric family)."""
        mirror = None if self.half else self.interpolation(self.coordinates * [-1.0, 1.0])[0]
        return classify_modes(shapes, self.coordinates, self.mass[0::3, 0::3],
                              parity="symmetric" if self.half else None, mirror=mirror)

    def interpolation(self, points_yz):
        """Rows that interpolate section fields at arbitrary section points.

        Parameters
        ----------
        points_yz : (n, 2) or (2,) array of (y, z), m; a half section mirrors y < 0 to y > 0

        Returns
        -------
        rows : (n, n_nodes) sparse; ``rows @ field`` is the field at the (mirrored) points
        sign_y : (n,) +1, or -1 where a half-section point was mirrored (u_y is odd in y)
        """
        points = np.atleast_2d(checks.as_finite_array("points_yz", points_yz))
        if points.ndim != 2 or points.shape[1] != 2:
            raise InputError(f"points_yz: must be (n, 2) section points (y, z), got shape {points.shape}")
        from scipy.spatial import cKDTree

        sign_y = np.where(self.half & (points[:, 0] < 0), -1.0, 1.0)
        points = np.column_stack([sign_y * points[:, 0], points[:, 1]])
        distance, nearest = cKDTree(self.coordinates).query(points)
        located = [(nearest[i:i + 1], np.ones(1)) if distance[i] <= _NODE_MATCH_M else self._locate(point)
                   for i, point in enumerate(points)]
        pointer = np.cumsum([0] + [nodes.size for nodes, _ in located])
        rows = scipy.sparse.csr_matrix((np.concatenate([w for _, w in located]),
                                        np.concatenate([n for n, _ in located]), pointer),
                                       shape=(len(located), self.n_nodes))
        return rows, sign_y

    def _locate(self, point):
        """(node indices, weights) of a section point off the nodes: the element containing it."""
        local_nodes = self.coordinates[self.element_nodes]
        low, high = local_nodes.min(axis=1), local_nodes.max(axis=1)
        slack = 1e-3 * (high - low).max()
        mapping, element = self.mesh.mapping(), self.mesh.elem()
        for cell in np.flatnonzero(np.all((point >= low - slack) & (point <= high + slack), axis=1)):
            cells = np.array([cell])
            reference = _reference_point(mapping, cells, point)
            if np.hypot(*(mapping.F(reference, tind=cells)[:, 0, 0] - point)) <= _NODE_MATCH_M:
                weights = [element.lbasis(reference, i)[0][0] for i in range(self.element_nodes.shape[1])]
                return self.element_nodes[cell], np.array(weights)
        raise InputError(f"points_yz: ({point[0]:g}, {point[1]:g}) m lies outside the section")


def _reference_point(mapping, cells, point, iterations=50):
    """Reference coordinates (2, 1) of ``point`` in element ``cells[0]``: Newton on the isoparametric
    map, clipped to the reference square (a point outside the element ends on its border)."""
    target = point.reshape(2, 1, 1)
    reference = np.full((2, 1, 1), 0.5)
    for _ in range(iterations):
        step = np.einsum("ijkl,jkl->ikl", mapping.invDF(reference, cells), target - mapping.F(reference, cells))
        reference = np.clip(reference + step, 0.0, 1.0)
        if np.abs(step).max() < 1e-14:
            break
    return reference[:, 0, :]


def section_matrices(mesh, youngs_modulus_Pa, poisson_ratio, density_kg_m3, half=False, node_sets=None,
                     metadata=None):
    """Assemble the waveguide matrices on a quadratic skfem section mesh.

    Parameters
    ----------
    mesh : skfem.MeshQuad2 or skfem.MeshTri2
        Section in (y, z), m. With ``half`` it must be the y >= 0 half, the symmetry line on y = 0.
    youngs_modulus_Pa, poisson_ratio, density_kg_m3 : float
        Isotropic material.
    half : bool
        Hold U_y on y = 0 (symmetric family).
    node_sets : dict, optional
        name -> section node indices, numbered as the mesh's scalar quadratic basis.
    metadata : dict, optional
        Copied into `SectionMatrices.metadata`.

    Returns
    -------
    SectionMatrices
    """
    from skfem import Basis, BilinearForm, ElementQuad2, ElementTriP2, ElementVector, MeshQuad2, MeshTri2, asm

    elements = {MeshQuad2: ElementQuad2, MeshTri2: ElementTriP2}
    if type(mesh) not in elements:
        raise InputError(f"mesh: must be a skfem MeshQuad2 or MeshTri2 (quadratic), got {type(mesh).__name__}")
    youngs = float(checks.positive("youngs_modulus_Pa", youngs_modulus_Pa))
    nu = float(checks.open_interval("poisson_ratio", poisson_ratio, -1.0, 0.5))
    rho = float(checks.positive("density_kg_m3", density_kg_m3))
    lame, shear = youngs * nu / ((1 + nu) * (1 - 2 * nu)), youngs / (2 * (1 + nu))
    scalar = Basis(mesh, elements[type(mesh)]())
    vector = Basis(mesh, ElementVector(elements[type(mesh)](), 3))
    coordinates = scalar.doflocs.T.copy()
    if not np.array_equal(vector.doflocs[:, 1::3], scalar.doflocs):   # DOF 3j + c = component c of node j
        raise SolverError("section mesh: unexpected vector DOF numbering in scikit-fem")

    @BilinearForm
    def k0(u, v, w):
        return _energy(_strain_parts(u)[0], _strain_parts(v)[0], lame, shear)

    @BilinearForm
    def k1(u, v, w):
        (u0, u1), (v0, v1) = _strain_parts(u), _strain_parts(v)
        return _energy(u0, v1, lame, shear) + _energy(u1, v0, lame, shear)

    @BilinearForm
    def k2(u, v, w):
        return _energy(_strain_parts(u)[1], _strain_parts(v)[1], lame, shear)

    @BilinearForm
    def mass(u, v, w):
        return rho * (u[0] * v[0] + u[1] * v[1] + u[2] * v[2])

    k0_, k1_, k2_, m_ = (asm(form, vector).tocsr() for form in (k0, k1, k2, mass))
    held = np.zeros(vector.N, dtype=bool)
    if half:
        if coordinates[:, 0].min() < -_NODE_MATCH_M:
            raise InputError("mesh: a half section must lie in y >= 0")
        held[3 * np.flatnonzero(np.abs(coordinates[:, 0]) <= _NODE_MATCH_M) + 1] = True
    return SectionMatrices(
        stiffness=(k0_, k1_, k2_), mass=m_, coordinates=coordinates,
        element_nodes=scalar.element_dofs.T.copy(), free_dofs=np.flatnonzero(~held), half=bool(half),
        node_sets={k: np.atleast_1d(np.asarray(v, dtype=np.int64)) for k, v in (node_sets or {}).items()},
        youngs_modulus_Pa=youngs, poisson_ratio=nu, density_kg_m3=rho, mesh=mesh,
        metadata={"n_nodes": int(coordinates.shape[0]), "n_elements": int(mesh.t.shape[1]),
                  "n_free_dofs": int((~held).sum()), "element": elements[type(mesh)].__name__,
                  **(metadata or {})})


def waveguide_section_matrices(profile="chn60", section_size_m=0.008, half=True):
    """Waveguide matrices of a rail section meshed by `cvts_mbs.modal.profiles.section_mesh`.

    Parameters
    ----------
    profile : str
        Rail name: the outline ``models/rails/profiles/<profile>.csv`` and the rail data
        ``models/rails/<profile>.toml`` (E, G, mass per length).
    section_size_m : float
        Target element size of the quadratic section mesh, m.
    half : bool
        y >= 0 half with u_y = 0 on y = 0 (symmetric family).

    Returns
    -------
    SectionMatrices
        The density is rescaled so that the mesh's area times density is the rail file's mass per
        length (as the solid model does), nu = E / (2 G) - 1.
    """
    from skfem import MeshQuad2

    from .profiles import section_mesh
    from .rails import load_rail

    rail = load_rail(profile)
    mesh = section_mesh(profile, size_m=section_size_m, half=half)
    area = mesh.properties().area_m2
    skfem_mesh = MeshQuad2(mesh.nodes.T.copy(), mesh.elements.T.copy())
    section = section_matrices(skfem_mesh, rail.youngs_modulus_Pa, rail.poisson_ratio,
                               rail.mass_per_length_kg_m / area, half=half,
                               metadata={"profile": str(profile), "section_size_m": float(section_size_m),
                                         "rail_file": rail.source_file, "area_m2": area})
    # skfem orders the vertex nodes first: carry the profile's node sets over by coordinates
    order = _match_nodes(section.coordinates, mesh.nodes)
    sets = {name: np.sort(order[nodes]) for name, nodes in mesh.node_sets.items()}
    sets.update({name: order[[node]] for name, node in mesh.points.items()})
    return dataclasses.replace(section, node_sets=sets)


def _match_nodes(coordinates, nodes):
    """Index into ``coordinates`` of each row of ``nodes`` (same point set, other order)."""
    from scipy.spatial import cKDTree

    distance, index = cKDTree(coordinates).query(nodes)
    if distance.max() > _NODE_MATCH_M or np.unique(index).size != index.size:
        raise SolverError("section mesh: scikit-fem nodes do not match the section mesh nodes")
    return index


# --------------------------------------------------------------------------------------------
# eigen solutions


def _eigenpairs_below(stiffness, mass, eigenvalue_max, n_guess):
    """All eigenpairs of K v = lambda M v with lambda <= eigenvalue_max, ascending.

    Dense LAPACK up to `DENSE_MAX_DOFS` unknowns, else ARPACK in shift-invert mode about a shift just
    below zero, so that the eigenvalues returned are the lowest; the number requested doubles
    until one above the limit is found. Returns (lambda (m,), vectors (n, m) with v^T M v = 1).
    """
    n = stiffness.shape[0]
    if n <= DENSE_MAX_DOFS:
        return scipy.linalg.eigh(stiffness.toarray(), mass.toarray(), subset_by_value=(-np.inf, eigenvalue_max))
    shift = -1e-3 * eigenvalue_max
    factor = scipy.sparse.linalg.splu((stiffness - shift * mass).tocsc())
    inverse = scipy.sparse.linalg.LinearOperator((n, n), matvec=factor.solve, dtype=float)
    n_want = max(int(n_guess), 8)
    while True:
        n_want = min(n_want, n - 2)
        start = np.random.default_rng(0).standard_normal(n)   # reproducible ARPACK runs
        values, vectors = scipy.sparse.linalg.eigsh(stiffness, k=n_want, M=mass, sigma=shift, OPinv=inverse,
                                                    v0=start)
        if values.max() > eigenvalue_max or n_want == n - 2:
            break
        n_want *= 2
    order = np.argsort(values)
    keep = order[values[order] <= eigenvalue_max]
    return values[keep], vectors[:, keep]


def count_below(stiffness, mass, eigenvalue_max):
    """Number of eigenvalues of K v = lambda M v below ``eigenvalue_max`` (Sturm sequence check).

    Sylvester's law of inertia: the count equals the number of negative pivots of an LDL^T
    factorisation of K - lambda_max M. SuperLU is run with symmetric ordering and no pivoting so
    that its LU is that LDL^T; a pivoted factorisation raises `SolverError`.
    """
    shifted = (stiffness - eigenvalue_max * mass).tocsc()
    factor = scipy.sparse.linalg.splu(shifted, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                      options={"SymmetricMode": True})
    if not np.array_equal(factor.perm_r, factor.perm_c):
        raise SolverError("count_below: the factorisation pivoted; the inertia is not available")
    return int(np.count_nonzero(factor.U.diagonal() < 0))


def axial_cutoff(section, length_m, shortest_wavelength_m=None, ends="pinned"):
    """The rail/contact split along x (module docstring): lambda_min and N = floor(2 L / lambda_min)
    (a ring, k = 2 pi n / L: N = floor(L / lambda_min)), the orders with k <= 2 pi / lambda_min.

    Parameters
    ----------
    section : SectionMatrices
    length_m : float, rail length L, m
    shortest_wavelength_m : float or None
        lambda_min, m; None: the rail height (the section's z extent).
    ends : "pinned" or "periodic"

    Returns
    -------
    wavelength : lambda_min, m
    max_order : N, the highest axial order of the rail (>= 1)
    """
    wavelength = (float(np.ptp(section.coordinates[:, 1])) if shortest_wavelength_m is None
                  else float(checks.positive("residual_shortest_wavelength_m", shortest_wavelength_m)))
    per_length = 1 if ends == "periodic" else 2
    max_order = int(np.floor(per_length * float(length_m) / wavelength + 1e-9))
    if max_order < 1:
        raise InputError(f"residual_shortest_wavelength_m: must be at most {per_length} L = "
                         f"{per_length * length_m:g} m, got {wavelength:g}")
    return wavelength, max_order


def near_field_frequency(section, shortest_wavelength_m):
    """Default near-field frequency f_near = c_s / lambda_min, Hz (module docstring).

    c_s = sqrt(G / rho) is the shear-wave speed of the section material (G = E / (2 (1 + nu))): section
    modes above f_near vary over lengths shorter than lambda_min. CHN60 (8 mm mesh, rho rescaled to
    60.64 kg/m), lambda_min = H = 0.176 m: c_s = 3156 m/s, f_near = 17.9 kHz.
    """
    shear = section.youngs_modulus_Pa / (2 * (1 + section.poisson_ratio))
    wavelength = float(checks.positive("residual_shortest_wavelength_m", shortest_wavelength_m))
    return float(np.sqrt(shear / section.density_kg_m3) / wavelength)


def _section_or_profile(profile, section_size_m, half):
    if isinstance(profile, SectionMatrices):
        return profile
    return waveguide_section_matrices(profile, section_size_m=section_size_m, half=half)


def dispersion(profile, wavenumbers_rad_m, n_branches=10, section_size_m=0.008, half=False):
    """Free waves of the infinite rail: the lowest frequencies at given real wavenumbers.

    Parameters
    ----------
    profile : str or SectionMatrices
        Rail name (meshed as `waveguide_section_matrices`) or ready section matrices.
    wavenumbers_rad_m : (n_k,) array, rad/m, >= 0
    n_branches : int
        Frequencies returned per wavenumber (sorted, so branches that cross swap columns).
    section_size_m, half : as `waveguide_section_matrices` (ignored for SectionMatrices)

    Returns
    -------
    (n_k, n_branches) array, Hz
        k = 0 includes the rigid section motions (0 Hz) and the plane-strain cut-ons.
    """
    section = _section_or_profile(profile, section_size_m, half)
    wavenumbers = np.atleast_1d(checks.non_negative("wavenumbers_rad_m", wavenumbers_rad_m))
    n_branches = int(checks.positive("n_branches", n_branches))
    frequencies = np.empty((wavenumbers.size, n_branches))
    for i, k in enumerate(wavenumbers):
        stiffness, mass, _ = section.order_problem(k)
        if stiffness.shape[0] <= DENSE_MAX_DOFS:
            values = scipy.linalg.eigh(stiffness.toarray(), mass.toarray(), eigvals_only=True,
                                       subset_by_index=(0, n_branches - 1))
        else:
            values = scipy.sparse.linalg.eigsh(stiffness, k=n_branches, M=mass, sigma=-1.0,
                                               return_eigenvectors=False,
                                               v0=np.random.default_rng(0).standard_normal(stiffness.shape[0]))
        frequencies[i] = np.sqrt(np.maximum(np.sort(values), 0.0)) / (2 * np.pi)
    return frequencies


def free_waves(section, wavenumber_rad_m, f_max_hz):
    """Free waves of the infinite rail at one wavenumber, below ``f_max_hz``, with their classes.

    Returns
    -------
    frequencies_hz : (m,) ascending, Hz
    shapes : (n_nodes, 3, m) section shapes (U_x, U_y, U_z), M-normalised per unit length
    classes : (m,) names of `cvts_mbs.modal.classify.classify_modes`
    """
    k = float(checks.non_negative("wavenumber_rad_m", wavenumber_rad_m))
    eigenvalue_max = (2 * np.pi * float(checks.positive("f_max_hz", f_max_hz))) ** 2
    stiffness, mass, dofs = section.order_problem(k)
    values, vectors = _eigenpairs_below(stiffness, mass, eigenvalue_max, 16)
    shapes = section.fields(vectors, dofs)
    return np.sqrt(np.maximum(values, 0.0)) / (2 * np.pi), shapes, section.classify(shapes).classes


# --------------------------------------------------------------------------------------------
# modes of the pinned rail


@dataclasses.dataclass(frozen=True, eq=False)
class WaveguideModes:
    """Modes of a pinned (shear-diaphragm) or ring prismatic rail: section shapes times sin/cos(k x + phi).

    Mode m at (x, y, z): (u_x, u_y, u_z) = (U_x cos(k_m x + phi_m), U_y sin(k_m x + phi_m),
    U_z sin(k_m x + phi_m)) with U = ``section_shapes[:, :, m]`` interpolated at (y, z),
    k_m = ``orders[m]`` pi / L (pinned) or 2 pi ``orders[m]`` / L (ring), phi_m = ``phases_rad[m]``
    (pinned: 0; ring: 0 or pi / 2); M-orthonormal over the whole rail (both halves when the section is
    half).

    Attributes
    ----------
    section : SectionMatrices
    length_m : float, rail length L, m
    orders : (n_modes,) axial order n of each mode
    frequencies_hz : (n_modes,) ascending, Hz
    section_shapes : (n_nodes, 3, n_modes) section amplitudes, m/sqrt(kg)
    mode_classes : (n_modes,) names from `cvts_mbs.modal.basis.MODE_CLASSES`
    f_max_hz : float, the frequency limit of the solution, Hz
    include_rigid_axial : bool, whether the 0 Hz axial translation is included
    solve_time_s : wall time of the eigen solutions, s
    max_order : int or None, the highest axial order solved (None: every order with a mode below f_max)
    ends : "pinned" or "periodic" (a ring of circumference L)
    phases_rad : (n_modes,) phi_m, rad, or None (all 0)
    """

    section: SectionMatrices
    length_m: float
    orders: np.ndarray
    frequencies_hz: np.ndarray
    section_shapes: np.ndarray
    mode_classes: list
    f_max_hz: float
    include_rigid_axial: bool
    solve_time_s: float
    max_order: object = None
    ends: str = "pinned"
    phases_rad: object = None

    def __post_init__(self):
        if self.phases_rad is None:
            object.__setattr__(self, "phases_rad", np.zeros(self.orders.size))

    @property
    def n_modes(self):
        return self.frequencies_hz.size

    @property
    def periodic(self):
        return self.ends == "periodic"

    @property
    def wavenumbers_rad_m(self):
        """(n_modes,) k_m = n_m pi / L (pinned) or 2 pi n_m / L (ring), rad/m."""
        return self.orders * (2 if self.periodic else 1) * np.pi / self.length_m

    def section_values(self, points):
        """Section amplitudes at section points, (n_points, 3, n_modes), m/sqrt(kg).

        ``points``: a node-set name of the section (e.g. ``"railhead"``, ``"foot_bottom"``) or (n, 2)
        coordinates (y, z), m (interpolated; a half section mirrors y < 0).
        """
        if isinstance(points, str):
            if points not in self.section.node_sets:
                raise InputError(f"points: unknown section node set {points!r}; known: "
                                 f"{', '.join(self.section.node_sets)}")
            return self.section_shapes[self.section.node_sets[points]]
        rows, sign_y = self.section.interpolation(points)
        values = (rows @ self.section_shapes.reshape(self.section.n_nodes, -1)).reshape(-1, 3, self.n_modes)
        values[:, 1] *= sign_y[:, None]
        return values

    def axial_factors(self, x_m):
        """(cos(k x + phi), sin(k x + phi)) of every mode, (n_x, 2, n_modes): factors of (U_x) and (U_y, U_z).
        A ring takes any x (periodic)."""
        x = np.atleast_1d(checks.as_finite_array("x_m", x_m))
        if not self.periodic and np.any((x < 0) | (x > self.length_m)):
            raise InputError(f"x_m: must lie in [0, {self.length_m:g}] m (the rail)")
        phase = x[:, None] * self.wavenumbers_rad_m[None, :] + self.phases_rad[None, :]
        return np.stack([np.cos(phase), np.sin(phase)], axis=1)

    def shapes_at(self, x_m, points):
        """Mode shapes at paired positions: point j of ``points`` at x_m[j] (moving contacts).

        Parameters
        ----------
        x_m : (n,) positions along the rail, m (or one, broadcast to all points)
        points : section node-set name or (n, 2) coordinates (y, z), m (or one, broadcast), as
            `section_values`

        Returns
        -------
        (n, 3, n_modes) translations (u_x, u_y, u_z), m/sqrt(kg)
        """
        values = self.section_values(points)                 # a new array: scaled in place
        factors = self.axial_factors(x_m)
        if values.shape[0] == 1 and factors.shape[0] > 1:
            values = np.repeat(values, factors.shape[0], axis=0)
        if factors.shape[0] not in (1, values.shape[0]):
            raise InputError(f"x_m: {factors.shape[0]} positions for {values.shape[0]} section points")
        values[:, 0] *= factors[:, 0]
        values[:, 1:] *= factors[:, 1:]
        return values

    def up_to_order(self, max_order):
        """The modes of axial orders n <= ``max_order`` (the rail of `axial_cutoff`), as WaveguideModes."""
        max_order = int(checks.non_negative("max_order", max_order))
        kept = self.orders <= max_order
        return dataclasses.replace(
            self, orders=self.orders[kept], frequencies_hz=self.frequencies_hz[kept],
            section_shapes=self.section_shapes[..., kept], phases_rad=self.phases_rad[kept],
            mode_classes=[c for c, k in zip(self.mode_classes, kept) if k],
            max_order=max_order if self.max_order is None else min(max_order, self.max_order))

    def _load_dof(self, point):
        """Section DOF of U_z at a one-node section node set."""
        nodes = self.section.node_sets.get(point)
        if nodes is None or nodes.size != 1:
            raise InputError(f"point: must be a one-node section node set, got {point!r}")
        return int(self.section.node_dofs[nodes[0], 2])

    def residual_by_order(self, max_order, point="railhead"):
        """Per-order static residual compliance of a vertical load at a section node, n = 1..max_order.

        A vertical point load P at (x0, section node e) loads order n with P sin(k_n x0) on U_z of e
        (sin(k x) expansion of the delta, module docstring); the static order solution is
        U_n = c P sin(k_n x0) K(k_n)^-1 e with c = 2/L (full section) or 1/L (half section: the
        half carries half the energy). Its part outside the retained modes of that order is

            r_n = c e^T K(k_n)^-1 e - sum_{r retained, n_r = n} U_z,r(e)^2 / omega_r^2     (m/N),

        so that the residual flexibility between x_i and x_j is sum_n r_n sin(k_n x_i) sin(k_n x_j).
        It is evaluated as r_n = c f^T K^-1 f with the load stripped of its retained-mode content,
        f = (I - M V V^T) e (V the retained section vectors, V^T M V = I): the same number without
        the cancellation of the large static compliance of the low orders (~1e6 r_n at n = 1).
        n = 0 carries U_x only (sin 0 = 0) and takes no vertical load. One sparse LU per order
        (a few ms for a 1.5 k-DOF half section).

        Parameters
        ----------
        max_order : int, highest axial order n (>= 1)
        point : section node-set name of one node (default the head-top centre, ``running_surface``)

        Returns
        -------
        (max_order,) r_n, m/N, for n = 1..max_order
        """
        if self.periodic:
            raise InputError("residual_near_field: 'include' needs ends 'pinned' (a ring's n = 0 problem has "
                             "rigid motions); use 'exclude'")
        max_order = int(checks.positive("max_order", max_order))
        dof = self._load_dof(point)
        scale = (1.0 if self.section.half else 2.0) / self.length_m
        shapes = self.section_shapes.reshape(3 * self.section.n_nodes, self.n_modes)
        residual = np.empty(max_order)
        for n in range(1, max_order + 1):
            stiffness, mass, dofs = self.section.order_problem(n * np.pi / self.length_m)
            load = (dofs == dof).astype(float)
            retained = shapes[dofs][:, self.orders == n]           # U = V sqrt(scale)
            load -= mass @ (retained @ (load @ retained)) / scale
            factor = scipy.sparse.linalg.splu(stiffness, permc_spec="MMD_AT_PLUS_A")
            residual[n - 1] = scale * load @ factor.solve(load)
        return residual

    def structural_residual_by_order(self, max_order, near_field_hz, point="railhead"):
        """Per-order residual less the section near field, r_n - r_near,n, n = 1..max_order (m/N).

        r_near,n is the residual of order n (`residual_by_order`) with all its section modes below
        ``near_field_hz`` retained: the static response of the section modes above f_near, the near
        field of the load (module docstring). It does not depend on the retained set, and

            r_n - r_near,n = sum_{r: n_r = n, f_max < f_r <= f_near} U_z,r(e)^2 / omega_r^2     (f_near > f_max)
                           = - sum_{r retained: n_r = n, f_r > f_near} U_z,r(e)^2 / omega_r^2   (f_near <= f_max),

        each a sum over modes, without static solves. For f_near > f_max the modes of orders 1..max_order
        below f_near are solved (`waveguide_modes`); the lowest ones of each order must be the retained
        ones (same frequencies within 1e-6: the retained set of every order is complete below f_max).

        A ring: orders 0..max_order, each from its cosine family (phase pi / 2; the sine family of n >= 1
        has the same section modes and the same sum), so that R(x) = t_0 + sum_n t_n (cos^2 + sin^2).

        Parameters
        ----------
        max_order : int, highest axial order n (>= 1)
        near_field_hz : float, f_near, Hz
        point : section node-set name of one node (default the head-top centre, ``running_surface``)

        Returns
        -------
        (max_order,) r_n - r_near,n for n = 1..max_order, m/N (>= 0 for f_near > f_max); a ring:
        (max_order + 1,) for n = 0..max_order
        """
        max_order = int(checks.positive("max_order", max_order))
        f_near = float(checks.positive("residual_near_field_hz", near_field_hz))
        dof = self._load_dof(point)
        node, component = divmod(dof, 3)
        first = 0 if self.periodic else 1

        def family(modes):
            """One rail mode per section mode: a ring's cosine family, all modes of a pinned rail."""
            return np.isclose(modes.phases_rad, np.pi / 2) if self.periodic else np.ones(modes.n_modes, bool)

        def static_terms(modes, selected):
            """Sum of U_z(e)^2 / omega^2 over the selected modes, per order first..max_order."""
            omega2 = (2 * np.pi * modes.frequencies_hz[selected]) ** 2
            terms = modes.section_shapes[node, component, selected] ** 2 / omega2
            return np.bincount(modes.orders[selected], weights=terms, minlength=max_order + 1)[first:max_order + 1]

        in_range = (self.orders >= first) & (self.orders <= max_order) & family(self)
        if f_near <= self.f_max_hz:
            return -static_terms(self, in_range & (self.frequencies_hz > f_near))
        near = waveguide_modes(self.section, self.length_m, f_near, max_order=max_order, ends=self.ends)
        # the modes of the near-field solve that are not in the basis (matched by frequency, so that a mode
        # one ARPACK run missed below f_max counts as discarded rather than breaking the match)
        added = np.zeros(near.n_modes, dtype=bool)
        for n in range(first, max_order + 1):
            found = np.flatnonzero((near.orders == n) & family(near))
            unmatched = np.ones(found.size, dtype=bool)
            for frequency in self.frequencies_hz[(self.orders == n) & family(self)]:
                gap = np.where(unmatched, np.abs(near.frequencies_hz[found] ** 2 - frequency**2), np.inf)
                j = int(np.argmin(gap)) if found.size else 0
                # shift-invert ARPACK resolves lambda to ~tol |lambda - shift|, shift = -1e-3 lambda_max
                if not found.size or gap[j] > _SAME_MODE_RTOL * (frequency**2 + 1e-3 * f_near**2):
                    raise SolverError(f"structural_residual_by_order: a retained mode of order {n} "
                                      f"({frequency:.6g} Hz) is not among the modes up to the near-field frequency")
                unmatched[j] = False
            added[found[unmatched]] = True
        return static_terms(near, added)

    def residual_flexibility(self, positions_m, shortest_wavelength_m=None, near_field="exclude",
                             near_field_hz=None):
        """Static residual flexibility at the running surface for vertical unit point loads, m/N.

        ``R_ij = sum_{n=1}^{N} (r_n - r_near,n) sin(k_n x_i) sin(k_n x_j)``, r_n of `residual_by_order`:
        the discarded section modes of the orders n <= N = floor(2 L / lambda_min) (`axial_cutoff`), the
        orders of the rail; retained modes of higher orders, if any, are not part of the rail (the basis
        drops them). A point load on a solid has no finite flexibility: the section mesh regularises it
        only in (y, z), and sum_n r_n grows without a physical limit as N grows (it exceeds the Hertz
        compliance of the CHN60 rail at lambda_min ~ 3 cm). Two parts are left to the Hertz spring, whose
        approach G P^(2/3) already is the half-space deformation around the contact, both fixed by
        lambda_min and independent of f_max and of the retained modes (module docstring):

        - waves shorter than lambda_min (default: the rail height), the contact-zone deformation along x;
        - with ``near_field="exclude"`` (default), the section's near field of the node load: r_near,n =
          the residual of order n of the section modes above f_near (`structural_residual_by_order`;
          default f_near = c_s / lambda_min, `near_field_frequency`). R is then the static response of
          the modes of orders <= N between f_max and f_near: positive semi-definite and falling
          monotonically to 0 as f_max rises to f_near (negative semi-definite beyond), and
          mesh-independent, as the modes below f_near are resolved (>= 20 elements per shear wavelength
          at 8 mm), whereas the near field grows as log(1/h) (CHN60, 10.08 m rail, midspan, 7.5 kHz:
          R_ii = 5.872, 5.873, 5.884e-11 m/N and sum_n r_near,n sin^2 = 1.33, 1.45, 1.59e-10 m/N at
          h = 12, 8, 5 mm; the Hertz compliance is 9e-10 m/N).
          ``"include"`` keeps it (r_near = 0): the full section residual.

        Parameters
        ----------
        positions_m : (n_c,) load positions along the rail, m (in [0, L])
        shortest_wavelength_m : lambda_min, m, or None for the rail height (section z extent)
        near_field : {"exclude", "include"}
        near_field_hz : f_near, Hz, or None for c_s / lambda_min (``"exclude"`` only)

        Returns
        -------
        positions : (n_c,) the positions, m
        matrix : (n_c, n_c) symmetric R, m/N (positive semi-definite with "include", and with "exclude"
            for f_max <= f_near)
        wavelength : lambda_min used, m
        max_order : N
        """
        positions = np.atleast_1d(checks.as_finite_array("residual_positions_m", positions_m)).astype(float)
        if positions.ndim != 1 or np.any((positions < 0) | (positions > self.length_m)):
            raise InputError(f"residual_positions_m: must lie in [0, {self.length_m:g}] m")
        wavenumbers, phases, terms, wavelength, max_order = self.residual_terms(shortest_wavelength_m, near_field,
                                                                                near_field_hz)
        return positions, sine_residual_matrix(positions, wavenumbers, phases, terms), wavelength, max_order

    def residual_terms(self, shortest_wavelength_m=None, near_field="exclude", near_field_hz=None):
        """The residual flexibility as a sum of harmonics: R(x_i, x_j) = sum_j t_j sin(k_j x_i + phi_j)
        sin(k_j x_j + phi_j) (`residual_flexibility`), exact at any positions (moving contacts).

        Parameters: as `residual_flexibility`.

        Returns
        -------
        wavenumbers : (n_terms,) k_j, rad/m
        phases : (n_terms,) phi_j, rad
        terms : (n_terms,) t_j, m/N: r_n - r_near,n of each axial order n = 1..N (`residual_by_order`,
            `structural_residual_by_order`)
        wavelength : lambda_min used, m
        max_order : N
        """
        checks.choice("residual_near_field", near_field, NEAR_FIELD)
        wavelength, max_order = axial_cutoff(self.section, self.length_m, shortest_wavelength_m, self.ends)
        if near_field == "include":
            terms = self.residual_by_order(max_order)
        else:
            f_near = near_field_frequency(self.section, wavelength) if near_field_hz is None else near_field_hz
            terms = self.structural_residual_by_order(max_order, f_near)
        if not self.periodic:
            return (np.arange(1, max_order + 1) * np.pi / self.length_m, np.zeros(max_order), terms, wavelength,
                    max_order)
        # a ring: order 0 in the cosine family only, orders n >= 1 in both (sin^2 + cos^2 = 1: R is uniform)
        orders = np.concatenate([[0], np.repeat(np.arange(1, max_order + 1), 2)])
        phases = np.concatenate([[np.pi / 2], np.tile([0.0, np.pi / 2], max_order)])
        return (2 * np.pi * orders / self.length_m, phases, np.concatenate([terms[:1], np.repeat(terms[1:], 2)]),
                wavelength, max_order)

    def basis(self, output_positions_m=None, pad_positions_m=None, pad_length_m=0.15, support="surface",
              pad_stations=PAD_STATIONS, residual_positions_m=None, residual_shortest_wavelength_m=None,
              residual_near_field="exclude", residual_near_field_hz=None):
        """`ModalBasis` of the rail's modes (axial orders n <= N) with node sets at the requested positions
        (values exact along x).

        Parameters
        ----------
        output_positions_m : (n_out,) positions along the rail, m; default the midspan.
            Node sets ``railhead_edge``, ``railhead``, ``web``, ``foot``, ``foot_edge`` (the Fig. 8a
            points of `cvts_mbs.modal.profiles`) and ``running_surface`` (= ``railhead``, the head-top
            centre), one node per position, in the order given.
        pad_positions_m : (n_pads,) pad centres, m, or None (no pad node sets).
            Node sets ``pad_<k>``, k = 0, 1, ... in the order given.
        pad_length_m : float
            Pad length along the rail (surface support), m; each pad must lie on the rail.
        support : {"surface", "point"}
            Surface: ``pad_<k>`` holds the foot-bottom section nodes over the full foot width (y < 0
            mirrored for a half section) at ``pad_stations`` x-stations, the midpoints of equal parts
            of the pad, x_k - l/2 + (j + 1/2) l / pad_stations (midpoint rule: every node stands
            for the same pad length), station by station, nodes by ascending y. Point: the
            foot-bottom centre at x_k.
        pad_stations : int
            x-stations per pad (surface support).
        residual_positions_m : (n_c,) positions along the rail, m, or None (nothing computed)
            Where to compute the static residual flexibility of vertical point loads on the running
            surface (`residual_flexibility`).
        residual_shortest_wavelength_m : float or None
            lambda_min, m (None: the rail height): the basis keeps only the modes of axial orders
            n <= N = floor(2 L / lambda_min) (`axial_cutoff`), with or without a residual. Shorter waves
            belong to the contact zone: their quasi-static response is in the Hertz spring, and
            their dynamics is left out (module docstring). The residual's cut-off is the same N.
        residual_near_field : {"exclude", "include"}
            Whether the residual keeps the section near field of the load (`residual_flexibility`).
        residual_near_field_hz : float or None
            Its near-field frequency f_near, Hz (None: c_s / lambda_min, `near_field_frequency`).

        Returns
        -------
        ModalBasis
            Mass-normalised over the full rail. Metadata adds ``max_order`` (N), ``shortest_wavelength_m``
            (lambda_min), ``n_modes_above_max_order`` (modes below f_max of orders n > N, not in the
            basis), ``axial_orders`` (n per mode) and
            ``pad_layout`` (station offsets, foot-node y and each pad node's tributary share of a
            uniform pad pressure: consistent quadratic-edge weights over y times 1 / pad_stations).
            With ``residual_positions_m``: ``residual_flexibility`` = {``node_set``:
            "running_surface", ``positions_m``, ``matrix_m_N`` (n_c x n_c), ``shortest_wavelength_m``,
            ``max_order``, ``near_field``, ``near_field_hz`` (None with "include"), ``solve_time_s``}.
            The rail line (`ModalBasis.rows_at`, `ModalBasis.residual_at`, exact at any x):
            ``metadata["rail_line"]`` = {``kind``: "sine", ``length_m``, ``ends``, ``points`` (the
            Fig. 8a points), ``residual``}; ``arrays``: ``line_wavenumbers_rad_m``, ``line_phases_rad``,
            ``line_section_shapes`` (5, 3, n_modes) and with ``residual_positions_m`` the harmonic
            terms of `residual_terms` (``line_residual_*``).
        """
        checks.choice("support", support, SUPPORTS)
        checks.choice("residual_near_field", residual_near_field, NEAR_FIELD)
        wavelength, max_order = axial_cutoff(self.section, self.length_m, residual_shortest_wavelength_m, self.ends)
        near_field_hz = None
        if residual_positions_m is not None and residual_near_field == "exclude":
            near_field_hz = float(near_field_frequency(self.section, wavelength) if residual_near_field_hz is None
                                  else checks.positive("residual_near_field_hz", residual_near_field_hz))
        rail = self.up_to_order(max_order)
        outputs = np.atleast_1d(checks.as_finite_array(
            "output_positions_m", self.length_m / 2 if output_positions_m is None else output_positions_m))
        missing = [p for p in (*SECTION_POINTS, "foot_bottom") if p not in self.section.node_sets]
        if missing:
            raise InputError(f"section: node sets {missing} missing (a rail section mesh has them)")
        coordinates = self.section.coordinates
        requests = {name: (outputs, np.repeat(coordinates[self.section.node_sets[name]], outputs.size, axis=0))
                    for name in SECTION_POINTS}
        pad_layout = None
        if pad_positions_m is not None:
            pad_requests, pad_layout = self._pad_requests(pad_positions_m, pad_length_m, support, pad_stations)
            requests.update(pad_requests)
        sizes = np.cumsum([0] + [x.size for x, _ in requests.values()])
        sets = {name: np.arange(start, stop) for name, start, stop in zip(requests, sizes[:-1], sizes[1:])}
        sets["running_surface"] = sets["railhead"]
        x_all = np.concatenate([x for x, _ in requests.values()])
        points_all = np.concatenate([p for _, p in requests.values()])
        orders = [int(n) for n in rail.orders]
        inputs = {"section": self.section.metadata, "length_m": float(self.length_m), "ends": self.ends,
                  "max_order": max_order,
                  "f_max_hz": float(self.f_max_hz), "include_rigid_axial": bool(self.include_rigid_axial),
                  "material": {"youngs_modulus_Pa": self.section.youngs_modulus_Pa,
                               "poisson_ratio": self.section.poisson_ratio,
                               "density_kg_m3": self.section.density_kg_m3},
                  "output_positions_m": outputs.tolist(), "support": support, "pad_layout": pad_layout,
                  "residual_positions_m": (None if residual_positions_m is None
                                           else np.atleast_1d(residual_positions_m).astype(float).tolist()),
                  "residual_shortest_wavelength_m": (None if residual_shortest_wavelength_m is None
                                                     else float(residual_shortest_wavelength_m)),
                  "residual_near_field": residual_near_field, "residual_near_field_hz": near_field_hz}
        metadata = {
            **inputs, "body": "rail", "model": "waveguide", "half": self.section.half,
            "profile": self.section.metadata.get("profile"),
            "section_size_m": self.section.metadata.get("section_size_m"),
            "n_modes": int(rail.n_modes), "orders_used": sorted(set(orders)), "axial_orders": orders,
            "shortest_wavelength_m": wavelength, "n_modes_above_max_order": int(self.n_modes - rail.n_modes),
            "solve_time_s": float(self.solve_time_s), "input_hash": input_hash(inputs),
        }
        metadata["rail_line"] = {"kind": "sine", "length_m": float(self.length_m), "ends": self.ends,
                                 "points": list(SECTION_POINTS), "residual": residual_positions_m is not None}
        arrays = {"line_wavenumbers_rad_m": rail.wavenumbers_rad_m, "line_phases_rad": rail.phases_rad,
                  "line_section_shapes": np.concatenate([rail.section_values(name) for name in SECTION_POINTS])}
        if residual_positions_m is not None:
            started = time.perf_counter()
            positions = np.atleast_1d(checks.as_finite_array("residual_positions_m", residual_positions_m))
            if positions.ndim != 1 or np.any((positions < 0) | (positions > self.length_m)):
                raise InputError(f"residual_positions_m: must lie in [0, {self.length_m:g}] m")
            wavenumbers, phases, terms, _, _ = rail.residual_terms(residual_shortest_wavelength_m, residual_near_field,
                                                                   near_field_hz)
            matrix = sine_residual_matrix(positions, wavenumbers, phases, terms)
            arrays.update({"line_residual_wavenumbers_rad_m": wavenumbers, "line_residual_phases_rad": phases,
                           "line_residual_terms_m_N": terms})
            metadata["residual_flexibility"] = {
                "node_set": "running_surface", "positions_m": positions.tolist(), "matrix_m_N": matrix.tolist(),
                "shortest_wavelength_m": wavelength, "max_order": max_order, "near_field": residual_near_field,
                "near_field_hz": near_field_hz, "solve_time_s": time.perf_counter() - started}
        return ModalBasis(frequencies_hz=rail.frequencies_hz, shapes=rail.shapes_at(x_all, points_all),
                          coordinates=np.column_stack([x_all, points_all]), node_sets=sets,
                          mode_classes=rail.mode_classes, metadata=metadata, arrays=arrays)

    def _pad_requests(self, pad_positions_m, pad_length_m, support, pad_stations):
        """{``pad_<k>``: (x (m,), section points (m, 2))} and the layout description."""
        centres = np.atleast_1d(checks.as_finite_array("pad_positions_m", pad_positions_m))
        if support == "point":
            if np.any((centres < 0) | (centres > self.length_m)):
                raise InputError(f"pad_positions_m: must lie in [0, {self.length_m:g}] m")
            foot = self.section.coordinates[self.section.node_sets["foot"]]
            return ({f"pad_{k}": (centres[k:k + 1], foot) for k in range(centres.size)},
                    {"centres_m": centres.tolist(), "nodes_per_pad": 1})
        length = float(checks.positive("pad_length_m", pad_length_m))
        n_stations = int(checks.positive("pad_stations", pad_stations))
        if not self.periodic and (np.any(centres - length / 2 < 0) or np.any(centres + length / 2 > self.length_m)):
            raise InputError(f"pad_positions_m: each pad (length {length:g} m) must lie on the rail "
                             f"[0, {self.length_m:g}] m")
        offsets = (np.arange(n_stations) + 0.5) / n_stations * length - length / 2
        foot_y, weights = self._foot_bottom_line()
        face = np.column_stack([np.tile(foot_y, n_stations), np.zeros(n_stations * foot_y.size)])
        requests = {f"pad_{k}": (np.repeat(c + offsets, foot_y.size), face) for k, c in enumerate(centres)}
        return requests, {"centres_m": centres.tolist(), "length_m": length, "nodes_per_pad": int(face.shape[0]),
                          "station_offsets_m": offsets.tolist(), "foot_nodes_y_m": foot_y.tolist(),
                          "node_weights": np.tile(weights / n_stations, n_stations).tolist()}

    def _foot_bottom_line(self):
        """y of the foot-bottom nodes over the full width (mirrored for a half section), ascending, and
        their tributary widths as fractions (consistent load of a uniform line pressure)."""
        coordinates = self.section.coordinates
        nodes = self.section.node_sets["foot_bottom"]
        y = np.sort(coordinates[nodes, 0])
        if self.section.half:
            y = np.concatenate([-y[::-1][y[::-1] > _NODE_MATCH_M], y])
        # consecutive triples (corner, mid-side, corner) are quadratic edges: weights 1/6, 4/6, 1/6
        if y.size % 2 != 1:
            raise SolverError("section mesh: the foot bottom is not a chain of quadratic edges")
        widths = y[2::2] - y[:-2:2]
        weights = np.zeros(y.size)
        np.add.at(weights, np.arange(0, y.size - 2, 2), widths / 6)
        np.add.at(weights, np.arange(1, y.size - 1, 2), 4 * widths / 6)
        np.add.at(weights, np.arange(2, y.size, 2), widths / 6)
        return y, weights / weights.sum()


def waveguide_modes(section, length_m, f_max_hz, include_rigid_axial=False, max_order=None, ends="pinned"):
    """All modes below ``f_max_hz`` of a pinned prismatic rail, or of a ring rail, one section problem per
    order n.

    Parameters
    ----------
    section : SectionMatrices
    length_m : float, rail length, m (a ring: its circumference)
    f_max_hz : float, highest frequency kept, Hz
    include_rigid_axial : bool
        Keep the 0 Hz rigid axial translation (n = 0, U_x = const); excluded by default.
    max_order : int or None
        Highest axial order solved (the rail's N of `axial_cutoff`); None: all orders (the 3D rail).
    ends : {"pinned", "periodic"}
        "pinned": shear-diaphragm ends, k = n pi / L, phase 0 (module docstring). "periodic": a closed
        (ring) rail of circumference L, k = 2 pi n / L; each section mode of an order n >= 1 gives two
        rail modes, phases 0 (u_z ~ sin k x) and pi / 2 (u_z ~ cos k x); n = 0 gives the axial problem
        (phase 0, u_x = U_x) and the transverse plane-strain problem (phase pi / 2, u_y, u_z = U_y, U_z,
        with the rigid section motions at 0 Hz, class ``rigid_body``: the vertical translation for a half
        section, and the lateral one and the roll for a full section). Ring order n is the pinned order
        2 n of the same length (same k).

    Returns
    -------
    WaveguideModes
        Orders n = 0, 1, 2, ... (up to ``max_order``) are solved until an order has no mode below
        f_max. This assumes that the lowest branch rises with k beyond that point; the tests check by
        Sturm counts, for the CHN60 rail to 7.5 kHz, that no order up to 1.5 times the last has a mode
        below f_max.
    """
    length = float(checks.positive("length_m", length_m))
    checks.choice("ends", ends, WAVEGUIDE_ENDS)
    eigenvalue_max = (2 * np.pi * float(checks.positive("f_max_hz", f_max_hz))) ** 2
    last_order = _ORDER_LIMIT if max_order is None else int(checks.non_negative("max_order", max_order))
    periodic = ends == "periodic"
    step = (2 if periodic else 1) * np.pi / length
    started = time.perf_counter()
    orders, phases, values, shapes, rigid = [], [], [], [], []
    n, n_found = 0, 8
    while True:
        # (phases, which DOFs) of the section problems of order n
        problems = [((0.0,), "axial")] if n == 0 else [((0.0, np.pi / 2) if periodic else (0.0,), "all")]
        if n == 0 and periodic:
            problems.append(((np.pi / 2,), "transverse"))
        found = 0
        for family, components in problems:
            stiffness, mass, dofs = section.order_problem(n * step, axial_only=components == "axial",
                                                          transverse_only=components == "transverse")
            lam, vectors = _eigenpairs_below(stiffness, mass, eigenvalue_max, n_found + 4)
            zero = np.zeros(lam.size, dtype=bool)
            if components == "axial":
                if lam.size == 0 or abs(lam[0]) > 1e-6 * eigenvalue_max:
                    raise SolverError("waveguide_modes: the n = 0 problem lacks its rigid axial translation")
                lam[0] = 0.0                                    # the first is U_x = const at 0 Hz
                zero[0] = True
                if not include_rigid_axial:
                    lam, vectors, zero = lam[1:], vectors[:, 1:], zero[1:]
            elif components == "transverse":
                zero = np.abs(lam) <= 1e-6 * eigenvalue_max     # the rigid section motions
                lam[zero] = 0.0
            found += lam.size
            # 3D modal mass: int sin^2 = int cos^2 = L/2 (n >= 1), int 1 = L (n = 0); x2 for a half section
            rail_mass = (length if n == 0 else length / 2) * (2 if section.half else 1)
            vectors = vectors / np.sqrt(rail_mass * np.einsum("im,im->m", vectors, mass @ vectors))
            for phase in family:
                orders.append(np.full(lam.size, n))
                phases.append(np.full(lam.size, phase))
                values.append(lam)
                rigid.append(zero)
                shapes.append(section.fields(vectors, dofs))
        if n > 0 and found == 0:
            break
        n_found = max(found // len(problems[0][0]), 1)
        n += 1
        if n > last_order:
            if max_order is not None:
                break
            raise SolverError(f"waveguide_modes: no end to the orders below {f_max_hz:g} Hz")
    values = np.concatenate(values)
    order = np.argsort(values, kind="stable")
    section_shapes = np.concatenate(shapes, axis=-1)[..., order]
    classes = section.classify(section_shapes).classes
    for m in np.flatnonzero(np.concatenate(rigid)[order]):
        classes[m] = "rigid_body"                           # 0 Hz
    return WaveguideModes(section=section, length_m=length, orders=np.concatenate(orders)[order],
                          frequencies_hz=np.sqrt(np.maximum(values[order], 0.0)) / (2 * np.pi),
                          section_shapes=section_shapes, mode_classes=classes, f_max_hz=float(f_max_hz),
                          include_rigid_axial=bool(include_rigid_axial), solve_time_s=time.perf_counter() - started,
                          max_order=None if max_order is None else last_order, ends=ends,
                          phases_rad=np.concatenate(phases)[order])


def waveguide_rail_basis(profile="chn60", length_m=30.0, section_size_m=0.008, f_max_hz=7500.0, half=True,
                         pad_positions_m=None, pad_length_m=0.15, support="surface", output_positions_m=None,
                         pad_stations=PAD_STATIONS, residual_positions_m=None, residual_shortest_wavelength_m=None,
                         residual_near_field="exclude", residual_near_field_hz=None, ends="pinned"):
    """Modal basis of a long pinned rail by the waveguide method (module docstring).

    Parameters
    ----------
    profile : str or SectionMatrices
        Rail name (outline and rail file, as `waveguide_section_matrices`) or ready section matrices
        (which carry their own element size and half/full choice).
    length_m : float, rail length, m
    section_size_m : float, section element size, m
    f_max_hz : float, modes up to this frequency, Hz (1.5 x 5 kHz by default)
    half : bool, half section (symmetric family only)
    pad_positions_m, pad_length_m, support, output_positions_m, pad_stations, residual_positions_m,
    residual_shortest_wavelength_m, residual_near_field, residual_near_field_hz : as `WaveguideModes.basis`
        (``residual_shortest_wavelength_m`` also sets the rail's highest axial order N)
    ends : {"pinned", "periodic"}
        Shear-diaphragm ends, or a ring rail of circumference ``length_m`` (`waveguide_modes`): pads every
        L / N make it periodic, positions may be any x (wrapped) and a pad may straddle x = 0; the ring's
        residual flexibility is uniform along it, and only ``residual_near_field="exclude"`` is available.

    Returns
    -------
    ModalBasis
        The modes below f_max of the orders n <= N. Metadata: body "rail", model "waveguide", ends,
        n_modes, max_order N, the orders used, the section mesh, timings (s) and ``input_hash``.
    """
    started = time.perf_counter()
    section = _section_or_profile(profile, section_size_m, half)
    section_time = time.perf_counter() - started
    length = float(checks.positive("length_m", length_m))
    checks.choice("ends", ends, WAVEGUIDE_ENDS)
    modes = waveguide_modes(section, length, f_max_hz, ends=ends,
                            max_order=axial_cutoff(section, length, residual_shortest_wavelength_m, ends)[1])
    basis = modes.basis(output_positions_m=output_positions_m, pad_positions_m=pad_positions_m,
                        pad_length_m=pad_length_m, support=support, pad_stations=pad_stations,
                        residual_positions_m=residual_positions_m,
                        residual_shortest_wavelength_m=residual_shortest_wavelength_m,
                        residual_near_field=residual_near_field, residual_near_field_hz=residual_near_field_hz)
    basis.metadata.update({"section_time_s": section_time, "total_time_s": time.perf_counter() - started})
    return basis
