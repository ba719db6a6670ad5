"""Learning laws: how trial j's feedback gains and feedforward follow from trial j-1.

Every law follows one protocol, :class:`LearningLaw` (:mod:`.base`); one file per family:

- :mod:`.pd`: the paper's switched PD-ILC (eqs. 2-3), fixed-gain PD-ILC, PD feedback only;
- :mod:`.offline`: P- and D-type ILC on the previous trial's error;
- :mod:`.qfilter`: PD-ILC with a zero-phase Q filter;
- :mod:`.norm_optimal`, :mod:`.gradient`: norm-optimal and gradient ILC on the lifted model
  of the arm (:mod:`pd_ilc.ilc.lifted`);
- :mod:`.registry`: every law and schedule by name (:data:`LAWS`, :func:`make_law`).
"""

from .base import LearningLaw, Schedule, TrialGains, doubling_schedule, paper_schedule
from .gradient import GradientLaw
from .norm_optimal import ModelBasedLaw, NormOptimalLaw
from .offline import DTypeILCLaw, PTypeILCLaw
from .pd import FeedbackOnlyLaw, FixedPDLaw, SwitchedPDLaw
from .qfilter import QFilteredPDLaw
from .registry import (
    ALL_LAWS,
    LAWS,
    MODEL_LAWS,
    MODEL_OPTIONS,
    Q_CUTOFF,
    SCHEDULES,
    LawInfo,
    ScheduleLike,
    make_law,
    resolve_schedule,
)

__all__ = [
    "ALL_LAWS",
    "LAWS",
    "MODEL_LAWS",
    "MODEL_OPTIONS",
    "Q_CUTOFF",
    "SCHEDULES",
    "DTypeILCLaw",
    "FeedbackOnlyLaw",
    "FixedPDLaw",
    "GradientLaw",
    "LawInfo",
    "LearningLaw",
    "ModelBasedLaw",
    "NormOptimalLaw",
    "PTypeILCLaw",
    "QFilteredPDLaw",
    "Schedule",
    "ScheduleLike",
    "SwitchedPDLaw",
    "TrialGains",
    "doubling_schedule",
    "make_law",
    "paper_schedule",
    "resolve_schedule",
]
