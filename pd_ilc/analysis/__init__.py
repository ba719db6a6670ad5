"""What the model says about learning: the linearisation along qd and the paper's conditions.

Both come from Pinocchio's analytic algorithms at (qd, qd', qd''); nothing here simulates.
"""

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

__all__ = [
    "ConditionReport",
    "Linearization",
    "Margins",
    "check_conditions",
    "evaluate_conditions",
    "gain_ratio",
    "linearize",
    "margins",
    "min_scale",
]
