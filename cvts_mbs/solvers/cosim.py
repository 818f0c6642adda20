"""The co-simulation engine: Exudyn integrates the vehicle (car body and bogies as rigid bodies, the four
wheelsets as modal bodies), the track substructure (`cvts_mbs.solvers.track`: both rails on their pads
with the end dampers, compiled) steps both rails in lockstep with the same scheme, and the two meet at
the contacts and the pads' friction.

RK4: Exudyn's RK44 evaluates the vehicle's forces at each stage; the callback first sets
up the track's stage state (the committed state advanced along the previous stage's rates), evaluates
the contact forces (Hertz with loss of contact) and the pads' Berg friction there, explicitly, and then
the track's stage accelerations. The step's result (Exudyn's end-of-step evaluation) is the track's RK4
combination; the post-step commits every history. The next step's first stage is the same state and
reuses that evaluation.

The implicit integrators (generalized-alpha, Newmark): per step, the track's free response y_free (its state advanced with no new contact or
pad-friction load) and its constant one-step compliance H give the rail displacements at the contacts
and pad means as ``y_free + H g`` for any loads g. Each Exudyn force callback, at a trial vehicle state,
solves the contact forces and the pads' friction through H (`cvts_mbs.solvers.kernels.solve_contacts`):
the coupling is implicit, as in the monolithic engine where every coordinate is in one Newton iteration.
The accepted step's loads then finish the track step (post-step). The vehicle's Jacobian handed to
Exudyn contains the contacts through H: ``K_c = (k_H^-1 + H_cc)^-1`` per rail with k_H linearised at the
static loads.

Moving contacts (`cvts_mbs.solvers.moving`): before each step's prediction the track takes the contact rows at
the step's end, x_j(t_{n+1}), with their load response and compliance (`TrackSubstructure.contact_solutions`,
exact; computed for 64 steps at once), and the contact law the residual flexibility there; RK4 places the rows at each stage's time. The
vehicle's Jacobian keeps the compliance at the first step (it only steers Newton).

Either way the result is the monolithic engine's (`CoupledForces`, every coordinate in Exudyn) with the
same integrator: the same discrete equations, the track part solved exactly in each step instead of in
Exudyn's Newton iteration (tests/test_cosim.py: 0.1 N).
"""

import numpy as np

from .. import checks
from ..elements.contact import LinearisedContact
from ..elements.contact_models import WinklerContact
from ..errors import SolverError
from .kernels import berg_commit, vehicle_forces
from .time_domain import (INPUT_SAMPLES_PER_STEP, VehicleSide, contact_forces, contact_law, contact_lost,
                          pad_friction_stepper, step_fraction)
from .track import TrackSubstructure, pad_zener_stepper

#: Convergence of the per-callback contact and pad-friction solve, N (largest force residual).
CONTACT_TOLERANCE_N = 1e-6


class CompiledBerg:
    """Berg friction elements stepped by the compiled kernels (`berg_trial`, `berg_commit`), from the start
    state of a `BergStepper` (the numpy form they are tested against), or none (``stepper`` None)."""

    def __init__(self, stepper, n_elements):
        self.active = stepper is not None
        self.state = (np.vstack([stepper.x0, stepper.x_last, stepper.f_last, stepper.direction, stepper.x_ref,
                                 stepper.f_ref, stepper.x2, stepper.f_max]) if self.active else np.zeros((8, n_elements)))

    def commit(self, x):
        """Accept the displacements x (m); the forces (N), zero without friction."""
        return berg_commit(np.ascontiguousarray(x), self.state) if self.active else np.zeros(self.state.shape[1])


class CosimForces:
    """Vehicle-side forces of the co-simulation and the track substructure beside them.

    Parameters as `CoupledForces` (``input_step_s`` follows from the integrator), plus ``spectral_radius`` (generalized-alpha rho_inf, the same as the
    vehicle's integrator), ``integrator`` ("rk4", "generalized-alpha" or "newmark", the vehicle's; the
    implicit ones take the one-step path), ``damping_velocity`` and ``horizon_steps`` (`TrackSubstructure`), and ``moving`` (`MovingContacts`, or None: the
    contacts stay at the model's positions). Call with the
    vehicle-side state (q, v, t) for the generalized forces on the vehicle's coordinates; `accept` once per
    accepted step.
    """

    def __init__(self, model, static_q, step_s, contact_input, friction=True, memory="fast", contact="nonlinear",
                 scheme="gl", spectral_radius=0.9, integrator="generalized-alpha", input_lead=0, damping_velocity="corrected",
                 horizon_steps=None, moving=None):
        q0 = np.asarray(static_q, dtype=float)
        self.model = model
        self.moving = moving
        self.explicit = checks.choice("integrator", integrator, INPUT_SAMPLES_PER_STEP) == "rk4"
        self.vehicle_side = side = VehicleSide(model, q0, step_s, contact_input, friction, memory, scheme,
                                               step_s / INPUT_SAMPLES_PER_STEP[integrator], input_lead, horizon_steps)
        self.step_s = side.step_s
        self.committed_steps = 0
        law = contact_law(model, q0, contact)
        # the compiled law (`contact_force_law`): kind, its three parameters, the cells' gaps (Winkler only)
        self._cell_gap, self._no_cells = np.zeros(0), np.zeros((8, 0))
        # moving contacts: the series compliance follows the contacts (`_place_contacts`), in a copy of the law's
        compliance = getattr(law, "compliance", None)
        compliance = compliance.copy() if moving is not None and compliance is not None else compliance
        if isinstance(law, LinearisedContact):
            self._contact = (1, law.static_load, law.stiffness, law.static_approach_m)
        elif isinstance(law, WinklerContact):
            self._contact = (2, law.cell_stiffness_N_m, compliance, np.zeros(8))
            self._cell_gap = law.cell_gap_m
        else:
            self._contact = (0, law.G, compliance, np.zeros(8))
        self.contact = law
        rails = [model.blocks["rail_0"], model.blocks["rail_1"]]
        q_rails = np.vstack([q0[rails[0]], q0[rails[1]]])
        self.track = track = TrackSubstructure(model, q0, step_s, spectral_radius, memory, scheme,
                                               "generalized-alpha" if self.explicit else integrator, damping_velocity,
                                               horizon_steps)
        self.n_pads = track.n_pads
        y0 = q_rails @ track.rows.T                                          # (2, n_R)
        pad_mean = -y0[:, 4:].ravel()
        self.pad_output = pad_zener_stepper(model, self.step_s, memory, scheme, pad_mean, horizon_steps)   # recorded
        self.pad_friction = CompiledBerg(pad_friction_stepper(model, friction, pad_mean), pad_mean.size)
        self.side = side.side
        primary = side.primary
        self._primary_zener = primary.zener
        self.primary_friction = CompiledBerg(primary.parts[1] if len(primary.parts) > 1 else None,
                                             side.n_primary)
        self._primary_gain = primary.zener.tangent()
        self._update_committed_laws()
        self._out = np.zeros(self.side.stop)
        self._deflections = np.zeros(side.rows.shape[0])
        d, _ = side.evaluate(q0[self.side], np.zeros(self.side.stop), 0.0)
        self.contact_force = contact_forces(law, d["wheels"] + y0[:, :4].T.ravel() + side.point_input(0.0),
                                            side.cell_profile(0.0))
        self.friction_force = np.zeros(2 * self.n_pads)
        self._committed = {"top": y0[:, :4].T.ravel(), "pad_mean": pad_mean,
                           "friction": self.friction_force.copy()}
        track.start(self._loads(self.contact_force, self.friction_force))
        self._place_contacts(self.step_s)
        self._free = track.predict()
        self._last = None
        self._stage = 0               # RK4: the next stage Exudyn evaluates (0-3, then 4: the step's result)
        self._reuse = None            # RK4: (q, v, forces) of the last step's result, its next stage 0
        self._no_compliance = np.zeros_like(track.compliance)

    def _loads(self, contact_force, friction_force):
        """Track loads g (2, n_R): [-p of the rail's contacts (wheelsets 1-4); pad friction]."""
        loads = np.empty((2, 4 + self.n_pads))
        loads[:, :4] = -contact_force.reshape(4, 2).T
        loads[:, 4:] = friction_force.reshape(2, -1)
        return loads

    def _place_contacts(self, t, one_step=True):
        """Moving contacts: the track's contact rows (with their one-step solve for the implicit step,
        `TrackSubstructure.contact_solutions`, done for the chunk of samples at once) and the contact law's series
        compliance at time t (s); nothing for stationary contacts."""
        if self.moving is None:
            return
        rows, residual = self.moving.at(t)
        if one_step:
            self.track.place_contacts(*self.moving.derived(t, "track", self.track.contact_solutions))
        else:
            self.track.place_contacts(np.take(rows, self.track.order, axis=1))
        self._contact[2][:] = np.repeat(residual, 2)

    def _update_committed_laws(self):
        """The step's affine primary Zener law after a commit."""
        self._primary_base = self._primary_zener.affine()[0]

    def __call__(self, q, v, t):
        """Generalized forces (n_side,) on the vehicle's coordinates at the trial state (q, v) at t (s).

        Generalized-alpha: at the step's end with the contacts and pad friction solved through the track's
        compliance; at the committed state (t = 0, the initial accelerations) with the committed track.
        RK4: at each stage with the track's stage state (explicit)."""
        fraction = step_fraction(t, self.step_s, self.committed_steps)
        if self.explicit:
            return self._stage_forces(q, v, t, fraction)
        if fraction != 1.0 and t > 0.5 * self.step_s:
            raise SolverError("co-simulation: generalized-alpha evaluated forces inside a step")
        if fraction == 1.0:
            base, top, deflection0 = self._primary_base, self._free[:, :4].T.ravel(), -self._free[:, 4:].ravel()
            compliance, friction = self.track.compliance, self.pad_friction.active
            contact_force, friction_force = self.contact_force, self.friction_force
        else:
            base = self._primary_zener.affine(fraction)[0]
            top, deflection0 = self._committed["top"], self._committed["pad_mean"]
            compliance, friction = self._no_compliance, False
            contact_force, friction_force = self.contact_force.copy(), self._committed["friction"].copy()
            if self.moving is not None:          # the start: the contact law at the start positions
                return self._vehicle_forces(q, v, t, base, top, deflection0, compliance, friction, contact_force,
                                            friction_force, np.repeat(self.moving.at(t)[1], 2))
        return self._vehicle_forces(q, v, t, base, top, deflection0, compliance, friction, contact_force,
                                    friction_force)

    def _stage_forces(self, q, v, t, fraction):
        """RK4 stage (`TrackSubstructure.stage`): the track's stage state, the contact forces and pad
        friction at it (explicit), the vehicle's forces and the track's stage accelerations."""
        stage = self._stage
        if stage > 4 or abs(fraction - (TrackSubstructure.RK4_STEP + (1.0,))[stage]) > 1e-6:
            raise SolverError(f"co-simulation: unexpected RK4 stage at t = {t:.6g} s")
        self._stage += 1
        track = self.track
        if stage == 0 and self._reuse is not None and np.array_equal(self._reuse[0], q) and \
                np.array_equal(self._reuse[1], v):
            track.reuse_stage()                         # the last step's result: the same state and forces
            return self._reuse[2]
        self._place_contacts(t, one_step=False)
        y = track.stage(stage, fraction)
        base = self._primary_zener.affine(fraction)[0]
        out = self._vehicle_forces(q, v, t, base, y[:, :4].T.ravel(), -y[:, 4:].ravel(), self._no_compliance,
                                   self.pad_friction.active, self.contact_force, self.friction_force)
        track.stage_rates(self._loads(self.contact_force, self.friction_force))
        self._last = self._last + (y,)
        return out

    def _vehicle_forces(self, q, v, t, base, top, deflection0, compliance, friction, contact_force, friction_force,
                        series_compliance=None):
        """The compiled vehicle-side evaluation (`vehicle_forces`; ``series_compliance`` (8) m/N replaces the
        contact law's series compliance); keeps the trial in ``_last``."""
        side = self.vehicle_side
        kind, first, second, third = self._contact
        second = second if series_compliance is None else series_compliance
        cells = side.cell_profile(t)
        iterations = vehicle_forces(
            np.ascontiguousarray(q), np.ascontiguousarray(v), side.rows, side.secondary_rate_rows,
            side.secondary.stiffness, side.secondary.damping, self._primary_gain, base, self.primary_friction.active,
            self.primary_friction.state, side.gravity, side.load_rows, side.vehicle_stiffness, side.point_input(t), top,
            deflection0, compliance, kind, first, second, third, self._no_cells if cells is None else cells,
            self._cell_gap, friction, self.pad_friction.state, contact_force,
            friction_force, CONTACT_TOLERANCE_N, self._out, self._deflections, compliance is not self._no_compliance)
        if iterations == -1:
            raise SolverError(f"co-simulation: the contact and pad-friction solve did not converge at t = {t:.6g} s")
        if iterations == -2 or not np.all(np.isfinite(self._out)):
            raise SolverError(f"time integration: non-finite force at t = {t:.6g} s")
        self._last = (t, np.array(q), self._deflections.copy(), contact_force.copy(), friction_force.copy())
        return self._out

    def irregularity(self, t):
        """(8,) contact input at time t, m."""
        return self.vehicle_side.irregularity(t)

    def jacobian(self):
        """Stiffness and damping (n_side, n_side) for Exudyn's Newton matrix (`VehicleSide.jacobian`), the
        contacts linearised at the static loads in series with the track's one-step compliance."""
        k_contact = self.contact.linear_stiffness(self.model.groups["contacts"].static_force)
        compliance = self.track.compliance[:4, :4]
        stiffness = np.zeros((8, 8))
        for rail in range(2):
            index = np.arange(rail, 8, 2)
            stiffness[np.ix_(index, index)] = np.linalg.inv(np.diag(1 / k_contact[index]) + compliance)
        return self.vehicle_side.jacobian(stiffness)

    def state_blocks(self):
        """The model coordinates of the blocks that `accept`'s state hands to the recorder: the vehicle
        side, then rail 0 and rail 1 in the track's block order."""
        order = self.track.order
        return [np.arange(self.side.stop), self.model.blocks["rail_0"].start + order,
                self.model.blocks["rail_1"].start + order]

    def _state(self, q, v, a):
        track = self.track
        return [(q, v, a)] + [(track.q[k], track.v[k], track.a[k]) for k in range(2)]

    def initial_forces(self):
        """Element forces (N) at the static start, as `accept` returns them."""
        return {"secondary": self.model.groups["secondary"].static_force,
                "primary": self.model.groups["primary"].static_force, "wheel_rail": self.contact_force.copy(),
                "pads": self.pad_output.force(self._committed["pad_mean"]) + self._committed["friction"],
                "contact_lost": np.zeros(8, dtype=bool)}

    def accept(self, q, v, a, t):
        """Accept the step ending at t with the vehicle state (q, v, a): finish the track step, commit every
        history and (generalized-alpha) predict the next step. Returns the arguments of `_Recorder.record`:
        a function of the state blocks (`state_blocks`), t and the element forces."""
        last = self._last
        if self.explicit:
            if self._stage != 5 or last is None or last[0] != t or not np.array_equal(last[1], q):
                raise SolverError(f"co-simulation: the RK4 step ending at t = {t:.6g} s was not evaluated at its "
                                  f"result")
            _, _, deflections, contact_force, friction_force, y = last
            self.track.accept_stages()
            approach = deflections[-8:]
        else:
            if last is None or last[0] != t or not np.array_equal(last[1], q):
                self(q, v, t)
                last = self._last
            _, _, deflections, contact_force, friction_force = last
            y = self.track.accept(self._loads(contact_force, friction_force))
            approach = deflections[-8:] + y[:, :4].T.ravel() - self._free[:, :4].T.ravel()
        pad_mean = -y[:, 4:].ravel()
        side = self.vehicle_side
        n_s, n_p = side.n_secondary, side.n_primary
        forces = {"secondary": side.secondary.stiffness * deflections[:n_s]
                  + side.secondary.damping * (side.secondary_rate_rows @ v),
                  "primary": self._primary_zener.commit(deflections[n_s:n_s + n_p])
                  + self.primary_friction.commit(deflections[n_s:n_s + n_p]),
                  "wheel_rail": contact_force,
                  "pads": self.pad_output.commit(pad_mean) + self.pad_friction.commit(pad_mean),
                  "contact_lost": contact_lost(self.contact, approach, contact_force)}
        self._update_committed_laws()
        self._committed = {"top": y[:, :4].T.ravel(), "pad_mean": pad_mean, "friction": friction_force}
        self.committed_steps += 1
        if self.explicit:
            self._stage = 0
            self._reuse = (np.array(q), np.array(v), self._out.copy())
        else:
            self._place_contacts((self.committed_steps + 1) * self.step_s)
            self._free = self.track.predict()
        self._last = None
        return (lambda: self._state(q, v, a)), t, forces
