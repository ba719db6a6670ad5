"""The MuJoCo plant: a second engine checked against pd-ilc's own, physics against physics.

Tolerances: MuJoCo's RK4 at h = dt / 4 = 0.25 ms and RODAS3 at rtol 1e-9 each miss the
exact trial by about 1e-9 of max |e| (measured: 1e-11 to 4e-8 here), so the two engines
must agree to 1e-6 relative, a hundred times what was measured; a model or a closed loop
that differs (a missing clip, a disturbance with the wrong sign, a noise not replayed, a
joint mapped to another) moves the error by percent.
"""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import mujoco
import numpy as np
import pytest
from _arms import continuous_paper_urdf, smooth_motion, tree_urdf

from pd_ilc.config.experiment import load_experiment
from pd_ilc.config.paper import paper_case
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.controller import JointController
from pd_ilc.model.robot import load_robot
from pd_ilc.model.trajectory import sample
from pd_ilc.sim import (
    Rodas3,
    TrialResult,
    TrialSettings,
    prepare_trial,
    run_prepared,
    simulate_trial,
    time_grid,
)
from pd_ilc.sim.mujoco import DEFAULT_SUBSTEPS, MujocoPlant, compile_robot
from pd_ilc.sim.plant import Plant

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
AGREE = 1e-6  # relative agreement of the engines (module docstring)


@pytest.fixture(scope="module")
def paper():
    return paper_case()


@pytest.fixture(scope="module")
def ur5():
    return load_experiment(EXAMPLES / "ur5.toml")


def _feedforward(robot, trajectory, grid, share):
    """``share`` of the inverse dynamics along qd: a feedforward that moves the arm."""
    ref = sample(trajectory, grid, nv=robot.nv)
    return share * robot.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq)


def _prepare(robot, trajectory, grid, *, kp, kd, feedforward=None, **conditions):
    """prepare_trial of simulate_trial's keywords (the conditions as TrialSettings)."""
    return prepare_trial(
        robot,
        trajectory,
        grid,
        kp=kp,
        kd=kd,
        feedforward=feedforward,
        settings=TrialSettings(**conditions),
    )


def _both(robot, trajectory, grid, *, substeps=DEFAULT_SUBSTEPS, rtol=1e-9, **inputs):
    """(pd-ilc's trial at a tight RODAS3, MuJoCo's trial) of the same inputs."""
    ref = simulate_trial(
        robot, trajectory, t=grid, integrator=Rodas3(rtol=rtol, atol=rtol * 1e-2), **inputs
    )
    prepared = _prepare(robot, trajectory, grid, **inputs)
    (outcome,) = MujocoPlant(robot, substeps=substeps).run(grid, [prepared])
    assert isinstance(outcome, TrialResult), outcome
    return ref, outcome


def _assert_agree(ref, got, tol=AGREE, dq_tol=AGREE):
    """max |e|, max |e'| and q to ``tol`` (relative to max |e|); q' to ``dq_tol``."""
    scale, rate = np.abs(ref.e).max(), np.abs(ref.de).max()
    assert abs(np.abs(got.e).max() - scale) <= tol * scale
    assert abs(np.abs(got.de).max() - rate) <= tol * rate
    np.testing.assert_allclose(got.q, ref.q, rtol=0, atol=tol * scale)
    np.testing.assert_allclose(got.dq, ref.dq, rtol=0, atol=dq_tol * rate)


# -- 1. one trial on both engines -----------------------------------------------------------


@pytest.mark.parametrize("gain", [210.0, 2100.0])
def test_paper_arm_trial_agrees_with_pd_ilc(paper, gain):
    grid = time_grid(0.5, 1e-3)
    ff = _feedforward(paper.robot, paper.trajectory, grid, 0.5)
    ref, got = _both(
        paper.robot,
        paper.trajectory,
        grid,
        kp=gain,
        kd=gain,
        feedforward=ff,
        disturbance=paper.disturbance,
    )
    # At 2100 the loop's fast mode has h lambda ~ 0.7 at h = 0.25 ms: RK4 misses the
    # first milliseconds' velocity transient by ~1.5e-5 of max |e'| (measured), while
    # q, max |e| and max |e'| agree to 5e-8.
    _assert_agree(ref, got, dq_tol=AGREE if gain < 1000 else 1e-4)
    assert got.max_error_ratio == 0.0 and got.n_steps_taken == 500 * DEFAULT_SUBSTEPS


def test_ur5_trial_agrees_with_pd_ilc(ur5):
    grid = time_grid(0.5, 1e-3)
    gains = default_gains(ur5.robot, ur5.trajectory, 5.0)
    ff = _feedforward(ur5.robot, ur5.trajectory, grid, 0.8)
    ref, got = _both(ur5.robot, ur5.trajectory, grid, kp=gains.kp0, kd=gains.kd0, feedforward=ff)
    _assert_agree(ref, got)
    np.testing.assert_allclose(got.torque, ref.torque, rtol=0, atol=1e-6 * 150)


@pytest.mark.parametrize("arm", ["paper", "ur5"])
def test_rk4_converges_to_pd_ilc_at_fourth_order(paper, ur5, arm):
    # The difference to a tight RODAS3 reference falls ~16x per halving of MuJoCo's step.
    case = paper if arm == "paper" else ur5
    robot, trajectory = case.robot, case.trajectory
    grid = time_grid(1.0, 1e-3)
    if arm == "paper":
        kp = kd = 210.0
    else:
        gains = default_gains(robot, trajectory, 5.0)
        kp, kd = gains.kp0, gains.kd0
    inputs = {"kp": kp, "kd": kd, "feedforward": _feedforward(robot, trajectory, grid, 0.5)}
    ref = simulate_trial(
        robot, trajectory, t=grid, integrator=Rodas3(rtol=1e-11, atol=1e-13), **inputs
    )
    prepared = _prepare(robot, trajectory, grid, **inputs)
    diff = []
    for substeps in (1, 2, 4):
        (got,) = MujocoPlant(robot, substeps=substeps).run(grid, [prepared])
        diff.append(np.abs(got.q - ref.q).max())
    ratios = [diff[0] / diff[1], diff[1] / diff[2]]
    assert all(10 < r < 25 for r in ratios), (diff, ratios)


# -- 2. every input of the closed loop goes through ----------------------------------------


def _paper_inputs(paper, grid, what):
    rng = np.random.default_rng(11)
    n = grid.size
    return {
        "limit": {"torque_limit": [60.0, 20.0], "initial_state": ([0.3, 0.8], [0.0, 0.0])},
        "disturbance": {"disturbance": paper.disturbance},
        "noise": {
            "measurement_noise": (1e-3 * rng.normal(size=(n, 2)), 1e-2 * rng.normal(size=(n, 2)))
        },
        "initial_state": {"initial_state": ([0.2, 1.3], [1.0, -2.0])},
    }[what]


@pytest.mark.parametrize("what", ["limit", "disturbance", "noise", "initial_state"])
def test_inputs_go_through(paper, what):
    grid = time_grid(0.5, 1e-3)
    inputs = _paper_inputs(paper, grid, what)
    ref, got = _both(paper.robot, paper.trajectory, grid, kp=210.0, kd=210.0, **inputs)
    _assert_agree(ref, got)
    plain = simulate_trial(paper.robot, paper.trajectory, t=grid, kp=210.0, kd=210.0)
    moved = np.abs(got.q - plain.q).max() / np.abs(plain.e).max()
    assert moved > 100 * AGREE  # the input changed the trial: the agreement is not vacuous
    if what == "limit":
        assert np.isclose(np.abs(got.torque).max(axis=0), [60.0, 20.0]).all()  # saturated


def test_joints_are_mapped_by_name(tmp_path):
    # A branched arm MuJoCo orders [x_root, z_right, y_left, w_left2], Pinocchio
    # [x_root, y_left, w_left2, z_right] (the callback indexes qpos, qvel, qfrc by joint).
    robot = load_robot(tree_urdf(tmp_path / "tree.urdf"))
    compiled = compile_robot(robot)
    assert not compiled.identity
    grid = time_grid(0.5, 1e-3)
    trajectory = smooth_motion([0.1, -0.2, 0.3, 0.0], amplitude=0.5, period=1.0)
    ref, got = _both(
        robot,
        trajectory,
        grid,
        kp=[4.0, 2.0, 1.0, 1.5],
        kd=[0.4, 0.2, 0.1, 0.15],
        initial_state=([0.2, -0.1, 0.4, 0.1], [0.0, 1.0, 0.0, -1.0]),
    )
    _assert_agree(ref, got)


def test_continuous_joints_trial(paper, tmp_path):
    # Pinocchio's (cos, sin) configuration against MuJoCo's hinge angle, past +-pi.
    robot = load_robot(continuous_paper_urdf(tmp_path / "continuous.urdf"))
    grid = time_grid(0.5, 1e-3)
    ref, got = _both(
        robot,
        paper.trajectory,
        grid,
        kp=210.0,
        kd=210.0,
        initial_state=([3.0, -3.5], [4.0, 0.0]),
        disturbance=paper.disturbance,
    )
    _assert_agree(ref, got)


# -- 3. refusals, pickling, divergence ----------------------------------------------------


def test_bad_settings_are_refused(paper):
    with pytest.raises(ConfigError, match=r"robot must be a RobotModel, .* got 'paper' \(str\)"):
        MujocoPlant("paper")
    with pytest.raises(ConfigError, match="integrator must be one of MuJoCo's"):
        MujocoPlant(paper.robot, integrator="rk4")
    with pytest.raises(ConfigError, match="substeps must be a positive integer"):
        MujocoPlant(paper.robot, substeps=0)
    grid = np.array([0.0, 1e-3, 3e-3])
    with pytest.raises(ConfigError, match="uniform grid"):
        MujocoPlant(paper.robot).run(grid, [])


def test_pickle_round_trip_and_provenance(paper):
    plant = MujocoPlant(paper.robot, substeps=2)
    assert isinstance(plant, Plant)
    grid = time_grid(0.2, 1e-3)
    prepared = prepare_trial(paper.robot, paper.trajectory, grid, kp=210.0, kd=210.0)
    (first,) = plant.run(grid, [prepared])
    copy = pickle.loads(pickle.dumps(plant))
    assert "compiled" not in vars(copy) and copy.substeps == 2
    (again,) = copy.run(grid, [prepared])
    np.testing.assert_array_equal(again.q, first.q)
    described = copy.describe()
    assert described == {
        "engine": "mujoco",
        "mujoco_version": mujoco.__version__,
        "integrator": "RK4",
        "substeps": 2,
        "robot": "paper",
        "source": "paper",
    }


def test_divergent_trial_is_reported_and_the_others_go_on(paper):
    grid = time_grid(0.5, 1e-3)
    good = prepare_trial(paper.robot, paper.trajectory, grid, kp=210.0, kd=210.0)
    absurd = prepare_trial(paper.robot, paper.trajectory, grid, kp=1e7, kd=1e7)
    sentinel_calls = []

    def sentinel(model, data):
        sentinel_calls.append(data.time)

    mujoco.set_mjcb_control(sentinel)
    try:
        outcomes = MujocoPlant(paper.robot).run(grid, [absurd, good])
        assert mujoco.get_mjcb_control() is sentinel  # the previous callback is back
    finally:
        mujoco.set_mjcb_control(None)
    assert not sentinel_calls
    failure, result = outcomes
    assert isinstance(failure, DivergenceError)
    assert failure.cause == "control" and 0 < failure.time < 0.5
    assert "diverged in MuJoCo" in str(failure) and "substeps" in str(failure)
    (alone,) = MujocoPlant(paper.robot).run(grid, [good])
    np.testing.assert_array_equal(result.q, alone.q)


def test_euler_is_first_order(paper):
    # MuJoCo's semi-implicit Euler with the PD law as an applied force: the difference to
    # pd-ilc's trial halves with the step.
    grid = time_grid(0.5, 1e-3)
    inputs = {"kp": 210.0, "kd": 210.0}
    ref = simulate_trial(
        paper.robot, paper.trajectory, t=grid, integrator=Rodas3(rtol=1e-9), **inputs
    )
    prepared = _prepare(paper.robot, paper.trajectory, grid, **inputs)
    diff = []
    for substeps in (4, 8):
        (got,) = MujocoPlant(paper.robot, substeps, "Euler").run(grid, [prepared])
        diff.append(np.abs(got.q - ref.q).max())
    assert 1.6 < diff[0] / diff[1] < 2.5, diff


def test_exogenous_matches_the_forcing(paper):
    grid = time_grid(0.2, 1e-3)
    rng = np.random.default_rng(5)
    ff = rng.normal(size=(grid.size, 2))
    tr = prepare_trial(
        paper.robot,
        paper.trajectory,
        grid,
        kp=210.0,
        kd=21.0,
        feedforward=ff,
        settings=TrialSettings(disturbance=paper.disturbance),
    )
    forcing = tr.forcing
    c, ta = forcing.exogenous(grid)
    np.testing.assert_allclose(c, forcing.c, rtol=1e-14, atol=1e-12)
    np.testing.assert_array_equal(ta, forcing.ta)
    k, fraction = 37, 0.3
    time = grid[k] + fraction * (grid[k + 1] - grid[k])
    c, ta = forcing.exogenous(np.array([time]))
    point = forcing.at(time, k, fraction)
    np.testing.assert_allclose(c[0], point.c, rtol=1e-13)
    np.testing.assert_allclose(ta[0], point.ta, rtol=1e-13)


# -- 4. the arm's sampled controller, its torque through data.ctrl ------------------------
#
# Between ticks the torque is held and the loop open: MuJoCo's RK4 integrates a smooth,
# non-stiff segment, and its difference to pd-ilc's sampled plant (Dormand-Prince at rtol
# 1e-12) falls as h**4, measured 1e-10 (paper arm) and 3e-11 (UR5) of max |e| at one
# substep of 1 ms, 16x less per halving, down to the two engines' round-off (about 5e-13)
# at the default four. SAMPLED_AGREE is twenty times that floor; a hold, a delay line or a
# reading off by one tick moves the trial by 1e-4 of max |e| or more.
SAMPLED_AGREE = 1e-11
SAMPLED_TIGHT = Rodas3(rtol=1e-12, atol=1e-14)


def _gains(case, arm):
    if arm == "paper":
        return 210.0, 210.0
    gains = default_gains(case.robot, case.trajectory, 5.0)
    return gains.kp0, gains.kd0


def _sampled(case, arm, grid, controller, **conditions):
    """(robot, prepared trial, pd-ilc's sampled trial at a tight tolerance)."""
    robot, trajectory = case.robot, case.trajectory
    kp, kd = _gains(case, arm)
    ff = _feedforward(robot, trajectory, grid, 0.5)
    prepared = _prepare(
        robot, trajectory, grid, kp=kp, kd=kd, feedforward=ff, controller=controller,
        **conditions,
    )  # fmt: skip
    (ref,) = run_prepared(robot, grid, [prepared], SAMPLED_TIGHT)
    assert isinstance(ref, TrialResult), ref
    return robot, prepared, ref


def _assert_sampled_agree(ref, got, tol=SAMPLED_AGREE):
    scale, rate = np.abs(ref.e).max(), np.abs(ref.de).max()
    np.testing.assert_allclose(got.q, ref.q, rtol=0, atol=tol * scale)
    np.testing.assert_allclose(got.dq, ref.dq, rtol=0, atol=tol * rate)
    np.testing.assert_allclose(got.torque, ref.torque, rtol=0, atol=tol * np.abs(ref.torque).max())


@pytest.mark.parametrize(
    ("arm", "frequency", "delay"),
    [("paper", 1000.0, 0), ("paper", 1000.0, 1), ("ur5", 1000.0, 0), ("ur5", 1000.0, 1),
     ("paper", 500.0, 1)],
)  # fmt: skip
def test_sampled_trial_agrees_with_pd_ilcs_sampled_plant(paper, ur5, arm, frequency, delay):
    case = paper if arm == "paper" else ur5
    grid = time_grid(0.5, 1e-3)
    controller = JointController(frequency, "zoh", delay)
    robot, prepared, ref = _sampled(case, arm, grid, controller)
    (got,) = MujocoPlant(robot).run(grid, [prepared])
    assert isinstance(got, TrialResult), got
    _assert_sampled_agree(ref, got)
    assert got.max_error_ratio == 0.0 and got.n_steps_taken == 500 * DEFAULT_SUBSTEPS
    # The torque recorded is the one held: constant over each tick, tick 0's until the
    # first reading has come through the delay line.
    m = controller.check_grid(1e-3)  # grid steps per tick
    if m > 1:
        np.testing.assert_array_equal(got.torque[1::m], got.torque[0:-1:m])
    np.testing.assert_array_equal(got.torque[: delay * m + 1], got.torque[[0] * (delay * m + 1)])
    # Not vacuous: the same gains as a continuous PD give another trial.
    continuous = dataclasses.replace(prepared, controller=None)
    (other,) = MujocoPlant(robot).run(grid, [continuous])
    assert np.abs(other.q - ref.q).max() > 1e6 * SAMPLED_AGREE * np.abs(ref.e).max()


@pytest.mark.parametrize("arm", ["paper", "ur5"])
def test_sampled_rk4_converges_at_fourth_order(paper, ur5, arm):
    case = paper if arm == "paper" else ur5
    grid = time_grid(0.5, 1e-3)
    robot, prepared, ref = _sampled(case, arm, grid, JointController(1000.0, "zoh", 1))
    diff = []
    for substeps in (1, 2):
        (got,) = MujocoPlant(robot, substeps=substeps).run(grid, [prepared])
        diff.append(np.abs(got.q - ref.q).max())
    assert 10 < diff[0] / diff[1] < 25, diff
    assert diff[0] < 1e-9 * np.abs(ref.e).max()  # one substep of a 1 ms tick already agrees


@pytest.mark.parametrize("what", ["limit", "disturbance", "noise", "initial_state"])
def test_sampled_inputs_go_through(paper, what):
    grid = time_grid(0.5, 1e-3)
    controller = JointController(1000.0, "zoh", 1)
    inputs = _paper_inputs(paper, grid, what)
    robot, prepared, ref = _sampled(paper, "paper", grid, controller, **inputs)
    plant = MujocoPlant(robot)
    (got,) = plant.run(grid, [prepared])
    _assert_sampled_agree(ref, got)
    _, _, plain = _sampled(paper, "paper", grid, controller)
    moved = np.abs(got.q - plain.q).max() / np.abs(plain.e).max()
    assert moved > 1e6 * SAMPLED_AGREE  # the input changed the trial
    if what == "limit":
        assert np.isclose(np.abs(got.torque).max(axis=0), [60.0, 20.0]).all()  # saturated
        model = plant.compiled.model
        np.testing.assert_array_equal(model.actuator_ctrlrange, [[-60.0, 60.0], [-20.0, 20.0]])
        assert model.actuator_ctrllimited.all()


def test_no_python_runs_between_ticks(paper, monkeypatch):
    # Without a disturbance MuJoCo steps with no control callback at all; with one, the
    # callback applies the disturbance (the PD torque is in data.ctrl either way).
    grid = time_grid(0.2, 1e-3)
    controller = JointController(1000.0, "zoh", 0)
    quiet = prepare_trial(
        paper.robot, paper.trajectory, grid, kp=210.0, kd=210.0,
        settings=TrialSettings(controller=controller),
    )  # fmt: skip
    disturbed = prepare_trial(
        paper.robot, paper.trajectory, grid, kp=210.0, kd=210.0,
        settings=TrialSettings(controller=controller, disturbance=paper.disturbance),
    )  # fmt: skip
    plant = MujocoPlant(paper.robot)
    _ = plant.compiled  # compiling sets (and restores) the callback too
    set_to = []
    real = mujoco.set_mjcb_control
    monkeypatch.setattr(mujoco, "set_mjcb_control", lambda f: (set_to.append(f), real(f)))
    plant.run(grid, [quiet, disturbed])
    monkeypatch.undo()
    assert len(set_to) == 3 and set_to[0] is None and callable(set_to[1])
    assert set_to[2] is None  # the previous callback (none) is back


def test_a_mixed_batch_equals_its_trials_alone(paper):
    # Each trial sets the motors' ctrlrange (or none) and starts from a reset state, so a
    # saturated sampled trial, a continuous one and an unsaturated sampled one, run
    # together, are each what they are alone; a divergent one stops alone.
    grid = time_grid(0.3, 1e-3)
    robot, trajectory = paper.robot, paper.trajectory
    controller = JointController(1000.0, "zoh", 1)
    trials = [
        _prepare(robot, trajectory, grid, kp=210.0, kd=210.0, controller=controller,
                 torque_limit=[60.0, 20.0], initial_state=([0.3, 0.8], [0.0, 0.0])),
        _prepare(robot, trajectory, grid, kp=210.0, kd=210.0),
        _prepare(robot, trajectory, grid, kp=1e7, kd=1e7, controller=controller),
        _prepare(robot, trajectory, grid, kp=210.0, kd=210.0, controller=controller,
                 initial_state=([0.3, 0.8], [0.0, 0.0])),
    ]  # fmt: skip
    together = MujocoPlant(robot).run(grid, trials)
    assert isinstance(together[2], DivergenceError) and together[2].cause == "control"
    assert "diverged in MuJoCo" in str(together[2])
    for k in (0, 1, 3):
        (alone,) = MujocoPlant(robot).run(grid, [trials[k]])
        np.testing.assert_array_equal(together[k].q, alone.q)
        np.testing.assert_array_equal(together[k].torque, alone.torque)
    assert np.abs(together[3].torque).max() > 60.0  # not clipped by the first trial's range
