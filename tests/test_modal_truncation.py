"""Modal truncation of the beam rail on point pads: the pad residual vectors of `beam_rail_basis`
(``pad_residual=True``) and the reduced rail against the unreduced model of the same mesh.

Track: validation/modal_truncation.py's case (CHN60, Vossloh 300 pads at the bay centres, pinned ends,
24 elements per bay, one 700 kg wheel on the linearised Hertz spring) on a 16-bay (10.08 m) rail, so
that the unreduced model (all 768 modes) is cheap. Rail damping modal, zeta = 0.02 (track file).
"""

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.linalg

from cvts_mbs import InputError
from cvts_mbs.modal.beam import (_pad_node_sets, _pad_residual_vectors, beam_rail_basis, beam_rail_matrices,
                                 lowest_modes)
from cvts_mbs.modal.basis import rail_blocks

_SCRIPT = Path(__file__).resolve().parents[1] / "validation" / "modal_truncation.py"
_spec = importlib.util.spec_from_file_location("modal_truncation", _SCRIPT)
truncation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(truncation)

N_BAYS = 16
FREQ_HZ = np.concatenate([[1.0], np.linspace(10.0, 4000.0, 400)])
#: Lowest f_max (of 5, 7.5, 10, 15, 20 kHz) at which the reduced beam rail meets the requirement
#: (validation/modal_truncation.py, 16 and 48 bays): with the contact and pad residuals.
REQUIRED_F_MAX_HZ = 10000.0


@pytest.fixture(scope="module")
def case():
    return truncation.beam_convergence.track_case(N_BAYS)


@pytest.fixture(scope="module")
def all_modes(case):
    return truncation.rail_basis(case, n_modes=truncation.n_free_dofs(case))


@pytest.fixture(scope="module")
def reference(case, all_modes):
    """Unreduced receptance (n_f, 2) and P/r at both contacts, zeta of the track file."""
    receptance, _ = truncation.contact_receptance(case, all_modes, FREQ_HZ, truncation.rail_damping_ratio())
    force = np.column_stack([truncation.beam_convergence.force_per_irregularity(case, FREQ_HZ, receptance[:, k])
                             for k in range(2)])
    return receptance, force


def max_errors(case, reference, correction, f_max_hz):
    """(P/r, receptance) max relative errors (2,) per contact of the reduced rail."""
    basis = truncation.rail_basis(case, correction, f_max_hz)
    receptance, _ = truncation.contact_receptance(case, basis, FREQ_HZ, truncation.rail_damping_ratio(),
                                                  residual=correction != "none")
    force = np.column_stack([truncation.beam_convergence.force_per_irregularity(case, FREQ_HZ, receptance[:, k])
                             for k in range(2)])
    return np.abs(force / reference[1] - 1).max(axis=0), np.abs(receptance / reference[0] - 1).max(axis=0)


def test_all_modes_are_the_unreduced_model(case, all_modes):
    """With zeta = 0 the all-mode `RailReceptance` equals the direct banded solve of the FE rail (no
    modes): both exact for the same K, M and pads, so only round-off differs (dense eigen solution of a
    stiffness with condition ~1e12: measured 3e-10; 1e-8)."""
    assert all_modes.n_modes == 2 * N_BAYS * truncation.ELEMENTS_PER_BAY
    check = truncation.all_mode_check(case, FREQ_HZ, all_modes)
    assert max(check.values()) < 1e-8


def test_pad_residual_vectors_are_ritz_modes_with_one_sine_pad_pattern_each(case):
    """Added vectors: M-orthonormal, diagonal K, M-orthogonal to the retained modes (round-off, 1e-10),
    pseudo-frequencies above f_max, one per coupling class: for point pads at the bay centres their pad
    displacements are each one sampled sine sin(n0 pi (p + 1/2) / P), n0 = 1 .. P (closed form of the
    aliasing classes of the pinned rail's sine modes), all n0 once."""
    f_max = 7500.0
    model = beam_rail_matrices(case.profile, case.length_m, "pinned", case.spacing_m / truncation.ELEMENTS_PER_BAY,
                               planes=("vertical",))
    free = model.free_dofs
    stiffness, mass = model.stiffness[free][:, free], model.mass[free][:, free]
    omega2, modes = lowest_modes(stiffness, mass, f_max_hz=f_max)
    full = np.zeros((model.stiffness.shape[0], omega2.size))
    full[free] = modes
    pad_sets = _pad_node_sets(model.node_x_m, case.pad_positions_m, "point", 0.15, case.length_m)
    omega2_pad, vectors = _pad_residual_vectors(model, full, pad_sets)
    y = vectors[free]
    np.testing.assert_allclose(y.T @ (mass @ y), np.eye(y.shape[1]), atol=1e-10)
    np.testing.assert_allclose(y.T @ (stiffness @ y), np.diag(omega2_pad), atol=1e-10 * omega2_pad.max())
    assert np.abs(modes.T @ (mass @ y)).max() < 1e-10
    assert omega2_pad.min() > (2 * np.pi * f_max) ** 2
    pad_rows = vectors[model.dofs["vertical"]["displacement"][np.concatenate(list(pad_sets.values()))]]
    orders = np.arange(1, N_BAYS + 1)
    sines = np.sin(np.outer(np.arange(N_BAYS) + 0.5, orders) * np.pi / N_BAYS)
    sines /= np.linalg.norm(sines, axis=0)
    cosine = np.abs(sines.T @ (pad_rows / np.linalg.norm(pad_rows, axis=0)))      # (n0, vector)
    assert y.shape[1] == N_BAYS
    np.testing.assert_allclose(cosine.max(axis=0), 1.0, atol=1e-9)
    assert sorted(orders[cosine.argmax(axis=0)]) == orders.tolist()


def test_pad_residual_keeps_the_block_structure(case):
    """The pad coupling G of the enriched basis has the natural modes' blocks (restricted to the natural
    modes the partition is unchanged) and each added vector joins exactly one block, the one of its class."""
    natural = truncation.rail_basis(case, "contact", 7500.0)
    enriched = truncation.rail_basis(case, "contact_pads", 7500.0)
    first = enriched.metadata["pad_residual_vectors"]["first_mode"]
    assert first == natural.n_modes
    np.testing.assert_allclose(enriched.frequencies_hz[:first], natural.frequencies_hz, rtol=1e-12)

    def blocks(basis):
        rows = np.vstack([basis.shapes_at(f"pad_{k}") for k in range(N_BAYS)])
        return rail_blocks(rows.T @ rows)

    natural_blocks = {tuple(b) for b in blocks(natural)}
    enriched_blocks = blocks(enriched)
    assert {tuple(b[b < first]) for b in enriched_blocks if np.any(b < first)} == natural_blocks
    added = [np.count_nonzero(b >= first) for b in enriched_blocks]
    assert max(added) == 1 and sum(added) == enriched.n_modes - first


def test_static_receptance_is_exact_with_contact_and_pad_residuals(case):
    """At omega = 0 (real pad stiffness) the reduced rail with both corrections is exact at any mode count:
    K^-1 B (the pads' static influence) lies in the enriched basis, and R adds the rest of the contact's
    static flexibility (Woodbury on the pad term). Reference: direct sparse solve (K + k B B^T) u = e_c.
    Round-off: 1e-9. With the contact residual alone the static pad response of the discarded modes is
    missing: measured 8e-4 (midspan) and 5e-3 (above the pad)."""
    k_pad = 5.0e7
    model = beam_rail_matrices(case.profile, case.length_m, "pinned", case.spacing_m / truncation.ELEMENTS_PER_BAY,
                               planes=("vertical",))
    free = model.free_dofs
    where = np.full(model.stiffness.shape[0], -1)
    where[free] = np.arange(free.size)
    def dof(x):
        return where[model.dofs["vertical"]["displacement"][np.rint(np.asarray(x) / model.element_size_m).astype(int)]]

    pads = dof(case.pad_positions_m)
    system = (model.stiffness[free][:, free]
              + scipy.sparse.csr_matrix((np.full(pads.size, k_pad), (pads, pads)), shape=(free.size,) * 2)).tocsc()
    contacts = dof(list(case.contact_positions_m().values()))
    exact = np.array([scipy.sparse.linalg.spsolve(system, np.eye(free.size)[c])[c] for c in contacts])
    fixed = dataclasses.replace(case, pad=lambda f: np.full(np.size(f), k_pad, dtype=complex))
    errors = {}
    for correction in ("contact", "contact_pads"):
        basis = truncation.rail_basis(case, correction, 5000.0)
        receptance, _ = truncation.contact_receptance(fixed, basis, np.array([0.0]), 0.02)
        errors[correction] = np.abs(receptance[0].real / exact - 1)
    assert np.all(errors["contact_pads"] < 1e-9)
    assert np.all(errors["contact"] > 1e-4)


def test_reduced_rail_meets_the_accuracy_requirement(case, reference):
    """Requirement: P/r within 1 % and the contact receptance within 3 % of the unreduced model,
    1 Hz - 4 kHz, at midspan and above a pad. Met with the contact and pad residuals from f_max = 10 kHz
    (measured here 0.30 / 2.1 % midspan, 0.01 / 0.06 % above the pad; 48 bays 0.30 / 1.7 % and
    0.01 / 0.07 %); not with the contact residual alone on this rail (above the pad P/r 1.7 %; 48 bays
    0.95 %, no margin), nor with both corrections at 7.5 kHz (midspan receptance 5.3 %, 48 bays 4.3 %:
    the dynamic part of the discarded modes at a contact between pads, ~(f / f_r)^2 of their static
    compliance, which no static correction carries). Each correction reduces the error."""
    force, receptance = max_errors(case, reference, "contact_pads", REQUIRED_F_MAX_HZ)
    assert np.all(force < truncation.FORCE_TOLERANCE) and np.all(receptance < truncation.RECEPTANCE_TOLERANCE)
    force_contact, _ = max_errors(case, reference, "contact", REQUIRED_F_MAX_HZ)
    force_none, _ = max_errors(case, reference, "none", REQUIRED_F_MAX_HZ)
    assert np.all(force_none > force_contact) and np.all(force_contact > force)
    assert force_contact.max() > truncation.FORCE_TOLERANCE


def test_pad_residual_metadata_and_hash():
    kwargs = dict(profile="chn60", length_m=4 * 0.63, ends="pinned", element_size_m=0.63 / 8, f_max_hz=5000.0,
                  pad_positions_m=(np.arange(4) + 0.5) * 0.63, planes=["vertical"])
    plain, enriched = beam_rail_basis(**kwargs), beam_rail_basis(**kwargs, pad_residual=True)
    info = enriched.metadata["pad_residual_vectors"]
    assert info["first_mode"] == plain.n_modes and info["n_vectors"] == 4 == enriched.n_modes - plain.n_modes
    assert np.all(np.diff(enriched.frequencies_hz) >= 0) and enriched.mode_classes[-1] == "vertical_bending"
    assert enriched.metadata["input_hash"] != plain.metadata["input_hash"]
    assert "pad_residual_vectors" not in plain.metadata


@pytest.mark.parametrize("kwargs", [dict(pad_positions_m=None), dict(ends="free"), dict(planes=["lateral"]),
                                    dict(pad_residual="yes")])
def test_pad_residual_bad_inputs_name_the_field(kwargs):
    arguments = dict(profile="chn60", length_m=4 * 0.63, ends="pinned", element_size_m=0.63 / 8, n_modes=10,
                     pad_positions_m=(np.arange(4) + 0.5) * 0.63, planes=["vertical"], pad_residual=True) | kwargs
    with pytest.raises(InputError, match="pad_residual"):
        beam_rail_basis(**arguments)
