"""``cvts-mbs frequency``: steady-state FRFs and random-vibration PSDs of a scenario;
``cvts-mbs simulate``: a time-domain run of a scenario (random irregularity and discrete defects)."""

import argparse
import time

from ..errors import SolverError
from ..simulation import DEFAULT_SEED, FD_SCHEME_CHOICES, INTEGRATOR_CHOICES
from ..spec import CONTACT_MODELS, CONTACT_MOTIONS, ENGINES, RAIL_MODELS, SUPPORTS, WHEELSET_MODELS
from .time_domain import DEFAULT_FD_SCHEME, DEFAULT_INTEGRATOR, NEWTON_TOLERANCES


def register(subparsers):
    parser = subparsers.add_parser("frequency", help="frequency-domain steady state and PSDs (paper §2.3)")
    parser.add_argument("scenario", help="scenario file (models/scenarios/<name>.toml or a path)")
    add_model_arguments(parser)
    parser.add_argument("--no-friction", action="store_true", help="leave out the Berg friction")
    add_contact_arguments(parser)
    parser.add_argument("--cache-dir", help="modal basis cache directory")
    parser.add_argument("--out", help="HDF5 results file")
    parser.add_argument("--json", dest="json_path", help="JSON summary")
    parser.add_argument("--plot", dest="plot_dir", help="folder for PNG figures")
    parser.set_defaults(func=run_command)
    register_simulate(subparsers)


def add_model_arguments(parser):
    """``--rail``, ``--wheelset``, ``--support``: the scenario's model options (`cvts_mbs.spec.OPTION_KEYS`)."""
    parser.add_argument("--rail", choices=RAIL_MODELS, help="rail model (default: scenario)")
    parser.add_argument("--wheelset", choices=WHEELSET_MODELS, help="wheelset model (default: scenario)")
    parser.add_argument("--support", choices=SUPPORTS, help="railpad support (default: scenario)")


def add_contact_arguments(parser):
    """``--contact-model`` and ``--contact-filter/--no-contact-filter`` ([contact] model, contact_filter)."""
    parser.add_argument("--contact-model", choices=CONTACT_MODELS,
                        help="wheel-rail contact: point Hertz on the combined profile, on the wheel-centre trajectory, "
                             "or the Winkler bedding of the contact zone (default: scenario, else hertz)")
    parser.add_argument("--contact-filter", action=argparse.BooleanOptionalAction,
                        help="average the random irregularity over the Hertz contact patch (default: scenario, "
                             "else off)")


def contact_overrides(args):
    """The scenario overrides of the contact flags (`cvts_mbs.spec.load_spec`)."""
    return {"contact.model": args.contact_model, "contact.contact_filter": args.contact_filter}


def run_command(args):
    from ..io import check_outputs, write_json
    from ..plotting import FREQUENCY_PSD_FILES
    from ..simulation import OUTPUTS, Simulation

    check_outputs(files=[("--out", args.out), ("--json", args.json_path)],
                  folders=[("--plot", args.plot_dir, FREQUENCY_PSD_FILES)])
    started = time.perf_counter()
    sim = Simulation(args.scenario, cache_dir=args.cache_dir, progress=not args.quiet, rail_model=args.rail,
                     wheelset_model=args.wheelset, support=args.support, **contact_overrides(args))
    result = sim.frequency(friction=not args.no_friction)
    result.metadata["wall_time_s"] = time.perf_counter() - started
    summary = {key: value for key, value in result.metadata.items() if key != "spec"}
    if args.out:
        result.save(args.out)
    if args.plot_dir:
        scenario = sim.scenario
        result.plot(args.plot_dir, title=f"{scenario.name}: {scenario.rail_model} rail, {scenario.wheelset_model} "
                                         f"wheelset, {scenario.support} support")
    if args.json_path:
        write_json(args.json_path, summary)
    for name in OUTPUTS:
        print(f"{name:18s} dominant {', '.join(f'{f:g}' for f in summary['dominant_frequencies_hz'][name])} Hz"
              f"   rms {summary['rms'][name][0]:.4g}")
    print(f"wall time {summary['wall_time_s']:.1f} s (solve {result.wall_time_s:.1f} s)")


def register_simulate(subparsers):
    parser = subparsers.add_parser("simulate", help="time-domain run: random irregularity and defects (paper §2.2)")
    parser.add_argument("scenario", help="scenario file (models/scenarios/<name>.toml or a path)")
    parser.add_argument("--duration", type=float, help="simulated time, s (default: [simulation] duration_s)")
    parser.add_argument("--dt", type=float, help="time step, s (default: [simulation] step_s, else the model's largest "
                        "step of 1/30000, 1/40000, ... s that is stable and resolves its band: default_step_s)")
    add_model_arguments(parser)
    parser.add_argument("--defect", dest="defects", action="extend", nargs="+", metavar="NAME",
                        help="the scenario's [[defects]] to apply, by name (default: all)")
    parser.add_argument("--seed", type=int, help=f"seed of the random profile (default: scenario, else {DEFAULT_SEED})")
    parser.add_argument("--no-irregularity", action="store_true", help="smooth track (only the defects)")
    parser.add_argument("--no-friction", action="store_true", help="leave out the Berg friction")
    add_contact_arguments(parser)
    parser.add_argument("--record-every", type=int, help="keep every k-th step (default: scenario, else 1)")
    parser.add_argument("--newton-tolerances", type=float, nargs=2, metavar=("RELATIVE", "ABSOLUTE_N"),
                        help="Newton tolerances (default: scenario, else %g %g; outputs more than ~120 dB below "
                             "their peak need tighter ones)" % NEWTON_TOLERANCES)
    parser.add_argument("--integrator", choices=INTEGRATOR_CHOICES,
                        help="time integrator: implicit generalized-alpha (second order), implicit Newmark "
                             "(Fox-Goodwin, fourth-order period error) or explicit RK4 (fourth order) (default: "
                             "scenario, else %s)" % DEFAULT_INTEGRATOR)
    parser.add_argument("--fd-scheme", choices=FD_SCHEME_CHOICES,
                        help="discretisation of the FD laws: Grünwald-Letnikov (first order) or BDF2 (second "
                             "order) (default: scenario, else %s)" % DEFAULT_FD_SCHEME)
    parser.add_argument("--engine", choices=ENGINES,
                        help="time-domain engine: the co-simulation of the Exudyn vehicle with the compiled track "
                             "substructure, or every coordinate in Exudyn (the reference) (default: scenario, else "
                             "cosim)")
    parser.add_argument("--contacts", choices=CONTACT_MOTIONS,
                        help="the wheels at one point of the rail with the irregularity moving under them, or running "
                             "along the rail at the speed ([running] contacts; default: scenario, else stationary)")
    parser.add_argument("--cache-dir", help="modal basis cache directory")
    parser.add_argument("--out", required=True, help="HDF5 results file")
    parser.add_argument("--json", dest="json_path", required=True, help="JSON summary")
    parser.add_argument("--plot", dest="plot_dir", help="folder for PNG figures")
    parser.set_defaults(func=run_simulate)


def run_simulate(args):
    from ..io import check_outputs, write_json
    from ..plotting import TIME_HISTORY_FILES
    from ..simulation import Simulation, time_summary

    check_outputs(files=[("--out", args.out), ("--json", args.json_path)],
                  folders=[("--plot", args.plot_dir, TIME_HISTORY_FILES)])
    started = time.perf_counter()
    sim = Simulation(args.scenario, cache_dir=args.cache_dir, progress=not args.quiet, rail_model=args.rail,
                     wheelset_model=args.wheelset, support=args.support, **contact_overrides(args),
                     **{"running.contacts": args.contacts})
    result = sim.simulate(args.duration, args.dt, args.seed, args.record_every, False if args.no_irregularity else None,
                          defects=args.defects, friction=not args.no_friction, newton_tolerances=args.newton_tolerances,
                          integrator=args.integrator, fd_scheme=args.fd_scheme, engine=args.engine)
    result.save(args.out)
    summary = time_summary(result, [d["name"] for d in result.metadata["defects"]])
    summary["wall_time_s"] = time.perf_counter() - started
    summary["results_file"] = str(args.out)
    if args.plot_dir:
        scenario = sim.scenario
        result.plot(args.plot_dir, title=f"{scenario.name}: {scenario.rail_model} rail, {scenario.wheelset_model} "
                                         f"wheelset, {scenario.support} support")
    write_json(args.json_path, summary)
    print(f"{result.status}: {summary['steps']} steps, peak wheel-rail force {summary['peak_impact_force_N'] / 1e3:.1f} kN "
          f"(static {summary['static_wheel_load_N'] / 1e3:.1f} kN), min {summary['min_wheel_rail_force_N'] / 1e3:.1f} kN, "
          f"contact lost {100 * summary['contact_loss_fraction']:.2f} %")
    print(f"wall time {summary['wall_time_s']:.1f} s (solve {summary['solve_time_s']:.1f} s)")
    if result.status != "completed":
        raise SolverError(f"the run stopped early ({result.status}); the steps up to then are in {args.out}")
