"""Robot sources: example-robot-data names, URDF paths, locked joints, documented errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _arms import chain_urdf

import pd_ilc
from pd_ilc.errors import RobotFileNotFoundError, RobotModelError
from pd_ilc.model.urdf_sources import resolve_package_path

PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]


def test_ur5_by_name_is_the_example_robot_data_urdf_and_matches_pin_aba():
    robot = pd_ilc.load_robot("ur5")
    assert robot.nv == 6 and robot.urdf_path is not None
    reference = pin.buildModelFromUrdf(robot.urdf_path)
    data = reference.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, tau = rng.uniform(-2, 2, (3, 6))
        np.testing.assert_allclose(
            robot.forward_dynamics(q, v, tau), pin.aba(reference, data, q, v, tau), atol=1e-10
        )
    mesh = "package://example-robot-data/robots/ur_description/meshes/ur5/visual/base.dae"
    assert resolve_package_path(mesh, robot.package_dirs).is_file()


def test_panda_with_locked_fingers_is_the_sub_block_of_the_full_model():
    robot = pd_ilc.load_robot("panda", joints=PANDA_ARM, locked={"panda_finger_joint1": 0.03})
    assert robot.nv == 7 and robot.joint_names == tuple(PANDA_ARM)
    assert dict(robot.locked_joints) == {
        "panda_finger_joint1": (0.03,),
        "panda_finger_joint2": (0.0,),
    }
    full = robot.full_model
    rng = np.random.default_rng(11)
    for _ in range(10):
        theta = rng.uniform(-1.5, 1.5, 7)
        q_full = robot.full_configuration(theta)
        np.testing.assert_allclose(q_full[7:], [0.03, 0.0])
        m_full = pin.crba(full, full.createData(), q_full)
        m_full = np.triu(m_full) + np.triu(m_full, 1).T
        # Locking a joint removes its row/column: the arm block of the full inertia.
        np.testing.assert_allclose(robot.mass_matrix(theta), m_full[:7, :7], atol=1e-10)
        g_full = pin.computeGeneralizedGravity(full, full.createData(), q_full)
        np.testing.assert_allclose(robot.gravity(theta), g_full[:7], atol=1e-10)


def test_continuous_joint_maps_theta_through_integrate_and_differs_in_tangent_space():
    robot = pd_ilc.load_robot("double_pendulum_continuous")
    assert (robot.nq, robot.nv) == (4, 2)
    theta = np.array([0.3, -2.0])
    q = robot.configuration(theta)
    np.testing.assert_allclose(q, [np.cos(0.3), np.sin(0.3), np.cos(-2.0), np.sin(-2.0)])
    # Errors are tangent-space: 2 pi apart is the same configuration.
    np.testing.assert_allclose(
        robot.difference(theta, theta + np.array([2 * np.pi, 0.0])), 0, atol=1e-12
    )
    np.testing.assert_allclose(robot.difference(theta, theta + np.array([0.1, -0.2])), [0.1, -0.2])


def test_a_urdf_path_resolves_package_meshes_next_to_it(tmp_path):
    package = tmp_path / "my_arm" / "meshes"
    package.mkdir(parents=True)
    (package / "link.stl").write_text("solid x\nendsolid x\n")
    mesh = '<mesh filename="package://my_arm/meshes/link.stl"/>'
    extra = (
        f'<link name="deco"><visual><geometry>{mesh}</geometry></visual></link>'
        '<joint name="deco_joint" type="fixed"><parent link="base"/><child link="deco"/></joint>'
    )
    (tmp_path / "my_arm" / "urdf").mkdir()
    urdf = chain_urdf(tmp_path / "my_arm" / "urdf" / "arm.urdf", 2, extra=extra)
    robot = pd_ilc.load_robot(urdf)
    assert robot.urdf_path == str(urdf)
    found = resolve_package_path("package://my_arm/meshes/link.stl", robot.package_dirs)
    assert found == package / "link.stl"
    with pytest.raises(RobotFileNotFoundError, match=r"cannot resolve 'package://other/x\.stl'"):
        resolve_package_path("package://other/x.stl", robot.package_dirs)


def test_floating_base_robot_is_a_documented_error():
    with pytest.raises(RobotModelError, match=r"'solo12' has a floating base.*fixed_base=True"):
        pd_ilc.load_robot("solo12")
    arm = pd_ilc.load_robot("so100", fixed_base=True)
    assert arm.nv == 6


def test_floating_joint_in_a_urdf_names_the_joint_and_the_fix(tmp_path):
    path = chain_urdf(tmp_path / "floating.urdf", 3, joint_type="floating")
    with pytest.raises(RobotModelError, match=r"joint 'j0' .* JointModelFreeFlyer.*floating base"):
        pd_ilc.load_robot(path)


def test_unsupported_joint_names_the_joint_and_locking_it_works(tmp_path):
    path = chain_urdf(tmp_path / "planar.urdf", 3, joint_type="planar")
    with pytest.raises(RobotModelError, match=r"joint 'j0' .* JointModelPlanar.*lock it"):
        pd_ilc.load_robot(path)
    robot = pd_ilc.load_robot(path, locked={"j0": [0.0, 0.0, 0.0]})
    assert robot.joint_names == ("j1", "j2")


def test_unknown_joint_and_unknown_source_messages():
    with pytest.raises(RobotModelError, match=r"no joint 'elbow'; its joints are \['shoulder_pan"):
        pd_ilc.load_robot("ur5", joints=["elbow"])
    with pytest.raises(RobotModelError, match="both controlled"):
        pd_ilc.load_robot("ur5", joints=["elbow_joint"], locked={"elbow_joint": 0.0})
    with pytest.raises(RobotFileNotFoundError, match="example-robot-data name such as 'ur5'"):
        pd_ilc.load_robot("no_such_robot")
