"""Elastic and rigid wheelset bases (paper §2.2.1, Eq. 9-16).

The axle is a Timoshenko beam along y (the track's lateral axis, wheelset centre at y = 0) bending in
the vertical y-z plane; the wheels are rigid masses with their diametral rotary inertia, lumped at the
running circles y = -b, +b; the axle boxes are point masses at the journals y = -d_w, +d_w, where the
primary suspension acts. Free-free modes, the two rigid-body modes (vertical translation, roll) first.
Displacements ``u_z = Phi q`` at the nodes, z upward (paper Eq. 12 writes Z = -Phi q with z downward).
Index 0 of the ``wheels`` and ``journals`` node sets is the right side (y < 0, rail No. 1 of paper
Fig. 3), index 1 the left side.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np

from .. import checks
from ..errors import InputError
from .basis import ModalBasis, input_hash
from .beam import assemble_planar_beam, check_mode_request, frequencies_hz, lowest_modes, rigid_planar_modes

#: Relative tolerance of the [totals] check in a wheelset file.
TOTALS_TOLERANCE = 1e-3


@dataclasses.dataclass(frozen=True)
class WheelsetData:
    """Wheelset parameters (SI) read from ``models/vehicles/<name>.toml``.

    ``stations_m`` (n + 1,) increasing y positions; ``diameters_m`` (n,) axle diameter between
    consecutive stations; ``modal_damping_ratio`` of the elastic modes (the coupled model's 2 zeta omega).
    """

    name: str
    youngs_modulus_Pa: float
    shear_modulus_Pa: float
    density_kg_m3: float
    shear_coefficient: float
    stations_m: tuple
    diameters_m: tuple
    wheel_mass_kg: float
    wheel_diametral_inertia_kg_m2: float
    axle_box_mass_kg: float
    wheel_radius_m: float
    contact_half_distance_m: float
    journal_half_distance_m: float
    source_file: str
    modal_damping_ratio: float = 0.0

    @classmethod
    def from_spec(cls, spec):
        """From a wheelset file's spec (`cvts_mbs.spec.WheelsetFile`); its ``totals``, where given, must equal the
        parts' sums within `TOTALS_TOLERANCE`."""
        axle, geometry = spec.axle, spec.geometry
        wheelset = cls(
            name=spec.name, youngs_modulus_Pa=axle.youngs_modulus_Pa, shear_modulus_Pa=axle.shear_modulus_Pa,
            density_kg_m3=axle.density_kg_m3, shear_coefficient=axle.shear_coefficient, stations_m=axle.stations_m,
            diameters_m=axle.diameters_m, wheel_mass_kg=spec.wheels.mass_kg,
            wheel_diametral_inertia_kg_m2=spec.wheels.diametral_inertia_kg_m2, axle_box_mass_kg=spec.axle_boxes.mass_kg,
            wheel_radius_m=geometry.wheel_radius_m, contact_half_distance_m=geometry.contact_half_distance_m,
            journal_half_distance_m=geometry.journal_half_distance_m, source_file=str(spec.source_file or spec.file),
            modal_damping_ratio=axle.modal_damping_ratio)
        source = f"{Path(spec.source_file).name}: " if spec.source_file else ""
        for key, actual in (("mass_kg", wheelset.total_mass_kg), ("roll_inertia_kg_m2", wheelset.roll_inertia_kg_m2)):
            target = getattr(spec.totals, key)
            if target is not None and abs(actual - target) > TOTALS_TOLERANCE * target:
                raise InputError(f"{source}totals.{key}: the parts sum to {actual:.6g}, the file states {target:g} "
                                 f"(tolerance {TOTALS_TOLERANCE:.0e})")
        return wheelset

    def _segments(self):
        stations, diameters = np.array(self.stations_m), np.array(self.diameters_m)
        return stations[:-1], stations[1:], np.pi * diameters**2 / 4, np.pi * diameters**4 / 64

    @property
    def axle_mass_kg(self):
        start, end, area, _ = self._segments()
        return float(self.density_kg_m3 * np.sum(area * (end - start)))

    @property
    def total_mass_kg(self):
        """Axle + 2 wheels + 2 axle boxes, kg."""
        return self.axle_mass_kg + 2 * (self.wheel_mass_kg + self.axle_box_mass_kg)

    @property
    def roll_inertia_kg_m2(self):
        """Inertia about the x axis through the centre: int rho (A y^2 + I) dy + wheels + boxes, kg m^2."""
        start, end, area, second_moment = self._segments()
        axle = self.density_kg_m3 * np.sum(area * (end**3 - start**3) / 3 + second_moment * (end - start))
        wheels = 2 * (self.wheel_mass_kg * self.contact_half_distance_m**2 + self.wheel_diametral_inertia_kg_m2)
        return float(axle + wheels + 2 * self.axle_box_mass_kg * self.journal_half_distance_m**2)


def load_wheelset(name_or_path="wheelset_highspeed"):
    """A wheelset file (a name in ``models/vehicles``, a path, or its table as a dict) as `WheelsetData`."""
    from ..spec import read_wheelset

    return WheelsetData.from_spec(read_wheelset(name_or_path))


def _mesh(wheelset, element_size_m):
    """Node positions (n_nodes,) with nodes at every station, at 0, +-b and +-d_w; element segment index."""
    b, d_w = wheelset.contact_half_distance_m, wheelset.journal_half_distance_m
    breaks = np.unique(np.round(np.r_[wheelset.stations_m, 0.0, -b, b, -d_w, d_w], 12))
    ends = np.round(np.array(wheelset.stations_m)[[0, -1]], 12)    # rounded alike: the axle ends stay nodes
    breaks = breaks[(breaks >= ends[0]) & (breaks <= ends[1])]
    pieces = [np.linspace(a, c, math.ceil((c - a) / element_size_m - 1e-9) + 1)[:-1]
              for a, c in zip(breaks[:-1], breaks[1:])]
    nodes = np.r_[np.concatenate(pieces), breaks[-1]]
    midpoints = (nodes[:-1] + nodes[1:]) / 2
    segment = np.searchsorted(np.array(wheelset.stations_m), midpoints) - 1
    return nodes, segment


def wheelset_matrices(wheelset, element_size_m=0.02):
    """Free-free K, M of the wheelset beam.

    Parameters
    ----------
    wheelset : WheelsetData
    element_size_m : largest element length along the axle, m

    Returns
    -------
    stiffness, mass : (2 n_nodes, 2 n_nodes) CSR, DOFs (w, psi) per node; psi = dw/dy = rotation about x
    node_y_m : (n_nodes,) node positions, m
    node_sets : {"journals": (2,), "wheels": (2,), "axle": (n_nodes,)} node indices
    """
    size = float(checks.positive("element_size_m", element_size_m))
    length = wheelset.stations_m[-1] - wheelset.stations_m[0]
    if size > length:
        raise InputError(f"element_size_m: must not exceed the axle length ({length:g} m), got {size:g}")
    nodes, segment = _mesh(wheelset, size)
    diameter = np.array(wheelset.diameters_m)[segment]
    area, second_moment = np.pi * diameter**2 / 4, np.pi * diameter**4 / 64
    find = lambda y: int(np.argmin(np.abs(nodes - y)))  # noqa: E731
    b, d_w = wheelset.contact_half_distance_m, wheelset.journal_half_distance_m
    node_sets = {"journals": np.array([find(-d_w), find(d_w)]), "wheels": np.array([find(-b), find(b)]),
                 "axle": np.arange(nodes.size)}
    lumped_mass, lumped_inertia = np.zeros(nodes.size), np.zeros(nodes.size)
    lumped_mass[node_sets["wheels"]] += wheelset.wheel_mass_kg
    lumped_inertia[node_sets["wheels"]] += wheelset.wheel_diametral_inertia_kg_m2
    lumped_mass[node_sets["journals"]] += wheelset.axle_box_mass_kg
    stiffness, mass = assemble_planar_beam(
        nodes, wheelset.youngs_modulus_Pa * second_moment,
        wheelset.shear_coefficient * wheelset.shear_modulus_Pa * area,
        wheelset.density_kg_m3 * area, wheelset.density_kg_m3 * second_moment, lumped_mass, lumped_inertia)
    return stiffness, mass, nodes, node_sets


def wheelset_basis(vehicle="wheelset_highspeed", elastic=True, element_size_m=0.02, n_modes=None, f_max_hz=None):
    """Modal basis of an elastic (free-free Timoshenko axle) or rigid wheelset (paper Eq. 11-16).

    Parameters
    ----------
    vehicle : wheelset file name in ``models/vehicles``, a path, or the file's table (dict) (see `load_wheelset`)
    elastic : True: free-free modes of the beam model, the two rigid-body modes included;
        False: the rigid wheelset, i.e. the two rigid-body modes only (from the same mass matrix)
    element_size_m : largest axle element length, m
    n_modes : number of modes (rigid-body modes included; at most 2 for the rigid wheelset), or
    f_max_hz : all modes up to this frequency, Hz (the rigid wheelset accepts either or neither)

    Returns
    -------
    ModalBasis
        Stored nodes: all axle nodes at (0, y, 0) (axle axis; the contact points lie R below the
        ``wheels`` nodes). Shapes u_z only. Mode 0 is the vertical translation (``1/Phi^2`` = total
        mass), mode 1 the roll (``u_z = theta y``, ``1/theta^2`` = roll inertia), then
        ``vertical_bending``.
    """
    wheelset = load_wheelset(vehicle)
    stiffness, mass, nodes, node_sets = wheelset_matrices(wheelset, element_size_m)
    rigid = rigid_planar_modes(nodes, mass, centre_m=0.0)
    if elastic:
        omega2, modes = lowest_modes(stiffness, mass, n_modes, f_max_hz, rigid_modes=rigid)
    else:
        if n_modes is not None or f_max_hz is not None:  # the rigid wheelset has 2 DOFs
            n_modes, f_max_hz = check_mode_request(n_modes, f_max_hz, 2)
        modes = rigid[:, : n_modes or 2]
        omega2 = np.zeros(modes.shape[1])
    n_rigid, n_dof = min(2, omega2.size), int(stiffness.shape[0]) if elastic else 2
    shapes = np.zeros((nodes.size, 3, omega2.size))
    shapes[:, 2, :] = modes[0::2]
    inputs = {"builder": "wheelset_basis", "vehicle": str(vehicle), "wheelset": dataclasses.asdict(wheelset),
              "elastic": bool(elastic), "element_size_m": float(element_size_m), "n_modes": n_modes,
              "f_max_hz": f_max_hz}
    metadata = {**inputs, "body": "wheelset", "model": "timoshenko" if elastic else "rigid",
                "n_dof": n_dof, "n_free_dof": n_dof,
                "n_elements": int(nodes.size - 1),
                "total_mass_kg": wheelset.total_mass_kg, "roll_inertia_kg_m2": wheelset.roll_inertia_kg_m2,
                "axle_mass_kg": wheelset.axle_mass_kg, "input_hash": input_hash(inputs)}
    return ModalBasis(frequencies_hz=frequencies_hz(omega2), shapes=shapes,
                      coordinates=np.column_stack([np.zeros(nodes.size), nodes, np.zeros(nodes.size)]),
                      node_sets=node_sets,
                      mode_classes=["rigid_body"] * n_rigid + ["vertical_bending"] * (omega2.size - n_rigid),
                      metadata=metadata)
