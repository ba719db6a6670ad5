"""Joint limits from the URDF: checks of the desired motion, and torque saturation.

Position and velocity limits are checked against the *desired* trajectory before a run
(:func:`check_trajectory_limits`): a motion that leaves the joint range, or asks for more
speed than the URDF allows, is a configuration error (or a :class:`LimitWarning`) that
names the joint, the time and the value. Effort limits act in the plant as an optional
saturation of the applied torque (:func:`effort_torque_limit` gives the vector that
:func:`pd_ilc.ilc.engine.run_ilc` takes as ``torque_limit``).

A limit the URDF leaves unset is not checked: infinite position limits (continuous
joints) and velocity limits of 0 (Pinocchio's value for "none given").
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, frozen
from ..errors import ConfigError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample

_ACTIONS = ("error", "warn", "ignore")


class LimitWarning(UserWarning):
    """The desired trajectory leaves a URDF limit (with ``on_violation="warn"``)."""


@dataclass(frozen=True)
class LimitViolation:
    """The worst excursion of one joint beyond one limit.

    Attributes:
        joint: the joint's name.
        kind: ``"lower position"``, ``"upper position"`` or ``"velocity"``.
        time: when the excursion is largest [s].
        value: the desired position [rad or m] or velocity [rad/s or m/s] there.
        limit: the URDF limit it exceeds (same unit).
    """

    joint: str
    kind: str
    time: float
    value: float
    limit: float

    def __str__(self) -> str:
        if self.kind == "velocity":
            what, shown, unit = "|qd'|", abs(self.value), "rad/s (or m/s)"
        else:
            what, shown, unit = "qd", self.value, "rad (or m)"
        return (
            f"joint {self.joint!r}: desired {what} = {shown:.6g} {unit} at t = {self.time:.6g} s "
            f"exceeds its URDF {self.kind} limit {self.limit:.6g}"
        )


def trajectory_limit_violations(
    robot: RobotModel, trajectory: Trajectory, t: ArrayLike, *, margin: float = 0.0
) -> tuple[LimitViolation, ...]:
    """Every joint limit the desired trajectory exceeds on the grid ``t``.

    Args:
        robot: the robot whose URDF limits apply.
        trajectory: the desired motion.
        t: (n_steps,) the trial's time grid [s].
        margin: a fraction in [0, 1) of each limit kept free (0.05: stay within 95 %
            of the velocity limit and 5 % of the range away from the position limits).

    Returns:
        One :class:`LimitViolation` per joint and limit exceeded (the worst time), in
        joint order; empty if the motion is within limits.
    """
    if not 0.0 <= margin < 1.0:
        raise ConfigError(f"margin must be in [0, 1), got {margin!r}", name="margin", value=margin)
    samples = sample(trajectory, np.asarray(t, dtype=np.float64), nv=robot.nv)
    lower, upper = robot.position_limits
    span = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
    lower = lower + margin * span
    upper = upper - margin * span
    vmax = robot.velocity_limit * (1.0 - margin)
    out: list[LimitViolation] = []
    for j, name in enumerate(robot.joint_names):
        q, dq = samples.q[:, j], samples.dq[:, j]
        if np.isfinite(lower[j]) and np.any(q < lower[j]):
            k = int(np.argmin(q))
            out.append(
                LimitViolation(
                    name, "lower position", float(samples.t[k]), float(q[k]), float(lower[j])
                )
            )
        if np.isfinite(upper[j]) and np.any(q > upper[j]):
            k = int(np.argmax(q))
            out.append(
                LimitViolation(
                    name, "upper position", float(samples.t[k]), float(q[k]), float(upper[j])
                )
            )
        if np.isfinite(vmax[j]) and vmax[j] > 0 and np.any(np.abs(dq) > vmax[j]):
            k = int(np.argmax(np.abs(dq)))
            out.append(
                LimitViolation(name, "velocity", float(samples.t[k]), float(dq[k]), float(vmax[j]))
            )
    return tuple(out)


def check_trajectory_limits(
    robot: RobotModel,
    trajectory: Trajectory,
    t: ArrayLike,
    *,
    on_violation: str = "error",
    margin: float = 0.0,
) -> tuple[LimitViolation, ...]:
    """Check the desired trajectory against the URDF's position and velocity limits.

    Args:
        robot: the robot.
        trajectory: the desired motion.
        t: (n_steps,) the trial's time grid [s].
        on_violation: ``"error"`` (raise), ``"warn"`` (a :class:`LimitWarning` per
            violation) or ``"ignore"``.
        margin: see :func:`trajectory_limit_violations`.

    Returns:
        The violations (empty when within limits).

    Raises:
        ConfigError: with ``on_violation="error"``, if a limit is exceeded; the message
            names every joint, time and value, and ``.name`` is the first joint.
    """
    if on_violation not in _ACTIONS:
        raise ConfigError(
            f"on_violation must be one of {_ACTIONS}, got {on_violation!r}",
            name="on_violation",
            value=on_violation,
        )
    found = trajectory_limit_violations(robot, trajectory, t, margin=margin)
    if found and on_violation == "error":
        lines = "; ".join(str(v) for v in found)
        raise ConfigError(
            f"the desired trajectory leaves the limits of {robot.name}: {lines}; slow the "
            "motion down or move it inside the joint range (or check with on_violation='warn')",
            name=found[0].joint,
            value=found[0].value,
        )
    if on_violation == "warn":
        for v in found:
            warnings.warn(str(v), LimitWarning, stacklevel=2)
    return found


def effort_torque_limit(robot: RobotModel, *, scale: float = 1.0) -> FloatArray:
    """The URDF's effort limits as a torque saturation for ``run_ilc(torque_limit=...)``.

    Args:
        robot: the robot.
        scale: a factor on every limit (e.g. 0.8 to keep a reserve).

    Returns:
        (nv,) read-only limits [N m or N].

    Raises:
        ConfigError: a joint has no positive effort limit in its URDF (the message names
            it); give ``torque_limit`` explicitly then.
    """
    if not np.isfinite(scale) or scale <= 0:
        raise ConfigError(f"scale must be positive, got {scale!r}", name="scale", value=scale)
    limit = robot.effort_limit * float(scale)
    bad = [
        n for n, x in zip(robot.joint_names, limit, strict=True) if not (np.isfinite(x) and x > 0)
    ]
    if bad:
        raise ConfigError(
            f"joints {bad} of {robot.name} have no positive effort limit in the URDF "
            f"(got {robot.effort_limit.tolist()}); give torque_limit as a vector of {robot.nv} "
            "values [N m] instead",
            name="torque_limit",
            value=bad,
        )
    return frozen(np.array(limit))
