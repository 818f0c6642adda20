"""Time-domain solver (Exudyn): statics, rest, an analytic oscillator, FFRF = modal body, loss of contact,
history committed once per step, and the steady harmonic response against the frequency solver."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp

from cvts_mbs.excitation import DippedJoint, DippedWeld, german_high_speed_spectrum
from cvts_mbs.exudyn_adapter import ModalBodySpec, RigidBodySpec, fem_interface_from_matrices, integrate_coupled
from cvts_mbs.model import analytic_wheel_load_N, build_model, load_scenario, static_equilibrium
from cvts_mbs.solvers.frequency import solve_frequency
from cvts_mbs.solvers.time_domain import CoupledForces, contact_inputs, simulate
from cvts_mbs.solvers.track import FOX_GOODWIN

STEP = 4e-5   # s: resolves the small model's 2.5 kHz modes with 10 steps per period
#: (integrator, engine) pairs: the default first, then the others; the monolithic engine is the reference.
ENGINE_CASES = [("rk4", "cosim"), ("generalized-alpha", "cosim"), ("rk4", "exudyn-monolithic"),
                ("generalized-alpha", "exudyn-monolithic")]


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    """Refined scenario with the beam rail on point pads, rail and wheelset modes to 2.5 kHz."""
    scenario = load_scenario("refined_300kmh", rail_model="beam", support="point")
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2500.0)
    scenario = dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2500.0)
    return build_model(scenario, cache_dir=tmp_path_factory.mktemp("cache"))


@pytest.mark.parametrize("integrator, engine", ENGINE_CASES)
def test_static_start_carries_the_weight_share(small_model, integrator, engine):
    """t = 0 is the static equilibrium: every wheel carries (M_c/8 + M_t/4 + M_w/2) g; the elastic
    track redistributes 1e-4 between the wheels of a bogie (as in the static solver's test)."""
    result = simulate(small_model, 2 * STEP, STEP, progress=False, integrator=integrator, engine=engine)
    np.testing.assert_allclose(result.force["wheel_rail"][0], analytic_wheel_load_N(small_model), rtol=1e-4)
    np.testing.assert_allclose(result.metadata["static_wheel_load_N"], result.force["wheel_rail"][0], rtol=1e-12)


@pytest.mark.parametrize("integrator, engine", ENGINE_CASES)
def test_smooth_track_stays_at_rest(small_model, integrator, engine):
    """No irregularity, friction on: every output within 1e-9 m of the static state over 0.1 s."""
    result = simulate(small_model, 0.1, STEP, progress=False, integrator=integrator, engine=engine)
    assert result.status == "completed" and result.steps == 2500
    for name, history in result.displacement.items():
        assert np.max(np.abs(history - history[0])) < 1e-9, name


def run_oscillator(step, spectral_radius=0.9, integrator="generalized-alpha", smooth=False):
    """One modal oscillator (50 Hz, undamped) driven by sin(2 pi 10 t) from rest (``smooth``: by
    1 - cos(2 pi 10 t), whose first derivative vanishes at the start), with a rigid body at its static state
    beside it; returns (t, error of q_modal, z_rigid, exact q_modal)."""
    omega, drive = 2 * np.pi * 50.0, 2 * np.pi * 10.0
    mass, stiffness = 1000.0, 1e6
    record = []

    def force(q, v, t):
        load = 1.0 - np.cos(drive * t) if smooth else np.sin(drive * t)
        return np.array([-stiffness * q[0] - 9.81 * mass, 0.0, 0.0, load])

    integrate_coupled([RigidBodySpec(mass, (10.0, 20.0, 30.0), (-9.81 * mass / stiffness, 0.0, 0.0))],
                      [ModalBodySpec(np.array([omega]), np.zeros(1), np.zeros(1))], force,
                      lambda q, v, a, t: record.append((t, q[3], q[0])) or True, step, int(round(0.5 / step)),
                      spectral_radius=spectral_radius, integrator=integrator,
                      newmark=FOX_GOODWIN if integrator == "newmark" else None)
    t, modal, rigid = np.array(record).T
    if smooth:
        exact = (1 / omega**2 - np.cos(drive * t) / (omega**2 - drive**2)
                 + (1 / (omega**2 - drive**2) - 1 / omega**2) * np.cos(omega * t))
    else:
        exact = (np.sin(drive * t) - drive / omega * np.sin(omega * t)) / (omega**2 - drive**2)
    return t, modal - exact, rigid + 9.81 * mass / stiffness, exact


def test_modal_oscillator_converges_to_its_analytic_response():
    """Generalized-alpha is second order: the error over 25 periods falls ~4x per halving of the step
    (ratio within 3-5 allows for the error's higher-order terms), and is < 1 % at h = 1e-4 s (period
    error ~ (omega h)^2 / 12 = 8e-5 per period, 25 periods); the rigid body at its static state stays there."""
    _, error_coarse, rigid, exact = run_oscillator(1e-4)
    _, error_fine, _, _ = run_oscillator(5e-5)
    scale = np.max(np.abs(exact))
    assert np.max(np.abs(error_coarse)) < 1e-2 * scale
    assert 3.0 < np.max(np.abs(error_coarse)) / np.max(np.abs(error_fine)) < 5.0
    assert np.max(np.abs(rigid)) < 1e-12


def test_rk4_oscillator_converges_at_fourth_order():
    """Exudyn's RK44: the error over 25 periods falls ~16x per halving of the step (12-20 allows for the
    higher-order terms) and is < 1e-3 of the response at h = 5e-4 s (measured 1.5e-4; generalized-alpha
    leaves 2.5e-3 at a fifth of that step)."""
    _, error_coarse, rigid, exact = run_oscillator(5e-4, integrator="rk4")
    _, error_fine, _, _ = run_oscillator(2.5e-4, integrator="rk4")
    scale = np.max(np.abs(exact))
    assert np.max(np.abs(error_coarse)) < 1e-3 * scale
    assert 12.0 < np.max(np.abs(error_coarse)) / np.max(np.abs(error_fine)) < 20.0
    assert np.max(np.abs(rigid)) < 1e-12


def test_newmark_fox_goodwin_oscillator_converges_at_fourth_order():
    """Newmark with beta = 1/12, gamma = 1/2 (Fox-Goodwin; on the undamped oscillator the displacements follow
    Numerov's recurrence): its period error and its steady-state acceleration symbol are of fourth order in
    omega h. The one-step start adds (beta - 1/6) h^3 q3(0) + (beta / 2 - 1/24) h^4 q4(0) to q_1 (q3, q4 the third
    and fourth derivatives), both zero for a start whose load has no slope (the smooth drive; the model's runs
    start from static equilibrium with a faded-in input): then the error over 25 periods falls ~16x per halving
    of the step (12-20 allows for the higher-order terms) and at h = 5e-4 s (omega h = 0.16) is < 1e-3 of the
    response, a tenth of the trapezoidal rule's (beta = 1/4). With the sine drive's slope at the start it is
    second order (measured ratio 4.0)."""
    _, error_coarse, rigid, exact = run_oscillator(5e-4, integrator="newmark", smooth=True)
    _, error_fine, _, _ = run_oscillator(2.5e-4, integrator="newmark", smooth=True)
    _, trapezoidal, _, _ = run_oscillator(5e-4, spectral_radius=1.0, smooth=True)
    scale = np.max(np.abs(exact))
    assert np.max(np.abs(error_coarse)) < min(1e-3 * scale, 0.1 * np.max(np.abs(trapezoidal)))
    assert 12.0 < np.max(np.abs(error_coarse)) / np.max(np.abs(error_fine)) < 20.0
    assert np.max(np.abs(rigid)) < 1e-12


def lattice_fem(n_nodes=6):
    """A small 3D spring-mass chain (3 DOFs per node, grounded at both ends) with its modes."""
    n = 3 * n_nodes
    mass = np.diag(np.repeat(np.linspace(1.0, 2.0, n_nodes), 3))
    stiffness = np.zeros((n, n))
    for i in range(n_nodes + 1):                 # springs between neighbours and to the ground at the ends
        for axis, k in enumerate((3e5, 1e5, 2e5)):
            a, b = 3 * (i - 1) + axis, 3 * i + axis
            if i > 0:
                stiffness[a, a] += k
            if i < n_nodes:
                stiffness[b, b] += k
            if 0 < i < n_nodes:
                stiffness[a, b] -= k
                stiffness[b, a] -= k
    omega2, modes = scipy.linalg.eigh(stiffness, mass)
    nodes = np.column_stack([np.arange(n_nodes) * 0.1, np.zeros(n_nodes), np.zeros(n_nodes)])
    fem = fem_interface_from_matrices(nodes, sp.csr_matrix(mass), sp.csr_matrix(stiffness))
    fem.modeBasis = {"matrix": modes, "type": "NormalModes"}
    return fem, np.sqrt(omega2), modes


def test_ffrf_body_equals_modal_body():
    """The same reduced body as ObjectFFRFreducedOrder (frame fixed) and as the linear modal body, driven
    through the same callback: identical modal histories (both integrate M = I, K = diag omega^2,
    D = beta K with the same scheme; the FFRF's frame terms vanish with the frame fixed)."""
    fem, omega, _ = lattice_fem()
    beta = 1e-4

    def run(use_ffrf):
        record = []
        body = ModalBodySpec(omega, beta * omega**2, np.zeros(omega.size), fem=fem if use_ffrf else None,
                             stiffness_damping_s=beta)
        drive = np.linspace(1.0, 2.0, omega.size)

        def force(q, v, t):
            return np.concatenate([[-9.81 * 100.0, 0.0, 0.0], drive * np.sin(2 * np.pi * 30 * t) - 50.0 * q[3:] ** 3])

        integrate_coupled([RigidBodySpec(100.0, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))], [body], force,
                          lambda q, v, a, t: record.append(q[3:].copy()) or True, 1e-4, 500)
        return np.array(record)

    modal, ffrf = run(False), run(True)
    assert np.max(np.abs(modal)) > 1e-6
    np.testing.assert_allclose(ffrf, modal, rtol=0, atol=1e-9 * np.max(np.abs(modal)))


@pytest.mark.parametrize("integrator, engine", ENGINE_CASES[:2])
def test_deep_dip_lifts_the_wheel(small_model, integrator, engine):
    """A 4 mm, 0.2 m dipped joint at 300 km/h unloads the wheels: contact is lost, the force is exactly 0
    while lifted, the run completes without NaN."""
    dip = DippedJoint(start_m=20.0, length_m=0.2, depth_m=4e-3)
    result = simulate(small_model, 0.03, STEP, defects=[(dip, tuple(range(8)))], friction=False, progress=False,
                      integrator=integrator, engine=engine)
    assert result.status == "completed"
    lost = result.contact_lost
    assert lost.any()
    assert np.all(result.force["wheel_rail"][lost] == 0.0)
    assert np.all(result.force["wheel_rail"][~lost] > 0.0)
    assert np.all(np.isfinite(result.force["wheel_rail"]))


def test_a_rail_defect_acts_only_at_the_wheels_on_its_rail(small_model):
    weld = DippedWeld(start_m=20.5, length_m=0.8, depth_m=5e-4)
    times = np.arange(0, 0.1, 1e-4)
    both = contact_inputs(small_model, times, defects=[(weld, tuple(range(8)))])
    right = contact_inputs(small_model, times, defects=[(weld, (0, 2, 4, 6))])
    assert np.min(both[:, 0]) < -4e-4                 # wheelset 1 passes the weld's bottom within 0.1 s
    assert np.array_equal(right[:, 0::2], both[:, 0::2]) and not np.any(right[:, 1::2])


def test_history_is_committed_once_per_accepted_step(small_model):
    """Trial evaluations leave the GL and Berg histories alone: many trial calls at other states before
    each commit give the same forces as one call per step."""
    state = static_equilibrium(small_model)
    times = np.arange(6) * STEP
    inputs = contact_inputs(small_model, times, profile=lambda s: 1e-4 * np.sin(2 * np.pi * s / 0.5), fade_in_s=0.0)
    plain = CoupledForces(small_model, state.q, STEP, inputs)
    tried = CoupledForces(small_model, state.q, STEP, inputs)
    rng = np.random.default_rng(1)
    q, v = state.q.copy(), np.zeros(small_model.n_q)
    for t in times[1:]:
        for _ in range(3):
            tried(q + 1e-5 * rng.standard_normal(q.size), v + 1e-3 * rng.standard_normal(q.size), t)
        reference = plain.element_forces(q, v, t, commit=True)
        committed = tried.element_forces(q, v, t, commit=True)
        for name in ("primary", "pads", "wheel_rail"):
            np.testing.assert_array_equal(committed[name], reference[name])
        q = q + 1e-6 * rng.standard_normal(q.size)


@pytest.mark.slow
@pytest.mark.parametrize("integrator, scheme, engine", [("rk4", "bdf2", "cosim"),
                                                        ("generalized-alpha", "gl", "exudyn-monolithic")])
def test_steady_harmonic_response_matches_the_frequency_solver(small_model, integrator, scheme, engine):
    """A small harmonic irregularity (0.2 um, 120 Hz at 300 km/h), friction off: the steady wheel-rail
    force phasor from the time domain equals the frequency solver's with the discrete symbol of the FD
    scheme at the same step. Left: the integrator's own error (generalized-alpha: (omega h)^2 / 12 ~ 2e-5 per
    period at 120 Hz, h = 2e-5 s; RK4: fourth order, far below) and the Hertz nonlinearity (amplitude /
    static ~ 4e-4): 5e-4 (measured 7e-5)."""
    f0, amplitude, step, duration = 120.0, 2e-7, 2e-5, 0.25
    wavenumber = 2 * np.pi * f0 / small_model.scenario.speed_m_s

    def profile(s):
        return amplitude * np.sin(wavenumber * s)

    result = simulate(small_model, duration, step, profile=profile, friction=False, progress=False,  # fades in
                      integrator=integrator, scheme=scheme, engine=engine)
    t = result.time_s
    steady = t > 0.15
    basis = np.column_stack([np.cos(2 * np.pi * f0 * t[steady]), np.sin(2 * np.pi * f0 * t[steady]),
                             np.ones(steady.sum())])
    force = result.force["wheel_rail"][steady]
    coefficients = np.linalg.lstsq(basis, force, rcond=None)[0]
    time_domain = coefficients[0] - 1j * coefficients[1]
    static_equilibrium(small_model)
    spectrum = german_high_speed_spectrum("vertical", "low", wavelength_band_m=(0.02, 200.0))
    frequency = solve_frequency(small_model, np.array([f0]), spectrum, friction=False, dt=step, scheme=scheme)
    # wheel j sees amplitude sin(omega t - k x_j + k s0): phasor -1j amplitude e^{i k s0} relative to wheel 1
    s0 = np.max(small_model.wheel_lags_m)
    expected = frequency.frf["wheel_rail_force"][0] * amplitude * (-1j) * np.exp(1j * wavenumber * s0)
    np.testing.assert_allclose(time_domain, expected, rtol=5e-4)


@pytest.mark.parametrize("integrator, engine", ENGINE_CASES)
def test_non_finite_input_stops_the_run_and_keeps_the_results(small_model, integrator, engine):
    """A NaN in the irregularity after 2 ms ends the run with a message; the steps before it are kept."""
    start = np.max(small_model.wheel_lags_m)
    speed = small_model.scenario.speed_m_s

    def broken(s):
        return np.where(s > start + 0.002 * speed, np.nan, 0.0)

    result = simulate(small_model, 0.01, STEP, profile=broken, fade_in_s=0.0, progress=False, integrator=integrator,
                      engine=engine)
    assert "non-finite" in result.status
    assert 0.0019 < result.time_s[-1] < 0.0021
    assert np.all(np.isfinite(result.force["wheel_rail"]))
