"""Closed forms behind validation/step_accuracy.py: generalized-alpha's and Newmark's steady-state symbols.

The trapezoidal rule (rho_inf = 1) maps a harmonic of frequency omega to the discrete symbols
s1 = i omega_d, s2 = -omega_d^2 with the warped frequency omega_d = (2 / h) tan(omega h / 2): no amplitude
error, the relative period error omega_d / omega - 1 = (omega h)^2 / 12 + (omega h)^4 / 120 + ..., hence
|s2| / omega^2 - 1 = (omega h)^2 / 6 + O((omega h)^4). With rho_inf < 1 the acceleration symbol gains a
dissipative phase, third order in omega h.
"""

import numpy as np

from cvts_mbs.solvers.frequency import integrator_symbols, rail_damping_symbol
from cvts_mbs.solvers.track import damping_correction

STEP_S = 1e-5
#: omega h from 0.05 to 0.5 (round-off in z - 1 stays far below the (omega h)^4 remainders).
FREQ_HZ = np.geomspace(800.0, 8000.0, 25)


def test_trapezoidal_rule_is_frequency_warping():
    omega = 2 * np.pi * FREQ_HZ
    x = omega * STEP_S
    s1, s2 = integrator_symbols(FREQ_HZ, STEP_S, 1.0)
    omega_d = 2 / STEP_S * np.tan(x / 2)
    np.testing.assert_allclose(s1, 1j * omega_d, rtol=1e-12)
    np.testing.assert_allclose(s2, -omega_d**2, rtol=1e-12)
    period_error = np.sqrt(np.abs(s2)) / omega - 1
    assert np.all(np.abs(period_error - x**2 / 12) <= x**4 / 100)          # remainder x^4 / 120
    assert np.all(np.abs(np.abs(s2) / omega**2 - 1 - x**2 / 6) <= x**4 / 30)   # remainder 17 x^4 / 720


def test_generalized_alpha_has_dissipative_phase_of_third_order():
    omega = 2 * np.pi * FREQ_HZ
    _, s2 = integrator_symbols(FREQ_HZ, STEP_S, 0.9)
    _, s2_half = integrator_symbols(FREQ_HZ, STEP_S / 2, 0.9)
    phase, phase_half = np.angle(-s2), np.angle(-s2_half)
    assert np.all(s2.imag > 0)                          # k + m s2 gains a positive imaginary part: damping
    assert np.all(np.abs(phase) > 1e-9)
    np.testing.assert_allclose(phase / phase_half, 8.0, rtol=0.05)      # ~ (omega h)^3
    np.testing.assert_allclose(np.abs(s2) / omega**2, 1.0, atol=0.05)


def test_corrected_damping_velocity_is_of_fourth_order():
    """Newmark's (Fox-Goodwin's) velocity symbol is i omega (1 - (omega h)^2 / 12 + ...); the rails' modal damping
    on the corrected velocity (`damping_correction`, `rail_damping_symbol`) errs by O((omega h)^4): 16 times less
    per halving of h, against 4 times."""
    omega = 2 * np.pi * FREQ_HZ[:10]                  # omega h <= 0.2: the leading terms dominate
    kappa = damping_correction("newmark")
    assert kappa == 1 / 24 and damping_correction("newmark", "integrator") == 0.0
    assert damping_correction("generalized-alpha") == 0.0
    errors = {}
    for h in (STEP_S, STEP_S / 2):
        symbols = integrator_symbols(FREQ_HZ[:10], h, None, "newmark")
        errors[h] = (np.abs(symbols[0] / (1j * omega) - 1),
                     np.abs(rail_damping_symbol(FREQ_HZ[:10], h, symbols, kappa) / (1j * omega) - 1))
    newmark, corrected = (errors[STEP_S][k] / errors[STEP_S / 2][k] for k in (0, 1))
    np.testing.assert_allclose(newmark, 4.0, rtol=0.01)
    np.testing.assert_allclose(corrected, 16.0, rtol=0.05)
    np.testing.assert_allclose(errors[STEP_S][0], (omega * STEP_S) ** 2 / 12, rtol=0.01)
    assert np.all(errors[STEP_S][1] < 0.02 * errors[STEP_S][0])
