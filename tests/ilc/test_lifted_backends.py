"""The C++ lifted model against its NumPy reference: the same G, sweeps and Riccati step.

Both backends compute the same formulas (the kernel with the Pade degree chosen per interval
after balancing, NumPy with degree 13 for all), so they agree to rounding. The grid steps
below take every Pade degree (3 to 13) and the scaling-and-squaring path.
"""

from __future__ import annotations

import numpy as np
import pytest
from _arms import continuous_paper_urdf

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.gains import default_gains
from pd_ilc.ilc.laws.model_based import stacked_error
from pd_ilc.ilc.laws.norm_optimal import norm_optimal_step
from pd_ilc.ilc.lifted import LiftedModel, lift, lift_desired, lift_trial, resolve_backend
from pd_ilc.model.trajectory import sample
from pd_ilc.sim import native_available

pytestmark = pytest.mark.skipif(not native_available(), reason="the C++ kernel is not built")


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def _both(robot, traj, t, kp, kd, **kw) -> tuple[LiftedModel, LiftedModel]:
    ref = sample(traj, t, nv=robot.nv)
    args = (robot, t, ref.q, ref.dq, ref.ddq)
    native = lift(*args, kp=kp, kd=kd, backend="native", **kw)
    numpy = lift(*args, kp=kp, kd=kd, backend="python", **kw)
    return native, numpy


@pytest.mark.parametrize("dt", [1e-5, 2e-4, 1e-3, 4e-3, 2e-2])
@pytest.mark.parametrize("gain", [210.0, 2100.0])
def test_lift_matches_numpy_for_every_pade_degree(dt: float, gain: float) -> None:
    robot = pd_ilc.load_robot("paper")
    t = np.arange(41) * dt
    native, numpy = _both(robot, pd_ilc.paper_trajectory(), t, gain, gain)
    assert native.backend == "native" and numpy.backend == "python"
    for name in ("phi", "gam0", "gam1"):
        assert _rel(getattr(native, name), getattr(numpy, name)) <= 1e-12, name


def test_ur5_lift_sweeps_and_riccati_match_numpy() -> None:
    robot = pd_ilc.load_robot("ur5")
    traj = pd_ilc.model.trajectory.SumOfSines(
        amplitudes=np.full((6, 1), 0.4),
        frequencies=np.full((6, 1), 2 * np.pi / 5.0),
        phases=np.linspace(0.0, np.pi, 6)[:, None],
        offsets=np.array([0.0, -1.2, 1.5, -1.5, -1.57, 0.0]),
    )
    gains = default_gains(robot, traj, 5.0)
    t = np.linspace(0.0, 0.3, 301)
    result = pd_ilc.simulate_trial(robot, traj, t=t, kp=gains.kp0, kd=gains.kd0)
    kw = dict(kp=gains.kp0, kd=gains.kd0)
    native = lift_trial(robot, result, backend="native", **kw)
    numpy = lift_trial(robot, result, backend="python", **kw)
    for name in ("phi", "gam0", "gam1"):
        assert _rel(getattr(native, name), getattr(numpy, name)) <= 1e-12, name
    rng = np.random.default_rng(11)
    v = rng.standard_normal((t.size, 6, 3))
    w = rng.standard_normal((t.size, 12, 3))
    assert _rel(native.apply(v), numpy.apply(v)) <= 1e-12
    assert _rel(native.adjoint(w), numpy.adjoint(w)) <= 1e-12
    lhs = np.vdot(native.apply(v[:, :, 0]), w[:, :, 0])
    rhs = np.vdot(v[:, :, 0], native.adjoint(w[:, :, 0]))
    assert abs(lhs - rhs) <= 1e-12 * abs(lhs)
    e = stacked_error(result)
    q = np.concatenate([np.ones(6), np.full(6, 1e-2)])
    for r in (1e-6, 1e-10):
        r_diag = np.full(6, r)
        rhs_term = rng.standard_normal((t.size, 6)) * 1e-3
        ours = norm_optimal_step(native, e, q, r_diag, rhs=rhs_term)
        ref = norm_optimal_step(numpy, e, q, r_diag, rhs=rhs_term)
        assert np.linalg.norm(ours - ref) <= 1e-9 * np.linalg.norm(ref)


def test_saturation_and_continuous_joints(tmp_path) -> None:
    robot = pd_ilc.load_robot(continuous_paper_urdf(tmp_path / "arm.urdf"))
    assert robot.model.nq == 4 and robot.nv == 2
    t = np.linspace(0.0, 0.05, 51)
    saturated = np.zeros((t.size, 2), dtype=bool)
    saturated[10:30, 1] = True
    native, numpy = _both(robot, pd_ilc.paper_trajectory(), t, 210.0, 210.0, saturated=saturated)
    for name in ("phi", "gam0", "gam1"):
        assert _rel(getattr(native, name), getattr(numpy, name)) <= 1e-12, name


def test_lift_spread_over_threads_is_the_same(monkeypatch) -> None:
    from pd_ilc.ilc import lifted

    robot = pd_ilc.load_robot("paper")
    t = np.linspace(0.0, 1.0, 1001)
    models = []
    for threads in (1, 2, 3):
        monkeypatch.setattr(lifted, "LIFT_THREADS", threads)
        models.append(lift_desired(robot, pd_ilc.paper_trajectory(), t, kp=210.0, kd=210.0))
    for other in models[1:]:
        assert np.array_equal(other.phi, models[0].phi)
        assert np.array_equal(other.gam1, models[0].gam1)


def test_backend_names_are_checked() -> None:
    assert resolve_backend("auto") == "native"
    with pytest.raises(ConfigError, match=r"one of \['auto', 'native', 'python'\]"):
        resolve_backend("cuda")
    robot = pd_ilc.load_robot("paper")
    model = lift_desired(robot, pd_ilc.paper_trajectory(), np.linspace(0, 0.01, 11), kp=1, kd=1)
    with pytest.raises(ConfigError, match="backend must be one of"):
        LiftedModel(model.t, model.phi, model.gam0, model.gam1, model.kp, model.kd, "gpu")


def test_fused_update_equals_the_two_steps() -> None:
    from pd_ilc.ilc.laws.norm_optimal import norm_optimal_update

    robot = pd_ilc.load_robot("paper")
    t = np.linspace(0.0, 0.8, 801)  # 13 jobs of 64 intervals on 2 threads
    traj = pd_ilc.paper_trajectory()
    result = pd_ilc.simulate_trial(robot, traj, t=t, kp=210.0, kd=210.0)
    e = stacked_error(result)
    q, r = np.array([1.0, 1.0, 1e-2, 1e-2]), np.full(2, 1e-8)
    kw = dict(kp=210.0, kd=210.0, torque_limit=np.array([40.0, 40.0]))
    model, du = norm_optimal_update(robot, result, e, q, r, backend="native", **kw)
    alone = lift_trial(robot, result, backend="native", **kw)
    assert np.array_equal(model.phi, alone.phi) and np.array_equal(model.gam0, alone.gam0)
    assert np.array_equal(du, norm_optimal_step(alone, e, q, r))  # bit for bit
    ref_model, ref = norm_optimal_update(robot, result, e, q, r, backend="python", **kw)
    assert ref_model.backend == "python"
    assert np.linalg.norm(du - ref) <= 1e-9 * np.linalg.norm(ref)


def test_a_failing_lift_thread_stops_the_pipeline() -> None:
    """A worker's error reaches Python from the fused call (no hang, no garbage)."""
    from pd_ilc.sim.kernel import kernel

    robot = pd_ilc.load_robot("paper")
    n = 700
    t = np.linspace(0.0, 0.699, n)
    q = np.zeros((n, 2))
    q[650, 0] = np.nan  # in the first job the workers take (the grid's end)
    zeros, eye = np.zeros((n, 2)), np.eye(2)
    k = kernel(robot)
    args = (t, q, zeros, zeros, eye, eye, np.ones((n, 2)))
    with pytest.raises(RuntimeError, match="grid sample 650 are not finite"):
        k.lift_norm_optimal(*args, np.zeros((n, 6)), np.ones(6), 2)
    with pytest.raises(RuntimeError, match="grid sample 650 are not finite"):
        k.lift(*args, 2)
    with pytest.raises(pd_ilc.errors.NonFiniteError, match="q holds a non-finite value"):
        lift(robot, t, q, zeros, zeros, kp=1.0, kd=1.0)


def test_a_native_model_without_the_kernel_runs_on_numpy(monkeypatch) -> None:
    """A kernel-built model used where the kernel is not available (e.g. unpickled on
    another machine, inside a law's cache) runs its sweeps and Riccati on NumPy."""
    import pickle

    import pd_ilc.ilc.lifted as lifted_module

    robot = pd_ilc.load_robot("paper")
    t = np.linspace(0.0, 0.2, 101)
    native, numpy = _both(robot, pd_ilc.paper_trajectory(), t, 210.0, 210.0)
    rng = np.random.default_rng(5)
    v, w = rng.standard_normal((t.size, 2)), rng.standard_normal((t.size, 4))
    e = rng.standard_normal((t.size, 4)) * 1e-3
    q, r = np.ones(4), np.full(2, 1e-6)
    expected = (native.apply(v), native.adjoint(w), norm_optimal_step(native, e, q, r))
    monkeypatch.setattr(lifted_module, "native_available", lambda: False)
    moved = pickle.loads(pickle.dumps(native))
    assert moved.backend == "native" and not moved.runs_native
    got = (moved.apply(v), moved.adjoint(w), norm_optimal_step(moved, e, q, r))
    for ours, theirs in zip(got, expected, strict=True):
        assert _rel(ours, theirs) <= 1e-9
    assert _rel(moved.apply(v), numpy.apply(v)) <= 1e-12
