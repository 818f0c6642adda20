"""Time domain against frequency domain: the same model, the same element laws, two solvers.

Linear FRFs (`linear_crosscheck`): a periodic multisine irregularity (`multisine`) drives the
time-domain model (Berg friction off, Hertz linearised about the static loads) to a periodic steady
state; the FFT of the last period over that of wheel 1's input gives the FRFs at the lines
(`time_domain_frfs`), compared (`frf_errors`) with the frequency solver as the paper writes it
(continuous i omega, (i omega)^alpha, Eqs. 27-30) and with the frequency solver using the discrete
symbols of the run: the FD scheme's (GL or BDF2) and, for generalized-alpha, the integrator's own
steady-state symbols of velocity and acceleration (`cvts_mbs.solvers.frequency.integrator_symbols`).

Random (`random_crosscheck`, `welch_comparison`): Welch PSDs (Hann, 50 % overlap) of a run under the
German spectrum against the pseudo-excitation PSDs, with the chi-square 95 % band of the Welch
estimate (`welch_band`); `octave_band_ratios` the energy ratio per octave band.

Channels where the frequency solver's FRF (PSD) is below `SIGNIFICANT` of its largest value over the
band are left out of the errors (their relative error measures the transients, not the model).
"""

import time

import numpy as np
import scipy.signal
import scipy.stats

from .errors import InputError, SolverError
from .excitation import sample_profile
from .model import static_equilibrium
from .solvers.frequency import solve_frequency
from .solvers.time_domain import DEFAULT_FD_SCHEME, DEFAULT_INTEGRATOR, FADE_IN_S, default_step_s, simulate
from .solvers.track import IMPLICIT_INTEGRATORS

#: Frequency-solver output -> (`TimeResult` attribute, name): wheel-rail force (N, 8 wheels), bogie
#: (2 centres), wheelset (8 wheels) and rail (8 contacts) accelerations (m/s^2).
CHANNELS = {"wheel_rail_force": ("force", "wheel_rail"), "bogie_acc": ("acceleration", "bogie"),
            "wheelset_acc": ("acceleration", "wheelset"), "rail_acc": ("acceleration", "rail_contact")}
#: Generalized-alpha rho_inf of the time-domain runs (`simulate`'s default).
SPECTRAL_RADIUS = 0.9
#: Newton tolerances (relative, absolute N) of the cross-check runs: tighter than `simulate`'s default,
#: whose residual leaves a noise floor ~130 dB below the bogie's peak (measured on the beam model: bogie
#: acceleration PSD 2.6e-15 (m/s^2)^2/Hz at 1.5-3 kHz against 4e-18 with these), where the model's own
#: response lies (the bogie above 1.5 kHz).
CROSSCHECK_NEWTON_TOLERANCES = (1e-10, 1e-8)
#: Lines (bins) below this fraction of the channel's largest FRF (PSD) are left out of the errors.
SIGNIFICANT = 1e-3
#: Entries (positions x lines) of the multisine evaluated at once: 4e6 doubles, 32 MB per temporary.
PROFILE_CHUNK_ENTRIES = 4_000_000
#: Frequency band of the random comparison, Hz.
RANDOM_BAND_HZ = (5.0, 3000.0)


def multisine(model, period_s, f_min_hz, f_max_hz, amplitude_m=1e-7, seed=1):
    """Profile whose time signal at the scenario's speed is a multisine of period ``period_s``.

    Parameters
    ----------
    model : CoupledModel (its ``scenario.speed_m_s`` V, m/s, maps time to rail position)
    period_s : period T_p of the signal, s; the lines are k / T_p
    f_min_hz, f_max_hz : lines kept, Hz (k / T_p within [f_min, f_max])
    amplitude_m : amplitude of every line, m
    seed : seed of the uniformly random phases

    Returns
    -------
    profile : callable, rail position s (m, any shape) -> irregularity r(s) (m, same shape)
    lines_hz : (n_lines,) frequencies of the lines, Hz
    """
    lines = np.arange(np.ceil(f_min_hz * period_s), np.floor(f_max_hz * period_s) + 1) / period_s
    phases = np.random.default_rng(seed).uniform(0, 2 * np.pi, lines.size)
    wavenumbers = 2 * np.pi * lines / model.scenario.speed_m_s

    def profile(s):
        s = np.asarray(s, dtype=float)
        flat = s.ravel()
        out = np.empty(flat.size)
        chunk = max(1, PROFILE_CHUNK_ENTRIES // max(1, lines.size))   # bounds the (chunk, n_lines) temporaries
        for start in range(0, flat.size, chunk):
            part = flat[start:start + chunk]
            out[start:start + chunk] = np.cos(np.multiply.outer(part, wavenumbers) + phases).sum(axis=-1)
        return amplitude_m * out.reshape(s.shape)

    return profile, lines


def time_domain_frfs(result, period_s, step_s, lines_hz):
    """FRFs per metre of irregularity at the lines from the last period of a steady run.

    Parameters
    ----------
    result : TimeResult of a multisine run, recorded every step
    period_s : multisine period, s (a whole number of steps)
    step_s : time step (= sample spacing), s
    lines_hz : (n_lines,) multisine lines, Hz

    Returns
    -------
    dict
        ``CHANNELS`` name -> (n_lines, k) complex FFT(y) / FFT(r_1), r_1 the input at wheel 1
        (N/m for the force, (m/s^2)/m for the accelerations).
    """
    n = int(round(period_s / step_s))
    index = np.rint(lines_hz * period_s).astype(int)
    reference = np.fft.rfft(result.irregularity[-n:, 0])[index]
    out = {}
    for name, (kind, key) in CHANNELS.items():
        values = getattr(result, kind)[key][-n:]
        out[name] = np.fft.rfft(values - values.mean(axis=0), axis=0)[index] / reference[:, None]
    return out


def frf_errors(time_frf, frequency_frf, lines_hz, f_limit_hz):
    """Largest relative magnitude error and phase error of the time-domain FRFs per output.

    Parameters
    ----------
    time_frf, frequency_frf : name -> (n_lines, k) complex FRFs (estimate, reference)
    lines_hz : (n_lines,) frequencies, Hz
    f_limit_hz : only lines <= this, Hz

    Returns
    -------
    dict
        name -> ``{"magnitude": max | |est| / |ref| - 1 |, "phase_deg": max |angle(est / ref)| (deg)}``
        over the significant entries (|ref| >= `SIGNIFICANT` x its largest value).
    """
    errors = {}
    keep = lines_hz <= f_limit_hz
    for name, reference in frequency_frf.items():
        ref, est = reference[keep], time_frf[name][keep]
        significant = np.abs(ref) >= SIGNIFICANT * np.max(np.abs(ref))
        magnitude = np.abs(np.abs(est) / np.abs(ref) - 1)[significant]
        phase = np.degrees(np.abs(np.angle(est / ref)))[significant]
        errors[name] = {"magnitude": float(magnitude.max()), "phase_deg": float(phase.max())}
    return errors


def frequency_frfs(model, lines_hz, step_s=None, scheme="gl", spectral_radius=None, integrator=None,
                   damping_velocity="corrected"):
    """The frequency solver's linear FRFs (friction off, Hertz linearised) of `CHANNELS` at the lines.

    Without ``step_s`` as the paper writes it (i omega, (i omega)^alpha); with it, (i omega)^alpha replaced
    by the discrete symbol of the FD ``scheme`` with that step, and with ``integrator`` (an implicit one;
    generalized-alpha with ``spectral_radius``) also i omega and -omega^2 by its steady-state symbols
    (`solve_frequency`, with ``damping_velocity``).

    Returns
    -------
    dict : name -> (n_lines, k) complex FRFs per metre of irregularity at wheel 1
    """
    spectrum = model.scenario.irregularity_spectrum()
    static_equilibrium(model)
    frf = solve_frequency(model, lines_hz, spectrum, friction=False, dt=step_s, spectral_radius=spectral_radius,
                          scheme=scheme, integrator=integrator, damping_velocity=damping_velocity).frf
    return {name: frf[name] for name in CHANNELS}


def run_label(run):
    """``"<integrator>, <FD scheme>, h = <step> s[, <engine>]"`` of a `linear_crosscheck` result (or its
    summary)."""
    engine = f", {run['engine']}" if run.get("engine") else ""
    return f"{run['integrator']}, {run['scheme'].upper()}, h = {run['step_s']:g} s{engine}"


def linear_crosscheck(model, step_s, period_s, periods, f_max_hz, progress=True, integrator=DEFAULT_INTEGRATOR,
                      scheme=DEFAULT_FD_SCHEME, engine=None):
    """Multisine run (friction off, linearised Hertz) and its FRF errors against both frequency solvers.

    Parameters
    ----------
    model : CoupledModel
    step_s : time step, s (None: `default_step_s` of the integrator)
    period_s : multisine period, s; lines from 1 / period_s to ``f_max_hz``
    periods : periods simulated after the fade-in (`FADE_IN_S`); the last one is analysed
    f_max_hz : highest line, Hz
    progress : progress bar of the time-domain run
    integrator, scheme, engine : time integrator, FD scheme and engine of the run (`simulate`)

    Returns
    -------
    dict
        ``lines_hz`` (n_lines,) Hz; ``time_domain``, ``continuous`` (the paper's frequency solver),
        ``discrete`` (the run's discrete symbols: for generalized-alpha the same discrete system, for RK4 the
        same FD discretisation with exact time derivatives, so that what is left is RK4's own error):
        name -> (n_lines, k) FRFs; ``wall_time_s`` of the run; ``errors_continuous``, ``errors_discrete``
        (`frf_errors` to 2 kHz); ``integrator``, ``scheme``, ``engine``, ``step_s``.

    Raises
    ------
    SolverError
        If the time-domain run stops early.
    """
    step_s = default_step_s(model, integrator) if step_s is None else step_s
    steps_per_period = period_s / step_s
    if abs(steps_per_period - round(steps_per_period)) > 1e-6 * steps_per_period:
        raise InputError(f"step_s: must divide the multisine period {period_s:g} s into whole steps (the FRFs are "
                         f"read from the last period's samples), got {step_s:g} ({steps_per_period:.4f} per period)")
    profile, lines = multisine(model, period_s, 1.0 / period_s, f_max_hz)
    duration = FADE_IN_S + periods * period_s
    started = time.perf_counter()
    result = simulate(model, duration, step_s, profile=profile, friction=False, contact="linear",
                      progress=progress, newton_tolerances=CROSSCHECK_NEWTON_TOLERANCES, integrator=integrator,
                      scheme=scheme, engine=engine)
    wall = time.perf_counter() - started
    if result.status != "completed":
        raise SolverError(f"time-domain run stopped: {result.status}")
    measured = time_domain_frfs(result, period_s, step_s, lines)
    continuous = frequency_frfs(model, lines)
    implicit = integrator if integrator in IMPLICIT_INTEGRATORS else None
    discrete = frequency_frfs(model, lines, step_s, scheme, SPECTRAL_RADIUS if implicit else None, implicit,
                              result.metadata["damping_velocity"])
    return {"lines_hz": lines, "time_domain": measured, "continuous": continuous, "discrete": discrete,
            "wall_time_s": wall, "integrator": integrator, "scheme": scheme, "engine": result.metadata["engine"],
            "step_s": step_s, "errors_continuous": frf_errors(measured, continuous, lines, 2000.0),
            "errors_discrete": frf_errors(measured, discrete, lines, 2000.0)}


def welch_band(n_segments_equivalent, confidence=0.95):
    """Ratio of a Welch PSD estimate to the true PSD within ``confidence``.

    Parameters
    ----------
    n_segments_equivalent : equivalent number K of independent segments (nu = 2 K degrees of freedom)
    confidence : probability of the band

    Returns
    -------
    (low, high) : chi-square quantiles chi2_nu((1 -+ confidence) / 2) / nu, dimensionless
    """
    nu = 2 * n_segments_equivalent
    return (scipy.stats.chi2.ppf((1 - confidence) / 2, nu) / nu, scipy.stats.chi2.ppf((1 + confidence) / 2, nu) / nu)


def welch_comparison(model, result, spectrum, friction, skip_s=FADE_IN_S, resolution_hz=2.0):
    """Welch PSDs of a random run against the frequency solver's PSDs at the Welch bins.

    Parameters
    ----------
    model : CoupledModel the run was made with
    result : TimeResult under the irregularity of ``spectrum`` (uniform sample spacing)
    spectrum : irregularity `Spectrum` of the run
    friction : Berg friction (equivalent-linearised in the frequency solver)
    skip_s : start of the analysed record (the profile's fade-in), s
    resolution_hz : Welch bin spacing, Hz (segments of 1 / resolution_hz s; Hann, 50 % overlap)

    Returns
    -------
    dict
        ``freq_hz`` (n_bins,) the Welch bins, Hz; ``welch``: name -> (n_bins, k) one-sided PSDs (N^2/Hz,
        (m/s^2)^2/Hz); ``band_freq_hz`` the bins in `RANDOM_BAND_HZ`; ``frequency``: name -> the frequency
        solver's PSDs there; ``band`` (low, high) the 95 % ratio band (`welch_band`); ``fraction_in_band``
        the fraction of the significant bins of all channels whose ratio lies in it.
    """
    sample_s = float(result.time_s[1] - result.time_s[0])
    skip = int(round(skip_s / sample_s))
    segment = int(round(1.0 / (resolution_hz * sample_s)))
    static_equilibrium(model)
    out = {"freq_hz": None, "welch": {}, "frequency": {}}
    for name, (kind, key) in CHANNELS.items():
        values = getattr(result, kind)[key][skip:]
        freq, psd = scipy.signal.welch(values - values.mean(axis=0), fs=1.0 / sample_s, window="hann",
                                       nperseg=segment, noverlap=segment // 2, axis=0)
        out["freq_hz"], out["welch"][name] = freq, psd
    band = (out["freq_hz"] >= RANDOM_BAND_HZ[0]) & (out["freq_hz"] <= RANDOM_BAND_HZ[1])
    solved = solve_frequency(model, out["freq_hz"][band], spectrum, friction=friction)
    n_samples = len(result.time_s) - skip
    # Hann, 50 % overlap: equivalent number of independent segments ~ 1.89 (N / M) - ... (Welch 1967);
    # taken conservatively as the number of non-overlapping segments
    low, high = welch_band(max(1, n_samples // segment))
    inside, total = 0, 0
    for name in CHANNELS:
        ratio = out["welch"][name][band] / solved.psd[name]
        significant = solved.psd[name] >= SIGNIFICANT * solved.psd[name].max(axis=0)
        inside += int(np.sum((ratio >= low) & (ratio <= high) & significant))
        total += int(np.sum(significant))
        out["frequency"][name] = solved.psd[name]
    out["fraction_in_band"] = inside / total
    out["band"] = (low, high)
    out["band_freq_hz"] = out["freq_hz"][band]
    return out


def random_crosscheck(model, step_s, duration_s, friction, contact, seed=1, resolution_hz=2.0, progress=True):
    """A random run under the scenario's German spectrum and its `welch_comparison`.

    Parameters
    ----------
    model : CoupledModel
    step_s : time step, s
    duration_s : analysed time after the fade-in (`FADE_IN_S`), s
    friction : Berg friction in the run (and equivalent-linearised in the frequency solver)
    contact : "nonlinear" or "linear" Hertz in the run
    seed : seed of the profile sample
    resolution_hz : Welch bin spacing, Hz
    progress : progress bar of the run

    Returns
    -------
    dict
        As `welch_comparison`.

    Raises
    ------
    SolverError
        If the time-domain run stops early.
    """
    scenario = model.scenario
    spectrum = scenario.irregularity_spectrum()
    length = max(scenario.speed_m_s * duration_s + np.max(model.wheel_lags_m) + 1.0, scenario.wavelength_band_m[1])
    profile = sample_profile(spectrum, length, scenario.wavelength_band_m[0] / 10, seed=seed)
    result = simulate(model, FADE_IN_S + duration_s, step_s, profile=profile, friction=friction, contact=contact,
                      progress=progress, newton_tolerances=CROSSCHECK_NEWTON_TOLERANCES)
    if result.status != "completed":
        raise SolverError(f"time-domain run stopped: {result.status}")
    return welch_comparison(model, result, spectrum, friction, FADE_IN_S, resolution_hz)


def octave_band_ratios(random_result):
    """Welch / frequency-solver PSD energy ratio per octave band (centres 8 Hz - 2 kHz), per output.

    Parameters
    ----------
    random_result : dict of `welch_comparison`

    Returns
    -------
    list of dict
        One per band: ``centre_hz`` and, per ``CHANNELS`` name, 10 log10(sum Welch / sum frequency
        solver) in dB over the bins in [centre / sqrt 2, centre sqrt 2), all channels summed (NaN if empty).
    """
    freq = random_result["band_freq_hz"]
    full = random_result["freq_hz"]
    band = (full >= RANDOM_BAND_HZ[0]) & (full <= RANDOM_BAND_HZ[1])
    rows = []
    centre = 8.0
    while centre <= 2048.0:
        sel = (freq >= centre / np.sqrt(2)) & (freq < centre * np.sqrt(2))
        row = {"centre_hz": centre}
        for name in CHANNELS:
            welch = random_result["welch"][name][band][sel].sum()
            solved = random_result["frequency"][name][sel].sum()
            row[name] = float(10 * np.log10(welch / solved)) if solved > 0 else float("nan")
        rows.append(row)
        centre *= 2
    return rows
