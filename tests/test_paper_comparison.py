"""validation/paper_comparison.py on a tiny configuration: its measures against closed forms, the tables'
structure, the report, and one physics fact per comparison.

Models (tmp cache): the solid rail with modes to 3 kHz on a 16 mm section (surface and point pads), the
beam rail on point pads with modes to 5 kHz (elastic and rigid wheelsets), wheelset modes to 3 kHz,
600 lines 2-2997 Hz (5 Hz apart: ~7 lines per comb period of the four delayed wheel inputs).
The beam rail on surface pads is left out: its basis converges slowly (modes to 2.5 kHz put the
first wheel-rail force peak ~6 % off the 10 kHz basis) and is slow to solve with 5 kHz modes.
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from cvts_mbs.errors import InputError

_SCRIPT = Path(__file__).resolve().parents[1] / "validation" / "paper_comparison.py"
_spec = importlib.util.spec_from_file_location("paper_comparison", _SCRIPT)
paper = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(paper)

FREQ_HZ = np.arange(2.0, 3000.0, 5.0)
SOLID, BEAM = {**paper.REFINED}, {**paper.REFINED, "rail_model": "beam", "support": "point"}
TINY_VARIANTS = {"solid_surface": SOLID, "solid_point": {**SOLID, "support": "point"}, "beam_point": BEAM,
                 "beam_point_rigid": {**BEAM, "wheelset_model": "rigid"}}
ROW_KEYS = {"quantity", "paper", "cvts-mbs", "note"}


TINY = {"track.rail_modes_f_max_hz": 3000.0, "track.rail_section_size_m": 0.016, "track.beam_rail_modes_f_max_hz": 5000.0,
        "wheelset_modes_f_max_hz": 3000.0}


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    return paper.solve_variants(FREQ_HZ, TINY_VARIANTS, cache_dir=cache, overrides=TINY)


def check_table(comparison):
    rows = comparison["rows"]
    assert rows and all(set(row) == ROW_KEYS for row in rows)
    assert all(row["quantity"] and row["paper"] and row["cvts-mbs"] for row in rows)
    lines = paper.markdown_table(rows).splitlines()
    assert len(lines) == len(rows) + 2
    assert all(line.count("|") == 5 for line in lines)     # no stray "|" in a cell: 4 columns each


def test_psd_peak_finds_the_resonance_of_an_oscillator():
    # |H|^2 of a damped oscillator peaks at f0 sqrt(1 - 2 zeta^2) (closed form); on 1 Hz lines the highest
    # line lies within half a line of it
    f0, zeta = 64.3, 0.1
    freq = np.arange(1.0, 200.0, 1.0)
    psd = 1.0 / ((f0**2 - freq**2) ** 2 + (2 * zeta * f0 * freq) ** 2)
    f_peak, value = paper.psd_peak(freq, psd, 40.0, 90.0)
    assert abs(f_peak - f0 * np.sqrt(1 - 2 * zeta**2)) <= 0.5
    assert value == psd.max()
    # a window without a local maximum returns its largest line; an empty window is bad input
    assert paper.psd_peak(freq, psd, 100.0, 150.0) == (100.0, psd[99])
    with pytest.raises(InputError, match="low_hz, high_hz"):
        paper.psd_peak(freq, psd, 10.2, 10.8)


def test_peak_and_level_differences_are_relative_to_the_reference():
    freq = np.arange(1.0, 11.0)
    reference = np.array([1, 2, 4, 2, 1, 1, 1, 1, 1, 0.0])
    other = 1.21 * reference
    d = paper.peak_difference(freq, reference, other, 1.0, 8.0)
    assert d["psd_percent"] == pytest.approx(21.0) and d["amplitude_percent"] == pytest.approx(10.0)
    level = paper.level_difference_db(reference, other)
    np.testing.assert_allclose(level[:-1], 10 * np.log10(1.21))
    assert np.isnan(level[-1])                                  # no input there: no level difference


def test_pad_rotation_ratio_is_k_l2_over_12_against_ei_over_d():
    # independent evaluation of Table 1's Zener law at 1 kHz and the CHN60 / track data
    k = abs((1.96e7 + 5.2e6 * (2j * np.pi * 1000.0) ** 0.3) / (1 + 5.6e-3 * (2j * np.pi * 1000.0) ** 0.3))
    expected = k * 0.15**2 / 12 / (205.9e9 * 3.217e-5 / 0.63)
    assert paper.pad_rotation_ratio() == pytest.approx(expected, rel=1e-9)


def test_solid_and_beam_rail_agree_at_the_first_dominant_frequency(variants):
    comparison = paper.rail_comparison(variants["solid_point"], variants["beam_point"])
    check_table(comparison)
    first = comparison["values"]["first"]
    # near 64 Hz the bending wavelength (~5 m) dwarfs the rail height: Timoshenko beam and 3D elasticity
    # differ by O((h / lambda)^2) < 0.1 %; the rest is the two bases' truncation (the paper: 0.8 %, our full
    # model: < 1.5 %)
    assert 55.0 < first["f_reference_hz"] < 75.0
    assert abs(first["psd_percent"]) < 2.0


def test_the_elastic_wheelset_adds_its_in_phase_modes(variants):
    elastic, rigid = variants["beam_point"], variants["beam_point_rigid"]
    comparison = paper.wheelset_comparison(elastic, rigid)
    check_table(comparison)
    values = comparison["values"]
    modes = np.array(values["symmetric_modes_hz"])
    modes = modes[modes < paper.EXTRA_PEAK_BAND_HZ[1]]
    extra = np.array(values["extra_peaks_hz"])
    assert extra.size >= 2
    # each extra peak is a free-free mode with the wheels in phase (the same profile on both rails excites
    # only those): within half a comb period (which comb tooth is highest) plus 2 % (the contact shifts the mode)
    tolerance = elastic.comb_period_hz / 2 + 0.02 * extra
    assert np.all(np.min(np.abs(extra[:, None] - modes[None, :]), axis=1) <= tolerance)
    # and the two lowest such modes (454, 623 Hz) are found
    lowest = modes[:2]
    gap = np.min(np.abs(lowest[:, None] - extra[None, :]), axis=1)
    assert np.all(gap <= elastic.comb_period_hz / 2 + 0.02 * lowest)


def test_surface_and_point_support_agree_below_100_hz(variants):
    surface, point = variants["solid_surface"], variants["solid_point"]
    comparison = paper.support_comparison(surface, point, paper.pad_rotation_ratio())
    check_table(comparison)
    below = FREQ_HZ <= 100.0
    # spreading a pad over its length adds the rotational restraint k_pad L^2 / 12, < 1 % of the rail's
    # bending stiffness per bay EI / d below 100 Hz: the track and what it carries change by less than that.
    # (Not the bogie: at the nulls of its comb, where the two wheelsets cancel, a relative difference is large.)
    for name in ("rail_acc", "wheel_rail_force", "wheelset_acc"):
        level = paper.level_difference_db(surface.psd(name), point.psd(name))[below]
        assert np.nanmax(np.abs(level)) < 10 * np.log10(1.01), name


def test_the_rail_section_moves_as_a_whole_at_low_frequency_and_deforms_above_1_khz(variants):
    refined = variants["solid_surface"]
    comparison = paper.section_comparison(refined)
    check_table(comparison)
    psd = {k: refined.psd(f"rail_{name}_acc") for name, k in paper.POINT_NUMBERS.items()}
    pairs = [(a, b) for a in psd for b in psd if a < b]

    def largest(low, high):
        band = (FREQ_HZ >= low) & (FREQ_HZ <= high)
        return max(np.nanmax(np.abs(paper.level_difference_db(psd[a], psd[b])[band])) for a, b in pairs)

    # below 100 Hz the points differ only by the section's local compliance under the wheel (~2e-10 m/N,
    # validation/rail_modes.py) against the track's (~7e-9 m/N): ~3 % in amplitude, ~0.27 dB in PSD
    assert largest(FREQ_HZ[0], 100.0) < 0.5
    # above 1 kHz the section deforms (foot flange, head): some pair differs by more than 3 dB
    assert largest(1000.0, 3000.0) > 3.0
    assert comparison["values"]["largest_pair_below_100_hz"]["max_abs_db"] == pytest.approx(largest(FREQ_HZ[0], 100.0))


def test_the_report_has_a_table_per_comparison_and_its_figures(variants, tmp_path):
    mapped = {"refined": variants["solid_surface"], "beam_rail": variants["beam_point"],
              "rigid_wheelset": variants["beam_point_rigid"], "point_support": variants["solid_point"]}
    report = tmp_path / "REPORT.md"
    summary = paper.write_outputs(mapped, tmp_path / "out", report, quick=True)
    text = report.read_text()
    assert text.count("| quantity | paper | cvts-mbs | note |") == 4
    for heading in ("## 1. Solid vs beam rail", "## 2. Elastic vs rigid wheelset", "## 3. Surface vs point",
                    "## 4. Rail cross-section points", "## Why our numbers differ"):
        assert heading in text
    for path in summary["figures"].values():
        assert Path(path).stat().st_size > 10_000
        assert str(Path(path).relative_to(tmp_path)) in text            # linked relative to the report
    assert (tmp_path / "out" / "paper_comparison.json").exists()


def test_the_crosscheck_section_tabulates_the_summary_and_names_the_outputs_meeting_the_target(tmp_path):
    assert "Not run yet" in "\n".join(paper.crosscheck_section(tmp_path / "missing.json", tmp_path))
    names = list(paper.CROSSCHECK_NAMES)
    good, bad = {"magnitude": 0.01, "phase_deg": 1.0}, {"magnitude": 0.05, "phase_deg": 1.0}
    errors = {name: (good if name == names[0] else bad) for name in names}
    runs = [{"integrator": "rk4", "scheme": "bdf2", "step_s": 1e-5,
             "errors_vs_frequency_solver": {name: good for name in names},
             "errors_vs_discrete_frequency_solver": {name: good for name in names}},
            {"integrator": "generalized-alpha", "scheme": "gl", "step_s": 1e-5,
             "errors_vs_frequency_solver": errors, "errors_vs_discrete_frequency_solver": errors}]
    summary = {"rail": "beam", "support": "point", "step_s": 1e-5,
               "frf": {"lines": 400, "target": [0.02, 2.0], "runs": runs,
                       "fd_scheme_alone": {"gl": errors, "bdf2": {name: good for name in names},
                                           "bdf4": {name: good for name in names}}},
               "fraction_in_band": 0.97, "welch_band": [0.43, 1.8],
               "nonlinear_octave_band_ratio_db": [{"centre_hz": 8.0, **{name: 0.5 for name in names}}]}
    path = tmp_path / "crosscheck.json"
    path.write_text(json.dumps(summary))
    text = "\n".join(paper.crosscheck_section(path, tmp_path))
    first = paper.CROSSCHECK_NAMES[names[0]]
    # only the outputs below both limits are named, per run
    assert ("met by: rk4, BDF2, h = 1e-05 s: " + ", ".join(paper.CROSSCHECK_NAMES.values())
            + f"; generalized-alpha, GL, h = 1e-05 s: {first}.") in text
    assert "| rk4, BDF2, h = 1e-05 s | generalized-alpha, GL, h = 1e-05 s |" in text
    assert f"| {first} | 1 % / 1 deg | 1 % / 1 deg |" in text
    assert "leaves up to 5 % (bogie acceleration) and 1 deg at h = 1e-05 s" in text
    assert "**0.970**" in text and "| 8 | +0.50 |" in text
