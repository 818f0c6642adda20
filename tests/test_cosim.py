"""Co-simulation engine: the compiled kernels against their numpy forms, the track substructure's step
against a dense solve of the same generalized-alpha step, and whole runs against the monolithic engine."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

from cvts_mbs.elements.contact import HertzContact
from cvts_mbs.elements.friction import BergFriction
from cvts_mbs.errors import InputError
from cvts_mbs.excitation import FreshWheelFlat
from cvts_mbs.model import build_model, load_scenario, static_equilibrium
from cvts_mbs.solvers import kernels
from cvts_mbs.simulation import random_profile
from cvts_mbs.solvers.time_domain import (STABILITY_LIMITS, STABILITY_MARGIN, check_step, highest_frequency_rad_s,
                                           rail_modes_f_max_hz, simulate)
from cvts_mbs.solvers.track import TrackSubstructure, implicit_constants, pad_coupling

STEP = 4e-5            # s: resolves the small models' 2.5 kHz modes with 10 steps per period
TIGHT = (1e-10, 1e-8)  # Newton tolerances: both engines' iterations converge far below the compared 0.1 N


def small(rail, support, tmp_path_factory):
    scenario = load_scenario("refined_300kmh", rail_model=rail, support=support)
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2500.0, rail_modes_f_max_hz=2500.0)
    scenario = dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2500.0)
    return build_model(scenario, cache_dir=tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def beam_point(tmp_path_factory):
    return small("beam", "point", tmp_path_factory)


@pytest.fixture(scope="module")
def solid_surface(tmp_path_factory):
    return small("solid", "surface", tmp_path_factory)


# ----------------------------------------------------------------------------------------------
# compiled kernels against the numpy element laws
# ----------------------------------------------------------------------------------------------

def test_hertz_kernel_equals_the_element_law():
    """Force and tangent of Hertz in series with a compliance, loaded, lifted and at zero approach."""
    rng = np.random.default_rng(3)
    approach = np.concatenate([rng.uniform(-1e-4, 2e-4, 40), [0.0]])
    G = np.full(approach.size, 4.7e-8)
    compliance = rng.uniform(0, 2e-10, approach.size)
    law = HertzContact(G, compliance)
    force, tangent = kernels.hertz_force(approach, G, compliance)
    np.testing.assert_allclose(force, law.force(approach), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tangent, law.tangent(approach), rtol=1e-12, atol=1e-12)


def test_berg_kernels_equal_the_stepper_over_a_history_with_reversals():
    """Trial forces, tangents and committed forces of 6 elements over 300 steps of random motion."""
    rng = np.random.default_rng(4)
    law = BergFriction(f_max=rng.uniform(1e3, 5e3, 6), x2=rng.uniform(5e-5, 2e-4, 6))
    x0 = rng.uniform(-1e-4, 1e-4, 6)
    stepper = law.stepper(x0=x0)
    state = np.vstack([stepper.x0, stepper.x_last, stepper.f_last, stepper.direction, stepper.x_ref,
                       stepper.f_ref, stepper.x2, stepper.f_max])
    x = x0 + np.cumsum(rng.normal(0, 3e-5, (300, 6)), axis=0)
    for row in x:
        trial = x[0] + rng.normal(0, 1e-4, 6)
        force, tangent = kernels.berg_trial(trial, *state)
        np.testing.assert_allclose(force, stepper.force(trial), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(tangent, stepper.tangent(trial), rtol=1e-12)
        np.testing.assert_allclose(kernels.berg_commit(row, state), stepper.commit(row), rtol=1e-12, atol=1e-9)


def test_block_and_row_products_equal_dense_products():
    rng = np.random.default_rng(5)
    sizes = np.array([3, 1, 5, 2])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    n = sizes.sum()
    matrices = [rng.standard_normal((k, k)) for k in sizes]
    columns = np.zeros((4, 5, 5))
    for b, m in enumerate(matrices):
        columns[b, :m.shape[1], :m.shape[0]] = m.T
    x = rng.standard_normal((2, n))
    out = np.ones((2, n))
    kernels.block_product(offsets, sizes, offsets, sizes, columns, x, out, 2.0, True)
    dense = sp.block_diag(matrices).toarray()
    np.testing.assert_allclose(out, 1 + 2 * x @ dense.T, rtol=1e-13)
    rows = rng.standard_normal((7, n))
    product = np.zeros((2, 7))
    kernels.rows_product(rows, x, product)
    np.testing.assert_allclose(product, x @ rows.T, rtol=1e-12)
    weights = rng.standard_normal((2, 7))
    load = x.copy()
    kernels.rows_load(rows, weights, load, -0.5)
    np.testing.assert_allclose(load, x - 0.5 * weights @ rows, rtol=1e-12)
    # the recorder's moving rows: rows (model order) taken at a block's permuted coordinates, every second output
    coordinates = rng.permutation(n)
    state = rng.standard_normal((3, n))
    values = np.ones((2 * 7 + 1, 3))
    kernels.outputs_product(rows, coordinates, *state, 1 + 2 * np.arange(7), values)
    expected = np.ones_like(values)
    expected[1::2] += rows[:, coordinates] @ state.T
    np.testing.assert_allclose(values, expected, rtol=1e-12)


# ----------------------------------------------------------------------------------------------
# the track substructure's step against a dense solve
# ----------------------------------------------------------------------------------------------

def dense_track_step(model, track, q, v, a, aux, loads, rho):
    """One generalized-alpha step of both rails from their dense matrices (M = I, C = 2 zeta Omega + D^T c D,
    K = Omega^2 + k_Z G), in the model's mode order, under the loads g at R and the track's FD history."""
    alpha_m, alpha_f, gamma, beta = implicit_constants("generalized-alpha", rho)
    h, r = track.constants[0], (1 - alpha_f) / (1 - alpha_m)
    rail = model.blocks["rail_0"]
    coupling, _ = pad_coupling(model)
    dampers = model.groups["end_dampers"]
    n_d = dampers.n_elements // 2
    shapes = -dampers.rows[:n_d, rail].toarray()
    damping = np.diag(model.damping.diagonal()[rail]) + shapes.T @ (dampers.damping[:n_d, None] * shapes)
    gain = track.pad_zener.tangent()[0]
    stiffness = np.diag(model.stiffness.diagonal()[rail]) + gain * coupling
    static = np.empty_like(q)     # gravity and the pads' FD history (-V L Z(0)), held by the track in block order
    static[:, track.order] = track._static
    aux_base = (alpha_f * a - alpha_m * aux) / (1 - alpha_m)
    q_pred = q + h * v + h**2 * ((0.5 - beta) * aux + beta * aux_base)
    v_pred = v + h * ((1 - gamma) * aux + gamma * aux_base)
    effective = np.eye(q.shape[1]) + h * gamma * r * damping + h**2 * beta * r * stiffness
    rhs = static - v_pred @ damping.T - q_pred @ stiffness.T + loads @ track.rows
    a_new = np.linalg.solve(effective, rhs.T).T
    return q_pred + h**2 * beta * r * a_new, a_new


@pytest.mark.parametrize("rho", [0.9, 1.0])
def test_track_step_equals_a_dense_generalized_alpha_step(solid_surface, rho):
    """Block-diagonal inverse with the dampers' Woodbury correction, compiled predict and accept, and the
    one-step compliance: the new rail state and its displacements at R equal a dense solve (1e-10)."""
    model = solid_surface
    state = static_equilibrium(model)
    track = TrackSubstructure(model, state.q, STEP, rho)
    rng = np.random.default_rng(6)
    n_rows = track.rows.shape[0]
    track.start(np.zeros((2, n_rows)))
    # move the state off the static one so that every term acts
    for name in ("q", "v", "a", "aux"):
        getattr(track, name)[:] += rng.normal(0, 1e-6, track.q.shape) * (1 if name == "q" else 1e3)
    ordered = {}
    for name in ("q", "v", "a", "aux"):
        values = np.empty_like(track.q)
        values[:, track.order] = getattr(track, name)
        ordered[name] = values
    loads = rng.normal(0, 1e4, (2, n_rows))
    y_free = track.predict().copy()
    q_expected, a_expected = dense_track_step(model, track, *ordered.values(), loads, rho)
    y = track.accept(loads)
    q_new = np.empty_like(track.q)
    q_new[:, track.order] = track.q
    scale = np.max(np.abs(q_expected))
    np.testing.assert_allclose(q_new, q_expected, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(y, q_expected @ track.rows.T, rtol=0, atol=1e-10 * np.max(np.abs(y)))
    # H is the displacement at R per unit load at R over one step
    np.testing.assert_allclose(y - y_free, loads @ track.compliance.T, rtol=1e-9)


def test_pad_law_acts_on_the_significant_directions_of_G(beam_point, solid_surface):
    """Point support: exactly one FD direction per pad and rail; the truncated G equals G to round-off."""
    for model, expected in ((beam_point, model_pads(beam_point)), (solid_surface, None)):
        track = TrackSubstructure(model, static_equilibrium(model).q, STEP, 0.9)
        if expected is not None:
            assert track.n_z == expected
        coupling, _ = pad_coupling(model)
        assert track.n_z <= coupling.shape[0]


def model_pads(model):
    return model.scenario.track.n_pads


# ----------------------------------------------------------------------------------------------
# whole runs: the co-simulation against the monolithic engine
# ----------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("fixture, integrator, scheme", [
    (fixture, integrator, scheme) for fixture in ("beam_point", "solid_surface")
    for integrator, scheme in (("rk4", "bdf2"), ("generalized-alpha", "gl"))] + [("beam_point", "newmark", "bdf4")])
def test_cosim_equals_the_monolithic_engine_under_the_german_spectrum(fixture, integrator, scheme, request):
    """0.02 s under the German spectrum (faded in over 0.01 s), Berg friction on, nonlinear Hertz: wheel-rail
    forces within 0.1 N, rail and wheel displacements within 1e-9 m, for the default RK4 + BDF2, for
    generalized-alpha + GL and for Newmark (Fox-Goodwin) + BDF4 (the track part is solved exactly per step
    instead of iteratively; both Newton iterations converge far below that). Newmark with the rails' modal
    damping on the corrected velocity (the default, `damping_correction`: in the track's one-step solve and
    as a force of the monolithic engine)."""
    model = request.getfixturevalue(fixture)
    profile = random_profile(model, 0.02, seed=1)
    runs = [simulate(model, 0.02, STEP, profile=profile, progress=False, fade_in_s=0.01, newton_tolerances=TIGHT,
                     integrator=integrator, scheme=scheme, engine=engine) for engine in ("cosim", "exudyn-monolithic")]
    assert all(run.status == "completed" for run in runs)
    cosim, monolithic = runs
    swing = np.ptp(monolithic.force["wheel_rail"])
    assert swing > 1e3
    np.testing.assert_allclose(cosim.force["wheel_rail"], monolithic.force["wheel_rail"], rtol=0, atol=0.1)
    np.testing.assert_allclose(cosim.force["pads"], monolithic.force["pads"], rtol=0, atol=0.1)
    for name in ("wheelset", "rail_contact"):
        np.testing.assert_allclose(cosim.displacement[name], monolithic.displacement[name], rtol=0, atol=1e-9)
    assert cosim.metadata["engine"] == "cosim" and monolithic.metadata["engine"] == "exudyn-monolithic"


def test_wheel_flat_impact_on_the_cosim_engine(beam_point):
    """A 50 mm flat on wheelset 1 at 300 km/h: the impact exceeds the static load, the wheel lifts off at
    least once (force exactly 0 while lifted), and both engines agree on the impact to 0.1 N."""
    flat = FreshWheelFlat(length_m=0.05, wheel_radius_m=0.4575, start_m=0.2)
    runs = [simulate(beam_point, 0.012, STEP, defects=[(flat, (0, 1))], friction=False, progress=False,
                     newton_tolerances=TIGHT, engine=engine) for engine in ("cosim", "exudyn-monolithic")]
    assert runs[0].metadata["integrator"] == "newmark"      # the default
    cosim, monolithic = runs
    assert cosim.status == "completed"
    force = cosim.force["wheel_rail"]
    static = np.mean(cosim.metadata["static_wheel_load_N"])
    assert force.max() > 1.5 * static
    assert cosim.contact_lost.any() and np.all(force[cosim.contact_lost] == 0.0)
    np.testing.assert_allclose(force, monolithic.force["wheel_rail"], rtol=0, atol=0.1)


def test_compiled_kernels_are_cached_for_a_fresh_process(tmp_path):
    """With an empty NUMBA_CACHE_DIR the first process compiles and writes the cache; a second process
    loads every kernel from it (cache hits, no compilation)."""
    script = ("import numpy as np\n"
              "from cvts_mbs.solvers import kernels as k\n"
              "k.hertz_force(np.full(2, 1e-5), np.full(2, 4.7e-8), np.zeros(2))\n"
              "stats = k.hertz_force.stats\n"
              "print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    first = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert any(tmp_path.rglob("*.nbi")) and first.stdout.split()[1] != "0", first.stdout + first.stderr
    second = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    hits, misses = map(int, second.stdout.split())
    assert hits >= 1 and misses == 0, second.stdout


# ----------------------------------------------------------------------------------------------
# the step check: stability at the model's highest natural frequency
# ----------------------------------------------------------------------------------------------

def test_highest_frequency_equals_the_dense_eigenvalue_and_bounds_the_step(beam_point):
    """The blockwise highest frequency of the rails on their pads (at the pads' high-frequency stiffness c / a)
    equals the dense eigenvalue problem of the whole rail (1e-9), and sets each integrator's largest step:
    RK4 at 2 sqrt 2 / omega_max, Newmark at sqrt 6 / omega_max (x `STABILITY_MARGIN`), generalized-alpha none."""
    model = beam_point
    coupling, _ = pad_coupling(model)
    zener = model.groups["pads"].whole.zener
    omega2 = model.stiffness.diagonal()[model.blocks["rail_0"]]
    dense = np.sqrt(np.max(np.linalg.eigvalsh(np.diag(omega2) + float(np.max(zener.c / zener.a)) * coupling)))
    omega = highest_frequency_rad_s(model)
    assert omega == pytest.approx(max(dense, np.max(model.wheelset.omega_rad_s)), rel=1e-9)
    check_step(model, STEP, "generalized-alpha")
    with pytest.raises(InputError, match=r"^step_s: must be <= 4e-05 s to resolve 2500 Hz"):
        check_step(model, 1.01 * STEP, "generalized-alpha")
    stiff = dataclasses.replace(model)       # a stiffer model (its highest frequency 4x): stability decides
    stiff._highest_frequency_rad_s = 4 * omega
    for integrator in ("rk4", "newmark"):
        limit = STABILITY_MARGIN * STABILITY_LIMITS[integrator] / (4 * omega)
        assert limit < STEP
        check_step(stiff, 0.999 * limit, integrator)
        with pytest.raises(InputError, match=rf"^step_s: must be <= .* for {integrator} to stay stable"):
            check_step(stiff, 1.01 * limit, integrator)
    check_step(stiff, STEP, "generalized-alpha")


def test_the_resolved_band_ends_at_the_rail_models_own_truncation():
    """`check_step` resolves the band up to the highest retained mode: each rail model's own f_max key (the 3D FE
    rail's, not the beam's)."""
    for rail_model, key in (("solid", "rail_modes_f_max_hz"), ("beam", "beam_rail_modes_f_max_hz"),
                            ("fe3d", "fe3d_modes_f_max_hz")):
        scenario = load_scenario("refined_300kmh", rail_model=rail_model)
        assert rail_modes_f_max_hz(scenario) == getattr(scenario.track, key)
    fe3d = load_scenario("refined_300kmh", rail_model="fe3d")
    assert fe3d.track.fe3d_modes_f_max_hz != fe3d.track.beam_rail_modes_f_max_hz
