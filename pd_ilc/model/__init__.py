"""What is simulated: the robot, the desired motion, disturbances, noise, limits, plant changes.

Everything here is data and pure functions over it; Pinocchio supplies the dynamics.
"""

from .controller import JointController
from .csv_trajectory import load_csv_trajectory
from .disturbance import (
    CallableDisturbance,
    Disturbance,
    NoDisturbance,
    PaperDisturbance,
    RandomDisturbance,
    SumDisturbance,
    for_trial,
)
from .friction import JointFriction
from .limits import (
    LimitViolation,
    LimitWarning,
    check_trajectory_limits,
    effort_torque_limit,
    trajectory_limit_violations,
)
from .noise import GaussianNoise, MeasurementNoise, SampledNoise
from .parameter_set import MassScaleRange, ParameterRange, ParameterSet, PayloadRange
from .plant_changes import (
    PayloadSchedule,
    edit_urdf,
    load_edited_robot,
    scale_inertias,
    with_friction,
    with_payload,
)
from .robot import RobotModel, load_robot
from .splines import Quintic, SplineTrajectory, derivative_jumps, minimum_jerk
from .trajectory import (
    AnalyticTrajectory,
    SumOfSines,
    Trajectory,
    TrajectorySamples,
    check_derivatives,
    paper_trajectory,
    sample,
)
from .urdf_sources import bundled_urdf_path, resolve_package_path

__all__ = [
    "AnalyticTrajectory",
    "CallableDisturbance",
    "Disturbance",
    "GaussianNoise",
    "JointController",
    "JointFriction",
    "LimitViolation",
    "LimitWarning",
    "MassScaleRange",
    "MeasurementNoise",
    "NoDisturbance",
    "PaperDisturbance",
    "ParameterRange",
    "ParameterSet",
    "PayloadRange",
    "PayloadSchedule",
    "Quintic",
    "RandomDisturbance",
    "RobotModel",
    "SampledNoise",
    "SplineTrajectory",
    "SumDisturbance",
    "SumOfSines",
    "Trajectory",
    "TrajectorySamples",
    "bundled_urdf_path",
    "check_derivatives",
    "check_trajectory_limits",
    "derivative_jumps",
    "edit_urdf",
    "effort_torque_limit",
    "for_trial",
    "load_csv_trajectory",
    "load_edited_robot",
    "load_robot",
    "minimum_jerk",
    "paper_trajectory",
    "resolve_package_path",
    "sample",
    "scale_inertias",
    "trajectory_limit_violations",
    "with_friction",
    "with_payload",
]
