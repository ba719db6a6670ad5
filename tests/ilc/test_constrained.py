"""Constrained norm-optimal updates: the sparse stage-wise QP against a dense one (cvxpy)."""

from __future__ import annotations

import numpy as np
import pytest
from _arms import smooth_motion
from _dense_qp import dense_constrained_step

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.constrained import (
    Limits,
    objective,
    predicted_torque,
    solve_constrained,
    violations,
)
from pd_ilc.ilc.laws.norm_optimal import norm_optimal_step
from pd_ilc.ilc.lifted import lift_desired

N = 200
T = np.linspace(0.0, 0.199, N)  # 1 kHz


def _case(name: str):
    robot = pd_ilc.load_robot(name)
    if name == "paper":
        return robot, pd_ilc.paper_trajectory(), 210.0, 210.0
    m = np.diag(robot.mass_matrix(np.zeros(robot.nv)))
    return robot, smooth_motion([0.0, -1.2, 1.5, -1.5, -1.57, 0.0]), 50.0 * m, 50.0 * m


@pytest.mark.parametrize(
    "name",
    # The UR5's dense QP (1200 variables, 4788 dense rows) takes cvxpy about 1 min.
    ["paper", pytest.param("ur5", marks=pytest.mark.slow)],
)
def test_the_constrained_update_equals_the_dense_qp(name):
    robot, traj, kp, kd = _case(name)
    nv = robot.nv
    model = lift_desired(robot, traj, T, kp=kp, kd=kd)
    rng = np.random.default_rng(3)
    e = rng.standard_normal((N, 2 * nv)) * 1e-2
    q = np.concatenate([np.ones(nv), 1e-2 * np.ones(nv)])
    r = np.full(nv, 1e-6)
    torque = np.tile(np.sin(np.linspace(0.0, 3.0, N))[:, None], (1, nv)) * 0.2
    command = torque.copy()
    free = norm_optimal_step(model, e, q, r)
    tau = predicted_torque(model, torque, free)
    # limits below what the unconstrained update needs: both bounds bind
    limit = 0.6 * np.abs(tau).max(axis=0)
    rate = 0.5 * np.abs(np.diff(tau, axis=0)).max(axis=0) / 1e-3
    limits = Limits(limit, rate)
    assert violations(model, torque, command, free, limits)
    du, status, _ = solve_constrained(
        model, e, q, r, torque=torque, command=command, limits=limits
    )
    ref, value = dense_constrained_step(model, e, q, r, torque, command, limit, rate)
    assert status.converged and status.polished and min(status.active) > 0
    assert not violations(model, torque, command, du, limits)
    np.testing.assert_allclose(du, ref, rtol=0.0, atol=1e-6)  # [N m]
    assert status.objective == pytest.approx(value, rel=1e-8)
    assert objective(model, e, q, r, du) <= value * (1 + 1e-10)  # no worse than the dense


def _motion_case(name):
    """A lifted model, an error, and position and velocity limits the free update crosses.

    The last trial's motion rests at a point per joint (the QP is affine in it); the
    bounds are 0.6 of the free update's excursion, so both bind on every joint."""
    robot, traj, kp, kd = _case(name)
    nv = robot.nv
    model = lift_desired(robot, traj, T, kp=kp, kd=kd)
    e = np.random.default_rng(3).standard_normal((N, 2 * nv)) * 1e-2
    q = np.concatenate([np.ones(nv), 1e-2 * np.ones(nv)])
    r = np.full(nv, 1e-6)
    free = norm_optimal_step(model, e, q, r)
    change = free_motion(model, free)
    centre = np.linspace(-0.5, 0.5, nv)
    motion = np.hstack([np.tile(centre, (N, 1)), np.zeros((N, nv))])
    lower = centre + 0.6 * change[:, :nv].min(axis=0)
    upper = centre + 0.6 * change[:, :nv].max(axis=0)
    velocity = 0.6 * np.abs(change[:, nv:]).max(axis=0)
    return model, e, q, r, free, motion, (lower, upper), velocity


def free_motion(model, du):
    """(n, 2 nv) the motion change the model predicts under du (dense G, independent)."""
    return (model.dense() @ du.reshape(-1)).reshape(model.n_steps, 2 * model.nv)


@pytest.mark.parametrize(
    ("name", "torque_box"),
    [
        ("paper", False),
        ("paper", True),
        # cvxpy's dense QP of the UR5 takes about 1 min.
        pytest.param("ur5", False, marks=pytest.mark.slow),
    ],
)
def test_the_update_within_position_and_velocity_limits_equals_the_dense_qp(name, torque_box):
    model, e, q, r, free, motion, position, velocity = _motion_case(name)
    nv = model.nv
    torque = np.tile(np.sin(np.linspace(0.0, 3.0, N))[:, None], (1, nv)) * 0.2
    command = torque.copy()
    limit = None
    if torque_box:  # and a torque limit that binds too
        limit = 0.6 * np.abs(predicted_torque(model, torque, free)).max(axis=0)
    limits = Limits(limit, None, *position, velocity)
    assert violations(model, torque, command, free, limits, motion)
    du, status, _ = solve_constrained(
        model, e, q, r, torque=torque, command=command, limits=limits, motion=motion
    )
    ref, value = dense_constrained_step(
        model,
        e,
        q,
        r,
        torque,
        command,
        limit,
        None,
        motion=motion,
        position=position,
        velocity=velocity,
    )
    assert status.converged and status.polished
    assert status.active_position is not None and sum(status.active_position) > 0
    assert status.active_velocity is not None
    if torque_box:  # the torque limit holds the update back: fewer motion bounds bind
        assert min(status.active) > 0
    else:
        assert min(status.active_position) > 0 and sum(status.active_velocity) > 0
        assert status.active == (0,) * nv
    assert not violations(model, torque, command, du, limits, motion)
    predicted = motion + free_motion(model, du)
    assert np.all(predicted[1:, :nv] <= position[1] + 1e-12)
    assert np.all(predicted[1:, :nv] >= position[0] - 1e-12)
    assert np.all(np.abs(predicted[1:, nv:]) <= velocity + 1e-12)
    np.testing.assert_allclose(du, ref, rtol=0.0, atol=1e-6)  # [N m]
    assert status.objective == pytest.approx(value, rel=1e-8)


def test_no_update_within_the_limits_is_a_clear_error():
    robot, traj, kp, kd = _case("paper")
    model = lift_desired(robot, traj, T, kp=kp, kd=kd)
    q, r = np.array([1.0, 1.0, 1e-2, 1e-2]), np.array([1e-6, 1e-6])
    torque = np.full((N, 2), 50.0)  # the last trial's torque is far beyond the limit...
    command = np.zeros((N, 2))  # ... and the command cannot move it at this rate
    limits = Limits(np.array([10.0, 10.0]), np.array([1.0, 1.0]))
    with pytest.raises(ConfigError, match="no update keeps the applied torque and the command"):
        solve_constrained(
            model, np.zeros((N, 4)), q, r, torque=torque, command=command, limits=limits
        )


@pytest.mark.parametrize(
    ("limit", "rate", "match"),
    [
        ([0.0, 1.0], None, r"torque_limit must be positive and finite for every joint \[N m\]"),
        ([1.0, 1.0], [-1.0, 1.0], r"max_torque_rate must be positive .*\[N m/s\]"),
        ([np.nan, 1.0], None, r"torque_limit holds a non-finite value nan"),
    ],
)
def test_bad_limits_are_refused(limit, rate, match):
    with pytest.raises(ConfigError, match=match):
        Limits(np.array(limit), None if rate is None else np.array(rate))


@pytest.mark.parametrize("delay", [0, 1])
def test_the_applied_torque_of_a_sampled_loop_is_its_held_state(delay):
    """Under a hold the torque that acts is part of the lifted model's state: its change
    under an update equals the sampled simulator's to rounding (two grid steps per tick)."""
    from pd_ilc.ilc.constrained import predicted_torque
    from pd_ilc.ilc.lifted import lift_trial
    from pd_ilc.model.controller import JointController

    robot, traj = pd_ilc.load_robot("paper"), pd_ilc.paper_trajectory()
    controller = JointController(1000.0, "zoh", delay)
    t = np.arange(0.0, 0.3 + 1e-9, 5e-4)
    u = 3.0 * np.stack([np.sin(5 * t), np.cos(3 * t)], axis=1)
    du = 1e-3 * np.stack([np.sin(40 * t), np.cos(25 * t)], axis=1)

    def trial(ff):
        return pd_ilc.simulate_trial(
            robot, traj, t=t, kp=300.0, kd=300.0, feedforward=ff, controller=controller
        )

    before, after = trial(u), trial(u + du)
    model = lift_trial(robot, before, kp=300.0, kd=300.0, controller=controller)
    change = np.asarray(after.torque) - np.asarray(before.torque)
    predicted = predicted_torque(model, np.asarray(before.torque), du) - before.torque
    assert np.abs(predicted - change).max() < 1e-6 * np.abs(change).max()


def test_a_motion_the_update_cannot_bring_back_is_a_clear_error():
    robot, traj, kp, kd = _case("paper")
    model = lift_desired(robot, traj, T, kp=kp, kd=kd)
    q, r = np.array([1.0, 1.0, 1e-2, 1e-2]), np.array([1e-6, 1e-6])
    motion = np.zeros((N, 4))
    motion[1:, 0] = 0.2  # 0.1 rad past the bound from t = 1 ms on: 1 N m cannot move it back
    limits = Limits([1.0, 1.0], position_lower=[-0.1, -0.1], position_upper=[0.1, 0.1])
    zeros = np.zeros((N, 2))
    assert violations(model, zeros, zeros, zeros, limits, motion)
    with pytest.raises(ConfigError, match="no update keeps the predicted motion"):
        solve_constrained(
            model,
            np.zeros((N, 4)),
            q,
            r,
            torque=zeros,
            command=zeros,
            limits=limits,
            motion=motion,
        )
    with pytest.raises(ConfigError, match=r"no motion was given; pass motion"):
        violations(model, zeros, zeros, zeros, limits)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({}, r"Limits holds no limit; give a torque_limit, position limits or a velocity"),
        ({"max_torque_rate": [1.0]}, r"max_torque_rate bounds the rate of a limited torque"),
        ({"velocity_limit": [1.0, -2.0]}, r"joint 'joint 1' has velocity limit -2.0"),
        (
            {"position_lower": [0.0, 1.0], "position_upper": [1.0, 1.0]},
            r"joint 'joint 1' has position limits reversed or empty: lower 1.0 >= upper 1.0",
        ),
    ],
)
def test_bad_motion_limits_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Limits(**kwargs)
