"""Impact forces of a wheel flat and a dipped joint (time domain) against the P2 formula and the literature.

Runs the scenarios ``wheel_flat_100kmh`` (fresh 50 mm flat, wheelset 1 right, 100 km/h) and
``dipped_joint_200kmh`` (V-shaped dip, 2 alpha = 10 mrad, both rails, 200 km/h) on smooth rails, with the
beam rail on point pads by default (``--rail solid`` / ``--support surface`` for the refined model), and
reports for the wheel that meets the defect first (wheelset 1 right):

* P1: the peak wheel-rail force (the high-frequency impact, raw);
* P2: the peak of the force low-passed at `P2_LOWPASS_HZ` (zero-phase 4th-order Butterworth), the
  wheel-on-track bounce that follows.

Analytic check of the dipped joint (P2, Jenkins et al. 1974; the form of BR Group Standard GM/TT0088):

    P2 = P0 + 2 alpha V sqrt(Mu / (Mu + Mt)) (1 - pi Ct / (4 sqrt(Kt (Mu + Mt)))) sqrt(Kt Mu),

the peak force of a mass Mu + Mt on the track spring Kt and damper Ct after the momentum Mu 2 alpha V of
the unsprung mass is shared with the track mass, to first order in the damping ratio. Equivalent track
of this scenario per wheel (`equivalent_track`): the rail (EI, m' from the rail file) as an Euler beam
on the pads smeared along it (k_f + i omega c_f = K*_pad(omega) / pad spacing, the FD Zener stiffness at
the P2 frequency, iterated to self-consistency); the low-frequency expansion of its point dynamic
stiffness 8 EI beta_w^3, beta_w^4 = (k_f + i omega c_f - m' omega^2) / (4 EI), gives
Kt = 2 k_f / beta, Mt = 3 m' / (2 beta), Ct = 3 c_f / (2 beta) (beta^4 = k_f / (4 EI)). Mu is half the
wheelset (its mass per wheel: the primary suspension decouples the bogie at P2 frequencies). The
V-shaped dip also kinks at its entry (-alpha) and exit (-alpha): `linear_dip_response` superposes
the same linear model's responses to the three kinks, the P2 formula's physics with the real geometry.
Expected agreement: the formula neglects the Hertz spring, the bogie, wheelset bending and the
rail's discreteness and higher modes; Jenkins et al. report it within about 10-20 % of their tests.

Literature: a published peak impact force could not be retrieved for either case through the search
corpora available here (only title pages and abstracts: Jenkins et al. 1974; GM/TT0088 (1993); Mandal,
Dhanasekar & Sun 2014, Proc IMechE F, doi:10.1177/0954409714537816, "Impact forces at dipped rail
joints"; Nielsen & Johansson 2000, Proc IMechE F 214:79, "Out-of-round railway wheels - a literature
survey"). `LITERATURE` lists them without values: none is asserted; fill in a value with its page once
checked against the paper.

Impact position within a bay (``--bay-sweep``, moving contacts: the wheels run over the discrete pads):
each defect is placed so that wheelset 1 meets it over a pad, at a quarter of the bay and at mid-span
(`BAY_FRACTIONS`; the flat by its start on the tread, shifted by where the base run's peak fell behind its
start; the joint by its centre, ``position_m``), and P1 and P2 are reported against the wheel's measured
position in the bay at the peak (`bay_sweep`; friction on, smooth rails, each run as long as the rail's
length allows).

    python validation/impacts.py [--rail beam|solid] [--support point|surface] [--integrator generalized-alpha|rk4]
        [--fd-scheme gl|bdf2] [--bay-sweep] [--out validation/output/impacts]

Writes ``impacts.json``, ``impacts_table.md``, per scenario ``<name>.h5`` and PNGs in ``<name>/``; with
``--bay-sweep`` also ``bay_sweep.json``, ``bay_sweep_table.md`` and section 11 of validation/REPORT.md.
Runtime: ~1 min with the beam rail and point support (2 x 5000 steps at ~3-4 ms; bases cached).
"""

import argparse
import time
from pathlib import Path

import numpy as np
from scipy import signal

from cvts_mbs import plotting
from cvts_mbs.excitation.defects import load_defects
from cvts_mbs.io import write_json, write_report_sections
from cvts_mbs.modal.rails import load_rail
from cvts_mbs.simulation import FD_SCHEME_CHOICES, INTEGRATOR_CHOICES, Simulation, simulation_options, time_summary
from cvts_mbs.solvers.time_domain import profile_origin_m, simulate

SCENARIOS = ("wheel_flat_100kmh", "dipped_joint_200kmh")
#: Low-pass cut-off separating P2 (the ~60 Hz wheel-on-track bounce) from P1 (~0.5-1 kHz), Hz.
P2_LOWPASS_HZ = 200.0
REPORT = Path(__file__).parent / "REPORT.md"
#: Impact positions of the bay sweep, fractions of the pad spacing past a pad (0: over a pad, 0.5: mid-span).
BAY_FRACTIONS = (0.0, 0.25, 0.5)
#: Rail distance (m) ahead of wheelset 1's start before which the bay sweep's impacts lie no closer: the
#: flat's first landing and the joint's entry ramp (half its length) must lie ahead of the start.
SWEEP_MARGIN_M = {"wheel_flat_100kmh": 0.35, "dipped_joint_200kmh": 0.55}
#: Travel after the impact that the sweep's runs cover, m (the P2 bounce at ~60 Hz: its peak ~4 ms on).
SWEEP_AFTER_M = {"wheel_flat_100kmh": 0.5, "dipped_joint_200kmh": 0.35}
#: Sources for the comparison; values not retrieved (see the module notes).
LITERATURE = {
    "wheel_flat_100kmh": [
        {"source": "Nielsen & Johansson 2000, Proc IMechE F 214(2):79-91 (survey of measured flat impacts)",
         "peak_force_N": None, "note": "abstract only in the corpora; no value retrieved"},
        {"source": "Newton & Clark 1979, J Mech Eng Sci 21(4):287-297 (measured flat impacts)",
         "peak_force_N": None, "note": "not in the corpora; no value retrieved"}],
    "dipped_joint_200kmh": [
        {"source": "Jenkins et al. 1974, Railway Eng J 3(1):2-16 (P1/P2 tests and the P2 formula)",
         "peak_force_N": None, "note": "formula used below; test values not retrieved"},
        {"source": "Mandal, Dhanasekar & Sun 2014, Proc IMechE F, doi:10.1177/0954409714537816",
         "peak_force_N": None, "note": "abstract only in the corpora; no value retrieved"}],
}


def equivalent_track(scenario, unsprung_mass_kg, iterations=20):
    """Jenkins' per-wheel track parameters of the scenario (see the module notes): dict with Kt (N/m),
    Mt (kg), Ct (N s/m), the P2 frequency f (Hz) they give with Mu, and the inputs."""
    rail = load_rail(scenario.rail)
    bending = rail.youngs_modulus_Pa * rail.second_moment_vertical_m4
    mass = rail.mass_per_length_kg_m
    spacing = scenario.track.pad_spacing_m
    freq = 50.0
    for _ in range(iterations):
        pad = complex(np.ravel(scenario.track.pad.zener.complex_stiffness(freq))[0])
        k_f, c_f = pad.real / spacing, pad.imag / (2 * np.pi * freq * spacing)
        beta = (k_f / (4 * bending)) ** 0.25
        kt, mt, ct = 2 * k_f / beta, 1.5 * mass / beta, 1.5 * c_f / beta
        freq = np.sqrt(kt / (unsprung_mass_kg + mt)) / (2 * np.pi)
    return {"Kt_N_m": kt, "Mt_kg": mt, "Ct_N_s_m": ct, "p2_frequency_hz": freq, "beta_1_m": beta,
            "pad_dynamic_stiffness_N_m": pad.real, "pad_loss_factor": pad.imag / pad.real,
            "foundation_N_m2": k_f, "rail_EI_N_m2": bending, "rail_mass_kg_m": mass, "Mu_kg": unsprung_mass_kg}


def jenkins_p2(static_N, total_angle_rad, speed_m_s, track):
    """P2 (N) of Jenkins et al. (module notes)."""
    mu, mt, kt, ct = track["Mu_kg"], track["Mt_kg"], track["Kt_N_m"], track["Ct_N_s_m"]
    return static_N + total_angle_rad * speed_m_s * np.sqrt(mu / (mu + mt)) * (
        1 - np.pi * ct / (4 * np.sqrt(kt * (mu + mt)))) * np.sqrt(kt * mu)


def linear_dip_response(times_s, static_N, kinks, track):
    """Force P0 + Kt y + Ct y' (N) of the mass Mu + Mt on (Kt, Ct) given the velocity Mu dv / (Mu + Mt)
    at each kink (t_i, dv_i) of the wheel's path (exact linear superposition)."""
    mu, m = track["Mu_kg"], track["Mu_kg"] + track["Mt_kg"]
    omega = np.sqrt(track["Kt_N_m"] / m)
    zeta = track["Ct_N_s_m"] / (2 * m * omega)
    omega_d = omega * np.sqrt(1 - zeta**2)
    force = np.full_like(times_s, static_N)
    for t_i, dv in kinks:
        tau = np.clip(times_s - t_i, 0.0, None)
        envelope = mu * dv / m * np.exp(-zeta * omega * tau) * (times_s >= t_i)
        y = envelope * np.sin(omega_d * tau) / omega_d
        v = envelope * (np.cos(omega_d * tau) - zeta * omega / omega_d * np.sin(omega_d * tau))
        force += track["Kt_N_m"] * y + track["Ct_N_s_m"] * v
    return force


def run_scenario(name, args, out):
    sim = Simulation(name, cache_dir=args.cache_dir, rail_model=args.rail, support=args.support)
    scenario, model = sim.scenario, sim.model
    started = time.perf_counter()
    result = sim.simulate(integrator=args.integrator, fd_scheme=args.fd_scheme, progress=False)
    wall = time.perf_counter() - started
    result.save(out / f"{name}.h5")
    result.plot(out / name, title=f"{name}: {scenario.rail_model} rail, {scenario.support} support")
    summary = time_summary(result, [d["name"] for d in scenario.defects])
    force = result.force["wheel_rail"][:, 0]
    sos = signal.butter(4, P2_LOWPASS_HZ, fs=1 / np.median(np.diff(result.time_s)), output="sos")
    low = signal.sosfiltfilt(sos, force)
    summary.update(wall_time_s=wall, p1_wheel1_right_N=float(np.max(force)), p2_wheel1_right_N=float(np.max(low)),
                   p2_time_s=float(result.time_s[np.argmax(low)]))
    return scenario, model, result, summary, low


def dip_check(scenario, model, result, summary):
    """P2 formula and the three-kink linear response of the dipped joint, for wheelset 1."""
    (joint, _), = load_defects(scenario.defects, 0.5)
    speed = scenario.speed_m_s
    unsprung = model.wheelset.metadata["total_mass_kg"] / 2
    track = equivalent_track(scenario, unsprung)
    static = float(np.mean(summary["static_wheel_load_N"]))
    alpha = joint.total_angle_rad / 2
    s0 = float(np.max(model.wheel_lags_m))      # wheelset 1 starts at s0 (contact_inputs)
    entry = (joint.start_m - s0) / speed
    kinks = [(entry, -alpha * speed), (entry + joint.length_m / 2 / speed, 2 * alpha * speed),
             (entry + joint.length_m / speed, -alpha * speed)]
    linear = linear_dip_response(result.time_s, static, kinks, track)
    after = result.time_s >= kinks[1][0]
    return {"equivalent_track": track, "total_angle_rad": joint.total_angle_rad, "depth_m": joint.depth_m,
            "p2_formula_N": float(jenkins_p2(static, joint.total_angle_rad, speed, track)),
            "p2_linear_three_kinks_N": float(np.max(linear[after])), "joint_time_s": kinks[1][0]}, linear


def p1_p2(result):
    """P1, P2 (N) of wheelset 1 right and the times (s) of their peaks (`run_scenario`'s filter)."""
    force = result.force["wheel_rail"][:, 0]
    sos = signal.butter(4, P2_LOWPASS_HZ, fs=1 / np.median(np.diff(result.time_s)), output="sos")
    low = signal.sosfiltfilt(sos, force)
    return float(np.max(force)), float(np.max(low)), float(result.time_s[np.argmax(force)]), \
        float(result.time_s[np.argmax(low)])


def bay_sweep(name, args):
    """P1 and P2 of wheelset 1 with moving contacts against where in the bay it meets the defect (module
    notes): one run per `BAY_FRACTIONS` position and a base run (the defect as the scenario places it on the
    tread or the rail, at ``SWEEP_MARGIN_M`` ahead of the start) that fixes the flat's peak behind its start."""
    sim = Simulation(name, cache_dir=args.cache_dir, rail_model=args.rail, support=args.support)
    scenario, model = sim.scenario, sim.model
    options = simulation_options(scenario, integrator=args.integrator, fd_scheme=args.fd_scheme)
    (table,) = scenario.defects
    radius = sim.spec.vehicle.wheelset.geometry.wheel_radius_m
    track, speed = scenario.track, scenario.speed_m_s
    start = float(model.contact_positions_m[0])
    origin = profile_origin_m(model)
    flat = table["type"] == "wheel_flat"

    def run(target_m):
        """The run with the impact (flat: its start on the tread; joint: its centre) at rail position target_m."""
        placed = ({**table, "start_m": target_m - start} if flat else
                  {key: value for key, value in table.items() if key != "start_m"} | {
                      "position_m": target_m - table["length_m"] / 2})
        defects = load_defects([placed], radius, rail_origin_m=origin)
        duration = (target_m - start + SWEEP_AFTER_M[name]) / speed
        result = simulate(model, duration, options["step_s"], defects=defects, progress=False, contacts="moving",
                          integrator=options["integrator"], scheme=options["fd_scheme"])
        if result.status != "completed":
            raise RuntimeError(f"{name} at {target_m:g} m: {result.status}")
        return result

    base = run(start + SWEEP_MARGIN_M[name])
    lag = (start + speed * p1_p2(base)[2]) - (start + SWEEP_MARGIN_M[name]) if flat else 0.0
    first_pad = track.pad_positions_m[np.searchsorted(track.pad_positions_m, start + SWEEP_MARGIN_M[name] + lag)]
    rows = []
    for fraction in BAY_FRACTIONS:
        result = run(first_pad + fraction * track.pad_spacing_m - lag)
        p1, p2, t1, t2 = p1_p2(result)
        bay = float(np.mod(start + speed * t1 - track.pad_positions_m[0] + track.pad_spacing_m / 2,
                           track.pad_spacing_m) - track.pad_spacing_m / 2)
        rows.append({"bay_fraction": fraction, "p1_N": p1, "p2_N": p2, "p1_position_past_pad_m": bay,
                     "p1_time_s": t1, "p2_time_s": t2, "wall_s_per_step": result.metadata["wall_s_per_step"]})
        print(f"{name}: {fraction:.2f} of the bay (peak {bay * 1e3:+.0f} mm past a pad): P1 {p1 / 1e3:.1f} kN, "
              f"P2 {p2 / 1e3:.1f} kN", flush=True)
    return {"flat_peak_behind_start_m": lag, "positions": rows}


def bay_sweep_section(args, sweep, table):
    """REPORT section 11: the bay sweep's table and what it shows."""
    flat = [row["p1_N"] for row in sweep["wheel_flat_100kmh"]["positions"]]
    rows = sweep["dipped_joint_200kmh"]["positions"]
    joint = [row["p2_N"] for row in rows]
    spacing = Simulation("dipped_joint_200kmh").scenario.track.pad_spacing_m
    behind = [np.mod(row["p1_position_past_pad_m"] - row["bay_fraction"] * spacing, spacing) for row in rows]
    return "\n".join([
        "## 11. Impact position within a bay (issue #18)", "",
        f"`validation/impacts.py --bay-sweep` (output/impacts/bay_sweep_table.md; {args.rail} rail, {args.support} "
        "support, the scenarios' steps and integrators, friction on, smooth rails). Moving contacts: the wheels run "
        "over the discrete pads (`[running] contacts = \"moving\"`), and each defect is placed so that wheelset 1 "
        "meets it over a pad, at a quarter of the bay and at mid-span: the 50 mm flat by its start on the tread "
        f"(shifted by where the base run's peak fell behind it, "
        f"{sweep['wheel_flat_100kmh']['flat_peak_behind_start_m'] * 1e3:.0f} mm), the dipped joint by its centre "
        "(`[[defects]] position_m`). The third column is where wheelset 1 was at the peak force, from the nearest "
        "pad.", "", *table, "",
        f"The flat's impact P1 falls from {flat[0] / 1e3:.1f} kN over a pad to {flat[-1] / 1e3:.1f} kN at mid-span "
        f"({100 * (flat[-1] / flat[0] - 1):+.1f} %): the rail is stiffest over a pad. The joint's P2 (the 60 Hz "
        f"bounce after the joint, a response of the wheel on several bays) changes by "
        f"{100 * (max(joint) / min(joint) - 1):.1f} % across the bay, its P1 by "
        f"{100 * (max(r['p1_N'] for r in rows) / min(r['p1_N'] for r in rows) - 1):.1f} %; P1 peaks "
        f"{min(behind) * 1e3:.0f}-{max(behind) * 1e3:.0f} mm past the joint wherever it lies.",
    ])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail", choices=("beam", "solid"), default="beam")
    parser.add_argument("--support", choices=("point", "surface"), default="point")
    parser.add_argument("--integrator", choices=INTEGRATOR_CHOICES, help="default: the scenario's, else the package's")
    parser.add_argument("--fd-scheme", choices=FD_SCHEME_CHOICES, help="default: the scenario's, else the package's")
    parser.add_argument("--bay-sweep", action="store_true", help="also the impact position within a bay (moving "
                        "contacts)")
    parser.add_argument("--cache-dir")
    parser.add_argument("--out", default=str(Path(__file__).parent / "output" / "impacts"))
    args = parser.parse_args()
    out = Path(args.out)
    started = time.perf_counter()
    report, rows = {"rail_model": args.rail, "support": args.support, "p2_lowpass_hz": P2_LOWPASS_HZ}, []
    for name in SCENARIOS:
        scenario, model, result, summary, low = run_scenario(name, args, out)
        entry = {"summary": summary, "literature": LITERATURE[name]}
        if name.startswith("dipped_joint"):
            check, linear = dip_check(scenario, model, result, summary)
            entry["analytic"] = check
            plot_p2(result, summary, low, linear, out / name / "p2_check.png")
            rows.append((name, "P2, low-passed", summary["p2_wheel1_right_N"], check["p2_formula_N"],
                         "Jenkins et al. 1974 P2 formula, this track's equivalent parameters"))
            rows.append((name, "P2, low-passed", summary["p2_wheel1_right_N"], check["p2_linear_three_kinks_N"],
                         "same linear model, the dip's three kinks superposed"))
        for ref in LITERATURE[name]:
            rows.append((name, "P1 (peak)", summary["p1_wheel1_right_N"], ref["peak_force_N"], ref["source"]))
        report[name] = entry
    report["wall_time_s"] = time.perf_counter() - started
    write_json(out / "impacts.json", report)
    lines = ["| scenario | quantity | cvts-mbs (kN) | reference (kN) | reference |", "|---|---|---|---|---|"]
    for name, quantity, ours, ref, source in rows:
        lines.append(f"| {name} | {quantity} | {ours / 1e3:.1f} | {'not retrieved' if ref is None else f'{ref / 1e3:.1f}'} "
                     f"| {source} |")
    (out / "impacts_table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if args.bay_sweep:
        sweep = {name: bay_sweep(name, args) for name in SCENARIOS}
        write_json(out / "bay_sweep.json", {"rail_model": args.rail, "support": args.support, **sweep})
        table = ["| scenario | impact position | peak, mm past a pad | P1 (kN) | P2 (kN) |", "|---|---|---|---|---|"]
        table += [f"| {name} | {row['bay_fraction']:g} of the bay | {row['p1_position_past_pad_m'] * 1e3:+.0f} | "
                  f"{row['p1_N'] / 1e3:.1f} | {row['p2_N'] / 1e3:.1f} |" for name in SCENARIOS
                  for row in sweep[name]["positions"]]
        (out / "bay_sweep_table.md").write_text("\n".join(table) + "\n")
        print("\n".join(table))
        write_report_sections(REPORT, bay_sweep_section(args, sweep, table))
    print(f"wall time {report['wall_time_s']:.0f} s")


def plot_p2(result, summary, low, linear, path):
    plt = plotting.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    t = result.time_s * 1e3
    ax.plot(t, result.force["wheel_rail"][:, 0] * 1e-3, lw=0.7, color="0.6", label="cvts-mbs, wheelset 1 right")
    ax.plot(t, low * 1e-3, lw=1.2, color="C0", label=f"cvts-mbs low-passed {P2_LOWPASS_HZ:g} Hz (P2)")
    ax.plot(t, linear * 1e-3, lw=1.2, ls="--", color="C3", label="Jenkins linear model, three kinks")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("wheel-rail force (kN)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    plotting.save_figure(fig, path)


if __name__ == "__main__":
    main()
