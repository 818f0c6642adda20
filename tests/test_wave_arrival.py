"""Static influence line of the rail on periodic supports and bending-wave group velocities: exact Floquet
solutions against the modal rail on pads, the ring's dispersion and the free-rail closed form."""

import numpy as np
import pytest

from cvts_mbs import InputError
from cvts_mbs.modal.beam import beam_rail_basis, beam_rail_matrices
from cvts_mbs.track.dynamic_stiffness import PeriodicRail, TimoshenkoBeam
from cvts_mbs.track.influence import moving_load_harmonics, static_influence_line
from cvts_mbs.track.wave_speed import earliest_arrival_s, free_rail_group_velocity, periodic_rail_group_velocity

SPACING, PAD_N_M = 0.63, 2.25e7           # slab-track bay and a static pad stiffness of its order, N/m
BAY = np.array([0.0, 0.1, SPACING / 4, SPACING / 2, 0.4])   # pad, off-node, quarter, mid-span, off-node


def rail(loss_factor=0.0):
    return TimoshenkoBeam.from_rail("chn60", loss_factor=loss_factor)


def pad_rows(basis, n_pads):
    return basis.shapes[np.concatenate([basis.node_sets[f"pad_{k}"] for k in range(n_pads)]), 2]


def test_influence_line_against_the_modal_rail_on_pads():
    """The modal pinned rail of 24 bays (modes to 10 kHz, pad residual vectors and the contact residual)
    solved statically on its point pads, loads around its middle pad. With the pad residual vectors the
    basis holds the static response to the pad forces exactly, and the contact residual (with its
    clamped-element part between nodes) the rest of the load's: the modal static solution is the exact
    one of the finite rail. The ends are 7.4 m away: the static waves decay by e^(-beta x), beta ~ 1.1 /m,
    so their reflection changes the compliance by ~ e^(-16) ~ 1e-7 (measured 1.5e-7)."""
    n_pads = 24
    pads = SPACING * (np.arange(n_pads) + 0.5)
    x = pads[n_pads // 2] + BAY
    basis = beam_rail_basis("chn60", n_pads * SPACING, "pinned", SPACING / 24, f_max_hz=10000.0, planes=["vertical"],
                            pad_positions_m=pads, pad_residual=True, residual_positions_m=[pads[n_pads // 2]])
    pad = pad_rows(basis, n_pads)
    stiffness = np.diag(basis.omega_rad_s**2) + PAD_N_M * pad.T @ pad
    rows = basis.rows_at(x)
    modal = np.einsum("xm,mx->x", rows, np.linalg.solve(stiffness, rows.T)) + basis.residual_at(x)
    exact = static_influence_line(rail(), SPACING, PAD_N_M, BAY)
    assert np.allclose(modal, exact, rtol=1e-6, atol=0)
    assert exact[3] > exact[2] > exact[0] and exact[3] / exact[0] - 1 > 0.01   # softest at mid-span


def test_influence_line_is_periodic_and_even_and_matches_the_dynamic_limit():
    line = static_influence_line(rail(), SPACING, PAD_N_M, np.concatenate([BAY, SPACING - BAY, BAY + 3 * SPACING]))
    n = BAY.size
    assert np.allclose(line[:n], line[n:2 * n], rtol=1e-12) and np.allclose(line[:n], line[2 * n:], rtol=1e-10)
    near_static = PeriodicRail(rail(), [1e-3], SPACING, PAD_N_M).receptance(SPACING / 2, [SPACING / 2])[0, 0]
    assert np.isclose(near_static.real, line[3], rtol=1e-9)


def test_moving_load_harmonics_tend_to_the_static_influence_line():
    """A unit load moving at 0.5 m/s (V / c ~ 1e-3 of the rail's slowest bending wave on these pads): the harmonics
    n = 1, 2 of the deflection under it, from the wavenumber integral of `moving_load_harmonics`, are the Fourier
    coefficients of the static influence line from the bay transfer matrices (`static_influence_line`, 256
    samples per bay), to 1e-4 of c_1 in their real parts (measured 3e-6 and 2e-5); their imaginary parts (1.7 % of
    c_1) are the rail's hysteretic loss at omega -> 0, sign(omega) eta, which the static line leaves out."""
    beam = rail(loss_factor=0.02)
    bay = np.linspace(0.0, SPACING, 256, endpoint=False)
    series = np.fft.fft(static_influence_line(beam, SPACING, PAD_N_M, bay))[1:3] / bay.size
    moving = moving_load_harmonics(beam, SPACING, PAD_N_M, 0.5, orders=(1, 2))
    assert np.abs(moving.real - series.real).max() < 1e-4 * np.abs(series[0])
    assert np.abs(moving.imag).max() < 0.03 * np.abs(series[0])
    with pytest.raises(InputError, match="orders: the mean"):
        moving_load_harmonics(beam, SPACING, PAD_N_M, 0.5, orders=(0, 1))


def test_free_rail_group_velocity_closed_form_and_limits():
    """Against the Floquet solution of a rail on negligible supports (the same dispersion relation, another
    computation: bay transfer matrices and a central difference of their phase, error ~1e-8), and the
    Euler-Bernoulli limit 2 sqrt(omega) (EI / rho A)^(1/4) at 1 Hz (the shear correction is of the order
    k^2 EI / (kappa G A) ~ 5e-4 there)."""
    beam = rail()
    freq = np.array([50.0, 300.0, 1000.0, 2000.0, 3000.0, 4500.0])
    closed = free_rail_group_velocity(beam, freq)
    assert np.allclose(periodic_rail_group_velocity(beam, freq, SPACING, 1e-3), closed, rtol=1e-7)
    low = free_rail_group_velocity(beam, [1.0])[0]
    euler = 2 * np.sqrt(2 * np.pi * 1.0) * (beam.bending_stiffness_N_m2 / beam.mass_per_length_kg_m) ** 0.25
    assert np.isclose(low, euler, rtol=1e-3) and not np.isclose(low, euler, rtol=1e-5)
    fine = free_rail_group_velocity(beam, np.linspace(100.0, 4900.0, 500))
    shear_speed = np.sqrt(beam.shear_stiffness_N / beam.mass_per_length_kg_m)
    assert shear_speed < fine.max() < 1.1 * shear_speed                # the branch overshoots, then tends to it


def test_periodic_dispersion_matches_the_ring_on_pads():
    """The ring of N bays on its pads (all FE modes) has its first pass band at the Bloch wavenumbers
    q = 2 pi n / (N d): the exact Floquet phase |Im gamma| at the ring's frequencies is 2 pi n / N to
    the FE error, O(h^2): 1.3e-3 rad at 12 elements per bay, a quarter of it at 24."""
    n_pads = 16
    errors = []
    for per_bay in (12, 24):
        size = SPACING / per_bay
        n_dof = beam_rail_matrices("chn60", n_pads * SPACING, "periodic", size, ["vertical"]).free_dofs.size
        ring = beam_rail_basis("chn60", n_pads * SPACING, "periodic", size, n_modes=n_dof, planes=["vertical"],
                               pad_positions_m=SPACING * np.arange(n_pads))
        pad = pad_rows(ring, n_pads)
        freq = np.sqrt(np.linalg.eigvalsh(np.diag(ring.omega_rad_s**2) + PAD_N_M * pad.T @ pad)[:n_pads]) / (2 * np.pi)
        band = freq[np.concatenate([[True], np.diff(freq) > 1e-6 * freq[1:]])]    # n = 0 .. N / 2, each once
        assert band.size == n_pads // 2 + 1
        gamma = PeriodicRail(rail(), band[1:-1], SPACING, PAD_N_M).bloch_exponents()   # inside the band
        wave = gamma[np.arange(band.size - 2), np.argmin(np.abs(gamma.real), axis=1)]
        assert np.all(np.abs(wave.real) < 1e-12)
        errors.append(np.abs(np.abs(wave.imag) - 2 * np.pi * np.arange(1, band.size - 1) / n_pads))
    assert errors[0].max() < 1.5e-3
    assert np.all(np.abs(np.log2(errors[0] / errors[1]) - 2) < 0.1)


def test_group_velocity_on_pads_stop_band_and_arrival():
    beam = rail()
    freq = np.array([300.0, 1000.0, 2000.0])
    speed = periodic_rail_group_velocity(beam, freq, SPACING, PAD_N_M)
    assert np.isnan(speed[1])                                           # the pinned-pinned stop band
    assert np.all(speed[[0, 2]] < free_rail_group_velocity(beam, freq[[0, 2]]) * 1.05)
    assert np.isclose(earliest_arrival_s(2.4, speed), 2.4 / speed[2])
    with pytest.raises(InputError, match="loss_factor"):
        periodic_rail_group_velocity(rail(0.02), freq, SPACING, PAD_N_M)
    with pytest.raises(InputError, match="support_stiffness_N_m"):
        static_influence_line(beam, SPACING, -1.0, BAY)


# ------------------------------------------------------------------------------------------------
# validation/wave_arrival.py's analysis of the runs


def _script():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "validation" / "wave_arrival.py"
    spec = importlib.util.spec_from_file_location("wave_arrival", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_wave_arrival_events_and_impact_band_on_synthetic_histories():
    """Wheel 0 leaves the rail at 2 ms, lands at 3 ms and peaks at 3.5 ms; wheel 2 starts to move at 4 ms
    and loses contact at 5 ms; the lead force change is a 1 ms half-sine (its spectrum: main lobe to
    ~1.5 kHz, the -20 dB band ends below 2.5 kHz)."""
    script = _script()
    t = np.arange(0, 0.01, 1e-5)
    static = np.full(8, 5e4)
    force = np.tile(static, (t.size, 1))
    force[(t >= 0.002) & (t < 0.003), 0] = 0.0
    pulse = (t >= 0.003) & (t < 0.004)
    force[pulse, 0] = 5e4 + 1e5 * np.sin(np.pi * (t[pulse] - 0.003) / 0.001)
    moving = t >= 0.004
    force[moving, 2] = 5e4 * (1 - (t[moving] - 0.004) / 0.001)
    events = script.events(t, np.maximum(force, 0.0), static, 0, 2)
    assert np.isclose(events["lead_off_s"], 0.002) and np.isclose(events["lead_impact_s"], 0.003)
    assert np.isclose(events["lead_peak_s"], 0.0035) and np.isclose(events["behind_loses_contact_s"], 0.005)
    assert 0.004 < events["behind_departs_0.001_s"] < events["behind_departs_0.1_s"] < 0.0042
    _, _, band = script.impact_band(t, force, static, 0, 0.0)
    assert 20.0 <= band[0] < 50.0 and 1000.0 < band[1] < 2500.0
