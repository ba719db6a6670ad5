"""ROS 2 bags of joint states for the tests, written with rosbags (as a robot records them)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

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
            for half in halves:
                if number not in dropped:
                    values = [a[k, half] if a.shape[1] else a[k, :0] for a in (q, dq, tau)]
                    msg = joint_state([names[i] for i in half], int(stamp), *values)
                    data = STORE.serialize_cdr(msg, "sensor_msgs/msg/JointState")
                    writer.write(conn, int(received[k]), data)
                number += 1
    return path
