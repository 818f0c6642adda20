"""The model description: every model file a scenario composes, read once, validated and resolved into one
frozen tree, `ModelSpec`.

`load_spec(scenario, **overrides)` is the only reader of the TOML model files: the scenario and the files it
names (vehicle -> its primary element and wheelset, track -> its pad element, rail, excitation spectrum).
Each table is a pydantic model (frozen, unknown keys refused) whose fields are the file's keys, units in
their names (SI). A broken rule becomes one `InputError` line ``file.toml: table.key: rule``; an unknown
key names the closest known one.

A reference to another model file is its name (``models/<kind>/<name>.toml``), a path, or the table itself
written inline. `ModelSpec.to_dict` writes the resolved tree with every reference inline (``file`` keeps
the name it was given by); `load_spec` of that dict gives an equal spec with the same `ModelSpec.hash`, a
SHA-256 of the resolved content. ``sources`` (excluded from the content and the hash) maps each file read
to the SHA-256 of its bytes.

Overrides take a scenario key by its dotted name into the resolved tree (``running.speed_km_h``,
``track.pad_element.fractional_zener.b_N_m``); the bare ``rail_model``, ``wheelset_model``, ``support`` and
``wheelset_modes_f_max_hz`` are the ``options`` table's. The reference of every key: docs/scenario_keys.md
(`key_reference`).
"""

import difflib
import hashlib
import json
import types
import typing
from typing import Annotated, Literal

from pydantic import (AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, Strict, ValidationError,
                      ValidationInfo, field_validator, model_validator)
from pydantic_core import PydanticCustomError

from .config import read_toml, resolve_model_file
from .elements.grunwald import SCHEMES
from .errors import InputError

#: The coupled model's choices (`cvts_mbs.model`).
RAIL_MODELS = ("solid", "beam", "fe3d", "imported")
#: Rail models whose contacts may lie off the rail's centre line (``contact.lateral_offset_m``).
LATERAL_RAIL_MODELS = ("fe3d", "imported")
#: Formats of an imported rail (``track.imported_rail``) and the files each needs (ANSYS: ``elements_file`` optional).
IMPORT_FILES = {"ansys": ("mass_file", "stiffness_file", "nodes_file", "mapping_file"),
                "abaqus": ("input_file", "mass_file", "stiffness_file")}
#: The rail's ends (``track.rail_ends``): pinned with the track file's end dampers, or none (a ring rail).
RAIL_ENDS = ("pinned", "periodic")
#: Rail models whose basis stores its running line (exact rows at any position, `ModalBasis.rows_at`): the ones a ring
#: can close (``track.rail_ends = "periodic"``) and moving contacts can run on (``running.contacts = "moving"``).
RAIL_LINE_MODELS = ("solid", "beam")
WHEELSET_MODELS = ("elastic", "rigid")
SUPPORTS = ("surface", "point")
#: Time-domain engines (`cvts_mbs.solvers.time_domain.simulate`): the co-simulation first (the default).
ENGINES = ("cosim", "exudyn-monolithic")
#: How the wheels meet the rail in the time domain (`cvts_mbs.solvers.time_domain.simulate`): each at one point of
#: the rail with the irregularity moving under it (the frequency solver's model; the default), or running along
#: the rail at the speed (`cvts_mbs.solvers.moving`).
CONTACT_MOTIONS = ("stationary", "moving")
#: Time integrators of the time domain (the default: `cvts_mbs.solvers.time_domain.DEFAULT_INTEGRATOR`).
INTEGRATORS = ("generalized-alpha", "newmark", "rk4")
#: Hertz coefficient fits (`cvts_mbs.elements.contact.hertz_coefficient`).
TREADS = ("conical", "worn")
#: Wheel-rail contact models (issue #19): point Hertz on the combined profile, point Hertz on the wheel-centre
#: trajectory of the combined profile (`cvts_mbs.excitation.trajectory`), the Winkler bedding of the contact zone
#: (`cvts_mbs.elements.contact_models`).
CONTACT_MODELS = ("hertz", "hertz_trajectory", "winkler")
#: Options that an override may name without their table.
OPTION_KEYS = ("rail_model", "wheelset_model", "support", "wheelset_modes_f_max_hz")


def rule_error(kind, message):
    """A validation error of a table's own rule; kind "field" messages start with the key they are about
    (``"key: rule"``, reported as ``table.key: rule``)."""
    return PydanticCustomError(kind, message)


def _whole(minimum):
    def check(value):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or value < minimum:
            raise rule_error("whole_number", f"must be a whole number >= {minimum}, got {value!r}")
        return int(value)
    check.minimum = minimum
    return check


def _open_unit(value):
    if not 0.0 < value < 1.0:
        raise rule_error("open_interval", f"must lie in (0, 1), got {value!r}")
    return value


def _ascending(table, low, high):
    """``table`` if its field ``low`` is smaller than its field ``high``, else the rule's error (a model validator's)."""
    values = getattr(table, low), getattr(table, high)
    if not values[0] < values[1]:
        raise rule_error("field", f"{low}: must be smaller than {high}, got {values}")
    return table


Number = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Positive = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
UnitInterval = Annotated[float, Strict(), Field(allow_inf_nan=False), AfterValidator(_open_unit)]
Count = Annotated[int, BeforeValidator(_whole(1))]
Seed = Annotated[int, BeforeValidator(_whole(0))]


class Table(BaseModel):
    """A table of a model file: frozen, unknown keys refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class ModelFile(Table):
    """A whole model file; ``file`` is the reference it was read by (name or path; None when inline)."""

    file: str | None = None
    source_file: str | None = Field(default=None, exclude=True)
    sha256: str | None = Field(default=None, exclude=True)


def _reference(kind, reader):
    """Field validator: a name or path is read as a ``kind`` file, a table passes on to be validated inline."""
    def resolve(value):
        if isinstance(value, str):
            return reader(value)
        if isinstance(value, dict | ModelFile):
            return value
        raise rule_error("reference", f"must be the name of a {kind} file or its table, got {value!r}")
    return BeforeValidator(resolve)


# --- elements: FD Zener + Berg friction (paper Eq. 1, 2) -------------------------------------------------------

class FractionalZenerTable(Table):
    """Eq. 1: F + a D^alpha F = b x + c D^alpha x."""

    a_s_alpha: Positive
    b_N_m: Positive
    c_N_s_alpha_m: Positive
    alpha: UnitInterval


class BergFrictionTable(Table):
    """Eq. 2: the friction force's limit F_max and the displacement x2 at which half of it is reached."""

    f_max_N: Positive
    x2_m: Positive


class SdofTable(Table):
    """The element's single-DOF study of Eq. 3 (`cvts-mbs sdof`)."""

    mass_kg: Positive
    force_amplitude_N: Positive
    frequency_hz: Positive


class ElementFile(ModelFile):
    """``models/elements``: a railpad or primary suspension."""

    name: str
    fractional_zener: FractionalZenerTable
    berg_friction: BergFrictionTable | None = None
    sdof: SdofTable | None = None


# --- wheelset and vehicle (paper §2.2.1) ------------------------------------------------------------------------

class WheelsetTotalsTable(Table):
    """Totals the parts must sum to (checked by `cvts_mbs.modal.wheelset.WheelsetData.from_spec`)."""

    mass_kg: Positive | None = None
    roll_inertia_kg_m2: Positive | None = None


class WheelsetGeometryTable(Table):
    wheel_radius_m: Positive
    contact_half_distance_m: Positive
    journal_half_distance_m: Positive


class AxleTable(Table):
    """Timoshenko axle: segments between ``stations_m`` (m, along the axle) with ``diameters_m``."""

    youngs_modulus_Pa: Positive
    shear_modulus_Pa: Positive
    density_kg_m3: Positive
    shear_coefficient: UnitInterval
    modal_damping_ratio: NonNegative
    stations_m: tuple[Number, ...]
    diameters_m: tuple[Positive, ...]

    @model_validator(mode="after")
    def _segments(self):
        stations = self.stations_m
        if len(stations) < 2 or any(b <= a for a, b in zip(stations[:-1], stations[1:])):
            raise rule_error("field", f"stations_m: must be a strictly increasing list of >= 2 positions, got {list(stations)}")
        if len(self.diameters_m) != len(stations) - 1:
            raise rule_error("field", f"diameters_m: needs one diameter per segment ({len(stations) - 1}), "
                                 f"got {len(self.diameters_m)}")
        return self


class WheelsTable(Table):
    mass_kg: Positive
    diametral_inertia_kg_m2: Positive


class AxleBoxesTable(Table):
    mass_kg: NonNegative


class WheelsetFile(ModelFile):
    """``models/vehicles``: an elastic wheelset (axle + rigid wheels and axle boxes)."""

    name: str
    totals: WheelsetTotalsTable = WheelsetTotalsTable()
    geometry: WheelsetGeometryTable
    axle: AxleTable
    wheels: WheelsTable
    axle_boxes: AxleBoxesTable

    @model_validator(mode="after")
    def _on_axle(self):
        low, high = self.axle.stations_m[0], self.axle.stations_m[-1]
        for key in ("contact_half_distance_m", "journal_half_distance_m"):
            half = getattr(self.geometry, key)
            if not (low <= -half and half <= high):
                raise rule_error("field", f"geometry.{key}: +-{half:g} m must lie on the axle [{low:g}, {high:g}] m")
        return self


class CarBodyTable(Table):
    mass_kg: Positive
    roll_inertia_kg_m2: Positive
    pitch_inertia_kg_m2: Positive


BogieTable = CarBodyTable


class SecondarySuspensionTable(Table):
    """Kelvin-Voigt, per spring (Eq. 4-9)."""

    vertical_stiffness_N_m: Positive
    vertical_damping_N_s_m: NonNegative
    longitudinal_stiffness_N_m: NonNegative


class PrimarySuspensionTable(Table):
    longitudinal_stiffness_N_m: NonNegative


class VehicleGeometryTable(Table):
    half_bogie_spacing_m: Positive
    half_wheelbase_m: Positive
    secondary_half_span_m: Positive
    primary_half_span_m: Positive
    car_body_above_secondary_m: NonNegative
    secondary_above_bogie_m: NonNegative
    bogie_above_primary_m: NonNegative


# --- rail, track, excitation ------------------------------------------------------------------------------------

class RailMaterialTable(Table):
    youngs_modulus_Pa: Positive
    shear_modulus_Pa: Positive
    density_kg_m3: Positive


class RailSectionTable(Table):
    mass_per_length_kg_m: Positive
    area_m2: Positive
    second_moment_vertical_m4: Positive
    second_moment_lateral_m4: Positive
    height_m: Positive
    foot_width_m: Positive
    head_width_m: Positive
    shear_coefficient_vertical: UnitInterval
    shear_coefficient_lateral: UnitInterval
    crown_radius_m: Positive | None = None


class RailFile(ModelFile):
    """``models/rails``: material and nominal section (the solid rail's outline: ``rails/profiles``)."""

    name: str
    material: RailMaterialTable
    section: RailSectionTable


class GermanConstantsTable(Table):
    omega_c_rad_m: Positive
    omega_r_rad_m: Positive
    omega_s_rad_m: Positive
    half_gauge_m: Positive

    @model_validator(mode="after")
    def _order(self):
        if not self.omega_r_rad_m < self.omega_s_rad_m < self.omega_c_rad_m:
            raise rule_error("order", "must satisfy omega_r_rad_m < omega_s_rad_m < omega_c_rad_m")
        return self


class GermanLevelTable(Table):
    """Amplitudes of one disturbance level, m rad."""

    A_v_m_rad: Positive
    A_a_m_rad: Positive
    A_g_m_rad: Positive


class SpectrumBandTable(Table):
    wavelength_min_m: Positive
    wavelength_max_m: Positive
    valid_wavelength_min_m: Positive

    @model_validator(mode="after")
    def _order(self):
        return _ascending(self, "wavelength_min_m", "wavelength_max_m")


class ConventionTable(Table):
    sided: Literal["one-sided"] = "one-sided"


class GermanSpectrumFile(ModelFile):
    """``models/excitation``: constants of the German high-speed irregularity spectrum."""

    name: str = "German high-speed spectrum"
    constants: GermanConstantsTable
    levels: dict[str, GermanLevelTable] = Field(min_length=1)
    band: SpectrumBandTable
    convention: ConventionTable = ConventionTable()

    @model_validator(mode="after")
    def _low_below_high(self):
        if "low" in self.levels and "high" in self.levels:
            for key, low in self.levels["low"]:
                if not low < getattr(self.levels["high"], key):
                    raise rule_error("field", f"levels.low.{key}: must be smaller than levels.high.{key} "
                                         "(low/high labels swapped?)")
        return self


class RoughnessBandsTable(Table):
    wavelength_m: tuple[Positive, ...]
    level_dB: tuple[Number, ...]


class RoughnessFile(ModelFile):
    """``models/excitation``: a short-wave roughness spectrum as one-third octave band levels."""

    name: str
    reference_roughness_m: Positive
    spectrum: RoughnessBandsTable


def read_element(reference):
    """An element file (`ElementFile`) by name in ``models/elements`` or path."""
    return read_model_file(ElementFile, reference, "elements")


def read_wheelset(reference):
    """A wheelset file (`WheelsetFile`) by name in ``models/vehicles`` or path."""
    return read_model_file(WheelsetFile, reference, "vehicles")


def read_rail(reference):
    """A rail file (`RailFile`) by name in ``models/rails`` (case-insensitive) or path."""
    return read_model_file(RailFile, reference if "/" in str(reference) else str(reference).lower(), "rails")


def read_german_spectrum(reference):
    """A German-spectrum file (`GermanSpectrumFile`) by name in ``models/excitation`` or path."""
    return read_model_file(GermanSpectrumFile, reference, "excitation")


def read_roughness(reference):
    """A roughness file (`RoughnessFile`) by name in ``models/excitation`` or path."""
    return read_model_file(RoughnessFile, reference, "excitation")


class VehicleFile(ModelFile):
    """``models/vehicles``: rigid car body and bogies with their suspensions (per spring)."""

    name: str
    wheelset: Annotated[WheelsetFile, _reference("wheelset", read_wheelset)]
    primary_element: Annotated[ElementFile, _reference("element", read_element)]
    car_body: CarBodyTable
    bogie: BogieTable
    secondary_suspension: SecondarySuspensionTable
    primary_suspension: PrimarySuspensionTable
    geometry: VehicleGeometryTable


def read_vehicle(reference):
    """A vehicle file (`VehicleFile`) by name in ``models/vehicles`` or path."""
    return read_model_file(VehicleFile, reference, "vehicles")


class ImportedRailTable(Table):
    """``[imported_rail]`` of a track file: the rail of ``rail_model = "imported"`` (`cvts_mbs.modal.imported`), an
    ANSYS (``mass_file``, ``stiffness_file``: Matrix Market; ``nodes_file``, ``mapping_file``, optional
    ``elements_file``) or Abaqus (``input_file``: .inp, ``mass_file``, ``stiffness_file``: .mtx coordinate) export of
    a solid rail model along x from 0 to n_pads x pad_spacing_m, in m, without supports (the end faces are pinned as
    the fe3d rail's), and its ``node_sets_file`` (the lines, pads, contacts and contact loads the coupled model
    uses). Paths are relative to the track file (a track written inline: the scenario file; an overridden
    track has no file: the working directory). Modes up to ``modes_f_max_hz``. ``options.support`` does not apply
    to it: the pads' node sets and shares say how each pad acts."""

    format: Literal[tuple(IMPORT_FILES)]
    node_sets_file: str
    modes_f_max_hz: Positive
    mass_file: str
    stiffness_file: str
    nodes_file: str | None = None
    mapping_file: str | None = None
    elements_file: str | None = None
    input_file: str | None = None

    @model_validator(mode="after")
    def _files_of_the_format(self):
        for key in IMPORT_FILES[self.format]:
            if getattr(self, key) is None:
                raise rule_error("field", f"{key}: required for format = {self.format!r}")
        own = IMPORT_FILES[self.format] + (("elements_file",) if self.format == "ansys" else ())
        for key in ("nodes_file", "mapping_file", "elements_file", "input_file"):
            if key not in own and getattr(self, key) is not None:
                raise rule_error("field", f"{key}: not a file of format = {self.format!r} (its files: {', '.join(own)})")
        return self


class TrackFile(ModelFile):
    """``models/tracks``: discretely supported rails on a rigid slab.

    ``rail_ends``: "pinned" (the default: a straight rail of n_pads bays with pinned ends and the graded end
    dampers of the ``end_damper_*`` keys) or "periodic" (a ring rail of circumference n_pads x pad_spacing_m that
    moving contacts circle, so that a run's cost does not grow with the distance; no ends, so no end dampers: those
    keys do not apply; rail models of `RAIL_LINE_MODELS`). Pinned is the default because the ring's waves come
    round: the mid-span receptance of a ring of the default 48 bays is off the infinite track's by up to 15 % at
    500-1500 Hz, of 96 bays by 1.1 %, of 192 bays by 0.01 % (validation/REPORT.md section 9), while the 48-bay
    pinned rail with its dampers is within 1 dB per third-octave band of the 96-bay one (tests/test_track_ends.py).
    Moving contacts on the default 48-bay rail run 1.77 m (21 ms at 300 km/h) before its end zone; a longer run
    takes a ring of >= 96 bays (wheel-rail force 0.16 % rms off a 121 m pinned rail, REPORT section 13)."""

    name: str
    pad_element: Annotated[ElementFile, _reference("element", read_element)]
    pad_spacing_m: Positive
    n_pads: Count
    pad_length_m: Positive
    pad_stations: Count
    rail_damping_ratio: NonNegative
    rail_modes_f_max_hz: Positive
    beam_rail_modes_f_max_hz: Positive
    rail_section_size_m: Positive
    rail_element_size_m: Positive
    end_damper_zone_m: NonNegative
    end_damper_spacing_m: Positive
    end_damper_max_N_s_m: NonNegative
    fe3d_element_size_m: Positive | None = None
    fe3d_section_size_m: Positive | None = None
    fe3d_modes_f_max_hz: Positive | None = None
    imported_rail: ImportedRailTable | None = None
    rail_ends: Literal[RAIL_ENDS] = "pinned"


def read_track(reference):
    """A track file (`TrackFile`) by name in ``models/tracks`` or path."""
    return read_model_file(TrackFile, reference, "tracks")


# --- the scenario -----------------------------------------------------------------------------------------------

class OptionsTable(Table):
    rail_model: Literal[RAIL_MODELS]
    wheelset_model: Literal[WHEELSET_MODELS]
    support: Literal[SUPPORTS]
    wheelset_modes_f_max_hz: Positive = 7500.0


class RunningTable(Table):
    """The running conditions: the speed, and whether the contacts stay at one point of the rail or move along it
    (`CONTACT_MOTIONS`)."""

    speed_km_h: Positive
    contacts: Literal[CONTACT_MOTIONS] = "stationary"


class ContactTable(Table):
    """The wheel-rail contact (`cvts_mbs.model.Scenario`): the Hertz fit, the contact model, the contact filter
    (the roughness averaged over the Hertz patch, which needs ``rail.section.crown_radius_m``) and the Winkler
    bed's cells.

    Winkler defaults: a zone of +-20 mm holds the smooth contact up to the approach L^2 / 2R, ~11 times the
    static load of the high-speed car (X0 = 9.0 mm at 70 kN); 128 cells are 0.31 mm wide, 57 across the static
    zone, a force error within 1 / 57^2 = 3e-4 (`cvts_mbs.elements.contact_models` notes).

    ``lateral_offset_m``: the contact point's offset from the rail's centre line, positive towards the track centre
    on both rails (rail models of `LATERAL_RAIL_MODELS` only)."""

    tread: Literal[TREADS] = "conical"
    model: Literal[CONTACT_MODELS] = "hertz"
    contact_filter: Annotated[bool, Strict()] = False
    winkler_cells: Count = 128
    winkler_zone_half_length_m: Positive = 0.02
    lateral_offset_m: Number = 0.0

    @model_validator(mode="after")
    def _filter_once(self):
        if self.contact_filter and self.model == "winkler":
            raise rule_error("field", "contact_filter: must be false with model = 'winkler' (the bed averages the "
                                 "profile over its contact zone itself)")
        return self


class IrregularityTable(Table):
    level: str = "low"
    wavelength_min_m: Positive
    wavelength_max_m: Positive

    @model_validator(mode="after")
    def _order(self):
        return _ascending(self, "wavelength_min_m", "wavelength_max_m")


class FrequencyTable(Table):
    f_min_hz: Positive
    f_max_hz: Positive
    step_hz: Positive = 1.0

    @model_validator(mode="after")
    def _order(self):
        return _ascending(self, "f_min_hz", "f_max_hz")


class SimulationTable(Table):
    """Defaults of ``cvts-mbs simulate`` (None: the default of `cvts_mbs.simulation.simulation_options`)."""

    duration_s: Positive | None = None
    step_s: Positive | None = None
    seed: Seed | None = None
    record_every: Count | None = None
    irregularity: Annotated[bool, Strict()] | None = None
    newton_tolerances: tuple[Positive, Positive] | None = None
    integrator: Literal[INTEGRATORS] | None = None
    fd_scheme: Literal[tuple(SCHEMES)] | None = None
    engine: Literal[ENGINES] | None = None


class ModelSpec(ModelFile):
    """A scenario resolved: the model files it composes and its running conditions (``models/scenarios``)."""

    name: str
    description: str | None = None
    vehicle: Annotated[VehicleFile, _reference("vehicle", read_vehicle)]
    track: Annotated[TrackFile, _reference("track", read_track)]
    rail: Annotated[RailFile, _reference("rail", read_rail)]
    excitation: Annotated[GermanSpectrumFile, _reference("excitation", read_german_spectrum)]
    options: OptionsTable
    running: RunningTable
    contact: ContactTable = ContactTable()
    irregularity: IrregularityTable
    frequency: FrequencyTable
    simulation: SimulationTable = SimulationTable()
    defects: tuple[dict, ...] = ()
    sources: dict[str, str] = Field(default_factory=dict, exclude=True)

    @field_validator("defects")
    @classmethod
    def _defects(cls, tables, info: ValidationInfo):
        wheelset = info.data.get("vehicle")
        if wheelset is not None:
            from .excitation.defects import load_defects

            load_defects(tables, wheelset.wheelset.geometry.wheel_radius_m, source=(info.context or {}).get("source", ""))
        return tables

    @model_validator(mode="after")
    def _lateral_offset(self):
        offset = self.contact.lateral_offset_m
        if offset != 0 and self.options.rail_model not in LATERAL_RAIL_MODELS:
            raise rule_error("field", f"contact.lateral_offset_m: must be 0 with options.rail_model = "
                                      f"{self.options.rail_model!r} (an off-centre contact needs the full section: "
                                      f"{', '.join(LATERAL_RAIL_MODELS)}), got {offset!r}")
        if abs(offset) >= self.rail.section.head_width_m / 2:
            raise rule_error("field", f"contact.lateral_offset_m: must lie within the rail head "
                                      f"(|offset| < {self.rail.section.head_width_m / 2:g} m), got {offset!r}")
        return self

    @model_validator(mode="after")
    def _rail_line(self):
        """A ring rail and moving contacts need a rail that stores its running line (`RAIL_LINE_MODELS`)."""
        for key, value, needs, why in (("track.rail_ends", self.track.rail_ends, "periodic", "a ring rail"),
                                       ("running.contacts", self.running.contacts, "moving",
                                        "a rail with its running line")):
            if value == needs and self.options.rail_model not in RAIL_LINE_MODELS:
                raise rule_error("field", f"{key}: {needs!r} needs options.rail_model = "
                                          f"{' or '.join(map(repr, RAIL_LINE_MODELS))} ({why}), got "
                                          f"{self.options.rail_model!r}")
        return self

    @model_validator(mode="after")
    def _imported_rail(self):
        if self.options.rail_model == "imported" and self.track.imported_rail is None:
            raise rule_error("field", "track.imported_rail: required for options.rail_model = 'imported' (the FE files "
                                      "and node sets, [imported_rail] of the track file)")
        return self

    @model_validator(mode="after")
    def _crown_for_the_filter(self):
        if self.contact.contact_filter and self.rail.section.crown_radius_m is None:
            raise rule_error("field", "rail.section.crown_radius_m: required for contact.contact_filter = true (the "
                                 "Hertz patch's length)")
        return self

    def to_dict(self):
        """The resolved tree as plain data (references inline; JSON- and TOML-compatible)."""
        return self.model_dump(mode="json", exclude_none=True)

    @property
    def hash(self):
        """SHA-256 (hex) of the resolved content: equal for equal models, whichever files they came from."""
        return content_hash(self.to_dict())

    @property
    def speed_m_s(self):
        return self.running.speed_km_h / 3.6


def content_hash(data):
    """SHA-256 (hex) of plain data in a canonical JSON form."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


# --- reading and errors -----------------------------------------------------------------------------------------

def read_model_file(cls, reference, kind):
    """A model file validated as the table ``cls`` (with its source and SHA-256): ``reference`` is a name in
    ``models/<kind>``, a path, or the file's table (dict, validated inline); bad content raises `InputError`."""
    if isinstance(reference, dict):
        return _validate(cls, reference, "")
    path = resolve_model_file(reference, kind)
    data = read_toml(path)
    data.setdefault("file", str(reference))
    spec = _validate(cls, data, f"{path.name}: ")
    return spec.model_copy(update={"source_file": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()})


def _validate(cls, data, source, overrides=()):
    try:
        return cls.model_validate(data, context={"source": source})
    except ValidationError as exc:
        errors = exc.errors()   # an unknown key first: a misspelt required key is also reported missing
        first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
        raise InputError(_message(cls, first, source, overrides)) from None


def _message(cls, error, source, overrides):
    """One line for the first validation error: ``source`` + dotted key + rule."""
    cause = (error.get("ctx") or {}).get("error")
    if isinstance(cause, InputError):   # a referenced file's own error, already complete
        return str(cause)
    loc = [part for part in error["loc"] if not (isinstance(part, str) and part.startswith(("function-", "lax-")))]
    kind, value, ctx = error["type"], error.get("input"), error.get("ctx") or {}
    message = {
        "missing": "required field is missing",
        "greater_than": f"must be > {ctx.get('gt', 0):g}, got {value!r}",
        "greater_than_equal": f"must be >= {ctx.get('ge', 0):g}, got {value!r}",
        "finite_number": f"must be finite, got {value!r}",
        "float_type": f"must be a number, got {value!r}",
        "int_type": f"must be a whole number, got {value!r}",
        "bool_type": f"must be true or false, got {value!r}",
        "string_type": f"must be a string, got {value!r}",
        "tuple_type": f"must be a list, got {value!r}",
        "too_short": f"must not be empty, got {value!r}",
        "too_long": f"has too many entries, got {value!r}",
        "model_type": f"must be a table ([{'.'.join(map(str, loc))}]), got {value!r}",
        "model_attributes_type": f"must be a table ([{'.'.join(map(str, loc))}]), got {value!r}",
        "dict_type": f"must be a table ([{'.'.join(map(str, loc))}]), got {value!r}",
    }.get(kind)
    if kind == "extra_forbidden":
        known = _known_keys(cls, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), sorted(known), n=1)
        message = f"unknown key (did you mean {close[0]}?)" if close else f"unknown key (known: {', '.join(sorted(known))})"
    elif kind == "literal_error":
        options = [o.strip().strip("'") for o in ctx.get("expected", "").replace(" or ", ", ").split(",")]
        close = difflib.get_close_matches(str(value), options, n=1)
        message = f"must be one of {', '.join(options)}; got {value!r}" + (f" (did you mean {close[0]!r}?)" if close else "")
    elif message is None:
        message = error["msg"]
    dotted = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[")
    if kind == "field":    # the rule names its own key, relative to the table at loc
        dotted, message = ".".join(filter(None, [dotted, message.split(": ", 1)[0]])), message.split(": ", 1)[1]
    for key in overrides:
        if dotted == key or dotted == f"options.{key}":
            return f"{key}: {message}"
    return f"{source}{dotted}: {message}" if dotted else f"{source}{message}"


def _known_keys(cls, loc):
    """Field names of the table at ``loc`` under the model ``cls``."""
    current = cls
    for part in loc:
        if isinstance(part, int):
            continue
        annotation = current.model_fields[part].annotation if part in getattr(current, "model_fields", {}) else None
        current = _table_type(annotation) or current
    return set(current.model_fields) - {"source_file", "sha256", "sources"}


def _table_type(annotation):
    """The `Table` class inside an annotation (Optional, Annotated, dict values), or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _table_type(arg)
        if found is not None:
            return found
    return None


def load_spec(scenario, **overrides):
    """The validated `ModelSpec` of a scenario (name in ``models/scenarios``, path, or a dict as `ModelSpec.to_dict`
    writes it), with ``overrides`` (dotted keys, see the module notes) applied; raises `InputError`."""
    if isinstance(scenario, ModelSpec):
        spec, source = scenario, ""
    elif isinstance(scenario, dict):
        spec, source = _validate(ModelSpec, scenario, ""), ""
    else:
        path = resolve_model_file(scenario, "scenarios")
        source = f"{path.name}: "
        spec = read_model_file(ModelSpec, scenario, "scenarios")
        spec = spec.model_copy(update={"sources": _sources(spec)})
    given = {key: value for key, value in overrides.items() if value is not None}
    if not given:
        return spec
    data = spec
    for key, value in given.items():
        dotted = f"options.{key}" if key in OPTION_KEYS else key
        data = _override(data, dotted.split("."), value, dotted)
    return _validate(ModelSpec, data, source, overrides=tuple(given)).model_copy(update={"sources": spec.sources})


def _override(node, parts, value, dotted):
    """``node`` (a spec table or a dict of one) as a dict with the key at ``parts`` set to ``value``; the tables
    off that path stay as they are (a model file that is not changed keeps its source)."""
    if isinstance(node, BaseModel):
        fields = type(node).model_fields
        table = {name: getattr(node, name) for name in fields if not fields[name].exclude}
    elif isinstance(node, dict):
        table = dict(node)
    else:
        raise InputError(f"{dotted}: no such scenario key ({parts[0]!r} is inside a value, not a table)")
    key = parts[0]
    known = set(type(node).model_fields) - {"source_file", "sha256", "sources"} if isinstance(node, BaseModel) else table
    if key not in known:
        close = difflib.get_close_matches(key, sorted(known), n=1)
        raise InputError(f"{dotted}: no such scenario key" + (f" (did you mean {close[0]}?)" if close else ""))
    table[key] = value if len(parts) == 1 else _override(table.get(key), parts[1:], value, dotted)
    return table


def _sources(spec):
    """{path: SHA-256} of every file the spec was read from."""
    found = {}

    def walk(node):
        if isinstance(node, ModelFile) and node.source_file:
            found[node.source_file] = node.sha256
        if isinstance(node, BaseModel):
            for name in type(node).model_fields:
                walk(getattr(node, name))
    walk(spec)
    return found


# --- the key reference ------------------------------------------------------------------------------------------

def key_reference():
    """Markdown reference of every model-file key: dotted name, type, default, rule, per file kind."""
    lines = ["# Model-file keys", "",
             "Generated from `cvts_mbs.spec` (`python -m cvts_mbs.spec > docs/scenario_keys.md`). Units are in the",
             "key names (SI). A reference to another file is its name in `models/<kind>/`, a path, or the table",
             "written inline.", ""]
    for title, cls in (("Scenario (`models/scenarios`)", ModelSpec), ("Vehicle (`models/vehicles`)", VehicleFile),
                       ("Wheelset (`models/vehicles`)", WheelsetFile), ("Element (`models/elements`)", ElementFile),
                       ("Track (`models/tracks`)", TrackFile), ("Rail (`models/rails`)", RailFile),
                       ("German spectrum (`models/excitation`)", GermanSpectrumFile),
                       ("Roughness spectrum (`models/excitation`)", RoughnessFile)):
        lines += [f"## {title}", "", "| key | type | unit | default | rule |", "|---|---|---|---|---|"]
        lines += [f"| `{key}` | {kind} | {unit} | {default} | {rule} |" for key, kind, unit, default, rule in _rows(cls, "")]
        lines.append("")
    return "\n".join(lines)


#: Units of the key-name suffixes, longest first.
_UNITS = (("_N_s_alpha_m", "N s^alpha/m"), ("_s_alpha", "s^alpha"), ("_N_s_m", "N s/m"), ("_N_m", "N/m"),
          ("_kg_m2", "kg m^2"), ("_kg_m3", "kg/m^3"), ("_kg_m", "kg/m"), ("_m4", "m^4"), ("_m2", "m^2"),
          ("_rad_m", "rad/m"), ("_m_rad", "m rad"), ("_km_h", "km/h"), ("_Pa", "Pa"), ("_hz", "Hz"), ("_kg", "kg"),
          ("_dB", "dB"), ("_N", "N"), ("_m", "m"), ("_s", "s"))


def _rows(cls, prefix):
    for name, info in cls.model_fields.items():
        if info.exclude or name == "file":
            continue
        table = _table_type(info.annotation)
        key = f"{prefix}{name}"
        if table is not None and issubclass(table, ModelFile):
            yield key, f"reference ({table.__name__})", "", "required" if info.is_required() else "", ""
        elif table is not None:
            dict_values = typing.get_origin(info.annotation) is dict
            yield from _rows(table, f"{key}.<level>." if dict_values else f"{key}.")
        else:
            unit = next((u for suffix, u in _UNITS if name.endswith(suffix)), "")
            default = "required" if info.is_required() else repr(info.get_default(call_default_factory=True))
            yield key, _type_name(info.annotation), unit, default, _rule_text(info)


def _type_name(annotation):
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    base = typing.get_origin(annotation)
    if base is Literal:
        return "one of " + ", ".join(map(str, args))
    if base in (typing.Union, types.UnionType):
        return _type_name(args[0]) + " (optional)"
    if base is Annotated:
        return _type_name(args[0])
    if base is tuple:
        return "list of tables" if dict in args else "list of numbers"
    return {float: "number", int: "whole number", bool: "true/false", str: "string", dict: "table"}.get(
        base or annotation, str(annotation))


def _rule_text(info):
    metadata = list(info.metadata) + [m for a in typing.get_args(info.annotation) for m in getattr(a, "__metadata__", ())]
    metadata += [m for item in metadata for m in getattr(item, "metadata", ())]
    rules = []
    for item in metadata:
        for attribute, symbol in (("gt", ">"), ("ge", ">=")):
            if getattr(item, attribute, None) is not None:
                rules.append(f"{symbol} {getattr(item, attribute):g}")
        function = getattr(item, "func", None)
        if function is _open_unit:
            rules.append("in (0, 1)")
        elif getattr(function, "__qualname__", "").startswith("_whole"):
            rules.append(f"whole number >= {function.minimum}")
    return ", ".join(dict.fromkeys(rules))


if __name__ == "__main__":
    print(key_reference())
