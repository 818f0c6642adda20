"""Lubich's convolution quadratures of D^α from BDF-p (`cvts_mbs.elements.grunwald.SCHEMES`) against
independent computations: the weights against the power series of W(ζ) by FFT, the time stepper's order
against the closed form D^α t^k = Γ(k + 1)/Γ(k + 1 − α) t^{k−α}."""

import numpy as np
import pytest
from scipy.special import gamma

from cvts_mbs.elements.fractional import FractionalZener
from cvts_mbs.elements.grunwald import PREFILTER_TOLERANCE, SCHEMES

ALPHAS = (0.02, 0.3, 0.5, 0.98)


def pure_derivative(alpha):
    """A Zener law that is D^α to 1e-30: F + a D^α F = b x + D^α x with a = b = 1e-30 (c = 1)."""
    return FractionalZener(a=1e-30, b=1e-30, c=1.0, alpha=alpha)


def generating_coefficients(order, alpha, n, points=4096):
    """First n power-series coefficients of (Σ_{k=1..p} (1 − ζ)^k / k)^α, numerically: FFT on the circle
    |ζ| = ρ, ρ^points = 1e-16 (aliasing 1e-16 of the coefficients, rounding amplified by ρ^−n <= 10^(16 n /
    points)). The power is taken along the circle from the positive value at ζ = ρ with the phase unwrapped:
    the branch continuous in the disk, whatever the principal branch does."""
    rho = 1e-16 ** (1 / points)
    zeta = rho * np.exp(2j * np.pi * np.arange(points) / points)
    delta = sum((1 - zeta) ** k / k for k in range(1, order + 1))
    power = np.exp(alpha * (np.log(np.abs(delta)) + 1j * np.unwrap(np.angle(delta))))
    return (np.fft.fft(power)[:n] / points).real / rho ** np.arange(n)


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_stepper_weights_are_the_power_series_of_the_generating_function(scheme, alpha):
    # The full-memory stepper's impulse response with h = 1 s is ω_0, ω_1, ...: prefilter taps, GL
    # weights and the implicit update together. 500 weights (rounding of the FFT reference: 1e-14).
    n = 500
    impulse = np.zeros(n)
    impulse[0] = 1.0
    weights = pure_derivative(alpha).force_history(impulse, 1.0, "full", scheme)
    expected = generating_coefficients(SCHEMES[scheme].order, alpha, n)
    np.testing.assert_allclose(weights, expected, rtol=0, atol=1e-12 * abs(expected[0]))


@pytest.mark.parametrize("alpha", (0.3, 0.98))
@pytest.mark.parametrize("scheme", [s for s in SCHEMES if SCHEMES[s].order > 1])
def test_prefilter_taps_are_the_power_series_of_the_remaining_factor(scheme, alpha):
    # v: coefficients of (q_p(ζ)/q_p(0))^α = W(ζ) / (σ (1 − ζ)^α), here from W's FFT coefficients divided
    # by those of σ (1 − ζ)^α (deconvolution by the GL recursion's inverse: the coefficients of
    # (1 − ζ)^−α, ratio (j − 1 + α)/j).
    definition = SCHEMES[scheme]
    taps = definition.taps(np.array([alpha]))[:, 0]
    n = len(taps) + 20
    inverse_gl = np.cumprod(np.r_[1.0, (np.arange(1, n) - 1 + alpha) / np.arange(1, n)])
    expected = np.convolve(generating_coefficients(definition.order, alpha, n), inverse_gl)[:n]
    expected /= definition.scale(alpha)
    np.testing.assert_allclose(taps, expected[: len(taps)], rtol=0, atol=1e-12)
    # what is cut off: below the tolerance, up to the deconvolution's rounding (1.3e-15 measured)
    assert np.all(np.abs(expected[len(taps):]) < PREFILTER_TOLERANCE + 1e-14)


def expected_order(scheme, power):
    """Order of the stepper for the input t^k from rest (grunwald's notes): min(p, k + 1), or min(p, k + 2)
    for even k >= 2 (the O(h^{k+1}) starting term has the factor ζ(−k) = 0)."""
    start = power + 2 if power >= 2 and power % 2 == 0 else power + 1
    return min(SCHEMES[scheme].order, start)


@pytest.mark.parametrize("power", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_derivative_of_a_power_converges_at_the_predicted_order(scheme, power):
    # D^α t^k at T = 1 s, α = 0.3, against Γ(k + 1)/Γ(k + 1 − α) T^{k−α}; the local order between
    # n = 160 and 320 steps. The next term of the error expansion is one power of h/T higher (measured
    # deviation <= 0.03 at that pair), so 0.1 is a safe tolerance. Smallest error: 5e-12 (BDF4, t³), far
    # above rounding (1e-15 relative).
    alpha, duration = 0.3, 1.0
    exact = gamma(power + 1) / gamma(power + 1 - alpha) * duration ** (power - alpha)
    error = []
    for n in (160, 320):
        t = duration / n * np.arange(1, n + 1)
        error.append(abs(pure_derivative(alpha).force_history(t**power, duration / n, "full", scheme)[-1] / exact - 1))
    assert abs(np.log2(error[0] / error[1]) - expected_order(scheme, power)) < 0.1
