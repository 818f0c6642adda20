"""Ring (periodic) rails: a closed rail of N pad spacings that a vehicle can circle. Frequencies against
the pinned rail and the closed forms, orthonormality, the pad-coupling blocks, and the ring on pads
against the exact periodic track (Floquet) solution."""

import numpy as np
import pytest

from cvts_mbs import InputError
from cvts_mbs.modal.basis import rail_blocks
from cvts_mbs.modal.beam import beam_rail_basis, beam_rail_matrices
from cvts_mbs.modal.waveguide import dispersion, waveguide_modes, waveguide_rail_basis, waveguide_section_matrices
from cvts_mbs.track.dynamic_stiffness import PeriodicRail, TimoshenkoBeam, simply_supported_frequency_hz

N_PADS, SPACING = 8, 0.63
LENGTH = N_PADS * SPACING                   # 5.04 m ring
PADS = SPACING * np.arange(N_PADS)          # supports at n d, as PeriodicRail has them
RAIL_LOSS, PAD_STIFFNESS = 0.02, 1e8 * (1 + 0.2j)
FREQ = np.array([100.0, 300.0, 700.0, 1000.0, 1500.0, 2000.0])
POINTS = np.array([0.315, 0.0, 0.105, 0.1])  # midspan, on a pad, a node of both meshes, between nodes


def all_modes_ring(per_bay, **kwargs):
    size = SPACING / per_bay
    n_dof = beam_rail_matrices("chn60", LENGTH, "periodic", size, ["vertical"]).free_dofs.size
    return beam_rail_basis("chn60", LENGTH, "periodic", size, n_modes=n_dof, planes=["vertical"],
                           pad_positions_m=PADS, **kwargs)


def pad_rows(basis):
    return basis.shapes[np.concatenate([basis.node_sets[f"pad_{k}"] for k in range(N_PADS)]), 2]


def ring_receptance(basis, force_m, response_m):
    """Modal receptance of the ring on point pads (hysteretic rail loss: K -> K (1 + i eta), as the exact
    model's E, G), plus the residual flexibility at the driving point if the basis has one, m/N, (n_f, n_x)."""
    pads = pad_rows(basis)
    stiffness = np.diag(basis.omega_rad_s**2 * (1 + 1j * RAIL_LOSS)) + PAD_STIFFNESS * pads.T @ pads
    rows, force = basis.rows_at(response_m), basis.rows_at([force_m])[0]
    result = np.array([rows @ np.linalg.solve(stiffness - (2 * np.pi * f) ** 2 * np.eye(basis.n_modes), force)
                       for f in FREQ])
    if basis.metadata["rail_line"]["residual"]:
        result += np.where(np.isclose(response_m, force_m), basis.residual_at([force_m])[0], 0.0)
    return result


def exact_ring_receptance(force_m, response_m):
    """The ring on its pads, exact: the infinite periodic track's Floquet receptance summed over the ring's
    images (`PeriodicRail.ring_receptance`, to 1e-10 of the least-decaying wave)."""
    periodic = PeriodicRail(TimoshenkoBeam.from_rail("chn60", loss_factor=RAIL_LOSS), FREQ, SPACING, PAD_STIFFNESS)
    return periodic.ring_receptance(N_PADS, force_m, response_m)


# ------------------------------------------------------------------------------------------------
# beam ring


def test_beam_ring_frequencies_are_the_even_pinned_orders():
    """A ring of length L carries the harmonics k = 2 pi n / L, each twice (sine and cosine); the pinned
    rail of the same L carries k = m pi / L once. On the same uniform mesh both FE problems are
    diagonalised by discrete Fourier transforms, so ring harmonic n is pinned order 2n to round-off; the
    continuous simply supported span (closed form) agrees to the FE error, ~ (k h)^2 / 100 here."""
    size = SPACING / 24
    ring = beam_rail_basis("chn60", LENGTH, "periodic", size, f_max_hz=3000.0, planes=["vertical"])
    pinned = beam_rail_basis("chn60", LENGTH, "pinned", size, f_max_hz=3000.0, planes=["vertical"])
    assert ring.frequencies_hz[0] == 0.0 and ring.mode_classes[0] == "rigid_body"
    pairs = ring.frequencies_hz[1:].reshape(-1, 2)
    assert np.allclose(pairs[:, 0], pairs[:, 1], rtol=1e-9, atol=0)
    even = pinned.frequencies_hz[1::2][:len(pairs)]
    assert len(pairs) == len(pinned.frequencies_hz[1::2]) and np.allclose(pairs[:, 0], even, rtol=1e-9, atol=0)
    beam = TimoshenkoBeam.from_rail("chn60")
    closed = [simply_supported_frequency_hz(beam, LENGTH, 2 * n) for n in range(1, len(pairs) + 1)]
    assert np.allclose(pairs[:, 0], closed, rtol=2e-3, atol=0)
    assert np.allclose(ring.rows_at([0.2, 1.7]), ring.rows_at([0.2 + LENGTH, 1.7 - 3 * LENGTH]), atol=1e-12)


def test_beam_ring_modes_are_orthonormal_sines_and_cosines():
    size = SPACING / 12
    model = beam_rail_matrices("chn60", LENGTH, "periodic", size, ["vertical"])
    ring = beam_rail_basis("chn60", LENGTH, "periodic", size, f_max_hz=3000.0, planes=["vertical"])
    plane = model.dofs["vertical"]
    modes = np.zeros((model.stiffness.shape[0], ring.n_modes))
    modes[plane["displacement"]] = ring.shapes_at("running_surface")
    modes[plane["rotation"]] = ring.arrays["line_rotation_vertical"]
    assert np.allclose(modes.T @ model.mass @ modes, np.eye(ring.n_modes), atol=1e-10)
    assert np.allclose(modes.T @ model.stiffness @ modes, np.diag(ring.omega_rad_s**2),
                       atol=1e-9 * ring.omega_rad_s.max() ** 2)
    # each pair in phase with x = 0: the first w ~ sin(k x), the second w ~ cos(k x)
    x = model.node_x_m
    for j in range(1, ring.n_modes, 2):
        k = 2 * np.pi * ((j + 1) // 2) / LENGTH
        for w, harmonic in ((modes[plane["displacement"], j], np.sin(k * x)),
                            (modes[plane["displacement"], j + 1], np.cos(k * x))):
            fitted = (w @ harmonic) / (harmonic @ harmonic) * harmonic
            assert np.abs(w - fitted).max() < 1e-10 * np.abs(w).max()


def test_beam_ring_pad_coupling_splits_into_small_blocks():
    """N pads every L / N: harmonic n couples only to n' = +-n mod N, and the sine and cosine families of a
    class separately (pads symmetric about x = 0): blocks of at most ~ 2 f_max-harmonics per class."""
    ring = beam_rail_basis("chn60", LENGTH, "periodic", SPACING / 24, f_max_hz=5000.0, planes=["vertical"],
                           pad_positions_m=PADS + SPACING / 2, pad_residual=True)
    pads = pad_rows(ring)
    blocks = rail_blocks(pads.T @ pads)
    assert sum(map(len, blocks)) == ring.n_modes
    assert len(blocks) >= N_PADS and max(map(len, blocks)) <= 6


def test_beam_ring_on_pads_converges_to_the_exact_periodic_track():
    """All FE modes (no truncation): the only error is the FE discretisation, O(h^2): halving the element
    size divides it by 4 at the nodes (fitted rate 2 within 0.1), and at 24 elements per bay it stays
    below 3.5 % to 2 kHz (0.3 % to 700 Hz), between nodes too (there the driving point includes the
    clamped-element field of `residual_at`, and the rate is not clean: the point's place in its element
    changes with the mesh)."""
    errors = []
    for per_bay in (12, 24):
        ring = all_modes_ring(per_bay, residual_positions_m=[0.315])
        modal = np.stack([ring_receptance(ring, x, [x])[:, 0] for x in POINTS], axis=1)
        exact = np.stack([exact_ring_receptance(x, [x])[:, 0] for x in POINTS], axis=1)
        errors.append(np.abs(modal / exact - 1))
    rate = np.log2(errors[0] / errors[1])
    assert np.all(np.abs(rate[:, :3] - 2) < 0.1)
    assert errors[1].max() < 0.035 and errors[1][FREQ <= 700].max() < 3e-3
    transfer = ring_receptance(ring, 0.315, [1.1025, 2.52])
    assert np.abs(transfer / exact_ring_receptance(0.315, [1.1025, 2.52]) - 1).max() < 0.05


def test_truncated_beam_ring_with_residuals_matches_all_modes():
    """Modes to 10 kHz with the pad residual vectors and the contact residual against all FE modes of the
    same mesh: truncation error alone, below 0.6 % to 2 kHz at a pad, midspan and between nodes (modes
    to 5 kHz: 2.5 %)."""
    full = all_modes_ring(24, residual_positions_m=[0.315])
    truncated = beam_rail_basis("chn60", LENGTH, "periodic", SPACING / 24, f_max_hz=10000.0, planes=["vertical"],
                                pad_positions_m=PADS, pad_residual=True, residual_positions_m=[0.315])
    assert truncated.n_modes < full.n_modes / 4
    for x in POINTS:
        ratio = ring_receptance(truncated, x, [x]) / ring_receptance(full, x, [x])
        assert np.abs(ratio - 1).max() < 6e-3


def test_ring_receptance_is_the_image_sum_and_needs_loss():
    periodic = PeriodicRail(TimoshenkoBeam.from_rail("chn60", loss_factor=RAIL_LOSS), FREQ, SPACING, PAD_STIFFNESS)
    by_hand = sum(periodic.receptance(0.315, [1.0 - m * LENGTH]) for m in range(-200, 201))
    assert np.allclose(periodic.ring_receptance(N_PADS, 0.315, [1.0]), by_hand, rtol=1e-9, atol=0)
    lossless = PeriodicRail(TimoshenkoBeam.from_rail("chn60"), [500.0], SPACING, 1e8)
    with pytest.raises(InputError, match="a ring needs loss"):
        lossless.ring_receptance(N_PADS, 0.0, [0.0])


def test_ring_input_errors():
    with pytest.raises(InputError, match="ends: must be one of"):
        beam_rail_basis("chn60", LENGTH, "ring", 0.1, n_modes=4)
    with pytest.raises(InputError, match="pad_positions_m"):
        beam_rail_basis("chn60", LENGTH, "periodic", 0.1, n_modes=4, pad_positions_m=[LENGTH + 0.1])


# ------------------------------------------------------------------------------------------------
# waveguide ring


@pytest.fixture(scope="module")
def section():
    return waveguide_section_matrices("chn60", 0.02, half=True)


@pytest.fixture(scope="module")
def waveguide_ring(section):
    return waveguide_modes(section, LENGTH, 3000.0, ends="periodic")


def test_waveguide_ring_orders_are_the_dispersion_and_the_even_pinned_orders(section, waveguide_ring):
    """Ring order n: the free waves of the infinite rail at k = 2 pi n / L (`dispersion`, the same section
    problem), twice (phases 0 and pi / 2); the pinned rail of the same L has them at its order 2 n."""
    pinned = waveguide_modes(section, LENGTH, 3000.0)
    ring = waveguide_ring
    for n in range(1, ring.orders.max() + 1):
        sine = np.sort(ring.frequencies_hz[(ring.orders == n) & (ring.phases_rad == 0.0)])
        cosine = np.sort(ring.frequencies_hz[(ring.orders == n) & np.isclose(ring.phases_rad, np.pi / 2)])
        assert np.array_equal(sine, cosine)
        assert np.allclose(sine, np.sort(pinned.frequencies_hz[pinned.orders == 2 * n]), rtol=1e-10, atol=0)
        waves = dispersion(section, [2 * np.pi * n / LENGTH], n_branches=sine.size)[0]
        assert np.allclose(sine, waves, rtol=1e-8, atol=0)
    assert sum(ring.orders == 0) > 0 and ring.frequencies_hz[0] == 0.0 and ring.mode_classes[0] == "rigid_body"


def test_waveguide_ring_modes_are_mass_orthonormal_over_the_ring(section, waveguide_ring):
    """3D mass Gram over the ring by the trapezoid rule in x (exact for the trigonometric products up to
    twice the highest k): the identity; the rigid vertical translation is 1 / sqrt(m L) everywhere."""
    ring = waveguide_ring
    n_x = 4 * ring.orders.max() + 4
    x = np.arange(n_x) * LENGTH / n_x
    factors = ring.axial_factors(x)                                        # (n_x, 2, n_modes)
    fields = np.repeat(ring.section_shapes[None], n_x, axis=0)
    fields[:, :, 0] *= factors[:, None, 0]
    fields[:, :, 1:] *= factors[:, None, 1:, :]
    flat = fields.reshape(n_x, -1, ring.n_modes)
    gram = sum(flat[i].T @ (section.mass @ flat[i]) for i in range(n_x)) * (LENGTH / n_x) * 2   # half section
    assert np.allclose(gram, np.eye(ring.n_modes), atol=1e-10)
    mass_per_length = section.metadata["area_m2"] * section.density_kg_m3
    translation = ring.shapes_at(np.linspace(-1.0, 7.0, 5), "railhead")[:, 2, 0]
    assert np.allclose(translation, 1 / np.sqrt(mass_per_length * LENGTH), rtol=1e-10)


def test_waveguide_ring_basis_blocks_rows_and_uniform_residual(section):
    """Surface pads every d (one straddling x = 0): G in small blocks; rows periodic in x; the residual
    flexibility is the same everywhere (translation invariance of the ring, sin^2 + cos^2 = 1), and its
    orders n >= 1 are the pinned rail's even orders 2n."""
    near_field_hz = 8000.0
    basis = waveguide_rail_basis(section, length_m=LENGTH, f_max_hz=4000.0, ends="periodic", pad_positions_m=PADS,
                                 residual_positions_m=[0.0, 0.315], residual_near_field_hz=near_field_hz)
    pads = basis.shapes[np.concatenate([basis.node_sets[f"pad_{k}"] for k in range(N_PADS)]), 2]
    blocks = rail_blocks(pads.T @ pads)
    assert len(blocks) >= N_PADS and max(map(len, blocks)) <= 4
    assert np.allclose(basis.rows_at([0.2, 1.7]), basis.rows_at([0.2 + LENGTH, 1.7 - 3 * LENGTH]), atol=1e-12)
    residual = basis.residual_at([0.0, 0.1, 0.315, 3.3, 11.0])
    assert np.allclose(residual, residual[0], rtol=1e-12) and residual[0] > 0
    ring = waveguide_modes(section, LENGTH, 4000.0, ends="periodic", max_order=basis.metadata["max_order"])
    pinned = waveguide_modes(section, LENGTH, 4000.0, max_order=2 * basis.metadata["max_order"])
    ring_terms = ring.structural_residual_by_order(basis.metadata["max_order"], near_field_hz)
    pinned_terms = pinned.structural_residual_by_order(2 * basis.metadata["max_order"], near_field_hz)
    assert np.allclose(ring_terms[1:], pinned_terms[1::2], rtol=1e-8, atol=0)
    assert np.isclose(residual[0], ring_terms.sum(), rtol=1e-12)          # t_0 + sum_n t_n (sin^2 + cos^2)
    with pytest.raises(InputError, match="residual_near_field: 'include' needs ends 'pinned'"):
        ring.residual_flexibility([0.5], near_field="include")


# ------------------------------------------------------------------------------------------------
# the ring as a scenario option: track.rail_ends = "periodic"

STEP = 4e-5                  # s: resolves the small models' 2.5 kHz modes (as tests/test_moving_contacts.py)
#: Max |ring / infinite - 1| of the mid-span driving-point receptance, 10-5000 Hz, of the rings of 96 and 48 bays
#: on the scenario's pads (validation/REPORT.md section 9, `validation/wave_arrival.py`).
RING_END_EFFECT = {96: 0.0113, 48: 0.155}


def ring_scenario(n_pads, rail_ends, **overrides):
    """The refined scenario on a beam rail on point pads of ``n_pads`` bays, rail and wheelset modes to 2.5 kHz."""
    import dataclasses

    from cvts_mbs.model import load_scenario

    scenario = load_scenario("refined_300kmh", rail_model="beam", support="point",
                             **{"track.n_pads": n_pads, "track.rail_ends": rail_ends}, **overrides)
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2500.0, rail_modes_f_max_hz=2500.0)
    return dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2500.0)


@pytest.mark.slow
def test_moving_contacts_on_a_ring_rail_equal_the_long_pinned_rail(tmp_path):
    """Moving contacts at 300 km/h under the German spectrum, 0.03 s: a ring of 96 bays (60.5 m) against a pinned
    rail of 144 bays (90.7 m, its end dampers), beam rail on point pads, the same profile. The pinned rail is the
    infinite track over the run: its ends are >= 35.2 m from the wheels, so a reflection needs >= 70.4 - V T =
    67.9 m of travel, 31.5 ms at the bending waves' highest group velocity (2156 m/s, REPORT section 9). On the
    ring the waves come round (40.1 m from wheelset 1 to wheelset 4 behind it: 18.6 ms), so the runs differ by
    the ring's end effect: its receptance is off the infinite track's by at most 1.13 % (96 bays), and with
    F = -r / (alpha_wheel + alpha_contact + alpha_rail) the force by at most about as much, which by Parseval
    bounds the rms of the force difference relative to the rms of the dynamic force (measured 0.14 %; the
    floor of the two bases' different modes, a 192-bay ring, 0.05 %). The ring of 48 bays (15 % off) fails
    the same bound (measured 1.8 %). The ring has no end dampers, and its wheels' path is not bounded."""
    from cvts_mbs.model import build_model
    from cvts_mbs.simulation import random_profile
    from cvts_mbs.solvers.moving import MovingContacts
    from cvts_mbs.solvers.time_domain import simulate

    duration = 0.03
    models = {name: build_model(ring_scenario(n, ends), cache_dir=tmp_path)
              for name, n, ends in (("pinned", 144, "pinned"), ("ring_96", 96, "periodic"), ("ring_48", 48, "periodic"))}
    assert models["pinned"].groups["end_dampers"].n_elements > 0
    assert models["ring_96"].groups["end_dampers"].n_elements == models["ring_48"].groups["end_dampers"].n_elements == 0
    ring = MovingContacts(models["ring_48"], 10.0, STEP)          # 833 m: 27 laps of the 30 m ring
    assert np.allclose(ring.rail_positions_m(10.0), np.mod(ring.positions_m(10.0), 48 * 0.63))
    profile = random_profile(models["pinned"], duration, seed=1)
    forces = {name: simulate(model, duration, STEP, profile=profile, progress=False, friction=False,
                             contacts="moving").force["wheel_rail"] for name, model in models.items()}
    reference = forces["pinned"]
    dynamic = np.sqrt(np.mean((reference - reference[0]) ** 2))
    assert dynamic > 1e3
    differences = {name: np.sqrt(np.mean((forces[name] - reference) ** 2)) / dynamic for name in ("ring_96", "ring_48")}
    assert differences["ring_96"] < RING_END_EFFECT[96]
    assert differences["ring_48"] > RING_END_EFFECT[96]


def test_moving_contacts_circle_the_ring_past_its_end(tmp_path):
    """The 48-bay ring (30.2 m): 0.08 s at 300 km/h (6.7 m) takes wheelset 1 past x = L after 59 ms, which the
    pinned rail of the same length refuses (its end zone); the run completes, and the force stays smooth across
    the wrap (its step changes there below the largest after the start's transient)."""
    from cvts_mbs.model import build_model
    from cvts_mbs.solvers.time_domain import simulate

    ring = build_model(ring_scenario(48, "periodic"), cache_dir=tmp_path)
    pinned = build_model(ring_scenario(48, "pinned"), cache_dir=tmp_path)
    with pytest.raises(InputError, match=r"^duration_s: moving contacts travel 6\.667 m in 0\.08 s"):
        simulate(pinned, 0.08, STEP, progress=False, contacts="moving")
    run = simulate(ring, 0.08, STEP, progress=False, friction=False, contacts="moving")
    assert run.status == "completed"
    wrap = (ring.scenario.track.rail_length_m - ring.contact_positions_m[0]) / ring.scenario.speed_m_s
    assert 0.03 < wrap < 0.08
    change = np.abs(np.diff(run.force["wheel_rail"][:, 0]))
    at_wrap = change[np.abs(run.time_s[1:] - wrap) < 3 * STEP]
    assert at_wrap.size and at_wrap.max() < change[run.time_s[1:] > 0.03].max()


def test_the_solid_rail_closes_into_a_ring_by_the_key(tmp_path):
    """``track.rail_ends = "periodic"`` with the solid rail: the waveguide ring (`waveguide_rail_basis` with ends
    "periodic"), no end dampers, the contacts' residual flexibility the same everywhere on it (translation
    invariance: sin^2 + cos^2 = 1) and the model's contact compliance; moving contacts run on it."""
    import dataclasses

    from cvts_mbs.model import build_model, load_scenario
    from cvts_mbs.solvers.time_domain import simulate

    scenario = load_scenario("refined_300kmh", **{"track.rail_ends": "periodic"})
    track = dataclasses.replace(scenario.track, rail_modes_f_max_hz=2500.0)
    model = build_model(dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2500.0), cache_dir=tmp_path)
    assert model.rail.metadata["model"] == "waveguide" and model.rail.metadata["rail_line"]["ends"] == "periodic"
    assert model.groups["end_dampers"].n_elements == 0
    residual = model.rail.residual_at(np.linspace(0.0, 2 * track.rail_length_m, 7))
    assert residual[0] > 0 and np.allclose(residual, residual[0], rtol=1e-12)
    assert np.allclose(model.groups["contacts"].element.compliance, residual[0], rtol=1e-9)
    assert simulate(model, 2e-3, STEP, progress=False, contacts="moving").status == "completed"


def test_the_ring_rail_key_gives_one_line_errors():
    """``track.rail_ends``: one of pinned, periodic; a ring for the solid and beam rails only (fe3d: pinned)."""
    from cvts_mbs.spec import load_spec

    with pytest.raises(InputError, match=r"^track\.rail_ends: must be one of pinned, periodic; got 'ring'"):
        load_spec("refined_300kmh", **{"track.rail_ends": "ring"})
    with pytest.raises(InputError, match=r"^track\.rail_ends: 'periodic' needs options\.rail_model = 'solid' or "
                                         r"'beam' \(a ring rail\), got 'fe3d'$"):
        load_spec("refined_300kmh", rail_model="fe3d", **{"track.rail_ends": "periodic"})
