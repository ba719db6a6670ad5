"""One learning step: what the law gives trial j, and the record of the trial it ran.

Before trial j the law gives its gains and feedforward from trial j-1
(:func:`trial_inputs`); once trial j has run, on pd-ilc's plant, another engine or a real
arm, its result and those inputs are its :class:`~pd_ilc.ilc.history.TrialRecord`
(:meth:`TrialInputs.record`). The learning loop (:mod:`pd_ilc.ilc.loop`) and the session on
a real arm (:mod:`pd_ilc.session`) both learn through these two steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import FloatArray, frozen
from ..sim import TrialResult
from .history import TrialRecord
from .laws import LearningLaw, TrialGains


@dataclass(frozen=True)
class TrialInputs:
    """What the law gives trial ``index``.

    Attributes:
        index: the trial j.
        gains: beta(j) and the feedback gains Kp, Kd of trial j.
        feedforward: (n_steps, nv) feedforward torque on the grid [N m], read-only.
        update: how the law computed it (JSON-able), for laws that report it, else None.
    """

    index: int
    gains: TrialGains
    feedforward: FloatArray
    update: dict[str, Any] | None = None

    def record(self, result: TrialResult) -> TrialRecord:
        """Trial j's record: these inputs and what the trial recorded."""
        return TrialRecord(
            index=self.index,
            beta=self.gains.beta,
            kp=self.gains.kp,
            kd=self.gains.kd,
            feedforward=self.feedforward,
            result=result,
            update=self.update,
        )


def trial_inputs(
    law: LearningLaw,
    j: int,
    previous: TrialResult | None,
    n_steps: int,
    nv: int,
    initial: FloatArray | None = None,
) -> TrialInputs:
    """The gains and feedforward of trial j, from the law and trial j-1.

    Args:
        law: the learning law.
        j: the trial index.
        previous: trial j-1's result (None before trial 0).
        n_steps: samples of the grid.
        nv: joints.
        initial: (n_steps, nv) what trial 0's feedforward starts from [N m]
            (:mod:`pd_ilc.ilc.initial`), added to the law's own; later trials carry it
            through the record. None: the law's alone (zero for every law of the registry).
    """
    gains = law.gains(j, nv)
    feedforward = law.feedforward(j, previous, n_steps, nv)
    if previous is None and initial is not None:
        feedforward = feedforward + initial
    # Laws that solve for their command within limits report how (optional protocol).
    report = getattr(law, "update_status", None)
    status = report(j) if callable(report) else None
    update = None if status is None else status.describe()
    # Laws that learn on a model identified from the trials say which (optional too).
    used = getattr(law, "model_used", None)
    model = used(j) if callable(used) else None
    if model is not None:
        update = {**(update or {}), "model": model}
    return TrialInputs(
        index=j, gains=gains, feedforward=frozen(np.array(feedforward)), update=update
    )


__all__ = ["TrialInputs", "trial_inputs"]
