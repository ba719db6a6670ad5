"""An experiment file's tables built into model objects: robot, trajectory, disturbance, plant.

Each builder takes the :class:`~pd_ilc.config.toml.TomlReader` of the file (for errors that
name the key and its line) and the table as parsed; :mod:`pd_ilc.config.experiment`
documents the keys.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, MissingDependencyError, RobotFileNotFoundError, RobotModelError
from ..model.disturbance import (
    Disturbance,
    PaperDisturbance,
    RandomDisturbance,
    SumDisturbance,
)
from ..model.plant_changes import PayloadSchedule, load_edited_robot, scale_inertias, with_payload
from ..model.robot import RobotModel, load_robot
from ..model.trajectory import (
    SplineTrajectory,
    SumOfSines,
    Trajectory,
    load_csv_trajectory,
    minimum_jerk,
    paper_trajectory,
)
from ..sim.mujoco import MujocoPlant  # mujoco itself is imported when one compiles
from .toml import ARRAY, NUMBER, TomlReader

ROBOT_KEYS: dict[str, tuple[type, ...]] = {
    "source": (str,),
    "gravity": NUMBER,
    "joints": ARRAY,
    "locked": (dict,),
    "fixed_base": (bool,),
}
#: The trajectory types and the keys of each.
TRAJECTORY_KEYS: dict[str, dict[str, tuple[type, ...]]] = {
    "paper": {},
    "sum_of_sines": {
        "amplitudes": ARRAY,
        "frequencies": ARRAY,
        "phases": ARRAY,
        "offsets": ARRAY,
    },
    "minimum_jerk": {"start": ARRAY, "end": ARRAY, "motion_time": NUMBER, "t_start": NUMBER},
    "spline": {"times": ARRAY, "waypoints": ARRAY, "degree": (int,), "boundary": (str,)},
    "csv": {"path": (str,), "degree": (int,), "boundary": (str,)},
}
DISTURBANCE_KEYS: dict[str, tuple[type, ...]] = {"paper": (dict,), "random": (dict,)}
PLANT_KEYS: dict[str, tuple[type, ...]] = {
    "engine": (str,),
    "mujoco": (dict,),
    "scale": (int, float, dict),
    "payload": (dict,),
    "schedule": (dict,),
    "urdf": (dict,),
}

#: What may run the trials: pd-ilc's own simulator, or MuJoCo (``pd-ilc[mujoco]``).
ENGINES = ("pd-ilc", "mujoco")
_MODEL_EDITS = ("scale", "payload", "schedule", "urdf")


def build_robot(reader: TomlReader, raw: Any) -> RobotModel:
    """[robot]: the nominal robot (a URDF path is relative to the file and stays inside)."""
    table = dict(raw)
    reader.check(table, ROBOT_KEYS, ("robot",))
    if "source" not in table:
        raise reader.error(
            ("robot",),
            "source",
            "missing: name the robot (bundled, example-robot-data) or its URDF",
        )
    source: str | Path = table["source"]
    text = str(source)
    if text.endswith(".urdf") or "/" in text:
        source = reader.local_path(("robot",), "source", text)
    joints = table.get("joints")
    if joints is not None and not all(isinstance(j, str) for j in joints):
        raise reader.error(
            ("robot",), "joints", f"expected an array of joint names, got {joints!r}"
        )
    locked = table.get("locked")
    try:
        return load_robot(
            source,
            gravity=table.get("gravity"),
            joints=joints,
            locked=locked,
            fixed_base=bool(table.get("fixed_base", False)),
        )
    except RobotFileNotFoundError as exc:
        line = reader.line_of(("robot",), "source")
        raise RobotFileNotFoundError(
            f"{reader.path}, line {line}: 'robot.source': {exc}", source=exc.source
        ) from exc


def build_trajectory(
    reader: TomlReader, table: dict[str, Any], robot: RobotModel, duration: float
) -> Trajectory:
    """[trajectory]: qd(t) of its ``type`` (default ``"paper"`` for a 2-joint robot)."""
    where = ("trajectory",)
    kind = table.pop("type", "paper" if robot.nv == 2 else None)
    if kind is None:
        raise reader.error((), "trajectory", "missing [trajectory] table with a type")
    if not isinstance(kind, str) or kind not in TRAJECTORY_KEYS:
        raise reader.error(
            where, "type", f"must be one of {sorted(TRAJECTORY_KEYS)}, got {kind!r}"
        )
    reader.check(table, TRAJECTORY_KEYS[kind], where)
    if kind == "minimum_jerk":
        begin = float(table.get("t_start", 0.0))
        end = begin + float(table.get("motion_time", duration))
        if begin > 0.0 or end < duration:
            key = "t_start" if begin > 0.0 else "motion_time"
            raise reader.error(
                where,
                key,
                f"the motion runs over [{begin:g}, {end:g}] s but the trial over "
                f"[0, {duration:g}] s; held still outside the motion, qd is not three times "
                "differentiable at its ends (the jerk jumps; the paper's assumption 1), so "
                "let the motion cover the trial (t_start = 0, motion_time = duration) or "
                "use a spline",
                table.get(key),
            )
    try:
        if kind == "paper":
            return paper_trajectory()
        if kind == "sum_of_sines":
            return SumOfSines(
                amplitudes=table.get("amplitudes", []),
                frequencies=table.get("frequencies", []),
                phases=table.get("phases"),
                offsets=table.get("offsets"),
            )
        if kind == "minimum_jerk":
            return minimum_jerk(
                table.get("start", []),
                table.get("end", []),
                float(table.get("motion_time", duration)),
                float(table.get("t_start", 0.0)),
            )
        if kind == "spline":
            return SplineTrajectory(
                times=table.get("times", []),
                waypoints=table.get("waypoints", []),
                degree=int(table.get("degree", 5)),
                boundary=str(table.get("boundary", "clamped")),
            )
        path = reader.local_path(where, "path", str(table.get("path", "")))
        return load_csv_trajectory(
            path,
            joint_names=robot.joint_names,
            degree=int(table.get("degree", 5)),
            boundary=str(table.get("boundary", "clamped")),
        )
    except ConfigError as exc:
        key = exc.name if exc.name in table else "type"
        raise reader.error(where, key, str(exc), exc.value) from exc


def build_disturbance(
    reader: TomlReader, table: dict[str, Any], robot: RobotModel, seed: int
) -> Disturbance | None:
    """[disturbance]: Ta(t), the sum of the tables given, or None without any."""
    reader.check(table, DISTURBANCE_KEYS, ("disturbance",))
    parts: list[Disturbance] = []
    if "paper" in table:
        sub = dict(table["paper"])
        reader.check(sub, {"amplitude": NUMBER}, ("disturbance", "paper"))
        try:
            parts.append(PaperDisturbance(amplitude=float(sub.get("amplitude", 1.0)), nv=robot.nv))
        except ConfigError as exc:
            raise reader.error(("disturbance",), "paper", str(exc), exc.value) from exc
    if "random" in table:
        sub = dict(table["random"])
        where = ("disturbance", "random")
        reader.check(sub, {"std": (int, float, list), "bandwidth": NUMBER, "seed": (int,)}, where)
        std = sub.get("std", 0.0)
        try:
            parts.append(
                RandomDisturbance(
                    std=tuple(std) if isinstance(std, list) else float(std),
                    bandwidth=float(sub.get("bandwidth", 5.0)),
                    seed=int(sub.get("seed", seed)),
                    nv=robot.nv,
                )
            )
        except (ConfigError, ValueError) as exc:
            key = getattr(exc, "name", None) if getattr(exc, "name", None) in sub else "std"
            raise reader.error(where, key or "std", str(exc), std) from exc
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else SumDisturbance(parts=tuple(parts))


def build_plant(
    reader: TomlReader, table: dict[str, Any], robot: RobotModel, n_trials: int
) -> Any:
    """[plant]: the simulated robot, a trial -> robot schedule, or None (the nominal one).

    ``n_trials`` is the run's ([run] trials): a change scheduled after its last trial is
    refused, with the line of the schedule.
    """
    reader.check(table, PLANT_KEYS, ("plant",))
    engine = table.pop("engine", "pd-ilc")
    options = dict(table.pop("mujoco", {}))
    if engine not in ENGINES:
        raise reader.error(("plant",), "engine", f"must be one of {list(ENGINES)}", engine)
    if engine == "mujoco":
        return _mujoco_plant(reader, table, options, robot)
    if options:
        raise reader.error(("plant",), "mujoco", 'applies only with engine = "mujoco"')
    if not table:
        return None
    plant = robot
    if "urdf" in table:
        sub = dict(table["urdf"])
        reader.check(sub, {"masses": (dict,), "mass_scale": (dict,)}, ("plant", "urdf"))
        with tempfile.TemporaryDirectory(prefix="pd-ilc-urdf-") as folder:
            edited = load_edited_robot(plant, Path(folder) / "plant.urdf", **sub)
        # The model is in memory, the edited file gone with its folder (also when loading
        # failed). The edits change masses and inertias only: viewers draw the original.
        plant = dataclasses.replace(
            edited,
            source=f"{plant.source} (edited)",
            urdf_path=plant.urdf_path,
            package_dirs=plant.package_dirs,
        )
    if "scale" in table:
        scale = table["scale"]
        for joint, factor in scale.items() if isinstance(scale, dict) else ():
            if isinstance(factor, bool) or not isinstance(factor, (int, float)):
                raise reader.error(
                    ("plant", "scale"), joint, f"expected a number (a factor > 0), got {factor!r}"
                )
        try:
            plant = scale_inertias(plant, scale)
        except (ConfigError, RobotModelError) as exc:
            raise reader.error(("plant",), "scale", str(exc), scale) from None
    if "payload" in table:
        sub = dict(table["payload"])
        where = ("plant", "payload")
        reader.check(sub, {"frame": (str,), "mass": NUMBER, "offset": ARRAY}, where)
        if "frame" not in sub or "mass" not in sub:
            raise reader.error(("plant",), "payload", "needs frame and mass")
        plant = with_payload(
            plant, float(sub["mass"]), sub["frame"], offset=sub.get("offset", (0.0, 0.0, 0.0))
        )
    if "schedule" in table:
        sub = dict(table["schedule"])
        where = ("plant", "schedule")
        reader.check(sub, {"frame": (str,), "changes": ARRAY, "offset": ARRAY}, where)
        changes: dict[int, float] = {}
        for change in sub.get("changes", []):
            if (
                not isinstance(change, dict)
                or set(change) != {"trial", "mass"}
                or not isinstance(change["trial"], int)
                or isinstance(change["trial"], bool)
                or not isinstance(change["mass"], (int, float))
                or isinstance(change["mass"], bool)
            ):
                raise reader.error(
                    where, "changes", f"each change is {{ trial = j, mass = m }}, got {change!r}"
                )
            if not 0 <= change["trial"] < n_trials:
                raise reader.error(
                    where,
                    "changes",
                    f"a change at trial {change['trial']}, but the run has {n_trials} trials "
                    f"([run] trials = {n_trials}: 0 .. {n_trials - 1}), so it would never "
                    f"happen; schedule it within 0 .. {n_trials - 1}, or run more trials",
                    change["trial"],
                )
            changes[int(change["trial"])] = float(change["mass"])
        if "frame" not in sub:
            raise reader.error(("plant",), "schedule", "needs a frame")
        return PayloadSchedule(
            plant, sub["frame"], changes, offset=tuple(sub.get("offset", (0.0, 0.0, 0.0)))
        )
    return plant


def _mujoco_plant(
    reader: TomlReader, edits: dict[str, Any], options: dict[str, Any], robot: RobotModel
) -> Any:
    """[plant] engine = "mujoco": the robot's URDF compiled into MuJoCo, a second engine."""
    where = ("plant", "mujoco")
    reader.check(options, {"substeps": (int,), "integrator": (str,)}, where)
    for key in _MODEL_EDITS:
        if key in edits:
            raise reader.error(
                ("plant",),
                key,
                'cannot be combined with engine = "mujoco": MuJoCo compiles the URDF file as '
                "it is, and this edits the model in Python; edit the URDF itself, or use "
                'engine = "pd-ilc"',
            )
    try:
        plant = MujocoPlant(robot, **options)
        plant.compiled  # noqa: B018 - compiled and checked against Pinocchio now, not in trial 0
    except (ConfigError, MissingDependencyError, RobotModelError) as exc:
        setting = getattr(exc, "name", None)
        if isinstance(setting, str) and setting in options:  # a key of the mujoco table
            raise reader.error(where, setting, str(exc), options[setting]) from exc
        raise reader.error(("plant",), "engine", str(exc), "mujoco") from exc
    return plant


#: ``[session]``: a real arm's limits, read by :class:`pd_ilc.session.IlcSession`.
SESSION_KEYS: dict[str, tuple[type, ...]] = {
    "max_torque_rate": (int, float, list),
    "clip": (bool,),
    "max_gap_steps": (int, float),
}


def build_session(reader: TomlReader, table: Any) -> dict[str, Any]:
    """[session]: keys and types checked, ``max_torque_rate`` positive [N m/s] ({} if none)."""
    if not isinstance(table, dict):
        raise reader.error((), "session", "must be a table [session]", table)
    reader.check(table, SESSION_KEYS, ("session",))
    out = dict(table)
    if "max_torque_rate" in out:
        try:
            values = np.asarray(out["max_torque_rate"], dtype=np.float64)
        except (TypeError, ValueError):
            values = np.array([np.nan])
        if not np.all(np.isfinite(values)) or np.any(values <= 0):
            raise reader.error(
                ("session",),
                "max_torque_rate",
                "must be a positive number or one per joint [N m/s], got "
                f"{table['max_torque_rate']!r}",
                table["max_torque_rate"],
            )
        out["max_torque_rate"] = values
    return out
