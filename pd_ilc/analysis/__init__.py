"""What the model says about learning: the linearisation along qd and the paper's conditions.

Both come from Pinocchio's analytic algorithms at (qd, qd', qd''); nothing here simulates.
The sampled stability check (:mod:`.sampled_stability`) asks the robot's sampled joint
loop, linearised along qd, for a spectral radius below 1; :mod:`.sampled_gains` lowers the
default gains until that loop passes it.
The convergence certificate (:mod:`.certificate`) bounds any law linear in the error
through the lifted model of a trial (:mod:`pd_ilc.ilc.lifted`); the robust certificate
(:mod:`.robust`) takes its worst case over a box of plants while the law keeps its model.
"""

from .certificate import Certificate, PairCertificate, certify
from .conditions import (
    ConditionReport,
    Margins,
    check_conditions,
    evaluate_conditions,
    gain_ratio,
    margins,
    min_scale,
)
from .linearize import Linearization, linearize
from .robust import RobustCertificate, RobustPoint, certify_robust
from .sampled_gains import LoweredGainsWarning, sampled_default_gains
from .sampled_stability import (
    SampledLoop,
    SampledStability,
    UnstableGainsWarning,
    check_trial_gains,
    sampled_loop,
    sampled_stability,
    stable_beta,
)

__all__ = [
    "Certificate",
    "ConditionReport",
    "Linearization",
    "LoweredGainsWarning",
    "Margins",
    "PairCertificate",
    "RobustCertificate",
    "RobustPoint",
    "SampledLoop",
    "SampledStability",
    "UnstableGainsWarning",
    "certify",
    "certify_robust",
    "check_conditions",
    "check_trial_gains",
    "evaluate_conditions",
    "gain_ratio",
    "linearize",
    "margins",
    "min_scale",
    "sampled_default_gains",
    "sampled_loop",
    "sampled_stability",
    "stable_beta",
]
