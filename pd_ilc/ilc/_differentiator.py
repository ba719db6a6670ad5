"""The zero-phase differentiator of identification: a cubic Savitzky-Golay filter (private).

:func:`savgol_window` chooses the window for a bandwidth; :func:`savgol` gives the
smoother's and the differentiator's coefficients; :func:`filter_at` applies them at the
samples a fit uses only; :func:`integral` is the cumulative integral the differentiator
takes (so that q'' = G(q') and the torque, G(integral of tau), pass through one filter).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from .._validation import FloatArray, frozen
from ..errors import ConfigError

#: The Savitzky-Golay filter's polynomial order (cubic: exact for the local jerk).
POLYORDER = 3


@functools.lru_cache(maxsize=64)
def savgol_window(bandwidth: float, dt: float) -> tuple[int, float]:
    """The shortest cubic Savitzky-Golay window whose -3 dB bandwidth is <= ``bandwidth``.

    Args:
        bandwidth: the largest bandwidth wanted [Hz].
        dt: the grid step [s].

    Returns:
        (window [samples, odd], its -3 dB bandwidth [Hz]).

    Raises:
        ConfigError: the bandwidth is at or above the grid's Nyquist frequency, or so low
            that the window would exceed 10^5 samples.
    """
    from scipy.signal import freqz, savgol_coeffs

    nyquist = 0.5 / dt
    if bandwidth >= 0.5 * nyquist:
        raise ConfigError(
            f"bandwidth {bandwidth:g} Hz is not below half the grid's Nyquist frequency "
            f"({nyquist:g} Hz at dt = {dt:g} s); choose a lower bandwidth",
            name="bandwidth",
            value=bandwidth,
        )
    for window in range(POLYORDER + 2 + (POLYORDER + 1) % 2, 100_001, 2):
        freq, response = freqz(savgol_coeffs(window, POLYORDER), worN=4096, fs=1.0 / dt)
        below = np.nonzero(np.abs(response) < 2.0**-0.5)[0]
        cutoff = float(freq[below[0]]) if below.size else nyquist
        if cutoff <= bandwidth:
            return window, cutoff
    raise ConfigError(  # pragma: no cover - 1e5 samples at any sane rate
        f"bandwidth {bandwidth:g} Hz needs a window of more than 100000 samples at dt = "
        f"{dt:g} s; choose a higher bandwidth",
        name="bandwidth",
        value=bandwidth,
    )


def integral(x: FloatArray, dt: float) -> FloatArray:
    """The cumulative trapezoid integral of ``x`` (n, nv) along time, from 0 [unit s]."""
    steps = 0.5 * dt * (x[1:] + x[:-1])
    return np.vstack([np.zeros((1, x.shape[1])), np.cumsum(steps, axis=0)])


@functools.lru_cache(maxsize=16)
def savgol(window: int, dt: float) -> tuple[FloatArray, FloatArray]:
    """The cubic Savitzky-Golay smoother and differentiator [1/s] of ``window`` samples."""
    from scipy.signal import savgol_coeffs

    smooth = savgol_coeffs(window, POLYORDER, use="dot")
    derivative = savgol_coeffs(window, POLYORDER, deriv=1, delta=dt, use="dot")
    return frozen(np.asarray(smooth)), frozen(np.asarray(derivative))


def filter_at(x: FloatArray, coefficients: FloatArray, used: NDArray[np.intp]) -> FloatArray:
    """The filter ``coefficients`` applied to ``x`` (n, nv) at the samples ``used`` only.

    Each used sample is at least half a window from either end, so no edge rule is needed;
    filtering the samples the fit uses, not all, is what keeps identification fast.
    """
    half = coefficients.size // 2
    windows = x[used[:, None] + np.arange(-half, half + 1)]  # (n_used, window, nv)
    result: FloatArray = np.einsum("w,uwj->uj", coefficients, windows)
    return result


__all__ = ["POLYORDER", "filter_at", "integral", "savgol", "savgol_window"]
