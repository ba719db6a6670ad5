"""Ranges of identified parameters: the plant at a value is the identified robot with it moved."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _plants import wrist_identification

from pd_ilc.errors import ConfigError, RobotModelError
from pd_ilc.ilc.identified import InertialEstimate
from pd_ilc.model.estimate_ranges import INERTIAL_NAMES, FrictionRange, InertialParameterRange
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.parameter_set import ParameterSet


@pytest.fixture(scope="module")
def identified():
    """(nominal robot, identification, identified robot): a 2 s UR5 trial's wrist and friction."""
    robot, ident = wrist_identification()
    return robot, ident, ident.robot_model(robot)


def _inertias(robot) -> np.ndarray:
    return np.array([robot.model.inertias[j].toDynamicParameters() for j in range(robot.nv + 1)])


def _link_range(ident, name: str, delta: float) -> InertialParameterRange:
    (link,) = ident.links
    value = link.parameters[INERTIAL_NAMES.index(name)]
    return InertialParameterRange(
        body=link.name,
        frame=link.joint,
        parameter=name,
        body_estimate=tuple(link.parameters),
        low=value - delta,
        high=value + delta,
    )


@pytest.mark.parametrize("name", ["m", "mcy", "Ixz", "Izz"])
def test_a_link_parameter_moved_is_the_identification_with_that_estimate(identified, name):
    robot, ident, plant = identified
    item = _link_range(ident, name, 1e-3)
    (link,) = ident.links
    moved = np.array(link.parameters)
    moved[INERTIAL_NAMES.index(name)] += 1e-3
    expected = dataclasses.replace(ident, links=(dataclasses.replace(link, parameters=moved),))
    np.testing.assert_allclose(
        _inertias(item.apply(plant, item.high)),
        _inertias(expected.robot_model(robot)),
        rtol=0,
        atol=1e-14,
    )
    assert (
        item.name == f"inertial:wrist_3_link.{name}"
        and item.nominal == link.parameters[INERTIAL_NAMES.index(name)]
    )
    # at the estimate nothing changes
    np.testing.assert_allclose(
        _inertias(item.apply(plant, item.nominal)), _inertias(plant), atol=1e-15
    )


def test_a_payload_parameter_moves_the_payload_placed_at_its_frame(identified):
    """A payload's first moment, in tool0's axes, moved: as if identified so (Pinocchio's act)."""
    robot, ident, _ = identified
    body = np.array([2.0, 0.02, -0.04, 0.1, 0.012, 0.001, 0.011, -0.001, 0.002, 0.006])
    payload = InertialEstimate(
        "payload", "tool0", "wrist_3_joint", body, np.ones(10), np.zeros(10)
    )
    with_payload = dataclasses.replace(ident, payload=payload)
    item = InertialParameterRange(
        body="payload", frame="tool0", parameter="mcx", body_estimate=tuple(body),
        low=0.0, high=0.05,
    )  # fmt: skip
    moved = body.copy()
    moved[1] = 0.05
    expected = dataclasses.replace(ident, payload=dataclasses.replace(payload, parameters=moved))
    np.testing.assert_allclose(
        _inertias(item.apply(with_payload.robot_model(robot), 0.05)),
        _inertias(expected.robot_model(robot)),
        rtol=0,
        atol=1e-14,
    )
    assert item.unit == "kg m"


def test_a_friction_coefficient_moved_leaves_the_others(identified):
    _, ident, plant = identified
    estimate = float(ident.friction.friction.coulomb[2])
    item = FrictionRange(
        joint="elbow_joint", coefficient="coulomb", estimate=estimate, low=0.4, high=0.6
    )
    changed = item.apply(plant, 0.6).friction
    coulomb = np.array(plant.friction.coulomb)
    coulomb[2] = 0.6
    np.testing.assert_array_equal(changed.coulomb, coulomb)
    np.testing.assert_array_equal(changed.viscous, plant.friction.viscous)
    assert changed.velocity_scale == plant.friction.velocity_scale
    assert item.name == "friction:elbow_joint.coulomb" and item.unit == "N m"


def test_several_ranges_of_one_body_add_up_in_any_order(identified):
    robot, ident, plant = identified
    a, b = _link_range(ident, "m", 1e-3), _link_range(ident, "Iyy", 1e-3)
    one = ParameterSet((a, b)).plant(plant, (a.high, b.low))
    other = ParameterSet((b, a)).plant(plant, (b.low, a.high))
    (link,) = ident.links
    moved = np.array(link.parameters)
    moved[0] += 1e-3
    moved[6] -= 1e-3
    expected = dataclasses.replace(ident, links=(dataclasses.replace(link, parameters=moved),))
    for got in (one, other):
        np.testing.assert_allclose(
            _inertias(got), _inertias(expected.robot_model(robot)), rtol=0, atol=1e-14
        )


def test_unphysical_ranges_and_robots_without_the_target_are_refused(identified):
    robot, ident, plant = identified
    (link,) = ident.links
    kw = {
        "body": "wrist_3_link",
        "frame": "wrist_3_joint",
        "body_estimate": tuple(link.parameters),
    }
    with pytest.raises(ConfigError, match=r"inertial:wrist_3_link.m reaches -0.1 \[kg\].*> 0"):
        InertialParameterRange(parameter="m", low=-0.1, high=0.5, **kw)
    with pytest.raises(ConfigError, match=r"one of \['m', 'mcx'"):
        InertialParameterRange(parameter="mass", low=0.1, high=0.5, **kw)
    with pytest.raises(ConfigError, match=r"friction:elbow_joint.viscous reaches -0.1"):
        FrictionRange(joint="elbow_joint", coefficient="viscous", estimate=0.8, low=-0.1, high=1)
    with pytest.raises(ConfigError, match=r"one of \['viscous', 'coulomb'\]"):
        FrictionRange(joint="elbow_joint", coefficient="dry", estimate=0.8, low=0.1, high=1)
    friction = FrictionRange(
        joint="elbow_joint", coefficient="viscous", estimate=0.8, low=0.7, high=1
    )
    with pytest.raises(RobotModelError, match=r"has no joint friction.*identified robot"):
        friction.check(robot)  # the URDF robot has none
    with pytest.raises(RobotModelError, match=r"has no joint 'knee'.*elbow_joint"):
        dataclasses.replace(friction, joint="knee").check(plant)
    assert isinstance(plant.friction, JointFriction)
    with pytest.raises(RobotModelError, match=r"has no frame 'gripper'"):
        InertialParameterRange(
            parameter="m", low=0.1, high=0.5, **{**kw, "frame": "gripper"}
        ).check(plant)
