"""The model description (`cvts_mbs.spec`): one reader, a content hash, round trips, overrides, the key reference."""

import hashlib
import json
from pathlib import Path

import pytest

from cvts_mbs.config import MODELS_DIR
from cvts_mbs.errors import InputError
from cvts_mbs.model import load_scenario
from cvts_mbs.spec import ModelSpec, key_reference, load_spec

SCENARIO = MODELS_DIR / "scenarios" / "refined_300kmh.toml"


def test_round_trip_through_plain_data_keeps_the_content_and_its_hash():
    spec = load_spec("refined_300kmh")
    data = json.loads(json.dumps(spec.to_dict()))      # as written to an HDF5 attribute or a JSON file
    again = load_spec(data)
    assert again.hash == spec.hash and again.to_dict() == spec.to_dict()
    assert len(spec.hash) == 64


def test_every_file_read_is_listed_with_the_hash_of_its_bytes():
    spec = load_spec("refined_300kmh")
    names = {Path(path).name for path in spec.sources}
    assert names == {"refined_300kmh.toml", "highspeed_passenger.toml", "wheelset_highspeed.toml",
                     "primary_suspension_highspeed.toml", "slab_vossloh300.toml", "railpad_vossloh300.toml",
                     "chn60.toml", "german_high_speed.toml"}
    for path, digest in spec.sources.items():
        assert digest == hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_the_resolved_tree_holds_the_referenced_files_values():
    spec = load_spec("refined_300kmh")
    assert spec.track.pad_element.fractional_zener.alpha == 0.3          # railpad_vossloh300.toml (Table 1)
    assert spec.vehicle.wheelset.geometry.wheel_radius_m == 0.4575       # wheelset_highspeed.toml
    assert spec.speed_m_s == pytest.approx(300 / 3.6)
    assert spec.simulation.step_s is None                                # not given: the command's default


def test_overrides_reach_any_key_and_leave_the_rest_and_its_sources():
    spec = load_spec("refined_300kmh")
    changed = load_spec("refined_300kmh", rail_model="beam",
                        **{"track.pad_element.fractional_zener.b_N_m": 2.5e7, "running.speed_km_h": 250})
    assert changed.options.rail_model == "beam" and changed.running.speed_km_h == 250.0
    assert changed.track.pad_element.fractional_zener.b_N_m == 2.5e7
    assert changed.track.pad_element.fractional_zener.c_N_s_alpha_m == spec.track.pad_element.fractional_zener.c_N_s_alpha_m
    assert changed.hash != spec.hash
    assert changed.vehicle.source_file == spec.vehicle.source_file       # an unchanged file keeps its source
    assert changed.track.source_file is None                             # a changed one is no longer that file
    scenario = load_scenario("refined_300kmh", **{"track.pad_element.fractional_zener.b_N_m": 2.5e7})
    assert float(scenario.track.pad.zener.b[0]) == 2.5e7


@pytest.mark.parametrize("overrides, message", [
    ({"rail_model": "solide"}, "rail_model: must be one of solid, beam, fe3d, imported; got 'solide' (did you mean 'solid'?)"),
    ({"running.speed_kmh": 250}, "running.speed_kmh: no such scenario key (did you mean speed_km_h?)"),
    ({"running.speed_km_h": -1.0}, "running.speed_km_h: must be > 0, got -1.0"),
    ({"name.x": 1}, "name.x: no such scenario key ('x' is inside a value, not a table)"),
])
def test_bad_overrides_name_the_key_and_the_rule(overrides, message):
    with pytest.raises(InputError) as error:
        load_spec("refined_300kmh", **overrides)
    assert str(error.value) == message


def test_errors_in_a_referenced_file_name_that_file(tmp_path):
    text = (MODELS_DIR / "vehicles" / "highspeed_passenger.toml").read_text()
    (tmp_path / "vehicle.toml").write_text(text.replace("mass_kg = 34000.0", "mass_kg = 34000.0\nmas_kg = 1.0"))
    scenario = SCENARIO.read_text().replace('vehicle = "highspeed_passenger"', f'vehicle = "{tmp_path / "vehicle.toml"}"')
    (tmp_path / "s.toml").write_text(scenario)
    with pytest.raises(InputError) as error:
        load_spec(tmp_path / "s.toml")
    assert str(error.value) == "vehicle.toml: car_body.mas_kg: unknown key (did you mean mass_kg?)"


def test_an_inline_table_is_validated_where_it_stands():
    data = load_spec("refined_300kmh").to_dict()
    data["track"]["pad_element"]["fractional_zener"]["alpha"] = 1.2
    with pytest.raises(InputError) as error:
        load_spec(data)
    assert str(error.value) == "track.pad_element.fractional_zener.alpha: must lie in (0, 1), got 1.2"


def test_simulation_table_is_typed(tmp_path):
    (tmp_path / "s.toml").write_text(SCENARIO.read_text() + "\n[simulation]\nrecord_every = 0\n")
    with pytest.raises(InputError, match=r"^s\.toml: simulation\.record_every: must be a whole number >= 1, got 0$"):
        load_spec(tmp_path / "s.toml")
    (tmp_path / "s.toml").write_text(SCENARIO.read_text() + '\n[simulation]\nengine = "cosmi"\n')
    with pytest.raises(InputError, match=r"simulation\.engine: must be one of cosim, exudyn-monolithic; got 'cosmi' "
                                         r"\(did you mean 'cosim'\?\)"):
        load_spec(tmp_path / "s.toml")


def test_the_key_reference_in_the_docs_is_generated_from_the_spec():
    reference = key_reference()
    path = Path(__file__).resolve().parents[1] / "docs" / "scenario_keys.md"
    assert path.read_text() == reference + "\n", "regenerate: python -m cvts_mbs.spec > docs/scenario_keys.md"
    for key in ModelSpec.model_fields:
        if key not in ("file", "sources", "source_file", "sha256"):
            assert f"`{key}" in reference
    assert "| `running.speed_km_h` | number | km/h | required | > 0 |" in reference
