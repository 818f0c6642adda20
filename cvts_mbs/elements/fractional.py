"""Fractional-derivative (FD) Zener element (paper Eq. 1, 27, 31) and its implicit time stepper.

Law (Eq. 1), 0 < α < 1::

    F + a D^α F = b x + c D^α x

with a in s^α, b in N/m, c in N s^α/m, x in m, F in N. Complex stiffness (Eq. 27, 31)
K*(ω) = (b + c (iω)^α) / (1 + a (iω)^α): static stiffness b, high-frequency stiffness c/a > b.
Relaxation (unit step in x): G(t) = b + (c/a − b) E_α(−t^α/a).

With ω_0 = σ the implicit update of the Zener law is::

    F_n = [b x_n + c h^−α σ x_n + h^−α H_n] / (1 + a h^−α σ),
    dF_n/dx_n = (b + c h^−α σ) / (1 + a h^−α σ),

where H_n = Σ_{j>=1} ω_j g_{n−j} is the history of the single combined sequence g = c x − a F (one
history per element instead of two). Preload: an element with static displacement x0 starts from its
static state (x0, F0 = b x0) and the law acts on the deviation, F = b x0 + Zener(x − x0).

Time discretisation and memory modes: `cvts_mbs.elements.grunwald`.
"""

import numpy as np
from numba import njit

from ..checks import as_finite_array, broadcast, choice, non_negative, open_interval, positive
from ..errors import InputError
from ._history import drive
from .grunwald import (FAST_MAX_STEPS, MEMORY_MODES, SCHEMES, SHORT_WINDOW, _ExactMemory, _FastSum, _time_step,
                       discrete_symbol, fast_advance, gl_weights)
from .mittag_leffler import mittag_leffler_neg


class ZenerStepper:
    """Implicit time stepper of `FractionalZener` elements (create with `FractionalZener.stepper`).

    Per step: call `force` (trial, any number of times, no state change) and `tangent` while iterating,
    then `commit` once with the accepted displacement. All arrays have shape (n_elements,), x in m,
    F in N. The start state (before the first commit) is the static state (x0, b x0).
    """

    def __init__(self, law, dt, memory, scheme, x0, window, n_elements, horizon_steps=None):
        dt = _time_step(dt)
        memory = choice("memory", memory, MEMORY_MODES)
        scheme = SCHEMES[choice("scheme", scheme, SCHEMES)]
        if window is not None and memory != "short":
            raise InputError(f"window: only used with memory='short', got memory={memory!r}")
        window = SHORT_WINDOW if window is None else window
        if int(window) != window or window < 1:
            raise InputError(f"window: must be an integer >= 1, got {window!r}")
        a, b, c, alpha = law._parameters(n_elements)
        n = len(a)
        x0 = _preload(x0, n)
        self.n_elements = n
        self.dt = dt
        columns = alpha[:1] if np.all(alpha == alpha[0]) else alpha  # one weight column if α is shared
        kappa_sigma = dt**-alpha * scheme.scale(alpha)
        self._gain = (b + c * kappa_sigma) / (1.0 + a * kappa_sigma)
        self._history_gain = kappa_sigma / (1.0 + a * kappa_sigma)
        self._x0, self._f0 = x0, b * x0
        self._static_base = self._f0 - self._gain * x0     # F at x = 0 without the history (`affine`)
        self._a, self._c = a, c
        self._law = (x0, self._f0, self._gain, a, c)     # the law's arguments of `zener_step`
        taps = scheme.taps(columns)
        if memory == "fast":
            self._memory = _FastSum(columns, n, taps, FAST_MAX_STEPS if horizon_steps is None else horizon_steps)
        else:
            self._memory = _ExactMemory(lambda count: gl_weights(columns, count), n, taps,
                                        int(window) if memory == "short" else None)
        # history offsets of the last max(p, 2) steps, oldest first (the last: this step's), for `force`
        self._offsets = np.zeros((max(scheme.order, 2), n))
        self._stage_weights = {}

    def force(self, x, fraction=1.0):
        """Trial force (N, shape (n_elements,)) for displacement x (m) at t_{n−1} + fraction h.

        fraction = 1 is the step's own time t_n. Inside the step (the stages of an explicit
        Runge-Kutta step) the history sum is that of the past values interpolated to the shifted
        times t − j h by the polynomial through m = max(p, 2) consecutive grid values (p the scheme's
        order), which is Σ_i l_i(fraction) H_{n−m+1+i} with the Lagrange weights l_i of the same nodes
        (m = 2: (1 − fraction) H_{n−1} + fraction H_n): the scheme's law at off-grid times, with the
        O(h^m) error of the interpolation on the history term only.
        """
        return self._f0 + (self._gain * (x - self._x0) + self._offset(fraction))

    def affine(self, fraction=1.0):
        """(base, gain), each (n_elements,): the trial force of the step is ``base + gain x`` (N, N/m;
        `force` at the same ``fraction``), for compiled callers that evaluate it themselves."""
        return self._static_base + self._offset(fraction), self._gain

    def tangent(self, x=None):
        """dF_n/dx_n, N/m, shape (n_elements,); constant for this linear law (``x`` is not used)."""
        return self._gain.copy()

    def commit(self, x):
        """Accept the step with displacement x (m): update the memory, return the committed force (N)."""
        x = np.ascontiguousarray(x, dtype=float)
        force = np.empty(self.n_elements)
        if isinstance(self._memory, _FastSum):
            fast_commit(x, *self._law, self._history_gain, self._offsets, force, *self._memory.state)
        else:
            y = np.empty(self.n_elements)
            zener_step(x, *self._law, self._offsets, force, y)
            shift_offsets(self._offsets, self._history_gain, self._memory.advance(y))
        return force

    def load_history(self, x, force):
        """Continue from a recorded run: as if ``commit(x[i])`` had returned ``force[i]`` for each row.

        For a restart from saved results (and to prefill long histories in benchmarks); the forces are
        taken as given, not recomputed. Costs O(m n) for full/short memory, O(m n K) for fast.

        Parameters
        ----------
        x, force : array_like, shape (m,) or (m, n_elements), m and N
        """
        x, force = as_finite_array("x", x), as_finite_array("force", force)
        if x.ndim not in (1, 2) or x.shape != force.shape:
            shapes = f"{x.shape}, {force.shape}"
            raise InputError(f"x, force: must share a shape (m,) or (m, n_elements), got {shapes}")
        if len(x) == 0:
            return
        x = np.broadcast_to(x.reshape(len(x), -1), (len(x), self.n_elements))
        force = np.broadcast_to(force.reshape(len(x), -1), x.shape)
        single = min(len(self._offsets) - 1, len(x))   # rows on their own: `force`'s fraction needs
        if len(x) > single:                             # the offsets of the steps before
            self._extend(x[:-single], force[:-single])
        for i in range(len(x) - single, len(x)):
            self._extend(x[i : i + 1], force[i : i + 1])

    def _extend(self, x, force):
        """Memory update of `load_history` for the rows x, force (m, n_elements)."""
        y = np.ascontiguousarray(self._c * (x - self._x0) - self._a * (force - self._f0))
        shift_offsets(self._offsets, self._history_gain, self._memory.extend(y))

    def _offset(self, fraction):
        """History part of the force at t_{n−1} + fraction h (N): interpolated, see `force`."""
        if fraction == 1.0:
            return self._offsets[-1]
        weights = self._stage_weights.get(fraction)
        if weights is None:
            nodes = np.arange(2 - len(self._offsets), 2.0)      # the offsets' times, (t − t_{n−1}) / h
            weights = np.array([np.prod([(fraction - other) / (node - other) for other in nodes if other != node])
                                for node in nodes])
            self._stage_weights[fraction] = weights
        return weights @ self._offsets


@njit(cache=True)
def zener_step(x, x0, f0, gain, a, c, offsets, force, y):
    """The committed force of the step (into ``force``, N), F = b x0 + gain (x − x0) + offset (module notes), and
    the value y = c (x − x0) − a (F − b x0) of the history sequence g (into ``y``), for x (m) and the
    stepper's arrays (n,): x0 m, f0 = b x0 N, gain N/m; a s^α, c N s^α/m; offsets (p, n) N, the last this
    step's history part."""
    for i in range(x.size):
        deviation = x[i] - x0[i]
        force_deviation = gain[i] * deviation + offsets[-1, i]
        force[i] = f0[i] + force_deviation
        y[i] = c[i] * deviation - a[i] * force_deviation


@njit(cache=True)
def shift_offsets(offsets, history_gain, past):
    """Shift in the next step's history part of the force, history_gain * past (N; offsets (p, n), oldest first)."""
    for k in range(offsets.shape[0] - 1):
        offsets[k] = offsets[k + 1]
    for i in range(past.size):
        offsets[-1, i] = history_gain[i] * past[i]


@njit(cache=True)
def fast_commit(x, x0, f0, gain, a, c, history_gain, offsets, force, taps, ring, pre, recent, counts, reversed_weights,
                fold_powers, fold_decay, block_coefficients, tail, block):
    """`ZenerStepper.commit` with the fast memory in one compiled call: `zener_step`, `fast_advance` (the memory's
    state after ``force``, `_FastSum.state`), `shift_offsets`."""
    y = np.empty(x.size)
    past = np.empty(x.size)
    zener_step(x, x0, f0, gain, a, c, offsets, force, y)
    fast_advance(y, taps, ring, pre, recent, counts, reversed_weights, fold_powers, fold_decay, block_coefficients,
                 tail, block, past)
    shift_offsets(offsets, history_gain, past)


class FractionalZener:
    """Fractional-derivative Zener elements, F + a D^α F = b x + c D^α x (paper Eq. 1).

    One object holds ``n_elements`` elements; parameters are scalars or 1-D arrays broadcast to
    (n_elements,). Frequency and time functions return arrays with a trailing element axis,
    shape ``input.shape + (n_elements,)``, always.

    Parameters
    ----------
    a : s^α, > 0
    b : static stiffness, N/m, > 0
    c : N s^α/m, > 0, with c/a > b (the high-frequency stiffness exceeds the static one)
    alpha : order of the derivative, in (0, 1)
    """

    def __init__(self, a, b, c, alpha):
        alpha = open_interval("alpha", alpha, 0.0, 1.0)
        self.a, self.b, self.c, self.alpha = broadcast(
            a=positive("a", a), b=positive("b", b), c=positive("c", c), alpha=alpha
        )
        bad = self.c <= self.a * self.b
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InputError(
                f"c: must satisfy c/a > b (stiffening with frequency), got c/a ="
                f" {self.c[i] / self.a[i]:.6g} N/m <= b = {self.b[i]:.6g} N/m (element {i})"
            )

    @property
    def n_elements(self):
        return len(self.a)

    def complex_stiffness(self, freq_hz, dt=None, scheme="gl"):
        """K*(ω) = (b + c z)/(1 + a z), z = (iω)^α (Eq. 27, 31), N/m, shape freq_hz.shape + (n_elements,).

        With ``dt`` (s), z is the `discrete_symbol` of ``scheme``: the steady-state stiffness of the
        time stepper with that step, which a frequency solver can use to reproduce it exactly.
        """
        freq_hz = as_finite_array("freq_hz", freq_hz)[..., None]
        if dt is None:
            z = (2j * np.pi * freq_hz) ** self.alpha
        else:
            z = discrete_symbol(freq_hz, dt, self.alpha, scheme)
        return (self.b + self.c * z) / (1.0 + self.a * z)

    def storage_stiffness(self, freq_hz, dt=None, scheme="gl"):
        """Re K*, N/m, shape freq_hz.shape + (n_elements,)."""
        return self.complex_stiffness(freq_hz, dt, scheme).real

    def loss_factor(self, freq_hz, dt=None, scheme="gl"):
        """Im K* / Re K*, dimensionless, shape freq_hz.shape + (n_elements,)."""
        stiffness = self.complex_stiffness(freq_hz, dt, scheme)
        return stiffness.imag / stiffness.real

    def relaxation(self, t):
        """Force after a unit step in x at t = 0: G(t) = b + (c/a − b) E_α(−t^α/a), N/m.

        Parameters
        ----------
        t : array_like, s, >= 0

        Returns
        -------
        numpy.ndarray, shape t.shape + (n_elements,)
        """
        t = non_negative("t", t)[..., None]
        return self.b + (self.c / self.a - self.b) * mittag_leffler_neg(t**self.alpha / self.a, self.alpha)

    def stepper(self, dt, memory="fast", scheme="gl", x0=None, window=None, n_elements=None, horizon_steps=None):
        """A `ZenerStepper` with time step ``dt`` (s).

        Parameters
        ----------
        dt : float, s
        memory : ``"fast"`` (default; O(1) per step), ``"full"`` (exact, O(n)) or ``"short"``
        scheme : ``"gl"`` (default, first order), ``"bdf2"``, ``"bdf3"`` or ``"bdf4"`` (order 2, 3, 4 for
            inputs that start smoothly; `cvts_mbs.elements.grunwald`)
        x0 : static displacement per element, m (default 0); the start state is (x0, b x0)
        window : steps kept by ``memory="short"`` (default `SHORT_WINDOW`)
        n_elements : drive this many elements with a one-element law (parameters broadcast)
        horizon_steps : ``memory="fast"``: the steps its exponential sum must cover (default `FAST_MAX_STEPS`; a
            run of N steps needs N, and each decade less saves 4.6 of its 84 exponentials,
            `gl_tail_exponentials`); beyond it the oldest history is under-weighted
        """
        return ZenerStepper(self, dt, memory, scheme, x0, window, n_elements, horizon_steps)

    def force_history(self, x, dt, memory="fast", scheme="gl", x0=None, window=None):
        """Force response to a prescribed displacement history, step by step (see `stepper`).

        Parameters
        ----------
        x : array_like, m, shape (n_steps,) or (n_steps, n_elements): x at t_1, t_2, ... (rest before)

        Returns
        -------
        numpy.ndarray, N: shape (n_steps,) for 1-D x and a one-element law, else (n_steps, n_elements)
        (1-D x drives every element of a multi-element law).
        """
        x, shape = self._history_columns(x)
        stepper = self.stepper(dt, memory, scheme, x0, window, n_elements=x.shape[1])
        return drive(stepper, x).reshape(shape)

    def exact_force_history(self, x, dt, scheme="gl", x0=None):
        """The force history of the full-memory stepper, computed at once by FFT in O(N log N).

        For offline evaluation and as the reference of the memory modes. The stepper's recursion is
        D(ζ) F(ζ) = N(ζ) X(ζ) for power series in the step shift ζ, D = 1 + a s, N = b + c s,
        s = W(ζ)/h^α (`discrete_symbol`), so F = (N/D) X mod ζ^n_steps. N/D is analytic in |ζ| < 1: the
        product is evaluated on the circle |ζ| = ρ with 8 n_steps points, ρ^(8 n_steps) = 1e-15, which
        bounds the aliasing by 1e-15 of the force and amplifies rounding by ρ^−n_steps ≈ 75 only
        (1e-13 of the peak force, measured). Work per element: FFTs of length 8 n_steps.

        Arguments and result as `force_history` (there is no memory truncation to choose).
        """
        x, shape = self._history_columns(x)
        a, b, c, alpha = self._parameters(x.shape[1])
        x0 = _preload(x0, x.shape[1])
        symbol = SCHEMES[choice("scheme", scheme, SCHEMES)].symbol
        dt = _time_step(dt)
        steps = len(x)
        points = 8 * steps
        rho = np.exp(np.log(1e-15) / points)
        zeta = rho * np.exp(-2j * np.pi * np.arange(points // 2 + 1) / points)  # numpy's FFT sign
        scale = rho ** np.arange(steps)
        force = np.empty(x.shape)
        for i in range(x.shape[1]):
            s = symbol(zeta, alpha[i]) / dt ** alpha[i]
            spectrum = np.fft.rfft((x[:, i] - x0[i]) * scale, points) * (b[i] + c[i] * s) / (1.0 + a[i] * s)
            force[:, i] = b[i] * x0[i] + np.fft.irfft(spectrum, points)[:steps] / scale
        return force.reshape(shape)

    def _parameters(self, n_elements=None):
        """(a, b, c, alpha), each broadcast to (n_elements,) (default: this law's elements)."""
        n = self.n_elements if n_elements is None else n_elements
        if int(n) != n or n < 1 or self.n_elements not in (1, n):
            raise InputError(f"n_elements: must be >= 1 and fit the law's {self.n_elements} element(s), got {n}")
        return [np.array(np.broadcast_to(p, (int(n),))) for p in (self.a, self.b, self.c, self.alpha)]

    def _history_columns(self, x):
        """Displacement history as (n_steps, n_elements), and the shape of the force history."""
        x = as_finite_array("x", x)
        if x.ndim not in (1, 2) or len(x) == 0:
            raise InputError(f"x: must have shape (n_steps,) or (n_steps, n_elements), got {x.shape}")
        n = x.shape[1] if x.ndim == 2 else self.n_elements
        shape = x.shape if x.ndim == 2 or n == 1 else (len(x), n)
        return np.broadcast_to(x.reshape(len(x), -1), (len(x), n)), shape


def _preload(x0, n):
    """Static displacement per element, m, shape (n,)."""
    x0 = np.zeros(1) if x0 is None else as_finite_array("x0", x0)
    try:
        return np.array(np.broadcast_to(x0, (n,)))
    except ValueError:
        raise InputError(f"x0: must be a scalar or one value per element ({n}), got {x0.shape}") from None
