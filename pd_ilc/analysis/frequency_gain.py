"""Where a trial-to-trial map grows, in frequency: :func:`frequency_gain`, :class:`FrequencyGain`.

A learning law's map ``d_{j+1} = A d_j`` on the missing feedforward (:mod:`.certificate`)
is a finite matrix, whose radius and norm say whether it converges but not where it
grows. This module estimates A's gain on sinusoids: each joint's feedforward samples are
driven with ``exp(i 2 pi f t)`` over the whole trial, and the response of every joint is
projected on the same exponential over the last quarter of the trial (after the start's
transient), giving an nv x nv frequency response H(f) of the map near the end of the
horizon; its largest singular value is the gain at f. It is the frozen-time gain of the
map at the end of the trial, not a bound: a linear law whose gain exceeds 1 at some f
amplifies that frequency of the missing feedforward from trial to trial there (the
unfiltered PD-type laws do near the Nyquist rate of a sampled loop), and a Q filter whose
cut-off lies below the band stops it.

Frequencies are log-spaced from 8 / T (two periods in the last quarter of a trial of
length T) to 0.95 of the Nyquist rate (of the controller's ticks, or of the grid).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import FloatArray, IndexArray

#: Frequencies the gain is estimated at, by default.
DEFAULT_FREQUENCIES = 24


@dataclass(frozen=True)
class FrequencyGain:
    """A trial-to-trial map's gain on sinusoids, per frequency.

    Attributes:
        frequencies: (n_f,) [Hz], increasing.
        gains: (n_f,) the largest singular value of the map's nv x nv response there.
    """

    frequencies: FloatArray
    gains: FloatArray

    @property
    def band(self) -> tuple[float, float] | None:
        """[f_lo, f_hi] [Hz]: the lowest and highest frequency with a gain > 1, or None."""
        above = np.flatnonzero(self.gains > 1.0)
        if not above.size:
            return None
        return float(self.frequencies[above[0]]), float(self.frequencies[above[-1]])

    @property
    def peak(self) -> tuple[float, float]:
        """(frequency [Hz], gain) of the largest gain."""
        k = int(np.argmax(self.gains))
        return float(self.frequencies[k]), float(self.gains[k])

    def to_dict(self) -> dict[str, object]:
        """JSON-able form."""
        return {
            "frequencies_hz": self.frequencies.tolist(),
            "gains": self.gains.tolist(),
            "band_hz": None if self.band is None else list(self.band),
        }


def default_frequencies(t: FloatArray, nyquist: float, count: int) -> FloatArray:
    """(count,) log-spaced frequencies [Hz] from 8 / T to 0.95 ``nyquist``."""
    span = float(t[-1] - t[0])
    low = min(8.0 / span, 0.5 * nyquist)
    return np.geomspace(low, 0.95 * nyquist, count)


def frequency_gain(
    apply_map: Callable[[FloatArray], FloatArray],
    t: FloatArray,
    rows: IndexArray,
    nv: int,
    frequencies: FloatArray,
) -> FrequencyGain:
    """The gain of the map A on sinusoids at each frequency (see the module).

    Args:
        apply_map: A on feedforward samples, (n_steps, nv, c) -> (n_steps, nv, c), zero
            outside ``rows``.
        t: (n_steps,) the grid [s].
        rows: the feedforward samples A acts on (indices into t).
        nv: joints.
        frequencies: (n_f,) [Hz].

    Returns:
        The gains per frequency.
    """
    n = t.size
    window = rows[t[rows] >= t[-1] - 0.25 * (t[-1] - t[0])]
    columns = []
    for f in frequencies:
        phase = 2.0 * np.pi * f * t[rows]
        for part in (np.cos(phase), np.sin(phase)):
            for j in range(nv):
                v = np.zeros((n, nv))
                v[rows, j] = part
                columns.append(v)
    response = apply_map(np.stack(columns, axis=2))
    gains = np.empty(len(frequencies))
    for i, f in enumerate(frequencies):
        block = response[:, :, 2 * nv * i : 2 * nv * (i + 1)]
        y = block[:, :, :nv] + 1j * block[:, :, nv:]  # the response to exp(i w t) per joint
        basis = np.exp(-2j * np.pi * f * t[window])
        h = np.einsum("k,kab->ab", basis, y[window]) / window.size  # (nv out, nv in)
        gains[i] = float(np.linalg.norm(h, 2))
    return FrequencyGain(frequencies=np.asarray(frequencies, dtype=np.float64), gains=gains)


__all__ = ["DEFAULT_FREQUENCIES", "FrequencyGain", "default_frequencies", "frequency_gain"]
