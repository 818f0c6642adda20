"""The track as a substructure of the co-simulation: both rails on their pads, with the end dampers,
stepped in lockstep with the Exudyn vehicle (paper Eq. 13-25 for the rails), by the classical RK4 stages
(`stage`, `stage_rates`, `accept_stages`) or by generalized-alpha (`predict`, `accept`).

Per rail (both share one basis, so one set of matrices acts on the (2, n_r) coordinates)::

    a + (2 zeta Omega + D^T c D) v + (Omega^2 + k_Z G) q = F_n + R^T g

with Omega the rail's natural frequencies, D the shapes at the end dampers (coefficients c), G the pad
coupling ``Phi_p^T W Phi_p``, k_Z the pad's FD Zener gain of the step, F_n gravity and the Zener
history, and the rows R = [rail top at the 4 contacts; pad mean displacements] that carry the unknown
loads g = [-p; f] (contact forces p, pad friction f). The Zener law is linear and the same for every
pad node, so its generalized force is Z(-G q) = -V L Z(V^T q) with G = V L V^T: one FD element per
significant direction of G (eigenvalues above `PAD_RANK_TOLERANCE` of the largest; exactly the number
of pads for point support).

RK4: each stage state is the committed one advanced along the previous stage's rates; its rates are the
equation above with the loads g of the stage (`cvts_mbs.solvers.kernels.track_stage`, `track_rates`).
These stages need no compliance of R: moving contacts (`cvts_mbs.solvers.moving`) only replace the contact
rows per stage; the one-step path below also needs their columns of the load response and of H anew
(`contact_solutions`, `place_contacts`).

Generalized-alpha makes the step linear in the new accelerations with the iteration matrix
``M_eff = I + h gamma r C + h^2 beta r K`` (under Newmark the modal damping's part h (gamma - 3 kappa) 2 zeta Omega,
its velocity corrected to fourth order, `damping_correction`). G is block diagonal after a permutation of the modes (pads
filling a pinned rail periodically), and the track works in that block order throughout; the dampers
add a low-rank term. So ``M_eff^-1`` is one block-diagonal product and a Woodbury correction, solved
exactly (no iteration). The end-of-step rail displacements at R are then ``y_free + H g`` with the
constant one-step compliance ``H = h^2 beta r R M_eff^-1 R^T``: the vehicle side solves its contacts
and the pad friction through H (`cvts_mbs.solvers.kernels.solve_contacts`), and `accept` finishes the
step. The step itself is compiled (`cvts_mbs.solvers.kernels.track_predict`, `track_accept`).

Generalized-alpha in the form Exudyn uses (Arnold-Brüls; alpha_m, alpha_f from rho_inf, the forces at
t_{n+1}), so that the co-simulation reproduces the monolithic run of the same model.
"""

import numpy as np

from .. import checks
from ..errors import InputError
from ..modal.basis import rail_blocks
from ..model import rail_pad_shapes
from .kernels import block_product, track_accept, track_predict, track_rates, track_stage

#: Directions of the pad coupling G with eigenvalues below this fraction of the largest carry no FD
#: element (their stiffness is below round-off of the largest; point support: none beyond the pads).
PAD_RANK_TOLERANCE = 1e-12


#: Newmark's (beta, gamma) of the "newmark" integrator: Fox and Goodwin's 1/12, 1/2 (no numerical damping; the
#: period error of fourth order, (omega h)^4 / 480 of the frequency, against (omega h)^2 / 12 of the trapezoidal
#: rule; stable for omega h < sqrt(6)).
FOX_GOODWIN = (1.0 / 12.0, 0.5)
#: The implicit integrators (`implicit_constants`).
IMPLICIT_INTEGRATORS = ("generalized-alpha", "newmark")
#: The velocity the rails' modal damping acts on under Newmark (`damping_correction`): "corrected" (fourth order,
#: the default) or "integrator" (Newmark's own, second order: the monolithic engine's).
DAMPING_VELOCITIES = ("corrected", "integrator")


def damping_correction(integrator, damping_velocity="corrected"):
    """kappa of the rails' modal damping velocity v* = v_{n+1} - kappa h (3 a_{n+1} - 4 a_n + a_{n-1}).

    Newmark's velocity with gamma = 1/2 is the trapezoidal rule on the accelerations, v_{n+1} = v + (h^2 / 12) a'
    + O(h^4) (symbol i omega (1 - (omega h)^2 / 12)); subtracting h^2 / 12 times the second-order backward
    difference of a' leaves O(h^4): kappa = 1/24 ("corrected", Newmark only; relative symbol error 5e-4 at
    omega h = 0.39 against 1.3e-2 without). Stable with Fox-Goodwin for omega h up to 2.41 at a damping ratio
    of 0.02 (2.35 at 0.05; the scalar mode's amplification matrix), against sqrt(6) = 2.45 undamped, so it is
    kept to the rails' light modal damping: the end dampers act on Newmark's velocity. 0 otherwise.
    """
    checks.choice("damping_velocity", damping_velocity, DAMPING_VELOCITIES)
    return 1.0 / 24.0 if integrator == "newmark" and damping_velocity == "corrected" else 0.0


def implicit_constants(integrator, spectral_radius=0.9):
    """(alpha_m, alpha_f, gamma, beta) of an implicit integrator in Arnold and Bruels' form (as Exudyn):
    "generalized-alpha" for rho_inf = ``spectral_radius`` in [0, 1] (Chung-Hulbert), or "newmark" (`FOX_GOODWIN`,
    alpha_m = alpha_f = 0; ``spectral_radius`` unused)."""
    if checks.choice("integrator", integrator, IMPLICIT_INTEGRATORS) == "newmark":
        beta, gamma = FOX_GOODWIN
        return 0.0, 0.0, gamma, beta
    rho = float(checks.non_negative("spectral_radius", spectral_radius))
    if rho > 1:
        raise InputError(f"spectral_radius: must lie in [0, 1], got {rho:g}")
    alpha_m, alpha_f = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    gamma = 0.5 + alpha_f - alpha_m
    return alpha_m, alpha_f, gamma, 0.25 * (gamma + 0.5) ** 2


def pad_coupling(model):
    """The pad coupling G = Phi_p^T W Phi_p (n_r, n_r) of one rail, and the pad-mean rows A Phi_p
    (n_pads, n_r); computed once per model (the pad rows of a solid rail have ~1e7 entries)."""
    cached = getattr(model, "_pad_coupling", None)
    if cached is None:
        shapes, shares, averaging = rail_pad_shapes(model)
        cached = model._pad_coupling = (shapes.T @ (shares[:, None] * shapes), averaging @ shapes)
    return cached


def pad_zener_stepper(model, step_s, memory, scheme, x0, horizon_steps=None):
    """The pads' FD Zener law (one whole pad's) on ``len(x0)`` elements with static deflections ``x0``: one
    per coordinate of the pad coupling (rail modes, or the significant directions of G; the law is linear
    and every pad node carries it with its share, so its generalized force is Z(-G q)), or one per pad on
    the pad mean deflections (the recorded pad forces); ``horizon_steps`` the run's steps (`FractionalZener.stepper`)."""
    return model.groups["pads"].whole.zener.stepper(step_s, memory=memory, scheme=scheme, x0=x0, n_elements=len(x0),
                                                    horizon_steps=horizon_steps)


class _Blocks:
    """Block-diagonal matrices in the block order: block b covers ``offsets[b]`` .. + ``sizes[b]``."""

    def __init__(self, sizes):
        self.sizes = np.asarray(sizes, dtype=np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)[:-1]]).astype(np.int64)
        self.width = int(self.sizes.max())

    def pack(self, matrices):
        """(n_b, k, k) array of the blocks (each at most k x k) by columns, zero padded: out[b, j, i] is
        entry (i, j) of block b (the layout of `cvts_mbs.solvers.kernels.block_product`)."""
        out = np.zeros((len(matrices), self.width, self.width))
        for b, matrix in enumerate(matrices):
            out[b, :matrix.shape[1], :matrix.shape[0]] = matrix.T
        return out


class TrackSubstructure:
    """Both rails of a `CoupledModel` on their pads, stepped in lockstep with the vehicle (module notes).

    Parameters
    ----------
    model : CoupledModel
    static_q : (n_q,) static equilibrium (`cvts_mbs.model.static_equilibrium`)
    step_s : time step h, s
    spectral_radius : generalized-alpha rho_inf
    memory, scheme : the pads' FD memory and time discretisation (`FractionalZener.stepper`)
    integrator : the implicit integrator of the one-step solve (`implicit_constants`; the RK4 stages do not use it)
    damping_velocity : what the rails' modal damping acts on under Newmark (`damping_correction`)
    horizon_steps : the run's steps, for the pads' FD memory (`pad_zener_stepper`)

    ``rows`` (n_R, n_r) = [rail top at the 4 contacts; pad means] and ``compliance`` (n_R, n_R) H, in the
    model's mode order; the state ``q``, ``v``, ``a`` (2, n_r) is in the block order ``order``.
    """

    def __init__(self, model, static_q, step_s, spectral_radius, memory="fast", scheme="gl", integrator="generalized-alpha",
                 damping_velocity="corrected", horizon_steps=None):
        rail0, rail1 = model.blocks["rail_0"], model.blocks["rail_1"]
        self.n_r = rail0.stop - rail0.start
        h = float(checks.positive("step_s", step_s))
        alpha_m, alpha_f, gamma, beta = implicit_constants(integrator, spectral_radius)
        r = (1 - alpha_f) / (1 - alpha_m)
        kappa = damping_correction(integrator, damping_velocity)
        self.constants = np.array([h, alpha_m, alpha_f, gamma, beta, r, kappa])
        coupling, pad_rows = pad_coupling(model)
        groups = rail_blocks(coupling)
        self.order = order = np.concatenate(groups)                         # block order of the modes
        blocks = _Blocks([g.size for g in groups])
        self.offsets, self.sizes = blocks.offsets, blocks.sizes

        contacts = model.groups["contacts"]
        self.rows = np.vstack([contacts.rows[0::2, rail0].toarray(), pad_rows])
        self.n_pads = pad_rows.shape[0]
        dampers = model.groups["end_dampers"]
        n_d = dampers.n_elements // 2
        damper_shapes = -dampers.rows[:n_d, rail0].toarray()[:, order]      # (n_d, n_r)
        self.damper_shapes = np.ascontiguousarray(damper_shapes)
        self.damper_c = dampers.damping[:n_d].copy()
        self.omega2 = model.stiffness.diagonal()[rail0][order]
        self.modal_c = model.damping.diagonal()[rail0][order]
        gravity = np.ascontiguousarray(np.vstack([model.gravity[rail0], model.gravity[rail1]])[:, order])

        # G = V L V^T per block: the pads' FD law on the significant directions z = V^T q
        g_blocks = [coupling[np.ix_(g, g)] for g in groups]
        decompositions = [np.linalg.eigh(block) for block in g_blocks]
        largest = max(values.max() for values, _ in decompositions)
        kept = [(vectors[:, values > PAD_RANK_TOLERANCE * largest], values[values > PAD_RANK_TOLERANCE * largest])
                for values, vectors in decompositions]
        self.z_blocks = _Blocks([v.shape[1] for v, _ in kept])
        self.projection = blocks.pack([v.T for v, _ in kept])               # V^T: modes -> z
        self.spreading = blocks.pack([v * values for v, values in kept])    # V L: z -> modes
        self.n_z = int(self.z_blocks.sizes.sum())
        truncated = [v @ (values[:, None] * v.T) for v, values in kept]     # G without the dropped directions
        q0 = np.ascontiguousarray(np.vstack([static_q[rail0], static_q[rail1]])[:, order])
        self.pad_zener = pad_zener_stepper(model, h, memory, scheme, self._directions(q0).ravel(), horizon_steps)
        gain = float(self.pad_zener.tangent()[0])
        self.stiffness_blocks = blocks.pack([gain * g for g in truncated])
        diagonal = 1 + h * (gamma * r - 3 * kappa) * self.modal_c + h**2 * beta * r * self.omega2
        self.inverse_blocks = blocks.pack([
            np.linalg.inv(h**2 * beta * r * gain * g + np.diag(diagonal[o:o + k]))
            for g, o, k in zip(truncated, self.offsets, self.sizes)])
        damping = h * gamma * r * self.damper_c
        u = self._block(self.inverse_blocks, self.damper_shapes)            # (n_d, n_r) rows: U^T = (B0^-1 D^T)^T
        self.woodbury_ut = np.ascontiguousarray(u)
        self.woodbury_w = (np.linalg.solve(np.eye(n_d) + damping[:, None] * (self.damper_shapes @ u.T), np.diag(damping))
                           if n_d else np.zeros((0, 0)))
        # the dampers' forces -D^T c D v_pred through M_eff^-1 = B0^-1 - U W U^T: -U (I - W D U) c D v_pred
        self.damper_rates = (np.eye(n_d) - self.woodbury_w @ (self.damper_shapes @ u.T)) * self.damper_c[None, :]
        rows = np.ascontiguousarray(self.rows[:, order])
        self._rows = rows
        response = self.solve(rows)                                         # (n_R, n_r): S^T = (M_eff^-1 R^T)^T
        self.load_response_t = np.ascontiguousarray(response)
        self.compliance = h**2 * beta * r * (rows @ response.T)
        self.gravity = gravity
        self.q, self.v, self.a, self.aux = q0.copy(), np.zeros(q0.shape), np.zeros(q0.shape), np.zeros(q0.shape)
        self.a_previous = np.zeros(q0.shape)
        self._scratch = [np.zeros(q0.shape) for _ in range(4)]              # aux_base, q_pred, v_pred, a_free
        self._y_free = np.zeros((2, rows.shape[0]))
        self._stages = [(np.zeros(q0.shape), np.zeros(q0.shape)) for _ in range(4)]   # RK4: (v, a) per stage
        self._stage_state = [tuple(np.zeros(q0.shape) for _ in range(3)) for _ in range(5)]  # (q, v, load)
        self._final_a = np.zeros(q0.shape)
        self._current = None

    def _block(self, blocks, x):
        """Block-diagonal product (square blocks of the mode order) of the rows of x (n_rows, n_r)."""
        out = np.zeros_like(x)
        for block, start, size in zip(blocks, self.offsets, self.sizes):
            out[:, start:start + size] = x[:, start:start + size] @ block[:size, :size]
        return out

    def _directions(self, q):
        """z = V^T q (n_rails, n_z): the coordinates of the pads' FD law."""
        out = np.zeros((q.shape[0], self.n_z))
        block_product(self.z_blocks.offsets, self.z_blocks.sizes, self.offsets, self.sizes, self.projection,
                      np.ascontiguousarray(q), out, 1.0, False)
        return out

    def _static_load(self):
        """Gravity and the pads' FD history on the modes: the Zener force at z = 0, spread by -V L."""
        out = self.gravity.copy()
        history = self.pad_zener.affine()[0].reshape(2, -1)
        block_product(self.offsets, self.sizes, self.z_blocks.offsets, self.z_blocks.sizes, self.spreading,
                      history, out, -1.0, True)
        return out

    def solve(self, y):
        """M_eff^-1 y for y (n_rows, n_r) in the block order (rows are independent right-hand sides)."""
        out = self._block(self.inverse_blocks, y)
        if self.damper_c.size:
            out -= ((y @ self.woodbury_ut.T) @ self.woodbury_w.T) @ self.woodbury_ut
        return out

    def contact_solutions(self, contact_rows):
        """The one-step solve of moved contact rows (moving contacts, `cvts_mbs.solvers.moving`), for n_s
        placements at once (dense products): ``contact_rows`` (n_s, 4, n_r) in the model's mode order.

        Returns the rows in the block order (n_s, 4, n_r), their load response S_c^T = (M_eff^-1 R_c^T)^T
        (n_s, 4, n_r) (`solve`: the block-diagonal inverse and the dampers' Woodbury term, exact) and their rows
        of H (n_s, 4, n_R): h^2 beta r R_c [S_c; S_p]^T with the pads' S_p (their rows do not move)."""
        n_s = contact_rows.shape[0]
        rows = np.take(contact_rows, self.order, axis=2)
        response = self.solve(rows.reshape(-1, self.n_r)).reshape(rows.shape)
        h, _, _, _, beta, r, _ = self.constants
        scale = h**2 * beta * r
        compliance = np.empty((n_s, 4, self._rows.shape[0]))
        compliance[:, :, :4] = scale * (rows @ response.transpose(0, 2, 1))
        compliance[:, :, 4:] = scale * (rows.reshape(-1, self.n_r) @ self.load_response_t[4:].T).reshape(n_s, 4, -1)
        return rows, response, compliance

    def place_contacts(self, rows, response=None, compliance=None):
        """Move the contact rows of R to ``rows`` (4, n_r), in the block order, for the next step (or RK4 stage),
        with their load response (4, n_r) and rows of H (4, n_R) from `contact_solutions` (None for an RK4
        stage, which needs neither). The pad rows stay; ``rows`` keeps the model's positions."""
        self._rows[:4] = rows
        if response is not None:
            self.load_response_t[:4] = response
            self.compliance[:4] = compliance
            self.compliance[4:, :4] = compliance[:, 4:].T

    # explicit stages (classical RK4 in lockstep with Exudyn's RK44) ------------------------------
    #: Stage k starts from the committed state advanced by RK4_STEP[k] h along stage k - 1's rates; the
    #: fifth evaluation (stage 4) is the step's result (Exudyn's end-of-step accelerations).
    RK4_STEP = (0.0, 0.5, 0.5, 1.0)

    def stage(self, stage, fraction):
        """Set up RK4 stage ``stage`` (0-3, or 4: the step's result) with the pads' FD law at ``fraction`` of
        the step; returns the rails' displacements at R there (2, n_R), m. `stage_rates` finishes it."""
        h = self.constants[0]
        if stage == 0:
            step, rates = 0.0, (self.v, self.a)
        elif stage < 4:
            step, rates = self.RK4_STEP[stage] * h, self._stages[stage - 1]
        else:
            step = h
            rates = [(self._stages[0][i] + 2 * self._stages[1][i] + 2 * self._stages[2][i] + self._stages[3][i]) / 6
                     for i in (0, 1)]
        base, gain = self.pad_zener.affine(fraction)
        q_stage, v_stage, load = self._stage_state[stage]
        y = np.empty((2, self._rows.shape[0]))
        track_stage(step, self.q, self.v, rates[0], rates[1], self.gravity, base, gain, self.offsets, self.sizes,
                    self.z_blocks.offsets, self.z_blocks.sizes, self.projection, self.spreading, self.modal_c,
                    self.omega2, self.damper_shapes, self.damper_c, self._rows, q_stage, v_stage, y, load)
        self._current = stage
        return y

    def stage_rates(self, loads):
        """Finish the stage set up by `stage` under the loads g (2, n_R): its accelerations (2, n_r), kept
        (with its velocities) for the later stages."""
        q_stage, v_stage, load = self._stage_state[self._current]
        a = self._stages[self._current][1] if self._current < 4 else self._final_a
        track_rates(q_stage, v_stage, load, self.modal_c, self.omega2, self.damper_shapes, self.damper_c, self._rows,
                    np.ascontiguousarray(loads), a)
        if self._current < 4:
            self._stages[self._current][0][:] = v_stage
        return a

    def reuse_stage(self):
        """Stage 0 from the last step's result (the same state and forces): its rates are the state's."""
        self._stages[0][0][:] = self.v
        self._stages[0][1][:] = self.a

    def accept_stages(self):
        """Take the RK4 step's result as the new state and commit the pads' FD history."""
        q_stage, v_stage, _ = self._stage_state[4]
        self.q[:], self.v[:], self.a[:] = q_stage, v_stage, self._final_a
        self.pad_zener.commit(self._directions(self.q).ravel())

    def start(self, loads):
        """Initial accelerations at the static state under the loads g (2, n_R); returns R q (2, n_R)."""
        static = self._static_load()
        self.a = static - self.omega2 * self.q + loads @ self._rows
        self.a -= self._block(self.stiffness_blocks, self.q)
        self.aux, self.a_previous = self.a.copy(), self.a.copy()
        self._static = static
        return self.q @ self._rows.T

    def predict(self):
        """Free step (g = 0): stores it and returns the rail displacements at R, y_free (2, n_R), m."""
        aux_base, q_pred, v_pred, a_free = self._scratch
        track_predict(self.constants, self.q, self.v, self.a, self.a_previous, self.aux, self._static, self.modal_c, self.omega2,
                      self.offsets, self.sizes, self.stiffness_blocks, self.inverse_blocks, self.damper_shapes,
                      self.damper_rates, self.woodbury_ut, self.woodbury_w, self._rows, aux_base, q_pred, v_pred, a_free,
                      self._y_free)
        return self._y_free

    def accept(self, loads):
        """Finish the predicted step under the loads g (2, n_R) (N; [-p; f] per rail): the new state and
        the pads' FD history; returns the rail displacements at R (2, n_R), m."""
        aux_base, q_pred, v_pred, a_free = self._scratch
        track_accept(self.constants, np.ascontiguousarray(loads), self.load_response_t, aux_base, q_pred, v_pred,
                     a_free, self.q, self.v, self.a, self.a_previous, self.aux)
        self.pad_zener.commit(self._directions(self.q).ravel())
        self._static = self._static_load()
        return self._y_free + loads @ self.compliance.T
