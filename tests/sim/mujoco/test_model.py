"""The compiled MuJoCo model is the robot's: its inverse dynamics equals Pinocchio's RNEA
to rounding (1e-12 of the torque; both are exact rigid-body algorithms in double), and a
robot edited in Python, which its URDF file does not describe, is refused."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest

from pd_ilc.errors import ConfigError, RobotModelError
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.model.robot import load_robot
from pd_ilc.sim.mujoco import MujocoPlant, compile_robot


@pytest.mark.parametrize("name", ["paper", "ur5"])
def test_inverse_dynamics_equals_pinocchio(name):
    robot = load_robot(name)
    compiled = compile_robot(robot)
    assert compiled.self_check < 1e-12
    data = mujoco.MjData(compiled.model)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, robot.nv)
        v, a = 3 * rng.normal(size=(2, robot.nv))
        data.qpos[compiled.qpos], data.qvel[compiled.dof], data.qacc[compiled.dof] = q, v, a
        mujoco.mj_inverse(compiled.model, data)
        tau = robot.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(
            data.qfrc_inverse[compiled.dof], tau, rtol=0, atol=1e-12 * np.abs(tau).max()
        )
    assert compiled.model.opt.gravity.tolist() == [0.0, 0.0, -9.81]
    assert not compiled.model.dof_damping.any() and not compiled.model.dof_armature.any()


def test_plant_edited_in_python_is_refused(paper_robot):
    heavy = with_payload(paper_robot, 2.0, "tool")
    with pytest.raises(RobotModelError, match=r"is not the robot's.*with_payload"):
        _ = MujocoPlant(heavy).compiled


def test_missing_mujoco_names_the_extra(paper_robot, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ConfigError, match=r'pip install "pd-ilc\[mujoco\]"'):
        compile_robot(paper_robot)
