"""A robot-side runner for ROS 2: replay a command on a (simulated) arm, record a bag.

What a ros2_control set-up does for a ``pd-ilc learn`` session, without ROS: read trial
j's command (``commands/trial_NNNN.npz``, ``.csv``, or the JointTrajectory bag of
``pd_ilc.session._command_ros.command_bag``), publish the command's two header lines on
``/pd_ilc/command`` at the trial's start (``std_msgs/msg/String``, with ``# start = <ns>``),
run it, and record ``sensor_msgs/msg/JointState`` on ``/joint_states`` into a rosbag2 bag
(MCAP or SQLite) with absolute stamps, as ``ros2 bag record`` would::

    pd-ilc learn arm.toml --out session/
    python examples/ros_runner.py session/commands/trial_0000.npz --robot paper \
        --out bag0/
    pd-ilc learn session/ --record bag0/            # stores trial 0, writes trial 1's

The arm is the simulated one of ``examples/external_robot.py`` (its PD on the command,
sensor noise, a log at ``--rate`` Hz with stamp jitter); the bag also holds ``--pre`` and
``--post`` seconds of the arm at rest before and after the trial, as a recording started
by hand does. Messages are written with ``rosbags`` (``pip install "pd-ilc[ros]"``).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from pd_ilc.model.robot import load_robot
from pd_ilc.session import Command, read_command

STORE = get_typestore(Stores.ROS2_HUMBLE)
STATE_TOPIC = "/joint_states"
START_TOPIC = "/pd_ilc/command"
PRE = 0.2  # [s] recorded before the trial starts
POST = 0.1  # [s] and after it ends
RECEIVE_DELAY = 200_000  # [ns] from a message's stamp to the recorder receiving it


def external_robot() -> Any:
    """examples/external_robot.py (the simulated arm), imported from beside this file."""
    path = Path(__file__).resolve().with_name("external_robot.py")
    spec = importlib.util.spec_from_file_location("external_robot", path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def joint_state(names: Sequence[str], stamp: int, q, dq, tau) -> Any:
    """A sensor_msgs/msg/JointState at ``stamp`` [ns]."""
    types = STORE.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9),
        frame_id="",
    )
    return types["sensor_msgs/msg/JointState"](
        header=header,
        name=list(names),
        position=np.asarray(q, dtype=np.float64),
        velocity=np.asarray(dq, dtype=np.float64),
        effort=np.asarray(tau, dtype=np.float64),
    )


def record(
    command: Command,
    t: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    out: Path,
    *,
    start: int,
    rate: float,
    storage: str = "mcap",
    split: bool = False,
    start_message: bool = True,
) -> Path:
    """Write the run's bag: the arm at rest, the trial from ``start`` [ns], at rest again.

    Args:
        command: the command that ran.
        t: (m,) log times from the trial's start [s].
        q: (m, nv) the logged joint angles [rad].
        dq: (m, nv) the logged speeds [rad/s].
        tau: (m, nv) the applied torque [N m].
        out: the bag's folder (new).
        start: the trial's start [ns since the epoch].
        rate: the log's rate [Hz] (for the rest before and after).
        storage: "mcap" or "sqlite3".
        split: publish each tick's joints over two messages (as some drivers do).
        start_message: publish the command's lines on /pd_ilc/command at the start.
    """
    before = -np.arange(round(PRE * rate), 0, -1) / rate
    after = t[-1] + np.arange(1, int(POST * rate) + 1) / rate
    times = np.concatenate([before, t, after])
    rest = np.zeros((before.size, command.nv)), np.zeros((after.size, command.nv))
    positions = np.vstack([rest[0] + q[0], q, rest[1] + q[-1]])
    speeds = np.vstack([rest[0], dq, rest[1]])
    efforts = np.vstack([rest[0] + tau[0], tau, rest[1] + tau[-1]])
    stamps = start + np.round(times * 1e9).astype(np.int64)
    nv = command.nv
    halves = [range(nv)] if not split else [range(nv // 2), range(nv // 2, nv)]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(out, version=8, storage_plugin=plugin) as writer:
        states = writer.add_connection(STATE_TOPIC, "sensor_msgs/msg/JointState", typestore=STORE)
        if start_message:
            lines = writer.add_connection(START_TOPIC, "std_msgs/msg/String", typestore=STORE)
            text = f"# trial = {command.trial}\n# command = {command.sha256}\n# start = {start}\n"
            message = STORE.types["std_msgs/msg/String"](data=text)
            data = STORE.serialize_cdr(message, "std_msgs/msg/String")
            writer.write(lines, start + RECEIVE_DELAY, data)
        for k, stamp in enumerate(stamps):
            for half in halves:
                joints = list(half)
                msg = joint_state(
                    [command.joint_names[i] for i in joints],
                    int(stamp),
                    positions[k, joints],
                    speeds[k, joints],
                    efforts[k, joints],
                )
                data = STORE.serialize_cdr(msg, "sensor_msgs/msg/JointState")
                writer.write(states, int(stamp) + RECEIVE_DELAY, data)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Read a command, run it on the simulated arm, record the bag; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", type=Path, help="the command (.npz, .csv or a bag folder)")
    parser.add_argument("--robot", required=True, help="the arm (bundled name or URDF path)")
    parser.add_argument("--out", type=Path, required=True, help="the bag's folder to write")
    parser.add_argument("--rate", type=float, default=500.0, help="log rate [Hz] (default 500)")
    parser.add_argument("--jitter", type=float, default=2e-4, help="stamp jitter [s]")
    parser.add_argument("--seed", type=int, default=0, help="noise and jitter seed")
    parser.add_argument(
        "--start-time",
        type=int,
        default=None,
        help="the trial's start [ns since the epoch] (default now)",
    )
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--split", action="store_true", help="joints over two messages a tick")
    parser.add_argument(
        "--no-start-message",
        dest="start_message",
        action="store_false",
        help="record no /pd_ilc/command (then pd-ilc learn needs --trial, --command)",
    )
    args = parser.parse_args(argv)
    command = read_command(args.command)
    arm = external_robot()
    t, q, dq, tau = arm.run_command(
        command, load_robot(args.robot), rate=args.rate, jitter=args.jitter, seed=args.seed
    )
    start = time.time_ns() if args.start_time is None else args.start_time
    record(
        command,
        t,
        q,
        dq,
        tau,
        args.out,
        start=start,
        rate=args.rate,
        storage=args.storage,
        split=args.split,
        start_message=args.start_message,
    )
    print(
        f"trial {command.trial}: {t.size} joint states at {args.rate:g} Hz from "
        f"{start // 10**9}.{start % 10**9:09d} s -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
