"""Frequency-domain solver speed: substructured block solve against a dense solve per frequency.

Refined scenario (solid rail by the waveguide model, surface pads, elastic wheelsets), 1-5000 Hz at
1 Hz. Baseline in the same run: the whole assembled system (both rails, all modes) solved densely
per frequency, timed on a sample of frequencies and scaled to 5000; both give the same contact
forces (checked here on the sample). Writes benchmarks/output/frequency_solver.json.

    python benchmarks/frequency_solver.py [--rail solid|beam] [--support surface|point] [--sample N]
"""

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.model import gram  # noqa: E402
from cvts_mbs.simulation import Simulation  # noqa: E402
from cvts_mbs.solvers.frequency import RailReceptance, solve_frequency  # noqa: E402


def dense_parts(model):
    """Frequency-independent dense products rows^T diag(w) rows of each group (each group's
    elements share one law scaled by w), assembled once for the baseline."""
    groups = model.groups
    k_h = groups["contacts"].element.linear_stiffness(groups["contacts"].static_force)
    unit = {"secondary": np.ones(4), "primary": np.ones(8), "pads": groups["pads"].shares, "contacts": k_h,
            "end_dampers": groups["end_dampers"].damping}
    return {name: gram(g.rows, unit[name]).toarray() for name, g in groups.items()}


def dense_contact_forces(model, freq_hz, assembled):
    """Contact forces (n_f, 8) by a dense LU of the full system per frequency (friction off): with
    the products of `dense_parts` a frequency costs one dense complex solve."""
    groups = model.groups
    k_h = groups["contacts"].element.linear_stiffness(groups["contacts"].static_force)
    rows_c = groups["contacts"].rows
    base = model.stiffness.toarray() + assembled["contacts"]
    pad_law, primary = model.scenario.track.pad.zener, groups["primary"].element.zener
    out = []
    for f in freq_hz:
        w = 2 * np.pi * f
        sec = groups["secondary"]
        a = (base - w**2 * np.diag(model.mass) + 1j * w * model.damping.toarray()
             + (sec.stiffness[0] + 1j * w * sec.damping[0]) * assembled["secondary"]
             + primary.complex_stiffness(f)[0] * assembled["primary"]
             + pad_law.complex_stiffness(f)[0] * assembled["pads"]
             + 1j * w * assembled["end_dampers"])
        r = np.repeat(np.exp(-1j * w * model.wheel_lags_m / model.scenario.speed_m_s), 2)
        q = np.linalg.solve(a, -(rows_c.T @ (k_h * r)))
        out.append(k_h * (rows_c @ q + r))
    return np.array(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail", default="solid", choices=("solid", "beam"))
    parser.add_argument("--support", default="surface", choices=("surface", "point"))
    parser.add_argument("--sample", type=int, default=10, help="frequencies timed for the dense baseline")
    parser.add_argument("--out", default=str(Path(__file__).parent / "output" / "frequency_solver.json"))
    args = parser.parse_args()

    sim = Simulation("refined_300kmh", rail_model=args.rail, support=args.support)
    started = time.perf_counter()
    model = sim.model
    build_s = time.perf_counter() - started
    spectrum = sim.scenario.irregularity_spectrum()
    freq = np.arange(1.0, 5001.0)

    timings = {}
    for friction in (False, True):
        started = time.perf_counter()
        solve_frequency(model, freq, spectrum, friction=friction)
        timings["friction" if friction else "linear"] = time.perf_counter() - started
    sample = np.linspace(50.0, 4950.0, args.sample)
    assembled = dense_parts(model)
    started = time.perf_counter()
    dense = dense_contact_forces(model, sample, assembled)
    dense_per_f = (time.perf_counter() - started) / sample.size
    check = solve_frequency(model, sample, spectrum, friction=False).frf["wheel_rail_force"]
    error = float(np.max(np.abs(check - dense)) / np.max(np.abs(dense)))
    pads = model.groups["pads"]
    n = pads.n_elements // 2
    blocks = RailReceptance(model.rail.omega_rad_s, 0.02, -pads.rows[:n, model.blocks["rail_0"]].toarray(),
                            pads.shares[:n], np.zeros((1, model.rail.n_modes)), np.zeros((1, model.rail.n_modes))).blocks
    report = {
        "scenario": sim.scenario.name, "rail_model": args.rail, "support": args.support,
        "n_q": model.n_q, "rail_modes_per_rail": model.rail.n_modes, "pad_nodes_per_rail": n,
        "rail_blocks": len(blocks), "largest_block": int(max(b.size for b in blocks)),
        "model_build_s": build_s, "frequencies": freq.size,
        "substructured_linear_s": timings["linear"], "substructured_with_friction_s": timings["friction"],
        "dense_per_frequency_s": dense_per_f, "dense_5000_frequencies_s_extrapolated": dense_per_f * freq.size,
        "speedup_linear": dense_per_f * freq.size / timings["linear"],
        "max_relative_difference_to_dense": error, "load_average": os.getloadavg(),
    }
    write_json(args.out, report)
    for key, value in report.items():
        print(f"{key:40s} {value}")
    if error > 1e-6:
        raise SystemExit(f"substructured and dense solutions differ by {error:.2e}")


if __name__ == "__main__":
    main()
