"""What a trial records, and its time grid: the types below the simulator.

This module depends on nothing else of the simulator: laws, histories and result folders
use :class:`TrialResult` as data, whichever integrator produced it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_finite, check_shape, positive_float
from ..errors import ConfigError
from ..model.controller import JointController


@dataclass(frozen=True)
class TrialResult:
    """What one trial recorded on the output grid (all arrays read-only, time-major).

    Attributes:
        t: (n_steps,) [s].
        q: (n_steps, nv) joint coordinates [rad].
        dq: (n_steps, nv) velocities [rad/s].
        e: (n_steps, nv) true position error qd - q [rad].
        de: (n_steps, nv) true velocity error qd' - q' [rad/s].
        torque: (n_steps, nv) applied torque [N m] (before the disturbance):
            T = sat(Kp e_m + Kd e_m' + Tff), with e_m the *measured* error, to be replayed
            by the next trial.
        n_steps_taken: integrator steps, counting sub-steps of halved intervals.
        max_error_ratio: largest accepted local error estimate over its tolerance (<= 1).
        q_noise: (n_steps, nv) measurement noise on q the controller saw [rad], or None.
        dq_noise: (n_steps, nv) measurement noise on q' [rad/s], or None.
        controller: the arm's sampled controller the trial ran under (a ``hold = "zoh"``
            :class:`~pd_ilc.model.controller.JointController`), or None for the continuous
            PD. With it, ``torque`` row k is the torque read ``delay`` ticks before and
            held, so the feedforward it delivered is recovered by shifting (see
            :func:`pd_ilc.ilc.laws.base.previous_feedforward`).
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    e: FloatArray
    de: FloatArray
    torque: FloatArray
    n_steps_taken: int
    max_error_ratio: float
    q_noise: FloatArray | None = None
    dq_noise: FloatArray | None = None
    controller: JointController | None = None

    @property
    def e_measured(self) -> FloatArray:
        """(n_steps, nv) the position error as measured: qd - (q + noise) [rad]."""
        return self.e if self.q_noise is None else self.e - self.q_noise

    @property
    def de_measured(self) -> FloatArray:
        """(n_steps, nv) the velocity error as measured [rad/s]."""
        return self.de if self.dq_noise is None else self.de - self.dq_noise


def time_grid(duration: float, dt: float) -> FloatArray:
    """Output grid 0, dt, ..., duration [s]; ``duration`` must be a multiple of ``dt``."""
    duration = positive_float(duration, "duration")
    dt = positive_float(dt, "dt")
    n = round(duration / dt)
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise ConfigError(
            f"duration {duration} s is not a whole multiple of dt = {dt} s; "
            "choose dt that divides the duration",
            name="dt",
            value=dt,
        )
    return np.linspace(0.0, duration, n + 1)


def check_grid(t: ArrayLike) -> FloatArray:
    """The output grid as a checked float array (increasing, at least two times)."""
    grid = check_finite(check_shape(as_float_array(t, "t"), (None,), "t"), "t")
    if grid.size < 2 or np.any(np.diff(grid) <= 0):
        raise ConfigError(
            "t must be an increasing grid of at least two times", name="t", value=grid
        )
    return grid
