"""validation/paper_findings.py: the findings table from the sections' stored outputs and a small fake solve, its
rule for "reproduces", and the rail-basis cache probe (builds no rail)."""

import importlib.util
import sys
from pathlib import Path

_VALIDATION = Path(__file__).resolve().parents[1] / "validation"
sys.path.insert(0, str(_VALIDATION))          # paper_findings imports paper_comparison beside it
_spec = importlib.util.spec_from_file_location("paper_findings", _VALIDATION / "paper_findings.py")
findings = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(findings)


def _peak(percent, f_hz):
    return {"psd_percent": percent, "f_reference_hz": f_hz, "f_other_hz": f_hz}


def _wheelset(bogie_percent, extra_hz, modes_hz, shares):
    return {"bogie_first": _peak(bogie_percent, 64.0), "extra_peaks_hz": extra_hz, "symmetric_modes_hz": modes_hz,
            "in_phase_modes_hz": modes_hz, "in_phase_modes_participation": shares, "first_dominant_hz": 65.0}


def fake_values():
    """The sections' stored values and a fake solve: Zhai's wheelset far off, the paper's wheelset on the paper."""
    values = findings.section_values()
    values["solved"] = {
        "zhai": {"wheelset": _wheelset(-2.0, [463.0, 630.0], [454.0, 623.0], [0.4, 0.7]),
                 "ratio_at_paper_peaks_db": [0.0, 6.0, 5.0]},
        "paper": {"wheelset": _wheelset(11.5, [118.0, 880.0, 2170.0], [118.4, 879.0, 2166.0], [0.1, 0.6, 0.4]),
                  "ratio_at_paper_peaks_db": [7.0, 18.0, 8.0],
                  "rail": {"second": _peak(-2.5, 720.0), "rail_per_force_db": {"second": 0.5}},
                  "support": {"near_1k": _peak(50.0, 1000.0), "near_2650": _peak(10.0, 2650.0)}}}
    values["fe3d_cache"] = {"file": "x.h5", "cached": False}
    return values


def test_the_table_has_the_five_findings_and_the_rule_picks_the_choices_that_reproduce():
    rows = findings.findings_rows(fake_values())
    assert [r["paper"] for r in rows] == ["> 41 %", "> 44 %", "11 %", "118.4, 879.4, 2166.4 Hz", "≈ 3 %"]
    flags = [{label: ok for label, _, ok in r["choices"]} for r in rows]
    # support near 1 kHz: §3's +0.7 % does not, the fake +50 % does; the undivided pad law only at the finest mesh
    assert flags[0]["waveguide rail, Zhai's wheelset (§3)"] is False
    assert flags[0]["waveguide rail, the paper's wheelset"] is True
    assert flags[0]["whole pad k on each face node (Eq. 31-32 without / N_face), against point"] == "finest mesh only"
    assert flags[1]["waveguide rail, the paper's wheelset"] is False
    # 11.5 % is within 3 points of 11 %, -2 % is not; all three peaks within 2 %, Zhai's none
    assert list(flags[2].values()) == [False, True]
    assert rows[2]["verdict"].startswith("the paper's wheelset")
    assert list(flags[3].values()) == [False, True]
    assert flags[4]["same, the paper's wheelset"] is True
    assert flags[4]["waveguide solid vs beam, Zhai's wheelset (§1)"] is False
    assert "+0.7 % at 983 Hz" in rows[0]["choices"][0][1]                 # read from section 3's output
    lines = findings.markdown_rows(rows).splitlines()
    assert len(lines) == len(rows) + 2 and all(line.count("|") == 5 for line in lines)   # 4 columns, no stray "|"


def test_reproduces_by_kind():
    assert findings.reproduces(41.0, -41.0, "at_least") and not findings.reproduces(41.0, 40.9, "at_least")
    assert findings.reproduces(11.0, -8.0, "about") and not findings.reproduces(11.0, 7.9, "about")
    assert findings.reproduces(118.4, 120.7, "frequency") and not findings.reproduces(118.4, 121.0, "frequency")
    assert not findings.reproduces(3.0, float("nan"), "about")


def test_the_cache_probe_names_the_rail_basis_without_building_it(tmp_path):
    path, cached = findings.rail_cache_entry(cache_dir=tmp_path, rail_model="fe3d")
    assert path.parent == tmp_path and path.suffix == ".h5" and not cached
    assert not path.exists()
    again, _ = findings.rail_cache_entry(cache_dir=tmp_path, rail_model="fe3d")
    other, _ = findings.rail_cache_entry(cache_dir=tmp_path, rail_model="solid")
    assert again == path and other != path
