"""The C++ single-trial kernel (pd_ilc.sim._kernel) against the NumPy RODAS3 it replaces.

Both run the same method with the same arithmetic (in a different order), so they agree to
rounding: far below the integrator's tolerance, and with the same step and halving counts.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from _arms import continuous_paper_urdf

import pd_ilc
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.model.trajectory import SumOfSines
from pd_ilc.sim import native, prepare
from pd_ilc.spec.paper import paper_case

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


def test_the_native_backend_is_built():
    """CI proves the extension was compiled and imports (this fails if it was not)."""
    module, reason = native.kernel_module()
    assert module is not None, f"pd_ilc.sim._kernel does not import: {reason}"
    assert pd_ilc.Rodas3().resolved_backend() == "native"
    assert pd_ilc.Rodas3().describe()["backend"] == "native"
    assert pd_ilc.Rodas3(backend="python").describe()["backend"] == "python"
    assert pd_ilc.Rodas3().describe()["backend"] == "native"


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
        pd_ilc.load_robot("paper"), TRAJ, t=t, kp=840.0, kd=840.0, disturbance=DIST
    )
    np.testing.assert_allclose(native.q, revolute.q, rtol=0, atol=1e-9)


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


def test_backend_choice_is_checked(monkeypatch):
    with pytest.raises(ConfigError, match=r"backend must be one of auto, native, python"):
        pd_ilc.Rodas3(backend="fortran")
    monkeypatch.setattr(native, "kernel_module", lambda: (None, "no such module"))
    with pytest.raises(ConfigError, match=r"needs the C\+\+ extension .*no such module"):
        pd_ilc.Rodas3(backend="native")
    assert pd_ilc.Rodas3().resolved_backend() == "python"


def test_a_kernel_built_for_another_pinocchio_is_refused():
    """The kernel shares Pinocchio's libraries with the Python package: versions must match."""
    import types

    assert native.version_mismatch(types.SimpleNamespace(PINOCCHIO_VERSION="4.1.0"), "4.1.0") == ""
    reason = native.version_mismatch(types.SimpleNamespace(PINOCCHIO_VERSION="3.0.0"), "4.1.0")
    assert "built against Pinocchio 3.0.0 but 4.1.0 is installed" in reason
    assert "built against Pinocchio unknown" in native.version_mismatch(object(), "4.1.0")


def _halving_forcing(robot, t):
    """The forcing of a trial with unequal gains, a disturbance and a fast feedforward."""
    return prepare.prepare_trial(
        robot,
        TRAJ,
        t,
        kp=[210.0, 300.0],
        kd=250.0,
        disturbance=DIST,
        feedforward=np.outer(np.sin(40 * t), [1.0, -2.0]),
    ).forcing


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_midpoint_tables_equal_the_points_the_halving_asks(paper_robot, depth):
    """The tables the kernel reads hold exactly the forcing _Forcing.at gives at the times
    and fractions the halving recursion forms (t0 + h/2 of each sub-interval, in order)."""
    t = pd_ilc.time_grid(0.01, 1e-3)
    forcing = _halving_forcing(paper_robot, t)
    table = forcing.midpoints(depth)
    assert table.c.shape == (t.size - 1, 2 ** (depth - 1), 2)

    def visit(t0, h, f0, f1, d, out):
        fm, tm = 0.5 * (f0 + f1), t0 + 0.5 * h
        if d == depth:
            out.append((tm, fm))
            return
        visit(t0, 0.5 * h, f0, fm, d + 1, out)
        visit(tm, 0.5 * h, fm, f1, d + 1, out)

    for k in (0, 4, t.size - 2):
        points: list = []
        visit(float(t[k]), float(t[k + 1] - t[k]), 0.0, 1.0, 1, points)
        for j, (tm, fm) in enumerate(points):
            p = forcing.at(tm, k, fm)
            for name in ("c", "dc", "ta", "dta"):
                np.testing.assert_array_equal(getattr(table, name)[k, j], getattr(p, name))


@pytest.mark.parametrize("depth", [1, 2])
def test_midpoint_table_blocks_are_slices_of_the_whole_table(paper_robot, depth):
    """The kernel asks the tables block by block (only where it halves): each block holds
    exactly the rows of the whole table."""
    t = pd_ilc.time_grid(0.2, 1e-3)
    forcing = _halving_forcing(paper_robot, t)
    whole = forcing.midpoints(depth)
    for start, stop in ((0, 64), (64, 128), (192, t.size - 1)):
        block = forcing.midpoints(depth, start, stop)
        for name in ("c", "dc", "ta", "dta"):
            np.testing.assert_array_equal(getattr(block, name), getattr(whole, name)[start:stop])
