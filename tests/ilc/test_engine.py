"""The ILC engine: trials chain through the law, progress, provenance, errors."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, DivergenceError


@pytest.fixture(scope="module")
def short_run(paper_robot):
    calls = []
    hist = pd_ilc.run_ilc(
        paper_robot,
        pd_ilc.paper_trajectory(),
        pd_ilc.SwitchedPDLaw(210.0, 210.0),
        n_trials=3,
        duration=1.0,
        disturbance=pd_ilc.PaperDisturbance(),
        progress=lambda j, n, rec: calls.append((j, n, rec.index)),
    )
    return hist, calls


def test_each_trial_replays_the_previous_torque(short_run):
    hist, _ = short_run
    np.testing.assert_array_equal(hist.trials[0].feedforward, 0.0)
    for j in (1, 2):
        np.testing.assert_array_equal(hist.trials[j].feedforward, hist.trials[j - 1].result.torque)
    assert [tr.beta for tr in hist.trials] == [1.0, 2.0, 4.0]
    np.testing.assert_array_equal(hist.trials[2].kp, 840.0 * np.eye(2))


def test_trials_are_independent_simulations(short_run, paper_robot):
    """Trial 2 of the run equals simulate_trial called by hand with its inputs."""
    hist, _ = short_run
    tr = hist.trials[2]
    again = pd_ilc.simulate_trial(
        paper_robot,
        pd_ilc.paper_trajectory(),
        t=hist.t,
        kp=tr.kp,
        kd=tr.kd,
        feedforward=tr.feedforward,
        disturbance=pd_ilc.PaperDisturbance(),
    )
    np.testing.assert_array_equal(again.q, tr.result.q)


def test_metrics_per_joint(short_run):
    hist, _ = short_run
    m = hist.trials[1].metrics
    e = hist.trials[1].result.e
    np.testing.assert_array_equal(m.max_abs_error, np.abs(e).max(axis=0))
    np.testing.assert_allclose(m.rms_error, np.sqrt((e**2).mean(axis=0)))
    assert hist.metric("max_abs_velocity_error").shape == (3, 2)


def test_progress_and_provenance(short_run):
    hist, calls = short_run
    assert calls == [(0, 3, 0), (1, 3, 1), (2, 3, 2)]
    meta = hist.metadata
    assert meta["robot"]["name"] == "paper"
    assert meta["law"]["law"] == "switched"
    native = pd_ilc.sim.native_available()  # the default: Rodas4P2 in C++, else RODAS3
    assert meta["integrator"] == {
        "method": "rodas4p2" if native else "rodas3",
        "rtol": 1e-6,
        "atol": 1e-8,
        "max_halvings": 12,
        "max_stride": 32 if native else 1,
        "backend": "native" if native else "python",
    }
    assert meta["integrator"]["backend"] in ("native", "python")
    assert meta["dt"] == 1e-3
    assert meta["pd_ilc_version"] == pd_ilc.__version__
    assert hist.joint_names == ("joint1", "joint2")


def test_bad_settings(paper_robot):
    traj, law = pd_ilc.paper_trajectory(), pd_ilc.SwitchedPDLaw(1.0, 1.0)
    with pytest.raises(ConfigError, match=r"n_trials must be a positive integer, got 0"):
        pd_ilc.run_ilc(paper_robot, traj, law, n_trials=0)
    with pytest.raises(ConfigError, match=r"duration must be a finite positive number, got -1"):
        pd_ilc.run_ilc(paper_robot, traj, law, duration=-1.0)
    with pytest.raises(
        ConfigError, match=r"plant must be a RobotModel, a Plant or a function of the trial index"
    ):
        pd_ilc.run_ilc(paper_robot, traj, law, duration=0.01, plant="ur5")  # type: ignore[arg-type]


class _RunawayLaw(pd_ilc.FixedPDLaw):
    def feedforward(self, trial, previous, n_steps, nv):
        return np.full((n_steps, nv), 1e7 if trial == 1 else 0.0)


def test_divergence_names_the_trial(paper_robot):
    with pytest.raises(
        DivergenceError, match=r"trial 1 \(beta = 1\): the closed loop diverged"
    ) as info:
        pd_ilc.run_ilc(
            paper_robot,
            pd_ilc.paper_trajectory(),
            _RunawayLaw(kp=10.0, kd=10.0),
            n_trials=2,
            duration=0.5,
        )
    assert info.value.trial == 1
    assert info.value.cause == "control"
