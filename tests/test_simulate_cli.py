"""``cvts-mbs simulate``: a short run of a reduced scenario through the command line (summary keys and
values against the results file, defaults from [simulation], the seeded random profile), exit 3 with the
results written when the run stops early, and exit 2 with one line and no traceback on bad input."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from cvts_mbs.cli import main
from cvts_mbs.config import MODELS_DIR
from cvts_mbs.results import read_time_results

SUMMARY_KEYS = {"wall_time_s", "steps", "max_wheel_rail_force_N", "min_wheel_rail_force_N", "contact_loss_fraction",
                "static_wheel_load_N", "status", "peak_impact_force_N"}


def reduced_scenario(folder, irregularity=False, name="joint_small"):
    """The dipped-joint scenario with the beam rail on point pads, rail and wheelset modes to 2.5 kHz (a
    copy of the track file), 4e-5 s steps (10 per period of 2.5 kHz) and 4 ms: a run of a few seconds."""
    track = (MODELS_DIR / "tracks" / "slab_vossloh300.toml").read_text()
    track = track.replace("beam_rail_modes_f_max_hz = 10000.0", "beam_rail_modes_f_max_hz = 2500.0")
    (folder / "track_small.toml").write_text(track.replace(
        'pad_element = "railpad_vossloh300"', f'pad_element = "{MODELS_DIR / "elements" / "railpad_vossloh300.toml"}"'))
    text = (MODELS_DIR / "scenarios" / "dipped_joint_200kmh.toml").read_text()
    for old, new in [('track = "slab_vossloh300"', f'track = "{folder / "track_small.toml"}"'),
                     ('rail_model = "solid"', 'rail_model = "beam"'), ('support = "surface"', 'support = "point"'),
                     ('[options]', '[options]\nwheelset_modes_f_max_hz = 2500.0'),
                     ("duration_s = 0.05", "duration_s = 0.004"), ("step_s = 1.0e-5", "step_s = 4.0e-5"),
                     ("start_m = 21.0", "start_m = 20.45"),
                     ("irregularity = false", f"irregularity = {str(irregularity).lower()}")]:
        assert old in text
        text = text.replace(old, new, 1)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("simulate")


def run(folder, scenario, *options, tag="run"):
    out, summary = folder / f"{tag}.h5", folder / f"{tag}.json"
    code = main(["simulate", str(scenario), "--out", str(out), "--json", str(summary),
                 "--cache-dir", str(folder / "cache"), *options])
    return code, out, summary


def test_short_run_writes_results_and_a_summary_that_agrees_with_them(folder):
    code, out, summary_path = run(folder, reduced_scenario(folder), "--plot", str(folder / "plots"),
                                  "--newton-tolerances", "1e-8", "1e-6")
    assert code == 0
    assert read_time_results(out).metadata["newton_tolerances"] == [1e-8, 1e-6]
    summary = json.loads(summary_path.read_text())
    assert SUMMARY_KEYS <= set(summary)
    result = read_time_results(out)
    force = result.force["wheel_rail"]
    assert summary["status"] == result.status == "completed"
    assert summary["steps"] == 100 and result.time_s.size == 101            # 4 ms / 40 us, from [simulation]
    assert summary["max_wheel_rail_force_N"] == summary["peak_impact_force_N"] == np.max(force)
    assert summary["min_wheel_rail_force_N"] == np.min(force)
    assert summary["contact_loss_fraction"] == np.mean(result.contact_lost)
    assert summary["static_wheel_load_N"] == pytest.approx(np.mean(force[0]), rel=1e-9)   # the start is static
    assert summary["irregularity"] is False and summary["defects"] == ["dipped_joint"]
    assert np.ptp(result.irregularity[:, 0]) > 1e-4                       # wheelset 1 is in the dip
    for name in ("wheel_rail_force", "wheelset_acceleration", "rail_acceleration"):
        assert (folder / "plots" / f"{name}.png").stat().st_size > 1000


def test_the_default_newmark_bdf4_is_closer_to_the_fine_step_than_generalized_alpha(folder):
    """The default (Newmark (Fox-Goodwin) + BDF4 on the co-simulation) reaches the run and its metadata;
    --integrator, --fd-scheme and --engine select the others. Through the dip, against the default at a quarter
    of the step (1e-5 s), the default at 4e-5 s is off by < 0.3 % of the force swing, generalized-alpha + GL by
    1 %: its second-order period error dominates at this coarse step (> 3x asserted); with tight Newton
    tolerances the monolithic engine gives the co-simulation's run (0.1 N; the default tolerances leave up to
    0.8 N of 58 kN at the loss of contact)."""
    scenario = reduced_scenario(folder, name="joint_default")
    code, out, summary = run(folder, scenario, tag="default")
    assert code == 0
    result = read_time_results(out)
    assert (result.metadata["integrator"], result.metadata["scheme"], result.metadata["engine"]) == \
        ("newmark", "bdf4", "cosim")
    assert json.loads(summary.read_text())["integrator"] == "newmark"
    _, fine, _ = run(folder, scenario, "--dt", "1e-5", tag="default_fine")
    _, second_order, _ = run(folder, scenario, "--integrator", "generalized-alpha", "--fd-scheme", "gl", tag="ga")
    tight = ("--newton-tolerances", "1e-10", "1e-8")      # both implicit engines converged far below 0.1 N
    _, cosim, _ = run(folder, scenario, *tight, tag="cosim_tight")
    _, monolithic, _ = run(folder, scenario, "--engine", "exudyn-monolithic", *tight, tag="monolithic")
    reference = read_time_results(fine).force["wheel_rail"][::4]
    swing = np.ptp(reference)
    default_error = np.max(np.abs(result.force["wheel_rail"] - reference)) / swing
    ga_error = np.max(np.abs(read_time_results(second_order).force["wheel_rail"] - reference)) / swing
    assert swing > 1e4 and default_error < 3e-3 and ga_error > 3 * default_error
    assert read_time_results(monolithic).metadata["engine"] == "exudyn-monolithic"
    np.testing.assert_allclose(read_time_results(monolithic).force["wheel_rail"],
                               read_time_results(cosim).force["wheel_rail"], rtol=0, atol=0.1)


def test_random_profile_is_seeded_and_the_defect_selectable(folder):
    scenario = reduced_scenario(folder, irregularity=True, name="random_small")
    runs = [run(folder, scenario, "--seed", seed, "--defect", "dipped_joint", "--duration", "0.0008", tag=f"s{i}")
            for i, seed in enumerate(("7", "7", "8"))]
    assert all(code == 0 for code, _, _ in runs)
    inputs = [read_time_results(out).irregularity for _, out, _ in runs]
    np.testing.assert_array_equal(inputs[0], inputs[1])                    # same seed, same profile
    assert not np.allclose(inputs[0], inputs[2])
    assert json.loads(runs[0][2].read_text())["seed"] == 7


def test_a_run_that_stops_early_exits_3_with_its_results_written(folder, monkeypatch, capsys):
    from cvts_mbs.solvers import time_domain

    real = time_domain.simulate

    def stopping(*args, **kwargs):
        result = real(*args, **kwargs)
        n = 10
        cut = {kind: {k: v[:n] for k, v in getattr(result, kind).items()}
               for kind in ("displacement", "velocity", "acceleration", "force")}
        return dataclasses.replace(result, time_s=result.time_s[:n], contact_lost=result.contact_lost[:n],
                                   irregularity=result.irregularity[:n], status="time integration diverged", **cut)

    monkeypatch.setattr(time_domain, "simulate", stopping)
    code, out, summary = run(folder, reduced_scenario(folder), "--duration", "0.0008", tag="stopped")
    assert code == 3
    assert read_time_results(out).status == "time integration diverged"
    assert json.loads(summary.read_text())["status"] == "time integration diverged"
    assert "run failed" in capsys.readouterr().err


@pytest.mark.parametrize("options, message", [
    (["--duration", "-0.1"], "duration_s: must be > 0"),
    (["--defect", "no_such_defect"], "defect 'no_such_defect': not in the scenario (known: dipped_joint)"),
    (["--record-every", "0"], "record_every: must be a whole number >= 1"),
    (["--newton-tolerances", "1e-6", "0"], "newton_tolerances: must be > 0"),
    (["--integrator", "euler"], "invalid choice: 'euler'"),
])
def test_bad_input_exits_2_with_one_line_and_no_traceback(folder, options, message):
    scenario = reduced_scenario(folder, name="bad_small")
    process = subprocess.run([sys.executable, "-m", "cvts_mbs.cli", "simulate", str(scenario), "--out",
                              str(folder / "bad.h5"), "--json", str(folder / "bad.json"), *options],
                             capture_output=True, text=True, timeout=120)
    assert process.returncode == 2
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in process.stderr
    assert not (folder / "bad.h5").exists()
