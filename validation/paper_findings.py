"""The paper's headline findings (issue #17's table) against each modelling choice now in cvts-mbs.

Yang et al. 2023, §3.2: surface vs point support (> 41 % near 1 kHz, > 44 % near 2650 Hz), elastic vs rigid
wheelset (11 % in the bogie at the first dominant frequency; extra wheelset peaks at 118.4, 879.4, 2166.4 Hz),
solid vs beam rail (about 3 % in the wheel-rail force near 723 Hz). For each: the paper's value, the value of
each modelling choice, and which choice reproduces it.

Solved here (frequency solver, scenario ``refined_300kmh``, `paper_comparison.solve_variants`): the refined
model and its rigid-wheelset variant with the vehicle's wheelset (Zhai's, a rerun of REPORT section 2) and with
the paper's fitted wheelset (``models/vehicles/wheelset_yang2023.toml``, the scenario override
``vehicle.wheelset``), the latter also with the beam rail and with point support. Read, not recomputed:
sections 1 and 3 (``output/paper/paper_comparison.json``), the FE rail's support study of section 10
(``output/point_support/study.json``) and the FE-rail study of section 8 (``output/rail_models/study.json``).
The 3D FE rail of the refined scenario is used only if its basis is already in the modal cache
(`rail_cache_entry`: the request `build_model` would make, intercepted; nothing is built).

    python validation/paper_findings.py [--step HZ] [--out DIR] [--report PATH] [--cache-dir DIR]

Writes ``findings.json`` and ``wheelset_psds.png`` into the output folder and the section "12. The paper's
headline findings (issue #17)" into the report (`cvts_mbs.io.write_report_sections`: the other sections stay).
Measured on 2 shared cores (other jobs running), modal bases cached: 1.1-1.7 min at the scenario's 1 Hz step.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path
from unittest import mock

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

import paper_comparison as paper  # noqa: E402
from cvts_mbs import plotting  # noqa: E402
from cvts_mbs.io import write_json, write_report_sections  # noqa: E402
from cvts_mbs.main_job import OUTPUTS  # noqa: E402
from cvts_mbs.model import build_model, load_scenario  # noqa: E402

#: The paper's wheelset (issue #17), fitted by validation/wheelset_fit.py.
PAPER_WHEELSET_FILE = HERE.parent / "models" / "vehicles" / "wheelset_yang2023.toml"
PAPER_WHEELSET = {"vehicle.wheelset": str(PAPER_WHEELSET_FILE)}
#: Variants solved here: {name: options}; ``paper_*`` with the paper's wheelset.
SOLVED = {"refined": paper.VARIANTS["refined"], "rigid_wheelset": paper.VARIANTS["rigid_wheelset"],
          **{f"paper_{name}": {**paper.VARIANTS[name], **PAPER_WHEELSET} for name in paper.VARIANTS}}
#: Solved in addition when the refined scenario's 3D FE rail basis is in the modal cache (`rail_cache_entry`): the
#: paper's solid rail against the beam rail, both with the paper's wheelset.
SOLVED_FE3D = {"paper_fe3d": {**paper.VARIANTS["refined"], "rail_model": "fe3d", **PAPER_WHEELSET}}
#: Outputs of the sections the table reads, relative to this folder.
SECTION_OUTPUTS = {"§1-4": "output/paper/paper_comparison.json", "§8": "output/rail_models/study.json",
                   "§10": "output/point_support/study.json", "fit": "output/wheelset_fit/wheelset_fit.json"}
#: Rule for "reproduces": a "> x %" finding needs |value| >= x; a value finding |value| within this many
#: percentage points of the paper's (it gives neither the reference model nor the sign); a frequency within
#: `FREQUENCY_TOLERANCE` (the issue's tolerance for the wheelset's first bending).
PERCENT_POINTS = 3.0
FREQUENCY_TOLERANCE = 0.02
#: Axis label of an acceleration PSD.
ACC_PSD_UNIT = "PSD ((m/s$^2$)$^2$/Hz)"
HEADING = "## 12. The paper's headline findings (issue #17)"


def rail_cache_entry(scenario=paper.SCENARIO, cache_dir=None, **options):
    """The cache file of the rail basis `build_model` would use for ``scenario`` with ``options`` (e.g.
    ``rail_model="fe3d"``) and whether it exists: (Path, bool). Nothing is built: the rail's `cached_basis`
    request is intercepted (the wheelset basis, small, is built or loaded as usual)."""
    from cvts_mbs.modal import cache

    real = cache.cached_basis

    class Request(Exception):
        pass

    def intercept(builder, inputs, cache_dir=None, depends_on=()):
        if builder.__name__ == "wheelset_basis":
            return real(builder, inputs, cache_dir, depends_on)
        raise Request(cache.cache_file(builder, inputs, cache_dir, depends_on))

    with mock.patch.object(cache, "cached_basis", intercept):
        try:
            build_model(load_scenario(scenario, **options), cache_dir)
        except Request as request:
            path = request.args[0]
            return path, path.is_file()
    raise RuntimeError("build_model made no rail basis request")


def solved_values(solved):
    """The comparisons of the solved `SOLVED` variants ({name: `paper_comparison.Variant`}): wheelset, rail and
    support values (`paper_comparison`'s) per wheelset, and the comb-averaged elastic / rigid wheelset-acceleration
    ratio at the paper's extra peaks, dB."""
    out = {}
    for wheelset, prefix in (("zhai", ""), ("paper", "paper_")):
        elastic, rigid = solved[f"{prefix}refined"], solved[f"{prefix}rigid_wheelset"]
        inside, ratio = paper.comb_averaged_ratio_db(elastic, rigid)
        out[wheelset] = {"wheelset": paper.wheelset_comparison(elastic, rigid)["values"],
                         "ratio_at_paper_peaks_db": np.interp(paper.PAPER["extra_wheelset_peaks_hz"],
                                                              elastic.freq_hz[inside], ratio).tolist()}
    for name, compare in (("rail", paper.rail_comparison), ("support", paper.support_comparison)):
        other = solved["paper_beam_rail" if name == "rail" else "paper_point_support"]
        out["paper"][name] = compare(solved["paper_refined"], other)["values"]
    if "paper_fe3d" in solved:
        out["paper"]["rail_fe3d"] = paper.rail_comparison(solved["paper_fe3d"], solved["paper_beam_rail"])["values"]
    return out


def section_values(folder=HERE):
    """What the table reads from sections 1-4, 8 and 10 (their JSON outputs under ``folder``)."""
    read = {key: json.loads((Path(folder) / path).read_text()) for key, path in SECTION_OUTPUTS.items()}
    c = read["§1-4"]["comparisons"]
    cases = read["§10"]["cases"]
    bands = list(read["§10"]["bands_hz"])

    def fe(choice, key="difference_from_surface"):   # midspan, per mesh, per band (percent)
        return {band: [100 * case[key][choice][band][0] if choice else 100 * case[key][band][0] for case in cases]
                for band in bands}

    mesh = read["§8"]["mesh_study"]

    def force_range(rows, key):   # P/r's largest band error, smallest and largest over the cases (percent)
        errors = [100 * row[key]["wheel_rail_force"] for row in rows]
        return [min(errors), max(errors)]

    at_4k = [row for row in mesh if row["f_max_hz"] == 4000.0]
    return {
        "wheelset_fit": read["fit"]["model_file_result"]["matches"],
        "waveguide_zhai": {"support": c["support"]["values"], "rail_second": c["rail"]["values"]["second"],
                           "rail_per_force_second_db": c["rail"]["values"]["rail_per_force_db"]["second"],
                           "wheelset_first_section_2": c["wheelset"]["values"]["bogie_first"]["psd_percent"]},
        "fe_rail": {"sections_mm": [1e3 * case["section_size_m"] for case in cases], "bands": bands,
                    "point": fe("point"), "point + static": fe("point + static"), "patch": fe("patch"),
                    "k per node vs point": fe(None, "k_per_node_from_point"),
                    "k_r_point": [case["pad_softening_at_1khz"]["point"] for case in cases]},
        "fe3d_short_track": {"force_vs_track_percent": force_range(mesh, "against_reference"),
                             "force_same_mesh_4khz_percent": force_range(at_4k, "against_same_mesh")},
    }


# ------------------------------------------------------------------------------------------------ table

def _values(values, fmt="{:+.1f}"):
    """The values over the meshes (coarsest to finest), or one if all print alike."""
    texts = [fmt.format(x) for x in values]
    return texts[0] if len(set(texts)) == 1 else ", ".join(texts)


def reproduces(paper_value, value, kind):
    """Whether ``value`` reproduces the paper's: kind ``"at_least"`` (|value| >= paper), ``"about"`` (|value|
    within `PERCENT_POINTS` percentage points of the paper's magnitude) or ``"frequency"`` (within
    `FREQUENCY_TOLERANCE`)."""
    if value is None or not np.isfinite(value):
        return False
    if kind == "at_least":
        return bool(abs(value) >= paper_value)
    if kind == "about":
        return bool(abs(abs(value) - paper_value) <= PERCENT_POINTS)
    return bool(abs(value / paper_value - 1) <= FREQUENCY_TOLERANCE)


def _names(choices):
    """The labels of the choices that reproduce (flag True or a text), joined; "none" if none does."""
    return "; ".join(label if ok is True else f"{label} ({ok})" for label, _, ok in choices if ok) or "none"


def _support_rows(v):
    p, fe, s = paper.PAPER, v["fe_rail"], v.get("solved")
    rows = []
    for key, band_key, paper_pct, fe_band in (
            ("near_1k", "support_1k_band_hz", p["support_1k_percent"], fe["bands"][0]),
            ("near_2650", "support_2650_band_hz", p["support_2650_percent"], fe["bands"][1])):
        band = "-".join(f"{f:g}" for f in p[band_key])
        d = v["waveguide_zhai"]["support"][key]
        choices = [("waveguide rail, Zhai's wheelset (§3)",
                    f"{d['psd_percent']:+.1f} % at {d['f_reference_hz']:.0f} Hz",
                    reproduces(paper_pct, d["psd_percent"], "at_least"))]
        if s:
            d = s["paper"]["support"][key]
            choices.append(("waveguide rail, the paper's wheelset", f"{d['psd_percent']:+.1f} % at "
                            f"{d['f_reference_hz']:.0f} Hz", reproduces(paper_pct, d["psd_percent"], "at_least")))
        for label, name in (("FE rail, one foot node (§10, receptance, " + fe_band + ")", "point"),
                            ("same + static correction", "point + static"), ("FE rail, 20 x 20 mm patch", "patch"),
                            ("whole pad k on each face node (Eq. 31-32 without / N_face), against point",
                             "k per node vs point")):
            values = fe[name][fe_band]
            finest = reproduces(paper_pct, values[-1], "at_least")
            coarsest = reproduces(paper_pct, values[0], "at_least")
            ok = finest and (coarsest or "finest mesh only")
            choices.append((label, f"{_values(values)} %", ok))
        found = _names(choices)
        rows.append({
            "finding": f"surface vs point support, rail acceleration peak {band} Hz",
            "paper": f"> {paper_pct:g} %", "choices": choices,
            "verdict": (f"{found}. With the pad law divided over the face (Eq. 31-32) every choice gives a "
                        "few %: the truncated modes are smooth and a node's row converges with the mesh (§3, §10); the "
                        "point's local compliance lies in the discarded modes and grows without bound with the mesh "
                        f"(k r {100 * fe['k_r_point'][0]:.1f} -> {100 * fe['k_r_point'][-1]:.1f} %, §10). The "
                        "undivided law's difference grows with the mesh, as its total pad stiffness N_face k does: "
                        "a mesh artefact, not a converged result (§10)")})
    return rows


def _wheelset_rows(v):
    p, s = paper.PAPER, v.get("solved")
    if not s:
        return []
    labels = (("Zhai's wheelset (rerun of §2)", "zhai"), ("the paper's wheelset (wheelset_yang2023)", "paper"))
    choices = []
    for label, key in labels:
        d = s[key]["wheelset"]["bogie_first"]
        choices.append((label, f"{d['psd_percent']:+.1f} % at {d['f_reference_hz']:.0f} / {d['f_other_hz']:.0f} Hz",
                        reproduces(p["bogie_elastic_percent"], d["psd_percent"], "about")))
    w = s["paper"]["wheelset"]
    first = next((f, share) for f, share in zip(w["in_phase_modes_hz"], w["in_phase_modes_participation"])
                 if share >= 0.05)
    bogie = {"finding": "elastic vs rigid wheelset, bogie acceleration at the first dominant frequency",
             "paper": f"{p['bogie_elastic_percent']:g} %", "choices": choices,
             "verdict": (("none; closest the paper's wheelset: " + choices[1][1] if _names(choices) == "none"
                          else _names(choices)) + ". The paper's wheelset has an in-phase mode that moves the "
                         f"wheels at {first[0]:.1f} Hz (wheel share {first[1]:.2f}, "
                         f"{first[0] / w['first_dominant_hz']:.1f} x "
                         f"the first dominant frequency {w['first_dominant_hz']:.0f} Hz); Zhai's first such mode is at "
                         f"{s['zhai']['wheelset']['symmetric_modes_hz'][0]:.0f} Hz (§2)")}
    choices, found = [], {}
    for label, key in labels:
        w = s[key]["wheelset"]
        found[key] = [f_p for f_p in p["extra_wheelset_peaks_hz"]
                      if any(reproduces(f_p, f, "frequency") for f in w["extra_peaks_hz"])]
        n = len(found[key])
        choices.append((label, ", ".join(f"{f:.0f}" for f in w["extra_peaks_hz"]) + " Hz (in-phase free-free modes, "
                        "wheel share >= 5 %: " + ", ".join(f"{f:.0f}" for f in w["symmetric_modes_hz"]
                                                           if f <= paper.EXTRA_PEAK_BAND_HZ[1])
                        + " Hz; PSD ratio elastic / rigid at the paper's three: "
                        + ", ".join(f"{r:+.1f}" for r in s[key]["ratio_at_paper_peaks_db"]) + " dB)",
                        n == len(p["extra_wheelset_peaks_hz"]) or (n > 0 and f"{n} of 3 within "
                                                                    f"{100 * FREQUENCY_TOLERANCE:g} %")))
    w = s["paper"]["wheelset"]
    parts = []
    for f_p, ratio, fit in zip(p["extra_wheelset_peaks_hz"], s["paper"]["ratio_at_paper_peaks_db"], v["wheelset_fit"]):
        near = [f for f in w["extra_peaks_hz"] if reproduces(f_p, f, "frequency")]
        parts.append(f"{f_p:g} Hz " + (f"found at {near[0]:.0f} Hz" if near else "not found")
                     + f" (its fitted free-free mode {fit['frequency_hz']:.0f} Hz, "
                     f"wheel share {fit['wheel_share']:.2f}, "
                     f"journal share {fit['journal_share']:.2f}; ratio there {ratio:+.1f} dB)")
    peaks = {"finding": "extra wheelset peaks of the elastic model",
             "paper": ", ".join(f"{f:g}" for f in p["extra_wheelset_peaks_hz"]) + " Hz", "choices": choices,
             "verdict": (f"{_names(choices)}. The paper's wheelset: " + "; ".join(parts) + ". The compared channel "
                         "is the wheel; 2166.4 Hz is out of reach of the fit's parameter ranges "
                         "(validation/wheelset_fit.py); extra peaks: comb-averaged elastic / rigid PSD ratio above "
                         f"{paper.EXTRA_PEAK_DB:g} dB (§2)")}
    return [bogie, peaks]


def _rail_row(v):
    p, s = paper.PAPER, v.get("solved")
    d = v["waveguide_zhai"]["rail_second"]
    choices = [("waveguide solid vs beam, Zhai's wheelset (§1)",
                f"{d['psd_percent']:+.1f} % at {d['f_reference_hz']:.0f} Hz",
                reproduces(p["force_second_percent"], d["psd_percent"], "about"))]
    per_force = []
    if s:
        r = s["paper"]["rail"]
        choices.append(("same, the paper's wheelset", f"{r['second']['psd_percent']:+.1f} % at "
                        f"{r['second']['f_reference_hz']:.0f} Hz (paper {p['second_dominant_hz']:g} Hz)",
                        reproduces(p["force_second_percent"], r["second"]["psd_percent"], "about")))
        per_force = [f"the beam's rail acceleration per wheel-rail force differs from the solid's at that peak by "
                     f"{r['rail_per_force_db']['second']:+.2f} dB with the paper's wheelset and by "
                     f"{v['waveguide_zhai']['rail_per_force_second_db']:+.2f} dB with Zhai's (§1): the rails differ "
                     "alike, the wheelset sets how much the force peak follows"]
    fe3d, short = v.get("fe3d_cache", {}), v["fe3d_short_track"]
    compared = s.get("paper", {}).get("rail_fe3d") if s else None
    if compared:
        choices.append(("3D FE rail (fe3d) vs beam, the paper's wheelset", f"{compared['second']['psd_percent']:+.1f} % at "
                        f"{compared['second']['f_reference_hz']:.0f} Hz",
                        reproduces(p["force_second_percent"], compared["second"]["psd_percent"], "about")))
    else:
        choices.append(("3D FE rail (fe3d) in the refined scenario", "not run (basis not in the modal cache)", False))
    choices.append(("fe3d vs waveguide rail, short track (§8), largest band error of P/r to 2 kHz",
                    "{:.1f}-{:.1f} % against the track's waveguide rail; {:.1f}-{:.1f} % at the same section mesh and "
                    "f_max = 4 kHz".format(*short["force_vs_track_percent"], *short["force_same_mesh_4khz_percent"]),
                    False))
    return {"finding": f"solid vs beam rail, wheel-rail force peak near {p['second_dominant_hz']:g} Hz",
            "paper": f"≈ {p['force_second_percent']:g} %", "choices": choices,
            "verdict": "; ".join([f"{_names(choices)} (magnitude within {PERCENT_POINTS:g} points of 3 %)"] + per_force
                                 + (["the paper's solid is a 3D FE rail: ours in the refined scenario keeps {} modes "
                                     "to {:g} Hz (the track's fe3d keys), where §8 measured the truncation's P/r error "
                                     "against the waveguide rail at {:.1f}-{:.1f} %: its value is not a converged "
                                     "solid's".format(fe3d["n_rail_modes"], fe3d["f_max_hz"],
                                                      *short["force_vs_track_percent"])] if compared else
                                    ["the solid here is the waveguide half section, the paper's a 3D FE rail: ours (737 "
                                     "modes of 1.6 M DOFs, 28 min and 9.7 GB to build, §8) was not in the cache; on the "
                                     "short track it gives the waveguide's P/r within "
                                     "{:.1f}-{:.1f} % at the same section mesh and f_max (§8)".format(
                                         *short["force_same_mesh_4khz_percent"])]))}


def findings_rows(v):
    """The five rows of issue #17's table from the values (`section_values`, with `solved_values` as ``v["solved"]``
    and the fe3d cache check as ``v["fe3d_cache"]``): [{"finding", "paper", "choices": [(choice, value text,
    reproduces: True, False or a qualifying text)], "verdict"}]."""
    return _support_rows(v) + _wheelset_rows(v) + [_rail_row(v)]


def markdown_rows(rows):
    """The findings table in Markdown (choices one per line in their cell)."""
    lines = ["| finding (Yang et al. 2023, §3.2) | paper | modelling choice: value (reproduces?) | "
             "which reproduces it, why |",
             "|---|---|---|---|"]
    for r in rows:
        cell = "<br>".join(f"{label}: {text} ({ok if isinstance(ok, str) else ('yes' if ok else 'no')})"
                           for label, text, ok in r["choices"])
        lines.append(f"| {r['finding']} | {r['paper']} | {cell} | {r['verdict']} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- figure

def plot_wheelsets(solved, path):
    """Bogie and wheelset acceleration PSDs, elastic (Zhai's, the paper's wheelset) vs rigid, and the comb-averaged
    elastic / rigid ratio of the wheelset acceleration; the paper's frequencies dotted."""
    plt = plotting.pyplot()
    p = paper.PAPER
    zhai, ours, rigid = solved["refined"], solved["paper_refined"], solved["paper_rigid_wheelset"]
    freq = ours.freq_hz
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for ax, name, marks in ((axes[0, 0], "bogie_acc", (p["first_dominant_hz"],)),
                            (axes[0, 1], "wheelset_acc", p["extra_wheelset_peaks_hz"])):
        label, unit = OUTPUTS[name]
        paper._psd_axes(ax, freq, [("elastic, paper's wheelset", ours.psd(name), "k-"),
                                   ("elastic, Zhai's wheelset", zhai.psd(name), "C0-"),
                                   ("rigid (paper's wheelset file)", rigid.psd(name), "C3-")], label, unit, marks=marks)
        ax.set(xlabel="frequency (Hz)", ylabel=ACC_PSD_UNIT)
    ax = axes[1, 0]
    window = (freq >= 30.0) & (freq <= 120.0)
    for label, v, style in (("elastic, paper's wheelset", ours, "k-"), ("elastic, Zhai's wheelset", zhai, "C0-"),
                            ("rigid", rigid, "C3-")):
        ax.plot(freq[window], v.psd("bogie_acc")[window], style, lw=0.8, label=label)
    ax.axvline(p["first_dominant_hz"], color="0.4", ls=":", lw=0.8)
    ax.set(title="bogie acceleration near the first dominant frequency (dotted: the paper's 64.3 Hz)",
           ylabel=ACC_PSD_UNIT)
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    for label, elastic, rig, style in (("paper's wheelset", ours, rigid, "k-"),
                                       ("Zhai's wheelset", zhai, solved["rigid_wheelset"], "C0-")):
        inside, ratio = paper.comb_averaged_ratio_db(elastic, rig)
        ax.semilogx(freq[inside], ratio, style, lw=0.8, label=label)
    for f in p["extra_wheelset_peaks_hz"]:
        ax.axvline(f, color="0.4", ls=":", lw=0.8)
    ax.axhline(paper.EXTRA_PEAK_DB, color="C3", ls="--", lw=0.7, label=f"{paper.EXTRA_PEAK_DB:g} dB threshold")
    ax.set(title="wheelset acc., elastic / rigid PSD, comb-averaged; dotted: the paper's peaks",
           ylabel="PSD ratio (dB)")
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    paper._finish(fig, axes, path, "Refined model, 300 km/h: elastic vs rigid wheelsets with the paper's fitted "
                                   "wheelset (wheelset_yang2023.toml) and Zhai's")


# ---------------------------------------------------------------------------------------------- report

def report_section(summary, report_dir):
    """Markdown of section 12 from a summary (`main`)."""
    s = summary
    fig = os.path.relpath(s["figure"], report_dir)
    fe3d = s["values"]["fe3d_cache"]
    zhai_now = s["values"]["solved"]["zhai"]["wheelset"]["bogie_first"]["psd_percent"]
    zhai_then = s["values"]["waveguide_zhai"]["wheelset_first_section_2"]
    lines = [
        HEADING, "",
        f"`validation/paper_findings.py` ({s['wall_time_s'] / 60:.1f} min; output/paper_findings). Issue #17's table, "
        "each finding against each modelling choice now in cvts-mbs. Solved here, frequency solver, "
        f"`{paper.SCENARIO}`, {s['grid']['f_min_hz']:g}-{s['grid']['f_max_hz']:g} Hz every "
        f"{s['grid']['step_hz']:g} Hz, "
        "the measures of sections 1-3: the refined model and its rigid-wheelset variant with the vehicle's "
        f"wheelset (Zhai's; this rerun gives {zhai_now:+.1f} % where section 2 has {zhai_then:+.1f} %) and with the "
        "paper's fitted wheelset (`models/vehicles/wheelset_yang2023.toml`, scenario override `vehicle.wheelset`: "
        "first in-phase bending 118.4 Hz, validation/wheelset_fit.py), the latter also with the beam rail and with "
        "point support. Read from their outputs: sections 1 and 3 (waveguide rail, Zhai's wheelset), 8 (FE rail "
        "against the waveguide rail, short track) and 10 (point, patch and surface support on the FE rail alone: "
        "peaks of the railhead acceleration receptance at midspan, pinned 4-bay rail, meshes "
        + ", ".join(f"{x:g}" for x in s["values"]["fe_rail"]["sections_mm"]) + " mm, coarsest to finest). "
        f"The refined scenario's 3D FE rail basis is {'in' if fe3d['cached'] else 'not in'} the modal cache "
        f"({Path(fe3d['file']).name}, the request `build_model` makes; nothing was built)"
        + (": the paper's wheelset on it is solved too, against the beam rail (the solid-vs-beam row); its point "
           "support (another basis: 9 min and 9.7 GB here) is not." if fe3d["cached"] else ": it was not rebuilt (the track's fe3d keys, 63 mm elements, 16 mm section, "
                                      "modes to 4 kHz: 28 min and 9.7 GB, section 8), and the 30 m FE rail to 10 kHz "
                                      "that agreement with the waveguide rail needs is out of reach on this machine "
                                      "(section 8); the FE rail's results are those of sections 8 and 10."),
        "",
        "Measures as in the sections they come from: PSD peak differences (S_variant / S_reference - 1) with the "
        "refined model (surface support, elastic wheelset, solid rail) as reference in sections 1-3 and here; "
        "section 10's are differences of receptance-peak amplitudes (surface support as reference; the last "
        "choice against point support). \"Reproduces\": a \"> x %\" finding needs |value| >= x (for the FE "
        f"rail at every mesh, else \"finest mesh only\"), a value finding |value| within {PERCENT_POINTS:g} "
        "percentage points of the "
        "paper's magnitude (the paper gives neither the reference model nor PSD or amplitude), a frequency within "
        f"{100 * FREQUENCY_TOLERANCE:g} %.",
        "",
        markdown_rows(s["rows"]),
        "",
        f"![elastic vs rigid wheelsets with the paper's wheelset]({fig})",
        "",
        "Left open: " + ("point support on the coupled refined 3D FE rail (its own basis)" if fe3d["cached"] else
                         "the coupled refined model with the 3D FE rail (the paper's solid rail; its basis is not in "
                         "the cache here, section 8), so the solid-vs-beam and support findings on it")
        + "; the paper's 2166.4 Hz wheelset mode, which the fitted wheelset does not reach.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, help="frequency step, Hz (default the scenario's)")
    parser.add_argument("--out", type=Path, default=HERE / "output" / "paper_findings")
    parser.add_argument("--report", type=Path, default=HERE / "REPORT.md")
    parser.add_argument("--cache-dir", type=Path, help="modal basis cache directory")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    scenario = load_scenario(paper.SCENARIO)
    low, high = scenario.frequency_band_hz
    step = args.step or scenario.frequency_step_hz
    freq = np.arange(low, high + 0.5 * step, step)
    fe3d_file, fe3d_cached = rail_cache_entry(cache_dir=args.cache_dir, rail_model="fe3d")
    print(f"fe3d basis {'cached' if fe3d_cached else 'not cached'}: {fe3d_file}", flush=True)
    variants = {**SOLVED, **(SOLVED_FE3D if fe3d_cached else {})}
    solved = paper.solve_variants(freq, variants, cache_dir=args.cache_dir, echo=lambda line: print(line, flush=True))
    values = section_values()
    values["solved"] = solved_values(solved)
    values["fe3d_cache"] = {"file": str(fe3d_file), "cached": fe3d_cached,
                            "f_max_hz": load_scenario(paper.SCENARIO, rail_model="fe3d").track.fe3d_modes_f_max_hz,
                            "n_rail_modes": solved["paper_fe3d"].n_rail_modes if "paper_fe3d" in solved else None}
    rows = findings_rows(values)
    args.out.mkdir(parents=True, exist_ok=True)
    figure = args.out / "wheelset_psds.png"
    plot_wheelsets(solved, figure)
    summary = {"scenario": paper.SCENARIO, "grid": {"f_min_hz": float(freq[0]), "f_max_hz": float(freq[-1]),
                                                    "step_hz": float(step)},
               "variants": {name: {**v.options, "n_rail_modes": v.n_rail_modes, "build_s": v.build_s,
                                   "solve_s": v.result.wall_time_s} for name, v in solved.items()},
               "values": values, "rows": rows, "paper": paper.PAPER, "figure": figure,
               "wall_time_s": time.perf_counter() - started}
    write_report_sections(args.report, report_section(summary, Path(args.report).resolve().parent))
    write_json(args.out / "findings.json", summary)
    print(markdown_rows(rows))
    print(f"wall time {summary['wall_time_s']:.0f} s; report {args.report}")


if __name__ == "__main__":
    main()
