"""Car body and bogies: the 9 rigid-body DOFs of the vertical vehicle model (paper §2.2.1, Eq. 4-9).

Coordinates, in this order (`VEHICLE_DOFS`): for the car body, bogie 1 (front, x = +l_c) and bogie 2
(rear, x = -l_c): vertical displacement z (m, upward), pitch (rad, about +y) and roll (rad, about +x),
right-handed, so that a point at (x, y) relative to the body's centre moves vertically by
``z - x pitch + y roll``. The train runs towards +x; wheelsets 1, 2 belong to bogie 1 (x = l_c +- l_t),
wheelsets 3, 4 to bogie 2. Side index 0 is the right side (y < 0, rail No. 1 of paper Fig. 3).

Force elements are written as deflections ``d = B q`` (compression positive) with generalised forces
``-B^T f``; this module gives the vehicle's share of B for the secondary and primary suspensions.
"""

import dataclasses

import numpy as np

from .elements.rubber import RubberElement

VEHICLE_DOFS = ("car_z", "car_pitch", "car_roll", "bogie1_z", "bogie1_pitch", "bogie1_roll",
                "bogie2_z", "bogie2_pitch", "bogie2_roll")
GRAVITY_M_S2 = 9.81
SIDES = (-1.0, 1.0)  # y sign of side 0 (right) and side 1 (left)


def point_rows(x, y):
    """Rows (k, 3) mapping (z, pitch, roll) of a rigid body to the vertical displacement of points (x, y)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return np.stack([np.ones_like(x), -x, y], axis=-1)


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """Rigid car body and bogies with their suspensions (SI units; stiffness and damping per spring)."""

    name: str
    car_mass_kg: float
    car_roll_inertia_kg_m2: float
    car_pitch_inertia_kg_m2: float
    bogie_mass_kg: float
    bogie_roll_inertia_kg_m2: float
    bogie_pitch_inertia_kg_m2: float
    secondary_stiffness_N_m: float
    secondary_damping_N_s_m: float
    secondary_longitudinal_stiffness_N_m: float
    primary_longitudinal_stiffness_N_m: float
    half_bogie_spacing_m: float
    half_wheelbase_m: float
    secondary_half_span_m: float
    primary_half_span_m: float
    car_body_above_secondary_m: float
    secondary_above_bogie_m: float
    bogie_above_primary_m: float
    primary: RubberElement
    wheelset: str

    @classmethod
    def from_spec(cls, spec):
        """From a vehicle file's spec (`cvts_mbs.spec.VehicleFile`); ``wheelset`` is its wheelset file's reference."""
        car, bogie, geometry = spec.car_body, spec.bogie, spec.geometry
        secondary = spec.secondary_suspension
        return cls(
            name=spec.name, car_mass_kg=car.mass_kg, car_roll_inertia_kg_m2=car.roll_inertia_kg_m2,
            car_pitch_inertia_kg_m2=car.pitch_inertia_kg_m2, bogie_mass_kg=bogie.mass_kg,
            bogie_roll_inertia_kg_m2=bogie.roll_inertia_kg_m2, bogie_pitch_inertia_kg_m2=bogie.pitch_inertia_kg_m2,
            secondary_stiffness_N_m=secondary.vertical_stiffness_N_m,
            secondary_damping_N_s_m=secondary.vertical_damping_N_s_m,
            secondary_longitudinal_stiffness_N_m=secondary.longitudinal_stiffness_N_m,
            primary_longitudinal_stiffness_N_m=spec.primary_suspension.longitudinal_stiffness_N_m,
            half_bogie_spacing_m=geometry.half_bogie_spacing_m, half_wheelbase_m=geometry.half_wheelbase_m,
            secondary_half_span_m=geometry.secondary_half_span_m, primary_half_span_m=geometry.primary_half_span_m,
            car_body_above_secondary_m=geometry.car_body_above_secondary_m,
            secondary_above_bogie_m=geometry.secondary_above_bogie_m, bogie_above_primary_m=geometry.bogie_above_primary_m,
            primary=RubberElement.from_spec(spec.primary_element), wheelset=spec.wheelset.file or spec.wheelset.name)

    @property
    def bogie_positions_m(self):
        """x of bogie 1 and bogie 2 relative to the car body centre, m."""
        return np.array([self.half_bogie_spacing_m, -self.half_bogie_spacing_m])

    @property
    def wheelset_positions_m(self):
        """x of wheelsets 1-4 relative to the car body centre, m (1 leads)."""
        lc, lt = self.half_bogie_spacing_m, self.half_wheelbase_m
        return np.array([lc + lt, lc - lt, -lc + lt, -lc - lt])

    def mass_matrix(self):
        """Diagonal (9, 9) mass matrix, kg and kg m^2."""
        car = [self.car_mass_kg, self.car_pitch_inertia_kg_m2, self.car_roll_inertia_kg_m2]
        bogie = [self.bogie_mass_kg, self.bogie_pitch_inertia_kg_m2, self.bogie_roll_inertia_kg_m2]
        return np.diag(car + bogie + bogie)

    def gravity_force(self):
        """Generalised gravity force on the 9 DOFs, N (z upward, so negative on the z DOFs)."""
        force = np.zeros(9)
        force[[0, 3, 6]] = -GRAVITY_M_S2 * np.array([self.car_mass_kg, self.bogie_mass_kg, self.bogie_mass_kg])
        return force

    def secondary_rows(self):
        """B (4, 9) of the secondary springs, ordered (bogie 1 right, left, bogie 2 right, left):
        compression = bogie top point up minus car body point up."""
        rows = np.zeros((4, 9))
        for k, (bogie, side) in enumerate([(b, s) for b in range(2) for s in SIDES]):
            x_car, y = self.bogie_positions_m[bogie], side * self.secondary_half_span_m
            rows[k, 0:3] = -point_rows(x_car, y)
            rows[k, 3 + 3 * bogie : 6 + 3 * bogie] = point_rows(0.0, y)
        return rows

    def primary_rows(self):
        """Vehicle part of B (8, 9) of the primary suspensions, ordered (wheelset 1 right, left,
        wheelset 2 right, ...): minus the bogie point above each axle box (the wheelset's journal
        displacement is added by the model that owns the wheelset coordinates)."""
        rows = np.zeros((8, 9))
        offsets = (self.half_wheelbase_m, -self.half_wheelbase_m)
        for k in range(8):
            wheelset, side = divmod(k, 2)
            bogie = wheelset // 2
            rows[k, 3 + 3 * bogie : 6 + 3 * bogie] = -point_rows(offsets[wheelset % 2], SIDES[side] * self.primary_half_span_m)
        return rows

    def longitudinal_stiffness(self):
        """(9, 9) pitch stiffness from the longitudinal springs acting through the heights h1-h3
        (paper Eq. 5, 8): 2 K_sx h1^2 on the car pitch per bogie, K_sx h1 h2 car-bogie coupling,
        2 (K_px h3^2 + K_sx h2^2) on each bogie pitch (4 secondary, 8 primary springs in all)."""
        ksx, kpx = self.secondary_longitudinal_stiffness_N_m, self.primary_longitudinal_stiffness_N_m
        h1, h2, h3 = self.car_body_above_secondary_m, self.secondary_above_bogie_m, self.bogie_above_primary_m
        stiffness = np.zeros((9, 9))
        for bogie in range(2):
            # two secondary springs per bogie: relative longitudinal motion h1 pitch_c + h2 pitch_t
            lever = np.zeros(9)
            lever[1], lever[4 + 3 * bogie] = h1, h2
            stiffness += 2 * ksx * np.outer(lever, lever)
            # four primary springs per bogie, longitudinal motion h3 pitch_t against the wheelset
            stiffness[4 + 3 * bogie, 4 + 3 * bogie] += 4 * kpx * h3**2
        return stiffness

    def static_primary_load_N(self):
        """Static compression force of each primary axle box, N: (M_c / 8 + M_t / 4) g."""
        return GRAVITY_M_S2 * (self.car_mass_kg / 8 + self.bogie_mass_kg / 4)

    def static_secondary_load_N(self):
        """Static compression force of each secondary spring, N: M_c g / 4."""
        return GRAVITY_M_S2 * self.car_mass_kg / 4


def load_vehicle(name_or_path="highspeed_passenger"):
    """A vehicle file from ``models/vehicles`` (or a path) as a `Vehicle`."""
    from .spec import read_vehicle

    return Vehicle.from_spec(read_vehicle(name_or_path))
