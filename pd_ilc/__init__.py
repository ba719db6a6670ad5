"""pd-ilc: iterative learning control for URDF robot arms, on Pinocchio.

The package reads as its data flow; each layer imports only the layers listed before it
(the import-linter contract in ``pyproject.toml`` enforces it):

- :mod:`pd_ilc.model`: the robot (URDF -> Pinocchio), the desired trajectory qd, the
  disturbance Ta(t), measurement noise, URDF limits, plant changes (payload, scaled
  inertias, edited URDF).
- :mod:`pd_ilc.sim`: one trial of the plant under PD feedback plus a feedforward
  (TrialResult; the Rodas4P2, RODAS3 and Dopri5 integrators; the C++ kernel and its NumPy
  reference).
- :mod:`pd_ilc.ilc`: how trials learn: the laws and their registry, gains, the learning
  loop, the history of trials.
- :mod:`pd_ilc.analysis`: linearisation along qd and the paper's convergence conditions.
- :mod:`pd_ilc.config`: what to run, read from TOML files: experiments, sweeps, the paper case.
- :mod:`pd_ilc.runs`: running specs: comparisons of laws over scenarios, sweeps.
- :mod:`pd_ilc.results`: result folders (crash-safe, resumable) and their tables.
- :mod:`pd_ilc.session`: learning on a real arm through files (commands, logs, the
  session folder).
- :mod:`pd_ilc.plots`, :mod:`pd_ilc.viewer`: figures (matplotlib) and the 3-D playback
  (meshcat), both reading results.
- :mod:`pd_ilc.cli`: the ``pd-ilc`` command.
"""

from ._version import __version__
from .analysis.certificate import Certificate, certify
from .analysis.conditions import ConditionReport, check_conditions, evaluate_conditions
from .analysis.linearize import Linearization
from .analysis.robust import RobustCertificate, certify_robust
from .config import RunSpec, load_experiment, load_sweep, resolve_experiment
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
from .ilc import (
    LAWS,
    DTypeLaw,
    FixedPDLaw,
    GradientLaw,
    History,
    LearningLaw,
    LearningOutcome,
    LearningRun,
    LiftedModel,
    NormOptimalLaw,
    PDFeedbackLaw,
    PTypeLaw,
    QFilteredPDLaw,
    QSwitchedPDLaw,
    SwitchedPDLaw,
    TrialGains,
    TrialMetrics,
    TrialRecord,
    doubling_schedule,
    learn,
    make_law,
    paper_schedule,
    run_ilc,
    run_ilc_batch,
)
from .model import (
    AnalyticTrajectory,
    CallableDisturbance,
    Disturbance,
    MassScaleRange,
    NoDisturbance,
    PaperDisturbance,
    ParameterSet,
    PayloadRange,
    RobotModel,
    SplineTrajectory,
    SumOfSines,
    Trajectory,
    load_robot,
    minimum_jerk,
    paper_trajectory,
    sample,
)
from .results import load_results, run_stored
from .runs import (
    Comparison,
    Scenario,
    compare,
    run_experiment,
    run_paper,
    run_specs,
    standard_scenarios,
)
from .session import IlcSession
from .sim import (
    Bdf,
    Dopri5,
    Integrator,
    Plant,
    Rodas3,
    Rodas4P2,
    RunSettings,
    SimulatedPlant,
    TrialResult,
    TrialSettings,
    TrialSpec,
    simulate_batch,
    simulate_trial,
    time_grid,
)
from .sim.mujoco import MujocoPlant  # imports mujoco only when a plant is compiled

__all__ = [
    "LAWS",
    "AnalyticTrajectory",
    "Bdf",
    "CallableDisturbance",
    "Certificate",
    "Comparison",
    "ConditionReport",
    "ConfigError",
    "DTypeLaw",
    "Disturbance",
    "DivergenceError",
    "Dopri5",
    "FixedPDLaw",
    "GradientLaw",
    "History",
    "HistoryFormatError",
    "IlcSession",
    "Integrator",
    "LearningLaw",
    "LearningOutcome",
    "LearningRun",
    "LiftedModel",
    "Linearization",
    "MassScaleRange",
    "MujocoPlant",
    "NoDisturbance",
    "NonFiniteError",
    "NormOptimalLaw",
    "PDFeedbackLaw",
    "PTypeLaw",
    "PaperDisturbance",
    "ParameterSet",
    "PayloadRange",
    "PdIlcError",
    "Plant",
    "QFilteredPDLaw",
    "QSwitchedPDLaw",
    "RobotFileNotFoundError",
    "RobotModel",
    "RobotModelError",
    "RobustCertificate",
    "Rodas3",
    "Rodas4P2",
    "RunSettings",
    "RunSpec",
    "Scenario",
    "ShapeError",
    "SimulatedPlant",
    "SplineTrajectory",
    "SumOfSines",
    "SwitchedPDLaw",
    "Trajectory",
    "TrialGains",
    "TrialMetrics",
    "TrialRecord",
    "TrialResult",
    "TrialSettings",
    "TrialSpec",
    "__version__",
    "certify",
    "certify_robust",
    "check_conditions",
    "compare",
    "doubling_schedule",
    "evaluate_conditions",
    "learn",
    "load_experiment",
    "load_results",
    "load_robot",
    "load_sweep",
    "make_law",
    "minimum_jerk",
    "paper_schedule",
    "paper_trajectory",
    "resolve_experiment",
    "run_experiment",
    "run_ilc",
    "run_ilc_batch",
    "run_paper",
    "run_specs",
    "run_stored",
    "sample",
    "simulate_batch",
    "simulate_trial",
    "standard_scenarios",
    "time_grid",
]
