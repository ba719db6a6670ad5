"""pd-ilc: PD-type iterative learning control with gain switching, on Pinocchio.

The package reads as the data flow: :mod:`~pd_ilc.robot` (URDF -> Pinocchio) ->
:mod:`~pd_ilc.trajectory` (qd) -> :mod:`~pd_ilc.simulate` (one trial of the plant) ->
:mod:`~pd_ilc.laws` (how trials learn) -> :mod:`~pd_ilc.engine` / :mod:`~pd_ilc.history`
(trials, metrics, save/load) -> :mod:`~pd_ilc.plots`, and :mod:`~pd_ilc.paper` for the
reference case.
"""

from ._version import __version__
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
    FixedPDLaw,
    LearningLaw,
    SwitchedPDLaw,
    TrialGains,
    doubling_schedule,
    paper_schedule,
)
from .robot import RobotModel, load_robot
from .simulate import Rodas3, TrialResult, simulate_trial, time_grid
from .trajectory import AnalyticTrajectory, SumOfSines, Trajectory, paper_trajectory, sample

__all__ = [
    "AnalyticTrajectory",
    "CallableDisturbance",
    "ConfigError",
    "Disturbance",
    "DivergenceError",
    "FixedPDLaw",
    "History",
    "HistoryFormatError",
    "LearningLaw",
    "NoDisturbance",
    "NonFiniteError",
    "PaperDisturbance",
    "PdIlcError",
    "RobotFileNotFoundError",
    "RobotModel",
    "RobotModelError",
    "Rodas3",
    "ShapeError",
    "SumOfSines",
    "SwitchedPDLaw",
    "Trajectory",
    "TrialGains",
    "TrialMetrics",
    "TrialRecord",
    "TrialResult",
    "__version__",
    "doubling_schedule",
    "load_robot",
    "paper_schedule",
    "paper_trajectory",
    "run_ilc",
    "sample",
    "simulate_trial",
    "time_grid",
]
