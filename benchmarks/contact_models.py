"""Contact models of issue #19: cost per evaluation of each contact law for 8 contacts against the point
Hertz law in the same run, and the one-off input preparation of a 10 s run at 300 km/h sampled at
1e-5 s (833 m of rail at 0.83 mm, 1e6 points): the wheel-centre trajectory over the German
irregularity alone and with a 50 mm fresh flat, the flat's closed form, and the contact filter.

Per evaluation: "hertz_trajectory" is the point Hertz law on a precomputed input, so it costs what
Hertz costs; the contact filter changes the input only. The laws are the numpy forms. Times are the best
of ``--repeats`` runs.

In the time domain (`time_domain_costs`): wall seconds per simulated second of each contact model and of point
Hertz with the contact filter, in one process on the same model (wheel_flat_100kmh with its 50 mm flat and the
random irregularity, beam rail on point pads, the default engine and schemes: co-simulation, Newmark + BDF4, the scenario's step 1e-5 s),
each run ``--run-s`` long after one warm-up run per model (numba compilation), relative to point Hertz.

    python benchmarks/contact_models.py [--json PATH] [--cells 32 64 128] [--repeats 5] [--run-s 0.01]
"""

import argparse
import json
import os
import time
import timeit

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.elements.contact import HertzContact, hertz_coefficient  # noqa: E402
from cvts_mbs.elements.contact_models import (contact_patch_half_length_m, winkler_bedding_modulus,  # noqa: E402
                                              winkler_cells, winkler_contact_force)
from cvts_mbs.excitation import FreshWheelFlat, german_high_speed_spectrum, sample_profile  # noqa: E402
from cvts_mbs.excitation.trajectory import (filter_profile, fresh_flat_trajectory,  # noqa: E402
                                            wheel_centre_trajectory)

RADIUS_M, RAIL_CROWN_RADIUS_M, STATIC_LOAD_N = 0.4575, 0.3, 70e3
SPEED_M_S, DURATION_S, SAMPLE_STEP_S = 300 / 3.6, 10.0, 1e-5
N_CONTACTS = 8


def per_call_us(function, repeats):
    """Best time of one call (microseconds) over ``repeats`` batches sized to about 0.2 s."""
    timer = timeit.Timer(function)
    number, _ = timer.autorange()
    return min(timer.repeat(repeats, number)) / number * 1e6


def best_of_s(function, repeats):
    """(result, best wall time in s) of ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - started)
    return result, min(times)


def law_costs(cells, repeats):
    """Microseconds per evaluation (force and tangent of 8 contacts) and the ratio to point Hertz."""
    G = hertz_coefficient(RADIUS_M)
    rng = np.random.default_rng(0)
    approach = G * STATIC_LOAD_N ** (2 / 3) * (1 + 0.2 * rng.standard_normal(N_CONTACTS))
    hertz = HertzContact(np.full(N_CONTACTS, G))
    laws = {"hertz": lambda: (hertz.force(approach), hertz.tangent(approach))}
    compliant = HertzContact(np.full(N_CONTACTS, G), compliance=2e-10)
    laws["hertz_series_compliance"] = lambda: (compliant.force(approach), compliant.tangent(approach))
    modulus = winkler_bedding_modulus(G, RADIUS_M)
    for n_cells in cells:
        positions, width = winkler_cells(0.013, n_cells)
        profile = 1e-6 * rng.standard_normal((N_CONTACTS, n_cells))
        laws[f"winkler_{n_cells}_cells"] = (lambda p=positions, w=width, r=profile:
                                            winkler_contact_force(approach, r, p, w, RADIUS_M, modulus))
    cost = {name: per_call_us(law, repeats) for name, law in laws.items()}
    return {name: {"us_per_evaluation": us, "ratio_to_hertz": us / cost["hertz"]} for name, us in cost.items()}


def input_costs(repeats):
    """Seconds of the one-off input preparation for one contact of the 10 s run."""
    spacing = SPEED_M_S * SAMPLE_STEP_S
    n = int(round(DURATION_S / SAMPLE_STEP_S))
    x = spacing * np.arange(n)
    spectrum = german_high_speed_spectrum("vertical", "low")
    sample = sample_profile(spectrum, x[-1] + spacing, 2e-3, seed=19)
    rail = sample(x)
    flat = FreshWheelFlat(length_m=0.05, wheel_radius_m=RADIUS_M)
    combined = rail + flat.profile(x)
    half_length = float(contact_patch_half_length_m(STATIC_LOAD_N, hertz_coefficient(RADIUS_M), RADIUS_M,
                                                    RAIL_CROWN_RADIUS_M))
    trajectories = {"trajectory_irregularity": rail, "trajectory_irregularity_and_50mm_flat": combined}
    report = {"points": n, "spacing_m": spacing, "contact_patch_half_length_m": half_length}
    for name, profile in trajectories.items():
        lifted, seconds = best_of_s(lambda p=profile: wheel_centre_trajectory(x, p, RADIUS_M), repeats)
        report[name] = {"seconds": seconds, "largest_lift_over_the_profile_m": float(np.max(lifted - profile))}
    others = {"fresh_flat_closed_form": lambda: fresh_flat_trajectory(x, flat),
              "contact_filter_profile": lambda: filter_profile(x, rail, half_length)}
    for name, task in others.items():
        report[name] = {"seconds": best_of_s(task, repeats)[1]}
    return report


def time_domain_costs(run_s, repeats):
    """Wall s per simulated s of each contact model (best of ``repeats`` runs taken in turn; setup and input
    preparation included in ``wall_s``, not in the per-step rate) and the ratio to point Hertz."""
    import cvts_mbs

    variants = {"hertz": {}, "hertz_trajectory": {"contact.model": "hertz_trajectory"},
                "winkler": {"contact.model": "winkler"}, "hertz_contact_filter": {"contact.contact_filter": True}}
    sims = {name: cvts_mbs.Simulation("wheel_flat_100kmh", progress=False, rail_model="beam", support="point",
                                      **overrides) for name, overrides in variants.items()}
    for sim in sims.values():
        sim.simulate(duration_s=0.001, irregularity=True, progress=False)          # warm-up: compile, build
    rates, walls = {name: [] for name in sims}, {name: [] for name in sims}
    for _ in range(repeats):          # in turn, so that a change of the machine's load falls on every model
        for name, sim in sims.items():
            run = sim.simulate(duration_s=run_s, irregularity=True, progress=False)
            rates[name].append(run.metadata["wall_s_per_step"] / run.metadata["step_s"])
            walls[name].append(run.metadata["wall_time_s"])
    report = {name: {"wall_s_per_simulated_s": min(rates[name]), "wall_s": min(walls[name])} for name in sims}
    for entry in report.values():
        entry["ratio_to_hertz"] = entry["wall_s_per_simulated_s"] / report["hertz"]["wall_s_per_simulated_s"]
    return report


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="also write the results to PATH")
    parser.add_argument("--cells", nargs="+", type=int, default=[32, 64, 128], help="Winkler cells per contact")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--run-s", type=float, default=0.01, help="simulated time of each time-domain run, s")
    args = parser.parse_args()
    report = {"contacts": N_CONTACTS, "laws": law_costs(args.cells, args.repeats),
              "inputs_10s_300kmh": input_costs(max(1, args.repeats // 2)),
              "time_domain": time_domain_costs(args.run_s, max(1, args.repeats // 2))}
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as out:
            out.write(text + "\n")


if __name__ == "__main__":
    main()
