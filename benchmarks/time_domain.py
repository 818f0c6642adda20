"""Time-domain speed: the default engine (the co-simulation of the Exudyn vehicle with the compiled track
substructure) against a plain numpy modal loop, with the monolithic Exudyn engine beside them.

Refined scenario by default (two solid rails with their full mode sets, surface pads, four elastic
wheelsets), German low-disturbance irregularity (seeded), Berg friction on, nonlinear Hertz. Engines:

* ``default``: `simulate` with its defaults (engine, integrator, FD scheme; the step ``--step``, default
  the package's default step; ``--integrator`` and ``--fd-scheme`` measure the default engine's others);
* ``exudyn-monolithic``: the same configuration with every coordinate in Exudyn (`CoupledForces`, the
  engine the package had before the co-simulation): the same discrete equations but for the rails' modal
  damping, which the default takes on the corrected velocity (`cvts_mbs.solvers.track.damping_correction`), the
  monolithic engine on Newmark's own; the largest wheel-rail force difference is reported;
* ``numpy``: the baseline, the same equations (`CoupledForces`, the same recorder) integrated with the
  same generalized-alpha scheme (Arnold-Bruels form, rho_inf 0.9) and modified Newton iteration (diagonal
  iteration matrix) in a plain numpy loop written for this benchmark, at h = 1e-5 s with GL.

The engines run in ``--repeats`` interleaved rounds (the machine's speed drifts by 10-30 % over minutes).
Reported: wall seconds per simulated second (steady stepping, setup excluded; the fastest round, every
round listed) and the speed-up of the default engine over the numpy loop as the median of the rounds'
ratios.

    python benchmarks/time_domain.py [--rail solid|beam] [--support surface|point] [--duration S]
        [--step S] [--integrator rk4|generalized-alpha] [--fd-scheme bdf2|gl] [--repeats N] [--json PATH]

Writes benchmarks/output/time_domain_<rail>_<support>.json (and ``--json``), with at least
``default_wall_s_per_simulated_s``, ``numpy_wall_s_per_simulated_s`` and ``speedup_vs_numpy``.
"""

import argparse
import os
import platform
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.simulation import Simulation, random_profile  # noqa: E402
from cvts_mbs.solvers import time_domain as td  # noqa: E402

STEP = 1e-5
SPECTRAL_RADIUS = 0.9
ENGINES = ("default", "exudyn-monolithic", "numpy")


def diagonal_matrices(model):
    """Diagonals of M, C and K of the bodies (vehicle: masses and inertias; modal: 1, 2 zeta omega, omega^2);
    the vehicle's coupling stiffness is in the force model."""
    stiffness = model.stiffness.diagonal().copy()
    stiffness[model.blocks["vehicle"]] = 0.0
    return model.mass, model.damping.diagonal(), stiffness


def numpy_generalized_alpha(model, force, jacobian_diagonal, recorder, q0, step, n_steps, rho=SPECTRAL_RADIUS,
                            tolerances=td.NEWTON_TOLERANCES):
    """Generalized-alpha (Arnold-Bruels, the form Exudyn uses) with modified Newton on the accelerations;
    M, C, K of the bodies diagonal (vehicle: masses and inertias; modal: 1, 2 zeta omega, omega^2); the
    force Jacobian's diagonal in the iteration matrix, as in the Exudyn run; the same tolerances, as a test on
    the 2-norm of the residual: below ``relative`` times the step's first residual, or below ``absolute`` (N).
    (With it both engines make the same number of force evaluations per step, reported.)"""
    alpha_m = (2 * rho - 1) / (rho + 1)
    alpha_f = rho / (rho + 1)
    gamma = 0.5 + alpha_f - alpha_m
    beta = 0.25 * (gamma + 0.5) ** 2
    mass, damping, stiffness = diagonal_matrices(model)
    ratio = (1 - alpha_f) / (1 - alpha_m)
    force_stiffness, force_damping = jacobian_diagonal
    iteration = (mass + (damping + force_damping) * step * gamma * ratio
                 + (stiffness + force_stiffness) * step**2 * beta * ratio)
    q, v = q0.copy(), np.zeros_like(q0)
    a = (force(q, v, 0.0) - damping * v - stiffness * q) / mass
    aux = a.copy()
    for n in range(1, n_steps + 1):
        t = n * step
        q_base = q + step * v + step**2 * (0.5 - beta) * aux
        v_base = v + step * (1 - gamma) * aux
        aux_base = (alpha_f * a - alpha_m * aux) / (1 - alpha_m)
        a_new = a.copy()
        initial = None                                    # the step's first residual norm
        for _ in range(20):
            aux_new = aux_base + ratio * a_new
            q_new = q_base + step**2 * beta * aux_new
            v_new = v_base + step * gamma * aux_new
            residual = mass * a_new + damping * v_new + stiffness * q_new - force(q_new, v_new, t)
            error = np.linalg.norm(residual)
            initial = error if initial is None else initial
            if error <= tolerances[0] * initial or error <= tolerances[1]:
                break
            a_new = a_new - residual / iteration
        else:
            raise RuntimeError(f"numpy baseline: Newton did not converge at t = {t}")
        q, v, a, aux = q_new, v_new, a_new, aux_new
        recorder(q, v, a, t)


def run_numpy(model, state, inputs, n_steps):
    """Wall time per step (s, steady stepping) and the result of the numpy loop at h = `STEP` with GL."""
    forces = td.CoupledForces(model, state.q, STEP, inputs)
    recorder = td._Recorder(model, forces, n_steps, 1, progress=False)
    recorder.initial(state.q)
    numpy_generalized_alpha(model, forces, forces.jacobian_diagonal(model), recorder, state.q, STEP, n_steps)
    return recorder.wall_s_per_step(), recorder.result("completed", {})


def run(model, state, profile, duration, engine, step, configuration):
    """(wall s per step, result) of one engine over ``duration`` s (`ENGINES`); ``configuration`` the
    default engine's integrator and FD scheme (None: the package's defaults)."""
    if engine == "numpy":
        n_steps = int(round(duration / STEP))
        inputs = td.contact_inputs(model, td.input_times(STEP, n_steps), profile)
        return run_numpy(model, state, inputs, n_steps)
    options = {"step_s": step, **configuration}
    if engine == "exudyn-monolithic":
        options["engine"] = engine
    result = td.simulate(model, duration, profile=profile, progress=False, **options)
    if result.status != "completed":
        raise RuntimeError(f"{engine}: {result.status}")
    return result.metadata["wall_s_per_step"], result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail", default="solid", choices=("solid", "beam"))
    parser.add_argument("--support", default="surface", choices=("surface", "point"))
    parser.add_argument("--duration", type=float, default=0.01, help="simulated time per run, s")
    parser.add_argument("--step", type=float, help="time step of the default engine, s (default: the model's "
                        "default_step_s)")
    parser.add_argument("--integrator", choices=tuple(td.INPUT_SAMPLES_PER_STEP),
                        help="integrator of the default engine (default: the package's)")
    parser.add_argument("--fd-scheme", choices=("gl", "bdf2"), help="FD scheme of the default engine (default: the "
                        "package's)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds of the engines")
    parser.add_argument("--json", dest="json_path", help="also write the summary here")
    args = parser.parse_args(argv)
    configuration = {key: value for key, value in (("integrator", args.integrator), ("scheme", args.fd_scheme))
                     if value is not None}
    sim = Simulation("refined_300kmh", rail_model=args.rail, support=args.support)
    model, state = sim.model, sim.static
    profile = random_profile(model, args.duration, seed=1)
    rounds = {engine: [] for engine in ENGINES}
    for _ in range(args.repeats):   # interleaved: a slow spell of the machine hits every engine
        for engine in ENGINES:
            per_step, result = run(model, state, profile, args.duration, engine, args.step, configuration)
            step = STEP if engine == "numpy" else result.metadata["step_s"]
            rounds[engine].append({"wall_s_per_simulated_s": per_step / step, "us_per_step": 1e6 * per_step,
                                   "result": result})
            print(f"{engine:18s}: {1e6 * per_step:8.0f} us/step (h = {step:g} s), {per_step / step:7.1f} wall s per "
                  f"simulated s", flush=True)
    ratios = [n["wall_s_per_simulated_s"] / d["wall_s_per_simulated_s"]
              for n, d in zip(rounds["numpy"], rounds["default"])]
    results = {}
    for engine, runs in rounds.items():
        best = min(runs, key=lambda r: r["wall_s_per_simulated_s"])
        results[engine] = {"wall_s_per_simulated_s": best["wall_s_per_simulated_s"], "us_per_step": best["us_per_step"],
                           "wall_s_per_simulated_s_rounds": [r["wall_s_per_simulated_s"] for r in runs]}
    default = rounds["default"][-1]["result"].metadata
    default_force = rounds["default"][-1]["result"].force["wheel_rail"]
    monolithic_force = rounds["exudyn-monolithic"][-1]["result"].force["wheel_rail"]
    summary = {
        "scenario": sim.scenario.name, "rail": args.rail, "support": args.support, "duration_s": args.duration,
        "n_coordinates": model.n_q, "rail_modes": model.rail.n_modes, "wheelset_modes": model.wheelset.n_modes,
        "default_configuration": {key: default[key] for key in ("engine", "integrator", "scheme", "step_s")},
        "baseline_configuration": {"engine": "numpy loop", "integrator": "generalized-alpha", "scheme": "gl",
                                   "step_s": STEP},
        "default_wall_s_per_simulated_s": results["default"]["wall_s_per_simulated_s"],
        "numpy_wall_s_per_simulated_s": results["numpy"]["wall_s_per_simulated_s"],
        "monolithic_wall_s_per_simulated_s": results["exudyn-monolithic"]["wall_s_per_simulated_s"],
        "speedup_vs_numpy": float(np.median(ratios)), "speedup_rounds": ratios, "engines": results,
        "max_wheel_rail_force_difference_default_monolithic_N": float(np.max(np.abs(monolithic_force - default_force))),
        "dynamic_wheel_rail_force_swing_N": float(np.ptp(default_force)),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                   f"load {os.getloadavg()[0]:.1f}",
    }
    print(f"default against monolithic: max |dF| {summary['max_wheel_rail_force_difference_default_monolithic_N']:.3g} N "
          f"of a {summary['dynamic_wheel_rail_force_swing_N']:.3g} N swing")
    print(f"default {summary['default_wall_s_per_simulated_s']:.1f} s/s, numpy loop "
          f"{summary['numpy_wall_s_per_simulated_s']:.1f} s/s: speed-up {summary['speedup_vs_numpy']:.2f} "
          f"(median of {args.repeats} rounds: {', '.join(f'{r:.2f}' for r in ratios)})")
    suffix = "".join(f"_{value}" for value in configuration.values())
    out = Path(__file__).resolve().parent / "output" / f"time_domain_{args.rail}_{args.support}{suffix}.json"
    write_json(out, summary)
    if args.json_path:
        write_json(args.json_path, summary)


if __name__ == "__main__":
    main()
