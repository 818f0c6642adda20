"""One entry point for the pipeline: description -> modal bases -> coupled model -> solvers -> results.

    from cvts_mbs import Simulation

    sim = Simulation("refined_300kmh", rail_model="beam")        # `cvts_mbs.spec.load_spec` and its overrides
    psd = sim.frequency()                                         # FrequencyResult
    run = sim.simulate(duration_s=0.1, seed=3)                    # TimeResult
    run.save("run.h5"); run.plot("figures/")

The modal bases are cached on disk by their content (`cvts_mbs.modal.cache`); the coupled model is built once
per `Simulation` and in its static equilibrium. Every result carries the resolved description (``spec``) and
its hash (``spec_hash``) in its metadata, and so does its file.
"""

import contextlib
import sys
import time
from pathlib import Path

import numpy as np

from . import checks
from .elements.grunwald import SCHEMES
from .errors import InputError
from .model import Scenario, build_model, static_equilibrium
from .solvers.time_domain import DEFAULT_FD_SCHEME, DEFAULT_INTEGRATOR, NEWTON_TOLERANCES
from .spec import ENGINES, INTEGRATORS, load_spec

#: Outputs of the frequency summary.
OUTPUTS = ("wheel_rail_force", "bogie_acc", "wheelset_acc", "rail_acc")
#: Choices of the ``integrator`` and ``fd_scheme`` options (defaults: `DEFAULT_INTEGRATOR`, `DEFAULT_FD_SCHEME`).
INTEGRATOR_CHOICES = INTEGRATORS
FD_SCHEME_CHOICES = tuple(SCHEMES)
#: Seed when neither the caller nor the scenario gives one (the step: the model's `default_step_s`).
DEFAULT_SEED = 1
#: Samples per shortest wavelength of the random profile (spline error <= 2e-3, `cvts_mbs.excitation.samples`).
SAMPLES_PER_WAVELENGTH = 10


class Simulation:
    """A scenario and everything computed from it.

    Parameters
    ----------
    spec : scenario name (``models/scenarios``), path, `ModelSpec` or its dict (`ModelSpec.to_dict`)
    cache_dir : modal-basis cache folder (default `cvts_mbs.modal.cache.default_cache_dir`)
    progress : a line on stderr per long stage (bases, frequency solve) and the time domain's progress bar
    **overrides : scenario keys by dotted name (`cvts_mbs.spec.load_spec`)
    """

    def __init__(self, spec, cache_dir=None, progress=True, **overrides):
        self.spec = load_spec(spec, **overrides)
        self.scenario = Scenario.from_spec(self.spec)
        self.cache_dir = cache_dir
        self.progress = progress
        self._model = None
        self._static = None

    @contextlib.contextmanager
    def stage(self, label):
        """``label ...`` on stderr, then the stage's wall time (with `progress`)."""
        started = time.perf_counter()
        if self.progress:
            print(f"{label} ...", file=sys.stderr, flush=True)
        yield
        if self.progress:
            print(f"  done in {time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)

    @property
    def model(self):
        """The coupled model (`build_model`) in its static equilibrium, built on first use."""
        if self._model is None:
            s = self.scenario
            with self.stage(f"modal bases ({s.rail_model} rails, {s.wheelset_model} wheelsets; computed or from the "
                            "cache) and the coupled model"):
                self._model = build_model(s, cache_dir=self.cache_dir)
                self._static = static_equilibrium(self._model)
        return self._model

    @property
    def static(self):
        """The static equilibrium (`static_equilibrium`) of `model`."""
        self.model  # noqa: B018 (builds it)
        return self._static

    def modal_bases(self):
        """The modal bases of the model: ``{"rail": ..., "wheelset": ...}`` (`ModalBasis`, one for all rails / wheelsets)."""
        return {"rail": self.model.rail, "wheelset": self.model.wheelset}

    def metadata(self):
        """What every result records of the run's model: scenario, its options, the resolved spec and its hash."""
        s = self.scenario
        return {"scenario": s.name, "scenario_file": s.source_file, "rail_model": s.rail_model,
                "wheelset_model": s.wheelset_model, "support": s.support, "speed_m_s": s.speed_m_s,
                "contact_model": s.contact_model, "contact_filter": s.contact_filter,
                "spec_hash": self.spec.hash, "spec": self.spec.to_dict()}

    def frequency(self, friction=True, freq_hz=None):
        """Steady-state FRFs and PSDs under the scenario's irregularity (`solve_frequency`, paper §2.3).

        ``freq_hz``: the lines, Hz (default: the scenario's ``[frequency]`` band and step). Returns a
        `FrequencyResult` whose metadata also holds the `frequency_summary`.
        """
        from .solvers.frequency import solve_frequency

        started = time.perf_counter()
        if freq_hz is None:
            low, high = self.scenario.frequency_band_hz
            step = self.scenario.frequency_step_hz
            freq_hz = np.arange(low, high + 0.5 * step, step)
        model = self.model
        with self.stage(f"frequency solve: {np.size(freq_hz)} lines, {np.min(freq_hz):g}-{np.max(freq_hz):g} Hz"):
            result = solve_frequency(model, freq_hz, self.scenario.irregularity_spectrum(), friction=friction)
        result.metadata = self.metadata() | frequency_summary(self, result, friction, time.perf_counter() - started)
        return result

    def simulate(self, duration_s=None, step_s=None, seed=None, record_every=None, irregularity=None, defects=None,
                 friction=True, newton_tolerances=None, integrator=None, fd_scheme=None, engine=None, progress=None):
        """A time-domain run (`simulate`) of the scenario: random irregularity and its ``[[defects]]``.

        The options: the given values, else the scenario's ``[simulation]`` table, else the defaults
        (`simulation_options`); ``defects`` the names of the scenario's defects to apply (default all; ``()`` none).
        ``progress``: the progress bar (default: the simulation's `progress`). The contacts stand or move as the
        scenario's ``running.contacts`` says. Returns a `TimeResult` (its ``status`` says whether it completed; its
        metadata holds the options).
        """
        from .excitation.defects import load_defects
        from .solvers.time_domain import profile_origin_m, simulate

        scenario = self.scenario
        options = simulation_options(scenario, duration_s, step_s, seed, record_every, irregularity,
                                     newton_tolerances, integrator, fd_scheme, engine)
        radius, source = self.spec.vehicle.wheelset.geometry.wheel_radius_m, f"{Path(scenario.source_file).name}: "
        load_defects(scenario.defects, radius, names=defects, source=source)      # the names, before the model
        model = self.model
        loaded = load_defects(scenario.defects, radius, names=defects, source=source,
                              rail_origin_m=profile_origin_m(model))
        names = [d["name"] for d in scenario.defects] if defects is None else list(defects)
        chosen = [d for d in scenario.defects if d["name"] in names]
        profile = random_profile(model, options["duration_s"], options["seed"]) if options["irregularity"] else None
        metadata = self.metadata() | {"irregularity": options["irregularity"],
                                      "seed": options["seed"] if options["irregularity"] else None, "defects": chosen}
        return simulate(model, options["duration_s"], options["step_s"], profile=profile, defects=loaded,
                        friction=friction, record_every=options["record_every"],
                        progress=self.progress if progress is None else progress,
                        newton_tolerances=options["newton_tolerances"], integrator=options["integrator"],
                        scheme=options["fd_scheme"], engine=options["engine"], metadata=metadata)

    def crosscheck(self, step_s=None, period_s=0.2, periods=2, f_max_hz=2000.0, progress=None,
                   integrator=DEFAULT_INTEGRATOR, scheme=DEFAULT_FD_SCHEME, engine=None):
        """The linear cross-check of the time domain against the frequency solver (`linear_crosscheck`)."""
        from .crosscheck import linear_crosscheck

        return linear_crosscheck(self.model, step_s, period_s, periods, f_max_hz,
                                 progress=self.progress if progress is None else progress,
                                 integrator=integrator, scheme=scheme, engine=engine)


def frequency_summary(simulation, result, friction, wall_time_s):
    """JSON summary of a frequency solve: dominant frequencies (Hz), rms values, the static load, timing."""
    model = simulation.model
    return {
        "friction": friction, "n_rail_modes": model.rail.n_modes, "n_wheelset_modes": model.wheelset.n_modes,
        "static_wheel_load_N": float(np.mean(simulation.static.wheel_loads_N)),
        "dominant_frequencies_hz": {name: result.dominant_frequencies_hz(name).tolist() for name in OUTPUTS},
        "rms": {name: result.rms(name).tolist() for name in OUTPUTS},
        "rms_units": {name: "N" if "force" in name else "m/s^2" for name in OUTPUTS},
        "friction_amplitude_m": result.friction_amplitude_m,
        "solve_time_s": result.wall_time_s, "wall_time_s": wall_time_s,
    }


def simulation_options(scenario, duration_s=None, step_s=None, seed=None, record_every=None, irregularity=None,
                       newton_tolerances=None, integrator=None, fd_scheme=None, engine=None):
    """Run options: the given values, else the scenario's ``[simulation]`` table (validated by its spec), else the
    defaults.

    Returns a dict with ``duration_s``, ``step_s`` (None: the model's `default_step_s`), ``seed``, ``record_every``, ``irregularity``
    (bool), ``newton_tolerances`` (relative, absolute N), ``integrator``, ``fd_scheme`` and ``engine``,
    validated; raises InputError naming the field.
    """
    table = dict(scenario.simulation)

    def pick(key, given, default):
        return (key, given) if given is not None else (f"{Path(scenario.source_file).name}: simulation.{key}",
                                                       table.get(key, default))

    name, duration = pick("duration_s", duration_s, None)
    if duration is None:
        raise InputError("duration_s: required: give --duration or duration_s in the scenario's [simulation]")
    options = {"duration_s": float(checks.positive(name, duration))}
    name, step = pick("step_s", step_s, None)
    options["step_s"] = None if step is None else float(checks.positive(name, step))
    for key, given, default in (("seed", seed, DEFAULT_SEED), ("record_every", record_every, 1)):
        name, value = pick(key, given, default)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (0 if key == "seed" else 1):
            raise InputError(f"{name}: must be a whole number >= {0 if key == 'seed' else 1}, got {value!r}")
        options[key] = int(value)
    name, value = pick("irregularity", irregularity, True)
    if not isinstance(value, bool):
        raise InputError(f"{name}: must be true or false, got {value!r}")
    options["irregularity"] = value
    name, value = pick("newton_tolerances", newton_tolerances, NEWTON_TOLERANCES)
    if isinstance(value, (str, bytes)) or np.size(value) != 2:
        raise InputError(f"{name}: must be two numbers (relative, absolute N), got {value!r}")
    options["newton_tolerances"] = tuple(float(x) for x in checks.positive(name, value))
    for key, given, choices, default in (("integrator", integrator, INTEGRATOR_CHOICES, DEFAULT_INTEGRATOR),
                                         ("fd_scheme", fd_scheme, FD_SCHEME_CHOICES, DEFAULT_FD_SCHEME)):
        options[key] = checks.choice(*pick(key, given, default), choices)
    options["engine"] = checks.choice(*pick("engine", engine, ENGINES[0]), ENGINES)
    return options


def random_profile(model, duration_s, seed):
    """Seeded sample (`ProfileSample`) of the scenario's vertical German high-speed spectrum (the rail's own,
    `Scenario.irregularity_spectrum` not at the contact) covering every wheel's path over ``duration_s``: rail
    positions 0 .. V T + the largest wheel lag (`contact_inputs`), and at least the longest wavelength (the FFT
    sample's period must hold it); spacing a tenth of the shortest wavelength. With ``contact.contact_filter``
    the sample averaged over the Hertz patch (`filter_profile` of its periodic spline, the contact filter's
    time-domain form): the profile the contacts see."""
    from .excitation import ProfileSample, sample_profile
    from .excitation.trajectory import filter_profile

    scenario = model.scenario
    shortest, longest = scenario.wavelength_band_m
    length = max(scenario.speed_m_s * duration_s + float(np.max(model.wheel_lags_m)), longest)
    sample = sample_profile(scenario.irregularity_spectrum(at_contact=False), length,
                            shortest / SAMPLES_PER_WAVELENGTH, seed=seed)
    if not scenario.contact_filter:
        return sample
    filtered = filter_profile(sample.positions_m, sample.profile_m, scenario.contact_averaging_half_length_m(),
                              period_m=sample.period_m)
    return ProfileSample(sample.positions_m, filtered, sample.period_m)


def time_summary(result, defect_names=()):
    """JSON summary of a `TimeResult`: force extremes (N), contact loss, the static load, timing."""
    force = result.force["wheel_rail"]
    per_wheel = np.nanmax(force, axis=0) if force.size else np.full(8, np.nan)
    peak_row, peak_wheel = np.unravel_index(np.nanargmax(force), force.shape) if force.size else (0, 0)
    static = float(np.mean(result.metadata["static_wheel_load_N"]))
    meta = result.metadata
    return {
        "scenario": meta["scenario"], "rail_model": meta["rail_model"], "wheelset_model": meta["wheelset_model"],
        "support": meta["support"], "speed_m_s": meta["speed_m_s"], "duration_s": meta["duration_s"],
        "step_s": meta["step_s"], "integrator": meta.get("integrator"), "fd_scheme": meta.get("scheme"),
        "engine": meta.get("engine"), "contacts": meta.get("contacts"), "wall_s_per_simulated_s": meta.get("wall_s_per_step", float("nan")) / meta["step_s"],
        "record_every": meta["record_every"], "friction": meta["friction"],
        "seed": meta.get("seed"), "irregularity": meta.get("irregularity"), "defects": list(defect_names),
        "spec_hash": meta.get("spec_hash"),
        "status": result.status, "steps": meta["steps"], "recorded_steps": int(result.time_s.size),
        "simulated_time_s": float(result.time_s[-1]) if result.time_s.size else 0.0,
        "static_wheel_load_N": static,
        "max_wheel_rail_force_N": float(np.nanmax(force)), "min_wheel_rail_force_N": float(np.nanmin(force)),
        "peak_impact_force_N": float(np.nanmax(per_wheel)),
        "peak_impact_wheel": {"wheelset": int(peak_wheel) // 2 + 1, "side": ("right", "left")[int(peak_wheel) % 2]},
        "peak_impact_time_s": float(result.time_s[peak_row]),
        "peak_dynamic_factor": float(np.nanmax(per_wheel) / static),
        "max_wheel_rail_force_per_wheel_N": per_wheel.tolist(),
        "contact_loss_fraction": float(np.mean(result.contact_lost)),
        "solve_time_s": meta["wall_time_s"],
    }
