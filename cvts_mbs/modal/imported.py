"""A rail from imported reduced FE modes (``rail_model = "imported"``): an ANSYS or Abaqus export of a solid rail
model (mass and stiffness matrices, nodes) and its node sets, made into the rail basis of the coupled model the way
the package's own 3D FE rail is (`cvts_mbs.modal.solid.track_rail_basis`, ``fe3d``).

The FE model: a straight rail along x from 0 to the track's rail length L (n_pads x pad_spacing_m), in metres, the
matrices as exported without supports; the end faces (the nodes at the smallest and largest x) are pinned as the
fe3d rail's (u_y, u_z held). Modes up to ``modes_f_max_hz`` by the fe3d rail's eigen solution (shift-invert block
Lanczos, `cvts_mbs.modal.solid`), the axial rigid translation and the modes of axial orders above 2 L / H left out
(H: the nodes' height range; `cvts_mbs.modal.solid.track_modes`).

The node sets file (TOML, `read_node_sets`) says where the coupled model reads and loads the rail. Each set is a
table with ``nodes``: one node number (1 .. n, as in the FE files) per point, or per point a list of node numbers
with ``weights`` (the point's value is sum_i w_i u_i; sum 1 per point; default equal weights). Sets:

=================  ============================================================================================
``railhead``       the running-surface centre line (points along x; axial orders, outputs)      required
``foot``           the foot-bottom centre line (points along x; end dampers, outputs)           required
``railhead_edge``, ``web``, ``foot_edge``  further section lines (outputs)                        optional
``pad_<k>``        the foot-bottom points of pad k (k = 0 .. n_pads - 1, ascending x), with      required
                   ``shares`` (each point's share of the pad, sum 1; default equal, paper Eq. 31)
``contacts_0``     one running-surface point per contact (wheelsets 1-4) on rail 0, at           required
                   lateral position +contact.lateral_offset_m; ``contacts_1`` rail 1, at -offset
``contact_loads``  per contact one load (its nodes and weights: a pressure's consistent nodal    required
                   load, unit total force) whose static correction is the contact's residual
                   flexibility (the fe3d rail's: a running-surface strip H / 2 long, 40 mm wide)
=================  ============================================================================================

For example (two points of pad 0, the first between three nodes)::

    [pad_0]
    nodes = [[101, 102, 103], [104]]
    weights = [[0.25, 0.5, 0.25], [1.0]]
    shares = [0.5, 0.5]

The contacts stay where the node sets put them (stationary contacts only: as the fe3d rail, the basis has no rail
line for moving ones); a vehicle or track with other contact positions needs other node sets.

Checks before any solution (one-line `InputError`): the files exist, the sets are there with node numbers of the
model, weights summing to 1, the contacts at the scenario's positions (1e-6 m), each pad's and load's centre at its
pad (within half the pad length) and contact (within H / 4), the nodes spanning x = 0 .. L and the FE mass per length
within 1 % of the rail file's (a check of units).

`export_fe3d_rail` writes the package's own fe3d rail in either format with its node sets (the test of this
module: the imported rail is the fe3d rail again); `write_ansys_files`, `write_abaqus_files` write any model.

Cost: Exudyn's readers parse the text files line by line in Python, ~3 us per matrix entry for ANSYS and ~1.6 us for
Abaqus (the 15741-DOF test rail's 3.4 M entries: 10.7 s and 5.4 s, measured), and hold the entries as Python lists
while reading; a model of 1e6 DOFs (~1.7e8 entries) is out of reach of the 2-core, 24 GB machine this was built on.
"""

from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .. import checks
from ..config import read_toml
from ..errors import InputError
from . import basis as basis_module
from . import profiles, solid

#: Lines of the node sets file that the imported rail needs, and those it may have.
REQUIRED_LINES = ("railhead", "foot")
OPTIONAL_LINES = ("railhead_edge", "web", "foot_edge")
#: A contact point lies at its contact (x, and y = the lateral offset) within this, m.
POSITION_TOLERANCE_M = 1e-6
#: The FE mass per length agrees with the rail file's within this fraction.
MASS_TOLERANCE = 0.01
#: Weights and shares sum to 1 within this.
SUM_TOLERANCE = 1e-9


# --------------------------------------------------------------------------------------------------------------
# node sets
# --------------------------------------------------------------------------------------------------------------

def read_node_sets(path, n_nodes, prefix=None):
    """The node sets file (module notes) as name -> {``nodes``: list of (k,) 0-based node indices per point,
    ``weights``: list of (k,) per point, ``shares``: (n_points,), default equal}; a broken rule is an `InputError`
    naming the file (after ``prefix``, e.g. the key that names it) and the set."""
    data = read_toml(path)
    sets = {}
    for name, table in data.items():
        where = f"{prefix or path}: {name}"
        if not isinstance(table, dict) or "nodes" not in table:
            raise InputError(f"{where}: must be a table with nodes (and weights, shares)")
        unknown = set(table) - {"nodes", "weights", "shares"}
        if unknown:
            raise InputError(f"{where}: unknown key {sorted(unknown)[0]!r} (known: nodes, weights, shares)")
        raw = table["nodes"]
        if not isinstance(raw, list) or not raw:
            raise InputError(f"{where}.nodes: must be a non-empty list of node numbers or of lists of them")
        nodes = [np.atleast_1d(np.asarray(point)) for point in raw]
        weights = table.get("weights")
        if weights is None:
            weights = [np.full(point.size, 1.0 / point.size) for point in nodes]
        elif not isinstance(weights, list) or len(weights) != len(nodes):
            raise InputError(f"{where}.weights: one list of weights per point ({len(nodes)}), got {weights!r:.80}")
        else:
            weights = [np.atleast_1d(np.asarray(w, dtype=float)) for w in weights]
        for k, (point, w) in enumerate(zip(nodes, weights)):
            if point.ndim != 1 or point.dtype.kind not in "iu" or w.shape != point.shape:
                raise InputError(f"{where}[{k}]: nodes must be node numbers with one weight each")
            if point.min() < 1 or point.max() > n_nodes:
                raise InputError(f"{where}[{k}]: node numbers must lie in 1..{n_nodes} (the FE model's), got "
                                 f"{point.min()}..{point.max()}")
            if abs(w.sum() - 1.0) > SUM_TOLERANCE:
                raise InputError(f"{where}[{k}]: weights must sum to 1, got {w.sum():.12g}")
        shares = table.get("shares")
        if shares is None:
            shares = np.full(len(nodes), 1.0 / len(nodes))
        else:
            shares = np.asarray(shares, dtype=float)
            if shares.shape != (len(nodes),) or abs(shares.sum() - 1.0) > SUM_TOLERANCE:
                raise InputError(f"{where}.shares: one share per point ({len(nodes)}) summing to 1")
        sets[name] = dict(nodes=[point.astype(np.int64) - 1 for point in nodes], weights=weights, shares=shares)
    return sets


def write_node_sets(path, sets, comment="node sets of an imported rail (cvts_mbs.modal.imported)"):
    """Write ``sets`` (name -> ``nodes``, ``weights`` per point as `read_node_sets` returns, 0-based; ``shares``
    optional) as a node sets file; floats as Python's shortest exact repr, so they read back exactly."""
    lines = [f"# {comment}", "# node numbers 1..n of the FE files; per point its nodes and weights", ""]
    for name, entry in sets.items():
        lines += [f"[{name}]", "nodes = [" + ", ".join(
            "[" + ", ".join(str(int(n) + 1) for n in point) + "]" for point in entry["nodes"]) + "]",
                  "weights = [" + ", ".join("[" + ", ".join(repr(float(w)) for w in point) + "]"
                                            for point in entry["weights"]) + "]"]
        if entry.get("shares") is not None:
            lines.append("shares = [" + ", ".join(repr(float(v)) for v in entry["shares"]) + "]")
        lines.append("")
    Path(path).write_text("\n".join(lines))


def _centres(entry, nodes):
    """(n_points, 3) positions of a set's points (sum_i w_i x_i), m."""
    return np.array([w @ nodes[point] for point, w in zip(entry["nodes"], entry["weights"])])


def check_node_sets(sets, nodes, length_m, pad_positions_m, pad_length_m, contact_positions_m,
                    contact_lateral_offset_m, where):
    """Check the node sets against the FE nodes (n, 3) and the scenario (module notes); ``where`` prefixes the
    messages (the file). Raises `InputError`."""
    x = nodes[:, 0]
    if abs(x.min()) > POSITION_TOLERANCE_M or abs(x.max() - length_m) > POSITION_TOLERANCE_M:
        raise InputError(f"{where}: the FE nodes span x = {x.min():.6g}..{x.max():.6g}, expected 0..{length_m:g} m "
                         f"(the track's n_pads x pad_spacing_m, in metres)")
    height = float(np.ptp(nodes[:, 2]))
    n_pads = len(pad_positions_m)
    contacts = np.zeros(0) if contact_positions_m is None else np.atleast_1d(np.asarray(contact_positions_m, dtype=float))
    contact_sets = ("contacts_0", "contacts_1", "contact_loads")
    required = [*REQUIRED_LINES, *(f"pad_{k}" for k in range(n_pads)), *(contact_sets if contacts.size else ())]
    for name in required:
        if name not in sets:
            raise InputError(f"{where}: node set {name!r} not found (required: railhead, foot, pad_0 .. "
                             f"pad_{n_pads - 1}, contacts_0, contacts_1, contact_loads)")
    unknown = sorted(set(sets) - set(required) - set(OPTIONAL_LINES) - set(contact_sets))
    if unknown:
        raise InputError(f"{where}: unknown node set {unknown[0]!r} (the sets: railhead, foot, {', '.join(OPTIONAL_LINES)}, "
                         f"pad_0 .. pad_{n_pads - 1}, contacts_0, contacts_1, contact_loads)")
    for name, side in (("contacts_0", 1.0), ("contacts_1", -1.0), ("contact_loads", None)) if contacts.size else ():
        centres = _centres(sets[name], nodes)
        if len(centres) != contacts.size:
            raise InputError(f"{where}: {name}: {len(centres)} points, expected {contacts.size} (one per contact)")
        tolerance = POSITION_TOLERANCE_M if side is not None else height / 4
        for j, (centre, x_c) in enumerate(zip(centres, contacts)):
            if abs(centre[0] - x_c) > tolerance:
                raise InputError(f"{where}: {name}[{j}]: at x = {centre[0]:.9g} m, expected the contact at {x_c:.9g} m "
                                 f"(within {tolerance:g} m)")
            if side is not None and abs(centre[1] - side * contact_lateral_offset_m) > POSITION_TOLERANCE_M:
                raise InputError(f"{where}: {name}[{j}]: at y = {centre[1]:.9g} m, expected "
                                 f"{side * contact_lateral_offset_m:g} m (contact.lateral_offset_m)")
    for k, x_k in enumerate(pad_positions_m):
        entry = sets[f"pad_{k}"]
        centre = entry["shares"] @ _centres(entry, nodes)[:, 0]
        if abs(centre - x_k) > pad_length_m / 2:
            raise InputError(f"{where}: pad_{k}: centre at x = {centre:.6g} m, expected the pad at {x_k:g} m "
                             f"(within half the pad length)")


# --------------------------------------------------------------------------------------------------------------
# the rail basis
# --------------------------------------------------------------------------------------------------------------

def imported_rail_basis(source, files, node_sets_file, f_max_hz, length_m, pad_positions_m, pad_length_m,
                        contact_positions_m, contact_lateral_offset_m=0.0, mass_per_length_kg_m=None,
                        shortest_wavelength_m=None, factorisation="auto"):
    """The rail basis of the coupled model from an imported FE rail (module notes; rail model ``imported``).

    Parameters
    ----------
    source : "ansys" or "abaqus"
    files : file key -> path (`cvts_mbs.exudyn_adapter.FE_FORMATS`)
    node_sets_file : path of the node sets file
    f_max_hz : modes up to this frequency, Hz
    length_m : rail length L, m
    pad_positions_m, pad_length_m : the pads' centres and length, m
    contact_positions_m : (n_c,) contact positions along the rail, m
    contact_lateral_offset_m : the contacts' lateral offset, m (where the node sets must put them)
    mass_per_length_kg_m : the rail file's mass per length, kg/m, to check the FE model's against, or None
    shortest_wavelength_m : lambda_min of the axial cut-off, m, or None for the height H of the FE nodes
    factorisation : {"auto", "pardiso", "superlu"}

    Returns
    -------
    ModalBasis
        As `cvts_mbs.modal.solid.track_rail_basis`: node sets of the lines (``running_surface`` = ``railhead``),
        ``pad_<k>``, ``contacts_0``, ``contacts_1``, ``residual_<j>`` (one point each: the contact load); metadata
        ``pad_layout`` (``node_weights``: every pad point's share), ``residual_flexibility``, ``axial_orders``, ...
        Mode classes ``mixed`` (the imported model has no section mesh to classify by).
    """
    from ..exudyn_adapter import read_fe_model

    f_max_hz = float(checks.positive("f_max_hz", f_max_hz))
    length_m = float(checks.positive("length_m", length_m))
    offset = float(checks.as_finite_array("contact_lateral_offset_m", contact_lateral_offset_m))
    nodes, stiffness, mass = read_fe_model(source, files)
    sets = read_node_sets(node_sets_file, len(nodes))
    check_node_sets(sets, nodes, length_m, list(pad_positions_m), pad_length_m, contact_positions_m, offset,
                    str(node_sets_file))
    n_nodes = len(nodes)
    fe_mass_per_length = float(mass[0::3][:, 0::3].sum()) / length_m
    if mass_per_length_kg_m is not None and abs(fe_mass_per_length / mass_per_length_kg_m - 1) > MASS_TOLERANCE:
        raise InputError(f"{files['mass']}: the FE rail's mass per length {fe_mass_per_length:.6g} kg/m differs from "
                         f"the rail file's {mass_per_length_kg_m:g} kg/m by more than {MASS_TOLERANCE:.0%} (units?)")
    layout = solid.track_layout(float(np.ptp(nodes[:, 2])), length_m, contact_positions_m, offset,
                                shortest_wavelength_m)

    # the stored points: the sets' points in order, each a row of weights on the nodes
    points = {name: sets[name] for name in (*REQUIRED_LINES, *OPTIONAL_LINES) if name in sets}
    points |= {f"pad_{k}": sets[f"pad_{k}"] for k in range(len(pad_positions_m))}
    # each contact point and contact load a set of its own, as the fe3d rail's (`solid.track_modes` takes them so)
    parts = {f"contact_{j}_{side}": (f"contacts_{side}", j) for side in (0, 1) for j in range(len(layout.contacts_m))}
    parts |= {f"residual_{j}": ("contact_loads", j) for j in range(len(layout.contacts_m))}
    for name, (whole, j) in parts.items():
        points[name] = dict(nodes=sets[whole]["nodes"][j:j + 1], weights=sets[whole]["weights"][j:j + 1])
    rows, columns, values, node_sets, start = [], [], [], {}, 0
    for name, entry in points.items():
        for k, (point, w) in enumerate(zip(entry["nodes"], entry["weights"])):
            rows.append(np.full(point.size, start + k))
            columns.append(point)
            values.append(w)
        node_sets[name] = np.arange(start, start + len(entry["nodes"]))
        start += len(entry["nodes"])
    interpolation = sp.csr_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(columns))),
                                  shape=(start, n_nodes))
    node_sets["running_surface"] = node_sets["railhead"]

    # pinned end faces; the modes and the contact loads' static solution at the fe3d rail's shift
    held = np.zeros((n_nodes, 3), dtype=bool)
    x = nodes[:, 0]
    held[(np.abs(x - x.min()) <= POSITION_TOLERANCE_M) | (np.abs(x - x.max()) <= POSITION_TOLERANCE_M), 1:] = True
    free = np.flatnonzero(~held.ravel())
    load_rows = interpolation[[node_sets[f"residual_{j}"][0] for j in range(len(layout.contacts_m))]]
    loads = None
    if load_rows.shape[0]:      # the contact loads' vertical nodal forces on the free DOFs
        loads = np.zeros((n_nodes, 3, load_rows.shape[0]))
        loads[:, 2] = load_rows.T.toarray()
        loads = loads.reshape(3 * n_nodes, -1)[free]
    frequencies, vectors, *static = solid.solve_modes(stiffness[free][:, free], mass[free][:, free], f_max_hz=f_max_hz,
                                                      factorisation=factorisation, loads=loads)
    residual = [] if loads is None else solid.static_correction(loads, static[0], vectors, frequencies)
    full = np.zeros((3 * n_nodes, frequencies.size))
    full[free] = vectors
    del vectors
    shapes = (interpolation @ full.reshape(n_nodes, -1)).reshape(-1, 3, frequencies.size)
    pad_shares = [sets[f"pad_{k}"]["shares"] for k in range(len(pad_positions_m))]
    inputs = dict(source=source, files={k: str(v) for k, v in files.items()}, node_sets_file=str(node_sets_file),
                  f_max_hz=f_max_hz, length_m=length_m, pad_positions_m=list(map(float, pad_positions_m)),
                  pad_length_m=float(pad_length_m), contact_positions_m=list(layout.contacts_m),
                  contact_lateral_offset_m=offset, shortest_wavelength_m=shortest_wavelength_m)
    metadata = dict(body="rail", model="imported", source=source, files=inputs["files"],
                    node_sets_file=str(node_sets_file), length_m=length_m, ends="pinned", n_nodes=int(n_nodes),
                    n_dof=int(3 * n_nodes), n_free_dof=int(free.size), mass_per_length_kg_m=fe_mass_per_length,
                    pad_positions_m=inputs["pad_positions_m"], pad_length_m=float(pad_length_m),
                    pad_layout=dict(node_weights=np.concatenate(pad_shares).tolist()) if pad_shares else None,
                    load_patches={f"residual_{j}": dict(x_m=x_c, weights=[1.0], residual_flexibility_m_per_N=float(r))
                                  for j, (x_c, r) in enumerate(zip(layout.contacts_m, residual))},
                    input_hash=basis_module.input_hash(inputs))
    solved = basis_module.ModalBasis(
        frequencies_hz=frequencies, shapes=shapes, coordinates=interpolation @ nodes, node_sets=node_sets,
        mode_classes=["rigid_body" if f < solid.RIGID_BODY_HZ else "mixed" for f in frequencies], metadata=metadata)
    basis = solid.track_modes(solved, length_m, layout, "imported")
    if "residual_flexibility" in basis.metadata:     # the loads are the node sets file's, not the fe3d strips
        basis.metadata["residual_flexibility"].update(strip_half_length_m=None, strip_half_width_m=None,
                                                      loads="contact_loads")
    return basis


# --------------------------------------------------------------------------------------------------------------
# writers
# --------------------------------------------------------------------------------------------------------------

#: Abaqus element keywords of the element types written.
ABAQUS_ELEMENTS = {"Hex8": "C3D8", "Tet4": "C3D4", "Hex20": "C3D20", "Tet10": "C3D10"}


def _write_triplets(path, rows, columns, values, header=()):
    with open(path, "w") as f:
        f.writelines(line + "\n" for line in header)
        f.writelines(f"{i} {j} {v!r}\n" for i, j, v in zip(rows.tolist(), columns.tolist(), values.tolist()))


def write_ansys_files(directory, nodes, stiffness, mass, elements=None, node_order=None, stem="rail"):
    """An ANSYS-style export that `cvts_mbs.exudyn_adapter.read_fe_model` reads: Matrix Market matrices (one
    triangle) in the DOF order of ``node_order`` (ANSYS's internal node order; default the node order), the DOF
    mapping vector, the nodal coordinates and, optionally, the elements.

    Parameters
    ----------
    directory : folder to write into
    nodes : (n, 3) node positions, m (node k is node number k + 1)
    stiffness, mass : (3 n, 3 n) sparse, N/m and kg
    elements : dict of element type ("Hex8", "Tet4", ...) -> (n_el, k) 0-based node indices, or None
    node_order : (n,) permutation of the nodes, or None
    stem : file name stem

    Returns
    -------
    dict of file key (``mass``, ``stiffness``, ``mapping``, ``nodes``, ``elements``) -> Path
    """
    directory = Path(directory)
    order = np.arange(len(nodes)) if node_order is None else np.asarray(node_order)
    dofs = (3 * order[:, None] + np.arange(3)).ravel()
    paths = {}
    for name, matrix in (("mass", mass), ("stiffness", stiffness)):
        lower = sp.tril(sp.csr_matrix(matrix)[dofs][:, dofs]).tocoo()
        paths[name] = directory / f"{stem}_{name}.mmf"
        _write_triplets(paths[name], lower.row + 1, lower.col + 1, lower.data,
                        ["%%MatrixMarket matrix coordinate real symmetric", "% cvts-mbs",
                         f"{matrix.shape[0]} {matrix.shape[0]} {lower.nnz}"])
    paths["mapping"] = directory / f"{stem}_mapping.txt"
    paths["mapping"].write_text("%%MatrixMarket matrix array integer general\n% cvts-mbs\n"
                                f"{len(order)} 1\n" + "".join(f"{k + 1}\n" for k in order))
    paths["nodes"] = directory / f"{stem}_nodes.txt"
    paths["nodes"].write_text("Node\tX (m)\tY (m)\tZ (m)\n" + "".join(
        f"{k + 1}\t" + "\t".join(repr(float(c)) for c in node) + "\n" for k, node in enumerate(nodes)))
    if elements:
        lines, number = ["Element\tType\tNodes"], 0
        for kind, connectivity in elements.items():
            for conn in np.asarray(connectivity):
                number += 1
                lines.append(f"{number}\t{kind}\t" + "\t".join(str(n + 1) for n in conn))
        paths["elements"] = directory / f"{stem}_elements.txt"
        paths["elements"].write_text("\n".join(lines) + "\n")
    return paths


def write_abaqus_files(directory, nodes, stiffness, mass, elements, stem="rail"):
    """An Abaqus-style export that `cvts_mbs.exudyn_adapter.read_fe_model` reads: the input file (one part, its
    nodes and one element block) and ``*MATRIX OUTPUT, FORMAT=COORDINATE`` matrices (``row column value``,
    1-based DOFs, both triangles). ``elements``: one element type -> (n_el, k) 0-based node indices (see
    `write_ansys_files` for the rest). Returns file key (``input``, ``mass``, ``stiffness``) -> Path."""
    directory = Path(directory)
    if len(elements) != 1:
        raise InputError(f"elements: the Abaqus reader takes one element block, got {sorted(elements)}")
    (kind, connectivity), = elements.items()
    lines = ["*Heading", "** cvts-mbs", f"*Part, name={stem}", "*Node"]
    lines += [f"{k + 1}, " + ", ".join(repr(float(c)) for c in node) for k, node in enumerate(nodes)]
    lines += [f"*Element, type={ABAQUS_ELEMENTS[kind]}"]
    lines += [f"{e + 1}, " + ", ".join(str(n + 1) for n in conn) for e, conn in enumerate(np.asarray(connectivity))]
    lines += ["*End Part"]
    paths = {"input": directory / f"{stem}.inp"}
    paths["input"].write_text("\n".join(lines) + "\n")
    for name, matrix in (("mass", mass), ("stiffness", stiffness)):
        coo = sp.coo_matrix(matrix)
        paths[name] = directory / f"{stem}_{name.upper()}1.mtx"
        _write_triplets(paths[name], coo.row + 1, coo.col + 1, coo.data)
    return paths


def _hex8_cells(section, n_elements):
    """(8 n_el, 8) the hex27 elements of a rail of ``section`` split into their eight 8-node cells (for the
    exported files' surfaces only: the matrices are the hex27 model's)."""
    reference = np.round(2 * solid._meshhex2_reference().T).astype(int)        # (27, 3) in {0, 1, 2}
    index = {tuple(r): k for k, r in enumerate(reference)}
    corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    layer = solid._hex27_connectivity(section)                                  # (27, n_section_elements)
    cells = [[index[(a + i, b + j, c + k)] for i, j, k in corners] for a in (0, 1) for b in (0, 1) for c in (0, 1)]
    per_layer = np.concatenate([layer[cell].T for cell in cells])
    return np.concatenate([per_layer + 2 * e * section.n_nodes for e in range(n_elements)])


def export_fe3d_rail(directory, source, profile="chn60", length_m=1.0, element_size_m=0.1, section_size_m=0.02,
                     pad_positions_m=None, pad_length_m=0.15, support="surface", pad_stations=5,
                     output_positions_m=None, contact_positions_m=None, contact_lateral_offset_m=0.0, stem="rail"):
    """Write the package's own fe3d rail (`cvts_mbs.modal.solid.track_rail_basis` of these parameters) as an
    ANSYS or Abaqus export with its node sets file: the unsplit full-section hex27 model (no supports), and the
    fe3d rail's stored points (section lines with the output positions, pads, contacts, the residual strips'
    consistent loads) as weighted node sets. Keep it small: every matrix entry is a line of text.

    Parameters
    ----------
    directory : folder to write into (made if missing)
    source : "ansys" or "abaqus"
    profile, length_m, element_size_m, section_size_m, pad_positions_m, pad_length_m, support, pad_stations,
    output_positions_m, contact_lateral_offset_m : as `cvts_mbs.modal.solid.track_rail_basis` (m)
    contact_positions_m : its ``residual_positions_m``, the contacts along the rail, m
    stem : file name stem

    Returns
    -------
    dict: the ``[imported_rail]`` entries (``format``, the ``*_file`` names relative to ``directory``,
    ``node_sets_file``) and ``n_dof``
    """
    from scipy.spatial import cKDTree

    checks.choice("source", source, ("ansys", "abaqus"))
    length_m, element_size_m = solid._check_inputs(length_m, element_size_m, section_size_m, "pinned", False)
    matrices = solid.solid_rail_matrices(profile, length_m, "pinned", element_size_m, section_size_m, half=False)
    layout = solid.track_layout(float(np.ptp(profiles.rail_outline(profile)[:, 1])), length_m, contact_positions_m,
                                contact_lateral_offset_m)
    points = solid.stored_points(profile, length_m, element_size_m, section_size_m, pad_positions_m, pad_length_m,
                                 support, layout.strips, output_positions_m, pad_stations, layout.points,
                                 consistent_patches=True)
    full_section = matrices.section
    distance, section_node = cKDTree(full_section.nodes).query(
        points.section.nodes[points.stored[:, 1]] * np.where(points.stored[:, 2:3] == 1, [-1.0, 1.0], 1.0))
    if distance.max() > 1e-9:
        raise InputError("section mesh: the full section is not the mirrored half section")
    mesh_node = points.stored[:, 0] * full_section.n_nodes + section_node      # full-model node of each stored row
    interpolation = points.interpolation.tocsr()

    def point(p):
        row = interpolation[p]
        return mesh_node[row.indices], row.data

    def point_set(rows, shares=None):
        chosen = [point(p) for p in rows]
        return dict(nodes=[n for n, _ in chosen], weights=[w for _, w in chosen], shares=shares)

    sets = {name: point_set(points.node_sets[name]) for name in profiles.SECTION_POINTS}
    n_pads = points.pads.size
    shares = None if points.pad_layout is None else np.asarray(points.pad_layout["node_weights"])
    sets |= {f"pad_{k}": point_set(points.node_sets[f"pad_{k}"], shares) for k in range(n_pads)}
    for side in (0, 1):
        sets[f"contacts_{side}"] = point_set([points.node_sets[f"contact_{j}_{side}"][0]
                                              for j in range(len(layout.contacts_m))])
    loads = []
    for j in range(len(layout.contacts_m)):
        name = f"residual_{j}"
        combined = sp.csr_matrix(points.patch_weights[name]) @ interpolation[points.node_sets[name]]
        loads.append((mesh_node[combined.indices], combined.data))
    if loads:
        sets["contact_loads"] = dict(nodes=[n for n, _ in loads], weights=[w / w.sum() for _, w in loads])
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    if source == "ansys":
        paths = write_ansys_files(directory, matrices.nodes, matrices.stiffness, matrices.mass, stem=stem)
    else:
        paths = write_abaqus_files(directory, matrices.nodes, matrices.stiffness, matrices.mass,
                                   {"Hex8": _hex8_cells(full_section, points.n_elements)}, stem=stem)
    node_sets_file = directory / f"{stem}_node_sets.toml"
    write_node_sets(node_sets_file, sets, f"node sets of the fe3d rail {profile}, {length_m:g} m, exported by cvts-mbs")
    entries = {"format": source, **{f"{key}_file": path.name for key, path in paths.items()},
               "node_sets_file": node_sets_file.name}
    return entries | {"n_dof": int(matrices.n_dof)}


# --------------------------------------------------------------------------------------------------------------
# the scenario's imported rail
# --------------------------------------------------------------------------------------------------------------

def scenario_files(scenario):
    """The ``[imported_rail]`` table of the scenario's track with its files resolved (relative to the track file,
    else the scenario file, else the working directory) and checked to exist: (table, {file key: Path},
    node sets Path, prefix of the messages)."""
    spec = scenario.spec
    table = spec.track.imported_rail
    where = f"{Path(spec.track.source_file).name if spec.track.source_file else 'track'}: imported_rail"
    if table is None:
        raise InputError(f"{where}: required for rail_model = 'imported'")
    base = Path(spec.track.source_file or spec.source_file or "./.").parent
    paths = {}
    for key in ("mass_file", "stiffness_file", "nodes_file", "mapping_file", "elements_file", "input_file",
                "node_sets_file"):
        value = getattr(table, key)
        if value is None:
            continue
        path = base / value
        if not path.is_file():
            raise InputError(f"{where}.{key}: not found: {path}")
        paths[key] = path
    node_sets = paths.pop("node_sets_file")
    return table, {key[:-len("_file")]: path for key, path in paths.items()}, node_sets, where


def scenario_rail_basis(scenario, cache_dir=None, contact_positions_m=None):
    """The imported rail of a scenario (`cvts_mbs.model.rail_basis`, rail model ``imported``), cached: the files
    and node sets are checked first (one-line `InputError`s naming the key), then `imported_rail_basis`, whose
    cache key follows the contents of the FE files, the node sets file and the rail file."""
    from ..exudyn_adapter import read_fe_model
    from ..model import rail_model_files
    from .cache import cached_basis

    table, files, node_sets_file, where = scenario_files(scenario)
    track = scenario.track
    contacts = None if contact_positions_m is None else [float(x) for x in np.atleast_1d(contact_positions_m)]
    nodes = read_fe_model(table.format, files, nodes_only=True)
    prefix = f"{where}.node_sets_file {node_sets_file}"
    check_node_sets(read_node_sets(node_sets_file, len(nodes), prefix), nodes, track.rail_length_m,
                    track.pad_positions_m.tolist(), track.pad_length_m, contacts, scenario.spec.contact.lateral_offset_m,
                    prefix)
    inputs = dict(source=table.format, files={key: str(path) for key, path in files.items()},
                  node_sets_file=str(node_sets_file), f_max_hz=table.modes_f_max_hz, length_m=track.rail_length_m,
                  pad_positions_m=track.pad_positions_m.tolist(), pad_length_m=track.pad_length_m,
                  contact_positions_m=contacts, contact_lateral_offset_m=scenario.spec.contact.lateral_offset_m,
                  mass_per_length_kg_m=scenario.spec.rail.section.mass_per_length_kg_m)
    depends_on = rail_model_files(scenario) + [str(path) for path in files.values()] + [str(node_sets_file)]
    return cached_basis(imported_rail_basis, inputs, cache_dir, depends_on=depends_on)


def export_scenario_rail(scenario, directory, source):
    """Write the fe3d rail that a scenario's coupled model would have (its track's ``fe3d_*`` keys, pads, contacts
    and output positions as `cvts_mbs.model.build_model` places them) with `export_fe3d_rail`. Returns the
    ``[imported_rail]`` table of it, paths absolute (for ``track.imported_rail`` as an override)."""
    track = scenario.track
    contact_x = track.rail_length_m / 2 + scenario.vehicle.wheelset_positions_m
    damper_x, _ = track.end_dampers()
    entries = export_fe3d_rail(directory, source, scenario.rail, track.rail_length_m, track.fe3d_element_size_m,
                               track.fe3d_section_size_m, track.pad_positions_m, track.pad_length_m, scenario.support,
                               track.pad_stations, np.concatenate([contact_x, damper_x]), contact_x,
                               scenario.spec.contact.lateral_offset_m)
    table = {key: (str(Path(directory).resolve() / value) if key.endswith("_file") else value)
             for key, value in entries.items() if key != "n_dof"}
    return table | {"modes_f_max_hz": track.fe3d_modes_f_max_hz}
