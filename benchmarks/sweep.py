"""Benchmark of ``cvts-mbs sweep``: overhead per case against the case run alone, speed-up 1 -> 2 workers, and the
modal bases built once against once per worker.

- Overhead: `N_CASES` small cases (beam rail on point pads, modes to 1.5 kHz, 40 frequency lines, a 0.01 s run)
  run alone in this process one after the other (`run_case`, bases cached, kernels compiled), then as a sweep on
  a 1-worker LocalCluster, cold (a fresh cluster: the worker imports the package and loads the kernels) and warm
  (the same cluster after a sweep of other seeds). Per case: sweep wall / cases - alone.
- Speed-up: the same warm sweep on 1 and on 2 workers, wall time (the machine has 2 cores, shared).
- Bases: the smoke sweep's bases (beam rail 447 modes, elastic wheelset to 7.5 kHz) built into an empty cache in a
  fresh process, once, against one fresh process per worker at the same time (what a cluster without the build
  in the client and without a shared cache would do): wall time and peak resident memory (``ru_maxrss``).

The load averages are recorded before and after. Writes ``benchmarks/output/sweep.json`` and prints it.

    python benchmarks/sweep.py [--workers 2]

Runtime: ~3-5 min.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.sweep import WORKER_ENV, Sweep, run_case  # noqa: E402

OUTPUT = Path(__file__).resolve().parent / "output" / "sweep.json"
SMALL = {"rail_model": "beam", "support": "point", "track.beam_rail_modes_f_max_hz": 1500.0,
         "wheelset_modes_f_max_hz": 1500.0, "frequency": {"f_min_hz": 5.0, "f_max_hz": 200.0, "step_hz": 5.0}}
N_CASES = 8
#: One basis build in a fresh process: wall s and peak RSS (MiB) after the imports and after the build.
BUILD = """
import json, os, resource, sys, time
os.environ["OPENBLAS_NUM_THREADS"] = "1"
from cvts_mbs.model import Scenario, build_model
from cvts_mbs.spec import load_spec
scenario = Scenario.from_spec(load_spec("refined_300kmh", rail_model="beam", support="point"))
imported = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
started = time.perf_counter()
build_model(scenario, cache_dir=sys.argv[1])
print(json.dumps({"wall_s": time.perf_counter() - started, "imports_rss_mib": imported,
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def table(seeds):
    return {"name": "benchmark", "scenario": "refined_300kmh", "overrides": SMALL, "axes": {"seed": seeds},
            "analysis": {"duration_s": 0.01}}


def timed_sweep(client, seeds, cache, folder):
    started = time.perf_counter()
    summary = Sweep(table(seeds), folder, cache_dir=cache, progress=False).run(client)
    assert summary["cases_done"] == len(seeds), summary
    return time.perf_counter() - started


def cluster(workers):
    from distributed import Client, LocalCluster

    local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                         env=WORKER_ENV)
    return local, Client(local)


def basis_builds(count):
    """``count`` fresh processes building the bases at once, each into its own empty cache."""
    folders = [tempfile.mkdtemp(prefix="cvts-bench-cache-") for _ in range(count)]
    started = time.perf_counter()
    processes = [subprocess.Popen([sys.executable, "-c", BUILD, folder], stdout=subprocess.PIPE, text=True)
                 for folder in folders]
    results = [json.loads(p.communicate()[0]) for p in processes]
    return {"processes": count, "wall_s": time.perf_counter() - started, "each": results,
            "build_rss_mib_total": sum(r["peak_rss_mib"] - r["imports_rss_mib"] for r in results),
            "peak_rss_mib_total": sum(r["peak_rss_mib"] for r in results)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    report = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_before": os.getloadavg(), "cases": N_CASES}
    work = Path(tempfile.mkdtemp(prefix="cvts-bench-sweep-"))
    cache = work / "cache"
    seeds = list(range(1, N_CASES + 1))
    sweep = Sweep(table(seeds), work / "alone", cache_dir=cache, progress=False)
    run_case(sweep.cases[0], sweep.file.analysis, str(cache))          # bases and kernels ready
    alone = []
    for case in sweep.cases:
        started = time.perf_counter()
        assert run_case(case, sweep.file.analysis, str(cache))["status"] == "completed"
        alone.append(time.perf_counter() - started)
    report["alone_s_per_case"] = float(np.mean(alone))
    walls = {}
    for workers in (1, args.workers):
        started = time.perf_counter()
        local, client = cluster(workers)
        start_s = time.perf_counter() - started
        cold = timed_sweep(client, seeds, cache, work / f"cold_{workers}")
        warm = timed_sweep(client, [s + 100 for s in seeds], cache, work / f"warm_{workers}")
        client.close()
        local.close()
        walls[workers] = {"cluster_start_s": start_s, "cold_wall_s": cold, "warm_wall_s": warm,
                          "cold_s_per_case": cold / N_CASES, "warm_s_per_case": warm / N_CASES}
    report["sweeps"] = walls
    report["overhead_s_per_case_cold"] = walls[1]["cold_s_per_case"] - report["alone_s_per_case"]
    report["overhead_s_per_case_warm"] = walls[1]["warm_s_per_case"] - report["alone_s_per_case"]
    report["speed_up_warm"] = walls[1]["warm_wall_s"] / walls[args.workers]["warm_wall_s"]
    report["bases_once"] = basis_builds(1)
    report["bases_per_worker"] = basis_builds(args.workers)
    report["load_after"] = os.getloadavg()
    write_json(OUTPUT, report)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
