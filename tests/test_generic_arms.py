"""The paper's law on real arms with the default gains, and on generated chains."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _arms import chain_urdf, smooth_motion

import pd_ilc
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.disturbance import RandomDisturbance
from pd_ilc.model.noise import GaussianNoise

ARMS = {
    "ur5": ({}, [0.0, -1.2, 1.5, -1.5, -1.57, 0.0]),
    "panda": (
        {"joints": [f"panda_joint{i}" for i in range(1, 8)]},
        [0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8],
    ),
}


def _plant_matches_pin_aba(robot: pd_ilc.RobotModel, history: pd_ilc.History) -> None:
    """The recorded motion obeys q'' = ABA(q, q', T) of a model built here from the URDF."""
    reference = pin.buildModelFromUrdf(robot.urdf_path)
    locked = [reference.getJointId(n) for n, _ in robot.locked_joints]
    if locked:
        reference = pin.buildReducedModel(reference, locked, robot.reference_configuration)
    data = reference.createData()
    trial = history.trials[-1].result
    dt = trial.t[1] - trial.t[0]
    # Central differences of the recorded velocity against ABA at the grid points.
    for k in range(100, trial.t.size - 100, 400):
        ddq_fd = (trial.dq[k + 1] - trial.dq[k - 1]) / (2 * dt)
        ddq = pin.aba(reference, data, trial.q[k], trial.dq[k], trial.torque[k])
        scale = np.abs(ddq).max() + 1.0
        assert np.abs(ddq_fd - ddq).max() < 2e-2 * scale


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ARMS))
def test_real_arm_learns_a_smooth_5s_motion_with_default_gains(name):
    kwargs, offsets = ARMS[name]
    robot = pd_ilc.load_robot(name, **kwargs)
    trajectory = smooth_motion(offsets)
    gains = default_gains(robot, trajectory, 5.0)
    law = pd_ilc.SwitchedPDLaw(kp0=gains.kp0, kd0=gains.kd0)
    history = pd_ilc.run_ilc(robot, trajectory, law, n_trials=6, duration=5.0)
    worst = history.metric("max_abs_error").max(axis=1)
    assert worst[5] <= worst[0] / 10.0, worst
    assert np.all(np.diff(worst) < 0), worst
    _plant_matches_pin_aba(robot, history)


def test_a_generated_30_joint_chain_runs(tmp_path):
    # Without gravity: a 3 m, 30 kg chain standing upright is not the point here (scale is).
    robot = pd_ilc.load_robot(chain_urdf(tmp_path / "chain30.urdf", 30), gravity=0.0)
    assert robot.nv == 30
    trajectory = smooth_motion(np.zeros(30), amplitude=0.1, period=1.0)
    gains = default_gains(robot, trajectory, 0.2)
    law = pd_ilc.SwitchedPDLaw(kp0=gains.kp0, kd0=gains.kd0)
    history = pd_ilc.run_ilc(robot, trajectory, law, n_trials=2, duration=0.2, dt=2e-3)
    worst = history.metric("max_abs_error").max(axis=1)
    assert np.all(np.isfinite(worst)) and worst[1] < worst[0] / 3


def test_a_robot_with_continuous_joints_runs():
    robot = pd_ilc.load_robot("double_pendulum_continuous")
    trajectory = smooth_motion([0.5, -0.5], amplitude=0.5, period=1.0)
    gains = default_gains(robot, trajectory, 0.5)
    law = pd_ilc.SwitchedPDLaw(kp0=gains.kp0, kd0=gains.kd0)
    history = pd_ilc.run_ilc(robot, trajectory, law, n_trials=3, duration=0.5)
    worst = history.metric("max_abs_error").max(axis=1)
    assert worst[2] < worst[0] / 3
    # Errors are tangent-space: the recorded e equals pin.difference of the configurations.
    trial = history.trials[1].result
    for k in (50, 250, 499):
        tangent = robot.difference(trial.q[k], history.qd[k])
        np.testing.assert_allclose(trial.e[k], tangent, atol=1e-12)


def _noisy_run(seed_noise: int, seed_dist: int) -> pd_ilc.History:
    robot = pd_ilc.load_robot("paper")
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    return pd_ilc.run_ilc(
        robot,
        pd_ilc.paper_trajectory(),
        law,
        n_trials=2,
        duration=0.5,
        disturbance=RandomDisturbance(std=2.0, bandwidth=5.0, seed=seed_dist, nv=2),
        measurement_noise=GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=seed_noise),
    )


def test_noise_and_random_disturbances_are_reproducible_by_seed():
    a, b = _noisy_run(1, 2), _noisy_run(1, 2)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        np.testing.assert_array_equal(ta.result.q, tb.result.q)
    other_noise, other_dist = _noisy_run(5, 2), _noisy_run(1, 7)
    for other in (other_noise, other_dist):
        assert np.abs(other.trials[1].result.q - a.trials[1].result.q).max() > 1e-7
    # Non-repeatable: the disturbance realisations of trials 0 and 1 differ.
    dist = RandomDisturbance(std=2.0, bandwidth=5.0, seed=2, nv=2)
    t = np.linspace(0, 0.5, 51)
    assert np.abs(dist.for_trial(0).evaluate(t) - dist.for_trial(1).evaluate(t)).max() > 0.1
