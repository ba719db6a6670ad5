"""What a history records of the run that made it: :func:`run_metadata`.

The learning loop and the session on a real arm (:mod:`pd_ilc.session`) write it into every
:class:`~pd_ilc.ilc.history.History`; result folders fingerprint their runs with it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

import numpy as np

from .._files import package_version
from ..model.disturbance import NoDisturbance
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim.plant import Plant, PlantSchedule, SimulatedPlant
from ..sim.settings import RunSettings, describe_settings
from .initial import InitialFeedforward, describe_initial
from .laws import LearningLaw


def describe(obj: object) -> dict[str, Any] | str:
    """A JSON-able description of a trajectory or disturbance (dataclass fields or repr)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {"type": type(obj).__name__}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, np.ndarray):
                out[f.name] = value.tolist()
            elif isinstance(value, (int, float, str, bool)) or value is None:
                out[f.name] = value
            else:
                out[f.name] = repr(value)
        return out
    return repr(obj)


def _robot_entry(robot: RobotModel) -> dict[str, Any]:
    """What a history records of its robot: enough to load and draw it again."""
    entry: dict[str, Any] = {"name": robot.name, "source": robot.source, "nv": robot.nv}
    if robot.locked_joints:  # the viewer draws them there (joint coordinates [rad or m])
        entry["locked"] = {name: list(values) for name, values in robot.locked_joints}
    return _with_friction(entry, robot)


def _with_friction(entry: dict[str, Any], robot: RobotModel | None) -> dict[str, Any]:
    """``entry`` with the robot's friction, recorded only when set.

    Runs without friction keep the provenance (and the result folders' fingerprints) they
    had before friction existed.
    """
    entry.pop("friction", None)
    if robot is not None and robot.friction is not None:
        entry["friction"] = robot.friction.describe()
    return entry


def run_metadata(
    robot: RobotModel,
    trajectory: Trajectory,
    law: LearningLaw,
    settings: RunSettings,
    *,
    initial: InitialFeedforward = None,
) -> dict[str, Any]:
    """Provenance of one learning run's history (JSON-able; ``plant`` None is nominal).

    Args:
        robot: the nominal robot.
        trajectory: the desired motion.
        law: the run's law.
        settings: the run's settings, its own trial conditions resolved against the batch's
            (a disturbance of None is recorded as none acting).
        initial: what trial 0's feedforward started from (:mod:`pd_ilc.ilc.initial`);
            recorded only when it is not zero.
    """
    disturbance = settings.disturbance
    noise = settings.measurement_noise
    # Only when set: runs without a controller keep the provenance (and the result
    # folders' fingerprints) they had before controllers existed.
    controller = (
        {} if settings.controller is None else {"controller": settings.controller.describe()}
    )
    return {
        "robot": _robot_entry(robot),
        "law": law.describe(),
        "integrator": settings.integrator.describe(),
        "dt": settings.dt,
        "duration": settings.duration,
        "n_trials": settings.n_trials,
        "trajectory": describe(trajectory),
        "disturbance": describe(NoDisturbance(robot.nv) if disturbance is None else disturbance),
        "plant": _plant_entry(settings.plant),
        "measurement_noise": None if noise is None else describe(noise),
        **describe_settings(settings),
        **controller,
        **describe_initial(initial),
        "pd_ilc_version": package_version(),
    }


def _plant_entry(plant: PlantSchedule | None) -> dict[str, Any] | str:
    """What a history records of its plant: "nominal", a model's or an engine's description."""
    if plant is None:
        return "nominal"
    if isinstance(plant, SimulatedPlant):
        return _model_entry(plant.robot)
    if isinstance(plant, RobotModel):
        return _model_entry(plant)
    if isinstance(plant, Plant):
        return _with_friction(plant.describe(), plant.robot)
    robot = getattr(plant, "robot", None)
    entry = describe(plant)
    if isinstance(entry, str):
        return entry
    return _with_friction(entry, robot if isinstance(robot, RobotModel) else None)


def _model_entry(robot: RobotModel) -> dict[str, Any]:
    """A plant model: its robot entry and what sets it apart from the URDF (its inertias).

    The link masses and a checksum of every body's ten inertial parameters tell an edited
    plant (a payload, scaled inertias) from the nominal robot, and the same plant from run
    to run (no object addresses).
    """
    params = np.concatenate([inertia.toDynamicParameters() for inertia in robot.model.inertias])
    return {
        "type": "RobotModel",
        **_robot_entry(robot),
        "masses": [float(inertia.mass) for inertia in robot.model.inertias[1:]],
        "inertia_sha256": hashlib.sha256(np.ascontiguousarray(params).tobytes()).hexdigest(),
    }


__all__ = ["describe", "run_metadata"]
