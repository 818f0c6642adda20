"""Timoshenko beam rail: element, closed-form frequencies, convergence, normalisation, node sets, input."""

import numpy as np
import pytest
from scipy.optimize import brentq

from cvts_mbs.errors import InputError
from cvts_mbs.modal.beam import (beam_rail_basis, beam_rail_matrices, lowest_modes, timoshenko_element_matrices)
from cvts_mbs.modal.rails import load_rail

CHN60 = load_rail("chn60")
E, G = CHN60.youngs_modulus_Pa, CHN60.shear_modulus_Pa
MASS = CHN60.mass_per_length_kg_m
RHO = MASS / CHN60.area_m2  # the beam's density: mass per length / area


def plane_values(plane):
    """EI, kappa G A, rho A, rho I of CHN60 in one plane."""
    second = CHN60.second_moment_vertical_m4 if plane == "vertical" else CHN60.second_moment_lateral_m4
    kappa = CHN60.shear_coefficient_vertical if plane == "vertical" else CHN60.shear_coefficient_lateral
    return E * second, kappa * G * CHN60.area_m2, MASS, RHO * second


def plane_frequencies(basis, plane):
    return basis.frequencies_hz[[c == f"{plane}_bending" for c in basis.mode_classes]]


# ---------------------------------------------------------------------------------------------- element

@pytest.mark.parametrize("length", [0.01, 0.03, 0.5, 3.0])
def test_element_stiffness_is_the_closed_form_timoshenko_matrix(length):
    ei, kga, rho_a, rho_i = plane_values("vertical")
    stiffness, _ = timoshenko_element_matrices(length, ei, kga, rho_a, rho_i)
    phi, ell = 12 * ei / (kga * length**2), length
    closed = ei / ((1 + phi) * ell**3) * np.array([
        [12, 6 * ell, -12, 6 * ell], [6 * ell, (4 + phi) * ell**2, -6 * ell, (2 - phi) * ell**2],
        [-12, -6 * ell, 12, -6 * ell], [6 * ell, (2 - phi) * ell**2, -6 * ell, (4 + phi) * ell**2]])
    # exact quadrature of polynomials: equal to round-off
    np.testing.assert_allclose(stiffness[0], closed, rtol=1e-12, atol=1e-12 * np.abs(closed).max())


@pytest.mark.parametrize("length", [0.05, 3.0, 300.0])  # stubby (shear-dominated) .. very slender
def test_one_element_cantilever_tip_deflection_is_exact_no_locking(length):
    # the element's shape functions solve the static Timoshenko equations: a single element gives the
    # exact tip deflection P L^3 / (3 EI) + P L / (kappa G A) at every slenderness (no shear locking)
    ei, kga, rho_a, rho_i = plane_values("vertical")
    stiffness, _ = timoshenko_element_matrices(length, ei, kga, rho_a, rho_i)
    tip = np.linalg.solve(stiffness[0][2:, 2:], [1.0, 0.0])[0]
    exact = length**3 / (3 * ei) + length / kga
    assert tip == pytest.approx(exact, rel=1e-9)


def test_element_mass_reproduces_rigid_motion_inertia():
    # translation: int rho A ds; rotation about node 1: int rho A s^2 ds + rho I L (shape functions
    # reproduce rigid motions exactly)
    length, (ei, kga, rho_a, rho_i) = 0.4, plane_values("vertical")
    _, mass = timoshenko_element_matrices(length, ei, kga, rho_a, rho_i)
    translation, rotation = np.array([1.0, 0, 1.0, 0]), np.array([0.0, 1.0, length, 1.0])
    assert translation @ mass[0] @ translation == pytest.approx(rho_a * length, rel=1e-13)
    assert rotation @ mass[0] @ rotation == pytest.approx(rho_a * length**3 / 3 + rho_i * length, rel=1e-13)


# ------------------------------------------------------------------------- closed-form frequencies

def slender_rail(tmp_path):
    """A rail file with tiny second moments: r = sqrt(I/A) ~ 1e-4 m, L/r ~ 3e4 (Euler-Bernoulli limit)."""
    original = open(CHN60.source_file).read()
    text = original.replace("3.217e-5", "1e-10").replace("0.524e-5", "2e-10")
    assert text.count("e-10") == 2
    path = tmp_path / "slender.toml"
    path.write_text(text)
    return path


CLAMPED_ROOTS = [brentq(lambda x: np.cos(x) * np.cosh(x) - 1, (n + 0.5) * np.pi - 0.5, (n + 0.5) * np.pi + 0.5)
                 for n in range(1, 6)]


def test_clamped_roots_are_the_textbook_values():
    np.testing.assert_allclose(CLAMPED_ROOTS[:3], [4.7300, 7.8532, 10.9956], atol=1e-4)


@pytest.mark.parametrize("ends", ["fixed", "pinned", "free"])
def test_euler_bernoulli_limit_closed_form(tmp_path, ends):
    """f_n = (beta_n L)^2 / (2 pi L^2) sqrt(EI / m) for a slender beam, both planes."""
    length = 3.0
    basis = beam_rail_basis(slender_rail(tmp_path), length_m=length, ends=ends, element_size_m=0.03, n_modes=20)
    roots = np.array([n * np.pi for n in range(1, 6)] if ends == "pinned" else CLAMPED_ROOTS)
    for plane, second_moment in (("vertical", 1e-10), ("lateral", 2e-10)):
        kappa = CHN60.shear_coefficient_vertical if plane == "vertical" else CHN60.shear_coefficient_lateral
        exact = roots**2 / (2 * np.pi * length**2) * np.sqrt(E * second_moment / MASS)
        found = plane_frequencies(basis, plane)[:5]
        # Timoshenko vs Euler-Bernoulli: relative shift ~ (beta r)^2 (1 + E/(kappa G)) / 2 to first order
        # (measured: 5.1e-8 for pinned mode 1, formula 5.3e-8); allow twice that, plus 1e-7 for the
        # h^4 discretisation error of the cubic element (< 1e-8 here)
        beta_r2 = (roots / length) ** 2 * second_moment / CHN60.area_m2
        assert np.all(np.abs(found / exact - 1) <= beta_r2 * (1 + E / (kappa * G)) + 1e-7)
    if ends == "free":
        rigid = basis.frequencies_hz[np.array(basis.mode_classes) == "rigid_body"]
        assert rigid.size == 4 and np.all(rigid == 0.0)


def timoshenko_pinned_branches(plane, length, n_max):
    """Exact frequencies (n_max + 1, 2) of a simply supported Timoshenko beam, Hz, both branches.

    With w = W sin(k x), psi = Psi cos(k x), k = n pi / L, the Timoshenko equations give
    (kGA k^2 - rhoA w^2)(EI k^2 + kGA - rhoI w^2) - (kGA k)^2 = 0, a quadratic in w^2 (two branches).
    n = 0 has only the pure shear mode w = 0, psi = const at w^2 = kGA / rhoI (stored as branch 2).
    """
    ei, kga, rho_a, rho_i = plane_values(plane)
    k = np.arange(n_max + 1) * np.pi / length
    a, b = rho_a * rho_i, -(kga * k**2 * rho_i + rho_a * (ei * k**2 + kga))
    c = kga * k**2 * (ei * k**2 + kga) - (kga * k) ** 2
    root = np.sqrt(b**2 - 4 * a * c)
    return np.sqrt(np.column_stack([(-b - root) / (2 * a), (-b + root) / (2 * a)])) / (2 * np.pi)


def timoshenko_pinned_exact(plane, length, f_max_hz):
    """All exact pinned-pinned frequencies up to f_max_hz, ascending, Hz."""
    branches = timoshenko_pinned_branches(plane, length, 400)
    f = np.sort(np.r_[branches[1:].ravel(), branches[0, 1]])
    return f[f <= f_max_hz]


def label_pinned_modes(basis, plane, length):
    """(n, branch) of each mode from its nodal deflection, which on a uniform mesh is sin(n pi x / L).

    Also returns the largest relative residual of that sine fit (the mode-shape check).
    """
    direction = "z" if plane == "vertical" else "y"
    x = basis.coordinates[basis.node_sets["running_surface"], 0]
    w = basis.shapes_at("running_surface", direction)
    sines = np.sin(np.outer(x, np.arange(1, x.size)) * np.pi / length)
    n = 1 + np.argmax(np.abs(sines.T @ w), axis=0)
    chosen = sines[:, n - 1]
    fit = chosen * np.einsum("ij,ij->j", chosen, w) / np.einsum("ij,ij->j", chosen, chosen)
    norm = np.linalg.norm(w, axis=0)
    shear = norm < 1e-9 * norm.max()  # the n = 0 shear mode: no deflection
    n[shear] = 0
    residual = np.max(np.linalg.norm(w - fit, axis=0)[~shear] / norm[~shear])
    labels = []
    for mode, order in enumerate(n):
        labels.append((order, 2 if order == 0 or np.sum(n[:mode] == order) else 1))
    return labels, residual


@pytest.mark.slow
@pytest.mark.parametrize("plane", ["vertical", "lateral"])
def test_timoshenko_pinned_pinned_both_branches(plane):
    # the second branch starts at sqrt(kGA/rhoI)/2pi: 5.0 kHz vertical, 14.4 kHz lateral
    length, f_max = 3.0, {"vertical": 8000.0, "lateral": 17000.0}[plane]
    exact = timoshenko_pinned_branches(plane, length, 400)
    count = timoshenko_pinned_exact(plane, length, f_max).size
    results = {}
    for h in (0.01, 0.005):
        basis = beam_rail_basis(length_m=length, ends="pinned", element_size_m=h, n_modes=count, planes=(plane,))
        labels, residual = label_pinned_modes(basis, plane, length)
        assert residual < 1e-8  # nodal deflections are exact sines
        results[h] = dict(zip(labels, plane_frequencies(basis, plane)))
    coarse, fine = results[0.01], results[0.005]
    assert set(fine) == set(coarse) and {b for _, b in fine} == {1, 2}  # both branches, same modes
    for (n, branch), f_fine in fine.items():
        f_exact = exact[n, branch - 1]
        # consistent-mass Rayleigh-Ritz: an upper bound; the error is O(h^2), so Richardson's
        # estimate of the fine mesh's error is (coarse - fine) / 3
        assert f_exact * (1 - 1e-12) <= f_fine <= coarse[(n, branch)] * (1 + 1e-12)
        assert f_fine - f_exact <= 1.5 * (coarse[(n, branch)] - f_fine) / 3 + 1e-9 * f_exact
        assert f_fine / f_exact - 1 < 3e-3  # h = 5 mm: below 0.3 % up to 17 kHz


def test_frequency_convergence_rate_is_two():
    """Fit log(error) against log(h) for pinned-pinned vertical modes 1, 4, 8: slope 2 (constant shear per element)."""
    length = 3.0
    exact = timoshenko_pinned_exact("vertical", length, 5000.0)
    sizes = length / np.array([25, 50, 100, 200])
    errors = np.array([plane_frequencies(beam_rail_basis(length_m=length, ends="pinned", element_size_m=h,
                                                         n_modes=8, planes=("vertical",)), "vertical")[[0, 3, 7]]
                       for h in sizes]) / exact[[0, 3, 7]] - 1
    for mode in range(3):
        rate = np.polyfit(np.log(sizes), np.log(errors[:, mode]), 1)[0]
        assert rate == pytest.approx(2.0, abs=0.1)
    assert np.max(errors[2]) < 3e-3  # the paper's element size 0.03 m: below 0.3 % up to mode 8 (~2.1 kHz)


# ----------------------------------------------------------------------------- normalisation, shapes

def test_modes_are_mass_orthonormal_and_diagonalise_k():
    model = beam_rail_matrices(length_m=3.0, ends="fixed", element_size_m=0.03)
    free = model.free_dofs
    stiffness, mass = model.stiffness[free][:, free], model.mass[free][:, free]
    omega2, modes = lowest_modes(stiffness, mass, n_modes=40)
    np.testing.assert_allclose(modes.T @ mass @ modes, np.eye(40), atol=1e-10)
    np.testing.assert_allclose(modes.T @ stiffness @ modes, np.diag(omega2), atol=1e-9 * omega2.max())


@pytest.mark.parametrize("ends, coefficient", [("fixed", 192.0), ("pinned", 48.0)])
def test_full_modal_sum_is_the_exact_midspan_flexibility(ends, coefficient):
    """sum_i phi_i(mid)^2 / omega_i^2 over all modes = L^3/(c EI) + L/(4 kGA) (c = 192 clamped, 48 pinned).

    Holds only for mass-normalised, complete modes; the element is exact for nodal loads, so the
    modal sum equals the Timoshenko closed form to round-off.
    """
    length = 3.0
    n_free = beam_rail_matrices(length_m=length, ends=ends, element_size_m=0.03, planes=("vertical",)).free_dofs.size
    basis = beam_rail_basis(length_m=length, ends=ends, element_size_m=0.03, n_modes=n_free, planes=("vertical",))
    mid = np.argmin(np.abs(basis.coordinates[basis.node_sets["running_surface"], 0] - length / 2))
    phi = basis.shapes_at("running_surface", "z")[mid]
    ei, kga, _, _ = plane_values("vertical")
    assert np.sum(phi**2 / basis.omega_rad_s**2) == pytest.approx(length**3 / (coefficient * ei) + length / (4 * kga),
                                                                  rel=1e-8)


def test_basis_matches_matrices_and_classes():
    basis = beam_rail_basis(length_m=3.0, ends="fixed", element_size_m=0.03, n_modes=20)
    assert np.all(np.diff(basis.frequencies_hz) >= 0)
    for plane, direction, other in (("vertical", 2, 1), ("lateral", 1, 2)):
        model = beam_rail_matrices(length_m=3.0, ends="fixed", element_size_m=0.03, planes=(plane,))
        free = model.free_dofs
        omega2, _ = lowest_modes(model.stiffness[free][:, free], model.mass[free][:, free], n_modes=20)
        found = plane_frequencies(basis, plane)
        np.testing.assert_allclose(found, np.sqrt(omega2[:found.size]) / (2 * np.pi), rtol=1e-10)
        modes = np.array(basis.mode_classes) == f"{plane}_bending"
        assert np.all(basis.shapes[:, other, modes] == 0)
        assert np.all(np.abs(basis.shapes[:, direction, modes]).max(axis=0) > 0)
    assert np.all(basis.shapes[:, 0, :] == 0)


def test_node_sets_coordinates_and_pads():
    length, size = 3.0, 0.03
    basis = beam_rail_basis(length_m=length, element_size_m=size, n_modes=6, pad_positions_m=[0.6, 1.5],
                            support="surface", pad_length_m=0.15)
    n_nodes = round(length / size) + 1
    sets = basis.node_sets
    np.testing.assert_array_equal(sets["running_surface"], sets["railhead"])
    heights = {"railhead_edge": CHN60.height_m, "railhead": CHN60.height_m, "web": CHN60.height_m / 2,
               "foot": 0.0, "foot_edge": 0.0}
    for name, z in heights.items():
        points = basis.coordinates[sets[name]]
        assert sets[name].size == n_nodes
        np.testing.assert_allclose(points[:, 0], np.linspace(0, length, n_nodes), atol=1e-12)
        np.testing.assert_allclose(points[:, 2], z)
        # a beam section is rigid: every section point moves with the beam axis
        np.testing.assert_array_equal(basis.shapes[sets[name]], basis.shapes[sets["railhead"]])
    assert basis.coordinates[sets["foot_edge"], 1] == pytest.approx(CHN60.foot_width_m / 2)
    assert basis.coordinates[sets["railhead_edge"], 1] == pytest.approx(CHN60.head_width_m / 2)
    for name, centre in (("pad_0", 0.6), ("pad_1", 1.5)):
        x = basis.coordinates[sets[name], 0]
        np.testing.assert_allclose(x, centre + size * np.arange(-2, 3), atol=1e-12)  # |x - c| <= 0.075 m
        assert np.all(np.isin(sets[name], sets["foot"]))
    point = beam_rail_basis(length_m=length, element_size_m=size, n_modes=6, pad_positions_m=[0.61], support="point")
    assert point.coordinates[point.node_sets["pad_0"], 0] == pytest.approx([0.6])


def test_input_hash_tracks_inputs():
    a = beam_rail_basis(length_m=1.0, element_size_m=0.1, n_modes=4)
    b = beam_rail_basis(length_m=1.0, element_size_m=0.1, n_modes=4)
    c = beam_rail_basis(length_m=1.0, element_size_m=0.1, n_modes=4, ends="pinned")
    assert a.metadata["input_hash"] == b.metadata["input_hash"] != c.metadata["input_hash"]
    assert a.metadata["section"]["kappa"] == {"vertical": 0.4, "lateral": 0.55}


def test_f_max_returns_all_modes_below_it():
    every = beam_rail_basis(length_m=3.0, element_size_m=0.03, n_modes=120)
    cut = beam_rail_basis(length_m=3.0, element_size_m=0.03, f_max_hz=4000.0)
    expected = every.frequencies_hz[every.frequencies_hz <= 4000.0]
    assert cut.n_modes == expected.size > 24  # the Sturm count finds them all, none above
    np.testing.assert_allclose(cut.frequencies_hz, expected, rtol=1e-10)


# ------------------------------------------------------------------------------------------- input

@pytest.mark.parametrize("kwargs, message", [
    ({"length_m": 0.0}, r"length_m: must be > 0, got 0\.0"),
    ({"length_m": -3.0}, r"length_m: must be > 0"),
    ({"element_size_m": 0.0}, r"element_size_m: must be > 0"),
    ({"element_size_m": -0.01}, r"element_size_m: must be > 0"),
    ({"element_size_m": 4.0}, r"element_size_m: must not exceed length_m \(3 m\), got 4"),
    ({"n_modes": 10_000}, r"n_modes: must not exceed the model's 396 free DOFs, got 10000"),
    ({"n_modes": 2.5}, r"n_modes: must be a positive integer, got 2\.5"),
    ({"n_modes": None}, r"n_modes / f_max_hz: give exactly one"),
    ({"f_max_hz": -1.0, "n_modes": None}, r"f_max_hz: must be > 0"),
    ({"profile": "uic99"}, r"rails file: not found: 'uic99'"),
    ({"ends": "clamped"}, r"ends: must be one of fixed, free, pinned, periodic; got 'clamped'"),
    ({"support": "line"}, r"support: must be one of point, surface; got 'line'"),
    ({"planes": ("vertical", "torsion")}, r"planes: must be one of vertical, lateral; got 'torsion'"),
    ({"pad_positions_m": [3.5]}, r"pad_positions_m: must lie in \[0, 3\] m"),
    ({"pad_positions_m": [0.05], "support": "surface"}, r"pad 0 at 0\.05 m extends beyond the rail"),
    ({"pad_positions_m": [1.515], "support": "surface", "pad_length_m": 0.01},
     r"pad_length_m: pad 0 at 1\.515 m covers no node"),
])
def test_bad_input_names_the_value(kwargs, message):
    arguments = {"length_m": 3.0, "element_size_m": 0.03, "n_modes": 5, **kwargs}
    with pytest.raises(InputError, match=message):
        beam_rail_basis(**arguments)
