"""Track irregularity spectra (paper §3.2).

PSD conventions, one for the whole package (the frequency-domain solver, the samples of
`cvts_mbs.excitation.samples` and the tests all use them):

* Spatial PSD ``S(Omega)``: one-sided over ``Omega >= 0``, ``Omega`` the spatial angular frequency
  in rad/m (wavelength ``lambda = 2 pi / Omega``), ``S`` in m^2/(rad/m), so that the variance is
  ``sigma^2 = int_0^inf S(Omega) dOmega``.
* Temporal PSD at speed ``V``: ``omega = V Omega`` (rad/s) and ``S_omega(omega) = S(omega / V) / V``
  in m^2/(rad/s), one-sided: ``sigma^2 = int_0^inf S_omega d omega``.
* In hertz: ``f = omega / (2 pi)`` and ``S_f(f) = 2 pi S_omega(2 pi f)`` in m^2/Hz, one-sided:
  ``sigma^2 = int_0^inf S_f df``. This is what ``scipy.signal.welch(x, fs, scaling="density")``
  estimates; with ``fs = 1 / spacing`` on a profile it estimates ``2 pi S(2 pi k)``, k in cycles/m.

Reading the German spectrum as one-sided is an ASSUMPTION recorded in its model file.
"""

import dataclasses

import numpy as np
from scipy.integrate import simpson

from .. import checks
from ..errors import InputError

#: Components of the German spectrum: (amplitude key in the model file, form, PSD units).
GERMAN_COMPONENTS = {
    "vertical": ("A_v_m_rad", "profile", "m^2/(rad/m)"),
    "alignment": ("A_a_m_rad", "profile", "m^2/(rad/m)"),
    "cross_level": ("A_v_m_rad", "cross_level", "rad^2/(rad/m)"),
    "gauge": ("A_g_m_rad", "cross_level", "m^2/(rad/m)"),
}


def wavenumber_band(wavelength_band_m):
    """Spatial angular frequency band (rad/m) ``(2 pi / lambda_max, 2 pi / lambda_min)`` of the
    wavelength band ``(lambda_min, lambda_max)`` (m)."""
    band = checks.positive("wavelength_band_m", wavelength_band_m)
    if band.shape != (2,) or not band[0] < band[1]:
        raise InputError("wavelength_band_m: must be (shortest, longest) in m with shortest < longest, "
                         f"got {wavelength_band_m!r}")
    return (2 * np.pi / band[1], 2 * np.pi / band[0])


class Spectrum:
    """One-sided spatial irregularity PSD; subclasses define `psd_spatial` and ``band_rad_m``.

    ``band_rad_m`` is the (low, high) spatial angular frequency interval (rad/m) outside which the
    PSD is zero. Spectra add: ``a + b`` is their `CombinedSpectrum` (independent irregularities).
    """

    def psd_spatial(self, omega_rad_m):
        """S(Omega) in m^2/(rad/m) (rad^2/(rad/m) for an angle), one-sided; same shape as the input."""
        raise NotImplementedError

    def psd_temporal(self, omega_rad_s, speed_m_s):
        """Temporal PSD S_omega(omega) = S(omega / V) / V in m^2/(rad/s), one-sided, at speed V (m/s);
        ``omega_rad_s`` (rad/s), any shape."""
        speed = float(checks.positive("speed_m_s", speed_m_s))
        omega = checks.non_negative("omega_rad_s", omega_rad_s)
        return self.psd_spatial(omega / speed) / speed

    def psd_temporal_hz(self, freq_hz, speed_m_s):
        """Temporal PSD S_f(f) = 2 pi S_omega(2 pi f) in m^2/Hz, one-sided (what scipy.signal.welch
        estimates), at speed V (m/s); ``freq_hz`` (Hz), any shape."""
        return 2 * np.pi * self.psd_temporal(2 * np.pi * checks.non_negative("freq_hz", freq_hz), speed_m_s)

    def _clip_band(self, band_rad_m):
        low, high = self.band_rad_m
        if band_rad_m is not None:
            band = checks.non_negative("band_rad_m", band_rad_m)
            if band.shape != (2,) or not band[0] < band[1]:
                raise InputError(f"band_rad_m: must be (low, high) in rad/m with low < high, got {band_rad_m!r}")
            low, high = max(low, band[0]), min(high, band[1])
        return low, high

    def variance(self, band_rad_m=None):
        """sigma^2 = int S dOmega (m^2, or rad^2 for an angle) over the spectrum band, or over its
        intersection with ``band_rad_m`` = (low, high) in rad/m.

        Numerical: Simpson's rule in ln(Omega) on 4097 points, exact to about 1e-8 relative for
        the smooth and piecewise power-law spectra here (checked against the German closed form).
        """
        low, high = self._clip_band(band_rad_m)
        if not low < high:
            return 0.0
        omega = np.geomspace(low, high, 4097)
        return float(simpson(self.psd_spatial(omega) * omega, x=np.log(omega)))

    def __add__(self, other):
        if not isinstance(other, Spectrum):
            return NotImplemented
        return CombinedSpectrum((self, other))


def _outside(omega, band):
    return (omega < band[0]) | (omega > band[1])


@dataclasses.dataclass(frozen=True)
class GermanHighSpeedSpectrum(Spectrum):
    """German high-speed irregularity spectrum, one component at one disturbance level (paper §3.2).

    Profile form (vertical, alignment), m^2/(rad/m)::

        S(Omega) = A Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2))

    Cross-level form; ``A -> A_v / b^2`` for the cross-level angle (rad^2/(rad/m)), ``A -> A_g``
    for the gauge (m^2/(rad/m))::

        S(Omega) = A Omega_c^2 Omega^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2)(Omega^2 + Omega_s^2))

    Zero outside ``band_rad_m``. Below ``valid_wavelength_min_m`` (about 1 m) the spectrum is an
    extrapolation: `extrapolated_band_rad_m` says which part of the band that is;
    report it wherever such a band is used, and consider adding a short-wave roughness spectrum
    (`load_roughness_spectrum`).

    Build it with `german_high_speed_spectrum`.
    """

    component: str
    level: str
    amplitude_m_rad: float
    omega_c_rad_m: float
    omega_r_rad_m: float
    omega_s_rad_m: float
    half_gauge_m: float
    band_rad_m: tuple
    valid_wavelength_min_m: float

    @property
    def units(self):
        """Units of `psd_spatial`."""
        return GERMAN_COMPONENTS[self.component][2]

    @property
    def _form(self):
        return GERMAN_COMPONENTS[self.component][1]

    @property
    def _coefficient(self):
        scale = self.half_gauge_m**-2 if self.component == "cross_level" else 1.0
        return self.amplitude_m_rad * scale * self.omega_c_rad_m**2

    @property
    def _poles(self):
        poles = [self.omega_r_rad_m, self.omega_c_rad_m]
        return np.array(poles + [self.omega_s_rad_m] if self._form == "cross_level" else poles)

    @property
    def extrapolated_band_rad_m(self):
        """Part of the band (rad/m) above 2 pi / valid_wavelength_min_m, where the spectrum is
        extrapolated; None if the band stays within the fitted wavelengths."""
        limit = 2 * np.pi / self.valid_wavelength_min_m
        low, high = self.band_rad_m
        return (max(low, limit), high) if high > limit else None

    def psd_spatial(self, omega_rad_m):
        omega = checks.non_negative("omega_rad_m", omega_rad_m)
        x = omega**2
        psd = self._coefficient / np.prod([x + p**2 for p in self._poles], axis=0)
        if self._form == "cross_level":
            psd = psd * x
        return np.where(_outside(omega, self.band_rad_m), 0.0, psd)

    def variance(self, band_rad_m=None):
        """Closed form of int S dOmega over the band (or its intersection with ``band_rad_m``):
        partial fractions in Omega^2, S = C sum_i alpha_i / (Omega^2 + p_i^2), each integrating to
        alpha_i / p_i arctan(Omega / p_i)."""
        low, high = self._clip_band(band_rad_m)
        if not low < high:
            return 0.0
        p2 = self._poles**2
        numerator = -p2 if self._form == "cross_level" else np.ones_like(p2)
        alpha = numerator / np.array([np.prod(np.delete(p2, i) - p2[i]) for i in range(p2.size)])
        primitive = alpha / self._poles * (np.arctan(high / self._poles) - np.arctan(low / self._poles))
        return float(self._coefficient * primitive.sum())


@dataclasses.dataclass(frozen=True)
class GermanSpectrumModel:
    """Constants of the German spectrum read from ``models/excitation/<name>.toml``.

    ``amplitudes_m_rad[level][key]`` with level e.g. "low"/"high" and key "A_v_m_rad",
    "A_a_m_rad", "A_g_m_rad" (m rad).
    """

    omega_c_rad_m: float
    omega_r_rad_m: float
    omega_s_rad_m: float
    half_gauge_m: float
    amplitudes_m_rad: dict
    wavelength_band_m: tuple
    valid_wavelength_min_m: float
    source_file: str

    @classmethod
    def from_spec(cls, spec):
        """From a German-spectrum file's spec (`cvts_mbs.spec.GermanSpectrumFile`)."""
        return cls(**spec.constants.model_dump(),
                   amplitudes_m_rad={level: table.model_dump() for level, table in spec.levels.items()},
                   wavelength_band_m=(spec.band.wavelength_min_m, spec.band.wavelength_max_m),
                   valid_wavelength_min_m=spec.band.valid_wavelength_min_m, source_file=str(spec.source_file or spec.file))


def load_german_model(name_or_path="german_high_speed"):
    """A German-spectrum model file (a name in ``models/excitation``, a path, or its table as a dict) as a
    `GermanSpectrumModel` (rules: `cvts_mbs.spec.GermanSpectrumFile`)."""
    from ..spec import read_german_spectrum

    return GermanSpectrumModel.from_spec(read_german_spectrum(name_or_path))


def german_high_speed_spectrum(component="vertical", level="low", wavelength_band_m=None,
                               model="german_high_speed"):
    """German high-speed spectrum of one component at one disturbance level.

    Parameters
    ----------
    component : {"vertical", "alignment", "cross_level", "gauge"}
        "cross_level" is the cross-level angle (rad^2/(rad/m)); the others are in m^2/(rad/m).
    level : str
        Disturbance level in the model file, "low" or "high".
    wavelength_band_m : (float, float), optional
        (shortest, longest) wavelength in m; default the model file's band (the paper's 0.02-200 m).
    model : str, path or GermanSpectrumModel
        Model file name in ``models/excitation`` or a path, or a `GermanSpectrumModel`.

    Returns
    -------
    GermanHighSpeedSpectrum
    """
    checks.choice("component", component, tuple(GERMAN_COMPONENTS))
    constants = model if isinstance(model, GermanSpectrumModel) else load_german_model(model)
    checks.choice("level", level, tuple(constants.amplitudes_m_rad))
    band = constants.wavelength_band_m if wavelength_band_m is None else wavelength_band_m
    return GermanHighSpeedSpectrum(
        component=component, level=level,
        amplitude_m_rad=constants.amplitudes_m_rad[level][GERMAN_COMPONENTS[component][0]],
        omega_c_rad_m=constants.omega_c_rad_m, omega_r_rad_m=constants.omega_r_rad_m,
        omega_s_rad_m=constants.omega_s_rad_m, half_gauge_m=constants.half_gauge_m,
        band_rad_m=wavenumber_band(band), valid_wavelength_min_m=constants.valid_wavelength_min_m)


@dataclasses.dataclass(frozen=True, eq=False)
class TabulatedRoughnessSpectrum(Spectrum):
    """Roughness PSD from one-third octave band levels (e.g. the ISO 3095 limit), m^2/(rad/m).

    A band level L (dB re r0) at centre wavelength lambda_c carries the mean square
    r0^2 10^(L/10) over the band Omega_c (2^(-1/6), 2^(1/6)), Omega_c = 2 pi / lambda_c, so its PSD
    at the centre is that mean square over the bandwidth Omega_c (2^(1/6) - 2^(-1/6)). Between
    band centres the PSD is interpolated linearly in log-log; it is zero outside the outermost
    centres.
    """

    wavenumbers_rad_m: np.ndarray
    psd_m2_rad_m: np.ndarray
    name: str = ""

    @classmethod
    def from_third_octave_levels(cls, wavelength_m, level_db, reference_m=1e-6, name=""):
        """From band centre wavelengths (m) and levels (dB re ``reference_m``)."""
        wavelength = checks.positive("wavelength_m", wavelength_m)
        level = checks.as_finite_array("level_dB", level_db)
        if wavelength.ndim != 1 or wavelength.size < 2 or level.shape != wavelength.shape:
            raise InputError("level_dB: must be one level per band wavelength (at least two bands)")
        order = np.argsort(-wavelength)
        if np.any(np.diff(wavelength[order]) == 0):
            raise InputError("wavelength_m: band wavelengths must be distinct")
        omega = 2 * np.pi / wavelength[order]
        mean_square = float(checks.positive("reference_m", reference_m)) ** 2 * 10 ** (level[order] / 10)
        bandwidth = omega * (2 ** (1 / 6) - 2 ** (-1 / 6))
        return cls(wavenumbers_rad_m=omega, psd_m2_rad_m=mean_square / bandwidth, name=name)

    @property
    def band_rad_m(self):
        return (float(self.wavenumbers_rad_m[0]), float(self.wavenumbers_rad_m[-1]))

    def psd_spatial(self, omega_rad_m):
        omega = checks.non_negative("omega_rad_m", omega_rad_m)
        inside = ~_outside(omega, self.band_rad_m)
        log_psd = np.interp(np.log(np.where(inside, omega, self.band_rad_m[0])),
                            np.log(self.wavenumbers_rad_m), np.log(self.psd_m2_rad_m))
        return np.where(inside, np.exp(log_psd), 0.0)


def load_roughness_spectrum(name_or_path="iso3095_rail_roughness_limit"):
    """Short-wave roughness spectrum from a model file of one-third octave band levels
    (default: the ISO 3095:2013 reference-track limit, wavelengths 3.15 mm - 0.4 m)."""
    from ..spec import read_roughness

    spec = read_roughness(name_or_path)
    return TabulatedRoughnessSpectrum.from_third_octave_levels(spec.spectrum.wavelength_m, spec.spectrum.level_dB,
                                                               reference_m=spec.reference_roughness_m, name=spec.name)


@dataclasses.dataclass(frozen=True)
class CombinedSpectrum(Spectrum):
    """Sum of independent irregularity spectra (e.g. the German spectrum plus a short-wave roughness);
    the variance is the sum of the components' variances."""

    components: tuple

    @property
    def band_rad_m(self):
        return (min(c.band_rad_m[0] for c in self.components), max(c.band_rad_m[1] for c in self.components))

    def psd_spatial(self, omega_rad_m):
        return sum(c.psd_spatial(omega_rad_m) for c in self.components)

    def variance(self, band_rad_m=None):
        return sum(c.variance(band_rad_m) for c in self.components)
