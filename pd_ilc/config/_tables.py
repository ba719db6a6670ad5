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
from ..model.friction import VELOCITY_SCALE, JointFriction
from ..model.plant_changes import (
    PayloadSchedule,
    load_edited_robot,
    scale_inertias,
    with_friction,
    with_payload,
)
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
from .keys import Key, lookup
from .toml import ARRAY, NUMBER, TomlReader, read_vector

#: ``[robot]``: the nominal robot.
ROBOT_KEYS: dict[str, Key] = {
    "source": Key(
        (str,),
        'a bundled name ("paper"), an example-robot-data name ("ur5") or a URDF path',
        default_text="required",
    ),
    "gravity": Key(
        NUMBER, "the magnitude of gravity, along -z", "m/s^2", default_text="Pinocchio's, 9.81"
    ),
    "joints": Key(ARRAY, "the controlled joints, by name", default_text="every joint not locked"),
    "locked": Key(
        (dict,), "joints fixed at a value: { name = value }", "rad or m", default_text="none"
    ),
    "fixed_base": Key(
        (bool,),
        "fix the free-flyer root that an example-robot-data loader adds",
        default=False,
    ),
    "friction": Key(
        (dict, str),
        'joint friction: { viscous, coulomb, velocity_scale }, or "urdf" for its <dynamics>',
        default_text="none",
    ),
}
#: ``[robot] friction = { ... }`` (and ``[plant] friction``): viscous and smoothed Coulomb
#: friction per joint (:class:`~pd_ilc.model.friction.JointFriction`).
FRICTION_KEYS: dict[str, Key] = {
    "viscous": Key(
        (int, float, list),
        "viscous coefficients b >= 0, one for all joints or one per joint",
        "N m s/rad",
        default=0.0,
    ),
    "coulomb": Key(
        (int, float, list),
        "Coulomb levels c >= 0, one for all joints or one per joint",
        "N m",
        default=0.0,
    ),
    "velocity_scale": Key(
        NUMBER,
        "the velocity v_s > 0 that smooths the Coulomb part, c tanh(q' / v_s)",
        "rad/s",
        default=VELOCITY_SCALE,
    ),
}
#: ``[trajectory] type``: which desired motion (the keys of each: :data:`TRAJECTORY_KEYS`).
TRAJECTORY_TYPE = Key(
    (str,),
    'the kind of motion: "paper", "sum_of_sines", "minimum_jerk", "spline" or "csv"',
    default_text='"paper" for a 2-joint robot, else required',
)
#: The trajectory types, each in one line (their keys: :data:`TRAJECTORY_KEYS`).
TRAJECTORY_TYPES: dict[str, str] = {
    "paper": "the paper's qd = [sin 3t, cos 3t] (2 joints)",
    "sum_of_sines": "sines per joint, "
    "qd_i(t) = offset_i + sum_k amplitude_ik sin(frequency_ik t + phase_ik)",
    "minimum_jerk": "a minimum-jerk (quintic) move from one pose to another",
    "spline": "a spline through waypoints",
    "csv": "a spline through the rows of a CSV file",
}
#: The trajectory types and the keys of each.
TRAJECTORY_KEYS: dict[str, dict[str, Key]] = {
    "paper": {},
    "sum_of_sines": {
        "amplitudes": Key(
            ARRAY, "(nv, n_terms) amplitudes, a row per joint", "rad or m", default_text="required"
        ),
        "frequencies": Key(
            ARRAY, "(nv, n_terms) angular frequencies", "rad/s", default_text="required"
        ),
        "phases": Key(ARRAY, "(nv, n_terms) phases", "rad", default_text="zeros"),
        "offsets": Key(ARRAY, "(nv,) offsets, one per joint", "rad or m", default_text="zeros"),
    },
    "minimum_jerk": {
        "start": Key(
            ARRAY, "(nv,) the pose the motion starts from", "rad or m", default_text="required"
        ),
        "end": Key(ARRAY, "(nv,) the pose it ends in", "rad or m", default_text="required"),
        "motion_time": Key(
            NUMBER,
            "how long the motion takes (it must cover the trial)",
            "s",
            default_text="[run] duration",
        ),
        "t_start": Key(
            NUMBER, "when the motion starts (it must cover the trial)", "s", default=0.0
        ),
    },
    "spline": {
        "times": Key(
            ARRAY, "the times of the waypoints, increasing", "s", default_text="required"
        ),
        "waypoints": Key(
            ARRAY, "(n_points, nv) the poses at those times", "rad or m", default_text="required"
        ),
        "degree": Key(
            (int,), "the spline's degree (4 or more; odd degrees are standard)", default=5
        ),
        "boundary": Key(
            (str,), 'the end conditions: "clamped" (at rest) or "natural"', default="clamped"
        ),
    },
    "csv": {
        "path": Key(
            (str,),
            "a CSV file (relative to the experiment file): t and a column per joint",
            default_text="required",
        ),
        "degree": Key((int,), "the degree of the spline through its rows (4 or more)", default=5),
        "boundary": Key(
            (str,), 'the end conditions: "clamped" (at rest) or "natural"', default="clamped"
        ),
    },
}
#: ``[disturbance]``: the disturbance Ta(t), the sum of the tables given.
DISTURBANCE_KEYS: dict[str, Key] = {
    "paper": Key(
        (dict,), "the paper's Ta (2 joints), scaled: { amplitude = a }", default_text="none"
    ),
    "random": Key(
        (dict,),
        "a band-limited random torque, new in every trial: { std, bandwidth, seed }",
        default_text="none",
    ),
}
#: ``[disturbance] paper = { ... }``.
PAPER_DISTURBANCE_KEYS: dict[str, Key] = {
    "amplitude": Key(NUMBER, "a factor on Ta = [0.3 sin t, 0.1 (1 - e^-t)]", default=1.0),
}
#: ``[disturbance] random = { ... }``.
RANDOM_DISTURBANCE_KEYS: dict[str, Key] = {
    "std": Key(
        (int, float, list),
        "its standard deviation, one for all joints or one per joint",
        "N m",
        default=0.0,
    ),
    "bandwidth": Key(
        NUMBER, "its highest frequency (below the grid's Nyquist frequency)", "Hz", default=5.0
    ),
    "seed": Key(
        (int,),
        "its seed (each trial's realisation is seeded with it and j)",
        default_text="[run] seed",
    ),
}
#: What may run the trials: pd-ilc's own simulator, or MuJoCo (``pd-ilc[mujoco]``).
ENGINES = ("pd-ilc", "mujoco")
#: ``[plant]``: what runs the trials, when it is not pd-ilc's simulator on the robot.
PLANT_KEYS: dict[str, Key] = {
    "engine": Key(
        (str,),
        "the simulator: " + " or ".join(f'"{e}"' for e in ENGINES) + " (mujoco: pd-ilc[mujoco])",
        default=ENGINES[0],
    ),
    "mujoco": Key(
        (dict,),
        'MuJoCo\'s settings (engine = "mujoco"): { substeps, integrator }',
        default_text="its defaults",
    ),
    "scale": Key(
        (int, float, dict),
        "a factor on the link masses and inertias, or { joint = factor } per moved link",
        default_text="none",
    ),
    "payload": Key(
        (dict,), "a mass carried in every trial: { frame, mass, offset }", default_text="none"
    ),
    "schedule": Key(
        (dict,),
        "a mass that changes from trial to trial: { frame, changes, offset }",
        default_text="none",
    ),
    "urdf": Key((dict,), "edits of the URDF itself: { masses, mass_scale }", default_text="none"),
    "friction": Key(
        (dict, str),
        'the plant\'s joint friction: { viscous, coulomb, velocity_scale }, "urdf" or "none"',
        default_text="the robot's",
    ),
}
#: ``[plant] mujoco = { ... }``: the arguments of :class:`~pd_ilc.sim.mujoco.MujocoPlant`.
MUJOCO_KEYS: dict[str, Key] = {
    "substeps": Key((int,), "MuJoCo steps per grid interval (timestep dt / substeps)", default=4),
    "integrator": Key(
        (str,), 'MuJoCo\'s integrator: "RK4", "Euler", "implicit" or "implicitfast"', default="RK4"
    ),
}
#: ``[plant] urdf = { ... }``: edits of the URDF (:func:`~pd_ilc.model.plant_changes.edit_urdf`).
URDF_EDIT_KEYS: dict[str, Key] = {
    "masses": Key((dict,), "new link masses: { link = mass }", "kg", default_text="none"),
    "mass_scale": Key(
        (dict,), "factors on link masses and inertias: { link = factor }", default_text="none"
    ),
}
#: ``[plant] payload = { ... }``: a point mass at a frame, in every trial.
PAYLOAD_KEYS: dict[str, Key] = {
    "frame": Key(
        (str,), "the frame that carries it (a link or joint name)", default_text="required"
    ),
    "mass": Key(NUMBER, "its mass", "kg", default_text="required"),
    "offset": Key(ARRAY, "its centre of mass in the frame", "m", default=(0.0, 0.0, 0.0)),
}
#: ``[plant] schedule = { ... }``: a point mass that changes from trial to trial.
PAYLOAD_SCHEDULE_KEYS: dict[str, Key] = {
    "frame": Key(
        (str,), "the frame that carries it (a link or joint name)", default_text="required"
    ),
    "changes": Key(
        ARRAY,
        "from which trial on which mass: [{ trial = j, mass = m }, ...]",
        "kg",
        default_text="none",
    ),
    "offset": Key(ARRAY, "its centre of mass in the frame", "m", default=(0.0, 0.0, 0.0)),
}

_MODEL_EDITS = ("scale", "payload", "schedule", "urdf")


def build_friction(
    reader: TomlReader, where: tuple[str, ...], raw: Any, robot: RobotModel
) -> JointFriction | None:
    """``friction`` of ``where`` ([robot] or [plant]) for ``robot``'s joints.

    A table ``{ viscous, coulomb, velocity_scale }`` (a number is one value for every
    joint), ``"urdf"`` (the URDF's ``<dynamics damping friction>`` of the controlled
    joints) or, for the plant, ``"none"``.
    """
    words = ("urdf", "none") if where == ("plant",) else ("urdf",)
    if isinstance(raw, str):
        if raw not in words:
            choices = " or ".join(f'"{w}"' for w in words)
            raise reader.error(
                where,
                "friction",
                f"must be a table {{ viscous = [...], coulomb = [...], velocity_scale = "
                f"{VELOCITY_SCALE} }} or {choices}, got {raw!r}",
                raw,
            )
        if raw == "none":
            return None
        return JointFriction(np.array(robot.model.damping), np.array(robot.model.friction))
    table = dict(raw)
    inner = (*where, "friction")
    reader.check(table, FRICTION_KEYS, inner)
    values = {}
    for key in ("viscous", "coulomb"):
        value = lookup(table, FRICTION_KEYS, key)
        if isinstance(value, list):
            values[key] = read_vector(reader, inner, key, value, robot.nv)
        else:
            values[key] = np.full(robot.nv, float(value))
    scale = lookup(table, FRICTION_KEYS, "velocity_scale")
    try:
        return JointFriction(values["viscous"], values["coulomb"], float(scale))
    except ConfigError as exc:
        key = exc.name if exc.name in FRICTION_KEYS else "viscous"
        raise reader.error(
            inner, key, f"{exc}", table.get(key, FRICTION_KEYS[key].default)
        ) from exc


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
        robot = load_robot(
            source,
            gravity=table.get("gravity"),
            joints=joints,
            locked=locked,
            fixed_base=bool(lookup(table, ROBOT_KEYS, "fixed_base")),
        )
    except RobotFileNotFoundError as exc:
        line = reader.line_of(("robot",), "source")
        raise RobotFileNotFoundError(
            f"{reader.path}, line {line}: 'robot.source': {exc}", source=exc.source
        ) from exc
    if "friction" in table:
        robot = with_friction(robot, build_friction(reader, ("robot",), table["friction"], robot))
    return robot


def build_trajectory(
    reader: TomlReader, table: dict[str, Any], robot: RobotModel, duration: float
) -> Trajectory:
    """[trajectory]: qd(t) of its ``type`` (default ``"paper"`` for a 2-joint robot)."""
    where = ("trajectory",)
    kind = table.pop("type", "paper" if robot.nv == 2 else None)  # TRAJECTORY_TYPE
    if kind is None:
        raise reader.error((), "trajectory", "missing [trajectory] table with a type")
    if not isinstance(kind, str) or kind not in TRAJECTORY_KEYS:
        raise reader.error(
            where, "type", f"must be one of {sorted(TRAJECTORY_KEYS)}, got {kind!r}"
        )
    keys = TRAJECTORY_KEYS[kind]
    reader.check(table, keys, where)
    if kind == "minimum_jerk":
        begin = float(lookup(table, keys, "t_start"))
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
                float(lookup(table, keys, "t_start")),
            )
        if kind == "spline":
            return SplineTrajectory(
                times=table.get("times", []),
                waypoints=table.get("waypoints", []),
                degree=int(lookup(table, keys, "degree")),
                boundary=str(lookup(table, keys, "boundary")),
            )
        path = reader.local_path(where, "path", str(table.get("path", "")))
        return load_csv_trajectory(
            path,
            joint_names=robot.joint_names,
            degree=int(lookup(table, keys, "degree")),
            boundary=str(lookup(table, keys, "boundary")),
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
        keys = PAPER_DISTURBANCE_KEYS
        reader.check(sub, keys, ("disturbance", "paper"))
        try:
            amplitude = float(lookup(sub, keys, "amplitude"))
            parts.append(PaperDisturbance(amplitude=amplitude, nv=robot.nv))
        except ConfigError as exc:
            raise reader.error(("disturbance",), "paper", str(exc), exc.value) from exc
    if "random" in table:
        sub = dict(table["random"])
        where = ("disturbance", "random")
        keys = RANDOM_DISTURBANCE_KEYS
        reader.check(sub, keys, where)
        std = lookup(sub, keys, "std")
        try:
            parts.append(
                RandomDisturbance(
                    std=tuple(std) if isinstance(std, list) else float(std),
                    bandwidth=float(lookup(sub, keys, "bandwidth")),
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
    engine = table.pop("engine", PLANT_KEYS["engine"].default)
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
    if "friction" in table:
        plant = with_friction(plant, build_friction(reader, ("plant",), table["friction"], robot))
    if "urdf" in table:
        sub = dict(table["urdf"])
        reader.check(sub, URDF_EDIT_KEYS, ("plant", "urdf"))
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
        reader.check(sub, PAYLOAD_KEYS, where)
        if "frame" not in sub or "mass" not in sub:
            raise reader.error(("plant",), "payload", "needs frame and mass")
        offset = lookup(sub, PAYLOAD_KEYS, "offset")
        plant = with_payload(plant, float(sub["mass"]), sub["frame"], offset=offset)
    if "schedule" in table:
        sub = dict(table["schedule"])
        where = ("plant", "schedule")
        reader.check(sub, PAYLOAD_SCHEDULE_KEYS, where)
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
        offset = tuple(lookup(sub, PAYLOAD_SCHEDULE_KEYS, "offset"))
        return PayloadSchedule(plant, sub["frame"], changes, offset=offset)
    return plant


def _mujoco_plant(
    reader: TomlReader, edits: dict[str, Any], options: dict[str, Any], robot: RobotModel
) -> Any:
    """[plant] engine = "mujoco": the robot's URDF compiled into MuJoCo, a second engine."""
    where = ("plant", "mujoco")
    reader.check(options, MUJOCO_KEYS, where)
    for key in _MODEL_EDITS:
        if key in edits:
            raise reader.error(
                ("plant",),
                key,
                'cannot be combined with engine = "mujoco": MuJoCo compiles the URDF file as '
                "it is, and this edits the model in Python; edit the URDF itself, or use "
                'engine = "pd-ilc"',
            )
    if "friction" in edits:  # MuJoCo's own joint damping and frictionloss (sim.mujoco.model)
        robot = with_friction(robot, build_friction(reader, ("plant",), edits["friction"], robot))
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
SESSION_KEYS: dict[str, Key] = {
    "max_torque_rate": Key(
        (int, float, list),
        "the bound on |d tff/dt|, one for all joints or one per joint",
        "N m/s",
        default_text="each joint's full range (twice its limit) in 10 ms",
    ),
    "clip": Key((bool,), "project a command on the limits instead of refusing it", default=False),
    "max_gap_steps": Key(
        (int, float),
        "the longest gap in a log that is interpolated over",
        "grid steps",
        default=3.0,
    ),
    "max_error": Key(
        (int, float, list),
        "the |qd - q| past which a logged trial is stored as diverged, one or one per joint",
        "rad",
        default_text="a tenth of each joint's range (of one turn for a joint without limits)",
    ),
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
    if "max_error" in out:
        try:
            bound = np.asarray(out["max_error"], dtype=np.float64)
        except (TypeError, ValueError):
            bound = np.array([np.nan])
        if not np.all(np.isfinite(bound)) or np.any(bound <= 0):
            raise reader.error(
                ("session",),
                "max_error",
                f"must be a positive number or one per joint [rad], got {table['max_error']!r}",
                table["max_error"],
            )
        out["max_error"] = bound
    return out
