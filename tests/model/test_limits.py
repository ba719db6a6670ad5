"""URDF limits against the desired trajectory, and effort saturation."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.model.limits import LimitWarning, check_trajectory_limits, effort_torque_limit
from pd_ilc.model.trajectory import minimum_jerk


def test_violations_name_joint_time_and_value():
    robot = pd_ilc.load_robot("ur5")
    end = np.zeros(6)
    end[2] = 4.0  # elbow range is +-pi; minimum jerk peaks at 1.875 * 4 / 1 s = 7.5 rad/s
    traj = minimum_jerk(np.zeros(6), end, 1.0)
    t = np.linspace(0, 1, 101)
    with pytest.raises(ConfigError, match=r"'elbow_joint': desired qd = 4 rad .* at t = 1 s"):
        check_trajectory_limits(robot, traj, t)
    with pytest.warns(LimitWarning, match="elbow_joint") as record:
        found = check_trajectory_limits(robot, traj, t, on_violation="warn")
    messages = [str(w.message) for w in record]
    assert "joint 'elbow_joint': desired |qd'| = 7.5 rad/s (or m/s) at t = 0.5 s" in messages[1]
    assert [(v.joint, v.kind) for v in found] == [
        ("elbow_joint", "upper position"),
        ("elbow_joint", "velocity"),
    ]
    assert check_trajectory_limits(robot, minimum_jerk(np.zeros(6), end / 8, 1.0), t) == ()


def test_effort_limits_saturate_the_applied_torque():
    robot = pd_ilc.load_robot("paper")
    limit = effort_torque_limit(robot, scale=0.01)  # 50 N m: below the paper's gravity torque
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    history = pd_ilc.run_ilc(
        robot, pd_ilc.paper_trajectory(), law, n_trials=1, duration=0.3, torque_limit=limit
    )
    torque = history.trials[0].result.torque
    assert np.abs(torque).max() <= 50.0 + 1e-9
    assert np.isclose(np.abs(torque[:, 0]).max(), 50.0)


def test_a_urdf_without_effort_limits_needs_an_explicit_torque_limit():
    robot = pd_ilc.load_robot("double_pendulum_continuous")
    with pytest.raises(ConfigError, match=r"joints \['joint1', 'joint2'\] .* no positive effort"):
        effort_torque_limit(robot)


def test_urdf_motion_limits_name_the_joints_that_have_none(tmp_path):
    from _arms import chain_urdf

    from pd_ilc.model.limits import check_joint_bounds, urdf_position_limits, urdf_velocity_limit

    robot = pd_ilc.load_robot("ur5")
    lower, upper = urdf_position_limits(robot)
    assert upper[2] == pytest.approx(np.pi) and not lower.flags.writeable
    assert urdf_velocity_limit(robot)[0] == pytest.approx(3.15)
    chain = pd_ilc.load_robot(chain_urdf(tmp_path / "c.urdf", 2, joint_type="continuous"))
    with pytest.raises(ConfigError, match=r"joints \['j0'\] of .* have no finite position"):
        urdf_position_limits(chain)
    with pytest.raises(ConfigError, match=r"lower and upper position limits are given together"):
        check_joint_bounds(None, lower=[0.0])
