"""SDOF rubber study (paper Eq. 3, Fig. 1, Fig. 6c): a mass on a railpad under a harmonic force.

    m x'' + F_alpha(x) + F_f(x) = F cos(omega t)

integrated from rest by the trapezoidal rule (Newmark, beta = 1/4, gamma = 1/2) with Newton
iterations on the element laws, until the loop is steady. The force amplitude is ramped in over
the first periods (half-cosine) so the start excites no step response. Storage stiffness and loss
factor are identified from the first Fourier harmonic of the element force and displacement over
the last whole periods, and compared with K*(omega) of Eq. 27 (continuous and discrete GL symbol).
"""

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import checks
from .elements.rubber import RubberElement, load_rubber_element
from .errors import InputError, SolverError
from .io import write_json

DEFAULT_ELEMENT = "railpad_vossloh300"
#: Frequencies of ``cvts-mbs sdof --sweep``, Hz (paper Fig. 6c).
SWEEP_FREQUENCIES_HZ = tuple(float(f) for f in np.geomspace(1.0, 1000.0, 10))
#: Periods analysed at the end of a run (`simulate_sdof`'s default ``n_analysis_periods``).
ANALYSIS_PERIODS = 5


def check_step(name, dt, frequency_hz):
    """``dt`` (s) must be finite, > 0 and give more than 2 steps per period of the excitation (dt < period / 2):
    the first harmonic of the loop is identified from the samples (at 2 per period its loss factor comes out 0,
    with fewer the analysed window may hold no sample at all). Returns dt as a float."""
    dt = float(checks.positive(name, dt))
    half_period = 0.5 / float(frequency_hz)
    if not dt < half_period:
        raise InputError(f"{name}: must be < {half_period:g} s, half the period at {float(frequency_hz):g} Hz (more "
                         f"than 2 steps per period resolve the loop's first harmonic), got {dt:g}")
    return dt


def check_whole(name, value, minimum, why=""):
    """``value`` must be a whole number >= ``minimum``; returns it as an int."""
    number = None if isinstance(value, bool) else float(checks.as_finite_array(name, value))
    if number is None or number != int(number) or number < minimum:
        raise InputError(f"{name}: must be a whole number >= {minimum}{why}, got {value!r}")
    return int(number)


@dataclasses.dataclass
class SdofResult:
    """Time histories (s, m, N) and the identified steady-loop stiffness."""

    time_s: np.ndarray
    displacement_m: np.ndarray
    element_force_N: np.ndarray
    analysis: slice
    summary: dict


def first_harmonic(signal, time_s, omega):
    """Complex amplitude of the e^{i omega t} component over whole periods: (2/N) sum s e^{-i omega t}."""
    return 2.0 / signal.size * np.sum(signal * np.exp(-1j * omega * time_s))


def simulate_sdof(element, mass_kg, force_amplitude_N, frequency_hz, *, dt=None, steps_per_period=1000,
                  n_periods=30, n_analysis_periods=ANALYSIS_PERIODS, ramp_periods=3, memory="fast", progress=False):
    """Integrate Eq. 3 to a steady loop and identify K = F_1 / X_1 from the last periods.

    Parameters
    ----------
    element : RubberElement (one element)
    mass_kg, force_amplitude_N, frequency_hz : float
    dt : float, s, optional (default: period / steps_per_period); below half the period (`check_step`)
    memory : GL memory mode of the FD Zener element ("fast", "short", "full")

    Returns
    -------
    SdofResult
    """
    mass = float(checks.positive("mass", mass_kg))
    amplitude = float(checks.positive("amplitude", force_amplitude_N))
    freq = float(checks.positive("frequency", frequency_hz))
    n_analysis = check_whole("n_analysis_periods", n_analysis_periods, 1)
    n_periods = check_whole("n_periods", n_periods, n_analysis + 1, " (more than n_analysis_periods)")
    period = 1.0 / freq
    dt = period / check_whole("steps_per_period", steps_per_period, 3, " (more than 2 steps per period)") \
        if dt is None else check_step("dt", dt, freq)
    omega = 2 * np.pi * freq
    n_steps = int(round(n_periods * period / dt))
    time_s = dt * np.arange(1, n_steps + 1)
    ramp = np.where(time_s < ramp_periods * period, 0.5 * (1 - np.cos(np.pi * time_s / (ramp_periods * period))), 1.0)
    external = amplitude * ramp * np.cos(omega * time_s)

    stepper = element.stepper(dt, memory=memory, n_elements=1)
    x = np.zeros(1)
    v = np.zeros(1)
    acc = np.zeros(1)
    inertia = 4.0 * mass / dt**2
    displacement = np.empty(n_steps)
    element_force = np.empty(n_steps)
    started = time.perf_counter()
    for n in tqdm(range(n_steps), disable=not progress, desc="sdof", unit="step", mininterval=0.5):
        x_new = x + dt * v + 0.25 * dt**2 * acc  # predictor: constant acceleration
        for _ in range(50):
            acc_new = 4.0 / dt**2 * (x_new - x - dt * v) - acc
            residual = mass * acc_new + stepper.force(x_new) - external[n]
            correction = residual / (inertia + stepper.tangent(x_new))
            x_new = x_new - correction
            if abs(correction[0]) <= 1e-13 * max(abs(x_new[0]), 1e-9):
                break
        else:
            raise SolverError(f"sdof: Newton did not converge at t = {time_s[n]:.6g} s")
        acc_new = 4.0 / dt**2 * (x_new - x - dt * v) - acc
        element_force[n] = stepper.commit(x_new)[0]
        v = v + 0.5 * dt * (acc + acc_new)
        x, acc = x_new, acc_new
        displacement[n] = x[0]
        if not np.isfinite(x[0]):
            raise SolverError(f"sdof: non-finite displacement at t = {time_s[n]:.6g} s")
    wall = time.perf_counter() - started

    n_window = int(round(n_analysis * period / dt))
    analysis = slice(n_steps - n_window, n_steps)
    x1 = first_harmonic(displacement[analysis], time_s[analysis], omega)
    f1 = first_harmonic(element_force[analysis], time_s[analysis], omega)
    identified = f1 / x1
    analytic = complex(element.complex_stiffness(freq, abs(x1))[0])
    discrete = complex(element.complex_stiffness(freq, abs(x1), dt=dt)[0])
    summary = {
        "frequency_hz": freq,
        "mass_kg": mass,
        "force_amplitude_N": amplitude,
        "dt_s": dt,
        "steps": n_steps,
        "memory": memory,
        "friction": element.friction is not None,
        "displacement_amplitude_m": abs(x1),
        "storage_stiffness": identified.real,
        "loss_factor": identified.imag / identified.real,
        "storage_stiffness_analytic": analytic.real,
        "loss_factor_analytic": analytic.imag / analytic.real,
        "storage_stiffness_discrete_symbol": discrete.real,
        "loss_factor_discrete_symbol": discrete.imag / discrete.real,
        "max_element_force_N": float(np.max(np.abs(element_force))),
        "wall_time_s": wall,
    }
    return SdofResult(time_s, displacement, element_force, analysis, summary)


def sweep_sdof(element, mass_kg, force_amplitude_N, frequencies_hz, progress=False, **options):
    """Run `simulate_sdof` at each frequency; returns the list of summaries."""
    frequencies = checks.positive("frequencies", frequencies_hz)
    return [simulate_sdof(element, mass_kg, force_amplitude_N, f, **options).summary
            for f in tqdm(frequencies, disable=not progress, desc="sweep", unit="freq")]


def register(subparsers):
    parser = subparsers.add_parser("sdof", help="SDOF railpad study (Eq. 3): steady hysteresis loop, K*(omega)")
    parser.add_argument("--element", default=DEFAULT_ELEMENT, help="element file in models/elements (or a path)")
    parser.add_argument("--frequency", type=float, help="excitation frequency, Hz (default: element file)")
    parser.add_argument("--amplitude", type=float, help="force amplitude, N (default: element file)")
    parser.add_argument("--mass", type=float, help="mass, kg (default: element file)")
    parser.add_argument("--dt", type=float, help="time step, s (default: period / --steps-per-period)")
    parser.add_argument("--steps-per-period", type=int, default=1000)
    parser.add_argument("--periods", type=int, default=30, help="simulated periods (the last 5 are analysed)")
    parser.add_argument("--memory", choices=("fast", "short", "full"), default="fast", help="GL memory mode")
    parser.add_argument("--friction", action=argparse.BooleanOptionalAction, default=True, help="Berg friction on/off")
    parser.add_argument("--sweep", action="store_true", help="storage stiffness and loss factor vs frequency")
    parser.add_argument("--json", dest="json_path", help="write the summary here")
    parser.add_argument("--plot", dest="plot_path", help="write the PNG figure here")
    parser.set_defaults(func=run_command)


def run_command(args):
    from .io import check_outputs

    element, spec = load_rubber_element(args.element)
    if not args.friction:
        element = RubberElement(element.zener, None)
    defaults = spec.sdof.model_dump() if spec.sdof else {}
    source = f"{Path(spec.source_file).name}: sdof."

    def value(flag, given, key, default):
        """(name, value) of a flag, else of the element file's [sdof] entry, else the default; > 0."""
        name, chosen = (flag, given) if given is not None else (f"{source}{key}", defaults.get(key, default))
        return float(checks.positive(name, chosen))

    # every flag is checked before the run (and the outputs, so that no result is lost at the end)
    mass = value("--mass", args.mass, "mass_kg", 500.0)
    amplitude = value("--amplitude", args.amplitude, "force_amplitude_N", 1e4)
    if args.sweep and args.frequency is not None:
        raise InputError(f"--frequency: not used with --sweep (it runs {SWEEP_FREQUENCIES_HZ[0]:g}-"
                         f"{SWEEP_FREQUENCIES_HZ[-1]:g} Hz)")
    freq = None if args.sweep else value("--frequency", args.frequency, "frequency_hz", 10.0)
    if args.dt is not None:
        check_step("--dt", args.dt, max(SWEEP_FREQUENCIES_HZ) if args.sweep else freq)
    check_whole("--steps-per-period", args.steps_per_period, 3, " (more than 2 steps per period)")
    check_whole("--periods", args.periods, ANALYSIS_PERIODS + 1, f" (the last {ANALYSIS_PERIODS} are analysed)")
    check_outputs(files=[("--json", args.json_path), ("--plot", args.plot_path)])
    options = dict(dt=args.dt, steps_per_period=args.steps_per_period, n_periods=args.periods,
                   n_analysis_periods=ANALYSIS_PERIODS, memory=args.memory)
    from . import plotting

    if args.sweep:
        summaries = sweep_sdof(element, mass, amplitude, SWEEP_FREQUENCIES_HZ, progress=not args.quiet, **options)
        output = {"element": args.element, "points": summaries}
        if args.plot_path:
            plotting.stiffness_sweep(element, summaries, args.plot_path)
    else:
        result = simulate_sdof(element, mass, amplitude, freq, progress=not args.quiet, **options)
        output = {"element": args.element, **result.summary}
        if args.plot_path:
            plotting.hysteresis_loop(result, args.plot_path)
    if args.json_path:
        write_json(args.json_path, output)
    print(_report(output))


def _report(output):
    points = output.get("points", [output])
    lines = [f"{'f (Hz)':>9} {'K_sim (N/m)':>13} {'K* (N/m)':>13} {'eta_sim':>9} {'eta*':>9}"]
    for p in points:
        lines.append(f"{p['frequency_hz']:9.3g} {p['storage_stiffness']:13.5g} {p['storage_stiffness_analytic']:13.5g}"
                     f" {p['loss_factor']:9.4f} {p['loss_factor_analytic']:9.4f}")
    return "\n".join(lines)
