"""The gain of a trial-to-trial map on sinusoids, against maps whose response is known."""

from __future__ import annotations

import numpy as np

from pd_ilc.analysis.frequency_gain import default_frequencies, frequency_gain


def test_a_convolution_map_has_its_transfer_function_as_gain() -> None:
    # A(v)[k] = 1.5 v[k] - 0.7 v[k-1], per joint: |1.5 - 0.7 exp(-i w dt)| at f.
    dt = 1e-3
    t = np.arange(2001) * dt
    rows = np.arange(1, t.size)

    def apply_map(v: np.ndarray) -> np.ndarray:
        out = np.zeros_like(v)
        out[1:] = 1.5 * v[1:] - 0.7 * v[:-1]
        out[~np.isin(np.arange(t.size), rows)] = 0.0
        return out

    freqs = default_frequencies(t, 0.5 / dt, 12)
    assert freqs[0] == 4.0 and np.isclose(freqs[-1], 475.0)
    spectrum = frequency_gain(apply_map, t, rows, 2, freqs)
    expected = np.abs(1.5 - 0.7 * np.exp(-2j * np.pi * freqs * dt))
    np.testing.assert_allclose(spectrum.gains, expected, rtol=2e-3)
    # The gain crosses 1 where |1.5 - 0.7 e^{-iwdt}| = 1: above it up to Nyquist.
    low, high = spectrum.band
    assert expected[freqs < low].max(initial=0.0) <= 1.0 < expected[freqs >= low].min()
    assert high == freqs[-1]
    assert spectrum.to_dict()["band_hz"] == [low, high]


def test_a_contraction_has_no_band() -> None:
    t = np.arange(1001) * 1e-3
    rows = np.arange(t.size)
    spectrum = frequency_gain(lambda v: 0.5 * v, t, rows, 3, default_frequencies(t, 500.0, 6))
    np.testing.assert_allclose(spectrum.gains, 0.5, rtol=1e-9)
    assert spectrum.band is None
    assert spectrum.peak[1] == spectrum.gains.max()
