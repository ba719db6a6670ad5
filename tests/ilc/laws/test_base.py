"""What the laws read from the previous trial: the feedforward it delivered."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.ilc.history import History
from pd_ilc.ilc.laws.base import previous_feedforward, trial_gains
from pd_ilc.model.controller import JointController
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.results.trial_files import read_trial, trial_arrays

TRAJ = pd_ilc.paper_trajectory()
GAINS = trial_gains(300.0, 300.0, 2)


def _trial(robot, dt, controller, backend="auto"):
    t = np.arange(0.0, 0.4 + 1e-9, dt)
    u = 3.0 * np.stack([np.sin(5 * t), np.cos(3 * t)], axis=1)
    result = pd_ilc.simulate_trial(
        robot,
        TRAJ,
        t=t,
        kp=GAINS.kp,
        kd=GAINS.kd,
        feedforward=u,
        controller=controller,
        integrator=pd_ilc.Rodas3(backend=backend),
        measurement_noise=GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=3),
    )
    return t, u, result


def test_the_continuous_pd_gives_back_its_feedforward(paper_robot):
    t, u, result = _trial(paper_robot, 1e-3, None)
    assert result.controller is None
    np.testing.assert_allclose(previous_feedforward(result, GAINS, t.size, 2), u, atol=1e-10)


@pytest.mark.parametrize("backend", ["auto", "python"])
@pytest.mark.parametrize("delay", [0, 1, 2])
@pytest.mark.parametrize("dt", [1e-3, 5e-4])
def test_a_sampled_delayed_loop_gives_back_the_feedforward_of_each_tick(
    paper_robot, backend, delay, dt
):
    # The torque read at tick i acts from tick i + delay: the recovery shifts it back, so
    # each tick's feedforward sample comes back to rounding (the noise the PD saw included).
    controller = JointController(1000.0, "zoh", delay)
    t, u, result = _trial(paper_robot, dt, controller, backend)
    assert result.controller == controller
    m = round(1e-3 / dt)
    recovered = previous_feedforward(result, GAINS, t.size, 2)
    ticks = np.arange(0, t.size, m)
    acted = ticks[ticks + delay * m < t.size]
    np.testing.assert_allclose(recovered[acted], u[acted], atol=1e-10)
    # between ticks (never applied by the hold) and after the last acting tick: held
    np.testing.assert_array_equal(recovered, recovered[(np.arange(t.size) // m) * m])
    tail = ticks[ticks + delay * m >= t.size]
    if tail.size:
        np.testing.assert_array_equal(
            recovered[tail], recovered[acted[-1]][None].repeat(tail.size, 0)
        )
    # what the continuous formula would give is off by the feedback's change over the delay
    naive = (
        np.asarray(result.torque)
        - result.e_measured @ GAINS.kp.T
        - result.de_measured @ GAINS.kd.T
    )
    if delay:
        assert np.abs(naive[acted] - u[acted]).max() > 1e-3


def test_the_controller_survives_trial_files_and_histories(paper_robot, tmp_path):
    controller = JointController(1000.0, "zoh", 1)
    history = pd_ilc.run_ilc(
        paper_robot,
        TRAJ,
        pd_ilc.SwitchedPDLaw(kp0=100.0, kd0=100.0),
        n_trials=2,
        duration=0.2,
        controller=controller,
    )
    assert all(r.result.controller == controller for r in history.trials)
    record = history.trials[1]
    path = tmp_path / "trial.npz"
    np.savez(path, **trial_arrays(record))
    assert read_trial(path, 1).result.controller == controller
    history.save(tmp_path / "h")
    loaded = History.load(tmp_path / "h")
    assert all(r.result.controller == controller for r in loaded.trials)
    plain = pd_ilc.run_ilc(
        paper_robot, TRAJ, pd_ilc.FixedPDLaw(kp=100.0, kd=100.0), n_trials=1, duration=0.2
    )
    np.savez(path, **trial_arrays(plain.trials[0]))
    assert "controller" not in np.load(path).files
    assert read_trial(path, 0).result.controller is None
