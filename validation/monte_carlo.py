"""Monte Carlo of the time domain against the frequency solver: the mean Welch PSD over N irregularity seeds
against the pseudo-excitation PSD, its scatter narrowing as 1/sqrt(N).

The runs are one `cvts_mbs.sweep` (a ``seed`` axis of `SEEDS` seeds, the time-domain run only, full results kept):
refined_300kmh on the fast model (beam rails on point pads, modes to 1.5 kHz), nonlinear Hertz and Berg friction,
h = 1e-5 s, `FADE_IN_S` + `ANALYSED_S` simulated per seed. Each run's Welch PSD (Hann, `SEGMENT_S` segments,
50 % overlap, after the fade-in) of the wheel-rail force and the rail acceleration at wheel 1 (right) is divided
by the frequency solver's PSD (friction equivalent-linearised) as that estimate sees it, averaged over the
window's spectral kernel (`welch_expectation`), at the Welch bins of `BAND_HZ` whose PSD is at least
`SIGNIFICANT` of the largest.

A Welch estimate of K_eq equivalent independent segments scatters by 1/sqrt(K_eq) (relative standard deviation;
Welch 1967, the overlap's correlation from the window); the mean of N independent seeds by 1/sqrt(N K_eq): its
95 % band is the chi-square band of 2 N K_eq degrees of freedom. Measured:

- the seed-to-seed scatter s1: the rms over the bins of the standard deviation over all seeds of each run's PSD
  over the all-seed mean (against 1/sqrt(K_eq));
- for N = 4, 8 the scatter between the N-seed means of the disjoint groups (the rms over the bins of their
  standard deviation, relative to the all-seed mean): the narrowing itself, against s1/sqrt(N);
- for N = 4, 8, 16 (the seeds split into disjoint groups of N): the scatter of the N-seed mean against the
  pseudo-excitation PSD (the rms over the bins of ratio - 1, averaged over the groups), its random part s1/sqrt(N)
  and what is left, sqrt(scatter^2 - s1^2 / N): the systematic difference of the two solvers (the friction's
  equivalent linearisation, the discrete pads' parametric excitation, the short record's leakage), which does
  not narrow; the fraction of the bins inside the N-seed band.

    python validation/monte_carlo.py [--out validation/output/monte_carlo] [--runs out/monte_carlo] [--workers 2]

Writes monte_carlo.json and monte_carlo.png into --out; the runs (a resumable sweep folder, ~20 MB per seed) into
--runs.
"""

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

from cvts_mbs import plotting  # noqa: E402
from cvts_mbs.crosscheck import CHANNELS, welch_band  # noqa: E402
from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.results import read_time_results  # noqa: E402
from cvts_mbs.simulation import Simulation  # noqa: E402
from cvts_mbs.solvers.time_domain import FADE_IN_S  # noqa: E402
from cvts_mbs.sweep import CASES_FOLDER, Sweep  # noqa: E402

#: The fast model: beam rails on point pads, modes to 1.5 kHz.
FAST = {"rail_model": "beam", "support": "point", "track.beam_rail_modes_f_max_hz": 1500.0,
        "wheelset_modes_f_max_hz": 1500.0}
SEEDS = 16
GROUP_SIZES = (4, 8, 16)
#: Analysed record after the fade-in and the Welch segment, s (bins every 1 / SEGMENT_S Hz).
ANALYSED_S, SEGMENT_S = 0.2, 0.1
#: Compared bins, Hz (above the leakage of the spectrum's steep low end, below the modes' 1.5 kHz).
BAND_HZ = (20.0, 1000.0)
#: Bins whose frequency-solver PSD is below this fraction of the channel's largest are left out.
SIGNIFICANT = 1e-3
#: Compared outputs and their column (wheel 1, right).
OUTPUTS = ("wheel_rail_force", "rail_acc")
COLUMN = 0


def sweep_table(friction=True):
    """The sweep file (as a table) of the runs; ``friction`` False: the Berg friction off in both solvers."""
    return {"name": "monte_carlo", "scenario": "refined_300kmh", "overrides": FAST,
            "axes": {"seed": {"range": [1, SEEDS + 1]}},
            "analysis": {"analyses": ["simulate"], "duration_s": FADE_IN_S + ANALYSED_S, "full_results": True,
                         "friction": friction}}


def equivalent_segments(n_samples, segment):
    """K_eq of a Welch estimate (Hann, 50 % overlap) of ``n_samples``: K / (1 + 2 (1 - 1/K) rho), rho the squared
    overlap correlation of neighbouring segments (segments two apart do not overlap; Welch 1967)."""
    window = scipy.signal.get_window("hann", segment)
    step = segment // 2
    count = (n_samples - segment) // step + 1
    rho = (np.sum(window[step:] * window[:segment - step]) / np.sum(window**2)) ** 2
    return count / (1 + 2 * (1 - 1 / count) * rho)


def welch(result, name):
    """Welch PSD (bins Hz, PSD) of one output's `COLUMN` after the fade-in."""
    kind, key = CHANNELS[name]
    sample_s = float(result.time_s[1] - result.time_s[0])
    values = getattr(result, kind)[key][int(round(FADE_IN_S / sample_s)):, COLUMN]
    segment = int(round(SEGMENT_S / sample_s))
    return scipy.signal.welch(values - values.mean(), fs=1.0 / sample_s, window="hann", nperseg=segment,
                              noverlap=segment // 2), values.size, segment


def welch_expectation(simulation, bins_hz, name, friction, segment, sample_s):
    """The frequency solver's PSD of ``name`` as a Welch estimate of ``segment``-sample Hann segments sees it: its
    expected value, the PSD averaged over the window's spectral kernel |W(f - f_k)|^2 around each bin f_k
    (solved on a grid 16 times finer than the bins, over the band widened by 4 bins each side). Narrow
    antiresonances of the rails' point receptance, deep in the PSD, are filled so by the estimate itself."""
    spacing = 1.0 / (segment * sample_s)
    fine = np.arange(max(bins_hz[0] - 4 * spacing, spacing / 16), bins_hz[-1] + 4 * spacing, spacing / 16)
    psd = simulation.frequency(friction=friction, freq_hz=fine).psd[name][:, COLUMN]
    n_fft = 64 * segment
    kernel = np.abs(np.fft.fft(scipy.signal.get_window("hann", segment), n_fft)) ** 2
    offsets = np.fft.fftfreq(n_fft, sample_s)
    order = np.argsort(offsets)
    weights = np.interp(fine[None, :] - np.asarray(bins_hz)[:, None], offsets[order], kernel[order], left=0, right=0)
    return weights @ psd / weights.sum(axis=1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "output" / "monte_carlo")
    parser.add_argument("--runs", type=Path, default=Path("out") / "monte_carlo")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-friction", action="store_true",
                        help="Berg friction off in both solvers (separates the friction's equivalent linearisation)")
    args = parser.parse_args()
    started = time.perf_counter()
    sweep = Sweep(sweep_table(not args.no_friction), args.runs)
    summary = sweep.run(workers=args.workers)
    if summary["cases_done"] != SEEDS:
        raise SystemExit(f"{summary['cases_done']} of {SEEDS} runs done: see {summary['dataset']}")
    runs = [read_time_results(args.runs / CASES_FOLDER / f"{case.key}.time.h5") for case in sweep.cases]
    report = {"seeds": SEEDS, "friction": not args.no_friction, "analysed_s": ANALYSED_S, "segment_s": SEGMENT_S, "band_hz": BAND_HZ,
              "column": "wheelset 1 right", "sweep_wall_s": summary["wall_time_s"], "outputs": {}}
    plt = plotting.pyplot()
    fig, axes = plt.subplots(2, len(OUTPUTS), figsize=(11, 7))
    for column, name in enumerate(OUTPUTS):
        estimates = [welch(run, name) for run in runs]
        (freq, _), n_samples, segment = estimates[0]
        psd = np.array([p for (_, p), _, _ in estimates])           # (seeds, bins)
        band = (freq >= BAND_HZ[0]) & (freq <= BAND_HZ[1])
        sample_s = float(runs[0].time_s[1] - runs[0].time_s[0])
        reference = welch_expectation(Simulation(sweep.cases[0].spec, progress=False), freq[band], name,
                                      not args.no_friction, segment, sample_s)
        kept = reference >= SIGNIFICANT * reference.max()
        ratio = psd[:, band][:, kept] / reference[kept]               # (seeds, kept bins)
        k_eq = equivalent_segments(n_samples, segment)
        seed_scatter = float(np.sqrt(np.mean(np.var(ratio / ratio.mean(axis=0), axis=0, ddof=1))))
        rows = []
        for size in GROUP_SIZES:
            means = ratio[:SEEDS // size * size].reshape(SEEDS // size, size, -1).mean(axis=1)   # (groups, bins)
            scatter = float(np.mean(np.sqrt(np.mean((means - 1) ** 2, axis=1))))
            low, high = welch_band(size * k_eq)
            spread = means / ratio.mean(axis=0)
            between = float(np.sqrt(np.mean(np.var(spread, axis=0, ddof=1)))) if len(means) > 1 else float("nan")
            rows.append({"n_seeds": size, "groups": SEEDS // size, "scatter": scatter, "between_groups": between,
                         "random_part": seed_scatter / np.sqrt(size), "predicted_random": 1 / np.sqrt(size * k_eq),
                         "systematic_part": float(np.sqrt(max(scatter**2 - seed_scatter**2 / size, 0.0))),
                         "band_95": [low, high], "fraction_in_band": float(np.mean((means >= low) & (means <= high)))})
            line, = axes[0, column].semilogx(freq[band][kept], means[0], lw=0.9, label=f"N = {size}")
            axes[0, column].fill_between(freq[band][kept], low, high, color=line.get_color(), alpha=0.12, lw=0)
        report["outputs"][name] = {"bins": int(kept.sum()), "k_equivalent": k_eq, "seed_scatter": seed_scatter,
                                   "seed_scatter_predicted": 1 / np.sqrt(k_eq), "groups": rows}
        ax = axes[0, column]
        ax.axhline(1.0, color="k", lw=0.6)
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
        ax.set_title(f"{name} (wheel 1 right): mean Welch / pseudo-excitation PSD, 95 % bands", fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("ratio")
        ax.legend(fontsize=8)
        sizes = np.array(GROUP_SIZES)
        ax = axes[1, column]
        ax.loglog(sizes, [r["scatter"] for r in rows], "o-", label="mean against the frequency solver")
        ax.loglog(sizes, [r["random_part"] for r in rows], "s-", label="random part s1 / sqrt(N)")
        ax.loglog(sizes, [r["between_groups"] for r in rows], "x", ms=9, label="between the groups' means")
        ax.loglog(sizes, [r["predicted_random"] for r in rows], "k--", label="1 / sqrt(N K_eq)")
        ax.loglog(sizes, [r["systematic_part"] for r in rows], "^:", label="systematic part")
        ax.set_xticks(sizes, [str(s) for s in sizes])
        ax.set_xlabel("seeds N")
        ax.set_ylabel("rms relative scatter over the bins")
        ax.legend(fontsize=8)
    fig.suptitle(f"Monte Carlo: refined_300kmh, beam rail, point pads, {SEEDS} seeds x {ANALYSED_S:g} s", fontsize=10)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    plotting.save_figure(fig, args.out / "monte_carlo.png")
    report["wall_time_s"] = time.perf_counter() - started
    write_json(args.out / "monte_carlo.json", report)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
