"""What is simulated: the robot, the desired motion, disturbances, noise, limits, plant changes.

Everything here is data and pure functions over it; Pinocchio supplies the dynamics.
"""

from .disturbance import (
    CallableDisturbance,
    Disturbance,
    NoDisturbance,
    PaperDisturbance,
    RandomDisturbance,
    SumDisturbance,
    for_trial,
)
from .limits import (
    LimitViolation,
    LimitWarning,
    check_trajectory_limits,
    effort_torque_limit,
    trajectory_limit_violations,
)
from .noise import GaussianNoise, MeasurementNoise
from .plant_changes import (
    PayloadSchedule,
    edit_urdf,
    load_edited_robot,
    scale_inertias,
    with_payload,
)
from .robot import RobotModel, bundled_urdf_path, load_robot, resolve_package_path
from .trajectory import (
    AnalyticTrajectory,
    Quintic,
    SplineTrajectory,
    SumOfSines,
    Trajectory,
    TrajectorySamples,
    check_derivatives,
    derivative_jumps,
    load_csv_trajectory,
    minimum_jerk,
    paper_trajectory,
    sample,
)

__all__ = [
    "AnalyticTrajectory",
    "CallableDisturbance",
    "Disturbance",
    "GaussianNoise",
    "LimitViolation",
    "LimitWarning",
    "MeasurementNoise",
    "NoDisturbance",
    "PaperDisturbance",
    "PayloadSchedule",
    "Quintic",
    "RandomDisturbance",
    "RobotModel",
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
    "with_payload",
]
