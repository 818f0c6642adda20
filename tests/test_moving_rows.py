"""Rail rows and residual flexibility at any position along the rail (moving contacts): exact
against the stored node rows, the bases' own evaluations and closed-form static fields."""

import numpy as np
import pytest

from cvts_mbs import InputError
from cvts_mbs.modal.basis import BASIS_FORMAT, ModalBasis
from cvts_mbs.modal.beam import beam_rail_basis, beam_rail_matrices, timoshenko_element_matrices
from cvts_mbs.modal import cache
from cvts_mbs.modal.cache import cache_key, cached_basis
from cvts_mbs.modal.profiles import SECTION_POINTS
from cvts_mbs.modal.rail_line import clamped_element_compliance
from cvts_mbs.modal.waveguide import waveguide_modes, waveguide_rail_basis, waveguide_section_matrices
from cvts_mbs.track.dynamic_stiffness import TimoshenkoBeam

SIZE = 0.1                                   # beam element, m: 10 elements on the 1 m rail
OFF_NODES = np.array([0.137, 0.25, 0.5, 0.7301])
WAVEGUIDE_LENGTH = 1.26
WAVEGUIDE_X = np.array([0.3, 0.63])          # stored nodes of the waveguide basis
BETWEEN = np.array([0.0, 0.1234, 0.4567, 0.999, WAVEGUIDE_LENGTH])


@pytest.fixture(scope="module")
def full_beam():
    """1 m pinned vertical beam with all its 20 free-DOF modes and a residual."""
    n_free = beam_rail_matrices("chn60", 1.0, "pinned", SIZE, ["vertical"]).free_dofs.size
    return beam_rail_basis("chn60", 1.0, "pinned", SIZE, n_modes=n_free, planes=["vertical"],
                           residual_positions_m=[0.5])


@pytest.fixture(scope="module")
def padded_beam():
    """6.3 m pinned rail on 10 point pads, modes to 3 kHz with the pad residual vectors, both planes."""
    pads = 0.315 + 0.63 * np.arange(10)
    return beam_rail_basis("chn60", 6.3, "pinned", 0.02625, f_max_hz=3000.0, pad_positions_m=pads,
                           pad_residual=True, residual_positions_m=[0.7875, 3.15, 3.4125], planes=("vertical",))


@pytest.fixture(scope="module")
def section():
    return waveguide_section_matrices("chn60", 0.02, half=True)


@pytest.fixture(scope="module")
def waveguide(section):
    return waveguide_rail_basis(section, length_m=WAVEGUIDE_LENGTH, f_max_hz=4000.0, output_positions_m=WAVEGUIDE_X,
                                residual_positions_m=WAVEGUIDE_X, residual_near_field_hz=8000.0)


def beam_stiffnesses():
    beam = TimoshenkoBeam.from_rail("chn60")
    return beam.bending_stiffness_N_m2, beam.shear_stiffness_N


def pinned_static(x, a, length, ei, kga):
    """Closed-form deflection at x under a unit load at a, simply supported Timoshenko beam."""
    near, far = np.minimum(x, a), np.maximum(x, a)
    b = length - far
    return b * near * (length**2 - b**2 - near**2) / (6 * ei * length) + b * near / (kga * length)


# ------------------------------------------------------------------------------------------------
# beam


def test_beam_rows_at_nodes_are_the_stored_rows(padded_beam):
    nodes = padded_beam.node_sets["running_surface"]
    x = padded_beam.coordinates[nodes, 0]
    scale = np.abs(padded_beam.shapes).max()
    for point in ("running_surface", "foot", "web"):
        assert np.abs(padded_beam.rows_at(x, point) - padded_beam.shapes_at(point)).max() <= 1e-12 * scale
    assert not np.any(padded_beam.rows_at(x[:5], direction="x"))          # no axial DOF in a beam
    assert not np.any(padded_beam.rows_at(x[:5], direction="y"))          # lateral plane not modelled


def test_beam_rows_between_nodes_give_the_exact_static_field(full_beam):
    """With all FE modes, sum_r phi_r(x) phi_r(a) / omega_r^2 is the FE static field of a nodal unit load
    at a, read between the nodes through the element shape functions. The exact element's shape
    functions solve the unloaded Timoshenko equations, so the field is the closed form of the pinned
    beam everywhere: only round-off remains (2e-13 measured; a cubic spline through the nodes is off by
    ~1e-4 here)."""
    ei, kga = beam_stiffnesses()
    rows, load = full_beam.rows_at(OFF_NODES), full_beam.rows_at([0.5])[0]
    field = rows @ (load / full_beam.omega_rad_s**2)
    exact = pinned_static(OFF_NODES, 0.5, 1.0, ei, kga)
    assert np.allclose(field, exact, rtol=1e-10, atol=0)
    spline = full_beam.shapes_along("running_surface", OFF_NODES) @ (load / full_beam.omega_rad_s**2)
    assert np.abs(spline / exact - 1).max() > 1e-6                        # the check can tell them apart


def test_beam_residual_between_nodes_completes_the_exact_compliance(full_beam):
    """rows + residual at a load point between nodes = the closed-form point compliance of the pinned
    continuous Timoshenko beam: with all FE modes the residual is the clamped-element field alone (the
    load's field inside its element, which no FE mode carries)."""
    ei, kga = beam_stiffnesses()
    x = np.concatenate([OFF_NODES, [0.3, 0.5]])                            # 0.3 and 0.5 are nodes
    rows = full_beam.rows_at(x)
    total = np.einsum("xm,xm->x", rows, rows / full_beam.omega_rad_s**2) + full_beam.residual_at(x)
    assert np.allclose(total, pinned_static(x, x, 1.0, ei, kga), rtol=1e-10, atol=0)
    assert np.all(full_beam.residual_at([0.3, 0.5]) < 1e-12 * total[-2:])   # at nodes nothing is left


def test_clamped_element_compliance_against_castigliano():
    """Clamped-clamped element, load at a = xi h (b = h - a): the bending part is a^3 b^3 / (3 EI h^3);
    the first-order shear part is Castigliano's (Q_a^2 a + Q_b^2 b) / (kappa G A) with the bending
    reactions Q_a = b^2 (3 a + b) / h^3, Q_b = a^2 (a + 3 b) / h^3. With kappa G A = 1e4 EI / h^2 the
    next order is ~1e-4 of the shear part (and the shear part differs from a b / (kappa G A h), the
    point-load shear of a simply supported span, by 6 % at xi = 0.2)."""
    xi, h, ei = np.array([0.0, 0.2, 0.5, 0.9, 1.0]), 0.5, 2.0e6
    a, b = xi * h, (1 - xi) * h
    kga = 1e4 * ei / h**2
    bending = a**3 * b**3 / (3 * ei * h**3)
    shear = ((b**2 * (3 * a + b) / h**3) ** 2 * a + (a**2 * (a + 3 * b) / h**3) ** 2 * b) / kga
    compliance = clamped_element_compliance(xi, h, ei, kga)
    assert compliance[0] == compliance[-1] == 0.0
    assert np.allclose((compliance - bending)[1:-1], shear[1:-1], rtol=1e-3, atol=0)


def test_clamped_element_compliance_is_the_condensed_fe_elements():
    """The closed form against the two FE elements of lengths a, b (`timoshenko_element_matrices`, Gauss
    integration of the shape functions), assembled and condensed to the load point: round-off."""
    ei, kga = beam_stiffnesses()
    xi, h = np.array([0.05, 0.3, 0.5, 0.77]), 0.02625
    stiffness, _ = timoshenko_element_matrices(np.concatenate([xi, 1 - xi]) * h, ei, kga, 1.0, 1.0)
    condensed = np.linalg.inv(stiffness[:xi.size, 2:, 2:] + stiffness[xi.size:, :2, :2])[:, 0, 0]
    assert np.allclose(clamped_element_compliance(xi, h, ei, kga), condensed, rtol=1e-12, atol=0)


def test_beam_residual_at_nodes_is_the_stored_diagonal(padded_beam):
    stored = padded_beam.metadata["residual_flexibility"]
    diagonal = np.diag(np.asarray(stored["matrix_m_N"]))
    assert np.allclose(padded_beam.residual_at(stored["positions_m"]), diagonal, rtol=1e-12, atol=0)


def test_beam_compliance_is_smooth_through_the_elements(padded_beam):
    """Modal static compliance plus residual along two elements: no dip at the element-passing frequency.
    Without the clamped-element part the residual falls by its size between nodes (2.7e-11 m/N mid-element
    of the 1.3e-10 m/N residual); with it, the second difference over h/5 stays below 1e-4 of the total."""
    x = 3.15 + np.linspace(0.0, 2 * 0.02625, 11)
    rows = padded_beam.rows_at(x)
    total = np.einsum("xm,xm->x", rows, rows / padded_beam.omega_rad_s**2) + padded_beam.residual_at(x)
    assert np.abs(np.diff(total, 2)).max() < 1e-4 * total.min()


# ------------------------------------------------------------------------------------------------
# waveguide


def test_waveguide_rows_at_nodes_are_the_stored_rows(waveguide):
    scale = np.abs(waveguide.shapes).max()
    for point in (*SECTION_POINTS, "running_surface"):
        for direction in "xyz":
            stored = waveguide.shapes_at(point, direction)
            assert np.abs(waveguide.rows_at(WAVEGUIDE_X, point, direction) - stored).max() <= 1e-12 * scale


def test_waveguide_rows_between_nodes_match_an_independent_build(section, waveguide):
    """A basis built with its nodes at the new positions (`WaveguideModes.shapes_at` on the section
    interpolation) against rows_at of the first basis (stored amplitudes times sin / cos(k x))."""
    other = waveguide_rail_basis(section, length_m=WAVEGUIDE_LENGTH, f_max_hz=4000.0, output_positions_m=BETWEEN)
    scale = np.abs(other.shapes).max()
    for point in SECTION_POINTS:
        for direction in "xz":
            assert np.abs(waveguide.rows_at(BETWEEN, point, direction)
                          - other.shapes_at(point, direction)).max() <= 1e-12 * scale
    assert np.abs(waveguide.rows_at(BETWEEN)[:, :3]).max() > 0.1 * scale
    # several points at once (one evaluation of the harmonics) are the points one by one
    together = waveguide.rows_at(BETWEEN, list(SECTION_POINTS), "z")
    assert together.shape == (len(SECTION_POINTS), len(BETWEEN), waveguide.n_modes)
    for rows, point in zip(together, SECTION_POINTS):
        np.testing.assert_array_equal(rows, waveguide.rows_at(BETWEEN, point, "z"))


def test_waveguide_residual_at_any_position_is_exact(section, waveguide):
    modes = waveguide_modes(section, WAVEGUIDE_LENGTH, 4000.0, max_order=waveguide.metadata["max_order"])
    x = np.concatenate([BETWEEN, WAVEGUIDE_X])
    _, matrix, _, _ = modes.residual_flexibility(x, near_field_hz=8000.0)
    assert np.allclose(waveguide.residual_at(x), np.diag(matrix), rtol=1e-12, atol=0)
    stored = np.diag(np.asarray(waveguide.metadata["residual_flexibility"]["matrix_m_N"]))
    assert np.allclose(waveguide.residual_at(WAVEGUIDE_X), stored, rtol=1e-12, atol=0)
    assert np.all(waveguide.residual_at(BETWEEN[1:-1]) > 0)


# ------------------------------------------------------------------------------------------------
# storage, cache, input errors


def test_rail_line_survives_save_load_and_the_cache(tmp_path, monkeypatch, padded_beam, waveguide):
    for basis in (padded_beam, waveguide):
        path = tmp_path / f"{basis.metadata['model']}.h5"
        basis.save(path)
        loaded = ModalBasis.load(path)
        assert loaded.arrays.keys() == basis.arrays.keys()
        assert np.array_equal(loaded.rows_at(BETWEEN), basis.rows_at(BETWEEN))
        assert np.array_equal(loaded.residual_at(BETWEEN), basis.residual_at(BETWEEN))
    inputs = dict(profile="chn60", length_m=1.0, ends="pinned", element_size_m=SIZE, n_modes=4, planes=["vertical"])
    built = cached_basis(beam_rail_basis, inputs, tmp_path)
    assert np.array_equal(cached_basis(beam_rail_basis, inputs, tmp_path).rows_at([0.55]), built.rows_at([0.55]))
    key = cache_key(beam_rail_basis, inputs)
    monkeypatch.setattr(cache, "BASIS_FORMAT", BASIS_FORMAT + " next")    # what a basis stores changes:
    assert cache_key(beam_rail_basis, inputs) != key                       # the cached files are not reused


def test_bad_positions_and_names(padded_beam, waveguide):
    with pytest.raises(InputError, match="x_m: positions must lie on the rail"):
        padded_beam.rows_at([7.0])
    with pytest.raises(InputError, match="x_m"):
        waveguide.rows_at([-0.1])
    with pytest.raises(InputError, match="point: must be one of"):
        waveguide.rows_at([0.5], point="railtop")
    with pytest.raises(InputError, match="direction"):
        padded_beam.rows_at([0.5], direction="w")
    plain = beam_rail_basis("chn60", 1.0, "pinned", SIZE, n_modes=4, planes=["vertical"])
    with pytest.raises(InputError, match="residual_positions_m"):
        plain.residual_at([0.5])
