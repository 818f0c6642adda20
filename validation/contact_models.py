"""Contact models (issue #19) in the coupled model: peak wheel-rail force of fresh wheel flats against speed and
of the dipped joint for point Hertz on the combined profile (``hertz``), on the wheel-centre trajectory
(``hertz_trajectory``) and the Winkler bedding (``winkler``); the contact filter's effect on the PSDs of
refined_300kmh above 1 kHz (frequency solver).

Time domain: beam rail on point pads (the scenarios' default step 1e-5 s resolves its modes), the default engine
(co-simulation, Newmark + BDF4, the scenarios' step), smooth rails. A flat (wheel_flat_100kmh's ``[[defects]]``, 50 mm and 20 mm) runs
until 15 ms after it reaches the rail; its peak is the largest force on its wheel. The dipped joint
(dipped_joint_200kmh) as the scenario gives it (0.05 s), the peak over all wheels.

    python validation/contact_models.py [--out validation/output/contact_models] [--speeds 50 100 150 200]

Writes peaks.json, table.md, flat_peaks.png, filter_psd.png, and its section of validation/REPORT.md (`REPORT_HEADING`
to the next section or the end; replaced when present, else appended).
"""

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import cvts_mbs  # noqa: E402
from cvts_mbs.io import write_report_sections  # noqa: E402
from cvts_mbs.spec import CONTACT_MODELS, load_spec  # noqa: E402

FAST = {"rail_model": "beam", "support": "point"}
REPORT = Path(__file__).resolve().parent / "REPORT.md"
REPORT_HEADING = "## 6. Contact models (issue #19)"
FLATS_M = (0.05, 0.02)
#: Time after the flat reaches the rail that the run covers, s (the impact and its first rebound).
AFTER_IMPACT_S = 0.015


def flat_peak_N(model, speed_km_h, length_m, cache_dir):
    """Peak force (N) on the flat's wheel and the static load (N)."""
    table = dict(load_spec("wheel_flat_100kmh").defects[0], length_m=length_m)
    sim = cvts_mbs.Simulation("wheel_flat_100kmh", cache_dir=cache_dir, progress=False, **FAST,
                              **{"contact.model": model, "running.speed_km_h": float(speed_km_h), "defects": [table]})
    duration = table["start_m"] / sim.scenario.speed_m_s + AFTER_IMPACT_S
    result = sim.simulate(duration_s=round(duration, 5), progress=False)
    if result.status != "completed":
        raise RuntimeError(f"{model}, {speed_km_h} km/h, {length_m} m flat: {result.status}")
    wheel = 2 * (table["wheelset"] - 1) + ("right", "left").index(table["side"])
    return float(np.max(result.force["wheel_rail"][:, wheel])), float(np.mean(sim.static.wheel_loads_N))


def joint_peak_N(model, cache_dir):
    sim = cvts_mbs.Simulation("dipped_joint_200kmh", cache_dir=cache_dir, progress=False, **FAST,
                              **{"contact.model": model})
    result = sim.simulate(progress=False)
    if result.status != "completed":
        raise RuntimeError(f"{model}, dipped joint: {result.status}")
    return float(np.max(result.force["wheel_rail"]))


def filter_effect(cache_dir):
    """refined_300kmh's PSDs (frequency solver, as the scenario: solid rail) without and with the contact filter
    and with the Winkler bed (its zone's averaging): the rms above 1 kHz and the PSDs."""
    out = {}
    for label, overrides in (("hertz", {}), ("hertz + contact filter", {"contact.contact_filter": True}),
                             ("winkler", {"contact.model": "winkler"})):
        sim = cvts_mbs.Simulation("refined_300kmh", cache_dir=cache_dir, progress=False, **overrides)
        result = sim.frequency()
        above = result.freq_hz > 1000.0
        df = sim.scenario.frequency_step_hz
        out[label] = {"half_length_m": sim.scenario.contact_averaging_half_length_m(), "freq_hz": result.freq_hz,
                      "psd": {name: result.psd[name][:, 0] for name in ("wheel_rail_force", "rail_acc")},
                      "rms_above_1kHz": {name: float(np.sqrt(np.sum(result.psd[name][above, 0]) * df))
                                         for name in ("wheel_rail_force", "rail_acc")}}
    return out


def plot(flats, speeds, filtering, folder):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(FLATS_M), figsize=(10, 4), sharey=True)
    for ax, length in zip(axes, FLATS_M):
        for model in CONTACT_MODELS:
            ax.plot(speeds, [flats[model][f"{length:g}"][str(v)] / 1e3 for v in speeds], "o-", label=model)
        ax.set(title=f"{1e3 * length:g} mm fresh flat", xlabel="speed (km/h)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("peak wheel-rail force (kN)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(folder / "flat_peaks.png", dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, name, unit in zip(axes, ("wheel_rail_force", "rail_acc"), ("N^2/Hz", "(m/s^2)^2/Hz")):
        for label, run in filtering.items():
            ax.loglog(run["freq_hz"], run["psd"][name], label=label, lw=0.8)
        ax.set(title=f"refined_300kmh: {name}", xlabel="frequency (Hz)", ylabel=f"PSD ({unit})", xlim=(100, 5000))
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(folder / "filter_psd.png", dpi=120)
    plt.close(fig)


def table(flats, joint, static_N, speeds, filtering):
    lines = [f"Peak wheel-rail force (kN; static {static_N / 1e3:.1f} kN), beam rail on point pads:", "",
             "| defect | speed (km/h) | " + " | ".join(CONTACT_MODELS) + " |", "|---|---|" + "---|" * len(CONTACT_MODELS)]
    for length in FLATS_M:
        for v in speeds:
            lines.append(f"| {1e3 * length:g} mm flat | {v:g} | "
                         + " | ".join(f"{flats[m][f'{length:g}'][str(v)] / 1e3:.1f}" for m in CONTACT_MODELS) + " |")
    lines.append("| dipped joint (10 mrad) | 200 | " + " | ".join(f"{joint[m] / 1e3:.1f}" for m in CONTACT_MODELS) + " |")
    base = filtering["hertz"]["rms_above_1kHz"]
    lines += ["", "refined_300kmh (frequency solver, solid rail), rms above 1 kHz relative to point Hertz:", "",
              "| contact | averaging half-length (mm) | wheel-rail force | rail acceleration |", "|---|---|---|---|"]
    for label, run in filtering.items():
        a = run["half_length_m"]
        lines.append(f"| {label} | {'-' if a is None else f'{1e3 * a:.2f}'} | "
                     + " | ".join(f"{run['rms_above_1kHz'][n] / base[n]:.3f}" for n in ("wheel_rail_force", "rail_acc"))
                     + " |")
    return "\n".join(lines) + "\n"


def report_section(text, flats, speeds, folder):
    """The REPORT.md section: method, the table, the figures, what the numbers say."""
    fast, slow = str(max(speeds)), str(min(speeds))
    big = {m: flats[m]["0.05"] for m in CONTACT_MODELS}
    rel = Path(folder).resolve().relative_to(REPORT.parent)
    return "\n".join([
        REPORT_HEADING, "",
        "`validation/contact_models.py`. Time domain: beam rail on point pads, the default engine and schemes "
        "(co-simulation, Newmark + BDF4) at the scenarios' step (1e-5 s), smooth rails; the fresh flats of wheel_flat_100kmh (50 mm, and 20 mm by an override of "
        "its `[[defects]]`), each run to 15 ms after the flat reaches the rail, and dipped_joint_200kmh. `hertz`: point "
        "Hertz on the radial profile of the flat (the combined profile); `hertz_trajectory`: point Hertz on the "
        "wheel-centre trajectory (a lone fresh flat on a smooth rail: its closed form, the wheel pivoting on the "
        "flat's edges); `winkler`: 128 independent springs over +-20 mm with the combined profile under each, loss "
        "of contact per spring. Frequency solver: refined_300kmh as the scenario gives it (solid rail), with the "
        "contact filter (the Hertz patch at the static load, R300 crown) and with the Winkler bed (its "
        "linearisation averages the roughness over its static zone sqrt(2 R delta0)).", "",
        text.split("\nRun time")[0], "",
        f"![flat peaks]({rel}/flat_peaks.png)", f"![filter PSDs]({rel}/filter_psd.png)", "",
        f"Hertz on the raw profile of the 50 mm flat grows with speed to {big['hertz'][fast] / 1e3:.0f} kN at "
        f"{float(fast):g} km/h, where the trajectory gives {big['hertz_trajectory'][fast] / 1e3:.0f} kN and the "
        f"Winkler bed {big['winkler'][fast] / 1e3:.0f} kN: the overestimate of Hertz on the raw profile of a short "
        "defect that the literature reports (Wu & Thompson 2002; Pieringer, Kropp & Nielsen 2014); the bed spreads "
        "the landing over its zone and gives the lowest peaks. At "
        f"{float(slow):g} km/h the trajectory is above the raw profile ({big['hertz_trajectory'][slow] / 1e3:.0f} "
        f"against {big['hertz'][slow] / 1e3:.0f} kN): same depth, another shape (the centre turns about the edge "
        "and lands with a slope jump at the flat's centre). The causes are not separated here. The dipped joint's "
        "0.5 m ramps are smooth on the contact's scale: the "
        "three models agree there within about 1 %. The contact filter lowers the response above 1 kHz (table) as "
        "sin(ka)/(ka) does at k = 2 pi f / V; the Winkler bed's zone is sqrt(2) times the circular Hertz patch and "
        "averages more. Left out: the patch's lateral extent and curvature (2D), the rail's and the wheel's "
        "non-Hertzian elastic coupling between the springs (a Winkler bed has no shear).", "",
        text.split("\n")[-2], ""])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="validation/output/contact_models")
    parser.add_argument("--speeds", nargs="+", type=float, default=[50.0, 100.0, 150.0, 200.0])
    parser.add_argument("--cache-dir")
    args = parser.parse_args()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    flats, joint, static = {}, {}, None
    for model in CONTACT_MODELS:
        flats[model] = {f"{length:g}": {} for length in FLATS_M}
        for length in FLATS_M:
            for v in args.speeds:
                flats[model][f"{length:g}"][str(v)], static = flat_peak_N(model, v, length, args.cache_dir)
                print(f"{model:17s} {1e3 * length:g} mm flat {v:5.0f} km/h: {flats[model][f'{length:g}'][str(v)] / 1e3:7.1f} kN",
                      flush=True)
        joint[model] = joint_peak_N(model, args.cache_dir)
        print(f"{model:17s} dipped joint: {joint[model] / 1e3:.1f} kN", flush=True)
    time_domain_s = time.perf_counter() - started
    filtering = filter_effect(args.cache_dir)
    plot(flats, args.speeds, filtering, folder)
    text = table(flats, joint, static, args.speeds, filtering)
    wall = time.perf_counter() - started
    text += f"\nRun time {wall / 60:.1f} min ({time_domain_s / 60:.1f} min time domain) on this machine.\n"
    (folder / "table.md").write_text(text)
    summary = {"flats_N": flats, "dipped_joint_N": joint, "static_wheel_load_N": static, "speeds_km_h": args.speeds,
               "filter": {label: {"half_length_m": run["half_length_m"], "rms_above_1kHz": run["rms_above_1kHz"]}
                          for label, run in filtering.items()}, "wall_time_s": wall}
    (folder / "peaks.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_report_sections(REPORT, report_section(text, flats, args.speeds, folder))
    print(text)


if __name__ == "__main__":
    main()
