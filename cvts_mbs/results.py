"""Result types of the solvers and their files: self-describing HDF5 (units as attributes; readable from MATLAB
with ``h5read``). A result made by `cvts_mbs.Simulation` carries the resolved model description in its metadata
(``spec``, the `cvts_mbs.spec.ModelSpec` as plain data, and ``spec_hash``); its file holds both (root attributes
``metadata`` and ``spec_hash``)."""

import dataclasses
import json

import numpy as np

from .io import atomic_path


@dataclasses.dataclass
class FrequencyResult:
    """FRFs per unit irregularity and PSDs of the outputs (`cvts_mbs.solvers.frequency.solve_frequency`).

    ``frf[name]`` (n_f, k) complex response per metre of irregularity (displacement m/m, force
    N/m; accelerations (m/s^2)/m); ``psd[name]`` (n_f, k) one-sided per Hz; ``units[name]`` the PSD
    unit. ``friction_amplitude_m`` the converged equivalent-linearisation amplitudes; ``metadata`` what the
    run was (scenario, options; see the module notes).
    """

    freq_hz: np.ndarray
    frf: dict
    psd: dict
    units: dict
    irregularity_psd_m2_hz: np.ndarray
    friction_amplitude_m: dict
    wall_time_s: float
    metadata: dict = dataclasses.field(default_factory=dict)

    def rms(self, name):
        """rms of each output channel over the frequency band: sqrt(int S df)."""
        return np.sqrt(np.trapezoid(self.psd[name], self.freq_hz, axis=0))

    def dominant_frequencies_hz(self, name, count=3):
        """Frequencies of the ``count`` highest local maxima of the channel-summed PSD, descending."""
        s = self.psd[name].sum(axis=1)
        peaks = np.flatnonzero((s[1:-1] > s[:-2]) & (s[1:-1] >= s[2:])) + 1
        best = peaks[np.argsort(s[peaks])[::-1][:count]]
        return self.freq_hz[best]

    def save(self, path):
        """Write the HDF5 file (`write_frequency_results`) with the metadata."""
        write_frequency_results(path, self, self.metadata)

    def plot(self, folder, title=""):
        """PSD figures into ``folder`` (`cvts_mbs.plotting.frequency_psds`)."""
        from . import plotting

        plotting.frequency_psds(self, folder, title=title)


@dataclasses.dataclass
class TimeResult:
    """Histories of a time-domain run (SI units), one row per recorded step.

    ``time_s`` (n_t,); ``displacement``, ``velocity``, ``acceleration``: output name -> (n_t, k) (the
    rows of `cvts_mbs.model.output_rows`); ``force``: ``wheel_rail``, ``primary``, ``secondary``,
    ``pads`` -> (n_t, k), N; ``contact_lost`` (n_t, 8) bool; ``irregularity`` (n_t, 8) m; ``status``
    "completed" or the reason the run stopped; ``metadata`` dict.
    """

    time_s: np.ndarray
    displacement: dict
    velocity: dict
    acceleration: dict
    force: dict
    contact_lost: np.ndarray
    irregularity: np.ndarray
    status: str
    metadata: dict

    @property
    def steps(self):
        return self.time_s.size - 1

    def save(self, path):
        """Write the HDF5 file (`write_time_results`), also for a run that stopped early."""
        write_time_results(path, self)

    def plot(self, folder, title=""):
        """History figures into ``folder`` (`cvts_mbs.plotting.time_histories`)."""
        from . import plotting

        plotting.time_histories(self, folder, title=title)


def _write_metadata(f, metadata):
    f.attrs["metadata"] = json.dumps(metadata, default=str)
    if "spec_hash" in metadata:
        f.attrs["spec_hash"] = str(metadata["spec_hash"])


def write_frequency_results(path, result, metadata):
    """Write a `FrequencyResult` to HDF5, atomically.

    Layout: ``/freq_hz`` (the axis, a dimension scale); ``/irregularity_psd`` (m^2/Hz);
    ``/frf/<output>`` complex (n_f, k) per metre of irregularity; ``/psd/<output>`` (n_f, k),
    one-sided per Hz, its unit in the ``unit`` attribute; root attributes: ``metadata`` (JSON: the
    scenario and options; see the module notes), ``spec_hash`` (where known) and ``friction_amplitude_m`` (JSON).
    """
    import h5py

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = "cvts-mbs frequency results 1"
            _write_metadata(f, metadata)
            f.attrs["friction_amplitude_m"] = json.dumps(result.friction_amplitude_m)
            axis = f.create_dataset("freq_hz", data=result.freq_hz)
            axis.attrs["unit"] = "Hz"
            axis.make_scale("frequency")
            f.create_dataset("irregularity_psd", data=result.irregularity_psd_m2_hz).attrs["unit"] = "m^2/Hz"
            for group, values, units in (("frf", result.frf, _frf_units(result.units)), ("psd", result.psd, result.units)):
                g = f.create_group(group)
                for name, data in values.items():
                    dataset = g.create_dataset(name, data=np.asarray(data), compression="gzip")
                    dataset.attrs["unit"] = units[name]
                    dataset.dims[0].attach_scale(axis)


def _frf_units(psd_units):
    """FRF units per metre of irregularity from the PSD units ('N^2/Hz' -> 'N/m')."""
    return {name: ("N/m" if unit.startswith("N") else "(m/s^2)/m") for name, unit in psd_units.items()}


#: Units of the kinematic groups of a time-domain results file.
TIME_KINEMATIC_UNITS = {"displacement": "m", "velocity": "m/s", "acceleration": "m/s^2"}
#: Column order of the per-wheel arrays (contact k = 2 j + side).
WHEEL_COLUMNS = ", ".join(f"wheelset {j + 1} {side}" for j in range(4) for side in ("right", "left"))


def _time_dataset(group, name, data, unit, axis):
    """A (n_t, k) dataset against the time axis, with its unit (and column order if per wheel)."""
    dataset = group.create_dataset(name, data=np.asarray(data), compression="gzip", shuffle=True)
    dataset.attrs["unit"] = unit
    if dataset.ndim == 2 and dataset.shape[1] == 8:
        dataset.attrs["columns"] = WHEEL_COLUMNS
    dataset.dims[0].attach_scale(axis)
    return dataset


def write_time_results(path, result):
    """Write a `TimeResult` to HDF5, atomically (also a run that stopped early: its ``status`` says why).

    Layout (plain float64 / uint8 datasets, readable with MATLAB's ``h5read``, which shows them
    transposed, (k, n_t)): ``/time_s`` (n_t,) s, the axis (a dimension scale); ``/displacement/<output>``
    (m), ``/velocity/<output>`` (m/s), ``/acceleration/<output>`` (m/s^2), each (n_t, k), the outputs of
    `cvts_mbs.model.output_rows`; ``/force/<group>`` (n_t, k) N (``wheel_rail``, ``primary``,
    ``secondary``, ``pads``); ``/contact_lost`` (n_t, 8) uint8 (1 = no contact); ``/irregularity``
    (n_t, 8) m, the input at the contacts. Per-wheel arrays carry their column order in ``columns``.
    Root attributes: ``format``, ``status``, ``metadata`` (JSON) and ``spec_hash`` (where known).
    """
    import h5py

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = "cvts-mbs time results 1"
            f.attrs["status"] = str(result.status)
            _write_metadata(f, result.metadata)
            axis = f.create_dataset("time_s", data=np.asarray(result.time_s, dtype=float))
            axis.attrs["unit"] = "s"
            axis.make_scale("time")
            for kind, unit in TIME_KINEMATIC_UNITS.items():
                group = f.create_group(kind, track_order=True)
                for name, values in getattr(result, kind).items():
                    _time_dataset(group, name, values, unit, axis)
            group = f.create_group("force", track_order=True)
            for name, values in result.force.items():
                _time_dataset(group, name, values, "N", axis)
            _time_dataset(f, "contact_lost", np.asarray(result.contact_lost, dtype=np.uint8), "1 = contact lost", axis)
            _time_dataset(f, "irregularity", result.irregularity, "m", axis)


def read_time_results(path):
    """Read a file of `write_time_results` back into a `TimeResult`."""
    import h5py

    with h5py.File(path, "r") as f:
        groups = {kind: {name: f[kind][name][()] for name in f[kind]}
                  for kind in (*TIME_KINEMATIC_UNITS, "force")}
        return TimeResult(time_s=f["time_s"][()], **groups, contact_lost=f["contact_lost"][()].astype(bool),
                          irregularity=f["irregularity"][()], status=str(f.attrs["status"]),
                          metadata=json.loads(f.attrs["metadata"]))
