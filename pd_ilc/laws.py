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
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, as_gain_matrix, frozen
from .errors import ConfigError
from .simulate import TrialResult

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
class FixedPDLaw:
    """Conventional PD-type ILC with fixed gains (the paper's "traditional method").

    ``T^j = Kp e^j + Kd e'^j + T^{j-1}``, i.e. the paper's law with beta = 1 in every trial.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        name: label in results.
    """

    kp: ArrayLike
    kd: ArrayLike
    name: str = "fixed"

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains (symmetric positive definite)."""
        as_gain_matrix(self.kp, nv, "kp")
        as_gain_matrix(self.kd, nv, "kd")

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same gains in every trial (beta = 1)."""
        return TrialGains(
            kp=as_gain_matrix(self.kp, nv, "kp"), kd=as_gain_matrix(self.kd, nv, "kd"), beta=1.0
        )

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """T^{j-1}, the previous trial's applied torque."""
        return _replay_previous_torque(previous, n_steps, nv)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": "fixed-pd-ilc",
            "name": self.name,
            "kp": np.asarray(self.kp, dtype=float).tolist(),
            "kd": np.asarray(self.kd, dtype=float).tolist(),
        }
