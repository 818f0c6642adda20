"""A small version of validation/crosscheck.py (core in `cvts_mbs.crosscheck`): time-domain FRFs from a
multisine run against the frequency solver with the time integrator's own symbols (GL symbol of the FD
laws, generalized-alpha symbols of velocity and acceleration). Both describe the same discrete linear
system, so what is left is the transient that has not died out after the fade-in and 6 periods of 0.2 s
(the wheelsets' elastic modes have no damping of their own): measured 1e-4 - 2e-4 and 0.02 deg; the
bogie lines below 20 Hz carry the car's slow transient and are left out. Generalized-alpha with GL on the
default engine (the co-simulation), whose steady state the frequency solver reproduces exactly."""

import dataclasses

import pytest

from cvts_mbs import crosscheck
from cvts_mbs.model import build_model, load_scenario


@pytest.mark.slow
@pytest.mark.parametrize("integrator, scheme", [("generalized-alpha", "gl"), ("newmark", "bdf4")])
def test_time_domain_frfs_equal_the_discrete_frequency_solver(tmp_path, integrator, scheme):
    """Also Newmark + BDF4 with the rails' modal damping on the corrected velocity (the default; its symbol
    `rail_damping_symbol` in the frequency solver)."""
    scenario = load_scenario("refined_300kmh", rail_model="beam", support="point")
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2500.0)
    model = build_model(dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=2500.0), cache_dir=tmp_path)
    result = crosscheck.linear_crosscheck(model, 4e-5, 0.2, 6, 1000.0, progress=False, integrator=integrator,
                                          scheme=scheme)
    assert result["engine"] == "cosim"
    lines = result["lines_hz"]
    keep = lines >= 20.0
    discrete = crosscheck.frf_errors({k: v[keep] for k, v in result["time_domain"].items()},
                                     {k: v[keep] for k, v in result["discrete"].items()}, lines[keep], 1000.0)
    for name, error in discrete.items():
        assert error["magnitude"] < 1e-3 and error["phase_deg"] < 0.1, (name, error)
    # the continuous solver differs by the discretisation error, much larger at this coarse step
    continuous = result["errors_continuous"]["wheel_rail_force"]["magnitude"]
    assert continuous > 10 * discrete["wheel_rail_force"]["magnitude"]
