"""Elastic and rigid wheelset: rigid modes, mass data, bending frequencies vs a transfer-matrix solution."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from cvts_mbs.errors import InputError
from cvts_mbs.modal.beam import lowest_modes
from cvts_mbs.modal.wheelset import load_wheelset, wheelset_basis, wheelset_matrices

WHEELSET = load_wheelset("wheelset_highspeed")
B, D_W = WHEELSET.contact_half_distance_m, WHEELSET.journal_half_distance_m


@pytest.mark.parametrize("half_length_m", [1.09, 1.0682099901375905])
def test_the_mesh_spans_the_whole_axle_and_carries_its_mass(half_length_m):
    """Also for ends whose rounding to the break-point precision lands inside the axle (they were lost)."""
    stations = (-half_length_m, *WHEELSET.stations_m[1:-1], half_length_m)
    wheelset = dataclasses.replace(WHEELSET, stations_m=stations)
    _, mass, nodes, _ = wheelset_matrices(wheelset, 0.02)
    assert nodes[0] == pytest.approx(-half_length_m, abs=1e-12) and nodes[-1] == pytest.approx(half_length_m, abs=1e-12)
    translation = np.zeros(mass.shape[0])
    translation[0::2] = 1.0                   # unit vertical displacement of every node (DOFs: w, theta per node)
    assert translation @ mass @ translation == pytest.approx(wheelset.total_mass_kg, rel=1e-10)


def test_rigid_modes_are_zero_frequency_modes_of_the_stiffness():
    stiffness, mass, _, _ = wheelset_matrices(WHEELSET, 0.02)
    # without the canonical replacement the eigensolver itself finds exactly two ~0 Hz modes
    omega2, _ = lowest_modes(stiffness, mass, n_modes=3)
    assert np.all(np.sqrt(np.abs(omega2[:2])) / (2 * np.pi) < 1e-2) and np.sqrt(omega2[2]) / (2 * np.pi) > 50
    basis = wheelset_basis(element_size_m=0.02, n_modes=6)
    assert basis.mode_classes[:2] == ["rigid_body", "rigid_body"] and basis.frequencies_hz[:2].tolist() == [0.0, 0.0]
    assert set(basis.mode_classes[2:]) == {"vertical_bending"}


@pytest.mark.parametrize("elastic", [True, False])
def test_total_mass_and_roll_inertia_from_rigid_mode_normalisation(elastic):
    """Mass-normalised translation u_z = c: M = 1/c^2; roll u_z = theta y: J = 1/theta^2."""
    basis = wheelset_basis(elastic=elastic, n_modes=2)
    wheels = basis.shapes_at("wheels", "z")  # rows: right (y = -b), left (y = +b)
    mass = 1 / wheels[0, 0] ** 2
    roll = (2 * B / (wheels[1, 1] - wheels[0, 1])) ** 2
    # against the independent sum of the parts (axle integrals + lumped masses): exact to round-off
    assert mass == pytest.approx(WHEELSET.total_mass_kg, rel=1e-10)
    assert roll == pytest.approx(WHEELSET.roll_inertia_kg_m2, rel=1e-10)
    # against Zhai's totals (the file's part values are rounded to 0.01 kg / 0.01 kg m^2)
    assert mass == pytest.approx(1400.0, rel=1e-5) and roll == pytest.approx(915.0, rel=2e-5)
    np.testing.assert_allclose(wheels[:, 0], wheels[0, 0])  # translation: uniform
    np.testing.assert_allclose(basis.shapes_at("axle", "z")[:, 1], basis.coordinates[:, 1] / np.sqrt(roll), atol=1e-14)


def transfer_matrix_frequencies(wheelset, f_max_hz):
    """Free-free natural frequencies of the wheelset by the transfer-matrix method (independent of the FE).

    State y = (w, psi, M, V) along the axle with V = kGA (w' - psi), M = EI psi'; harmonic motion:
    w' = psi + V/kGA, psi' = M/EI, M' = -V - rhoI w^2 psi, V' = -rhoA w^2 w, so each uniform segment
    transfers y by expm(A L) exactly. A point mass m and rotary inertia J make V jump by -m w^2 w
    and M by -J w^2 psi. Free ends: M = V = 0 at both ends, so det T[2:4, 0:2](omega) = 0.
    """
    stations = np.array(wheelset.stations_m)
    points = {round(-B, 9): (wheelset.wheel_mass_kg, wheelset.wheel_diametral_inertia_kg_m2),
              round(B, 9): (wheelset.wheel_mass_kg, wheelset.wheel_diametral_inertia_kg_m2),
              round(-D_W, 9): (wheelset.axle_box_mass_kg, 0.0), round(D_W, 9): (wheelset.axle_box_mass_kg, 0.0)}
    breaks = np.unique(np.r_[stations, list(points)])
    e, g, rho, kappa = (wheelset.youngs_modulus_Pa, wheelset.shear_modulus_Pa, wheelset.density_kg_m3,
                        wheelset.shear_coefficient)

    def determinant(omega):
        transfer = np.eye(4)
        for start, end in zip(breaks[:-1], breaks[1:]):
            mass, inertia = points.get(round(start, 9), (0.0, 0.0))
            jump = np.eye(4)
            jump[3, 0], jump[2, 1] = -mass * omega**2, -inertia * omega**2
            d = wheelset.diameters_m[np.searchsorted(stations, (start + end) / 2) - 1]
            area, second = np.pi * d**2 / 4, np.pi * d**4 / 64
            a = np.array([[0, 1, 0, 1 / (kappa * g * area)], [0, 0, 1 / (e * second), 0],
                          [0, -rho * second * omega**2, 0, -1], [-rho * area * omega**2, 0, 0, 0]])
            transfer = scipy.linalg.expm(a * (end - start)) @ jump @ transfer
        return np.linalg.det(transfer[2:4, 0:2])

    grid = 2 * np.pi * np.arange(1.0, f_max_hz, 1.0)
    values = np.array([determinant(w) for w in grid])
    roots = [brentq(determinant, grid[i], grid[i + 1], xtol=1e-12, rtol=1e-14)
             for i in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))]
    return np.array(roots) / (2 * np.pi)


@pytest.mark.slow
def test_elastic_bending_frequencies_match_transfer_matrix():
    exact = transfer_matrix_frequencies(WHEELSET, 2200.0)
    assert exact.size >= 6 and 60 < exact[0] < 90  # first symmetric bending of this wheelset: ~72 Hz
    coarse, fine = (wheelset_basis(element_size_m=h, n_modes=2 + exact.size).frequencies_hz[2:] for h in (0.02, 0.01))
    # O(h^2) convergence: Richardson's estimate of the fine error is (coarse - fine)/3; FE is an upper bound
    assert np.all(fine >= exact * (1 - 1e-9))
    assert np.all(fine - exact <= 1.5 * (coarse - fine) / 3 + 1e-8 * exact)
    np.testing.assert_allclose(fine, exact, rtol=1e-4)


def test_rigid_option_gives_the_rigid_modes_only():
    rigid = wheelset_basis(elastic=False)
    elastic = wheelset_basis(elastic=True, n_modes=4)
    assert rigid.n_modes == 2 and rigid.mode_classes == ["rigid_body"] * 2
    assert rigid.frequencies_hz.tolist() == [0.0, 0.0] and rigid.metadata["model"] == "rigid"
    np.testing.assert_allclose(rigid.shapes, elastic.shapes[:, :, :2], atol=1e-15)  # same mass data
    assert wheelset_basis(elastic=False, f_max_hz=500.0).n_modes == 2
    with pytest.raises(InputError, match=r"n_modes: must not exceed the model's 2 free DOFs, got 3"):
        wheelset_basis(elastic=False, n_modes=3)


def test_node_sets():
    basis = wheelset_basis(n_modes=3)
    y = basis.coordinates[:, 1]
    np.testing.assert_allclose(y[basis.node_sets["wheels"]], [-B, B], atol=1e-12)
    np.testing.assert_allclose(y[basis.node_sets["journals"]], [-D_W, D_W], atol=1e-12)
    assert basis.node_sets["axle"].size == y.size and np.all(np.diff(y) > 0)
    assert y[0] == pytest.approx(WHEELSET.stations_m[0]) and y[-1] == pytest.approx(WHEELSET.stations_m[-1])
    assert np.all(basis.shapes[:, :2, :] == 0)  # vertical bending only


@pytest.mark.parametrize("old, new, message", [
    ("mass_kg = 342.06", "mass_kg = 300.0", r"totals\.mass_kg: the parts sum to"),
    ("stations_m = [-1.09, -0.86", "stations_m = [-0.80, -0.86", r"axle\.stations_m: must be a strictly increasing"),
    ("diameters_m = [0.130, 0.200, 0.180, 0.200, 0.130]", "diameters_m = [0.13, 0.2]", r"axle\.diameters_m: needs one"),
    ("journal_half_distance_m = 0.978", "journal_half_distance_m = 1.2",
     r"journal_half_distance_m: \+-1\.2 m must lie"),
    ("shear_coefficient = 0.886", "shear_coefficient = 1.3", r"axle\.shear_coefficient: must lie in \(0, 1\)"),
    ("density_kg_m3 = 7850.0", "", r"axle\.density_kg_m3: required field is missing"),
])
def test_bad_wheelset_file_names_the_field(tmp_path, old, new, message):
    text = open(WHEELSET.source_file).read()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(InputError, match=message):
        load_wheelset(path)


def test_bad_mesh_and_request():
    with pytest.raises(InputError, match=r"element_size_m: must be > 0"):
        wheelset_basis(element_size_m=0.0, n_modes=3)
    with pytest.raises(InputError, match=r"element_size_m: must not exceed the axle length"):
        wheelset_basis(element_size_m=5.0, n_modes=3)
    with pytest.raises(InputError, match=r"n_modes / f_max_hz: give exactly one"):
        wheelset_basis(n_modes=3, f_max_hz=100.0)
    with pytest.raises(InputError, match=r"vehicles file: not found: 'tgv'"):
        wheelset_basis("tgv", n_modes=3)
