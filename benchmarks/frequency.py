"""Frequency solver speed: the refined scenario's 1-5000 Hz solve at 1 Hz with friction, solid rail
with surface pads and beam rail with point pads, against the previous implementation in the same run.

The previous `cvts_mbs/solvers/frequency.py` is read from git (``--baseline``, default the last commit
before the compiled block solve) into a temporary module and run on the same model; the largest
difference of every FRF and PSD channel (relative to the channel's largest value) and of the friction
amplitudes is reported with the wall times. The new solver is timed twice: the first call includes
the per-model set-up (pad coupling G, blocks, vehicle matrices) and loading the compiled kernels, the
second is the solve alone. One BLAS thread unless OPENBLAS_NUM_THREADS is set (the solver runs
`cvts_mbs.solvers.frequency.THREADS` batches of frequencies at once). Writes
benchmarks/output/frequency.json.

    python benchmarks/frequency.py [--baseline COMMIT | --no-baseline] [--variants solid beam]
"""

import argparse
import os
import subprocess
import sys
import time
import types
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.simulation import Simulation  # noqa: E402
from cvts_mbs.solvers import frequency  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: rail model and support of each variant
VARIANTS = {"solid": {}, "beam": {"rail_model": "beam", "support": "point"}}


def previous_solver(commit):
    """`solve_frequency` of ``commit``'s cvts_mbs/solvers/frequency.py, loaded as a module of this package."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:cvts_mbs/solvers/frequency.py"],
                            capture_output=True, text=True, check=True).stdout
    module = types.ModuleType("cvts_mbs.solvers._frequency_baseline")
    module.__package__ = "cvts_mbs.solvers"
    sys.modules[module.__name__] = module
    exec(compile(source, f"{commit}:cvts_mbs/solvers/frequency.py", "exec"), module.__dict__)
    return module.solve_frequency


def timed(solve, *args, **kwargs):
    """(result, wall seconds) of one call."""
    started = time.perf_counter()
    result = solve(*args, **kwargs)
    return result, time.perf_counter() - started


def largest_differences(reference, result):
    """(FRF/PSD, friction amplitude): the largest difference of any channel relative to that channel's
    largest |value|, and the largest relative difference of the friction amplitudes."""
    channels = 0.0
    for kind in ("frf", "psd"):
        for name, expected in getattr(reference, kind).items():
            scale = np.abs(expected).max(axis=0)
            error = np.abs(getattr(result, kind)[name] - expected).max(axis=0)
            channels = max(channels, float(np.max(error / np.where(scale > 0, scale, 1.0))))
    a, b = reference.friction_amplitude_m, result.friction_amplitude_m
    expected = np.append(a["primary"], a["pads"])
    return channels, float(np.max(np.abs(np.append(b["primary"], b["pads"]) - expected) / expected))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="013b91a", help="commit of the previous frequency.py")
    parser.add_argument("--no-baseline", action="store_true", help="time the current solver only")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--out", default=str(Path(__file__).parent / "output" / "frequency.json"))
    args = parser.parse_args()

    previous = None if args.no_baseline else previous_solver(args.baseline)
    freq = np.arange(1.0, 5001.0)
    report = {"frequencies": freq.size, "baseline": None if previous is None else args.baseline,
              "OPENBLAS_NUM_THREADS": os.environ["OPENBLAS_NUM_THREADS"], "solver_threads": frequency.THREADS,
              "cpu_count": os.cpu_count()}
    for variant in args.variants:
        sim = Simulation("refined_300kmh", **VARIANTS[variant])
        model, spectrum = sim.model, sim.scenario.irregularity_spectrum()
        load = os.getloadavg()[0]
        result, first = timed(frequency.solve_frequency, model, freq, spectrum, friction=True)
        _, repeat = timed(frequency.solve_frequency, model, freq, spectrum, friction=True)
        entry = {"rail_modes_per_rail": model.rail.n_modes, "new_first_call_s": first, "new_s": repeat}
        if previous is not None:
            reference, old = timed(previous, model, freq, spectrum, friction=True)
            channels, amplitudes = largest_differences(reference, result)
            entry |= {"previous_s": old, "speedup": old / repeat, "max_relative_difference_frf_psd": channels,
                      "max_relative_difference_friction_amplitude": amplitudes}
        entry["load_average_1min"] = [load, os.getloadavg()[0]]
        report[variant] = entry
        print(variant, " ".join(f"{key} {value:.4g}" if isinstance(value, float) else f"{key} {value}"
                                for key, value in entry.items()), flush=True)
    write_json(args.out, report)


if __name__ == "__main__":
    main()
