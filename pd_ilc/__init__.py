"""pd-ilc: iterative learning control for URDF robot arms, on Pinocchio.

The package reads as its data flow; each layer imports only the layers above it here
(the import-linter contract in ``pyproject.toml`` enforces it):

- :mod:`pd_ilc.model`: the robot (URDF -> Pinocchio), the desired trajectory qd, the
  disturbance Ta(t), measurement noise, URDF limits, plant changes (payload, scaled
  inertias, edited URDF).
- :mod:`pd_ilc.sim`: one trial of the plant under PD feedback plus a feedforward
  (TrialResult; the RODAS3 and Dopri5 integrators; the C++ kernel and its NumPy reference).
- :mod:`pd_ilc.ilc`: how trials learn: the laws and their registry, gains, the learning
  loop, the history of trials.
- :mod:`pd_ilc.analysis`: linearisation along qd and the paper's convergence conditions.
- :mod:`pd_ilc.spec`: what to run, read from TOML files: experiments, sweeps, the paper case.
- :mod:`pd_ilc.runs`: running specs: comparisons of laws over scenarios, sweeps.
- :mod:`pd_ilc.results`: result folders (crash-safe, resumable) and their tables.
- :mod:`pd_ilc.plots`, :mod:`pd_ilc.viewer`: figures (matplotlib) and the 3-D playback
  (meshcat), both reading results.
- :mod:`pd_ilc.cli`: the ``pd-ilc`` command.
"""

from . import _deprecated
from ._version import __version__
from .analysis.conditions import ConditionReport, check_conditions, evaluate_conditions
from .analysis.linearize import Linearization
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
from .ilc.batch import Experiment, TrialSpec, run_ilc_batch, simulate_batch
from .ilc.history import History, TrialMetrics, TrialRecord
from .ilc.laws import (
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
from .ilc.loop import run_ilc
from .model.disturbance import CallableDisturbance, Disturbance, NoDisturbance, PaperDisturbance
from .model.robot import RobotModel, load_robot
from .model.trajectory import AnalyticTrajectory, SumOfSines, Trajectory, paper_trajectory, sample
from .runs.compare import Comparison, Scenario, load_case, standard_scenarios
from .sim import Dopri5, Integrator, Rodas3, TrialResult, simulate_trial, time_grid

_deprecated.install()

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
