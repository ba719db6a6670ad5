"""ROS 2 bags of joint states for the tests, written with rosbags (as a robot records them)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from _toml import (
    CONTINUOUS,
    PAPER_TRAJECTORY,
    ROBOT,
    case_table,
    experiment_text,
    run_table,
    table,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from scipy.interpolate import CubicHermiteSpline

STORE = get_typestore(Stores.ROS2_HUMBLE)
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite": StoragePlugin.SQLITE3}


def joint_state(names, stamp, q, dq, tau):
    types = STORE.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](
            sec=int(stamp // 10**9), nanosec=int(stamp % 10**9)
        ),
        frame_id="",
    )
    return types["sensor_msgs/msg/JointState"](
        header=header,
        name=list(names),
        position=np.asarray(q, dtype=np.float64),
        velocity=np.asarray(dq, dtype=np.float64),
        effort=np.asarray(tau, dtype=np.float64),
    )


def write_bag(
    path: Path,
    names: Sequence[str],
    stamps: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    *,
    storage: str = "mcap",
    split: bool = False,
    drop: Sequence[int] = (),
    start: str | None = None,
    start_at: int | None = None,
    topic: str = "/joint_states",
    receive_delay: int = 150_000,
    received: np.ndarray | None = None,
) -> Path:
    """A bag of JointState messages at ``stamps`` [ns] (header stamps; received later).

    ``split``: each stamp's joints over two messages; ``drop``: message numbers left out
    (with ``split``, one of the two halves); ``start``: the runner's start message text,
    received at ``start_at`` [ns]; ``received``: the receive times [ns] (default the stamps
    plus ``receive_delay``).
    """
    received = stamps + receive_delay if received is None else received
    nv = len(names)
    halves = [list(range(nv))] if not split else [list(range(nv // 2)), list(range(nv // 2, nv))]
    with Writer(path, version=8, storage_plugin=STORAGES[storage]) as writer:
        conn = writer.add_connection(topic, "sensor_msgs/msg/JointState", typestore=STORE)
        if start is not None:
            cmd = writer.add_connection("/pd_ilc/command", "std_msgs/msg/String", typestore=STORE)
            text = STORE.types["std_msgs/msg/String"](data=start)
            writer.write(
                cmd,
                int(stamps[0] if start_at is None else start_at),
                STORE.serialize_cdr(text, "std_msgs/msg/String"),
            )
        number = 0
        dropped = set(drop)
        for k, stamp in enumerate(stamps):
            for part, half in enumerate(halves):
                if number not in dropped:
                    values = [a[k, half] if a.shape[1] else a[k, :0] for a in (q, dq, tau)]
                    msg = joint_state([names[i] for i in half], int(stamp), *values)
                    data = STORE.serialize_cdr(msg, "sensor_msgs/msg/JointState")
                    writer.write(conn, int(received[k]) + 50_000 * part, data)  # halves apart
                number += 1
    return path


# -- a session's trial as a ros2_control arm records it ------------------------------

NAMES = ("joint1", "joint2")
DURATION = 0.5  # [s]
DT = 1e-3  # [s]
JITTER = 2e-4  # [s]
LAG = 3e-3  # [s] the arm follows qd this late (a PD's tracking lag)
PRE, POST = 0.3, 0.2  # [s] recorded before and after the trial
EFFORT_STD = 1e-3  # [N m] noise of the logged effort


def experiment(tmp_path: Path, rate: float) -> Path:
    tables = [
        ROBOT,
        PAPER_TRAJECTORY,
        run_table(trials=3, duration=DURATION, dt=DT, torque_limit=[2000.0, 2000.0]),
        table("session", max_torque_rate=1e7),
    ]
    # A session needs the arm's controller; the bags here are written, not simulated, so
    # the arm at the grid's rate is taken as continuous on purpose.
    if rate < 1 / DT:
        # the sampled loop holds the switched law's gains up to its stable beta
        tables.append(case_table("pd", law="switched", beta_max="stable"))
        tables.append(table("controller", frequency=rate, hold="zoh"))
    else:
        tables.append(case_table("pd", law="switched"))
        tables.append(CONTINUOUS)
    path = tmp_path / f"arm_{rate:g}.toml"
    path.write_text(experiment_text("bags", *tables))
    return path


def motion(command, rate, seed):
    """Stamps [ns] (random epoch, jitter), and q, dq, tau of a lagging arm under the PD."""
    rng = np.random.default_rng(seed)
    start = int(rng.integers(1_600_000_000, 1_800_000_000)) * 10**9 + int(rng.integers(10**9))
    nominal = np.arange(-PRE, DURATION + POST, 1.0 / rate)
    t_rel = nominal + rng.uniform(-JITTER, JITTER, nominal.size)
    stamps = start + np.round(t_rel * 1e9).astype(np.int64)
    t = (stamps - start).astype(np.float64) * 1e-9  # the times a reader gets back
    spline = CubicHermiteSpline(command.t, command.qd, command.dqd, axis=0)
    inside = np.clip(t, 0.0, DURATION)
    q = spline(np.clip(t - LAG, 0.0, DURATION))
    dq = spline(np.clip(t - LAG, 0.0, DURATION), 1)
    ff = np.column_stack(
        [np.interp(inside, command.t, command.feedforward[:, i]) for i in range(2)]
    )
    tau = (spline(inside) - q) @ command.kp.T + (spline(inside, 1) - dq) @ command.kd.T + ff
    tau += rng.normal(0.0, EFFORT_STD, tau.shape)  # the drive's effort reading
    return start, stamps, t, q, dq, tau


def start_text(command, start=None):
    text = f"# trial = {command.trial}\n# command = {command.sha256}\n"
    return text if start is None else text + f"# start = {start}\n"
