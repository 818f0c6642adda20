"""The imported rail (``rail_model = "imported"``, `cvts_mbs.modal.imported`): the package's own 3D FE rail (``fe3d``)
exported as ANSYS and as Abaqus files with its node sets and imported again is the fe3d rail.

The scenario is tiny: the refined scenario's vehicle shortened to wheelsets 0.1 m apart on bogies 0.3 m apart, a
1.0 m track of 5 bays of 0.2 m (pads 0.1 m long, 3 stations, end dampers over the first and last 0.2 m), rigid
wheelsets; the fe3d rail with 0.2 m elements, the 20 mm section mesh, modes to 3 kHz (15741 DOFs, 14 modes). The own
rail is solved by symmetry families, the imported one unsplit from the files: the same discrete model, so every
quantity that does not depend on the modes' signs or on how degenerate modes mix (frequencies, compliances at the
contacts and pads, receptances, the coupled frequency response) agrees to the eigen solutions' convergence. With
the Lanczos tolerance at 1e-10 the measured differences are <= 4e-11 (frequencies, compliances, residual flexibility,
receptances, static forces) and 1.2e-10 (ANSYS) / 8.9e-10 (Abaqus) for the wheel-rail force; asserted 1e-8. (At the
default 1e-6 the two solutions' own convergence leaves 2.6e-9 in the residual and 3.8e-8 in the wheel-rail force.)"""

import re

import numpy as np
import pytest

from cvts_mbs.errors import InputError
from cvts_mbs.model import build_model, load_scenario, rail_basis, rail_pad_shapes, static_equilibrium
from cvts_mbs.modal import imported, solid
from cvts_mbs.modal.beam import beam_rail_basis
from cvts_mbs.solvers.frequency import RailReceptance, solve_frequency
from cvts_mbs.solvers.time_domain import rail_modes_f_max_hz

#: The tiny scenario of the module notes (dotted scenario overrides).
TINY = {"vehicle.geometry.half_bogie_spacing_m": 0.15, "vehicle.geometry.half_wheelbase_m": 0.05,
        "track.pad_spacing_m": 0.2, "track.pad_length_m": 0.1, "track.n_pads": 5, "track.pad_stations": 3,
        "track.end_damper_zone_m": 0.2, "track.fe3d_element_size_m": 0.2, "track.fe3d_section_size_m": 0.02,
        "track.fe3d_modes_f_max_hz": 3000.0, "wheelset_model": "rigid"}
FREQ_HZ = np.arange(20.0, 3000.0, 20.0)
SOURCES = ("ansys", "abaqus")


def scenario(rail_model="fe3d", **overrides):
    return load_scenario("refined_300kmh", rail_model=rail_model, **(TINY | overrides))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The tiny scenario's fe3d rail written in both formats: source -> the ``[imported_rail]`` table."""
    own = scenario()
    return {source: imported.export_scenario_rail(own, tmp_path_factory.mktemp(source), source) for source in SOURCES}


@pytest.fixture(scope="module")
def models(exported, tmp_path_factory):
    """The own fe3d model and the imported ones, statically loaded: name -> CoupledModel."""
    cache_dir = tmp_path_factory.mktemp("cache")
    built = {}
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(solid, "LANCZOS_TOLERANCE", 1e-10)
        built["fe3d"] = build_model(scenario(), cache_dir=cache_dir)
        for source in SOURCES:
            built[source] = build_model(scenario("imported", **{"track.imported_rail": exported[source]}),
                                        cache_dir=cache_dir)
    for model in built.values():
        static_equilibrium(model)
    return built


def relative_difference(value, reference):
    return float(np.max(np.abs(np.asarray(value) - reference)) / np.max(np.abs(reference)))


def compliance(rail, rows):
    """Static compliance of the kept modes between the points of ``rows`` (k, n_r), m/N."""
    return rows @ (rows / rail.omega_rad_s ** 2).T


def contact_receptance(model):
    """Rail 0 on its pads: receptances (n_f, 4, 4) between its contacts, m/N (`RailReceptance`)."""
    shapes, shares, _ = rail_pad_shapes(model)
    contacts = model.groups["contacts"].rows[0::2, model.blocks["rail_0"]].toarray()
    receptance = RailReceptance(model.rail.omega_rad_s, model.scenario.track.rail_damping_ratio, shapes, shares,
                                contacts, contacts)
    return receptance(2 * np.pi * FREQ_HZ, model.scenario.track.pad.zener.complex_stiffness(FREQ_HZ))


@pytest.mark.parametrize("source", SOURCES)
def test_imported_rail_is_the_fe3d_rail(models, source):
    """Frequencies, the compliances at the contacts (with the residual flexibility) and between the pad points,
    the end dampers' and the outputs' rows, the contacts' receptance on the pads, the static state and the coupled
    wheel-rail force response: equal to 1e-8 (measured <= 9e-10)."""
    own, other = models["fe3d"], models[source]
    assert other.rail.metadata["model"] == "imported" and other.rail.n_modes == own.rail.n_modes > 10
    np.testing.assert_allclose(other.rail.frequencies_hz, own.rail.frequencies_hz, rtol=1e-8)
    residual = [np.diag(m.rail.metadata["residual_flexibility"]["matrix_m_N"]) for m in (own, other)]
    assert relative_difference(residual[1], residual[0]) < 1e-8
    for side in (0, 1):
        rows = [m.rail.shapes_at(f"contacts_{side}") for m in (own, other)]
        assert relative_difference(compliance(other.rail, rows[1]), compliance(own.rail, rows[0])) < 1e-8
    pads = [rail_pad_shapes(m) for m in (own, other)]
    np.testing.assert_allclose(pads[1][1], pads[0][1], rtol=1e-12)                 # the pad nodes' shares
    assert relative_difference(compliance(other.rail, pads[1][0]), compliance(own.rail, pads[0][0])) < 1e-8
    for name in ("end_dampers", "contacts"):
        rows = [m.groups[name].rows[:, m.blocks["rail_0"]].toarray() for m in (own, other)]
        assert relative_difference(compliance(other.rail, rows[1]), compliance(own.rail, rows[0])) < 1e-8
    for name in ("rail_railhead", "rail_foot", "rail_web"):
        rows = [m.outputs[name][:, m.blocks["rail_0"]].toarray() for m in (own, other)]
        assert relative_difference(compliance(other.rail, rows[1]), compliance(own.rail, rows[0])) < 1e-8
    assert relative_difference(contact_receptance(other), contact_receptance(own)) < 1e-8
    for name in ("contacts", "pads"):
        assert relative_difference(static_equilibrium(other).forces[name], static_equilibrium(own).forces[name]) < 1e-8
    spectrum = own.scenario.irregularity_spectrum()
    response = [solve_frequency(m, FREQ_HZ, spectrum, friction=False).frf["wheel_rail_force"] for m in (own, other)]
    assert relative_difference(response[1], response[0]) < 1e-8


def test_the_cache_key_follows_the_files(exported, tmp_path, monkeypatch):
    """A second request loads the imported rail from the cache; an edited node sets file is a new request."""
    built = []

    def builder(**inputs):
        built.append(inputs)
        return beam_rail_basis(length_m=1.0, element_size_m=0.1, n_modes=3)

    builder.__qualname__ = imported.imported_rail_basis.__qualname__
    monkeypatch.setattr(imported, "imported_rail_basis", builder)
    table = dict(exported["ansys"])
    node_sets = tmp_path / "node_sets.toml"
    node_sets.write_text(open(table["node_sets_file"]).read())
    imported_scenario = scenario("imported", **{"track.imported_rail": table | {"node_sets_file": str(node_sets)}})
    assert rail_modes_f_max_hz(imported_scenario) == table["modes_f_max_hz"]     # the band `check_step` resolves
    contacts = imported_scenario.track.rail_length_m / 2 + imported_scenario.vehicle.wheelset_positions_m
    for _ in range(2):
        rail_basis(imported_scenario, cache_dir=tmp_path / "cache", contact_positions_m=contacts)
    assert len(built) == 1
    node_sets.write_text(node_sets.read_text() + "# edited\n")
    rail_basis(imported_scenario, cache_dir=tmp_path / "cache", contact_positions_m=contacts)
    assert len(built) == 2


def broken_node_sets(table, tmp_path, drop):
    """The table with a copy of its node sets file without the set ``drop``."""
    head, rest = open(table["node_sets_file"]).read().split(f"[{drop}]\n", 1)
    text = head + (rest.split("\n\n", 1) + [""])[1]
    path = tmp_path / "broken_node_sets.toml"
    path.write_text(text)
    return table | {"node_sets_file": str(path)}


@pytest.mark.parametrize("change, message", [
    (lambda t, p: t | {"format": "nastran"}, r"track\.imported_rail\.format: must be one of ansys, abaqus; got 'nastran'"),
    (lambda t, p: {k: v for k, v in t.items() if k != "mapping_file"},
     r"track\.imported_rail\.mapping_file: required for format = 'ansys'"),
    (lambda t, p: t | {"input_file": t["nodes_file"]}, r"track\.imported_rail\.input_file: not a file of format = 'ansys'"),
    (lambda t, p: t | {"mass_file": str(p / "missing.mmf")}, r"imported_rail\.mass_file: not found: .*missing\.mmf"),
    (lambda t, p: broken_node_sets(t, p, drop="pad_2"), r"imported_rail\.node_sets_file .*: node set 'pad_2' not found"),
    (lambda t, p: broken_node_sets(t, p, drop="contact_loads"), r"node set 'contact_loads' not found"),
])
def test_bad_imported_rail_is_a_one_line_input_error(exported, tmp_path, change, message):
    """Wrong format, a file of the other format, a missing file or node set: one line naming the key, before any
    solution."""
    with pytest.raises(InputError, match=message) as error:
        model_scenario = scenario("imported", **{"track.imported_rail": change(exported["ansys"], tmp_path)})
        rail_basis(model_scenario, cache_dir=tmp_path, contact_positions_m=[0.7, 0.6, 0.4, 0.3])
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("overrides, message", [
    ({"vehicle.geometry.half_wheelbase_m": 0.07}, r"contacts_0\[0\]: at x = 0\.7 m, expected the contact at 0\.72 m"),
    ({"track.n_pads": 6}, r"the FE nodes span x = 0\.\.1, expected 0\.\.1\.2 m"),
    ({"contact.lateral_offset_m": 0.01}, r"contacts_0\[0\]: at y = 0 m, expected 0\.01 m \(contact\.lateral_offset_m\)"),
])
def test_node_sets_that_do_not_fit_the_scenario_are_refused(exported, tmp_path, overrides, message):
    """Contacts where the vehicle's wheels are not, a rail of another length, contacts off the lateral offset."""
    model_scenario = scenario("imported", **{"track.imported_rail": exported["abaqus"]}, **overrides)
    contacts = model_scenario.track.rail_length_m / 2 + model_scenario.vehicle.wheelset_positions_m
    with pytest.raises(InputError, match=message) as error:
        rail_basis(model_scenario, cache_dir=tmp_path, contact_positions_m=contacts)
    assert "\n" not in str(error.value)


def test_imported_rail_needs_its_table():
    with pytest.raises(InputError, match=r"track\.imported_rail: required for options\.rail_model = 'imported'"):
        scenario("imported")


def test_off_centre_contacts_import_as_the_fe3d_rail(tmp_path, monkeypatch):
    """Contacts 12 mm off the centre line (points and load strips interpolated across the head top's edges, rail 1's
    mirrored), basis level on a 0.6 m rail: the same frequencies and compliances between all contact points with
    the residual flexibility (1e-8; measured 4e-11 and 5e-11), and the offset matters (the compliance between the
    two rails' points is 25 % below a point's own: torsion)."""
    monkeypatch.setattr(solid, "LANCZOS_TOLERANCE", 1e-10)
    layout = dict(length_m=0.6, element_size_m=0.2, section_size_m=0.02, pad_positions_m=[0.1, 0.3, 0.5],
                  pad_length_m=0.1, support="surface", pad_stations=2, output_positions_m=[0.25])
    contacts, offset = [0.25], 0.012
    own = solid.track_rail_basis("chn60", f_max_hz=3000.0, residual_positions_m=contacts,
                                 contact_lateral_offset_m=offset, **layout)
    entries = imported.export_fe3d_rail(tmp_path, "abaqus", contact_positions_m=contacts,
                                        contact_lateral_offset_m=offset, **layout)
    files = {key[:-len("_file")]: tmp_path / value for key, value in entries.items()
             if key.endswith("_file") and key != "node_sets_file"}
    other = imported.imported_rail_basis("abaqus", files, tmp_path / entries["node_sets_file"], 3000.0, 0.6,
                                         layout["pad_positions_m"], 0.1, contacts, offset, mass_per_length_kg_m=60.64)
    np.testing.assert_allclose(other.frequencies_hz, own.frequencies_hz, rtol=1e-8)
    matrices = []
    for basis in (own, other):
        rows = np.vstack([basis.shapes_at("contacts_0"), basis.shapes_at("contacts_1")])
        matrices.append(compliance(basis, rows) + np.diag(np.tile(
            np.diag(basis.metadata["residual_flexibility"]["matrix_m_N"]), 2)))
    assert relative_difference(matrices[1], matrices[0]) < 1e-8
    assert matrices[0][0, 0] - matrices[0][0, 1] > 0.1 * matrices[0][0, 0]


def test_a_broken_node_sets_file_names_the_key_and_the_set(exported, tmp_path):
    """A node number outside the model: one line naming the key, the file, the set and the point."""
    path = tmp_path / "node_sets.toml"
    text = open(exported["ansys"]["node_sets_file"]).read()
    path.write_text(re.sub(r"(\[pad_1\]\nnodes = \[\[)\d+", r"\g<1>999999", text))
    model_scenario = scenario("imported", **{"track.imported_rail": exported["ansys"] | {"node_sets_file": str(path)}})
    with pytest.raises(InputError, match=r"node_sets_file .*: pad_1\[0\]: node numbers must lie in 1\.\.5247 .*999999") as error:
        rail_basis(model_scenario, cache_dir=tmp_path, contact_positions_m=[0.7, 0.6, 0.4, 0.3])
    assert "\n" not in str(error.value)
