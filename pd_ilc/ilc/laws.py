"""Learning laws: how trial j's feedback gains and feedforward follow from trial j-1.

Every law follows one protocol, :class:`LearningLaw`. The engine asks it, before trial j,
for the feedback gains of that trial (:meth:`LearningLaw.gains`) and for the feedforward
torque to replay (:meth:`LearningLaw.feedforward`, from the previous trial's record), so a
new law plugs in without touching the engine or the simulator.

The paper's law (eqs. 2-3):

    T^j(t) = Kp^j e^j(t) + Kd^j e'^j(t) + T^{j-1}(t),   T^{-1} = 0,
    Kp^j = beta(j) Kp0,   Kd^j = beta(j) Kd0,   beta(j+1) > beta(j),  beta(j) > 1 (j >= 1).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_gain_matrix, frozen
from ..errors import ConfigError
from ..sim.simulate import TrialResult

Schedule = Callable[[int], float]


def paper_schedule(trial: int) -> float:
    """The paper's beta: beta(0) = 1, beta(j) = 2 j for j >= 1 (gains x1, 2, 4, 6, 8, 10)."""
    return 1.0 if trial == 0 else 2.0 * trial


def doubling_schedule(trial: int) -> float:
    """beta(j) = 2**j, the reading of ``2j`` as a power (gains x1, 2, 4, 8, 16, 32)."""
    return float(2**trial)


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
    """What the engine needs of a learning law."""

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


def _replay_previous_torque(previous: TrialResult | None, n_steps: int, nv: int) -> FloatArray:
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


def _schedule_values(schedule: Schedule | Sequence[float], n_trials: int) -> list[float]:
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


@dataclass(frozen=True)
class SwitchedPDLaw:
    """The paper's PD-type ILC with gain switching.

    Args:
        kp0: base position gain Kp0: scalar, (nv,) diagonal or (nv, nv) [N m/rad].
        kd0: base velocity gain Kd0, same forms [N m s/rad].
        schedule: beta(j), a callable of the trial index or a sequence (one per trial);
            default :func:`paper_schedule`. The paper's convergence proof needs
            beta(j) > 1 and increasing for j >= 1; :meth:`check` enforces it.
        name: label in results.
    """

    kp0: ArrayLike
    kd0: ArrayLike
    schedule: Schedule | Sequence[float] = field(default=paper_schedule)
    name: str = "switched"

    def __post_init__(self) -> None:
        if not (callable(self.schedule) or isinstance(self.schedule, Sequence)):
            raise ConfigError(
                "schedule must be a callable of the trial index or a sequence, "
                f"got {self.schedule!r}",
                name="schedule",
                value=self.schedule,
            )
        if isinstance(self.schedule, Sequence):
            object.__setattr__(self, "schedule", tuple(float(b) for b in self.schedule))

    def betas(self, n_trials: int) -> list[float]:
        """beta(0), ..., beta(n_trials - 1)."""
        return _schedule_values(self.schedule, n_trials)

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains and the schedule against the paper's assumptions.

        Raises:
            ConfigError: a gain is not positive definite, or beta is not finite and
                positive, or (for j >= 1) beta(j) <= 1 or beta(j) <= beta(j - 1).
        """
        as_gain_matrix(self.kp0, nv, "kp0")
        as_gain_matrix(self.kd0, nv, "kd0")
        betas = self.betas(n_trials)
        for j, beta in enumerate(betas):
            if not np.isfinite(beta) or beta <= 0:
                raise ConfigError(
                    f"beta({j}) = {beta} must be finite and positive", name="schedule", value=beta
                )
            if j >= 1 and beta <= 1.0:
                raise ConfigError(
                    f"beta({j}) = {beta} but the paper's law needs beta(j) > 1 after the first "
                    "trial (its convergence proof); use e.g. beta(j) = 2 j, or FixedPDLaw for "
                    "constant gains",
                    name="schedule",
                    value=beta,
                )
            if j >= 1 and beta <= betas[j - 1]:
                raise ConfigError(
                    f"the schedule must increase (the paper needs beta(j+1) > beta(j)), but "
                    f"beta({j - 1}) = {betas[j - 1]} and beta({j}) = {beta}",
                    name="schedule",
                    value=betas[: j + 1],
                )

    def gains(self, trial: int, nv: int) -> TrialGains:
        """beta(trial) Kp0 and beta(trial) Kd0."""
        beta = self.betas(trial + 1)[trial]
        kp = as_gain_matrix(self.kp0, nv, "kp0") * beta
        kd = as_gain_matrix(self.kd0, nv, "kd0") * beta
        return TrialGains(kp=frozen(kp), kd=frozen(kd), beta=beta)

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """T^{j-1}, the previous trial's applied torque."""
        return _replay_previous_torque(previous, n_steps, nv)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        schedule = (
            list(self.schedule)
            if isinstance(self.schedule, Sequence)
            else getattr(self.schedule, "__name__", repr(self.schedule))
        )
        return {
            "law": "switched-pd-ilc",
            "name": self.name,
            "kp0": np.asarray(self.kp0, dtype=float).tolist(),
            "kd0": np.asarray(self.kd0, dtype=float).tolist(),
            "schedule": schedule,
        }


@dataclass(frozen=True)
class _ConstantGainLaw:
    """Shared part of the laws whose feedback gains are the same in every trial (beta = 1)."""

    kp: ArrayLike
    kd: ArrayLike
    name: str = "fixed"
    _law: ClassVar[str] = ""

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains (symmetric positive definite)."""
        as_gain_matrix(self.kp, nv, "kp")
        as_gain_matrix(self.kd, nv, "kd")

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same gains in every trial (beta = 1)."""
        return TrialGains(
            kp=as_gain_matrix(self.kp, nv, "kp"), kd=as_gain_matrix(self.kd, nv, "kd"), beta=1.0
        )

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self._law,
            "name": self.name,
            "kp": np.asarray(self.kp, dtype=float).tolist(),
            "kd": np.asarray(self.kd, dtype=float).tolist(),
        }


@dataclass(frozen=True)
class FixedPDLaw(_ConstantGainLaw):
    """Conventional PD-type ILC with fixed gains (the paper's "traditional method").

    ``T^j = Kp e^j + Kd e'^j + T^{j-1}``, i.e. the paper's law with beta = 1 in every trial.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        name: label in results.
    """

    name: str = "fixed"
    _law: ClassVar[str] = "fixed-pd-ilc"

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """T^{j-1}, the previous trial's applied torque."""
        return _replay_previous_torque(previous, n_steps, nv)


# -- baseline and related laws ------------------------------------------------------------
# Each law below keeps fixed feedback gains Kp, Kd inside the trial (zero for the offline
# P- and D-type laws by default: pure learning, no feedback) and differs only in how it
# builds the feedforward Tff^j from the previous trial. All of them learn from the
# *measured* error e_m = qd - (q + n_q) when the run has measurement noise.


def _measured_errors(previous: TrialResult) -> tuple[FloatArray, FloatArray]:
    """(e_m, e_m') of a recorded trial: the errors the controller saw."""
    e = getattr(previous, "e_measured", previous.e)
    de = getattr(previous, "de_measured", previous.de)
    return np.asarray(e, dtype=np.float64), np.asarray(de, dtype=np.float64)


def _previous_feedforward(
    previous: TrialResult, kp: FloatArray, kd: FloatArray, n_steps: int, nv: int
) -> FloatArray:
    """Tff^{j-1} recovered from the record: T^{j-1} - Kp e_m^{j-1} - Kd e_m'^{j-1}.

    Exact (to rounding) for fixed gains; when the torque saturated it is the feedforward
    the actuator effectively delivered (the learned signal cannot wind up).
    """
    torque = _replay_previous_torque(previous, n_steps, nv)
    e, de = _measured_errors(previous)
    return torque - e @ kp.T - de @ kd.T


@dataclass(frozen=True)
class FeedbackOnlyLaw(_ConstantGainLaw):
    """PD feedback without learning: ``T^j = Kp e^j + Kd e'^j`` and ``Tff^j = 0`` always.

    The reference point of every comparison: what the feedback alone achieves, the same in
    every trial for a repeatable plant.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        name: label in results.
    """

    name: str = "pd-feedback"
    _law: ClassVar[str] = "pd-feedback"

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Zeros: nothing is learned."""
        return np.zeros((n_steps, nv))


@dataclass(frozen=True)
class _OfflineILCLaw:
    """Shared part of the previous-trial (offline) P- and D-type updates."""

    learning_gain: ArrayLike
    kp: ArrayLike = 0.0
    kd: ArrayLike = 0.0
    name: str = "offline-ilc"

    _kind = "offline"

    def check(self, n_trials: int, nv: int) -> None:
        """Validate L (positive definite) and Kp, Kd (positive semi-definite)."""
        as_gain_matrix(self.learning_gain, nv, "learning_gain")
        as_gain_matrix(self.kp, nv, "kp", semidefinite=True)
        as_gain_matrix(self.kd, nv, "kd", semidefinite=True)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same feedback gains in every trial (beta = 1; zero: no feedback)."""
        return TrialGains(
            kp=as_gain_matrix(self.kp, nv, "kp", semidefinite=True),
            kd=as_gain_matrix(self.kd, nv, "kd", semidefinite=True),
            beta=1.0,
        )

    def _learning_signal(self, previous: TrialResult) -> FloatArray:
        raise NotImplementedError

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Tff^j = Tff^{j-1} + L s^{j-1} (s = e or e'), Tff^0 = 0."""
        if previous is None:
            return np.zeros((n_steps, nv))
        gain = as_gain_matrix(self.learning_gain, nv, "learning_gain")
        kp = as_gain_matrix(self.kp, nv, "kp", semidefinite=True)
        kd = as_gain_matrix(self.kd, nv, "kd", semidefinite=True)
        before = _previous_feedforward(previous, kp, kd, n_steps, nv)
        return before + self._learning_signal(previous) @ gain.T

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self._kind,
            "name": self.name,
            "learning_gain": np.asarray(self.learning_gain, dtype=float).tolist(),
            "kp": np.asarray(self.kp, dtype=float).tolist(),
            "kd": np.asarray(self.kd, dtype=float).tolist(),
        }


@dataclass(frozen=True)
class PTypeILCLaw(_OfflineILCLaw):
    """P-type (Arimoto) ILC on the previous trial's error, with PD feedback.

    ``Tff^j = Tff^{j-1} + L e^{j-1}``, ``Tff^0 = 0``, applied as
    ``T^j = Kp e^j + Kd e'^j + Tff^j``. The learning is offline: it uses the whole error
    of the finished trial j-1 (measured, when there is noise). With the default
    Kp = Kd = 0 there is no feedback (pure open-loop learning, Arimoto's setting).

    Args:
        learning_gain: L: scalar, (nv,) or (nv, nv), positive definite [N m/rad].
        kp: feedback position gain, positive semi-definite; default 0 [N m/rad].
        kd: feedback velocity gain, likewise; default 0 [N m s/rad].
        name: label in results.
    """

    name: str = "p-type"
    _kind = "p-type-ilc"

    def _learning_signal(self, previous: TrialResult) -> FloatArray:
        return _measured_errors(previous)[0]


@dataclass(frozen=True)
class DTypeILCLaw(_OfflineILCLaw):
    """D-type ILC on the previous trial's velocity error, with PD feedback.

    ``Tff^j = Tff^{j-1} + L e'^{j-1}``, ``Tff^0 = 0``, applied as
    ``T^j = Kp e^j + Kd e'^j + Tff^j`` (Arimoto's original D-type update, offline; with
    the default Kp = Kd = 0 there is no feedback).

    Args:
        learning_gain: L: scalar, (nv,) or (nv, nv), positive definite [N m s/rad].
        kp: feedback position gain, positive semi-definite; default 0 [N m/rad].
        kd: feedback velocity gain, likewise; default 0 [N m s/rad].
        name: label in results.
    """

    name: str = "d-type"
    _kind = "d-type-ilc"

    def _learning_signal(self, previous: TrialResult) -> FloatArray:
        return _measured_errors(previous)[1]


def _constant_schedule(trial: int) -> float:
    """beta(j) = 1."""
    return 1.0


@dataclass(frozen=True)
class QFilteredPDLaw:
    """PD-type ILC with a zero-phase low-pass Q filter on the learned torque.

    ``T^j = beta(j) (Kp e^j + Kd e'^j) + Q[T^{j-1}]``, ``T^{-1} = 0``, where Q is a
    Butterworth low-pass of order ``order`` and cut-off ``cutoff`` applied forwards and
    backwards (``scipy.signal.filtfilt``: zero phase, squared magnitude response). Q keeps
    high-frequency content (measurement noise, non-repeatable disturbances) from
    accumulating trial after trial, the standard remedy, at the price of not learning
    what lies above the cut-off. With ``schedule`` the gains switch like the paper's law.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        cutoff: cut-off frequency of Q [Hz], below the grid's Nyquist frequency.
        order: Butterworth order (the filtfilt response has twice this order).
        schedule: beta(j), a callable or a sequence; default 1 in every trial.
        name: label in results.
    """

    kp: ArrayLike
    kd: ArrayLike
    cutoff: float
    order: int = 4
    schedule: Schedule | Sequence[float] = field(default=_constant_schedule)
    name: str = "q-filtered"

    def __post_init__(self) -> None:
        if not np.isfinite(self.cutoff) or self.cutoff <= 0:
            raise ConfigError(
                f"cutoff must be a positive frequency [Hz], got {self.cutoff!r}",
                name="cutoff",
                value=self.cutoff,
            )
        if int(self.order) != self.order or not 1 <= self.order <= 10:
            raise ConfigError(
                f"order must be an integer in [1, 10], got {self.order!r}",
                name="order",
                value=self.order,
            )
        if isinstance(self.schedule, Sequence):
            object.__setattr__(self, "schedule", tuple(float(b) for b in self.schedule))

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains and that beta(j) is finite and positive."""
        as_gain_matrix(self.kp, nv, "kp")
        as_gain_matrix(self.kd, nv, "kd")
        for j, beta in enumerate(_schedule_values(self.schedule, n_trials)):
            if not np.isfinite(beta) or beta <= 0:
                raise ConfigError(
                    f"beta({j}) = {beta} must be finite and positive", name="schedule", value=beta
                )

    def gains(self, trial: int, nv: int) -> TrialGains:
        """beta(trial) Kp and beta(trial) Kd."""
        beta = _schedule_values(self.schedule, trial + 1)[trial]
        return TrialGains(
            kp=frozen(as_gain_matrix(self.kp, nv, "kp") * beta),
            kd=frozen(as_gain_matrix(self.kd, nv, "kd") * beta),
            beta=beta,
        )

    def filter(self, torque: FloatArray, dt: float) -> FloatArray:
        """Q[torque]: zero-phase Butterworth low-pass along time, (n_steps, nv) [N m].

        Raises:
            ConfigError: the cut-off is not below the Nyquist frequency 1 / (2 dt), or
                the signal is too short for the filter's edge padding.
        """
        from scipy.signal import butter, filtfilt

        nyquist = 0.5 / dt
        if self.cutoff >= nyquist:
            raise ConfigError(
                f"cutoff {self.cutoff:g} Hz must lie below the Nyquist frequency "
                f"{nyquist:g} Hz of the grid (dt = {dt:g} s); lower it or refine dt",
                name="cutoff",
                value=self.cutoff,
            )
        b, a = butter(int(self.order), self.cutoff, btype="low", fs=1.0 / dt)
        padlen = 3 * max(len(a), len(b))
        if torque.shape[0] <= padlen:
            raise ConfigError(
                f"the trial has {torque.shape[0]} samples, too few for filtfilt's padding of "
                f"{padlen}; use a longer trial or a lower order",
                name="order",
                value=self.order,
            )
        return np.asarray(filtfilt(b, a, torque, axis=0), dtype=np.float64)

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Q[T^{j-1}], the previous trial's applied torque low-passed (zeros at first)."""
        if previous is None:
            return np.zeros((n_steps, nv))
        torque = _replay_previous_torque(previous, n_steps, nv)
        dt = float(previous.t[1] - previous.t[0])
        return self.filter(torque, dt)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        schedule = (
            list(self.schedule)
            if isinstance(self.schedule, Sequence)
            else getattr(self.schedule, "__name__", repr(self.schedule))
        )
        return {
            "law": "q-filtered-pd-ilc",
            "name": self.name,
            "kp": np.asarray(self.kp, dtype=float).tolist(),
            "kd": np.asarray(self.kd, dtype=float).tolist(),
            "cutoff": float(self.cutoff),
            "order": int(self.order),
            "schedule": schedule,
        }
