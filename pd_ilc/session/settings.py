"""A session's hardware limits and log tolerance: :class:`SessionSettings`, ``[session]``.

Internal to :mod:`pd_ilc.session`, which documents the ``[session]`` table and
re-exports these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, frozen
from ..config.experiment import Experiment
from ..errors import ConfigError
from ..model.limits import effort_torque_limit
from .commands import default_torque_rate
from .diverged import default_max_error
from .recorded import MAX_GAP_STEPS


@dataclass(frozen=True)
class SessionSettings:
    """A session's hardware limits and log tolerance.

    Attributes:
        torque_limit: (nv,) |tff| bound [N m].
        max_torque_rate: (nv,) |d tff/dt| bound [N m/s].
        clip: project a command on the limits (the nearest feasible one) instead of
            refusing it.
        max_gap_steps: longest gap in a log interpolated over [grid steps].
        max_error: (nv,) the |qd - q| [rad or m] past which a logged trial is stored as
            diverged; None in a folder started before sessions stated it (the default,
            :func:`~pd_ilc.session.diverged.default_max_error`, applies).
        beta_max: a cap on the trial's gain scale beta on top of the law's schedule (the
            robot runs ``min(beta, beta_max) / beta`` times the law's gains), or None.
        gain_scale: a factor on the gains the robot runs (after the cap), 1 by default.
    """

    torque_limit: FloatArray
    max_torque_rate: FloatArray
    clip: bool = False
    max_gap_steps: float = MAX_GAP_STEPS
    max_error: FloatArray | None = None
    beta_max: float | None = None
    gain_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("torque_limit", "max_torque_rate"):
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.ndim != 1 or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise ConfigError(
                    f"{name} must be positive and finite for every joint, got {value.tolist()}",
                    name=name,
                    value=value.tolist(),
                )
            object.__setattr__(self, name, frozen(value))
        gap = float(self.max_gap_steps)
        if not (math.isfinite(gap) and gap >= 1.0):
            raise ConfigError(
                f"max_gap_steps must be a number >= 1 [grid steps], got {self.max_gap_steps!r}",
                name="max_gap_steps",
                value=self.max_gap_steps,
            )
        object.__setattr__(self, "max_gap_steps", gap)
        if self.max_error is not None:
            bound = np.array(self.max_error, dtype=np.float64)
            if bound.shape != self.torque_limit.shape or not np.all(bound > 0):
                raise ConfigError(
                    f"max_error must be one positive bound per joint [rad], got {bound.tolist()}",
                    name="max_error",
                    value=bound.tolist(),
                )
            object.__setattr__(self, "max_error", frozen(bound))
        for name, number in (("beta_max", self.beta_max), ("gain_scale", self.gain_scale)):
            if number is None and name == "beta_max":
                continue
            if (
                isinstance(number, bool)
                or not isinstance(number, (int, float))
                or not (math.isfinite(number) and number > 0)
            ):
                raise ConfigError(
                    f"{name} must be a positive finite number, got {number!r} (e.g. "
                    f"{'beta_max = 2.0' if name == 'beta_max' else 'gain_scale = 0.5'})",
                    name=name,
                    value=number,
                )
            object.__setattr__(self, name, float(number))

    def describe(self) -> dict[str, Any]:
        """JSON-able (the folder's fingerprint).

        ``max_error``, ``beta_max`` and ``gain_scale`` only when set, so that a folder
        started before they existed keeps its fingerprint.
        """
        out: dict[str, Any] = {
            "torque_limit": self.torque_limit.tolist(),
            "max_torque_rate": self.max_torque_rate.tolist(),
            "clip": bool(self.clip),
            "max_gap_steps": self.max_gap_steps,
        }
        if self.max_error is not None:
            out["max_error"] = self.max_error.tolist()
        if self.beta_max is not None:
            out["beta_max"] = self.beta_max
        if self.gain_scale != 1.0:
            out["gain_scale"] = self.gain_scale
        return out

    def scaled(self, beta: float) -> float:
        """The factor on a trial's gains of scale ``beta``: the cap, then ``gain_scale``."""
        capped = beta if self.beta_max is None else min(beta, self.beta_max)
        return self.gain_scale * capped / beta


def session_settings(
    experiment: Experiment,
    *,
    max_torque_rate: ArrayLike | None = None,
    clip: bool | None = None,
    max_gap_steps: float | None = None,
    max_error: ArrayLike | None = None,
) -> SessionSettings:
    """The limits of a session on ``experiment``: arguments, else its file, else defaults.

    Raises:
        ConfigError: no torque limit (no ``[run] torque_limit`` and no URDF effort
            limits), or a bad value.
    """
    table = dict(getattr(experiment, "session", {}))
    nv = experiment.robot.nv
    limit = experiment.settings.torque_limit
    if limit is None:
        try:
            limit = effort_torque_limit(experiment.robot)
        except ConfigError as exc:
            raise ConfigError(
                f"a session on a real arm needs torque limits: {exc} (in [run] of "
                f"{experiment.source})",
                name="torque_limit",
                value=exc.value,
            ) from exc
    rate = max_torque_rate if max_torque_rate is not None else table.get("max_torque_rate")
    rate = default_torque_rate(limit) if rate is None else np.asarray(rate, dtype=np.float64)
    rate = np.broadcast_to(rate, (nv,)) if np.ndim(rate) == 0 else rate
    if np.shape(rate) != (nv,):
        raise ConfigError(
            f"max_torque_rate must be one number or {nv} (one per joint) [N m/s], got "
            f"{np.asarray(rate).tolist()}",
            name="max_torque_rate",
            value=np.asarray(rate).tolist(),
        )
    bound = max_error if max_error is not None else table.get("max_error")
    bound = default_max_error(experiment.robot) if bound is None else bound
    if np.ndim(bound) == 0:
        bound = np.broadcast_to(np.asarray(bound, dtype=np.float64), (nv,))
    if np.shape(bound) != (nv,):
        raise ConfigError(
            f"max_error must be one number or {nv} (one per joint) [rad], got "
            f"{np.asarray(bound).tolist()}",
            name="max_error",
            value=np.asarray(bound).tolist(),
        )
    return SessionSettings(
        torque_limit=np.asarray(limit, dtype=np.float64),
        max_torque_rate=np.asarray(rate, dtype=np.float64),
        clip=bool(table.get("clip", False) if clip is None else clip),
        max_gap_steps=float(
            table.get("max_gap_steps", MAX_GAP_STEPS) if max_gap_steps is None else max_gap_steps
        ),
        max_error=np.asarray(bound, dtype=np.float64),
    )


__all__ = ["SessionSettings", "session_settings"]
