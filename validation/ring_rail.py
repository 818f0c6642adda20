"""Ring rail against a long pinned rail under moving contacts (issue #18): the end effect in the time domain, and
the cost of a run.

The refined scenario at 300 km/h with moving contacts on a beam rail on point pads (rail and wheelset modes to
2.5 kHz, 4e-5 s steps: the small model of the tests), friction off, under one sample of the German spectrum, 0.04 s.
The reference is a pinned rail of 192 bays (121 m) with the track file's end dampers: its ends are >= 50 m from the
wheels, so a reflection needs >= 97 m of travel, 45 ms at the bending waves' highest group velocity (2156 m/s,
section 9): over the run it is the infinite track. Against it: rings (``track.rail_ends = "periodic"``) of 48-192
bays, whose waves come round, and the default pinned rail of 48 bays with its dampers. Each comparison gives the
rms of the wheel-rail force difference relative to the rms of the reference's dynamic force (8 contacts), its
largest value relative to the force's range, the rail's modes and the run's wall time per simulated second.

    python validation/ring_rail.py [--out validation/output/ring_rail] [--cache-dir DIR]

Writes study.json, table.md and its section of validation/REPORT.md (`REPORT_HEADING`).
"""

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs.io import write_report_sections  # noqa: E402
from cvts_mbs.model import build_model, load_scenario  # noqa: E402
from cvts_mbs.simulation import random_profile  # noqa: E402
from cvts_mbs.solvers.time_domain import simulate  # noqa: E402

REPORT = Path(__file__).resolve().parent / "REPORT.md"
REPORT_HEADING = "## 13. Ring rail against a long pinned rail under moving contacts (issue #18)"
STEP_S, DURATION_S, MODES_HZ = 4e-5, 0.04, 2500.0
#: The window all rails hold: the default pinned rail of 48 bays leaves the leading wheel 1.77 m to its end zone.
SHORT_S = 0.02
REFERENCE = ("pinned", 192)
CASES = (("periodic", 48), ("periodic", 96), ("periodic", 144), ("periodic", 192), ("pinned", 48))


def model_for(rail_ends, n_pads, cache_dir):
    scenario = load_scenario("refined_300kmh", rail_model="beam", support="point",
                             **{"track.n_pads": n_pads, "track.rail_ends": rail_ends})
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=MODES_HZ)
    return build_model(dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=MODES_HZ), cache_dir=cache_dir)


def run(model, profile, duration_s):
    started = time.perf_counter()
    result = simulate(model, duration_s, STEP_S, profile=profile, progress=False, friction=False, contacts="moving")
    if result.status != "completed":
        raise RuntimeError(f"run stopped: {result.status}")
    return result.force["wheel_rail"], (time.perf_counter() - started) / duration_s


def pct(rows, rail_ends, n_pads, key):
    return f"{100 * rows[label(rail_ends, n_pads)][key]:.2f} %"


def label(rail_ends, n_pads):
    return f"{'ring' if rail_ends == 'periodic' else 'pinned'} {n_pads} bays ({n_pads * 0.63:.1f} m)"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "output" / "ring_rail"))
    parser.add_argument("--cache-dir", default=None)
    args = parser.parse_args()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    reference_model = model_for(*REFERENCE, args.cache_dir)
    profile = random_profile(reference_model, DURATION_S, seed=1)
    reference, reference_cost = run(reference_model, profile, DURATION_S)
    dynamic = reference - reference[0]
    windows = {"short": int(round(SHORT_S / STEP_S)) + 1, "full": reference.shape[0]}

    def errors(force):
        out = {}
        for window, n in windows.items():
            if force.shape[0] < n:
                out.update({f"rms_{window}": None, f"max_{window}": None})
                continue
            difference = force[:n] - reference[:n]
            out[f"rms_{window}"] = float(np.sqrt(np.mean(difference**2) / np.mean(dynamic[:n] ** 2)))
            out[f"max_{window}"] = float(np.abs(difference).max() / np.ptp(reference[:n]))
        return out

    rows = {label(*REFERENCE): {**errors(reference), "modes": reference_model.rail.n_modes,
                                "wall_s_per_s": reference_cost}}
    for ends, n_pads in CASES:
        model = model_for(ends, n_pads, args.cache_dir)
        force, cost = run(model, profile, DURATION_S if (ends, n_pads) != ("pinned", 48) else SHORT_S)
        rows[label(ends, n_pads)] = {**errors(force), "modes": model.rail.n_modes, "wall_s_per_s": cost}
    summary = {"duration_s": DURATION_S, "short_s": SHORT_S, "step_s": STEP_S, "modes_hz": MODES_HZ, "reference": label(*REFERENCE),
               "dynamic_rms_N": float(np.sqrt(np.mean(dynamic**2))), "force_range_N": float(np.ptp(reference)),
               "rows": rows, "run_time_s": time.perf_counter() - started}
    text = table(summary)
    (folder / "table.md").write_text(text + "\n")
    (folder / "study.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(text)
    write_report_sections(REPORT, report_section(text, summary, folder))


def table(summary):
    short, full = 1e3 * summary["short_s"], 1e3 * summary["duration_s"]
    lines = [f"| rail | rail modes | rms difference / rms dynamic force, {short:g} ms / {full:g} ms | "
             f"max difference / force range, {short:g} ms / {full:g} ms | wall s per simulated s |",
             "|---|---|---|---|---|"]

    def percent(value):
        return "-" if value is None else f"{100 * value:.3f} %"

    for name, row in summary["rows"].items():
        lines.append(f"| {name} | {row['modes']} | {percent(row['rms_short'])} / {percent(row['rms_full'])} | "
                     f"{percent(row['max_short'])} / {percent(row['max_full'])} | {row['wall_s_per_s']:.0f} |")
    return "\n".join(lines)


def report_section(text, summary, folder):
    rel = Path(folder).resolve().relative_to(REPORT.parent)
    rows = summary["rows"]
    return "\n".join([
        REPORT_HEADING, "",
        f"`validation/ring_rail.py` ({rel}/table.md). Moving contacts at 300 km/h, beam rail on point pads (rail and "
        f"wheelset modes to {summary['modes_hz']:g} Hz, {summary['step_s']:g} s steps), friction off, one sample of "
        f"the German spectrum, {summary['duration_s']:g} s; the wheel-rail forces of every rail against the "
        f"reference, {summary['reference']} with its end dampers, whose reflections cannot reach a wheel within the "
        f"run (>= 97 m of travel, 45 ms at 2156 m/s). Dynamic force: rms {summary['dynamic_rms_N'] / 1e3:.2f} kN, "
        f"range {summary['force_range_N'] / 1e3:.1f} kN.", "",
        text, "",
        f"The ring's waves come round it ((L - 20.4 m) / 2156 m/s: 4.6 ms on 48 bays, 18.6 ms on 96): the 48-bay "
        f"ring is off by {pct(rows, 'periodic', 48, 'rms_full')} rms, the 96-bay one by "
        f"{pct(rows, 'periodic', 96, 'rms_full')} (section 9: its receptance within 1.13 %), and from 144 bays on "
        f"what is left, {pct(rows, 'periodic', 144, 'rms_full')} - {pct(rows, 'periodic', 192, 'rms_full')}, is "
        "the floor of two different mode sets (the rings' and the reference's). The default pinned rail of 48 bays "
        f"with its dampers is off by {pct(rows, 'pinned', 48, 'rms_short')} over the {1e3 * summary['short_s']:g} "
        "ms it holds: its leading wheel is 1.77 m from the end zone, so moving contacts at 300 km/h can run 21 ms "
        "on it. The default stays pinned (`cvts_mbs.spec.TrackFile`: the frequency solver's and the stationary "
        "contacts' track, within 1 dB per third-octave band of twice its length, tests/test_track_ends.py); a "
        "moving-contact run longer than the default rail holds takes a ring of >= 96 bays, whose cost per "
        "simulated second does not grow with the distance (a pinned rail's modes, and its cost, grow with the "
        "length it needs: last column).", "",
        f"Run time {summary['run_time_s'] / 60:.1f} min on this machine (other jobs running beside it).",
    ])


if __name__ == "__main__":
    main()
