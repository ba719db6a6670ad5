"""The NumPy reference stepper (pd_ilc.sim.stepper): one batched RODAS3 step for every batch
size, so a member of a batch is stepped exactly as it is alone; RODAS3 converges to a
reference (tolerance and step), and stays stable at gains where a classical RK4 at 1 ms
blows up."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _arms import continuous_paper_urdf

import pd_ilc
from pd_ilc.sim import TrialSettings, TrialSpec, simulate_batch

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()


def _state(res):
    return np.hstack([res.q, res.dq])


def _rk4(robot, gain, dt, duration, x0):
    """A plain RK4 loop over pin.aba of the paper's closed loop (no feedforward)."""
    model, data = robot.model, robot.model.createData()
    n = round(duration / dt)
    y = np.concatenate(x0)
    out = np.empty((n + 1, 4))
    out[0] = y

    def f(t, y):
        qd, dqd, _ = TRAJ.evaluate(np.array([t]))
        tau = gain * (qd[0] - y[:2]) + gain * (dqd[0] - y[2:]) - DIST.evaluate(np.array([t]))[0]
        return np.concatenate([y[2:], pin.aba(model, data, y[:2], y[2:], tau)])

    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n):
            t = k * dt
            k1 = f(t, y)
            k2 = f(t + dt / 2, y + dt / 2 * k1)
            k3 = f(t + dt / 2, y + dt / 2 * k2)
            k4 = f(t + dt, y + dt * k3)
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[k + 1] = y
            if not np.all(np.abs(y) < 1e6):
                out[k + 1 :] = np.nan
                break
    return out


X0 = (np.array([0.05, 0.95]), np.array([3.0, 0.0]))  # an initial error excites the fast modes


@pytest.fixture(scope="module")
def reference_2100(paper_robot):
    """RK4 at 0.1 ms (inside its stability limit) over 0.3 s: the converged reference."""
    return _rk4(paper_robot, 2100.0, 1e-4, 0.3, X0)[::10]


def test_rk4_at_1ms_blows_up_where_rodas3_stays_accurate(paper_robot, reference_2100):
    """At the paper's last gain (2100) RK4 at 1 ms is unstable; RODAS3 on the 1 ms grid
    stays within its tolerance of the converged reference."""
    rk4 = _rk4(paper_robot, 2100.0, 1e-3, 0.3, X0)
    rk4_error = np.abs(rk4 - reference_2100)
    # Unstable: the error grows by orders of magnitude over the trial (or overflows).
    assert not np.all(np.isfinite(rk4)) or (
        rk4_error[-10:].max() > 100.0 and rk4_error[-10:].max() > 1e3 * rk4_error[:30].max()
    ), rk4_error.max()
    t = pd_ilc.time_grid(0.3, 1e-3)
    res = pd_ilc.simulate_trial(
        paper_robot, TRAJ, t=t, kp=2100.0, kd=2100.0, disturbance=DIST, initial_state=X0
    )
    assert np.abs(_state(res) - reference_2100).max() < 1e-5
    # ... and RK4 is stable again at 0.2 ms; near its stability edge its error in the
    # initial fast transient is ~1e-5, ten times the 0.1 ms reference's own (RK4 is 4th order).
    rk4_fine = _rk4(paper_robot, 2100.0, 2e-4, 0.3, X0)[::5]
    assert np.abs(rk4_fine - reference_2100).max() < 1e-4


def test_converges_as_the_tolerance_shrinks_on_the_batched_path(paper_robot, reference_2100):
    """Through simulate_batch (stacked arithmetic): error against the reference falls with
    rtol and stays within 100 rtol (global error of a local-error control)."""
    t = pd_ilc.time_grid(0.3, 1e-3)
    spec = TrialSpec(
        kp=2100.0, kd=2100.0, settings=TrialSettings(disturbance=DIST, initial_state=X0)
    )
    errors = []
    for rtol in (1e-4, 1e-6, 1e-8):
        integ = pd_ilc.Rodas3(rtol=rtol, atol=rtol * 1e-2)
        res = simulate_batch(paper_robot, TRAJ, [spec, spec], t=t, integrator=integ)
        np.testing.assert_array_equal(res[0].q, res[1].q)
        errors.append(np.abs(_state(res[0]) - reference_2100).max())
        assert errors[-1] < 100 * rtol * np.abs(reference_2100).max(), (rtol, errors[-1])
    assert errors[0] > errors[1] > errors[2]


def test_third_order_in_the_step_on_the_batched_path(paper_robot, reference_2100):
    """No halving (huge tolerance): the stacked RODAS3 is a fixed-step order-3 method."""
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        grid = pd_ilc.time_grid(0.3, dt)
        spec = TrialSpec(kp=210.0, kd=210.0, settings=TrialSettings(disturbance=DIST))
        res = simulate_batch(
            paper_robot, TRAJ, [spec, spec], t=grid, integrator=pd_ilc.Rodas3(rtol=1e6, atol=1e6)
        )
        errors.append(res[0])
    ref = _rk4(
        paper_robot,
        210.0,
        1e-4,
        0.3,
        (TRAJ.evaluate(np.zeros(1))[0][0], TRAJ.evaluate(np.zeros(1))[1][0]),
    )
    errs = []
    for res, dt in zip(errors, (4e-3, 2e-3, 1e-3), strict=True):
        stride = round(dt / 1e-4)
        errs.append(np.abs(_state(res) - ref[::stride]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 2.6) & (orders < 3.5)), orders


def test_continuous_joints_batch_equals_single(tmp_path):
    """nq != nv (continuous joints): configurations are built per member, same results."""
    robot = pd_ilc.load_robot(continuous_paper_urdf(tmp_path / "continuous.urdf"))
    assert robot.nq == 4 and robot.nv == 2
    t = pd_ilc.time_grid(0.2, 1e-3)
    specs = [
        TrialSpec(kp=210.0, kd=210.0, settings=TrialSettings(disturbance=DIST)),
        TrialSpec(kp=840.0, kd=840.0),
    ]
    batch = simulate_batch(robot, TRAJ, specs, t=t)
    for spec, b in zip(specs, batch, strict=True):
        single = pd_ilc.simulate_trial(
            robot, TRAJ, t=t, kp=spec.kp, kd=spec.kd, disturbance=spec.settings.disturbance
        )
        np.testing.assert_allclose(_state(b), _state(single), rtol=0, atol=1e-12)
    # the same physics as the revolute arm
    revolute = pd_ilc.simulate_trial(
        pd_ilc.load_robot("paper"), TRAJ, t=t, kp=210.0, kd=210.0, disturbance=DIST
    )
    np.testing.assert_allclose(_state(batch[0]), _state(revolute), rtol=0, atol=1e-9)


def _members(grid):
    """Members that differ in gains, initial error (forcing halvings of some members only),
    feedforward, disturbance, saturation and measurement noise."""
    rng = np.random.default_rng(5)
    ff = 20.0 * np.sin(3 * grid)[:, None] * np.array([1.0, 0.5])
    noise = (
        1e-4 * rng.standard_normal((grid.size, 2)),
        1e-3 * rng.standard_normal((grid.size, 2)),
    )
    return [
        TrialSpec(kp=210.0, kd=210.0, settings=TrialSettings(disturbance=DIST)),
        TrialSpec(
            kp=6720.0, kd=6720.0, settings=TrialSettings(disturbance=DIST, initial_state=X0)
        ),
        TrialSpec(kp=[400.0, 300.0], kd=[250.0, 200.0], feedforward=ff),
        TrialSpec(
            kp=210.0, kd=210.0, settings=TrialSettings(torque_limit=[40.0, 15.0], initial_state=X0)
        ),
        TrialSpec(
            kp=420.0, kd=420.0, settings=TrialSettings(measurement_noise=noise), feedforward=ff
        ),
    ]


def test_a_batch_of_b_is_each_member_as_a_batch_of_one_bit_for_bit(paper_robot):
    """Every operation of the step acts per member (stacked matmul and solve loop over the
    members, one ABA-derivatives call each, batched ABA column by column), and halving
    takes only the members that need it: so no member's arithmetic depends on the others,
    and the results are identical, not only close."""
    grid = pd_ilc.time_grid(0.1, 1e-3)
    python = pd_ilc.Rodas3(backend="python")
    specs = _members(grid)
    batch = simulate_batch(paper_robot, TRAJ, specs, t=grid, integrator=python)
    steps = []
    for spec, member in zip(specs, batch, strict=True):
        (alone,) = simulate_batch(paper_robot, TRAJ, [spec], t=grid, integrator=python)
        for name in ("q", "dq", "e", "de", "torque"):
            np.testing.assert_array_equal(getattr(member, name), getattr(alone, name), name)
        assert member.n_steps_taken == alone.n_steps_taken
        assert member.max_error_ratio == alone.max_error_ratio
        steps.append(member.n_steps_taken)
    # The members halved different intervals: the batch was split into sub-batches.
    assert len(set(steps)) == len(steps) and max(steps) > grid.size - 1


def test_simulate_trial_is_a_batch_of_one(paper_robot):
    """simulate_trial and simulate_batch of one member run the same stepping."""
    grid = pd_ilc.time_grid(0.1, 1e-3)
    spec = _members(grid)[1]
    python = pd_ilc.Rodas3(backend="python")
    (member,) = simulate_batch(paper_robot, TRAJ, [spec], t=grid, integrator=python)
    alone = pd_ilc.simulate_trial(
        paper_robot,
        TRAJ,
        t=grid,
        kp=spec.kp,
        kd=spec.kd,
        disturbance=spec.settings.disturbance,
        initial_state=spec.settings.initial_state,
        integrator=python,
    )
    np.testing.assert_array_equal(_state(member), _state(alone))
    assert member.n_steps_taken == alone.n_steps_taken
