"""Cost of moving contacts: the default engine (co-simulation, Newmark + BDF4 at the model's default step) with
the contacts moving along the rail against the same run with stationary contacts, per simulated second.

Refined scenario by default (solid rails, surface pads, elastic wheelsets), German low-disturbance irregularity
(seeded), Berg friction on, nonlinear Hertz, every step recorded. The two run in ``--repeats`` interleaved rounds
in one process (the machine's speed drifts over minutes; other work on it shows as spread between rounds).
Reported: wall seconds per simulated second (steady stepping, setup excluded) of every round, the ratio
moving / stationary per round (median and range), and the per-step work of the moving contacts measured alone
(the rows and residual at the contacts, the track's contact columns, the recorded section points).

    python benchmarks/moving_contacts.py [--rail solid|beam] [--support surface|point] [--duration S] [--repeats N]

The answer checked: both runs complete, start from the same static wheel load (1e-3: the moving run's start has
the exact rows instead of the basis' spline between nodes) and keep the same force level (their mean wheel-rail
forces within 1 %). Writes benchmarks/output/moving_contacts_<rail>_<support>.json.
"""

import argparse
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.simulation import Simulation, random_profile  # noqa: E402
from cvts_mbs.solvers import time_domain as td  # noqa: E402
from cvts_mbs.solvers.moving import SAMPLES_PER_CHUNK, MovingContacts  # noqa: E402
from cvts_mbs.solvers.track import TrackSubstructure  # noqa: E402

CONTACTS = ("stationary", "moving")
SECTION_POINTS = ("railhead_edge", "railhead", "web", "foot", "foot_edge")


def per_call_us(function, calls=300):
    """Mean wall time of ``function(i)`` over ``calls`` calls (after one), us."""
    function(0)
    started = time.perf_counter()
    for i in range(calls):
        function(i + 1)
    return 1e6 * (time.perf_counter() - started) / calls


def moving_parts(model, state, duration, step):
    """The moving contacts' per-step work alone, us: ``rows_and_residual`` (`MovingContacts.at`),
    ``contact_columns`` (`TrackSubstructure.contact_solutions` for a chunk of steps, per step, and
    `place_contacts`), ``section_points`` (the recorded points, beyond the rows and residual of their chunks)."""
    moving = MovingContacts(model, duration, step)
    track = TrackSubstructure(model, state.q, step, 0.9, integrator="newmark")
    chunk = np.stack([moving.at(i * step)[0] for i in range(SAMPLES_PER_CHUNK)])
    points = [p for p in SECTION_POINTS if f"rail_{p}" in model.outputs]

    def contact_columns(i):
        solutions = track.contact_solutions(chunk) if i % SAMPLES_PER_CHUNK == 0 else solutions_kept[0]
        solutions_kept[0] = solutions
        track.place_contacts(*(part[i % SAMPLES_PER_CHUNK] for part in solutions))

    solutions_kept = [None]
    rows_and_residual = per_call_us(lambda i: moving.at(i * step))
    # the section points on top of the chunks' rows and residual (a chunk is evaluated when first asked for)
    with_sections = per_call_us(lambda i: (moving.at(i * step), [moving.section_rows(i * step, p) for p in points]))
    return {"rows_and_residual": rows_and_residual,
            "contact_columns": per_call_us(contact_columns, 4 * SAMPLES_PER_CHUNK),
            "section_points": with_sections - rows_and_residual}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail", default="solid", choices=("solid", "beam"))
    parser.add_argument("--support", default="surface", choices=("surface", "point"))
    parser.add_argument("--duration", type=float, default=0.02, help="simulated time per run, s (the moving run must "
                        "stay off the rail's end zones: 0.021 s at 300 km/h on the refined track)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds")
    args = parser.parse_args(argv)
    sim = Simulation("refined_300kmh", rail_model=args.rail, support=args.support)
    model, state = sim.model, sim.static
    profile = random_profile(model, args.duration, seed=1)
    rounds = {contacts: [] for contacts in CONTACTS}
    results = {}
    for _ in range(args.repeats):
        for contacts in CONTACTS:
            result = td.simulate(model, args.duration, profile=profile, progress=False, contacts=contacts)
            if result.status != "completed":
                raise RuntimeError(f"{contacts}: {result.status}")
            per_simulated_s = result.metadata["wall_s_per_step"] / result.metadata["step_s"]
            rounds[contacts].append(per_simulated_s)
            results[contacts] = result
            print(f"{contacts:10s}: {1e6 * result.metadata['wall_s_per_step']:7.0f} us/step, {per_simulated_s:6.1f} wall "
                  f"s per simulated s", flush=True)
    ratios = [m / s for m, s in zip(rounds["moving"], rounds["stationary"])]
    step = results["stationary"].metadata["step_s"]
    parts = moving_parts(model, state, args.duration, step)
    static = [np.mean(results[c].metadata["static_wheel_load_N"]) for c in CONTACTS]
    level = [np.mean(results[c].force["wheel_rail"]) for c in CONTACTS]
    if abs(static[1] / static[0] - 1) > 1e-3 or abs(level[1] / level[0] - 1) > 1e-2:
        raise RuntimeError(f"moving against stationary: static load {static}, mean force {level}")
    summary = {
        "scenario": sim.scenario.name, "rail": args.rail, "support": args.support, "duration_s": args.duration,
        "step_s": step, "rail_modes": model.rail.n_modes, "n_pads": model.scenario.track.n_pads,
        "wall_s_per_simulated_s": rounds, "moving_over_stationary_rounds": ratios,
        "moving_over_stationary_median": float(np.median(ratios)),
        "moving_over_stationary_range": [float(min(ratios)), float(max(ratios))],
        "moving_per_step_us": parts, "static_wheel_load_N": static, "mean_wheel_rail_force_N": level,
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                   f"load {os.getloadavg()[0]:.1f}",
    }
    print(f"moving / stationary: median {summary['moving_over_stationary_median']:.2f} (rounds "
          f"{', '.join(f'{r:.2f}' for r in ratios)}); moving's own work per step: "
          f"{', '.join(f'{k} {v:.0f} us' for k, v in parts.items())}")
    write_json(Path(__file__).resolve().parent / "output" / f"moving_contacts_{args.rail}_{args.support}.json", summary)


if __name__ == "__main__":
    main()
