"""Moving contacts (issue #18): the wheels run along the rail instead of standing on it.

Wheel j is at x_j(t) = x_j0 + V t along both rails, x_j0 the model's contact positions
(`cvts_mbs.model.CoupledModel.contact_positions_m`, where its static equilibrium holds: the car body centred
over the rail) and V the scenario's speed. At each time the engines take the rail's rows under the contacts
and the contact's own residual flexibility (in series with Hertz) at x_j(t), exactly
(`cvts_mbs.modal.basis.ModalBasis.rows_at`, `residual_at`: the waveguide's harmonics, the beam's element
shape functions). The irregularity is a function of the rail position: the wheel at x_j(t) reads the profile
at s = s_0 + x_j(t) - x_00 (`cvts_mbs.solvers.time_domain.contact_inputs`), the same input as the stationary
contacts' s_0 + V t - lag_j, so that the two differ only by where the rail is loaded.

On a ring rail (``track.rail_ends = "periodic"``) the wheels circle it: the rows are taken at x_j(t) modulo the
ring's length, the path is not bounded, and a run's cost does not grow with the distance (the irregularity and the
defects stay functions of the distance travelled, s above, not of the position on the ring).

The run starts from the static equilibrium with these exact rows and residuals at x_j0 (`model`): the
model's own contact rows are the basis' spline through its stored nodes (`contact_shapes`), which differ from
the exact rows between the nodes.
"""

import dataclasses

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..model import contact_element

#: Samples whose rows the contacts evaluate at once: one `ModalBasis.rows_at` call per chunk instead of one per
#: step (its per-call overhead was ~40 % of a call for four positions on the refined rail; the rest is the sines),
#: and one dense solve of the track's contact columns (`TrackSubstructure.contact_solutions`); (64, 4, n_r) rows
#: are 2 MB for the refined rail's 1009 modes.
SAMPLES_PER_CHUNK = 64


class MovingContacts:
    """The four wheelsets' contact positions on the rail over a run, and the rail's rows and residual there.

    Parameters
    ----------
    model : CoupledModel
    duration_s : the run's simulated time, s: on a pinned rail the wheels' path must stay on the rail and out of
        its end zones (the dampers), or InputError naming ``duration_s``; on a ring any
    step_s, samples_per_step : the time step, s, and the times per step at which the engines ask for the rows
        (RK4: 2, its half-step stages): the sample grid, on which they are evaluated in chunks

    Attributes
    ----------
    start_m : (4,) x_j0, m; ``speed_m_s`` V, m/s; ``ring_m`` the ring's circumference, m, or None (pinned ends)
    model : the model with its contacts' rail rows and series compliance exact at x_j0 (the run's model: its
        static equilibrium is the start)
    """

    def __init__(self, model, duration_s, step_s, samples_per_step=1):
        self.rail = model.rail
        self.start_m = np.array(model.contact_positions_m, dtype=float)
        self.speed_m_s = float(model.scenario.speed_m_s)
        track = model.scenario.track
        self.ring_m = track.rail_length_m if track.rail_ends == "periodic" else None
        travel = self.speed_m_s * float(duration_s)
        end = track.rail_length_m - max(track.end_damper_zone_m, track.pad_spacing_m)
        if self.ring_m is None and self.start_m.max() + travel > end * (1 + 1e-12):
            raise InputError(f"duration_s: moving contacts travel {travel:.4g} m in {duration_s:g} s at "
                             f"{self.speed_m_s:.4g} m/s, but the leading wheel has {end - self.start_m.max():.4g} m "
                             f"left before the rail's end zone ({track.rail_length_m:g} m rail); shorten the run, "
                             f"lengthen the rail (track.n_pads) or close it into a ring (track.rail_ends = "
                             f"'periodic')")
        self.sample_s = float(step_s) / samples_per_step
        self._chunks = {}
        self.model = self._model_at_start(model)

    def _model_at_start(self, model):
        """A copy of ``model`` whose contact group has the exact rail rows and residual flexibility at x_j0 (the
        wheel rows and every other group as the model's; the groups copied, so that the static forces of its
        equilibrium stay its own)."""
        contacts = model.groups["contacts"]
        rows = contacts.rows.toarray()
        top, residual = self.at(0.0)
        for side in (0, 1):
            rows[side::2, model.blocks[f"rail_{side}"]] = top
        groups = {name: dataclasses.replace(group) for name, group in model.groups.items()}
        groups["contacts"] = dataclasses.replace(contacts, rows=sp.csr_matrix(rows),
                                                 element=contact_element(model.scenario, np.repeat(residual, 2)))
        moved = dataclasses.replace(model, groups=groups)
        # the model's caches that do not depend on the contacts (the pad coupling, the highest frequency)
        moved.__dict__.update({key: value for key, value in model.__dict__.items()
                               if key.startswith("_") and key != "_static_state"})
        return moved

    def positions_m(self, t):
        """(4,) x_j(t) of wheelsets 1-4 at time t (s), or (n_t, 4) at times (n_t,), m: the distance along the rail
        from its x = 0 (on a ring not wrapped; `rail_positions_m` is where on the ring)."""
        return self.start_m + self.speed_m_s * np.asarray(t, dtype=float)[..., None]

    def rail_positions_m(self, t):
        """`positions_m` on the rail: on a ring modulo its circumference, in [0, L), m."""
        x = self.positions_m(t)
        return x if self.ring_m is None else np.mod(x, self.ring_m)

    def _sample(self, t):
        """(chunk, row) of time t on the sample grid (`SAMPLES_PER_CHUNK` samples per chunk), or None off it."""
        position = t / self.sample_s
        index = round(position)
        if abs(position - index) > 1e-6:
            return None
        return divmod(index, SAMPLES_PER_CHUNK)

    def _chunk(self, number):
        """The rows (n_s, 4, n_r) and residuals (n_s, 4) at the chunk's samples (one evaluation for all: the
        positions are known in advance), and its section points' rows, filled on demand; the last two chunks kept."""
        if number not in self._chunks:
            times = (number * SAMPLES_PER_CHUNK + np.arange(SAMPLES_PER_CHUNK)) * self.sample_s
            x = self.rail_positions_m(times)
            if len(self._chunks) >= 2:          # the engines ask for the next step while the recorder has this one
                del self._chunks[min(self._chunks)]
            self._chunks[number] = {"x": x, "rows": self.rail.rows_at(x.ravel()).reshape(x.shape + (-1,)),
                                    "residual": self._residual(x.ravel()).reshape(x.shape), "sections": {}}
        return self._chunks[number]

    def _residual(self, x):
        has_residual = self.rail.metadata.get("rail_line", {}).get("residual")
        return self.rail.residual_at(x) if has_residual else np.zeros(x.size)

    def at(self, t):
        """The rail top's rows under the four contacts (4, n_r), m/sqrt(kg), and the contacts' residual
        flexibility (4,), m/N, at time t (s). On the sample grid (the steps, and the half steps of RK4's stages)
        evaluated for `SAMPLES_PER_CHUNK` samples at once (`ModalBasis.rows_at`, `residual_at`), else alone."""
        sample = self._sample(t)
        if sample is None:
            x = self.rail_positions_m(t)
            return self.rail.rows_at(x), self._residual(x)
        chunk = self._chunk(sample[0])
        return chunk["rows"][sample[1]], chunk["residual"][sample[1]]

    def derived(self, t, name, function):
        """``function`` of the rows (n_s, 4, n_r) at the samples of t's chunk (a tuple of arrays over the samples:
        an engine's work on the rows, done for the chunk at once), kept with the chunk under ``name``; returns
        its entries at t. Off the sample grid, the function of t's rows alone."""
        sample = self._sample(t)
        if sample is None:
            return tuple(part[0] for part in function(self.at(t)[0][None]))
        chunk = self._chunk(sample[0])
        if name not in chunk:
            chunk[name] = function(chunk["rows"])
        return tuple(part[sample[1]] for part in chunk[name])

    def section_rows(self, t, point):
        """The row (n_r,) of a section point of the rail under wheelset 1 at time t (the recorded section
        points), m/sqrt(kg); on the sample grid evaluated for the chunk at once. The railhead is the running
        surface, and a beam rail's section is rigid (every point's vertical row is the running surface's,
        `ModalBasis.rows_at`): those are the contact's row."""
        if point == "railhead" or self.rail.metadata["rail_line"]["kind"] == "beam":
            return self.at(t)[0][0]
        sample = self._sample(t)
        if sample is None:
            return self.rail.rows_at(self.rail_positions_m(t)[:1], point=point)[0]
        chunk = self._chunk(sample[0])
        if point not in chunk["sections"]:          # every section point at once (one evaluation of the harmonics)
            points = self.rail.metadata["rail_line"]["points"]
            chunk["sections"] = dict(zip(points, self.rail.rows_at(chunk["x"][:, 0], point=points)))
        return chunk["sections"][point][sample[1]]
