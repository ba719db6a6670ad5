"""The lifted model of the sampled joint loop against finite differences of its simulator."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import pd_ilc
from pd_ilc.config.experiment import load_experiment
from pd_ilc.ilc import run_ilc
from pd_ilc.ilc.gains import default_gains
from pd_ilc.ilc.laws.norm_optimal import norm_optimal_step
from pd_ilc.ilc.lifted import lift_desired, lift_trial
from pd_ilc.model.controller import JointController
from pd_ilc.model.trajectory import SumOfSines
from pd_ilc.sim.integrators import as_integrator

ROOT = Path(__file__).parents[2]
TIGHT = dataclasses.replace(as_integrator("rodas3"), rtol=1e-12, atol=1e-13)


def _case(name: str):
    if name == "paper":
        return pd_ilc.load_robot("paper"), pd_ilc.paper_trajectory(), 210.0, 210.0, 0.3
    robot = pd_ilc.load_robot("ur5")
    traj = SumOfSines(
        amplitudes=np.full((6, 1), 0.4),
        frequencies=np.full((6, 1), 2 * np.pi / 5.0),
        phases=np.linspace(0.0, np.pi, 6)[:, None],
        offsets=np.array([0.0, -1.2, 1.5, -1.5, -1.57, 0.0]),
    )
    gains = default_gains(robot, traj, 5.0)
    return robot, traj, gains.kp0, gains.kd0, 0.2


def _probe(t: np.ndarray, nv: int) -> np.ndarray:
    span = t[-1] - t[0]
    return np.stack([np.sin(2 * np.pi * (j + 1) * t / span + 0.3 * j) for j in range(nv)], axis=1)


@pytest.mark.parametrize("arm", ["paper", "ur5"])
@pytest.mark.parametrize(("frequency", "delay"), [(1000.0, 0), (1000.0, 1), (500.0, 1)])
def test_sampled_g_matches_finite_differences_of_the_sampled_simulator(
    arm: str, frequency: float, delay: int
) -> None:
    robot, traj, kp, kd, duration = _case(arm)
    controller = JointController(frequency, "zoh", delay)
    t = np.linspace(0.0, duration, round(duration / 1e-3) + 1)
    nv = robot.nv
    u0 = 5.0 * np.cos(3 * t)[:, None] * np.ones(nv)
    common = dict(t=t, kp=kp, kd=kd, integrator=TIGHT, controller=controller)
    base = pd_ilc.simulate_trial(robot, traj, feedforward=u0, **common)
    v = _probe(t, nv)
    eps = 1e-2
    plus = pd_ilc.simulate_trial(robot, traj, feedforward=u0 + eps * v, **common)
    minus = pd_ilc.simulate_trial(robot, traj, feedforward=u0 - eps * v, **common)
    fd = np.concatenate([plus.q - minus.q, plus.dq - minus.dq], axis=1) / (2 * eps)
    model = lift_trial(robot, base, kp=kp, kd=kd, controller=controller)
    assert model.n_state == (3 + delay) * nv
    assert not model.gam1.any()  # the tick holds its torque: no response to the next sample
    gv = model.apply(v)
    assert np.linalg.norm(gv - fd) <= 1e-6 * np.linalg.norm(fd)
    # Along qd (no held torque in the linearisation) the model is first order only.
    along_qd = lift_desired(robot, traj, t, kp=kp, kd=kd, controller=controller)
    assert np.linalg.norm(along_qd.apply(v) - fd) <= 1e-2 * np.linalg.norm(fd)


def test_samples_between_ticks_and_after_the_last_reading_have_no_effect() -> None:
    robot, traj, kp, kd, _ = _case("paper")
    t = np.linspace(0.0, 0.05, 51)
    controller = JointController(250.0, "zoh", 2)  # 4 grid steps per tick
    model = lift_desired(robot, traj, t, kp=kp, kd=kd, controller=controller)
    n, nv = t.size, robot.nv
    blocks = model.dense().reshape(n, 2 * nv, n, nv)
    moves = np.abs(blocks).sum(axis=(0, 1, 3)) > 0
    np.testing.assert_array_equal(moves, model.reaching)
    ticks = np.arange(0, n, 4)
    assert set(np.flatnonzero(moves)) == set(ticks[ticks + 8 <= n - 2])
    # Tick 0's reading acts over the first delay + 1 ticks; the motion at t = 0 is fixed.
    assert not blocks[0].any()
    first = np.flatnonzero(np.abs(blocks[:, :, 4]).sum(axis=(1, 2)) > 0)[0]
    assert first == 8 + 4 + 1  # tick 1's reading acts from tick 3 (grid 12) on


@pytest.mark.parametrize("delay", [0, 1])
def test_adjoint_and_riccati_carry_the_larger_state(delay: int) -> None:
    robot, traj, kp, kd, _ = _case("ur5")
    t = np.linspace(0.0, 0.04, 41)
    model = lift_desired(
        robot, traj, t, kp=kp, kd=kd, controller=JointController(1000.0, "zoh", delay)
    )
    rng = np.random.default_rng(3)
    v = rng.standard_normal((t.size, robot.nv))
    w = rng.standard_normal((t.size, 2 * robot.nv))
    assert abs(np.vdot(model.apply(v), w) - np.vdot(v, model.adjoint(w))) <= 1e-12 * (
        np.linalg.norm(model.apply(v)) * np.linalg.norm(w)
    )
    # The Riccati step is the normal equations' solution (G^T Q G + R) du = G^T Q e.
    g = model.dense()
    q = np.tile(np.concatenate([np.ones(6), 1e-2 * np.ones(6)]), t.size)
    r = 1e-6
    e = rng.standard_normal((t.size, 2 * robot.nv))
    du = norm_optimal_step(model, e, q[:12], np.full(6, r))
    lhs = (g.T * q) @ g + r * np.eye(g.shape[1])
    expected = np.linalg.solve(lhs, (g.T * q) @ e.ravel())
    np.testing.assert_allclose(du.ravel(), expected, rtol=1e-8, atol=1e-8 * np.abs(expected).max())


def test_norm_optimal_learns_the_ur5_through_a_delayed_1khz_loop(tmp_path: Path) -> None:
    text = (ROOT / "examples" / "ur5.toml").read_text()
    text = text.replace("duration = 5.0", "duration = 2.0").replace("trials = 6", "trials = 4")
    head, _, _ = text.partition("[[case]]")
    text = (
        head + '[controller]\nfrequency = 1000.0\nhold = "zoh"\ndelay = 1\n\n'
        '[[case]]\nname = "no"\nlaw = "norm-optimal"\nlinearize = "trial"\n'
    )
    file = tmp_path / "ur5.toml"
    file.write_text(text)
    experiment = load_experiment(file)
    law = experiment.cases[0].law
    assert law.controller == JointController(1000.0, "zoh", 1)
    history = run_ilc(experiment.robot, experiment.trajectory, law, experiment.settings)
    errors = [float(np.abs(r.result.e).max()) for r in history.trials]
    assert errors[0] > 1e-2
    assert errors[2] <= 1e-6, errors


@pytest.mark.skipif(not pd_ilc.sim.native_available(), reason="C++ kernel not built")
@pytest.mark.parametrize(
    ("frequency", "delay", "friction"),
    [(1000.0, 0, False), (1000.0, 1, False), (250.0, 2, False), (1000.0, 1, True)],
)
def test_the_kernel_lifts_the_sampled_loop_as_numpy(
    frequency: float, delay: int, friction: bool
) -> None:
    robot, traj, kp, kd, _ = _case("ur5")
    if friction:  # both sides take the friction's damping in the open loop
        from pd_ilc.model.friction import JointFriction
        from pd_ilc.model.plant_changes import with_friction

        robot = with_friction(robot, JointFriction(np.full(6, 0.8), np.full(6, 0.5), 0.05))
    t = np.linspace(0.0, 0.1, 101)
    controller = JointController(frequency, "zoh", delay)
    models = {
        backend: lift_desired(robot, traj, t, kp=kp, kd=kd, controller=controller, backend=backend)
        for backend in ("python", "native")
    }
    ref, native = models["python"], models["native"]
    assert native.runs_native and native.n_state == ref.n_state
    for name in ("phi", "gam0", "gam1"):
        a, b = getattr(ref, name), getattr(native, name)
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max())
    rng = np.random.default_rng(5)
    v = rng.standard_normal((t.size, robot.nv))
    w = rng.standard_normal((t.size, 2 * robot.nv))
    np.testing.assert_allclose(native.apply(v), ref.apply(v), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(native.adjoint(w), ref.adjoint(w), rtol=1e-10, atol=1e-12)
    q, r = np.concatenate([np.ones(6), 1e-2 * np.ones(6)]), np.full(6, 1e-8)
    a, b = norm_optimal_step(ref, w, q, r), norm_optimal_step(native, w, q, r)
    np.testing.assert_allclose(b, a, rtol=1e-7, atol=1e-9 * np.abs(a).max())
