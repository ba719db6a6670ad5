"""Gain schedules beta(j): the scale of the base gains in trial j, and their names.

A law that switches its gains (:class:`~.pd.SwitchedPDLaw`,
:class:`~.qfilter.QSwitchedPDLaw`) applies ``beta(j) Kp0``, ``beta(j) Kd0`` in trial j. A
schedule is a function of the trial index or one value per trial; experiment files name
the functions of :data:`SCHEDULES` (``schedule = "paper"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from numbers import Real
from types import MappingProxyType

import numpy as np

from ..._validation import whole_number
from ...errors import ConfigError

#: beta(j): the gain scale of trial j, a function of the trial index.
Schedule = Callable[[int], float]


def paper_schedule(trial: int) -> float:
    """The paper's beta: beta(0) = 1, beta(j) = 2 j for j >= 1 (gains x1, 2, 4, 6, 8, 10)."""
    trial = whole_number(trial, "trial")
    return 1.0 if trial == 0 else 2.0 * trial


def doubling_schedule(trial: int) -> float:
    """beta(j) = 2**j, the reading of ``2j`` as a power (gains x1, 2, 4, 8, 16, 32)."""
    return float(2 ** whole_number(trial, "trial"))


#: Gain schedules by name (an experiment file's ``schedule = "paper"``).
SCHEDULES: Mapping[str, Schedule] = MappingProxyType(
    {"paper": paper_schedule, "doubling": doubling_schedule}
)

#: What :func:`resolve_schedule` accepts: a name of :data:`SCHEDULES`, one beta per trial
#: (a sequence, or a 1-D array), or a function of the trial index.
ScheduleLike = str | Sequence[float] | Schedule


def resolve_schedule(value: ScheduleLike) -> Schedule | tuple[float, ...]:
    """A gain schedule as a law stores it, from its name, its values or a function.

    Args:
        value: a name of :data:`SCHEDULES` (``"paper"``, ``"doubling"``), numbers beta(0),
            beta(1), ... (one per trial: a sequence or a 1-D array), or a function of the
            trial index returning beta(j).

    Returns:
        The function (a named one from :data:`SCHEDULES`, or ``value`` itself) or the
        values as a tuple of floats.

    Raises:
        ConfigError: an unknown name (the message lists the names), a sequence holding
            something else than numbers, or another kind of value.
    """
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if isinstance(value, str):
        if value not in SCHEDULES:
            raise ConfigError(
                f"unknown schedule {value!r}; choose from {list(SCHEDULES)} or give one "
                "beta per trial (a list of numbers)",
                name="schedule",
                value=value,
            )
        return SCHEDULES[value]
    if isinstance(value, Sequence):
        if not all(isinstance(b, Real) and not isinstance(b, bool) for b in value):
            raise ConfigError(
                f"expected a list of numbers beta(0), beta(1), ..., got {list(value)!r}",
                name="schedule",
                value=value,
            )
        return tuple(float(b) for b in value)
    if callable(value):
        return value
    raise ConfigError(
        f"schedule must be one of {list(SCHEDULES)}, a list of numbers or a function of the "
        f"trial index, got {value!r}",
        name="schedule",
        value=value,
    )


def schedule_values(schedule: Schedule | Sequence[float], n_trials: int) -> list[float]:
    """beta(0), ..., beta(n_trials - 1) of a callable or a sequence (one per trial).

    Raises:
        ConfigError: the sequence is shorter than ``n_trials``, or a value is no number.
    """
    values = []
    for j in range(n_trials):
        try:
            value = float(schedule[j]) if isinstance(schedule, Sequence) else float(schedule(j))
        except IndexError as exc:
            assert isinstance(schedule, Sequence)
            raise ConfigError(
                f"the gain schedule has {len(schedule)} entries but {n_trials} trials were asked "
                "for; give one beta per trial",
                name="schedule",
                value=list(schedule),
            ) from exc
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"the gain schedule gave a non-number for trial {j}: {exc}",
                name="schedule",
                value=j,
            ) from exc
        values.append(value)
    return values


def check_positive_beta(trial: int, beta: float) -> None:
    """Raise :class:`~pd_ilc.errors.ConfigError` unless beta(trial) is finite and > 0."""
    if not np.isfinite(beta) or beta <= 0:
        raise ConfigError(
            f"beta({trial}) = {beta} must be finite and positive", name="schedule", value=beta
        )


def check_beta_max(value: object) -> float | None:
    """A schedule's cap beta_max, checked: None (no cap) or a finite number > 0.

    Raises:
        ConfigError: a non-number (a string, a boolean), zero, a negative or a non-finite
            number.
    """
    if value is None:
        return None
    if value == "stable":
        raise ConfigError(
            'beta_max = "stable" is resolved where a run is built from an experiment file '
            "with a [controller]; give a law the number itself (pd_ilc.analysis.stable_beta "
            "computes it)",
            name="beta_max",
            value=value,
        )
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ConfigError(
            f"beta_max = {value!r} is not a number; give the largest gain scale the schedule "
            "may reach, e.g. beta_max = 4.0",
            name="beta_max",
            value=value,
        )
    if not math.isfinite(value) or value <= 0:
        raise ConfigError(
            f"beta_max = {value!r} must be a finite number > 0 (the largest gain scale the "
            "schedule may reach), e.g. beta_max = 4.0",
            name="beta_max",
            value=value,
        )
    return float(value)


def capped_values(
    schedule: Schedule | Sequence[float], n_trials: int, beta_max: float | None
) -> list[float]:
    """beta(0), ..., beta(n_trials - 1), each at most ``beta_max`` (None: no cap)."""
    values = schedule_values(schedule, n_trials)
    if beta_max is None:
        return values
    return [min(beta, beta_max) for beta in values]


def describe_schedule(schedule: Schedule | Sequence[float]) -> list[float] | str:
    """JSON-able form of a schedule: its values, or the function's name."""
    if isinstance(schedule, Sequence):
        return list(schedule)
    return getattr(schedule, "__name__", repr(schedule))
