"""What every learning law is: the :class:`LearningLaw` protocol, its gains, schedules.

The learning loop asks a law, before trial j, for the feedback gains of that trial
(:meth:`LearningLaw.gains`) and for the feedforward torque to replay
(:meth:`LearningLaw.feedforward`, from the previous trial's record), so a new law plugs in
without touching the loop or the simulator. The helpers below are shared by the law
families (:mod:`.pd`, :mod:`.offline`, :mod:`.qfilter`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import (
    FloatArray,
    as_float_array,
    as_gain_matrix,
    check_argument,
    whole_number,
)
from ...errors import ConfigError
from ...sim import TrialResult

#: beta(j): the gain scale of trial j, a function of the trial index.
Schedule = Callable[[int], float]


def paper_schedule(trial: int) -> float:
    """The paper's beta: beta(0) = 1, beta(j) = 2 j for j >= 1 (gains x1, 2, 4, 6, 8, 10)."""
    trial = whole_number(trial, "trial")
    return 1.0 if trial == 0 else 2.0 * trial


def doubling_schedule(trial: int) -> float:
    """beta(j) = 2**j, the reading of ``2j`` as a power (gains x1, 2, 4, 8, 16, 32)."""
    return float(2 ** whole_number(trial, "trial"))


@dataclass(frozen=True)
class TrialGains:
    """Feedback gains of one trial.

    Attributes:
        kp: (nv, nv) [N m/rad].
        kd: (nv, nv) [N m s/rad].
        beta: the scale applied to the base gains (1 for laws without a schedule).
    """

    kp: FloatArray
    kd: FloatArray
    beta: float


@runtime_checkable
class LearningLaw(Protocol):
    """What the learning loop needs of a learning law."""

    @property
    def name(self) -> str:
        """Label of the law in results."""
        ...

    def check(self, n_trials: int, nv: int) -> None:
        """Raise :class:`~pd_ilc.errors.ConfigError` if the law cannot run these trials."""
        ...

    def gains(self, trial: int, nv: int) -> TrialGains:
        """Feedback gains inside trial ``trial``."""
        ...

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Feedforward (n_steps, nv) [N m] of trial ``trial`` from the previous trial."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-able description, for provenance in saved results."""
        ...


def check_law(law: object, name: str = "law") -> None:
    """Raise ArgumentTypeError unless ``law`` is a :class:`LearningLaw` (None, a name, ...)."""
    check_argument(law, "law", name)


# -- gains --------------------------------------------------------------------------------

#: Largest gain eigenvalue a law accepts [N m/rad, N m s/rad, or N/m, N s/m]. The stiffest
#: joint drives (harmonic drives, direct-drive motors) are about 1e5-1e6 N m/rad: a control
#: gain far above the joint's own stiffness is a typo (a missing decimal point or unit).
MAX_GAIN = 1e7


def check_gain(value: ArrayLike, name: str, *, semidefinite: bool = False) -> None:
    """Check a gain when a law is built, before the robot (nv) is known.

    A scalar, an (n,) diagonal or an (n, n) matrix: numbers, finite, symmetric, positive
    definite (semi-definite with ``semidefinite``) and no larger than :data:`MAX_GAIN`.
    The shape against the robot is checked by the law's ``check(n_trials, nv)``.

    Raises:
        ConfigError (NonFiniteError, ShapeError): naming the gain, the value and the fix.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)) or (
        isinstance(value, np.ndarray) and value.dtype.kind not in "iuf"
    ):
        raise ConfigError(
            f"{name} must be a number, a vector or a matrix of numbers [N m/rad or N m s/rad], "
            f"got {value!r} ({type(value).__name__})",
            name=name,
            value=value,
        )
    array = as_float_array(value, name)
    n = 1 if array.ndim == 0 else int(array.shape[0])
    matrix = as_gain_matrix(array, max(n, 1), name, semidefinite=semidefinite)
    largest = float(np.linalg.eigvalsh(matrix).max())
    if largest > MAX_GAIN:
        raise ConfigError(
            f"{name} has a gain of {largest:g}, above the {MAX_GAIN:g} [N m/rad or N m s/rad] "
            "pd-ilc accepts (the stiffest joint drives are about 1e6 N m/rad); check its unit "
            "and decimal point, e.g. 210.0 for the paper's arm",
            name=name,
            value=value,
        )


# -- schedules ----------------------------------------------------------------------------


def check_schedule_type(schedule: object) -> Schedule | tuple[float, ...]:
    """A schedule as a law stores it: a named one's function, the callable, or floats.

    Accepts what experiment files accept (see
    :func:`~pd_ilc.ilc.laws.registry.resolve_schedule`): a name (``"paper"``,
    ``"doubling"``), one number per trial (a sequence or a 1-D array), or a function of
    the trial index.

    Raises:
        ConfigError: an unknown name (listing the names), a sequence of non-numbers, or
            another kind of value.
    """
    from .registry import SCHEDULES, resolve_schedule  # the registry imports the laws

    if isinstance(schedule, np.ndarray) and schedule.ndim == 1:
        schedule = schedule.tolist()
    if isinstance(schedule, (str, Sequence)) or callable(schedule):
        return resolve_schedule(schedule)
    raise ConfigError(
        f"schedule must be a callable of the trial index or a sequence, got {schedule!r}; "
        f"or a name of {list(SCHEDULES)}",
        name="schedule",
        value=schedule,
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


def describe_schedule(schedule: Schedule | Sequence[float]) -> list[float] | str:
    """JSON-able form of a schedule: its values, or the function's name."""
    if isinstance(schedule, Sequence):
        return list(schedule)
    return getattr(schedule, "__name__", repr(schedule))


# -- what the laws read from the previous trial --------------------------------------------


def replay_previous_torque(previous: TrialResult | None, n_steps: int, nv: int) -> FloatArray:
    """T^{j-1}: the whole torque the previous trial applied (zeros before the first)."""
    if previous is None:
        return np.zeros((n_steps, nv))
    if previous.torque.shape != (n_steps, nv):
        raise ConfigError(
            f"the previous trial's torque has shape {previous.torque.shape}, expected "
            f"{(n_steps, nv)}; all trials must share one time grid",
            name="feedforward",
            value=previous.torque.shape,
        )
    return np.array(previous.torque)


def measured_errors(previous: TrialResult) -> tuple[FloatArray, FloatArray]:
    """(e_m, e_m') of a recorded trial: the errors the controller saw, each (n_steps, nv)."""
    e = getattr(previous, "e_measured", previous.e)
    de = getattr(previous, "de_measured", previous.de)
    return np.asarray(e, dtype=np.float64), np.asarray(de, dtype=np.float64)


def previous_feedforward(
    previous: TrialResult, kp: FloatArray, kd: FloatArray, n_steps: int, nv: int
) -> FloatArray:
    """Tff^{j-1} recovered from the record: T^{j-1} - Kp e_m^{j-1} - Kd e_m'^{j-1}.

    Exact (to rounding) for fixed gains; when the torque saturated it is the feedforward
    the actuator effectively delivered (the learned signal cannot wind up).
    """
    torque = replay_previous_torque(previous, n_steps, nv)
    e, de = measured_errors(previous)
    return torque - e @ kp.T - de @ kd.T
