"""A trial's command as a ROS 2 bag for ros2_control: :func:`command_bag`, read back.

Internal to :mod:`pd_ilc.session`, which re-exports :func:`command_bag` and
:func:`read_command` (a command file, as :func:`pd_ilc.session.commands.read_command`
reads it, or a command bag's folder); written and read with ``rosbags``
(``pd-ilc[ros]``).

The bag holds one ``trajectory_msgs/msg/JointTrajectory`` on :data:`TRAJECTORY_TOPIC`: the
joint names and one point per grid time, ``positions`` = qd [rad], ``velocities`` = qd'
[rad/s], ``effort`` = the feedforward tff [N m], ``time_from_start`` = t; its header stamp
is zero (start on receipt). That is what a joint trajectory controller on an effort
interface, or a runner feeding a forward effort controller, replays. What a JointTrajectory
cannot carry goes in the bag's ``custom_data`` (``metadata.yaml``) under
:data:`METADATA_KEY`, as JSON: the trial, the sha256, the gains Kp [N m/rad] and Kd
[N m s/rad], beta, the start state, the limits, what clipping changed, and the grid times
exactly (``time_from_start`` holds whole nanoseconds). The command's two header lines are
also on ``/pd_ilc/command`` (``std_msgs/msg/String``), for the runner to republish when it
starts the trial.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._arguments import check_paths
from .._optional import optional_import
from ..errors import ArgumentTypeError, ConfigError
from ..model.controller import JointController
from .commands import COMMAND_FORMAT, Command
from .commands import read_command as read_command_file

#: The topic of the command's JointTrajectory.
TRAJECTORY_TOPIC = "/pd_ilc/trajectory"
TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
#: The topic of the command's header lines (the runner's start message carries them too).
HEADER_TOPIC = "/pd_ilc/command"
#: The key of the command's metadata in the bag's ``custom_data``.
METADATA_KEY = "pd_ilc.command"
#: The storage plugins a command bag may use.
STORAGES = ("mcap", "sqlite3")


def command_header(command: Command) -> str:
    """The command's two lines the runner publishes at the trial's start."""
    return f"# trial = {command.trial}\n# command = {command.sha256}\n"


def command_bag(command: Command, path: str | Path, *, storage: str = "mcap") -> Path:
    """Write ``command`` as a rosbag2 bag (a new folder ``path``); returns the folder.

    Args:
        command: the trial's command.
        path: the bag's folder (must not exist).
        storage: ``"mcap"`` or ``"sqlite3"``.

    Raises:
        ConfigError: ``path`` exists, or an unknown storage.
        MissingDependencyError: ``rosbags`` is not installed.
    """
    check_paths(path=path)
    if not isinstance(command, Command):
        raise ArgumentTypeError(
            f"command must be a pd_ilc.session.Command, got {type(command).__name__}",
            name="command",
            value=command,
            expected="a Command",
        )
    optional_import("rosbags", "writing commands as ROS 2 bags")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    if storage not in STORAGES:
        raise ConfigError(
            f"storage = {storage!r} is not one of {', '.join(STORAGES)}",
            name="storage",
            value=storage,
        )
    folder = Path(path)
    if folder.exists():
        raise ConfigError(
            f"{folder} exists; a command bag is written into a new folder",
            name="path",
            value=str(folder),
        )
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    Time, Duration = types["builtin_interfaces/msg/Time"], types["builtin_interfaces/msg/Duration"]
    Point = types["trajectory_msgs/msg/JointTrajectoryPoint"]
    empty = np.zeros(0)
    points = []
    for k, t in enumerate(command.t):
        ns = round(float(t) * 1e9)
        points.append(
            Point(
                positions=command.qd[k].copy(),
                velocities=command.dqd[k].copy(),
                accelerations=empty,
                effort=command.feedforward[k].copy(),
                time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9),
            )
        )
    header = types["std_msgs/msg/Header"](stamp=Time(sec=0, nanosec=0), frame_id="")
    message = types[TRAJECTORY_TYPE](
        header=header, joint_names=list(command.joint_names), points=points
    )
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(folder, version=8, storage_plugin=plugin) as writer:
        writer.set_custom_data(METADATA_KEY, json.dumps(_metadata(command)))
        lines = writer.add_connection(HEADER_TOPIC, "std_msgs/msg/String", typestore=store)
        text = types["std_msgs/msg/String"](data=command_header(command))
        writer.write(lines, 0, store.serialize_cdr(text, "std_msgs/msg/String"))
        trajectory = writer.add_connection(TRAJECTORY_TOPIC, TRAJECTORY_TYPE, typestore=store)
        writer.write(trajectory, 1, store.serialize_cdr(message, TRAJECTORY_TYPE))
    return folder


def _metadata(command: Command) -> dict[str, Any]:
    def listed(a: Any) -> Any:
        return None if a is None else np.asarray(a).tolist()

    return {
        "format": COMMAND_FORMAT,
        "trial": command.trial,
        "sha256": command.sha256,
        "joint_names": list(command.joint_names),
        "t": listed(command.t),
        "kp": listed(command.kp),
        "kd": listed(command.kd),
        "q0": listed(command.q0),
        "dq0": listed(command.dq0),
        "beta": command.beta,
        "torque_limit": listed(command.torque_limit),
        "max_torque_rate": listed(command.max_torque_rate),
        "clipped": command.clipped,
        # the controller the command was checked for (its checksum covers it)
        "controller": None if command.controller is None else command.controller.describe(),
        "feedforward_hold": command.feedforward_hold,
    }


def _custom_data(folder: Path) -> dict[str, str]:
    """The bag's ``custom_data`` (``metadata.yaml``; ruamel.yaml comes with rosbags)."""
    from ruamel.yaml import YAML

    doc = YAML(typ="safe", pure=True).load((folder / "metadata.yaml").read_text("utf-8"))
    info = doc.get("rosbag2_bagfile_information", {}) if isinstance(doc, dict) else {}
    return dict(info.get("custom_data") or {})


def read_command(path: str | Path) -> Command:
    """Read a command (``.npz``, ``.csv``, or a command bag's folder); checksum verified.

    Raises:
        ConfigError: the file or bag cannot be read, is not a pd-ilc command, or does not
            match its checksum (altered).
    """
    check_paths(path=path)
    folder = Path(path)
    if not folder.is_dir():
        return read_command_file(folder)
    try:
        command, recorded = read_command_bag(folder)
    except (ValueError, KeyError, TypeError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(
            f"{folder} is not a readable pd-ilc command bag ({type(exc).__name__}: {exc}); "
            "use the bag the session wrote",
            name="command",
            value=str(folder),
        ) from None
    if command.sha256 != recorded:
        raise ConfigError(
            f"{folder} does not match its checksum ({command.sha256[:16]}... != "
            f"{recorded[:16]}...): it was altered; use the bag the session wrote",
            name="command",
            value=str(folder),
        )
    return command


def read_command_bag(path: str | Path) -> tuple[Command, str]:
    """The command a bag holds and the sha256 it records (the caller compares them).

    Raises:
        ConfigError: not a bag, no JointTrajectory on :data:`TRAJECTORY_TOPIC`, no
            metadata, or times that disagree with the metadata's grid.
    """
    optional_import("rosbags", "reading commands from ROS 2 bags")
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    folder = Path(path)
    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        reader: Any = Reader(folder)
        reader.open()
    except Exception as exc:  # rosbags raises its own errors, and OSError, for a non-bag
        raise ConfigError(
            f"{folder} is not a readable rosbag2 bag ({type(exc).__name__}: {exc}); use the "
            "command bag the session wrote",
            name="command",
            value=str(folder),
        ) from None
    try:
        custom = _custom_data(folder)
        if METADATA_KEY not in custom:
            raise ConfigError(
                f"{folder} holds no pd-ilc command (no {METADATA_KEY!r} in its metadata.yaml "
                "custom_data); use the bag the session wrote",
                name="command",
                value=str(folder),
            )
        meta = json.loads(custom[METADATA_KEY])
        connections = [c for c in reader.connections if c.topic == TRAJECTORY_TOPIC]
        messages: list[Any] = [
            store.deserialize_cdr(raw, c.msgtype)
            for c, _, raw in reader.messages(connections=connections)
        ]
    finally:
        reader.close()
    if len(messages) != 1:
        raise ConfigError(
            f"{folder}: {len(messages)} {TRAJECTORY_TYPE} messages on {TRAJECTORY_TOPIC}, "
            "expected one; use the bag the session wrote",
            name="command",
            value=str(folder),
        )
    (message,) = messages
    t = np.array(meta["t"], dtype=np.float64)
    stamps = np.array(
        [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in message.points]
    )
    if stamps.size != t.size or np.abs(stamps * 1e-9 - t).max(initial=0.0) > 1e-9:
        raise ConfigError(
            f"{folder}: the trajectory's time_from_start does not match the command's grid; "
            "use the bag the session wrote",
            name="command",
            value=str(folder),
        )

    def stacked(field: str) -> np.ndarray:
        return np.array([getattr(p, field) for p in message.points], dtype=np.float64)

    def array(key: str) -> Any:
        return None if meta[key] is None else np.array(meta[key], dtype=np.float64)

    command = Command(
        trial=int(meta["trial"]),
        t=t,
        qd=stacked("positions"),
        dqd=stacked("velocities"),
        kp=array("kp"),
        kd=array("kd"),
        feedforward=stacked("effort"),
        q0=array("q0"),
        dq0=array("dq0"),
        joint_names=tuple(message.joint_names),
        beta=float(meta["beta"]),
        torque_limit=array("torque_limit"),
        max_torque_rate=array("max_torque_rate"),
        clipped=str(meta["clipped"]),
        controller=None
        if meta.get("controller") is None
        else JointController(**meta["controller"]),
    )
    return command, str(meta["sha256"])


def _controller(entry: dict[str, Any] | None) -> JointController | None:
    """The controller a command bag states (None: a command that states none)."""
    return None if entry is None else JointController(**entry)


__all__ = [
    "HEADER_TOPIC",
    "METADATA_KEY",
    "STORAGES",
    "TRAJECTORY_TOPIC",
    "TRAJECTORY_TYPE",
    "command_bag",
    "command_header",
    "read_command",
    "read_command_bag",
]
