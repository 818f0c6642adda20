"""`cvts-mbs sweep` on a 2-worker LocalCluster of tiny cases (beam rail, point pads, modes to 1.5 kHz, a short
frequency grid and a short run): the dataset equals the cases run one by one; a rerun skips the finished
cases; a worker killed mid-sweep loses no case; a failing case is recorded while the others finish; Ctrl-C
leaves a valid dataset; bad sweep files exit 2 with one line."""

import json
import os
import re
import signal
import threading
import time

import numpy as np
import pytest
import xarray as xr

from cvts_mbs.simulation import Simulation
from cvts_mbs.spec import load_spec
from cvts_mbs.sweep import DATASET_FILE, WORKER_ENV, Sweep, run_case

from test_input_errors import cli

#: Tiny cases: beam rail on point pads, modes to 1.5 kHz, 40 frequency lines (each case a few seconds).
TINY = {"rail_model": "beam", "support": "point", "track.beam_rail_modes_f_max_hz": 1500.0,
        "wheelset_modes_f_max_hz": 1500.0, "frequency": {"f_min_hz": 5.0, "f_max_hz": 200.0, "step_hz": 5.0}}


def tiny_sweep(axes=None, duration_s=0.01, **tables):
    """A sweep file's table of tiny cases (default: 2 speeds x 2 seeds)."""
    return {"name": "tiny", "scenario": "refined_300kmh", "overrides": TINY,
            "axes": axes or {"running": {"speed_km_h": [200.0, 300.0]}, "seed": [1, 2]},
            "analysis": {"duration_s": duration_s}, **tables}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      env=WORKER_ENV) as cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def swept(client, cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    sweep = Sweep(tiny_sweep(), out, cache_dir=cache, progress=False)
    return sweep, sweep.run(client)


def open_dataset(path, group=None):
    with xr.open_dataset(path, engine="h5netcdf", group=group) as data:
        return data.load()


def test_dataset_equals_the_cases_run_one_by_one(swept, cache):
    sweep, summary = swept
    assert (summary["cases_total"], summary["cases_done"], summary["cases_failed"]) == (4, 4, 0)
    assert summary["workers"] == 2 and summary["bases_built"] == 1
    data = open_dataset(summary["dataset"])
    np.testing.assert_array_equal(data["running.speed_km_h"], [200.0, 300.0])
    np.testing.assert_array_equal(data["seed"], [1, 2])
    assert data["max_wheel_rail_force_N"].dims == ("running.speed_km_h", "seed")
    assert data["max_wheel_rail_force_N"].attrs["units"] == "N"
    for speed in (200.0, 300.0):
        for seed in (1, 2):
            case = data.sel({"running.speed_km_h": speed, "seed": seed})
            spec = load_spec("refined_300kmh", **{**TINY, "running.speed_km_h": speed, "simulation.seed": seed,
                                                  "simulation.duration_s": 0.01})
            assert str(case["spec_hash"].values) == spec.hash and str(case["status"].values) == "completed"
            sim = Simulation(spec, cache_dir=cache, progress=False)
            frequency, run = sim.frequency(), sim.simulate(progress=False)
            force = run.force["wheel_rail"]
            np.testing.assert_allclose(case["max_wheel_rail_force_N"], force.max(), rtol=1e-12)
            np.testing.assert_allclose(case["min_wheel_rail_force_N"], force.min(), rtol=1e-12)
            np.testing.assert_allclose(case["rms_wheel_rail_force_N"], frequency.rms("wheel_rail_force").max(),
                                       rtol=1e-12)
            psd = frequency.psd["wheel_rail_force"].sum(axis=1)
            band = (frequency.freq_hz >= 20.0) & (frequency.freq_hz <= 200.0)
            assert case["p2_frequency_hz"] == frequency.freq_hz[band][np.argmax(psd[band])]
    alone = run_case(sweep.cases[-1], sweep.file.analysis, cache)      # every quantity, the case run alone
    last = data.isel({"running.speed_km_h": -1, "seed": -1})
    for name, value in alone["values"].items():
        if not name.endswith("wall_s"):
            np.testing.assert_allclose(last[name], value, rtol=1e-12, err_msg=name)
    statistics = open_dataset(summary["dataset"], group="seed_statistics")
    np.testing.assert_allclose(statistics["max_wheel_rail_force_N"].sel(statistic="mean"),
                               data["max_wheel_rail_force_N"].mean("seed"), rtol=1e-12)
    assert list(statistics["statistic"].values) == ["mean", "p5", "p50", "p95"]


def test_rerun_skips_the_finished_cases(swept, client, cache):
    sweep, first = swept
    before = open_dataset(first["dataset"])
    again = Sweep(tiny_sweep(), sweep.out_dir, cache_dir=cache, progress=False).run(client)
    assert again["cases_skipped"] == 4 and again["cases_done"] == 4 and again["bases_built"] == 0
    xr.testing.assert_identical(open_dataset(again["dataset"]), before)
    (sweep.out_dir / "cases" / f"{sweep.cases[0].key}.json").unlink()
    third = Sweep(tiny_sweep(), sweep.out_dir, cache_dir=cache, progress=False).run(client)
    assert third["cases_skipped"] == 3 and third["cases_done"] == 4


def test_a_killed_worker_loses_no_case(client, cache, tmp_path):
    sweep = Sweep(tiny_sweep(axes={"seed": [5, 6, 7, 8]}), tmp_path, cache_dir=cache, progress=False)
    summary = {}
    runner = threading.Thread(target=lambda: summary.update(sweep.run(client)))
    runner.start()
    deadline = time.monotonic() + 60
    while not any(client.processing().values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    busy = next(address for address, keys in client.processing().items() if keys)
    killed = client.run(os.getpid, workers=[busy])[busy]
    os.kill(killed, signal.SIGKILL)
    runner.join(timeout=180)
    assert summary["cases_done"] == 4 and summary["cases_failed"] == 0
    workers = {json.loads(path.read_text())["worker"].split(":")[1] for path in (tmp_path / "cases").glob("*.json")}
    assert str(killed) not in workers                  # its case ran again elsewhere


def test_a_failing_case_is_recorded_and_the_others_finish(client, cache, tmp_path):
    axes = {"simulation.step_s": [1e-5, 1e-3], "seed": [3, 4]}        # zipped: two keys of one table per case
    sweep = Sweep(tiny_sweep(axes=axes, duration_s=0.002, zip=[["simulation.step_s", "seed"]]), tmp_path,
                  cache_dir=cache, progress=False)
    assert [case.spec.simulation.seed for case in sweep.cases] == [3, 4]
    summary = sweep.run(client)
    assert (summary["cases_done"], summary["cases_failed"]) == (1, 1)
    data = open_dataset(tmp_path / DATASET_FILE)
    assert data["seed"].dims == ("simulation.step_s",)
    assert list(data["status"].values) == ["completed", "failed"]
    assert "step_s: must be <=" in str(data["message"].values[1])
    assert np.isfinite(data["rms_wheel_rail_force_N"].values).all()   # its frequency solve came before the failure
    assert np.isnan(data["max_wheel_rail_force_N"].values[1])


def test_interrupted_sweep_leaves_a_valid_dataset(client, cache, tmp_path, monkeypatch):
    import distributed

    real = distributed.as_completed

    def one_then_interrupt(futures):
        yield next(iter(real(futures)))
        raise KeyboardInterrupt

    monkeypatch.setattr(distributed, "as_completed", one_then_interrupt)
    summary = Sweep(tiny_sweep(axes={"seed": [9, 10, 11]}, duration_s=0.002), tmp_path, cache_dir=cache,
                    progress=False).run(client)
    assert summary["interrupted"] and summary["cases_done"] == 1
    data = open_dataset(summary["dataset"])
    assert sorted(data["status"].values) == ["completed", "pending", "pending"]


#: A sweep file of tiny cases with places for a top-level key, the axes and the analysis.
TINY_FILE = """name = "tiny"
scenario = "refined_300kmh"
{top}
[overrides]
rail_model = "beam"
support = "point"
track.beam_rail_modes_f_max_hz = 1500.0
wheelset_modes_f_max_hz = 1500.0
frequency = {{ f_min_hz = 5.0, f_max_hz = 200.0, step_hz = 5.0 }}

[{axes_table}]
{axes}

[analysis]
duration_s = 0.01
{analysis}
"""


@pytest.mark.parametrize("parts, message", [
    ({"axes": "running.sped_km_h = [200.0]"},
     r"tiny\.toml: axes\.running\.sped_km_h: no such scenario key \(did you mean speed_km_h\?\)"),
    ({"axes": "seed = []"}, r"tiny\.toml: axes\.seed: must not be empty"),
    ({"axes": "seed = [1, 2]\nrunning.speed_km_h = [200.0, 250.0, 300.0]", "top": 'zip = [["seed", "running.speed_km_h"]]'},
     r"tiny\.toml: zip\[0\]: zipped axes must have equal lengths, got seed 2, running\.speed_km_h 3"),
    ({"axes_table": "axis"}, r"tiny\.toml: axis: unknown key \(did you mean axes\?\)"),
    ({"analysis": 'analyses = ["frequency"]\nquantities = ["p2_force_N"]'},
     r"tiny\.toml: analysis\.quantities: p2_force_N needs the analysis 'simulate'"),
])
def test_bad_sweep_files_exit_2_with_one_line(tmp_path, capsys, parts, message):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_FILE.format(**({"top": "", "axes_table": "axes", "axes": "seed = [1]", "analysis": ""} | parts)))
    code, err = cli(capsys, "sweep", path, "--out", tmp_path / "out")
    assert code == 2
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


def test_cli_on_a_running_scheduler_writes_its_summary(client, cache, tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_FILE.format(top="", axes_table="axes", axes="seed = [12, 13]", analysis=""))
    summary = tmp_path / "summary.json"
    code, _ = cli(capsys, "sweep", path, "--out", tmp_path / "out", "--scheduler", client.scheduler.address,
                  "--cache-dir", cache, "--json", summary, "--quiet")
    assert code == 0
    written = json.loads(summary.read_text())
    assert {key: written[key] for key in ("cases_total", "cases_done", "cases_failed", "scheduler")} == {
        "cases_total": 2, "cases_done": 2, "cases_failed": 0, "scheduler": client.scheduler.address}
    assert open_dataset(written["dataset"])["status"].values.tolist() == ["completed", "completed"]
    code, err = cli(capsys, "sweep", path, "--out", tmp_path / "out", "--scheduler", client.scheduler.address,
                    "--workers", 2)
    assert code == 2 and "--workers: only for the local cluster" in err
