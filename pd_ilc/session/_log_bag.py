"""A trial's log as a ROS 2 bag (rosbag2, MCAP or SQLite): :func:`read_bag`.

Internal to :mod:`pd_ilc.session.alignment`, which puts the bag's absolute time onto the
trial's and documents the format; read with the ``rosbags`` library (``pd-ilc[ros]``, no
ROS install).

A bag holds ``sensor_msgs/msg/JointState`` messages on a topic (``/joint_states``): joints
by name, position [rad], velocity [rad/s], effort [N m] (the applied torque), a header stamp
in absolute time. The messages of one stamp are merged (a robot may publish its joints over
several messages per tick); a stamp that lacks a joint (a lost message) is left out, and the
gap it leaves is interpolated over like any other. The robot-side runner may record the
command it ran on :data:`START_TOPIC` (``std_msgs/msg/String``, the command's lines
``# trial = j`` and ``# command = <sha256>``, and ``# start = <ns>``: the trial's start in
the joint states' clock).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._arguments import check_paths
from .._optional import optional_import
from .._validation import FloatArray, frozen, shown, whole_number
from ..errors import ConfigError
from ._log_csv import TrialLog

#: The joint states' topic a bag is read from unless told otherwise.
STATE_TOPIC = "/joint_states"
#: The topic of the runner's start message (the command's trial, checksum and start).
START_TOPIC = "/pd_ilc/command"
STATE_TYPE = "sensor_msgs/msg/JointState"
START_TYPE = "std_msgs/msg/String"
#: Where a row's time comes from: the message's header stamp, or the bag's receive time.
STAMPS = ("header", "receive")
#: Where the speeds come from: the messages' velocity arrays, or the positions
#: (differentiated, second order in the log step: np.gradient).
VELOCITIES = ("logged", "positions")


@dataclass(frozen=True)
class BagOptions:
    """How to read a bag: the topics, the stamps, and what the user states about it.

    Attributes:
        topic: the JointState topic of the robot's state.
        stamp: ``"header"`` (the messages' header stamps) or ``"receive"`` (the bag's
            receive times; the messages of one tick, merged by their header stamp, take
            the first one's).
        effort_topic: a JointState topic whose effort is the commanded torque (taken
            instead of ``topic``'s effort, linear between its stamps), or None.
        velocity: ``"logged"``, or ``"positions"`` (the speeds differentiated from the
            positions, for a robot that publishes none).
        trial: the trial the bag is of (when the bag holds no start message), or None.
        command: the sha256 of the command it ran, likewise.
        start: the trial's start [ns, the bag's clock of ``stamp``], or None (the start
            message's, else fitted).
    """

    topic: str = STATE_TOPIC
    stamp: str = "header"
    effort_topic: str | None = None
    velocity: str = "logged"
    trial: int | None = None
    command: str | None = None
    start: int | None = None

    def __post_init__(self) -> None:
        for name, allowed in (("stamp", STAMPS), ("velocity", VELOCITIES)):
            if getattr(self, name) not in allowed:
                raise ConfigError(
                    f"{name} = {getattr(self, name)!r} is not one of {', '.join(allowed)}",
                    name=name,
                    value=getattr(self, name),
                )
        for name in ("topic", "effort_topic"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, str) or not value.startswith("/")):
                raise ConfigError(
                    f"{name} = {value!r} is not a ROS topic; give its full name, e.g. "
                    f"{STATE_TOPIC}",
                    name=name,
                    value=value,
                )
        if self.trial is not None:
            object.__setattr__(self, "trial", whole_number(self.trial, "trial"))
        if self.start is not None:
            what = "a whole number of ns in the bag's clock (>= 0)"
            object.__setattr__(self, "start", whole_number(self.start, "start", what=what))
        command = self.command
        if command is not None and not (
            isinstance(command, str) and re.fullmatch(r"[0-9a-f]{64}", command)
        ):
            raise ConfigError(
                f"command = {shown(command)} is not a command's sha256 (64 hexadecimal digits, "
                "the command file's '# command = ...' line)",
                name="command",
                value=command,
            )


@dataclass(frozen=True)
class StartMessage:
    """The runner's start message: the command it ran and when.

    Attributes:
        trial: the command's trial index.
        command: the command's sha256.
        start: the trial's start [ns] (its ``# start`` line, else the message's receive time).
        stated: whether the start came from a ``# start`` line.
    """

    trial: int
    command: str
    start: int
    stated: bool


@dataclass(frozen=True)
class JointStates:
    """A bag's joint states merged per stamp, in the robot's joint order, absolute time.

    Attributes:
        stamps: (m,) increasing stamps [ns].
        q: (m, nv) joint angles [rad].
        dq: (m, nv) joint speeds [rad/s].
        tau: (m, nv) applied (or, with an effort topic, commanded) torque [N m].
        start: the runner's start message, or None.
        source: the bag's folder.
        topic: the joint states' topic.
        dropped: stamps left out because a joint was missing (a lost message).
        options: how the bag was read.
    """

    stamps: np.ndarray
    q: FloatArray
    dq: FloatArray
    tau: FloatArray
    start: StartMessage | None
    source: str
    topic: str
    dropped: int
    options: BagOptions

    def seconds(self, start: int) -> FloatArray:
        """The stamps as time from ``start`` [s] (integer ns first: no rounding of epochs)."""
        return (self.stamps - np.int64(start)).astype(np.float64) * 1e-9

    def log(self, start: int, trial: int, command: str) -> TrialLog:
        """The log of the trial that starts at ``start`` [ns] (time from it [s])."""
        return TrialLog(
            t=frozen(self.seconds(start)),
            q=self.q,
            dq=self.dq,
            tau=self.tau,
            trial=trial,
            command=command,
            source=self.source,
            stamps=tuple(int(s) for s in self.stamps),
            topic=self.topic,
        )


def stamp_text(ns: int) -> str:
    """A stamp [ns] as seconds with nine decimals (exact)."""
    sign = "-" if ns < 0 else ""
    ns = abs(int(ns))
    return f"{sign}{ns // 10**9}.{ns % 10**9:09d}"


def read_bag(path: str | Path, joint_names: Sequence[str], options: BagOptions) -> JointStates:
    """Read a bag's joint states (and the runner's start message, if any).

    Args:
        path: the bag's folder (``metadata.yaml`` and the ``.mcap`` or ``.db3``).
        joint_names: the robot's joints; the bag's are matched by name (others ignored).
        options: topics and stamps.

    Raises:
        ConfigError: not a bag, no such topic or no message on it, another robot's joints,
            a message without velocity or effort, a joint twice at one stamp, stamps that
            go back, two start messages (each named with the topic, the stamp and the fix).
        MissingDependencyError: ``rosbags`` is not installed.
    """
    check_paths(path=path)
    optional_import("rosbags", "reading ROS 2 bags")
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    folder = Path(path)
    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        reader = Reader(folder)
        reader.open()
    except Exception as exc:  # rosbags raises its own errors, and OSError, for a non-bag
        raise ConfigError(
            f"{folder} is not a readable rosbag2 bag ({type(exc).__name__}: {exc}); give the "
            "bag's folder (metadata.yaml and its .mcap or .db3 file), one bag per trial",
            name="log",
            value=str(folder),
        ) from None
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        _check_topic(folder, topics, options.topic, "--topic")
        if options.effort_topic is not None:
            _check_topic(folder, topics, options.effort_topic, "--effort-topic")
        start = _start_message(reader, store, folder, topics)
        states = _joint_states(reader, store, folder, joint_names, options)
    finally:
        reader.close()
    stamps, q, dq, tau, dropped = states
    if options.velocity == "positions":
        dq = np.gradient(q, stamps.astype(np.float64) * 1e-9, axis=0)
    return JointStates(
        stamps=frozen(stamps),
        q=frozen(q),
        dq=frozen(dq),
        tau=frozen(tau),
        start=start,
        source=str(folder),
        topic=options.topic,
        dropped=dropped,
        options=options,
    )


def _check_topic(folder: Path, topics: dict[str, str], topic: str, flag: str) -> None:
    if topic not in topics:
        listed = ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "none"
        raise ConfigError(
            f"{folder} has no topic {topic}; its topics: {listed}. Name the robot's "
            f"joint states with {flag} TOPIC",
            name="topic",
            value=topic,
        )
    if topics[topic] != STATE_TYPE:
        raise ConfigError(
            f"{folder}, topic {topic} holds {topics[topic]}, not {STATE_TYPE}; name the "
            f"robot's joint states with {flag} TOPIC",
            name="topic",
            value=topic,
        )


def _stamp(msg: Any, receive: int, stamp: str) -> int:
    if stamp == "receive":
        return int(receive)
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def _start_message(reader: Any, store: Any, folder: Path, topics: dict[str, str]) -> Any:
    """The runner's start message on :data:`START_TOPIC`, or None."""
    if topics.get(START_TOPIC) != START_TYPE:
        return None
    found: list[StartMessage] = []
    connections = [c for c in reader.connections if c.topic == START_TOPIC]
    for connection, receive, raw in reader.messages(connections=connections):
        text = store.deserialize_cdr(raw, connection.msgtype).data
        lines = {}
        for line in str(text).splitlines():
            key, eq, value = line.lstrip("# ").partition("=")
            if eq:
                lines[key.strip()] = value.strip()
        try:
            trial = int(lines["trial"])
            command = lines["command"]
            stated = "start" in lines
            start = int(lines["start"]) if stated else int(receive)
        except (KeyError, ValueError):
            raise ConfigError(
                f"{folder}, topic {START_TOPIC} at receive time {stamp_text(receive)} s: "
                f"{str(text)[:120]!r} is not a start message; it holds the command's lines "
                "'# trial = j' and '# command = <sha256>' (and '# start = <ns>')",
                name="start",
                value=str(text)[:120],
            ) from None
        found.append(StartMessage(trial, command, start, stated))
    if len(found) > 1:
        raise ConfigError(
            f"{folder}, topic {START_TOPIC}: {len(found)} start messages (trials "
            f"{[m.trial for m in found]}); a bag holds one trial: record each trial in its "
            "own bag",
            name="start",
            value=len(found),
        )
    return found[0] if found else None


def _joint_states(
    reader: Any, store: Any, folder: Path, joint_names: Sequence[str], options: BagOptions
) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray, int]:
    """Stamps, q, dq, tau merged per stamp, and the number of incomplete stamps left out."""
    index = {name: i for i, name in enumerate(joint_names)}
    nv = len(joint_names)
    topic = options.topic
    need_effort = options.effort_topic is None
    need_velocity = options.velocity == "logged"
    rows: dict[int, np.ndarray] = {}  # tick -> (3, nv): q, dq, tau (NaN: not seen yet)
    # A tick is its header stamp; its time is that stamp, or (--stamp receive) the first
    # receive time of its messages (a tick split over messages is received piece by piece).
    times: dict[int, int] = {}
    seen: set[str] = set()
    latest: int | None = None
    connections = [c for c in reader.connections if c.topic == topic]
    for connection, receive, raw in reader.messages(connections=connections):
        msg = store.deserialize_cdr(raw, connection.msgtype)
        stamp = _stamp(msg, receive, options.stamp)
        header = _stamp(msg, receive, "header")
        tick = header if header else stamp  # no header stamp: each message a tick of its own
        where = f"{folder}, topic {topic} at stamp {stamp_text(stamp)} s"
        names = list(msg.name)
        seen.update(names)
        arrays = {"position": msg.position, "velocity": msg.velocity, "effort": msg.effort}
        for field, needed, fix in (
            ("position", True, "publish the joints' positions"),
            (
                "velocity",
                need_velocity,
                "publish velocities, or take them from the positions (--velocity positions)",
            ),
            (
                "effort",
                need_effort,
                "publish the applied effort, or name a topic of the commanded effort "
                "(--effort-topic)",
            ),
        ):
            size = len(arrays[field])
            if size == len(names) or (size == 0 and not needed):
                continue
            what = "no" if size == 0 else f"{size}"
            raise ConfigError(
                f"{where}: {what} {field} values for the {len(names)} joints {names}; "
                f"the robot's state must hold each joint's {field}: {fix}",
                name=field,
                value=stamp,
            )
        if tick not in rows:
            if options.stamp == "header" and latest is not None and stamp < latest:
                raise ConfigError(
                    f"{where}: the time goes back {(latest - stamp) * 1e-9:.6g} s from stamp "
                    f"{stamp_text(latest)} s (a clock jump, or two recordings in one bag); "
                    "record the trial again into a bag of its own, or read the bag's receive "
                    "times (--stamp receive)",
                    name="t",
                    value=stamp,
                )
            rows[tick] = np.full((3, nv), np.nan)
            times[tick] = stamp
            latest = stamp
        row = rows[tick]
        for m, name in enumerate(names):
            i = index.get(name)
            if i is None:
                continue
            if not np.isnan(row[0, i]):
                raise ConfigError(
                    f"{where}: joint {name!r} appears twice at this stamp; a robot publishes "
                    "each joint once per tick (are two publishers on the topic?)",
                    name="name",
                    value=name,
                )
            row[0, i] = arrays["position"][m]
            row[1, i] = arrays["velocity"][m] if need_velocity else 0.0
            row[2, i] = arrays["effort"][m] if need_effort else 0.0
    if not rows:
        raise ConfigError(
            f"{folder}, topic {topic}: no messages; record the robot's joint states on it "
            "during the trial (or name the topic that holds them with --topic)",
            name="topic",
            value=topic,
        )
    missing = [name for name in joint_names if name not in seen]
    if missing:
        raise ConfigError(
            f"{folder}, topic {topic} names the joints {sorted(seen)}, the robot's are "
            f"{list(joint_names)} ({missing} never appear): a bag of another robot? Record "
            "the experiment's robot, whose URDF names its joints as the bag does",
            name="joint_names",
            value=sorted(seen),
        )
    ticks = sorted(rows, key=lambda k: times[k])
    stamps = np.array([times[k] for k in ticks], dtype=np.int64)
    table = np.stack([rows[k] for k in ticks])  # (m, 3, nv)
    bad = np.flatnonzero(~np.all(np.isfinite(table), axis=(1, 2)))
    complete = np.ones(stamps.size, dtype=bool)
    complete[bad] = False
    for k in bad:
        if not np.isnan(table[k, 0]).any():  # all joints there: a NaN value, not a loss
            raise ConfigError(
                f"{folder}, topic {topic} at stamp {stamp_text(int(stamps[k]))} s: a value is "
                "not a finite number (a sensor dropout?); record the trial again",
                name="position",
                value=int(stamps[k]),
            )
    if complete.sum() < 2:
        raise ConfigError(
            f"{folder}, topic {topic}: {int(complete.sum())} of {stamps.size} stamps hold all "
            f"the robot's joints {list(joint_names)}; a tick's messages share one header "
            "stamp (are the joints published with different stamps, or none?)",
            name="topic",
            value=topic,
        )
    stamps, table = stamps[complete], table[complete]
    tau = table[:, 2].copy()
    if options.effort_topic is not None:
        tau = _effort(reader, store, folder, joint_names, options, stamps)
    return stamps, table[:, 0].copy(), table[:, 1].copy(), tau, int(bad.size)


def _effort(
    reader: Any,
    store: Any,
    folder: Path,
    joint_names: Sequence[str],
    options: BagOptions,
    stamps: np.ndarray,
) -> FloatArray:
    """The effort topic's torque at ``stamps``, per joint linear between its own stamps."""
    topic = str(options.effort_topic)
    series: dict[str, list[tuple[int, float]]] = {name: [] for name in joint_names}
    connections = [c for c in reader.connections if c.topic == topic]
    for connection, receive, raw in reader.messages(connections=connections):
        msg = store.deserialize_cdr(raw, connection.msgtype)
        stamp = _stamp(msg, receive, options.stamp)
        if len(msg.effort) != len(msg.name):
            raise ConfigError(
                f"{folder}, topic {topic} at stamp {stamp_text(stamp)} s: "
                f"{len(msg.effort)} effort values for the joints {list(msg.name)}; the "
                "effort topic must hold each joint's commanded torque",
                name="effort",
                value=stamp,
            )
        for name, value in zip(msg.name, msg.effort, strict=True):
            if name in series:
                series[name].append((stamp, float(value)))
    tau = np.empty((stamps.size, len(joint_names)))
    for i, name in enumerate(joint_names):
        points = sorted(series[name])
        if len(points) < 2:
            raise ConfigError(
                f"{folder}, topic {topic}: {len(points)} effort values of joint {name!r}; the "
                "effort topic must cover the trial (or read the effort of the joint states: "
                "no --effort-topic)",
                name="effort_topic",
                value=topic,
            )
        at = np.array([p[0] for p in points], dtype=np.int64)  # integer ns: epochs exact
        u = np.array([p[1] for p in points])
        start = int(stamps[0])
        tau[:, i] = np.interp((stamps - start) * 1e-9, (at - start) * 1e-9, u)
    return tau


__all__ = [
    "STAMPS",
    "START_TOPIC",
    "START_TYPE",
    "STATE_TOPIC",
    "STATE_TYPE",
    "VELOCITIES",
    "BagOptions",
    "JointStates",
    "StartMessage",
    "read_bag",
    "stamp_text",
]
