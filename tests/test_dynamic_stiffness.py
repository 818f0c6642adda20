"""Exact Timoshenko track models: element, periodic and finite rails, continuous beam, wheel–rail force."""

import numpy as np
import pytest
from scipy.optimize import brentq

from cvts_mbs.elements import HertzContact, hertz_coefficient, load_rubber_element
from cvts_mbs.errors import InputError
from cvts_mbs.modal.beam import assemble_planar_beam, timoshenko_element_matrices
from cvts_mbs.track import (PeriodicRail, TimoshenkoBeam, chain_receptance, contact_force_per_irregularity,
                            continuous_receptance, element_stiffness, finite_rail_receptance,
                            simply_supported_frequency_hz, support_stiffness)
from cvts_mbs.track import dynamic_stiffness

RAIL = TimoshenkoBeam.from_rail("chn60")
DAMPED = TimoshenkoBeam.from_rail("chn60", loss_factor=0.01)
PAD = load_rubber_element("railpad_vossloh300")[0].zener.complex_stiffness  # (n_f, 1), N/m
SPACING = 0.63


def beam_values(beam):
    return (beam.bending_stiffness_N_m2, beam.shear_stiffness_N, beam.mass_per_length_kg_m, beam.rotary_inertia_kg_m)


def relative(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


# ------------------------------------------------------------------------------------------------ element

@pytest.mark.parametrize("length", [0.001, 0.05, 0.63, 3.0])
def test_static_limit_is_the_static_timoshenko_element(length):
    static, _ = timoshenko_element_matrices(length, *beam_values(RAIL))
    # the formula at omega = 0 is a polynomial in x: exact up to the solve's rounding (cond ~ 1 + phi)
    assert relative(element_stiffness(RAIL, 0.0, length)[0], static[0]) < 1e-12


def test_low_frequency_term_is_the_consistent_mass_of_the_static_shape_functions():
    # K(w) = K0 - w^2 M0 + O(w^4) with M0 the consistent mass of the exact static (interdependent) shape
    # functions (beam.py's element); the O(w^4) remainder is ~ w^2 rho A l^4/EI * M0 / 60 ~ 1e-6 M0 at 2 Hz
    length, freq = 0.63, 2.0
    static, mass = timoshenko_element_matrices(length, *beam_values(RAIL))
    estimate = (static[0] - element_stiffness(RAIL, freq, length)[0]) / (2 * np.pi * freq) ** 2
    assert relative(estimate, mass[0]) < 1e-5


def condensed_fe_stiffness(length, n_elements, freq):
    """End-DOF dynamic stiffness of an FE mesh of exact 2-node Timoshenko elements (beam.py)."""
    x = np.linspace(0, length, n_elements + 1)
    stiffness, mass = assemble_planar_beam(x, *beam_values(RAIL))
    dynamic = (stiffness - (2 * np.pi * freq) ** 2 * mass).toarray()
    ends = [0, 1, 2 * n_elements, 2 * n_elements + 1]
    inner = np.setdiff1d(np.arange(2 * n_elements + 2), ends)
    return dynamic[np.ix_(ends, ends)] - dynamic[np.ix_(ends, inner)] @ np.linalg.solve(
        dynamic[np.ix_(inner, inner)], dynamic[np.ix_(inner, ends)])


def test_fe_mesh_converges_to_the_exact_element_at_second_order():
    # the element's constant shear strain makes the consistent-mass FE error O(h^2) (beam.py doc)
    length, freq = 0.6, 1000.0
    exact = element_stiffness(RAIL, freq, length)[0]
    counts = np.array([8, 16, 32, 64])
    errors = [relative(condensed_fe_stiffness(length, n, freq), exact) for n in counts]
    rate = -np.polyfit(np.log(counts), np.log(errors), 1)[0]
    assert abs(rate - 2.0) < 0.1
    assert errors[-1] < 2e-4


@pytest.mark.parametrize("length", [0.05, 0.63, 1.5, 3.0])
@pytest.mark.parametrize("threshold", [0.0, 1.0])
def test_transfer_and_wave_bases_give_the_same_element(length, threshold, monkeypatch):
    # both are exact; the transfer basis loses at most e^6 of eps, the wave basis is conditioned.
    # Threshold 0: exponentials for every damped pair; 1: one pair as exponentials, the other as its
    # centred 2x2 transfer matrix. The grid includes the second cut-off (one pair passes through s = 0).
    freq = np.concatenate([np.linspace(5, 6500, 200), [RAIL.cut_off_hz]])
    default = element_stiffness(DAMPED, freq, length)
    monkeypatch.setattr(dynamic_stiffness, "_LONG_ELEMENT", threshold)
    waves = element_stiffness(DAMPED, freq, length)
    assert np.max(np.abs(waves - default) / np.abs(default).max(axis=(1, 2))[:, None, None]) < 1e-10


def test_element_is_smooth_through_the_second_cut_off():
    # centred second difference of an analytic function of f: O(h^2) smooth, no jump at f_c
    f_c, step = RAIL.cut_off_hz, 1e-2
    k = element_stiffness(RAIL, [f_c - step, f_c, f_c + step], 0.63)
    assert relative(k[1], (k[0] + k[2]) / 2) < 1e-9


def test_long_element_splits_into_two_semi_infinite_beams():
    # 100 m, eta = 0.1: the propagating wave decays by e^{-k eta L/4} < 1e-9 above 1 kHz, so the end
    # blocks are the semi-infinite beam's stiffness (eigen-solution, independent) and the coupling vanishes
    lossy = TimoshenkoBeam.from_rail(loss_factor=0.1)
    freq = np.array([1000.0, 3000.0, RAIL.cut_off_hz, 6000.0])
    k = element_stiffness(lossy, freq, 100.0)
    semi = dynamic_stiffness._continuous_end_stiffness(lossy, 2 * np.pi * freq, np.zeros(len(freq)), 1.0)
    scale = np.abs(semi).max()
    assert np.max(np.abs(k[:, :2, :2] - semi)) < 1e-9 * scale
    assert np.max(np.abs(k[:, 2:, 2:] - dynamic_stiffness._mirrored(semi))) < 1e-9 * scale
    assert np.max(np.abs(k[:, :2, 2:])) < 1e-6 * scale


@pytest.mark.parametrize("mode", [1, 2, 3])
def test_simply_supported_frequencies_are_the_zeros_of_the_pinned_element(mode):
    # pinned ends: w = 0, the rotational 2x2 block is singular at the natural frequencies
    span = SPACING
    closed = simply_supported_frequency_hz(RAIL, span, mode)
    det = lambda f: np.linalg.det(element_stiffness(RAIL, f, span)[0][np.ix_([1, 3], [1, 3])]).real  # noqa: E731
    root = brentq(det, closed * 0.999, closed * 1.001, xtol=1e-12, rtol=1e-14)
    assert root == pytest.approx(closed, rel=1e-10)


def test_simply_supported_closed_form_limits():
    # Euler-Bernoulli limit (kappa G A -> oo, rho I -> 0): f = (pi/L)^2 sqrt(EI/rho A)/(2 pi), to O(1e-8)
    ei, kga, rho_a, rho_i = beam_values(RAIL)
    slender = TimoshenkoBeam(ei, kga * 1e9, rho_a, rho_i * 1e-9)
    assert simply_supported_frequency_hz(slender, 0.6) == pytest.approx(
        (np.pi / 0.6) ** 2 * np.sqrt(ei / rho_a) / (2 * np.pi), rel=1e-7)
    # the published pinned-pinned frequencies for CHN60 (parameters list: 1127, 1040, 988 Hz at
    # 0.60, 0.63, 0.65 m) are those of kappa = 0.53, not of the rail file's 0.4 (1072, 993, 944 Hz)
    kappa_053 = TimoshenkoBeam(ei, kga * 0.53 / 0.4, rho_a, rho_i)
    for span, published in ((0.60, 1127.0), (0.63, 1040.0), (0.65, 988.0)):
        assert simply_supported_frequency_hz(kappa_053, span) == pytest.approx(published, rel=2e-3)
    assert simply_supported_frequency_hz(RAIL, 0.63) == pytest.approx(992.67, abs=0.01)


# ------------------------------------------------------------------------------------------ periodic rail

@pytest.mark.parametrize("spacing", [0.60, 0.63, 0.65])
def test_pinned_pinned_wave_is_a_floquet_wave_with_rho_minus_one(spacing):
    # w = sin(pi x/d) vanishes at every support, so it is a free wave whatever the pads: e^gamma = -1
    freq = simply_supported_frequency_hz(RAIL, spacing)
    gamma = PeriodicRail(RAIL, freq, spacing, PAD).bloch_exponents()[0]
    closest = gamma[np.argmin(np.abs(gamma.real))]
    assert abs(closest.real) < 1e-7 and abs(abs(closest.imag) - np.pi) < 1e-7


def test_midspan_receptance_peaks_at_the_pinned_pinned_frequency_and_support_dips():
    f_pp = simply_supported_frequency_hz(RAIL, SPACING)
    freq = np.arange(800.0, 1300.0, 0.25)
    rail = PeriodicRail(DAMPED, freq, SPACING, PAD)
    midspan = np.abs(rail.receptance(SPACING / 2, [SPACING / 2])[:, 0])
    support = np.abs(rail.receptance(0.0, [0.0])[:, 0])
    # light rail damping (eta = 0.01) moves the peak by well under 0.1 %
    assert freq[np.argmax(midspan)] == pytest.approx(f_pp, rel=1e-3)
    assert midspan.max() > 5 * support[np.argmax(midspan)]


def test_periodic_rail_reciprocity_periodicity_and_symmetry():
    rail = PeriodicRail(DAMPED, np.linspace(20, 5000, 200), SPACING, PAD)
    forward = rail.receptance(0.1, [1.7, -2.3])
    assert relative(forward[:, 0], rail.receptance(1.7, [0.1])[:, 0]) < 1e-10
    assert relative(forward[:, 1], rail.receptance(-2.3, [0.1])[:, 0]) < 1e-10
    shifted = rail.receptance(0.1 + 3 * SPACING, [1.7 + 3 * SPACING])[:, 0]
    assert relative(shifted, forward[:, 0]) < 1e-10
    at_support = rail.receptance(0.0, [0.5, -0.5, 5.0, -5.0])
    assert relative(at_support[:, 0], at_support[:, 1]) < 1e-10
    assert relative(at_support[:, 2], at_support[:, 3]) < 1e-10


def test_periodic_rail_low_frequency_agrees_with_the_smeared_continuous_support():
    # below the rail-on-pad resonance (~190 Hz) the support discreteness changes the point receptance by a
    # few %: the smeared closed form lies between the receptances above a support and at midspan
    freq = np.linspace(5, 150, 30)
    rail = PeriodicRail(DAMPED, freq, SPACING, PAD)
    midspan = np.abs(rail.receptance(SPACING / 2, [SPACING / 2])[:, 0])
    support = np.abs(rail.receptance(0.0, [0.0])[:, 0])
    smeared = np.abs(continuous_receptance(DAMPED, freq, lambda f: PAD(f)[:, 0] / SPACING, [0.0])[:, 0])
    assert np.all((support < smeared) & (smeared < midspan))
    assert np.all(midspan / smeared - 1 < 0.05) and np.all(1 - support / smeared < 0.03)


# -------------------------------------------------------------------------------------------- finite rail

@pytest.mark.parametrize("bays, offset", [(4, 0.2), (10, 0.0), (3, 0.5)])
def test_finite_rail_with_periodic_ends_is_the_infinite_rail(bays, offset):
    freq = np.linspace(20, 5000, 100)
    length = bays * SPACING + 2 * offset
    supports = offset + SPACING * np.arange(bays + 1)
    force = offset + SPACING * (bays // 2) + 0.3
    responses = np.array([0.0, offset, force, length - 0.01, length])
    finite = finite_rail_receptance(DAMPED, freq, length, supports, PAD, [force], responses,
                                    ends=("periodic", "periodic"))[:, :, 0]
    infinite = PeriodicRail(DAMPED, freq, SPACING, PAD).receptance(force - offset, responses - offset)
    assert relative(finite, infinite) < 1e-10


def test_finite_damped_rail_converges_to_the_infinite_rail_at_the_floquet_decay():
    # free ends: the error is the wave reflected at the ends, |err| ~ e^{2 Re(gamma) N} for N bays to each
    # side (gamma the least decaying Floquet wave); the fitted slope follows it within the interference
    # ripple of the reflected wave (measured <= 20 %)
    beam = TimoshenkoBeam.from_rail(loss_factor=0.02)
    freq = np.array([300.0, 1500.0, 2500.0, 4000.0])
    infinite = PeriodicRail(beam, freq, SPACING, PAD)
    reference = infinite.receptance(SPACING / 2, [SPACING / 2])[:, 0]
    halves = np.arange(8, 41, 4)
    errors = []
    for half in halves:
        supports = SPACING * np.arange(2 * half + 1)
        centre = half * SPACING + SPACING / 2
        finite = finite_rail_receptance(beam, freq, 2 * half * SPACING, supports, PAD, [centre], [centre])
        errors.append(np.abs(finite[:, 0, 0] / reference - 1))
    errors = np.array(errors)
    slope = np.polyfit(halves, np.log(errors), 1)[0]
    predicted = 2 * infinite.bloch_exponents().real.max(axis=1)
    np.testing.assert_allclose(slope, predicted, rtol=0.25)
    assert np.all(errors[-1] < errors[0])


def test_finite_rail_ends_and_constraints():
    freq = np.array([50.0, 500.0, 1500.0])
    supports = SPACING * np.arange(6)
    length = supports[-1]
    x = np.array([0.0, length / 2, length])
    result = {end: finite_rail_receptance(DAMPED, freq, length, supports, PAD, [1.0], x, ends=(end, end))[:, :, 0]
              for end in ("free", "pinned", "clamped", "continuous")}
    assert np.all(result["pinned"][:, [0, 2]] == 0) and np.all(result["clamped"][:, [0, 2]] == 0)
    assert np.all(result["free"][:, [0, 2]] != 0) and np.all(result["continuous"][:, [0, 2]] != 0)
    # reciprocity of the assembled finite rail
    both = finite_rail_receptance(DAMPED, freq, length, supports, PAD, [0.7, 2.2], [0.7, 2.2],
                                  ends=("clamped", "continuous"))
    assert relative(both[:, 0, 1], both[:, 1, 0]) < 1e-10


# ------------------------------------------------------------------------------------- continuous beam

def test_timoshenko_continuous_beam_tends_to_euler_bernoulli():
    # kappa G A x 1e8, rho I x 1e-8: the shear and rotary corrections (~1e-8 relative) vanish
    ei, kga, rho_a, rho_i = beam_values(RAIL)
    slender = TimoshenkoBeam(ei, kga * 1e8, rho_a, rho_i * 1e-8, loss_factor=0.01)
    freq = np.array([10.0, 100.0, 1000.0, 3000.0])
    x = np.array([0.0, 0.3, 2.0])
    for foundation in (0.0, 5e7 * (1 + 0.2j)):
        timoshenko = continuous_receptance(slender, freq, foundation, x)
        euler = continuous_receptance(slender, freq, foundation, x, theory="euler-bernoulli")
        assert relative(timoshenko, euler) < 1e-6


def test_continuous_closed_form_equals_two_semi_infinite_beams():
    # independent route: eigenvectors of the 4x4 state matrix give each half's end stiffness; the point
    # receptance is [(Z_right + Z_left)^-1]_ww; includes the free rail above the second cut-off
    freq = np.array([20.0, 200.0, 1000.0, 3000.0, 6000.0])
    for beam, foundation in ((DAMPED, 5e7 * (1 + 0.2j)), (RAIL, 0.0), (RAIL, 4e7 * (1 + 0.3j))):
        found = np.full(len(freq), foundation, complex)
        right = dynamic_stiffness._continuous_end_stiffness(beam, 2 * np.pi * freq, found, 1.0)
        point = np.linalg.inv(right + dynamic_stiffness._mirrored(right))[:, 0, 0]
        assert relative(continuous_receptance(beam, freq, foundation, [0.0])[:, 0], point) < 1e-10


def test_lossless_rails_draw_power_from_the_force():
    # a point force on a lossless infinite rail feeds outgoing waves: power 1/2 w (-Im alpha) |F|^2 > 0
    # (decides the direction of waves with |rho| = 1: energy flux in the eigen-solutions, group velocity in
    # the closed form); also above the second cut-off and in the pass bands of the periodic rail
    freq = np.linspace(20, 6500, 300)
    assert np.all(continuous_receptance(RAIL, freq, 0.0, [0.0])[:, 0].imag < 0)
    rigid = PeriodicRail(RAIL, freq, SPACING, 5e7)  # lossless springs: no energy sink but the waves
    point = rigid.receptance(0.2, [0.2])[:, 0]
    gamma = rigid.bloch_exponents()
    passing = np.any(np.abs(gamma.real) < 1e-7, axis=1)
    assert np.all(point[passing].imag < 0) and np.count_nonzero(passing) > 100


def test_free_euler_bernoulli_point_receptance_is_the_classic_result():
    # Thompson (2009) ch. 3: alpha = -(1 + i)/(4 EI k^3), k^4 = rho A w^2/EI
    freq = np.array([100.0, 1000.0])
    k = ((2 * np.pi * freq) ** 2 * RAIL.mass_per_length_kg_m / RAIL.bending_stiffness_N_m2) ** 0.25
    classic = -(1 + 1j) / (4 * RAIL.bending_stiffness_N_m2 * k**3)
    eb = continuous_receptance(RAIL, freq, 0.0, [0.0], theory="euler-bernoulli")[:, 0]
    np.testing.assert_allclose(eb, classic, rtol=1e-13)


# -------------------------------------------------------------------------------------- wheel and contact

def test_chain_receptance_equals_the_direct_mass_spring_solution():
    freq = np.array([1.0, 8.0, 60.0, 700.0])
    masses = np.array([700.0, 1500.0, 8500.0])
    springs = [1.2e6 * (1 + 0.1j), lambda f: 0.4e6 + 2j * np.pi * f * 8e4]
    omega = 2 * np.pi * freq
    k1, k2 = springs[0], springs[1](freq)
    direct = []
    for w, kb in zip(omega, k2):
        dynamic = np.array([[k1, -k1, 0], [-k1, k1 + kb, -kb], [0, -kb, kb]]) - w**2 * np.diag(masses)
        direct.append(np.linalg.inv(dynamic)[0, 0])
    np.testing.assert_allclose(chain_receptance(freq, masses, springs), direct, rtol=1e-12)
    np.testing.assert_allclose(chain_receptance(freq, [700.0], []), -1 / (700.0 * omega**2), rtol=1e-14)


def test_contact_force_per_irregularity_solves_the_coupled_wheel_rail_equations():
    # unknowns (u_w, u_r, P), z up: wheel u_w = alpha_w P, rail u_r = -alpha_r P (the contact pushes it
    # down), Hertz spring P = k_H (u_r - u_w - r) (approach minus irregularity, elements.contact)
    freq = np.array([30.0, 300.0, 1000.0, 3000.0])
    k_h = float(HertzContact(hertz_coefficient(0.4575)).linear_stiffness(70e3)[0])
    alpha_w = chain_receptance(freq, [700.0, 1500.0], [1.2e6 * (1 + 0.05j)])
    alpha_r = PeriodicRail(DAMPED, freq, SPACING, PAD).receptance(SPACING / 2, [SPACING / 2])[:, 0]
    direct = [np.linalg.solve([[1, 0, -aw], [0, 1, ar], [k_h, -k_h, 1]], [0, 0, -k_h])[2]
              for aw, ar in zip(alpha_w, alpha_r)]
    np.testing.assert_allclose(contact_force_per_irregularity(alpha_r, alpha_w, k_h), direct, rtol=1e-12)


def test_support_stiffness_of_a_sleeper_on_ballast():
    freq = np.array([10.0, 100.0, 1000.0])
    pad, ballast, mass = 1e8 * (1 + 0.2j), 5e7 * (1 + 0.5j), 150.0
    omega2 = (2 * np.pi * freq) ** 2
    direct = [np.linalg.inv(np.array([[pad, -pad], [-pad, pad + ballast - w2 * mass]]))[0, 0] for w2 in omega2]
    np.testing.assert_allclose(support_stiffness(freq, pad, mass, ballast), 1 / np.array(direct), rtol=1e-13)
    np.testing.assert_allclose(support_stiffness(freq, PAD), PAD(freq)[:, 0], rtol=0)


# ------------------------------------------------------------------------------------------------- input

@pytest.mark.parametrize("call, field", [
    (lambda: TimoshenkoBeam(-1.0, 1.0, 1.0, 1.0), "bending_stiffness_N_m2"),
    (lambda: TimoshenkoBeam.from_rail(loss_factor=-0.1), "loss_factor"),
    (lambda: element_stiffness(RAIL, [-1.0], 0.6), "freq_hz"),
    (lambda: element_stiffness(RAIL, [10.0], 0.0), "length_m"),
    (lambda: PeriodicRail(RAIL, [-1.0], 0.6, 1e8), "freq_hz"),
    (lambda: PeriodicRail(RAIL, [10.0, 20.0], 0.6, np.ones(3)), "support_stiffness"),
    (lambda: finite_rail_receptance(RAIL, [10.0], 3.0, [0.0, 0.6], 1e8, [4.0], [1.0]), "force_positions_m"),
    (lambda: finite_rail_receptance(RAIL, [10.0], 3.0, [0.0, 0.6], 1e8, [1.0], [1.0], ("free", "fixed")), "ends"),
    (lambda: finite_rail_receptance(RAIL, [10.0], 3.0, [1.0, 1.6], 1e8, [1.0], [1.0], ("periodic", "free")), "ends"),
    (lambda: continuous_receptance(RAIL, [10.0], 0.0, [0.0], theory="euler"), "theory"),
    (lambda: support_stiffness([10.0], 1e8, sleeper_mass_kg=100.0), "sleeper_mass_kg"),
    (lambda: chain_receptance([10.0], [1.0, 2.0], []), "stiffnesses"),
    (lambda: simply_supported_frequency_hz(RAIL, 0.6, mode=0), "mode"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(InputError, match=field):
        call()
