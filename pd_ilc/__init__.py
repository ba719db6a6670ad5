"""pd-ilc: PD-type iterative learning control with gain switching, on Pinocchio.

The package reads as the data flow: :mod:`~pd_ilc.robot` (URDF -> Pinocchio) ->
:mod:`~pd_ilc.trajectory` (qd) -> :mod:`~pd_ilc.simulate` (one trial of the plant) ->
:mod:`~pd_ilc.laws` (how trials learn) -> :mod:`~pd_ilc.engine` / :mod:`~pd_ilc.history`
(trials, metrics, save/load) -> :mod:`~pd_ilc.plots`, and :mod:`~pd_ilc.paper` for the
reference case.
"""

from ._version import __version__
from .batch import Experiment, TrialSpec, run_ilc_batch, simulate_batch
from .compare import Comparison, Scenario, load_case, standard_scenarios
from .conditions import ConditionReport, check_conditions, evaluate_conditions
from .disturbance import CallableDisturbance, Disturbance, NoDisturbance, PaperDisturbance
from .engine import run_ilc
from .errors import (
    ConfigError,
    DivergenceError,
    HistoryFormatError,
    NonFiniteError,
    PdIlcError,
    RobotFileNotFoundError,
    RobotModelError,
    ShapeError,
)
from .history import History, TrialMetrics, TrialRecord
from .laws import (
    DTypeILCLaw,
    FeedbackOnlyLaw,
    FixedPDLaw,
    LearningLaw,
    PTypeILCLaw,
    QFilteredPDLaw,
    SwitchedPDLaw,
    TrialGains,
    doubling_schedule,
    paper_schedule,
)
from .linearize import Linearization
from .robot import RobotModel, load_robot
from .simulate import Dopri5, Integrator, Rodas3, TrialResult, simulate_trial, time_grid
from .trajectory import AnalyticTrajectory, SumOfSines, Trajectory, paper_trajectory, sample

__all__ = [
    "AnalyticTrajectory",
    "CallableDisturbance",
    "Comparison",
    "ConditionReport",
    "ConfigError",
    "DTypeILCLaw",
    "Disturbance",
    "DivergenceError",
    "Dopri5",
    "Experiment",
    "FeedbackOnlyLaw",
    "FixedPDLaw",
    "History",
    "HistoryFormatError",
    "Integrator",
    "LearningLaw",
    "Linearization",
    "NoDisturbance",
    "NonFiniteError",
    "PTypeILCLaw",
    "PaperDisturbance",
    "PdIlcError",
    "QFilteredPDLaw",
    "RobotFileNotFoundError",
    "RobotModel",
    "RobotModelError",
    "Rodas3",
    "Scenario",
    "ShapeError",
    "SumOfSines",
    "SwitchedPDLaw",
    "Trajectory",
    "TrialGains",
    "TrialMetrics",
    "TrialRecord",
    "TrialResult",
    "TrialSpec",
    "__version__",
    "check_conditions",
    "doubling_schedule",
    "evaluate_conditions",
    "load_case",
    "load_robot",
    "paper_schedule",
    "paper_trajectory",
    "run_ilc",
    "run_ilc_batch",
    "sample",
    "simulate_batch",
    "simulate_trial",
    "standard_scenarios",
    "time_grid",
]
