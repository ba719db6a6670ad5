"""Offline (previous-trial) P- and D-type ILC, with optional PD feedback.

Each law keeps fixed feedback gains Kp, Kd inside the trial (zero by default: pure
learning, no feedback) and builds the feedforward from the whole error of the finished
trial j-1, measured (e_m = qd - (q + n_q)) when the run has measurement noise:

    Tff^j = Tff^{j-1} + L s^{j-1},   Tff^0 = 0,   s = e (P-type) or e' (D-type).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import FloatArray, as_gain_matrix
from ...sim import TrialResult
from .base import (
    TrialGains,
    check_gain,
    listed,
    measured_errors,
    previous_feedforward,
    trial_gains,
)


@dataclass(frozen=True)
class _OfflineLaw:
    """Shared part of the previous-trial (offline) P- and D-type updates.

    Subclasses set ``kind`` (their registry name: the default ``name`` and the ``"law"``
    of :meth:`describe`), give ``name`` its default and define ``_learning_signal`` (the
    s^{j-1} of the update).
    """

    kind: ClassVar[str]

    learning_gain: ArrayLike
    kp: ArrayLike = 0.0
    kd: ArrayLike = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        check_gain(self.learning_gain, "learning_gain")
        check_gain(self.kp, "kp", semidefinite=True)
        check_gain(self.kd, "kd", semidefinite=True)

    def check(self, n_trials: int, nv: int) -> None:
        """Validate L (positive definite) and Kp, Kd (positive semi-definite)."""
        as_gain_matrix(self.learning_gain, nv, "learning_gain")
        self.gains(0, nv)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same feedback gains in every trial (beta = 1; zero: no feedback)."""
        return trial_gains(self.kp, self.kd, nv, semidefinite=True)

    def _learning_signal(self, previous: TrialResult) -> FloatArray:
        raise NotImplementedError

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Tff^j = Tff^{j-1} + L s^{j-1} (s = e or e'), Tff^0 = 0."""
        if previous is None:
            return np.zeros((n_steps, nv))
        gain = as_gain_matrix(self.learning_gain, nv, "learning_gain")
        before = previous_feedforward(previous, self.gains(trial - 1, nv), n_steps, nv)
        return before + self._learning_signal(previous) @ gain.T

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self.kind,
            "name": self.name,
            "learning_gain": listed(self.learning_gain),
            "kp": listed(self.kp),
            "kd": listed(self.kd),
        }


@dataclass(frozen=True)
class PTypeLaw(_OfflineLaw):
    """P-type (Arimoto) ILC on the previous trial's error; named ``"p-type"`` in the registry.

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

    kind: ClassVar[str] = "p-type"
    name: str = kind

    def _learning_signal(self, previous: TrialResult) -> FloatArray:
        return measured_errors(previous)[0]


@dataclass(frozen=True)
class DTypeLaw(_OfflineLaw):
    """D-type ILC on the previous trial's velocity error; named ``"d-type"`` in the registry.

    ``Tff^j = Tff^{j-1} + L e'^{j-1}``, ``Tff^0 = 0``, applied as
    ``T^j = Kp e^j + Kd e'^j + Tff^j`` (Arimoto's original D-type update, offline; with
    the default Kp = Kd = 0 there is no feedback).

    Args:
        learning_gain: L: scalar, (nv,) or (nv, nv), positive definite [N m s/rad].
        kp: feedback position gain, positive semi-definite; default 0 [N m/rad].
        kd: feedback velocity gain, likewise; default 0 [N m s/rad].
        name: label in results.
    """

    kind: ClassVar[str] = "d-type"
    name: str = kind

    def _learning_signal(self, previous: TrialResult) -> FloatArray:
        return measured_errors(previous)[1]
