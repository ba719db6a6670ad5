"""The arm's sampled controller in the simulator (pd_ilc.sim.sampled)."""

from __future__ import annotations

import numpy as np
import pytest
from _sampled_arm import plain_zoh_loop

import pd_ilc
from pd_ilc import sim
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.controller import JointController
from pd_ilc.sim import TrialSettings
from pd_ilc.sim.prepare import prepare_trial
from pd_ilc.sim.sampled import run_sampled

needs_native = pytest.mark.skipif(
    not sim.native_available(), reason="the C++ kernel pd_ilc.sim._kernel is not built"
)

# Tight enough that the solver's own error is far below the 1e-9 the test asserts. On the
# native backend (with the kernel built) the C++ sampled loop steps the trials; PYTHON_TIGHT
# steps them by the NumPy reference.
TIGHT = pd_ilc.Rodas3(rtol=1e-12, atol=1e-13)
PYTHON_TIGHT = pd_ilc.Rodas3(rtol=1e-12, atol=1e-13, backend="python")
UR5_TRAJ = pd_ilc.SumOfSines(
    amplitudes=[[0.4]] * 6,
    frequencies=[[2 * np.pi / 5]] * 6,
    phases=[[0.0], [0.6283], [1.2566], [1.8850], [2.5133], [3.1416]],
    offsets=[0.0, -1.2, 1.5, -1.5, -1.57, 0.0],
)


def _assert_matches(result, qs, vs, applied):
    assert np.max(np.abs(result.q - qs)) < 1e-9
    assert np.max(np.abs(result.dq - vs)) < 1e-9
    # The torque is the gains times the state: relative to its size.
    assert np.max(np.abs(result.torque - applied)) < 1e-9 * max(1.0, np.abs(applied).max())


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_paper_arm_matches_a_plain_zoh_loop(paper_robot, delay):
    grid = pd_ilc.time_grid(0.3, 1e-3)
    traj, dist = pd_ilc.paper_trajectory(), pd_ilc.PaperDisturbance()
    kp, kd = np.diag([210.0, 210.0]), np.diag([210.0, 210.0])
    tff = 5.0 * np.sin(np.outer(grid, [7.0, 11.0]))  # a feedforward that varies per tick
    controller = JointController(1000.0, "zoh", delay)
    result = pd_ilc.simulate_trial(
        paper_robot, traj, t=grid, kp=kp, kd=kd, feedforward=tff, integrator=TIGHT,
        disturbance=dist, controller=controller,
    )  # fmt: skip
    qs, vs, applied = plain_zoh_loop(
        paper_robot, traj, grid, kp, kd, tff, ticks=1, delay=delay, disturbance=dist
    )
    _assert_matches(result, qs, vs, applied)
    # The hold is the robot's, not the continuous PD's: they differ well above 1e-9.
    continuous = pd_ilc.simulate_trial(
        paper_robot, traj, t=grid, kp=kp, kd=kd, feedforward=tff, integrator=TIGHT,
        disturbance=dist,
    )  # fmt: skip
    assert np.max(np.abs(continuous.q - result.q)) > 1e-7


@pytest.mark.parametrize("integrator", [TIGHT, PYTHON_TIGHT], ids=["default", "python"])
@pytest.mark.parametrize("delay", [0, 1, 2])
def test_ur5_matches_a_plain_zoh_loop(delay, integrator):
    robot = pd_ilc.load_robot("ur5")
    grid = pd_ilc.time_grid(0.2, 1e-3)
    gains = default_gains(robot, UR5_TRAJ, 5.0)
    kp, kd = np.asarray(gains.kp0), np.asarray(gains.kd0)
    tff = np.zeros((grid.size, robot.nv))
    result = pd_ilc.simulate_trial(
        robot, UR5_TRAJ, t=grid, kp=kp, kd=kd, feedforward=tff, integrator=integrator,
        controller=JointController(1000.0, "zoh", delay),
    )  # fmt: skip
    qs, vs, applied = plain_zoh_loop(robot, UR5_TRAJ, grid, kp, kd, tff, ticks=1, delay=delay)
    _assert_matches(result, qs, vs, applied)


@pytest.mark.parametrize("integrator", [TIGHT, PYTHON_TIGHT], ids=["default", "python"])
def test_noise_limit_and_a_period_of_two_grid_steps(paper_robot, integrator):
    # 500 Hz on a 1 ms grid: a tick every second grid point, the noise read at the ticks.
    grid = pd_ilc.time_grid(0.2, 1e-3)
    traj = pd_ilc.paper_trajectory()
    rng = np.random.default_rng(3)
    shape = (grid.size, 2)
    noise = (1e-3 * rng.standard_normal(shape), 1e-2 * rng.standard_normal(shape))
    kp, kd = np.diag([300.0, 200.0]), np.diag([100.0, 80.0])
    tff = np.zeros((grid.size, 2))
    limit = np.array([3.0, 2.0])  # saturates at the start
    result = pd_ilc.simulate_trial(
        paper_robot, traj, t=grid, kp=kp, kd=kd, integrator=integrator,
        measurement_noise=noise, torque_limit=limit, controller=JointController(500.0, "zoh", 1),
    )  # fmt: skip
    qs, vs, applied = plain_zoh_loop(
        paper_robot, traj, grid, kp, kd, tff, ticks=2, delay=1, noise=noise, limit=limit
    )
    _assert_matches(result, qs, vs, applied)
    assert np.all(result.torque[1::2] == result.torque[0:-1:2])  # held over both steps
    assert np.any(np.abs(result.torque) == limit)


def _native_and_reference(robot, trajectory, grid, kp, kd, tff, settings, integrator=TIGHT):
    """One prepared trial stepped by the C++ sampled loop and by the NumPy reference."""
    from pd_ilc.sim.kernel import run_native_sampled

    tr = prepare_trial(robot, trajectory, grid, kp=kp, kd=kd, feedforward=tff, settings=settings)
    native = run_native_sampled(robot, grid, tr, integrator)
    return native, run_sampled(robot, grid, tr, integrator)


def _assert_same(native, reference):
    assert isinstance(native, pd_ilc.TrialResult), native
    assert isinstance(reference, pd_ilc.TrialResult), reference
    assert np.max(np.abs(native.q - reference.q)) < 1e-9
    assert np.max(np.abs(native.dq - reference.dq)) < 1e-9
    scale = max(1.0, np.abs(reference.torque).max())
    assert np.max(np.abs(native.torque - reference.torque)) < 1e-9 * scale


@needs_native
@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_kernel_equals_the_numpy_reference_on_the_paper_arm(paper_robot, delay):
    grid = pd_ilc.time_grid(0.3, 1e-3)
    tff = 5.0 * np.sin(np.outer(grid, [7.0, 11.0]))
    settings = TrialSettings(
        disturbance=pd_ilc.PaperDisturbance(), controller=JointController(1000.0, "zoh", delay)
    )
    native, reference = _native_and_reference(
        paper_robot, pd_ilc.paper_trajectory(), grid, np.diag([210.0] * 2), np.diag([210.0] * 2),
        tff, settings,
    )  # fmt: skip
    _assert_same(native, reference)
    # The delay is in both: the torque of the first delay + 1 grid steps is tick 0's.
    assert np.all(native.torque[: delay + 1] == native.torque[0])
    assert not np.all(native.torque[delay + 1] == native.torque[0])


@needs_native
@pytest.mark.parametrize("delay", [0, 1, 2])
def test_the_kernel_equals_the_numpy_reference_on_the_ur5(delay):
    # Noise read at the ticks (500 Hz on a 1 ms grid), a torque limit that binds and a
    # disturbance that varies within each tick.
    robot = pd_ilc.load_robot("ur5")
    grid = pd_ilc.time_grid(0.2, 1e-3)
    gains = default_gains(robot, UR5_TRAJ, 5.0)
    rng = np.random.default_rng(7)
    shape = (grid.size, robot.nv)
    noise = (1e-3 * rng.standard_normal(shape), 1e-2 * rng.standard_normal(shape))
    limit = np.full(robot.nv, 20.0)
    disturbance = pd_ilc.CallableDisturbance(
        lambda t: 3.0 * np.sin(np.outer(t, np.arange(1.0, 7.0) * 40.0)), nv=robot.nv
    )
    settings = TrialSettings(
        disturbance=disturbance, torque_limit=limit, measurement_noise=noise,
        controller=JointController(500.0, "zoh", delay),
    )  # fmt: skip
    tff = np.zeros(shape)
    native, reference = _native_and_reference(
        robot, UR5_TRAJ, grid, gains.kp0, gains.kd0, tff, settings
    )
    _assert_same(native, reference)
    qs, vs, applied = plain_zoh_loop(
        robot, UR5_TRAJ, grid, gains.kp0, gains.kd0, tff, ticks=2, delay=delay,
        disturbance=disturbance, noise=noise, limit=limit,
    )  # fmt: skip
    _assert_matches(native, qs, vs, applied)
    assert np.any(np.abs(native.torque) == limit)  # the limit binds
    assert np.all(native.torque[1::2] == native.torque[0:-1:2])  # held over both steps


@needs_native
def test_the_kernel_reports_a_run_away_loop_where_the_reference_does(paper_robot):
    # Far too high gains for a 100 Hz loop: the sampled loop is unstable and leaves the sane
    # range; both report the same grid time.
    grid = pd_ilc.time_grid(0.5, 1e-3)
    settings = TrialSettings(controller=JointController(100.0, "zoh", 1))
    gain = np.diag([5e4, 5e4])
    native, reference = _native_and_reference(
        paper_robot, pd_ilc.paper_trajectory(), grid, gain, gain, None, settings
    )
    assert isinstance(native, pd_ilc.errors.DivergenceError), native
    assert isinstance(reference, pd_ilc.errors.DivergenceError), reference
    assert str(native) == str(reference)


def test_a_continuous_controller_is_the_continuous_pd_bit_for_bit(paper_robot):
    grid = pd_ilc.time_grid(0.2, 1e-3)
    kw = {"t": grid, "kp": 210.0, "kd": 210.0, "disturbance": pd_ilc.PaperDisturbance()}
    none = pd_ilc.simulate_trial(paper_robot, pd_ilc.paper_trajectory(), **kw)
    held = pd_ilc.simulate_trial(
        paper_robot,
        pd_ilc.paper_trajectory(),
        controller=JointController(1000.0, "continuous"),
        **kw,
    )
    for name in ("q", "dq", "torque"):
        assert np.array_equal(getattr(none, name), getattr(held, name))


def test_a_period_off_the_grid_is_refused(paper_robot):
    with pytest.raises(ConfigError, match=r"frequency = 300 Hz .* not a whole multiple of the"):
        pd_ilc.simulate_trial(
            paper_robot,
            pd_ilc.paper_trajectory(),
            t=pd_ilc.time_grid(0.1, 1e-3),
            kp=1.0,
            kd=1.0,
            controller=JointController(300.0),
        )


def test_a_learning_run_through_the_sampled_loop_learns(paper_robot):
    # Without delay: with one tick of it, the paper's beta = 4 (Kd = 840) makes this arm's
    # sampled loop unstable in trial 2 (max |e| 1.3 rad), which the lifted model will say.
    controller = JointController(1000.0, "zoh", 0)
    history = pd_ilc.run_ilc(
        paper_robot,
        pd_ilc.paper_trajectory(),
        pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0),
        n_trials=3,
        duration=0.5,
        controller=controller,
    )
    errors = [np.abs(tr.result.e).max() for tr in history.trials]
    assert errors[2] < 0.1 * errors[0] and errors[2] < errors[1] < errors[0]
    assert history.metadata["controller"] == {"frequency": 1000.0, "hold": "zoh", "delay": 0}


def test_no_controller_keeps_the_metadata_as_it_was(paper_robot):
    history = pd_ilc.run_ilc(
        paper_robot, pd_ilc.paper_trajectory(), pd_ilc.FixedPDLaw(kp=10.0, kd=10.0),
        n_trials=1, duration=0.05,
    )  # fmt: skip
    assert "controller" not in history.metadata
