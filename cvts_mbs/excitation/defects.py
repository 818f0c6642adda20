"""Discrete defects for the time-domain solver: wheel flats, dipped joints and welds, corrugation.

Each defect is a small frozen class with validated parameters and a vectorised ``profile(s)``: the
vertical geometry (m; negative = a dip, material missing) as a function of

* the position s along the rail (m) for rail defects (``acts_on == "rail"``): the solver passes
  each wheel's contact position s_j(t) = s_0 + V t - x_j (`cvts_mbs.excitation.samples.wheel_rail_positions`);
* the rolling distance s of the wheel (m, arc length turned on its tread) for wheel defects
  (``acts_on == "wheel"``): V t for a wheel rolling without slip, periodic in the circumference
  2 pi R.

A wheel dip and a rail dip of the same depth relieve the contact alike, so the irregularity at a
contact is the sum of the rail and the wheel profiles there. Rail defects are zero outside
[start_m, start_m + length]; ``start_m`` places a wheel defect on the tread. A scenario may place a rail
defect by its rail position instead (``position_m``, `load_defects`): where it lies on the model's rail, which
moving contacts run over.

The wheel-flat profiles are the radial deviation of the tread from its circle, the usual equivalent
irregularity; they are not the path of the wheel centre of a rigid wheel pivoting on the flat's
edges, which the contact model would have to resolve.
"""

import dataclasses

import numpy as np

from .. import checks
from ..errors import InputError


def _raised_cosine_dip(u, wavelength, depth, span):
    """-(depth / 2)(1 - cos(2 pi u / wavelength)) for 0 <= u <= span, 0 elsewhere."""
    inside = (u >= 0) & (u <= span)
    return np.where(inside, -0.5 * depth * (1 - np.cos(2 * np.pi * u / wavelength)), 0.0)


def _scalar(rule, name, value):
    return float(rule(name, value))


@dataclasses.dataclass(frozen=True)
class FreshWheelFlat:
    """Sharp (new) wheel flat: a chord of length ``length_m`` cut into the tread of radius
    ``wheel_radius_m``, its leading edge at rolling distance ``start_m``; periodic in 2 pi R.

    At the angle phi from the chord's centre (|phi| <= theta_0 = arcsin(l / 2R)) the tread lies on
    the chord, R cos(theta_0) / cos(phi) from the wheel centre, so the profile is
    R cos(theta_0) / cos(phi) - R, of depth d = R - sqrt(R^2 - l^2 / 4) = l^2 / (8 R) (1 + O(l^2 / R^2))
    at the centre. The flat spans the arc 2 R theta_0 (slightly longer than the chord).
    """

    length_m: float
    wheel_radius_m: float
    start_m: float = 0.0
    acts_on = "wheel"

    def __post_init__(self):
        length = _scalar(checks.positive, "length_m", self.length_m)
        radius = _scalar(checks.positive, "wheel_radius_m", self.wheel_radius_m)
        if length >= 2 * radius:
            raise InputError(f"length_m: a flat's chord must be shorter than the wheel diameter "
                             f"({2 * radius:g} m), got {length:g}")
        _scalar(checks.as_finite_array, "start_m", self.start_m)

    @property
    def half_angle_rad(self):
        """theta_0 = arcsin(l / 2R) (rad)."""
        return float(np.arcsin(self.length_m / (2 * self.wheel_radius_m)))

    @property
    def depth_m(self):
        """Depth at the centre, the chord's sagitta R - sqrt(R^2 - l^2 / 4) (m)."""
        return self.wheel_radius_m * (1 - np.cos(self.half_angle_rad))

    @property
    def circumference_m(self):
        return 2 * np.pi * self.wheel_radius_m

    def profile(self, rolling_distance_m):
        """Radial deviation of the tread (m, <= 0) at the rolling distance (m, any shape)."""
        radius, theta0 = self.wheel_radius_m, self.half_angle_rad
        u = np.mod(checks.as_finite_array("rolling_distance_m", rolling_distance_m) - self.start_m,
                   self.circumference_m)
        phi = np.minimum(np.abs(u / radius - theta0), theta0)
        return np.where(u <= 2 * radius * theta0, radius * (np.cos(theta0) / np.cos(phi) - 1), 0.0)


@dataclasses.dataclass(frozen=True)
class RoundedWheelFlat:
    """Rounded (worn) wheel flat: -(d/2)(1 - cos(2 pi u / l)) over 0 <= u <= l, u the rolling
    distance past ``start_m`` modulo the circumference 2 pi R.

    Length and depth are independent parameters (wear lengthens a flat at about its depth). The
    relation d = l^2 / (16 R) that some sources pair with this shape is not chord geometry (a chord
    of length l is l^2 / (8 R) deep, `FreshWheelFlat`); pass the depth it gives if it is wanted.
    """

    length_m: float
    depth_m: float
    wheel_radius_m: float
    start_m: float = 0.0
    acts_on = "wheel"

    def __post_init__(self):
        length = _scalar(checks.positive, "length_m", self.length_m)
        depth = _scalar(checks.non_negative, "depth_m", self.depth_m)
        radius = _scalar(checks.positive, "wheel_radius_m", self.wheel_radius_m)
        if length >= 2 * np.pi * radius:
            raise InputError(f"length_m: must be shorter than the wheel circumference ({2 * np.pi * radius:g} m)")
        if depth >= radius:
            raise InputError(f"depth_m: must be smaller than wheel_radius_m ({radius:g} m)")
        _scalar(checks.as_finite_array, "start_m", self.start_m)

    @property
    def circumference_m(self):
        return 2 * np.pi * self.wheel_radius_m

    def profile(self, rolling_distance_m):
        """Radial deviation of the tread (m, <= 0) at the rolling distance (m, any shape)."""
        u = np.mod(checks.as_finite_array("rolling_distance_m", rolling_distance_m) - self.start_m,
                   self.circumference_m)
        return _raised_cosine_dip(u, self.length_m, self.depth_m, self.length_m)


@dataclasses.dataclass(frozen=True)
class _RailDip:
    """A dip of depth d (m) in the rail over [start_m, start_m + length_m] (m)."""

    start_m: float
    length_m: float
    depth_m: float
    acts_on = "rail"

    def __post_init__(self):
        _scalar(checks.as_finite_array, "start_m", self.start_m)
        _scalar(checks.positive, "length_m", self.length_m)
        _scalar(checks.non_negative, "depth_m", self.depth_m)


@dataclasses.dataclass(frozen=True)
class DippedJoint(_RailDip):
    """Dipped rail joint ("V" shape): two straight ramps of length l/2 falling to depth d at the
    joint in the middle of [start_m, start_m + length_m]; each ramp is inclined at
    alpha = arctan(2 d / l) to the rail, the total dip angle is 2 alpha (`from_angle`)."""

    @classmethod
    def from_angle(cls, start_m, length_m, total_angle_rad):
        """Joint of total dip angle 2 alpha (rad, in [0, pi)): depth = (l / 2) tan(alpha)."""
        angle = _scalar(checks.non_negative, "total_angle_rad", total_angle_rad)
        if angle >= np.pi:
            raise InputError(f"total_angle_rad: must lie in [0, pi), got {total_angle_rad!r}")
        length = _scalar(checks.positive, "length_m", length_m)
        return cls(start_m=start_m, length_m=length, depth_m=length / 2 * np.tan(angle / 2))

    @property
    def total_angle_rad(self):
        """2 alpha = 2 arctan(2 d / l) (rad)."""
        return float(2 * np.arctan(2 * self.depth_m / self.length_m))

    def profile(self, s_m):
        """Rail geometry (m, <= 0) at rail positions ``s_m`` (m, any shape)."""
        half = self.length_m / 2
        distance = np.abs(checks.as_finite_array("s_m", s_m) - self.start_m - half)
        return -self.depth_m * np.maximum(1 - distance / half, 0.0)


@dataclasses.dataclass(frozen=True)
class DippedWeld(_RailDip):
    """Smooth dipped weld: -(d/2)(1 - cos(2 pi (s - s_0) / l)) over s_0 <= s <= s_0 + l."""

    def profile(self, s_m):
        """Rail geometry (m, <= 0) at rail positions ``s_m`` (m, any shape)."""
        u = checks.as_finite_array("s_m", s_m) - self.start_m
        return _raised_cosine_dip(u, self.length_m, self.depth_m, self.length_m)


@dataclasses.dataclass(frozen=True)
class Corrugation:
    """Rail corrugation over a section of ``n_wavelengths`` whole wavelengths from ``start_m``:
    -(d/2)(1 - cos(2 pi (s - s_0) / lambda)), d the peak-to-peak depth (m).

    The raised-cosine form keeps the profile and its slope continuous (zero) at both ends of the
    section; it dips only, with mean -d/2 over the section.
    """

    start_m: float
    wavelength_m: float
    depth_m: float
    n_wavelengths: int
    acts_on = "rail"

    def __post_init__(self):
        _scalar(checks.as_finite_array, "start_m", self.start_m)
        _scalar(checks.positive, "wavelength_m", self.wavelength_m)
        _scalar(checks.non_negative, "depth_m", self.depth_m)
        n = self.n_wavelengths
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(f"n_wavelengths: must be an integer >= 1, got {self.n_wavelengths!r}")

    @property
    def length_m(self):
        return self.n_wavelengths * self.wavelength_m

    def profile(self, s_m):
        """Rail geometry (m, <= 0) at rail positions ``s_m`` (m, any shape)."""
        u = checks.as_finite_array("s_m", s_m) - self.start_m
        return _raised_cosine_dip(u, self.wavelength_m, self.depth_m, self.length_m)


#: Scenario ``type`` of each defect class (the ``[[defects]]`` tables, `load_defects`).
DEFECT_TYPES = {"wheel_flat": FreshWheelFlat, "rounded_wheel_flat": RoundedWheelFlat,
                "dipped_joint": DippedJoint, "dipped_weld": DippedWeld, "corrugation": Corrugation}
#: Wheel sides of a wheel defect and the contacts (2 j + side) they put it on.
WHEEL_SIDES = {"right": (0,), "left": (1,), "both": (0, 1)}
_COMMON_KEYS = ("name", "type")
_WHEEL_KEYS = ("wheelset", "side")


def _unknown_key(prefix, key, known):
    """InputError for an unknown key, with the closest known one."""
    import difflib

    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return InputError(f"{prefix}{key}: unknown key (known: {', '.join(known)}){hint}")


def _defect_parameters(cls):
    """Parameter names a scenario gives for ``cls``: its fields without the wheel radius (taken from
    the vehicle's wheelset), and ``total_angle_rad`` as the alternative to ``depth_m`` of a joint."""
    names = [f.name for f in dataclasses.fields(cls) if f.name != "wheel_radius_m"]
    return names + ["total_angle_rad"] if cls is DippedJoint else names


def _load_defect(table, wheel_radius_m, prefix, rail_origin_m=0.0):
    """(defect, contacts) of one ``[[defects]]`` table; ``prefix`` names it in messages; a rail defect's
    ``position_m`` becomes its ``start_m`` = position_m - ``rail_origin_m``."""
    kind = checks.choice(f"{prefix}type", table.get("type"), tuple(DEFECT_TYPES))
    cls = DEFECT_TYPES[kind]
    parameters = _defect_parameters(cls)
    wheel = cls.acts_on == "wheel"
    known = list(_COMMON_KEYS) + parameters + (list(_WHEEL_KEYS) if wheel else ["side", "position_m"])
    for key in table:
        if key not in known:
            raise _unknown_key(prefix, key, known)
    values = {key: table[key] for key in parameters if key in table}
    if "position_m" in table:
        if "start_m" in table:
            raise InputError(f"{prefix}position_m: give either start_m (profile coordinate) or position_m (rail "
                             f"position), not both")
        values["start_m"] = _scalar(checks.as_finite_array, "position_m", table["position_m"]) - rail_origin_m
    by_angle = cls is DippedJoint and "total_angle_rad" in values
    if by_angle and "depth_m" in values:
        raise InputError(f"{prefix}total_angle_rad: give either depth_m or total_angle_rad, not both")
    required = ("start_m", "length_m") if by_angle else [
        f.name for f in dataclasses.fields(cls) if f.name != "wheel_radius_m" and f.default is dataclasses.MISSING]
    for key in required:
        if key not in values:
            raise InputError(f"{prefix}{key}: required field is missing")
    if wheel:
        values["wheel_radius_m"] = wheel_radius_m
    try:
        defect = DippedJoint.from_angle(**values) if by_angle else cls(**values)
    except InputError as error:
        raise InputError(f"{prefix}{error}") from None
    if not wheel:
        side = checks.choice(f"{prefix}side", table.get("side", "both"), tuple(WHEEL_SIDES))
        return defect, tuple(2 * j + s for j in range(4) for s in WHEEL_SIDES[side])
    wheelset = table.get("wheelset")
    if wheelset is None:
        raise InputError(f"{prefix}wheelset: required field is missing (1 .. 4 from the front)")
    if isinstance(wheelset, bool) or wheelset not in (1, 2, 3, 4):
        raise InputError(f"{prefix}wheelset: must be 1, 2, 3 or 4 (from the front), got {wheelset!r}")
    side = checks.choice(f"{prefix}side", table.get("side", "right"), tuple(WHEEL_SIDES))
    return defect, tuple(2 * (int(wheelset) - 1) + s for s in WHEEL_SIDES[side])


def load_defects(tables, wheel_radius_m, names=None, *, source="", rail_origin_m=0.0):
    """Defects of a scenario's ``[[defects]]`` tables as (defect, contact indices) pairs for
    `cvts_mbs.solvers.time_domain.simulate`.

    Parameters
    ----------
    tables : sequence of dict
        One table per defect: ``name`` (required, unique), ``type`` (a key of `DEFECT_TYPES`:
        "wheel_flat" is a `FreshWheelFlat`), the defect's parameters under their field names in SI
        units (a `DippedJoint` takes ``depth_m`` or ``total_angle_rad``), for wheel defects
        ``wheelset`` (1 .. 4 from the front) and ``side`` ("right", "left" or "both"; default
        "right"), for rail defects ``side``, the rail it lies on (default "both"), and either ``start_m`` (the
        profile coordinate s of `cvts_mbs.solvers.time_domain.contact_inputs`) or ``position_m`` (the position on
        the model's rail, m: the start there).
    wheel_radius_m : float
        Nominal wheel radius of the vehicle (m), the radius of the wheel defects.
    names : sequence of str, optional
        The defects to take, by name; default all.
    source : str
        Prefix of the error messages (the scenario file).
    rail_origin_m : float
        The rail position (m) of the profile coordinate s = 0 (`cvts_mbs.solvers.time_domain.profile_origin_m`)
        for the defects placed by ``position_m``.

    Returns
    -------
    list of (defect, tuple of int)
        In the order of ``tables`` (of ``names`` when given). Contact k = 2 j + side (wheelset j = 0 .. 3
        from the front, side 0 right, 1 left); a rail defect lists the contacts of every wheel on its
        rail(s) (every wheel passes it).
    """
    loaded, order = {}, []
    for i, table in enumerate(tables):
        prefix = f"{source}defects[{i}]."
        if not isinstance(table, dict):
            raise InputError(f"{prefix[:-1]}: must be a table, got {table!r}")
        name = table.get("name")
        if not isinstance(name, str) or not name:
            raise InputError(f"{prefix}name: required, a non-empty string (got {name!r})")
        if name in loaded:
            raise InputError(f"{prefix}name: {name!r} is used twice; defect names must be unique")
        loaded[name] = _load_defect(table, wheel_radius_m, f"{source}defects[{i}] ({name}).", rail_origin_m)
        order.append(name)
    if names is None:
        return [loaded[name] for name in order]
    for name in names:
        if name not in loaded:
            raise InputError(f"{source}defect {name!r}: not in the scenario (known: {', '.join(order) or 'none'})")
    return [loaded[name] for name in names]
