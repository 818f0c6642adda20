"""The wheelset fitted to Yang et al. 2023 (``wheelset_yang2023.toml``): its first free-free bending frequency,
and ``cvts-mbs modes wheelset --model-file``."""

import json

import numpy as np
import pytest

from cvts_mbs import cli
from cvts_mbs.config import MODELS_DIR
from cvts_mbs.modal.wheelset import load_wheelset, wheelset_basis

MODEL_FILE = MODELS_DIR / "vehicles" / "wheelset_yang2023.toml"
#: The paper's lowest extra wheelset peak (§3.2.2), Hz, and the issue's tolerance on the first bending mode.
PAPER_FIRST_HZ, TOLERANCE = 118.4, 0.02


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CVTS_MBS_CACHE", str(tmp_path / "cache"))


def test_first_free_free_bending_within_2_percent_of_the_paper():
    basis = wheelset_basis(MODEL_FILE, n_modes=3)
    assert basis.mode_classes == ["rigid_body", "rigid_body", "vertical_bending"]
    assert basis.frequencies_hz[2] == pytest.approx(PAPER_FIRST_HZ, rel=TOLERANCE)
    # the first bending mode is symmetric: both wheels move alike
    wheels = basis.shapes_at("wheels", "z")[:, 2]
    assert wheels[0] == pytest.approx(wheels[1], rel=1e-6)


def test_fitted_file_keeps_zhais_total_mass_and_stays_inside_its_ranges():
    wheelset = load_wheelset(MODEL_FILE)
    assert wheelset.total_mass_kg == pytest.approx(1400.0, rel=1e-3)
    assert 300.0 <= wheelset.wheel_mass_kg <= 450.0
    assert 0.16 <= wheelset.diameters_m[2] <= 0.21 and 0.12 <= wheelset.diameters_m[0] <= 0.15


def test_model_file_flag_writes_frequencies(tmp_path):
    summary_path = tmp_path / "summary.json"
    status = cli.main(["modes", "wheelset", "--elastic", "--model-file", str(MODEL_FILE), "--n-modes", "4",
                       "--json", str(summary_path)])
    assert status == 0
    summary = json.loads(summary_path.read_text())
    frequencies = np.array(summary["frequencies_hz"])
    expected = wheelset_basis(MODEL_FILE, n_modes=4).frequencies_hz
    np.testing.assert_allclose(frequencies, expected, rtol=1e-10)
    assert summary["inputs"]["vehicle"] == str(MODEL_FILE) and summary["out"] is None


def test_model_file_and_vehicle_are_exclusive(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:   # a usage error: argparse exits
        cli.main(["modes", "wheelset", "--elastic", "--model-file", str(MODEL_FILE), "--vehicle",
                  "wheelset_highspeed", "--n-modes", "3", "--json", str(tmp_path / "s.json")])
    error = capsys.readouterr().err
    assert exit_info.value.code == 2 and error.count("\n") == 1
    assert "argument --vehicle: not allowed with argument --model-file" in error


@pytest.mark.parametrize("name, message", [("missing.toml", "--model-file: not found: "),
                                           ("wheelset.txt", "--model-file: must be a .toml file, got ")])
def test_bad_model_file_exits_2_with_one_line(tmp_path, capsys, name, message):
    path = tmp_path / name
    if name.endswith(".txt"):
        path.write_text(MODEL_FILE.read_text())
    summary_path = tmp_path / "summary.json"
    status = cli.main(["modes", "wheelset", "--elastic", "--model-file", str(path), "--n-modes", "3",
                       "--json", str(summary_path)])
    error = capsys.readouterr().err
    assert status == 2 and error.count("\n") == 1 and f"{message}{path}" in error and "Traceback" not in error
    assert not summary_path.exists()
