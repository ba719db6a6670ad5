"""The compiled MuJoCo model is the robot's: its inverse dynamics equals Pinocchio's RNEA
to rounding (1e-12 of the torque; both are exact rigid-body algorithms in double), and a
robot edited in Python, which its URDF file does not describe, is refused."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest
from _arms import tree_urdf

from pd_ilc.errors import MissingDependencyError, RobotModelError
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.model.robot import load_robot
from pd_ilc.sim import time_grid
from pd_ilc.sim.mujoco import MujocoPlant, compile_robot

MISSING = (
    r"the Python package 'mujoco', needed by the MuJoCo plant, is not installed: "
    r'pip install "pd-ilc\[mujoco\]" \(or pip install mujoco\)'
)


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


def test_each_joint_has_a_motor_in_pd_ilcs_order(tmp_path):
    # Actuator i drives pd-ilc's joint i with gear 1 and no limit (a trial sets its own),
    # also on a branched arm whose joints MuJoCo orders differently.
    for robot in (load_robot("ur5"), load_robot(tree_urdf(tmp_path / "tree.urdf"))):
        model = compile_robot(robot).model
        assert model.nu == robot.nv
        names = [model.joint(int(j)).name for j in model.actuator_trnid[:, 0]]
        assert names == list(robot.joint_names)
        assert (model.actuator_trntype == int(mujoco.mjtTrn.mjTRN_JOINT)).all()
        assert (model.actuator_gear[:, 0] == 1.0).all() and not model.actuator_gear[:, 1:].any()
        assert (model.actuator_gainprm[:, 0] == 1.0).all() and not model.actuator_biasprm.any()
        assert not model.actuator_ctrllimited.any() and not model.actuator_forcelimited.any()
        assert not model.jnt_actfrclimited.any()  # not the URDF's effort: the trial's limit
        # ctrl acts as a joint torque: qfrc_actuator is ctrl, in the plant's dof order
        data = mujoco.MjData(model)
        data.ctrl[:] = np.arange(1.0, robot.nv + 1)
        mujoco.mj_forward(model, data)
        compiled = compile_robot(robot)
        np.testing.assert_array_equal(data.qfrc_actuator[compiled.dof], data.ctrl)


def test_plant_edited_in_python_is_refused(paper_robot):
    heavy = with_payload(paper_robot, 2.0, "tool")
    with pytest.raises(RobotModelError, match=r"is not the robot's.*with_payload"):
        _ = MujocoPlant(heavy).compiled


def test_missing_mujoco_names_the_extra(paper_robot, monkeypatch):
    # every use of mujoco (compile, run, describe) imports it here, on first use
    monkeypatch.setitem(sys.modules, "mujoco", None)
    plant = MujocoPlant(paper_robot)
    calls = {
        "compile": lambda: compile_robot(paper_robot),
        "run": lambda: plant.run(time_grid(0.1, 1e-3), []),
        "describe": plant.describe,
    }
    for name, call in calls.items():
        with pytest.raises(MissingDependencyError, match=MISSING) as info:
            call()
        assert info.value.name == "mujoco" and info.value.extra == "mujoco", name
