"""Discretisation error of the time domain, from the frequency domain alone.

The frequency solver with the discrete symbols of a time integrator is that integrator's exact steady
state (`cvts_mbs.solvers.frequency.solve_frequency` with ``dt`` and ``spectral_radius``: generalized-alpha's
steady-state symbols of velocity and acceleration, `integrator_symbols`, and the FD scheme's symbol,
`cvts_mbs.elements.grunwald.discrete_symbol`; with ``spectral_radius=None`` the FD symbol alone, with exact
time derivatives). Against the continuous solution (i omega, (i omega)^alpha) this gives the discretisation
error of any (rho_inf, FD scheme, step h) without a time-domain run. Tabulated here, for the linear model of
the cross-check (Berg friction off, Hertz linearised): generalized-alpha rho_inf in {0.9, 1.0} (1.0 is the
trapezoidal rule: period error only) x FD scheme {GL, BDF2} x h, and each FD scheme alone; and, for larger
steps (RK4's: its own error is far below the FD scheme's, so "alone" is what it sees, up to the stages'
interpolation of the FD history), the higher-order schemes BDF2, BDF3 and BDF4 alone at h up to 4e-5 s, on

* ``beam``: the cross-check model (beam rail on point pads, `validation/crosscheck.py`);
* ``refined``: the refined model (solid rail on surface pads).

Error measure: that of `cvts_mbs.crosscheck.frf_errors` (largest | |H_d| / |H| - 1 | and largest
|angle(H_d / H)|, deg, over the entries with |H| >= `SIGNIFICANT` x the output's largest |H|, lines up to
2 kHz, per output: wheel-rail force, bogie, wheelset and rail accelerations, all channels), taken continuously
in frequency. The relative error is largest in narrow dips of the FRFs (where the responses to the delayed
inputs of the wheels nearly cancel), far narrower than a line spacing one can afford (measured: 0.01-0.05 Hz),
while the complex FRFs stay smooth through them. So both FRFs are solved on lines 1-2000 Hz ``--spacing``
apart, interpolated by cubic splines (complex) and compared on a ``--dense`` grid. Check: the same from every
second line (twice the spacing). Also, as validation/crosscheck.py sees it: `frf_errors` at its 400
multisine lines (5 Hz apart), which fall on the grid.

Answers: the largest step of the list for which (a) rho_inf = 0.9 + BDF2 and (b) rho_inf = 1.0 + BDF2 meet
2 % / 2 deg on all four outputs (and per output); the same for BDF2, BDF3 and BDF4 alone; the orders in h
(least-squares over the steps, and local between the two smallest) and the step where the local order
reaches the target; where each largest error sits (frequency, channel, depth of the dip).

    python validation/step_accuracy.py [--models beam refined] [--spacing 0.25] [--dense 0.002] [--jobs 1]
        [--out validation/output/step_accuracy]

Writes ``step_accuracy.json``, ``step_accuracy.md`` and ``step_accuracy_<model>.png`` into the output folder.
"""

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.interpolate import CubicSpline  # noqa: E402

from cvts_mbs import plotting  # noqa: E402
from cvts_mbs.crosscheck import CHANNELS, SIGNIFICANT, frequency_frfs, frf_errors  # noqa: E402
from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.model import build_model, load_scenario  # noqa: E402

#: Model name -> `load_scenario` keywords (scenario ``refined_300kmh``).
MODELS = {"beam": {"rail_model": "beam", "support": "point"}, "refined": {}}
#: Time steps, s.
STEPS_S = (1e-5, 5e-6, 4e-6, 2.5e-6, 2e-6)
#: Generalized-alpha spectral radii rho_inf (None: the FD symbol alone, exact time derivatives).
RADII = (0.9, 1.0, None)
SCHEMES = ("gl", "bdf2")
#: The FD schemes alone (exact time derivatives, as RK4 nearly is) at the larger steps `LARGE_STEPS_S`, s.
HIGH_ORDER_SCHEMES = ("bdf2", "bdf3", "bdf4")
LARGE_STEPS_S = (1e-5, 2e-5, 2.5e-5, 3e-5, 4e-5)
#: Colour of each FD scheme in the plot.
COLOURS = {"gl": "C0", "bdf2": "C3", "bdf3": "C2", "bdf4": "C1"}
#: Target: relative magnitude error, phase error (deg), up to `F_MAX_HZ`.
TARGET = (0.02, 2.0)
F_MAX_HZ = 2000.0
#: The configurations asked about: (label, rho_inf, scheme).
QUESTIONS = (("a", 0.9, "bdf2"), ("b", 1.0, "bdf2"))
#: The multisine lines of validation/crosscheck.py (period 0.2 s), Hz: `frf_errors` there as well.
CROSSCHECK_LINES_HZ = np.arange(5.0, F_MAX_HZ + 1.0, 5.0)
#: Points of the dense grid per evaluation pass (bounds the temporaries).
CHUNK = 40_000
#: Half-width of the window that defines an error location's local level, Hz.
LOCAL_HZ = 10.0

_MODEL = None   # the model of the worker processes (inherited by fork)


def family(radius, scheme):
    """Name of a configuration family: ``"rho 0.9, BDF2"`` or ``"BDF2 alone"``."""
    return f"{scheme.upper()} alone" if radius is None else f"rho {radius:g}, {scheme.upper()}"


def _solve(task):
    lines, step, scheme, radius = task
    return frequency_frfs(_MODEL, lines, step, scheme, radius)


def solve_all(model, lines, tasks, jobs):
    """FRFs (`frequency_frfs`) of the (step_s, scheme, spectral_radius) ``tasks`` at the lines, Hz."""
    global _MODEL
    _MODEL = model
    work = [(lines, *task) for task in tasks]
    if jobs <= 1:
        return [_solve(task) for task in work]
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
        return list(pool.map(_solve, work))


def dense_errors(lines, reference, estimates, dense_hz):
    """`frf_errors`' measure, taken on a dense grid between the lines by cubic-spline interpolation.

    Parameters
    ----------
    lines : (n_lines,) frequencies, Hz (increasing; up to `F_MAX_HZ`)
    reference : name -> (n_lines, k) complex FRFs, the continuous solution
    estimates : list of such dicts, the discrete solutions
    dense_hz : spacing of the dense grid, Hz

    Returns
    -------
    list (one per estimate) of dict
        name -> ``magnitude`` (max | |H_d| / |H| - 1 |), ``phase_deg`` (max |angle(H_d / H)|, deg), and where:
        ``magnitude_hz``, ``phase_hz``, ``channel`` (of the magnitude error), ``level`` (|H| there over the
        output's largest |H|), ``local_level`` (over the channel's largest |H| within `LOCAL_HZ`).
    """
    dense = np.arange(lines[0], lines[-1] + dense_hz / 2, dense_hz)
    chunks = np.array_split(dense, int(np.ceil(dense.size / CHUNK)))
    out = [{} for _ in estimates]
    for name, ref_lines in reference.items():
        ref_spline = CubicSpline(lines, ref_lines, axis=0)
        splines = [CubicSpline(lines, estimate[name], axis=0) for estimate in estimates]
        peak = max(np.abs(ref_spline(x)).max() for x in chunks)
        best = np.zeros((len(estimates), 2))
        where = np.zeros((len(estimates), 4))         # magnitude_hz, phase_hz, channel, |H|
        for x in chunks:
            ref = ref_spline(x)
            significant = np.abs(ref) >= SIGNIFICANT * peak
            for k, spline in enumerate(splines):
                ratio = spline(x) / ref
                magnitude = np.where(significant, np.abs(np.abs(ratio) - 1), 0.0)
                phase = np.where(significant, np.degrees(np.abs(np.angle(ratio))), 0.0)
                i, j = np.unravel_index(magnitude.argmax(), magnitude.shape)
                if magnitude[i, j] > best[k, 0]:
                    best[k, 0], where[k, [0, 2, 3]] = magnitude[i, j], (x[i], j, abs(ref[i, j]))
                i = np.unravel_index(phase.argmax(), phase.shape)[0]
                if phase.max() > best[k, 1]:
                    best[k, 1], where[k, 1] = phase.max(), x[i]
        for k in range(len(estimates)):
            channel = int(where[k, 2])
            near = np.abs(lines - where[k, 0]) <= LOCAL_HZ
            out[k][name] = {"magnitude": best[k, 0], "phase_deg": best[k, 1], "magnitude_hz": where[k, 0],
                            "phase_hz": where[k, 1], "channel": channel, "level": where[k, 3] / peak,
                            "local_level": where[k, 3] / np.abs(ref_lines[near, channel]).max()}
    return out


def meets(errors):
    """Whether every output meets `TARGET`."""
    return all(e["magnitude"] <= TARGET[0] and e["phase_deg"] <= TARGET[1] for e in errors.values())


def fit_order(rows):
    """Orders of one family's errors in h, per output and measure: ``fit`` the least-squares slope of
    log err on log h over all steps, ``local`` the slope between the two smallest steps (asymptotic); and
    ``step_at_target_s``, where err(h_min) (h / h_min)^local meets the target (smallest over outputs and
    measures).
    """
    rows = sorted(rows, key=lambda row: row["step_s"])
    log_h = np.log([row["step_s"] for row in rows])
    orders, steps = {}, []
    for name in CHANNELS:
        orders[name] = {}
        for measure, target in zip(("magnitude", "phase_deg"), TARGET):
            log_e = np.log([row["errors"][name][measure] for row in rows])
            local = (log_e[1] - log_e[0]) / (log_h[1] - log_h[0])
            orders[name][measure] = {"fit": np.polyfit(log_h, log_e, 1)[0], "local": local}
            steps.append(np.exp(log_h[0] + (np.log(target) - log_e[0]) / local))
    return {"orders": orders, "step_at_target_s": float(min(steps))}


def relative_change(rows, key):
    """Largest | e_check / e - 1 | over the rows, outputs and both measures: over all of them, and over the
    errors below 10 x the target (those that decide)."""
    changes = [(abs(row[key][name][m] / row["errors"][name][m] - 1), row["errors"][name][m] <= 10 * target)
               for row in rows for name in CHANNELS for m, target in zip(("magnitude", "phase_deg"), TARGET)]
    return {"all": max(c for c, _ in changes), "below_10x_target": max((c for c, keep in changes if keep), default=0.0)}


def largest_steps(rows, key="errors"):
    """Largest step of each family meeting `TARGET` per output (None: none) and on all outputs (``all``)."""
    out = {}
    for row in rows:
        steps = out.setdefault(row["family"], {name: None for name in [*CHANNELS, "all"]})
        passed = {name: e["magnitude"] <= TARGET[0] and e["phase_deg"] <= TARGET[1] for name, e in row[key].items()}
        passed["all"] = all(passed.values())
        for name, ok in passed.items():
            if ok and (steps[name] is None or row["step_s"] > steps[name]):
                steps[name] = row["step_s"]
    return out


def study(name, spacing, dense_hz, jobs):
    """All configurations on one model: errors, the spacing check, orders, the largest admissible steps.

    Parameters
    ----------
    name : key of `MODELS`
    spacing : line spacing, Hz (a divisor of 1 Hz and of the cross-check's 5 Hz lines)
    dense_hz : spacing of the interpolated comparison, Hz
    jobs : worker processes of the frequency solves

    Returns
    -------
    dict : the model's part of ``step_accuracy.json``
    """
    started = time.perf_counter()
    model = build_model(load_scenario("refined_300kmh", **MODELS[name]))
    lines = np.arange(1.0, F_MAX_HZ + spacing / 2, spacing)
    at_crosscheck = np.flatnonzero(np.isin(lines, CROSSCHECK_LINES_HZ))
    tasks = [(h, s, r) for r in RADII for s in SCHEMES for h in STEPS_S]
    tasks += [task for task in ((h, s, None) for s in HIGH_ORDER_SCHEMES for h in LARGE_STEPS_S) if task not in tasks]
    reference, *discrete = solve_all(model, lines, [(None, "gl", None)] + tasks, jobs)
    errors = dense_errors(lines, reference, discrete, dense_hz)
    coarse = dense_errors(lines[::2], {k: v[::2] for k, v in reference.items()},
                          [{k: v[::2] for k, v in d.items()} for d in discrete], dense_hz)
    sub = lambda frf: {k: v[at_crosscheck] for k, v in frf.items()}   # noqa: E731
    rows = [{"family": family(r, s), "spectral_radius": r, "scheme": s, "step_s": h, "errors": e,
             "errors_twice_spacing": c, "meets_target": meets(e),
             "errors_crosscheck_lines": frf_errors(sub(d), sub(reference), lines[at_crosscheck], F_MAX_HZ)}
            for (h, s, r), e, c, d in zip(tasks, errors, coarse, discrete)]
    families = list(dict.fromkeys(row["family"] for row in rows))
    fits = {f: fit_order([row for row in rows if row["family"] == f]) for f in families}
    steps, steps_crosscheck = largest_steps(rows), largest_steps(rows, "errors_crosscheck_lines")
    def answer(fam):
        return {"family": fam, "largest_step_s": steps[fam]["all"],
                "largest_step_crosscheck_lines_s": steps_crosscheck[fam]["all"],
                "step_at_target_from_fit_s": fits[fam]["step_at_target_s"]}

    answers = {label: answer(family(r, s)) for label, r, s in QUESTIONS}
    answers.update({scheme: answer(family(None, scheme)) for scheme in HIGH_ORDER_SCHEMES})
    return {"scenario": "refined_300kmh", **MODELS[name], "spacing_hz": spacing, "dense_hz": dense_hz,
            "lines": int(lines.size), "configurations": rows, "fits": fits, "largest_steps": steps,
            "largest_steps_crosscheck_lines": steps_crosscheck, "answers": answers,
            "change_twice_spacing": relative_change(rows, "errors_twice_spacing"),
            "wall_time_s": time.perf_counter() - started}


def cell(errors):
    """``"m % / p deg"`` of one output's errors."""
    return f"{100 * errors['magnitude']:.3g} % / {errors['phase_deg']:.3g} deg"


def table(header, rows):
    """Markdown table lines."""
    return ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"] + ["| " + " | ".join(r) + " |" for r in rows]


def markdown(results):
    """``step_accuracy.md``: per model the errors of every configuration, the largest admissible steps, the
    orders and where the largest errors sit."""
    names = list(CHANNELS)
    step = lambda h: "none" if h is None else f"{h:g}"   # noqa: E731
    out = [f"# Discretisation error of the time domain against the continuous frequency solution, to {F_MAX_HZ:g} Hz",
           "", f"validation/step_accuracy.py. Linear model (Berg off, Hertz linearised). Largest magnitude / phase "
           f"error over the entries >= {SIGNIFICANT:g} x the output's largest |H| (all channels); target "
           f"{100 * TARGET[0]:g} % / {TARGET[1]:g} deg. Continuous in frequency: FRFs interpolated (cubic splines, "
           "complex) between the lines and compared on a dense grid; also at the 400 multisine lines of "
           "validation/crosscheck.py (5 Hz apart, `frf_errors`).", ""]
    for model, result in results.items():
        change = result["change_twice_spacing"]
        out += [f"## {model}: {result.get('rail_model', 'solid')} rail, {result.get('support', 'surface')} pads", "",
                f"{result['lines']} lines, {result['spacing_hz']:g} Hz apart, compared every "
                f"{result['dense_hz']:g} Hz. "
                f"Check, from every second line ({2 * result['spacing_hz']:g} Hz): largest change of an error "
                f"{100 * change['below_10x_target']:.2g} % over the errors below 10 x the target, "
                f"{100 * change['all']:.2g} % over all. Wall time {result['wall_time_s']:.0f} s.", ""]
        out += table(["configuration", "h (s)", *names, "meets"],
                     [[row["family"], f"{row['step_s']:g}", *(cell(row["errors"][n]) for n in names),
                       "yes" if row["meets_target"] else "no"] for row in result["configurations"]])
        out += ["", "The same at the cross-check's 5 Hz lines, the FD schemes alone (exact time derivatives):", ""]
        out += table(["configuration", "h (s)", *names, "meets"],
                     [[row["family"], f"{row['step_s']:g}", *(cell(row["errors_crosscheck_lines"][n]) for n in names),
                       "yes" if meets(row["errors_crosscheck_lines"]) else "no"]
                      for row in result["configurations"] if row["spectral_radius"] is None])
        for title, key in (("continuous in frequency", "largest_steps"),
                           ("at the cross-check's 5 Hz lines", "largest_steps_crosscheck_lines")):
            out += ["", f"Largest step of the list (s) meeting the target, {title}, per output and on all four:", ""]
            out += table(["configuration", *names, "all"],
                         [[f, *(step(s[n]) for n in [*names, "all"])] for f, s in result[key].items()])
        out += ["", "Orders in h, magnitude / phase: least-squares fit over the steps; in brackets the local order "
                "between the two smallest steps; and the step where the local order extrapolates to the target:", ""]
        out += table(["configuration", *names, "h at target (s)"],
                     [[f, *(" / ".join(f"{o[m]['fit']:.2f} ({o[m]['local']:.2f})" for m in ("magnitude", "phase_deg"))
                            for o in (fit["orders"][n] for n in names)), f"{fit['step_at_target_s']:.2g}"]
                      for f, fit in result["fits"].items()])
        out += ["", "Where the largest magnitude error sits: frequency, channel, |H| there over the output's largest "
                f"and over the channel's largest within {LOCAL_HZ:g} Hz (small: a dip); frequency of the largest "
                "phase error. Channel k of the force, wheelset and rail: wheelset k // 2 + 1, right (k even) or "
                "left; of the bogie: front (0), rear (1).", ""]
        out += table(["configuration", "h (s)", *names],
                     [[row["family"], f"{row['step_s']:g}", *(
                         f"{e['magnitude_hz']:.1f} Hz ch {e['channel']}, {e['level']:.1e}, {e['local_level']:.1e}; "
                         f"{e['phase_hz']:.1f} Hz" for e in (row["errors"][n] for n in names))]
                      for row in result["configurations"]])
        seconds = lambda h: "none" if h is None else f"{h:g} s"   # noqa: E731
        out += [""] + [f"**({label})** {a['family']}: largest step of the list meeting the target on all four "
                       f"outputs: {seconds(a['largest_step_s'])} continuous in frequency, "
                       f"{seconds(a['largest_step_crosscheck_lines_s'])} at the cross-check's lines; the local order "
                       f"reaches the target at "
                       f"{a['step_at_target_from_fit_s']:.2g} s." for label, a in result["answers"].items()] + [""]
    return "\n".join(out)


def plot(result, path):
    """Errors against the step, log-log: magnitude (top) and phase (bottom) per output, one line per
    configuration family (colour: FD scheme; line: rho_inf 0.9 solid, 1.0 dashed, FD alone dotted), with the
    target."""
    plt = plotting.pyplot()
    fig, axes = plt.subplots(2, len(CHANNELS), figsize=(15, 7), sharex=True)
    styles = {0.9: ("-", "o"), 1.0: ("--", "s"), None: (":", "^")}
    ticks = [1e6 * h for h in sorted({*STEPS_S, *LARGE_STEPS_S})]
    for column, name in enumerate(CHANNELS):
        for fam in result["fits"]:
            rows = sorted((row for row in result["configurations"] if row["family"] == fam), key=lambda row: row["step_s"])
            line, marker = styles[rows[0]["spectral_radius"]]
            style = {"color": COLOURS[rows[0]["scheme"]], "ls": line, "marker": marker, "ms": 4, "mfc": "none",
                     "label": fam}
            steps = [1e6 * row["step_s"] for row in rows]
            axes[0, column].loglog(steps, [100 * row["errors"][name]["magnitude"] for row in rows], **style)
            axes[1, column].loglog(steps, [row["errors"][name]["phase_deg"] for row in rows], **style)
        axes[0, column].axhline(100 * TARGET[0], color="0.4", ls="-.", lw=1, label="target")
        axes[1, column].axhline(TARGET[1], color="0.4", ls="-.", lw=1)
        axes[0, column].set(title=name, ylabel="magnitude error (%)")
        axes[1, column].set(xlabel="time step h (us)", ylabel="phase error (deg)")
    for ax in axes.ravel():
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(plt.NullFormatter())
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{result.get('rail_model', 'solid')} rail, {result.get('support', 'surface')} pads: largest error "
                 f"to {F_MAX_HZ:g} Hz against the continuous solution")
    fig.tight_layout()
    plotting.save_figure(fig, path, dpi=120)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--spacing", type=float, default=0.25, help="line spacing, Hz")
    parser.add_argument("--dense", type=float, default=2e-3, help="spacing of the interpolated comparison, Hz")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes of the frequency solves")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "output" / "step_accuracy")
    args = parser.parse_args(argv)
    if not (1 / args.spacing).is_integer():
        parser.error("--spacing: a divisor of 1 Hz (so that the cross-check's lines lie on the grid)")
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results = {}
    for name in args.models:
        results[name] = study(name, args.spacing, args.dense, args.jobs)
        plot(results[name], args.out / f"step_accuracy_{name}.png")
        print(f"{name}: {results[name]['answers']} ({results[name]['wall_time_s']:.0f} s)", flush=True)
    summary = {"target": list(TARGET), "f_max_hz": F_MAX_HZ, "steps_s": list(STEPS_S),
               "large_steps_s": list(LARGE_STEPS_S), "significant": SIGNIFICANT,
               "models": results, "wall_time_s": time.perf_counter() - started}
    write_json(args.out / "step_accuracy.json", summary)
    (args.out / "step_accuracy.md").write_text(markdown(results))
    print(f"wall time {summary['wall_time_s']:.0f} s")


if __name__ == "__main__":
    main()
