"""A trial that diverged on the real arm: recognised in its log, kept as a result.

The simulator reports a run-away trial as a :class:`~pd_ilc.errors.DivergenceError`
(cause ``"control"``: the closed loop left the sane range, :mod:`pd_ilc.sim.divergence`). A
real arm's log shows it in two ways, and :func:`check_divergence` recognises both before
any other check of the log's content, so that a diverged trial is never misread as a log
in degrees or with its time in milliseconds:

- the error grows past a bound the experiment states: max |qd - q| on a joint above
  ``[session] max_error`` (default :func:`default_max_error`: :data:`MAX_ERROR_FRACTION` of
  each joint's range);
- the robot cut the trial short (a protective stop): the log ends more than
  ``EDGE_STEPS`` grid steps (:mod:`pd_ilc.session.recorded`) before the trial does, with the
  error growing at its end (its largest value over the last :data:`GROWTH_WINDOW` of the
  log is more than :data:`STOP_GROWTH` times its largest value before).

A joint past the bound whose log reads as degrees (its angles within
``DEGREES_RATIO`` (:mod:`pd_ilc.session.recorded`) of qd once multiplied by pi/180) while its
error does not grow (its largest value over the last :data:`GROWTH_WINDOW` of the log at
most :data:`GROWTH` times that over the first) is left to the units check: a log in
degrees is off by the same factor from its start, a diverging arm starts on the motion and
runs away.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..analysis.sampled_stability import SampledLoop, stable_beta
from ..errors import DivergedTrialError, UnstableGainsError
from ..model.robot import RobotModel
from ..results.writer import ResultWriter
from ._log_csv import TrialLog
from ._units import DEGREES_MIN_ERROR, DEGREES_RATIO
from .commands import Command, command_npz

#: The default ``[session] max_error``: this fraction of each joint's range [rad or m].
MAX_ERROR_FRACTION = 0.1
#: The range of a joint without finite limits (a continuous joint): one turn [rad].
UNLIMITED_RANGE = 2.0 * math.pi
#: The part of the log (a fraction of its rows) whose error is compared with the rest.
GROWTH_WINDOW = 0.1
#: A log's error grows when its largest value over the last window exceeds this many
#: times its largest value over the first window.
GROWTH = 10.0
#: A log cut short ends on a growing error when its largest value over the last window
#: exceeds this many times its largest value before that window.
STOP_GROWTH = 2.0


def default_max_error(robot: RobotModel) -> FloatArray:
    """Each joint's default bound on |qd - q|: a tenth of its range, (nv,) [rad or m].

    The range is upper - lower of the URDF's limits, :data:`UNLIMITED_RANGE` for a joint
    without finite limits (0.63 rad then; 1.26 rad for a UR5's +-2 pi joints).
    """
    lower, upper = robot.position_limits
    span = np.where(np.isfinite(upper - lower), upper - lower, UNLIMITED_RANGE)
    return MAX_ERROR_FRACTION * np.asarray(span, dtype=np.float64)


@dataclass(frozen=True)
class DivergedTrial:
    """Why a logged trial counts as diverged.

    Attributes:
        trial: the trial index.
        reason: ``"max_error"`` (the error passed the bound) or ``"cut_short"`` (the robot
            stopped the trial, the error growing).
        time: when the error first passed the bound, or when the log ends [s].
        joint: the joint named (the first past the bound, or the one of largest error).
        error: its largest |qd - q| in the log [rad or m].
        bound: the bound it passed (``max_error``), or the error before the last window
            for a log cut short [rad or m].
        message: what happened and what to change.
    """

    trial: int
    reason: str
    time: float
    joint: str
    error: float
    bound: float
    message: str

    def describe(self) -> dict[str, Any]:
        """JSON-able (the session folder keeps it beside the log)."""
        return {
            "trial": self.trial,
            "reason": self.reason,
            "time": self.time,
            "joint": self.joint,
            "error": self.error,
            "bound": self.bound,
            "message": self.message,
        }

    def as_error(self) -> DivergedTrialError:
        """The divergence as the simulator reports one (cause ``"control"``), with the facts."""
        return DivergedTrialError(
            self.message,
            reason=self.reason,
            time=self.time,
            trial=self.trial,
            details=self.describe(),
        )


def _windows(values: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per joint: max over the first window, max over the last, max before the last."""
    m = values.shape[0]
    w = max(1, math.ceil(GROWTH_WINDOW * m))
    before = values[: m - w].max(axis=0) if m > w else np.zeros(values.shape[1])
    return values[:w].max(axis=0), values[m - w :].max(axis=0), before


def check_divergence(
    t: FloatArray,
    q: FloatArray,
    grid: FloatArray,
    qd: FloatArray,
    joint_names: Sequence[str],
    *,
    trial: int,
    max_error: FloatArray,
    edge: float,
) -> DivergedTrial | None:
    """The divergence a log shows, or None (see the module).

    Args:
        t: (m,) the log's increasing times [s].
        q: (m, nv) its angles [rad or m].
        grid: (n,) the trial's grid [s].
        qd: (n, nv) the desired angles on it.
        joint_names: (nv,) the joints.
        trial: the trial index.
        max_error: (nv,) the bound on |qd - q|.
        edge: how much earlier than the trial the log may end [s] (timestamp jitter).
    """
    inside = t <= grid[-1] + edge
    t, q = t[inside], q[inside]
    if t.size < 2:
        return None
    desired = np.column_stack([np.interp(t, grid, qd[:, i]) for i in range(qd.shape[1])])
    error = np.abs(desired - q)
    first, last, before = _windows(error)
    growing = last > GROWTH * np.maximum(first, np.finfo(float).tiny)
    largest = error.max(axis=0)
    converted = np.abs(q * (math.pi / 180.0) - desired).max(axis=0)
    degrees = (largest > DEGREES_MIN_ERROR) & (converted < DEGREES_RATIO * largest)
    over = (largest > max_error) & (growing | ~degrees)
    if over.any():
        k = int(np.argmax((error > max_error)[:, over].any(axis=1)))
        i = int(np.flatnonzero(over & (error[k] > max_error))[0])
        return DivergedTrial(
            trial=trial,
            reason="max_error",
            time=float(t[k]),
            joint=joint_names[i],
            error=float(largest[i]),
            bound=float(max_error[i]),
            message=(
                f"trial {trial} diverged on the arm: |qd - q| on joint {joint_names[i]!r} "
                f"passed max_error = {max_error[i]:.4g} at t = {t[k]:.4g} s and reached "
                f"{largest[i]:.4g}"
            ),
        )
    stopped = t[-1] < grid[-1] - edge
    growing_end = last > STOP_GROWTH * np.maximum(before, np.finfo(float).tiny)
    if stopped and growing_end.any():
        i = int(np.argmax(np.where(growing_end, last, -np.inf)))
        return DivergedTrial(
            trial=trial,
            reason="cut_short",
            time=float(t[-1]),
            joint=joint_names[i],
            error=float(last[i]),
            bound=float(before[i]),
            message=(
                f"trial {trial} was cut short on the arm (a protective stop?): the log ends "
                f"at t = {t[-1]:.4g} s of {grid[-1]:g} s with |qd - q| on joint "
                f"{joint_names[i]!r} growing to {last[i]:.4g} (from at most {before[i]:.4g} "
                "before)"
            ),
        )
    return None


#: The folder of a session's diverged trials: ``trial_NNNN_K.{json,npz}`` and
#: ``trial_NNNN_K_command.npz`` (the K-th divergence of trial NNNN: why, the log, the
#: command it ran).
DIVERGED_FOLDER = "diverged"


def stored_diverged(store: ResultWriter) -> list[dict[str, Any]]:
    """The diverged trials a session folder holds, in order."""
    entries = []
    for rel in store.files:
        if rel.startswith(f"{DIVERGED_FOLDER}/") and rel.endswith(".json"):
            entries.append(json.loads((store.root / rel).read_text(encoding="utf-8")))

    def order(entry: dict[str, Any]) -> tuple[int, int]:
        return int(entry["trial"]), int(entry["attempt"])

    return sorted(entries, key=order)


def store_diverged(
    store: ResultWriter,
    log: TrialLog,
    command: Command,
    exc: DivergedTrialError,
    *,
    settings: dict[str, Any],
    advice: str,
    attempt: int,
) -> tuple[dict[str, Any], DivergedTrialError]:
    """Keep a diverged trial in a session folder: its log, the command it ran and why.

    Args:
        store: the session folder's writer.
        log: the trial's log.
        command: the command it ran.
        exc: the divergence :func:`check_divergence` found.
        settings: the session settings it ran with (described).
        advice: what to change (:func:`divergence_advice`).
        attempt: how many times this trial diverged before.

    Returns:
        The stored entry (as :func:`stored_diverged` reads it back) and the error to raise,
        which names where the trial is kept and the advice.
    """
    j = command.trial
    stem = f"{DIVERGED_FOLDER}/trial_{j:04d}_{attempt}"
    entry = {
        **exc.details,
        "attempt": attempt,
        "command": command.sha256,
        "beta": command.beta,
        "settings": settings,
        "advice": advice,
        "log": f"{stem}.npz",
        "command_file": f"{stem}_command.npz",
    }
    buffer = io.BytesIO()
    np.savez(buffer, allow_pickle=False, t=log.t, q=log.q, dq=log.dq, tau=log.tau)
    store.write_bytes(f"{stem}.npz", buffer.getvalue())
    store.write_bytes(f"{stem}_command.npz", command_npz(command))
    store.write_json(f"{stem}.json", entry)
    error = DivergedTrialError(
        f"{exc}; the trial is stored as diverged ({store.root / stem}.json) and no "
        f"command is written until the settings change: {advice}",
        reason=exc.reason,
        time=exc.time,
        trial=j,
        details=entry,
    )
    return entry, error


def divergence_advice(command: Command, loop: SampledLoop | None, folder: Path) -> str:
    """What to change after a divergence with ``command``: cap beta, or lower the gains.

    Args:
        command: the command the trial ran.
        loop: the arm's sampled open loop along qd (its largest stable beta is named), or
            None for a continuous arm.
        folder: the session folder (for the shell command).
    """
    how = (
        "session.change(beta_max=..., gain_scale=...) or pd-ilc learn "
        f"{folder} --beta-max B --gain-scale S"
    )
    beta = command.beta
    if loop is not None:
        try:
            largest = stable_beta(loop, command.kp / beta, command.kd / beta)
        except UnstableGainsError as exc:
            return (
                f"lower the gains (gain_scale = {max(exc.scale, 1e-3) * 0.5:.3g} or less: "
                f"beta = 1 already fails the sampled loop's check), with {how}"
            )
        if largest < beta:
            return (
                f"cap beta at {math.floor(largest * 100) / 100:g} or less (the sampled "
                f"loop's largest stable beta, {largest:.4g}; this trial ran beta = "
                f"{beta:g}), or lower the gains, with {how}"
            )
        return (
            f"this trial's gains (beta = {beta:g}) pass the frozen-time check (its largest "
            f"stable beta is {largest:.4g}), so lower the gains (e.g. gain_scale = 0.5) or "
            f"cap beta below {beta:g}, and check the arm's controller settings, with {how}"
        )
    if beta <= 1.0:
        return f"lower the gains (e.g. gain_scale = 0.5), with {how}"
    return f"cap beta below {beta:g} or lower the gains (e.g. gain_scale = 0.5), with {how}"


__all__ = [
    "DIVERGED_FOLDER",
    "GROWTH",
    "GROWTH_WINDOW",
    "MAX_ERROR_FRACTION",
    "STOP_GROWTH",
    "UNLIMITED_RANGE",
    "DivergedTrial",
    "check_divergence",
    "default_max_error",
    "divergence_advice",
    "store_diverged",
    "stored_diverged",
]
