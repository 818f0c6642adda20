"""Time-domain simulation of the coupled model (paper §2.2, Eq. 1-25) on Exudyn.

Two engines of the same `CoupledModel` as the frequency solver (`simulate`'s ``engine``): the default
co-simulation (`cvts_mbs.solvers.cosim`: Exudyn integrates car body, bogies and wheelsets, a compiled
track substructure the rails in lockstep) and the monolithic reference described here, which gives the
same histories: car body and bogies are Exudyn rigid bodies (vertical, pitch, roll free), wheelsets and
rails linear modal bodies (``ObjectGenericODE2``; or FFRF bodies, see `cvts_mbs.exudyn_adapter`), and
every force element acts through one vectorised callback, `CoupledForces`, with the shared element laws
(the vehicle's part, `VehicleSide`, serves both engines):

* secondary suspension (Kelvin-Voigt) and the end dampers: ``f = k d + c d'``;
* primary suspension: FD Zener + Berg (`RubberElement` steppers, Grünwald-Letnikov memory);
* railpads: the FD Zener law is linear and time-invariant and all pad nodes carry it scaled by their
  share w_i, so its generalized force on the rail modes is ``sum_i w_i phi_i Z(d_i) = Z(-G q)`` with
  ``G = Phi_p^T W Phi_p`` (block sparse): one Zener element per rail mode instead of one per pad node.
  Berg friction is nonlinear and acts per pad on the pad's mean deflection ``sum_i w_i d_i`` (for point
  support exact; for surface support the pad's rotation and bending under friction are averaged, as in
  the frequency solver's one equivalent amplitude for all nodes of a pad, Eq. 32);
* wheel-rail contacts: nonlinear Hertz with loss of contact, in series with the rail's residual
  flexibility, and the irregularity at each wheel ``r_j(t) = r(s0 + V t - x_j)`` plus discrete defects.

The force and history laws are evaluated for trial states any number of times per step; their
histories (GL memory, Berg reference points) are committed once per accepted step, in the post-step
hook. The integrator is Exudyn's implicit solver as Newmark's method with Fox and Goodwin's parameters
(the default: no numerical damping, fourth-order period error) or as generalized-alpha (modified Newton
either way), or its classical RK4 (explicit; its stages inside the step see the FD laws with the history
interpolated between the steps, `cvts_mbs.elements.fractional.ZenerStepper.force`). The start is the static equilibrium (`cvts_mbs.model.static_equilibrium`): the FD laws act on
deviations from it, so on a smooth track the system stays at rest.
"""

import copy
import dataclasses
import time

import numpy as np
import scipy.sparse as sp

from .. import checks
from ..elements.contact import LinearisedContact
from ..errors import InputError, SolverError
from ..modal.basis import COUPLING_TOLERANCE, rail_blocks
from ..results import TimeResult
from .kernels import outputs_product
from .track import FOX_GOODWIN, damping_correction, pad_coupling, pad_zener_stepper

#: Largest accepted |displacement| of any output, m: beyond it the run counts as diverged.
DIVERGENCE_LIMIT_M = 1.0
#: Default Newton tolerances (relative to the step's initial residual, absolute N): on the refined beam
#: model under the German spectrum 1e-4 changes the wheel-rail forces by ~1 N against 1e-9 (2 Newton
#: updates per step, 3 force evaluations, against 4 at 1e-6). The residual left is a broadband noise
#: floor far below the responses at the contact but ~130 dB below the bogie's acceleration peak (its PSD
#: above 1.5 kHz): spectra of outputs that far down need tighter tolerances (1e-10, 1e-8).
NEWTON_TOLERANCES = (1e-4, 1e-3)
#: Contact laws of the time domain.
CONTACT_LAWS = ("nonlinear", "linear")
#: Integrators of `simulate` (`cvts_mbs.exudyn_adapter.INTEGRATORS`) and the samples of the irregularity
#: per step that their force evaluations need: the steps; RK4 also its half-step stages.
INPUT_SAMPLES_PER_STEP = {"generalized-alpha": 1, "newmark": 1, "rk4": 2}
#: The steps `default_step_s` chooses from, s, largest first: 1 / (30, 40, 50, 64, 80, 100, 128, 160, 200 kHz), each a
#: whole number of steps in the 0.2 s multisine period of the cross-check.
STEP_LADDER_S = tuple(1.0 / rate for rate in (3.0e4, 4.0e4, 5.0e4, 6.4e4, 8.0e4, 1.0e5, 1.28e5, 1.6e5, 2.0e5))
#: The largest default step per integrator, s: Newmark's is bounded by stability and its steps per period
#: only; RK4's own error on the stiff rail modes' accelerations (1.75 % at 1.25e-5 s, 4.7 % at 1.6e-5 s on the
#: beam rail) and generalized-alpha's period error keep theirs at 1.25e-5 s (validation/step_accuracy.py).
LARGEST_DEFAULT_STEP_S = {"newmark": STEP_LADDER_S[0], "rk4": 1.25e-5, "generalized-alpha": 1.25e-5}
#: Default integrator and FD scheme: the accurate configuration, at the model's `default_step_s`. Against the
#: continuous frequency solver to 2 kHz (the linear multisine cross-check's 400 lines; largest magnitude / phase
#: error; the frequency solver with the discrete symbols, which the runs reproduce) Newmark (Fox-Goodwin) with
#: BDF4 and the rails' modal damping on the corrected velocity (`cvts_mbs.solvers.track.damping_correction`)
#: leaves on the refined model at 1/30000 s 0.22 % / 0.13 deg on the wheel-rail force, 0.14 % bogie, 1.03 % /
#: 0.62 deg wheelset and 0.85 % / 0.49 deg rail acceleration (on Newmark's own velocity 2.7 % / 2.3 deg on the
#: rail); on the beam rail on point pads at 1/64000 s (its 19 kHz pad-attachment modes cap the stable step)
#: at most 0.65 % / 0.25 deg (rail; 1.7 % / 2.6 deg on Newmark's own). RK4 with BDF2 needs h = 1e-5 s for the
#: same (0.64 % / 0.21 deg); generalized-alpha's period error needs h < 2.5e-6 s.
DEFAULT_INTEGRATOR = "newmark"
DEFAULT_FD_SCHEME = "bdf4"
#: Time-domain engines of `simulate`, the first the default: the co-simulation of the Exudyn vehicle with
#: the track substructure (`cvts_mbs.solvers.cosim`), and every coordinate in Exudyn (`CoupledForces`).
ENGINES = ("cosim", "exudyn-monolithic")


def _sparsified(matrix, tolerance=COUPLING_TOLERANCE):
    """CSR copy of a dense matrix without the entries below ``tolerance`` times its largest entry."""
    dense = np.asarray(matrix)
    return sp.csr_matrix(np.where(np.abs(dense) > tolerance * np.max(np.abs(dense)), dense, 0.0))


def step_fraction(t, step_s, committed_steps):
    """Fraction of the current step at time t (s): 1 at its end t_n, in [0, 1) at an explicit stage inside
    it; raises SolverError outside the step after the committed ones (a step was not committed)."""
    fraction = t / step_s - committed_steps
    if abs(fraction - 1.0) < 1e-6:
        return 1.0
    if not -1e-6 < fraction < 1.0:
        raise SolverError(f"time integration: force at t = {t:.6g} s outside the step after the "
                          f"{committed_steps} committed ones (a step was not committed)")
    return fraction


class VehicleSide:
    """The force elements on the vehicle's coordinates (car body, bogies, wheelsets: the first
    ``side.stop`` coordinates), shared by both engines: secondary suspension (Kelvin-Voigt), primary
    suspension (FD Zener + Berg steppers), the wheel part of the contact approach, gravity and the
    vehicle's longitudinal coupling stiffness, and the irregularity at the contacts.

    Parameters as `CoupledForces` (``model``, ``static_q``, ``step_s``, ``contact_input``, ``friction``,
    ``memory``, ``scheme``, ``input_step_s``, ``input_lead``, ``horizon_steps``).
    """

    def __init__(self, model, static_q, step_s, contact_input, friction, memory, scheme, input_step_s=None,
                 input_lead=0, horizon_steps=None):
        groups = model.groups
        blocks = model.blocks
        self.step_s = float(checks.positive("step_s", step_s))
        self.input_step_s = self.step_s if input_step_s is None else float(checks.positive("input_step_s", input_step_s))
        self.contact_input = np.asarray(contact_input, dtype=float)
        if self.contact_input.ndim != 2 or self.contact_input.shape[1] != 8:
            raise InputError(f"contact_input: expected shape (n_samples, 8), got {self.contact_input.shape}")
        self.input_lead = int(input_lead)
        law = groups["contacts"].element
        cells = getattr(law, "cell_positions_m", None)
        # Winkler: the cells' offsets in rows of the table (the travel V t per row)
        self.cell_rows = None if cells is None else cells / (model.scenario.speed_m_s * self.input_step_s)
        if cells is not None and (self.input_lead < np.max(self.cell_rows) + 1 or
                                  self.contact_input.shape[0] - self.input_lead < np.max(self.cell_rows) + 2):
            raise InputError("contact_input: the Winkler cells need the input input_lead rows beyond either end of "
                             "the run (`contact_input_table`)")
        q0 = np.asarray(static_q, dtype=float)
        self.side = slice(0, blocks["wheelset_3"].stop)
        self.vehicle = blocks["vehicle"]
        self.vehicle_stiffness = model.stiffness[self.vehicle, self.vehicle].toarray()
        self.gravity = model.gravity[self.side].copy()
        self.secondary = groups["secondary"]
        primary = groups["primary"]
        primary_law = primary.element if friction else dataclasses.replace(primary.element, friction=None)
        self.primary = primary_law.stepper(self.step_s, memory=memory, x0=primary.rows @ q0, scheme=scheme,
                                           horizon_steps=horizon_steps)
        side_rows = [self.secondary.rows, primary.rows, groups["contacts"].rows]
        # dense: these are small, and numpy's product is ~10 us faster per call than scipy's sparse one
        self.rows = sp.vstack(side_rows, format="csr")[:, self.side].toarray()
        self.load_rows = -self.rows.T.copy()
        self.secondary_rate_rows = self.secondary.rows[:, self.side].toarray()
        self.n_secondary, self.n_primary = self.secondary.n_elements, primary.n_elements

    def irregularity(self, t):
        """(8,) contact input at the contact points at time t, m (linear between the tabulated samples)."""
        position = t / self.input_step_s + self.input_lead
        k = int(np.floor(position + 1e-9))
        if k >= self.contact_input.shape[0] - 1:
            return self.contact_input[-1]
        fraction = position - k
        if fraction < 1e-9:
            return self.contact_input[k]
        return (1 - fraction) * self.contact_input[k] + fraction * self.contact_input[k + 1]

    def point_input(self, t):
        """(8,) input added to the contact points' approach at t, m: `irregularity`, or zero for the Winkler
        beds (their profile enters per cell, `cell_profile`)."""
        return np.zeros(8) if self.cell_rows is not None else self.irregularity(t)

    def cell_profile(self, t):
        """(8, n_cells) combined profile under the Winkler cells at t (the table read at V t + x_i, linear
        between its rows), m; None for a point law."""
        if self.cell_rows is None:
            return None
        position = t / self.input_step_s + self.input_lead + self.cell_rows
        k = np.floor(position).astype(int)
        fraction = (position - k)[:, None]
        return np.ascontiguousarray(((1 - fraction) * self.contact_input[k] + fraction * self.contact_input[k + 1]).T)

    def evaluate(self, q_side, v_side, fraction):
        """Deflections (m) and forces (N) at a trial state of the side coordinates: ``secondary``,
        ``primary`` and ``wheels`` (8, the wheel part of the contact approach) in d; ``secondary`` and
        ``primary`` in f (no state change)."""
        side = self.rows @ q_side
        n_s, n_p = self.n_secondary, self.n_primary
        d = {"secondary": side[:n_s], "primary": side[n_s:n_s + n_p], "wheels": side[n_s + n_p:]}
        rate = self.secondary_rate_rows @ v_side
        f = {"secondary": self.secondary.stiffness * d["secondary"] + self.secondary.damping * rate,
             "primary": self.primary.force(d["primary"], fraction)}
        return d, f

    def load(self, q_side, f, contact_force):
        """Generalized forces (n_side,) of gravity, the coupling stiffness and the element forces f with
        the contact forces (8, N) on the vehicle side."""
        out = self.gravity + self.load_rows @ np.concatenate([f["secondary"], f["primary"], contact_force])
        out[self.vehicle] -= self.vehicle_stiffness @ q_side[self.vehicle]
        return out

    def jacobian(self, contact_stiffness):
        """Stiffness and damping (n_side, n_side) of the vehicle-side elements (the negative derivatives
        of `load`): secondary k and c, the primary Zener tangent of the step, the coupling stiffness, and
        the contacts with the (8, 8) stiffness ``contact_stiffness`` (N/m) on their wheel rows."""
        n_s, n_p = self.n_secondary, self.n_primary
        secondary, primary, wheels = self.rows[:n_s], self.rows[n_s:n_s + n_p], self.rows[n_s + n_p:]
        stiffness = (secondary.T @ (self.secondary.stiffness[:, None] * secondary)
                     + primary.T @ (self.primary.tangent(np.zeros(n_p))[:, None] * primary)
                     + wheels.T @ contact_stiffness @ wheels)
        stiffness[self.vehicle, self.vehicle] += self.vehicle_stiffness
        damping = self.secondary_rate_rows.T @ (self.secondary.damping[:, None] * self.secondary_rate_rows)
        return stiffness, damping


class CoupledForces:
    """All force elements and gravity of a `CoupledModel` as one vectorised evaluation (the monolithic
    engine: every coordinate integrated by Exudyn).

    Parameters
    ----------
    model : CoupledModel
    static_q : (n_q,) coordinates of the static equilibrium (`cvts_mbs.model.static_equilibrium`)
    step_s : time step h, s (GL memory of the FD laws)
    contact_input : (n_samples, 8) irregularity at the contacts at t = k ``input_step_s``, m
        (`contact_inputs`)
    friction : Berg friction on (primary suspension and pads) or off
    memory : GL memory mode of the FD laws (`cvts_mbs.elements.grunwald`: "fast", "full", "short")
    contact : "nonlinear" (Hertz with loss of contact) or "linear" (linearised about the static loads, as
        the frequency solver; for linear cross-checks)
    scheme : time discretisation of the FD laws, "gl" (Grünwald-Letnikov, first order) or "bdf2" (second
        order; `cvts_mbs.elements.grunwald`)
    input_step_s : spacing of ``contact_input``, s (default h; h / 2 for the half-step stages of RK4)
    input_lead : rows of ``contact_input`` before t = 0 (`contact_input_table`)
    horizon_steps : the run's steps, for the FD laws' fast memory (`FractionalZener.stepper`; default unbounded)
    integrator, damping_velocity : under "newmark" with "corrected" the rails' modal damping acts on the corrected
        velocity v - kappa h (3 a_{n+1} - 4 a_n + a_{n-1}) as in the co-simulation's track
        (`cvts_mbs.solvers.track.damping_correction`): the bodies keep 2 zeta omega v and this adds
        kappa h 2 zeta omega (3 a_{n+1} - 4 a_n + a_{n-1}), with Newmark's a_{n+1} = (q - q_pred) / (beta h^2)
        from the committed state (`element_forces` with ``acceleration``; not in the start's accelerations,
        which the track's start computes without it too)
    moving : `cvts_mbs.solvers.moving.MovingContacts`, or None (the contacts stay at the model's positions): the
        rail top's rows under the contacts and the contacts' series compliance at each trial time

    Trial states may lie inside the step (t_{n-1} < t < t_n, explicit Runge-Kutta stages): the FD laws
    are then evaluated at that time (`ZenerStepper.force`'s fraction), the irregularity interpolated.

    The generalized forces exclude the modal bodies' own ``omega^2 q`` and modal damping (the bodies carry
    them); they include the vehicle's longitudinal coupling stiffness and gravity. The vehicle side is
    `VehicleSide`; both rails share one basis, so their rows act on the (n_r, 2) matrix of both rails'
    coordinates at once: one dense product for the rail top at the contacts, the end dampers and the pad
    mean deflections, one sparse product with G (both rails' blocks).
    """

    def __init__(self, model, static_q, step_s, contact_input, friction=True, memory="fast", contact="nonlinear",
                 scheme="gl", input_step_s=None, input_lead=0, integrator="generalized-alpha",
                 damping_velocity="corrected", horizon_steps=None, moving=None):
        groups = model.groups
        blocks = model.blocks
        self.vehicle_side = VehicleSide(model, static_q, step_s, contact_input, friction, memory, scheme,
                                        input_step_s, input_lead, horizon_steps)
        self.step_s = self.vehicle_side.step_s
        self.committed_steps = 0
        q0 = np.asarray(static_q, dtype=float)
        self.gravity = model.gravity
        self.hertz = contact_law(model, q0, contact)
        self.moving = moving
        if moving is not None:          # its series compliance follows the contacts (`_evaluate`)
            self.hertz = copy.deepcopy(self.hertz)
        dampers = groups["end_dampers"]
        self.damping = dampers.damping

        # rail side, per rail (the same for both): rail top at the 4 contacts, end dampers, pad means; G
        rails = [blocks["rail_0"], blocks["rail_1"]]
        self.rails = slice(rails[0].start, rails[1].stop)
        self.n_r = rails[0].stop - rails[0].start
        track = model.scenario.track
        coupling, pad_rows = pad_coupling(model)                            # G (n_r, n_r), A Phi_p
        coupling = _sparsified(coupling)
        self.coupling = sp.block_diag([coupling, coupling], format="csr")   # both rails in one product
        rail_top = groups["contacts"].rows[0::2, rails[0]].toarray()          # (4, n_r)
        n_dampers = dampers.n_elements // 2
        damper_shapes = -dampers.rows[:n_dampers, rails[0]].toarray()         # (n_d, n_r)
        self.rail_rows = np.vstack([rail_top, damper_shapes, pad_rows])
        self.n_dampers, self.n_pads = n_dampers, track.n_pads
        self.damper_shapes = damper_shapes

        d0 = self._rail_products(q0)
        self.pad_zener = pad_zener_stepper(model, step_s, memory, scheme, d0["pad_modal"], horizon_steps)
        self.pad_output = pad_zener_stepper(model, self.step_s, memory, scheme, d0["pad_mean"],   # whole pads, recorded
                                            horizon_steps)
        self.pad_friction = pad_friction_stepper(model, friction, d0["pad_mean"])
        self._last = None
        self._kappa = damping_correction(integrator, damping_velocity)
        self._rail_c = model.damping.diagonal()[self.rails]
        self._committed_rails = None                                            # q_pred, a_n, a_{n-1}
        if self._kappa:     # the start's accelerations, as Exudyn's (M = I, v = 0): F - Omega^2 q
            a = self(q0, np.zeros_like(q0), 0.0)[self.rails] - model.stiffness.diagonal()[self.rails] * q0[self.rails]
            self._committed_rails = (q0[self.rails] + self.step_s**2 * (0.5 - FOX_GOODWIN[0]) * a, a, a.copy())

    @property
    def primary(self):
        return self.vehicle_side.primary

    def jacobian_diagonal(self, model):
        """Diagonals (n_q,) of the force elements' stiffness and damping (the negative derivatives of the
        generalized force), for the Newton iteration matrix: secondary k and c, primary and pad Zener tangents
        at the step (plus the Berg initial stiffness F_max / x2), Hertz linearised at the static load (in
        series with the residual flexibility), end dampers."""
        groups = model.groups
        stiffness, damping = np.zeros(model.n_q), np.zeros(model.n_q)

        def add(target, rows, weights):
            target += np.asarray(rows.multiply(rows).T @ weights).ravel()

        secondary = groups["secondary"]
        add(stiffness, secondary.rows, secondary.stiffness)
        add(damping, secondary.rows, secondary.damping)
        add(stiffness, groups["primary"].rows, self.primary.tangent(np.zeros(self.vehicle_side.n_primary)))
        contacts = groups["contacts"]
        add(stiffness, contacts.rows, self.hertz.linear_stiffness(contacts.static_force))
        add(damping, groups["end_dampers"].rows, self.damping)
        pad_gain = self.pad_zener.tangent()[0]
        friction = 0.0 if self.pad_friction is None else self.pad_friction.f_max[0] / self.pad_friction.x2[0]
        friction_per_mode = friction * np.sum(self.rail_rows[4 + self.n_dampers:] ** 2, 0)
        stiffness[self.rails] += pad_gain * self.coupling.diagonal() + np.tile(friction_per_mode, 2)
        stiffness[self.rails] -= 3 * self._kappa * self._rail_c / (FOX_GOODWIN[0] * self.step_s)
        return stiffness, damping

    # ------------------------------------------------------------------------------------------
    def irregularity(self, t):
        """(8,) contact input at time t, m (`VehicleSide.irregularity`)."""
        return self.vehicle_side.irregularity(t)

    def _rail_products(self, q):
        """Rail-side deflections from q: ``top`` (8) rail top at the contacts (contact order),
        ``pad_modal`` (2 n_r) -G q_r and ``pad_mean`` (2 n_pads) -A q_r, rail 0 then rail 1."""
        rail = q[self.rails]
        rows = self.rail_rows @ rail.reshape(2, self.n_r).T                   # (n_rows, 2)
        return {"top": rows[:4].ravel(), "pad_modal": -(self.coupling @ rail),
                "pad_mean": -rows[4 + self.n_dampers:].T.ravel()}

    def _evaluate(self, q, v, t):
        """Deflections d and element forces f by group at the trial state (no state change)."""
        last = self._last
        if last is not None and last[0] == t and np.array_equal(last[1], q) and np.array_equal(last[2], v):
            return last[3], last[4]
        fraction = step_fraction(t, self.step_s, self.committed_steps)
        if self.moving is not None:
            rows, residual = self.moving.at(t)
            self.rail_rows[:4] = rows
            self.hertz.compliance[:] = np.repeat(residual, 2)
        side = self.vehicle_side.side
        d, f = self.vehicle_side.evaluate(q[side], v[side], fraction)
        d.update(self._rail_products(q))
        d["contacts"] = d["wheels"] + d["top"] + self.vehicle_side.point_input(t)
        rail_rate = -(self.damper_shapes @ v[self.rails].reshape(2, self.n_r).T).T.ravel()
        f.update({"contacts": contact_forces(self.hertz, d["contacts"], self.vehicle_side.cell_profile(t)),
                  "dampers": self.damping * rail_rate,
                  "pad_modal": self.pad_zener.force(d["pad_modal"], fraction),
                  "pad_friction": (self.pad_friction.force(d["pad_mean"]) if self.pad_friction is not None
                                   else np.zeros(2 * self.n_pads))})
        self._last = (t, q, v, d, f)
        return d, f

    def __call__(self, q, v, t):
        """Generalized forces (n_q,) at the trial state (q, v) at time t (s); no state change."""
        d, f = self._evaluate(q, v, t)
        out = self.gravity.copy()
        side = self.vehicle_side.side
        out[side] = self.vehicle_side.load(q[side], f, f["contacts"])
        # rail side: -rail_top^T p (contacts), +shapes^T f (dampers: rows -shapes), +A^T f (friction)
        loads = np.vstack([-f["contacts"].reshape(4, 2), f["dampers"].reshape(2, -1).T,
                           f["pad_friction"].reshape(2, -1).T])
        rail = self.rail_rows.T @ loads + f["pad_modal"].reshape(2, self.n_r).T
        out[self.rails] += rail.T.ravel()
        if self._committed_rails is not None and t > self.committed_steps * self.step_s:   # in a step, not the start
            q_pred, a, a_previous = self._committed_rails
            a_new = (q[self.rails] - q_pred) / (FOX_GOODWIN[0] * self.step_s**2)
            out[self.rails] += self._kappa * self.step_s * self._rail_c * (3 * a_new - 4 * a + a_previous)
        if not np.all(np.isfinite(out)):
            raise SolverError(f"time integration: non-finite force at t = {t:.6g} s")
        return out

    def element_forces(self, q, v, t, commit=False, acceleration=None):
        """Element forces (N) by group at (q, v, t): ``secondary`` (4), ``primary`` (8), ``wheel_rail`` (8),
        ``pads`` (2 n_pads, whole pads), ``contact_lost`` (8, bool). With ``commit`` the step is accepted:
        the GL and Berg histories take this state (once per accepted step), and the rails' Newmark
        prediction of the next step its ``acceleration`` (n_q,) (with the corrected damping velocity)."""
        d, f = self._evaluate(q, v, t)
        mean = d["pad_mean"]
        if commit and self._kappa:
            a = acceleration[self.rails]
            beta, h = FOX_GOODWIN[0], self.step_s
            q_pred = q[self.rails] + h * v[self.rails] + h**2 * (0.5 - beta) * a
            self._committed_rails = (q_pred, a.copy(), self._committed_rails[1])
        if commit:
            self.primary.commit(d["primary"])
            self.pad_zener.commit(d["pad_modal"])
            pads = self.pad_output.commit(mean)
            if self.pad_friction is not None:
                pads = pads + self.pad_friction.commit(mean)
            self.committed_steps += 1
            self._last = None
        else:
            pads = self.pad_output.force(mean) + f["pad_friction"]
        return {"secondary": f["secondary"], "primary": f["primary"], "wheel_rail": f["contacts"],
                "pads": pads, "contact_lost": contact_lost(self.hertz, d["contacts"], f["contacts"])}


def contact_law(model, static_q, contact):
    """The contact law of a run: the model's contacts ("nonlinear": Hertz or the Winkler beds,
    `cvts_mbs.model.contact_element`) or the Hertz law linearised about the static loads ("linear", as the
    frequency solver; a point law only: the Winkler beds' input is per cell)."""
    checks.choice("contact", contact, CONTACT_LAWS)
    contacts = model.groups["contacts"]
    law = contacts.element
    if contact == "nonlinear":
        return law
    if model.scenario.contact_model == "winkler":
        raise InputError("contact: 'linear' needs a point contact (contact.model = 'hertz' or 'hertz_trajectory'), "
                         "got contact.model = 'winkler'")
    return LinearisedContact(law, law.force(contacts.rows @ static_q))


def contact_forces(law, approach, cell_profile):
    """Forces (N) of the contact law at the contact points' approaches (m), with the Winkler cells' profile
    (m, (8, n_cells); None for a point law)."""
    return law.force(approach) if cell_profile is None else law.force(approach, cell_profile)


def contact_lost(law, approach, force):
    """(8,) bool: the contact is lost (no force; for the linearised law, which has no loss of contact, where
    the approach is <= 0)."""
    return approach <= 0 if isinstance(law, LinearisedContact) else force <= 0


def pad_friction_stepper(model, friction, x0):
    """Berg friction of the pads on their mean deflections (2 n_pads, static ``x0``), or None."""
    law = model.groups["pads"].whole.friction
    return law.stepper(x0=x0, n_elements=len(x0)) if friction and law is not None else None


#: Default fade-in of the random profile, s: the run starts from the static state on a smooth track.
FADE_IN_S = 0.05


def input_times(step_s, n_steps, integrator="generalized-alpha"):
    """Times (s) at which an integrator evaluates the forces over ``n_steps`` steps: the steps k h, and for
    "rk4" also the half steps of its stages (spacing h / 2)."""
    samples = INPUT_SAMPLES_PER_STEP[integrator]
    return np.arange(samples * n_steps + 1) * (step_s / samples)


def contact_inputs(model, times_s, profile=None, defects=(), start_m=None, fade_in_s=FADE_IN_S):
    """Irregularity (n_t, 8) at the 8 contacts (wheelset j right, left at 2j, 2j + 1), m.

    ``profile`` : callable of the rail position s (m), the vertical profile (same on both rails), or
    None (smooth); ``defects`` : (defect, contacts) pairs, ``contacts`` the contact indices the defect acts
    at (a wheel defect: its wheel(s); a rail defect: every wheel on its rail(s)). Wheel j is at
    s0 + V t - x_j (x_j its lag behind wheelset 1; ``start_m`` s0 default the largest lag, so that every
    wheel starts at s >= 0); a wheel
    defect sees the rolling distance V t. With moving contacts (`cvts_mbs.solvers.moving`) s is the rail
    position shifted by s0 - x_00 (wheel j at x_j0 + V t on the rail, x_00 - x_j0 its lag): the same table, now
    the profile and the rail defects at the points of the rail the wheels pass. The profile fades in over
    ``fade_in_s`` (raised cosine in time,
    the same for every wheel), so that it starts from the static state without a step; discard that
    time in spectral analyses.
    """
    from ..excitation.samples import wheel_rail_positions

    speed = model.scenario.speed_m_s
    lags = model.wheel_lags_m
    s0 = float(np.max(lags)) if start_m is None else float(start_m)
    t = np.asarray(times_s, dtype=float)
    positions = np.repeat(wheel_rail_positions(t, speed, lags, s0), 2, axis=0)    # (8, n_t)
    out = np.zeros((8, t.size))
    if profile is not None:
        fade = 0.5 * (1 - np.cos(np.pi * np.clip(t / fade_in_s, 0, 1))) if fade_in_s > 0 else np.ones_like(t)
        out += fade * profile(positions)
    for defect, contacts in defects:
        if defect.acts_on == "rail":
            on_rail = list(contacts)
            out[on_rail] += defect.profile(positions[on_rail])
        else:
            rolled = defect.profile(speed * t)
            for k in contacts:
                out[k] += rolled
    return out.T


def profile_origin_m(model):
    """The rail position (m) of the profile coordinate s = 0 of `contact_inputs` (its default start): the leading
    wheel's position x_00 on the rail less s0, the largest wheel lag, i.e. the last wheelset's start (wheel j reads
    s = x - x_00 + s0 at the rail position x it is at, moving contacts)."""
    return float(model.contact_positions_m[0] - np.max(model.wheel_lags_m))


def contact_input_table(model, step_s, n_steps, integrator, profile=None, defects=(), fade_in_s=FADE_IN_S):
    """The contact input of a run by the scenario's contact model (``contact.model``), m: a table (n_rows, 8)
    at t = (k - lead) h_in (h_in = h / `INPUT_SAMPLES_PER_STEP`, the samples of `input_times`), and ``lead``.

    * ``hertz``: the combined profile at the contacts (`contact_inputs`); lead 0.
    * ``hertz_trajectory``: the wheel-centre trajectory of each contact's combined profile on its travel V t
      (`wheel_centre_trajectory`, computed over R more at either end so that it is exact over the run), or
      for a fresh flat alone on a smooth rail its closed form (`fresh_flat_trajectory`); lead 0.
    * ``winkler``: the combined profile as for ``hertz`` over ``lead`` rows more at either end, where the
      cells at +-L read it (`VehicleSide.cell_profile`).

    The arguments as `contact_inputs` (``profile`` the irregularity as the contacts see it: filtered by
    `cvts_mbs.simulation.random_profile` with ``contact.contact_filter``; defects are geometry the contact
    model resolves and are never filtered).
    """
    from ..excitation.defects import FreshWheelFlat
    from ..excitation.trajectory import fresh_flat_trajectory, wheel_centre_trajectory

    scenario = model.scenario
    input_step = step_s / INPUT_SAMPLES_PER_STEP[integrator]
    travel_step = scenario.speed_m_s * input_step
    reach = {"hertz": 0.0, "hertz_trajectory": scenario.wheel_radius_m,
             "winkler": scenario.spec.contact.winkler_zone_half_length_m}[scenario.contact_model]
    pad = int(np.ceil(reach / travel_step)) + 1 if reach else 0
    times = (np.arange(INPUT_SAMPLES_PER_STEP[integrator] * n_steps + 1 + 2 * pad) - pad) * input_step
    table = contact_inputs(model, times, profile, defects, fade_in_s=fade_in_s)
    if scenario.contact_model != "hertz_trajectory":
        return table, pad
    travel = scenario.speed_m_s * times
    for k in range(8):
        acting = [defect for defect, contacts in defects if k in contacts]
        if profile is None and len(acting) == 1 and isinstance(acting[0], FreshWheelFlat):
            table[:, k] = fresh_flat_trajectory(travel, acting[0])
        elif profile is not None or acting:
            table[:, k] = wheel_centre_trajectory(travel, table[:, k], scenario.wheel_radius_m)
    return table[pad:table.shape[0] - pad], 0


class _Recorder:
    """Preallocated histories, filled once per accepted step.

    ``blocks``: index arrays into the model's coordinates in which the engine hands over its state
    (`record`); default one block of all coordinates in model order. The outputs are computed only at the
    kept steps (every ``record_every``-th), directly from those blocks. With ``moving``
    (`cvts_mbs.solvers.moving.MovingContacts`) the rail's outputs under the wheels (``rail_contact`` and the
    section points ``rail_<point>``) follow the contacts.
    """

    def __init__(self, model, forces, n_steps, record_every, progress, blocks=None, moving=None):
        self.model = model
        self.forces = forces
        self.every = int(record_every)
        n_rows = n_steps // self.every + 1
        self.names = list(model.outputs)
        columns = sp.vstack([model.outputs[name] for name in self.names]).T.toarray()      # (n_q, n_out)
        blocks = [np.arange(model.n_q)] if blocks is None else blocks
        sizes = np.cumsum([0] + [model.outputs[name].shape[0] for name in self.names])
        self.output_slices = {name: slice(a, b) for name, a, b in zip(self.names, sizes[:-1], sizes[1:])}
        self.n_outputs = int(sizes[-1])
        self.moving, self.blocks = moving, blocks
        self.moving_outputs = [] if moving is None else [name for name in self.names if name.startswith("rail_")]
        # per rail, where its coordinates sit in the blocks: (block, positions in it, the rail's coordinates there)
        self.rail_parts = []
        for side in (0, 1):
            rail = model.blocks[f"rail_{side}"]
            parts = []
            for b, index in enumerate(blocks):
                at = np.flatnonzero((index >= rail.start) & (index < rail.stop))
                if at.size:
                    contiguous = np.array_equal(at, np.arange(at[0], at[-1] + 1))
                    parts.append((b, slice(at[0], at[-1] + 1) if contiguous else at, index[at] - rail.start))
            self.rail_parts.append(parts)
        fixed = columns.copy()
        for name in self.moving_outputs:
            fixed[:, self.output_slices[name]] = 0.0
        # per block only the outputs that read it: (their columns over the block, transposed; output indices)
        self.output_columns = []
        for index in blocks:
            used = np.flatnonzero(np.any(fixed[index] != 0, axis=0))
            columns_t = np.ascontiguousarray(fixed[np.ix_(index, used)].T)
            self.output_columns.append((columns_t, np.arange(index.size), used))
        self.kinematics = {kind: np.full((n_rows, sizes[-1]), np.nan)
                           for kind in ("displacement", "velocity", "acceleration")}
        n_pads = 2 * model.scenario.track.n_pads
        self.force = {"wheel_rail": np.full((n_rows, 8), np.nan), "primary": np.full((n_rows, 8), np.nan),
                      "secondary": np.full((n_rows, 4), np.nan), "pads": np.full((n_rows, n_pads), np.nan)}
        self.lost = np.zeros((n_rows, 8), dtype=bool)
        self.irregularity = np.full((n_rows, 8), np.nan)
        self.time = np.full(n_rows, np.nan)
        self.count = 0
        self.step = 0
        self.stamps = [None, None]   # wall clock at the first and the last accepted step
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=n_steps, unit="step", desc="time domain", mininterval=1.0)

    def _outputs(self, blocks, t):
        """(n_out, 3) output displacements, velocities, accelerations at t (s) from the (q, v, a) of each block."""
        values = np.zeros((self.n_outputs, 3))
        for block, (columns_t, coordinates, used) in zip(blocks, self.output_columns):
            outputs_product(columns_t, coordinates, *(np.ascontiguousarray(x) for x in block), used, values)
        if self.moving_outputs:
            for name in self.moving_outputs:
                if name == "rail_contact":          # wheelset k // 2 on rail k % 2: rows of all four per rail
                    rows, sides = self.moving.at(t)[0], (0, 1)
                else:                               # a section point of rail 0 under wheelset 1
                    rows, sides = self.moving.section_rows(t, name[len("rail_"):])[None], (0,)
                for side in sides:
                    used = self.output_slices[name].start + side + len(sides) * np.arange(rows.shape[0])
                    for b, at, coordinates in self.rail_parts[side]:
                        outputs_product(np.ascontiguousarray(rows), coordinates,
                                        *(np.ascontiguousarray(x[at]) for x in blocks[b]), used, values)
        return values

    def initial(self, q, forces=None):
        """Record the static start (t = 0, at rest); ``forces`` the element forces there (default: from the
        force model)."""
        rest = np.zeros_like(q)
        values = self._outputs([(q[index], rest[index], rest[index]) for index in self.blocks], 0.0)
        self._store(values, 0.0, self.forces.element_forces(q, rest, 0.0) if forces is None else forces)

    def _store(self, values, t, f):
        """Keep one row: ``values`` (n_out, 3) output displacements, velocities, accelerations."""
        i = self.count
        self.time[i] = t
        for k, kind in enumerate(("displacement", "velocity", "acceleration")):
            self.kinematics[kind][i] = values[:, k]
        for name in self.force:
            self.force[name][i] = f[name]
        self.lost[i] = f["contact_lost"]
        self.irregularity[i] = self.forces.irregularity(t)
        self.count += 1

    def __call__(self, q, v, a, t):
        """Post-step of the monolithic engine: commit the step's histories, then `record`."""
        return self.record(lambda: [(q, v, a)], t,
                           self.forces.element_forces(q, v, t, commit=True, acceleration=a))

    def record(self, state, t, f):
        """One accepted step with element forces f; ``state()`` returns (q, v, a) of each block (`blocks`; called
        at the kept steps only). A non-finite contact force, or an output displacement beyond
        `DIVERGENCE_LIMIT_M` at a kept step, ends the run (SolverError)."""
        self.step += 1
        self.stamps[self.stamps[0] is not None] = time.perf_counter()
        if self.bar is not None:
            self.bar.update(1)
        if not np.all(np.isfinite(f["wheel_rail"])):
            raise SolverError(f"time integration diverged at t = {t:.6g} s (non-finite wheel-rail force)")
        if self.step % self.every:
            return True
        values = self._outputs(state(), t)
        self._store(values, t, f)
        largest = np.max(np.abs(values[:, 0]))
        if not largest <= DIVERGENCE_LIMIT_M:   # also catches NaN
            raise SolverError(f"time integration diverged at t = {t:.6g} s (an output displacement of {largest:.3g} m)")
        return True

    def wall_s_per_step(self):
        """Wall time per accepted step between the first and the last (setup excluded), s; NaN below 2."""
        if self.step < 2:
            return float("nan")
        return (self.stamps[1] - self.stamps[0]) / (self.step - 1)

    def result(self, status, metadata):
        if self.bar is not None:
            self.bar.close()
        n = self.count
        kinematics = {kind: {name: values[:n, self.output_slices[name]] for name in self.names}
                      for kind, values in self.kinematics.items()}
        return TimeResult(
            time_s=self.time[:n], displacement=kinematics["displacement"], velocity=kinematics["velocity"],
            acceleration=kinematics["acceleration"],
            force={k: v[:n] for k, v in self.force.items()}, contact_lost=self.lost[:n],
            irregularity=self.irregularity[:n], status=status, metadata=metadata)


#: Steps per period that the step check asks for at the top of the resolved band (`check_step`), per integrator:
#: Fox-Goodwin's relative period error (omega h)^4 / 480 is 0.25 % at 6; RK4's amplitude error per step
#: (omega h)^6 / 144 and generalized-alpha's second-order period error need 10 (0.9 % per step, 3 %).
STEPS_PER_PERIOD = {"newmark": 6, "rk4": 10, "generalized-alpha": 10}
#: Stability limits omega_max h of the integrators on an undamped oscillator: RK4's on the imaginary axis
#: (2 sqrt 2), Fox-Goodwin's sqrt 6; generalized-alpha is unconditionally stable.
STABILITY_LIMITS = {"rk4": 2.0 * np.sqrt(2.0), "newmark": np.sqrt(6.0), "generalized-alpha": np.inf}
#: Fraction of the stability limit a step may use (the limit is of the undamped linearised model).
STABILITY_MARGIN = 0.95


def _rigid_specs(model, q0):
    """Car body and bogies as `RigidBodySpec`s (yaw is locked: its inertia, I_pitch + I_roll, only
    keeps the mass matrix regular)."""
    from ..exudyn_adapter import RigidBodySpec

    vehicle = model.scenario.vehicle
    bodies = [(vehicle.car_mass_kg, vehicle.car_pitch_inertia_kg_m2, vehicle.car_roll_inertia_kg_m2)] + \
        [(vehicle.bogie_mass_kg, vehicle.bogie_pitch_inertia_kg_m2, vehicle.bogie_roll_inertia_kg_m2)] * 2
    return [RigidBodySpec(mass, (roll, pitch, roll + pitch), tuple(q0[3 * k:3 * k + 3]))
            for k, (mass, pitch, roll) in enumerate(bodies)]


def _modal_specs(model, q0):
    """Wheelsets and rails as `ModalBodySpec`s (omega^2 and modal damping from the model)."""
    from ..exudyn_adapter import ModalBodySpec

    stiffness, damping = model.stiffness.diagonal(), model.damping.diagonal()
    names = [f"wheelset_{j}" for j in range(4)] + ["rail_0", "rail_1"]
    return [ModalBodySpec(np.sqrt(stiffness[model.blocks[name]]), damping[model.blocks[name]],
                          q0[model.blocks[name]]) for name in names]


def highest_frequency_rad_s(model):
    """The highest natural frequency of the linearised coupled model (rad/s): the rails' modes on their pads at
    the pads' high-frequency stiffness c / a (per block of the pad coupling G: eigenvalues of Omega^2 + (c / a) G)
    and the wheelsets' retained modes (the car body and bogies are far lower; the contacts, Hertz in series
    with the rails' residual flexibility, raise it by < 2 %, measured)."""
    cached = getattr(model, "_highest_frequency_rad_s", None)
    if cached is None:
        coupling, _ = pad_coupling(model)
        zener = model.groups["pads"].whole.zener
        pad_stiffness = float(np.max(zener.c / zener.a))
        omega2 = model.stiffness.diagonal()[model.blocks["rail_0"]]
        rails = max(float(np.max(np.linalg.eigvalsh(np.diag(omega2[b]) + pad_stiffness * coupling[np.ix_(b, b)])))
                    for b in rail_blocks(coupling))
        cached = model._highest_frequency_rad_s = float(np.sqrt(max(rails, np.max(model.wheelset.omega_rad_s) ** 2)))
    return cached


def rail_modes_f_max_hz(scenario):
    """The frequency up to which the scenario's rail keeps its modes, Hz: the track key of its rail model."""
    track = scenario.track
    if scenario.rail_model == "imported":
        return scenario.spec.track.imported_rail.modes_f_max_hz
    return {"solid": track.rail_modes_f_max_hz, "fe3d": track.fe3d_modes_f_max_hz,
            "beam": track.beam_rail_modes_f_max_hz}[scenario.rail_model]


def check_step(model, step_s, integrator=DEFAULT_INTEGRATOR):
    """The step must (a) keep the integrator stable at the model's highest natural frequency
    (`highest_frequency_rad_s`, `STABILITY_LIMITS` with `STABILITY_MARGIN`) and (b) resolve the band the results
    are for, the scenario's frequency band up to the highest retained mode, with the integrator's
    `STEPS_PER_PERIOD`; raises InputError naming ``step_s`` and the rule otherwise."""
    scenario = model.scenario
    retained = max(rail_modes_f_max_hz(scenario),
                   scenario.wheelset_modes_f_max_hz if scenario.wheelset_model == "elastic" else 0.0)
    band = min(scenario.frequency_band_hz[1], retained)
    steps = STEPS_PER_PERIOD[integrator]
    resolution = 1.0 / (steps * band)
    if step_s > resolution * (1 + 1e-9):
        raise InputError(f"step_s: must be <= {resolution:.3g} s to resolve {band:g} Hz (the scenario's band up to "
                         f"its highest retained mode) with {steps} steps per period for {integrator}, got {step_s:g}")
    omega = highest_frequency_rad_s(model)
    stability = STABILITY_MARGIN * STABILITY_LIMITS[integrator] / omega
    if step_s > stability * (1 + 1e-9):
        raise InputError(f"step_s: must be <= {stability:.3g} s for {integrator} to stay stable at the model's "
                         f"highest natural frequency ({omega / (2 * np.pi):.4g} Hz), got {step_s:g}")


def default_step_s(model, integrator=DEFAULT_INTEGRATOR):
    """The model's default time step for the integrator, s: the largest of `STEP_LADDER_S` up to the integrator's
    `LARGEST_DEFAULT_STEP_S` that `check_step` accepts (refined model under Newmark: 1/30000 s; the beam rail on
    point pads: 1/64000 s)."""
    for step in [h for h in STEP_LADDER_S if h <= LARGEST_DEFAULT_STEP_S[integrator] * (1 + 1e-12)][:-1]:
        try:
            check_step(model, step, integrator)
            return step
        except InputError:
            pass
    check_step(model, STEP_LADDER_S[-1], integrator)      # the rule that even the smallest step breaks
    return STEP_LADDER_S[-1]


def _moving_contacts(model, contacts, contact, duration_s, step_s, samples_per_step):
    """The run's `MovingContacts` for ``contacts`` "moving" (default the scenario's ``running.contacts``), or None
    for "stationary"; InputError for the linearised contact law (its stiffness is the stationary contact's) or a
    path off the rail."""
    from ..spec import CONTACT_MOTIONS
    from .moving import MovingContacts

    if contacts is None:
        contacts = model.scenario.spec.running.contacts
    if checks.choice("contacts", contacts, CONTACT_MOTIONS) == "stationary":
        return None
    if contact == "linear":
        raise InputError("contact: 'linear' needs contacts = 'stationary' (the linearised law is the stationary "
                         "contact's, for the cross-checks with the frequency solver), got contacts = 'moving'")
    if "rail_line" not in model.rail.metadata:
        raise InputError(f"contacts: 'moving' needs a rail with its running line (rail_model 'solid' or 'beam'), got "
                         f"rail_model = {model.scenario.rail_model!r}")
    return MovingContacts(model, duration_s, step_s, samples_per_step)


def simulate(model, duration_s, step_s=None, profile=None, defects=(), friction=True, memory="fast",
             record_every=1, progress=True, spectral_radius=0.9, fade_in_s=FADE_IN_S, contact="nonlinear",
             newton_tolerances=NEWTON_TOLERANCES, scheme=DEFAULT_FD_SCHEME, integrator=DEFAULT_INTEGRATOR, engine=None,
             damping_velocity="corrected", contacts=None, metadata=None):
    """Integrate the coupled model from its static equilibrium over ``duration_s``.

    Parameters
    ----------
    model : CoupledModel (`cvts_mbs.model.build_model`)
    duration_s, step_s : simulated time and time step, s (default `default_step_s` of the integrator)
    profile : vertical irregularity as a function of the rail position (m -> m), or None (smooth)
    defects : (defect, contact indices) pairs (`contact_inputs`)
    friction : Berg friction in primary suspension and pads
    memory : GL memory mode of the FD laws
    record_every : keep every k-th step
    progress : show a progress bar
    spectral_radius : generalized-alpha rho_infinity
    fade_in_s : fade-in time of the profile, s (`contact_inputs`)
    contact : "nonlinear" Hertz or "linear" (linearised about the static loads)
    newton_tolerances : (relative, absolute N) Newton tolerances (`integrate_coupled`)
    scheme : time discretisation of the FD laws (`cvts_mbs.elements.grunwald.SCHEMES`: "gl" first order,
        "bdf2" (the default), "bdf3", "bdf4" of orders 2-4)
    integrator : "rk4" (explicit classical Runge-Kutta, fourth order; its half-step stages see
        the FD laws at off-grid times, `ZenerStepper.force`, and the irregularity sampled at h / 2),
        "generalized-alpha" (implicit, second order, numerical damping by ``spectral_radius``) or "newmark"
        (implicit, Fox-Goodwin: no numerical damping, fourth-order period error, `FOX_GOODWIN`; the default);
        `INPUT_SAMPLES_PER_STEP`, `DEFAULT_INTEGRATOR`
    engine : "cosim" (Exudyn integrates the vehicle, the track substructure steps the rails in lockstep,
        `cvts_mbs.solvers.cosim`; the default) or "exudyn-monolithic" (every coordinate in Exudyn,
        `CoupledForces`: the reference)
    damping_velocity : the velocity the rails' modal damping acts on under Newmark
        (`cvts_mbs.solvers.track.damping_correction`): "corrected" (fourth order, the default) or "integrator"
        (Newmark's own); both engines
    contacts : "stationary" (each wheel at one point of the rail, the irregularity moving under it) or "moving"
        (the wheels run along the rail from the model's positions at the speed, `cvts_mbs.solvers.moving`; a
        point or Winkler contact law, not the linearised one); default the scenario's ``running.contacts``
    metadata : extra entries for the result's metadata (scenario file, seed, ...)

    Returns
    -------
    TimeResult
        Also when the run stops early (divergence, non-finite values): then ``status`` says why and the
        histories hold the steps computed so far.
    """
    from importlib.metadata import version

    from ..exudyn_adapter import integrate_coupled
    from ..model import static_equilibrium

    duration = float(checks.positive("duration_s", duration_s))
    every = int(checks.positive("record_every", record_every))
    checks.choice("integrator", integrator, INPUT_SAMPLES_PER_STEP)
    engine = ENGINES[0] if engine is None else checks.choice("engine", engine, ENGINES)
    step = default_step_s(model, integrator) if step_s is None else float(checks.positive("step_s", step_s))
    check_step(model, step, integrator)
    damping_correction(integrator, damping_velocity)
    n_steps = int(round(duration / step))
    if n_steps < 1:
        raise InputError(f"duration_s: must be at least one step ({step:g} s), got {duration:g}")
    moving = _moving_contacts(model, contacts, contact, duration, step, INPUT_SAMPLES_PER_STEP[integrator])
    if moving is not None:
        model = moving.model            # the contacts exact at their start (its static equilibrium)
    started = time.perf_counter()
    state = static_equilibrium(model)
    inputs, lead = contact_input_table(model, step, n_steps, integrator, profile, defects, fade_in_s)
    rigid = _rigid_specs(model, state.q)
    flexible = _modal_specs(model, state.q)
    tolerances = dict(spectral_radius=spectral_radius, relative_tolerance=newton_tolerances[0],
                      absolute_tolerance=newton_tolerances[1], integrator=integrator,
                      newmark=FOX_GOODWIN if integrator == "newmark" else None)
    if engine == "cosim":
        from .cosim import CosimForces

        forces = CosimForces(model, state.q, step, inputs, friction, memory, contact, scheme, spectral_radius,
                             integrator, input_lead=lead, damping_velocity=damping_velocity, horizon_steps=n_steps + 1,
                             moving=moving)
        recorder = _Recorder(model, forces, n_steps, every, progress, blocks=forces.state_blocks(), moving=moving)
        recorder.initial(state.q, forces.initial_forces())

        def post_step(q, v, a, t):   # Exudyn holds the vehicle side, the track substructure the rails
            return recorder.record(*forces.accept(q, v, a, t))

        bodies, jacobian = flexible[:4], {"jacobian": forces.jacobian()}
    else:
        forces = CoupledForces(model, state.q, step, inputs, friction, memory, contact, scheme,
                               input_step_s=step / INPUT_SAMPLES_PER_STEP[integrator], input_lead=lead,
                               integrator=integrator, damping_velocity=damping_velocity, horizon_steps=n_steps + 1,
                               moving=moving)
        recorder = _Recorder(model, forces, n_steps, every, progress, moving=moving)
        recorder.initial(state.q)
        post_step, bodies, jacobian = recorder, flexible, {"jacobian_diagonal": forces.jacobian_diagonal(model)}
    status = "completed"
    try:
        integrate_coupled(rigid, bodies, forces, post_step, step, n_steps, **jacobian, **tolerances)
    except SolverError as error:
        status = str(error)
    wall = time.perf_counter() - started
    info = {"scenario": model.scenario.name, "rail_model": model.scenario.rail_model,
            "wheelset_model": model.scenario.wheelset_model, "support": model.scenario.support,
            "speed_m_s": model.scenario.speed_m_s, "step_s": step, "duration_s": duration, "steps": recorder.step,
            "record_every": every, "fade_in_s": fade_in_s, "friction": bool(friction), "memory": memory,
            "contact": contact, "contact_model": model.scenario.contact_model,
            "contact_filter": model.scenario.contact_filter, "newton_tolerances": list(newton_tolerances), "scheme": scheme,
            "integrator": integrator, "engine": engine, "contacts": "stationary" if moving is None else "moving",
            "damping_velocity": damping_velocity if integrator == "newmark" else "integrator",
            "spectral_radius": spectral_radius,
            "static_wheel_load_N": state.wheel_loads_N.tolist(), "wall_time_s": wall,
            "wall_s_per_step": recorder.wall_s_per_step(), "status": status,
            "versions": {name: version(name) for name in ("cvts-mbs", "exudyn", "numpy", "scipy")},
            **(metadata or {})}
    return recorder.result(status, info)
