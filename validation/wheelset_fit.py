"""Fit a wheelset to the paper's wheelset frequencies (Yang et al. 2023, §3.2.2, Fig. 9e).

The paper gives no wheelset data; it reports that its elastic wheelset adds response peaks at 118.4, 879.4
and 2166.4 Hz, "the characteristic modes excited by the symmetric load of the two rails". This script
looks for a solid high-speed axle with rigid wheels and axle boxes (the package's model,
`cvts_mbs.modal.wheelset`) whose lowest free-free bending frequency is 118.4 Hz, every parameter inside a
range typical of high-speed wheelsets (see `PARAMETERS`), and reports how close its symmetric modes come
to 879.4 and 2166.4 Hz.

Fixed, not fitted: the material, the wheel radius, the contact and journal half distances (Zhai's values,
as in ``wheelset_highspeed.toml``) and the total mass (Zhai's 1400 kg: the coupled model's unsprung mass,
and with it its first dominant frequency, stays that of the package's vehicle). The wheel mass is what is
left of the total, so it is not a free parameter but must come out inside its range.

Mode families: ``symmetric`` (both halves alike, excited by the same irregularity under both wheels) or
``antisymmetric``; ``wheel_share`` = |shape at a wheel| / |rigid translation's shape|, the share a
vertical wheel force excites; ``journal_share`` the same at the journals; ``energy`` the shares of the
modal kinetic energy in the wheels (translation and rotation), the axle boxes and the axle.

``--coupled``: also the paper's Fig. 9d-e comparison (elastic vs rigid wheelsets in the refined model at
300 km/h, `paper_comparison.wheelset_comparison`) with the model file's wheelset in the package's vehicle
and with Zhai's, at `COUPLED_STEP_HZ` steps; writes ``coupled.json`` and a table in ``wheelset_fit.md``.

    python validation/wheelset_fit.py [--out validation/output/wheelset_fit] [--quick] [--coupled]

``--quick``: fewer generations of the global search (for a smoke run). Writes ``wheelset_fit.json`` and
``wheelset_fit.md``; the fit takes about 5 min on one core of a shared 2-core machine, ``--coupled`` adds
about 1 min (modal bases cached).
"""

import argparse
import dataclasses
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
from scipy.optimize import differential_evolution  # noqa: E402

from cvts_mbs.io import write_json  # noqa: E402
from cvts_mbs.modal.wheelset import load_wheelset, wheelset_matrices  # noqa: E402

HERE = Path(__file__).resolve().parent
#: The paper's extra wheelset peaks, Hz (§3.2.2).
PAPER_PEAKS_HZ = (118.4, 879.4, 2166.4)
#: The first bending frequency must come within this relative distance of the paper's 118.4 Hz.
FIRST_TOLERANCE = 0.02
#: Zhai's wheelset mass (``wheelset_highspeed.toml``), kg; kept so that the vehicle's unsprung mass is unchanged.
TOTAL_MASS_KG = 1400.0
#: Wheel mass range, kg: solid wheels of 860-920 mm high-speed wheelsets (general engineering knowledge).
WHEEL_MASS_RANGE_KG = (300.0, 450.0)
#: A mode counts as excited by a wheel force when its wheel share is at least this.
MIN_WHEEL_SHARE = 0.05
#: Weights of the two higher peaks in the fit (the first one is the requirement, weight 1).
HIGHER_PEAK_WEIGHT = 0.1
#: Axle element size of the fit and of the reported frequencies, m (the package default).
ELEMENT_SIZE_M = 0.02
#: The file the fit's result is written to by hand (rounded values, documented).
MODEL_FILE = HERE.parent / "models" / "vehicles" / "wheelset_yang2023.toml"
#: Frequency step of the coupled comparison, Hz (the comb teeth of the four delayed wheel inputs, ~35 Hz
#: apart, still resolved; as ``paper_comparison.py --quick``).
COUPLED_STEP_HZ = 4.0
#: Material, wheel radius, contact and journal half distances: Zhai's wheelset, the package default.
BASE = load_wheelset("wheelset_highspeed")

#: Free parameters: (name, low, high, where the range comes from). Ranges: general engineering knowledge
#: of solid high-speed axles (EN 13104 design practice, EA4T/EA1N axles of 200-350 km/h trains) and
#: their wheels; the package's model has one diameter per segment: journal, wheel seat, body.
PARAMETERS = (
    ("journal_diameter_m", 0.120, 0.150, "journals of high-speed axles: 120-150 mm (130 mm typical)"),
    ("seat_diameter_m", 0.190, 0.230, "wheel seats of high-speed axles: 190-230 mm"),
    ("body_diameter_m", 0.160, 0.210, "axle bodies (solid) of high-speed axles: 160-210 mm"),
    ("seat_inner_m", 0.560, 0.680, "inner end of the wheel seat, |y| m: hub length 180-200 mm inside the contact"),
    ("seat_outer_m", 0.800, 0.880, "outer end of the wheel seat / start of the journal, |y| m"),
    ("axle_end_m", 1.060, 1.120, "axle half length, m: overall axle length 2.12-2.24 m for 1435 mm gauge"),
    ("wheel_inertia_kg_m2", 15.0, 60.0, "wheel diametral inertia, kg m^2: 0.25 m R^2 (bare wheel, 300 kg) to "
                                         "a wheel with two wheel-mounted brake discs"),
    ("axle_box_mass_kg", 80.0, 200.0, "axle box with bearings at each journal, kg"),
)


def build_wheelset(values, base=None):
    """`WheelsetData` with the fitted parameters ``values`` ({name: value}, SI; lengths rounded to 0.1 mm) on
    the material and geometry of ``base`` (default: ``wheelset_highspeed``); the wheel mass fills up
    `TOTAL_MASS_KG`."""
    base = base or load_wheelset("wheelset_highspeed")
    # lengths to 0.1 mm, as on a drawing; this also keeps `wheelset._mesh`, which rounds its break points to
    # 1e-12 m and then drops those outside the unrounded end stations, from dropping an axle end
    v = {name: round(value, 4) if name.endswith("_m") else value for name, value in values.items()}
    stations = (-v["axle_end_m"], -v["seat_outer_m"], -v["seat_inner_m"], v["seat_inner_m"], v["seat_outer_m"],
                v["axle_end_m"])
    diameters = (v["journal_diameter_m"], v["seat_diameter_m"], v["body_diameter_m"], v["seat_diameter_m"],
                 v["journal_diameter_m"])
    shell = dataclasses.replace(base, name="fit", stations_m=stations, diameters_m=diameters,
                                wheel_diametral_inertia_kg_m2=v["wheel_inertia_kg_m2"],
                                axle_box_mass_kg=v["axle_box_mass_kg"], wheel_mass_kg=0.0)
    return dataclasses.replace(shell, wheel_mass_kg=(TOTAL_MASS_KG - shell.total_mass_kg) / 2)


def free_free_modes(wheelset, f_max_hz=3500.0, element_size_m=ELEMENT_SIZE_M):
    """Elastic free-free modes up to ``f_max_hz``: list of dicts with ``frequency_hz``, ``family``
    (symmetric / antisymmetric), ``order`` (1, 2, ... within the family), ``wheel_share``, ``journal_share``,
    ``energy`` ({"wheels", "axle_boxes", "axle"}: shares of the modal kinetic energy)."""
    stiffness, mass, nodes, node_sets = wheelset_matrices(wheelset, element_size_m)
    omega2, shapes = scipy.linalg.eigh(stiffness.toarray(), mass.toarray())
    translation = 1 / np.sqrt(wheelset.total_mass_kg)   # mass-normalised rigid translation, m / sqrt(kg)
    mirror = np.array([int(np.argmin(np.abs(nodes + y))) for y in nodes])
    wheel, journal = node_sets["wheels"][0], node_sets["journals"][0]
    rows, count = [], {"symmetric": 0, "antisymmetric": 0}
    for k in np.flatnonzero(omega2 > (2 * np.pi) ** 2):   # above 1 Hz: the elastic modes
        frequency = float(np.sqrt(omega2[k]) / (2 * np.pi))
        if frequency > f_max_hz:
            break
        w, psi = shapes[0::2, k], shapes[1::2, k]
        wheels = np.sum(wheelset.wheel_mass_kg * w[node_sets["wheels"]] ** 2
                        + wheelset.wheel_diametral_inertia_kg_m2 * psi[node_sets["wheels"]] ** 2)
        boxes = np.sum(wheelset.axle_box_mass_kg * w[node_sets["journals"]] ** 2)   # mass-normalised: total 1
        family = "symmetric" if np.linalg.norm(w - w[mirror]) < np.linalg.norm(w + w[mirror]) else "antisymmetric"
        count[family] += 1
        rows.append({"frequency_hz": frequency, "family": family, "order": count[family],
                     "wheel_share": float(abs(w[wheel]) / translation),
                     "journal_share": float(abs(w[journal]) / translation),
                     "energy": {"wheels": float(wheels), "axle_boxes": float(boxes), "axle": float(1 - wheels - boxes)}})
    return rows


def nearest_wheel_mode(modes, target_hz):
    """The symmetric mode with wheel share >= `MIN_WHEEL_SHARE` nearest to ``target_hz`` (None if none)."""
    excited = [m for m in modes if m["family"] == "symmetric" and m["wheel_share"] >= MIN_WHEEL_SHARE]
    return min(excited, key=lambda m: abs(np.log(m["frequency_hz"] / target_hz)), default=None)


def misfit(x):
    """Fit objective: squared log error of the first bending mode, plus weighted squared log errors of the
    symmetric wheel-excited modes nearest to the two higher peaks, plus a penalty for a wheel mass
    outside `WHEEL_MASS_RANGE_KG` or a wheel seat that does not hold the contact point."""
    values = dict(zip((p[0] for p in PARAMETERS), x))
    wheelset = build_wheelset(values, BASE)
    low, high = WHEEL_MASS_RANGE_KG
    penalty = (max(0.0, low - wheelset.wheel_mass_kg) + max(0.0, wheelset.wheel_mass_kg - high)) / 10.0
    b = wheelset.contact_half_distance_m
    penalty += 10 * (max(0.0, values["seat_inner_m"] - b + 0.05) + max(0.0, b + 0.05 - values["seat_outer_m"]))
    modes = free_free_modes(wheelset)
    error = np.log(modes[0]["frequency_hz"] / PAPER_PEAKS_HZ[0]) ** 2
    for target in PAPER_PEAKS_HZ[1:]:
        mode = nearest_wheel_mode(modes, target)
        error += HIGHER_PEAK_WEIGHT * (np.log(mode["frequency_hz"] / target) ** 2 if mode else 1.0)
    return float(error + penalty**2)


def fit(max_generations=200, seed=1):
    """Global search (`scipy.optimize.differential_evolution`; no gradient polish: the
    objective is piecewise constant at the 0.1 mm rounding) within `PARAMETERS`.
    Returns ({name: value} (lengths rounded as in `build_wheelset`), objective, number of evaluations)."""
    result = differential_evolution(misfit, [(p[1], p[2]) for p in PARAMETERS], seed=seed, tol=1e-10,
                                    maxiter=max_generations, popsize=12, polish=False)
    values = {name: round(x, 4) if name.endswith("_m") else x for name, x in zip((p[0] for p in PARAMETERS),
                                                                                  result.x.tolist())}
    return values, float(result.fun), int(result.nfev)


def summary_of(wheelset):
    """Masses, inertias and the modes of ``wheelset`` matched to the paper's peaks."""
    modes = free_free_modes(wheelset)
    matches = [{"paper_hz": PAPER_PEAKS_HZ[0], **modes[0]}]
    for target in PAPER_PEAKS_HZ[1:]:
        mode = nearest_wheel_mode(modes, target)
        matches.append({"paper_hz": target, **(mode or {})})
    for m in matches:
        if "frequency_hz" in m:
            m["relative_difference"] = m["frequency_hz"] / m["paper_hz"] - 1
    return {"total_mass_kg": wheelset.total_mass_kg, "roll_inertia_kg_m2": wheelset.roll_inertia_kg_m2,
            "axle_mass_kg": wheelset.axle_mass_kg, "wheel_mass_kg": wheelset.wheel_mass_kg,
            "stations_m": list(wheelset.stations_m), "diameters_m": list(wheelset.diameters_m),
            "wheel_diametral_inertia_kg_m2": wheelset.wheel_diametral_inertia_kg_m2,
            "axle_box_mass_kg": wheelset.axle_box_mass_kg, "matches": matches, "modes": modes}


def _energy(mode):
    e = mode["energy"]
    return f"{e['wheels']:.2f} / {e['axle_boxes']:.2f} / {e['axle']:.2f}"


def markdown(fitted, values, objective, files, wall_s):
    """The report: fitted parameters with ranges, matches to the paper's peaks, all modes to 3.5 kHz."""
    lines = ["# Wheelset fitted to the paper's wheelset peaks (Yang et al. 2023, §3.2.2)", "",
             f"Global search over {len(PARAMETERS)} parameters (differential evolution), objective "
             f"{objective:.3g}, {wall_s:.0f} s. Total mass fixed at Zhai's {TOTAL_MASS_KG:g} kg; the wheel mass "
             "fills it up.", "", "| parameter | fitted | model file | range | range source |", "|---|---|---|---|---|"]
    for name, low, high, source in PARAMETERS:
        lines.append(f"| {name} | {values[name]:.4g} | {files.get(name, float('nan')):.4g} | {low:g}-{high:g} | "
                     f"{source} |")
    for label, s in (("fitted (lengths to 0.1 mm)", fitted), ("model file", files["summary"])):
        lines += ["", f"## {label}", "",
                  f"total mass {s['total_mass_kg']:.1f} kg (axle {s['axle_mass_kg']:.1f}, wheel "
                  f"{s['wheel_mass_kg']:.1f}, axle box {s['axle_box_mass_kg']:.1f}), roll inertia "
                  f"{s['roll_inertia_kg_m2']:.1f} kg m^2", "",
                  "| paper (Hz) | model (Hz) | difference | family, order | wheel share | journal share | "
                  "kinetic energy wheels / boxes / axle |", "|---|---|---|---|---|---|---|"]
        for m in s["matches"]:
            lines.append(f"| {m['paper_hz']:g} | {m['frequency_hz']:.1f} | {100 * m['relative_difference']:+.1f} % | "
                         f"{m['family']} {m['order']} | {m['wheel_share']:.3f} | {m['journal_share']:.3f} | {_energy(m)} |")
    lines += ["", "## All elastic free-free modes of the model file to 3.5 kHz", "",
              "| f (Hz) | family, order | wheel share | journal share | kinetic energy wheels / boxes / axle |",
              "|---|---|---|---|---|"]
    for m in files["summary"]["modes"]:
        lines.append(f"| {m['frequency_hz']:.1f} | {m['family']} {m['order']} | {m['wheel_share']:.3f} | "
                     f"{m['journal_share']:.3f} | {_energy(m)} |")
    return "\n".join(lines) + "\n"


def file_values(wheelset):
    """The fitted parameters as they stand in a wheelset file (inverse of `build_wheelset`)."""
    s, d = wheelset.stations_m, wheelset.diameters_m
    return {"journal_diameter_m": d[0], "seat_diameter_m": d[1], "body_diameter_m": d[2], "seat_inner_m": s[3],
            "seat_outer_m": s[4], "axle_end_m": s[5], "wheel_inertia_kg_m2": wheelset.wheel_diametral_inertia_kg_m2,
            "axle_box_mass_kg": wheelset.axle_box_mass_kg}


def coupled_effect(wheelset_file=None, step_hz=COUPLED_STEP_HZ, cache_dir=None):
    """Elastic against rigid wheelsets in the refined model (`paper_comparison.wheelset_comparison`) with the
    wheelset of ``wheelset_file`` (None: the vehicle's own, Zhai's). Returns its ``values``."""
    import paper_comparison as paper   # validation/paper_comparison.py, beside this script

    low, high = paper.load_scenario(paper.SCENARIO).frequency_band_hz
    freq = np.arange(low, high + 0.5 * step_hz, step_hz)
    wheelset = {} if wheelset_file is None else {"vehicle.wheelset": str(wheelset_file)}   # a scenario override
    variants = {name: {**paper.VARIANTS[name], **wheelset} for name in ("refined", "rigid_wheelset")}
    solved = paper.solve_variants(freq, variants, cache_dir)
    return paper.wheelset_comparison(solved["refined"], solved["rigid_wheelset"])["values"]


def coupled_markdown(results):
    """Table of the coupled comparison: {label: `coupled_effect` values}."""
    lines = ["", f"## Coupled model: elastic vs rigid wheelsets (refined model, 300 km/h, {COUPLED_STEP_HZ:g} Hz steps)",
             "", "| wheelset | bogie acc. peak at the first dominant frequency, rigid vs elastic | "
             "extra wheelset peaks (Hz) | symmetric free-free modes with wheel share >= 5 % (Hz) |",
             "|---|---|---|---|", "| paper | 11 % | 118.4, 879.4, 2166.4 | - |"]
    for label, v in results.items():
        first = v["bogie_first"]
        lines.append(f"| {label} | {first['psd_percent']:+.1f} % PSD ({first['amplitude_percent']:+.1f} % amplitude) "
                     f"at {first['f_reference_hz']:.0f} Hz | {', '.join(f'{f:.0f}' for f in v['extra_peaks_hz'])} | "
                     f"{', '.join(f'{f:.0f}' for f in v['symmetric_modes_hz'] if f <= 3000)} |")
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "output" / "wheelset_fit")
    parser.add_argument("--quick", action="store_true", help="20 generations of the global search")
    parser.add_argument("--coupled", action="store_true", help="also elastic vs rigid wheelsets in the coupled model")
    parser.add_argument("--cache-dir", type=Path, help="modal basis cache (default $CVTS_MBS_CACHE)")
    args = parser.parse_args()
    started = time.perf_counter()
    values, objective, evaluations = fit(max_generations=20 if args.quick else 200)
    wall_s = time.perf_counter() - started
    fitted = summary_of(build_wheelset(values, BASE))
    files = {"summary": None}
    if MODEL_FILE.is_file():
        in_file = load_wheelset(MODEL_FILE)
        files = {**file_values(in_file), "summary": summary_of(in_file)}
    else:
        files["summary"] = fitted
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "wheelset_fit.json", {
        "paper_peaks_hz": PAPER_PEAKS_HZ, "total_mass_kg": TOTAL_MASS_KG, "wheel_mass_range_kg": WHEEL_MASS_RANGE_KG,
        "parameters": [{"name": n, "low": lo, "high": hi, "source": s, "fitted": values[n]}
                       for n, lo, hi, s in PARAMETERS],
        "objective": objective, "evaluations": evaluations, "wall_time_s": wall_s, "fitted": fitted,
        "model_file": str(MODEL_FILE.relative_to(HERE.parent)), "model_file_result": files["summary"]})
    report = markdown(fitted, values, objective, files, wall_s)
    if args.coupled:
        coupled = {"Zhai (wheelset_highspeed)": coupled_effect(cache_dir=args.cache_dir),
                   f"fitted ({MODEL_FILE.name})": coupled_effect(MODEL_FILE, cache_dir=args.cache_dir)}
        write_json(args.out / "coupled.json", {"step_hz": COUPLED_STEP_HZ, "results": coupled})
        report += coupled_markdown(coupled)
    (args.out / "wheelset_fit.md").write_text(report)
    for m in files["summary"]["matches"]:
        print(f"paper {m['paper_hz']:7.1f} Hz  model {m['frequency_hz']:7.1f} Hz  "
              f"{100 * m['relative_difference']:+5.1f} %  {m['family']} {m['order']}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
