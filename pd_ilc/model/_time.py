"""Time vectors and joint vectors as the trajectories take them (validated float arrays)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_finite, check_shape


def as_time(t: ArrayLike) -> FloatArray:
    """A finite (n_t,) float time vector [s] (a scalar becomes one time)."""
    time = np.atleast_1d(as_float_array(t, "t"))
    check_shape(time, (None,), "t")
    check_finite(time, "t")
    return time


def joint_vector(value: ArrayLike, name: str, nv: int | None = None) -> FloatArray:
    """A finite (nv,) float vector of joint values; ``nv=None`` accepts any length."""
    array = check_finite(as_float_array(value, name), name)
    array = np.atleast_1d(array)
    check_shape(array, (nv,), name)
    return array
