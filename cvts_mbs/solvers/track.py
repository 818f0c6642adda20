"""The track as a substructure of the co-simulation: both rails on their pads, with the end dampers,
stepped by generalized-alpha in lockstep with the Exudyn vehicle (paper Eq. 13-25 for the rails).

Per rail (both share one basis, so one set of matrices acts on the (2, n_r) coordinates)::

    a + (2 zeta Omega + D^T c D) v + (Omega^2 + k_Z G) q = F_n + R^T g

with Omega the rail's natural frequencies, D the shapes at the end dampers (coefficients c), G the pad
coupling ``Phi_p^T W Phi_p``, k_Z the pad's FD Zener gain of the step (the law is linear and the same
for every pad node, so its force on the modes is Z(-G q): one Zener element per mode), F_n gravity and
the Zener history, and the rows R = [rail top at the 4 contacts; pad mean displacements] that carry the
unknown loads g = [-p; f] (contact forces p, pad friction f). Generalized-alpha makes the step linear in
the new accelerations with the iteration matrix ``M_eff = I + h gamma r C + h^2 beta r K``; G is block
diagonal after a permutation of the modes (pads filling a pinned rail periodically), the dampers a
low-rank term: ``M_eff^-1`` is one block-diagonal product and a Woodbury correction, solved exactly
(no iteration). The end-of-step rail displacement at R is then ``y_free + H g`` with the constant
one-step compliance ``H = h^2 beta r R M_eff^-1 R^T``: the vehicle side solves its contacts and the
pad friction through H (`cvts_mbs.solvers.kernels.solve_contacts`), and `accept` finishes the step.

Generalized-alpha in the form Exudyn uses (Arnold-Brüls; alpha_m, alpha_f from rho_inf, the forces at
t_{n+1}), so that the co-simulation reproduces the monolithic run of the same model.
"""

import numpy as np

from .. import checks
from .frequency import rail_blocks
from .kernels import block_matvec


def generalized_alpha_constants(spectral_radius):
    """(alpha_m, alpha_f, gamma, beta) of generalized-alpha for rho_inf in [0, 1] (Chung-Hulbert)."""
    rho = float(checks.non_negative("spectral_radius", spectral_radius))
    if rho > 1:
        raise checks.InputError(f"spectral_radius: must lie in [0, 1], got {rho:g}")
    alpha_m, alpha_f = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    gamma = 0.5 + alpha_f - alpha_m
    return alpha_m, alpha_f, gamma, 0.25 * (gamma + 0.5) ** 2


class BlockDiagonal:
    """A symmetric matrix that is block diagonal after a permutation: ``index`` (n_b, k) the modes of each
    block (-1 pads), ``blocks`` (n_b, k, k)."""

    def __init__(self, matrix, groups):
        size = max(len(g) for g in groups)
        self.index = np.full((len(groups), size), -1, dtype=np.int64)
        self.blocks = np.zeros((len(groups), size, size))
        for b, modes in enumerate(groups):
            self.index[b, :modes.size] = modes
            self.blocks[b, :modes.size, :modes.size] = matrix[np.ix_(modes, modes)]

    def map(self, function):
        """The block-diagonal matrix with ``function`` applied to each (unpadded) block."""
        out = object.__new__(BlockDiagonal)
        out.index, out.blocks = self.index, np.zeros_like(self.blocks)
        for b, modes in enumerate(self.index):
            k = int(np.sum(modes >= 0))
            out.blocks[b, :k, :k] = function(self.blocks[b, :k, :k])
        return out

    def plus_diagonal(self, diagonal):
        """This matrix plus diag(diagonal) (n_modes,)."""
        out = self.map(lambda block: block)
        for b, modes in enumerate(self.index):
            k = int(np.sum(modes >= 0))
            out.blocks[b, np.arange(k), np.arange(k)] += diagonal[modes[:k]]
        return out

    def dot(self, x, out=None, accumulate=False):
        """B x for x (n_rails, n_modes); into ``out`` (added with ``accumulate``)."""
        out = np.zeros_like(x) if out is None else out
        block_matvec(self.index, self.blocks, x, out, accumulate)
        return out


class TrackSubstructure:
    """Both rails of a `CoupledModel` on their pads, stepped in lockstep with the vehicle (module notes).

    Parameters
    ----------
    model : CoupledModel
    static_q : (n_q,) static equilibrium (`cvts_mbs.model.static_equilibrium`)
    step_s : time step h, s
    spectral_radius : generalized-alpha rho_inf
    pad_zener : `ZenerStepper` of the pads' FD law on the modal deflections -G q (2 n_r elements)

    State: ``q``, ``v``, ``a`` (2, n_r) modal coordinates of rail 0 and rail 1 at the last accepted step.
    ``rows`` (n_R, n_r) = [rail top at the 4 contacts; pad means] and ``compliance`` (n_R, n_R) H.
    """

    def __init__(self, model, static_q, step_s, spectral_radius, pad_zener):
        rail0, rail1 = model.blocks["rail_0"], model.blocks["rail_1"]
        self.n_r = rail0.stop - rail0.start
        self.step_s = h = float(checks.positive("step_s", step_s))
        alpha_m, alpha_f, self.gamma, self.beta = generalized_alpha_constants(spectral_radius)
        self.alpha_m, self.alpha_f = alpha_m, alpha_f
        self.ratio = r = (1 - alpha_f) / (1 - alpha_m)
        groups = model.groups
        pads = groups["pads"]
        n_nodes = pads.n_elements // 2
        n_pads = model.scenario.track.n_pads
        shapes = -pads.rows[:n_nodes, rail0].toarray()                        # (n_nodes, n_r)
        shares = pads.shares[:n_nodes]
        coupling = shapes.T @ (shares[:, None] * shapes)                      # G
        averaging = np.zeros((n_pads, n_nodes))
        averaging[pads.owners[:n_nodes], np.arange(n_nodes)] = shares
        self.rows = np.vstack([groups["contacts"].rows[0::2, rail0].toarray(), averaging @ shapes])
        self.n_pads = n_pads
        dampers = groups["end_dampers"]
        n_d = dampers.n_elements // 2
        self.damper_shapes = -dampers.rows[:n_d, rail0].toarray()             # (n_d, n_r)
        self.damper_c = dampers.damping[:n_d]
        self.omega2 = model.stiffness.diagonal()[rail0]
        self.modal_c = model.damping.diagonal()[rail0]
        self.gravity = np.vstack([model.gravity[rail0], model.gravity[rail1]])
        self.pad_zener = pad_zener
        self.pad_gain = float(pad_zener.tangent()[0])
        self.coupling = BlockDiagonal(coupling, rail_blocks(coupling))
        # iteration matrix: block-diagonal part and the dampers' Woodbury correction
        diagonal = 1 + h * self.gamma * r * self.modal_c + h**2 * self.beta * r * self.omega2
        stiffness_part = self.coupling.map(lambda block: h**2 * self.beta * r * self.pad_gain * block)
        self.inverse_blocks = stiffness_part.plus_diagonal(diagonal).map(np.linalg.inv)
        damping = h * self.gamma * r * self.damper_c
        self.woodbury_u = self.inverse_blocks.dot(self.damper_shapes.copy()).T   # (n_r, n_d) B0^-1 D^T
        self.woodbury_w = np.linalg.solve(np.eye(n_d) + damping[:, None] * (self.damper_shapes @ self.woodbury_u),
                                          np.diag(damping)) if n_d else np.zeros((0, 0))
        self.load_response = self.solve(self.rows.copy()).T                    # S = M_eff^-1 R^T (n_r, n_R)
        self.compliance = h**2 * self.beta * r * (self.rows @ self.load_response)
        q0 = np.vstack([static_q[rail0], static_q[rail1]])
        self.q, self.v = q0.copy(), np.zeros_like(q0)
        self._zener_load = pad_zener.force(np.zeros(2 * self.n_r)).reshape(2, -1)
        self.a = None
        self._free = None

    def solve(self, y):
        """M_eff^-1 y for y (n_rails, n_r) (rows are independent right-hand sides)."""
        out = self.inverse_blocks.dot(y)
        if self.damper_c.size:
            out -= (self.woodbury_u @ (self.woodbury_w @ (y @ self.woodbury_u).T)).T
        return out

    def _forces(self, q, v):
        """Load side minus the linear terms: F_n - C v - K q (n_rails, n_r), without R^T g."""
        out = self.gravity + self._zener_load - self.modal_c * v - self.omega2 * q
        if self.damper_c.size:
            out -= ((self.damper_c * (v @ self.damper_shapes.T)) @ self.damper_shapes)
        return self.coupling.dot(-self.pad_gain * q, out, accumulate=True)

    def start(self, loads):
        """Initial accelerations at the static state under the loads g (2, n_R); returns R q (2, n_R)."""
        self.a = self._forces(self.q, self.v) + loads @ self.rows
        self.aux = self.a.copy()
        return self.q @ self.rows.T

    def predict(self):
        """Free step (g = 0): stores it and returns the rail displacements at R, y_free (2, n_R), m."""
        h, beta, gamma, r = self.step_s, self.beta, self.gamma, self.ratio
        aux_base = (self.alpha_f * self.a - self.alpha_m * self.aux) / (1 - self.alpha_m)
        q_pred = self.q + h * self.v + h**2 * (0.5 - beta) * self.aux + h**2 * beta * aux_base
        v_pred = self.v + h * (1 - gamma) * self.aux + h * gamma * aux_base
        a_free = self.solve(self._forces(q_pred, v_pred))
        self._free = (aux_base, q_pred, v_pred, a_free)
        return (q_pred + h**2 * beta * r * a_free) @ self.rows.T

    def accept(self, loads):
        """Finish the predicted step under the loads g (2, n_R) (N; [-p; f] per rail): the new state and
        the pad Zener history; returns the rail displacements at R (2, n_R), m."""
        h, beta, gamma, r = self.step_s, self.beta, self.gamma, self.ratio
        aux_base, q_pred, v_pred, a_free = self._free
        self.a = a_free + loads @ self.load_response.T
        self.aux = aux_base + r * self.a
        self.q = q_pred + h**2 * beta * r * self.a
        self.v = v_pred + h * gamma * r * self.a
        self.pad_zener.commit(self.coupling.dot(-self.q).ravel())
        self._zener_load = self.pad_zener.force(np.zeros(2 * self.n_r)).reshape(2, -1)
        self._free = None
        return self.q @ self.rows.T
