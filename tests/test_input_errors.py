"""Bad input found by new users: each gives one line naming the field or flag and the rule, exit status 2 and
no traceback, before any long work; nothing computed or existing is lost. Also: modal bases follow edits of
the model files they are built from, and an installed (non-editable) package finds its model files."""

import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import types
from pathlib import Path

import numpy as np
import pytest

from cvts_mbs.cli import main
from cvts_mbs.config import MODELS_DIR, read_toml
from cvts_mbs.elements.rubber import load_rubber_element
from cvts_mbs.errors import InputError
from cvts_mbs.model import load_scenario, rail_basis, wheelset_basis_for
from cvts_mbs.sdof import simulate_sdof

SCENARIO = MODELS_DIR / "scenarios" / "refined_300kmh.toml"


def cli(capsys, *argv):
    """Run ``cvts-mbs argv`` in-process; return (exit status, stderr) after checking the one-line rule."""
    try:
        code = main(list(map(str, argv)))
    except SystemExit as exc:     # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    if code == 2:
        assert err.count("\n") == 1 and err.endswith("\n"), err
        assert "Traceback" not in err
    return code, err


def subprocess_cli(*argv, cwd=None):
    """``cvts-mbs argv`` as a separate process (the console entry point's module)."""
    return subprocess.run([sys.executable, "-m", "cvts_mbs.cli", *map(str, argv)], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


@pytest.fixture
def no_model_building(monkeypatch):
    """Building a model (the long part of every solver command) fails the test: the checks must come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("a model was built before the input was checked")

    # simulation's own reference first: importing it with model.build_model patched would bind the refusal for good
    monkeypatch.setattr("cvts_mbs.simulation.build_model", refuse)
    monkeypatch.setattr("cvts_mbs.model.build_model", refuse)


def variant(folder, old, new, name="refined.toml", source=SCENARIO):
    text = source.read_text()
    assert old in text
    path = folder / name
    path.write_text(text.replace(old, new, 1))
    return path


# --- 2. unknown keys in the scenario's tables, with the closest known key ----------------------------------------

@pytest.mark.parametrize("old, new, message", [
    ('rail_model = "solid"', 'rail_modle = "beam"', "options.rail_modle: unknown key (did you mean rail_model?)"),
    ("speed_km_h = 300.0", "speed_kmh = 300.0", "running.speed_kmh: unknown key (did you mean speed_km_h?)"),
    ('tread = "conical"', 'treat = "conical"', "contact.treat: unknown key (did you mean tread?)"),
    ("wavelength_max_m = 200.0", "wavelength_max = 200.0",
     "irregularity.wavelength_max: unknown key (did you mean wavelength_max_m?)"),
    ("step_hz = 1.0", "step_hz = 1.0\nf_mx_hz = 4000.0", "frequency.f_mx_hz: unknown key (did you mean f_max_hz?)"),
    ('vehicle = "highspeed_passenger"', 'vehicel = "highspeed_passenger"', "vehicel: unknown key (did you mean vehicle?)"),
    ('support = "surface"', 'support = "surface"\ncolour = "red"', "options.colour: unknown key (known: rail_model, "
                                                                  "support, wheelset_model, wheelset_modes_f_max_hz)"),
])
def test_unknown_scenario_keys_are_named_with_the_closest_known_one(tmp_path, old, new, message):
    path = variant(tmp_path, old, new)
    with pytest.raises(InputError) as error:
        load_scenario(path)
    assert str(error.value) == f"refined.toml: {message}"


def test_a_scenario_table_that_is_not_a_table_is_named(tmp_path):
    text = SCENARIO.read_text().replace("[running]\nspeed_km_h = 300.0", "")
    path = tmp_path / "refined.toml"
    path.write_text("running = 300.0\n" + text)
    with pytest.raises(InputError) as error:
        load_scenario(path)
    assert str(error.value) == "refined.toml: running: must be a table ([running]), got 300.0"


def test_unknown_scenario_key_through_the_command_line(tmp_path, capsys, no_model_building):
    path = variant(tmp_path, 'rail_model = "solid"', 'rail_modle = "beam"')
    code, err = cli(capsys, "frequency", path)
    assert code == 2
    assert err == "cvts-mbs: error: refined.toml: options.rail_modle: unknown key (did you mean rail_model?)\n"


@pytest.mark.parametrize("path", sorted((MODELS_DIR / "scenarios").glob("*.toml")), ids=lambda p: p.stem)
def test_the_shipped_scenarios_pass_the_key_checks(path):
    assert load_scenario(path).name == path.stem


# --- 3. a binary file as a model file ---------------------------------------------------------------------------

def test_a_binary_scenario_is_one_line_naming_the_file(tmp_path, capsys):
    blob = tmp_path / "results.h5"
    blob.write_bytes(b"\x89HDF\r\n\x1a\n\x00\x00\xff\xfe\x80" * 10)
    with pytest.raises(InputError, match=re.escape(f"{blob}: not a TOML text file: invalid UTF-8 at byte")):
        read_toml(blob)
    process = subprocess_cli("frequency", blob)
    assert process.returncode == 2 and "Traceback" not in process.stderr
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1 and str(blob) in lines[0] and "not a TOML text file" in lines[0]


def test_a_folder_as_model_file_is_one_line(tmp_path):
    with pytest.raises(InputError, match=re.escape(f"{tmp_path}: cannot read")):
        read_toml(tmp_path)


# --- 4. sdof flags ------------------------------------------------------------------------------------------------

def test_sdof_dt_too_large_for_the_period_is_one_line_before_the_run():
    """The report: --dt 1 at 10 Hz left no sample in the analysed window (ZeroDivisionError). More than 2 steps
    per period are needed (at exactly 2 the identified loss factor is 0)."""
    process = subprocess_cli("sdof", "--dt", "1")
    assert process.returncode == 2 and "Traceback" not in process.stderr
    assert process.stderr == ("cvts-mbs: error: --dt: must be < 0.05 s, half the period at 10 Hz (more than 2 steps "
                              "per period resolve the loop's first harmonic), got 1\n")
    assert "sdof:" not in process.stdout + process.stderr         # no progress bar: the run did not start


@pytest.mark.parametrize("args, message", [
    (["--dt", "0.05"], "--dt: must be < 0.05 s, half the period at 10 Hz"),
    (["--dt", "0"], "--dt: must be > 0"),
    (["--dt", "inf"], "--dt: must be finite"),
    (["--sweep", "--dt", "1e-3"], "--dt: must be < 0.0005 s, half the period at 1000 Hz"),
    (["--steps-per-period", "2"], "--steps-per-period: must be a whole number >= 3"),
    (["--periods", "5"], "--periods: must be a whole number >= 6 (the last 5 are analysed), got 5"),
    (["--amplitude", "0"], "--amplitude: must be > 0"),
    (["--frequency", "nan"], "--frequency: must be finite"),
    (["--sweep", "--frequency", "50"], "--frequency: not used with --sweep"),
])
def test_sdof_bad_flags_are_one_line(capsys, tmp_path, args, message):
    code, err = cli(capsys, "sdof", *args, "--json", tmp_path / "s.json")
    assert code == 2 and message in err
    assert not (tmp_path / "s.json").exists()


def test_sdof_rule_keeps_coarse_valid_steps_and_the_library_names_dt(capsys, tmp_path):
    code, _ = cli(capsys, "sdof", "--dt", "0.02", "--periods", "6", "--json", tmp_path / "s.json")   # 5 per period
    assert code == 0 and json.loads((tmp_path / "s.json").read_text())["steps"] == 30
    element, _ = load_rubber_element("railpad_vossloh300")
    with pytest.raises(InputError, match=r"^dt: must be < 0.05 s"):
        simulate_sdof(element, 500.0, 1e4, 10.0, dt=1.0)
    with pytest.raises(InputError, match=r"^n_periods: must be a whole number >= 6"):
        simulate_sdof(element, 500.0, 1e4, 10.0, n_periods=5)


# --- 5. output paths, checked before the work -------------------------------------------------------------------

@pytest.fixture
def places(tmp_path):
    """An existing folder, an existing file (with content that must survive) and a path below that file."""
    folder = tmp_path / "existing_folder"
    folder.mkdir()
    (folder / "keep.txt").write_text("keep")
    file = tmp_path / "existing_file"
    file.write_text("results of an earlier run")
    return types.SimpleNamespace(folder=folder, file=file, below_file=file / "x" / "out.h5", tmp=tmp_path)


@pytest.mark.parametrize("command", ["simulate", "frequency"])
@pytest.mark.parametrize("flag, kind, rule", [
    ("--out", "folder", "is a folder; give a file path"),
    ("--json", "folder", "is a folder; give a file path"),
    ("--plot", "file", "is a file; give a folder"),
    ("--out", "below_file", "is a file, not a folder"),
])
def test_solver_outputs_are_checked_before_the_model_is_built(capsys, places, no_model_building, command, flag,
                                                              kind, rule):
    outputs = {"--out": places.tmp / "r.h5", "--json": places.tmp / "r.json", "--plot": places.tmp / "plots"}
    outputs[flag] = getattr(places, kind)
    duration = ["--duration", "0.01"] if command == "simulate" else []
    code, err = cli(capsys, command, "refined_300kmh", *duration, *[x for item in outputs.items() for x in item])
    assert code == 2 and err.startswith(f"cvts-mbs: error: {flag}: ") and rule in err
    assert places.file.read_text() == "results of an earlier run" and (places.folder / "keep.txt").exists()
    assert not (places.tmp / "r.h5").exists() and not (places.tmp / "plots").exists()


def test_the_same_file_for_two_outputs_is_refused(capsys, tmp_path, no_model_building):
    code, err = cli(capsys, "simulate", "refined_300kmh", "--duration", "0.01", "--out", tmp_path / "r.h5",
                    "--json", tmp_path / "r.h5")
    assert code == 2 and "--json: " in err and "is also the output of --out" in err


def test_run_out_naming_an_existing_file_is_refused_and_the_file_kept(capsys, places, no_model_building):
    code, err = cli(capsys, "run", "--out", places.file)
    assert code == 2 and err == f"cvts-mbs: error: --out: {places.file} is a file; give a folder\n"
    assert places.file.read_text() == "results of an earlier run"


def test_run_out_holding_a_folder_where_a_result_file_goes_is_refused(capsys, places, no_model_building):
    (places.folder / "time.h5").mkdir()
    code, err = cli(capsys, "run", "--out", places.folder)
    assert code == 2 and f"--out: {places.folder / 'time.h5'} is a folder" in err


def test_modes_and_sdof_outputs_use_the_same_check(capsys, places, monkeypatch):
    monkeypatch.setenv("CVTS_MBS_CACHE", str(places.tmp / "cache"))
    code, err = cli(capsys, "modes", "rail", "--model", "beam", "--n-modes", "3", "--out", places.folder,
                    "--json", places.tmp / "s.json")
    assert code == 2 and f"--out: {places.folder} is a folder" in err
    assert not (places.tmp / "cache").exists()                    # nothing computed
    code, err = cli(capsys, "sdof", "--plot", places.below_file)
    assert code == 2 and "--plot: cannot create" in err and "is a file, not a folder" in err


# --- 1. cached modal bases follow the model files they are built from ------------------------------------------

def small_scenario(folder):
    """refined_300kmh with copies of the rail, vehicle and wheelset files, the beam rail on 16 point pads and
    modes to 1.5 kHz (a basis in well under a second)."""
    shutil.copy(MODELS_DIR / "rails" / "chn60.toml", folder / "rail.toml")
    shutil.copy(MODELS_DIR / "vehicles" / "wheelset_highspeed.toml", folder / "wheelset.toml")
    variant(folder, 'wheelset = "wheelset_highspeed"', f'wheelset = "{folder / "wheelset.toml"}"', "vehicle.toml",
            MODELS_DIR / "vehicles" / "highspeed_passenger.toml")
    text = SCENARIO.read_text()
    for old, new in [('rail = "chn60"', f'rail = "{folder / "rail.toml"}"'),
                     ('vehicle = "highspeed_passenger"', f'vehicle = "{folder / "vehicle.toml"}"'),
                     ('rail_model = "solid"', 'rail_model = "beam"'), ('support = "surface"', 'support = "point"')]:
        text = text.replace(old, new)
    (folder / "small.toml").write_text(text)
    return load_small(folder)


def load_small(folder):
    """The scenario that `small_scenario` wrote into ``folder``, read again (a loaded scenario is a snapshot of its
    files: an edit shows in the next load)."""
    scenario = load_scenario(folder / "small.toml")
    track = dataclasses.replace(scenario.track, n_pads=16, beam_rail_modes_f_max_hz=1500.0)
    return dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=1500.0)


def edit(path, key, factor):
    text = path.read_text()
    match = re.search(rf"^{key} = ([0-9.e+]+)", text, flags=re.M)
    path.write_text(text.replace(match.group(0), f"{key} = {float(match.group(1)) * factor!r}"))


def test_an_edited_model_file_rebuilds_the_cached_basis(tmp_path):
    cache = tmp_path / "cache"
    scenario = small_scenario(tmp_path)
    rail = rail_basis(scenario, cache)
    wheelset = wheelset_basis_for(scenario, cache)
    assert len(list(cache.glob("*.h5"))) == 2
    # unchanged files: the cache is reused
    np.testing.assert_array_equal(rail_basis(scenario, cache).frequencies_hz, rail.frequencies_hz)
    np.testing.assert_array_equal(wheelset_basis_for(scenario, cache).frequencies_hz, wheelset.frequencies_hz)
    assert len(list(cache.glob("*.h5"))) == 2
    # a stiffer rail (E x 1.21): bending frequencies up by ~ sqrt(1.21) = 1.1 (less where shear counts)
    edit(tmp_path / "rail.toml", "youngs_modulus_Pa", 1.21)
    stiffer = rail_basis(load_small(tmp_path), cache)
    assert len(list(cache.glob("*.h5"))) == 3
    ratio = stiffer.frequencies_hz[0] / rail.frequencies_hz[0]
    assert 1.05 < ratio < 1.11
    # a lighter rail (density and mass per length x 0.81): frequencies up again
    edit(tmp_path / "rail.toml", "density_kg_m3", 0.81)
    edit(tmp_path / "rail.toml", "mass_per_length_kg_m", 0.81)
    lighter = rail_basis(load_small(tmp_path), cache)
    assert lighter.frequencies_hz[0] > 1.05 * stiffer.frequencies_hz[0]
    # the wheelset file: a stiffer axle raises the first elastic mode
    edit(tmp_path / "wheelset.toml", "youngs_modulus_Pa", 1.21)
    elastic = np.flatnonzero(np.array(wheelset.mode_classes) != "rigid_body")[0]
    stiffer_axle = wheelset_basis_for(load_small(tmp_path), cache)
    assert stiffer_axle.frequencies_hz[elastic] > 1.03 * wheelset.frequencies_hz[elastic]
    assert len(list(cache.glob("*.h5"))) == 5


# --- 6. an installed (non-editable) package ships the model files -----------------------------------------------

REGISTRY_TROUBLE = ("No matching distribution", "Could not find a version", "NewConnectionError", "Failed to establish",
                    "Network is unreachable", "Temporary failure in name resolution", "ConnectTimeout", "ProxyError")


@pytest.mark.slow
def test_an_installed_wheel_finds_its_scenarios(tmp_path):
    """Build the wheel from a copy of the sources (the build writes build/ and *.egg-info beside them), install it
    without dependencies into a fresh venv that sees this environment's packages, and load a scenario by name from
    another folder: the installed package, not this checkout, must answer. Measured ~30 s."""
    root = Path(__file__).resolve().parent.parent
    source = tmp_path / "source"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "dist")
    for name in ("cvts_mbs", "models"):
        shutil.copytree(root / name, source / name, ignore=ignore)
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(root / name, source / name)
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-w", str(tmp_path / "dist")],
                           capture_output=True, text=True, timeout=300)
    if built.returncode != 0 and any(marker in built.stdout + built.stderr for marker in REGISTRY_TROUBLE):
        pytest.skip("cannot build a wheel here: the build requirements (setuptools, wheel) are not reachable")
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    wheel, = (tmp_path / "dist").glob("cvts_mbs-*.whl")

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    here = sysconfig.get_paths()["purelib"]
    if sys.prefix != sys.base_prefix:      # this environment is itself a venv: let the new one see its packages
        (site / "dependencies.pth").write_text(here + "\n")   # a path line only: its own .pth files are not run
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], check=True,
                   timeout=180, capture_output=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    probe = subprocess.run(
        [str(python), "-c", "import json, cvts_mbs; from cvts_mbs.config import MODELS_DIR; "
         "from cvts_mbs.model import load_scenario; s = load_scenario('refined_300kmh'); "
         "print(json.dumps([cvts_mbs.__file__, str(MODELS_DIR), s.name, s.source_file]))"],
        capture_output=True, text=True, cwd=elsewhere, env=env, timeout=120)
    assert probe.returncode == 0, probe.stderr[-3000:]
    package, models, name, scenario_file = json.loads(probe.stdout)
    assert Path(package).is_relative_to(site) and Path(models) == site / "cvts_mbs" / "models"
    assert name == "refined_300kmh" and Path(scenario_file).is_relative_to(site)
    # the installed command: its list of known scenarios comes from the installed models
    command = subprocess.run([str(venv / "bin" / "cvts-mbs"), "frequency", "no_such"], capture_output=True, text=True,
                             cwd=elsewhere, env=env, timeout=120)
    assert command.returncode == 2
    assert "known: dipped_joint_200kmh, refined_300kmh, wheel_flat_100kmh" in command.stderr
    licence = site / "cvts_mbs" / "models" / "rails" / "profiles" / "LICENSE_60e1_rolland.txt"
    assert licence.is_file()       # the outline's licence travels with it
