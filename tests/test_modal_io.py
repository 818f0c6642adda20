"""Modal basis files, the basis cache, and the ANSYS / Abaqus import round trips."""

import numpy as np
import pytest
import scipy.linalg
from skfem import Basis, BilinearForm, ElementHex1, ElementVector, MeshHex, asm
from skfem.helpers import dot
from skfem.models.elasticity import lame_parameters, linear_elasticity

from cvts_mbs.errors import InputError
from cvts_mbs.exudyn_adapter import basis_from_abaqus, basis_from_ansys
from cvts_mbs.modal import cache
from cvts_mbs.modal.basis import ModalBasis
from cvts_mbs.modal.beam import beam_rail_basis
from cvts_mbs.modal.imported import write_abaqus_files, write_ansys_files


def test_save_load_round_trip(tmp_path):
    basis = beam_rail_basis(length_m=1.2, element_size_m=0.1, n_modes=7, pad_positions_m=[0.3, 0.9])
    path = tmp_path / "rail.h5"
    basis.save(path)
    loaded = ModalBasis.load(path)
    np.testing.assert_array_equal(loaded.frequencies_hz, basis.frequencies_hz)
    np.testing.assert_array_equal(loaded.shapes, basis.shapes)
    np.testing.assert_array_equal(loaded.coordinates, basis.coordinates)
    assert loaded.mode_classes == basis.mode_classes and loaded.metadata == basis.metadata
    assert loaded.node_sets.keys() == basis.node_sets.keys()
    for name in basis.node_sets:
        np.testing.assert_array_equal(loaded.node_sets[name], basis.node_sets[name])


# -------------------------------------------------------------------------------------------- cache

def counting(builder):
    calls = []

    def wrapped(**kwargs):
        calls.append(kwargs)
        return builder(**kwargs)

    wrapped.__qualname__ = builder.__qualname__
    return wrapped, calls


def test_second_request_loads_instead_of_recomputing(tmp_path):
    builder, calls = counting(beam_rail_basis)
    inputs = {"length_m": 1.0, "element_size_m": 0.1, "n_modes": 5}
    first = cache.cached_basis(builder, inputs, cache_dir=tmp_path)
    second = cache.cached_basis(builder, inputs, cache_dir=tmp_path)
    assert len(calls) == 1
    np.testing.assert_array_equal(first.shapes, second.shapes)
    assert cache.cache_file(builder, inputs, tmp_path).is_file()
    cache.cached_basis(builder, {**inputs, "n_modes": 6}, cache_dir=tmp_path)  # other inputs: a miss
    assert len(calls) == 2


def test_cache_key_follows_model_file_contents_and_env(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "env-cache"))
    model_file = tmp_path / "model.toml"
    model_file.write_text("a = 1\n")
    builder, calls = counting(beam_rail_basis)
    inputs = {"length_m": 1.0, "element_size_m": 0.1, "n_modes": 3}
    cache.cached_basis(builder, inputs, depends_on=[model_file])
    assert len(list((tmp_path / "env-cache").glob("*.h5"))) == 1  # default directory from the environment
    cache.cached_basis(builder, inputs, depends_on=[model_file])
    model_file.write_text("a = 2\n")  # edited model file: recompute
    cache.cached_basis(builder, inputs, depends_on=[model_file])
    assert len(calls) == 2


def test_unreadable_cache_entry_is_rebuilt(tmp_path):
    builder, calls = counting(beam_rail_basis)
    inputs = {"length_m": 1.0, "element_size_m": 0.1, "n_modes": 3}
    cache.cache_file(builder, inputs, tmp_path).parent.mkdir(parents=True, exist_ok=True)
    cache.cache_file(builder, inputs, tmp_path).write_bytes(b"not hdf5")
    basis = cache.cached_basis(builder, inputs, cache_dir=tmp_path)
    assert len(calls) == 1 and basis.n_modes == 3
    assert ModalBasis.load(cache.cache_file(builder, inputs, tmp_path)).n_modes == 3


# ------------------------------------------------------------------------------ ANSYS / Abaqus import

@pytest.fixture(scope="module")
def solid_bar():
    """A small steel bar, 0.4 x 0.04 x 0.06 m, 8-node hexahedra: nodes (n, 3), connectivity, K, M (3 DOFs/node)."""
    mesh = MeshHex.init_tensor(np.linspace(0, 0.4, 9), np.linspace(0, 0.04, 2), np.linspace(0, 0.06, 3))
    basis = Basis(mesh, ElementVector(ElementHex1()))
    assert np.array_equal(basis.nodal_dofs.T.ravel(), np.arange(3 * mesh.p.shape[1]))  # node-wise DOFs

    @BilinearForm
    def mass(u, v, _):
        return 7850.0 * dot(u, v)

    stiffness = asm(linear_elasticity(*lame_parameters(2.1e11, 0.3)), basis)
    return mesh.p.T, mesh.t.T, stiffness.tocsr(), asm(mass, basis).tocsr()


def reference_modes(stiffness, mass, fixed_nodes, n_modes):
    """Dense generalized eigen solution with the fixed nodes' DOFs removed."""
    n = stiffness.shape[0]
    free = np.setdiff1d(np.arange(n), (3 * np.asarray(fixed_nodes)[:, None] + np.arange(3)).ravel())
    values, vectors = scipy.linalg.eigh(stiffness[free][:, free].toarray(), mass[free][:, free].toarray())
    full = np.zeros((n, n_modes))
    full[free] = vectors[:, :n_modes]
    return np.sqrt(np.maximum(values[:n_modes], 0)) / (2 * np.pi), full


def write_ansys(directory, nodes, elements, stiffness, mass, order):
    """ANSYS exports (`write_ansys_files`) in the DOF order of node permutation ``order``, the nodal coordinates'
    lines shuffled and with decimal commas (as a German ANSYS writes them)."""
    paths = write_ansys_files(directory, nodes, stiffness, mass, {"Hex8": elements}, node_order=order, stem="bar")
    header, *lines = paths["nodes"].read_text().splitlines()
    shuffled = np.random.default_rng(1).permutation(len(lines))
    paths["nodes"].write_text("\n".join([header] + [lines[k].replace(".", ",") for k in shuffled]) + "\n")
    return paths


def write_abaqus(directory, nodes, elements, stiffness, mass):
    """Abaqus input file (one part) and COORDINATE-format matrices (`write_abaqus_files`)."""
    return write_abaqus_files(directory, nodes, stiffness, mass, {"Hex8": elements}, stem="bar")


@pytest.mark.parametrize("source", ["ansys", "abaqus"])
def test_import_round_trip(tmp_path, solid_bar, source):
    nodes, elements, stiffness, mass = solid_bar
    fixed = np.flatnonzero(nodes[:, 0] < 1e-12)  # clamped end face
    tip = np.flatnonzero(nodes[:, 0] > 0.4 - 1e-12)
    n_modes = 8
    if source == "ansys":
        order = np.random.default_rng(0).permutation(len(nodes))  # ANSYS's internal node order
        files = write_ansys(tmp_path, nodes, elements, stiffness, mass, order)
        basis = basis_from_ansys(files["mass"], files["stiffness"], files["nodes"], files["elements"],
                                 mapping_file=files["mapping"], n_modes=n_modes, node_sets={"tip": tip},
                                 fixed_nodes=fixed)
    else:
        files = write_abaqus(tmp_path, nodes, elements, stiffness, mass)
        basis = basis_from_abaqus(files["input"], files["mass"], files["stiffness"], n_modes=n_modes,
                                  node_sets={"tip": tip}, fixed_nodes=fixed)
    frequencies, modes = reference_modes(stiffness, mass, fixed, n_modes)
    np.testing.assert_allclose(basis.frequencies_hz, frequencies, rtol=1e-8)  # same matrices, exact I/O
    np.testing.assert_allclose(basis.coordinates, nodes[tip], atol=1e-15)
    reference = modes.reshape(len(nodes), 3, n_modes)[tip]
    sign = np.sign(np.sum(reference * basis.shapes, axis=(0, 1)))  # eigenvectors: defined up to sign
    np.testing.assert_allclose(basis.shapes * sign, reference, atol=1e-8 * np.abs(reference).max())
    assert basis.mode_classes == ["mixed"] * n_modes and basis.metadata["n_dof"] == 3 * (len(nodes) - fixed.size)


def test_free_import_finds_six_rigid_body_modes(tmp_path, solid_bar):
    nodes, elements, stiffness, mass = solid_bar
    files = write_abaqus(tmp_path, nodes, elements, stiffness, mass)
    basis = basis_from_abaqus(files["input"], files["mass"], files["stiffness"], n_modes=8)
    assert basis.mode_classes == ["rigid_body"] * 6 + ["mixed"] * 2
    assert basis.frequencies_hz[5] < 1e-3 * basis.frequencies_hz[6]
    assert basis.node_sets["all"].size == len(nodes)


def test_unreadable_files_raise_input_error_naming_the_file(tmp_path, solid_bar):
    nodes, elements, stiffness, mass = solid_bar
    files = write_abaqus(tmp_path, nodes, elements, stiffness, mass)
    garbage = tmp_path / "garbage.mtx"
    garbage.write_text("this is not a matrix\n")
    with pytest.raises(InputError, match=r"mass file: unreadable .*garbage\.mtx"):
        basis_from_abaqus(files["input"], garbage, files["stiffness"], n_modes=3)
    with pytest.raises(InputError, match=r"input file: not found: .*missing\.inp"):
        basis_from_abaqus(tmp_path / "missing.inp", files["mass"], files["stiffness"], n_modes=3)
    with pytest.raises(InputError, match=r"input file: unreadable .*garbage\.mtx"):
        basis_from_abaqus(garbage, files["mass"], files["stiffness"], n_modes=3)
    (tmp_path / "small").mkdir()
    small = write_abaqus(tmp_path / "small", nodes, elements, stiffness[:30, :30], mass[:30, :30])
    with pytest.raises(InputError, match=r"stiffness file: .*bar_STIFFNESS1\.mtx: matrix is \(30, 30\)"):
        basis_from_abaqus(files["input"], files["mass"], small["stiffness"], n_modes=3)
    ansys = write_ansys(tmp_path, nodes, elements, stiffness, mass, np.arange(len(nodes)))
    with pytest.raises(InputError, match=r"mapping file: unreadable .*garbage\.mtx"):
        basis_from_ansys(ansys["mass"], ansys["stiffness"], ansys["nodes"], mapping_file=garbage, n_modes=3)
    with pytest.raises(InputError, match=r"node indices must lie in \[0, 53\]"):
        basis_from_ansys(ansys["mass"], ansys["stiffness"], ansys["nodes"], mapping_file=ansys["mapping"],
                         n_modes=3, node_sets={"tip": [54]})
