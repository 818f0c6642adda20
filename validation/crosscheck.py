"""Time domain against frequency domain: the same model, the same element laws, two solvers.

1. Linear FRFs (Berg friction off, Hertz linearised about the static loads in both solvers): a periodic
   multisine irregularity (lines k / T_p, random phases, seeded) drives the time-domain model to a
   periodic steady state; the FFT of the last period over that of wheel 1's input gives the FRFs of the
   wheel-rail forces, bogie, wheelset and rail accelerations at the lines, compared with
   (a) the frequency solver as the paper writes it (continuous i omega, (i omega)^alpha): model and
       discretisation error together, the target being 2 % in magnitude and 2 degrees in phase to 2 kHz;
   (b) the frequency solver with the time integrator's own steady-state symbols (GL symbol of the FD laws,
       generalized-alpha symbols of velocity and acceleration, `integrator_symbols`): the same discrete
       system, so only round-off, Newton tolerance and transients are left;
   and (a) again at half the step, to show how the discretisation error shrinks. First of all the default
   configuration (`ACCURATE`, on the default engine, the co-simulation): Newmark (Fox-Goodwin) with the
   fourth-order BDF4 discretisation of the FD laws at the model's default step (`default_step_s`), against
   (a) and against (b) with Newmark's symbols (the same discrete system); then generalized-alpha + GL at that
   step (where its step check allows it, else at its own default step) and at half of it; the FD schemes'
   symbols alone (exact time derivatives) beside them.
2. Random (linear): a long history under the German spectrum; Welch PSDs (Hann, 50 % overlap) against the
   pseudo-excitation PSDs, with the chi-square 95 % band of the Welch estimate; the fraction of frequency
   bins from 5 Hz to 3 kHz inside the band.
3. Nonlinear: Berg friction and nonlinear Hertz on in the time domain, the equivalent-linearised frequency
   solution beside it: PSD ratio per octave band.

The reusable core (runs, FRF errors, Welch comparison) is `cvts_mbs.crosscheck`; this script adds the
runs at two steps, the nonlinear case, the figures and the outputs.

Channels where the frequency solver's FRF is below 1e-3 of its largest value over the band are left out
of the FRF errors (their relative error measures the transients, not the model).

    python validation/crosscheck.py [--scenario refined_300kmh] [--rail beam] [--support point]
        [--period 0.2] [--periods 6] [--random-duration 10] [--skip-random] [--jobs 2] [--json SUMMARY] [--out DIR]

The five runs (three multisine, two random) are independent: ``--jobs`` processes (default: the usable cores)
take them, longest first, from one model built before they fork.

Writes ``crosscheck.json`` (and the file named by --json), ``frf_*.png``, ``psd_random.png``,
``nonlinear_bands.csv`` into the output folder.
"""

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs import plotting  # noqa: E402
from cvts_mbs.crosscheck import (CHANNELS, SIGNIFICANT, frequency_frfs, frf_errors,  # noqa: E402
                                 linear_crosscheck, octave_band_ratios, random_crosscheck, run_label)
from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.errors import InputError  # noqa: E402
from cvts_mbs.simulation import Simulation  # noqa: E402
from cvts_mbs.solvers.time_domain import DEFAULT_FD_SCHEME, DEFAULT_INTEGRATOR, check_step, default_step_s  # noqa: E402


#: The default configuration of `cvts_mbs.solvers.time_domain.simulate`: (integrator, FD scheme), Newmark
#: (Fox-Goodwin) with BDF4 on the default engine (the co-simulation).
ACCURATE = (DEFAULT_INTEGRATOR, DEFAULT_FD_SCHEME)
#: The target of the FRF comparison to 2 kHz: relative magnitude error and phase error (deg).
FRF_TARGET = (0.02, 2.0)


def plot_frfs(runs, folder):
    """Per output: |H| of the frequency solver and of each run (first channel), and each run's magnitude and
    phase error against the frequency solver over all channels' significant lines, with the target."""
    plt = plotting.pyplot()

    lines = runs[0]["lines_hz"]
    for name in CHANNELS:
        fig, (ax_mag, ax_err, ax_phase) = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
        reference = runs[0]["continuous"][name]
        significant = np.abs(reference) >= SIGNIFICANT * np.abs(reference).max()
        ax_mag.loglog(lines, np.abs(reference[:, 0]), "k-", lw=1, label="frequency solver")
        shown = significant.any(axis=1)

        def worst(error):   # largest over the significant channels of each line
            return np.where(significant, error, 0.0)[shown].max(axis=1)

        for k, run in enumerate(runs):
            ratio = run["time_domain"][name] / reference
            ax_mag.loglog(lines, np.abs(run["time_domain"][name][:, 0]), ".", ms=3, color=f"C{k}",
                          label=f"time domain: {run_label(run)}")
            ax_err.semilogy(lines[shown], 100 * worst(np.abs(np.abs(ratio) - 1)), ".", ms=3, color=f"C{k}")
            ax_phase.semilogy(lines[shown], worst(np.abs(np.degrees(np.angle(ratio)))), ".", ms=3, color=f"C{k}")
        ax_err.axhline(100 * FRF_TARGET[0], color="0.4", ls="--", lw=1, label="target")
        ax_phase.axhline(FRF_TARGET[1], color="0.4", ls="--", lw=1)
        ax_mag.set(ylabel=f"|{name}| per m", title=f"{name}: time domain (FFT) against the frequency solver")
        ax_err.set(ylabel="magnitude error (%)")
        ax_phase.set(xlabel="frequency (Hz)", ylabel="phase error (deg)", xscale="log")
        ax_mag.legend(fontsize=7)
        ax_err.legend(fontsize=7)
        for ax in (ax_mag, ax_err, ax_phase):
            ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        plotting.save_figure(fig, folder / f"frf_{name}.png", dpi=130)


def plot_psds(random_result, folder, filename):
    plt = plotting.pyplot()

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    freq, low, high = random_result["band_freq_hz"], *random_result["band"]
    full = random_result["freq_hz"]
    band = (full >= 5.0) & (full <= 3000.0)
    for ax, name in zip(axes.ravel(), CHANNELS):
        solved = random_result["frequency"][name][:, 0]
        ax.fill_between(freq, low * solved, high * solved, color="0.8", label="95 % band of the Welch estimate")
        ax.loglog(freq, solved, "k-", lw=1, label="frequency solver")
        ax.loglog(freq, random_result["welch"][name][band, 0], "C1-", lw=0.6, label="time domain (Welch)")
        ax.set(title=name, xlabel="frequency (Hz)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    plotting.save_figure(fig, folder / filename, dpi=130)


_MODEL = None   # the model of the worker processes (inherited by fork)


def _run(task):
    """One run of the script on `_MODEL`: ("linear", step, period, periods, integrator, scheme) or
    ("random", step, duration, friction, contact)."""
    kind, *options = task
    if kind == "linear":
        step, period, periods, integrator, scheme = options
        return linear_crosscheck(_MODEL, step, period, periods, 2000.0, progress=False, integrator=integrator,
                                 scheme=scheme)
    step, duration, friction, contact = options
    return random_crosscheck(_MODEL, step, duration, friction, contact, progress=False)


def run_all(model, tasks, jobs):
    """The results of `_run` for each task, in order; the longest (random) runs start first."""
    global _MODEL
    _MODEL = model
    order = sorted(range(len(tasks)), key=lambda i: tasks[i][0] != "random")
    if jobs <= 1:
        results = {i: _run(tasks[i]) for i in order}
    else:
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            futures = {i: pool.submit(_run, tasks[i]) for i in order}
            results = {i: future.result() for i, future in futures.items()}
    return [results[i] for i in range(len(tasks))]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="refined_300kmh")
    parser.add_argument("--rail", default="beam", choices=("solid", "beam"))
    parser.add_argument("--support", default="point", choices=("surface", "point"))
    parser.add_argument("--step", type=float, help="time step, s (default: the model's default_step_s)")
    parser.add_argument("--period", type=float, default=0.2, help="multisine period, s")
    parser.add_argument("--periods", type=int, default=6, help="periods simulated after the fade-in (the lightly damped wheelset modes need ~1 s to settle)")
    parser.add_argument("--random-duration", type=float, default=10.0, help="random runs, simulated s")
    parser.add_argument("--skip-random", action="store_true")
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)), help="processes (default: cores)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "output" / "crosscheck")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    model = Simulation(args.scenario, rail_model=args.rail, support=args.support).model
    args.step = args.step or default_step_s(model, ACCURATE[0])
    try:                # generalized-alpha at the same step where its step check allows it, else at its own default
        check_step(model, args.step, "generalized-alpha")
        second_order = args.step
    except InputError:
        second_order = default_step_s(model, "generalized-alpha")
    summary = {"scenario": args.scenario, "rail": args.rail, "support": args.support, "step_s": args.step}
    tasks = [("linear", step, args.period, args.periods, integrator, scheme)
             for step, integrator, scheme in ((args.step, *ACCURATE), (second_order, "generalized-alpha", "gl"),
                                              (second_order / 2, "generalized-alpha", "gl"))]
    if not args.skip_random:
        tasks += [("random", args.step, args.random_duration, False, "linear"),
                  ("random", args.step, args.random_duration, True, "nonlinear")]
    results = run_all(model, tasks, args.jobs)
    runs = results[:3]
    plot_frfs(runs, args.out)
    summary["frf"] = {"lines": int(runs[0]["lines_hz"].size), "target": list(FRF_TARGET), "runs": [
        {"integrator": run["integrator"], "scheme": run["scheme"], "engine": run["engine"], "step_s": run["step_s"],
         "errors_vs_frequency_solver": run["errors_continuous"],
         "errors_vs_discrete_frequency_solver": run["errors_discrete"], "wall_time_s": run["wall_time_s"]}
        for run in runs]}
    # the FD schemes' symbols alone (exact time derivatives) against the continuous law, at the step
    summary["frf"]["fd_scheme_alone"] = {
        scheme: frf_errors(frequency_frfs(model, runs[0]["lines_hz"], args.step, scheme), runs[0]["continuous"],
                           runs[0]["lines_hz"], 2000.0) for scheme in ("gl", "bdf2", "bdf4")}
    # the headline: the default configuration (Newmark + BDF4 on the co-simulation) at the default step
    summary["frf_configuration"] = {"integrator": ACCURATE[0], "scheme": ACCURATE[1], "engine": runs[0]["engine"],
                                    "step_s": args.step}
    summary["max_frf_magnitude_error"] = {k: v["magnitude"] for k, v in runs[0]["errors_continuous"].items()}
    summary["max_frf_phase_error_deg"] = {k: v["phase_deg"] for k, v in runs[0]["errors_continuous"].items()}
    if not args.skip_random:
        linear_random, nonlinear = results[3:]
        plot_psds(linear_random, args.out, "psd_random.png")
        summary["fraction_in_band"] = linear_random["fraction_in_band"]
        summary["welch_band"] = list(linear_random["band"])
        plot_psds(nonlinear, args.out, "psd_nonlinear.png")
        rows = octave_band_ratios(nonlinear)
        summary["nonlinear_octave_band_ratio_db"] = rows
        with open(args.out / "nonlinear_bands.csv", "w") as f:
            f.write("centre_hz," + ",".join(CHANNELS) + "\n")
            for row in rows:
                f.write(f"{row['centre_hz']:g}," + ",".join(f"{row[n]:.3f}" for n in CHANNELS) + "\n")
    summary["wall_time_s"] = time.perf_counter() - started
    write_json(args.out / "crosscheck.json", summary)
    if args.json:
        write_json(args.json, summary)
    for run in runs:
        for label, errors in (("vs frequency solver", run["errors_continuous"]),
                              ("vs discrete frequency solver", run["errors_discrete"])):
            print(f"{run_label(run)}, {label}: " + ", ".join(f"{k} {100 * v['magnitude']:.3g} % / {v['phase_deg']:.3g} deg"
                                                             for k, v in errors.items()))
    if "fraction_in_band" in summary:
        print(f"random: fraction of bins in the 95 % band {summary['fraction_in_band']:.3f}")


if __name__ == "__main__":
    main()
