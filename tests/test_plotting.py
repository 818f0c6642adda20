"""Figures: long histories thinned to envelopes that keep their peaks."""

import numpy as np

from cvts_mbs.plotting import ENVELOPE_POINTS, envelope


def test_envelope_of_a_long_history_keeps_every_peak_and_short_ones_stay_whole():
    t = np.arange(200_000) * 1e-5
    y = np.sin(2 * np.pi * 50 * t)
    y[123_457], y[7] = 7.0, -3.0           # an impact spike and a dip one sample wide
    times, low, high = envelope(t, y)
    assert times.size == ENVELOPE_POINTS
    assert high.max() == 7.0 and low.min() == -3.0
    assert np.all(low <= high)
    times, low, high = envelope(t[:100], y[:100])
    assert low is high and np.array_equal(low, y[:100])
