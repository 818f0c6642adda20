"""``cvts-mbs run``: the whole pipeline on a tiny configuration (beam rail on point pads, rail and
wheelset modes to 2.5 kHz, 4e-5 s steps, 0.2 s simulated, a 2 x 0.05 s multisine to 500 Hz): the files,
the summary against the results files, a stage failure (exit 3, files kept) and bad input (exit 2)."""

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest
import scipy.io

from cvts_mbs.errors import SolverError
from cvts_mbs.main_job import run_main_job
from cvts_mbs.results import read_time_results

FILES = {"frequency.h5", "time.h5", "results.mat", "psd.png", "wheel_rail_force.png", "wheelset_acceleration.png",
         "rail_acceleration.png", "summary.json", "summary.md"}
SUMMARY_KEYS = {"scenario", "model", "wall_time_s", "frequency", "time_domain", "random_comparison", "crosscheck",
                "static_wheel_load_N", "files"}


#: Rail and wheelset modes to 2.5 kHz (the step 4e-5 s gives 10 steps per period there).
SMALL = {"track.beam_rail_modes_f_max_hz": 2500.0, "wheelset_modes_f_max_hz": 2500.0}


def tiny_job(cache, out, **options):
    return run_main_job("refined_300kmh", out, rail="beam", support="point", duration_s=0.2, step_s=4e-5,
                        crosscheck=(0.05, 2, 500.0), overrides=SMALL, cache_dir=cache, progress=False,
                        echo=lambda line: None, **options)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def job(tmp_path_factory, cache):
    out = tmp_path_factory.mktemp("main_job") / "out"
    return out, tiny_job(cache, out)


def test_the_job_writes_every_file_and_a_summary_that_agrees_with_them(job):
    out, summary = job
    assert FILES <= {p.name for p in out.iterdir()}
    assert set(summary["files"]) == FILES
    assert SUMMARY_KEYS <= set(summary)
    written = json.loads((out / "summary.json").read_text())
    assert written["random_comparison"]["fraction_in_band"] == summary["random_comparison"]["fraction_in_band"]
    assert set(summary["wall_time_s"]) >= {"modes", "frequency", "time_domain", "random_comparison", "crosscheck",
                                           "total"}
    with h5py.File(out / "frequency.h5", "r") as f:
        freq = f["freq_hz"][()]
        psd = f["psd/wheel_rail_force"][()]
    assert freq[0] == 1.0 and freq[-1] == 5000.0 and freq.size == 5000             # the scenario's band and step
    rms = np.sqrt(np.trapezoid(psd, freq, axis=0))
    np.testing.assert_allclose(summary["frequency"]["rms"]["wheel_rail_force"], rms, rtol=1e-12)
    result = read_time_results(out / "time.h5")
    assert result.status == "completed" and result.time_s.size == 5001              # 0.2 s / 4e-5 s + 1
    assert summary["time_domain"]["max_wheel_rail_force_N"] == np.max(result.force["wheel_rail"])
    mat = scipy.io.loadmat(out / "results.mat")
    np.testing.assert_array_equal(mat["time_wheel_rail_force"], result.force["wheel_rail"])
    np.testing.assert_array_equal(mat["psd_wheel_rail_force"], psd)
    assert mat["xc_time_rail_acc"].shape == mat["xc_continuous_rail_acc"].shape == (mat["xc_lines_hz"].size, 8)
    assert "| stage | wall time (s) |" in (out / "summary.md").read_text()
    # the scenario's [simulation] options (none given: the defaults) reach both time-domain runs
    assert result.metadata["integrator"] == summary["crosscheck"]["integrator"] == "newmark"
    assert result.metadata["scheme"] == summary["crosscheck"]["fd_scheme"] == "bdf4"
    assert result.metadata["engine"] == summary["crosscheck"]["engine"] == "cosim"


def test_the_random_comparison_is_a_fraction_with_a_chi_square_band(job):
    comparison = job[1]["random_comparison"]
    # 0.15 s analysed, 3750 samples: 8 segments of 468 samples (18.72 ms), the band of nu = 16 degrees of freedom
    assert comparison["resolution_hz"] == pytest.approx(1 / (468 * 4e-5))
    # chi-square table, nu = 16: 6.908 (2.5 %) and 28.845 (97.5 %), over nu
    assert comparison["welch_band"] == pytest.approx([6.908 / 16, 28.845 / 16], abs=1e-4)
    assert 0.0 < comparison["fraction_in_band"] <= 1.0


def test_a_failing_stage_is_named_and_the_earlier_files_are_kept(cache, tmp_path, monkeypatch):
    from cvts_mbs.solvers import time_domain

    def failing(*args, **kwargs):
        raise FloatingPointError("diverged")

    monkeypatch.setattr(time_domain, "simulate", failing)
    out = tmp_path / "out"
    with pytest.raises(SolverError, match="stage time_domain failed: diverged"):
        tiny_job(cache, out, quick=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed_stage"] == "time_domain" and summary["stages_done"] == ["modes", "frequency"]
    assert (out / "frequency.h5").exists() and not (out / "time.h5").exists()


@pytest.mark.parametrize("options, message", [
    (["--duration", "0.08"], "duration_s: must be > 0.1 s"),
    (["no_such_scenario"], "no_such_scenario"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, options, message):
    process = subprocess.run([sys.executable, "-m", "cvts_mbs.cli", "run", "--out", str(tmp_path / "bad"), *options],
                             capture_output=True, text=True, timeout=120)
    assert process.returncode == 2
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in process.stderr
    assert not (tmp_path / "bad").exists()
