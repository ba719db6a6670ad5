"""The C++ single-trial kernel (pd_ilc.sim._kernel) against the NumPy RODAS3 it replaces.

Both run the same method with the same arithmetic (in a different order), so they agree to
rounding: far below the integrator's tolerance, and with the same step and halving counts.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
from _arms import continuous_paper_urdf

import pd_ilc
from pd_ilc.config.paper import paper_case
from pd_ilc.errors import DivergenceError
from pd_ilc.model.trajectory import SumOfSines
from pd_ilc.sim import divergence, integrators

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()
SERIES = ("q", "dq", "e", "de", "torque")


def _both(robot, trajectory, t, integrator=None, **kw):
    st = integrator or pd_ilc.Rodas3()
    out = []
    for backend in ("native", "python"):
        settings = pd_ilc.Rodas3(st.rtol, st.atol, st.max_halvings, backend=backend)
        out.append(pd_ilc.simulate_trial(robot, trajectory, t=t, integrator=settings, **kw))
    return out


def _assert_agree(a, b, tol=1e-10):
    for s in SERIES:
        np.testing.assert_allclose(getattr(a, s), getattr(b, s), rtol=0, atol=tol, err_msg=s)
    assert a.n_steps_taken == b.n_steps_taken
    assert a.max_error_ratio == pytest.approx(b.max_error_ratio, rel=1e-6)


@pytest.mark.slow
def test_paper_case_six_trials_agree():
    """The paper's switched-gain run (6 trials of 5 s, gains up to 6720) through run_ilc."""
    case = paper_case()
    kw = {
        "n_trials": case.n_trials,
        "duration": case.duration,
        "dt": case.dt,
        "disturbance": case.disturbance,
    }
    law = case.switched_law()
    native = pd_ilc.run_ilc(
        case.robot, case.trajectory, law, integrator=pd_ilc.Rodas3(backend="native"), **kw
    )
    python = pd_ilc.run_ilc(
        case.robot, case.trajectory, law, integrator=pd_ilc.Rodas3(backend="python"), **kw
    )
    assert native.metadata["integrator"]["backend"] == "native"
    assert python.metadata["integrator"]["backend"] == "python"
    n_grid = round(case.duration / case.dt)
    for ra, rb in zip(native.trials, python.trials, strict=True):
        _assert_agree(ra.result, rb.result)
        # Every trial halves some intervals (high gains, tight tolerance).
        assert ra.result.n_steps_taken > n_grid
    # The learning worked (the same physics): the last error is far below the first.
    worst = native.metric("max_abs_error").max(axis=1)
    assert worst[-1] < worst[0] / 10


def test_ur5_with_saturation_noise_and_halving():
    import example_robot_data

    robot = pd_ilc.RobotModel(model=example_robot_data.load("ur5").model, name="ur5", source="ur5")
    n = robot.nv
    t = pd_ilc.time_grid(1.0, 1e-3)
    trajectory = SumOfSines(
        amplitudes=np.full((n, 1), 0.3),
        frequencies=np.linspace(1.0, 2.0, n)[:, None],
        phases=np.linspace(0.0, np.pi, n)[:, None],
    )
    rng = np.random.default_rng(11)
    noise = (1e-5 * rng.standard_normal((t.size, n)), 1e-4 * rng.standard_normal((t.size, n)))
    limit = np.array([40.0, 100.0, 40.0, 10.0, 10.0, 10.0])
    x0 = (np.full(n, 0.02), np.zeros(n))
    kw = {
        "kp": 400.0,
        "kd": 60.0,
        "torque_limit": limit,
        "measurement_noise": noise,
        "initial_state": x0,
        "feedforward": 3.0 * np.sin(4 * t)[:, None] * np.ones(n),
    }
    native, python = _both(robot, trajectory, t, **kw)
    _assert_agree(native, python)
    assert native.n_steps_taken > t.size - 1  # intervals were halved
    assert np.any(np.isclose(np.abs(native.torque), limit))  # saturation was active
    assert np.all(np.abs(native.torque) <= limit)


def test_deep_halving_and_nonzero_start_agree(paper_robot):
    """Tight tolerance and a large initial error: halvings several levels deep."""
    t = pd_ilc.time_grid(0.15, 1e-3)
    x0 = (np.array([0.05, 0.95]), np.array([3.0, 0.0]))
    tight = pd_ilc.Rodas3(rtol=1e-9, atol=1e-11)
    native, python = _both(
        paper_robot, TRAJ, t, tight, kp=840.0, kd=840.0, disturbance=DIST, initial_state=x0
    )
    _assert_agree(native, python)
    # More than four sub-steps per grid interval on average: deeper than two halvings.
    assert native.n_steps_taken > 4 * (t.size - 1)


def test_continuous_joints_agree(tmp_path):
    """nq != nv: the kernel builds q = integrate(neutral, theta) as the NumPy path does."""
    robot = pd_ilc.load_robot(continuous_paper_urdf(tmp_path / "continuous.urdf"))
    assert robot.nq == 4 and robot.nv == 2
    t = pd_ilc.time_grid(0.5, 1e-3)
    native, python = _both(robot, TRAJ, t, kp=840.0, kd=840.0, disturbance=DIST)
    _assert_agree(native, python)
    revolute = pd_ilc.simulate_trial(
        pd_ilc.load_robot("paper"),
        TRAJ,
        t=t,
        kp=840.0,
        kd=840.0,
        disturbance=DIST,
        integrator=pd_ilc.Rodas3(),
    )
    np.testing.assert_allclose(native.q, revolute.q, rtol=0, atol=1e-9)


def _every_joint_type_arm() -> pd_ilc.RobotModel:
    """One joint of each type the kernel rebuilds, odd placements, armature, tilted gravity."""
    import pinocchio as pin

    from pd_ilc.sim.kernel import JOINT_CODES

    rng = np.random.default_rng(3)
    axis = np.array([0.0, 0.6, 0.8])
    joints = {
        "JointModelRX": pin.JointModelRX(),
        "JointModelRY": pin.JointModelRY(),
        "JointModelRZ": pin.JointModelRZ(),
        "JointModelRevoluteUnaligned": pin.JointModelRevoluteUnaligned(axis),
        "JointModelRUBX": pin.JointModelRUBX(),
        "JointModelRUBY": pin.JointModelRUBY(),
        "JointModelRUBZ": pin.JointModelRUBZ(),
        "JointModelPX": pin.JointModelPX(),
        "JointModelPY": pin.JointModelPY(),
        "JointModelPZ": pin.JointModelPZ(),
        "JointModelPrismaticUnaligned": pin.JointModelPrismaticUnaligned(axis[::-1].copy()),
    }
    model = pin.Model()
    parent = 0
    for name, joint in joints.items():
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.1, size=3))
        parent = model.addJoint(parent, joint, placement, name)
        inertia = pin.Inertia.FromBox(0.5 + rng.random(), 0.05, 0.08, 0.2)
        inertia.lever = rng.normal(scale=0.05, size=3)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    # The unbounded unaligned revolute is built by the URDF parser only (continuous joint
    # on an unaligned axis): the paper arm's continuous variant has aligned axes, so this
    # type comes from a one-joint URDF below.
    assert set(JOINT_CODES) - set(joints) == {"JointModelRevoluteUnboundedUnaligned"}
    model.armature = rng.random(model.nv) * 0.05
    model.gravity = pin.Motion(np.array([1.0, -2.0, -9.0]), np.zeros(3))
    return pd_ilc.RobotModel(model=model, name="every-joint", source="test")


def test_every_joint_type_armature_and_gravity_reach_the_kernel():
    """The kernel rebuilds the model from arrays: any joint, placement, inertia, armature
    and gravity it dropped or changed would show against the NumPy path on Pinocchio's
    own model."""
    robot = _every_joint_type_arm()
    t = pd_ilc.time_grid(0.3, 1e-3)
    traj = SumOfSines(
        amplitudes=np.full((robot.nv, 1), 0.05),
        frequencies=np.full((robot.nv, 1), 3.0),
        offsets=np.zeros(robot.nv),
    )
    native, python = _both(robot, traj, t, kp=400.0, kd=40.0)
    _assert_agree(native, python)
    assert np.abs(native.e).max() > 1e-4  # a trial that moves, not a trivial agreement


def test_an_unbounded_unaligned_joint_reaches_the_kernel(tmp_path):
    path = tmp_path / "one.urdf"
    path.write_text(
        '<robot name="one"><link name="base"/><link name="arm"><inertial><origin '
        'xyz="0.1 0 0.2"/><mass value="2"/><inertia ixx="0.1" iyy="0.2" izz="0.3" ixy="0.01" '
        'ixz="0" iyz="0"/></inertial></link><joint name="j" type="continuous"><parent '
        'link="base"/><child link="arm"/><axis xyz="0 0.6 0.8"/></joint></robot>',
        encoding="utf-8",
    )
    robot = pd_ilc.load_robot(path)
    assert robot.model.joints[1].shortname() == "JointModelRevoluteUnboundedUnaligned"
    t = pd_ilc.time_grid(0.3, 1e-3)
    traj = SumOfSines(amplitudes=[[0.5]], frequencies=[[4.0]], offsets=[0.0])
    native, python = _both(robot, traj, t, kp=50.0, kd=5.0)
    _assert_agree(native, python)
    assert np.abs(native.e).max() > 1e-4


def _errors(run):
    out = []
    for backend in ("native", "python"):
        with pytest.raises(DivergenceError) as info:
            run(backend)
        out.append(info.value)
    return out


def test_control_divergence_from_native_is_named_like_python(paper_robot):
    t = pd_ilc.time_grid(1.0, 1e-3)
    tff = np.full((t.size, 2), 1e7)
    native, python = _errors(
        lambda b: pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=210.0,
            kd=210.0,
            feedforward=tff,
            integrator=pd_ilc.Rodas3(backend=b),
        )
    )
    assert native.cause == python.cause == "control"
    assert native.time == python.time and 0.0 < native.time <= 1.0
    assert str(native) == str(python)
    assert "the control ran away" in str(native)


@pytest.mark.parametrize("halvings", [0, 2])
def test_integrator_failure_from_native_is_named_like_python(paper_robot, halvings):
    t = pd_ilc.time_grid(0.1, 1e-3)
    native, python = _errors(
        lambda b: pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=210.0,
            kd=210.0,
            integrator=pd_ilc.Rodas3(rtol=1e-14, atol=1e-16, max_halvings=halvings, backend=b),
        )
    )
    assert native.cause == python.cause == "integrator"
    assert native.time == python.time
    assert str(native) == str(python)
    assert "the integrator failed, not the control" in str(native)


def test_threads_give_the_serial_results(paper_robot):
    """The kernel releases the GIL; concurrent trials do not share work arrays."""
    t = pd_ilc.time_grid(0.5, 1e-3)
    gains = [210.0, 840.0, 3360.0, 6720.0]

    def run(g):
        return pd_ilc.simulate_trial(
            paper_robot,
            TRAJ,
            t=t,
            kp=g,
            kd=g,
            disturbance=DIST,
            integrator=pd_ilc.Rodas3(backend="native"),
        )

    serial = [run(g) for g in gains]
    parallel: list = [None] * len(gains)

    def work(i):
        parallel[i] = run(gains[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(gains))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a.q, b.q)
        assert a.n_steps_taken == b.n_steps_taken


# -- the method's constants: defined once in Python, passed to the kernel with every run -----


@pytest.mark.parametrize("bound", ["max_error", "max_velocity"])
def test_the_kernel_checks_the_sane_range_python_gives_it(paper_robot, monkeypatch, bound):
    """Lowering a bound of divergence.SANE_RANGE moves where both backends stop the trial
    to the first grid time past the new bound (the kernel holds no copy of it)."""
    t = pd_ilc.time_grid(0.5, 1e-3)
    ramp = np.outer(t, [400.0, -200.0])  # a feedforward that drives the arm off qd
    kw = {"kp": 210.0, "kd": 210.0, "feedforward": ramp, "disturbance": DIST}
    native, python = _both(paper_robot, TRAJ, t, **kw)  # within the default range
    series = {"max_error": lambda r: np.abs(r.e), "max_velocity": lambda r: np.abs(r.dq)}
    peak = series[bound](native).max(axis=1)  # (n_steps,); grid point 0 is not checked
    limit = 0.5 * float(peak[1] + peak.max())  # crossed well inside the trial
    lowered = dataclasses.replace(divergence.SANE_RANGE, **{bound: limit})
    monkeypatch.setattr(divergence, "SANE_RANGE", lowered)
    errors = _errors(
        lambda b: pd_ilc.simulate_trial(
            paper_robot, TRAJ, t=t, integrator=pd_ilc.Rodas3(backend=b), **kw
        )
    )
    for backend, result, error in zip(("native", "python"), (native, python), errors, strict=True):
        first = 1 + int(np.argmax(series[bound](result).max(axis=1)[1:] >= limit))
        assert 10 < first < t.size - 10, backend
        assert error.cause == "control", backend
        assert error.time == t[first], backend


def test_the_kernel_steps_with_the_tableau_python_gives_it(paper_robot, monkeypatch):
    """A changed integrators.RODAS3 changes the kernel's trial exactly as the NumPy
    reference's: both still agree to rounding, and both differ from the default method."""
    t = pd_ilc.time_grid(0.3, 1e-3)
    x0 = (np.array([0.05, 0.95]), np.array([3.0, 0.0]))
    fixed_steps = pd_ilc.Rodas3(rtol=1e6, atol=1e6)  # no halving: the tableau alone acts
    kw = {"kp": 840.0, "kd": 840.0, "disturbance": DIST, "initial_state": x0}
    default, _ = _both(paper_robot, TRAJ, t, fixed_steps, **kw)
    changed = dataclasses.replace(integrators.RODAS3, gamma=0.48, c43=-2.5, gamma2=1.4)
    monkeypatch.setattr(integrators, "RODAS3", changed)
    native, python = _both(paper_robot, TRAJ, t, fixed_steps, **kw)
    _assert_agree(native, python)
    assert native.n_steps_taken == t.size - 1
    assert np.abs(native.q - default.q).max() > 1e-7
