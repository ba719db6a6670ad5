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
"""

from __future__ import annotations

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
        at_rate: (nv,) grid intervals of each joint on the rate bound.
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
                "trial's time, so no command meets the rate bound; raise the rate bound or "
                "lengthen the trial",
                name="max_torque_rate",
                value=float(abs(end[i] - start[i])),
            )


def feasible(u: FloatArray, t: FloatArray, limit: FloatArray, rate: FloatArray) -> bool:
    """Whether ``u`` (n, nv) meets ``|u| <= limit`` and ``|du/dt| <= rate`` on the grid ``t``."""
    dt = np.diff(t)[:, None]
    return bool(
        np.all(np.abs(u) <= limit * (1 + ON_BOUND))
        and np.all(np.abs(np.diff(u, axis=0)) <= rate * dt * (1 + ON_BOUND))
    )


def project_command(
    feedforward: ArrayLike,
    t: ArrayLike,
    torque_limit: ArrayLike,
    max_torque_rate: ArrayLike,
    *,
    start: ArrayLike | None = None,
    end: ArrayLike | None = None,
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
    n, nv = u.shape
    dt = np.diff(grid)
    if np.any(dt <= 0):
        raise ConfigError("t must be increasing", name="t", value=grid.tolist()[:5])
    limit = _per_joint(torque_limit, nv, "torque_limit", "N m")
    rate = _per_joint(max_torque_rate, nv, "max_torque_rate", "N m/s")
    names = [str(i) for i in range(nv)] if joint_names is None else list(joint_names)
    first, last = _pin(start, nv, "start"), _pin(end, nv, "end")
    _check_pins(first, last, limit, rate * (grid[-1] - grid[0]), names)
    out = u.copy()
    for i in range(nv):
        pinned = [(0, first[i]) if first is not None else None]
        pinned.append((n - 1, last[i]) if last is not None else None)
        pins = [p for p in pinned if p is not None]
        if pins or not feasible(u[:, i : i + 1], grid, limit[i : i + 1], rate[i : i + 1]):
            out[:, i] = _project_joint(u[:, i], dt, limit[i], rate[i], pins)
    change = np.abs(out - u)
    on_limit = np.abs(out) >= limit * (1 - ON_BOUND)
    on_rate = np.abs(np.diff(out, axis=0)) >= rate * dt[:, None] * (1 - ON_BOUND)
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


__all__ = ["Projection", "feasible", "project_command"]
