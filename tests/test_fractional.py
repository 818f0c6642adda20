"""FD Zener element: closed forms, convergence rates, memory modes, vectorisation, validation."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import binom, gamma, poch

from cvts_mbs.elements import grunwald
from cvts_mbs.elements._history import drive
from cvts_mbs.elements.fractional import FractionalZener
from cvts_mbs.elements.grunwald import (
    FAST_EXACT_STEPS,
    MEMORY_MODES,
    SCHEMES,
    discrete_symbol,
    gl_tail_exponentials,
    gl_weights,
)
from cvts_mbs.errors import InputError

#: Vossloh 300 railpad, paper Table 1.
RAILPAD = dict(a=5.6e-3, b=1.96e7, c=5.2e6, alpha=0.3)
DT = 1e-5  # s

#: Generating functions of the schemes' weights, written here independently of the package.
GENERATING = {
    "gl": lambda zeta, alpha: (1 - zeta) ** alpha,
    "bdf2": lambda zeta, alpha: (1.5 - 2 * zeta + 0.5 * zeta**2) ** alpha,
    "bdf3": lambda zeta, alpha: (11 / 6 - 3 * zeta + 1.5 * zeta**2 - zeta**3 / 3) ** alpha,
    "bdf4": lambda zeta, alpha: (25 / 12 - 4 * zeta + 3 * zeta**2 - 4 / 3 * zeta**3 + zeta**4 / 4) ** alpha,
}


def symbol_error(scheme, omega_h, alpha):
    """Leading relative error of the discrete symbol, α (ωh)^p / (p + 1): δ_p(e^{−x}) = x − x^{p+1}/(p + 1) + ..."""
    order = SCHEMES[scheme].order
    return alpha * omega_h**order / (order + 1)


def relative_error(value, reference):
    """max |value − reference| / max |reference| per element (the force peak sets the scale)."""
    return np.max(np.abs(value - reference), axis=0) / np.max(np.abs(reference), axis=0)


def test_gl_weights_match_gamma_closed_form():
    # w_j = (−1)^j binom(α, j) = Γ(j − α)/(Γ(−α) Γ(j + 1)). The recursion is good to 1e-14 up to
    # j = 2e4 (checked against 50-digit products); scipy's poch only to ~1e-11 for j in 1e3..1e4.
    alpha = np.array([0.1, 0.3, 0.5, 0.9])
    j = np.arange(150)[:, None]
    np.testing.assert_allclose(gl_weights(alpha, 150), (-1.0) ** j * binom(alpha, j), rtol=1e-12, atol=0)
    j = np.arange(1, 20000)[:, None]
    closed_form = poch(j + 1, -1 - alpha) / gamma(-alpha)
    np.testing.assert_allclose(gl_weights(alpha, 20000)[1:], closed_form, rtol=1e-10)
    assert gl_weights(0.3, 5).shape == (5,)


@pytest.mark.parametrize("alpha", [0.02, 0.3, 0.5, 0.9, 0.98])
def test_fast_memory_exponentials_reproduce_the_weights(alpha):
    # Documented: max relative error <= 5.7e-7 over [FAST_EXACT_STEPS, 1e9]; 1e-6 leaves margin.
    # poch(j + 1, −1 − α) = Γ(j − α)/Γ(j + 1) is accurate to 1e-10 or better up to j = 1e9.
    j = np.unique(np.r_[np.arange(FAST_EXACT_STEPS, 3000), np.geomspace(3000, 1e9, 1500).round()])
    rates, coefficients = gl_tail_exponentials(alpha)
    assert len(rates) == grunwald.FAST_NODES
    exact = poch(j + 1, -1 - alpha) / gamma(-alpha)
    assert np.max(np.abs(np.exp(-np.outer(j, rates)) @ coefficients / exact - 1)) < 1e-6
    # a shorter horizon drops the slowest exponentials (4.6 per decade) and keeps the accuracy up to it
    for horizon in (300, 300_000):
        short_rates, short_coefficients = gl_tail_exponentials(alpha, horizon)
        assert len(rates) - len(short_rates) == pytest.approx(np.log(1e9 / horizon) / grunwald.FAST_NODE_STEP, abs=1)
        np.testing.assert_array_equal(short_rates, rates[len(rates) - len(short_rates):])
        kept = j <= horizon
        assert np.max(np.abs(np.exp(-np.outer(j[kept], short_rates)) @ short_coefficients / exact[kept] - 1)) < 1e-6


def test_complex_stiffness_limits_and_shape():
    zener = FractionalZener(**RAILPAD)
    a, b, c = RAILPAD["a"], RAILPAD["b"], RAILPAD["c"]
    assert zener.complex_stiffness([[0.0, 1.0]]).shape == (1, 2, 1)
    assert zener.complex_stiffness(0.0)[0] == b
    # the deviations from the limits are O(a ω^α) and O(1/(a ω^α)): 4e-17 and 9e-11 at these f
    assert zener.complex_stiffness(1e-60)[0] == pytest.approx(b, rel=1e-12)
    assert zener.complex_stiffness(1e40)[0] == pytest.approx(c / a, rel=1e-9)
    storage = zener.storage_stiffness(np.geomspace(1e-3, 1e9, 200))[:, 0]
    assert np.all(np.diff(storage) > 0) and b < storage[0] < storage[-1] < c / a
    assert np.all(zener.loss_factor(np.geomspace(1e-3, 1e9, 200)) > 0)


def test_relaxation_limits():
    zener = FractionalZener(**RAILPAD)
    a, b, c = RAILPAD["a"], RAILPAD["b"], RAILPAD["c"]
    assert zener.relaxation(0.0)[0] == pytest.approx(c / a, rel=1e-14)
    # G(t) − b ≈ (c/a − b) a / (t^α Γ(1 − α)): 2e-10 of b at t = 1e30 s
    assert zener.relaxation(1e30)[0] == pytest.approx(b, rel=1e-9)
    assert np.all(np.diff(zener.relaxation(np.geomspace(1e-9, 1e3, 100))[:, 0]) < 0)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_discrete_symbol_converges_at_the_scheme_order(scheme):
    # |W(e^{−iωh})/h^α − (iω)^α| / |(iω)^α| ≈ α(ωh)^p/(p + 1): αωh/2 (GL), α(ωh)²/3 (BDF2), ...
    omega_h = np.geomspace(1e-3, 1e-1, 9)
    alpha = 0.3
    exact = (1j * omega_h / DT) ** alpha
    error = np.abs(discrete_symbol(omega_h / (2 * np.pi * DT), DT, alpha, scheme) / exact - 1)
    rate = np.polyfit(np.log(omega_h), np.log(error), 1)[0]
    assert abs(rate - SCHEMES[scheme].order) < 0.1
    np.testing.assert_allclose(error, symbol_error(scheme, omega_h, alpha), rtol=0.05)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_step_response_converges_at_first_order_to_the_relaxation(scheme):
    # Unit step in x (x_n = 1 from the first step): F(T) vs G(T) = b + (c/a − b) E_α(−T^α/a).
    # The step is not smooth, so BDF2 is first order here too. Ceiling: 2x the measured 1.4e-4.
    zener = FractionalZener(**RAILPAD)
    duration = 1e-3
    steps = np.array([25, 50, 100, 200, 400, 800])
    exact = zener.relaxation(duration)[0]
    final = [zener.force_history(np.ones(n), duration / n, "full", scheme)[-1] for n in steps]
    error = np.abs(np.array(final) / exact - 1)
    rate = np.polyfit(np.log(duration / steps), np.log(error), 1)[0]
    assert abs(rate - 1) < 0.1
    assert error[-1] < 3e-4


@pytest.mark.parametrize("scheme", SCHEMES)
def test_smooth_start_converges_at_the_scheme_order(scheme):
    # x = X sin²(πt/2T), x(0) = x'(0) = 0: F(T) = ∫_0^T G(T − τ) x'(τ) dτ from the closed-form
    # relaxation, quad to 1e-12. A t² start keeps order p up to p = 4 (grunwald's notes: the O(h³)
    # starting term has the factor ζ(−2) = 0). Order from the three finest steps (BDF3 reaches its
    # order late: 2.64 at the coarsest pair, 2.98 at the finest). Ceilings: 2x the measured errors at
    # the finest step (1.1e-4, 6e-7, 7.8e-10, 5.8e-12).
    zener = FractionalZener(**RAILPAD)
    duration, amplitude = 1e-3, 1e-3
    def integrand(tau):
        velocity = amplitude * np.pi / (2 * duration) * np.sin(np.pi * tau / duration)
        return zener.relaxation(duration - tau)[0] * velocity

    exact = quad(integrand, 0, duration, limit=200, epsabs=0, epsrel=1e-12)[0]
    steps = np.array([25, 50, 100, 200, 400, 800])
    error = []
    for n in steps:
        t = duration / n * np.arange(1, n + 1)
        x = amplitude * np.sin(np.pi * t / (2 * duration)) ** 2
        error.append(abs(zener.force_history(x, duration / n, "full", scheme)[-1] / exact - 1))
    rate = np.polyfit(np.log(duration / steps[-3:]), np.log(error[-3:]), 1)[0]
    assert abs(rate - SCHEMES[scheme].order) < 0.1
    assert error[-1] < {"gl": 2.5e-4, "bdf2": 1.5e-6, "bdf3": 1.6e-9, "bdf4": 1.2e-11}[scheme]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_harmonic_steady_state_has_the_discrete_stiffness(scheme):
    # x = X sin ωt from rest, 1 kHz at h = 1e-5 s (100 steps/period), 50 periods; first harmonic of F
    # over the last M = 20 periods against K*_h X (K*_h: (iω)^α -> the discrete symbol).
    zener = FractionalZener(**RAILPAD)
    a, b, c, alpha = RAILPAD.values()
    freq, amplitude, per_period, periods, fit = 1000.0, 1e-4, 100, 50, 20
    omega = 2 * np.pi * freq
    t = DT * np.arange(1, periods * per_period + 1)
    force = zener.force_history(amplitude * np.sin(omega * t), DT, "full", scheme)
    window = slice((periods - fit) * per_period, None)
    first_harmonic = 2 / (fit * per_period) * np.sum(force[window] * np.exp(-1j * omega * t[window]))
    measured = first_harmonic / (-1j * amplitude)  # F = Re(K X e^{i(ωt − π/2)})
    discrete = zener.complex_stiffness(freq, dt=DT, scheme=scheme)[0]
    # Start transient: F_n − F_ss,n = −Σ_{j>n} q_j x_ss(n−j), q_j ≈ (c − ab) h^−α w_j the tail of
    # the discrete impulse response; summation by parts bounds it by (c − ab) h^−α |w_n| / (ωh) X, a
    # non-oscillating decay, whose first harmonic over M periods is at most 2/(πM) of it.
    n0 = (periods - fit) * per_period
    transient = (c - a * b) * DT**-alpha * abs(gl_weights(alpha, n0 + 1)[-1]) / (omega * DT * abs(discrete))
    assert abs(measured / discrete - 1) < 2 / (np.pi * fit) * transient  # 6.8e-6; measured 1.6e-6
    # and the continuous K*: off by the symbol error (≈ α(ωh)^p/(p + 1); the sensitivity
    # |d ln K / d ln (iω)^α| is below 1)
    assert abs(discrete / zener.complex_stiffness(freq)[0] - 1) < symbol_error(scheme, omega * DT, alpha)


def mixed_inputs(n_steps, seed=0):
    """(n_steps, 4) displacements, m: a step, two harmonics, a random walk, a late step."""
    t = DT * np.arange(1, n_steps + 1)
    walk = np.cumsum(np.random.default_rng(seed).standard_normal(n_steps)) * 1e-6
    return np.c_[
        np.full(n_steps, 1e-3),
        1e-4 * np.sin(2 * np.pi * 1000 * t) + 5e-4 * np.sin(2 * np.pi * 60 * t),
        walk,
        1e-4 * (t > 0.6 * t[-1]),
    ]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_discrete_symbol_is_the_generating_function_on_the_unit_circle(scheme):
    # ζ = 1 apart: there the symbol is 0, and the polynomial as written above keeps its rounding
    freq = np.linspace(0, 0.5 / DT, 101)[1:]  # up to Nyquist
    zeta = np.exp(-2j * np.pi * freq * DT)
    expected = GENERATING[scheme](zeta, 0.3) / DT**0.3
    np.testing.assert_allclose(discrete_symbol(freq, DT, 0.3, scheme), expected, rtol=1e-13)
    assert discrete_symbol(0.0, DT, 0.3, scheme) == 0


@pytest.mark.parametrize("scheme", SCHEMES)
def test_full_memory_stepper_equals_the_fft_solution(scheme):
    # Same equations, two algorithms (weights recursion step by step; the generating function by FFT,
    # see exact_force_history): rounding only, 1e-13 observed.
    zener = FractionalZener(**RAILPAD)
    x = mixed_inputs(3000) - 1e-3
    force = zener.force_history(x, DT, "full", scheme, x0=-1e-3)
    assert np.all(relative_error(force, zener.exact_force_history(x, DT, scheme, x0=-1e-3)) < 1e-11)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_fast_memory_matches_full_memory_over_1e5_steps(scheme):
    # Requirement: 1e-4 relative to full GL over >= 1e5 steps at h = 1e-5 s (Table 1 railpad). Bound
    # (module notes): h^−α σ max|y| · 1e-6 · Σ_{j>=J0} |w_j| with y = v * g the prefiltered history,
    # |y| <= Σ|v| max|g|; measured 1e-8.
    zener = FractionalZener(**RAILPAD)
    a, c, alpha = RAILPAD["a"], RAILPAD["c"], RAILPAD["alpha"]
    x = mixed_inputs(100_000)
    reference = zener.exact_force_history(x, DT, scheme)
    error = relative_error(zener.force_history(x, DT, "fast", scheme), reference)
    # the run's own horizon (fewer exponentials) keeps the bound
    horizon = relative_error(drive(zener.stepper(DT, "fast", scheme, n_elements=x.shape[1],
                                                 horizon_steps=len(x)), x), reference)
    error = np.maximum(error, horizon)
    taps = SCHEMES[scheme].taps(np.array([alpha]))
    sigma, prefilter = SCHEMES[scheme].scale(alpha), 1.0 if taps is None else np.sum(np.abs(taps))
    tail = 1 - np.sum(np.abs(gl_weights(alpha, FAST_EXACT_STEPS))[1:])
    g = c * x - a * reference
    bound = DT**-alpha * sigma * prefilter * np.max(np.abs(g), axis=0) * 1e-6 * tail
    bound /= np.max(np.abs(reference), axis=0)
    assert np.all(error < bound) and np.all(error < 1e-4)


def test_short_memory_is_exact_within_its_window_and_bounded_beyond():
    # Within the window nothing is neglected (rounding only); beyond, |ΔF| <= h^−α max|g| Σ_{j>L} |w_j|
    # (the neglected tail, fed back through 1 + a h^−α w_0 > a h^−α Σ_{j>=1} |w_j|).
    zener = FractionalZener(**RAILPAD)
    a, c, alpha = RAILPAD["a"], RAILPAD["c"], RAILPAD["alpha"]
    x = mixed_inputs(3000)
    window = 500
    reference = zener.exact_force_history(x, DT)
    short = zener.force_history(x, DT, "short", window=window)
    within = np.max(np.abs(short - reference)[: window + 1], axis=0) / np.max(np.abs(reference), axis=0)
    assert np.all(within < 1e-11)
    neglected = 1 - np.sum(np.abs(gl_weights(alpha, window + 1))[1:])  # Σ_{j>L} |w_j|; Σ_{j>=1} |w_j| = 1
    bound = DT**-alpha * np.max(np.abs(c * x - a * reference), axis=0) * neglected
    error = np.max(np.abs(short - reference), axis=0)
    assert np.all(error <= bound) and np.all(error > 0.05 * bound)  # measured 0.14-0.41 of it


@pytest.mark.parametrize("memory", MEMORY_MODES)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_preloaded_element_held_at_its_static_displacement_stays_at_rest(memory, scheme):
    zener = FractionalZener(**RAILPAD)
    x0 = np.array([-1e-3, 2e-4])
    force = zener.force_history(np.tile(x0, (2000, 1)), DT, memory, scheme, x0=x0)
    np.testing.assert_array_equal(force, np.tile(RAILPAD["b"] * x0, (2000, 1)))


def test_preload_applies_the_law_to_the_deviation():
    zener = FractionalZener(**RAILPAD)
    x0 = -1e-3
    deviation = mixed_inputs(1500)[:, 1]
    preloaded = zener.force_history(x0 + deviation, DT, x0=x0)
    expected = RAILPAD["b"] * x0 + zener.force_history(deviation, DT)
    np.testing.assert_allclose(preloaded, expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("memory", MEMORY_MODES)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_vectorised_elements_equal_separate_runs(memory, scheme):
    # Different parameters (α too) in one object; the fast memory's nodes do not depend on α.
    params = dict(a=[5.6e-3, 1e-2, 2e-3], b=[1.96e7, 1e7, 5e6], c=[5.2e6, 4e6, 1e6], alpha=[0.3, 0.5, 0.2])
    x = mixed_inputs(600)[:, :3]
    window = 100 if memory == "short" else None
    together = FractionalZener(**params).force_history(x, DT, memory, scheme, window=window)
    for i in range(3):
        one = FractionalZener(**{k: v[i] for k, v in params.items()})
        alone = one.force_history(x[:, i], DT, memory, scheme, window=window)
        np.testing.assert_allclose(together[:, i], alone, rtol=1e-12, atol=1e-12 * np.max(np.abs(alone)))


def railpads(n):
    return FractionalZener(**{k: [v] * n for k, v in RAILPAD.items()})


def test_one_law_drives_many_elements():
    zener = FractionalZener(**RAILPAD)
    x = mixed_inputs(300)
    np.testing.assert_array_equal(zener.force_history(x, DT), railpads(4).force_history(x, DT))
    assert zener.force_history(x[:, 0], DT).shape == (300,)
    assert railpads(2).force_history(x[:, 0], DT).shape == (300, 2)


@pytest.mark.parametrize("memory", MEMORY_MODES)
def test_trial_forces_do_not_change_the_state(memory):
    zener = FractionalZener(**RAILPAD)
    x = mixed_inputs(200)
    probed, plain = zener.stepper(DT, memory, n_elements=4), zener.stepper(DT, memory, n_elements=4)
    for x_n in x:
        trial = probed.force(x_n)
        probed.force(2 * x_n + 1e-4)
        # linear law: the tangent is the exact slope of the trial force
        np.testing.assert_allclose(probed.force(x_n + 1e-6) - trial, 1e-6 * probed.tangent(x_n), rtol=1e-6)
        np.testing.assert_array_equal(probed.commit(x_n), trial)
        plain.commit(x_n)
    np.testing.assert_array_equal(probed.force(x[-1]), plain.force(x[-1]))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_force_inside_the_step_is_the_law_on_the_grid_through_that_time(scheme):
    """Runge-Kutta stages: ``force(x, fraction)`` at t_{n-1} + c h against an independent stepper whose
    grid passes through that time (sampled at (k - 1 + c) h). fraction 0 gives the last committed force,
    1 the step's trial force. In between the history is interpolated through m = max(p, 2) grid values:
    order m, the error would fall 2^m-fold per halving; measured about 2^(m - α) (log2 ratio 1.71,
    2.56, 3.73 for m = 2, 3, 4: the kernel's weak singularity at the smooth start; m - 0.5 asserted).
    For m = 2 it is ~1e-4 of the force swing at 50 Hz with h = 1e-4 s; without it (the step's own
    history) the error is first order and > 50x larger."""
    zener = FractionalZener(**RAILPAD)

    def x(t):
        return 1e-3 * (1 - np.cos(2 * np.pi * 50.0 * t))

    scale = RAILPAD["b"] * 2e-3
    stage, plain = [], []
    for h in (1e-4, 5e-5):
        n = int(round(0.013 / h))
        on_grid, through_stage = zener.stepper(h, "full", scheme), zener.stepper(h, "full", scheme)
        for k in range(1, n):
            committed = on_grid.commit(np.array([x(k * h)]))
            through_stage.commit(np.array([x((k - 0.5) * h)]))
        x_stage = np.array([x((n - 0.5) * h)])
        reference = through_stage.force(x_stage)
        stage.append(abs(on_grid.force(x_stage, 0.5) - reference)[0] / scale)
        plain.append(abs(on_grid.force(x_stage) - reference)[0] / scale)
        np.testing.assert_array_equal(on_grid.force(np.array([x((n - 1) * h)]), 0.0), committed)
        np.testing.assert_array_equal(on_grid.force(x_stage, 1.0), on_grid.force(x_stage))
    points = max(SCHEMES[scheme].order, 2)
    assert stage[0] < 2e-4 and np.log2(stage[0] / stage[1]) > points - 0.5
    assert min(plain) > 50 * max(stage)


@pytest.mark.parametrize("scheme", ["gl", "bdf4"])
def test_compiled_fast_memory_is_its_definition(scheme):
    # The compiled fast commit (`fast_commit`) against the algorithm written out here as direct sums: the history
    # of step n + 1 weights the prefiltered values y~ = v * g at lags j <= r_n exactly (w_j) and the older ones with
    # the exponential sum w~_j = sum_k c_k e^{-j s_k}; r_n = n below J0 - 1 + M, then J0 - 1 + (n - J0 + 1) mod M
    # (the oldest M folded at once). Different α per element. Rounding only: 1e-12.
    alpha = np.array([0.3, 0.55, 0.8])
    zener = FractionalZener(a=RAILPAD["a"], b=RAILPAD["b"], c=RAILPAD["c"], alpha=alpha)
    x = mixed_inputs(300)[:, 1:]
    steps, j0, block = len(x), FAST_EXACT_STEPS, grunwald.FAST_BLOCK
    rates, coefficients = gl_tail_exponentials(alpha, steps)
    lags = np.arange(1, steps + 1)
    approximate = np.exp(-np.outer(lags, rates)) @ coefficients          # w~_j, (steps, 3)
    exact = gl_weights(alpha, steps + 1)[1:]
    scheme_ = SCHEMES[scheme]
    taps = np.ones((1, 3)) if scheme_.taps(alpha) is None else scheme_.taps(alpha)
    gain_h = DT**-alpha * scheme_.scale(alpha)
    gain = (RAILPAD["b"] + RAILPAD["c"] * gain_h) / (1 + RAILPAD["a"] * gain_h)
    g, filtered, force = np.zeros((steps, 3)), np.zeros((steps, 3)), np.zeros((steps, 3))
    for n in range(steps):          # force at step n from the n values before
        recent = n if n < j0 - 1 + block else j0 - 1 + (n - j0 + 1) % block
        weights = np.where((lags[:n] <= recent)[:, None], exact[:n], approximate[:n])
        history = np.sum(weights * filtered[n - 1::-1][:n], axis=0) if n else np.zeros(3)
        pre = np.sum(taps[1:n + 1] * g[n - 1::-1][:len(taps) - 1], axis=0) if n else np.zeros(3)
        force[n] = gain * x[n] + gain_h / (1 + RAILPAD["a"] * gain_h) * (history + pre)
        g[n] = RAILPAD["c"] * x[n] - RAILPAD["a"] * force[n]
        filtered[n] = g[n] + pre
    stepper = zener.stepper(DT, "fast", scheme, horizon_steps=steps)
    compiled = drive(stepper, x)
    np.testing.assert_allclose(compiled, force, rtol=0, atol=1e-12 * np.max(np.abs(force)))


@pytest.mark.parametrize("memory", MEMORY_MODES)
@pytest.mark.parametrize("scheme", SCHEMES)
def test_load_history_continues_like_an_uninterrupted_run(memory, scheme):
    # Restart after 537 steps (not a multiple of the fast memory's block), history loaded in two
    # pieces; bulk matrix products sum in another order than the step-by-step updates: 1e-12.
    zener = FractionalZener(**RAILPAD)
    x = mixed_inputs(1000)
    full_run = zener.force_history(x, DT, memory, scheme, x0=1e-4)
    restarted = zener.stepper(DT, memory, scheme, x0=1e-4, n_elements=4)
    restarted.load_history(x[:100], full_run[:100])
    restarted.load_history(x[100:537], full_run[100:537])
    continued = np.array([restarted.commit(x_n) for x_n in x[537:]])
    np.testing.assert_allclose(continued, full_run[537:], rtol=1e-12, atol=1e-12 * np.max(np.abs(full_run)))


@pytest.mark.parametrize(
    "params, name",
    [
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=1.0), "alpha"),
        (dict(alpha=1.3), "alpha"),
        (dict(alpha=np.nan), "alpha"),
        (dict(a=0.0), "a"),
        (dict(b=-1.96e7), "b"),
        (dict(c=[5.2e6, 0.0]), "c"),
        (dict(b=np.inf), "b"),
        (dict(c=1e5), "c"),  # c/a = 1.8e7 < b: not a stiffening rubber
        (dict(a=[1e-3, 1e-3], b=[1e7, 1e7, 1e7]), "element parameters"),
    ],
)
def test_bad_parameters_are_rejected_naming_the_parameter(params, name):
    with pytest.raises(InputError, match=f"^{name}:") as error:
        FractionalZener(**{**RAILPAD, **params})
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    "options, name",
    [
        (dict(dt=0.0), "dt"),
        (dict(dt=[1e-5, 1e-5]), "dt"),
        (dict(memory="fsat"), "memory"),
        (dict(scheme="bdf7"), "scheme"),  # BDF7 is not zero-stable
        (dict(window=10), "window"),
        (dict(memory="short", window=0), "window"),
        (dict(x0=np.nan), "x0"),
        (dict(n_elements=0), "n_elements"),
    ],
)
def test_bad_stepper_options_are_rejected(options, name):
    zener = railpads(2 if name == "n_elements" else 1)
    with pytest.raises(InputError, match=f"^{name}:"):
        zener.stepper(**{"dt": DT, **options})


@pytest.mark.parametrize("scheme", SCHEMES)
def test_affine_form_equals_the_trial_force_at_every_fraction(scheme):
    """`ZenerStepper.affine` (the form compiled callers evaluate): base + gain x equals `force(x, fraction)`
    at the step's end and inside it, after a history of commits with a preload."""
    law = FractionalZener(a=5.6e-3, b=1.96e7, c=5.2e6, alpha=0.3)
    stepper = law.stepper(1e-5, scheme=scheme, x0=np.array([1e-4, -2e-4, 0.0]), n_elements=3)
    rng = np.random.default_rng(7)
    for x in 1e-4 + rng.normal(0, 1e-5, (50, 3)):
        stepper.commit(x)
    trial = rng.normal(0, 1e-4, 3)
    for fraction in (0.0, 0.5, 1.0):
        base, gain = stepper.affine(fraction)
        np.testing.assert_allclose(base + gain * trial, stepper.force(trial, fraction), rtol=1e-13, atol=1e-9)
