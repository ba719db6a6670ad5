"""How trials learn: laws, gains, the learning loop and the history of trials.

In the order a learning run flows through them:

- :mod:`~pd_ilc.ilc.laws`: the :class:`LearningLaw` protocol, one file per law family, the
  gain schedules, and the one table of every law by name (:data:`LAWS`, :func:`make_law`).
- :mod:`~pd_ilc.ilc.lifted`: the lifted model G of a trial (forward and adjoint sweeps),
  which the model-based laws (norm-optimal, gradient) learn from.
- :mod:`~pd_ilc.ilc.gains`: base gains Kp0, Kd0 from the robot and the trajectory.
- :mod:`~pd_ilc.ilc.loop`: the one learning loop, :func:`learn` over
  :class:`LearningRun` members (:func:`run_ilc` = one run, :func:`run_ilc_batch` = all,
  raising).
- :mod:`~pd_ilc.ilc.history`: what a run recorded (:class:`History` of
  :class:`TrialRecord`) and its save/load.
- :mod:`~pd_ilc.ilc.identification`: a payload, link bodies and joint friction identified
  from recorded trials (:func:`identify`), as an :class:`Identification`
  (:mod:`~pd_ilc.ilc.identified`).
"""

from .gains import BaseGains, default_gains, resolve_gains, user_gains
from .history import History, TrialMetrics, TrialRecord
from .identification import IdentificationSet, identify
from .identified import Identification
from .laws import (
    LAWS,
    Q_CUTOFF,
    SCHEDULES,
    DTypeLaw,
    FixedPDLaw,
    GradientLaw,
    LawInfo,
    LearningLaw,
    ModelBasedLaw,
    NormOptimalLaw,
    PDFeedbackLaw,
    PTypeLaw,
    QFilteredPDLaw,
    QSwitchedPDLaw,
    Schedule,
    ScheduleLike,
    SwitchedPDLaw,
    TrialGains,
    doubling_schedule,
    make_law,
    paper_schedule,
    resolve_schedule,
)
from .lifted import LiftedModel, lift, lift_desired, lift_trial
from .loop import (
    LearningOutcome,
    LearningRun,
    ProgressCallback,
    learn,
    run_ilc,
    run_ilc_batch,
)

__all__ = [
    "LAWS",
    "Q_CUTOFF",
    "SCHEDULES",
    "BaseGains",
    "DTypeLaw",
    "FixedPDLaw",
    "GradientLaw",
    "History",
    "Identification",
    "IdentificationSet",
    "LawInfo",
    "LearningLaw",
    "LearningOutcome",
    "LearningRun",
    "LiftedModel",
    "ModelBasedLaw",
    "NormOptimalLaw",
    "PDFeedbackLaw",
    "PTypeLaw",
    "ProgressCallback",
    "QFilteredPDLaw",
    "QSwitchedPDLaw",
    "Schedule",
    "ScheduleLike",
    "SwitchedPDLaw",
    "TrialGains",
    "TrialMetrics",
    "TrialRecord",
    "default_gains",
    "doubling_schedule",
    "identify",
    "learn",
    "lift",
    "lift_desired",
    "lift_trial",
    "make_law",
    "paper_schedule",
    "resolve_gains",
    "resolve_schedule",
    "run_ilc",
    "run_ilc_batch",
    "user_gains",
]
