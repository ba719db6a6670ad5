"""Pinocchio's dynamics of the bundled URDFs against the paper's closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import RobotFileNotFoundError, RobotModelError

# The paper's Section 5 parameters (closed form lives here, in the tests only).
M1, M2, L1, R1 = 10.0, 5.0, 1.0, 0.5


def closed_form(q, dq, r2, g=9.81):
    i1 = 0.83 + M1 * R1**2 + M2 * L1**2
    i2 = 0.3 + M2 * r2**2
    h = M2 * r2 * L1
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    D = np.array([[i1 + i2 + 2 * h * c2, i2 + h * c2], [i2 + h * c2, i2]])
    C = np.array([[-h * dq[1] * s2, -h * (dq[0] + dq[1]) * s2], [h * dq[0] * s2, 0.0]])
    G = np.array(
        [
            (M1 * R1 + M2 * L1) * g * np.cos(q[0]) + M2 * r2 * g * np.cos(q[0] + q[1]),
            M2 * r2 * g * np.cos(q[0] + q[1]),
        ]
    )
    return D, C, G


@pytest.mark.parametrize(
    ("name", "r2", "g"), [("paper", 0.5, 9.81), ("paper-textbook", 0.25, 9.8)]
)
def test_mass_coriolis_gravity_equal_the_papers_closed_form(name, r2, g):
    robot = pd_ilc.load_robot(name, gravity=g)
    rng = np.random.default_rng(20180101)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        dq = rng.uniform(-5, 5, 2)
        D, C, G = closed_form(q, dq, r2, g)
        np.testing.assert_allclose(robot.mass_matrix(q), D, atol=1e-10, rtol=0)
        np.testing.assert_allclose(robot.coriolis_matrix(q, dq), C, atol=1e-10, rtol=0)
        np.testing.assert_allclose(robot.gravity(q), G, atol=1e-10, rtol=0)


def test_rnea_and_aba_are_the_closed_form_plant(paper_robot):
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, dq, ddq = rng.uniform(-2, 2, (3, 2))
        D, C, G = closed_form(q, dq, 0.5)
        tau = D @ ddq + C @ dq + G
        np.testing.assert_allclose(paper_robot.inverse_dynamics(q, dq, ddq), tau, atol=1e-10)
        np.testing.assert_allclose(paper_robot.forward_dynamics(q, dq, tau), ddq, atol=1e-9)


def test_dM_minus_2C_is_skew_symmetric(paper_robot):
    rng = np.random.default_rng(3)
    q, dq = rng.uniform(-2, 2, (2, 2))
    eps = 1e-6
    dM = (paper_robot.mass_matrix(q + eps * dq) - paper_robot.mass_matrix(q - eps * dq)) / (
        2 * eps
    )
    N = dM - 2 * paper_robot.coriolis_matrix(q, dq)
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-8)


def test_zero_is_horizontal_and_gravity_in_the_arms_plane(paper_robot):
    # Stretched out horizontally, the gravity torque of joint 1 is the full static moment.
    G = paper_robot.gravity(np.zeros(2))
    assert G[0] == pytest.approx((M1 * R1 + M2 * L1 + M2 * 0.5) * 9.81, rel=1e-12)
    # Pointing straight up (q1 = pi/2), gravity exerts no torque.
    np.testing.assert_allclose(paper_robot.gravity(np.array([np.pi / 2, 0.0])), 0.0, atol=1e-12)


def test_names_and_limits(paper_robot):
    assert paper_robot.joint_names == ("joint1", "joint2")
    assert paper_robot.nq == paper_robot.nv == 2
    lower, upper = paper_robot.position_limits
    assert np.all(lower < -np.pi) and np.all(upper > np.pi)
    assert np.all(paper_robot.effort_limit > 0)


def test_missing_urdf_names_the_path(tmp_path):
    path = tmp_path / "nope.urdf"
    with pytest.raises(RobotFileNotFoundError, match=r"nope\.urdf does not exist"):
        pd_ilc.load_robot(path)
    with pytest.raises(FileNotFoundError):  # also the built-in it refines
        pd_ilc.load_robot(str(path))


def test_unknown_bundled_name_lists_the_names():
    from pd_ilc.model.urdf_sources import bundled_urdf_path

    with pytest.raises(RobotFileNotFoundError, match=r"no bundled robot named 'pape'.*'paper'"):
        bundled_urdf_path("pape")


def test_malformed_urdf_names_path_and_line(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(RobotModelError, match=r"broken\.urdf is not well-formed XML at line 4"):
        pd_ilc.load_robot(path)


def test_not_a_robot_root(tmp_path):
    path = tmp_path / "model.urdf"
    path.write_text("<sdf></sdf>")
    with pytest.raises(RobotModelError, match=r"root element <sdf>, expected <robot>"):
        pd_ilc.load_robot(path)
