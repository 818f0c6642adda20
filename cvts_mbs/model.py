"""One description of the coupled vehicle-track model for both solvers (paper §2.2, Eq. 4-25).

`load_scenario` reads and validates a scenario file and the model files it names; `build_model`
turns it into a `CoupledModel`: generalised coordinates, diagonal mass, structural stiffness and
damping, and the force elements as `ForceGroup`s. Every force element is a deflection
``d = rows @ q + d_input`` (compression positive) with a law ``f(d)`` and generalised force
``-rows.T @ f``:

=============  ===============================================  ==================================
group          deflection                                        law
=============  ===============================================  ==================================
secondary      bogie point up - car body point up (4)            Kelvin-Voigt (Eq. 4-9)
primary        journal up - bogie point up (8)                   FD Zener + Berg (Eq. 1, 2)
pads           - rail foot node up, per pad node (both rails)    FD Zener + Berg, node share w_i
contacts       rail top up - wheel up + irregularity (8)         Hertz with loss of contact, in series
                                                                 with the rail's residual flexibility
end_dampers    - rail foot up near both ends (both rails)        dashpots (`Track.end_dampers`)
=============  ===============================================  ==================================

Coordinates: the 9 vehicle DOFs (`cvts_mbs.vehicle`), then the modal coordinates of wheelsets 1-4,
then those of rail 0 (right, y < 0) and rail 1 (left). The car body centre stands over the middle of
the rail; the wheels are stationary on the rail (the irregularity moves under them, each wheel
delayed by its distance behind the leading one). Surface support (Eq. 31-32) gives each pad node
the share w_i of the pad law (sum 1 per pad); point support one node per pad.
"""

import dataclasses

import numpy as np
import scipy.sparse as sp

from .elements.contact import HertzContact, hertz_coefficient
from .elements.contact_models import WinklerContact
from .elements.fractional import FractionalZener
from .elements.friction import BergFriction
from .elements.rubber import RubberElement
from .errors import InputError, SolverError
from .excitation.spectra import GermanSpectrumModel, german_high_speed_spectrum
from .spec import ModelSpec, load_spec, read_track
from .vehicle import GRAVITY_M_S2, Vehicle

@dataclasses.dataclass(frozen=True)
class Track:
    """Discretely supported rails on a rigid slab (SI units)."""

    name: str
    pad: RubberElement
    pad_spacing_m: float
    n_pads: int
    pad_length_m: float
    pad_stations: int
    rail_damping_ratio: float
    rail_modes_f_max_hz: float
    beam_rail_modes_f_max_hz: float
    rail_section_size_m: float
    rail_element_size_m: float
    end_damper_zone_m: float = 0.0
    end_damper_spacing_m: float = 0.1575
    end_damper_max_N_s_m: float = 0.0
    fe3d_element_size_m: float | None = None
    fe3d_section_size_m: float | None = None
    fe3d_modes_f_max_hz: float | None = None
    rail_ends: str = "pinned"

    @classmethod
    def from_spec(cls, spec):
        """From a track file's spec (`cvts_mbs.spec.TrackFile`)."""
        values = spec.model_dump(exclude={"file", "pad_element", "imported_rail"})
        return cls(pad=RubberElement.from_spec(spec.pad_element), **values)

    @property
    def rail_length_m(self):
        """Rail length n_pads x spacing (a ring's circumference): the pads fill the rail periodically (one pad per
        bay)."""
        return self.n_pads * self.pad_spacing_m

    @property
    def pad_positions_m(self):
        """Pad centres at the middle of each bay, m."""
        return (np.arange(self.n_pads) + 0.5) * self.pad_spacing_m

    def end_dampers(self):
        """Positions (m) and coefficients (N s/m) of the dashpots that absorb the waves at both rail ends.

        Vertical dashpots to the slab at ``end_damper_spacing_m`` within ``end_damper_zone_m`` of each end,
        graded quadratically from ``end_damper_max_N_s_m`` at the end to 0 at the zone's inner edge (a
        smooth grading keeps the zone itself from reflecting). Empty without a zone, and on a ring rail
        (``rail_ends`` "periodic": no ends).
        """
        if self.end_damper_zone_m <= 0 or self.end_damper_max_N_s_m <= 0 or self.rail_ends == "periodic":
            return np.zeros(0), np.zeros(0)
        inset = np.arange(self.end_damper_spacing_m / 2, self.end_damper_zone_m, self.end_damper_spacing_m)
        grade = self.end_damper_max_N_s_m * (1 - inset / self.end_damper_zone_m) ** 2
        return np.concatenate([inset, self.rail_length_m - inset]), np.concatenate([grade, grade])


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A scenario for the solvers: its validated description ``spec`` (`cvts_mbs.spec.ModelSpec`) and the model
    objects built from it (vehicle, track with its pad law, the irregularity spectrum's constants).

    ``rail`` names the rail file (the modal bases read its section and outline by this name); ``simulation``
    holds the ``[simulation]`` entries given, ``defects`` the ``[[defects]]`` tables as written (both validated
    by the spec).
    """

    spec: ModelSpec
    name: str
    vehicle: Vehicle
    track: Track
    rail: str
    excitation: GermanSpectrumModel
    rail_model: str
    wheelset_model: str
    support: str
    wheelset_modes_f_max_hz: float
    speed_m_s: float
    tread: str
    contact_model: str
    contact_filter: bool
    irregularity_level: str
    wavelength_band_m: tuple
    frequency_band_hz: tuple
    frequency_step_hz: float
    source_file: str
    simulation: dict = dataclasses.field(default_factory=dict)
    defects: tuple = ()

    @classmethod
    def from_spec(cls, spec):
        """The scenario of a `ModelSpec`."""
        options, irregularity, frequency = spec.options, spec.irregularity, spec.frequency
        return cls(spec=spec, name=spec.name, vehicle=Vehicle.from_spec(spec.vehicle), track=Track.from_spec(spec.track),
                   rail=spec.rail.file or spec.rail.name, excitation=GermanSpectrumModel.from_spec(spec.excitation),
                   rail_model=options.rail_model, wheelset_model=options.wheelset_model, support=options.support,
                   wheelset_modes_f_max_hz=options.wheelset_modes_f_max_hz, speed_m_s=spec.speed_m_s,
                   tread=spec.contact.tread, contact_model=spec.contact.model,
                   contact_filter=spec.contact.contact_filter, irregularity_level=irregularity.level,
                   wavelength_band_m=(irregularity.wavelength_min_m, irregularity.wavelength_max_m),
                   frequency_band_hz=(frequency.f_min_hz, frequency.f_max_hz), frequency_step_hz=frequency.step_hz,
                   source_file=str(spec.source_file or spec.file or spec.name),
                   simulation=spec.simulation.model_dump(exclude_none=True), defects=spec.defects)

    @property
    def wheel_radius_m(self):
        return self.spec.vehicle.wheelset.geometry.wheel_radius_m

    @property
    def hertz_coefficient_m_N(self):
        """Hertz coefficient G (m/N^(2/3)) of the wheels' tread (`hertz_coefficient`)."""
        return hertz_coefficient(self.wheel_radius_m, self.tread)

    @property
    def static_wheel_load_N(self):
        """Static wheel load of the symmetric vehicle, N: (M_c / 8 + M_t / 4 + M_w / 2) g."""
        from .modal.wheelset import WheelsetData

        wheelset_mass = WheelsetData.from_spec(self.spec.vehicle.wheelset).total_mass_kg
        return GRAVITY_M_S2 * (self.vehicle.car_mass_kg / 8 + self.vehicle.bogie_mass_kg / 4 + wheelset_mass / 2)

    def contact_averaging_half_length_m(self):
        """Half-length (m) over which the linearised contact averages the roughness, or None (a point):
        the Hertz patch at the static load with the contact filter (`contact_patch_half_length_m`, the rail's
        crown radius), the Winkler bed's static zone sqrt(2 R delta0) for ``winkler`` (its linearisation,
        `cvts_mbs.elements.contact_models` notes)."""
        from .elements.contact_models import contact_patch_half_length_m, winkler_static_zone_half_length_m

        G, load = self.hertz_coefficient_m_N, self.static_wheel_load_N
        if self.contact_model == "winkler":
            return float(winkler_static_zone_half_length_m(G * load ** (2 / 3), self.wheel_radius_m))
        if self.contact_filter:
            return float(contact_patch_half_length_m(load, G, self.wheel_radius_m,
                                                     self.spec.rail.section.crown_radius_m))
        return None

    def irregularity_spectrum(self, at_contact=True):
        """The vertical German high-speed spectrum of the scenario's level and wavelength band; ``at_contact``
        as the linearised contact sees it: through the averaging of `contact_averaging_half_length_m`
        (`ContactFilteredSpectrum`), the spectrum of the frequency solver and the cross-check. Not
        ``at_contact``: the rail's own, which the time domain samples (`cvts_mbs.simulation.random_profile`
        filters the sample; the Winkler bed averages it itself)."""
        from .excitation.trajectory import ContactFilteredSpectrum

        spectrum = german_high_speed_spectrum("vertical", self.irregularity_level,
                                              wavelength_band_m=self.wavelength_band_m, model=self.excitation)
        half_length = self.contact_averaging_half_length_m() if at_contact else None
        return spectrum if half_length is None else ContactFilteredSpectrum(spectrum, half_length)


def load_track(name_or_path):
    """A track file from ``models/tracks`` (or a path) as a `Track`."""
    return Track.from_spec(read_track(name_or_path))


def load_scenario(path, rail_model=None, wheelset_model=None, support=None, **overrides):
    """A scenario file (name in ``models/scenarios``, path, or `ModelSpec` dict) as a `Scenario`; the keywords
    override its ``[options]``, ``overrides`` any key by its dotted name (`cvts_mbs.spec.load_spec`)."""
    return Scenario.from_spec(load_spec(path, rail_model=rail_model, wheelset_model=wheelset_model, support=support,
                                        **overrides))


@dataclasses.dataclass
class ForceGroup:
    """Force elements of one kind: deflection ``d = rows @ q + d_input`` (compression positive, m).

    ``element`` is a `RubberElement` (one entry per row), a `HertzContact`, or None for the linear
    Kelvin-Voigt ``stiffness`` (N/m) and ``damping`` (N s/m) arrays. ``static_force`` (N) is the
    compression force of each element in the static equilibrium (`static_equilibrium`). For the
    pads, ``owners`` (n_elements,) is the pad index (0 .. n_pads-1, rail 1 continuing at n_pads) of
    each node element, ``shares`` its share of that pad's law and ``whole`` the law of one whole pad
    (`RubberElement`; ``element`` is it scaled by the shares).
    """

    name: str
    rows: sp.csr_matrix
    element: object = None
    stiffness: np.ndarray = None
    damping: np.ndarray = None
    static_force: np.ndarray = None
    owners: np.ndarray = None
    shares: np.ndarray = None
    whole: object = None

    @property
    def n_elements(self):
        return self.rows.shape[0]


@dataclasses.dataclass
class CoupledModel:
    """The assembled coupled model (see the module notes for coordinates and groups).

    Attributes
    ----------
    scenario : Scenario
    wheelset, rail : ModalBasis (one basis shared by the four wheelsets / the two rails)
    blocks : name -> slice of the coordinates (``vehicle``, ``wheelset_0`` .. ``wheelset_3``,
        ``rail_0``, ``rail_1``)
    mass : (n_q,) diagonal mass (kg, kg m^2, 1 for modal coordinates)
    stiffness, damping : (n_q, n_q) CSR structural stiffness and damping (vehicle longitudinal
        pitch springs; modal omega^2 and 2 zeta omega of rails and wheelsets)
    gravity : (n_q,) generalised gravity force, N: vehicle, wheelsets, and the rails' weight lumped at the
        pads (`rail_weight_per_pad_N`)
    groups : name -> ForceGroup (secondary, primary, pads, contacts)
    contact_positions_m : (4,) position of wheelsets 1-4 on the rail, m
    wheel_lags_m : (4,) distance of each wheelset behind wheelset 1, m
    outputs : name -> (k, n_q) CSR observation rows of displacements (m) named in the docstring of
        `output_rows`
    """

    scenario: Scenario
    wheelset: object
    rail: object
    blocks: dict
    mass: np.ndarray
    stiffness: sp.csr_matrix
    damping: sp.csr_matrix
    gravity: np.ndarray
    groups: dict
    contact_positions_m: np.ndarray
    wheel_lags_m: np.ndarray
    outputs: dict

    @property
    def n_q(self):
        return self.mass.size

    @property
    def hertz(self):
        return self.groups["contacts"].element


def rail_basis(scenario, cache_dir=None, output_positions_m=None, contact_positions_m=None):
    """The rail's modal basis for the scenario (cached): the solid rail by the semi-analytical
    waveguide model (``solid``: exact 3D elasticity, pinned ends, half section), the 3D solid FE rail
    (``fe3d``: `cvts_mbs.modal.solid.track_rail_basis`, pinned ends, full section, the contacts at
    ``contact.lateral_offset_m``), an imported FE rail (``imported``: `cvts_mbs.modal.imported`, the track's
    ``[imported_rail]`` files and node sets, made into the basis as the fe3d rail) or the Timoshenko beam with
    pinned ends (``beam``).
    With ``contact_positions_m`` the basis carries the residual flexibility of its discarded modes
    at the running surface there (``metadata["residual_flexibility"]``; for the solids, the structural
    part only: the contact-zone deformation is in the Hertz law).

    The beam basis also carries one static residual attachment vector per pad-coupling class (the
    flexibility of its discarded modes under the pad reactions). Both have ends that hold the rail
    vertically and leave it free to rotate; with the pads filling
    the rail periodically their modes couple through the pads only within small groups of axial
    orders, which the frequency solver exploits. With ``track.rail_ends = "periodic"`` the solid and beam rails
    are rings of the rail's length instead (`cvts_mbs.spec.TrackFile`).
    """
    from .modal.beam import beam_rail_basis
    from .modal.cache import cached_basis
    from .modal.solid import track_rail_basis
    from .modal.waveguide import waveguide_rail_basis

    if scenario.rail_model == "imported":
        from .modal.imported import scenario_rail_basis

        return scenario_rail_basis(scenario, cache_dir, contact_positions_m)
    track = scenario.track
    positions = [] if output_positions_m is None else list(np.atleast_1d(output_positions_m))
    common = dict(length_m=track.rail_length_m, pad_positions_m=track.pad_positions_m.tolist(),
                  pad_length_m=track.pad_length_m, support=scenario.support,
                  residual_positions_m=None if contact_positions_m is None else list(map(float, contact_positions_m)))
    if scenario.rail_model == "solid":
        inputs = dict(profile=scenario.rail, section_size_m=track.rail_section_size_m,
                      f_max_hz=track.rail_modes_f_max_hz, half=True, output_positions_m=positions,
                      pad_stations=track.pad_stations, **common)
        if track.rail_ends != "pinned":         # (the pinned rail's inputs, and so its cache key, as before)
            inputs["ends"] = track.rail_ends
        builder = waveguide_rail_basis
    elif scenario.rail_model == "fe3d":
        missing = [key for key in FE3D_TRACK_KEYS if getattr(track, key) is None]
        if missing:
            raise InputError(f"{track.name}: {missing[0]}: required for rail_model = 'fe3d'")
        if track.rail_ends != "pinned":
            raise InputError(f"{track.name}: rail_ends: must be 'pinned' for rail_model = 'fe3d', got {track.rail_ends!r}")
        inputs = dict(profile=scenario.rail, element_size_m=track.fe3d_element_size_m,
                      section_size_m=track.fe3d_section_size_m, f_max_hz=track.fe3d_modes_f_max_hz,
                      pad_stations=track.pad_stations, output_positions_m=positions,
                      contact_lateral_offset_m=scenario.spec.contact.lateral_offset_m, **common)
        builder = track_rail_basis
    else:
        inputs = dict(profile=scenario.rail, ends=track.rail_ends, element_size_m=track.rail_element_size_m,
                      f_max_hz=track.beam_rail_modes_f_max_hz, planes=["vertical"], pad_residual=True, **common)
        builder = beam_rail_basis
    return cached_basis(builder, inputs, cache_dir, depends_on=rail_model_files(scenario))


#: Track keys of the 3D solid FE rail (rail model ``fe3d``).
FE3D_TRACK_KEYS = ("fe3d_element_size_m", "fe3d_section_size_m", "fe3d_modes_f_max_hz")


def contact_shapes(rail, contact_x, side):
    """Rail shapes (n_c, n_r) under the contacts of rail ``side`` (0 right, 1 left): the basis' contact
    points ``contacts_<side>`` where it has them (``fe3d``: off the centre line by the lateral offset),
    else its running surface at ``contact_x``."""
    name = f"contacts_{side}"
    if name in rail.node_sets:
        return rail.shapes_at(name)
    return rail.shapes_along("running_surface", contact_x)


def rail_model_files(scenario):
    """The model files the rail basis is built from (their contents enter its cache key): the rail file
    (material, section), and for the solid rail the cross-section outline."""
    from .modal.profiles import profile_path

    if scenario.spec.rail.source_file is None:
        raise InputError("rail: the rail bases read the rail file by its name; a rail table given inline or changed "
                         "by an override is not supported")
    files = [scenario.spec.rail.source_file]
    if scenario.rail_model in ("solid", "fe3d"):
        files.append(str(profile_path(scenario.rail)))
    return files


def wheelset_basis_for(scenario, cache_dir=None):
    """The wheelsets' modal basis (cached): elastic free-free axle with rigid wheels, or rigid."""
    from .modal.cache import cached_basis
    from .modal.wheelset import wheelset_basis

    table = scenario.spec.vehicle.wheelset.model_dump(mode="json", exclude={"file"}, exclude_none=True)
    inputs = dict(vehicle=table, elastic=scenario.wheelset_model == "elastic")
    if scenario.wheelset_model == "elastic":
        inputs["f_max_hz"] = scenario.wheelset_modes_f_max_hz
    return cached_basis(wheelset_basis, inputs, cache_dir)


def _modal_gravity(basis, name):
    """Generalised gravity force on a free-free body whose first mode is the rigid vertical
    translation (shape 1/sqrt(m) everywhere): -g sqrt(m) on that mode, 0 on the others (they are
    mass-orthogonal to a translation), N."""
    translation = basis.shapes[:, 2, 0]
    if basis.mode_classes[0] != "rigid_body" or np.ptp(translation) > 1e-9 * abs(translation[0]):
        raise SolverError(f"{name}: the first mode must be the rigid vertical translation")
    force = np.zeros(basis.n_modes)
    force[0] = -GRAVITY_M_S2 / translation[0]
    return force


def _contact_compliance(rail, contact_x):
    """Residual flexibility (m/N) of the rail basis at each contact (the diagonal of the stored matrix;
    the terms between contacts 2.5 m and more apart are ~1 % of it and are left out)."""
    residual = rail.metadata.get("residual_flexibility")
    if residual is None:
        return np.zeros(len(contact_x))
    if not np.allclose(residual["positions_m"], contact_x, atol=1e-9):
        raise SolverError("rail basis: its residual flexibility is for other contact positions")
    return np.diag(np.asarray(residual["matrix_m_N"]))


def pad_weights(basis, n_pads):
    """Each pad node's share of its pad (sum 1 per pad): the basis' tributary weights if it has
    them (consistent weights of the pad face: one list for every pad, or one entry per node of all pads, as an
    imported rail's), else equal shares (paper Eq. 31: 1/N_face)."""
    layout = basis.metadata.get("pad_layout") or {}
    shares = layout.get("node_weights")
    sizes = [basis.node_sets[f"pad_{k}"].size for k in range(n_pads)]
    if shares is not None and len(shares) == sizes[0] and len(set(sizes)) == 1:
        return np.tile(np.asarray(shares, dtype=float), n_pads)
    if shares is not None and len(shares) == sum(sizes):
        return np.asarray(shares, dtype=float)
    return np.concatenate([np.full(n, 1.0 / n) for n in sizes])


def rail_pad_shapes(model):
    """Rail 0's pad nodes (rail 1's are the same): vertical shapes (n_nodes, n_r) (foot up), each node's share of
    its pad (n_nodes,), and the pad-mean matrix (n_pads, n_nodes) (shares placed at their pad's row)."""
    pads = model.groups["pads"]
    n_nodes = pads.n_elements // 2
    shapes = -pads.rows[:n_nodes, model.blocks["rail_0"]].toarray()
    shares = pads.shares[:n_nodes]
    averaging = np.zeros((model.scenario.track.n_pads, n_nodes))
    averaging[pads.owners[:n_nodes], np.arange(n_nodes)] = shares
    return shapes, shares, averaging


def rail_weight_per_pad_N(scenario):
    """Weight of one rail shared equally by its pads, m' g L / n_pads, N: the rail's self-weight, lumped
    at the pad nodes (with their shares), where its load path ends. (Spread along the rail instead, it
    would add a bending between the pads of m' g d^4 / (384 EI) ~ 3 nm.)"""
    track = scenario.track
    return scenario.spec.rail.section.mass_per_length_kg_m * GRAVITY_M_S2 * track.rail_length_m / track.n_pads


def _scaled_element(element, shares):
    """The rubber element applied with share w_i at each node: b, c, F_max times w_i (Eq. 31-32)."""
    z = element.zener
    zener = FractionalZener(z.a, z.b * shares, z.c * shares, z.alpha)
    friction = None if element.friction is None else BergFriction(element.friction.f_max * shares,
                                                                  element.friction.x2)
    return RubberElement(zener, friction)


def build_model(scenario, cache_dir=None):
    """Assemble the `CoupledModel` of a `Scenario` (computes or loads the cached modal bases)."""
    vehicle = scenario.vehicle
    track = scenario.track
    centre = track.rail_length_m / 2
    contact_x = centre + vehicle.wheelset_positions_m
    if np.any(contact_x - track.pad_spacing_m < 0) or np.any(contact_x + track.pad_spacing_m > track.rail_length_m):
        raise InputError(f"{scenario.track.name}: n_pads: the rail ({track.rail_length_m:g} m) is too short for the "
                         f"vehicle's wheelbase ({np.ptp(vehicle.wheelset_positions_m):g} m)")
    wheelset = wheelset_basis_for(scenario, cache_dir)
    damper_x, damper_c = track.end_dampers()
    if damper_x.size and (np.max(damper_x[damper_x < centre]) >= contact_x.min() or
                          np.min(damper_x[damper_x > centre]) <= contact_x.max()):
        raise InputError(f"{track.name}: end_damper_zone_m: the end zones ({track.end_damper_zone_m:g} m) reach "
                         f"the wheels; lengthen the rail (n_pads) or shorten the zones")
    rail = rail_basis(scenario, cache_dir, output_positions_m=np.concatenate([contact_x, damper_x]),
                      contact_positions_m=contact_x)
    n_w, n_r = wheelset.n_modes, rail.n_modes
    sizes = [("vehicle", 9)] + [(f"wheelset_{j}", n_w) for j in range(4)] + [(f"rail_{s}", n_r) for s in range(2)]
    ends = np.cumsum([0] + [n for _, n in sizes])
    blocks = {name: slice(a, b) for (name, _), a, b in zip(sizes, ends[:-1], ends[1:])}
    n_q = int(ends[-1])

    def rows_matrix(entries, n_rows):
        """CSR (n_rows, n_q) from a list of (row, block slice, values)."""
        matrix = sp.lil_matrix((n_rows, n_q))
        for row, block, values in entries:
            matrix[row, block] = np.asarray(values, dtype=float)[None, :] + matrix[row, block].toarray()
        return matrix.tocsr()

    vehicle_block = blocks["vehicle"]
    secondary = rows_matrix([(k, vehicle_block, r) for k, r in enumerate(vehicle.secondary_rows())], 4)
    journal = wheelset.shapes_at("journals")   # (2, n_w), side 0 right
    wheel = wheelset.shapes_at("wheels")
    primary_entries = [(k, vehicle_block, r) for k, r in enumerate(vehicle.primary_rows())]
    primary_entries += [(k, blocks[f"wheelset_{k // 2}"], journal[k % 2]) for k in range(8)]
    primary = rows_matrix(primary_entries, 8)

    pad_nodes = np.concatenate([rail.node_sets[f"pad_{k}"] for k in range(track.n_pads)])
    pad_owner = np.concatenate([np.full(rail.node_sets[f"pad_{k}"].size, k) for k in range(track.n_pads)])
    pad_shapes = rail.shapes[pad_nodes, 2, :]                      # (n_nodes, n_r)
    shares = pad_weights(rail, track.n_pads)
    n_nodes = pad_nodes.size
    pad_rows = sp.block_diag([sp.csr_matrix(-pad_shapes), sp.csr_matrix(-pad_shapes)], format="csr")
    pad_rows = sp.hstack([sp.csr_matrix((2 * n_nodes, blocks["rail_0"].start)), pad_rows], format="csr")

    damper_shapes = rail.shapes_along("foot", damper_x) if damper_x.size else np.zeros((0, rail.n_modes))
    damper_rows = sp.block_diag([sp.csr_matrix(-damper_shapes), sp.csr_matrix(-damper_shapes)], format="csr")
    damper_rows = sp.hstack([sp.csr_matrix((2 * damper_x.size, blocks["rail_0"].start)), damper_rows],
                            format="csr")

    rail_top = [contact_shapes(rail, contact_x, side) for side in (0, 1)]      # (4, n_r) per rail
    contact_entries = []
    for k in range(8):
        j, side = divmod(k, 2)
        contact_entries.append((k, blocks[f"rail_{side}"], rail_top[side][j]))
        contact_entries.append((k, blocks[f"wheelset_{j}"], -wheel[side]))
    contacts = rows_matrix(contact_entries, 8)

    mass = np.ones(n_q)
    mass[vehicle_block] = np.diag(vehicle.mass_matrix())
    stiffness = sp.lil_matrix((n_q, n_q))
    stiffness[vehicle_block, vehicle_block] = vehicle.longitudinal_stiffness()
    omega_w, omega_r = wheelset.omega_rad_s, rail.omega_rad_s
    modal_k = np.zeros(n_q)
    modal_c = np.zeros(n_q)
    wheelset_damping = scenario.spec.vehicle.wheelset.axle.modal_damping_ratio
    for j in range(4):
        modal_k[blocks[f"wheelset_{j}"]] = omega_w**2
        modal_c[blocks[f"wheelset_{j}"]] = 2 * wheelset_damping * omega_w
    for s in range(2):
        modal_k[blocks[f"rail_{s}"]] = omega_r**2
        modal_c[blocks[f"rail_{s}"]] = 2 * track.rail_damping_ratio * omega_r
    stiffness = (stiffness.tocsr() + sp.diags(modal_k)).tocsr()
    gravity = np.zeros(n_q)
    gravity[vehicle_block] = vehicle.gravity_force()
    for j in range(4):
        gravity[blocks[f"wheelset_{j}"]] = _modal_gravity(wheelset, "wheelset")
    gravity += pad_rows.T @ (np.tile(shares, 2) * rail_weight_per_pad_N(scenario))

    n_sec = 4
    groups = {
        "secondary": ForceGroup("secondary", secondary, None,
                                np.full(n_sec, vehicle.secondary_stiffness_N_m),
                                np.full(n_sec, vehicle.secondary_damping_N_s_m)),
        "primary": ForceGroup("primary", primary, _scaled_element(vehicle.primary, np.ones(8))),
        "pads": ForceGroup("pads", pad_rows, _scaled_element(track.pad, np.tile(shares, 2)),
                           owners=np.concatenate([pad_owner, pad_owner + track.n_pads]), shares=np.tile(shares, 2),
                           whole=track.pad),
        "contacts": ForceGroup("contacts", contacts, contact_element(scenario, np.repeat(_contact_compliance(rail, contact_x), 2))),
        "end_dampers": ForceGroup("end_dampers", damper_rows, None, np.zeros(2 * damper_x.size),
                                  np.tile(damper_c, 2)),
    }
    outputs = output_rows(blocks, n_q, vehicle, wheel, rail, contact_x)
    return CoupledModel(scenario=scenario, wheelset=wheelset, rail=rail, blocks=blocks, mass=mass,
                        stiffness=stiffness, damping=sp.diags(modal_c).tocsr(), gravity=gravity, groups=groups,
                        contact_positions_m=contact_x, wheel_lags_m=contact_x[0] - contact_x, outputs=outputs)


def contact_element(scenario, compliance):
    """The 8 contacts' law in series with the rail's residual flexibility ``compliance`` (m/N): point Hertz
    (``hertz``, ``hertz_trajectory``: the input differs, `cvts_mbs.solvers.time_domain.contact_input_table`) or
    the Winkler beds (`WinklerContact`). The bed's zone must hold the smooth contact at 8 times the static load
    (twice its static half-length X0) with at least 10 cells across X0 (force error within 1 %)."""
    G = np.full(8, scenario.hertz_coefficient_m_N)
    if scenario.contact_model != "winkler":
        return HertzContact(G, compliance)
    table = scenario.spec.contact
    static_zone = scenario.contact_averaging_half_length_m()
    if table.winkler_zone_half_length_m < 2 * static_zone:
        raise InputError(f"contact.winkler_zone_half_length_m: must be >= {2 * static_zone:.3g} m (twice the static "
                         f"zone sqrt(2 R delta0)), got {table.winkler_zone_half_length_m:g}")
    cell_width = 2 * table.winkler_zone_half_length_m / table.winkler_cells
    if 2 * static_zone / cell_width < 10:
        raise InputError(f"contact.winkler_cells: must put >= 10 cells across the static zone ({2 * static_zone:.3g} m), "
                         f"got {table.winkler_cells}")
    return WinklerContact(G, scenario.wheel_radius_m, table.winkler_zone_half_length_m, table.winkler_cells, compliance)


def output_rows(blocks, n_q, vehicle, wheel, rail, contact_x):
    """Observation rows (k, n_q) of vertical displacements, m:

    ``car_body`` (centre), ``bogie`` (centres of bogie 1, 2), ``wheelset`` (wheels of wheelsets 1-4,
    right then left per wheelset), ``rail_contact`` (rail top under the 8 wheels, same order), and for
    rail 0 under wheelset 1 the five cross-section points ``rail_railhead_edge``, ``rail_railhead``,
    ``rail_web``, ``rail_foot``, ``rail_foot_edge``.
    """
    def matrix(entries, n_rows):
        m = sp.lil_matrix((n_rows, n_q))
        for row, block, values in entries:
            m[row, block] = np.asarray(values, dtype=float)[None, :]
        return m.tocsr()

    unit = np.eye(9)
    rows = {
        "car_body": matrix([(0, blocks["vehicle"], unit[0])], 1),
        "bogie": matrix([(0, blocks["vehicle"], unit[3]), (1, blocks["vehicle"], unit[6])], 2),
        "wheelset": matrix([(k, blocks[f"wheelset_{k // 2}"], wheel[k % 2]) for k in range(8)], 8),
        "rail_contact": matrix([(k, blocks[f"rail_{k % 2}"], contact_shapes(rail, contact_x, k % 2)[k // 2])
                                for k in range(8)], 8),
    }
    for point in ("railhead_edge", "railhead", "web", "foot", "foot_edge"):
        if point in rail.node_sets:
            rows[f"rail_{point}"] = matrix([(0, blocks["rail_0"], rail.shapes_along(point, [contact_x[0]])[0])], 1)
    return rows


@dataclasses.dataclass
class StaticState:
    """Static equilibrium under gravity: coordinates q0 and each group's compression forces (N)."""

    q: np.ndarray
    forces: dict

    @property
    def wheel_loads_N(self):
        return self.forces["contacts"]


def analytic_wheel_load_N(model):
    """Static wheel load of the symmetric vehicle, N (`Scenario.static_wheel_load_N`)."""
    return model.scenario.static_wheel_load_N


def gram(rows, weights):
    """rows^T diag(weights) rows as CSR (n_q, n_q), formed densely on the columns the rows touch
    (the pad rows of a solid rail have ~1e7 entries: a sparse triple product is slow there)."""
    rows = sp.csr_matrix(rows)
    columns = np.unique(rows.indices)
    dense = rows[:, columns].toarray()
    block = dense.T @ (np.asarray(weights, dtype=float)[:, None] * dense)
    i, j = np.meshgrid(columns, columns, indexing="ij")
    keep = block != 0
    return sp.csr_matrix((block[keep], (i[keep], j[keep])), shape=(rows.shape[1], rows.shape[1]))


def static_stiffness_matrix(model, contact_stiffness):
    """K_static = K + sum rows^T k_static rows (static Zener stiffness b; Hertz tangent given)."""
    total = model.stiffness.copy()
    for group in model.groups.values():
        if group.name == "contacts":
            k = contact_stiffness
        elif group.element is None:
            k = group.stiffness
        else:
            k = group.element.zener.b
        total = total + gram(group.rows, k)
    return total.tocsc()


def static_equilibrium(model, tolerance=1e-10, max_iterations=50):
    """Solve K q + sum rows^T f(rows q) = gravity with the nonlinear Hertz contacts (Newton).

    The rubber elements act with their static stiffness b (FD laws apply to deviations from this
    state, friction starts at zero force). Returns a `StaticState`; stores ``static_force`` in the
    model's groups. The iteration matrix is the tangent with the contacts linearised at the analytic
    wheel load, factorised once (the Hertz law is the only nonlinearity; a chord iteration converges in
    a few steps). The state is kept on the model and returned again while its gravity is unchanged.
    """
    import scipy.sparse.linalg as spla

    key = (model.gravity.tobytes(), tolerance)
    cached = getattr(model, "_static_state", None)
    if cached is not None and cached[0] == key:
        for group in model.groups.values():
            group.static_force = cached[1].forces[group.name]
        return cached[1]
    contacts = model.groups["contacts"]
    hertz = contacts.element
    load = analytic_wheel_load_N(model)
    q = np.zeros(model.n_q)
    linear = static_stiffness_matrix(model, np.zeros(8))
    iteration = spla.splu((linear + gram(contacts.rows, hertz.linear_stiffness(np.full(8, load)))).tocsc())
    for _ in range(max_iterations):
        delta = contacts.rows @ q
        residual = linear @ q + contacts.rows.T @ hertz.force(delta) - model.gravity
        step = iteration.solve(residual)
        q = q - step
        if np.max(np.abs(step)) <= tolerance * max(np.max(np.abs(q)), 1e-12):
            break
    else:
        raise SolverError("static equilibrium: Newton did not converge")
    forces = {}
    for group in model.groups.values():
        d = group.rows @ q
        if group.name == "contacts":
            f = hertz.force(d)
        elif group.element is None:
            f = group.stiffness * d
        else:
            f = group.element.zener.b * d
        group.static_force = f
        forces[group.name] = f
    for array in [q, *forces.values()]:
        array.flags.writeable = False       # shared by every caller
    state = StaticState(q=q, forces=forces)
    model._static_state = (key, state)
    return state
