"""Desired trajectories qd(t) with their first two time derivatives.

Every trajectory follows one protocol, :class:`Trajectory`: ``evaluate(t)`` takes a time
vector ``t: (n_t,)`` [s] and returns ``(qd, dqd, ddqd)``, each ``(n_t, nv)`` (time-major)
in joint coordinates [rad or m], [rad/s], [rad/s^2]. The paper's assumption 1 asks qd to be
three times differentiable; the classes here are smooth (C-infinity).

This module holds the protocol, :func:`sample` (a trajectory on a time grid, checked) and
the analytic trajectories; point-to-point motions and splines are in
:mod:`pd_ilc.model.splines`, CSV files in :mod:`pd_ilc.model.csv_trajectory`, and both are
importable from here too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_argument
from .._validation import (
    FloatArray,
    as_float_array,
    check_finite,
    check_shape,
    frozen,
    positive_int,
)
from ..errors import ConfigError, NonFiniteError, ShapeError
from ._time import as_time
from .csv_trajectory import load_csv_trajectory
from .splines import Quintic, SplineTrajectory, derivative_jumps, minimum_jerk

__all__ = [
    "AnalyticTrajectory",
    "Quintic",
    "SplineTrajectory",
    "SumOfSines",
    "TimeFunction",
    "Trajectory",
    "TrajectorySamples",
    "check_derivatives",
    "derivative_jumps",
    "load_csv_trajectory",
    "minimum_jerk",
    "paper_trajectory",
    "sample",
]

TimeFunction = Callable[[FloatArray], ArrayLike]


@runtime_checkable
class Trajectory(Protocol):
    """A desired joint trajectory of ``nv`` joint coordinates."""

    @property
    def nv(self) -> int:
        """Number of joint coordinates."""
        ...

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at times ``t: (n_t,)``, each (n_t, nv)."""
        ...


@dataclass(frozen=True)
class SumOfSines:
    """qd_i(t) = offset_i + sum_k amplitude_ik sin(frequency_ik t + phase_ik).

    Args:
        amplitudes: (nv, n_terms) [rad or m].
        frequencies: (nv, n_terms) angular frequencies [rad/s].
        phases: (nv, n_terms) [rad]; default zeros.
        offsets: (nv,) [rad or m]; default zeros.
    """

    amplitudes: ArrayLike
    frequencies: ArrayLike
    phases: ArrayLike | None = None
    offsets: ArrayLike | None = None
    nv: int = field(init=False)

    def __post_init__(self) -> None:
        amp = check_finite(as_float_array(self.amplitudes, "amplitudes"), "amplitudes")
        if amp.ndim == 1:
            amp = amp[:, None]
        check_shape(amp, (None, None), "amplitudes")
        nv, n_terms = amp.shape
        arrays = {"amplitudes": amp}
        for name, default in (("frequencies", None), ("phases", 0.0)):
            raw = getattr(self, name)
            if raw is None:
                raw = np.full((nv, n_terms), default)
            arr = check_finite(as_float_array(raw, name), name)
            if arr.ndim == 1:
                arr = arr[:, None]
            arrays[name] = check_shape(arr, (nv, n_terms), name)
        offsets = np.zeros(nv) if self.offsets is None else self.offsets
        off = check_shape(
            check_finite(as_float_array(offsets, "offsets"), "offsets"), (nv,), "offsets"
        )
        for name, arr in arrays.items():
            object.__setattr__(self, name, frozen(arr))
        object.__setattr__(self, "offsets", frozen(off))
        object.__setattr__(self, "nv", nv)

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t: (n_t,)``, each (n_t, nv)."""
        time = as_time(t)
        # __post_init__ made every field a (nv, n_terms) or (nv,) float array.
        amp = np.asarray(self.amplitudes)
        w = np.asarray(self.frequencies)
        phi = np.asarray(self.phases)
        arg = time[:, None, None] * w[None] + phi[None]  # (n_t, nv, n_terms)
        s, c = np.sin(arg), np.cos(arg)
        q = np.asarray(self.offsets)[None] + (amp[None] * s).sum(axis=2)
        dq = (amp[None] * w[None] * c).sum(axis=2)
        ddq = -(amp[None] * w[None] ** 2 * s).sum(axis=2)
        return q, dq, ddq


@dataclass(frozen=True)
class AnalyticTrajectory:
    """A trajectory from three user callables of time.

    Args:
        position: ``f(t: (n_t,)) -> (n_t, nv)`` [rad or m].
        velocity: its first derivative [rad/s].
        acceleration: its second derivative [rad/s^2].
        nv: number of joint coordinates.

    The callables must be exact derivatives of one another; :func:`check_derivatives`
    tests that by finite differences.
    """

    position: TimeFunction
    velocity: TimeFunction
    acceleration: TimeFunction
    nv: int

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "acceleration"):
            if not callable(getattr(self, name)):
                raise ConfigError(
                    f"{name} must be a callable of time, got {getattr(self, name)!r}",
                    name=name,
                    value=getattr(self, name),
                )
        positive_int(self.nv, "nv")

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t: (n_t,)``, each (n_t, nv)."""
        time = as_time(t)
        out = []
        for name in ("position", "velocity", "acceleration"):
            value = np.asarray(getattr(self, name)(time), dtype=np.float64)
            if value.ndim == 1 and self.nv == 1:
                value = value[:, None]
            out.append(check_shape(value, (time.size, self.nv), f"trajectory {name}(t)"))
        return out[0], out[1], out[2]


def paper_trajectory() -> SumOfSines:
    """The paper's Section 5 reference: qd = [sin 3t, cos 3t] [rad]."""
    return SumOfSines(
        amplitudes=[[1.0], [1.0]], frequencies=[[3.0], [3.0]], phases=[[0.0], [np.pi / 2]]
    )


@dataclass(frozen=True)
class TrajectorySamples:
    """A trajectory sampled on a time grid (validated, read-only).

    Attributes:
        t: (n_steps,) [s], strictly increasing.
        q: (n_steps, nv) [rad or m].
        dq: (n_steps, nv) [rad/s].
        ddq: (n_steps, nv) [rad/s^2].
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray


def sample(trajectory: Trajectory, t: FloatArray, nv: int | None = None) -> TrajectorySamples:
    """Evaluate ``trajectory`` on ``t`` and check shapes and finiteness.

    Args:
        trajectory: any :class:`Trajectory`.
        t: (n_steps,) times [s].
        nv: the robot's number of joints, checked against the trajectory when given.

    Raises:
        ShapeError: the trajectory does not have nv joints.
        NonFiniteError: it is NaN or infinite somewhere (the message names the time).
    """
    check_argument(trajectory, "trajectory")
    time = as_time(t)
    if nv is not None and trajectory.nv != nv:
        raise ShapeError(
            f"the trajectory has {trajectory.nv} joints but the robot has {nv}; "
            "give one coordinate per robot degree of freedom",
            name="trajectory",
            value=trajectory.nv,
        )
    # Overflow or 0 * inf inside a trajectory is reported below, by time and joint, as a
    # NonFiniteError (not as a NumPy RuntimeWarning).
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        arrays = trajectory.evaluate(time)
    names = ("qd", "qd'", "qd''")
    for name, arr in zip(names, arrays, strict=True):
        check_shape(arr, (time.size, trajectory.nv), name)
        bad = ~np.isfinite(arr)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise _non_finite(name, float(time[k]), int(j), float(arr[k, j]))
    q, dq, ddq = (frozen(np.array(a, dtype=np.float64)) for a in arrays)
    return TrajectorySamples(t=frozen(time.copy()), q=q, dq=dq, ddq=ddq)


def _non_finite(name: str, time: float, joint: int, value: float) -> ConfigError:
    return NonFiniteError(
        f"the desired trajectory {name} is {value} at t = {time:g} s, joint {joint}; "
        "a trajectory must be finite (and three times differentiable) on the whole horizon",
        name=name,
        value=value,
    )


def check_derivatives(trajectory: Trajectory, t: FloatArray, step: float = 1e-5) -> float:
    """Largest mismatch between the given derivatives and central differences.

    Args:
        trajectory: the trajectory to check.
        t: (n_t,) times [s] at which to check.
        step: finite-difference step [s].

    Returns:
        max over t, joints and both derivatives of the absolute difference.
    """
    time = as_time(t)
    q_p, dq_p, _ = trajectory.evaluate(time + step)
    q_m, dq_m, _ = trajectory.evaluate(time - step)
    _, dq, ddq = trajectory.evaluate(time)
    err_v = np.abs((q_p - q_m) / (2 * step) - dq).max()
    err_a = np.abs((dq_p - dq_m) / (2 * step) - ddq).max()
    return float(max(err_v, err_a))
