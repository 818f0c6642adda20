"""The 3D solid FE rail (``fe3d``) against the waveguide rail (``solid``) in the coupled model (issue #17): what mesh
and mode count the FE rail needs for P/r and the rail receptance within 2 % to 2 kHz, and what it costs.

Mesh study: the refined scenario on a short track (8 bays, 5.04 m, end dampers over the last bay; the FE rail's
cost grows with the length, its agreement does not: both rails are pinned at the same ends) under a shortened
car (`tests/test_fe3d_rail.py`). The reference is the track file's waveguide rail (8 mm section, modes to
10 kHz); each case gives the FE rail's element size along the rail, section size and f_max (the waveguide rail
at the case's section and f_max too, to separate the FE's own error from the section mesh and the truncation).
Errors per 1/3-octave band from 20 Hz to 2 kHz (largest difference in the band over the band's largest
magnitude), the largest band: the rail receptance at the first contact as the contact law sees it (rail on pads,
plus the residual flexibility), P/r and the rail acceleration under wheelset 1; and the ratio of the contact
residual flexibilities (FE strip / waveguide).

With ``--refined``: the FE rail of models/scenarios/refined_300kmh.toml (30.24 m, the track's fe3d keys): basis
time and mode count, the frequency solver's rail blocks, the frequency solve (1-5000 Hz, 1 Hz, with friction).

    python validation/rail_models.py [--out validation/output/rail_models] [--refined]

Writes study.json, table.md and its section of validation/REPORT.md (`REPORT_HEADING`, `report`).
"""

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cvts_mbs import crosscheck  # noqa: E402
from cvts_mbs.io import write_report_sections  # noqa: E402
from cvts_mbs.model import (_contact_compliance, build_model, contact_element, load_scenario,  # noqa: E402
                            rail_pad_shapes, static_equilibrium)
from cvts_mbs.solvers.frequency import RailReceptance, solve_frequency  # noqa: E402

REPORT_HEADING = "## 8. 3D solid FE rail against the waveguide rail (issue #17)"
#: The short track and car (dotted overrides of refined_300kmh).
SHORT_TRACK = {"vehicle.geometry.half_bogie_spacing_m": 1.1, "vehicle.geometry.half_wheelbase_m": 0.3,
               "track.n_pads": 8, "track.end_damper_zone_m": 0.63}
#: FE rail cases: (element size along the rail m, section size m, f_max Hz).
CASES = ((0.126, 0.02, 3000.0), (0.063, 0.02, 3000.0), (0.063, 0.016, 4000.0), (0.063, 0.016, 10000.0),
         (0.042, 0.016, 4000.0), (0.063, 0.016, 6000.0))
FREQ_HZ = np.arange(20.0, 2000.0, 2.0)
OUTPUTS = ("wheel_rail_force", "rail_acc")


def band_errors(freq_hz, reference, value):
    """Per 1/3-octave band from 20 Hz: max |value - reference| / max |reference| within the band."""
    edges = 20.0 * 2 ** (np.arange(0, 3 * np.log2(freq_hz[-1] / 20.0) + 1) / 3)
    return np.array([np.max(np.abs(value[m] - reference[m])) / np.max(np.abs(reference[m]))
                     for m in ((freq_hz >= lo) & (freq_hz < hi) for lo, hi in zip(edges[:-1], edges[1:]))])


def coupled(rail_model, cache_dir, **overrides):
    """Model, its FRFs and the rail-0 point receptance at contact 1."""
    model = build_model(load_scenario("refined_300kmh", rail_model=rail_model, **SHORT_TRACK, **overrides),
                        cache_dir=cache_dir)
    static_equilibrium(model)
    frf = solve_frequency(model, FREQ_HZ, model.scenario.irregularity_spectrum(), friction=False).frf
    shapes, shares, _ = rail_pad_shapes(model)
    contact = model.groups["contacts"].rows[0:1, model.blocks["rail_0"]].toarray()
    receptance = RailReceptance(model.rail.omega_rad_s, model.scenario.track.rail_damping_ratio, shapes, shares,
                                contact, contact)(2 * np.pi * FREQ_HZ,
                                                  model.scenario.track.pad.zener.complex_stiffness(FREQ_HZ))
    return model, {"receptance": receptance[:, 0, 0] + residual(model),
                            **{name: frf[name][:, 0] for name in OUTPUTS}}


def compare(reference, value):
    """Largest band error per output."""
    return {name: float(np.max(band_errors(FREQ_HZ, reference[name], value[name]))) for name in reference}


def eigen_seconds(basis):
    """Seconds of the FE rail's eigen solutions (its symmetry families; stored in the basis, so also for a
    cached one: measured where it was built)."""
    return float(sum(family["solve_s"] for family in basis.metadata["families"]))


def residual(model):
    return float(model.rail.metadata["residual_flexibility"]["matrix_m_N"][0][0])


def mesh_study(cache_dir, out, reference):
    """The cases of `CASES`, each row written to ``out`` as it is done."""
    rows = []
    for element, section, f_max in CASES:
        keys = {"track.fe3d_element_size_m": element, "track.fe3d_section_size_m": section,
                "track.fe3d_modes_f_max_hz": f_max}
        fe, values = coupled("fe3d", cache_dir, **keys)
        same, same_values = coupled("solid", cache_dir, **{"track.rail_section_size_m": section,
                                                           "track.rail_modes_f_max_hz": f_max})
        rows.append(dict(element_size_m=element, section_size_m=section, f_max_hz=f_max, n_modes=fe.rail.n_modes,
                         n_dof=fe.rail.metadata["n_dof"], eigen_s=eigen_seconds(fe.rail),
                         against_reference=compare(reference, values), against_same_mesh=compare(same_values, values),
                         residual_ratio=residual(fe) / residual(same)))
        (out / "study.json").write_text(json.dumps({"mesh_study": rows}, indent=1))
        print(json.dumps(rows[-1]), flush=True)
    return rows


#: Waveguide rails against the reference: (section size m, f_max Hz), the truncation and section mesh alone.
WAVEGUIDE_CASES = ((0.016, 4000.0), (0.016, 7500.0), (0.016, 10000.0), (0.008, 4000.0), (0.008, 7500.0))
#: Contact compliance added in `residual_sensitivity`, m/N (the FE strip's excess over the waveguide's at 10 kHz).
EXTRA_COMPLIANCE_M_N = 1.7e-11


def waveguide_truncation(cache_dir, reference):
    """Largest band errors of the waveguide rail at `WAVEGUIDE_CASES` against the reference."""
    return [dict(section_size_m=h, f_max_hz=f, **compare(reference, coupled("solid", cache_dir, **{
        "track.rail_section_size_m": h, "track.rail_modes_f_max_hz": f})[1])) for h, f in WAVEGUIDE_CASES]


def residual_sensitivity(cache_dir):
    """P/r and rail acceleration of the full refined scenario (waveguide rail) with `EXTRA_COMPLIANCE_M_N` more
    contact compliance: the largest band errors to 2 kHz."""
    model = build_model(load_scenario("refined_300kmh"), cache_dir=cache_dir)
    spectrum = model.scenario.irregularity_spectrum()
    static_equilibrium(model)
    reference = solve_frequency(model, FREQ_HZ, spectrum, friction=False).frf
    compliance = _contact_compliance(model.rail, model.contact_positions_m) + EXTRA_COMPLIANCE_M_N
    model.groups["contacts"].element = contact_element(model.scenario, np.repeat(compliance, 2))
    model._static_state = model._frequency_substructures = None
    static_equilibrium(model)
    changed = solve_frequency(model, FREQ_HZ, spectrum, friction=False).frf
    return {name: float(np.max(band_errors(FREQ_HZ, reference[name][:, 0], changed[name][:, 0]))) for name in OUTPUTS}


def time_domain_check(cache_dir):
    """Multisine run of the time domain on the FE rail (the track file's keys) against the frequency solver with
    the run's discrete symbols (`cvts_mbs.crosscheck.linear_crosscheck`: 6 periods of 0.2 s, 2.5e-5 s steps),
    lines 20 Hz - 1 kHz: the largest magnitude error and phase error per output."""
    model, _ = coupled("fe3d", cache_dir)
    result = crosscheck.linear_crosscheck(model, 2.5e-5, 0.2, 6, 1000.0, progress=False)
    keep = result["lines_hz"] >= 20.0
    return crosscheck.frf_errors({k: v[keep] for k, v in result["time_domain"].items()},
                                 {k: v[keep] for k, v in result["discrete"].items()}, result["lines_hz"][keep], 1000.0)


def refined(cache_dir):
    """The refined scenario with the FE rail: basis, blocks, frequency solve."""
    model = build_model(load_scenario("refined_300kmh", rail_model="fe3d"), cache_dir=cache_dir)
    static_equilibrium(model)
    freq = np.arange(1.0, 5001.0, 1.0)
    started = time.perf_counter()
    solve_frequency(model, freq, model.scenario.irregularity_spectrum(), friction=True)
    solve_s = time.perf_counter() - started
    blocks = model._frequency_substructures.receptance.blocks
    return dict(n_modes=model.rail.n_modes, n_dof=model.rail.metadata["n_dof"], eigen_s=eigen_seconds(model.rail),
                families=model.rail.metadata["families"], n_blocks=len(blocks),
                largest_blocks=sorted(int(b.size) for b in blocks)[-4:], frequency_solve_s=solve_s,
                n_frequencies=int(freq.size))


def table(rows):
    lines = ["| element m | section m | f_max Hz | modes | DOFs | eigen s | receptance | P/r | rail acc. | "
             "same mesh: receptance / P/r | residual FE / waveguide |", "|" + "---|" * 11]
    for r in rows:
        ref, same = r["against_reference"], r["against_same_mesh"]
        lines.append(f"| {r['element_size_m']:g} | {r['section_size_m']:g} | {r['f_max_hz']:g} | {r['n_modes']} | "
                     f"{r['n_dof']} | {r['eigen_s']:.0f} | {100 * ref['receptance']:.2f} % | "
                     f"{100 * ref['wheel_rail_force']:.2f} % | {100 * ref['rail_acc']:.2f} % | "
                     f"{100 * same['receptance']:.2f} / {100 * same['wheel_rail_force']:.2f} % | "
                     f"{r['residual_ratio']:.3f} |")
    return "\n".join(lines)


def report(summary):
    """The REPORT section: method, the tables, findings, the time domain's check, the refined scenario's cost."""
    rows, time_domain, refined_run = summary["mesh_study"], summary["time_domain"], summary["refined"]
    same = {(r["element_size_m"], r["section_size_m"], r["f_max_hz"]): r["against_same_mesh"] for r in rows}
    ratio = {(r["element_size_m"], r["section_size_m"], r["f_max_hz"]): r["residual_ratio"] for r in rows}
    track_case, fine_case, top_case = (0.063, 0.016, 4000.0), (0.042, 0.016, 4000.0), (0.063, 0.016, 10000.0)
    sensitivity = summary["residual_sensitivity"]
    pr = [r["against_reference"]["wheel_rail_force"] for r in rows]
    truncation = "; ".join(f"{w['section_size_m'] * 1e3:g} mm, {w['f_max_hz'] / 1e3:g} kHz: P/r "
                           f"{100 * w['wheel_rail_force']:.1f} %, receptance {100 * w['receptance']:.1f} %"
                           for w in summary["waveguide_truncation"])
    text = [REPORT_HEADING, "",
            "`validation/rail_models.py`. The refined scenario on a short track (8 bays of 0.63 m, 5.04 m, end dampers "
            "over the last bay) under a shortened car (wheelsets 0.6 m apart, bogie centres 2.2 m): the FE rail "
            "(`rail_model = \"fe3d\"`: hex27 elements, pinned ends, full section, axial orders up to 2 L / H, pads at the waveguide's stations, the "
            "contact residual flexibility of a strip H/2 x 40 mm, `cvts_mbs.modal.solid.track_rail_basis`) against the "
            "track file's waveguide rail (8 mm section, modes to 10 kHz) and against the waveguide rail at the FE "
            "rail's own section mesh and f_max (\"same mesh\": what is left is the FE's discretisation along x and "
            "the residual's definition). Errors: the largest over the 1/3-octave bands 20 Hz - 2 kHz of the band's "
            "largest difference over its largest magnitude; receptance: rail 0 on its pads at the first contact plus "
            "the residual flexibility (what the contact law sees); P/r and rail acceleration under wheelset 1. The "
            "rail length enters the cost only (both rails are pinned at the same ends; modes and DOFs grow with it).",
            "", table(rows), "",
            f"Findings. (1) At the same section mesh and f_max the FE rail reproduces the waveguide rail: at 4 kHz "
            f"receptance {100 * same[track_case]['receptance']:.2f} %, P/r {100 * same[track_case]['wheel_rail_force']:.1f} % "
            f"(63 mm elements; 42 mm: {100 * same[fine_case]['wheel_rail_force']:.1f} %); with the waveguide's residual "
            f"flexibility in the FE rail's contact law 0.3 % (tests/test_fe3d_rail.py): what is left is the definition "
            f"of the contact residual. (2) P/r is sensitive to it: {EXTRA_COMPLIANCE_M_N:.1e} m/N more contact "
            f"compliance (2 % of the Hertz compliance) changes P/r of the full refined scenario (waveguide rail) by "
            f"{100 * sensitivity['wheel_rail_force']:.1f} % and the rail acceleration by "
            f"{100 * sensitivity['rail_acc']:.1f} % (largest band to 2 kHz). The FE strip's residual is "
            f"{ratio[track_case]:.2f} of the waveguide's at 4 kHz but {ratio[top_case]:.2f} at 10 kHz (the waveguide's "
            f"falls to 0 at its near-field frequency c_s / H ~ 18 kHz, the strip's keeps the strip's own near field), "
            f"and P/r differs by {100 * same[top_case]['wheel_rail_force']:.0f} % there. (3) Against the track's "
            f"waveguide rail the FE cases differ by {100 * min(pr):.0f}-{100 * max(pr):.0f} % in P/r: the truncation at f_max <= 10 kHz with its static "
            f"residual, not the FE, dominates on this short, resonant track (the waveguide rail alone: {truncation}). "
            f"Agreement within 2 % with the track's solid rail needs modes to 10 kHz and a contact residual within "
            f"~0.5e-11 m/N of the waveguide's; the 30 m FE rail to 10 kHz (~2400 modes of 1.6 M DOFs: 737 x 390 / 120) is out of reach "
            f"on this machine.", "",
            "Time domain on the FE rail (63 mm elements, 16 mm section, 4 kHz): a multisine run against the frequency "
            "solver with the run's discrete symbols (6 periods of 0.2 s, lines 20 Hz - 1 kHz), largest errors: " +
            ", ".join(f"{name} {e['magnitude']:.1e} / {e['phase_deg']:.1e} deg" for name, e in time_domain.items()) +
            " (the car's slow transient in the bogie).", ""]
    if refined_run:
        r = refined_run
        text += [f"Refined scenario (30.24 m, the track's fe3d keys): {r['n_modes']} rail modes from {r['n_dof']} DOFs "
                 f"(eigen solutions {r['eigen_s'] / 60:.1f} min; families: " +
                 ", ".join(f"{f['family']}: {f['n_modes_kept']} modes, {f['solve_s']:.0f} s" for f in r["families"]) +
                 f"); the frequency solver's rail blocks: {r['n_blocks']}, the largest {r['largest_blocks']} modes "
                 f"(the pad coupling G joins every mode of a symmetry family: the FE modes' axial orders are mixed at "
                 f"the eigen solver's tolerance, far above `COUPLING_TOLERANCE`); frequency solve (2 shared cores, under load) of "
                 f"{r['n_frequencies']} frequencies with friction: {r['frequency_solve_s']:.0f} s.", ""]
    return "\n".join(text)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "output" / "rail_models")
    parser.add_argument("--cache-dir", type=Path, default=None)
    parser.add_argument("--refined", action="store_true", help="also the refined scenario with the FE rail")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    _, reference = coupled("solid", args.cache_dir)
    rows = mesh_study(args.cache_dir, args.out, reference)
    summary = {"mesh_study": rows, "waveguide_truncation": waveguide_truncation(args.cache_dir, reference),
               "residual_sensitivity": residual_sensitivity(args.cache_dir),
               "time_domain": time_domain_check(args.cache_dir),
               "refined": refined(args.cache_dir) if args.refined else None}
    (args.out / "study.json").write_text(json.dumps(summary, indent=1))
    (args.out / "table.md").write_text(table(rows) + "\n")
    section = report(summary)
    write_report_sections(Path(__file__).parent / "REPORT.md", section)
    print(section)


if __name__ == "__main__":
    main()
