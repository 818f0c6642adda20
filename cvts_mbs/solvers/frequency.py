"""Frequency-domain steady state and random vibration of the coupled model (paper §2.3, Eq. 26-39).

Harmonic motion ``q e^{i omega t}`` of the linearised model: the Zener elements with their complex
stiffness (Eq. 27, 31), Berg friction by equivalent linearisation (Eq. 28, 32) at the rms response
amplitude iterated to a fixed point, the Hertz contacts linearised about the static wheel loads,
and the vertical irregularity r(omega) at wheelset j delayed by its distance behind wheelset 1,
r_j = r e^{-i omega x_j / V} (same profile on both rails).

Substructuring (exact): the contacts are the only coupling between the vehicle (car body, bogies,
wheelsets) and the rails. Each rail on its pads has the dynamic stiffness
``A(omega) = diag(omega_r^2 - omega^2 + 2 i zeta omega_r omega) + k_pad(omega) G``, ``G = Phi_p^T W Phi_p``
with the pad-node shares W, since all pad nodes carry the same law scaled by their share. With pads
filling a pinned rail periodically, G couples a mode of axial order n only to orders +-n + 2 P m
(P pads): A is block diagonal after a permutation of the modes; the blocks are found from the
sparsity of G and solved for all frequencies by a compiled elimination (`_solve_block`); the end
dampers (few points) are a low-rank update (Woodbury) in the few element-shape directions each
block has (`RailReceptance`). The vehicle on its Hertz springs (rail side fixed) is solved by block
elimination of the wheelsets (`_Vehicle`); its contact dynamic stiffness T and the rails' contact
receptance R then give the contact forces, (I + R T) e = r, p = T e. The parts that depend neither
on frequency nor on friction are built once per model (`_substructures`); in the friction
iteration a rail or vehicle solve is redone only when its stiffness changed.

PSDs are one-sided per Hz, S_y(f) = |H_y(f)|^2 S_r(f), with S_r the one-sided irregularity PSD in
m^2/Hz at the running speed (`cvts_mbs.excitation.spectra`).
"""

import dataclasses
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

from .. import checks
from ..errors import InputError, SolverError
from ..modal.basis import rail_blocks
from ..model import rail_pad_shapes
from .track import damping_correction, implicit_constants
from ..results import FrequencyResult

#: Complex entries of the modal responses of one batch of frequencies (memory cap, ~16 bytes each).
BATCH_ENTRIES = 4_000_000
#: Threads solving batches of frequencies at once in `RailReceptance` (the compiled kernels and numpy
#: release the GIL): the usable cores. With one BLAS thread, as the CLI, tests and benchmarks set it,
#: the cores are not oversubscribed.
THREADS = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
#: Singular values of a block's element shapes below this fraction of the largest are dropped (round-off).
SHAPE_RANK_TOLERANCE = 1e-12
#: Relative change of the friction amplitudes that ends the fixed-point iteration.
FRICTION_TOLERANCE = 1e-3


class RailReceptance:
    """Rail-on-pads receptances (m/N) between the contact points and observation rows.

    The pads (all with one law) enter as ``k_pad(omega) G``, block diagonal in groups of modes; a few
    further point elements on the rail (the end dampers) with dynamic stiffnesses z_d(omega) enter as the
    low-rank term ``Phi_d^T diag(z_d) Phi_d``, solved exactly by the Woodbury identity
    ``A^-1 = A0^-1 - A0^-1 Phi_d^T (I + Z Phi_d A0^-1 Phi_d^T)^-1 Z Phi_d A0^-1``.

    Per block b of modes the element shapes have few independent rows, ``Phi_d[:, b] = Q_b R_b`` (SVD;
    singular values below `SHAPE_RANK_TOLERANCE` of the largest are round-off and dropped; 4 of 40 on
    the solid rail): a block is solved for the n_c loads and the r_b rows of R_b only (`_solve_block`,
    all frequencies at once), ``Phi_d A0^-1 Phi_d^T = sum_b Q_b (R_b A_b^-1 R_b^T) Q_b^T``, and the
    Woodbury correction is applied to the modal load responses before they are observed.

    Parameters
    ----------
    omega_r : (n_r,) rail natural frequencies, rad/s
    damping_ratio : modal damping ratio of the rail
    pad_shapes : (n_nodes, n_r) vertical mode shapes at the pad nodes
    shares : (n_nodes,) pad share of each node
    load_shapes : (n_c, n_r) shapes at the contact points
    observe_shapes : (n_o, n_r) shapes at the observation points
    element_shapes : (n_d, n_r) shapes at the further point elements, or None
    """

    def __init__(self, omega_r, damping_ratio, pad_shapes, shares, load_shapes, observe_shapes, element_shapes=None):
        coupling = pad_shapes.T @ (shares[:, None] * pad_shapes)
        self.blocks = rail_blocks(coupling)
        self.n_loads = load_shapes.shape[0]
        elements = np.zeros((0, omega_r.size)) if element_shapes is None else np.asarray(element_shapes, dtype=float)
        floor = SHAPE_RANK_TOLERANCE * (np.linalg.norm(elements, 2) if elements.size else 0.0)
        self._parts, bases = [], []
        for modes in self.blocks:
            u, s, vt = np.linalg.svd(elements[:, modes], full_matrices=False)
            keep = s > floor
            bases.append(u[:, keep])
            diagonal = np.stack([omega_r[modes] ** 2, 2 * damping_ratio * omega_r[modes], np.ones(modes.size)])
            self._parts.append((diagonal, coupling[np.ix_(modes, modes)][None].copy(),
                                np.vstack([load_shapes[:, modes], s[keep, None] * vt[keep]]).T.copy()))
        self._basis = np.hstack(bases)                                    # [Q_1 .. Q_B], (n_d, sum r_b)
        self._ranks = np.cumsum([0] + [q.shape[1] for q in bases])       # columns of Q_b in it
        self._observe = observe_shapes[:, np.concatenate(self.blocks)]   # columns in block order

    def __call__(self, omega, pad_stiffness, element_stiffness=None, symbols=None):
        """(n_f, n_o, n_c) receptances.

        ``pad_stiffness`` (n_f,) k_pad(omega) of a whole pad, N/m; ``element_stiffness`` (n_f, n_d) the
        dynamic stiffness k + i omega c of each further point element, N/m; ``symbols`` (s1, s2), each
        (n_f,): what multiplies velocity and acceleration amplitudes (default i omega, -omega^2;
        `integrator_symbols` for those of a time integrator).
        """
        s1, s2 = (1j * omega, -omega**2) if symbols is None else symbols
        s1, s2 = (np.ascontiguousarray(x, dtype=complex) for x in (s1, s2))
        pad_stiffness = np.ascontiguousarray(pad_stiffness, dtype=complex).reshape(-1, 1)
        z = None if element_stiffness is None else np.asarray(element_stiffness, dtype=complex)
        out = np.empty((omega.size, self._observe.shape[0], self.n_loads), dtype=complex)
        chunk = max(1, BATCH_ENTRIES // (self._observe.shape[1] * max(part[2].shape[1] for part in self._parts)))
        n_batches = max(-(-omega.size // chunk), min(THREADS, omega.size))
        bounds = np.linspace(0, omega.size, n_batches + 1).astype(int)

        def solve(lo, hi):
            out[lo:hi] = self._solve_chunk(s1[lo:hi], s2[lo:hi], pad_stiffness[lo:hi], None if z is None else z[lo:hi])

        if n_batches == 1:
            solve(0, omega.size)
        else:
            with ThreadPoolExecutor(min(THREADS, n_batches)) as pool:
                list(pool.map(solve, bounds[:-1], bounds[1:]))
        return out

    def _solve_chunk(self, s1, s2, pad_stiffness, z):
        """Receptances (n_f, n_o, n_c) of one batch of frequencies; modal arrays are (modes, n_f, columns)."""
        n_c = self.n_loads
        solved = []                                                  # A0^-1 [L_b; R_b]^T, (m_b, n_f, n_c + r_b)
        for diagonal, coupling, loads in self._parts:
            x = np.empty((loads.shape[0], s1.size, loads.shape[1]), dtype=complex)
            _solve_block(diagonal, coupling, s1, s2, pad_stiffness, loads, x)
            solved.append(x)
        modal = np.concatenate([x[..., :n_c] for x in solved])          # A0^-1 L^T
        n_d, ranks = self._basis.shape[0], self._ranks
        if n_d:
            # [Phi_d A0^-1 L^T | Phi_d A0^-1 Phi_d^T] = sum_b Q_b [R_b x_L | R_b x_R Q_b^T]
            stacked = np.empty((ranks[-1], s1.size, n_c + n_d), dtype=complex)
            for lo, hi, (*_, loads), x in zip(ranks[:-1], ranks[1:], self._parts, solved):
                rx = _real_left_product(loads[:, n_c:].T, x)
                stacked[lo:hi, :, :n_c] = rx[..., :n_c]
                np.matmul(rx[..., n_c:], self._basis[:, lo:hi].T, out=stacked[lo:hi, :, n_c:])
            products = _real_left_product(self._basis, stacked).transpose(1, 0, 2)
            capacitance = np.eye(n_d) + z[:, :, None] * products[..., n_c:]
            correction = np.linalg.solve(capacitance, z[:, :, None] * products[..., :n_c])
            # A^-1 L^T = A0^-1 L^T - A0^-1 Phi_d^T correction, A0^-1 Phi_d^T = x_R Q_b^T in block b
            weights = _real_left_product(self._basis.T, np.ascontiguousarray(correction.transpose(1, 0, 2)))
            rows = np.cumsum([0] + [x.shape[0] for x in solved])
            for lo, hi, start, stop, x in zip(ranks[:-1], ranks[1:], rows[:-1], rows[1:], solved):
                _subtract_products(modal[start:stop], x, weights[lo:hi])
        return _real_left_product(self._observe, modal).transpose(1, 0, 2)


def _real_left_product(real, stack):
    """(k, n_f, c): ``real @ stack[:, f, :]`` for a real (k, m) matrix and a complex (m, n_f, c) stack, as
    one real matrix product."""
    m, n_f, c = stack.shape
    columns = np.ascontiguousarray(stack).view(float).reshape(m, -1)
    return (real @ columns).view(complex).reshape(real.shape[0], n_f, c)


#: Frequencies per tile of `_solve_block` (innermost, vectorised).
SOLVE_TILE = 32


@njit(cache=True, fastmath=True, nogil=True)
def _solve_block(diagonal, couplings, s1, s2, weights, loads, out):
    """out (m, n_f, c) = A^-1 loads at each frequency for ``A = diag(diagonal[0] + s1 diagonal[1] +
    s2 diagonal[2]) + sum_g weights[:, g] couplings[g]``: Gaussian elimination with partial pivoting
    (as LAPACK getrf, pivot by |re| + |im|), frequencies innermost in tiles of `SOLVE_TILE`, real and
    imaginary parts apart.

    diagonal (3, m) stiffness (1/s^2 or N/m), damping (1/s or N s/m), mass (1 or kg); couplings
    (n_g, m, m); loads (m, c) real; s1, s2 (n_f,) the velocity and acceleration symbols; weights
    (n_f, n_g) N/m (complex)."""
    m, c, n_f = loads.shape[0], loads.shape[1], s1.size
    n = m + c
    re = np.empty((m, n, SOLVE_TILE))
    im = np.empty((m, n, SOLVE_TILE))
    for start in range(0, n_f, SOLVE_TILE):
        tile = min(SOLVE_TILE, n_f - start)
        for i in range(m):                                           # [A | loads]
            for j in range(m):
                for t in range(tile):
                    re[i, j, t] = 0.0
                    im[i, j, t] = 0.0
                for g in range(couplings.shape[0]):
                    for t in range(tile):
                        re[i, j, t] += weights[start + t, g].real * couplings[g, i, j]
                        im[i, j, t] += weights[start + t, g].imag * couplings[g, i, j]
            for t in range(tile):
                d = diagonal[0, i] + s1[start + t] * diagonal[1, i] + s2[start + t] * diagonal[2, i]
                re[i, i, t] += d.real
                im[i, i, t] += d.imag
            for j in range(c):
                for t in range(tile):
                    re[i, m + j, t] = loads[i, j]
                    im[i, m + j, t] = 0.0
        for p in range(m):                                           # elimination
            for t in range(tile):
                row, best = p, abs(re[p, p, t]) + abs(im[p, p, t])
                for i in range(p + 1, m):
                    size = abs(re[i, p, t]) + abs(im[i, p, t])
                    if size > best:
                        row, best = i, size
                if row != p:
                    for j in range(p, n):
                        re[p, j, t], re[row, j, t] = re[row, j, t], re[p, j, t]
                        im[p, j, t], im[row, j, t] = im[row, j, t], im[p, j, t]
            for i in range(p + 1, m):
                for t in range(tile):
                    pr, pi, ar, ai = re[p, p, t], im[p, p, t], re[i, p, t], im[i, p, t]
                    size = pr * pr + pi * pi
                    re[i, p, t] = (ar * pr + ai * pi) / size
                    im[i, p, t] = (ai * pr - ar * pi) / size
                for j in range(p + 1, n):
                    for t in range(tile):
                        lr, li, br, bi = re[i, p, t], im[i, p, t], re[p, j, t], im[p, j, t]
                        re[i, j, t] -= lr * br - li * bi
                        im[i, j, t] -= lr * bi + li * br
        for p in range(m - 1, -1, -1):                               # back substitution
            for j in range(m, n):
                for q in range(p + 1, m):
                    for t in range(tile):
                        ur, ui, xr, xi = re[p, q, t], im[p, q, t], re[q, j, t], im[q, j, t]
                        re[p, j, t] -= ur * xr - ui * xi
                        im[p, j, t] -= ur * xi + ui * xr
                for t in range(tile):
                    pr, pi, ar, ai = re[p, p, t], im[p, p, t], re[p, j, t], im[p, j, t]
                    size = pr * pr + pi * pi
                    re[p, j, t] = (ar * pr + ai * pi) / size
                    im[p, j, t] = (ai * pr - ar * pi) / size
        for i in range(m):
            for t in range(tile):
                for j in range(c):
                    out[i, start + t, j] = complex(re[i, m + j, t], im[i, m + j, t])


@njit(cache=True, nogil=True)
def _subtract_products(modal, solved, weights):
    """modal[:, f] -= solved[:, f, n_c:] @ weights[:, f] in place: modal (m, n_f, n_c), solved (m, n_f,
    n_c + r), weights (r, n_f, n_c)."""
    m, n_f, n_c = modal.shape
    for i in range(m):
        for f in range(n_f):
            for k in range(n_c):
                total = modal[i, f, k]
                for j in range(weights.shape[0]):
                    total -= solved[i, f, n_c + j] * weights[j, f, k]
                modal[i, f, k] = total


def integrator_symbols(freq_hz, step_s, spectral_radius, integrator="generalized-alpha"):
    """(s1, s2): the factors that turn a displacement amplitude into the velocity and acceleration
    amplitudes in the steady state of an implicit integrator (`implicit_constants`: generalized-alpha with
    rho_inf, or Newmark) in Arnold and Bruels' form (as Exudyn) with step h, z = e^{i omega h}:

        s2 = a/q = (z - 1)^2 / (h^2 P (G + B (z - 1))),   s1 = v/q = G (z - 1) / (h (G + B (z - 1))),

    P = ((1 - a_f) z + a_f) / ((1 - a_m) z + a_m), G = 1 - gamma + gamma z, B = 1/2 - beta + beta z;
    they tend to i omega and -omega^2 as omega h -> 0. With them (and the GL symbol of the FD laws) the
    frequency solver reproduces a linear time-domain run's steady state exactly.
    """
    alpha_m, alpha_f, gamma, beta = implicit_constants(integrator, spectral_radius)
    h = float(checks.positive("step_s", step_s))
    z = np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * h)
    p = ((1 - alpha_f) * z + alpha_f) / ((1 - alpha_m) * z + alpha_m)
    g = 1 - gamma + gamma * z
    b = 0.5 - beta + beta * z
    denominator = g + b * (z - 1)
    return g * (z - 1) / (h * denominator), (z - 1) ** 2 / (h**2 * p * denominator)


def rail_damping_symbol(freq_hz, step_s, symbols, kappa):
    """Velocity symbol of the rails' modal damping in the co-simulation's track: v* = v - kappa h (3 a_{n+1}
    - 4 a_n + a_{n-1}) (`cvts_mbs.solvers.track.damping_correction`), s1 - kappa h (3 - 4 / z + 1 / z^2) s2 with
    z = e^{i omega h} and the integrator's (s1, s2) (`integrator_symbols`); s1 for kappa = 0."""
    s1, s2 = symbols
    z = np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * step_s)
    return s1 - kappa * step_s * (3 - 4 / z + 1 / z**2) * s2


#: Vehicle outputs (`CoupledModel.outputs`) observed by the frequency solver.
VEHICLE_OUTPUTS = ("car_body", "bogie", "wheelset")
#: The vehicle's spring groups, in `_Vehicle.rows` order (4 secondary, 8 primary, 8 contacts).
SPRINGS = ("secondary", "primary", "contacts")


class _Vehicle:
    """The vehicle (car body, bogies, wheelsets) on rigid rails: ``A_g(omega) = K + s1 C + s2 M +
    sum_e k_e(omega) r_e r_e^T`` over its springs e (secondary, primary, linearised Hertz contacts with
    the rail side fixed), so regular down to omega = 0.

    A wheelset's coordinates (modal: K, C, M diagonal) meet only its own springs, and the rest (car
    body, bogies: the border) only through the primary springs (both checked). Each wheelset's block
    is solved (`_solve_block`) for the wheelset-side rows of those springs and for its contacts; the
    border then solves its Schur complement (block elimination, exact).
    """

    def __init__(self, model):
        index = np.arange(model.blocks["wheelset_3"].stop)

        def dense(rows):
            return rows[:, index].toarray()

        groups, self.n_q = model.groups, index.size
        self.rows = np.vstack([dense(groups[name].rows) for name in SPRINGS])         # (n_e, n_q)
        stiffness, damping = dense(model.stiffness[index]), dense(model.damping[index])
        contacts = dense(groups["contacts"].rows)
        self.loads = contacts.T                                     # unit forces at the 8 contacts
        observed = {"contacts": contacts, "primary": dense(groups["primary"].rows)}
        observed |= {name: dense(model.outputs[name]) for name in VEHICLE_OUTPUTS}
        self.observe = np.vstack(list(observed.values()))           # displacements, deflections, outputs
        bounds = np.cumsum([0] + [rows.shape[0] for rows in observed.values()])
        self.slices = {name: slice(lo, hi) for name, lo, hi in zip(observed, bounds[:-1], bounds[1:])}
        blocks = [model.blocks[f"wheelset_{j}"] for j in range(4)]                  # slices of index
        self.border = np.setdiff1d(index, np.concatenate([index[w] for w in blocks]))
        border = np.ix_(self.border, self.border)
        self.border_matrices = np.stack([stiffness[border], damping[border], np.diag(model.mass[self.border])])
        structural = np.abs(stiffness) + np.abs(damping)
        np.fill_diagonal(structural, 0.0)
        meets = np.abs(self.rows).T @ np.abs(self.rows)                   # coordinates sharing a spring
        self.wheelsets = []
        for w in blocks:
            others = np.setdiff1d(index, np.concatenate([index[w], self.border]))     # the other wheelsets
            if structural[w].any() or meets[w][:, others].any():
                raise SolverError("frequency solver: a wheelset block is not modal or meets more than its springs")
            springs = np.flatnonzero(self.rows[:, w].any(axis=1))
            bridges = springs[self.rows[np.ix_(springs, self.border)].any(axis=1)]
            loaded = np.flatnonzero(self.loads[w].any(axis=0))
            shapes = self.rows[springs][:, w]
            self.wheelsets.append(_WheelsetBlock(
                w, springs, bridges, loaded,
                np.stack([np.diag(stiffness[w, w]), np.diag(damping[w, w]), model.mass[index][w]]),
                shapes[:, :, None] * shapes[:, None, :],
                np.ascontiguousarray(np.hstack([self.rows[bridges][:, w].T, self.loads[w][:, loaded]]))))

    def compliance(self, s1, s2, k_springs):
        """(n_f, n_observed, 8), m/N: the `observe` rows (named by `slices`) of ``A_g^-1 rows_c^T``, the
        response to a unit force at each contact. s1, s2 (n_f,) velocity and acceleration symbols;
        k_springs (n_f, n_e) the springs' stiffnesses in `SPRINGS` order, N/m."""
        n_f, border = s1.size, self.border
        stiffness, damping, mass = self.border_matrices
        rows_b = self.rows[:, border]
        schur = (stiffness + s1[:, None, None] * damping + s2[:, None, None] * mass
                 + (rows_b.T * k_springs[:, None, :]) @ rows_b)
        right = np.broadcast_to(self.loads[border], schur.shape[:1] + self.loads[border].shape).astype(complex)
        x = np.zeros((self.n_q, n_f, self.loads.shape[1]), dtype=complex)      # A_g^-1 loads, (n_q, n_f, 8)
        solved = []
        for ws in self.wheelsets:
            y = np.empty((ws.loads.shape[0], n_f, ws.loads.shape[1]), dtype=complex)
            _solve_block(ws.diagonal, ws.couplings, s1, s2, np.ascontiguousarray(k_springs[:, ws.springs]), ws.loads, y)
            n_br, k = ws.bridges.size, k_springs[:, ws.bridges]
            # A_wb = W^T diag(k) B, W and B the wheelset and border parts of the bridging rows
            wy = (k[:, :, None] * _real_left_product(self.rows[ws.bridges][:, ws.index], y).transpose(1, 0, 2))
            bridge = self.rows[ws.bridges][:, border]                                  # B, (n_br, n_b)
            schur -= bridge.T @ (wy[..., :n_br] * k[:, None, :]) @ bridge
            right[:, :, ws.loaded] -= bridge.T @ wy[..., n_br:]
            x[ws.index, :, ws.loaded] = y[..., n_br:]
            solved.append(y)
        x_b = np.linalg.solve(schur, right)                                            # (n_f, n_b, 8)
        x[border] = x_b.transpose(1, 0, 2)
        for ws, y in zip(self.wheelsets, solved):
            pull = k_springs[:, ws.bridges, None] * (self.rows[ws.bridges][:, border] @ x_b)   # diag(k) B x_b
            for e in range(ws.bridges.size):
                x[ws.index] -= y[:, :, e, None] * pull[None, :, e]
        return _real_left_product(self.observe, x).transpose(1, 0, 2)


@dataclasses.dataclass
class _WheelsetBlock:
    """One wheelset's coordinates ``index`` (a slice) in `_Vehicle`: the springs meeting them (rows of
    `_Vehicle.rows`), those also meeting the border (``bridges``), the contacts ``loaded`` there; the
    block's ``diagonal`` (3, m) and spring ``couplings`` (n_s, m, m) for `_solve_block`, and its
    right-hand sides ``loads`` (m, n_bridges + n_loaded): bridging rows, then contact loads."""

    index: slice
    springs: np.ndarray
    bridges: np.ndarray
    loaded: np.ndarray
    diagonal: np.ndarray
    couplings: np.ndarray
    loads: np.ndarray


@dataclasses.dataclass
class _Substructures:
    """What `_solve` needs of a model that depends neither on frequency nor on friction: rail 0's
    receptance between its contacts and observation rows (contacts, the named rail outputs
    ``rail_names``, the pad deflections averaged per pad; rail 1 is alike) and the vehicle."""

    receptance: RailReceptance
    rail_names: list
    vehicle: _Vehicle


def _substructures(model):
    """The model's `_Substructures`, built at its first solve and kept on the model."""
    cached = getattr(model, "_frequency_substructures", None)
    if cached is None:
        groups, rail_block = model.groups, model.blocks["rail_0"]
        pad_shapes, shares, averaging = rail_pad_shapes(model)
        contact_rail = groups["contacts"].rows[0::2, rail_block].toarray()   # (4, n_r), under wheelsets 1-4
        names = [name for name in model.outputs if name.startswith("rail_") and name != "rail_contact"]
        observe = np.vstack([contact_rail] + [model.outputs[name][:, rail_block].toarray() for name in names]
                            + [averaging @ pad_shapes])
        dampers = groups["end_dampers"]
        receptance = RailReceptance(model.rail.omega_rad_s, model.scenario.track.rail_damping_ratio, pad_shapes,
                                    shares, contact_rail, observe,
                                    -dampers.rows[:dampers.n_elements // 2, rail_block].toarray())
        cached = model._frequency_substructures = _Substructures(receptance, names, _Vehicle(model))
    return cached


#: Frequencies of the coarse grid on which the friction amplitudes are iterated (then one fine pass).
FRICTION_GRID_POINTS = 500


def solve_frequency(model, freq_hz, spectrum, friction=True, dt=None, wheel_inputs=None, spectral_radius=None,
                    scheme="gl", integrator=None, damping_velocity="corrected"):
    """Steady-state FRFs per unit irregularity and pseudo-excitation PSDs.

    Parameters
    ----------
    model : CoupledModel with its static equilibrium computed (`cvts_mbs.model.static_equilibrium`)
    freq_hz : (n_f,) frequencies, Hz
    spectrum : irregularity `Spectrum` (vertical profile), for the PSDs and the friction amplitudes
    friction : linearise the Berg friction (True) or leave it out
    dt : time step, s: if given, the Zener laws use the discrete GL symbol of that step (to reproduce
        a time-domain run exactly), else the continuous (i omega)^alpha
    wheel_inputs : (n_f, 8) complex irregularity at the 8 contacts per unit r(omega) (order wheelset
        1 right, left, wheelset 2 ...); default e^{-i omega x_j / V} on both rails
    scheme : with ``dt``, the FD laws' time discretisation ("gl" or "bdf2", `cvts_mbs.elements.grunwald`)
    spectral_radius : with ``dt``, velocities and accelerations take the steady-state symbols of
        generalized-alpha with this rho_inf (`integrator_symbols`): the exact steady state of the time
        integrator, to separate its discretisation error from the model's
    integrator : with ``dt``, the implicit integrator whose symbols velocities and accelerations take
        ("generalized-alpha", with ``spectral_radius``, or "newmark"); default generalized-alpha when
        ``spectral_radius`` is given, else exact time derivatives
    damping_velocity : with ``integrator`` "newmark", the velocity the rails' modal damping acts on, as in the
        co-simulation's track (`cvts_mbs.solvers.track.damping_correction`; `rail_damping_symbol`)

    The friction's equivalent-linearisation amplitudes are iterated to a fixed point on a coarse
    sub-grid of ``freq_hz`` (every k-th frequency, at most `FRICTION_GRID_POINTS`), then the full
    grid is solved once with them.

    Returns
    -------
    FrequencyResult
    """
    started = time.perf_counter()
    freq = checks.positive("freq_hz", freq_hz)
    if wheel_inputs is None:
        phase = np.exp(-1j * 2 * np.pi * freq[:, None] * model.wheel_lags_m[None, :] / model.scenario.speed_m_s)
        wheel_inputs = np.repeat(phase, 2, axis=1)
    wheel_inputs = np.asarray(wheel_inputs, dtype=complex)
    if wheel_inputs.shape != (freq.size, 8):
        raise InputError(f"wheel_inputs: expected shape {(freq.size, 8)}, got {wheel_inputs.shape}")
    amplitudes = None
    if friction:
        step = max(1, int(np.ceil(freq.size / FRICTION_GRID_POINTS)))
        amplitudes = _solve(model, freq[::step], spectrum, True, dt, None, wheel_inputs[::step],
                            spectral_radius, scheme, integrator, damping_velocity).friction_amplitude_m
    result = _solve(model, freq, spectrum, friction, dt, amplitudes, wheel_inputs, spectral_radius, scheme, integrator,
                    damping_velocity)
    result.wall_time_s = time.perf_counter() - started
    return result


def _solve(model, freq_hz, spectrum, friction, dt, fixed_amplitudes, r_unit, spectral_radius=None, scheme="gl",
           integrator=None, damping_velocity="corrected"):
    """Steady-state FRFs and pseudo-excitation PSDs of the coupled model.

    Parameters
    ----------
    model : CoupledModel with its static equilibrium computed (`static_equilibrium`)
    freq_hz : (n_f,) frequencies, Hz
    spectrum : irregularity `Spectrum` (vertical profile)
    friction : linearise the Berg friction (True) or leave it out
    dt : time step, s: if given, the Zener laws use the discrete GL symbol of that step (to reproduce
        a time-domain run exactly), else the continuous (i omega)^alpha

    Returns
    -------
    FrequencyResult
    """
    started = time.perf_counter()
    freq = freq_hz
    omega = 2 * np.pi * freq
    integrator = integrator or (None if spectral_radius is None else "generalized-alpha")
    if integrator is not None and dt is None:
        raise InputError("spectral_radius: needs dt (the time step of the integrator)")
    symbols = ((1j * omega, -omega**2 + 0j) if integrator is None
               else integrator_symbols(freq, dt, spectral_radius, integrator))
    s1, s2 = symbols
    rail_symbols = symbols if integrator is None else \
        (rail_damping_symbol(freq, dt, symbols, damping_correction(integrator, damping_velocity)), s2)
    groups = model.groups
    if groups["contacts"].static_force is None:
        raise SolverError("frequency solver: compute the static equilibrium first (static_equilibrium)")
    parts = _substructures(model)
    rows = parts.vehicle.slices
    n_pads = model.scenario.track.n_pads
    dampers = groups["end_dampers"]
    n_dampers = dampers.n_elements // 2
    damper_stiffness = dampers.stiffness[None, :n_dampers] + s1[:, None] * dampers.damping[None, :n_dampers]
    k_sec = groups["secondary"].stiffness + s1[:, None] * groups["secondary"].damping       # (n_f, 4)
    k_hertz = groups["contacts"].element.linear_stiffness(groups["contacts"].static_force)  # (8,)
    s_r = spectrum.psd_temporal_hz(freq, model.scenario.speed_m_s)
    primary, pad_law = groups["primary"].element, groups["pads"].whole                       # pad: one whole pad

    def stiffness(law, amplitude):
        if friction and law.friction:
            return law.complex_stiffness(freq, amplitude, dt=dt, scheme=scheme)
        return law.zener.complex_stiffness(freq, dt=dt, scheme=scheme)

    amplitudes = fixed_amplitudes or {"primary": np.full(8, 1e-4), "pads": 1e-4}
    amplitudes = {"primary": np.asarray(amplitudes["primary"]), "pads": float(amplitudes["pads"])}
    iterate = friction and fixed_amplitudes is None
    k_prim = k_pad = None
    for _ in range(30 if iterate else 1):
        # the rail and vehicle solves are redone only where their stiffness changed
        new_prim, new_pad = stiffness(primary, amplitudes["primary"]), stiffness(pad_law, amplitudes["pads"])[:, 0]
        if k_pad is None or not np.array_equal(new_pad, k_pad):
            k_pad = new_pad
            rec = parts.receptance(omega, k_pad, damper_stiffness, rail_symbols)  # (n_f, n_o, 4), rail 0
            r_contact = np.zeros((freq.size, 8, 8), dtype=complex)               # both rails alike
            for side in range(2):
                r_contact[:, side::2, side::2] = rec[:, :4]
        if k_prim is None or not np.array_equal(new_prim, k_prim):
            k_prim = new_prim
            springs = np.hstack([k_sec, k_prim, np.broadcast_to(k_hertz, k_prim.shape)])   # `SPRINGS` order
            compliance = parts.vehicle.compliance(s1, s2, springs)
            # contact dynamic stiffness of the vehicle on its Hertz springs per unit rail-side displacement:
            # T = K_h - K_h Phi K_h, Phi the contact rows of the compliance
            t = k_hertz[:, None] * (np.eye(8) - compliance[:, rows["contacts"]] * k_hertz)
        # contact forces p = T e, e = r - R p the irregularity less the rail displacement at the contacts
        e = np.linalg.solve(np.eye(8) + r_contact @ t, r_unit[..., None])
        force = (t @ e)[..., 0]                                       # contact forces p (8)
        vehicle = -(compliance @ (k_hertz[:, None] * e))[..., 0]      # `_Vehicle.observe` rows
        rail_obs = -(rec @ force[:, 0::2, None])[..., 0]              # rail 0 observation displacements
        rail_obs_left = -(rec @ force[:, 1::2, None])[..., 0]         # rail 1
        if not iterate:
            break
        new = {"primary": _amplitude(vehicle[:, rows["primary"]], s_r, freq),
               "pads": float(np.max(_amplitude(rail_obs[:, -n_pads:], s_r, freq)))}
        change = max(np.max(np.abs(new["primary"] / amplitudes["primary"] - 1)), abs(new["pads"] / amplitudes["pads"] - 1))
        amplitudes = new
        if change < FRICTION_TOLERANCE:
            break
    else:
        raise SolverError("frequency solver: friction linearisation did not converge in 30 iterations")

    acc = s2[:, None]
    frf = {
        "bogie_acc": acc * vehicle[:, rows["bogie"]],
        "car_body_acc": acc * vehicle[:, rows["car_body"]],
        "wheelset_acc": acc * vehicle[:, rows["wheelset"]],
        "rail_acc": acc * np.stack([rail_obs[:, :4], rail_obs_left[:, :4]], axis=2).reshape(-1, 8),
        "wheel_rail_force": force,
        "pad_force": k_pad[:, None] * -np.concatenate([rail_obs[:, -n_pads:], rail_obs_left[:, -n_pads:]], axis=1),
        "primary_force": k_prim * vehicle[:, rows["primary"]],
    }
    for k, name in enumerate(parts.rail_names):
        frf[f"{name}_acc"] = acc * rail_obs[:, 4 + k: 5 + k]
    if not np.all(np.isfinite(np.concatenate([f.ravel() for f in frf.values()]))):
        raise SolverError("frequency solver: non-finite response (singular system?)")
    units = {name: ("N^2/Hz" if "force" in name else "(m/s^2)^2/Hz") for name in frf}
    psd = {name: np.abs(h) ** 2 * s_r[:, None] for name, h in frf.items()}
    return FrequencyResult(freq, frf, psd, units, s_r,
                           {"primary": amplitudes["primary"].tolist(), "pads": amplitudes["pads"]} if friction else {},
                           time.perf_counter() - started)


def _amplitude(frf, psd_hz, freq):
    """Equivalent harmonic amplitude sqrt(2) sigma of each channel (m): sigma^2 = int |H|^2 S df."""
    return np.sqrt(2 * np.trapezoid(np.abs(frf) ** 2 * psd_hz[:, None], freq, axis=0))
