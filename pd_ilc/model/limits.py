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
from collections.abc import Sequence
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


def check_joint_bounds(
    names: Sequence[str] | None,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    velocity: ArrayLike | None = None,
) -> tuple[FloatArray | None, FloatArray | None, FloatArray | None]:
    """Position and velocity bounds checked joint by joint (a constrained update's limits).

    Args:
        names: the joints' names (for the messages), or None (``"joint 0"``, ...).
        lower: scalar or (nv,) lower position bounds [rad or m], or None.
        upper: scalar or (nv,) upper position bounds [rad or m], or None (with ``lower``).
        velocity: scalar or (nv,) speed bounds [rad/s or m/s], or None.

    Returns:
        (lower, upper, velocity) as read-only 1-d arrays (None where not given).

    Raises:
        ConfigError: a bound is not finite, a lower bound is not below its upper one, or a
            speed bound is not positive (the message names the joint, the value and the
            fix); ``.name`` is the offending argument.
    """
    out: list[FloatArray | None] = []
    for value, what in ((lower, "position_lower"), (upper, "position_upper")):
        out.append(None if value is None else _bound_array(value, what))
    if (out[0] is None) != (out[1] is None):
        raise ConfigError(
            "lower and upper position limits are given together (one is None); give both, "
            "or neither",
            name="position_lower" if out[0] is None else "position_upper",
            value=None,
        )
    if out[0] is not None and out[1] is not None:
        try:
            lo, hi = np.broadcast_arrays(out[0], out[1])
        except ValueError as exc:
            raise ConfigError(
                f"the lower position limits {out[0].tolist()} and the upper ones "
                f"{out[1].tolist()} have different lengths; give one of each per joint",
                name="position_limits",
                value=[out[0].tolist(), out[1].tolist()],
            ) from exc
        joint = _joint_names(names, lo.size)
        for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist(), strict=True)):
            if not (np.isfinite(a) and np.isfinite(b)):
                raise ConfigError(
                    f"joint {joint[i]!r} has a non-finite position limit [{a}, {b}] [rad or "
                    "m]; give finite limits for every joint (a continuous joint: a range "
                    "wider than its motion)",
                    name="position_limits",
                    value=[a, b],
                )
            if not a < b:
                raise ConfigError(
                    f"joint {joint[i]!r} has position limits reversed or empty: lower {a} >= "
                    f"upper {b} [rad or m]; give the lower limit first, below the upper",
                    name="position_limits",
                    value=[a, b],
                )
        out = [frozen(lo.copy()), frozen(hi.copy())]
    v = None
    if velocity is not None:
        v = _bound_array(velocity, "velocity_limit")
        joint = _joint_names(names, v.size)
        for i, x in enumerate(v.tolist()):
            if not (np.isfinite(x) and x > 0):
                raise ConfigError(
                    f"joint {joint[i]!r} has velocity limit {x} [rad/s or m/s]; give a "
                    "positive, finite speed bound for every joint",
                    name="velocity_limits",
                    value=x,
                )
        v = frozen(v)
    return out[0], out[1], v


def _bound_array(value: ArrayLike, name: str) -> FloatArray:
    try:
        arr = np.atleast_1d(np.array(value, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{name} must be numbers, one per joint, got {value!r}", name=name, value=value
        ) from exc
    if arr.ndim != 1:
        raise ConfigError(
            f"{name} must be a scalar or one value per joint, got shape {arr.shape}",
            name=name,
            value=arr.tolist(),
        )
    return arr


def _joint_names(names: Sequence[str] | None, n: int) -> tuple[str, ...]:
    if names is not None and len(names) == n:
        return tuple(names)
    return tuple(f"joint {i}" for i in range(n))


def urdf_position_limits(robot: RobotModel) -> tuple[FloatArray, FloatArray]:
    """The URDF's position limits as a constrained update's bounds.

    Returns:
        (lower (nv,), upper (nv,)) read-only [rad or m].

    Raises:
        ConfigError: a joint has no finite position limits in its URDF (a continuous
            joint); give the limits per joint then.
    """
    lower, upper = robot.position_limits
    bad = [
        name
        for name, a, b in zip(robot.joint_names, lower, upper, strict=True)
        if not (np.isfinite(a) and np.isfinite(b) and a < b)
    ]
    if bad:
        raise ConfigError(
            f"joints {bad} of {robot.name} have no finite position limits in the URDF (got "
            f"lower {lower.tolist()}, upper {upper.tolist()}); give position_limits = "
            f"{{ lower = [...], upper = [...] }} with {robot.nv} values each instead",
            name="position_limits",
            value=bad,
        )
    return frozen(lower.copy()), frozen(upper.copy())


def urdf_velocity_limit(robot: RobotModel) -> FloatArray:
    """The URDF's velocity limits as a constrained update's speed bounds.

    Returns:
        (nv,) read-only [rad/s or m/s].

    Raises:
        ConfigError: a joint has no positive velocity limit in its URDF (0 is
            Pinocchio's "none given"); give the bounds per joint then.
    """
    limit = robot.velocity_limit
    bad = [
        name
        for name, x in zip(robot.joint_names, limit, strict=True)
        if not (np.isfinite(x) and x > 0)
    ]
    if bad:
        raise ConfigError(
            f"joints {bad} of {robot.name} have no positive velocity limit in the URDF (got "
            f"{limit.tolist()}); give velocity_limits as {robot.nv} values [rad/s] instead",
            name="velocity_limits",
            value=bad,
        )
    return frozen(limit.copy())


def check_motion_in_bounds(
    names: Sequence[str],
    t: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    *,
    lower: FloatArray | None,
    upper: FloatArray | None,
    velocity: FloatArray | None,
    what: str,
    fix: str,
) -> None:
    """Raise unless the motion (q, dq) stays within the bounds at every sample.

    Args:
        names: the joints' names.
        t: (n_steps,) the times [s].
        q: (n_steps, nv) the positions [rad or m].
        dq: (n_steps, nv) the velocities [rad/s or m/s].
        lower: (nv,) lower position bounds, or None (with ``upper``).
        upper: (nv,) upper position bounds, or None.
        velocity: (nv,) speed bounds, or None.
        what: what the motion is, for the message (``"the desired trajectory"``).
        fix: how to fix it, for the message.

    Raises:
        ConfigError: the first joint whose motion leaves a bound, named with the time and
            the value where it goes furthest, and the bound.
    """
    times = np.atleast_1d(np.asarray(t, dtype=np.float64))
    qs = np.atleast_2d(np.asarray(q, dtype=np.float64))
    dqs = np.atleast_2d(np.asarray(dq, dtype=np.float64))
    for j, name in enumerate(names):
        checks = []
        if lower is not None and upper is not None:
            checks.append((lower[j] - qs[:, j], qs[:, j], "position", "lower", lower[j], "rad"))
            checks.append((qs[:, j] - upper[j], qs[:, j], "position", "upper", upper[j], "rad"))
        if velocity is not None:
            checks.append(
                (np.abs(dqs[:, j]) - velocity[j], dqs[:, j], "velocity", "", velocity[j], "rad/s")
            )
        for excess, value, kind, side, bound, unit in checks:
            if np.any(excess > 0):
                k = int(np.argmax(excess))
                bound_name = f"{side} {kind} limit" if side else f"{kind} limit +-"
                raise ConfigError(
                    f"{what} leaves the {kind} limits at joint {name!r}: {kind} "
                    f"{float(value[k]):.6g} {unit} at t = {float(times[k]):.6g} s, beyond its "
                    f"{bound_name} {float(bound):.6g} {unit}; {fix}",
                    name=f"{kind}_limits",
                    value=float(value[k]),
                )
