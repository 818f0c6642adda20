"""Pad support on the solid FE rail (`cvts_mbs.modal.solid`): point (one foot-bottom node) and patch (one spring on
the pressure-weighted mean displacement of a rectangle of the foot bottom) against an independent computation.

The modal side is the package's basis: the half section (symmetric family about y = 0, solved by quarter problems
about x = L/2 and mirrored) with all its modes, and the modal sum with the pad coupling G = Phi_p^T diag(shares)
Phi_p from the basis' pad rows (the frequency solver's `RailReceptance` forms the same G). The reference is the
unsplit full-section FE model (`solid_rail_matrices`) with the pad springs assembled on its nodes' u_z DOFs, found
by their coordinates, and one sparse complex solve per frequency. With every mode kept the two are the same
discrete model, so they agree to the eigen solution's round-off (measured 4e-11 point, 1.5e-11 patch;
asserted 1e-8); the pads change the receptance by 2.8 % and more."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from cvts_mbs.errors import InputError
from cvts_mbs.modal import profiles, solid
from cvts_mbs.modal.solid import foot_patch_weights, solid_rail_basis, solid_rail_matrices

#: A rail short enough for all modes by dense LAPACK: 0.2 m, two 0.1 m elements (node layers 0.05 m apart),
#: the coarsest section mesh; pads on the node layers at 0.05 and 0.15 m, the load at midspan.
LENGTH_M, ELEMENT_M, SECTION_M = 0.2, 0.1, 0.02
PADS_M = (0.05, 0.15)
PATCH_M = (0.03, 0.04)
#: Pad stiffness with a loss factor (the only damping: the rail's modal damping is 0 here), N/m: stiff enough to
#: change the receptance of this short, stiff rail by several per cent.
PAD_STIFFNESS_N_M = 5.0e9 * (1 + 0.25j)
FREQ_HZ = np.array([300.0, 2000.0, 6000.0])


def full_model_receptance(support, basis):
    """u_z / F_z at the railhead at midspan of the unsplit full-section model with the pad springs, (n_f,) m/N."""
    rail = solid_rail_matrices("chn60", LENGTH_M, "pinned", ELEMENT_M, SECTION_M)
    tree = cKDTree(rail.nodes)

    def uz_dof(points):
        distance, node = tree.query(np.atleast_2d(points))
        assert distance.max() < 1e-9
        return 3 * node + 2

    n = rail.n_dof
    springs = sp.csr_matrix((n, n))
    for k, x in enumerate(PADS_M):
        if support == "point":
            dofs, weights = uz_dof([x, 0.0, 0.0]), np.ones(1)
        else:
            rows, weights = foot_patch_weights(rail_section(), basis_layers(), x, *PATCH_M)
            y = rail_section().nodes[rows[:, 1], 0] * np.where(rows[:, 2] == 1, -1.0, 1.0)
            dofs = uz_dof(np.column_stack([basis_layers()[rows[:, 0]], y, rail_section().nodes[rows[:, 1], 1]]))
        vector = sp.csr_matrix((weights, (dofs, np.zeros(dofs.size, int))), shape=(n, 1))
        springs = springs + vector @ vector.T
    load = np.zeros(n)
    load[uz_dof(basis.coordinates[basis.node_sets["railhead"][2]])] = 1.0
    free = rail.free_dofs
    out = []
    for f in FREQ_HZ:
        dynamic = (rail.stiffness + PAD_STIFFNESS_N_M * springs - (2 * np.pi * f) ** 2 * rail.mass)[free][:, free]
        out.append(spla.spsolve(dynamic.tocsc(), load[free].astype(complex)) @ load[free])
    return np.array(out)


def rail_section():
    return profiles.section_mesh("chn60", SECTION_M, half=True)


def basis_layers():
    return np.arange(2 * round(LENGTH_M / ELEMENT_M) + 1) * ELEMENT_M / 2


def modal_receptance(basis, pad_stiffness_N_m):
    """The modal sum at the railhead at midspan with the pads' coupling, (n_f,) m/N: phi_c^T (diag(omega_r^2) -
    omega^2 I + k G)^-1 phi_c, G = Phi_p^T diag(shares) Phi_p from the basis' pad rows (mass-normalised modes)."""
    pads = np.concatenate([basis.node_sets[f"pad_{k}"] for k in range(len(PADS_M))])
    shares = np.concatenate([np.full(basis.node_sets[f"pad_{k}"].size, 1.0 / basis.node_sets[f"pad_{k}"].size)
                             for k in range(len(PADS_M))])
    coupling = basis.shapes[pads, 2].T @ (shares[:, None] * basis.shapes[pads, 2])
    head = basis.shapes[basis.node_sets["railhead"][2], 2]
    return np.array([head @ np.linalg.solve(np.diag(basis.omega_rad_s ** 2 - (2 * np.pi * f) ** 2)
                                            + pad_stiffness_N_m * coupling, head.astype(complex)) for f in FREQ_HZ])


@pytest.mark.parametrize("support", ["point", "patch"])
def test_pad_support_is_a_spring_on_the_fe_nodes(support, monkeypatch):
    """Point: the pad is one spring on the foot-bottom centre node's u_z; patch: one spring on sum_i w_i u_z,i of
    the patch nodes (k w w^T). All modes of the half-section basis reproduce the unsplit model's receptance to
    1e-8; the pad changes it by more than 1 % (the test could fail)."""
    monkeypatch.setattr(solid, "DENSE_MAX_DOFS", 2000)
    extra = {} if support == "point" else {"pad_patch_m": PATCH_M}
    basis = solid_rail_basis("chn60", LENGTH_M, "pinned", ELEMENT_M, SECTION_M, f_max_hz=1e9, half=True,
                             pad_positions_m=PADS_M, support=support, **extra)
    assert basis.metadata["families"][0]["n_modes_kept"] == basis.metadata["families"][0]["n_free_dof"]
    np.testing.assert_allclose(basis.coordinates[basis.node_sets["railhead"][2], 0], LENGTH_M / 2, atol=1e-12)
    for k, x in enumerate(PADS_M):
        assert basis.node_sets[f"pad_{k}"].size == 1
        np.testing.assert_allclose(basis.coordinates[basis.node_sets[f"pad_{k}"][0]], [x, 0.0, 0.0], atol=1e-12)
    reference = full_model_receptance(support, basis)
    np.testing.assert_allclose(modal_receptance(basis, PAD_STIFFNESS_N_M), reference, rtol=1e-8)
    assert np.all(np.abs(modal_receptance(basis, 0.0) - reference) > 0.01 * np.abs(reference))


@pytest.mark.parametrize("section_m, x_m", [(0.02, 0.30), (0.02, 0.327), (0.012, 0.3123)])
def test_patch_weights_are_the_uniform_pressure_on_the_rectangle(section_m, x_m):
    """The patch's nodes lie on the foot bottom (z = 0) in the elements the rectangle touches, and its weights are
    the consistent load of a uniform pressure: for the straight quadratic edges and Lagrange shape functions, sum_i
    w_i f(x_i, y_i) is the rectangle's mean of f for f of degree <= 2 in x and in y, so the weights' sum, centroid
    and second moments are 1, (x_m, 0), a^2 / 12 and b^2 / 12 exactly (to round-off), whatever the mesh."""
    section = profiles.section_mesh("chn60", section_m, half=True)
    element = 0.05
    layers = np.arange(25) * element / 2
    length, width = 0.02, 0.02
    rows, weights = foot_patch_weights(section, layers, x_m, length, width)
    x = layers[rows[:, 0]]
    y = section.nodes[rows[:, 1], 0] * np.where(rows[:, 2] == 1, -1.0, 1.0)
    assert np.all(np.isin(rows[:, 1], section.node_sets["foot_bottom"]))
    np.testing.assert_allclose(section.nodes[rows[:, 1], 1], 0.0, atol=1e-12)
    assert np.all(np.abs(x - x_m) <= length / 2 + element) and np.all(np.abs(y) <= width / 2 + 4 * section_m)
    np.testing.assert_allclose([weights.sum(), weights @ x, weights @ y], [1.0, x_m, 0.0], atol=1e-12)
    np.testing.assert_allclose([weights @ (x - x_m) ** 2, weights @ y ** 2, weights @ ((x - x_m) * y)],
                               [length ** 2 / 12, width ** 2 / 12, 0.0], rtol=1e-9, atol=1e-15)
    assert np.unique(rows, axis=0).shape[0] == rows.shape[0]


@pytest.mark.parametrize("support, patch, rule", [
    ("patch", None, "required for support = 'patch'"),
    ("point", (0.02, 0.02), "only with support = 'patch'"),
    ("patch", (0.02,), "must be (length_m, width_m)"),
    ("patch", (0.02, -0.01), "must be (length_m, width_m)"),
    ("patch", (0.2, 0.02), "length_m <= pad_length_m"),
    ("patch", (0.02, 0.3), "width_m <= the foot width"),
    ("patch", (0.02, float("nan")), "pad_patch_m"),
])
def test_bad_patch_is_a_one_line_input_error(support, patch, rule):
    with pytest.raises(InputError, match="pad_patch_m") as error:
        solid_rail_basis("chn60", 0.6, "pinned", 0.1, 0.02, n_modes=4, half=True, pad_positions_m=[0.3],
                         support=support, pad_patch_m=patch)
    assert rule in str(error.value) and "\n" not in str(error.value)


def test_patch_must_lie_on_the_rail():
    with pytest.raises(InputError, match="pad_patch_m: each patch"):
        solid_rail_basis("chn60", 0.6, "pinned", 0.1, 0.02, n_modes=4, half=True, pad_positions_m=[0.005],
                         support="patch", pad_patch_m=(0.02, 0.02))
