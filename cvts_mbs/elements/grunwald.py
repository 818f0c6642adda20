"""Grünwald–Letnikov-type discretisation of D^α and its history sums.

Time stepping (step h). A scheme replaces D^α f(t_n) by h^−α Σ_{j=0..n} ω_j f_{n−j}, the ω_j being
the power-series coefficients of a generating function W(ζ) (registry `SCHEMES`). All of them are
Lubich's convolution quadratures from the backward differentiation formulas BDF-p,

    W(ζ) = δ_p(ζ)^α,  δ_p(ζ) = Σ_{k=1..p} (1 − ζ)^k / k = (1 − ζ) q_p(ζ),

* ``"gl"`` (p = 1): Grünwald–Letnikov, W = (1 − ζ)^α, ω_j = w_j (`gl_weights`); first order;
* ``"bdf2"``, ``"bdf3"``, ``"bdf4"``: order p for inputs that start smoothly (below).

They are evaluated as GL on a prefiltered sequence: W = σ (1 − ζ)^α P(ζ)^α with σ = q_p(0)^α =
(Σ_{k=1..p} 1/k)^α and P = q_p / q_p(0), so ω = σ (w * v) with v the coefficients of P^α
(`Scheme.taps`, J.C.P. Miller's recurrence). The roots of q_p lie outside the unit disk (zero stability
of BDF-p, p <= 6; smallest modulus 3 for p = 2, 2.35 for p = 3, 1.78 for p = 4), so v decays
geometrically; it is kept down to `PREFILTER_TOLERANCE` of v_0 = 1 (for α in [0.02, 0.98]: BDF2 27-31
taps, BDF3 35-40, BDF4 50-57). BDF2 is W = (3/2)^α (1 − ζ)^α (1 − ζ/3)^α, v_i = w_i 3^−i.

Order at the start (Lubich 1986; no starting corrections): for a deviation from the static state that
starts as t^k (k = 0: a step), the error at a fixed t > 0 is O(h^p) + O(h^{k+1}), the second term with
the factor ζ(−k) (Riemann's zeta, from the regular part of the polylogarithm Σ_n n^k ζ^n at ζ = 1),
which vanishes for even k >= 2 and leaves O(h^{k+2}). The order is thus 1 after a step and at most 2
after a velocity jump (k = 1), for every scheme; a deviation that starts as t² from the constant
(static) history the model starts from, as after a force applied at t = 0, keeps order min(p, 4): BDF3
and BDF4 keep their order there. Measured: tests/test_cq_schemes.py.

Memory modes (one interface, strategy objects `_ExactMemory` / `_FastSum`, the prefilter inside):

* ``"full"``: the exact sum over the whole history, O(n) work and storage per step.
* ``"short"``: the last ``window`` steps only (default `SHORT_WINDOW`). The neglected tail bounds the
  force error by h^−α max|g| Σ_{j>window} |w_j| (a constant input then sees too much stiffness).
* ``"fast"`` (default): work and storage per step independent of the history length. For j >= 1 the
  GL weights are, from the Beta function B(j − α, 1 + α),

      w_j = −(sin πα / π) ∫_0^∞ e^{−(j−α)s} (1 − e^{−s})^α ds.

  With s = e^u and the trapezoidal rule in u (step `FAST_NODE_STEP`) this is a sum of exponentials
  w_j ≈ Σ_k c_k e^{−j s_k}, uniform in j over [`FAST_EXACT_STEPS`, `FAST_MAX_STEPS`] = [4, 1e9]; the
  u range ends where the integrand falls below `FAST_TOLERANCE` (`gl_tail_exponentials`): `FAST_NODES`
  = 84 nodes, the same for every α. Measured max relative weight error over j in [4, 1e9]: 5e-8
  (α = 0.02), 1.1e-7 (0.3), 1.9e-7 (0.5), 4.8e-7 (0.9), 5.7e-7 (0.98). Recent values (the last
  J0 − 1 to J0 + M − 2, M = `FAST_BLOCK`) are weighted exactly; older ones sit in one recursive sum
  per node, P_k = Σ_{j>=J0} e^{−(j−J0) s_k} y_{n0−j}, brought up to date once per block of M steps by
  a matrix product (`_FastSum`). The error bound of ``short`` applies with Σ_{j>window} |w_j|
  replaced by Σ_{j>=J0} |w_j − w̃_j| <= 6e-7 Σ_{j>=J0} |w_j|; for the Table 1 railpad at h = 1e-5 s
  that is a few 1e-6 of the force, and 1e-8 is measured over 1e5 steps (tests/test_fractional.py).
  Cost for 1,000 elements: benchmarks/fractional_memory.py.

Offline, `FractionalZener.exact_force_history` gives the full-memory result for a prescribed
displacement history at once by FFT (O(N log N)); the tests and the benchmark use it as reference.
"""

import dataclasses

import numpy as np
from numba import njit

from ..checks import as_finite_array, choice, open_interval, positive
from ..errors import InputError

#: First weight index J0 represented by exponentials in ``memory="fast"`` (w_1 .. w_{J0-1} are exact).
FAST_EXACT_STEPS = 4
#: Trapezoidal step in u = ln s for the exponential sum (sets the weight error, see the module notes).
FAST_NODE_STEP = 0.5
#: The exponential sum is accurate for weight indices up to this (far beyond any run).
FAST_MAX_STEPS = 10**9
#: Where the u-integrand is cut off at either end, relative to the weight.
FAST_TOLERANCE = 1e-8
#: Default window of ``memory="short"``, steps.
SHORT_WINDOW = 1000
#: Prefilter taps v_i are kept down to this magnitude (relative to v_0 = 1): the weights then err by at most
#: ~2.3e-13 (the dropped taps fall geometrically by the roots' 1 / 1.78 per step), far below the fast
#: memory's 6e-7; BDF4 keeps 42 taps (57 at 1e-17), and each costs one row of the per-step sum.
PREFILTER_TOLERANCE = 1e-13
#: Steps per block of ``memory="fast"``: the exponential sums are updated once per block.
FAST_BLOCK = 32
#: Rows per matrix product in bulk updates of the fast memory (`ZenerStepper.load_history`).
_BLOCK = 4096


def gl_weights(alpha, n):
    """Grünwald–Letnikov weights w_0 .. w_{n−1}: w_0 = 1, w_j = w_{j−1} (1 − (α + 1)/j).

    The coefficients of (1 − ζ)^α: w_j = (−1)^j binom(α, j) = Γ(j − α) / (Γ(−α) Γ(j + 1)).

    Parameters
    ----------
    alpha : float or array_like, any shape
    n : int >= 1, number of weights

    Returns
    -------
    numpy.ndarray, shape (n,) + alpha.shape
    """
    alpha = as_finite_array("alpha", alpha)
    if int(n) != n or n < 1:
        raise InputError(f"n: must be an integer >= 1, got {n!r}")
    j = np.arange(1, int(n)).reshape((-1,) + (1,) * alpha.ndim)
    weights = np.empty((int(n),) + alpha.shape)
    weights[0] = 1.0
    weights[1:] = np.cumprod(1.0 - (alpha + 1.0) / j, axis=0)
    return weights


def power_series_of_power(coefficients, alpha, n):
    """First n coefficients u_0 .. u_{n−1} of P(ζ)^α, P(ζ) = Σ_k p_k ζ^k with p_0 = 1.

    J.C.P. Miller's recurrence, from P (P^α)' = α P' P^α: u_0 = 1,
    n u_n = Σ_{k=1..min(n, deg P)} ((α + 1) k − n) p_k u_{n−k}.

    Parameters
    ----------
    coefficients : (deg P + 1,) p_0 = 1, p_1, ... (ascending powers of ζ)
    alpha : (m,) exponents
    n : int >= 1

    Returns
    -------
    numpy.ndarray, shape (n, m)
    """
    p = np.asarray(coefficients, dtype=float)
    out = np.zeros((int(n), len(alpha)))
    out[0] = 1.0
    for i in range(1, int(n)):
        k = np.arange(1, min(i, len(p) - 1) + 1)
        out[i] = (((alpha + 1.0) * k[:, None] - i) * p[k, None] * out[i - k]).sum(axis=0) / i
    return out


@dataclasses.dataclass(frozen=True)
class Scheme:
    """Lubich's convolution quadrature of D^α from BDF-p (p = 1: GL), see the module notes.

    Attributes
    ----------
    name : registry key
    order : p, the convergence order for inputs that start smoothly
    """

    name: str
    order: int

    @property
    def harmonic(self):
        """q_p(0) = Σ_{k=1..p} 1/k."""
        return sum(1.0 / k for k in range(1, self.order + 1))

    @property
    def polynomial(self):
        """P = q_p / q_p(0), q_p(ζ) = Σ_{k=1..p} (1 − ζ)^{k−1} / k: coefficients, ascending powers of ζ."""
        q = np.zeros(self.order)
        for k in range(1, self.order + 1):
            q[:k] += np.polynomial.polynomial.polypow([1.0, -1.0], k - 1) / k
        return q / self.harmonic

    def scale(self, alpha):
        """σ = ω_0 = q_p(0)^α."""
        return self.harmonic**alpha

    def symbol(self, zeta, alpha):
        """W(ζ) = σ (1 − ζ)^α P(ζ)^α for |ζ| <= 1. Principal powers: there |arg(1 − ζ)| <= π/2 and
        |arg P| <= 1.04 rad (p <= 4; on the circle, inside by the maximum principle), so this is the
        analytic W whose coefficients are the weights."""
        p = np.polynomial.polynomial.polyval(zeta, self.polynomial)
        return self.scale(alpha) * (1.0 - zeta) ** alpha * p**alpha

    def taps(self, alpha):
        """Prefilter v (v_0 = 1): the coefficients of P(ζ)^α down to `PREFILTER_TOLERANCE`, shape
        (n_taps, m) for alpha (m,) (the longest over the columns), or None for GL (P = 1)."""
        if self.order == 1:
            return None
        smallest_root = np.abs(np.polynomial.polynomial.polyroots(self.polynomial)).min()
        # twice the steps in which the roots' geometric decay alone reaches the tolerance
        n = int(np.ceil(2 * np.log(PREFILTER_TOLERANCE) / -np.log(smallest_root)))
        taps = power_series_of_power(self.polynomial, np.asarray(alpha, dtype=float), n)
        kept = np.flatnonzero(np.abs(taps).max(axis=1) >= PREFILTER_TOLERANCE)[-1] + 1
        return taps[:kept]


#: Registered time-stepping schemes of D^α.
SCHEMES = {name: Scheme(name, order) for name, order in (("gl", 1), ("bdf2", 2), ("bdf3", 3), ("bdf4", 4))}

#: Memory modes of `FractionalZener.stepper`.
MEMORY_MODES = ("fast", "full", "short")


def discrete_symbol(freq_hz, dt, alpha, scheme="gl"):
    """Fourier symbol of the discretised D^α: W(e^{−iωh}) / h^α, which replaces (iω)^α.

    A time stepper with step ``dt`` responds to a steady harmonic input exactly as the complex
    stiffness with (iω)^α replaced by this symbol, (δ_p(e^{−iωh})/h)^α. Relative error
    ≈ α (iωh)^p / (p + 1) (δ_p(e^{−x}) = x − x^{p+1}/(p + 1) + ...): GL αωh/2, BDF2 α(ωh)²/3,
    BDF3 α(ωh)³/4, BDF4 α(ωh)⁴/5 in magnitude.

    Parameters
    ----------
    freq_hz : array_like, Hz
    dt : float, s
    alpha : float or array_like broadcasting with ``freq_hz``
    scheme : one of `SCHEMES`

    Returns
    -------
    numpy.ndarray, complex, shape ``np.broadcast(freq_hz, alpha).shape``, s^−α
    """
    freq_hz = as_finite_array("freq_hz", freq_hz)
    dt = _time_step(dt)
    alpha = open_interval("alpha", alpha, 0.0, 1.0)
    zeta = np.exp(-2j * np.pi * freq_hz * dt)
    return SCHEMES[choice("scheme", scheme, SCHEMES)].symbol(zeta, alpha) / dt**alpha


def _tail_rates(max_steps=FAST_MAX_STEPS):
    """The nodes s_k of the exponential sum (see `gl_tail_exponentials`), shared by every α: a fixed grid in
    u = ln s, from where weights up to ``max_steps`` need it."""
    log_tol = np.log(FAST_TOLERANCE)
    u_low = -np.log(max_steps) + log_tol  # worst case α → 0
    u_high = np.log((2.0 - log_tol) / (FAST_EXACT_STEPS - 1.0))  # worst case α → 1
    k = np.arange(np.floor(u_low / FAST_NODE_STEP), np.ceil(u_high / FAST_NODE_STEP) + 1)
    return np.exp(FAST_NODE_STEP * k)


#: Decay rates s_k (per step) of the exponential sum of ``memory="fast"``; FAST_NODES of them.
FAST_RATES = _tail_rates()
FAST_NODES = len(FAST_RATES)


def gl_tail_exponentials(alpha, max_steps=FAST_MAX_STEPS):
    """Sum of exponentials w_j ≈ Σ_k c_k exp(−j s_k), for FAST_EXACT_STEPS <= j <= ``max_steps``
    (default `FAST_MAX_STEPS`; a run of N steps needs N: each decade less drops ln 10 / `FAST_NODE_STEP`
    ≈ 4.6 of the slowest nodes).

    Trapezoidal rule (step `FAST_NODE_STEP`) in u = ln s on the Beta-function integral of the weights
    (module notes). The u range ends where the integrand falls below `FAST_TOLERANCE` relative to the
    weight: at small s for j = ``max_steps`` (integrand ~ e^{(1+α)u}), at large s for
    j = FAST_EXACT_STEPS (integrand ~ exp(−(j − α) e^u)), each taken for the worst α, so that the
    nodes `FAST_RATES` are the same for every α (elements with different α share them, and a
    vectorised run equals element-by-element runs). Relative weight error: see the module notes.

    Parameters
    ----------
    alpha : float or array_like (m,), in (0, 1)
    max_steps : int >= 1, the largest j the sum must represent

    Returns
    -------
    rates : (K,) s_k, per step (`FAST_RATES`, K = `FAST_NODES`, for the default ``max_steps``)
    coefficients : (K,) + alpha.shape, c_k (all negative, like the weights)
    """
    alpha = open_interval("alpha", alpha, 0.0, 1.0)
    if isinstance(max_steps, bool) or int(max_steps) != max_steps or max_steps < 1:
        raise InputError(f"max_steps: must be a whole number >= 1, got {max_steps!r}")
    rates = FAST_RATES if max_steps == FAST_MAX_STEPS else _tail_rates(max(max_steps, FAST_EXACT_STEPS))
    s = rates.reshape((-1,) + (1,) * alpha.ndim)
    integrand = s * np.exp(alpha * s) * (-np.expm1(-s)) ** alpha  # ds = s du; e^{αs}: the e^{−js} is apart
    return rates, -(np.sin(np.pi * alpha) / np.pi) * FAST_NODE_STEP * integrand


def _time_step(dt):
    dt = positive("dt", dt)
    if dt.ndim != 0:
        raise InputError(f"dt: must be a scalar time step, got shape {dt.shape}")
    return float(dt)


def _contract(weights, rows):
    """Σ_j weights[j] rows[j] per column; weights (m, 1) (one α for all columns) or (m, n)."""
    if weights.shape[1] == 1:
        return weights[:, 0] @ rows
    return np.einsum("jn,jn->n", weights, rows)


class _Buffer:
    """Rows appended over time, oldest first, as one contiguous view; the owner drops old rows."""

    def __init__(self, n_columns):
        self._data = np.zeros((1024, n_columns))
        self._start = self._stop = 0

    def __len__(self):
        return self._stop - self._start

    @property
    def rows(self):
        return self._data[self._start : self._stop]

    def append(self, row):
        if self._stop == len(self._data):
            self._compact(1)
        self._data[self._stop] = row
        self._stop += 1

    def extend(self, block):
        if self._stop + len(block) > len(self._data):
            self._compact(len(block))
        self._data[self._stop : self._stop + len(block)] = block
        self._stop += len(block)

    def drop(self, count):
        """Remove the ``count`` oldest rows; return them (a view, valid until the next append/extend)."""
        self._start += count
        return self._data[self._start - count : self._start]

    def _compact(self, extra):
        """Move the rows to the front; grow the array (doubling) if they and ``extra`` more do not fit."""
        rows = self.rows
        if len(rows) + extra > len(self._data):
            data = np.empty((2 * (len(rows) + extra), self._data.shape[1]))
            data[: len(rows)] = rows
            self._data = data
        else:
            self._data[: len(rows)] = rows
        self._start, self._stop = 0, len(rows)


def _prefilter_block(past, y, taps):
    """The prefiltered values y_i + Σ_{j>=1} v_j y_{i−j} of the rows ``y`` (m, n), after the raw values ``past``
    (oldest first; fewer than the taps' lag means a zero history before them); taps (n_taps, 1 or n)."""
    lag = len(taps) - 1
    past = past[max(len(past) - lag, 0):] if lag else past[:0]
    padded = np.concatenate([np.zeros((lag - len(past), y.shape[1])), past, y])
    return sum(tap * padded[lag - i: lag - i + len(y)] for i, tap in enumerate(taps))


class _ExactMemory:
    """Σ_{j>=1} ω_j y_{n−j} of the scheme, ω = w * v (the weights after the prefilter ``taps`` v, module notes), over
    the stored past: all of it, or the last ``window`` prefiltered values (the reference memories, numpy).

    ``weights(count)`` returns w_0 .. w_{count−1}, shape (count, 1 or n_columns); ``taps`` (n_taps, 1 or n) or None.
    """

    def __init__(self, weights, n_columns, taps, window=None):
        self._weights = weights
        self._window = window
        self._taps = np.ones((1, 1)) if taps is None else taps
        self._filtered = _Buffer(n_columns)
        self._raw = _Buffer(n_columns)          # the last n_taps − 1 raw values, for the prefilter
        self._reversed = np.empty((0, 1))       # _reversed[-j] = w_j

    def advance(self, y):
        """Append the raw value y (n_columns,); return the history Σ_{j>=1} ω_j y_{n+1−j} of the next step."""
        return self.extend(y[None])

    def extend(self, block):
        """Append the raw values ``block`` (m, n_columns), oldest first; return the next step's history."""
        filtered = _prefilter_block(self._raw.rows, block, self._taps)
        self._raw.extend(block)
        self._raw.drop(max(len(self._raw) - (len(self._taps) - 1), 0))
        self._filtered.extend(filtered)
        if self._window is not None and len(self._filtered) > self._window:
            self._filtered.drop(len(self._filtered) - self._window)
        rows = self._filtered.rows
        if len(rows) > len(self._reversed):
            size = self._window or max(2 * len(rows), 1024)
            self._reversed = np.ascontiguousarray(self._weights(size + 1)[size:0:-1])
        # the raw values' part of the next filtered value, v_1 y_n + v_2 y_{n−1} + ... (its ω_0 share)
        raw = self._raw.rows
        pre = _contract(self._taps[len(self._taps) - 1:0:-1][len(self._taps) - 1 - len(raw):], raw)
        return _contract(self._reversed[len(self._reversed) - len(rows):], rows) + pre


class _FastSum:
    """The history sum of ``memory="fast"``, at a cost per step independent of the history length (module notes),
    compiled (`fast_advance`, with the Zener law's step in `cvts_mbs.elements.fractional.fast_commit`; the numpy
    `_ExactMemory` with the same weights is its reference).

    The prefilter keeps the last n_taps − 1 raw values in a ring. Of the prefiltered values, the recent
    ones y_{n−1} .. y_{n0−J0+1} (J0 − 1 to J0 + M − 2 of them, M = `FAST_BLOCK`) are weighted exactly; older
    ones enter exponential sums P_k(n0) = Σ_{j>=J0} e^{−(j−J0) s_k} y_{n0−j}. These are brought up to date once
    per block of M steps (a matrix product), and so is their contribution to each step of the block,
    Σ_k c_k e^{−(J0+m) s_k} P_k(n0) at n = n0 + m (another). Per step there remain two short exact sums.
    """

    def __init__(self, alpha, n_columns, taps, max_steps=FAST_MAX_STEPS):
        j0, block = FAST_EXACT_STEPS, FAST_BLOCK
        rates, coefficients = gl_tail_exponentials(alpha, max_steps)
        self._taps = np.ones((1, len(alpha))) if taps is None else np.ascontiguousarray(taps)
        self._ring = np.zeros((len(self._taps) - 1, n_columns))
        self._pre = np.zeros(n_columns)
        self._recent = np.zeros((j0 - 1 + block, n_columns))
        self._counts = np.array([len(self._ring) - 1, 0, 0])     # ring head (newest), ring fill, recent values
        self._reversed = np.ascontiguousarray(gl_weights(alpha, j0 + block - 1)[:0:-1])  # w_{J0+M-2} .. w_1
        self._rates = rates
        self._fold_powers = _powers(rates, block)
        self._fold_decay = np.exp(-block * rates)
        # (M, K, 1 or n): c_k e^{−(J0+m) s_k}
        decay = np.exp(-np.outer(j0 + np.arange(block), rates))
        self._block_coefficients = np.ascontiguousarray(decay[:, :, None] * coefficients)
        self._tail = np.zeros((len(rates), n_columns))
        self._block = np.zeros((block, n_columns))

    @property
    def state(self):
        """The arrays `fast_advance` updates after its ``y``, in its order."""
        return (self._taps, self._ring, self._pre, self._recent, self._counts, self._reversed, self._fold_powers,
                self._fold_decay, self._block_coefficients, self._tail, self._block)

    def extend(self, block):
        """Append the raw values ``block`` (m, n_columns), oldest first (bulk: matrix products); return the next
        step's history."""
        head, filled, count = self._counts
        ring = self._ring[(head - np.arange(filled - 1, -1, -1)) % max(len(self._ring), 1)]  # oldest first
        raw = np.concatenate([ring, block])[-len(self._ring):] if len(self._ring) else ring
        filtered = np.concatenate([self._recent[:count], _prefilter_block(ring, block, self._taps)])
        kept = min(FAST_EXACT_STEPS - 1 + max(len(filtered) - (FAST_EXACT_STEPS - 1), 0) % FAST_BLOCK, len(filtered))
        old = filtered[:len(filtered) - kept]
        for start in range(0, len(old), _BLOCK):
            chunk = old[start:start + _BLOCK]
            powers = _powers(self._rates, len(chunk))
            self._tail *= powers[:, :1] * np.exp(-self._rates)[:, None]
            self._tail += powers @ chunk
        if len(old):
            _block_sums(self._block_coefficients, self._tail, self._block)
        self._recent[:kept] = filtered[len(filtered) - kept:]
        self._ring[:len(raw)] = raw
        self._counts[:] = (len(raw) - 1) % max(len(self._ring), 1), len(raw), kept
        out = np.empty_like(self._pre)
        fast_history(self._taps, self._ring, self._pre, self._recent, self._counts, self._reversed, self._block, out)
        return out


def _powers(rates, count):
    """(K, count) e^{−(count−1−i) s_k}: weights of ``count`` consecutive values folded in."""
    powers = np.exp(-np.outer(rates, np.arange(count - 1, -1, -1)))
    powers[powers < 1e-300] = 0.0  # no subnormals in the products
    return powers


@njit(cache=True)
def _block_sums(block_coefficients, tail, block):
    """block[m] = Σ_k c_k e^{−(J0+m) s_k} P_k (`_FastSum`): (M, K, 1 or n) coefficients, (K, n) sums."""
    if block_coefficients.shape[2] == 1:
        block[:] = np.dot(np.ascontiguousarray(block_coefficients[:, :, 0]), tail)
        return
    block[:] = 0.0
    for m in range(block.shape[0]):
        for k in range(tail.shape[0]):
            for col in range(tail.shape[1]):
                block[m, col] += block_coefficients[m, k, col] * tail[k, col]


@njit(cache=True)
def _weighted_rows(weights, first, rows, count, out):
    """out += Σ_{i<count} weights[first + i] rows[i] per column; weights (., 1 or n)."""
    wide = weights.shape[1] > 1
    for i in range(count):
        if wide:
            for col in range(out.size):
                out[col] += weights[first + i, col] * rows[i, col]
        else:
            w = weights[first + i, 0]
            for col in range(out.size):
                out[col] += w * rows[i, col]


@njit(cache=True)
def fast_history(taps, ring, pre, recent, counts, reversed_weights, block, out):
    """The next step's history of `_FastSum` into ``out`` (n,), and the prefilter's part of the next value into
    ``pre``: Σ_{j=1..fill} v_j y_{n+1−j} over the ring (newest at ``counts[0]``)."""
    head, filled, count = counts[0], counts[1], counts[2]
    out[:] = block[max(count - (FAST_EXACT_STEPS - 1), 0)]
    _weighted_rows(reversed_weights, reversed_weights.shape[0] - count, recent, count, out)
    pre[:] = 0.0
    wide = taps.shape[1] > 1
    for j in range(1, filled + 1):
        row = ring[(head - j + 1) % ring.shape[0]]
        for col in range(pre.size):
            pre[col] += taps[j, col if wide else 0] * row[col]
    out += pre


@njit(cache=True)
def fast_advance(y, taps, ring, pre, recent, counts, reversed_weights, fold_powers, fold_decay, block_coefficients,
                 tail, block, out):
    """Append the raw value y (n,) to `_FastSum`'s state (updated in place) and write the next step's history
    into ``out`` (n,): the prefiltered value y + pre into the recent values; every M of them, the oldest M
    folded into the exponential sums and the block's contributions recomputed."""
    n_ring = ring.shape[0]
    count = counts[2]
    for col in range(y.size):
        recent[count, col] = y[col] + pre[col]
    if n_ring:
        counts[0] = (counts[0] + 1) % n_ring
        ring[counts[0]] = y
        counts[1] = min(counts[1] + 1, n_ring)
    count += 1
    block_size = fold_powers.shape[1]
    if count == recent.shape[0]:
        for k in range(tail.shape[0]):
            tail[k] *= fold_decay[k]
        tail += np.dot(fold_powers, recent[:block_size])
        recent[:count - block_size] = recent[block_size:count].copy()
        count -= block_size
        _block_sums(block_coefficients, tail, block)
    counts[2] = count
    fast_history(taps, ring, pre, recent, counts, reversed_weights, block, out)
