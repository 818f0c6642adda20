"""`cvts_mbs.Simulation`: the pipeline through one entry point gives the same numbers as assembling it by hand."""

import json

import h5py
import numpy as np
import pytest

import cvts_mbs
from cvts_mbs.errors import InputError
from cvts_mbs.model import build_model, load_scenario, static_equilibrium
from cvts_mbs.simulation import random_profile
from cvts_mbs.solvers.frequency import solve_frequency
from cvts_mbs.solvers.time_domain import simulate
from cvts_mbs.spec import load_spec

#: A small model: beam rail on point pads, modes to 1.5 kHz (bases in seconds).
SMALL = {"rail_model": "beam", "support": "point", "track.beam_rail_modes_f_max_hz": 1500.0,
         "wheelset_modes_f_max_hz": 1500.0}


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    return cvts_mbs.Simulation("refined_300kmh", cache_dir=tmp_path_factory.mktemp("cache"), **SMALL)


@pytest.fixture(scope="module")
def by_hand(sim):
    model = build_model(load_scenario("refined_300kmh", **SMALL), cache_dir=sim.cache_dir)
    static_equilibrium(model)
    return model


def test_frequency_equals_the_pipeline_by_hand(sim, by_hand):
    lines = np.arange(5.0, 2000.0, 25.0)
    result = sim.frequency(freq_hz=lines)
    direct = solve_frequency(by_hand, lines, by_hand.scenario.irregularity_spectrum(), friction=True)
    for name in ("wheel_rail_force", "rail_acc", "bogie_acc"):
        np.testing.assert_allclose(result.psd[name], direct.psd[name], rtol=1e-12, atol=0)
    assert result.metadata["spec_hash"] == load_spec("refined_300kmh", **SMALL).hash
    assert result.metadata["n_rail_modes"] == by_hand.rail.n_modes


def test_simulate_equals_the_pipeline_by_hand_and_saves_its_spec(sim, by_hand, tmp_path):
    result = sim.simulate(duration_s=0.002, seed=3, progress=False)
    profile = random_profile(by_hand, 0.002, 3)
    direct = simulate(by_hand, 0.002, profile=profile, progress=False)
    assert result.status == direct.status == "completed"
    np.testing.assert_allclose(result.force["wheel_rail"], direct.force["wheel_rail"], rtol=1e-12, atol=0)
    result.save(tmp_path / "run.h5")
    with h5py.File(tmp_path / "run.h5") as f:
        assert f.attrs["spec_hash"] == sim.spec.hash
        written = json.loads(f.attrs["metadata"])
    assert load_spec(written["spec"]).hash == sim.spec.hash      # the file describes its model completely


def test_bad_input_is_reported_before_any_work():
    with pytest.raises(InputError, match=r"^track\.n_pad: no such scenario key \(did you mean n_pads\?\)$"):
        cvts_mbs.Simulation("refined_300kmh", **{"track.n_pad": 16})


def test_long_stages_are_labelled_on_stderr_unless_quiet(sim, capsys):
    loud = cvts_mbs.Simulation(sim.spec, cache_dir=sim.cache_dir)
    loud.frequency(freq_hz=np.arange(10.0, 100.0, 30.0))
    err = capsys.readouterr().err
    assert "modal bases (beam rails, elastic wheelsets" in err and "frequency solve: 3 lines, 10-70 Hz" in err
    assert "done in" in err
    quiet = cvts_mbs.Simulation(sim.spec, cache_dir=sim.cache_dir, progress=False)
    quiet.frequency(freq_hz=np.arange(10.0, 100.0, 30.0))
    assert capsys.readouterr().err == ""


def test_every_command_takes_quiet():
    from cvts_mbs.cli import build_parser

    parser = build_parser()
    for argv in (["frequency", "refined_300kmh"], ["simulate", "refined_300kmh", "--out", "a.h5", "--json", "a.json"],
                 ["run"], ["sdof"], ["modes", "wheelset", "--elastic", "--n-modes", "3", "--json", "m.json"]):
        assert parser.parse_args(argv + ["--quiet"]).quiet
