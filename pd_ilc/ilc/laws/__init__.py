"""Learning laws: how trial j's feedback gains and feedforward follow from trial j-1.

Every law follows one protocol, :class:`LearningLaw` (:mod:`.base`); one file per family:

- :mod:`.pd`: the paper's switched PD-ILC (eqs. 2-3), fixed-gain PD-ILC, PD feedback only;
- :mod:`.offline`: P- and D-type ILC on the previous trial's error;
- :mod:`.qfilter`: PD-ILC with a zero-phase Q filter;
- :mod:`.registry`: every law and schedule by name (:data:`LAWS`, :func:`make_law`).
"""

from .base import LearningLaw, Schedule, TrialGains, doubling_schedule, paper_schedule
from .offline import DTypeILCLaw, PTypeILCLaw
from .pd import FeedbackOnlyLaw, FixedPDLaw, SwitchedPDLaw
from .qfilter import QFilteredPDLaw
from .registry import (
    LAWS,
    Q_CUTOFF,
    SCHEDULES,
    LawInfo,
    ScheduleLike,
    make_law,
    resolve_schedule,
)

__all__ = [
    "LAWS",
    "Q_CUTOFF",
    "SCHEDULES",
    "DTypeILCLaw",
    "FeedbackOnlyLaw",
    "FixedPDLaw",
    "LawInfo",
    "LearningLaw",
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
