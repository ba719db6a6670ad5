"""The lifted model G against finite differences of the real simulator (paper arm, UR5)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, ShapeError
from pd_ilc.ilc.gains import default_gains
from pd_ilc.ilc.lifted import LiftedModel, lift, lift_desired, lift_trial
from pd_ilc.model.trajectory import SumOfSines
from pd_ilc.sim.integrators import Rodas3

TIGHT = Rodas3(rtol=1e-10, atol=1e-12)


def _ur5_motion() -> SumOfSines:
    return SumOfSines(
        amplitudes=np.full((6, 1), 0.4),
        frequencies=np.full((6, 1), 2 * np.pi / 5.0),
        phases=np.linspace(0.0, np.pi, 6)[:, None],
        offsets=np.array([0.0, -1.2, 1.5, -1.5, -1.57, 0.0]),
    )


def _case(name: str):
    if name == "paper":
        robot = pd_ilc.load_robot("paper")
        return robot, pd_ilc.paper_trajectory(), pd_ilc.PaperDisturbance(), 210.0, 210.0, 0.3
    robot = pd_ilc.load_robot("ur5")
    traj = _ur5_motion()
    gains = default_gains(robot, traj, 5.0)
    return robot, traj, None, gains.kp0, gains.kd0, 0.2


def _acceleration(robot, result, disturbance):
    """The trial's exact acceleration ABA(q, q', T - Ta) on its grid."""
    data = robot.model.createData()
    ta = np.zeros_like(result.q) if disturbance is None else disturbance.evaluate(result.t)
    return np.array(
        [
            pin.aba(robot.model, data, robot.configuration(q), v, tau - d)
            for q, v, tau, d in zip(result.q, result.dq, result.torque, ta, strict=True)
        ]
    )


def _smooth_probe(t: np.ndarray, nv: int, scale: float) -> np.ndarray:
    span = t[-1] - t[0]
    return scale * np.stack(
        [np.sin(2 * np.pi * (j + 1) * t / span + 0.3 * j) for j in range(nv)], axis=1
    )


@pytest.mark.parametrize("arm", ["paper", "ur5"])
def test_g_matches_finite_differences_of_the_simulator(arm: str) -> None:
    robot, traj, dist, kp, kd, duration = _case(arm)
    t = np.linspace(0.0, duration, round(duration / 1e-3) + 1)
    nv = robot.nv
    u0 = 5.0 * np.cos(3 * t)[:, None] * np.ones(nv)
    common = dict(t=t, kp=kp, kd=kd, disturbance=dist, integrator=TIGHT)
    base = pd_ilc.simulate_trial(robot, traj, feedforward=u0, **common)
    v = _smooth_probe(t, nv, 1.0)
    eps = 1e-2
    plus = pd_ilc.simulate_trial(robot, traj, feedforward=u0 + eps * v, **common)
    minus = pd_ilc.simulate_trial(robot, traj, feedforward=u0 - eps * v, **common)
    fd = np.concatenate([plus.q - minus.q, plus.dq - minus.dq], axis=1) / (2 * eps)
    exact = lift(robot, t, base.q, base.dq, _acceleration(robot, base, dist), kp=kp, kd=kd)
    estimated = lift_trial(robot, base, kp=kp, kd=kd)
    for model in (exact, estimated):
        gv = model.apply(v)
        assert np.linalg.norm(gv - fd) <= 1e-3 * np.linalg.norm(fd)
        # The error changes by -G v: check it against the recorded errors too.
        de = np.concatenate([plus.e - minus.e, plus.de - minus.de], axis=1) / (2 * eps)
        assert np.linalg.norm(de + gv) <= 1e-3 * np.linalg.norm(de)


@pytest.mark.parametrize("arm", ["paper", "ur5"])
def test_adjoint_is_the_transpose(arm: str) -> None:
    robot, traj, _, kp, kd, _ = _case(arm)
    t = np.linspace(0.0, 0.1, 101)
    model = lift_desired(robot, traj, t, kp=kp, kd=kd)
    rng = np.random.default_rng(7)
    v = rng.standard_normal((t.size, robot.nv))
    w = rng.standard_normal((t.size, 2 * robot.nv))
    lhs = np.vdot(model.apply(v), w)
    rhs = np.vdot(v, model.adjoint(w))
    assert abs(lhs - rhs) <= 1e-12 * np.linalg.norm(model.apply(v)) * np.linalg.norm(w)
    dense = model.dense()
    np.testing.assert_allclose(dense @ v.ravel(), model.apply(v).ravel(), rtol=0, atol=1e-13)
    np.testing.assert_allclose(dense.T @ w.ravel(), model.adjoint(w).ravel(), rtol=0, atol=1e-11)


def test_g_is_causal_and_the_first_sample_is_fixed() -> None:
    robot, traj, _, kp, kd, _ = _case("paper")
    t = np.linspace(0.0, 0.05, 51)
    dense = lift_desired(robot, traj, t, kp=kp, kd=kd).dense()
    n, nv = t.size, robot.nv
    blocks = dense.reshape(n, 2 * nv, n, nv)
    assert not blocks[0].any()  # the initial state does not depend on the feedforward
    for k in range(n):
        assert not blocks[k, :, k + 1 :].any()  # no sample responds to a later input


def test_saturated_joints_do_not_respond() -> None:
    robot, traj, _, kp, kd, _ = _case("paper")
    t = np.linspace(0.0, 0.05, 51)
    ref = pd_ilc.model.trajectory.sample(traj, t, nv=2)
    saturated = np.zeros((t.size, 2), dtype=bool)
    saturated[:, 0] = True
    model = lift(robot, t, ref.q, ref.dq, ref.ddq, kp=kp, kd=kd, saturated=saturated)
    v = np.zeros((t.size, 2))
    v[:, 0] = 1.0
    assert not model.apply(v).any()


def test_bad_shapes_and_dense_limit() -> None:
    robot, traj, _, kp, kd, _ = _case("paper")
    t = np.linspace(0.0, 0.01, 11)
    model = lift_desired(robot, traj, t, kp=kp, kd=kd)
    assert isinstance(model, LiftedModel)
    with pytest.raises(ShapeError, match=r"v must have shape \(11, 2\)"):
        model.apply(np.zeros((10, 2)))
    with pytest.raises(ShapeError, match=r"w must have shape \(11, 4\)"):
        model.adjoint(np.zeros((11, 2)))
    with pytest.raises(ShapeError, match="ddq"):
        lift(robot, t, np.zeros((11, 2)), np.zeros((11, 2)), np.zeros((3, 2)), kp=kp, kd=kd)
    long = lift_desired(robot, traj, np.linspace(0.0, 1.0, 1001), kp=kp, kd=kd)
    with pytest.raises(ConfigError, match="too large"):
        long.dense()
