"""Wave arrival between wheelsets (issue #18): when can a rail wave from wheelset 1's wheel-flat impact reach
wheelset 2?

The scenario wheel_flat_100kmh (50 mm fresh flat on the right wheel of wheelset 1 at 100 km/h) is run in the
time domain as validation/contact_models.py does (beam rail on point pads, the default engine) and as the
scenario gives it (solid waveguide rail on surface pads). From wheelset 1's contact force the impact's
frequency content (amplitude spectrum of the force change; "significant": within 20 dB of its peak) is
taken; the group velocity of vertical bending waves over that band gives the earliest arrival of
significant bending energy at wheelset 2, D / max c_g (D the wheelsets' spacing in the vehicle file):

- Timoshenko rail (the beam rail's section) on the scenario's pads: exact Floquet waves of the periodic
  track (`periodic_rail_group_velocity`, the pads' storage stiffness Re K*(f) of their FD Zener law; Berg
  friction and the pads' loss left out), and the free rail (closed form);
- solid rail (waveguide section, half: the symmetric family): the lowest free-wave branch, vertical
  bending below 5 kHz (central differences of `dispersion` in k; pads left out: above the pinned-pinned
  band their effect on c_g is < 1 %, as the Timoshenko rail shows).

These are compared with the times in the runs: wheelset 1 leaves the rail at the flat's edge, lands on
the rail (the impact) and peaks; wheelset 2's contact force first departs from its static value (by 0.1 %,
1 % and 10 %) and wheelset 2 loses contact.

    python validation/wave_arrival.py [--out validation/output/wave_arrival]

Writes arrival.json, table.md and its section of validation/REPORT.md (`REPORT_HEADING`).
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
from cvts_mbs.modal.waveguide import dispersion, waveguide_section_matrices  # noqa: E402
from cvts_mbs.spec import load_spec  # noqa: E402
from cvts_mbs.track.dynamic_stiffness import PeriodicRail, TimoshenkoBeam  # noqa: E402
from cvts_mbs.track.influence import static_influence_line  # noqa: E402
from cvts_mbs.track.wave_speed import free_rail_group_velocity, periodic_rail_group_velocity  # noqa: E402

REPORT = Path(__file__).resolve().parent / "REPORT.md"
REPORT_HEADING = "## 9. Wave arrival between wheelsets (issue #18)"
SCENARIO = "wheel_flat_100kmh"
RUNS = {"beam rail, point pads": {"rail_model": "beam", "support": "point"},
        "solid rail, surface pads": {"rail_model": "solid", "support": "surface"}}
AFTER_IMPACT_S = 0.015
SIGNIFICANT_DB = -20.0
FREQ_HZ = np.arange(20.0, 5000.0, 10.0)
#: Below this frequency the lowest symmetric free-wave branch of the CHN60 half section is vertical bending.
SOLID_BENDING_MAX_HZ = 5000.0
DEPARTURES = (0.001, 0.01, 0.1)
#: Ring rails (bays) compared with the infinite track, and the bands of the comparison, Hz.
RING_BAYS = (48, 96, 192)
RING_BANDS_HZ = ((10.0, 100.0), (100.0, 500.0), (500.0, 1500.0), (1500.0, 5000.0))


def run(overrides, cache_dir):
    """Time-domain run of the scenario to 15 ms after the flat reaches the rail: (time (n,), wheel-rail forces
    (n, 8), static wheel loads (8,), wheel indices of the flat's wheel and of the wheel behind it)."""
    table = dict(load_spec(SCENARIO).defects[0])
    sim = cvts_mbs.Simulation(SCENARIO, cache_dir=cache_dir, progress=False, **overrides)
    duration = table["start_m"] / sim.scenario.speed_m_s + AFTER_IMPACT_S
    result = sim.simulate(duration_s=round(duration, 5), progress=False)
    if result.status != "completed":
        raise RuntimeError(f"{overrides}: {result.status}")
    side = ("right", "left").index(table["side"])
    flat = 2 * (table["wheelset"] - 1) + side
    return result.time_s, result.force["wheel_rail"], np.asarray(sim.static.wheel_loads_N), flat, flat + 2


def events(time_s, force, static, flat, behind):
    """Times (s) of the flat's wheel leaving the rail, landing (the impact) and peaking, and of the wheel
    behind first departing from its static force and losing contact."""
    lead, follow = force[:, flat], force[:, behind]
    off = np.flatnonzero(lead <= 0)
    landing = off[np.flatnonzero(np.diff(off) > 1)[0]] + 1 if np.any(np.diff(off) > 1) else off[-1] + 1
    out = {"lead_off_s": time_s[off[0]], "lead_impact_s": time_s[landing],
           "lead_peak_s": time_s[np.argmax(lead)], "lead_peak_N": float(lead.max()),
           "behind_peak_N": float(follow.max()), "behind_peak_s": time_s[np.argmax(follow)]}
    for level in DEPARTURES:
        moved = np.flatnonzero(np.abs(follow - static[behind]) > level * static[behind])
        out[f"behind_departs_{level:g}_s"] = time_s[moved[0]] if moved.size else None
    lost = np.flatnonzero(follow <= 0)
    out["behind_loses_contact_s"] = time_s[lost[0]] if lost.size else None
    return {k: (float(v) if v is not None else None) for k, v in out.items()}


def impact_band(time_s, force, static, flat, start_s):
    """Amplitude spectrum of the flat wheel's force change from ``start_s`` on (zero-padded), and the band
    (Hz) within `SIGNIFICANT_DB` of its peak above 20 Hz."""
    window = time_s >= start_s
    change = force[window, flat] - static[flat]
    n = 1 << int(np.ceil(np.log2(16 * change.size)))
    amplitude = np.abs(np.fft.rfft(change, n)) * (time_s[1] - time_s[0])
    freq = np.fft.rfftfreq(n, time_s[1] - time_s[0])
    above = freq >= 20.0
    significant = above & (amplitude >= 10 ** (SIGNIFICANT_DB / 20) * amplitude[above].max())
    return freq, amplitude, (float(freq[significant].min()), float(freq[significant].max()))


def solid_group_velocity(scenario, freq_hz):
    """c_g (m/s) of the lowest free-wave branch of the solid rail (half section), at ``freq_hz``: central
    differences of `dispersion` in k, interpolated to the frequencies; NaN above `SOLID_BENDING_MAX_HZ`."""
    section = waveguide_section_matrices(scenario.rail, scenario.track.rail_section_size_m, half=True)
    k = np.linspace(0.3, 22.0, 120)
    step = 1e-3 * k
    f_lo, f_mid, f_hi = (dispersion(section, kk, n_branches=1)[:, 0] for kk in (k - step, k, k + step))
    speed = 2 * np.pi * (f_hi - f_lo) / (2 * step)
    keep = f_mid <= SOLID_BENDING_MAX_HZ
    values = np.interp(freq_hz, f_mid[keep], speed[keep], left=np.nan, right=np.nan)
    return np.where(freq_hz <= f_mid[keep].max(), values, np.nan)


def group_velocities(scenario):
    beam = TimoshenkoBeam.from_rail(scenario.rail)
    zener = scenario.track.pad.zener
    return {
        "timoshenko_on_pads": periodic_rail_group_velocity(beam, FREQ_HZ, scenario.track.pad_spacing_m,
                                                           lambda f: zener.storage_stiffness(f)),
        "timoshenko_free": free_rail_group_velocity(beam, FREQ_HZ),
        "solid_free": solid_group_velocity(scenario, FREQ_HZ),
    }


def track_checks(scenario):
    """The static influence line over a bay (pad, quarter, mid-span; the pads' static stiffness b) and the
    end effect of ring rails: max |ring / infinite - 1| of the mid-span driving-point receptance per band
    (Timoshenko rail, loss factor 2 x the rail damping ratio; pads: their FD Zener law K*(f))."""
    beam = TimoshenkoBeam.from_rail(scenario.rail, loss_factor=2 * scenario.track.rail_damping_ratio)
    zener, spacing = scenario.track.pad.zener, scenario.track.pad_spacing_m
    line = static_influence_line(beam, spacing, float(np.ravel(zener.b)[0]), [0.0, spacing / 4, spacing / 2])
    freq = np.arange(10.0, 5000.0, 10.0)
    periodic = PeriodicRail(beam, freq, spacing, zener.complex_stiffness)
    infinite = periodic.receptance(spacing / 2, [spacing / 2])[:, 0]
    ring = {}
    for n in RING_BAYS:
        error = np.abs(periodic.ring_receptance(n, spacing / 2, [spacing / 2])[:, 0] / infinite - 1)
        ring[str(n)] = [float(error[(freq >= low) & (freq < high)].max()) for low, high in RING_BANDS_HZ]
    return {"influence_line_m_N": dict(zip(("pad", "quarter", "mid_span"), map(float, line))),
            "pad_static_stiffness_N_m": float(np.ravel(zener.b)[0]), "ring_end_effect": ring}


def track_ring(bays, summary):
    return summary["track"]["ring_end_effect"][bays]


def fastest_in(freq, speed, band):
    inside = (freq >= band[0]) & (freq <= band[1]) & np.isfinite(speed)
    j = np.flatnonzero(inside)[np.argmax(speed[inside])]
    return float(speed[j]), float(freq[j])


def table(summary):
    d = summary["distance_m"]
    lines = [f"Wheelsets 1 and 2 are {d:g} m apart (vehicle file); times in ms from the start of the run.", "",
             "| run | impact band (Hz) | rail model for c_g | max c_g in band (m/s) at (Hz) | earliest arrival "
             "D / max c_g (ms) |", "|---|---|---|---|---|"]
    for label, run_ in summary["runs"].items():
        band = run_["impact_band_hz"]
        for model in run_["arrival"]:
            a = run_["arrival"][model]
            lines.append(f"| {label} | {band[0]:.0f}-{band[1]:.0f} | {model} | {a['max_group_velocity_m_s']:.0f} at "
                         f"{a['at_hz']:.0f} | {1e3 * a['earliest_arrival_s']:.3f} |")
    lines += ["", "| run | wheelset 1 leaves the rail | lands (impact) | peak (kN) | wheelset 2 departs from "
              "static by 0.1 % / 1 % / 10 % | wheelset 2 peak (kN) | wheelset 2 loses contact | loss after "
              "the impact |", "|---|---|---|---|---|---|---|---|"]
    for label, run_ in summary["runs"].items():
        e = run_["events"]
        ms = lambda key: "-" if e[key] is None else f"{1e3 * e[key]:.2f}"  # noqa: E731
        after = "-" if e["behind_loses_contact_s"] is None else \
            f"{1e3 * (e['behind_loses_contact_s'] - e['lead_impact_s']):.2f}"
        departs = " / ".join(ms(f"behind_departs_{level:g}_s") for level in DEPARTURES)
        lines.append(f"| {label} | {ms('lead_off_s')} | {ms('lead_impact_s')} | {e['lead_peak_N'] / 1e3:.1f} at "
                     f"{ms('lead_peak_s')} | {departs} | {e['behind_peak_N'] / 1e3:.1f} at {ms('behind_peak_s')} | "
                     f"{ms('behind_loses_contact_s')} | {after} |")
    track = summary["track"]
    line = track["influence_line_m_N"]
    lines += ["", f"Static influence line (pads' static stiffness {track['pad_static_stiffness_N_m'] / 1e6:.1f} MN/m): "
              "deflection at the load, 1e-8 m/N: " + ", ".join(f"{k.replace('_', '-')} {1e8 * v:.4f}"
                                                               for k, v in line.items())
              + f" (mid-span +{100 * (line['mid_span'] / line['pad'] - 1):.2f} % over the pad).", "",
              "Ring rail against the infinite track, mid-span driving-point receptance, max |ring / infinite - 1|:", "",
              "| bays (length) | " + " | ".join(f"{a:g}-{b:g} Hz" for a, b in RING_BANDS_HZ) + " |",
              "|---|" + "---|" * len(RING_BANDS_HZ)]
    for n, errors in track["ring_end_effect"].items():
        lines.append(f"| {n} ({int(n) * summary['pad_spacing_m']:.1f} m) | " + " | ".join(f"{100 * e:.2f} %" for e in errors) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "output" / "wave_arrival"))
    parser.add_argument("--cache-dir", default=None)
    args = parser.parse_args()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    scenario = cvts_mbs.Simulation(SCENARIO, progress=False).scenario
    positions = scenario.vehicle.wheelset_positions_m
    distance = float(abs(positions[0] - positions[1]))
    end_distance = float(scenario.track.rail_length_m / 2 - positions[0])      # wheelset 1 leads, at centre + x_1
    speeds = group_velocities(scenario)
    start_s = dict(load_spec(SCENARIO).defects[0])["start_m"] / scenario.speed_m_s - 1e-3
    summary = {"scenario": SCENARIO, "distance_m": distance, "end_distance_m": end_distance,
               "pad_spacing_m": scenario.track.pad_spacing_m,
               "reflection_path_m": 2 * end_distance + distance, "significant_db": SIGNIFICANT_DB, "runs": {},
               "group_velocity": {"freq_hz": FREQ_HZ.tolist(), **{k: v.tolist() for k, v in speeds.items()}}}
    for label, overrides in RUNS.items():
        time_s, force, static, flat, behind = run(overrides, args.cache_dir)
        _, _, band = impact_band(time_s, force, static, flat, start_s)
        arrival = {}
        for model, speed in speeds.items():
            fastest, at = fastest_in(FREQ_HZ, speed, band)
            arrival[model] = {"max_group_velocity_m_s": fastest, "at_hz": at, "earliest_arrival_s": distance / fastest}
        summary["runs"][label] = {"overrides": overrides, "impact_band_hz": band, "arrival": arrival,
                                  "events": events(time_s, force, static, flat, behind)}
    summary["track"] = track_checks(scenario)
    summary["run_time_s"] = time.perf_counter() - started
    text = table(summary)
    (folder / "table.md").write_text(text + "\n")
    (folder / "arrival.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(text)
    write_report_sections(REPORT, report_section(text, summary, folder))


def report_section(text, summary, folder):
    rel = Path(folder).resolve().relative_to(REPORT.parent)
    runs = summary["runs"]
    beam = runs["beam rail, point pads"]
    distance = summary["distance_m"]
    on_pads = beam["arrival"]["timoshenko_on_pads"]
    speeds = summary["group_velocity"]
    freq, pads_speed = np.array(speeds["freq_hz"]), np.array(speeds["timoshenko_on_pads"], dtype=float)
    claim_speed = 2.5 / 1.4e-3
    claim_hz = freq[np.flatnonzero(np.nan_to_num(pads_speed) >= claim_speed)[0]]
    loss_after = {label: r["events"]["behind_loses_contact_s"] - r["events"]["lead_impact_s"] for label, r in runs.items()}
    precursor = {label: distance / (r["events"]["behind_departs_0.001_s"] - r["events"]["lead_off_s"])
                 for label, r in runs.items()}
    reflection_m = summary["reflection_path_m"]
    e = beam["events"]
    return "\n".join([
        REPORT_HEADING, "",
        f"`validation/wave_arrival.py` ({rel}/table.md). Can wheelset 2 react to wheelset 1's wheel-flat impact "
        f"as fast as it does? {SCENARIO} in the time domain, both rail models; the group velocity of vertical "
        "bending waves (exact Floquet waves of the Timoshenko rail on the scenario's pads, the free Timoshenko "
        "rail, the solid rail's lowest branch) over the impact's frequency content (the flat wheel's force change "
        f"within {-SIGNIFICANT_DB:g} dB of its spectral peak) gives the earliest arrival of significant bending "
        "energy, D / max c_g.", "",
        text, "",
        f"The impact's content ends near {beam['impact_band_hz'][1]:.0f} Hz; there the group velocity is "
        f"{on_pads['max_group_velocity_m_s']:.0f} m/s (Timoshenko rail on the pads; "
        f"{beam['arrival']['solid_free']['max_group_velocity_m_s']:.0f} m/s for the solid rail), the fastest "
        f"in the band, so significant bending energy needs at least {1e3 * on_pads['earliest_arrival_s']:.2f} ms "
        f"over the {distance:g} m between wheelsets 1 and 2 "
        f"({1e3 * 2.5 / on_pads['max_group_velocity_m_s']:.2f} ms over 2.5 m). The Timoshenko branch's maximum "
        f"anywhere is {np.nanmax(pads_speed):.0f} m/s (at {freq[np.nanargmax(pads_speed)]:.0f} Hz, above the "
        "shear speed sqrt(kappa G A / rho A) = 2009 m/s, which it overshoots and then approaches).", "",
        f"Wheelset 2 loses contact {1e3 * loss_after['beam rail, point pads']:.2f} ms (beam rail) and "
        f"{1e3 * loss_after['solid rail, surface pads']:.2f} ms (solid rail) after wheelset 1 lands on the rail, "
        f"and {1e3 * (e['behind_loses_contact_s'] - e['lead_peak_s']):.2f} ms after its peak force: later than the "
        "earliest arrival, as a rail wave must be. The claim under test, loss of contact 1.4 ms after the impact over 2.5 m "
        f"({claim_speed:.0f} m/s, the group velocity of the rail on pads at {claim_hz:.0f} Hz, inside the "
        "impact's band), is consistent with wave travel as well (1.4 ms exceeds the earliest arrival), but it is not what the present "
        "model gives: the wheelsets are 2.4 m apart in the vehicle file, and the loss follows the landing by "
        f"{1e3 * loss_after['beam rail, point pads']:.2f} ms.", "",
        "Wheelset 2's first departures from its static force come earlier, from wheelset 1 leaving the rail at "
        "the flat's edge (an abrupt unloading to 0): by 10 % about "
        f"{1e3 * (e['behind_departs_0.1_s'] - e['lead_off_s']):.2f} ms after it (the fastest bending energy), and "
        f"a small precursor (0.1 % of the static load) at {precursor['beam rail, point pads']:.0f} m/s (beam) and "
        f"{precursor['solid rail, surface pads']:.0f} m/s (solid) apparent speed, faster than the bending "
        "branches' maximum group velocity; consistent with faster waves in the bases (the Timoshenko second "
        "branch above its 4.96 kHz cut-on, the solid's other branches; both bases reach 10 kHz), not separated "
        f"here. The rail's nearer end (pinned, graded dampers over its last 3.15 m) is {summary['end_distance_m']:.2f} m "
        f"beyond wheelset 1: a reflection reaches wheelset 2 after {reflection_m:.1f} m of travel, "
        f"{1e3 * reflection_m / np.nanmax(pads_speed):.1f} ms at the earliest, after the loss of contact.", "",
        "The static influence line is the stiffness variation a wheel sees rolling over the pads (parametric "
        "excitation at V / d and its harmonics once the contacts move). A ring rail (a vehicle circling it, "
        "`ends=\"periodic\"`) has no ends but its waves come round: at the scenario's 48 bays the mid-span "
        f"receptance is off the infinite track's by up to {100 * max(track_ring('48', summary)):.0f} %, "
        f"largest at 500-1500 Hz where the rail on these pads decays least; "
        f"{RING_BAYS[-1]} bays bring it to {100 * max(track_ring(str(RING_BAYS[-1]), summary)):.1f} %.", "",
        f"Run time {summary['run_time_s'] / 60:.1f} min on this machine.",
    ])


if __name__ == "__main__":
    main()
