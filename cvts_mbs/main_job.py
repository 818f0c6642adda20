"""``cvts-mbs run``: the main job, one scenario through both solvers with the cross-checks.

Stages (a printed line each, with its wall time):

1. ``modes``: the modal bases of rails and wheelsets (computed, or loaded from the cache) and the
   coupled model; static equilibrium;
2. ``frequency``: steady-state FRFs and pseudo-excitation PSDs (paper §2.3) over the scenario's band
   (1-5000 Hz) at its step, Berg friction equivalent-linearised -> ``frequency.h5``;
3. ``time_domain``: a run from the static state under a seeded sample of the scenario's German
   spectrum, nonlinear Hertz and Berg friction (paper §2.2) -> ``time.h5``, time-history figures;
4. ``random_comparison``: Welch PSDs of that run (after the fade-in) against the frequency solver's
   PSDs at the Welch bins: the fraction of bins, 5 Hz - 3 kHz, inside the 95 % band of the Welch
   estimate (`cvts_mbs.crosscheck.welch_comparison`) -> ``psd.png``;
5. ``crosscheck``: the linear multisine check of the time-domain FRFs against the frequency solver
   (`cvts_mbs.crosscheck.linear_crosscheck`; left out with ``--quick``);
6. ``export``: ``results.mat`` (the main arrays, for MATLAB), ``summary.json``, ``summary.md``.

Without a scenario the job runs the short default: `DEFAULT_SCENARIO` with the beam rail on point
pads and the `SHORT` lengths. A scenario's discrete defects are left out (they belong to
``cvts-mbs simulate``): the random comparison needs a stationary input.
Bad input: `InputError` (exit 2). A stage that fails: `SolverError` naming it (exit 3), with the files
written up to then kept and ``summary.json`` saying which stage failed.
"""

import contextlib
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from .errors import InputError, SolverError

#: Scenario of the short default job.
DEFAULT_SCENARIO = "refined_300kmh"
#: Rail model and support of the short default job (the fastest full-band model: ~2 ms per step).
DEFAULT_RAIL, DEFAULT_SUPPORT = "beam", "point"
#: Highest line of the linear cross-check, Hz (the paper's 2 % / 2 deg target band).
CROSSCHECK_F_MAX_HZ = 2000.0
#: Non-overlapping Welch segments in the analysed record (sets the bin spacing; 95 % band 0.43-1.80).
WELCH_SEGMENTS = 8
#: Finest Welch bin spacing, Hz.
WELCH_FINEST_HZ = 2.0


@dataclasses.dataclass(frozen=True)
class JobLengths:
    """Simulated lengths of a job: time-domain run ``duration_s`` (s, including the 0.05 s fade-in) and
    the multisine cross-check's ``period_s`` (s) and ``periods`` (after the fade-in)."""

    duration_s: float
    period_s: float
    periods: int


#: Short default job (beam rail, point pads, ~2 ms per step): 0.5 s + 0.35 s simulated.
SHORT = JobLengths(duration_s=0.5, period_s=0.1, periods=3)
#: A scenario file (without [simulation] duration_s): 0.5 s + 0.65 s simulated, sized for the refined model
#: (solid rails, 2 x 1009 modes; measured 3.5 ms per step in the random run, 5.3 ms in the multisine run
#: with its tighter Newton tolerances): measured 9 min 11 s on 2 cores (modes cached; computing them adds
#: 10-20 s).
FULL = JobLengths(duration_s=0.5, period_s=0.2, periods=3)
#: Files the job writes into its folder (besides the time-history figures, `plotting.TIME_HISTORY_FILES`).
JOB_FILES = ("frequency.h5", "time.h5", "results.mat", "psd.png", "summary.json", "summary.md")
#: Frequency-solver outputs written and plotted, with their labels and units.
OUTPUTS = {"wheel_rail_force": ("wheel-rail force", "N"), "bogie_acc": ("bogie acceleration", "m/s^2"),
           "wheelset_acc": ("wheelset acceleration", "m/s^2"), "rail_acc": ("rail acceleration", "m/s^2")}


def register(subparsers):
    from .solvers.cli import add_model_arguments

    parser = subparsers.add_parser("run", help="the main job: modes, frequency domain, time domain, cross-checks",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?",
                        help=f"scenario file (models/scenarios/<name>.toml or a path); default: a short "
                             f"{DEFAULT_SCENARIO} job ({DEFAULT_RAIL} rail, {DEFAULT_SUPPORT} support)")
    parser.add_argument("--out", type=Path, help="output folder (default out/<scenario name>, out/default)")
    add_model_arguments(parser)
    parser.add_argument("--duration", type=float, metavar="S",
                        help="time-domain run, simulated s (default: [simulation] duration_s, else "
                             f"{FULL.duration_s:g}; {SHORT.duration_s:g} for the short default)")
    parser.add_argument("--quick", action="store_true", help="leave out the linear multisine cross-check")
    parser.add_argument("--cache-dir", type=Path, help="modal basis cache directory")
    parser.set_defaults(func=run_command)


def run_command(args):
    run_main_job(args.scenario, args.out, rail=args.rail, wheelset=args.wheelset, support=args.support,
                 duration_s=args.duration, quick=args.quick, cache_dir=args.cache_dir, progress=not args.quiet,
                 echo=(lambda line: None) if args.quiet else None)


def run_main_job(scenario=None, out_dir=None, rail=None, wheelset=None, support=None, duration_s=None,
                 quick=False, cache_dir=None, step_s=None, crosscheck=None, overrides=None, progress=True,
                 echo=None):
    """Run the main job and write its files into ``out_dir``.

    Parameters
    ----------
    scenario : scenario file or name; None: the short default (`DEFAULT_SCENARIO`, `DEFAULT_RAIL`,
        `DEFAULT_SUPPORT` unless given, `SHORT` lengths)
    out_dir : output folder; default ``out/<scenario name>`` (``out/default`` for the short default)
    rail, wheelset, support : model options overriding the scenario's ``[options]``
    duration_s : time-domain run, simulated s (default: ``[simulation] duration_s``, else `FULL`)
    quick : leave out the linear multisine cross-check (required with ``running.contacts = "moving"``)
    cache_dir : modal basis cache directory (default ``$CVTS_MBS_CACHE``)
    step_s : time step, s (default: ``[simulation] step_s``, else the model's `default_step_s`)
    crosscheck : (period_s, periods, f_max_hz) of the multisine cross-check (default: the job's lengths,
        `CROSSCHECK_F_MAX_HZ`)
    overrides : scenario keys by dotted name (`cvts_mbs.spec.load_spec`; e.g. smaller models for tests)
    progress : progress bars of the time-domain runs (the stage lines: ``echo``)
    echo : callable taking a stage line (default: print to stdout, flushed)

    Returns
    -------
    dict
        The summary (also ``summary.json``).

    Raises
    ------
    InputError
        Bad input (scenario, options, durations, step).
    SolverError
        A stage failed; its name is in the message and in ``summary.json`` (``failed_stage``).
    """
    from .io import check_outputs
    from .plotting import TIME_HISTORY_FILES
    from .simulation import Simulation, simulation_options
    from .solvers.time_domain import FADE_IN_S

    short = scenario is None
    lengths = SHORT if short else FULL
    if short:
        rail, support = rail or DEFAULT_RAIL, support or DEFAULT_SUPPORT
    sim = Simulation(DEFAULT_SCENARIO if short else scenario, cache_dir=cache_dir, progress=False, rail_model=rail,
                     wheelset_model=wheelset, support=support, **(overrides or {}))   # the job prints its stages
    loaded = sim.scenario
    table_duration = None if short else loaded.simulation.get("duration_s")
    options = simulation_options(loaded, duration_s if duration_s is not None else
                                 (lengths.duration_s if table_duration is None else None), step_s)
    if options["duration_s"] <= 2 * FADE_IN_S:
        raise InputError(f"duration_s: must be > {2 * FADE_IN_S:g} s (twice the profile's fade-in, for the "
                         f"random comparison), got {options['duration_s']:g}")
    if not quick and loaded.spec.running.contacts == "moving":
        raise InputError("running.contacts: must be 'stationary' for the linear cross-check (its linearised contact "
                         "law is the stationary contacts'; leave it out with --quick), got 'moving'")
    period, periods, f_max = crosscheck or (lengths.period_s, lengths.periods, CROSSCHECK_F_MAX_HZ)
    out = Path(out_dir) if out_dir is not None else Path("out") / ("default" if short else loaded.name)
    check_outputs(folders=[("--out", out, JOB_FILES + TIME_HISTORY_FILES)])
    out.mkdir(parents=True, exist_ok=True)
    job = _Job(sim, out, options, progress, echo or _print_flushed, None if quick else (period, periods, f_max))
    job.run()
    return job.summary


class _Job:
    """The stages of one main job; the summary grows stage by stage (and is written if one fails)."""

    def __init__(self, sim, out, options, progress, echo, crosscheck):
        self.sim, self.scenario, self.out, self.options = sim, sim.scenario, out, options
        scenario = sim.scenario
        self.progress, self.echo, self.crosscheck_lengths = progress, echo, crosscheck
        self.names = ["modes", "frequency", "time_domain", "random_comparison"] + \
            (["crosscheck"] if crosscheck else []) + ["export"]
        self.summary = {
            "scenario": scenario.name, "scenario_file": scenario.source_file, "rail_model": scenario.rail_model,
            "wheelset_model": scenario.wheelset_model, "support": scenario.support,
            "speed_m_s": scenario.speed_m_s, "irregularity_level": scenario.irregularity_level,
            "spec_hash": sim.spec.hash, "time_domain_options": options, "stages_done": [], "wall_time_s": {},
            "files": [],
        }
        self.arrays = {}

    @contextlib.contextmanager
    def stage(self, name, label):
        """Print the stage line, time it; on failure record it, write the summary and raise SolverError."""
        index = self.names.index(name) + 1
        self.echo(f"[{index}/{len(self.names)}] {label} ...")
        started = time.perf_counter()
        try:
            yield
        except InputError:
            raise
        except Exception as error:
            self.summary["wall_time_s"][name] = time.perf_counter() - started
            self.summary["failed_stage"] = name
            self.summary["error"] = f"{type(error).__name__}: {error}"
            self.write_summaries()
            raise SolverError(f"stage {name} failed: {error} (files written so far are in {self.out})") from error
        elapsed = time.perf_counter() - started
        self.summary["wall_time_s"][name] = elapsed
        self.summary["stages_done"].append(name)
        self.echo(f"      {name} done in {elapsed:.1f} s")

    def written(self, path):
        self.summary["files"].append(Path(path).name)
        return path

    def run(self):
        started = time.perf_counter()
        with self.stage("modes", "modal bases (computed or from the cache) and coupled model"):
            self.build()
        with self.stage("frequency", "frequency domain: FRFs and PSDs"):
            self.frequency()
        with self.stage("time_domain", f"time domain: {self.options['duration_s']:g} s under the German spectrum"):
            self.time_domain()
        with self.stage("random_comparison", "Welch PSDs of the run against the frequency PSDs"):
            self.random_comparison()
        if self.crosscheck_lengths:
            period, periods, _ = self.crosscheck_lengths
            with self.stage("crosscheck", f"linear multisine cross-check: {periods} x {period:g} s"):
                self.linear_crosscheck()
        self.summary["wall_time_s"]["total"] = time.perf_counter() - started
        with self.stage("export", "MATLAB file and summaries"):
            self.export()

    def build(self):
        from .solvers.time_domain import check_step, default_step_s

        self.model = self.sim.model
        if self.options["step_s"] is None:
            self.options["step_s"] = default_step_s(self.model, self.options["integrator"])
        check_step(self.model, self.options["step_s"], self.options["integrator"])
        static = self.sim.static
        self.summary["model"] = {"n_coordinates": int(self.model.n_q), "n_rail_modes": int(self.model.rail.n_modes),
                                 "n_wheelset_modes": int(self.model.wheelset.n_modes), "rails": 2, "wheelsets": 4}
        self.summary["static_wheel_load_N"] = float(np.mean(static.wheel_loads_N))

    def frequency(self):
        scenario = self.scenario
        self.spectrum = scenario.irregularity_spectrum()
        self.freq_result = result = self.sim.frequency(friction=True)
        freq, solved = result.freq_hz, result.metadata     # `cvts_mbs.simulation.frequency_summary`
        self.summary["frequency"] = {
            "band_hz": [float(freq[0]), float(freq[-1])], "step_hz": scenario.frequency_step_hz,
            **{key: solved[key] for key in ("friction", "rms", "dominant_frequencies_hz", "friction_amplitude_m",
                                            "solve_time_s")}}
        result.save(self.written(self.out / "frequency.h5"))

    def time_domain(self):
        from . import plotting
        from .simulation import time_summary
        from .solvers.time_domain import FADE_IN_S

        options = self.options
        self.time_result = result = self.sim.simulate(
            options["duration_s"], options["step_s"], options["seed"], options["record_every"], irregularity=True,
            defects=(), friction=True, newton_tolerances=options["newton_tolerances"],
            integrator=options["integrator"], fd_scheme=options["fd_scheme"], engine=options["engine"],
            progress=self.progress)
        result.save(self.written(self.out / "time.h5"))
        summary = time_summary(result)
        sample_s = float(result.time_s[1] - result.time_s[0])
        skip = int(round(FADE_IN_S / sample_s))
        summary["rms_after_fade_in"] = {
            name: np.std(getattr(result, kind)[key][skip:], axis=0).tolist()
            for name, (kind, key) in _channels().items()}
        self.summary["time_domain"] = summary
        title = self.title()
        for path in plotting.time_histories(result, self.out, title=title):
            self.written(path)
        if result.status != "completed":
            raise SolverError(f"the run stopped early ({result.status}); the steps up to then are in time.h5")

    def random_comparison(self):
        from .crosscheck import RANDOM_BAND_HZ, welch_comparison
        from .solvers.time_domain import FADE_IN_S

        analysed_s = self.options["duration_s"] - FADE_IN_S
        sample_s = self.options["step_s"] * self.options["record_every"]
        segment = int(round(analysed_s / sample_s)) // WELCH_SEGMENTS     # samples per Welch segment
        resolution = max(WELCH_FINEST_HZ, 1.0 / (segment * sample_s))
        self.welch = welch = welch_comparison(self.model, self.time_result, self.spectrum, friction=True,
                                              skip_s=FADE_IN_S, resolution_hz=resolution)
        self.summary["random_comparison"] = {
            "fraction_in_band": welch["fraction_in_band"], "welch_band": list(welch["band"]),
            "band_hz": list(RANDOM_BAND_HZ), "resolution_hz": resolution, "analysed_s": analysed_s,
            "bins": int(welch["band_freq_hz"].size)}
        self.plot_psds()

    def linear_crosscheck(self):
        period, periods, f_max = self.crosscheck_lengths
        self.linear = linear = self.sim.crosscheck(self.options["step_s"], period, periods, f_max,
                                                   progress=self.progress, integrator=self.options["integrator"],
                                                   scheme=self.options["fd_scheme"], engine=self.options["engine"])
        self.summary["crosscheck"] = {
            "period_s": period, "periods": periods, "f_max_hz": f_max, "lines": int(linear["lines_hz"].size),
            "integrator": linear["integrator"], "fd_scheme": linear["scheme"], "engine": linear["engine"],
            "step_s": linear["step_s"],
            "errors_vs_frequency_solver": linear["errors_continuous"],
            "errors_vs_discrete_frequency_solver": linear["errors_discrete"], "run_wall_time_s": linear["wall_time_s"]}

    def title(self):
        s = self.scenario
        return f"{s.name}: {s.rail_model} rail, {s.wheelset_model} wheelset, {s.support} support"

    def plot_psds(self):
        """``psd.png``: the frequency solver's PSDs (first channel) with the Welch PSDs and their 95 % band."""
        from .plotting import pyplot, save_figure

        plt = pyplot()
        freq, welch = self.freq_result, self.welch
        low, high = welch["band"]
        fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
        for ax, (name, (label, unit)) in zip(axes.ravel(), OUTPUTS.items()):
            ax.loglog(freq.freq_hz, freq.psd[name][:, 0], "k-", lw=0.7, label="frequency solver")
            band_psd = welch["frequency"][name][:, 0]
            ax.fill_between(welch["band_freq_hz"], low * band_psd, high * band_psd, color="0.8", lw=0,
                            label="95 % band of the Welch estimate")
            keep = (welch["freq_hz"] > 0) & (welch["freq_hz"] <= freq.freq_hz[-1])
            ax.loglog(welch["freq_hz"][keep], welch["welch"][name][keep, 0], "C1-", lw=0.8, label="time domain (Welch)")
            ax.set_title(f"{label} (first channel)", fontsize=9)
            ax.set_ylabel(f"PSD ({unit}$^2$/Hz)", fontsize=8)
            ax.grid(alpha=0.3, which="both")
        for ax in axes[1]:
            ax.set_xlabel("frequency (Hz)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"{self.title()}; in band: {100 * welch['fraction_in_band']:.1f} % of the bins", fontsize=10)
        fig.tight_layout()
        save_figure(fig, self.written(self.out / "psd.png"))

    def export(self):
        self.write_mat()
        self.summary["files"] += ["summary.json", "summary.md"]
        self.write_summaries()

    def write_mat(self):
        """``results.mat``: frequency axis, PSDs and FRFs, time histories, Welch PSDs, cross-check FRFs (SI)."""
        import scipy.io

        from .io import atomic_path

        freq, result, welch = self.freq_result, self.time_result, self.welch
        data = {"freq_hz": freq.freq_hz, "irregularity_psd_m2_hz": freq.irregularity_psd_m2_hz,
                "time_s": result.time_s, "irregularity_m": result.irregularity,
                "contact_lost": result.contact_lost.astype(np.uint8), "welch_freq_hz": welch["freq_hz"],
                "summary_json": json.dumps(self.summary, default=str)}
        for name, (kind, key) in _channels().items():
            data[f"psd_{name}"] = freq.psd[name]
            data[f"frf_{name}"] = freq.frf[name]
            data[f"time_{name}"] = getattr(result, kind)[key]
            data[f"welch_{name}"] = welch["welch"][name]
        if self.crosscheck_lengths:
            data["xc_lines_hz"] = self.linear["lines_hz"]
            for name in _channels():
                for source in ("time_domain", "continuous", "discrete"):
                    data[f"xc_{source.split('_')[0]}_{name}"] = self.linear[source][name]
        units = {"freq_hz": "Hz", "time_s": "s", "irregularity_m": "m", "irregularity_psd_m2_hz": "m^2/Hz"}
        for name, (_, unit) in OUTPUTS.items():
            units[name] = f"time and FRF: {unit} ({unit}/m of irregularity), PSD: {unit}^2/Hz"
        data["units"] = units
        with atomic_path(self.written(self.out / "results.mat")) as tmp:
            with open(tmp, "wb") as f:
                scipy.io.savemat(f, data, do_compression=True, oned_as="column")

    def write_summaries(self):
        from .io import atomic_path, write_json

        write_json(self.out / "summary.json", self.summary)
        with atomic_path(self.out / "summary.md") as tmp:
            tmp.write_text(summary_markdown(self.summary))


def _channels():
    """`cvts_mbs.crosscheck.CHANNELS`, imported when needed (the command line starts without scipy.signal)."""
    from .crosscheck import CHANNELS

    return CHANNELS


def _print_flushed(line):
    print(line, flush=True)


def _fmt(values, scale=1.0):
    return ", ".join(f"{v * scale:.4g}" for v in np.atleast_1d(values))


def summary_markdown(summary):
    """Short Markdown report of a main-job summary (dict of `run_main_job`)."""
    s = summary
    lines = [f"# {s['scenario']}: {s['rail_model']} rail, {s['wheelset_model']} wheelset, {s['support']} support",
             "", f"Scenario file `{s['scenario_file']}`, {3.6 * s['speed_m_s']:g} km/h, irregularity "
             f"{s['irregularity_level']} (German spectrum)."]
    if "failed_stage" in s:
        lines += ["", f"**Stage `{s['failed_stage']}` failed**: {s['error']}"]
    if "model" in s:
        m = s["model"]
        lines += ["", f"Model: {m['n_coordinates']} coordinates; {m['n_rail_modes']} modes per rail, "
                  f"{m['n_wheelset_modes']} per wheelset; static wheel load {s['static_wheel_load_N'] / 1e3:.2f} kN."]
    lines += ["", "| stage | wall time (s) |", "|---|---|"]
    lines += [f"| {name} | {value:.1f} |" for name, value in s["wall_time_s"].items()]
    if "frequency" in s:
        f, t = s["frequency"], s.get("time_domain", {})
        lines += ["", "| output | rms, frequency solver | rms, time domain | dominant frequencies (Hz) |",
                  "|---|---|---|---|"]
        for name, (label, unit) in OUTPUTS.items():
            timed = _fmt(t["rms_after_fade_in"][name][:2]) if "rms_after_fade_in" in t else "-"
            lines.append(f"| {label} ({unit}) | {_fmt(f['rms'][name][:2])} | {timed} | "
                         f"{_fmt(f['dominant_frequencies_hz'][name])} |")
        lines += ["", "rms of the first two channels (wheelset 1 right, left; bogies 1, 2); the time domain after "
                  "the fade-in, the frequency solver over its band."]
    if "time_domain" in s:
        t = s["time_domain"]
        lines += ["", f"Time domain: {t['status']}, {t['steps']} steps of {t['step_s']:g} s; wheel-rail force "
                  f"{t['min_wheel_rail_force_N'] / 1e3:.1f} - {t['max_wheel_rail_force_N'] / 1e3:.1f} kN, "
                  f"contact lost {100 * t['contact_loss_fraction']:.2f} % of the time."]
    if "random_comparison" in s:
        r = s["random_comparison"]
        lines += ["", f"Random comparison: {100 * r['fraction_in_band']:.1f} % of the significant Welch bins "
                  f"({r['band_hz'][0]:g} Hz - {r['band_hz'][1]:g} Hz, {r['resolution_hz']:.3g} Hz bins) lie in the "
                  f"95 % band [{r['welch_band'][0]:.2f}, {r['welch_band'][1]:.2f}] of the frequency solver's PSDs."]
    if "crosscheck" in s:
        c = s["crosscheck"]
        lines += ["", f"Linear cross-check ({c['periods']} x {c['period_s']:g} s multisine, {c['lines']} lines to "
                  f"{c['f_max_hz']:g} Hz; {c['integrator']}, FD scheme {c['fd_scheme']}, h = {c['step_s']:g} s): "
                  "largest FRF error, magnitude / phase", "",
                  "| output | vs frequency solver | vs frequency solver with the run's discrete symbols |",
                  "|---|---|---|"]
        for name in c["errors_vs_frequency_solver"]:
            a, b = c["errors_vs_frequency_solver"][name], c["errors_vs_discrete_frequency_solver"][name]
            lines.append(f"| {name} | {100 * a['magnitude']:.3g} % / {a['phase_deg']:.3g} deg | "
                         f"{100 * b['magnitude']:.3g} % / {b['phase_deg']:.3g} deg |")
    return "\n".join(lines) + "\n"

