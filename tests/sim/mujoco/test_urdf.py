"""The URDF as MuJoCo compiles it: visuals, collisions, dynamics and mimics gone, locked
joints fixed at their value (checked by compiling it: MuJoCo's inverse dynamics of the
rewritten file equals Pinocchio's of the reduced model to 1e-12)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from _arms import chain_urdf, continuous_paper_urdf

from pd_ilc.errors import RobotModelError
from pd_ilc.model.robot import load_robot
from pd_ilc.model.urdf_sources import read_urdf_xml
from pd_ilc.sim.mujoco import compile_robot, mujoco_urdf


def test_what_mujoco_does_not_read_is_removed():
    robot = load_robot("ur5")
    original, _ = read_urdf_xml(Path(robot.urdf_path))
    root = ET.fromstring(mujoco_urdf(robot))
    for tag in ("visual", "collision", "dynamics"):
        assert list(original.iter(tag)) and not list(root.iter(tag)), tag
    assert not list(root.iter("mimic"))
    (compiler,) = root.findall("mujoco/compiler")
    assert compiler.attrib == {"discardvisual": "true", "fusestatic": "false"}
    # the bodies stay as they were, and the joints but for their <dynamics>
    inertials = [ET.tostring(e) for e in original.iter("inertial")]
    assert inertials and [ET.tostring(e) for e in root.iter("inertial")] == inertials
    joints = [
        (j.attrib, [c.attrib for c in j if c.tag != "dynamics"]) for j in original.iter("joint")
    ]
    assert [(j.attrib, [c.attrib for c in j]) for j in root.iter("joint")] == joints


def test_locked_and_continuous_joints(tmp_path):
    # Locked revolute joints at nonzero angles, a locked prismatic one, the Panda with its
    # fingers locked: MuJoCo's model with those joints made fixed equals Pinocchio's
    # reduced model. Continuous joints (nq = 2 in Pinocchio) are hinges in MuJoCo.
    robots = [
        load_robot(chain_urdf(tmp_path / "c.urdf", 4), locked={"j1": 0.7, "j3": -1.1}),
        load_robot(chain_urdf(tmp_path / "p.urdf", 3, joint_type="prismatic"), locked={"j0": 0.3}),
        load_robot("panda", locked={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03}),
        load_robot(continuous_paper_urdf(tmp_path / "continuous.urdf")),
    ]
    for robot in robots:
        compiled = compile_robot(robot)
        assert compiled.model.nv == compiled.model.nq == robot.nv
        assert compiled.self_check < 1e-12
    wrong = load_robot(chain_urdf(tmp_path / "w.urdf", 4), locked={"j1": 0.0})
    object.__setattr__(wrong, "locked_joints", (("j1", (0.7,)),))  # the file's lock is 0
    with pytest.raises(RobotModelError, match="is not the robot's"):
        compile_robot(wrong)


def test_what_cannot_be_rewritten_is_refused(tmp_path):
    robot = load_robot(chain_urdf(tmp_path / "c.urdf", 3))
    cases = {
        "urdf_path": (None, r"has no URDF file \(urdf_path is None\).*load_robot\(path\)"),
        "locked_joints": (
            (("j9", (0.1,)),),
            r"locks joint 'j9', which its URDF .* no longer has; load the robot again",
        ),
    }
    for field, (value, message) in cases.items():
        edited = load_robot(chain_urdf(tmp_path / f"{field}.urdf", 3))
        object.__setattr__(edited, field, value)
        with pytest.raises(RobotModelError, match=message):
            mujoco_urdf(edited)
    # a lock of two values: not a revolute, continuous or prismatic joint's
    object.__setattr__(robot, "locked_joints", (("j1", (0.1, 0.2)),))
    with pytest.raises(
        RobotModelError, match=r"locked joint 'j1' .* fixes locked revolute, continuous and"
    ):
        mujoco_urdf(robot)
