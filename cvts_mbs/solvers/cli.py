"""``cvts-mbs frequency``: steady-state FRFs and random-vibration PSDs of a scenario;
``cvts-mbs simulate``: a time-domain run of a scenario (random irregularity and discrete defects)."""

import time
from pathlib import Path

import numpy as np

from .. import checks
from ..errors import InputError, SolverError
from ..elements.grunwald import SCHEMES
from .time_domain import (DEFAULT_FD_SCHEME, DEFAULT_INTEGRATOR, DEFAULT_STEP_S, ENGINES, INPUT_SAMPLES_PER_STEP,
                          NEWTON_TOLERANCES)


def register(subparsers):
    parser = subparsers.add_parser("frequency", help="frequency-domain steady state and PSDs (paper §2.3)")
    parser.add_argument("scenario", help="scenario file (models/scenarios/<name>.toml or a path)")
    parser.add_argument("--rail", choices=("solid", "beam"), help="rail model (default: scenario)")
    parser.add_argument("--wheelset", choices=("elastic", "rigid"), help="wheelset model (default: scenario)")
    parser.add_argument("--support", choices=("surface", "point"), help="railpad support (default: scenario)")
    parser.add_argument("--no-friction", action="store_true", help="leave out the Berg friction")
    parser.add_argument("--cache-dir", help="modal basis cache directory")
    parser.add_argument("--out", help="HDF5 results file")
    parser.add_argument("--json", dest="json_path", help="JSON summary")
    parser.add_argument("--plot", dest="plot_dir", help="folder for PNG figures")
    parser.set_defaults(func=run_command)
    register_simulate(subparsers)


def run_command(args):
    from ..excitation import german_high_speed_spectrum
    from ..io import check_outputs, write_json
    from ..model import build_model, load_scenario, static_equilibrium
    from ..plotting import FREQUENCY_PSD_FILES
    from ..results import write_frequency_results
    from .frequency import solve_frequency

    check_outputs(files=[("--out", args.out), ("--json", args.json_path)],
                  folders=[("--plot", args.plot_dir, FREQUENCY_PSD_FILES)])
    started = time.perf_counter()
    scenario = load_scenario(args.scenario, rail_model=args.rail, wheelset_model=args.wheelset, support=args.support)
    if scenario.excitation != "german_high_speed":
        raise InputError(f"excitation: only german_high_speed is supported, got {scenario.excitation!r}")
    model = build_model(scenario, cache_dir=args.cache_dir)
    static = static_equilibrium(model)
    spectrum = german_high_speed_spectrum("vertical", scenario.irregularity_level,
                                          wavelength_band_m=scenario.wavelength_band_m)
    low, high = scenario.frequency_band_hz
    freq = np.arange(low, high + 0.5 * scenario.frequency_step_hz, scenario.frequency_step_hz)
    result = solve_frequency(model, freq, spectrum, friction=not args.no_friction)
    outputs = ("wheel_rail_force", "bogie_acc", "wheelset_acc", "rail_acc")
    summary = {
        "scenario": scenario.name, "rail_model": scenario.rail_model, "wheelset_model": scenario.wheelset_model,
        "support": scenario.support, "speed_m_s": scenario.speed_m_s, "friction": not args.no_friction,
        "n_rail_modes": model.rail.n_modes, "n_wheelset_modes": model.wheelset.n_modes,
        "static_wheel_load_N": float(np.mean(static.wheel_loads_N)),
        "dominant_frequencies_hz": {name: result.dominant_frequencies_hz(name).tolist() for name in outputs},
        "rms": {name: result.rms(name).tolist() for name in outputs},
        "rms_units": {name: "N" if "force" in name else "m/s^2" for name in outputs},
        "friction_amplitude_m": result.friction_amplitude_m,
        "solve_time_s": result.wall_time_s,
        "wall_time_s": time.perf_counter() - started,
    }
    if args.out:
        write_frequency_results(args.out, result, {k: v for k, v in summary.items() if k != "rms"})
    if args.plot_dir:
        from .. import plotting

        plotting.frequency_psds(result, args.plot_dir, title=f"{scenario.name}: {scenario.rail_model} rail, "
                                f"{scenario.wheelset_model} wheelset, {scenario.support} support")
    if args.json_path:
        write_json(args.json_path, summary)
    for name in outputs:
        print(f"{name:18s} dominant {', '.join(f'{f:g}' for f in summary['dominant_frequencies_hz'][name])} Hz"
              f"   rms {summary['rms'][name][0]:.4g}")
    print(f"wall time {summary['wall_time_s']:.1f} s (solve {result.wall_time_s:.1f} s)")


#: Keys of a scenario's ``[simulation]`` table (defaults of ``cvts-mbs simulate``).
SIMULATION_KEYS = ("duration_s", "step_s", "seed", "record_every", "irregularity", "newton_tolerances",
                   "integrator", "fd_scheme", "engine")
#: Choices of the ``integrator`` and ``fd_scheme`` options (defaults: `DEFAULT_INTEGRATOR`, `DEFAULT_FD_SCHEME`).
INTEGRATOR_CHOICES = tuple(INPUT_SAMPLES_PER_STEP)
FD_SCHEME_CHOICES = tuple(SCHEMES)
#: Seed when neither the command line nor the scenario gives one (the step: `DEFAULT_STEP_S`).
DEFAULT_SEED = 1
#: Samples per shortest wavelength of the random profile (spline error <= 2e-3, `cvts_mbs.excitation.samples`).
SAMPLES_PER_WAVELENGTH = 10


def register_simulate(subparsers):
    parser = subparsers.add_parser("simulate", help="time-domain run: random irregularity and defects (paper §2.2)")
    parser.add_argument("scenario", help="scenario file (models/scenarios/<name>.toml or a path)")
    parser.add_argument("--duration", type=float, help="simulated time, s (default: [simulation] duration_s)")
    parser.add_argument("--dt", type=float, help=f"time step, s (default: [simulation] step_s, else {DEFAULT_STEP_S:g})")
    parser.add_argument("--rail", choices=("solid", "beam"), help="rail model (default: scenario)")
    parser.add_argument("--wheelset", choices=("elastic", "rigid"), help="wheelset model (default: scenario)")
    parser.add_argument("--support", choices=("surface", "point"), help="railpad support (default: scenario)")
    parser.add_argument("--defect", dest="defects", action="extend", nargs="+", metavar="NAME",
                        help="the scenario's [[defects]] to apply, by name (default: all)")
    parser.add_argument("--seed", type=int, help=f"seed of the random profile (default: scenario, else {DEFAULT_SEED})")
    parser.add_argument("--no-irregularity", action="store_true", help="smooth track (only the defects)")
    parser.add_argument("--no-friction", action="store_true", help="leave out the Berg friction")
    parser.add_argument("--record-every", type=int, help="keep every k-th step (default: scenario, else 1)")
    parser.add_argument("--newton-tolerances", type=float, nargs=2, metavar=("RELATIVE", "ABSOLUTE_N"),
                        help="Newton tolerances (default: scenario, else %g %g; outputs more than ~120 dB below "
                             "their peak need tighter ones)" % NEWTON_TOLERANCES)
    parser.add_argument("--integrator", choices=INTEGRATOR_CHOICES,
                        help="time integrator: implicit generalized-alpha (second order) or explicit RK4 (fourth "
                             "order) (default: scenario, else %s)" % DEFAULT_INTEGRATOR)
    parser.add_argument("--fd-scheme", choices=FD_SCHEME_CHOICES,
                        help="discretisation of the FD laws: Grünwald-Letnikov (first order) or BDF2 (second "
                             "order) (default: scenario, else %s)" % DEFAULT_FD_SCHEME)
    parser.add_argument("--engine", choices=ENGINES,
                        help="time-domain engine: the co-simulation of the Exudyn vehicle with the compiled track "
                             "substructure, or every coordinate in Exudyn (the reference) (default: scenario, else "
                             "cosim)")
    parser.add_argument("--cache-dir", help="modal basis cache directory")
    parser.add_argument("--out", required=True, help="HDF5 results file")
    parser.add_argument("--json", dest="json_path", required=True, help="JSON summary")
    parser.add_argument("--plot", dest="plot_dir", help="folder for PNG figures")
    parser.add_argument("--progress", action="store_true", help="show a progress bar")
    parser.set_defaults(func=run_simulate)


def simulation_options(scenario, duration_s=None, step_s=None, seed=None, record_every=None, irregularity=None,
                       newton_tolerances=None, integrator=None, fd_scheme=None, engine=None):
    """Run options: the given values, else the scenario's ``[simulation]`` table, else the defaults.

    Returns a dict with ``duration_s``, ``step_s``, ``seed``, ``record_every``, ``irregularity``
    (bool), ``newton_tolerances`` (relative, absolute N), ``integrator``, ``fd_scheme`` and ``engine``,
    validated; raises InputError naming the field.
    """
    source = f"{Path(scenario.source_file).name}: simulation."
    table = dict(scenario.simulation)
    for key in table:
        if key not in SIMULATION_KEYS:
            import difflib

            close = difflib.get_close_matches(key, SIMULATION_KEYS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InputError(f"{source}{key}: unknown key (known: {', '.join(SIMULATION_KEYS)}){hint}")

    def pick(key, given, default):
        return (key, given) if given is not None else (f"{source}{key}", table.get(key, default))

    name, duration = pick("duration_s", duration_s, None)
    if duration is None:
        raise InputError("duration_s: required: give --duration or duration_s in the scenario's [simulation]")
    options = {"duration_s": float(checks.positive(name, duration))}
    options["step_s"] = float(checks.positive(*pick("step_s", step_s, DEFAULT_STEP_S)))
    for key, given, default in (("seed", seed, DEFAULT_SEED), ("record_every", record_every, 1)):
        name, value = pick(key, given, default)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (0 if key == "seed" else 1):
            raise InputError(f"{name}: must be a whole number >= {0 if key == 'seed' else 1}, got {value!r}")
        options[key] = int(value)
    name, value = pick("irregularity", irregularity, True)
    if not isinstance(value, bool):
        raise InputError(f"{name}: must be true or false, got {value!r}")
    options["irregularity"] = value
    name, value = pick("newton_tolerances", newton_tolerances, NEWTON_TOLERANCES)
    if isinstance(value, (str, bytes)) or np.size(value) != 2:
        raise InputError(f"{name}: must be two numbers (relative, absolute N), got {value!r}")
    options["newton_tolerances"] = tuple(float(x) for x in checks.positive(name, value))
    for key, given, choices, default in (("integrator", integrator, INTEGRATOR_CHOICES, DEFAULT_INTEGRATOR),
                                         ("fd_scheme", fd_scheme, FD_SCHEME_CHOICES, DEFAULT_FD_SCHEME)):
        options[key] = checks.choice(*pick(key, given, default), choices)
    options["engine"] = checks.choice(*pick("engine", engine, ENGINES[0]), ENGINES)
    return options


def random_profile(model, duration_s, seed):
    """Seeded sample (`ProfileSample`) of the scenario's vertical German high-speed spectrum covering
    every wheel's path over ``duration_s``: rail positions 0 .. V T + the largest wheel lag
    (`contact_inputs`), and at least the longest wavelength (the FFT sample's period must hold it);
    spacing a tenth of the shortest wavelength."""
    from ..excitation import german_high_speed_spectrum, sample_profile

    scenario = model.scenario
    if scenario.excitation != "german_high_speed":
        raise InputError(f"excitation: only german_high_speed is supported, got {scenario.excitation!r}")
    spectrum = german_high_speed_spectrum("vertical", scenario.irregularity_level,
                                          wavelength_band_m=scenario.wavelength_band_m)
    shortest, longest = scenario.wavelength_band_m
    length = max(scenario.speed_m_s * duration_s + float(np.max(model.wheel_lags_m)), longest)
    return sample_profile(spectrum, length, shortest / SAMPLES_PER_WAVELENGTH, seed=seed)


def time_summary(result, defect_names=()):
    """JSON summary of a `TimeResult`: force extremes (N), contact loss, the static load, timing."""
    force = result.force["wheel_rail"]
    per_wheel = np.nanmax(force, axis=0) if force.size else np.full(8, np.nan)
    peak_row, peak_wheel = np.unravel_index(np.nanargmax(force), force.shape) if force.size else (0, 0)
    static = float(np.mean(result.metadata["static_wheel_load_N"]))
    meta = result.metadata
    return {
        "scenario": meta["scenario"], "rail_model": meta["rail_model"], "wheelset_model": meta["wheelset_model"],
        "support": meta["support"], "speed_m_s": meta["speed_m_s"], "duration_s": meta["duration_s"],
        "step_s": meta["step_s"], "integrator": meta.get("integrator"), "fd_scheme": meta.get("scheme"),
        "engine": meta.get("engine"), "wall_s_per_simulated_s": meta.get("wall_s_per_step", float("nan")) / meta["step_s"],
        "record_every": meta["record_every"], "friction": meta["friction"],
        "seed": meta.get("seed"), "irregularity": meta.get("irregularity"), "defects": list(defect_names),
        "status": result.status, "steps": meta["steps"], "recorded_steps": int(result.time_s.size),
        "simulated_time_s": float(result.time_s[-1]) if result.time_s.size else 0.0,
        "static_wheel_load_N": static,
        "max_wheel_rail_force_N": float(np.nanmax(force)), "min_wheel_rail_force_N": float(np.nanmin(force)),
        "peak_impact_force_N": float(np.nanmax(per_wheel)),
        "peak_impact_wheel": {"wheelset": int(peak_wheel) // 2 + 1, "side": ("right", "left")[int(peak_wheel) % 2]},
        "peak_impact_time_s": float(result.time_s[peak_row]),
        "peak_dynamic_factor": float(np.nanmax(per_wheel) / static),
        "max_wheel_rail_force_per_wheel_N": per_wheel.tolist(),
        "contact_loss_fraction": float(np.mean(result.contact_lost)),
        "solve_time_s": meta["wall_time_s"],
    }


def run_simulate(args):
    from ..excitation.defects import load_defects
    from ..io import check_outputs, write_json
    from ..modal.wheelset import load_wheelset
    from ..model import build_model, load_scenario
    from ..plotting import TIME_HISTORY_FILES
    from ..results import write_time_results
    from .time_domain import simulate

    check_outputs(files=[("--out", args.out), ("--json", args.json_path)],
                  folders=[("--plot", args.plot_dir, TIME_HISTORY_FILES)])
    started = time.perf_counter()
    scenario = load_scenario(args.scenario, rail_model=args.rail, wheelset_model=args.wheelset, support=args.support)
    options = simulation_options(scenario, args.duration, args.dt, args.seed, args.record_every,
                                 False if args.no_irregularity else None, args.newton_tolerances, args.integrator,
                                 args.fd_scheme, args.engine)
    radius = load_wheelset(scenario.vehicle.wheelset).wheel_radius_m
    defects = load_defects(scenario.defects, radius, names=args.defects,
                           source=f"{Path(scenario.source_file).name}: ")
    names = list(args.defects) if args.defects else [d["name"] for d in scenario.defects]
    model = build_model(scenario, cache_dir=args.cache_dir)
    profile = random_profile(model, options["duration_s"], options["seed"]) if options["irregularity"] else None
    result = simulate(model, options["duration_s"], options["step_s"], profile=profile, defects=defects,
                      friction=not args.no_friction, record_every=options["record_every"], progress=args.progress,
                      newton_tolerances=options["newton_tolerances"], integrator=options["integrator"],
                      scheme=options["fd_scheme"], engine=options["engine"], metadata={"scenario_file": scenario.source_file, "irregularity": options["irregularity"],
                                "seed": options["seed"] if options["irregularity"] else None,
                                "defects": [d for d in scenario.defects if d["name"] in names]})
    write_time_results(args.out, result)
    summary = time_summary(result, names)
    summary["wall_time_s"] = time.perf_counter() - started
    summary["results_file"] = str(args.out)
    if args.plot_dir:
        from .. import plotting

        plotting.time_histories(result, args.plot_dir, title=f"{scenario.name}: {scenario.rail_model} rail, "
                                f"{scenario.wheelset_model} wheelset, {scenario.support} support")
    write_json(args.json_path, summary)
    print(f"{result.status}: {summary['steps']} steps, peak wheel-rail force {summary['peak_impact_force_N'] / 1e3:.1f} kN "
          f"(static {summary['static_wheel_load_N'] / 1e3:.1f} kN), min {summary['min_wheel_rail_force_N'] / 1e3:.1f} kN, "
          f"contact lost {100 * summary['contact_loss_fraction']:.2f} %")
    print(f"wall time {summary['wall_time_s']:.1f} s (solve {summary['solve_time_s']:.1f} s)")
    if result.status != "completed":
        raise SolverError(f"the run stopped early ({result.status}); the steps up to then are in {args.out}")
