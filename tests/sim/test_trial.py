"""The trial simulator: physics (energy), accuracy (independent integrator, step and
tolerance convergence), stiffness, the fixed point of the law, saturation, noise, errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pd_ilc
from pd_ilc.errors import ConfigError, DivergenceError, NonFiniteError, ShapeError

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()
K210 = 210.0 * np.eye(2)


def _state(res):
    return np.hstack([res.q, res.dq])


@pytest.fixture(scope="module")
def reference_trial0(paper_robot):
    """Trial 0 of the paper case over 2 s by scipy's DOP853 at 1e-12: an independent
    integrator, evaluating the same Pinocchio ABA."""
    t = pd_ilc.time_grid(2.0, 1e-3)

    def rhs(time, y):
        qd, dqd, _ = TRAJ.evaluate(np.array([time]))
        tau = K210 @ (qd[0] - y[:2]) + K210 @ (dqd[0] - y[2:]) - DIST.evaluate(np.array([time]))[0]
        return np.concatenate([y[2:], paper_robot.forward_dynamics(y[:2], y[2:], tau)])

    qd, dqd, _ = TRAJ.evaluate(np.array([0.0]))
    sol = solve_ivp(
        rhs,
        (0, 2.0),
        np.concatenate([qd[0], dqd[0]]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=t,
    )
    assert sol.success
    return t, sol.y.T


def test_passive_arm_conserves_energy(paper_robot):
    """No torque, no disturbance: kinetic + potential energy (Pinocchio's) is constant.
    Stated tolerance: drift below 1e-5 of the kinetic energy's swing at rtol = 1e-5, and
    smaller again at rtol = 1e-7."""
    t = pd_ilc.time_grid(5.0, 1e-3)
    x0 = (np.array([0.3, 0.5]), np.zeros(2))
    drifts = []
    for rtol in (1e-5, 1e-7):
        res = pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=0.0,
            kd=0.0,
            initial_state=x0,
            integrator=pd_ilc.Rodas3(rtol=rtol, atol=rtol * 1e-2),
        )
        energy = np.array([paper_robot.energy(q, v) for q, v in zip(res.q, res.dq, strict=True)])
        total = energy.sum(axis=1)
        swing = np.ptp(energy[:, 0])
        assert swing > 100.0  # the arm really falls and swings [J]
        drifts.append(np.abs(total - total[0]).max() / swing)
    assert drifts[0] < 1e-5
    assert drifts[1] < drifts[0] / 10


def test_matches_an_independent_integrator(paper_robot, reference_trial0):
    t, ref = reference_trial0
    res = pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=K210, kd=K210, disturbance=DIST)
    # default rtol 1e-6: the global state error stays at that level
    assert np.abs(_state(res) - ref).max() < 1e-6


def test_converges_as_the_tolerance_shrinks(paper_robot, reference_trial0):
    t, ref = reference_trial0
    errors = []
    for rtol in (1e-4, 1e-6, 1e-8):
        res = pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=K210,
            kd=K210,
            disturbance=DIST,
            integrator=pd_ilc.Rodas3(rtol=rtol, atol=rtol * 1e-2),
        )
        assert res.max_error_ratio <= 1.0
        errors.append(np.abs(_state(res) - ref).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-8


def test_third_order_in_the_step(paper_robot, reference_trial0):
    """Without halving (huge tolerance) RODAS3 is a fixed-step third-order method."""
    _, ref = reference_trial0
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        grid = pd_ilc.time_grid(2.0, dt)
        res = pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=grid,
            kp=K210,
            kd=K210,
            disturbance=DIST,
            integrator=pd_ilc.Rodas3(rtol=1e6, atol=1e6),
        )
        idx = np.rint(grid / 1e-3).astype(int)
        errors.append(np.abs(_state(res) - ref[idx]).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 2.6), orders
    assert np.all(orders < 3.5), orders


@pytest.mark.parametrize("gain", [2100.0, 210.0 * 32])
def test_stable_and_accurate_at_high_gains(paper_robot, gain):
    """The paper's last gain (2100) and beta = 2^5 (6720): a 1 ms grid stays accurate
    (compared with a 0.25 ms grid at a tight tolerance)."""
    t = pd_ilc.time_grid(0.5, 1e-3)
    x0 = (np.array([0.05, 0.95]), np.array([3.0, 0.0]))  # an initial error excites the fast modes
    coarse = pd_ilc.simulate_trial(
        paper_robot, TRAJ, t=t, kp=gain, kd=gain, disturbance=DIST, initial_state=x0
    )
    fine_t = pd_ilc.time_grid(0.5, 2.5e-4)
    fine = pd_ilc.simulate_trial(
        paper_robot,
        TRAJ,
        t=fine_t,
        kp=gain,
        kd=gain,
        disturbance=DIST,
        initial_state=x0,
        integrator=pd_ilc.Rodas3(rtol=1e-8, atol=1e-10),
    )
    assert np.all(np.isfinite(_state(coarse)))
    assert np.abs(_state(coarse) - _state(fine)[::4]).max() < 1e-5


def test_fixed_point_of_the_law(paper_robot):
    """Started on qd with Tff = RNEA(qd, qd', qd'') + Ta, e = 0 solves the closed loop
    exactly; what remains is the feedforward's linear interpolation between grid points,
    a torque error of at most dt^2/8 max|T''|, i.e. an error of about that over Kp. It
    must stay below that bound and shrink as dt^2."""
    errors = []
    for dt in (2e-3, 1e-3):
        t = pd_ilc.time_grid(5.0, dt)
        ref = pd_ilc.sample(TRAJ, t)
        tff = paper_robot.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq) + DIST.evaluate(t)
        res = pd_ilc.simulate_trial(
            paper_robot, TRAJ, t=t, kp=K210, kd=K210, feedforward=tff, disturbance=DIST
        )
        bound = dt**2 / 8 * np.abs(np.diff(tff, 2, axis=0)).max() / dt**2 / 210.0
        assert np.abs(res.e).max() < bound
        errors.append(np.abs(res.e).max())
    assert 3.5 < errors[0] / errors[1] < 4.5
    assert errors[1] < 1e-6
    # ... while without the feedforward the same loop misses by a lot
    plain = pd_ilc.simulate_trial(
        paper_robot, TRAJ, t=pd_ilc.time_grid(1.0, 1e-3), kp=K210, kd=K210, disturbance=DIST
    )
    assert np.abs(plain.e).max() > 0.05


def test_recorded_torque_is_what_was_applied(paper_robot):
    t = pd_ilc.time_grid(1.0, 1e-3)
    rng = np.random.default_rng(1)
    noise = (1e-3 * rng.standard_normal((t.size, 2)), 1e-2 * rng.standard_normal((t.size, 2)))
    tff = 50.0 * np.sin(np.outer(t, [1.0, 2.0]))
    limit = np.array([80.0, 20.0])
    res = pd_ilc.simulate_trial(
        paper_robot,
        TRAJ,
        t=t,
        kp=K210,
        kd=K210,
        feedforward=tff,
        torque_limit=limit,
        measurement_noise=noise,
    )
    expected = np.clip(
        (res.e - noise[0]) @ K210.T + (res.de - noise[1]) @ K210.T + tff, -limit, limit
    )
    np.testing.assert_allclose(res.torque, expected, atol=1e-9)
    assert np.abs(res.torque[:, 1]).max() == pytest.approx(20.0)  # the limit was hit
    np.testing.assert_allclose(res.e_measured, res.e - noise[0])


def test_saturated_plant_moves_as_aba_with_the_clipped_torque(paper_robot):
    """Under saturation the acceleration is ABA of the clipped torque (finite differences
    of the recorded velocity)."""
    t = pd_ilc.time_grid(0.5, 1e-3)
    limit = np.array([60.0, 15.0])
    res = pd_ilc.simulate_trial(
        paper_robot,
        TRAJ,
        t=t,
        kp=K210,
        kd=K210,
        torque_limit=limit,
        integrator=pd_ilc.Rodas3(rtol=1e-9, atol=1e-11),
    )
    k = np.arange(50, 450, 37)
    acc_fd = (res.dq[k + 1] - res.dq[k - 1]) / (2e-3)
    acc = np.array([paper_robot.forward_dynamics(res.q[i], res.dq[i], res.torque[i]) for i in k])
    np.testing.assert_allclose(acc_fd, acc, atol=2e-3)


def test_control_divergence_is_reported_as_such(paper_robot):
    t = pd_ilc.time_grid(1.0, 1e-3)
    tff = np.full((t.size, 2), 1e7)
    with pytest.raises(DivergenceError, match=r"the control ran away") as info:
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=K210, kd=K210, feedforward=tff)
    assert info.value.cause == "control"
    assert 0.0 < info.value.time <= 1.0


def test_integrator_failure_is_reported_as_such(paper_robot):
    t = pd_ilc.time_grid(0.1, 1e-3)
    with pytest.raises(DivergenceError, match=r"the integrator failed, not the control") as info:
        pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=K210,
            kd=K210,
            integrator=pd_ilc.Rodas3(rtol=1e-14, atol=1e-16, max_halvings=0),
        )
    assert info.value.cause == "integrator"


def test_bad_inputs_name_the_value(paper_robot):
    t = pd_ilc.time_grid(0.1, 1e-3)
    with pytest.raises(ShapeError, match=r"feedforward has shape \(3, 2\), expected \(101, 2\)"):
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=1.0, kd=1.0, feedforward=np.zeros((3, 2)))
    with pytest.raises(
        ConfigError, match=r"kp must be positive semi-definite, but its smallest eigenvalue is -5"
    ):
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=[-5.0, 1.0], kd=1.0)
    with pytest.raises(ShapeError, match=r"kd has shape \(3,\), expected \(2,\)"):
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=1.0, kd=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match=r"kp must be symmetric"):
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=[[1.0, 2.0], [0.0, 1.0]], kd=1.0)
    bad = np.zeros((t.size, 2))
    bad[7, 1] = np.nan
    with pytest.raises(
        NonFiniteError, match=r"feedforward holds a non-finite value nan at index \(7, 1\)"
    ):
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=1.0, kd=1.0, feedforward=bad)
    with pytest.raises(ShapeError, match=r"q0 has shape \(3,\), expected \(2,\)"):
        pd_ilc.simulate_trial(
            paper_robot, TRAJ, t=t, kp=1.0, kd=1.0, initial_state=(np.zeros(3), np.zeros(2))
        )
    with pytest.raises(
        ConfigError, match=r"torque_limit must be positive for every joint, got \[10.0, 0.0\]"
    ):
        pd_ilc.simulate_trial(paper_robot, TRAJ, t=t, kp=1.0, kd=1.0, torque_limit=[10.0, 0.0])


def test_nan_trajectory_names_time_and_joint(paper_robot):
    def pos(time):
        out = np.stack([np.sin(time), np.where(time > 0.05, np.nan, np.cos(time))], axis=1)
        return out

    traj = pd_ilc.AnalyticTrajectory(
        pos, lambda s: np.zeros((s.size, 2)), lambda s: np.zeros((s.size, 2)), nv=2
    )
    with pytest.raises(NonFiniteError, match=r"qd is nan at t = 0.051 s, joint 1"):
        pd_ilc.simulate_trial(paper_robot, traj, t=pd_ilc.time_grid(0.1, 1e-3), kp=1.0, kd=1.0)


def test_trajectory_with_wrong_joint_count(paper_robot):
    three = pd_ilc.SumOfSines(amplitudes=[[1.0], [1.0], [1.0]], frequencies=[[1.0], [1.0], [1.0]])
    with pytest.raises(ShapeError, match=r"the trajectory has 3 joints but the robot has 2"):
        pd_ilc.simulate_trial(paper_robot, three, t=pd_ilc.time_grid(0.1, 1e-3), kp=1.0, kd=1.0)


def test_time_grid_must_divide_the_duration():
    with pytest.raises(ConfigError, match=r"duration 1.0 s is not a whole multiple of dt = 0.3 s"):
        pd_ilc.time_grid(1.0, 0.3)
    assert pd_ilc.time_grid(5.0, 1e-3).size == 5001


@pytest.mark.parametrize("backend", ["native", "python"])
def test_an_implausible_disturbance_is_blamed_on_the_input(paper_robot, backend):
    """1e12 N m against 5000 N m effort limits: the input failed, not the integrator."""
    t = pd_ilc.time_grid(0.2, 1e-3)

    def trial(amplitude: float) -> pd_ilc.TrialResult:
        return pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=K210,
            kd=K210,
            disturbance=pd_ilc.PaperDisturbance(amplitude=amplitude),
            integrator=pd_ilc.Rodas3(backend=backend),
        )

    with pytest.raises(DivergenceError) as info:
        trial(1e12)
    assert info.value.cause == "input"
    assert re.match(
        r"the disturbance reaches \|Ta\| = 3e\+08 N m on joint 'joint1' at t = 0\.001 s, "
        r"6e\+04 times its effort limit \(5000 N m\), and the trial failed at t = .* s \(the "
        r"integrator could not meet its tolerance\): the input is to blame",
        str(info.value),
    ), str(info.value)
    assert isinstance(info.value.__cause__, DivergenceError)
    assert info.value.__cause__.cause == "integrator"  # what the stepper itself saw
    trial(1e5)  # a disturbance the arm's motors could meet fails nowhere
