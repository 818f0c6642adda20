"""The contact models of issue #19 in the solvers: the ``[contact]`` keys and CLI flags, hertz_trajectory and
winkler against point Hertz in the time domain, the contact filter in both solvers."""

import subprocess
import sys

import numpy as np
import pytest

import cvts_mbs
from cvts_mbs.errors import InputError
from cvts_mbs.excitation.trajectory import contact_filter_gain, filter_profile
from cvts_mbs.simulation import random_profile
from cvts_mbs.solvers.time_domain import FADE_IN_S, simulate
from cvts_mbs.spec import load_spec

#: A small model: beam rail on point pads, modes to 1.5 kHz.
SMALL = {"rail_model": "beam", "support": "point", "track.beam_rail_modes_f_max_hz": 1500.0,
         "wheelset_modes_f_max_hz": 1500.0}
DURATION_S = 0.01


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


def small(cache, scenario="refined_300kmh", **contact):
    return cvts_mbs.Simulation(scenario, cache_dir=cache, **SMALL, **{f"contact.{k}": v for k, v in contact.items()})


def test_contact_keys_default_and_override():
    spec = load_spec("refined_300kmh")
    assert (spec.contact.model, spec.contact.contact_filter) == ("hertz", False)
    assert spec.rail.section.crown_radius_m == 0.3
    spec = load_spec("refined_300kmh", **{"contact.model": "winkler", "contact.winkler_cells": 64})
    assert (spec.contact.model, spec.contact.winkler_cells) == ("winkler", 64)


@pytest.mark.parametrize("overrides, message", [
    ({"contact.model": "kalker"}, "contact.model: must be one of hertz, hertz_trajectory, winkler; got 'kalker'"),
    ({"contact.contact_filter": "yes"}, "contact.contact_filter: must be true or false, got 'yes'"),
    ({"contact.winkler_zone_half_length_m": -0.01}, "contact.winkler_zone_half_length_m: must be > 0, got -0.01"),
    ({"contact.winkler_zone_half_length_m": 0.0}, "contact.winkler_zone_half_length_m: must be > 0, got 0.0"),
    ({"contact.winkler_cells": 0}, "contact.winkler_cells: must be a whole number >= 1, got 0"),
    ({"contact.model": "winkler", "contact.contact_filter": True}, "contact.contact_filter: must be false with model"),
])
def test_bad_contact_keys_are_one_line_errors(overrides, message):
    with pytest.raises(InputError) as error:
        load_spec("refined_300kmh", **overrides)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_the_filter_needs_the_rail_crown_radius():
    data = load_spec("refined_300kmh").to_dict()
    del data["rail"]["section"]["crown_radius_m"]
    with pytest.raises(InputError, match=r"rail\.section\.crown_radius_m: required for contact\.contact_filter"):
        load_spec(data, **{"contact.contact_filter": True})


def test_a_winkler_zone_too_short_for_the_static_contact_is_refused(cache):
    with pytest.raises(InputError, match=r"^contact\.winkler_zone_half_length_m: must be >= 0\.0166 m"):
        small(cache, model="winkler", winkler_zone_half_length_m=0.01).model  # noqa: B018


@pytest.mark.parametrize("command, options, message", [
    ("frequency", ["--contact-model", "kalker"], "invalid choice: 'kalker'"),
    ("frequency", ["--contact-model", "winkler", "--contact-filter"], "contact.contact_filter: must be false"),
    ("simulate", ["--contact-model", "winkler", "--contact-filter", "--out", "x.h5", "--json", "x.json"],
     "contact.contact_filter: must be false"),
])
def test_cli_contact_flags_exit_2_with_one_line(tmp_path, command, options, message):
    process = subprocess.run([sys.executable, "-m", "cvts_mbs.cli", command, "refined_300kmh", *options],
                             capture_output=True, text=True, timeout=120, cwd=tmp_path)
    lines = process.stderr.strip().splitlines()
    assert process.returncode == 2 and len(lines) == 1 and message in lines[0], process.stderr


def run_smooth(sim, amplitude_m, wavelength_m):
    """A run from the static state on the sine profile (no fade-in: its start is a step of the wheels' input)."""
    profile = lambda s: amplitude_m * np.sin(2 * np.pi * s / wavelength_m)  # noqa: E731
    result = simulate(sim.model, DURATION_S, profile=profile, fade_in_s=0.0, progress=False)
    assert result.status == "completed"
    return result.force["wheel_rail"]


def test_hertz_trajectory_of_a_smooth_long_wave_is_hertz(cache):
    # R p'^2 / 2 = 5.6e-15 m for 1 um at 40 m: 1.5 x that / delta0 = 1e-10 of the force
    hertz = run_smooth(small(cache), 1e-6, 40.0)
    trajectory = run_smooth(small(cache, model="hertz_trajectory"), 1e-6, 40.0)
    assert np.ptp(hertz) > 100.0                      # the start's step excites the contact
    assert np.max(np.abs(trajectory - hertz)) <= 1e-9 * np.max(hertz)


@pytest.mark.parametrize("cells", [64, 256])
def test_winkler_on_a_smooth_input_is_hertz_within_its_discretisation(cache, cells):
    sim = small(cache, model="winkler", winkler_cells=cells)
    hertz = run_smooth(small(cache), 2e-5, 2.0)
    winkler = run_smooth(sim, 2e-5, 2.0)
    law = sim.model.hertz
    # the force-approach curve: within (h / 2 X)^2 at the smallest approach of the run (contact_models notes);
    # the profile averaged over the zone +-X: (k X)^2 / 6 of the dynamic part
    smallest = law.G[0] * np.min(hertz) ** (2 / 3)
    zone = np.sqrt(2 * law.wheel_radius_m * smallest)
    curve = (law.cell_width_m / (2 * zone)) ** 2 * np.max(hertz)
    averaging = (2 * np.pi / 2.0 * np.sqrt(2 * law.wheel_radius_m * law.G[0] * np.max(hertz) ** (2 / 3))) ** 2 / 6
    bound = curve + averaging * np.ptp(hertz)
    assert np.max(np.abs(winkler - hertz)) <= bound
    assert np.max(np.abs(winkler - hertz)) <= 2e-3 * np.max(hertz)


def test_the_engines_agree_on_winkler(cache):
    """Within 0.1 N with tight Newton tolerances (the default ones leave ~0.2 N at the model's default step)."""
    sim = small(cache, model="winkler", winkler_cells=64)
    profile = lambda s: 2e-5 * np.sin(2 * np.pi * s / 0.5)  # noqa: E731
    runs = [simulate(sim.model, 0.002, profile=profile, fade_in_s=0.0, progress=False, engine=engine,
                     newton_tolerances=(1e-10, 1e-8))
            for engine in ("cosim", "exudyn-monolithic")]
    np.testing.assert_allclose(runs[0].force["wheel_rail"], runs[1].force["wheel_rail"], rtol=0, atol=0.1)


def test_the_frequency_solver_sees_the_filtered_spectrum(cache):
    lines = np.arange(50.0, 3000.0, 150.0)
    plain = small(cache).frequency(friction=False, freq_hz=lines)
    for contact, averaging in (({"contact_filter": True}, "patch"), ({"model": "winkler"}, "zone"),
                               ({"model": "hertz_trajectory"}, None)):
        sim = small(cache, **contact)
        filtered = sim.frequency(friction=False, freq_hz=lines)
        half_length = sim.scenario.contact_averaging_half_length_m()
        gain = 1.0 if averaging is None else contact_filter_gain(2 * np.pi * lines / sim.scenario.speed_m_s,
                                                                  half_length) ** 2
        for name in ("wheel_rail_force", "rail_acc"):
            np.testing.assert_allclose(filtered.psd[name], plain.psd[name] * gain[:, None] if averaging else
                                       plain.psd[name], rtol=1e-9, atol=0)
    scenario = small(cache, contact_filter=True).scenario          # 6.5 mm at 70 kN (tests/test_contact_models.py)
    assert scenario.contact_averaging_half_length_m() == pytest.approx(6.5e-3 * (scenario.static_wheel_load_N / 70e3)
                                                                       ** (1 / 3), rel=0.01)


def test_the_time_domain_input_is_the_filtered_profile(cache):
    sim = small(cache, contact_filter=True)
    half_length = sim.scenario.contact_averaging_half_length_m()
    plain = random_profile(small(cache).model, 0.002, 3)
    filtered = random_profile(sim.model, 0.002, 3)
    np.testing.assert_array_equal(filtered.profile_m, filter_profile(plain.positions_m, plain.profile_m, half_length,
                                                                     period_m=plain.period_m))
    result = sim.simulate(duration_s=0.002, seed=3, progress=False)
    t = result.time_s
    position = float(np.max(sim.model.wheel_lags_m)) + sim.scenario.speed_m_s * t      # wheelset 1
    patch = position[:, None] + np.linspace(-half_length, half_length, 2001)
    average = np.trapezoid(plain(patch), dx=1.0, axis=1) / 2000                          # the plain mean over the patch
    fade = 0.5 * (1 - np.cos(np.pi * np.clip(t / FADE_IN_S, 0, 1)))
    np.testing.assert_allclose(result.irregularity[:, 0], fade * average, rtol=0, atol=2e-3 * np.std(plain.profile_m))
