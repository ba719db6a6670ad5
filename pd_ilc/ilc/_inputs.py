"""What the learning loop checks of its inputs, and the provenance it records.

Internal to :mod:`pd_ilc.ilc.loop` (which re-exports :func:`describe`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._files import package_version
from .._validation import FloatArray
from ..errors import ConfigError
from ..model.disturbance import Disturbance
from ..model.noise import MeasurementNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim import Integrator
from ..sim.plant import Plant, PlantSchedule, SimulatedPlant
from .history import TrialRecord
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
    return entry


def run_metadata(
    robot: RobotModel,
    trajectory: Trajectory,
    law: LearningLaw,
    settings: Integrator,
    *,
    dt: float,
    duration: float,
    n_trials: int,
    disturbance: Disturbance,
    plant: PlantSchedule | None,
    measurement_noise: MeasurementNoise | None,
    torque_limit: Any,
    initial_state: tuple[Any, Any] | None,
) -> dict[str, Any]:
    """Provenance of one learning run's history (JSON-able; ``plant`` None is nominal)."""
    noise, limit, start = measurement_noise, torque_limit, initial_state
    return {
        "robot": _robot_entry(robot),
        "law": law.describe(),
        "integrator": settings.describe(),
        "dt": dt,
        "duration": duration,
        "n_trials": n_trials,
        "trajectory": describe(trajectory),
        "disturbance": describe(disturbance),
        "plant": _plant_entry(plant),
        "measurement_noise": None if noise is None else describe(noise),
        "torque_limit": None if limit is None else np.asarray(limit, float).tolist(),
        "initial_state": None if start is None else [np.asarray(x, float).tolist() for x in start],
        "pd_ilc_version": package_version(),
    }


def _plant_entry(plant: PlantSchedule | None) -> dict[str, Any] | str:
    """What a history records of its plant: "nominal", a model's or an engine's description."""
    if plant is None:
        return "nominal"
    if isinstance(plant, SimulatedPlant):
        return describe(plant.robot)
    if not isinstance(plant, RobotModel) and isinstance(plant, Plant):
        return plant.describe()
    return describe(plant)


def resumed_records(
    resume_from: Sequence[TrialRecord], n_trials: int, t: FloatArray, nv: int
) -> list[TrialRecord]:
    """Check the trials a run resumes from: indices 0 .. k-1, this run's grid and joints."""
    records = list(resume_from)
    if len(records) > n_trials:
        raise ConfigError(
            f"resume_from holds {len(records)} trials but the run has only {n_trials}",
            name="resume_from",
            value=len(records),
        )
    for j, record in enumerate(records):
        if not isinstance(record, TrialRecord) or record.index != j:
            raise ConfigError(
                f"resume_from[{j}] must be the TrialRecord of trial {j}, got {record!r:.80}",
                name="resume_from",
                value=j,
            )
        grid = record.result.t
        if grid.shape != t.shape or not np.array_equal(grid, t):
            raise ConfigError(
                f"trial {j} of resume_from has another time grid ({grid.size} samples) than "
                f"this run ({t.size} samples of dt over the duration); resume with the "
                "run's own duration and dt",
                name="resume_from",
                value=j,
            )
        if record.result.torque.shape != (t.size, nv):
            raise ConfigError(
                f"trial {j} of resume_from has torques of shape {record.result.torque.shape}, "
                f"expected {(t.size, nv)} for this robot",
                name="resume_from",
                value=j,
            )
    return records
