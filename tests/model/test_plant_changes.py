"""Plants that differ from the nominal model: payload, scaled links, yourdfpy edits."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, RobotModelError
from pd_ilc.model.plant_changes import (
    PayloadSchedule,
    edit_urdf,
    load_edited_robot,
    scale_inertias,
    with_payload,
)


def test_a_payload_at_the_tool_adds_m_g_times_its_lever_to_gravity():
    robot = pd_ilc.load_robot("paper")
    heavy = with_payload(robot, 2.0, "tool")
    tool = robot.model.frames[robot.model.getFrameId("tool")].placement.translation
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, (10, 2)):
        # A point mass m at the tool: Delta G = -J_tool^T m g (J: the tool's linear part).
        dg = heavy.gravity(q) - robot.gravity(q)
        frame = robot.model.getFrameId("tool")
        J = pin.computeFrameJacobian(robot.model, robot.data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(dg, -J[:3].T @ (2.0 * robot.model.gravity.linear), atol=1e-9)
    assert np.linalg.norm(tool) > 0
    assert robot.model.inertias[2].mass == pytest.approx(5.0)  # nominal untouched
    with pytest.raises(RobotModelError, match="has no frame 'gripper'"):
        with_payload(robot, 1.0, "gripper")


def test_scaling_link_inertias_scales_the_mass_matrix():
    robot = pd_ilc.load_robot("ur5")
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(
        scale_inertias(robot, 1.5).mass_matrix(q), 1.5 * robot.mass_matrix(q)
    )


def test_yourdfpy_edit_shows_in_pinocchio_and_keeps_package_paths(tmp_path):
    robot = pd_ilc.load_robot("ur5")
    out = tmp_path / "ur5_heavy_wrist.urdf"
    edited = load_edited_robot(robot, out, masses={"wrist_3_link": 1.5})
    jid = edited.model.getJointId("wrist_3_joint")
    assert edited.model.inertias[jid].mass == pytest.approx(1.5)
    assert robot.model.inertias[jid].mass == pytest.approx(0.1879)
    text = out.read_text(encoding="utf-8")
    assert "package://example-robot-data/robots/ur_description/meshes" in text
    assert str(tmp_path) not in text and "/share/" not in text
    with pytest.raises(RobotModelError, match="has no link 'hand'"):
        edit_urdf(robot.urdf_path, tmp_path / "x.urdf", masses={"hand": 1.0})


def test_payload_change_between_trials_jumps_the_error_and_is_learned_away():
    robot = pd_ilc.load_robot("paper")
    schedule = PayloadSchedule(robot, "tool", {3: 3.0})
    assert [schedule.mass(j) for j in range(5)] == [0, 0, 0, 3.0, 3.0]
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    history = pd_ilc.run_ilc(
        robot, pd_ilc.paper_trajectory(), law, n_trials=7, duration=2.0, plant=schedule
    )
    worst = history.metric("max_abs_error").max(axis=1)
    assert worst[3] > 3 * worst[2]  # the payload arrives in trial 3
    assert worst[6] < worst[3] / 5  # and is learned away


def test_a_payload_scheduled_after_the_last_trial_is_refused():
    schedule = PayloadSchedule(pd_ilc.load_robot("paper"), "tool", {2: 1.0, 99: 3.0})
    schedule.check_trials(100)
    with pytest.raises(
        ConfigError,
        match=r"^the payload schedule changes the plant at trial 99, but the run has 6 trials "
        r"\(0 \.\. 5\): that change would never happen; schedule it within 0 \.\. 5, or run "
        r"more trials$",
    ) as info:
        schedule.check_trials(6)
    assert (info.value.name, info.value.value) == ("changes", 99)
