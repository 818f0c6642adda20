"""The 3D solid FE rail (``rail_model = "fe3d"``, `cvts_mbs.modal.solid.track_rail_basis`) against the waveguide
rail (``solid``, `cvts_mbs.modal.waveguide`): the same pinned CHN60 rail on the same surface pads, two
independent discretisations of one continuum.

The coupled model is the refined scenario on a short track (8 bays, 5.04 m, end dampers over the last bay) under a
shortened car (wheelsets 0.6 m apart, bogies 2.2 m), both rails with a 16 mm section mesh and modes to 4 kHz; the
FE rail has 10 elements per bay. Errors are per 1/3-octave band from 20 Hz to 2 kHz: the largest difference
within the band over the band's largest magnitude (a pointwise ratio is meaningless at antiresonances).
validation/rail_models.py measured 0.6 % for the receptance and 1.7 % for P/r and the rail acceleration
(0.3 % with the waveguide's residual flexibility in the FE rail's contact law: what is left of 1.7 % is the
definition of the residual, `track_rail_basis`)."""

import numpy as np
import pytest

from cvts_mbs.errors import InputError
from cvts_mbs.model import (analytic_wheel_load_N, build_model, contact_element, load_scenario, rail_pad_shapes,
                            static_equilibrium)
from cvts_mbs.modal.solid import axial_orders, solid_rail_basis
from cvts_mbs.modal.waveguide import waveguide_rail_basis
from cvts_mbs.solvers.frequency import RailReceptance, solve_frequency
from cvts_mbs.solvers.time_domain import simulate

#: The short track and car of the module notes (dotted scenario overrides).
SHORT_TRACK = {"vehicle.geometry.half_bogie_spacing_m": 1.1, "vehicle.geometry.half_wheelbase_m": 0.3,
               "track.n_pads": 8, "track.end_damper_zone_m": 0.63, "track.rail_modes_f_max_hz": 4000.0,
               "track.rail_section_size_m": 0.016, "track.fe3d_element_size_m": 0.063,
               "track.fe3d_section_size_m": 0.016, "track.fe3d_modes_f_max_hz": 4000.0}
FREQ_HZ = np.arange(20.0, 2000.0, 2.0)


def band_errors(freq_hz, reference, value):
    """Per 1/3-octave band from 20 Hz: max |value - reference| / max |reference| within the band."""
    edges = 20.0 * 2 ** (np.arange(0, 3 * np.log2(freq_hz[-1] / 20.0) + 1) / 3)
    return np.array([np.max(np.abs(value[m] - reference[m])) / np.max(np.abs(reference[m]))
                     for m in ((freq_hz >= lo) & (freq_hz < hi) for lo, hi in zip(edges[:-1], edges[1:]))])


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    built = {}
    for rail_model in ("solid", "fe3d"):
        model = build_model(load_scenario("refined_300kmh", rail_model=rail_model, **SHORT_TRACK), cache_dir=cache)
        static_equilibrium(model)
        built[rail_model] = model
    return built


def contact_receptance(model, freq_hz):
    """Rail 0 on its pads (no dampers): receptances (n_f, 4, 4) between its contacts, m/N."""
    shapes, shares, _ = rail_pad_shapes(model)
    contacts = model.groups["contacts"].rows[0::2, model.blocks["rail_0"]].toarray()
    receptance = RailReceptance(model.rail.omega_rad_s, model.scenario.track.rail_damping_ratio, shapes, shares,
                                contacts, contacts)
    return receptance(2 * np.pi * freq_hz, model.scenario.track.pad.zener.complex_stiffness(freq_hz))


@pytest.mark.slow
def test_receptance_matches_the_waveguide_rail(models):
    """Point and transfer receptances at the contacts within 1 % to 2 kHz (measured 0.6 %, in the top band: the FE
    rail's error along x grows with the wavenumber)."""
    reference, fe = (contact_receptance(models[name], FREQ_HZ) for name in ("solid", "fe3d"))
    for i, j in ((0, 0), (1, 1), (0, 1), (0, 3)):
        assert np.max(band_errors(FREQ_HZ, reference[:, i, j], fe[:, i, j])) < 0.01, (i, j)


@pytest.mark.slow
def test_coupled_response_matches_the_waveguide_rail(models):
    """P/r and the rail acceleration within 2 % to 2 kHz, both rails alike; with the waveguide's contact
    compliance in the FE rail's contact law within 0.5 %: the rail dynamics agree, the rest is the residual's."""
    solid, fe = models["solid"], models["fe3d"]
    spectrum = solid.scenario.irregularity_spectrum()
    reference = solve_frequency(solid, FREQ_HZ, spectrum, friction=False).frf
    result = solve_frequency(fe, FREQ_HZ, spectrum, friction=False).frf
    for name in ("wheel_rail_force", "rail_acc"):
        np.testing.assert_allclose(result[name][:, 1::2], result[name][:, 0::2], rtol=1e-9)
        for k in range(0, 8, 2):
            assert np.max(band_errors(FREQ_HZ, reference[name][:, k], result[name][:, k])) < 0.02, (name, k)
    residual = np.diag(solid.rail.metadata["residual_flexibility"]["matrix_m_N"])
    own = np.diag(fe.rail.metadata["residual_flexibility"]["matrix_m_N"])
    np.testing.assert_allclose(own, residual, rtol=0.1)
    fe.groups["contacts"].element = contact_element(fe.scenario, np.repeat(residual, 2))
    fe._static_state = fe._frequency_substructures = None
    static_equilibrium(fe)
    matched = solve_frequency(fe, FREQ_HZ, spectrum, friction=False).frf
    for name in ("wheel_rail_force", "rail_acc"):
        assert np.max(band_errors(FREQ_HZ, reference[name][:, 0], matched[name][:, 0])) < 5e-3, name


@pytest.mark.slow
def test_time_domain_starts_and_stays_at_rest(models):
    """The time domain on the FE rail: the static equilibrium at t = 0 (each wheel carries the analytic load
    share, the track redistributing 1e-4 as in the beam rail's test) and no motion on a smooth track (1e-9 m).
    Its steady state against the frequency solver: validation/rail_models.py (multisine, 1e-6 - 3e-4)."""
    model = models["fe3d"]
    result = simulate(model, 0.01, 2.5e-5, progress=False)
    assert result.status == "completed"
    np.testing.assert_allclose(result.force["wheel_rail"][0], analytic_wheel_load_N(model), rtol=1e-3)
    for name, history in result.displacement.items():
        assert np.max(np.abs(history - history[0])) < 1e-9, name


def test_pads_and_points_at_the_waveguide_layout():
    """Pad nodes at the waveguide's stations with its shares (exact), and a point between node layers
    interpolated by the elements' shape functions along x: the lowest vertical bending mode of the pinned rail
    is A sin(pi x / L) at the node layers (to the FE's own 1.4e-5: corner and mid-side layers differ) and, within
    the quadratic interpolation's error ((k dx)^3 / 12 ~ 1e-4), between."""
    length, pads = 1.2, [0.3, 0.9]
    common = dict(length_m=length, pad_positions_m=pads, pad_length_m=0.15, support="surface", pad_stations=5)
    fe = solid_rail_basis("chn60", ends="pinned", element_size_m=0.1, section_size_m=0.02, n_modes=6, half=True,
                          output_positions_m=[0.27, 0.61], **common)
    waveguide = waveguide_rail_basis("chn60", section_size_m=0.02, f_max_hz=3000.0, half=True, **common)
    for k in range(2):
        np.testing.assert_allclose(fe.coordinates[fe.node_sets[f"pad_{k}"]],
                                   waveguide.coordinates[waveguide.node_sets[f"pad_{k}"]], atol=1e-12)
    np.testing.assert_allclose(fe.metadata["pad_layout"]["node_weights"],
                               waveguide.metadata["pad_layout"]["node_weights"], rtol=1e-12)
    mode = fe.mode_classes.index("vertical_bending")
    line = fe.node_sets["railhead"]
    x, u = fe.coordinates[line, 0], fe.shapes[line, 2, mode]
    on_layer = np.isclose(np.round(x / 0.05) * 0.05, x, atol=1e-12)
    amplitude = np.sum(u[on_layer] * np.sin(np.pi * x[on_layer] / length)) / np.sum(np.sin(np.pi * x[on_layer] / length) ** 2)
    np.testing.assert_allclose(u[on_layer], amplitude * np.sin(np.pi * x[on_layer] / length), atol=3e-5 * abs(amplitude))
    between = np.isin(np.round(x, 9), [0.27, 0.61])
    assert between.sum() == 2
    error = np.abs(u[between] - amplitude * np.sin(np.pi * x[between] / length)) / abs(amplitude)
    assert np.all(error < 1e-4) and np.all(error > 0)


def test_axial_orders_of_the_fe_modes_are_the_waveguide_orders():
    """The FE modes of a pinned rail are standing waves of one axial order each (`axial_orders`): the order of
    each waveguide mode (exact sin / cos along x) is found again in the FE mode nearest in frequency (within
    1 %: the FE's discretisation), for all waveguide modes to 3 kHz."""
    length = 1.2
    fe = solid_rail_basis("chn60", length_m=length, ends="pinned", element_size_m=0.05, section_size_m=0.02,
                          f_max_hz=3500.0, half=True)
    waveguide = waveguide_rail_basis("chn60", length_m=length, section_size_m=0.02, f_max_hz=3000.0, half=True)
    orders = axial_orders(fe, length)
    elastic = fe.frequencies_hz > 1.0
    for frequency, order in zip(waveguide.frequencies_hz, waveguide.metadata["axial_orders"]):
        nearest = np.argmin(np.where(elastic, np.abs(fe.frequencies_hz - frequency), np.inf))
        assert fe.frequencies_hz[nearest] == pytest.approx(frequency, rel=0.01)
        assert orders[nearest] == order, frequency


def test_off_centre_contact_excites_torsion():
    """A contact point off the centre line: on the lowest torsion mode (a rotation theta of the section about
    the x axis) u_z = theta y along the head top, so the points at y and 2 y differ by the factor 2 (the head's
    own deformation: within 2 %); on a y-symmetric mode both sides are equal."""
    points = {"a": (0.6, 0.01), "b": (0.6, 0.02), "c": (0.6, -0.01)}
    basis = solid_rail_basis("chn60", length_m=1.2, ends="pinned", element_size_m=0.1, section_size_m=0.02,
                             n_modes=12, half=False, contact_points=points)
    value = {name: basis.shapes_at(name)[0] for name in points}
    torsion = basis.mode_classes.index("torsion")
    assert basis.metadata["mode_symmetry"][torsion] == "antisymmetric"
    assert value["b"][torsion] / value["a"][torsion] == pytest.approx(2.0, rel=0.02)
    assert value["c"][torsion] == pytest.approx(-value["a"][torsion], rel=1e-12)
    bending = basis.mode_classes.index("vertical_bending")
    assert value["c"][bending] == pytest.approx(value["a"][bending], rel=1e-12)


@pytest.mark.parametrize("overrides, message", [
    ({"rail_model": "beam", "contact.lateral_offset_m": 0.01},
     "contact.lateral_offset_m: must be 0 with options.rail_model = 'beam'"),
    ({"rail_model": "fe3d", "contact.lateral_offset_m": 0.05}, "contact.lateral_offset_m: must lie within the rail head"),
])
def test_lateral_offset_rules(overrides, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")) as error:
        load_scenario("refined_300kmh", **overrides)
    assert "\n" not in str(error.value)
