"""The one module that imports Exudyn: our models translated into Exudyn items, and FE imports.

Sections
--------
1. FEM interface from our own matrices (``exudyn.FEM.FEMinterface`` filled by hand)
2. Linear modal bodies (``ObjectGenericODE2``: M = I, K = diag(omega^2), modal damping; paper Eq. 13-14, 22-23)
3. Floating-frame (FFRF) bodies with the frame fixed (``ObjectFFRFreducedOrder``), e.g. to cross-check 2.
4. Import of ANSYS and Abaqus matrices into a `ModalBasis`
5. Time integration of a coupled system: rigid bodies (vertical, pitch, roll free), modal or FFRF
   bodies, and one vectorised force callback over all of them (generalized-alpha, modified Newton)

Exudyn's camelCase stays inside this module. Node and object numbers returned here are Exudyn's
typed indices; ``mbs`` stays available to power users.
"""

import dataclasses
from pathlib import Path

import exudyn as exu
import exudyn.FEM as exu_fem
import exudyn.itemInterface as eii
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from . import checks
from .errors import InputError, SolverError
from .modal.basis import ModalBasis, input_hash
from .modal.beam import frequencies_hz, lowest_modes

#: Imported modes with omega^2 below this fraction of ||K|| / ||M|| (an estimate of the largest
#: eigenvalue) are classed ``rigid_body``; round-off leaves zero modes near 1e-16 of it.
RIGID_FRACTION = 1e-10


# --------------------------------------------------------------------------------------------------
# 1. FEM interface from matrices
# --------------------------------------------------------------------------------------------------

def fem_interface_from_matrices(nodes_m, mass_matrix, stiffness_matrix, elements=None):
    """An ``exudyn.FEM.FEMinterface`` holding our own mesh and matrices.

    Parameters
    ----------
    nodes_m : (n_nodes, 3) node positions, m
    mass_matrix, stiffness_matrix : (3 n_nodes, 3 n_nodes) matrices, DOFs (u_x, u_y, u_z) per node
    elements : dict of Exudyn element type ('Hex8', 'Tet4', 'Hex20', 'Tet10') -> (n_el, k) node
        indices (0-based), or None; with elements, surface triangles are built for visualisation

    Returns
    -------
    exudyn.FEM.FEMinterface
    """
    nodes = np.asarray(nodes_m, dtype=float)
    if nodes.ndim != 2 or nodes.shape[1] != 3:
        raise InputError(f"nodes_m: must have shape (n_nodes, 3), got {nodes.shape}")
    for name, matrix in (("mass_matrix", mass_matrix), ("stiffness_matrix", stiffness_matrix)):
        if matrix.shape != (3 * len(nodes), 3 * len(nodes)):
            raise InputError(f"{name}: must be ({3 * len(nodes)}, {3 * len(nodes)}) for {len(nodes)} nodes "
                             f"with 3 DOFs each, got {matrix.shape}")
    fem = exu_fem.FEMinterface()
    fem.nodes = {"Position": nodes}
    fem.massMatrix = scipy.sparse.csr_matrix(mass_matrix)
    fem.stiffnessMatrix = scipy.sparse.csr_matrix(stiffness_matrix)
    if elements:
        fem.elements = [{"Name": "elements", **{kind: np.asarray(conn, dtype=int) for kind, conn in elements.items()}}]
        fem.VolumeToSurfaceElements()
    return fem


# --------------------------------------------------------------------------------------------------
# 2. Linear modal bodies
# --------------------------------------------------------------------------------------------------

def _sparse_container(matrix):
    container = exu.MatrixContainer()
    container.SetWithSparseMatrix(scipy.sparse.csr_matrix(matrix), useDenseMatrix=False)
    return container


@dataclasses.dataclass(frozen=True)
class ModalBody:
    """Exudyn items of a modal body: the ``NodeGenericODE2`` of the modal coordinates and its object."""

    node: object
    object: object
    n_modes: int

    def ode2_indices(self, mbs):
        """(n_modes,) global ODE2 coordinate indices of the modal coordinates (after ``mbs.Assemble()``)."""
        offset = mbs.GetNodeODE2Index(self.node)
        return np.arange(offset, offset + self.n_modes)


def add_modal_body(mbs, basis, damping_ratio=0.0, modal_force=None, initial_coordinates=None,
                   initial_velocities=None):
    """Add a linear modal body ``q'' + 2 zeta omega q' + omega^2 q = f`` (paper Eq. 13, 22).

    Parameters
    ----------
    mbs : exudyn MainSystem
    basis : ModalBasis (mass-normalised, so M = I)
    damping_ratio : modal damping ratio zeta, scalar or (n_modes,), >= 0
    modal_force : (n_modes,) constant generalized force ``Phi^T F``, N m/sqrt(kg), or None
    initial_coordinates, initial_velocities : (n_modes,) initial q (sqrt(kg), as u = Phi q with Phi in
        m/sqrt(kg)) and q' (sqrt(kg)/s), or None (zero)

    Returns
    -------
    ModalBody
    """
    n = basis.n_modes
    zeta = np.broadcast_to(checks.non_negative("damping_ratio", damping_ratio), (n,))
    vectors = {}
    for name, value in (("modal_force", modal_force), ("initial_coordinates", initial_coordinates),
                        ("initial_velocities", initial_velocities)):
        vector = np.zeros(n) if value is None else checks.as_finite_array(name, value)
        if vector.shape != (n,):
            raise InputError(f"{name}: must have shape ({n},) (one entry per mode), got {vector.shape}")
        vectors[name] = vector.tolist()
    omega = basis.omega_rad_s
    node = mbs.AddNode(eii.NodeGenericODE2(numberOfODE2Coordinates=n, referenceCoordinates=[0.0] * n,
                                           initialCoordinates=vectors["initial_coordinates"],
                                           initialCoordinates_t=vectors["initial_velocities"]))
    body = mbs.AddObject(eii.ObjectGenericODE2(
        nodeNumbers=[node], massMatrix=_sparse_container(scipy.sparse.identity(n)),
        stiffnessMatrix=_sparse_container(scipy.sparse.diags(omega**2)),
        dampingMatrix=_sparse_container(scipy.sparse.diags(2 * zeta * omega)),
        forceVector=vectors["modal_force"]))
    return ModalBody(node=node, object=body, n_modes=n)


# --------------------------------------------------------------------------------------------------
# 3. FFRF bodies
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FFRFBody:
    """Exudyn items of an ``ObjectFFRFreducedOrder``: frame node (RotationRxyz), modal node, object."""

    rigid_node: object
    modal_node: object
    object: object
    n_modes: int


def add_ffrf_body(mbs, fem, mode_matrix=None, position_m=(0.0, 0.0, 0.0), fix_frame=True,
                  stiffness_proportional_damping_s=0.0):
    """Add a reduced-order FFRF body, its frame node of type RotationRxyz, the frame fixed to ground.

    Parameters
    ----------
    mbs : exudyn MainSystem
    fem : FEMinterface with nodes, mass and stiffness matrices (`fem_interface_from_matrices`)
    mode_matrix : (3 n_nodes, n_modes) mode vectors over all FE DOFs (stored in ``fem.modeBasis``),
        or None to use the ``fem.modeBasis`` already there
    position_m : reference position of the frame, m
    fix_frame : constrain the 6 frame coordinates (locking the default Euler-parameter frame with 7
        constraints is singular, hence RotationRxyz)
    stiffness_proportional_damping_s : Rayleigh factor beta, s (damping = beta K_reduced)

    Returns
    -------
    FFRFBody
    """
    if mode_matrix is not None:
        fem.modeBasis = {"matrix": np.asarray(mode_matrix, dtype=float), "type": "NormalModes"}
    if "matrix" not in fem.modeBasis:
        raise InputError("mode_matrix: the FEM interface has no mode basis; pass mode_matrix")
    interface = exu_fem.ObjectFFRFreducedOrderInterface(fem, rigidBodyNodeType="NodeType.RotationRxyz")
    items = interface.AddObjectFFRFreducedOrder(mbs, positionRef=list(position_m),
                                                stiffnessProportionalDamping=stiffness_proportional_damping_s)
    if fix_frame:
        ground = mbs.AddNode(eii.NodePointGround())
        ground_marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        for coordinate in range(6):
            marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=items["nRigidBody"], coordinate=coordinate))
            mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[ground_marker, marker]))
    return FFRFBody(rigid_node=items["nRigidBody"], modal_node=items["nGenericODE2"],
                    object=items["oFFRFreducedOrder"], n_modes=interface.nModes)


# --------------------------------------------------------------------------------------------------
# 4. ANSYS / Abaqus import
# --------------------------------------------------------------------------------------------------

def _read(what, path, reader):
    """Run ``reader(str(path))``; a missing or malformed file becomes an `InputError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what}: not found: {path}")
    try:
        return reader(str(path))
    except (OSError, ValueError, IndexError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{what}: unreadable {path}: {type(exc).__name__}: {exc}") from None


#: FE export formats the package reads, and the file keys of each (``elements`` optional).
FE_FORMATS = {"ansys": ("mass", "stiffness", "nodes", "mapping", "elements"), "abaqus": ("input", "mass", "stiffness")}


def read_fe_model(source, files, nodes_only=False, type_name="Part"):
    """Node positions and matrices of an ANSYS or Abaqus export, read with Exudyn's FEMinterface readers.

    Parameters
    ----------
    source : "ansys" or "abaqus"
    files : file key of `FE_FORMATS` -> path (the files of `basis_from_ansys` / `basis_from_abaqus`); a missing
        or malformed file is an `InputError` naming it
    nodes_only : read the nodes only (a quick check before the matrices)
    type_name : Abaqus: the keyword of the block holding the nodes ("Part" or "Instance")

    Returns
    -------
    nodes : (n_nodes, 3) positions, m (node k is node number k + 1 of the files)
    stiffness, mass : (3 n_nodes, 3 n_nodes) csr_matrix, N/m and kg, DOFs (u_x, u_y, u_z) per node (not
        returned with ``nodes_only``)
    """
    fem = exu_fem.FEMinterface()
    if checks.choice("source", source, tuple(FE_FORMATS)) == "ansys":
        _read("nodes file", files["nodes"], fem.ReadNodalCoordinatesFromAnsys)
        if not nodes_only:
            mapping = files["mapping"]
            _read("mapping file", mapping, exu_fem.ReadMatrixDOFmappingVectorFromAnsysTxt)
            _read("mass file", files["mass"], lambda p: fem.ReadMassMatrixFromAnsys(p, str(mapping)))
            _read("stiffness file", files["stiffness"], lambda p: fem.ReadStiffnessMatrixFromAnsys(p, str(mapping)))
            if files.get("elements") is not None:
                _read("elements file", files["elements"], fem.ReadElementsFromAnsys)
    else:
        _read("input file", files["input"], lambda p: fem.ImportFromAbaqusInputFile(p, typeName=type_name))
        if not nodes_only:
            _read("mass file", files["mass"], fem.ReadMassMatrixFromAbaqus)
            _read("stiffness file", files["stiffness"], fem.ReadStiffnessMatrixFromAbaqus)
    nodes = fem.GetNodePositionsAsArray()
    if nodes_only:
        return nodes
    n_nodes = len(nodes)
    for name, matrix in (("mass", fem.massMatrix), ("stiffness", fem.stiffnessMatrix)):
        if matrix.shape != (3 * n_nodes, 3 * n_nodes):
            raise InputError(f"{name} file: {files[name]}: matrix is {matrix.shape}, expected "
                             f"{(3 * n_nodes, 3 * n_nodes)} for {n_nodes} nodes with 3 DOFs")
    return nodes, scipy.sparse.csr_matrix(fem.stiffnessMatrix), scipy.sparse.csr_matrix(fem.massMatrix)


def _basis_from_fem(source, files, n_modes, f_max_hz, node_sets, fixed_nodes, type_name="Part"):
    """Solve the imported model and package it as a `ModalBasis` (see `basis_from_ansys`)."""
    nodes, stiffness_matrix, mass_matrix = read_fe_model(source, files, type_name=type_name)
    n_nodes = len(nodes)
    as_nodes = lambda value: np.unique(np.asarray(value, dtype=np.int64))  # noqa: E731
    fixed = as_nodes([] if fixed_nodes is None else fixed_nodes)
    sets = {"all": np.arange(n_nodes)} if node_sets is None else {k: as_nodes(v) for k, v in node_sets.items()}
    for name, indices in {"fixed_nodes": fixed, **sets}.items():
        if indices.size and (indices.min() < 0 or indices.max() >= n_nodes):
            raise InputError(f"{name}: node indices must lie in [0, {n_nodes - 1}], "
                             f"got {indices.min()}..{indices.max()}")
    free = np.setdiff1d(np.arange(3 * n_nodes), (3 * fixed[:, None] + np.arange(3)).ravel())
    stiffness = stiffness_matrix[free][:, free]
    mass = mass_matrix[free][:, free]
    omega2, modes = lowest_modes(stiffness, mass, n_modes, f_max_hz)
    full = np.zeros((3 * n_nodes, omega2.size))
    full[free] = modes
    stored = np.unique(np.concatenate(list(sets.values())))
    scale = scipy.sparse.linalg.norm(stiffness) / scipy.sparse.linalg.norm(mass)
    classes = ["rigid_body" if w2 < RIGID_FRACTION * scale else "mixed" for w2 in omega2]
    inputs = {"source": source, "files": {k: str(v) for k, v in files.items()}, "n_modes": n_modes,
              "f_max_hz": f_max_hz, "fixed_nodes": fixed.tolist(),
              "node_sets": {k: v.tolist() for k, v in sets.items()}}
    metadata = {**inputs, "body": "imported", "model": source, "n_dof": int(free.size), "n_nodes": int(n_nodes),
                "input_hash": input_hash(inputs)}
    return ModalBasis(frequencies_hz=frequencies_hz(omega2), shapes=full.reshape(n_nodes, 3, -1)[stored],
                      coordinates=nodes[stored], node_sets={k: np.searchsorted(stored, v) for k, v in sets.items()},
                      mode_classes=classes, metadata=metadata)


def basis_from_ansys(mass_file, stiffness_file, nodes_file, elements_file=None, *, mapping_file, n_modes=None,
                     f_max_hz=None, node_sets=None, fixed_nodes=None):
    """Modal basis of a model exported from ANSYS (read with Exudyn's FEMinterface readers).

    Parameters
    ----------
    mass_file, stiffness_file : Matrix Market files from APDL ``*SMAT ... *EXPORT,...,MMF`` ('%' comment
        lines, a size line ``n n nnz``, then ``i j value`` 1-based, one triangle of the symmetric matrix)
    nodes_file : node coordinates as exported by a named selection: one header line, then
        ``number x y z`` per line (decimal commas allowed), m
    elements_file : elements (header, then ``number type n1 n2 ...``), or None; used for surfaces only
    mapping_file : the DOF mapping vector that Exudyn's ANSYS matrix readers require (Matrix Market
        array ``n 1``, then one node number per line: matrix DOF block i belongs to that node; 3 DOFs
        per node); keyword-only
    n_modes, f_max_hz : number of modes, or all modes up to f_max_hz (exactly one)
    node_sets : name -> node indices (0-based, in the order of increasing node number) to store, or
        None to store every node (set ``all``)
    fixed_nodes : node indices whose 3 DOFs are clamped, or None (the model as exported)

    Returns
    -------
    ModalBasis with mode classes ``rigid_body`` (omega^2 below `RIGID_FRACTION` of the spectrum
    scale) or ``mixed``
    """
    files = {"mass": mass_file, "stiffness": stiffness_file, "mapping": mapping_file, "nodes": nodes_file,
             "elements": elements_file}
    return _basis_from_fem("ansys", files, n_modes, f_max_hz, node_sets, fixed_nodes)


def basis_from_abaqus(input_file, mass_file, stiffness_file, n_modes=None, f_max_hz=None, node_sets=None,
                      fixed_nodes=None, type_name="Part"):
    """Modal basis of an Abaqus model: nodes and elements from the ``.inp``, matrices from ``.mtx``.

    Parameters
    ----------
    input_file : Abaqus input file; the first ``*<type_name>`` block must be followed by ``*Node``
        and one ``*Element, type=C3D4|C3D8(R)|C3D10|C3D20(R)`` block (a single part or instance)
    mass_file, stiffness_file : ``*MATRIX OUTPUT, FORMAT=COORDINATE`` files: ``row column value``
        per line, 1-based global DOF numbers (3 per node), both triangles
    n_modes, f_max_hz, node_sets, fixed_nodes : see `basis_from_ansys`
    type_name : "Part" or "Instance", the keyword of the block holding the nodes

    Returns
    -------
    ModalBasis
    """
    files = {"input": input_file, "mass": mass_file, "stiffness": stiffness_file}
    return _basis_from_fem("abaqus", files, n_modes, f_max_hz, node_sets, fixed_nodes, type_name)


# --------------------------------------------------------------------------------------------------
# 5. Time integration of a coupled system
# --------------------------------------------------------------------------------------------------

#: Exudyn coordinates (of a NodeRigidBodyRxyz: ux, uy, uz, rx, ry, rz) of our rigid-body DOFs
#: (z, pitch, roll): small rotations move a point (x, y) by uz - x ry + y rx, as `cvts_mbs.vehicle`.
RIGID_FREE_COORDINATES = (2, 4, 3)
#: Locked coordinates of each rigid body: x, y, yaw.
RIGID_LOCKED_COORDINATES = (0, 1, 5)


@dataclasses.dataclass(frozen=True)
class RigidBodySpec:
    """A rigid body with vertical, pitch and roll free: mass (kg), inertia (I_roll, I_pitch, I_yaw)
    about its centre of mass (kg m^2), initial (z m, pitch rad, roll rad)."""

    mass_kg: float
    inertia_kg_m2: tuple
    initial: tuple


@dataclasses.dataclass(frozen=True)
class ModalBodySpec:
    """A linear modal body q'' + c q' + omega^2 q = f: ``omega_rad_s`` (n,), ``damping_s`` (n,) the
    modal damping coefficients c (2 zeta omega, 1/s), ``initial`` (n,) q at t = 0. With ``fem`` (a
    FEMinterface whose ``modeBasis`` holds the same mass-normalised modes) the body is built as an
    ``ObjectFFRFreducedOrder`` with its frame fixed (the reference representation); the damping is
    then ``beta K`` with ``beta = stiffness_damping_s`` and must match ``damping_s = beta omega^2``."""

    omega_rad_s: np.ndarray
    damping_s: np.ndarray
    initial: np.ndarray
    fem: object = None
    stiffness_damping_s: float = 0.0


#: Time integrators of `integrate_coupled`: Exudyn's generalized-alpha (implicit, second order, modified
#: Newton) and its classical Runge-Kutta RK44 (explicit, fourth order, five force evaluations per step with
#: the end-of-step accelerations).
INTEGRATORS = {"generalized-alpha": exu.DynamicSolverType.GeneralizedAlpha, "rk4": exu.DynamicSolverType.RK44}
#: Integrator names that run Exudyn's implicit solver as Newmark's method (``newmark``: (beta, gamma)).
NEWMARK = {"newmark": exu.DynamicSolverType.GeneralizedAlpha}


class _Stop(Exception):
    """Raised inside a callback to end the run; carries the message for SolverError."""


def integrate_coupled(rigid_bodies, flexible_bodies, force, post_step, step_s, n_steps, spectral_radius=0.9,
                      relative_tolerance=1e-4, absolute_tolerance=1e-3, jacobian_diagonal=None,
                      integrator="generalized-alpha", jacobian=None, newmark=None):
    """Integrate the coupled system over ``n_steps`` steps of ``step_s`` from rest at the initial state.

    Coordinates seen by the callbacks (one vector, "model order"): (z, pitch, roll) of each rigid body,
    then the modal coordinates of each flexible body, in the order given.

    Parameters
    ----------
    rigid_bodies : list of `RigidBodySpec`
    flexible_bodies : list of `ModalBodySpec`
    force : callable (q, v, t) -> (n,) generalized forces (N, N m, N sqrt(kg)/... per coordinate) of all
        force elements and gravity, evaluated for trial states (no state change); it may raise
        `SolverError` (e.g. a non-finite value), which ends the run
    post_step : callable (q, v, a, t) -> bool, once per accepted step; False ends the run
    step_s : time step, s
    n_steps : number of steps
    spectral_radius : generalized-alpha rho_infinity (numerical damping of the highest modes)
    jacobian_diagonal : (stiffness, damping), each (n,) in model order: diagonals of the force elements'
        stiffness and damping for the Newton iteration matrix, or None (zero)
    jacobian : (stiffness, damping), each (n, n) in model order, the whole matrices instead (for a small
        system, e.g. the co-simulation's vehicle), or None
    relative_tolerance, absolute_tolerance : Newton tolerances on the residual (relative to the step's
        initial residual, and absolute in the units of the generalized forces, N): a system at rest has
        only round-off residuals (~1e-11 of the static forces), which the absolute floor accepts (the
        solvers' defaults and what they change: `cvts_mbs.solvers.time_domain.NEWTON_TOLERANCES`)
    integrator : one of `INTEGRATORS` or "newmark"; with "rk4" ``force`` is also called at the stage times inside
        the step (t_{n-1} + h/2), and the Newton settings and ``jacobian_diagonal`` are not used
    newmark : with "newmark", its (beta, gamma): the implicit solver as Newmark's method (no alpha terms)

    Generalized-alpha with modified Newton and the sparse (Eigen) solver; the Jacobian of ``force`` is
    taken as its diagonal (or zero): M / (beta h^2) dominates the force elements' stiffness at the time
    steps used (h = 1e-5 s: 4e10 per unit modal mass against <= 1e8 for the contacts and pads), so Newton
    converges in a few iterations (checked on every step by Exudyn's tolerance).

    Returns the number of accepted steps; raises `SolverError` with the reason if the run stopped early.
    """
    solver_type = (INTEGRATORS | NEWMARK)[checks.choice("integrator", integrator, tuple(INTEGRATORS | NEWMARK))]
    if (integrator in NEWMARK) != (newmark is not None):
        raise InputError("newmark: (beta, gamma) are needed with the newmark integrator and only with it")
    newton = solver_type == exu.DynamicSolverType.GeneralizedAlpha
    exu.config.printToConsole = False
    container = exu.SystemContainer()
    mbs = container.AddSystem()
    ground = mbs.AddNode(eii.NodePointGround())
    ground_marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    nodes, order, offset = [], [], 0
    for body in rigid_bodies:
        initial = [0.0] * 6
        for coordinate, value in zip(RIGID_FREE_COORDINATES, body.initial):
            initial[coordinate] = float(value)
        node = mbs.AddNode(eii.NodeRigidBodyRxyz(referenceCoordinates=[0.0] * 6, initialCoordinates=initial))
        inertia = list(body.inertia_kg_m2) + [0.0, 0.0, 0.0]
        mbs.AddObject(eii.ObjectRigidBody(mass=body.mass_kg, inertia=inertia, nodeNumber=node))
        for coordinate in RIGID_LOCKED_COORDINATES:
            marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))
            mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[ground_marker, marker]))
        nodes.append(node)
        order += [offset + c for c in RIGID_FREE_COORDINATES]
        offset += 6
    for body in flexible_bodies:
        n = body.omega_rad_s.size
        if body.fem is None:
            node = mbs.AddNode(eii.NodeGenericODE2(numberOfODE2Coordinates=n, referenceCoordinates=[0.0] * n,
                                                   initialCoordinates=list(map(float, body.initial)),
                                                   initialCoordinates_t=[0.0] * n))
            mbs.AddObject(eii.ObjectGenericODE2(
                nodeNumbers=[node], massMatrix=_sparse_container(scipy.sparse.identity(n)),
                stiffnessMatrix=_sparse_container(scipy.sparse.diags(body.omega_rad_s**2)),
                dampingMatrix=_sparse_container(scipy.sparse.diags(body.damping_s))))
        else:
            ffrf = add_ffrf_body(mbs, body.fem, stiffness_proportional_damping_s=body.stiffness_damping_s)
            node = ffrf.modal_node
            mbs.SetNodeParameter(node, "initialCoordinates", list(map(float, body.initial)))
        nodes.append(node)
        order += list(range(offset, offset + n))
        offset += n
    order = np.asarray(order)
    n_total = offset
    failure = []

    out = np.zeros(n_total)
    last_state = [None, None, None]   # (t, q, v) of the last evaluation: the accepted state at the step's end

    def current_state(data):
        # systemData returns numpy arrays of the current configuration: the same values as the lists q, q_t
        # of the force callback, ~70 us faster per call at n = 2100 than converting those lists
        return (np.asarray(data.GetODE2Coordinates())[global_order],
                np.asarray(data.GetODE2Coordinates_t())[global_order])

    def user_force(mbs_, t, item, q, q_t):
        try:
            q, v = current_state(mbs_.systemData)
            out[order] = force(q, v, t)
            last_state[:] = t, q, v
            return out.tolist()
        except SolverError as error:
            failure.append(str(error))
            raise _Stop() from error

    zero = _sparse_container(scipy.sparse.csr_matrix((n_total, n_total)))
    if jacobian is not None:
        matrices = [np.zeros((n_total, n_total)), np.zeros((n_total, n_total))]
        for target, given in zip(matrices, jacobian):
            target[np.ix_(order, order)] = given
    elif jacobian_diagonal is not None:
        matrices = [np.zeros(n_total), np.zeros(n_total)]
        for target, given in zip(matrices, jacobian_diagonal):
            target[order] = given
    containers = {}   # (factors) -> container: Exudyn asks with the same factors every step

    def user_jacobian(mbs_, t, item, q, q_t, f_ode2, f_ode2_t):
        if jacobian is None and jacobian_diagonal is None:
            return zero
        key = (f_ode2, f_ode2_t)
        if key not in containers:
            combined = f_ode2 * matrices[0] + f_ode2_t * matrices[1]
            containers[key] = _sparse_container(combined if jacobian is not None else scipy.sparse.diags(combined))
        return containers[key]

    mbs.AddObject(eii.ObjectGenericODE2(nodeNumbers=nodes, massMatrix=zero, stiffnessMatrix=zero,
                                        dampingMatrix=zero, forceUserFunction=user_force,
                                        jacobianUserFunction=user_jacobian))
    mbs.Assemble()
    indices = np.concatenate([np.arange(6) + mbs.GetNodeODE2Index(node) if k < len(rigid_bodies) else
                              np.arange(body.omega_rad_s.size) + mbs.GetNodeODE2Index(node)
                              for k, (node, body) in enumerate(zip(nodes, list(rigid_bodies) + list(flexible_bodies)))])
    global_order = indices[order]
    accepted = [0]

    def user_post_step(mbs_, t):
        if t < 0.5 * step_s:   # Exudyn also calls it once for the initial state: not a step
            return True
        data = mbs_.systemData
        if newton and last_state[0] == t:    # Newton ends with the residual at the accepted state
            q, v = last_state[1], last_state[2]
        else:
            q, v = current_state(data)
        a = np.asarray(data.GetODE2Coordinates_tt())[global_order]
        accepted[0] += 1
        try:
            return bool(post_step(q, v, a, t))
        except SolverError as error:
            failure.append(str(error))
            return False

    mbs.SetPostStepUserFunction(user_post_step)
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = int(n_steps)
    settings.timeIntegration.endTime = float(n_steps * step_s)
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.adaptiveStep = False   # the GL memory needs equal steps
    settings.timeIntegration.newton.useModifiedNewton = True
    settings.timeIntegration.newton.relativeTolerance = relative_tolerance
    settings.timeIntegration.newton.absoluteTolerance = absolute_tolerance
    settings.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    if newmark is not None:
        settings.timeIntegration.generalizedAlpha.useNewmark = True
        settings.timeIntegration.generalizedAlpha.newmarkBeta, settings.timeIntegration.generalizedAlpha.newmarkGamma = newmark
    settings.timeIntegration.generalizedAlpha.computeInitialAccelerations = True
    settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    settings.timeIntegration.explicit.computeEndOfStepAccelerations = True   # RK4: the post-step's accelerations
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = 1e30
    settings.show.computationTime = False
    settings.show.statistics = False
    try:
        mbs.SolveDynamic(settings, solverType=solver_type)
    except Exception as error:  # Exudyn raises its own error types; report ours when we caused it
        if failure:
            raise SolverError(failure[0]) from None
        raise SolverError(f"time integration failed at step {accepted[0]}: {error}") from None
    if failure:
        raise SolverError(failure[0])
    return accepted[0]
