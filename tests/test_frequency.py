"""Frequency-domain solver (paper §2.3) against an independent direct solve and closed forms."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from cvts_mbs.excitation import german_high_speed_spectrum
from cvts_mbs.model import build_model, load_scenario, static_equilibrium, static_stiffness_matrix
from cvts_mbs.solvers.frequency import RailReceptance, integrator_symbols, solve_frequency


@pytest.fixture(scope="module")
def small_model(tmp_path_factory):
    """The refined scenario with a beam rail, point pads and rail modes to 2.5 kHz."""
    scenario = load_scenario("refined_300kmh", rail_model="beam", support="point")
    track = dataclasses.replace(scenario.track, beam_rail_modes_f_max_hz=2500.0)
    scenario = dataclasses.replace(scenario, track=track, wheelset_modes_f_max_hz=3000.0)
    model = build_model(scenario, cache_dir=tmp_path_factory.mktemp("cache"))
    static_equilibrium(model)
    return model


SPECTRUM = german_high_speed_spectrum("vertical", "low", wavelength_band_m=(0.02, 200.0))


def direct_response(model, freq_hz, wheel_inputs):
    """Contact forces (n_f, 8) from one sparse solve of the whole assembled system per frequency:
    A = -w^2 M + i w C + K + sum_g rows^T diag(k_g(w)) rows (all groups, the end dampers
    included), rhs = -rows_c^T k_h r (no substructuring)."""
    groups = model.groups
    k_h = groups["contacts"].element.linear_stiffness(groups["contacts"].static_force)
    out = []
    for f, r in zip(freq_hz, wheel_inputs):
        w = 2 * np.pi * f
        k = {name: g.stiffness + 1j * w * g.damping for name, g in groups.items() if g.element is None}
        k |= {"primary": groups["primary"].element.zener.complex_stiffness(f),
             "pads": groups["pads"].element.zener.complex_stiffness(f),
             "contacts": k_h}
        a = sp.diags(-w**2 * model.mass) + 1j * w * model.damping + model.stiffness
        for name, g in groups.items():
            a = a + g.rows.T @ sp.diags(k[name]) @ g.rows
        rows_c = groups["contacts"].rows
        q = sp.linalg.spsolve(a.tocsc(), -(rows_c.T @ (k_h * r)))
        out.append(k_h * (rows_c @ q + r))
    return np.array(out)


def test_substructured_solve_equals_direct_solve(small_model):
    """Block (Bloch) rail solve + contact Schur complement = direct solve of the full system, to
    round-off (both exact for the same linear model)."""
    freq = np.array([3.0, 64.0, 190.0, 1000.0, 2300.0])
    result = solve_frequency(small_model, freq, SPECTRUM, friction=False)
    phase = np.exp(-2j * np.pi * freq[:, None] * small_model.wheel_lags_m / small_model.scenario.speed_m_s)
    reference = direct_response(small_model, freq, np.repeat(phase, 2, axis=1))
    np.testing.assert_allclose(result.frf["wheel_rail_force"], reference, rtol=1e-7, atol=1e-9 * np.abs(reference).max())


def test_left_right_symmetry(small_model):
    result = solve_frequency(small_model, np.array([10.0, 500.0, 2000.0]), SPECTRUM, friction=False)
    for name in ("wheel_rail_force", "wheelset_acc", "rail_acc"):
        np.testing.assert_allclose(result.frf[name][:, 0::2], result.frf[name][:, 1::2], rtol=1e-10)


def test_low_frequency_limit_is_static_compliance(small_model):
    """omega -> 0: a raise of the rail under one wheel gives the contact forces of the static
    stiffness (Zener b, Hertz linearised) solved directly. The FD Zener stiffness approaches b only
    as c (omega)^alpha: at 1e-12 Hz the pad (alpha = 0.3) is 1e-4 above b, hence rtol 3e-4."""
    raise_one = np.zeros((1, 8), dtype=complex)
    raise_one[0, 0] = 1.0
    result = solve_frequency(small_model, np.array([1e-12]), SPECTRUM, friction=False, wheel_inputs=raise_one)
    contacts = small_model.groups["contacts"]
    k_h = contacts.element.linear_stiffness(contacts.static_force)
    q = sp.linalg.spsolve(static_stiffness_matrix(small_model, k_h), -(contacts.rows.T @ (k_h * raise_one[0].real)))
    static_force = k_h * (contacts.rows @ q + raise_one[0].real)
    np.testing.assert_allclose(result.frf["wheel_rail_force"][0].real, static_force, rtol=3e-4, atol=3e-4 * abs(static_force[0]))
    assert np.max(np.abs(result.frf["wheel_rail_force"][0].imag)) < 1e-2 * abs(static_force[0])


def test_uniform_raise_moves_everything_rigidly(small_model):
    """omega -> 0 with the same raise under all wheels: contact forces vanish (the vehicle follows)."""
    result = solve_frequency(small_model, np.array([1e-3]), SPECTRUM, friction=False,
                             wheel_inputs=np.ones((1, 8), dtype=complex))
    k_h = small_model.groups["contacts"].element.linear_stiffness(small_model.groups["contacts"].static_force)
    assert np.max(np.abs(result.frf["wheel_rail_force"])) < 1e-3 * k_h[0] * 1e-3


def test_friction_linearisation_converges_and_stiffens(small_model):
    freq = np.arange(1.0, 2001.0, 4.0)
    with_friction = solve_frequency(small_model, freq, SPECTRUM, friction=True)
    without = solve_frequency(small_model, freq, SPECTRUM, friction=False)
    amp = with_friction.friction_amplitude_m
    assert 0 < amp["pads"] < 1e-2 and np.all(np.array(amp["primary"]) > 0)
    # equivalent friction stiffness adds to the pads: the rail-on-pad resonance moves up
    peak = lambda r: freq[100 // 4 + np.argmax(np.abs(r.frf["rail_acc"][100 // 4:600 // 4, 0]) )]  # noqa: E731
    assert peak(with_friction) >= peak(without)


def test_psd_is_frf_squared_times_input(small_model):
    freq = np.array([20.0, 200.0])
    result = solve_frequency(small_model, freq, SPECTRUM, friction=False)
    s_r = SPECTRUM.psd_temporal_hz(freq, small_model.scenario.speed_m_s)
    np.testing.assert_allclose(result.psd["bogie_acc"], np.abs(result.frf["bogie_acc"]) ** 2 * s_r[:, None], rtol=1e-14)


def dense_outputs(model, freq_hz, symbols, laws, wheel_inputs):
    """Every `solve_frequency` output (n_f, k) from one dense solve of the whole assembled system per
    frequency, A = K + s1 C + s2 M + sum_g rows^T diag(k_g) rows over all groups (end dampers
    included, pad nodes with their share of the whole-pad law), rhs = -rows_c^T k_h r: no
    substructuring, blocks, Woodbury or compiled kernels. ``laws(name, i)`` the complex stiffness of
    the primary elements (8,) or of a whole pad (1,) at frequency i."""
    groups = model.groups
    k_h = groups["contacts"].element.linear_stiffness(groups["contacts"].static_force)
    pads = groups["pads"]
    mean = sp.csr_matrix((pads.shares, (pads.owners, np.arange(pads.n_elements))))     # pad-mean rows
    out = {}
    for i, (s1, s2, r) in enumerate(zip(*symbols, wheel_inputs)):
        k = {name: g.stiffness + s1 * g.damping for name, g in groups.items() if g.element is None}
        k |= {"primary": laws("primary", i), "pads": pads.shares * laws("pads", i), "contacts": k_h}
        a = (model.stiffness.toarray() + s1 * model.damping.toarray() + s2 * np.diag(model.mass)
             + sum(g.rows.T.toarray() @ (k[name][:, None] * g.rows.toarray()) for name, g in groups.items()))
        q = np.linalg.solve(a, -(groups["contacts"].rows.T @ (k_h * r)))
        values = {"wheel_rail_force": k_h * (groups["contacts"].rows @ q + r),
                  "primary_force": k["primary"] * (groups["primary"].rows @ q),
                  "pad_force": laws("pads", i) * (mean @ (pads.rows @ q)),
                  "rail_acc": s2 * (model.outputs["rail_contact"] @ q)}
        values |= {f"{name}_acc": s2 * (rows @ q) for name, rows in model.outputs.items() if name != "rail_contact"}
        for name, value in values.items():
            out.setdefault(name, []).append(value)
    return {name: np.array(value) for name, value in out.items()}


@pytest.mark.parametrize("options", [{"friction": False}, {"friction": True},
                                     {"friction": True, "dt": 2e-5, "spectral_radius": 0.8, "scheme": "bdf2"}],
                         ids=["linear", "friction", "time-stepper symbols"])
def test_all_outputs_equal_dense_solve(small_model, options):
    """The fast path (rail blocks by the compiled elimination, end dampers by Woodbury, vehicle by
    block elimination, contact forces from T and R) gives every output of the dense direct solve to
    1e-10 of each channel's largest |FRF|, with the friction linearised at the amplitudes it returns."""
    freq = np.array([3.0, 64.0, 190.0, 1000.0, 2300.0])
    result = solve_frequency(small_model, freq, SPECTRUM, **options)
    dt, scheme = options.get("dt"), options.get("scheme", "gl")
    symbols = (integrator_symbols(freq, dt, options["spectral_radius"]) if dt else (2j * np.pi * freq, -(2 * np.pi * freq) ** 2))
    laws = {"primary": small_model.groups["primary"].element, "pads": small_model.scenario.track.pad}
    amplitude = result.friction_amplitude_m

    def law(name, i):
        element, f = laws[name], freq[i:i + 1]
        if options["friction"] and element.friction:
            return element.complex_stiffness(f, np.asarray(amplitude[name]), dt=dt, scheme=scheme)[0]
        return element.zener.complex_stiffness(f, dt=dt, scheme=scheme)[0]

    phase = np.exp(-2j * np.pi * freq[:, None] * small_model.wheel_lags_m / small_model.scenario.speed_m_s)
    reference = dense_outputs(small_model, freq, symbols, law, np.repeat(phase, 2, axis=1))
    assert set(reference) == set(result.frf)
    for name, expected in reference.items():
        scale = np.abs(expected).max(axis=0)
        np.testing.assert_array_less(np.abs(result.frf[name] - expected).max(axis=0), 1e-10 * scale, err_msg=name)


def test_rail_receptance_equals_dense_rail_solve(small_model):
    """`RailReceptance` against one dense solve per frequency of the whole rail's dynamic stiffness
    A = diag(omega_r^2 + s2 + 2 zeta omega_r s1) + k_pad G + Phi_d^T diag(z) Phi_d, to 1e-10 of each
    channel's largest receptance, with integrator symbols. The point elements repeat a damper's row,
    so each block has fewer element directions than elements (the dropped-rank path)."""
    rail, pads = small_model.blocks["rail_0"], small_model.groups["pads"]
    n_nodes = pads.n_elements // 2
    shapes, shares = -pads.rows[:n_nodes, rail].toarray(), pads.shares[:n_nodes]
    end = small_model.groups["end_dampers"].n_elements // 2 - 1
    elements = -small_model.groups["end_dampers"].rows[[0, 0, end], rail].toarray()
    loads = small_model.groups["contacts"].rows[0::2, rail].toarray()
    observe = np.vstack([loads, shapes[::7]])
    omega_r, zeta = small_model.rail.omega_rad_s, 0.02
    freq = np.array([2.0, 80.0, 700.0, 2400.0])
    s1, s2 = integrator_symbols(freq, 2e-5, 0.8)
    k_pad = small_model.scenario.track.pad.zener.complex_stiffness(freq)[:, 0]
    z = np.array([1e6, 0.0, 5e5]) + s1[:, None] * np.array([2e4, 1e4, 3e4])
    result = RailReceptance(omega_r, zeta, shapes, shares, loads, observe, elements)(2 * np.pi * freq, k_pad, z, (s1, s2))
    coupling = shapes.T @ (shares[:, None] * shapes)
    reference = np.array([observe @ np.linalg.solve(np.diag(omega_r**2 + s2[i] + 2 * zeta * omega_r * s1[i])
                                                     + k_pad[i] * coupling + elements.T @ (z[i, :, None] * elements), loads.T)
                          for i in range(freq.size)])
    scale = np.abs(reference).max(axis=0)
    np.testing.assert_array_less(np.abs(result - reference).max(axis=0), 1e-10 * scale)
