"""The modal basis container shared by rails and wheelsets (paper Eq. 11-14, 18-25).

Frame and signs (one convention for the whole package): x along the track / along the axle,
y lateral (to the left), z vertical, positive **upward**. Mode shapes are translations
(u_x, u_y, u_z) in that frame, mass-normalised (Phi^T M Phi = I over the full model), stored only
at the nodes that carry forces or outputs, grouped in named node sets.
"""

import dataclasses
import functools
import hashlib
import json
from pathlib import Path

import numpy as np

from .. import checks
from ..errors import InputError
from ..io import atomic_path

#: Written into every saved basis; enters the basis cache key, so that a change of what a basis stores
#: invalidates the cached files (`cvts_mbs.modal.cache.cache_key`). Version 2 adds the ``arrays`` group.
BASIS_FORMAT = "cvts-mbs modal basis 2"

#: Relative size below which an entry of a pad coupling G counts as no coupling between two rail modes.
COUPLING_TOLERANCE = 1e-10

#: Mode classes a basis may use (the JSON summaries list them per mode).
MODE_CLASSES = (
    "rigid_body",
    "vertical_bending",
    "lateral_bending",
    "torsion",
    "longitudinal",
    "foot_flapping",
    "web_bending",
    "cross_section",
    "mixed",
)


def input_hash(inputs):
    """SHA-256 over a JSON-serialisable description of the inputs (mesh, material, ends, ...)."""
    text = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclasses.dataclass
class ModalBasis:
    """Reduced FE basis of one flexible body.

    Attributes
    ----------
    frequencies_hz : (n_modes,) natural frequencies, ascending, Hz
    shapes : (n_nodes, 3, n_modes) mass-normalised translations at the stored nodes, m/sqrt(kg)
    coordinates : (n_nodes, 3) undeformed positions of the stored nodes, m
    node_sets : name -> (k,) int indices into the stored nodes
        (e.g. ``running_surface``, ``pad_faces``, ``journals``, ``wheels``)
    mode_classes : (n_modes,) one of `MODE_CLASSES` each
    metadata : JSON-serialisable dict (body, model, mesh, material, ends, ``input_hash``, ...)
    arrays : name -> numpy array, further data too large for the metadata. Rails keep here their axial
        field for `rows_at` and `residual_at` (``metadata["rail_line"]`` describes it,
        `cvts_mbs.modal.rail_line`):

        - waveguide (``kind`` "sine"): ``line_wavenumbers_rad_m``, ``line_phases_rad`` (n_modes,) and
          ``line_section_shapes`` (n_points, 3, n_modes) at the section points
          ``metadata["rail_line"]["points"]``; with a residual, ``line_residual_wavenumbers_rad_m``,
          ``line_residual_phases_rad``, ``line_residual_terms_m_N`` (n_terms,);
        - beam (``kind`` "beam"): ``line_rotation_<plane>`` (n_nodes, n_modes) nodal rotations psi
          (the deflections are the ``running_surface`` rows of ``shapes``); with a residual,
          ``line_residual_element_blocks_m_N`` (n_elements, 4, 4).
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    coordinates: np.ndarray
    node_sets: dict
    mode_classes: list
    metadata: dict = dataclasses.field(default_factory=dict)
    arrays: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        self.frequencies_hz = np.asarray(self.frequencies_hz, dtype=float)
        self.shapes = np.asarray(self.shapes, dtype=float)
        self.coordinates = np.asarray(self.coordinates, dtype=float)
        self.node_sets = {k: np.asarray(v, dtype=np.int64) for k, v in self.node_sets.items()}
        self.mode_classes = [str(c) for c in self.mode_classes]
        self.arrays = {k: np.asarray(v) for k, v in self.arrays.items()}
        n_nodes, n_modes = self.coordinates.shape[0], self.frequencies_hz.size
        if self.shapes.shape != (n_nodes, 3, n_modes):
            raise ValueError(f"shapes: expected shape {(n_nodes, 3, n_modes)}, got {self.shapes.shape}")
        if len(self.mode_classes) != n_modes:
            raise ValueError("mode_classes: one class per mode required")
        unknown = set(self.mode_classes) - set(MODE_CLASSES)
        if unknown:
            raise ValueError(f"mode_classes: unknown classes {sorted(unknown)}")

    @property
    def n_modes(self):
        return self.frequencies_hz.size

    @property
    def omega_rad_s(self):
        """Natural circular frequencies, rad/s."""
        return 2 * np.pi * self.frequencies_hz

    def shapes_at(self, node_set, direction="z"):
        """Mode shape rows at a named node set, shape (k, n_modes), m/sqrt(kg)."""
        if node_set not in self.node_sets:
            raise InputError(f"node_set: unknown {node_set!r}; known: {', '.join(self.node_sets)}")
        return self.shapes[self.node_sets[node_set], "xyz".index(direction), :]

    def shapes_along(self, node_set, x_m, direction="z"):
        """Mode shape rows at positions ``x_m`` along a line node set, shape (len(x_m), n_modes).

        Exact where a position coincides with a stored node (within 1e-9 m); in between, a cubic
        spline through the set's nodes (error ~ (k dx)^4 / 384 for wavenumber k and node spacing dx).
        """
        from scipy.interpolate import CubicSpline

        rows = self.shapes_at(node_set, direction)
        x_nodes = self.coordinates[self.node_sets[node_set], 0]
        order = np.argsort(x_nodes)
        x_nodes, rows = x_nodes[order], rows[order]
        x = np.atleast_1d(np.asarray(x_m, dtype=float))
        if np.any((x < x_nodes[0] - 1e-9) | (x > x_nodes[-1] + 1e-9)):
            raise InputError(f"x_m: positions must lie within the {node_set!r} nodes "
                             f"[{x_nodes[0]:g}, {x_nodes[-1]:g}] m")
        nearest = np.clip(np.searchsorted(x_nodes, x), 0, x_nodes.size - 1)
        previous = np.clip(nearest - 1, 0, x_nodes.size - 1)
        closest = np.where(np.abs(x_nodes[previous] - x) < np.abs(x_nodes[nearest] - x), previous, nearest)
        on_node = np.abs(x_nodes[closest] - x) <= 1e-9
        if np.all(on_node):
            return rows[closest]
        spline = CubicSpline(x_nodes, rows, axis=0)
        return np.where(on_node[:, None], rows[closest], spline(x))

    def rows_at(self, x_m, point="running_surface", direction="z"):
        """Mode-shape rows at any positions along the rail, exact (moving contacts), (n_x, n_modes), m/sqrt(kg).

        Parameters
        ----------
        x_m : (n_x,) positions along the rail, m: within the rail, or any value on a ring rail
            (``ends`` "periodic": wrapped, so a vehicle can circle it)
        point : a line section point of the rail (``metadata["rail_line"]["points"]``, e.g.
            ``running_surface`` = ``railhead``, ``foot``), or a list of them: then (n_points, n_x, n_modes), the
            waveguide's harmonics evaluated once for all
        direction : "x", "y" or "z"

        Waveguide rail: section amplitude times sin / cos(k x + phi), exact. Beam rail: the element
        shape functions between the nodes (exact for the FE model; a beam section is rigid, so every
        point carries the same u_y, u_z, and u_x = 0). At a stored node both equal the stored row.
        (`shapes_along` keeps its cubic spline through the stored nodes.)
        """
        from . import rail_line

        line = self._rail_line()
        checks.choice("direction", direction, ("x", "y", "z"))
        names = ["railhead" if p == "running_surface" else p for p in ([point] if isinstance(point, str) else point)]
        for name in names:
            checks.choice("point", name, line["points"] + ["running_surface"])
        component = "xyz".index(direction)
        x = np.atleast_1d(checks.as_finite_array("x_m", x_m))
        if line["kind"] == "sine":
            if line["ends"] != "periodic" and np.any((x < 0) | (x > line["length_m"])):
                raise InputError(f"x_m: positions must lie on the rail [0, {line['length_m']:g}] m")
            amplitudes = self.arrays["line_section_shapes"][[line["points"].index(name) for name in names], component]
            rows = rail_line.sine_rows(x, self.arrays["line_wavenumbers_rad_m"], self.arrays["line_phases_rad"],
                                       amplitudes, axial=direction == "x", harmonics=self._line_harmonics["line"],
                                       values=self._harmonic_values(x, direction == "x"))
        else:
            plane = {"z": "vertical", "y": "lateral"}.get(direction)
            if plane not in line["planes"]:
                rows = np.zeros((x.size, self.n_modes))          # no axial DOF, or the plane is not modelled
            else:
                section = line["planes"][plane]
                rows = rail_line.element_rows(x, self._beam_line["node_x_m"], self._beam_line[plane],
                                              self.arrays[f"line_rotation_{plane}"], section["bending_stiffness_N_m2"],
                                              section["shear_stiffness_N"], periodic=line["ends"] == "periodic")
            rows = np.broadcast_to(rows, (len(names),) + rows.shape)     # a rigid section: every point alike
        return rows[0] if isinstance(point, str) else rows

    def residual_at(self, x_m):
        """Residual flexibility of the discarded modes under a vertical unit load on the running surface at
        any positions x (the contact's own compliance, exact), (n_x,), m/N.

        Waveguide: sum_j t_j sin^2(k_j x + phi_j) over the rail's axial orders; beam: N(xi)^T C_e N(xi)
        with the element's residual compliance block plus the clamped-element compliance of a load
        inside the element (`cvts_mbs.modal.rail_line.element_residual`). At the positions of
        ``metadata["residual_flexibility"]`` that are nodes (beam) or at any of them (waveguide) it is the
        diagonal of that matrix (whose beam loads between nodes are spline-weighted, see
        `cvts_mbs.modal.beam.beam_rail_basis`). Needs a basis built with ``residual_positions_m``.
        """
        from . import rail_line

        line = self._rail_line()
        if not line.get("residual"):
            raise InputError("residual_positions_m: the basis was built without a residual flexibility "
                             "(give residual_positions_m to its builder)")
        if line["kind"] == "sine":
            x = np.atleast_1d(checks.as_finite_array("x_m", x_m))
            return rail_line.sine_residual(x, self.arrays["line_residual_wavenumbers_rad_m"],
                                           self.arrays["line_residual_phases_rad"],
                                           self.arrays["line_residual_terms_m_N"],
                                           harmonics=self._line_harmonics["line_residual"],
                                           values=self._harmonic_values(x))
        section = line["planes"]["vertical"]
        return rail_line.element_residual(x_m, self._beam_line["node_x_m"],
                                          self.arrays["line_residual_element_blocks_m_N"],
                                          section["bending_stiffness_N_m2"], section["shear_stiffness_N"],
                                          periodic=line["ends"] == "periodic")

    @functools.cached_property
    def _beam_line(self):
        """A beam rail's node positions along the running line and its nodal deflections per plane (taken
        once: `rows_at` runs every time step of a moving-contact simulation)."""
        nodes = self.node_sets["running_surface"]
        return {"node_x_m": self.coordinates[nodes, 0].copy(),
                **{plane: self.shapes[nodes, "xyz".index({"vertical": "z", "lateral": "y"}[plane])].copy()
                   for plane in self._rail_line()["planes"]}}

    @functools.cached_property
    def _line_harmonics(self):
        """A waveguide rail's distinct harmonics of its rows ("line") and residual terms ("line_residual") in one
        table (`distinct_harmonics` of both together), with each mode's and each term's column there: {prefix:
        (harmonics (n_h, 2), columns)}, taken once (as `_beam_line`)."""
        from .rail_line import distinct_harmonics

        arrays = self.arrays
        prefixes = [prefix for prefix in ("line", "line_residual") if f"{prefix}_wavenumbers_rad_m" in arrays]
        harmonics, columns = distinct_harmonics(
            np.concatenate([arrays[f"{prefix}_wavenumbers_rad_m"] for prefix in prefixes]),
            np.concatenate([arrays[f"{prefix}_phases_rad"] for prefix in prefixes]))
        ends = np.cumsum([0] + [arrays[f"{prefix}_wavenumbers_rad_m"].size for prefix in prefixes])
        return {prefix: (harmonics, columns[a:b]) for prefix, a, b in zip(prefixes, ends[:-1], ends[1:])}

    def _harmonic_values(self, x, axial=False):
        """`harmonic_values` of `_line_harmonics` at x, kept for the last positions asked for: the rows, the section
        points and the residual at the same positions (moving contacts) share one evaluation."""
        from .rail_line import harmonic_values

        last = self.__dict__.get("_last_harmonic_values")
        if last is not None and last[0] == axial and np.array_equal(last[1], x):
            return last[2]
        values = harmonic_values(x, self._line_harmonics["line"][0], axial)
        self.__dict__["_last_harmonic_values"] = (axial, x.copy(), values)
        return values

    def _rail_line(self):
        from .rail_line import RAIL_LINE_KINDS

        line = self.metadata.get("rail_line")
        if line is None:
            raise InputError("basis: no rail line stored (a rail basis of this version has one; rebuild it)")
        checks.choice("rail_line kind", line["kind"], RAIL_LINE_KINDS)
        return line

    def save(self, path):
        """Write the basis to one HDF5 file (atomically)."""
        import h5py

        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = BASIS_FORMAT
                f.attrs["metadata"] = json.dumps(self.metadata, sort_keys=True, default=str)
                f.create_dataset("frequencies_hz", data=self.frequencies_hz).attrs["unit"] = "Hz"
                f.create_dataset("shapes", data=self.shapes, compression="gzip").attrs["unit"] = "m/sqrt(kg)"
                f.create_dataset("coordinates", data=self.coordinates).attrs["unit"] = "m"
                f.create_dataset("mode_classes", data=np.array(self.mode_classes, dtype="S"))
                group = f.create_group("node_sets")
                for name, index in self.node_sets.items():
                    group.create_dataset(name, data=index)
                arrays = f.create_group("arrays")
                for name, value in self.arrays.items():
                    arrays.create_dataset(name, data=value, compression="gzip" if value.size > 1000 else None)

    @classmethod
    def load(cls, path):
        """Read a basis written by `save`."""
        import h5py

        path = Path(path)
        if not path.is_file():
            raise InputError(f"modal basis file: not found: {path}")
        try:
            with h5py.File(path, "r") as f:
                return cls(
                    frequencies_hz=f["frequencies_hz"][()],
                    shapes=f["shapes"][()],
                    coordinates=f["coordinates"][()],
                    node_sets={k: v[()] for k, v in f["node_sets"].items()},
                    mode_classes=[c.decode() for c in f["mode_classes"][()]],
                    metadata=json.loads(f.attrs["metadata"]),
                    arrays={k: v[()] for k, v in f["arrays"].items()} if "arrays" in f else {},
                )
        except (OSError, KeyError) as exc:
            raise InputError(f"modal basis file: unreadable {path}: {exc}") from None


def rail_blocks(coupling, tolerance=COUPLING_TOLERANCE):
    """Groups of rail modes coupled by the pad matrix G (connected components of |G| > tol max|G|)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    pattern = csr_matrix(np.abs(coupling) > tolerance * np.max(np.abs(coupling)))
    n_blocks, labels = connected_components(pattern, directed=False)
    return [np.flatnonzero(labels == b) for b in range(n_blocks)]
