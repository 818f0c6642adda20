"""Moving contacts (the wheels run along the rail): the track's moved one-step solve against its numpy solve,
the co-simulation against the monolithic engine, the limit V -> 0 against the stationary contacts, the rail's
deflection at 1 m/s against the exact static influence of the rail on its pads, the support-passing line at
300 km/h, a rail defect at a rail position, and the input errors."""

import dataclasses

import numpy as np
import pytest

from cvts_mbs.errors import InputError, SolverError
from cvts_mbs.excitation.defects import load_defects
from cvts_mbs.model import (build_model, load_scenario, rail_weight_per_pad_N, static_equilibrium,
                            static_stiffness_matrix)
from cvts_mbs.simulation import random_profile
from cvts_mbs.solvers.moving import MovingContacts
from cvts_mbs.solvers.time_domain import profile_origin_m, simulate
from cvts_mbs.solvers.track import TrackSubstructure
from cvts_mbs.spec import load_spec
from cvts_mbs.track.dynamic_stiffness import PeriodicRail, TimoshenkoBeam

STEP = 4e-5            # s: resolves the small models' 2.5 kHz modes (as tests/test_cosim.py)
TIGHT = (1e-10, 1e-8)  # Newton tolerances far below the compared 0.1 N
ELEMENT_M = 0.02625    # the beam rail's element (slab_vossloh300: 24 per bay)


def small_scenario(rail="beam", support="point", **overrides):
    """The refined scenario with the rail and wheelset modes to 2.5 kHz (seconds per run)."""
    scenario = load_scenario("refined_300kmh", rail_model=rail, support=support, **overrides)
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2500.0, rail_modes_f_max_hz=2500.0)
    return dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2500.0)


def elastic_pads_scenario(rail="beam", support="point", speed_m_s=1.0):
    """`small_scenario` with the pads made purely elastic (the Zener law with c = a b (1 + 1e-9), the law's limit
    c/a > b: K*(omega) = b to 1e-9 at every frequency) at ``speed_m_s`` (m/s): quasi-static runs against static
    solutions."""
    zener = load_scenario("refined_300kmh").track.pad.zener
    a, b = float(np.ravel(zener.a)[0]), float(np.ravel(zener.b)[0])
    scenario = small_scenario(rail, support, **{"track.pad_element.fractional_zener.c_N_s_alpha_m": a * b * (1 + 1e-9)})
    return dataclasses.replace(scenario, speed_m_s=speed_m_s)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def beam_point(cache):
    return build_model(small_scenario(), cache_dir=cache)


def with_speed(model, speed_m_s):
    """The model at another speed (the bases do not depend on it)."""
    return dataclasses.replace(model, scenario=dataclasses.replace(model.scenario, speed_m_s=speed_m_s))


# ----------------------------------------------------------------------------------------------
# the track's one-step solve at moved contacts
# ----------------------------------------------------------------------------------------------

def test_placed_contacts_give_the_one_step_solve_of_their_rows(beam_point):
    """`contact_solutions` for three placements between the nodes at once, then `place_contacts` of one: the contact
    rows' load response M_eff^-1 R_c^T and H equal the numpy solve of the moved rows R (block-diagonal inverse and
    the dampers' Woodbury term, `TrackSubstructure.solve`; H = h^2 beta r R S^T) to round-off; the pad rows'
    entries stay."""
    model = beam_point
    track = TrackSubstructure(model, static_equilibrium(model).q, STEP, 0.9, integrator="newmark")
    before = track.compliance.copy()
    assert track.damper_c.size > 0                       # the Woodbury term acts
    placements = np.stack([model.rail.rows_at(model.contact_positions_m + shift) for shift in (0.01, 0.1, 0.3)])
    solutions = track.contact_solutions(placements)
    track.place_contacts(*(part[1] for part in solutions))
    moved = np.ascontiguousarray(track.rows.copy()[:, track.order])
    moved[:4] = placements[1][:, track.order]
    response = track.solve(moved)
    h, _, _, _, beta, r, _ = track.constants
    expected = h**2 * beta * r * moved @ response.T
    scale = np.abs(expected).max()
    assert np.abs(track.load_response_t - response).max() <= 1e-12 * np.abs(response).max()
    assert np.abs(track.compliance - expected).max() <= 1e-12 * scale
    assert np.abs(track.compliance[4:, 4:] - before[4:, 4:]).max() == 0.0
    assert np.abs(track.compliance[:4, :4] - before[:4, :4]).max() > 1e-3 * np.abs(before[:4, :4]).max()


# ----------------------------------------------------------------------------------------------
# whole runs
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("integrator, scheme", [("newmark", "bdf4"), ("rk4", "bdf2")])
def test_cosim_equals_the_monolithic_engine_for_moving_contacts(beam_point, integrator, scheme):
    """0.02 s at 300 km/h under the German spectrum (1.7 m of travel: 63 beam elements, 2.6 bays), friction on,
    the default Newmark + BDF4 (the track's contact columns per step) and RK4 + BDF2 (the rows per stage):
    the engines agree to 0.1 N on the wheel-rail and pad forces and to 1e-9 m on the wheels and the rail under
    them; the rail outputs follow the contacts (the start differs from the stationary run's by the exact rows
    against the basis' spline between nodes only, and the runs then part)."""
    model = beam_point
    profile = random_profile(model, 0.02, seed=1)
    runs = {engine: simulate(model, 0.02, STEP, profile=profile, progress=False, fade_in_s=0.01, newton_tolerances=TIGHT,
                             engine=engine, contacts="moving", integrator=integrator, scheme=scheme)
            for engine in ("cosim", "exudyn-monolithic")}
    cosim, monolithic = runs["cosim"], runs["exudyn-monolithic"]
    assert cosim.status == monolithic.status == "completed"
    assert cosim.metadata["contacts"] == "moving"
    assert np.ptp(monolithic.force["wheel_rail"]) > 1e3
    np.testing.assert_allclose(cosim.force["wheel_rail"], monolithic.force["wheel_rail"], rtol=0, atol=0.1)
    np.testing.assert_allclose(cosim.force["pads"], monolithic.force["pads"], rtol=0, atol=0.1)
    for name in ("wheelset", "rail_contact"):
        np.testing.assert_allclose(cosim.displacement[name], monolithic.displacement[name], rtol=0, atol=1e-9)
    stationary = simulate(model, 0.02, STEP, profile=profile, progress=False, fade_in_s=0.01, newton_tolerances=TIGHT,
                          integrator=integrator, scheme=scheme)
    assert stationary.metadata["contacts"] == "stationary"
    assert np.abs(stationary.force["wheel_rail"] - cosim.force["wheel_rail"]).max() > 100.0


@pytest.fixture(scope="module")
def node_aligned(cache):
    """The small beam model with every contact on a rail node (half wheelbase and bogie spacing whole elements):
    there the basis' stored rows and residual are the exact ones, so that the stationary and moving runs start
    from the same static state."""
    vehicle = load_scenario("refined_300kmh").spec.vehicle.geometry
    overrides = {f"vehicle.geometry.{key}": round(getattr(vehicle, key) / ELEMENT_M) * ELEMENT_M
                 for key in ("half_wheelbase_m", "half_bogie_spacing_m")}
    model = build_model(small_scenario(**overrides), cache_dir=cache)
    nodes = model.rail.coordinates[model.rail.node_sets["running_surface"], 0]
    assert np.abs(np.subtract.outer(model.contact_positions_m, nodes)).min(axis=1).max() < 1e-9
    return model


def test_moving_contacts_tend_to_the_stationary_ones_as_the_speed_tends_to_zero(node_aligned):
    """The same input in time (a 60 Hz and a 230 Hz line of the rail profile, faded in over 5 ms) at V = 0.05 and
    0.1 m/s over 0.02 s (1 and 2 mm of travel): the moving contacts' wheel-rail forces differ from the
    stationary contacts' by first order in V (the rows move by V t: rate 1 +- 0.1), and by < 5e-4 of the force's
    swing at the lower speed (measured 2.3e-4: 2 N)."""
    differences, speeds = [], (0.05, 0.1)
    for speed in speeds:
        model = with_speed(node_aligned, speed)
        s0 = float(np.max(model.wheel_lags_m))

        def profile(s, speed=speed, s0=s0):
            t = (s - s0) / speed
            return 2e-5 * np.sin(2 * np.pi * 60.0 * t) + 1e-5 * np.sin(2 * np.pi * 230.0 * t)

        runs = [simulate(model, 0.02, STEP, profile=profile, progress=False, fade_in_s=0.005, friction=False,
                         newton_tolerances=TIGHT, contacts=contacts) for contacts in ("stationary", "moving")]
        assert all(run.status == "completed" for run in runs)
        swing = np.ptp(runs[0].force["wheel_rail"])
        assert swing > 5e3
        differences.append(np.abs(runs[1].force["wheel_rail"] - runs[0].force["wheel_rail"]).max() / swing)
    rate = np.polyfit(np.log(speeds), np.log(differences), 1)[0]
    assert rate == pytest.approx(1.0, abs=0.1)
    assert differences[0] < 5e-4


def test_rail_deflection_at_1_m_s_is_the_static_influence_of_the_exact_track(cache):
    """Beam rail on point pads made purely elastic (the Zener law with c = a b (1 + 1e-9), the law's limit c/a > b:
    K*(omega) = b to 1e-9 at every frequency), no friction, a smooth track, 1 m/s over 0.35 s (each wheel crosses more than half a bay): the
    rail's deflection under each wheel (its modal part, the recorded rail top, plus the contact's residual
    flexibility times the force; less the rail weight's uniform b^-1 m' g d on the pads) equals the exact
    infinite rail on its pads (`PeriodicRail` at 0 Hz: Timoshenko, supports every d of stiffness b) under the
    four wheels' recorded forces on that rail, sum_k w(x_j; x_k) P_k, to 1e-3 (measured 8.9e-4; the modal rail
    with its pad and contact residual vectors is statically exact, tests/test_wave_arrival.py; left: the
    residual flexibility's terms between the contacts, which the contact law leaves out: 5.1e-4 of the
    compliance between a bogie's wheels and 1.3e-4 more from the other bogie in the basis' stored residual
    matrix; the pinned ends 5 m away, ~4e-5; the quasi-static motion's inertia)."""
    model = build_model(elastic_pads_scenario(), cache_dir=cache)
    b = float(np.ravel(model.scenario.track.pad.zener.b)[0])
    run = simulate(model, 0.35, STEP, progress=False, friction=False, newton_tolerances=TIGHT, contacts="moving",
                   record_every=250)
    assert run.status == "completed"
    track = model.scenario.track
    exact = PeriodicRail(TimoshenkoBeam.from_rail(model.scenario.rail), [0.0], track.pad_spacing_m, b)
    moving = MovingContacts(model, 0.35, STEP)
    weight = rail_weight_per_pad_N(model.scenario) / b
    support = track.pad_positions_m[0]
    phases = []
    for row, t in enumerate(run.time_s):
        x = moving.positions_m(t)
        force = run.force["wheel_rail"][row].reshape(4, 2)
        deflection = (-run.displacement["rail_contact"][row].reshape(4, 2) - weight
                      + model.rail.residual_at(x)[:, None] * force)
        influence = np.array([exact.receptance(xk - support, x - support)[0].real for xk in x])   # (load k, wheel j)
        expected = influence.T @ force
        assert np.abs(deflection / expected - 1).max() < 1e-3, t
        phases.append(np.mod(x - support, track.pad_spacing_m))
    # the wheels' positions in the bay cover the pad, quarter and mid-span
    reach = np.minimum(np.concatenate(phases), track.pad_spacing_m - np.concatenate(phases))
    assert reach.min() < 0.05 and reach.max() > 0.27


def test_the_solid_rails_section_points_follow_the_moving_contacts(cache):
    """Solid (waveguide) rail on elastic surface pads, no friction, a smooth track, 1 m/s over 0.3 s: the five
    recorded section points of rail 0 under wheelset 1 (``rail_railhead_edge`` ... ``rail_foot_edge``) are the rail
    field at the contact's position x_1(t) = x_10 + V t: they equal that point's row at x_1(t) times the rail's
    quasi-static state under the recorded wheel-rail forces at x_j(t), solved from the track alone
    (K_rail q = g - R(x)^T P with the pads' static stiffness; not the run's state), to 1e-3 (measured 2.8e-4: the
    quasi-static motion's inertia). The same rows at the start x_10 would be 5 % off by the end (0.3 m travelled)."""
    model = build_model(elastic_pads_scenario("solid", "surface"), cache_dir=cache)
    duration = 0.3
    run = simulate(model, duration, STEP, progress=False, friction=False, newton_tolerances=TIGHT, contacts="moving",
                   record_every=250)
    assert run.status == "completed"
    points = [name[len("rail_"):] for name in run.displacement if name.startswith("rail_") and name != "rail_contact"]
    assert len(points) == 5
    moving = MovingContacts(model, duration, STEP)
    rail = model.blocks["rail_0"]
    stiffness = static_stiffness_matrix(model, np.zeros(8))[rail, rail].toarray()
    errors, at_start = [], []
    for row, t in enumerate(run.time_s):
        x = moving.positions_m(t)
        q = np.linalg.solve(stiffness, model.gravity[rail] - model.rail.rows_at(x).T @ run.force["wheel_rail"][row, 0::2])
        for point in points:
            expected = model.rail.rows_at(x[:1], point=point)[0] @ q
            errors.append(run.displacement[f"rail_{point}"][row, 0] / expected - 1)
            at_start.append(model.rail.rows_at(moving.start_m[:1], point=point)[0] @ q / expected - 1)
    assert np.abs(errors).max() < 1e-3
    assert np.abs(at_start).max() > 0.03


@pytest.fixture(scope="module")
def smooth_300_km_h(cache):
    """Smooth track at 300 km/h, friction off, moving contacts on a 100-bay rail (0.2 s: 16.7 m of travel): the
    model and its run."""
    model = build_model(small_scenario(**{"track.n_pads": 100}), cache_dir=cache)
    run = simulate(model, 0.2, STEP, progress=False, friction=False, contacts="moving")
    assert run.status == "completed"
    return model, run


def test_support_passing_is_the_largest_line_of_the_force_at_300_km_h(smooth_300_km_h):
    """`smooth_300_km_h`: after the start's transient (0.05 s) the wheel-rail force's largest spectral line (Hann
    window, zero-padded to 0.1 Hz) lies at the support-passing frequency V / d = 132.3 Hz within 1 %."""
    model, run = smooth_300_km_h
    kept = run.time_s >= 0.05
    force = run.force["wheel_rail"][kept, 0]
    assert np.ptp(force) > 10.0
    window = np.hanning(force.size)
    n_fft = int(round(1 / (0.1 * STEP)))
    spectrum = np.abs(np.fft.rfft((force - force.mean()) * window, n_fft))
    freq = np.fft.rfftfreq(n_fft, STEP)
    passing = model.scenario.speed_m_s / model.scenario.track.pad_spacing_m
    assert freq[np.argmax(spectrum)] == pytest.approx(passing, rel=0.01)


def test_the_support_passing_force_follows_the_tracks_receptance_variation_over_a_bay(smooth_300_km_h):
    """`smooth_300_km_h`: the amplitude of each wheel-rail force's line at V / d (least squares over t >= 0.05 s)
    against an independent estimate from the exact track. The wheel's static load W rolling over the pads sees the
    rail's deflection under a moving unit load vary over a bay, w(t) = sum_n c_n e^(i n 2 pi V t / d)
    (`moving_load_harmonics`: Timoshenko rail on the pads' FD law, exact; at 300 km/h |c_1| is 1.64 times the
    static influence line's, the pads' stiffening at the passage's frequencies): for the wheel this is an
    irregularity of amplitude r = 2 W |c_1| (Wu & Thompson's equivalent roughness of parametric excitation), and
    the force line is P = r / |alpha_wheel + alpha_Hertz + alpha_rail| at omega = 2 pi V / d, with alpha_wheel the
    wheelset's receptance at a wheel under both wheels' loads (modal sum of its basis, free-free: the primary
    suspension's |K*| = 1.2 MN/m there is 0.2 % of the wheelset's dynamic stiffness), alpha_Hertz = (2/3) G W^(-1/3)
    and alpha_rail the exact track's driving-point receptance (`PeriodicRail`, mean over a bay). Left out: the
    other wheels' forces through the rail (the bogie's other wheel 2.4 m away: transfer receptance 4.4 % of the
    driving point's, up to ~5 % of P; the other bogie's < 1e-8) and the load's motion in alpha_rail (V / c = 0.16
    at the bending waves' phase speed there). Within 10 % (measured -1.8 to -3.1 %); the quasi-static estimate
    (the static influence line, 1.77 % between pad and mid-span, with the pads' static stiffness) is 37 % low
    (measured / it = 1.58-1.60), which the test also asserts (> 1.3)."""
    from cvts_mbs.track.influence import moving_load_harmonics, static_influence_line

    model, run = smooth_300_km_h
    scenario, track = model.scenario, model.scenario.track
    frequency = scenario.speed_m_s / track.pad_spacing_m
    omega = 2 * np.pi * frequency
    kept = run.time_s >= 0.05
    t = run.time_s[kept]
    basis = np.column_stack([np.ones(t.size), t, np.cos(omega * t), np.sin(omega * t), np.cos(2 * omega * t),
                             np.sin(2 * omega * t)])
    coefficients = np.linalg.lstsq(basis, run.force["wheel_rail"][kept], rcond=None)[0]
    measured = np.hypot(coefficients[2], coefficients[3])                               # (8,) N

    beam = TimoshenkoBeam.from_rail(scenario.rail, loss_factor=2 * track.rail_damping_ratio)
    pads = track.pad.zener
    c1 = moving_load_harmonics(beam, track.pad_spacing_m, pads.complex_stiffness, scenario.speed_m_s)[0]
    rail = PeriodicRail(beam, [frequency], track.pad_spacing_m, pads.complex_stiffness)
    bay = np.linspace(0.0, track.pad_spacing_m, 16, endpoint=False)
    alpha_rail = np.mean([rail.receptance(x, [x])[0, 0] for x in bay])
    wheels = model.wheelset.shapes_at("wheels")                                          # (2, n_w), right, left
    damping = scenario.spec.vehicle.wheelset.axle.modal_damping_ratio
    modal = model.wheelset.omega_rad_s
    alpha_wheel = np.sum(wheels[0] * (wheels[0] + wheels[1])
                         / (modal**2 - omega**2 + 2j * damping * modal * omega))
    load = static_equilibrium(model).wheel_loads_N
    alpha_hertz = 2 / 3 * scenario.hertz_coefficient_m_N * load ** (-1 / 3)
    expected = 2 * load * abs(c1) / np.abs(alpha_wheel + alpha_hertz + alpha_rail)
    assert np.abs(measured / expected - 1).max() < 0.10
    static = static_influence_line(beam, track.pad_spacing_m, float(np.ravel(pads.b)[0]), bay)
    quasi_static = 2 * load * np.abs(np.fft.fft(static)[1] / bay.size) / np.abs(alpha_wheel + alpha_hertz + alpha_rail)
    assert np.all(measured / quasi_static - 1 > 0.3)


# ----------------------------------------------------------------------------------------------
# input errors
# ----------------------------------------------------------------------------------------------

def test_bad_contacts_values_give_one_line_errors_naming_the_key(beam_point):
    with pytest.raises(InputError, match=r"running\.contacts: must be one of stationary, moving; got 'movin' "
                                         r"\(did you mean 'moving'\?\)$"):
        load_spec("refined_300kmh", **{"running.contacts": "movin"})
    with pytest.raises(InputError, match=r"^contacts: must be one of stationary, moving"):
        simulate(beam_point, 0.001, STEP, progress=False, contacts="rolling")
    with pytest.raises(InputError, match=r"^duration_s: moving contacts travel 8\.333 m in 0\.1 s at 83\.33 m/s, but "
                                         r"the leading wheel has 1\.77 m left"):
        simulate(beam_point, 0.1, STEP, progress=False, contacts="moving")
    with pytest.raises(InputError, match=r"^contact: 'linear' needs contacts = 'stationary'"):
        simulate(beam_point, 0.001, STEP, progress=False, contacts="moving", contact="linear")
    # rails without a running line (the 3D FE and imported rails): refused by the scenario, and by simulate
    with pytest.raises(InputError, match=r"^running\.contacts: 'moving' needs options\.rail_model = 'solid' or "
                                         r"'beam' \(a rail with its running line\), got 'fe3d'$"):
        load_spec("refined_300kmh", **{"options.rail_model": "fe3d", "running.contacts": "moving"})
    metadata = {key: value for key, value in beam_point.rail.metadata.items() if key != "rail_line"}
    lineless = dataclasses.replace(beam_point, rail=dataclasses.replace(beam_point.rail, metadata=metadata))
    with pytest.raises(InputError, match=r"^contacts: 'moving' needs a rail with its running line"):
        simulate(lineless, 0.001, STEP, progress=False, contacts="moving")


def test_moving_contacts_with_the_linearised_contact_law_are_refused_before_any_model_is_built(tmp_path, monkeypatch):
    """The linearised Hertz law (``contact="linear"``, the frequency solver's and the linear cross-check's) is the
    stationary contacts': `simulate` refuses it with moving contacts (`test_bad_contacts_values_give_one_line_errors
    _naming_the_key`), and the main job, whose cross-check runs it, refuses a scenario with ``running.contacts =
    "moving"`` in one line naming the key before it builds the model or writes a file (with --quick it goes on)."""
    import cvts_mbs.simulation
    from cvts_mbs.main_job import run_main_job

    def no_model(*args, **kwargs):
        raise AssertionError("the model was built")

    monkeypatch.setattr(cvts_mbs.simulation, "build_model", no_model)
    out = tmp_path / "out"
    with pytest.raises(InputError, match=r"^running\.contacts: must be 'stationary' for the linear cross-check .*--quick"
                                         r"\), got 'moving'$"):
        run_main_job("refined_300kmh", out, rail="beam", support="point", duration_s=0.2,
                     overrides={"running.contacts": "moving"}, progress=False, echo=lambda line: None)
    assert not out.exists()
    with pytest.raises(SolverError, match="stage modes failed: the model was built"):
        run_main_job("refined_300kmh", tmp_path / "quick", rail="beam", support="point", duration_s=0.2, quick=True,
                     overrides={"running.contacts": "moving"}, progress=False, echo=lambda line: None)


def test_the_scenario_key_and_the_command_line_select_the_moving_contacts(tmp_path):
    """``[running] contacts`` is the default of `simulate`; ``cvts-mbs simulate --contacts moving`` overrides it
    (the results' spec says so)."""
    from test_simulate_cli import reduced_scenario

    from cvts_mbs.cli import main
    from cvts_mbs.results import read_time_results

    scenario = reduced_scenario(tmp_path)
    out, summary = tmp_path / "run.h5", tmp_path / "run.json"
    code = main(["simulate", str(scenario), "--out", str(out), "--json", str(summary), "--cache-dir",
                 str(tmp_path / "cache"), "--contacts", "moving"])
    assert code == 0
    result = read_time_results(out)
    assert result.metadata["contacts"] == "moving" and result.metadata["spec"]["running"]["contacts"] == "moving"
    model = build_model(load_scenario(str(scenario), **{"running.contacts": "moving"}), cache_dir=tmp_path / "cache")
    assert simulate(model, 4e-4, 4e-5, progress=False).metadata["contacts"] == "moving"


def test_a_rail_defect_at_a_rail_position_meets_each_moving_wheel_there(beam_point):
    """A dipped joint placed by ``position_m`` 0.5 m ahead of wheelset 2 on the rail (1.9 m behind wheelset 1): its
    table is that of the profile coordinate s = position_m - `profile_origin_m` (``start_m``), and with moving
    contacts wheelset 2's input starts when it reaches the position (the first nonzero sample one step after
    (position - x_10) / V = 6 ms, where the dip begins at zero depth), while wheelset 1, past it, never sees it."""
    model = beam_point
    position = float(model.contact_positions_m[1]) + 0.5
    table = {"name": "joint", "type": "dipped_joint", "position_m": position, "length_m": 0.2, "depth_m": 1e-3}
    (joint, contacts), = load_defects([table], 0.46, rail_origin_m=profile_origin_m(model))
    assert joint.start_m == pytest.approx(position - float(model.contact_positions_m[-1]), abs=1e-12)
    run = simulate(model, 0.012, STEP, defects=[(joint, contacts)], progress=False, contacts="moving", friction=False)
    assert run.status == "completed"
    assert not np.any(run.irregularity[:, :2])
    arrival = (position - model.contact_positions_m[1]) / model.scenario.speed_m_s
    first = run.time_s[np.flatnonzero(run.irregularity[:, 2])[0]]
    assert 0 < first - arrival <= STEP * (1 + 1e-6)
    assert run.irregularity[:, 2].min() < -0.5e-3
    with pytest.raises(InputError, match=r"^defects\[0\] \(joint\)\.position_m: give either start_m"):
        load_defects([{**table, "start_m": 1.0}], 0.46)
    with pytest.raises(InputError, match=r"position_m: unknown key"):
        load_defects([{"name": "flat", "type": "wheel_flat", "wheelset": 1, "length_m": 0.05, "position_m": 1.0}], 0.46)
