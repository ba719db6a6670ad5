"""Learning laws: how trial j's feedback gains and feedforward follow from trial j-1.

Every law follows one protocol, :class:`LearningLaw` (:mod:`.base`); one file per family:

- :mod:`.pd`: the paper's switched PD-ILC (eqs. 2-3), fixed-gain PD-ILC, PD feedback alone;
- :mod:`.offline`: P- and D-type ILC on the previous trial's error;
- :mod:`.qfilter`: PD-ILC with a zero-phase Q filter, fixed or switched gains;
- :mod:`.model_based`, :mod:`.norm_optimal`, :mod:`.gradient`: norm-optimal and gradient
  ILC on the lifted model of the arm (:mod:`pd_ilc.ilc.lifted`);
- :mod:`.schedules`: the gain schedules beta(j) and their names (:data:`SCHEDULES`);
- :mod:`.registry`: every law by name, the one table :data:`LAWS` and :func:`make_law`.

A law has one name: the key of :data:`LAWS`, its class's ``kind``, its default ``name``
and the ``"law"`` of its ``describe()`` (``"switched"``, ``"p-type"``, ...).
"""

from .base import LearningLaw, TrialGains
from .gradient import GradientLaw
from .model_based import ModelBasedLaw
from .norm_optimal import NormOptimalLaw
from .offline import DTypeLaw, PTypeLaw
from .pd import FixedPDLaw, PDFeedbackLaw, SwitchedPDLaw
from .qfilter import QFilteredPDLaw, QSwitchedPDLaw
from .registry import LAWS, Q_CUTOFF, LawInfo, check_law, law_info, make_law
from .schedules import (
    SCHEDULES,
    Schedule,
    ScheduleLike,
    doubling_schedule,
    paper_schedule,
    resolve_schedule,
)

__all__ = [
    "LAWS",
    "Q_CUTOFF",
    "SCHEDULES",
    "DTypeLaw",
    "FixedPDLaw",
    "GradientLaw",
    "LawInfo",
    "LearningLaw",
    "ModelBasedLaw",
    "NormOptimalLaw",
    "PDFeedbackLaw",
    "PTypeLaw",
    "QFilteredPDLaw",
    "QSwitchedPDLaw",
    "Schedule",
    "ScheduleLike",
    "SwitchedPDLaw",
    "TrialGains",
    "check_law",
    "doubling_schedule",
    "law_info",
    "make_law",
    "paper_schedule",
    "resolve_schedule",
]
