"""Feasible commands: the nearest feedforward within a torque limit and a rate bound.

A real arm takes a feedforward ``u`` (n_steps, nv) [N m] only within its torque limits
``|u_k| <= limit`` and a bound on how fast it changes, ``|u_{k+1} - u_k| <= rate dt_k``.
Clipping sample by sample keeps the first and can break the second (a clipped edge is a
step); :func:`project_command` instead returns, joint by joint, the signal nearest to ``u``
in the 2-norm that meets both,

    min_x ||x - u||^2   subject to   |x_k| <= limit,   |x_{k+1} - x_k| <= rate dt_k,

a strictly convex QP with one variable per sample and a banded constraint matrix, solved
by Clarabel (``clarabel``, the ``qp`` extra) and polished on its active set to the exact
optimum there (:mod:`pd_ilc.ilc._qp`). Measured on one 5000-sample joint: Clarabel 0.045
s, OSQP 0.10 s (bounds met to 4e-9), ProxQP (sparse) 0.12 s; after the polish the result
meets the bounds to rounding, so a hardware check accepts it. A final clip and forward
rate pass remove that rounding. A command that already meets both bounds is returned
unchanged, without the solver.

The command may be pinned at its ends (``start``, ``end``: e.g. the torque that holds the
arm at rest against gravity where the trial begins and ends); a pin beyond the limit, or
two pins further apart than the rate bound can go in the trial's time, leave no feasible
command: :class:`~pd_ilc.errors.ConfigError` names the joint, the value and the fix.
``before`` is the value the command's channel holds before ``t[0]`` (a real arm's
feedforward is zero before its trial starts): the step from it to the first sample is
bounded like any other, over the grid's first interval.

A rate bound can also be too low for the motion itself: a command that starts from
``before`` stays within ``|before| + rate (t - t[0] + dt)`` of zero, and where that is below
the torque the motion needs at every time of the trial, no command within the bound gives
the motion what it needs anywhere (:func:`least_torque_rate`,
:func:`check_rate_reaches`: the ``ConfigError`` names the joint, the rate needed against
the rate given, and the fix).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_finite, check_shape, frozen
from ..errors import ConfigError
from ._qp import solve_qp

if TYPE_CHECKING:
    pass


#: Relative tolerance of the bounds' tests (a value this close to a bound is on it).
ON_BOUND = 1e-9


@dataclass(frozen=True)
class Projection:
    """A feedforward made feasible, and what the projection changed.

    Attributes:
        command: (n_steps, nv) the feasible feedforward [N m] (read-only).
        moved: (nv,) the largest change of each joint's samples [N m] (0: untouched).
        distance: (nv,) the 2-norm of each joint's change [N m].
        at_limit: (nv,) samples of each joint on the torque limit.
        at_rate: (nv,) grid intervals of each joint on the rate bound (with ``before``,
            the step into the first sample counts as one).
    """

    command: FloatArray
    moved: FloatArray
    distance: FloatArray
    at_limit: tuple[int, ...]
    at_rate: tuple[int, ...]

    @property
    def changed(self) -> bool:
        """Whether the projection moved any sample."""
        return bool(np.any(self.moved > 0.0))

    def note(self, joint_names: Sequence[str]) -> str:
        """What the projection changed, joint by joint ("" if nothing)."""
        return "; ".join(
            f"{name} projected by up to {self.moved[i]:.6g} N m (2-norm {self.distance[i]:.6g} "
            f"N m; {self.at_limit[i]} samples on the limit, {self.at_rate[i]} steps on the "
            "rate bound)"
            for i, name in enumerate(joint_names)
            if self.moved[i] > 0.0
        )


def _per_joint(value: ArrayLike, nv: int, name: str, unit: str) -> FloatArray:
    arr = check_finite(as_float_array(value, name), name)
    arr = np.broadcast_to(arr, (nv,)).copy() if arr.ndim == 0 else arr
    check_shape(arr, (nv,), name)
    if np.any(arr <= 0):
        i = int(np.argmax(arr <= 0))
        raise ConfigError(
            f"{name} must be positive and finite for every joint [{unit}], got {arr[i]:g} "
            f"for joint {i}; give a positive bound",
            name=name,
            value=float(arr[i]),
        )
    return arr


def _pin(value: ArrayLike | None, nv: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    arr = check_finite(as_float_array(value, name), name)
    return check_shape(np.broadcast_to(arr, (nv,)).copy(), (nv,), name)


def _check_pins(
    start: FloatArray | None,
    end: FloatArray | None,
    limit: FloatArray,
    reach: FloatArray,
    names: Sequence[str],
) -> None:
    """Raise where the pins leave no feasible command."""
    for pin, where in ((start, "start"), (end, "end")):
        if pin is None:
            continue
        over = np.abs(pin) > limit * (1 + ON_BOUND)
        if over.any():
            i = int(np.argmax(over))
            raise ConfigError(
                f"the command must {where} at {pin[i]:.6g} N m on joint {names[i]!r}, beyond "
                f"its torque limit {limit[i]:.6g} N m, so no command meets the limit; raise "
                "the torque limit or start the trial where the arm needs less torque",
                name=f"{where}",
                value=float(pin[i]),
            )
    if start is not None and end is not None:
        far = np.abs(end - start) > reach * (1 + ON_BOUND)
        if far.any():
            i = int(np.argmax(far))
            raise ConfigError(
                f"the command must go from {start[i]:.6g} to {end[i]:.6g} N m on joint "
                f"{names[i]!r}, but its rate bound reaches only {reach[i]:.6g} N m in the "
                "time between them, so no command meets the rate bound; raise the rate bound "
                "or lengthen the trial",
                name="max_torque_rate",
                value=float(abs(end[i] - start[i])),
            )


def feasible(
    u: FloatArray,
    t: FloatArray,
    limit: FloatArray,
    rate: FloatArray,
    before: FloatArray | None = None,
) -> bool:
    """Whether ``u`` (n, nv) meets ``|u| <= limit`` and ``|du/dt| <= rate`` on the grid ``t``.

    With ``before`` (nv,), the step from it to ``u[0]`` is bounded over ``t[1] - t[0]`` too.
    """
    dt = np.diff(t)[:, None]
    ok = bool(
        np.all(np.abs(u) <= limit * (1 + ON_BOUND))
        and np.all(np.abs(np.diff(u, axis=0)) <= rate * dt * (1 + ON_BOUND))
    )
    if before is not None:
        ok = ok and bool(np.all(np.abs(u[0] - before) <= rate * dt[0] * (1 + ON_BOUND)))
    return ok


def first_violation(
    u: FloatArray,
    t: FloatArray,
    limit: FloatArray,
    rate: FloatArray,
    joint_names: Sequence[str],
    before: FloatArray | None = None,
) -> str:
    """Where ``u`` (n, nv) first breaks a bound of :func:`feasible`, in words ("" if nowhere).

    The torque limit first (its earliest sample), then the step from ``before``, then the
    rate between samples (its earliest step).
    """
    dt = np.diff(t)
    over = np.abs(u) > limit * (1 + ON_BOUND)
    if over.any():
        k, i = (int(x) for x in np.argwhere(over)[0])
        return (
            f"{joint_names[i]} needs {u[k, i]:.6g} N m at t = {t[k]:.6g} s, beyond its torque "
            f"limit {float(limit[i]):.6g} N m"
        )
    if before is not None:
        start = np.abs(u[0] - before) / dt[0]
        fast = start > rate * (1 + ON_BOUND)
        if fast.any():
            i = int(np.argmax(fast))
            return (
                f"{joint_names[i]} needs {u[0, i]:.6g} N m at t = {t[0]:.6g} s, from "
                f"{float(before[i]):.6g} N m before it: {start[i]:.6g} N m/s, beyond the rate "
                f"bound {float(rate[i]):.6g} N m/s"
            )
    speed = np.abs(np.diff(u, axis=0)) / dt[:, None]
    fast = speed > rate * (1 + ON_BOUND)
    if fast.any():
        k, i = (int(x) for x in np.argwhere(fast)[0])
        return (
            f"{joint_names[i]} needs {speed[k, i]:.6g} N m/s between t = {t[k]:.6g} and "
            f"{t[k + 1]:.6g} s, beyond the rate bound {float(rate[i]):.6g} N m/s"
        )
    return ""


def _rounded_up(value: float, digits: int = 4) -> float:
    """``value`` rounded up at ``digits`` significant digits (a bound that suffices)."""
    if value <= 0.0:
        return 0.0
    scale = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    return math.ceil(value / scale - 1e-9) * scale


def least_torque_rate(
    need: ArrayLike, t: ArrayLike, before: ArrayLike | None = None
) -> FloatArray:
    """(nv,) the lowest rate bound [N m/s] under which a command meets ``need`` somewhere.

    A command that holds ``before`` (default zero) until ``t[0]`` and then changes by at
    most ``rate`` is at ``t_k`` within ``rate (t_k - t[0] + dt)`` of ``before`` (``dt`` the
    grid's first interval: the first sample is itself a step). It can give the motion the
    torque it needs at ``t_k`` only if ``rate >= |need_k - before| / (t_k - t[0] + dt)``;
    the least of these over the grid is the rate below which it can nowhere.

    Args:
        need: (n_steps, nv) the torque the motion needs [N m] (e.g. its inverse dynamics).
        t: (n_steps,) the grid [s], increasing, at least 2 samples.
        before: (nv,) the command's value before ``t[0]`` [N m]; default zero.
    """
    torque = np.asarray(need, dtype=np.float64)
    grid = np.asarray(t, dtype=np.float64)
    start = np.zeros(torque.shape[1]) if before is None else np.asarray(before, dtype=float)
    reach = grid - grid[0] + (grid[1] - grid[0])
    return np.asarray(np.min(np.abs(torque - start) / reach[:, None], axis=0))


def check_rate_reaches(
    need: ArrayLike,
    t: ArrayLike,
    max_torque_rate: ArrayLike,
    joint_names: Sequence[str],
    *,
    fix: str = "raise max_torque_rate",
) -> None:
    """Raise where no command from zero within the rate bound meets ``need`` anywhere.

    Args:
        need: (n_steps, nv) the torque the motion needs [N m].
        t: (n_steps,) the grid [s].
        max_torque_rate: scalar or (nv,) the bound [N m/s].
        joint_names: the joints, for the message.
        fix: where the bound is set, for the message (e.g. ``"raise [session]
            max_torque_rate"``).

    Raises:
        ConfigError: the first joint whose bound is below :func:`least_torque_rate`: its
            name, the torque it needs at the start, the rate needed and the rate given.
    """
    torque = np.asarray(need, dtype=np.float64)
    nv = torque.shape[1]
    rate = _per_joint(max_torque_rate, nv, "max_torque_rate", "N m/s")
    least = least_torque_rate(torque, t)
    short = rate < least
    if short.any():
        i = int(np.argmax(short))
        grid = np.asarray(t, dtype=np.float64)
        reach = rate[i] * (grid[-1] - grid[0] + grid[1] - grid[0])
        needed = _rounded_up(float(least[i]))
        raise ConfigError(
            f"no command meets the rate bound on joint {joint_names[i]!r}: the feedforward "
            f"starts from zero (nothing is added before the trial), and at {rate[i]:.4g} N m/s "
            "it stays below the torque the motion needs at every time of the trial "
            f"({torque[0, i]:.4g} N m at t = 0, where it holds the arm against gravity; "
            f"{np.abs(torque[:, i]).min():.4g} N m at least), reaching {reach:.4g} N m by its "
            f"end: it needs at least {needed:.4g} N m/s, {rate[i]:.4g} N m/s given (a bound "
            f"in N m/s); {fix} to at least {needed:.4g} N m/s",
            name="max_torque_rate",
            value=float(rate[i]),
        )


def project_command(
    feedforward: ArrayLike,
    t: ArrayLike,
    torque_limit: ArrayLike,
    max_torque_rate: ArrayLike,
    *,
    start: ArrayLike | None = None,
    end: ArrayLike | None = None,
    before: ArrayLike | None = None,
    joint_names: Sequence[str] | None = None,
) -> Projection:
    """The feedforward nearest to ``feedforward`` (2-norm per joint) within both bounds.

    Args:
        feedforward: (n_steps, nv) the command to make feasible [N m].
        t: (n_steps,) its grid [s], increasing.
        torque_limit: scalar or (nv,) ``|u| <= torque_limit`` [N m], positive.
        max_torque_rate: scalar or (nv,) ``|u_{k+1} - u_k| <= rate (t_{k+1} - t_k)``
            [N m/s], positive.
        start: (nv,) the value the command must take at t[0] [N m]; default free.
        end: (nv,) the value it must take at t[-1] [N m]; default free.
        before: (nv,) the value the command's channel holds before t[0] [N m] (e.g. zero:
            a real arm adds no feedforward before its trial); the step from it to the
            first sample is bounded over t[1] - t[0]. Default none (the first sample free).
        joint_names: the joints, for messages (default "0", "1", ...).

    Returns:
        The feasible command and what changed (:class:`Projection`).

    Raises:
        ConfigError (ShapeError, NonFiniteError): a bound that is not positive or not
            finite, a shape that does not match, or pins that leave no feasible command.
        MissingDependencyError: ``clarabel`` is not installed (``pip install
            "pd-ilc[qp]"``) and the command needs projecting.
    """
    u = check_finite(as_float_array(feedforward, "feedforward"), "feedforward")
    grid = check_finite(as_float_array(t, "t"), "t")
    if u.ndim != 2 or grid.ndim != 1 or u.shape[0] != grid.size or grid.size < 2:
        raise ConfigError(
            f"feedforward must be (n_steps, nv) on a grid t of n_steps >= 2 samples, got "
            f"{u.shape} and {grid.shape}",
            name="feedforward",
            value=u.shape,
        )
    nv = u.shape[1]
    dt = np.diff(grid)
    if np.any(dt <= 0):
        raise ConfigError("t must be increasing", name="t", value=grid.tolist()[:5])
    limit = _per_joint(torque_limit, nv, "torque_limit", "N m")
    rate = _per_joint(max_torque_rate, nv, "max_torque_rate", "N m/s")
    names = [str(i) for i in range(nv)] if joint_names is None else list(joint_names)
    first, last = _pin(start, nv, "start"), _pin(end, nv, "end")
    held = _pin(before, nv, "before")
    _check_pins(first, last, limit, rate * (grid[-1] - grid[0]), names)
    if held is not None:
        # The channel's value before t[0] is one more sample, pinned, a first interval
        # earlier: its step to the first sample is then bounded like the others.
        _check_pins(held, first, limit, rate * dt[0], names)
        u_ext, dt_ext = np.vstack([held, u]), np.concatenate([dt[:1], dt])
    else:
        u_ext, dt_ext = u, dt
    offset = 0 if held is None else 1
    grid_ext = np.concatenate([[0.0], np.cumsum(dt_ext)])
    ext = u_ext.copy()
    for i in range(nv):
        pins = [] if held is None else [(0, held[i])]
        required = [] if first is None else [(offset, first[i])]
        required += [] if last is None else [(u_ext.shape[0] - 1, last[i])]
        joint = u_ext[:, i : i + 1]
        # The value before t[0] is already its pin; the others are met only by the solver.
        if required or not feasible(joint, grid_ext, limit[i : i + 1], rate[i : i + 1]):
            ext[:, i] = _project_joint(u_ext[:, i], dt_ext, limit[i], rate[i], pins + required)
    out = ext[offset:]
    change = np.abs(out - u)
    on_limit = np.abs(out) >= limit * (1 - ON_BOUND)
    on_rate = np.abs(np.diff(ext, axis=0)) >= rate * dt_ext[:, None] * (1 - ON_BOUND)
    return Projection(
        command=frozen(out),
        moved=frozen(change.max(axis=0)),
        distance=frozen(np.sqrt(np.sum(change**2, axis=0))),
        at_limit=tuple(int(c) for c in on_limit.sum(axis=0)),
        at_rate=tuple(int(c) for c in on_rate.sum(axis=0)),
    )


def _project_joint(
    u: FloatArray, dt: FloatArray, limit: float, rate: float, pins: list[tuple[int, float]]
) -> FloatArray:
    """One joint's projection by Clarabel, polished, then exactly feasible."""
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse

    n = u.size
    diff = sparse.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n))
    # Scaled to O(1) so the solver's tolerances are relative to the limit.
    c = sparse.vstack([sparse.eye(n), diff]).tocsc()
    upper = np.concatenate([np.ones(n), rate * dt / limit])
    lower = -upper
    for k, value in pins:
        lower[k] = upper[k] = value / limit
    res = solve_qp(
        sparse.eye(n, format="csc"),
        -u / limit,
        None,
        None,
        c,
        lower,
        upper,
        needed_by="the projection of a command on the limits",
    )
    if not res.solved:
        raise ConfigError(
            f"Clarabel did not project the command ({res.status} after {res.iterations} "
            "iterations); check the bounds are not far below the command's scale",
            name="max_torque_rate",
            value=rate,
        )
    x = res.x
    x = np.clip(x * limit, -limit, limit)
    for k, value in pins:
        x[k] = value
    # The solver meets the bounds to its tolerance; one forward pass makes them exact.
    steps = rate * dt
    for k in range(1, n):
        x[k] = x[k - 1] + np.clip(x[k] - x[k - 1], -steps[k - 1], steps[k - 1])
    return np.asarray(x)


__all__ = [
    "Projection",
    "check_rate_reaches",
    "feasible",
    "first_violation",
    "least_torque_rate",
    "project_command",
]
