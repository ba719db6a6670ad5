"""A command as a ROS 2 bag (JointTrajectory + metadata): read back with rosbags, the NPZ's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _toml import CONTINUOUS, PAPER_TRAJECTORY, ROBOT, case_table, experiment_text, run_table
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from pd_ilc.errors import ConfigError
from pd_ilc.session import IlcSession, read_command
from pd_ilc.session._command_ros import METADATA_KEY, TRAJECTORY_TOPIC, command_bag

EXPERIMENT = experiment_text(
    "command-bag",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=3, duration=0.3, dt=1e-3, torque_limit=[2000.0, 2000.0]),
    case_table("pd", law="switched"),
    CONTINUOUS,
)


@pytest.fixture(scope="module")
def command(tmp_path_factory):
    """Trial 1's command (a non-zero feedforward), from a session."""
    root = tmp_path_factory.mktemp("cmd")
    (root / "e.toml").write_text(EXPERIMENT)
    with IlcSession.start(root / "e.toml", root / "s") as session:
        c = session.command
        t = c.t
        session.record(t, c.qd - 1e-3 * np.sin(7 * t)[:, None], c.dqd, np.ones_like(c.qd))
        return session.command_file("npz")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_the_bag_holds_the_npz_command(command, storage, tmp_path):
    npz = read_command(command)
    assert np.abs(npz.feedforward).max() > 0
    bag = command_bag(npz, tmp_path / "cmd", storage=storage)
    back = read_command(bag)  # checksum verified
    assert back.sha256 == npz.sha256
    for name in ("t", "qd", "dqd", "kp", "kd", "feedforward", "q0", "dq0", "torque_limit"):
        np.testing.assert_array_equal(getattr(back, name), getattr(npz, name))
    assert back.joint_names == npz.joint_names and back.trial == npz.trial == 1
    # read with rosbags alone, as a ROS 2 runner would
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(bag) as reader:
        (conn,) = [c for c in reader.connections if c.topic == TRAJECTORY_TOPIC]
        assert conn.msgtype == "trajectory_msgs/msg/JointTrajectory"
        ((_, _, raw),) = list(reader.messages(connections=[conn]))
    msg = store.deserialize_cdr(raw, conn.msgtype)
    info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    meta = json.loads(info["rosbag2_bagfile_information"]["custom_data"][METADATA_KEY])
    assert list(msg.joint_names) == list(npz.joint_names)
    points = msg.points
    assert len(points) == npz.t.size
    np.testing.assert_array_equal([p.positions for p in points], npz.qd)
    np.testing.assert_array_equal([p.velocities for p in points], npz.dqd)
    np.testing.assert_array_equal([p.effort for p in points], npz.feedforward)
    ns = np.array([p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in points])
    np.testing.assert_array_equal(ns, np.round(npz.t * 1e9).astype(np.int64))
    assert meta["kp"] == npz.kp.tolist() and meta["sha256"] == npz.sha256


def test_a_bag_that_is_no_command_is_refused(command, tmp_path):
    with pytest.raises(ConfigError, match=r"is not a readable rosbag2 bag .*use the command bag"):
        read_command(tmp_path)
    bag = command_bag(read_command(command), tmp_path / "cmd")
    with pytest.raises(ConfigError, match=r"cmd exists; a command bag is written into a new"):
        command_bag(read_command(command), bag)
