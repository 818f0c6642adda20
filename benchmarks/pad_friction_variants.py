"""Railpad Berg friction per pad (on the pad's mean deflection, the solvers' choice) against per pad node:
what each costs per force evaluation and what it changes.

The FD Zener part of the pads is linear, so it is exact in modal coordinates either way
(`cvts_mbs.solvers.time_domain.CoupledForces`); only the friction is nonlinear. Per pad, the solvers
evaluate Berg's law once on the pad's mean deflection ``sum_i w_i d_i``; the alternative evaluates it at
every pad node i with the node's share ``w_i F_max`` (the model's nodal pad law) on the node's own
deflection. The two agree when a pad compresses uniformly and differ when it tilts or bends under load.

Method: a time-domain run of the scenario (default the refined model: solid rails, surface pads) under the
German spectrum keeps the rail modal coordinates of every step; both friction variants are then driven
open-loop along that trajectory (each with its own Berg history), and compared by the pad friction forces
(sum over each pad's nodes) and by the generalized forces on the rail modes. Cost: wall time per force
evaluation of each variant's products and Berg law for both rails (the rest of the force evaluation is
common to both).

    python benchmarks/pad_friction_variants.py [--rail solid|beam] [--support surface|point] [--duration S]

Writes benchmarks/output/pad_friction_variants_<rail>_<support>.json.
"""

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.exudyn_adapter import integrate_coupled  # noqa: E402
from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.simulation import Simulation, random_profile  # noqa: E402
from cvts_mbs.solvers import time_domain as td  # noqa: E402

STEP = 1e-5
#: Fade-in of the random profile, s (short: the run is short).
FADE_IN_S = 0.005


def rail_trajectory(model, state, n_steps, seed=1):
    """Rail modal coordinates (n_steps, 2 n_r) of a run under the German spectrum (mean-deflection friction)."""
    profile = random_profile(model, n_steps * STEP, seed)
    inputs = td.contact_inputs(model, np.arange(n_steps + 1) * STEP, profile, fade_in_s=FADE_IN_S)
    forces = td.CoupledForces(model, state.q, STEP, inputs)
    recorder = td._Recorder(model, forces, n_steps, n_steps, progress=False)
    recorder.initial(state.q)
    kept = []

    def post_step(q, v, a, t):
        kept.append(q[forces.rails].copy())
        return recorder(q, v, a, t)

    integrate_coupled(td._rigid_specs(model, state.q), td._modal_specs(model, state.q), forces, post_step, STEP,
                      n_steps, relative_tolerance=td.NEWTON_TOLERANCES[0],
                      absolute_tolerance=td.NEWTON_TOLERANCES[1], jacobian_diagonal=forces.jacobian_diagonal(model))
    return forces, np.array(kept)


def variants(model, forces, state):
    """The two friction variants as (deflections(q_rail) -> (n, ) per element, pad totals(F), stepper,
    generalized force(F) -> (2 n_r,))."""
    pads = model.groups["pads"]
    n_nodes = pads.n_elements // 2
    rails = [model.blocks["rail_0"], model.blocks["rail_1"]]
    shapes = -pads.rows[:n_nodes, rails[0]].toarray()                  # (n_nodes, n_r), the same for both rails
    # deflections (compression positive) d = -shapes q per rail; generalized force of element forces f: shapes^T f
    owners = pads.owners[:n_nodes]
    n_r, n_pads = forces.n_r, forces.n_pads
    q0 = state.q[forces.rails]
    mean_rows = forces.rail_rows[4 + forces.n_dampers:]                 # (n_pads, n_r): -A, pad means

    def mean_deflection(q_rail):
        return -(mean_rows @ q_rail.reshape(2, n_r).T).T.ravel()

    def nodal_deflection(q_rail):
        return -(shapes @ q_rail.reshape(2, n_r).T).T.ravel()

    def mean_generalized(force):
        return (mean_rows.T @ force.reshape(2, n_pads).T).T.ravel()

    def nodal_generalized(force):
        return (shapes.T @ force.reshape(2, n_nodes).T).T.ravel()

    owner_index = np.concatenate([owners, owners + n_pads])
    mean_law = model.scenario.track.pad.friction
    nodal_law = pads.element.friction                                 # per node: F_max w_i
    return {
        "mean": (mean_deflection, lambda f: f, mean_law.stepper(x0=mean_deflection(q0), n_elements=2 * n_pads),
                 mean_generalized),
        "nodal": (nodal_deflection, lambda f: np.bincount(owner_index, f, 2 * n_pads),
                  nodal_law.stepper(x0=nodal_deflection(q0)), nodal_generalized),
    }, n_nodes


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail", default="solid", choices=("solid", "beam"))
    parser.add_argument("--support", default="surface", choices=("surface", "point"))
    parser.add_argument("--duration", type=float, default=0.02, help="simulated time, s")
    args = parser.parse_args(argv)
    sim = Simulation("refined_300kmh", rail_model=args.rail, support=args.support)
    model, state = sim.model, sim.static
    n_steps = int(round(args.duration / STEP))
    forces, trajectory = rail_trajectory(model, state, n_steps)
    laws, n_nodes = variants(model, forces, state)
    pad_force, generalized, cost = {}, {}, {}
    for name, (deflection, totals, stepper, to_modes) in laws.items():
        pad_force[name] = np.array([totals(stepper.commit(deflection(q))) for q in trajectory])
        generalized[name] = np.array([to_modes(stepper.force(deflection(q))) for q in trajectory[-200:]])
        sample = trajectory[len(trajectory) // 2]
        repeats = 200
        started = time.perf_counter()
        for _ in range(repeats):
            to_modes(stepper.force(deflection(sample)))
        cost[name] = 1e6 * (time.perf_counter() - started) / repeats
    swing = np.max(np.abs(pad_force["mean"] - pad_force["mean"][0]))
    difference = np.max(np.abs(pad_force["nodal"] - pad_force["mean"]))
    modal_difference = (np.linalg.norm(generalized["nodal"] - generalized["mean"])
                        / np.linalg.norm(generalized["mean"]))
    summary = {"rail": args.rail, "support": args.support, "steps": n_steps, "step_s": STEP,
               "pad_nodes_per_rail": n_nodes, "pads_per_rail": forces.n_pads, "rail_modes": forces.n_r,
               "us_per_evaluation": cost, "cost_ratio_nodal_to_mean": cost["nodal"] / cost["mean"],
               "max_pad_friction_swing_N": float(swing),
               "max_pad_friction_difference_N": float(difference),
               "relative_pad_friction_difference": float(difference / swing) if swing > 0 else 0.0,
               "relative_generalized_force_difference": float(modal_difference),
               "machine": f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}"}
    print(f"{args.rail}/{args.support}: {n_nodes} pad nodes and {forces.n_pads} pads per rail; per evaluation "
          f"mean {cost['mean']:.0f} us, nodal {cost['nodal']:.0f} us ({summary['cost_ratio_nodal_to_mean']:.1f}x); "
          f"pad friction swing {swing:.4g} N, nodal - mean up to {difference:.3g} N "
          f"({100 * summary['relative_pad_friction_difference']:.2f} %); generalized forces "
          f"{100 * modal_difference:.2f} %")
    write_json(Path(__file__).resolve().parent / "output" / f"pad_friction_variants_{args.rail}_{args.support}.json",
               summary)


if __name__ == "__main__":
    main()
