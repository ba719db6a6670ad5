"""Trial 0's feedforward: zero, the model's inverse dynamics, or given samples."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, ShapeError
from pd_ilc.ilc.initial import initial_feedforward, inverse_dynamics
from pd_ilc.ilc.loop import LearningRun, learn, run_ilc
from pd_ilc.model.plant_changes import scale_inertias
from pd_ilc.model.trajectory import sample
from pd_ilc.sim import RunSettings

TRAJ = pd_ilc.paper_trajectory()
SETTINGS = RunSettings(n_trials=3, duration=0.5)


def _max_error(history: pd_ilc.History) -> list[float]:
    return [float(np.abs(r.result.e).max()) for r in history.trials]


def test_inverse_dynamics_is_rnea_of_each_sample(paper_robot):
    ref = sample(TRAJ, SETTINGS.grid, nv=2)
    torque = inverse_dynamics(paper_robot, ref)
    for k in (0, 17, ref.t.size - 1):
        np.testing.assert_allclose(
            torque[k], paper_robot.inverse_dynamics(ref.q[k], ref.dq[k], ref.ddq[k]), rtol=1e-14
        )


def test_the_exact_model_feedforward_tracks_in_trial_0(paper_robot):
    # With Tff^0 = RNEA(qd) of the plant itself, qd solves the closed loop exactly: trial
    # 0's error is the integrator's, where the PD alone leaves the disturbance-free error.
    law = pd_ilc.FixedPDLaw(kp=100.0, kd=100.0)
    zero = run_ilc(paper_robot, TRAJ, law, SETTINGS)
    model = run_ilc(paper_robot, TRAJ, law, SETTINGS, initial_feedforward="inverse-dynamics")
    assert _max_error(zero)[0] > 1e-3
    assert _max_error(model)[0] < 1e-6
    # the model's torque is what trial 0 replayed, and later trials carry it
    ref = sample(TRAJ, SETTINGS.grid, nv=2)
    np.testing.assert_array_equal(model.trials[0].feedforward, inverse_dynamics(paper_robot, ref))
    assert model.metadata["initial_feedforward"] == "inverse-dynamics"
    assert "initial_feedforward" not in zero.metadata


def test_learning_from_a_wrong_model_starts_closer_and_keeps_learning(paper_robot):
    # The model is the URDF; the plant is 30 % heavier. The law learns the difference.
    heavy = scale_inertias(paper_robot, 1.3)
    law = pd_ilc.SwitchedPDLaw(kp0=100.0, kd0=100.0)
    zero, model = learn(
        paper_robot,
        TRAJ,
        [
            LearningRun(law, "zero"),
            LearningRun(law, "model", initial_feedforward="inverse-dynamics"),
        ],
        SETTINGS.replace(plant=heavy),
    )
    e_zero, e_model = _max_error(zero.history), _max_error(model.history)
    assert e_model[0] < 0.5 * e_zero[0]
    assert e_model[-1] < e_model[0]
    # trial 1's feedforward is Tff^0 + the learned correction: at t = 0 it starts at the
    # model's torque, not at zero
    ff1 = np.asarray(model.history.trials[1].feedforward)
    ref = sample(TRAJ, SETTINGS.grid, nv=2)
    start = inverse_dynamics(paper_robot, ref)[0]
    assert np.abs(ff1[0] - start).max() < 0.2 * np.abs(start).max()


def test_given_samples_are_replayed_and_fingerprinted(paper_robot):
    ref = sample(TRAJ, SETTINGS.grid, nv=2)
    samples = np.full((ref.t.size, 2), 0.5)
    law = pd_ilc.FixedPDLaw(kp=100.0, kd=100.0)
    history = run_ilc(paper_robot, TRAJ, law, SETTINGS, initial_feedforward=samples)
    np.testing.assert_array_equal(history.trials[0].feedforward, samples)
    entry = history.metadata["initial_feedforward"]
    assert entry["shape"] == [ref.t.size, 2] and len(entry["sha256"]) == 64


def test_bad_initial_feedforward_is_refused(paper_robot):
    ref = sample(TRAJ, SETTINGS.grid, nv=2)
    with pytest.raises(ConfigError, match="'zero', 'inverse-dynamics'"):
        initial_feedforward("rnea", paper_robot, ref)
    with pytest.raises(ShapeError, match=r"\(501, 2\)"):
        initial_feedforward(np.zeros((10, 2)), paper_robot, ref)
    with pytest.raises(pd_ilc.errors.NonFiniteError):
        initial_feedforward(np.full((ref.t.size, 2), np.nan), paper_robot, ref)
    assert initial_feedforward("zero", paper_robot, ref) is None
