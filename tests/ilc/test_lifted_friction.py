"""The lifted model of an arm with joint friction against finite differences of the simulator."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc import sim
from pd_ilc.ilc.lifted import lift
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_friction
from pd_ilc.sim.integrators import Rodas3

TIGHT = Rodas3(rtol=1e-11, atol=1e-13)
BACKENDS = ["python", pytest.param("native", marks=pytest.mark.skipif(
    not sim.native_available(), reason="the C++ kernel is not built"))]  # fmt: skip


@pytest.fixture(scope="module")
def probed(paper_robot):
    """A trial of the paper arm with friction (joint 2 starts at rest, so its velocity
    crosses the Coulomb part's steep region), and its finite differences along a probe."""
    robot = with_friction(paper_robot, JointFriction([0.8, 0.5], [0.5, 0.3], 0.05))
    dist = pd_ilc.PaperDisturbance()
    t = pd_ilc.time_grid(0.3, 2.5e-4)
    u0 = 5.0 * np.cos(3 * t)[:, None] * np.ones(2)
    v = np.stack([np.sin(2 * np.pi * (j + 1) * t / t[-1] + 0.3 * j) for j in range(2)], axis=1)
    common = dict(t=t, kp=210.0, kd=210.0, disturbance=dist, integrator=TIGHT)
    base = pd_ilc.simulate_trial(robot, pd_ilc.paper_trajectory(), feedforward=u0, **common)
    eps = 1e-2
    ends = [
        pd_ilc.simulate_trial(robot, pd_ilc.paper_trajectory(), feedforward=u0 + s * v, **common)
        for s in (eps, -eps)
    ]
    fd = np.concatenate([ends[0].q - ends[1].q, ends[0].dq - ends[1].dq], axis=1) / (2 * eps)
    ta = dist.evaluate(t)
    acc = np.array(
        [
            robot.forward_dynamics(q, dq, tau - d)
            for q, dq, tau, d in zip(base.q, base.dq, base.torque, ta, strict=True)
        ]
    )
    return robot, base, acc, v, fd


@pytest.mark.parametrize("backend", BACKENDS)
def test_lifted_friction_matches_finite_differences_of_the_simulator(paper_robot, probed, backend):
    """Measured 1.4e-7 relative on a 0.25 ms grid (5.6e-7 on 0.5 ms: the lift's A(t),
    linear between grid points, is second order in the step), asserted 1e-6. Without the
    friction's term the model is off by 2.7e-3."""
    robot, base, acc, v, fd = probed
    t = base.t
    model = lift(robot, t, base.q, base.dq, acc, kp=210.0, kd=210.0, backend=backend)
    assert np.linalg.norm(model.apply(v) - fd) <= 1e-6 * np.linalg.norm(fd)
    rigid = lift(paper_robot, t, base.q, base.dq, acc, kp=210.0, kd=210.0, backend=backend)
    assert np.linalg.norm(rigid.apply(v) - fd) > 1e-3 * np.linalg.norm(fd)


@pytest.mark.skipif(not sim.native_available(), reason="the C++ kernel is not built")
def test_both_lifts_agree_with_friction(probed):
    robot, base, acc, _, _ = probed
    args = (robot, base.t, base.q, base.dq, acc)
    native = lift(*args, kp=210.0, kd=210.0, backend="native")
    python = lift(*args, kp=210.0, kd=210.0, backend="python")
    for name in ("phi", "gam0", "gam1"):
        a, b = getattr(native, name), getattr(python, name)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), name


def test_norm_optimal_learns_faster_with_the_plants_friction_in_its_model(paper_robot):
    """On a plant with friction the URDF lacks, the law whose lifted model has the friction
    falls further in two trials (measured 1.5e-7 rad against 2.7e-6 rad)."""
    from pd_ilc.ilc.laws import make_law

    friction = JointFriction([0.8, 0.5], [0.5, 0.3])
    plant = with_friction(paper_robot, friction)
    traj = pd_ilc.paper_trajectory()
    errors = {}
    for name, model in (("urdf", paper_robot), ("friction", plant)):
        law = make_law("norm-optimal", kp0=210.0, kd0=210.0, robot=model, trajectory=traj)
        history = pd_ilc.run_ilc(model, traj, law, n_trials=3, duration=1.0, plant=plant)
        errors[name] = history.metric("max_abs_error").max(axis=1)
    assert errors["friction"][0] == errors["urdf"][0]  # the same first trial
    assert errors["friction"][2] < errors["urdf"][2] / 5
