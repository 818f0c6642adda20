"""Scenario loading (field validation) and the static equilibrium of the coupled model."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from cvts_mbs import InputError
from cvts_mbs.config import MODELS_DIR
from cvts_mbs.model import analytic_wheel_load_N, build_model, load_scenario, rail_weight_per_pad_N, static_equilibrium

SCENARIO = MODELS_DIR / "scenarios" / "refined_300kmh.toml"


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def beam_model(cache):
    scenario = load_scenario("refined_300kmh", rail_model="beam", support="point")
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2000.0)
    scenario = dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2000.0)
    return build_model(scenario, cache_dir=cache)


def test_static_wheel_loads_are_the_weight_share(beam_model):
    """Symmetric car: every wheel carries (M_c/8 + M_t/4 + M_w/2) g. The elastic track redistributes
    a little between leading and trailing wheels of a bogie (pitch of the bogie on the rail), and the
    pinned rail ends take a small part of the load: 1e-4 relative."""
    state = static_equilibrium(beam_model)
    np.testing.assert_allclose(state.wheel_loads_N, analytic_wheel_load_N(beam_model), rtol=1e-4)
    vehicle = beam_model.scenario.vehicle
    np.testing.assert_allclose(state.forces["secondary"], vehicle.static_secondary_load_N(), rtol=1e-6)
    np.testing.assert_allclose(state.forces["primary"], vehicle.static_primary_load_N(), rtol=1e-4)
    # vertical balance of the track: the pads and the reactions of the pinned rail ends carry the
    # 8 wheel loads and the rails' weight; with wheels 2.4 m from the ends the ends hold the rail down
    # by ~3 % (the end effect that the track-accuracy work removes)
    rails = 2 * beam_model.scenario.track.n_pads * rail_weight_per_pad_N(beam_model.scenario)
    assert state.forces["pads"].sum() == pytest.approx(state.wheel_loads_N.sum() + rails, rel=5e-2)


def test_the_rails_weight_rests_on_the_pads(beam_model, cache, monkeypatch):
    """The rails' self-weight (CHN60, 60.64 kg/m x 30.24 m over 48 pads: 374.8 N a pad) adds exactly that to
    the static load of every pad away from the pinned rail ends (their share decays over a few pads) to
    the modal truncation: 0.26 % with this model's modes to 2 kHz (a load right at a support is carried by
    local deflection; 1e-4 with the scenario's 10 kHz), 5e-3 allowed. The wheel loads stay (1e-6)."""
    scenario = beam_model.scenario
    weight = rail_weight_per_pad_N(scenario)
    assert weight == pytest.approx(60.64 * 9.81 * 30.24 / 48, rel=1e-9)
    with_weight = static_equilibrium(beam_model)
    monkeypatch.setattr("cvts_mbs.model.rail_weight_per_pad_N", lambda scenario: 0.0)
    without = static_equilibrium(build_model(scenario, cache_dir=cache))
    owners = beam_model.groups["pads"].owners
    added = np.bincount(owners, with_weight.forces["pads"]) - np.bincount(owners, without.forces["pads"])
    inner = np.r_[8:scenario.track.n_pads - 8, scenario.track.n_pads + 8:2 * scenario.track.n_pads - 8]
    np.testing.assert_allclose(added[inner], weight, rtol=5e-3)
    np.testing.assert_allclose(with_weight.wheel_loads_N, without.wheel_loads_N, rtol=1e-6)


def test_hertz_approach_matches_closed_form(beam_model):
    """Modal approach = Hertz approach G P^(2/3) + the rail's residual flexibility c P (c > 0 here:
    the beam rail keeps modes to 2 kHz only)."""
    state = static_equilibrium(beam_model)
    hertz = beam_model.hertz
    approach = beam_model.groups["contacts"].rows @ state.q
    assert np.all(hertz.compliance > 0)
    loads = state.wheel_loads_N
    np.testing.assert_allclose(approach, hertz.G * loads ** (2 / 3) + hertz.compliance * loads, rtol=1e-9)


def write_variant(tmp_path, old, new):
    path = tmp_path / "variant.toml"
    text = SCENARIO.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, message", [
    ("speed_km_h = 300.0", "speed_km_h = -300.0", r"running\.speed_km_h: must be > 0"),
    ("wavelength_min_m = 0.02", "wavelength_min_m = 300.0", r"irregularity\.wavelength_min_m: must be smaller"),
    ('rail_model = "solid"', 'rail_model = "solide"', r"options\.rail_model: must be one of.*did you mean 'solid'"),
    ('name = "refined_300kmh"', 'name = "refined_300kmh"\nspeed = 3', r"speed: unknown key"),
    ('track = "slab_vossloh300"', 'track = "no_such_track"', r"tracks file: not found"),
])
def test_loader_rejects_bad_fields(tmp_path, old, new, message):
    with pytest.raises(InputError, match=message):
        load_scenario(write_variant(tmp_path, old, new))


def test_bad_alpha_in_element_file_is_named(tmp_path):
    element = (MODELS_DIR / "elements" / "railpad_vossloh300.toml").read_text().replace("alpha = 0.3", "alpha = 1.3")
    (tmp_path / "pad.toml").write_text(element)
    track = (MODELS_DIR / "tracks" / "slab_vossloh300.toml").read_text().replace(
        'pad_element = "railpad_vossloh300"', f'pad_element = "{tmp_path / "pad.toml"}"')
    (tmp_path / "track.toml").write_text(track)
    scenario = write_variant(tmp_path, 'track = "slab_vossloh300"', f'track = "{tmp_path / "track.toml"}"')
    with pytest.raises(InputError, match=r"fractional_zener\.alpha: must lie in \(0, 1\)"):
        load_scenario(scenario)


def test_cli_bad_scenario_is_one_line(tmp_path):
    bad = write_variant(tmp_path, "speed_km_h = 300.0", "speed_km_h = -1.0")
    proc = subprocess.run([sys.executable, "-m", "cvts_mbs.cli", "frequency", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "speed_km_h" in proc.stderr and "Traceback" not in proc.stderr


def test_the_static_state_is_kept_while_the_gravity_is_unchanged(beam_model):
    """A second call returns the same (read-only) state; another gravity gives a new solve."""
    first = static_equilibrium(beam_model)
    assert static_equilibrium(beam_model) is first and not first.q.flags.writeable
    original = beam_model.gravity
    try:
        beam_model.gravity = 2 * original
        doubled = static_equilibrium(beam_model)
        assert doubled is not first and np.all(doubled.wheel_loads_N > 1.9 * first.wheel_loads_N)
    finally:
        beam_model.gravity = original
    assert static_equilibrium(beam_model).wheel_loads_N == pytest.approx(first.wheel_loads_N, rel=1e-12)
