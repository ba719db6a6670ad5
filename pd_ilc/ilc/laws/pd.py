"""PD-type laws: the paper's switched law, its fixed-gain baseline, and PD feedback alone.

The paper's law (eqs. 2-3):

    T^j(t) = Kp^j e^j(t) + Kd^j e'^j(t) + T^{j-1}(t),   T^{-1} = 0,
    Kp^j = beta(j) Kp0,   Kd^j = beta(j) Kd0,   beta(j+1) > beta(j),  beta(j) > 1 (j >= 1).

A capped schedule (``beta_max``) increases until the cap and then stays there: from the
first trial at the cap on, the law is the fixed-gain law with beta_max Kp0, beta_max Kd0
(the paper's proof assumes increasing gains; the cap keeps a sampled arm's loop stable).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import FloatArray
from ...errors import ConfigError
from ...sim import TrialResult
from .base import TrialGains, check_gain, listed, replay_previous_torque, trial_gains
from .schedules import (
    Schedule,
    capped_values,
    check_beta_max,
    check_positive_beta,
    describe_schedule,
    paper_schedule,
    resolve_schedule,
)


@dataclass(frozen=True)
class SwitchedPDLaw:
    """The paper's PD-type ILC with gain switching; named ``"switched"`` in the registry.

    Args:
        kp0: base position gain Kp0: scalar, (nv,) diagonal or (nv, nv) [N m/rad].
        kd0: base velocity gain Kd0, same forms [N m s/rad].
        schedule: beta(j): a name of :data:`~pd_ilc.ilc.laws.SCHEDULES`, a callable of the
            trial index or a sequence (one per trial); default
            :func:`~pd_ilc.ilc.laws.paper_schedule`. The paper's convergence proof needs
            beta(j) > 1 and increasing for j >= 1; :meth:`check` enforces it.
        name: label in results.
        beta_max: the cap of beta(j) (> 1), or None: beta(j) = min(schedule(j), beta_max),
            increasing until the cap and then constant (e.g. the largest beta the sampled
            loop stays stable with, :func:`pd_ilc.analysis.stable_beta`).
    """

    kind: ClassVar[str] = "switched"

    kp0: ArrayLike
    kd0: ArrayLike
    schedule: Schedule | Sequence[float] = field(default=paper_schedule)
    name: str = kind
    beta_max: float | None = None

    def __post_init__(self) -> None:
        check_gain(self.kp0, "kp0")
        check_gain(self.kd0, "kd0")
        object.__setattr__(self, "schedule", resolve_schedule(self.schedule))
        object.__setattr__(self, "beta_max", check_beta_max(self.beta_max))

    def betas(self, n_trials: int) -> list[float]:
        """beta(0), ..., beta(n_trials - 1), capped at ``beta_max``."""
        return capped_values(self.schedule, n_trials, self.beta_max)

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains and the schedule against the paper's assumptions.

        With a cap, the schedule must increase until it reaches ``beta_max`` and then stay
        there.

        Raises:
            ConfigError: a gain is not positive definite, or beta is not finite and
                positive, or beta_max <= 1, or (for j >= 1) beta(j) <= 1 or
                beta(j) <= beta(j - 1) below the cap.
        """
        trial_gains(self.kp0, self.kd0, nv, names=("kp0", "kd0"))
        if self.beta_max is not None and self.beta_max <= 1.0 and n_trials > 1:
            raise ConfigError(
                f"beta_max = {self.beta_max:g} but the paper's law needs beta(j) > 1 after "
                "the first trial; cap the schedule above 1, or use FixedPDLaw with "
                f"{self.beta_max:g} Kp0, {self.beta_max:g} Kd0 for constant gains",
                name="beta_max",
                value=self.beta_max,
            )
        betas = self.betas(n_trials)
        for j, beta in enumerate(betas):
            check_positive_beta(j, beta)
            if j >= 1 and beta <= 1.0:
                raise ConfigError(
                    f"beta({j}) = {beta} but the paper's law needs beta(j) > 1 after the first "
                    "trial (its convergence proof); use e.g. beta(j) = 2 j, or FixedPDLaw for "
                    "constant gains",
                    name="schedule",
                    value=beta,
                )
            at_cap = beta == self.beta_max == betas[j - 1] if j >= 1 else False
            if j >= 1 and beta <= betas[j - 1] and not at_cap:
                capped = (
                    ""
                    if self.beta_max is None
                    else f" until it reaches beta_max = {self.beta_max:g} and then stay there"
                )
                raise ConfigError(
                    f"the schedule must increase{capped} (the paper needs beta(j+1) > "
                    f"beta(j)), but beta({j - 1}) = {betas[j - 1]} and beta({j}) = {beta}",
                    name="schedule",
                    value=betas[: j + 1],
                )

    def gains(self, trial: int, nv: int) -> TrialGains:
        """beta(trial) Kp0 and beta(trial) Kd0."""
        beta = self.betas(trial + 1)[trial]
        return trial_gains(self.kp0, self.kd0, nv, beta, names=("kp0", "kd0"))

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """T^{j-1}, the previous trial's applied torque."""
        return replay_previous_torque(previous, n_steps, nv)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self.kind,
            "name": self.name,
            "kp0": listed(self.kp0),
            "kd0": listed(self.kd0),
            "schedule": describe_schedule(self.schedule),
            **({} if self.beta_max is None else {"beta_max": self.beta_max}),
        }


@dataclass(frozen=True)
class _ConstantGainLaw:
    """Shared part of the laws whose feedback gains are the same in every trial (beta = 1).

    Subclasses set ``kind`` (their registry name: the default ``name`` and the ``"law"``
    of :meth:`describe`), give ``name`` its default and define ``feedforward``.
    """

    kind: ClassVar[str]

    kp: ArrayLike
    kd: ArrayLike
    name: str

    def __post_init__(self) -> None:
        check_gain(self.kp, "kp")
        check_gain(self.kd, "kd")

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains (symmetric positive definite)."""
        trial_gains(self.kp, self.kd, nv)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same gains in every trial (beta = 1)."""
        return trial_gains(self.kp, self.kd, nv)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {"law": self.kind, "name": self.name, "kp": listed(self.kp), "kd": listed(self.kd)}


@dataclass(frozen=True)
class FixedPDLaw(_ConstantGainLaw):
    """Conventional PD-type ILC with fixed gains; named ``"fixed"`` in the registry.

    ``T^j = Kp e^j + Kd e'^j + T^{j-1}``, i.e. the paper's law with beta = 1 in every trial
    (the paper's "traditional method").

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        name: label in results.
    """

    kind: ClassVar[str] = "fixed"
    name: str = kind

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """T^{j-1}, the previous trial's applied torque."""
        return replay_previous_torque(previous, n_steps, nv)


@dataclass(frozen=True)
class PDFeedbackLaw(_ConstantGainLaw):
    """PD feedback without learning; named ``"pd-feedback"`` in the registry.

    ``T^j = Kp e^j + Kd e'^j`` and ``Tff^j = 0`` always: the reference point of every
    comparison, what the feedback alone achieves (the same in every trial for a
    repeatable plant).

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        name: label in results.
    """

    kind: ClassVar[str] = "pd-feedback"
    name: str = kind

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Zeros: nothing is learned."""
        return np.zeros((n_steps, nv))
