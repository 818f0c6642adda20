"""The paper's §3.2 comparisons (Fig. 7, Fig. 9) with the frequency-domain solver.

Scenario ``refined_300kmh`` (300 km/h, German spectrum, low level, 0.02-200 m) in four variants: the refined
model (solid rail, elastic wheelsets, surface-supported pads) and one option changed at a time: beam rail,
rigid wheelsets, point-supported pads. Each variant: `build_model`, `static_equilibrium`, `solve_frequency`
(Berg friction equivalent-linearised) over the scenario's band at its step (1 Hz), one-sided PSDs per Hz.

1. Rail model (Fig. 7): bogie, wheelset and rail acceleration, wheel-rail force; beam vs solid rail.
2. Wheelset model (Fig. 9d-e): bogie and wheelset acceleration; rigid vs elastic; the wheelset resonances
   the elastic model adds.
3. Pad support (Fig. 9f): rail acceleration (and bogie, wheelset); point vs surface.
4. Rail cross-section points (Fig. 9a-c): the five points of Fig. 8a on rail 0 under wheelset 1.

Channel compared: the first of each output (wheel-rail force, wheelset and rail under the right wheel of
wheelset 1, bogie 1). Percentages are differences of PSD peak values, (S_variant - S_refined) / S_refined,
each peak located separately in each model (`psd_peak`); the amplitude difference sqrt(S_v / S_r) - 1 is
given beside them. Band statements use the level difference 10 log10(S_v / S_r) (dB) per frequency line.

    python validation/paper_comparison.py [--quick] [--json SUMMARY] [--out DIR] [--report PATH]
        [--cache-dir DIR]

``--quick``: 4 Hz steps (the comb teeth of the four delayed wheel inputs, ~35 Hz apart, still resolved).
Writes ``paper_comparison.json``, ``fig7_rail_models.png``, ``fig9_points_wheelset_support.png``,
``level_differences.png`` into the output folder and the Markdown report (``validation/REPORT.md``; with
``--quick`` ``REPORT_quick.md`` in the output folder). Measured on 2 shared cores with the modal bases cached:
3 min 12 s (``--quick`` 1 min 30 s); computing the bases first adds about 1 min.
"""

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.ndimage import uniform_filter1d  # noqa: E402
from scipy.signal import find_peaks  # noqa: E402

from cvts_mbs import plotting  # noqa: E402
from cvts_mbs.crosscheck import run_label  # noqa: E402
from cvts_mbs.errors import InputError  # noqa: E402
from cvts_mbs.io import write_json, write_report_sections  # noqa: E402
from cvts_mbs.main_job import OUTPUTS  # noqa: E402
from cvts_mbs.modal.profiles import SECTION_POINTS  # noqa: E402
from cvts_mbs.modal.rails import load_rail  # noqa: E402
from cvts_mbs.model import load_scenario  # noqa: E402
from cvts_mbs.results import FrequencyResult  # noqa: E402
from cvts_mbs.simulation import Simulation  # noqa: E402

HERE = Path(__file__).resolve().parent
SCENARIO = "refined_300kmh"
REFINED = {"rail_model": "solid", "wheelset_model": "elastic", "support": "surface"}
#: The refined model and the three one-option variants of §3.2.
VARIANTS = {"refined": REFINED, "beam_rail": {**REFINED, "rail_model": "beam"},
            "rigid_wheelset": {**REFINED, "wheelset_model": "rigid"}, "point_support": {**REFINED, "support": "point"}}
QUICK_STEP_HZ = 4.0
#: Output channel compared (first wheel / bogie / rail under wheelset 1).
CHANNEL = 0
#: The paper's Fig. 8a numbering of the cross-section points.
POINT_NUMBERS = {name: k + 1 for k, name in enumerate(SECTION_POINTS)}
#: Window around a stated frequency in which the peak is searched, as factors (low, high).
PEAK_WINDOW = (0.9, 1.1)
#: Window around the first dominant frequency (the broad P2-type resonance), as factors.
FIRST_PEAK_WINDOW = (0.8, 1.25)
#: An elastic-wheelset resonance: the comb-averaged PSD ratio elastic / rigid peaks above this, dB ...
EXTRA_PEAK_DB = 6.0
#: ... with at least this prominence, dB.
EXTRA_PEAK_PROMINENCE_DB = 3.0
#: Band searched for the extra wheelset peaks, Hz (the paper's three lie in it).
EXTRA_PEAK_BAND_HZ = (100.0, 3000.0)
#: The paper's statements (§3.2.2 and Conclusion), quoted where they are words.
PAPER = {
    "first_dominant_hz": 64.3, "force_first_percent": 0.8, "second_dominant_hz": 723.0, "force_second_percent": 3.0,
    "bogie_elastic_percent": 11.0, "wheelset_first_hz": 65.0, "extra_wheelset_peaks_hz": (118.4, 879.4, 2166.4),
    "support_first_percent": 0.1, "support_1k_band_hz": (950.0, 1150.0), "support_1k_percent": 41.0,
    "support_2650_band_hz": (2400.0, 3000.0), "support_2650_hz": 2650.0, "support_2650_percent": 44.0,
    "points_12_band_hz": (1050.0, 1700.0), "points_45_split_hz": 1300.0, "points_45_top_hz": 3000.0,
}


@dataclasses.dataclass
class Variant:
    """One solved model: its options, `FrequencyResult` and the facts the comparisons need.

    ``wheelset_modes_hz`` (n_w,) free-free wheelset frequencies; ``wheel_shapes`` (2, n_w) their vertical
    shapes at the right and left wheel; ``comb_period_hz`` V / (shortest distance between wheelsets): the
    period of the interference comb of the delayed wheel inputs; ``excited_max_hz`` V / shortest wavelength.
    """

    name: str
    options: dict
    result: FrequencyResult
    wheelset_modes_hz: np.ndarray
    wheel_shapes: np.ndarray
    comb_period_hz: float
    excited_max_hz: float
    n_rail_modes: int
    build_s: float

    def psd(self, output):
        """(n_f,) PSD of the compared channel of ``output`` (a key of ``result.psd``)."""
        return self.result.psd[output][:, CHANNEL]

    @property
    def freq_hz(self):
        return self.result.freq_hz


def solve_variant(name, options, freq_hz, cache_dir=None, overrides=None, scenario=SCENARIO):
    """Build and solve one variant (`Variant`); ``overrides`` (dotted scenario keys, `cvts_mbs.spec.load_spec`)
    on top of its options, e.g. smaller models."""
    started = time.perf_counter()
    sim = Simulation(scenario, cache_dir=cache_dir, progress=False, **options, **(overrides or {}))
    loaded, model = sim.scenario, sim.model
    build_s = time.perf_counter() - started
    result = sim.frequency(freq_hz=freq_hz)
    spacing = np.diff(np.sort(model.wheel_lags_m))
    return Variant(name, dict(options), result, model.wheelset.frequencies_hz, model.wheelset.shapes_at("wheels"),
                   loaded.speed_m_s / np.min(spacing[spacing > 1e-9]),
                   loaded.speed_m_s / loaded.wavelength_band_m[0], int(model.rail.n_modes), build_s)


def solve_variants(freq_hz, variants=VARIANTS, cache_dir=None, overrides=None, echo=None):
    """{name: `Variant`} for each {name: options} of ``variants``; ``echo`` takes a progress line."""
    solved = {}
    for name, options in variants.items():
        solved[name] = variant = solve_variant(name, options, freq_hz, cache_dir, overrides)
        if echo is not None:
            echo(f"{name:15s} built in {variant.build_s:5.1f} s, solved in {variant.result.wall_time_s:5.1f} s")
    return solved


# ---------------------------------------------------------------------------------------------- measures

def psd_peak(freq_hz, psd, low_hz, high_hz):
    """Highest local maximum of ``psd`` on the lines ``low_hz <= f <= high_hz`` (the window's largest value if
    it has none): (frequency Hz, value). No interpolation between lines: near a peak a parabola through
    three lines of a coarse grid is no better than the lines themselves (the comb of the wheel inputs and the
    resonance make the top non-parabolic), and both models are sampled on the same lines."""
    inside = np.flatnonzero((freq_hz >= low_hz) & (freq_hz <= high_hz))
    if inside.size == 0:
        raise InputError(f"low_hz, high_hz: the window [{low_hz:g}, {high_hz:g}] Hz holds no frequency line")
    local = inside[(inside > 0) & (inside < psd.size - 1)]
    local = local[(psd[local] >= psd[local - 1]) & (psd[local] >= psd[local + 1])]
    candidates = local if local.size else inside
    i = candidates[np.argmax(psd[candidates])]
    return float(freq_hz[i]), float(psd[i])


def peak_difference(freq_hz, reference, other, low_hz, high_hz):
    """PSD peaks of two models in one window and their difference: dict with ``f_reference_hz``,
    ``f_other_hz``, ``psd_percent`` = 100 (S_o / S_r - 1) and ``amplitude_percent`` = 100 (sqrt(S_o / S_r) - 1)."""
    f_r, s_r = psd_peak(freq_hz, reference, low_hz, high_hz)
    f_o, s_o = psd_peak(freq_hz, other, low_hz, high_hz)
    return {"f_reference_hz": f_r, "f_other_hz": f_o, "psd_reference": s_r, "psd_other": s_o,
            "psd_percent": 100 * (s_o / s_r - 1), "amplitude_percent": 100 * (np.sqrt(s_o / s_r) - 1)}


def level_difference_db(reference, other):
    """10 log10(other / reference) per line, dB (NaN where either PSD is 0: outside the excited band)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where((reference > 0) & (other > 0), 10 * np.log10(other / reference), np.nan)


def band_levels(freq_hz, reference, other, bands_hz):
    """Per band (low, high): median and largest |10 log10(other / reference)| (dB) and the band-power
    ratio 10 log10(int other / int reference) (dB), as a list of dicts."""
    level = level_difference_db(reference, other)
    rows = []
    for low, high in bands_hz:
        inside = (freq_hz >= low) & (freq_hz <= high) & np.isfinite(level)
        rows.append({"band_hz": [float(low), float(high)], "median_abs_db": float(np.median(np.abs(level[inside]))),
                     "max_abs_db": float(np.max(np.abs(level[inside]))),
                     "power_ratio_db": float(10 * np.log10(np.sum(other[inside]) / np.sum(reference[inside]))),
                     "fraction_other_larger": float(np.mean(other[inside] > reference[inside]))})
    return rows


def first_dominant_hz(variant):
    """Frequency of the highest peak of the wheel-rail force PSD (the paper's "first dominant frequency")."""
    return highest_peak_hz(variant, "wheel_rail_force")


def highest_peak_hz(variant, output):
    """Frequency of the highest peak of the compared channel's PSD over the whole band, Hz."""
    return psd_peak(variant.freq_hz, variant.psd(output), variant.freq_hz[0], variant.freq_hz[-1])[0]


def symmetric_wheelset_modes(variant, min_participation=0.05):
    """Free-free elastic wheelset modes in which both wheels move in phase (excited by the same irregularity
    on both rails), with wheel amplitude >= ``min_participation`` of the rigid translation's: (freqs Hz,
    participations)."""
    wheels = variant.wheel_shapes
    translation = abs(wheels[0, 0])
    elastic = np.flatnonzero(variant.wheelset_modes_hz > 1.0)
    in_phase = elastic[wheels[0, elastic] * wheels[1, elastic] > 0]
    share = np.abs(wheels[0, in_phase]) / translation
    keep = share >= min_participation
    return variant.wheelset_modes_hz[in_phase[keep]], share[keep]


def comb_averaged_ratio_db(elastic, rigid, output="wheelset_acc", band_hz=EXTRA_PEAK_BAND_HZ):
    """10 log10 of the ratio of two variants' PSDs of ``output``, each averaged over one comb period of the
    delayed wheel inputs (their interference teeth cancel), on the lines inside ``band_hz`` where both are
    positive: (line indices, ratio dB)."""
    freq = elastic.freq_hz
    width = max(1, int(round(elastic.comb_period_hz / np.median(np.diff(freq)))))
    a, b = uniform_filter1d(elastic.psd(output), width), uniform_filter1d(rigid.psd(output), width)
    inside = np.flatnonzero((freq >= band_hz[0]) & (freq <= band_hz[1]) & (a > 0) & (b > 0))
    return inside, 10 * np.log10(a[inside] / b[inside])


def extra_resonances(elastic, rigid, output="wheelset_acc", band_hz=EXTRA_PEAK_BAND_HZ):
    """Resonances the elastic wheelset adds: peaks of the ratio of the two PSDs, each averaged over one comb
    period (the wheel inputs' interference teeth cancel), above `EXTRA_PEAK_DB` with prominence
    `EXTRA_PEAK_PROMINENCE_DB`, inside ``band_hz``; each reported at the elastic PSD's highest line within half
    a comb period. Returns (n,) frequencies Hz and (n,) the averaged ratios, dB."""
    freq = elastic.freq_hz
    inside, ratio = comb_averaged_ratio_db(elastic, rigid, output, band_hz)
    peaks, _ = find_peaks(ratio, height=EXTRA_PEAK_DB, prominence=EXTRA_PEAK_PROMINENCE_DB)
    half = elastic.comb_period_hz / 2
    found = [psd_peak(freq, elastic.psd(output), freq[inside[p]] - half, freq[inside[p]] + half)[0] for p in peaks]
    return np.array(found), ratio[peaks]


def pad_rotation_ratio(scenario_name=SCENARIO, freq_hz=1000.0):
    """Rotational restraint of one pad spread over its length, k_pad L^2 / 12, over the rail's bending
    stiffness per bay EI / d (what distributing the pad adds to a point pad, rigid-slab support)."""
    scenario = load_scenario(scenario_name)
    track = scenario.track
    k_pad = abs(track.pad.zener.complex_stiffness(np.array([freq_hz]))).item()
    rail = load_rail(scenario.rail)
    return k_pad * track.pad_length_m**2 / 12 / (rail.youngs_modulus_Pa * rail.second_moment_vertical_m4 /
                                                 track.pad_spacing_m)


# ------------------------------------------------------------------------------------------- comparisons

def _pct(d):
    return f"{d['psd_percent']:+.1f} % (amplitude {d['amplitude_percent']:+.1f} %)"


def _peaks(d):
    return f"peaks at {d['f_reference_hz']:.1f} / {d['f_other_hz']:.1f} Hz"


def _row(quantity, paper, ours, note=""):
    return {"quantity": quantity, "paper": paper, "cvts-mbs": ours, "note": note}


def rail_comparison(solid, beam):
    """Fig. 7: beam rail against solid rail. Returns {"rows": table rows, "values": numbers}."""
    freq, p = solid.freq_hz, PAPER
    top = min(freq[-1], solid.excited_max_hz)
    f1 = first_dominant_hz(solid)
    first = peak_difference(freq, solid.psd("wheel_rail_force"), beam.psd("wheel_rail_force"),
                            FIRST_PEAK_WINDOW[0] * f1, FIRST_PEAK_WINDOW[1] * f1)
    second = peak_difference(freq, solid.psd("wheel_rail_force"), beam.psd("wheel_rail_force"),
                             PEAK_WINDOW[0] * p["second_dominant_hz"], PEAK_WINDOW[1] * p["second_dominant_hz"])
    bogie = band_levels(freq, solid.psd("bogie_acc"), beam.psd("bogie_acc"), [(freq[0], 200.0)])[0]
    bands = [(freq[0], 1000.0), (1000.0, 2000.0), (2000.0, top)]
    by_output = {name: band_levels(freq, solid.psd(name), beam.psd(name), bands)
                 for name in ("wheelset_acc", "rail_acc", "wheel_rail_force")}
    per_force = (level_difference_db(solid.psd("rail_acc"), beam.psd("rail_acc"))
                 - level_difference_db(solid.psd("wheel_rail_force"), beam.psd("wheel_rail_force")))
    per_force_db = {key: float(np.interp(d["f_reference_hz"], freq, per_force))
                    for key, d in (("first", first), ("second", second))}
    rows = [
        _row("first dominant frequency, wheel-rail force", f"{p['first_dominant_hz']} Hz",
             f"{first['f_reference_hz']:.1f} Hz (solid), {first['f_other_hz']:.1f} Hz (beam)"),
        _row("wheel-rail force, peak at the first dominant frequency", f"{p['force_first_percent']} %", _pct(first),
             _peaks(first)),
        _row(f"wheel-rail force, dominant peak near {p['second_dominant_hz']:g} Hz",
             f"about {p['force_second_percent']:g} %", _pct(second), f"highest peak within ±10 %: {_peaks(second)}"),
        _row("bogie acceleration below 200 Hz", "negligible", f"largest {bogie['max_abs_db']:.2f} dB "
             f"(median {bogie['median_abs_db']:.2f} dB)", "abs. 10 log10(S_beam / S_solid) per line"),
    ]
    for name, levels in by_output.items():
        rows.append(_row(f"{OUTPUTS[name][0]}: median level difference, "
                         + ", ".join(f"{lo:.0f}-{hi:.0f} Hz" for lo, hi in bands),
                         "small to 1 kHz, growing, significant above 2 kHz",
                         ", ".join(f"{b['median_abs_db']:.2f}" for b in levels) + " dB"))
    return {"rows": rows, "values": {"first": first, "second": second, "bogie_below_200_hz": bogie,
                                     "bands": by_output, "rail_per_force_db": per_force_db}}


def wheelset_comparison(elastic, rigid):
    """Fig. 9d-e: rigid against elastic wheelsets. Returns {"rows", "values"}."""
    freq, p = elastic.freq_hz, PAPER
    top = min(freq[-1], elastic.excited_max_hz)
    f1 = first_dominant_hz(elastic)
    window = (FIRST_PEAK_WINDOW[0] * f1, FIRST_PEAK_WINDOW[1] * f1)
    bogie_first = peak_difference(freq, elastic.psd("bogie_acc"), rigid.psd("bogie_acc"), *window)
    f_bogie = highest_peak_hz(elastic, "bogie_acc")
    bogie_own = peak_difference(freq, elastic.psd("bogie_acc"), rigid.psd("bogie_acc"), PEAK_WINDOW[0] * f_bogie,
                                PEAK_WINDOW[1] * f_bogie)
    wheelset_first = peak_difference(freq, elastic.psd("wheelset_acc"), rigid.psd("wheelset_acc"), *window)
    bands = [(20.0, 200.0), (200.0, 1000.0), (1000.0, top)]
    bogie_bands = band_levels(freq, elastic.psd("bogie_acc"), rigid.psd("bogie_acc"), bands)
    extra_hz, extra_db = extra_resonances(elastic, rigid)
    modes_hz, share = symmetric_wheelset_modes(elastic)
    all_in_phase, all_share = symmetric_wheelset_modes(elastic, 0.0)
    in_band = (all_in_phase >= 20) & (all_in_phase <= EXTRA_PEAK_BAND_HZ[1])
    nearest = [modes_hz[np.argmin(np.abs(modes_hz - f))] if modes_hz.size else np.nan for f in extra_hz]
    offset = [float(f / m - 1) for f, m in zip(extra_hz, nearest)]
    rows = [
        _row("bogie acceleration, peak at the first dominant frequency", f"{p['bogie_elastic_percent']:g} %",
             _pct(bogie_first), f"{_peaks(bogie_first)} (elastic / rigid); difference rigid vs elastic"),
        _row("bogie acceleration, its highest peak", "-", _pct(bogie_own), f"at {bogie_own['f_reference_hz']:.1f} Hz"),
        _row("bogie acceleration: median level difference, " + ", ".join(f"{lo:.0f}-{hi:.0f} Hz" for lo, hi in bands),
             "significant above 20 Hz", ", ".join(f"{b['median_abs_db']:.2f}" for b in bogie_bands) + " dB"),
        _row("wheelset acceleration, peak at the first dominant frequency", "noticeable", _pct(wheelset_first),
             f"{_peaks(wheelset_first)}; paper: about {p['wheelset_first_hz']:g} Hz"),
        _row("extra wheelset response peaks of the elastic model",
             ", ".join(f"{f:g}" for f in p["extra_wheelset_peaks_hz"]) + " Hz",
             ", ".join(f"{f:.0f}" for f in extra_hz) + " Hz",
             "comb-averaged PSD ratio elastic / rigid " + ", ".join(f"{d:+.0f}" for d in extra_db) + " dB; "
             "free-free wheelset modes with the wheels in phase: "
             + ", ".join(f"{f:.1f} Hz ({100 * s:.1f} %)" for f, s in zip(all_in_phase[in_band], all_share[in_band]))
             + " (wheel amplitude / rigid translation's)"),
    ]
    return {"rows": rows, "values": {
        "first_dominant_hz": f1, "bogie_first": bogie_first, "bogie_highest_peak": bogie_own,
        "wheelset_first": wheelset_first, "bogie_bands": bogie_bands, "extra_peaks_hz": extra_hz.tolist(),
        "extra_peaks_ratio_db": extra_db.tolist(), "extra_peaks_nearest_mode_hz": [float(m) for m in nearest],
        "extra_peaks_offset_from_mode": offset, "symmetric_modes_hz": modes_hz.tolist(),
        "symmetric_modes_participation": share.tolist(), "in_phase_modes_hz": all_in_phase.tolist(),
        "in_phase_modes_participation": all_share.tolist()}}


def support_comparison(surface, point, pad_ratio=None):
    """Fig. 9f: point-supported against surface-supported pads. Returns {"rows", "values"}."""
    freq, p = surface.freq_hz, PAPER
    top = min(freq[-1], surface.excited_max_hz)
    f1 = first_dominant_hz(surface)
    rail_s, rail_p = surface.psd("rail_acc"), point.psd("rail_acc")
    first = peak_difference(freq, rail_s, rail_p, FIRST_PEAK_WINDOW[0] * f1, FIRST_PEAK_WINDOW[1] * f1)
    near_1k = peak_difference(freq, rail_s, rail_p, *p["support_1k_band_hz"])
    near_2650 = peak_difference(freq, rail_s, rail_p, *p["support_2650_band_hz"])
    level = level_difference_db(rail_s, rail_p)

    def largest_percent(band):
        inside = (freq >= band[0]) & (freq <= band[1]) & np.isfinite(level)
        worst = np.max(np.abs(level[inside]))
        return float(100 * (10 ** (worst / 10) - 1))

    at_2650 = float(100 * (10 ** (np.interp(p["support_2650_hz"], freq, level) / 10) - 1))
    bogie = band_levels(freq, surface.psd("bogie_acc"), point.psd("bogie_acc"), [(freq[0], top)])[0]
    wheelset = [peak_difference(freq, surface.psd("wheelset_acc"), point.psd("wheelset_acc"), *band)
                for band in (p["support_1k_band_hz"], p["support_2650_band_hz"])]
    values = {"first": first, "near_1k": near_1k, "near_2650": near_2650, "at_2650_percent": at_2650,
              "largest_1k_percent": largest_percent(p["support_1k_band_hz"]),
              "largest_2650_percent": largest_percent(p["support_2650_band_hz"]), "bogie": bogie,
              "wheelset_1k": wheelset[0], "wheelset_2650": wheelset[1], "pad_rotation_ratio_1khz": pad_ratio}
    band_1k = "-".join(f"{f:g}" for f in p["support_1k_band_hz"])
    band_2650 = "-".join(f"{f:g}" for f in p["support_2650_band_hz"])
    rows = [
        _row("rail acceleration, peak at the first dominant frequency", f"{p['support_first_percent']:g} %",
             _pct(first), _peaks(first) + " (surface / point)"),
        _row(f"rail acceleration, peak in {band_1k} Hz", f"> {p['support_1k_percent']:g} %", _pct(near_1k),
             f"{_peaks(near_1k)}; largest ratio on one line in the band (either way) "
             f"{values['largest_1k_percent']:.1f} %"),
        _row(f"rail acceleration near {p['support_2650_hz']:g} Hz ({band_2650} Hz)",
             f"> {p['support_2650_percent']:g} %", _pct(near_2650),
             f"{_peaks(near_2650)}; at {p['support_2650_hz']:g} Hz {at_2650:+.1f} %; largest ratio on one line "
             f"in the band (either way) {values['largest_2650_percent']:.1f} %"),
        _row("bogie acceleration, whole band", "slight difference", f"largest {bogie['max_abs_db']:.2f} dB "
             f"(median {bogie['median_abs_db']:.3f} dB)"),
        _row(f"wheelset acceleration, peaks in {band_1k} and {band_2650} Hz", "similar trend to the rail",
             f"{_pct(wheelset[0])}; {_pct(wheelset[1])}"),
    ]
    return {"rows": rows, "values": values}


def section_comparison(refined):
    """Fig. 9a-c: the five cross-section points (1 railhead edge, 2 railhead, 3 web, 4 foot, 5 foot edge)
    of rail 0 under wheelset 1. Returns {"rows", "values"}."""
    freq, p = refined.freq_hz, PAPER
    top = min(freq[-1], refined.excited_max_hz)
    psd = {POINT_NUMBERS[name]: refined.psd(f"rail_{name}_acc") for name in SECTION_POINTS}
    band_12 = p["points_12_band_hz"]
    low, high = (20.0, band_12[0]), (band_12[1], top)
    inside_12, below_12, above_12 = band_levels(freq, psd[2], psd[1], [band_12, low, high])
    axis_pairs = {f"{a}-{b}": band_levels(freq, psd[a], psd[b], [(20.0, top)])[0] for a, b in ((2, 3), (2, 4), (3, 4))}
    whole_45 = band_levels(freq, psd[4], psd[5], [(20.0, top)])[0]
    split, upper = p["points_45_split_hz"], p["points_45_top_hz"]
    under, over = band_levels(freq, psd[4], psd[5], [(20.0, split), (split, upper)])
    low_freq = max((band_levels(freq, psd[a], psd[b], [(freq[0], 100.0)])[0] for a in psd for b in psd if a < b),
                   key=lambda b: b["max_abs_db"])
    worst_axis = max(axis_pairs.values(), key=lambda b: b["median_abs_db"])
    rows = [
        _row("points 1 vs 2: median abs. level difference in 1.05-1.7 kHz / 20 Hz-1.05 kHz / 1.7 kHz-"
             f"{top / 1e3:.2f} kHz", "match except noticeable peak differences in 1.05-1.7 kHz",
             f"{inside_12['median_abs_db']:.2f} / {below_12['median_abs_db']:.2f} / {above_12['median_abs_db']:.2f} dB",
             f"largest {inside_12['max_abs_db']:.1f} / {below_12['max_abs_db']:.1f} / {above_12['max_abs_db']:.1f} dB"),
        _row("points on the symmetry axis (2, 3, 4): largest median abs. level difference of a pair",
             "slight differences (the paper writes 2, 3 and 5)",
             f"{worst_axis['median_abs_db']:.2f} dB", "pairs 2-3, 2-4, 3-4: " + ", ".join(
                 f"{b['median_abs_db']:.2f}" for b in axis_pairs.values()) + " dB median; point 5 is off the axis"),
        _row("points 4 vs 5: median abs. level difference, 20 Hz-" f"{top / 1e3:.2f} kHz", "significant throughout",
             f"{whole_45['median_abs_db']:.2f} dB", f"largest {whole_45['max_abs_db']:.1f} dB"),
        _row(f"point 5 vs 4 below {split / 1e3:g} kHz: band power ratio, lines with 5 > 4", "5 exceeds 4",
             f"{under['power_ratio_db']:+.2f} dB, {100 * under['fraction_other_larger']:.0f} % of lines"),
        _row(f"point 5 vs 4 in {split / 1e3:g}-{upper / 1e3:g} kHz: band power ratio, lines with 5 > 4", "4 exceeds 5",
             f"{over['power_ratio_db']:+.2f} dB, {100 * over['fraction_other_larger']:.0f} % of lines"),
        _row("all five points below 100 Hz: largest abs. level difference of a pair", "-",
             f"{low_freq['max_abs_db']:.2f} dB", "the section moves nearly as a whole"),
    ]
    return {"rows": rows, "values": {"points_12": {"inside": inside_12, "below": below_12, "above": above_12},
                                     "axis_pairs": axis_pairs, "points_45": whole_45, "points_45_below": under,
                                     "points_45_above": over, "largest_pair_below_100_hz": low_freq}}


def all_comparisons(variants):
    """The four comparisons from the solved `VARIANTS` ({name: Variant})."""
    v = variants
    return {"rail": rail_comparison(v["refined"], v["beam_rail"]),
            "wheelset": wheelset_comparison(v["refined"], v["rigid_wheelset"]),
            "support": support_comparison(v["refined"], v["point_support"], pad_rotation_ratio()),
            "section": section_comparison(v["refined"])}


# --------------------------------------------------------------------------------------------- figures

def _finish(fig, axes, path, title=None):
    """Frequency label on the bottom row, the figure title, layout, and the PNG at ``path``."""
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    plotting.save_figure(fig, path, dpi=130)


def _psd_axes(ax, freq, curves, title, unit, marks=(), spans=()):
    """Log-log PSDs (label, psd, style) with the paper's frequencies as dotted lines and its bands shaded."""
    for low, high in spans:
        ax.axvspan(low, high, color="C0", alpha=0.12, lw=0)
    lines = []
    for label, psd, style in curves[::-1]:           # the first curve (the reference) drawn last, on top
        keep = psd > 0
        lines += ax.loglog(freq[keep], psd[keep], style, lw=0.7, alpha=0.85, label=label)
    for f in marks:
        ax.axvline(f, color="0.4", ls=":", lw=0.8)
    top = max(np.max(psd) for _, psd, _ in curves)
    lowest = min(np.min(psd[psd > 0]) for _, psd, _ in curves)
    ax.set_ylim(max(lowest, top * 1e-14) / 3, top * 5)          # at most 14 decades: the bogie's fall
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(f"PSD ({unit}$^2$/Hz)", fontsize=8)
    ax.set_xlim(freq[0], freq[-1])
    ax.grid(alpha=0.3, which="both")
    ax.legend(handles=lines[::-1], fontsize=7)


def plot_rail_models(variants, path):
    """Fig. 7: PSDs of bogie, wheelset, rail acceleration and wheel-rail force, solid vs beam rail."""
    plt = plotting.pyplot()
    solid, beam = variants["refined"], variants["beam_rail"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    outputs = ("bogie_acc", "wheelset_acc", "rail_acc", "wheel_rail_force")
    for ax, (tag, name) in zip(axes.ravel(), zip("abcd", outputs)):
        label, unit = OUTPUTS[name]
        _psd_axes(ax, solid.freq_hz, [("solid rail", solid.psd(name), "k-"), ("beam rail", beam.psd(name), "C3-")],
                  f"({tag}) {label}", unit, marks=(PAPER["first_dominant_hz"], PAPER["second_dominant_hz"]))
    _finish(fig, axes, path, "Fig. 7: solid vs Timoshenko beam rail (elastic wheelsets, surface support); "
                             "dotted: the paper's 64.3 and 723 Hz")


def plot_points_wheelset_support(variants, extra_hz, path):
    """Fig. 9a-f: section points, elastic vs rigid wheelset, surface vs point support."""
    plt = plotting.pyplot()
    refined, rigid, point = variants["refined"], variants["rigid_wheelset"], variants["point_support"]
    freq, p = refined.freq_hz, PAPER
    pts = {POINT_NUMBERS[n]: refined.psd(f"rail_{n}_acc") for n in SECTION_POINTS}
    names = {POINT_NUMBERS[n]: n.replace("_", " ") for n in SECTION_POINTS}
    rail_unit = OUTPUTS["rail_acc"][1]
    fig, axes = plt.subplots(2, 3, figsize=(15, 7.5), sharex=True)
    styles = {1: "C0-", 2: "k-", 3: "C2-", 4: "C1-", 5: "C3-"}

    def points(ax, numbers, title, **kw):
        _psd_axes(ax, freq, [(f"{k} {names[k]}", pts[k], styles[k]) for k in numbers], title, rail_unit, **kw)

    points(axes[0, 0], (1, 2), "(a) points 1, 2", spans=[p["points_12_band_hz"]])
    points(axes[0, 1], (2, 3, 4, 5), "(b) points 2, 3, 4, 5")
    points(axes[0, 2], (4, 5), "(c) points 4, 5", marks=(p["points_45_split_hz"], p["points_45_top_hz"]))
    _psd_axes(axes[1, 0], freq, [("elastic", refined.psd("bogie_acc"), "k-"), ("rigid", rigid.psd("bogie_acc"), "C3-")],
              "(d) bogie acceleration", OUTPUTS["bogie_acc"][1], marks=(p["first_dominant_hz"],))
    _psd_axes(axes[1, 1], freq, [("elastic", refined.psd("wheelset_acc"), "k-"),
                                 ("rigid", rigid.psd("wheelset_acc"), "C3-")],
              "(e) wheelset acceleration; dotted: paper's extra peaks, triangles: ours", OUTPUTS["wheelset_acc"][1],
              marks=p["extra_wheelset_peaks_hz"])
    if len(extra_hz):
        axes[1, 1].loglog(extra_hz, np.interp(extra_hz, freq, refined.psd("wheelset_acc")) * 3, "kv", ms=5)
    _psd_axes(axes[1, 2], freq, [("surface support", refined.psd("rail_acc"), "k-"),
                                 ("point support", point.psd("rail_acc"), "C3-")],
              "(f) rail acceleration", rail_unit, marks=(p["first_dominant_hz"], p["support_2650_hz"]),
              spans=[p["support_1k_band_hz"], p["support_2650_band_hz"]])
    _finish(fig, axes, path, "Fig. 9: rail cross-section points (refined model), elastic vs rigid wheelsets, "
                             "surface vs point support (solid rail); shaded / dotted: the paper's bands and frequencies")


def plot_level_differences(variants, path):
    """Level differences 10 log10(S_variant / S_refined), dB, of each comparison."""
    plt = plotting.pyplot()
    v = variants
    freq = v["refined"].freq_hz
    panels = [
        ("beam rail vs solid", [(OUTPUTS[n][0], v["refined"].psd(n), v["beam_rail"].psd(n))
                                for n in ("wheel_rail_force", "rail_acc", "wheelset_acc", "bogie_acc")]),
        ("rigid vs elastic wheelsets", [(OUTPUTS[n][0], v["refined"].psd(n), v["rigid_wheelset"].psd(n))
                                        for n in ("bogie_acc", "wheelset_acc")]),
        ("point vs surface support", [(OUTPUTS[n][0], v["refined"].psd(n), v["point_support"].psd(n))
                                      for n in ("rail_acc", "wheelset_acc", "bogie_acc")]),
        ("cross-section points (refined)", [(f"{b} vs {a}", v["refined"].psd(f"rail_{SECTION_POINTS[a - 1]}_acc"),
                                             v["refined"].psd(f"rail_{SECTION_POINTS[b - 1]}_acc"))
                                            for a, b in ((2, 1), (4, 5), (2, 4))]),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (title, curves) in zip(axes.ravel(), panels):
        for label, reference, other in curves:
            ax.semilogx(freq, level_difference_db(reference, other), lw=0.7, label=label)
        ax.axhline(0, color="k", lw=0.5)
        ax.set(title=title, ylabel="level difference (dB)", xlim=(freq[0], freq[-1]))
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    _finish(fig, axes, path)


# ---------------------------------------------------------------------------------------------- report

def markdown_table(rows):
    lines = ["| quantity | paper | cvts-mbs | note |", "|---|---|---|---|"]
    lines += [f"| {r['quantity']} | {r['paper']} | {r['cvts-mbs']} | {r['note']} |" for r in rows]
    return "\n".join(lines)


def report_markdown(summary, report_dir):
    """The Markdown report of a summary (`write_outputs`): method and definitions, one table per comparison,
    the reasons for differences; figure links relative to ``report_dir``."""
    s, c = summary, summary["comparisons"]
    r, w = c["rail"]["values"], c["wheelset"]["values"]
    sup, sec = c["support"]["values"], c["section"]["values"]
    grid = s["grid"]
    fig = {key: os.path.relpath(path, report_dir) for key, path in s["figures"].items()}
    modes = ", ".join(f"{f:.1f} Hz ({100 * p:.1f} %)" for f, p in zip(w["in_phase_modes_hz"],
                                                                       w["in_phase_modes_participation"]) if f < 3500)
    lines = [
        "# The paper's §3.2 comparisons with cvts-mbs",
        "",
        f"Generated by `validation/paper_comparison.py{' --quick' if s['quick'] else ''}` "
        f"({s['wall_time_s']:.0f} s). Paper: Yang et al. 2023, §3.2.2, Fig. 7, 9 and the Conclusion.",
        "",
        "## Method",
        "",
        f"Scenario `{SCENARIO}`: the car at 300 km/h on slab track (CHN60 rail, Vossloh 300 pads every 0.63 m), "
        "German high-speed spectrum at the low level (an assumption: the paper does not say which), wavelengths "
        "0.02-200 m, the same profile on both rails. Below 1 m wavelength (above 83 Hz at 300 km/h) the German "
        "spectrum is extrapolated, as in the paper; no input above "
        f"{s['excited_max_hz']:.0f} Hz. Frequency solver (steady state, paper §2.3): Berg friction "
        "equivalent-linearised at the rms amplitude (fixed point), Hertz contact linearised about the static "
        f"wheel load, one-sided PSDs per Hz by pseudo-excitation, {grid['f_min_hz']:g}-{grid['f_max_hz']:g} Hz "
        f"every {grid['step_hz']:g} Hz.",
        "",
        "Models: the refined model (solid rail, elastic wheelsets, surface-supported pads) and three variants "
        "with one option changed: " + "; ".join(
            f"`{name}` ({v['rail_model']} rail, {v['n_rail_modes']} modes per rail; {v['wheelset_model']} wheelsets; "
            f"{v['support']} support)" for name, v in s["variants"].items()) + ".",
        "",
        "Channel: wheel-rail force, wheelset and rail acceleration at the right wheel of wheelset 1 (the rail "
        "on its running surface under it), bogie 1 at its centre; the five section points on the right rail "
        "under wheelset 1.",
        "",
        "**Percentages.** The paper speaks of the difference of the \"response peak\" and plots PSDs; it says "
        "neither which model is the reference nor whether PSD or amplitude. We give the difference of the PSD "
        "peak values, (S_variant - S_refined) / S_refined, the refined model as reference, each peak located "
        "separately in each model: the highest local maximum on the frequency lines in a window (the first "
        f"dominant frequency x {FIRST_PEAK_WINDOW[0]:g}-{FIRST_PEAK_WINDOW[1]:g}, a stated frequency x "
        f"{PEAK_WINDOW[0]:g}-{PEAK_WINDOW[1]:g}, or the paper's band); in brackets the amplitude difference "
        "sqrt(S_v / S_r) - 1 (half the PSD's for small "
        "differences). The \"first dominant frequency\" is that of the highest peak of the wheel-rail force "
        "PSD. Statements about bands use the level difference 10 log10(S_v / S_r) per line: its median "
        "|value| over the band (robust against the comb of the four delayed wheel inputs, teeth "
        f"{s['comb_period_hz']:.1f} Hz apart, which all models share).",
        "",
        "## 1. Solid vs beam rail (Fig. 7)",
        "",
        "The beam variant is the Timoshenko beam rail on the same pads (surface support over the pad length, "
        "equal shares per node), all else as in the refined model.",
        "",
        markdown_table(c["rail"]["rows"]),
        "",
        f"![Fig. 7]({fig['fig7']})",
        "",
        "## 2. Elastic vs rigid wheelset (Fig. 9d-e)",
        "",
        "Extra peaks: the ratio of the elastic and rigid wheelset-acceleration PSDs, each averaged over one "
        f"comb period, peaks above {EXTRA_PEAK_DB:g} dB (prominence {EXTRA_PEAK_PROMINENCE_DB:g} dB) in "
        f"{EXTRA_PEAK_BAND_HZ[0]:g}-{EXTRA_PEAK_BAND_HZ[1]:g} Hz; each reported at the elastic PSD's highest "
        "line within half a comb period.",
        "",
        markdown_table(c["wheelset"]["rows"]),
        "",
        "## 3. Surface vs point pad support (Fig. 9f)",
        "",
        "Surface support: each pad acts on the rail-foot bottom over its 0.15 m length (5 stations x the "
        "foot-bottom nodes across the width, consistent shares of the pad law, Eq. 31-32); point support: "
        "the whole pad on the foot-bottom centre node at the pad centre.",
        "",
        markdown_table(c["support"]["rows"]),
        "",
        "## 4. Rail cross-section points (Fig. 9a-c)",
        "",
        "Points of Fig. 8a: 1 railhead edge (widest point of the head), 2 railhead (head top centre), 3 web "
        "(mid-height), 4 foot (foot bottom centre), 5 foot edge (outer end of the flat foot bottom); vertical "
        "acceleration, refined model.",
        "",
        markdown_table(c["section"]["rows"]),
        "",
        f"![Fig. 9]({fig['fig9']})",
        "",
        f"Level differences of all comparisons: [{fig['levels']}]({fig['levels']}).",
        "",
        "## Why our numbers differ",
        "",
        "No parameter was tuned to the paper. The paper does not give the vehicle and wheelset data (it cites "
        "Zhai's book), the primary suspension's FD Zener and Berg coefficients, the rail length, pad spacing and "
        "footprint, N_face, the rail's modal damping or the irregularity level; ours are in `models/` with their "
        "sources or marked as assumptions. What the numbers above show:",
        "",
        f"- **Rail model.** At the first dominant frequency beam and solid differ by "
        f"{r['first']['psd_percent']:+.1f} % (paper 0.8 %): there the rail bends as a beam. Our second "
        f"wheel-rail force peak is at {r['second']['f_reference_hz']:.0f} Hz (paper 723 Hz), a coupled resonance "
        "of wheelset, contact and rail whose frequency follows the unsprung mass and the contact and rail "
        "stiffness, all from other data than the paper's. Its height follows the rail's response at the "
        "contact: the rail acceleration per wheel-rail force (its level) of the beam differs from the solid's by "
        f"{r['rail_per_force_db']['second']:+.2f} dB there, against {r['rail_per_force_db']['first']:+.2f} dB at "
        "the first dominant frequency: near 700 Hz our two rails differ more than the paper's did at its 723 Hz. "
        "Above 1 kHz the level differences "
        "grow, most in the rail acceleration, as the paper says. The wheelset acceleration and the wheel-rail "
        "force change alike (same dB): the wheelset's response per contact force is a vehicle property.",
        f"- **Wheelset.** Our free-free wheelset modes with both wheels in phase (the ones the same profile on "
        f"both rails excites) below 3.5 kHz: {modes}. The first bending mode has a node almost at the wheels "
        "(the heavy wheels rotate about it), so the contacts hardly excite it; the first in-phase mode that moves "
        f"the wheels (>= 5 % of the translation's amplitude) is at {w['symmetric_modes_hz'][0]:.0f} Hz, far above "
        "the first dominant frequency; accordingly the bogie barely changes there "
        f"({w['bogie_first']['psd_percent']:+.1f} % vs the paper's 11 %). The paper's peaks (118.4, 879.4, "
        "2166.4 Hz) belong to its wheelset, whose geometry and mass split it does not give; our wheel and axle "
        "split is an assumption fitted to Zhai's totals (models/vehicles/wheelset_highspeed.toml). Ours at "
        + ", ".join(f"{f:.0f}" for f in w["extra_peaks_hz"]) + " Hz lie within "
        f"{100 * max(map(abs, w['extra_peaks_offset_from_mode']), default=0):.1f} % of in-phase free-free modes.",
        f"- **Pad support.** We find small differences ({sup['near_1k']['psd_percent']:+.1f} % at the peak near "
        f"1 kHz, {sup['near_2650']['psd_percent']:+.1f} % near 2650 Hz) where the paper finds > 41 % and > 44 %. "
        "Spreading a pad over its length adds a rotational restraint k_pad L^2 / 12, only "
        f"{100 * sup['pad_rotation_ratio_1khz']:.1f} % of the rail's bending stiffness per bay EI / d at 1 kHz "
        "(k_pad from Table 1, L = 0.15 m, d = 0.63 m), and the pad's vertical stiffness is the same in both; "
        "so, for this pad, the distribution can only matter weakly. Our rail basis (semi-analytical waveguide, "
        "modes to 10 kHz) does not resolve the local deformation of the foot under a force on one node, which "
        "in a 3D solid mesh is large and mesh-dependent; if the paper's point support is one spring on one FE "
        "node, that may be where its differences come from. We cannot check this from the paper.",
        f"- **Section points.** Our rail model is the half section with the symmetric family only (the modes "
        "a vertical load on the centre line excites): lateral bending and torsion, which an off-centre contact "
        "or an asymmetric mesh would excite, are absent, and they may be behind the paper's railhead-edge "
        "differences at 1.05-1.7 kHz. Our point 5 (end of the flat foot bottom, on the pad) against point 4: "
        f"{sec['points_45_below']['power_ratio_db']:+.1f} dB below 1.3 kHz and "
        f"{sec['points_45_above']['power_ratio_db']:+.1f} dB in 1.3-3 kHz; the paper's point 5 may lie "
        "elsewhere on the foot (its Fig. 8a is not given in numbers).",
        "",
    ]
    return "\n".join(lines + crosscheck_section(CROSSCHECK_SUMMARY, report_dir))


#: Output of validation/crosscheck.py that the report's last section reads (the short default model), and of its run
#: on the refined model (``--rail solid --support surface --skip-random --out output/crosscheck_refined``).
CROSSCHECK_SUMMARY = HERE / "output" / "crosscheck" / "crosscheck.json"
CROSSCHECK_REFINED_SUMMARY = HERE / "output" / "crosscheck_refined" / "crosscheck.json"
#: Names of the cross-check outputs in the report.
CROSSCHECK_NAMES = {"wheel_rail_force": "wheel-rail force", "bogie_acc": "bogie acceleration",
                    "wheelset_acc": "wheelset acceleration", "rail_acc": "rail acceleration"}


def crosscheck_section(path, report_dir):
    """Report lines of the time-domain / frequency-domain cross-check (`validation/crosscheck.py`'s summary
    at ``path``), or one line saying how to make it."""
    head = ["## 5. Time domain against frequency domain", ""]
    if not Path(path).exists():
        return head + ["Not run yet: `python validation/crosscheck.py` writes the summary this section reads.", ""]
    x = json.loads(Path(path).read_text())
    frf = x["frf"]
    runs, (target_magnitude, target_phase) = frf["runs"], frf["target"]
    folder = os.path.relpath(Path(path).parent, report_dir)

    def meeting(errors):
        names = [name_label for name, name_label in CROSSCHECK_NAMES.items()
                 if errors[name]["magnitude"] <= target_magnitude and errors[name]["phase_deg"] <= target_phase]
        return ", ".join(names) or "none"

    def cell(errors, name):
        e = errors[name]
        return f"{100 * e['magnitude']:.3g} % / {e['phase_deg']:.3g} deg"

    def alone(scheme):   # the FD scheme's symbol with exact time derivatives, at the first run's step
        errors = frf["fd_scheme_alone"][scheme]
        worst = max(CROSSCHECK_NAMES, key=lambda name: errors[name]["magnitude"])
        return (f"up to {100 * errors[worst]['magnitude']:.3g} % ({CROSSCHECK_NAMES[worst]}) and "
                f"{max(e['phase_deg'] for e in errors.values()):.3g} deg at h = {runs[0]['step_s']:g} s")

    def refined_lines():   # the default on the refined model, at its own default step
        if not CROSSCHECK_REFINED_SUMMARY.exists():
            return []
        default = json.loads(CROSSCHECK_REFINED_SUMMARY.read_text())["frf"]["runs"][0]
        errors = default["errors_vs_frequency_solver"]
        return [f"The refined model (solid rails, surface pads; the same script with `--rail solid --support surface`, "
                f"[output]({os.path.relpath(CROSSCHECK_REFINED_SUMMARY.parent, report_dir)})), the default at its own "
                f"step, {run_label(default)}: "
                + ", ".join(f"{label} {cell(errors, name)}" for name, label in CROSSCHECK_NAMES.items())
                + f"; target met by: {meeting(errors)}.", ""]

    def table(key):
        return (["| output | " + " | ".join(run_label(run) for run in runs) + " |", "|---" * (len(runs) + 1) + "|"]
                + [f"| {name_label} | " + " | ".join(cell(run[key], name) for run in runs) + " |"
                   for name, name_label in CROSSCHECK_NAMES.items()])

    lines = head + [
        f"`validation/crosscheck.py`: the {x['rail']} rail on {x['support']} pads (the short default model). "
        "Linear FRFs: Berg friction off and Hertz linearised in both solvers; a periodic multisine irregularity "
        f"({frf['lines']} lines to 2 kHz) brought to its periodic steady state; FFT of the last period against "
        "the frequency solver. Each run names its time integrator (Newmark with Fox and Goodwin's beta = 1/12, "
        "the default; or generalized-alpha, rho_inf 0.9), the discretisation of the FD laws (BDF4, fourth order, "
        "the default; or GL, first order), the step and the engine (the co-simulation, the default). Largest "
        "magnitude / phase error over the lines (channels below 1e-3 "
        "of their maximum left out), against the frequency solver as the paper writes it (i omega, "
        "(i omega)^alpha):",
        "",
        *table("errors_vs_frequency_solver"),
        "",
        f"Target {100 * target_magnitude:g} % / {target_phase:g} deg to 2 kHz, met by: "
        + "; ".join(f"{run_label(run)}: {meeting(run['errors_vs_frequency_solver'])}" for run in runs) + ".",
        "",
        *refined_lines(),
        "Against the frequency solver with the run's own discrete symbols (the FD scheme's symbol and the "
        "implicit integrator's steady-state symbols of velocity and acceleration, i.e. the same discrete system):",
        "",
        *table("errors_vs_discrete_frequency_solver"),
        "",
        "What limits each configuration. Both implicit integrators reproduce their discrete systems to round-off, "
        "Newton tolerance and the transient left in the record; the rest is discretisation error. The GL symbol "
        "((1 - e^(-i omega h)) / h)^alpha has the relative error alpha omega h / 2 (first order; 1.9 % of the "
        "pads' FD part at 2 kHz, alpha = 0.3, h = 1e-5 s): on its own, with exact time derivatives, it leaves "
        f"{alone('gl')}; BDF2's alone {alone('bdf2')}, BDF4's {alone('bdf4')}. Generalized-alpha's relative period "
        "error (omega h)^2 / 12 (0.13 % at 2 kHz, h = 1e-5 s) shifts each resonance; on the flanks of a resonance "
        "with damping ratio zeta a shift d changes |H| by up to d / (2 zeta), 6.6 % for the elastic wheelset modes "
        "(zeta = 1 %, an assumption of the wheelset file), and the rail's worst lines sit at the antiresonances of "
        "its point receptance. Fox and Goodwin's period error is (omega h)^4 / 480 (2e-4 at 2 kHz, h = 1/30000 s). "
        "Newmark's velocity, i omega (1 - (omega h)^2 / 12), is of second order; the rails' modal damping acts on "
        "the corrected velocity v - (h / 24) (3 a_(n+1) - 4 a_n + a_(n-1)), of fourth order (`damping_correction`; "
        "the end dampers keep Newmark's velocity: the correction is stable with Fox-Goodwin only for light "
        "damping). It brings the refined model's rail error at 1/30000 s from 2.7 % / 2.3 deg to 0.85 % / "
        "0.49 deg and the beam's at 1/64000 s from 1.7 % / 2.6 deg to 0.65 % / 0.25 deg (frequency domain with "
        "the discrete symbols). The default step is each model's largest of 1/30000, 1/40000, 1/50000, "
        "1/64000, ... s that is stable at its highest natural frequency and gives Newmark 6 steps per period at "
        "the top of its band (`default_step_s`): 1/64000 s for the beam rail on point pads (its 19 kHz "
        "pad-attachment modes), 1/30000 s for the refined model. Explicit RK4 (`--integrator rk4`) holds the "
        "target with BDF2 at h = 1e-5 s; its own error on the stiff rail modes' accelerations caps it at about "
        "1.25e-5 s even with BDF4.",
        "",
    ]
    if "fraction_in_band" in x:
        low, high = x["welch_band"]
        lines += [
            f"Random (linear, Berg off, Hertz linearised): a history under the German spectrum "
            "(`--random-duration`, default 10 s simulated), Welch PSDs (Hann, 50 % overlap) against the "
            f"pseudo-excitation PSDs; the 95 % band of the Welch estimate is {low:.2f}-{high:.2f} x the PSD. "
            f"Fraction of the bins from 5 Hz to 3 kHz inside it: **{x['fraction_in_band']:.3f}** "
            "(0.95 expected for a perfect model).",
            "",
            "Nonlinear (Berg friction and nonlinear Hertz on in the time domain; the frequency solver "
            "equivalent-linearised): Welch / frequency-solver PSD ratio per octave band, dB:",
            "",
            "| octave centre (Hz) | " + " | ".join(CROSSCHECK_NAMES.values()) + " |",
            "|---" * (len(CROSSCHECK_NAMES) + 1) + "|",
        ]
        rows = x["nonlinear_octave_band_ratio_db"]
        lines += [f"| {row['centre_hz']:g} | " + " | ".join(f"{row[name]:+.2f}" for name in CROSSCHECK_NAMES) + " |"
                  for row in rows]
        worst = {name: max(rows, key=lambda row: abs(row[name])) for name in CROSSCHECK_NAMES}
        lines += [
            "",
            "Largest band deviation per output: " + "; ".join(
                f"{label} {worst[name][name]:+.1f} dB at {worst[name]['centre_hz']:g} Hz"
                for name, label in CROSSCHECK_NAMES.items()) + ". "
            "The equivalent linearisation replaces each Berg element by its secant stiffness and loop damping at "
            "the rms amplitude; in the time domain the element is stiff (F_max / x2) after every reversal, so a "
            "small fast motion riding on the large slow stroke passes through it with more force. Where an "
            "output lies behind a friction element alone (the bogie behind the primary suspension) the "
            "linearised solution underestimates its high-frequency response; the outputs at the contact, "
            "dominated by the Hertz spring and the rail, stay close to it.",
        ]
        lines += ["", f"![random PSDs]({folder}/psd_random.png)", f"![nonlinear PSDs]({folder}/psd_nonlinear.png)",
                  ""]
    lines += ["FRFs: " + ", ".join(f"[{label}]({folder}/frf_{name}.png)" for name, label in CROSSCHECK_NAMES.items()),
              ""]
    return lines


# ------------------------------------------------------------------------------------------------- main

def write_outputs(variants, out, report, quick=False, started=None):
    """Comparisons, figures, JSON summary and Markdown report from the solved `VARIANTS` ({name: Variant});
    returns the summary (also ``<out>/paper_comparison.json``)."""
    started = time.perf_counter() if started is None else started
    out = Path(out)
    comparisons = all_comparisons(variants)
    figures = {"fig7": out / "fig7_rail_models.png", "fig9": out / "fig9_points_wheelset_support.png",
               "levels": out / "level_differences.png"}
    plot_rail_models(variants, figures["fig7"])
    plot_points_wheelset_support(variants, comparisons["wheelset"]["values"]["extra_peaks_hz"], figures["fig9"])
    plot_level_differences(variants, figures["levels"])
    refined = variants["refined"]
    freq = refined.freq_hz
    summary = {
        "scenario": SCENARIO, "quick": quick, "channel": CHANNEL,
        "grid": {"f_min_hz": float(freq[0]), "f_max_hz": float(freq[-1]), "step_hz": float(freq[1] - freq[0])},
        "excited_max_hz": refined.excited_max_hz, "comb_period_hz": refined.comb_period_hz,
        "variants": {name: {**v.options, "n_rail_modes": v.n_rail_modes, "build_s": v.build_s,
                            "solve_s": v.result.wall_time_s} for name, v in variants.items()},
        "comparisons": comparisons, "paper": PAPER, "report": str(report), "figures": figures,
        "wall_time_s": time.perf_counter() - started,
    }
    write_report_sections(report, report_markdown(summary, Path(report).resolve().parent))   # others' sections stay
    write_json(out / "paper_comparison.json", summary)
    return summary


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_STEP_HZ:g} Hz steps instead of the scenario's")
    parser.add_argument("--json", type=Path, help="also write the summary here")
    parser.add_argument("--out", type=Path, default=HERE / "output" / "paper")
    parser.add_argument("--report", type=Path, help="Markdown report (default validation/REPORT.md; "
                                                    "<out>/REPORT_quick.md with --quick)")
    parser.add_argument("--cache-dir", type=Path, help="modal basis cache directory")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    report = args.report or (args.out / "REPORT_quick.md" if args.quick else HERE / "REPORT.md")
    scenario = load_scenario(SCENARIO)
    low, high = scenario.frequency_band_hz
    step = QUICK_STEP_HZ if args.quick else scenario.frequency_step_hz
    freq = np.arange(low, high + 0.5 * step, step)
    variants = solve_variants(freq, cache_dir=args.cache_dir, echo=lambda line: print(line, flush=True))
    summary = write_outputs(variants, args.out, report, args.quick, started)
    if args.json:
        write_json(args.json, summary)
    for key, comparison in summary["comparisons"].items():
        print(f"\n{key}\n" + markdown_table(comparison["rows"]))
    print(f"\nwall time {summary['wall_time_s']:.0f} s; report {report}")


if __name__ == "__main__":
    main()
