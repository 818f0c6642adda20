"""Parameter studies and Monte Carlo on Dask: ``cvts-mbs sweep`` and `Sweep`.

A sweep file (``models/sweeps/<name>.toml``, `SweepFile`) names a base ``scenario``, fixed ``[overrides]`` and
``[axes]``: lists of values of any scenario key by its dotted name (``running.speed_km_h = [200.0, 300.0]``;
``seed`` is ``simulation.seed``; ``{range = [0, 32]}`` the whole numbers 0 to 31). The axes combine as a
product, except the groups named in ``zip`` (lists of axis names), whose values go together. ``[analysis]``
says what each case runs (``analyses``: ``frequency``, ``simulate`` over ``duration_s``) and which `QUANTITIES`
the dataset keeps. Every case is validated (`cvts_mbs.spec.load_spec`) before any work.

    from dask.distributed import Client
    from cvts_mbs.sweep import Sweep

    sweep = Sweep("smoke", "out/smoke")
    summary = sweep.run(Client("tcp://scheduler:8786"))     # or sweep.run(): a LocalCluster of `workers`

The cases run on Dask workers (`run_case`); without a client on a `LocalCluster` of processes with one thread
and one BLAS thread each. The modal bases are built in the client, once per distinct basis among the cases,
into the cache every worker reads (`cvts_mbs.modal.cache`; workers elsewhere need it and the output folder
on a shared file system). A worker that dies is replaced and its case run again by the scheduler (up to
``distributed.scheduler.allowed-failures`` times, then the case is recorded as failed); a case that fails is
recorded with its message and the others go on.

The output folder:

- ``cases/<key>.json``: the record of each finished case (`run_case`), keyed by `case_key` (the case's spec
  hash and analysis). A rerun skips the cases recorded completed or stopped and runs the others;
- ``cases/<key>.frequency.h5``, ``cases/<key>.time.h5``: the full results (``analysis.full_results``);
- ``sweep.nc`` (`DATASET_FILE`, netCDF4/HDF5 via h5netcdf, readable by xarray, h5py and MATLAB's ``ncread``):
  one dimension per product axis and per zip group (named by its first key; the others coordinates along it),
  the axis values as coordinates; per case the kept quantities (``units`` attribute), ``wall_time_s``,
  ``status`` (completed, stopped: the time run ended early, failed, pending: not run), ``message`` and
  ``spec_hash``; root attributes ``sweep`` (the validated sweep file, JSON), the counts. With a ``seed`` axis,
  the group ``seed_statistics``: each quantity over the seeds (dimension ``statistic``: mean, p5, p50, p95;
  the finished cases). Written at the end of a run, also an interrupted one (atomically: always valid);
- ``summary.png`` (`FIGURE_FILE`): each quantity against the first axis, the seed spread as a 5-95 % band.
"""

import dataclasses
import itertools
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, Strict, model_validator

from .errors import InputError
from .spec import ModelFile, Positive, Table, content_hash, load_spec, read_model_file, rule_error

#: What a case can run: the frequency solve (`Simulation.frequency`) and a time-domain run (`Simulation.simulate`).
ANALYSES = ("frequency", "simulate")
#: The scenario key of the ``seed`` axis.
SEED_KEY = "simulation.seed"
#: Band of the P2 resonance (the unsprung mass bouncing on the track stiffness), Hz.
P2_BAND_HZ = (20.0, 200.0)
#: Low-pass cut-off of the P2 force (P2 below, P1 above; as `validation/impacts.py`), Hz.
P2_LOWPASS_HZ = 200.0
#: Files in the output folder.
DATASET_FILE, FIGURE_FILE, CASES_FOLDER = "sweep.nc", "summary.png", "cases"
#: Statuses of a finished case (a rerun skips these).
FINISHED = ("completed", "stopped")
#: Environment of a local cluster's workers: one BLAS thread (the solvers' problems are small).
WORKER_ENV = {name: "1" for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}

#: Frequency-solver outputs (`cvts_mbs.simulation.OUTPUTS`) and the unit suffixes of their rms values.
_OUTPUT_UNITS = {"wheel_rail_force": ("N", "N"), "bogie_acc": ("m_s2", "m/s^2"),
                 "wheelset_acc": ("m_s2", "m/s^2"), "rail_acc": ("m_s2", "m/s^2")}


@dataclasses.dataclass(frozen=True)
class Quantity:
    """A per-case summary quantity: the analysis that gives it, its unit and meaning."""

    analysis: str
    unit: str
    description: str


#: The summary quantities a sweep can keep (``analysis.quantities``; default all of the chosen analyses).
QUANTITIES = {
    **{f"rms_{name}_{suffix}": Quantity("frequency", unit, f"rms of {name} under the irregularity spectrum "
                                                            "(pseudo-excitation), largest channel")
       for name, (suffix, unit) in _OUTPUT_UNITS.items()},
    **{f"dominant_{name}_hz": Quantity("frequency", "Hz", f"frequency of the highest peak of the {name} PSD "
                                                           "(channels summed)") for name in _OUTPUT_UNITS},
    "p2_frequency_hz": Quantity("frequency", "Hz", "frequency of the largest wheel-rail force PSD value in the P2 "
                                                   f"band {P2_BAND_HZ[0]:g}-{P2_BAND_HZ[1]:g} Hz"),
    "frequency_wall_s": Quantity("frequency", "s", "wall time of the frequency solve"),
    "max_wheel_rail_force_N": Quantity("simulate", "N", "largest wheel-rail force of the run, any wheel"),
    "min_wheel_rail_force_N": Quantity("simulate", "N", "smallest wheel-rail force of the run, any wheel"),
    "peak_dynamic_factor": Quantity("simulate", "1", "largest wheel-rail force over the static wheel load"),
    "p2_force_N": Quantity("simulate", "N", f"largest wheel-rail force low-passed at {P2_LOWPASS_HZ:g} Hz "
                                            "(zero-phase 4th-order Butterworth), any wheel"),
    "time_rms_wheel_rail_force_N": Quantity("simulate", "N", "rms of the wheel-rail force about its mean over "
                                                             "the record, largest wheel"),
    "contact_loss_fraction": Quantity("simulate", "1", "fraction of recorded steps and wheels without contact"),
    "time_wall_s": Quantity("simulate", "s", "wall time of the time-domain run"),
}


# --- the sweep file ---------------------------------------------------------------------------------------------

def _flatten(table, prefix="", leaf=lambda value: not isinstance(value, dict)):
    """``{"running": {"speed_km_h": v}}`` (TOML's reading of a dotted key) as ``{"running.speed_km_h": v}``."""
    if not isinstance(table, dict):
        return table
    flat = {}
    for key, value in table.items():
        if leaf(value):
            flat[f"{prefix}{key}"] = value
        else:
            flat.update(_flatten(value, f"{prefix}{key}.", leaf))
    return flat


def _axis_values(value):
    """A list of distinct values, or ``{range = [start, stop(, step)]}``: the whole numbers of Python's range."""
    if isinstance(value, dict):
        bounds = value.get("range")
        if set(value) != {"range"} or not isinstance(bounds, list) or len(bounds) not in (2, 3) or any(
                isinstance(b, bool) or not isinstance(b, int) for b in bounds) or (len(bounds) == 3 and bounds[2] == 0):
            raise rule_error("axis_range", f"must be a list of values or {{range = [start, stop]}} or {{range = [start, "
                                      f"stop, step]}} of whole numbers (step not 0), got {value!r}")
        value = list(range(*bounds))
    if isinstance(value, list) and len({json.dumps(v, sort_keys=True) for v in value}) != len(value):
        raise rule_error("distinct", f"values must be distinct, got {value!r}")
    return value


def _is_axis(value):
    """An axis leaf of ``[axes]``: a list of values or a range table (another table is a level of a dotted key)."""
    return not isinstance(value, dict) or "range" in value


def _flatten_axes(table):
    return _flatten(table, leaf=_is_axis)


AxisValues = Annotated[tuple[Any, ...], Field(min_length=1), BeforeValidator(_axis_values)]


class AnalysisTable(Table):
    """What each case runs and the quantities kept (default: all of those analyses, `QUANTITIES`)."""

    analyses: tuple[Literal[ANALYSES], ...] = Field(default=ANALYSES, min_length=1)
    duration_s: Positive | None = None
    friction: Annotated[bool, Strict()] = True
    quantities: tuple[Literal[tuple(QUANTITIES)], ...] | None = None
    full_results: Annotated[bool, Strict()] = False

    @model_validator(mode="after")
    def _quantities_of_the_analyses(self):
        for name in self.quantities or ():
            if QUANTITIES[name].analysis not in self.analyses:
                raise rule_error("field", f"quantities: {name} needs the analysis {QUANTITIES[name].analysis!r} "
                                     f"(analyses = {list(self.analyses)})")
        return self

    @property
    def kept(self):
        """The quantities the dataset keeps."""
        return self.quantities or tuple(n for n, q in QUANTITIES.items() if q.analysis in self.analyses)


class SweepFile(ModelFile):
    """``models/sweeps``: a base scenario, fixed overrides, the axes and the analysis of each case."""

    name: str
    description: str | None = None
    scenario: str
    zip: tuple[tuple[str, ...], ...] = ()
    overrides: Annotated[dict[str, Any], BeforeValidator(_flatten)] = {}
    axes: Annotated[dict[str, AxisValues], BeforeValidator(_flatten_axes), Field(min_length=1)]
    analysis: AnalysisTable = AnalysisTable()

    @model_validator(mode="after")
    def _groups(self):
        grouped = set()
        for index, group in enumerate(self.zip):
            if len(group) < 2:
                raise rule_error("field", f"zip[{index}]: a zip group needs at least 2 axes, got {list(group)}")
            for key in group:
                if key not in self.axes:
                    raise rule_error("field", f"zip[{index}]: {key!r} is not an axis (axes: {', '.join(self.axes)})")
                if key in grouped:
                    raise rule_error("field", f"zip[{index}]: {key!r} is in two zip groups")
                grouped.add(key)
            lengths = {key: len(self.axes[key]) for key in group}
            if len(set(lengths.values())) > 1:
                raise rule_error("field", f"zip[{index}]: zipped axes must have equal lengths, got "
                                     + ", ".join(f"{key} {n}" for key, n in lengths.items()))
        for key in self.axes:
            if _scenario_key(key) in map(_scenario_key, self.overrides):
                raise rule_error("field", f"axes.{key}: also set in [overrides]")
        return self

    @property
    def dimensions(self):
        """The dataset's dimensions: tuples of axis names (one, or a zip group), in the file's order."""
        groups = {group[0]: group for group in self.zip}
        zipped = {key for group in self.zip for key in group}
        return [groups.get(key, (key,)) for key in self.axes if key in groups or key not in zipped]


def _scenario_key(key):
    """The `load_spec` override of an axis or override key (``seed``: `SEED_KEY`)."""
    return SEED_KEY if key == "seed" else key


def read_sweep(reference):
    """A sweep file (`SweepFile`) by name in ``models/sweeps``, path, or its table; raises `InputError`."""
    return read_model_file(SweepFile, reference, "sweeps")


# --- the cases --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Case:
    """One case: its axis values, its position in the dataset, its validated spec and key."""

    coordinates: dict
    index: tuple
    spec: Any
    key: str


def case_key(spec, analysis):
    """SHA-256 (hex) of what a case computes: its spec's content and the analysis (not the kept quantities)."""
    return content_hash({"spec": spec.hash, "analysis": analysis.model_dump(
        mode="json", include={"analyses", "duration_s", "friction"})})


def sweep_cases(sweep):
    """Every case of a `SweepFile`, validated (`load_spec`): the overrides, each axis value alone, then each
    combination; raises `InputError` naming the file and the key."""
    source = f"{Path(sweep.source_file).name}: " if sweep.source_file else ""

    def spec_of(base, values, where):
        try:
            return load_spec(base, **{_scenario_key(key): value for key, value in values.items()})
        except InputError as exc:
            raise InputError(f"{source}{where}{exc}") from None

    scenario = Path(sweep.scenario)
    if sweep.source_file and scenario.suffix and not scenario.is_absolute():   # a path beside the sweep file
        beside = Path(sweep.source_file).parent / scenario
        scenario = beside if beside.is_file() else scenario
    base = spec_of(str(scenario) if scenario.suffix else sweep.scenario, {}, "scenario: ")
    base = spec_of(base, sweep.overrides, "overrides.")
    analysis = sweep.analysis
    if "simulate" in analysis.analyses:
        if analysis.duration_s is None and base.simulation.duration_s is None:
            raise InputError(f"{source}analysis.duration_s: required with analyses = simulate (the scenario has no "
                             "[simulation] duration_s)")
        base = spec_of(base, {"simulation.duration_s": analysis.duration_s}, "analysis.")
    for key, values in sweep.axes.items():
        for value in values:
            spec_of(base, {key: value}, "axes.")
    dimensions = sweep.dimensions
    cases = []
    for index in itertools.product(*(range(len(sweep.axes[group[0]])) for group in dimensions)):
        values = {key: sweep.axes[key][i] for group, i in zip(dimensions, index) for key in group}
        label = ", ".join(f"{key} = {value!r}" for key, value in values.items())
        spec = spec_of(base, values, f"case {label}: ")
        cases.append(Case(values, index, spec, case_key(spec, analysis)))
    return cases


def basis_groups(cases):
    """The cases by the inputs of their modal bases (`cvts_mbs.model.build_model`: options, rail, the track but
    its pad element, the wheelset and the vehicle's geometry): {group hash: [cases]}. Cases of one group share
    their bases (were a basis to depend on more, a worker would build it: slower, not wrong, the cache is keyed
    by the basis's own inputs)."""
    groups = {}
    for case in cases:
        data = case.spec.to_dict()
        track = {key: value for key, value in data["track"].items() if key != "pad_element"}
        inputs = {"options": data["options"], "rail": data["rail"], "track": track,
                  "wheelset": data["vehicle"]["wheelset"], "geometry": data["vehicle"]["geometry"]}
        groups.setdefault(content_hash(inputs), []).append(case)
    return groups


# --- one case on a worker ---------------------------------------------------------------------------------------

def frequency_quantities(result):
    """The frequency-solver quantities of `QUANTITIES` from a `FrequencyResult`."""
    values = {}
    for name, (suffix, _) in _OUTPUT_UNITS.items():
        values[f"rms_{name}_{suffix}"] = float(np.max(result.rms(name)))
        peaks = result.dominant_frequencies_hz(name, count=1)
        values[f"dominant_{name}_hz"] = float(peaks[0]) if peaks.size else float("nan")
    in_band = (result.freq_hz >= P2_BAND_HZ[0]) & (result.freq_hz <= P2_BAND_HZ[1])
    force = result.psd["wheel_rail_force"].sum(axis=1)
    values["p2_frequency_hz"] = float(result.freq_hz[in_band][np.argmax(force[in_band])]) if in_band.any() else float("nan")
    return values


def time_quantities(result):
    """The time-domain quantities of `QUANTITIES` from a `TimeResult`."""
    from scipy import signal

    from .simulation import time_summary

    summary = time_summary(result)
    force = result.force["wheel_rail"]
    sample_s = float(np.median(np.diff(result.time_s)))
    sos = signal.butter(4, P2_LOWPASS_HZ, fs=1.0 / sample_s, output="sos")
    short = force.shape[0] <= 3 * (2 * len(sos) + 1)     # sosfiltfilt's padding needs a longer record
    return {"max_wheel_rail_force_N": summary["max_wheel_rail_force_N"],
            "min_wheel_rail_force_N": summary["min_wheel_rail_force_N"],
            "peak_dynamic_factor": summary["peak_dynamic_factor"],
            "p2_force_N": float("nan") if short else float(np.max(signal.sosfiltfilt(sos, force, axis=0))),
            "time_rms_wheel_rail_force_N": float(np.max(np.std(force, axis=0))),
            "contact_loss_fraction": summary["contact_loss_fraction"]}


def run_case(case, analysis, cache_dir, results_dir=None):
    """Run one case (on a worker): its analyses, its quantities (all of `QUANTITIES` its analyses give), timing.

    ``results_dir``: folder for the full results (``<key>.frequency.h5``, ``<key>.time.h5``), or None. Returns
    the record: ``key``, ``spec_hash``, ``coordinates``, ``status`` (completed, stopped: the run ended early,
    failed), ``message`` (why not completed), ``values`` ({quantity: float}), ``wall_time_s``, ``worker``.
    A failure of the case is its record; whatever was computed before it is kept.
    """
    from .simulation import Simulation

    started = time.perf_counter()
    values, status, message = {}, "completed", ""
    try:
        sim = Simulation(case.spec, cache_dir=cache_dir, progress=False)
        if "frequency" in analysis.analyses:
            result = sim.frequency(friction=analysis.friction)
            values.update(frequency_quantities(result), frequency_wall_s=result.metadata["wall_time_s"])
            if results_dir is not None:
                result.save(Path(results_dir) / f"{case.key}.frequency.h5")
        if "simulate" in analysis.analyses:
            run_started = time.perf_counter()
            result = sim.simulate(friction=analysis.friction, progress=False)
            values.update(time_quantities(result), time_wall_s=time.perf_counter() - run_started)
            if result.status != "completed":
                status, message = "stopped", result.status
            if results_dir is not None:
                result.save(Path(results_dir) / f"{case.key}.time.h5")
    except Exception as exc:    # noqa: BLE001 (any failure of one case is recorded; the sweep goes on)
        status, message = "failed", failure_message(exc)
    return case_record(case, status, message, values, time.perf_counter() - started)


def case_record(case, status, message="", values=None, wall_time_s=float("nan")):
    """The record of a finished case (`run_case`); ``worker``: the host and process that made it."""
    return {"key": case.key, "spec_hash": case.spec.hash, "coordinates": case.coordinates, "status": status,
            "message": message, "values": values or {}, "wall_time_s": wall_time_s,
            "worker": f"{platform.node()}:{os.getpid()}"}


def failure_message(exc, stage=""):
    """One line: ``[stage: ]ExceptionType: message``."""
    return f"{stage}{type(exc).__name__}: {exc}".splitlines()[0]


# --- the sweep --------------------------------------------------------------------------------------------------

class Sweep:
    """A sweep file's cases and their results in ``out_dir`` (see the module notes).

    Parameters
    ----------
    sweep : sweep file name (``models/sweeps``), path, or its table (dict)
    out_dir : output folder (created; a rerun into it skips the finished cases)
    cache_dir : modal-basis cache folder, read by every worker (default `cvts_mbs.modal.cache.default_cache_dir`)
    progress : the basis line and a progress bar over the cases, on stderr
    """

    def __init__(self, sweep, out_dir, cache_dir=None, progress=True):
        from .modal.cache import default_cache_dir

        self.file = read_sweep(sweep)
        self.cases = sweep_cases(self.file)
        self.out_dir = Path(out_dir)
        self.cache_dir = Path(cache_dir or default_cache_dir()).absolute()
        self.progress = progress

    @property
    def dataset_path(self):
        return self.out_dir / DATASET_FILE

    def finished_records(self):
        """{key: record} of this sweep's cases recorded finished in ``out_dir`` (the ones a run skips)."""
        keys = {case.key for case in self.cases}
        records = {}
        for path in (self.out_dir / CASES_FOLDER).glob("*.json"):
            try:
                record = json.loads(path.read_text())
            except (OSError, ValueError):
                continue    # a record being written or broken: the case runs again
            if record.get("key") in keys and record.get("status") in FINISHED:
                records[record["key"]] = record
        return records

    def build_bases(self, cases):
        """Build (or load) the modal bases of each distinct basis among ``cases`` here, once, into the cache the
        workers read. Returns ({case key: failure record} of the cases whose bases failed, count, wall s)."""
        from .model import Scenario, build_model

        started = time.perf_counter()
        groups = basis_groups(cases)
        if self.progress and groups:
            print(f"modal bases: {len(groups)} distinct among {len(cases)} cases (computed or from the cache) ...",
                  file=sys.stderr, flush=True)
        failed = {}
        for members in groups.values():
            try:
                build_model(Scenario.from_spec(members[0].spec), cache_dir=self.cache_dir)
            except Exception as exc:    # noqa: BLE001 (the group's cases are recorded failed; the others go on)
                message = failure_message(exc, "modal bases: ")
                failed.update({case.key: case_record(case, "failed", message) for case in members})
        elapsed = time.perf_counter() - started
        if self.progress and groups:
            print(f"  done in {elapsed:.1f} s", file=sys.stderr, flush=True)
        return failed, len(groups), elapsed

    def run(self, client=None, workers=None):
        """Run the cases not finished yet on ``client`` (a `distributed.Client`), or on a `LocalCluster` of
        ``workers`` processes (default: the CPU count), and write the dataset and figure.

        Returns the summary: ``cases_total``, ``cases_done`` (completed or stopped, this run or before),
        ``cases_failed``, ``cases_skipped`` (finished before), ``dataset``, ``figure``, ``scheduler``, ``workers``,
        ``bases_built``, ``bases_wall_s``, ``wall_time_s``, ``interrupted`` (Ctrl-C: the cases left are cancelled,
        the dataset holds what finished).
        """
        from .io import check_outputs

        check_outputs(folders=[("out_dir", self.out_dir, (DATASET_FILE, FIGURE_FILE)),
                               ("out_dir", self.out_dir / CASES_FOLDER)])
        if client is None:   # processes, one thread and one BLAS thread each
            from distributed import Client, LocalCluster

            with LocalCluster(n_workers=workers or os.cpu_count(), threads_per_worker=1, processes=True,
                              dashboard_address=None, env=WORKER_ENV) as cluster, Client(cluster) as local:
                return self.run(local)
        started = time.perf_counter()
        (self.out_dir / CASES_FOLDER).mkdir(parents=True, exist_ok=True)
        records = self.finished_records()
        skipped = len(records)
        pending = [case for case in self.cases if case.key not in records]
        summary = {"scheduler": client.scheduler.address, "workers": len(client.scheduler_info()["workers"]),
                   "bases_built": 0, "bases_wall_s": 0.0, "interrupted": False}
        try:
            failed, summary["bases_built"], summary["bases_wall_s"] = self.build_bases(pending)
            for record in failed.values():
                self._keep(records, record)
            self._fan_out(client, [case for case in pending if case.key not in failed], records)
        except KeyboardInterrupt:
            summary["interrupted"] = True
        summary.update(self.write(records), cases_skipped=skipped, wall_time_s=time.perf_counter() - started)
        return summary

    def _fan_out(self, client, cases, records):
        """Submit ``cases`` and record each as it finishes (a progress bar over all cases)."""
        from distributed import as_completed
        from tqdm import tqdm

        results_dir = (self.out_dir / CASES_FOLDER).absolute() if self.file.analysis.full_results else None
        by_key = {case.key: case for case in cases}
        futures = [client.submit(run_case, case, self.file.analysis, str(self.cache_dir), results_dir,
                                 key=f"cvts-mbs-case-{case.key}") for case in by_key.values()]
        bar = tqdm(total=len(self.cases), initial=len(self.cases) - len(by_key), desc="cases", unit="case",
                   file=sys.stderr, disable=not self.progress)
        try:
            for future in as_completed(futures):
                case = by_key[future.key.removeprefix("cvts-mbs-case-")]
                try:
                    record = future.result()
                except Exception as exc:    # noqa: BLE001 (e.g. KilledWorker: its worker died too often)
                    record = case_record(case, "failed", failure_message(exc))
                self._keep(records, record)
                bar.update()
        finally:
            bar.close()
            client.cancel([future for future in futures if not future.done()])

    def _keep(self, records, record):
        """Record a finished case: in ``records`` and as ``cases/<key>.json`` (the resume store)."""
        from .io import write_json

        records[record["key"]] = record
        write_json(self.out_dir / CASES_FOLDER / f"{record['key']}.json", record)

    def write(self, records):
        """Write the dataset (`dataset`) and the figure of ``records`` ({key: record}); returns their paths and
        the counts."""
        from .io import atomic_path

        data, statistics = self.dataset(records)
        with atomic_path(self.dataset_path) as tmp:
            data.to_netcdf(tmp, engine="h5netcdf")
            if statistics is not None:
                statistics.to_netcdf(tmp, mode="a", group="seed_statistics", engine="h5netcdf")
        summary_figure(data, statistics, self.out_dir / FIGURE_FILE, title=self.file.name)
        return {key: data.attrs[key] for key in ("cases_total", "cases_done", "cases_failed")} | {
            "dataset": str(self.dataset_path), "figure": str(self.out_dir / FIGURE_FILE)}

    def dataset(self, records):
        """The sweep's `xarray.Dataset` of ``records`` (module notes) and its seed statistics (None without a
        ``seed`` axis)."""
        import xarray as xr

        sweep = self.file
        dimensions = sweep.dimensions
        names = [group[0] for group in dimensions]
        shape = tuple(len(sweep.axes[name]) for name in names)
        coords = {key: (group[0], list(sweep.axes[key])) for group in dimensions for key in group}
        kept = sweep.analysis.kept
        numeric = (*kept, "wall_time_s")
        columns = {name: np.full(shape, np.nan) for name in numeric}
        text = {name: np.full(shape, default, dtype=object) for name, default in
                (("status", "pending"), ("message", ""), ("spec_hash", ""))}
        for case in self.cases:
            text["spec_hash"][case.index] = case.spec.hash
            record = records.get(case.key)
            if record is None:
                continue
            text["status"][case.index], text["message"][case.index] = record["status"], record["message"]
            columns["wall_time_s"][case.index] = record["wall_time_s"]
            for name in kept:
                columns[name][case.index] = record["values"].get(name, np.nan)
        variables = {name: (names, values, {"units": QUANTITIES[name].unit, "long_name": QUANTITIES[name].description})
                     for name, values in columns.items() if name in QUANTITIES}
        variables["wall_time_s"] = (names, columns["wall_time_s"], {"units": "s", "long_name": "wall time of the case"})
        variables |= {name: (names, values.astype(str)) for name, values in text.items()}
        status = text["status"]
        attrs = {"sweep": json.dumps(sweep.model_dump(mode="json", exclude_none=True)), "scenario": sweep.scenario,
                 "cases_total": int(status.size), "cases_done": int(np.isin(status, FINISHED).sum()),
                 "cases_failed": int((status == "failed").sum())}
        data = xr.Dataset(variables, coords=coords, attrs=attrs)
        seed = next((group[0] for group in dimensions if group == ("seed",) or group == (SEED_KEY,)), None)
        if seed is None:
            return data, None
        finished = data[list(numeric)].where(data["status"].isin(FINISHED))
        statistics = xr.concat([finished.mean(seed, skipna=True, keep_attrs=True),
                                *(finished.quantile(q, dim=seed, skipna=True, keep_attrs=True).drop_vars("quantile")
                                  for q in (0.05, 0.5, 0.95))], dim="statistic")
        statistics = statistics.assign_coords(statistic=["mean", "p5", "p50", "p95"])
        statistics.attrs = {"seed_axis": seed, "cases": "the finished cases (completed or stopped) of each seed row"}
        return data, statistics


def summary_figure(data, statistics, path, title=""):
    """Each quantity against the first dimension: one line per combination of the other dimensions (the seed
    mean, its 5-95 % spread as a band, with a seed axis)."""
    from .plotting import pyplot, save_figure

    plt = pyplot()
    first = next(iter(data.sizes))
    names = [name for name in data.data_vars if "units" in data[name].attrs]
    columns = min(3, len(names))
    rows = -(-len(names) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 2.8 * rows), squeeze=False)
    x = data[first].values
    positions = x if np.issubdtype(x.dtype, np.number) else np.arange(x.size)
    band = statistics is not None and first in statistics.dims
    source = statistics if band else data
    others = [dim for dim in source[names[0]].dims if dim not in (first, "statistic")]
    for ax, name in zip(axes.flat, names):
        for combo in itertools.product(*(range(source.sizes[dim]) for dim in others)):
            chosen = source[name].isel(dict(zip(others, combo)))
            label = ", ".join(f"{dim} = {source[dim].values[i]}" for dim, i in zip(others, combo))
            if not band:
                ax.plot(positions, chosen.values, marker="o", label=label or None)
                continue
            line, = ax.plot(positions, chosen.sel(statistic="mean").values, marker="o", label=label or None)
            ax.fill_between(positions, chosen.sel(statistic="p5").values, chosen.sel(statistic="p95").values,
                            color=line.get_color(), alpha=0.25, lw=0)
        ax.set_title(name, fontsize=8)
        ax.set_ylabel(data[name].attrs["units"], fontsize=8)
        ax.set_xlabel(first, fontsize=8)
        if positions is not x:
            ax.set_xticks(positions, [str(v) for v in x])
        ax.tick_params(labelsize=7)
        if others and ax is axes.flat[0]:
            ax.legend(fontsize=6)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    spread = f" (seed mean, 5-95 % band over {statistics.attrs['seed_axis']})" if band else ""
    fig.suptitle(f"{title}{spread}", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    save_figure(fig, path)


# --- command line -----------------------------------------------------------------------------------------------

def register(subparsers):
    parser = subparsers.add_parser("sweep", help="parameter study / Monte Carlo of a sweep file on Dask",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("sweep", help="sweep file (models/sweeps/<name>.toml or a path)")
    parser.add_argument("--out", required=True, type=Path, help="output folder (a rerun skips the finished cases)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="address of a running Dask scheduler (default: a "
                                                                "local cluster)")
    parser.add_argument("--workers", type=int, metavar="N", help="workers of the local cluster (default: CPU count)")
    parser.add_argument("--cache-dir", type=Path, help="modal basis cache directory (shared by the workers)")
    parser.add_argument("--json", dest="json_path", type=Path, help="JSON summary")
    parser.set_defaults(func=run_command)


def run_command(args):
    from .io import check_outputs, write_json

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: must be a whole number >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise InputError("--workers: only for the local cluster (the scheduler at --scheduler has its own workers)")
    check_outputs(files=[("--json", args.json_path)], folders=[("--out", args.out, (DATASET_FILE, FIGURE_FILE))])
    sweep = Sweep(args.sweep, args.out, cache_dir=args.cache_dir, progress=not args.quiet)
    if args.scheduler:
        from distributed import Client

        with Client(args.scheduler) as client:
            summary = sweep.run(client)
    else:
        summary = sweep.run(workers=args.workers)
    if args.json_path is not None:
        write_json(args.json_path, {"sweep": sweep.file.name} | summary)
    if summary["interrupted"]:
        print(f"cvts-mbs: interrupted: {summary['cases_done']} of {summary['cases_total']} cases done, in "
              f"{summary['dataset']}", file=sys.stderr)
        raise SystemExit(130)
    if not args.quiet:
        print(f"{summary['cases_done']} of {summary['cases_total']} cases done ({summary['cases_skipped']} before), "
              f"{summary['cases_failed']} failed: {summary['dataset']}")
