"""Joint friction: the value (JointFriction), the robot that carries it, the URDF's values."""

from __future__ import annotations

import numpy as np
import pytest
from _arms import chain_urdf

import pd_ilc
from pd_ilc.errors import ArgumentTypeError, ConfigError, ShapeError
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_friction, with_payload

FRICTION = JointFriction([0.8, 0.5], [0.5, 0.3], 0.02)


def test_torque_opposes_the_velocity_and_damping_is_its_derivative():
    rng = np.random.default_rng(7)
    dq = rng.normal(scale=0.05, size=(50, 2))
    tau = FRICTION.torque(dq)
    assert np.all(tau * dq <= 0.0)  # friction dissipates
    # Far above the velocity scale the Coulomb part is its level c.
    fast = FRICTION.torque(np.array([10.0, -10.0]))
    np.testing.assert_allclose(fast, [-(0.8 * 10 + 0.5), 0.5 * 10 + 0.3], rtol=1e-12)
    h = 1e-7
    for j in range(2):
        step = np.zeros(2)
        step[j] = h
        fd = (FRICTION.torque(dq + step) - FRICTION.torque(dq - step))[:, j] / (2 * h)
        np.testing.assert_allclose(-fd, FRICTION.damping(dq)[:, j], rtol=1e-7)
    # 1 - tanh^2 does not overflow where 1 / cosh^2 would.
    assert np.all(np.isfinite(FRICTION.damping(np.array([1e6, -1e6]))))


@pytest.mark.parametrize(
    ("viscous", "coulomb", "scale", "error", "match"),
    [
        ([-0.1, 0.0], [0.0, 0.0], 0.01, ConfigError, r"friction viscous\[0\] = -0.1 is negative"),
        ([0.1, 0.0], [0.0, -2.0], 0.01, ConfigError, r"friction coulomb\[1\] = -2 is negative"),
        ([np.nan, 0.0], [0.0, 0.0], 0.01, ConfigError, r"viscous"),
        ([0.1, 0.0], [0.0, np.inf], 0.01, ConfigError, r"coulomb"),
        ([0.1, 0.0], [0.0], 0.01, ShapeError, r"viscous has 2 joints but coulomb has 1"),
        ([0.1, 0.0], [0.0, 0.0], 0.0, ConfigError, r"velocity_scale"),
        ([0.1, 0.0], [0.0, 0.0], -1.0, ConfigError, r"velocity_scale"),
    ],
)
def test_bad_friction_is_refused(viscous, coulomb, scale, error, match):
    with pytest.raises(error, match=match):
        JointFriction(viscous, coulomb, scale)


def test_a_robot_carries_its_friction_in_its_dynamics(paper_robot):
    assert paper_robot.friction is None
    robot = with_friction(paper_robot, FRICTION)
    assert robot.friction is FRICTION and paper_robot.friction is None
    q, dq, ddq = np.array([0.3, -0.2]), np.array([0.4, -0.01]), np.array([1.0, 2.0])
    rigid = paper_robot.inverse_dynamics(q, dq, ddq)
    tau = robot.inverse_dynamics(q, dq, ddq)
    np.testing.assert_allclose(tau, rigid - FRICTION.torque(dq), rtol=1e-14)
    # Forward dynamics is the inverse of it, friction included.
    np.testing.assert_allclose(robot.forward_dynamics(q, dq, tau), ddq, rtol=1e-12)
    np.testing.assert_allclose(robot.friction_torque(dq), FRICTION.torque(dq))
    np.testing.assert_array_equal(paper_robot.friction_torque(dq), np.zeros(2))
    # Other plant changes keep it; with_friction(..., None) takes it away.
    assert with_payload(robot, 1.0, "link2").friction is FRICTION
    assert with_friction(robot, None).friction is None


def test_friction_of_the_wrong_size_or_type_is_refused(paper_robot):
    with pytest.raises(ConfigError, match=r"has 2 joints but the friction gives 3 values"):
        with_friction(paper_robot, JointFriction.zero(3))
    with pytest.raises(ArgumentTypeError, match=r"friction must be a JointFriction"):
        with_friction(paper_robot, {"viscous": [1, 1]})
    with pytest.raises(ConfigError, match=r"friction must be a JointFriction, 'urdf'"):
        pd_ilc.load_robot("paper", friction="yes")


def test_the_urdfs_friction_is_taken_only_when_asked(tmp_path):
    dynamics = {0: (0.7, 0.2), 1: (0.0, 0.0), 2: (1.5, 0.4)}
    path = chain_urdf(tmp_path / "chain.urdf", 3)
    text = path.read_text()
    for i, (damping, friction) in dynamics.items():
        text = text.replace(
            f'<joint name="j{i}" type="revolute">',
            f'<joint name="j{i}" type="revolute"><dynamics damping="{damping}" '
            f'friction="{friction}"/>',
        )
    path.write_text(text)
    assert pd_ilc.load_robot(path).friction is None  # opt-in: today's dynamics unchanged
    robot = pd_ilc.load_robot(path, friction="urdf")
    np.testing.assert_array_equal(robot.friction.viscous, [0.7, 0.0, 1.5])
    np.testing.assert_array_equal(robot.friction.coulomb, [0.2, 0.0, 0.4])
    # A reduced model keeps the controlled joints' values.
    reduced = pd_ilc.load_robot(path, joints=["j0", "j2"], friction="urdf")
    np.testing.assert_array_equal(reduced.friction.viscous, [0.7, 1.5])
    np.testing.assert_array_equal(reduced.friction.coulomb, [0.2, 0.4])
    given = pd_ilc.load_robot(path, friction=JointFriction.zero(3))
    assert given.friction is not None and given.friction.is_zero
