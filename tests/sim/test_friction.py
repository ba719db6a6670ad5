"""Joint friction in pd-ilc's plant: the NumPy reference and the C++ kernel, every method,
the sampled loop, and the physics (the energy friction takes out of a passive arm)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

import pd_ilc
from pd_ilc import sim
from pd_ilc.model.controller import JointController
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_friction
from pd_ilc.sim import TrialSettings
from pd_ilc.sim.kernel import kernel, run_native_sampled
from pd_ilc.sim.prepare import prepare_trial
from pd_ilc.sim.sampled import run_sampled

needs_native = pytest.mark.skipif(
    not sim.native_available(), reason="the C++ kernel pd_ilc.sim._kernel is not built"
)

TRAJ = pd_ilc.paper_trajectory()
FRICTION = JointFriction([0.8, 0.5], [0.5, 0.3], 0.01)
SERIES = ("q", "dq", "e", "de", "torque")


@pytest.fixture(scope="module")
def rough(paper_robot):
    return with_friction(paper_robot, FRICTION)


def _trial(robot, t, integrator, **kw):
    return pd_ilc.simulate_trial(
        robot, TRAJ, t=t, kp=210.0, kd=210.0, disturbance=pd_ilc.PaperDisturbance(),
        integrator=integrator, **kw,
    )  # fmt: skip


@needs_native
def test_the_kernel_and_the_numpy_reference_agree_with_friction(paper_robot, rough):
    """RODAS3 on both backends: the same arithmetic, to rounding (and the same steps)."""
    t = pd_ilc.time_grid(1.0, 1e-3)
    native = _trial(rough, t, pd_ilc.Rodas3(backend="native"))
    python = _trial(rough, t, pd_ilc.Rodas3(backend="python"))
    for name in SERIES:
        np.testing.assert_allclose(
            getattr(native, name), getattr(python, name), rtol=0, atol=1e-9, err_msg=name
        )
    assert native.n_steps_taken == python.n_steps_taken
    # The friction is really there: the motion differs from the rigid arm's.
    rigid = _trial(paper_robot, t, pd_ilc.Rodas3(backend="native"))
    assert np.abs(native.q - rigid.q).max() > 1e-3
    assert kernel(rough).has_friction and not kernel(paper_robot).has_friction


@pytest.fixture(scope="module")
def independent(rough):
    """The rough arm's trial by SciPy's DOP853 at 1e-12 on the model's own dynamics."""
    t = pd_ilc.time_grid(0.5, 1e-3)
    k = 210.0 * np.eye(2)
    dist = pd_ilc.PaperDisturbance()

    def rhs(time, y):
        qd, dqd, _ = TRAJ.evaluate(np.array([time]))
        tau = k @ (qd[0] - y[:2]) + k @ (dqd[0] - y[2:]) - dist.evaluate(np.array([time]))[0]
        return np.concatenate([y[2:], rough.forward_dynamics(y[:2], y[2:], tau)])

    qd, dqd, _ = TRAJ.evaluate(np.array([0.0]))
    start = np.concatenate([qd[0], dqd[0]])
    sol = solve_ivp(rhs, (0, 0.5), start, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    assert sol.success
    return t, sol.y.T


@needs_native
@pytest.mark.parametrize(
    "integrator",
    [
        pd_ilc.Rodas3(rtol=1e-8, atol=1e-10),
        pd_ilc.Rodas4P2(rtol=1e-8, atol=1e-10),
        pd_ilc.Dopri5(rtol=1e-8, atol=1e-10),
        pd_ilc.Bdf(rtol=1e-8, atol=1e-10),
    ],
    ids=lambda s: type(s).__name__,
)
def test_every_method_steps_the_friction_to_its_tolerance(rough, independent, integrator):
    """The kernel's methods against an independent integrator; the implicit ones use the
    friction's Jacobian (a wrong one would cost them their accuracy or many more steps)."""
    t, ref = independent
    result = _trial(rough, t, integrator)
    state = np.hstack([result.q, result.dq])
    assert np.abs(state - ref).max() < 1e-6


@needs_native
@pytest.mark.parametrize("delay", [0, 1])
def test_the_sampled_loop_agrees_on_both_backends_with_friction(paper_robot, rough, delay):
    grid = pd_ilc.time_grid(0.3, 1e-3)
    tff = 5.0 * np.sin(np.outer(grid, [7.0, 11.0]))
    settings = TrialSettings(
        disturbance=pd_ilc.PaperDisturbance(), controller=JointController(500.0, "zoh", delay)
    )
    tight = pd_ilc.Rodas3(rtol=1e-12, atol=1e-13)
    out = {}
    for robot in (rough, paper_robot):
        tr = prepare_trial(
            robot, TRAJ, grid, kp=210.0, kd=210.0, feedforward=tff, settings=settings
        )
        out[robot.friction is None] = (
            run_native_sampled(robot, grid, tr, tight),
            run_sampled(robot, grid, tr, tight),
        )
    native, reference = out[False]
    assert isinstance(native, pd_ilc.TrialResult) and isinstance(reference, pd_ilc.TrialResult)
    assert np.abs(native.q - reference.q).max() < 1e-9
    assert np.abs(native.dq - reference.dq).max() < 1e-9
    assert np.abs(native.q - out[True][0].q).max() > 1e-4  # friction changed the motion


@pytest.mark.parametrize("backend", ["native", "python"])
def test_friction_takes_out_the_energy_its_power_says(rough, backend):
    """No control, no disturbance: dE/dt = q' . tau_f(q') <= 0, so the arm's energy
    (Pinocchio's kinetic + potential) falls by the integral of the friction power."""
    if backend == "native" and not sim.native_available():
        pytest.skip("the C++ kernel is not built")
    t = pd_ilc.time_grid(1.5, 1e-3)
    res = pd_ilc.simulate_trial(
        rough,
        TRAJ,
        t=t,
        kp=0.0,
        kd=0.0,
        initial_state=(np.array([0.3, 0.5]), np.zeros(2)),
        integrator=pd_ilc.Rodas3(rtol=1e-8, atol=1e-10, backend=backend),
    )
    energy = np.array([sum(rough.energy(q, v)) for q, v in zip(res.q, res.dq, strict=True)])
    power = np.sum(res.dq * FRICTION.torque(res.dq), axis=1)
    assert np.all(power <= 0.0)
    assert np.all(np.diff(energy) <= 1e-9)  # never gains energy
    lost = energy - energy[0]
    dissipated = np.array([simpson(power[: k + 1], x=t[: k + 1]) for k in range(2, t.size, 250)])
    assert abs(lost[-1]) > 10.0  # it really loses energy [J]
    # Measured: 6e-8 of the energy lost, Simpson's rule on the 1 ms grid (the integrator's
    # own error is below it: 1e-10 gives the same).
    np.testing.assert_allclose(lost[2::250], dissipated, rtol=0, atol=1e-6 * np.abs(lost).max())
