"""The viewer's robot: the kinematics of what it draws."""

from __future__ import annotations

import numpy as np

from pd_ilc.viewer.robot import load_visual_robot


def test_end_effector_path_is_the_paper_arms_forward_kinematics():
    robot = load_visual_robot("paper")
    assert robot.ee_frame == "tool"
    rng = np.random.default_rng(7)
    theta = rng.uniform(-np.pi, np.pi, size=(50, 2))
    path = robot.end_effector_path(theta)
    l1, l2 = 1.0, 0.5  # link lengths of urdf/paper_two_link.urdf [m]
    q1, q12 = theta[:, 0], theta[:, 0] + theta[:, 1]
    # joints turn about -y: positive angles lift the arm from +x towards +z
    expected = np.stack(
        [l1 * np.cos(q1) + l2 * np.cos(q12), np.zeros(50), l1 * np.sin(q1) + l2 * np.sin(q12)],
        axis=1,
    )
    np.testing.assert_allclose(path, expected, atol=1e-12)
    poses, ee = robot.placements(theta[3])
    np.testing.assert_allclose(ee, expected[3], atol=1e-12)
    assert len(poses) == robot.visual_model.ngeoms
