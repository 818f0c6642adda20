"""Rail cross-section outlines, their section properties, and quadratic quadrilateral section meshes.

Frame (as `cvts_mbs.modal.basis`): y lateral, z up, z = 0 at the foot bottom, the section symmetric
about y = 0. Outlines are read from ``models/rails/profiles/<name>.csv`` (sources and licences in the
README there). The section mesh is the 2D base of the solid rail (`cvts_mbs.modal.solid`, extruded
along x) and of the waveguide rail (`cvts_mbs.modal.waveguide`).

Element type: 9-node Lagrange quadrilaterals (gmsh ``QUAD_9``), node order: corners 0-3
counter-clockwise in (y, z), then mid-sides of edges 0-1, 1-2, 2-3, 3-0, then the centre. Reference
coordinates (r, s) in [-1, 1]^2 are given by `QUAD9_REFERENCE`. Mid-side nodes on the boundary lie
on the outline (gmsh places them on the spline through the outline points).
"""

import dataclasses
from pathlib import Path

import numpy as np

from .. import checks
from ..config import MODELS_DIR
from ..errors import InputError, SolverError

PROFILES_DIR = MODELS_DIR / "rails" / "profiles"

#: (9, 2) reference coordinates (r, s) of the QUAD_9 nodes, in gmsh order.
QUAD9_REFERENCE = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1],
                            [0, -1], [1, 0], [0, 1], [-1, 0], [0, 0]], dtype=float)

#: The five cross-section points of the paper's Fig. 8a, in the paper's order 1-5.
SECTION_POINTS = ("railhead_edge", "railhead", "web", "foot", "foot_edge")

#: Largest section element size accepted, m (a few elements across the foot tip and web).
MAX_SIZE_M = 0.02

#: Depth below the head top of the outline band collected in the ``head_top`` node set, m.
HEAD_TOP_BAND_M = 0.005

_GMSH_QUAD9 = 10
#: gmsh (Mesh.Algorithm, Mesh.RecombinationAlgorithm) pairs tried in turn until no triangle is left:
#: frontal-Delaunay for quads / simple full-quad first (the best elements), then the others.
_QUAD_STRATEGIES = ((8, 2), (8, 3), (6, 2))
#: Factors on the requested size tried in turn (a coarse mesh of a thin foot may not close in quads).
_SIZE_FACTORS = (1.0, 0.9, 0.8, 0.7)
_ON_LINE_M = 1e-9


@dataclasses.dataclass(frozen=True)
class SectionProperties:
    """Section values of a (full) rail cross-section, SI units.

    ``second_moment_vertical_m4`` (Iy) governs vertical bending: integral of (z - z_c)^2 over the
    section; ``second_moment_lateral_m4`` (Iz) governs lateral bending: integral of (y - y_c)^2.
    """

    area_m2: float
    centroid_y_m: float
    centroid_z_m: float
    second_moment_vertical_m4: float
    second_moment_lateral_m4: float


@dataclasses.dataclass
class SectionMesh:
    """Quadratic quadrilateral mesh of a rail cross-section (or of its y >= 0 half).

    Attributes
    ----------
    nodes : (n_nodes, 2) node coordinates (y, z), m
    elements : (n_elements, 9) QUAD_9 connectivity (order in the module docstring), indices into nodes
    node_sets : name -> (k,) sorted node indices: ``outline`` (the rail surface, symmetry line
        excluded), ``symmetry`` (nodes on y = 0 of a half mesh; empty for a full mesh),
        ``foot_bottom`` (the flat foot bottom, z = 0), ``head_top`` (outline nodes within
        `HEAD_TOP_BAND_M` of the head top)
    points : name -> node index of the Fig. 8a points (`SECTION_POINTS`): ``railhead_edge`` (the widest
        point of the head, y > 0), ``railhead`` (head top centre), ``web`` (y = 0 at half the rail
        height), ``foot`` (foot bottom centre), ``foot_edge`` (the outer end of the flat foot bottom, y > 0)
    profile : profile name or CSV path
    size_m : target element edge length, m
    half : True for the y >= 0 half section
    """

    nodes: np.ndarray
    elements: np.ndarray
    node_sets: dict
    points: dict
    profile: str
    size_m: float
    half: bool

    @property
    def n_nodes(self):
        return self.nodes.shape[0]

    def properties(self):
        """`SectionProperties` of the full section (a half mesh is mirrored about y = 0)."""
        props = section_properties(self.nodes, self.elements)
        if not self.half:
            return props
        # mirrored half: area doubles, centroid on y = 0, Iz about y = 0 is twice the half's
        iz_about_axis = props.second_moment_lateral_m4 + props.area_m2 * props.centroid_y_m ** 2
        return SectionProperties(2 * props.area_m2, 0.0, props.centroid_z_m,
                                 2 * props.second_moment_vertical_m4, 2 * iz_about_axis)


def profile_path(profile):
    """Path of the outline CSV of ``profile`` (a name in ``models/rails/profiles`` or a CSV path)."""
    name = str(profile)
    if name.lower().endswith(".csv"):
        path = Path(name)
        if not path.is_file():
            raise InputError(f"profile: file not found: {name}")
        return path
    path = PROFILES_DIR / f"{name.lower()}.csv"
    if not path.is_file():
        checks.choice("profile", name, sorted(p.stem for p in PROFILES_DIR.glob("*.csv")))
    return path


def rail_outline(profile="chn60"):
    """Closed outline of a rail cross-section.

    Parameters
    ----------
    profile : str or path
        A name in ``models/rails/profiles`` (``"chn60"``, ``"60e1"``) or a CSV file of y, z in metres
        (one header line or ``#`` comments).

    Returns
    -------
    (n, 2) ndarray
        (y, z) points, m, counter-clockwise from the foot-bottom centre (0, 0); the last point joins
        the first (it is not repeated). Contains points on y = 0 at the foot bottom and head top.
    """
    path = profile_path(profile)
    try:
        points = np.loadtxt(path, delimiter=",", comments="#", skiprows=0 if _has_no_header(path) else 1)
    except ValueError as exc:
        raise InputError(f"profile: unreadable outline {path}: {exc}") from None
    points = checks.as_finite_array(f"profile {path.name}", points)
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 4:
        raise InputError(f"profile {path.name}: needs at least 4 rows of y, z")
    if np.allclose(points[0], points[-1]):
        points = points[:-1]
    if abs(points[:, 1].min()) > _ON_LINE_M or np.hypot(*points[0]) > _ON_LINE_M:
        raise InputError(f"profile {path.name}: must start at the foot-bottom centre (0, 0) with z >= 0")
    if _signed_area(points) <= 0:
        raise InputError(f"profile {path.name}: points must run counter-clockwise")
    _top_index(points, path.name)
    return points


def _has_no_header(path):
    with open(path) as f:
        first = next((line for line in f if not line.startswith("#")), "")
    return first.strip()[:1] in "-.0123456789"


def _signed_area(points):
    y, z = points.T
    return 0.5 * np.sum(y * np.roll(z, -1) - np.roll(y, -1) * z)


def _top_index(points, name):
    """Index of the head-top centre point (y = 0, highest z)."""
    on_axis = np.flatnonzero(np.abs(points[:, 0]) <= _ON_LINE_M)
    if on_axis.size < 2:
        raise InputError(f"profile {name}: needs a point on y = 0 at the head top")
    return on_axis[np.argmax(points[on_axis, 1])]


def section_properties(points, elements=None):
    """Area, centroid and second moments of a polygon or of a QUAD_9 mesh.

    Parameters
    ----------
    points : (n, 2) array
        Polygon vertices (y, z), m, counter-clockwise, or the mesh nodes if ``elements`` is given.
    elements : (n_elements, 9) int array, optional
        QUAD_9 connectivity. The isoparametric integrands (y^2 det J: degree <= 7 per direction) are
        integrated exactly by 5x5 Gauss points.

    Returns
    -------
    SectionProperties
        Of exactly the region given (a half section is not mirrored: see `SectionMesh.properties`).
    """
    points = np.asarray(points, dtype=float)
    if elements is None:
        y, z = points.T
        y1, z1 = np.roll(y, -1), np.roll(z, -1)
        cross = y * z1 - y1 * z
        area = cross.sum() / 2
        moments = np.array([((y + y1) * cross).sum(), ((z + z1) * cross).sum()]) / (6 * area)
        syy = ((y * y + y * y1 + y1 * y1) * cross).sum() / 12
        szz = ((z * z + z * z1 + z1 * z1) * cross).sum() / 12
    else:
        weights, coords = quad9_quadrature(points, np.asarray(elements), order=5)
        y, z = coords[..., 0], coords[..., 1]
        area = weights.sum()
        moments = np.array([(weights * y).sum(), (weights * z).sum()]) / area
        syy, szz = (weights * y * y).sum(), (weights * z * z).sum()
    return SectionProperties(area_m2=float(area), centroid_y_m=float(moments[0]),
                             centroid_z_m=float(moments[1]),
                             second_moment_vertical_m4=float(szz - area * moments[1] ** 2),
                             second_moment_lateral_m4=float(syy - area * moments[0] ** 2))


def quad9_shape(r, s):
    """QUAD_9 shape functions and their reference derivatives.

    Parameters
    ----------
    r, s : (q,) arrays of reference coordinates in [-1, 1]

    Returns
    -------
    N : (q, 9) values; dN : (q, 9, 2) derivatives d/dr, d/ds
    """
    def lagrange(x):      # 1D quadratic Lagrange at nodes -1, 0, 1: values and derivatives
        return (np.stack([x * (x - 1) / 2, 1 - x * x, x * (x + 1) / 2], -1),
                np.stack([x - 0.5, -2 * x, x + 0.5], -1))

    index = (QUAD9_REFERENCE + 1).astype(int)
    (lr, dlr), (ls, dls) = lagrange(np.asarray(r, float)), lagrange(np.asarray(s, float))
    n = lr[:, index[:, 0]] * ls[:, index[:, 1]]
    dn = np.stack([dlr[:, index[:, 0]] * ls[:, index[:, 1]], lr[:, index[:, 0]] * dls[:, index[:, 1]]], -1)
    return n, dn


def quad9_quadrature(nodes, elements, order=3):
    """Gauss points of a QUAD_9 mesh (``order`` points per direction).

    Returns
    -------
    weights : (n_elements, q) physical weights w |det J|, m^2
    coords : (n_elements, q, 2) physical coordinates (y, z) of the points, m
    """
    x1, w1 = np.polynomial.legendre.leggauss(order)
    r, s = (a.ravel() for a in np.meshgrid(x1, x1, indexing="ij"))
    w = np.outer(w1, w1).ravel()
    n, dn = quad9_shape(r, s)
    xe = nodes[elements]                                     # (e, 9, 2)
    jac = np.einsum("qnj,enk->eqkj", dn, xe)                 # d(y,z)_k / d(r,s)_j
    det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
    if np.any(det <= 0):
        raise SolverError("section mesh: element with a non-positive Jacobian")
    return w * det, np.einsum("qn,enk->eqk", n, xe)


def _corner_points(outline, size_m):
    """Indices of outline points at tight bends: where the outline turns by more than 45 degrees
    within one element length, the sharpest point of each bend (made a mesh node, so that no
    element edge cuts across the bend)."""
    closed = np.vstack([outline, outline[:1]])
    heading = np.unwrap(np.arctan2(*np.diff(closed, axis=0).T[::-1]))
    turn = np.diff(heading, prepend=heading[-1] - 2 * np.pi)          # turn at each vertex, rad
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))[:-1]])
    perimeter = arc[-1] + np.hypot(*(outline[0] - outline[-1]))
    distance = np.abs(arc[:, None] - arc[None, :])
    near = np.minimum(distance, perimeter - distance) <= size_m / 2
    window_turn = near @ np.abs(turn)
    sharpest = window_turn >= np.where(near, window_turn[None, :], 0).max(axis=1)
    return np.flatnonzero(sharpest & (window_turn > np.pi / 4))


def section_mesh(profile="chn60", size_m=0.008, half=False):
    """Quadratic quadrilateral mesh of a rail cross-section, made with gmsh.

    The y >= 0 half is meshed (every boundary curve with an even number of edges; frontal-Delaunay
    for quads with full-quad recombination, other gmsh algorithms and then 10-30 % smaller sizes
    tried in turn if a triangle remains; second order with high-order optimisation); the full mesh is that half and its mirror image, so it is exactly
    symmetric about y = 0.

    Parameters
    ----------
    profile : str or path
        Outline name or CSV path, as `rail_outline`.
    size_m : float
        Target element edge length, m (0 < size_m <= `MAX_SIZE_M`).
    half : bool
        Return only y >= 0; the symmetry line y = 0 is then the ``symmetry`` node set.

    Returns
    -------
    SectionMesh
        All-quadrilateral, 9-node elements.
    """
    outline = rail_outline(profile)
    size_m = float(checks.positive("size_m", size_m))
    height = outline[:, 1].max()
    if size_m > MAX_SIZE_M:
        raise InputError(f"size_m: must be <= {MAX_SIZE_M:g} m (coarser meshes do not resolve the foot), got {size_m:g}")
    top = _top_index(outline, str(profile))
    foot_edge = int(np.argmin(np.abs(outline[:, 1]) <= _ON_LINE_M)) - 1   # end of the flat foot bottom
    head = outline[:top + 1, 1] > 0.75 * height
    edge = int(np.lexsort((outline[:top + 1, 1], np.where(head, outline[:top + 1, 0], -np.inf)))[-1])
    if not 0 < foot_edge < edge < top:
        raise InputError(f"profile {profile}: outline is not rail-like (foot, head, top out of order)")
    nodes, elements, node_sets, points = _mesh_half(outline[:top + 1], size_m, foot_edge, edge)
    if not half:
        nodes, elements, node_sets = _mirror(nodes, elements, node_sets)
    outline_nodes = node_sets["outline"]
    node_sets["head_top"] = outline_nodes[nodes[outline_nodes, 1] >= height - HEAD_TOP_BAND_M]
    return SectionMesh(nodes=nodes, elements=elements, node_sets=node_sets, points=points,
                       profile=str(profile), size_m=size_m, half=bool(half))


def _build_half_geometry(gmsh, half_outline, size_m, foot_edge, edge):
    """gmsh geometry of the half section: outline splines cut at tight bends, foot line, symmetry
    line through the web point; returns the outline point tags, the web point tag and the physical
    group tags of ``outline``, ``symmetry`` and ``foot_bottom``."""
    top = half_outline.shape[0] - 1
    height = half_outline[top, 1]
    corners = _corner_points(half_outline, size_m)
    arc_length = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(half_outline, axis=0).T))])
    gmsh.model.add("cvts_rail_section")
    geo = gmsh.model.geo

    def even_segments(curve, length):
        # an even number of edges on every curve lets the full-quad recombination close
        geo.mesh.setTransfiniteCurve(curve, 2 * max(1, int(np.ceil(length / (2 * size_m)))) + 1)
        return curve

    def splines(start, stop):
        cuts = [start, *corners[(corners > start) & (corners < stop)], stop]
        return [even_segments(geo.addSpline(tags[a:b + 1]), arc_length[b] - arc_length[a])
                for a, b in zip(cuts[:-1], cuts[1:])]

    tags = [geo.addPoint(float(y), float(z), 0.0, size_m) for y, z in half_outline]
    web = geo.addPoint(0.0, height / 2, 0.0, size_m)
    foot = [even_segments(geo.addLine(tags[0], tags[foot_edge]), half_outline[foot_edge, 0])]
    outline_curves = foot + splines(foot_edge, edge) + splines(edge, top)
    symmetry = [even_segments(geo.addLine(tags[top], web), height / 2),
                even_segments(geo.addLine(web, tags[0]), height / 2)]
    geo.addPlaneSurface([geo.addCurveLoop(outline_curves + symmetry)])
    geo.synchronize()
    groups = {"outline": outline_curves, "symmetry": symmetry, "foot_bottom": foot}
    return tags, web, {name: gmsh.model.addPhysicalGroup(1, c) for name, c in groups.items()}


def _generate_quads(gmsh, half_outline, size_m, foot_edge, edge):
    """Mesh the half section, trying gmsh strategies and slightly smaller sizes until no triangle
    is left; returns the geometry tags of `_build_half_geometry` and the QUAD_9 node tags."""
    for factor in _SIZE_FACTORS:
        for algorithm, recombination in _QUAD_STRATEGIES:
            tags, web, group_tags = _build_half_geometry(gmsh, half_outline, factor * size_m, foot_edge, edge)
            for name, value in (("Mesh.RecombineAll", 1), ("Mesh.ElementOrder", 2),
                                ("Mesh.SecondOrderIncomplete", 0), ("Mesh.MeshSizeMax", factor * size_m),
                                ("Mesh.HighOrderOptimize", 2), ("General.NumThreads", 1),
                                ("Mesh.Algorithm", algorithm), ("Mesh.RecombinationAlgorithm", recombination)):
                gmsh.option.setNumber(name, value)
            gmsh.model.mesh.generate(2)
            types, _, element_nodes = gmsh.model.mesh.getElements(2)
            if list(types) == [_GMSH_QUAD9]:
                return tags, web, group_tags, element_nodes[0]
            gmsh.model.remove()
    raise SolverError(f"section mesh: no all-quadrilateral mesh near {size_m:g} m found; try another size_m")


def _mesh_half(half_outline, size_m, foot_edge, edge):
    """gmsh QUAD_9 mesh of the region bounded by ``half_outline`` (foot centre -> head-top centre)
    and the symmetry line; returns nodes, elements, node sets and the Fig. 8a point nodes."""
    import gmsh

    top = half_outline.shape[0] - 1
    owner = not gmsh.isInitialized()
    if owner:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        tags, web, group_tags, element_nodes = _generate_quads(gmsh, half_outline, size_m, foot_edge, edge)
        node_tags, coords, _ = gmsh.model.mesh.getNodes()
        index = np.full(int(node_tags.max()) + 1, -1, dtype=np.int64)
        index[node_tags.astype(np.int64)] = np.arange(node_tags.size)
        elements = index[element_nodes.astype(np.int64)].reshape(-1, 9)
        node_sets = {name: index[gmsh.model.mesh.getNodesForPhysicalGroup(1, tag)[0].astype(np.int64)]
                     for name, tag in group_tags.items()}
        points = {name: index[gmsh.model.mesh.getNodes(0, tag)[0][0].astype(np.int64)]
                  for name, tag in (("railhead_edge", tags[edge]), ("railhead", tags[top]), ("web", web),
                                    ("foot", tags[0]), ("foot_edge", tags[foot_edge]))}
        gmsh.model.remove()
    finally:
        if owner:
            gmsh.finalize()
    used = np.unique(elements)                     # keep only nodes of elements (drops none in practice)
    renumber = np.full(node_tags.size, -1, dtype=np.int64)
    renumber[used] = np.arange(used.size)
    nodes = coords.reshape(-1, 3)[used, :2].copy()
    nodes[renumber[node_sets["symmetry"]], 0] = 0.0
    return (nodes, renumber[elements], {k: np.unique(renumber[v]) for k, v in node_sets.items()},
            {k: int(renumber[v]) for k, v in points.items()})


#: QUAD_9 local node order of a mirrored element that keeps it counter-clockwise.
_MIRROR_ORDER = np.array([0, 3, 2, 1, 7, 6, 5, 4, 8])


def _mirror(nodes, elements, node_sets):
    """Full mesh from a y >= 0 half: the half, then its mirror image (symmetry-line nodes shared)."""
    on_axis = np.zeros(nodes.shape[0], dtype=bool)
    on_axis[node_sets["symmetry"]] = True
    image = np.where(on_axis, np.arange(nodes.shape[0]), nodes.shape[0] + np.cumsum(~on_axis) - 1)
    full = np.vstack([nodes, nodes[~on_axis] * [-1.0, 1.0]])
    elements = np.vstack([elements, image[elements][:, _MIRROR_ORDER]])
    sets = {k: np.unique(np.concatenate([v, image[v]])) for k, v in node_sets.items() if k != "symmetry"}
    sets["symmetry"] = np.zeros(0, dtype=np.int64)
    return full, elements, sets
