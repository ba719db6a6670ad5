"""Norm-optimal ILC: the Riccati step against the dense lifted solution, and learning."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, ShapeError
from pd_ilc.ilc import FixedPDLaw, LearningLaw, SwitchedPDLaw, run_ilc
from pd_ilc.ilc.laws.norm_optimal import NormOptimalLaw, norm_optimal_step
from pd_ilc.ilc.lifted import lift_desired

ROBOT = pd_ilc.load_robot("paper")
TRAJ = pd_ilc.paper_trajectory()


def _dense_solution(model, e, q_diag, r_diag):
    g = model.dense()
    n = model.n_steps
    qf = np.tile(q_diag, n)
    a = g.T @ (qf[:, None] * g) + np.diag(np.tile(r_diag, n))
    return np.linalg.solve(a, g.T @ (qf * e.ravel())).reshape(n, model.nv)


@pytest.mark.parametrize(
    ("q_diag", "r_diag"),
    [([1.0, 1.0, 0.0, 0.0], [1e-8, 1e-8]), ([1.0, 2.0, 1e-2, 3e-2], [1e-6, 4e-6])],
)
def test_riccati_equals_the_dense_lifted_solution(q_diag, r_diag) -> None:
    t = np.linspace(0.0, 0.199, 200)  # N = 200
    model = lift_desired(ROBOT, TRAJ, t, kp=210.0, kd=210.0)
    e = np.random.default_rng(3).standard_normal((200, 4)) * 1e-2
    q, r = np.array(q_diag), np.array(r_diag)
    du = norm_optimal_step(model, e, q, r)
    ref = _dense_solution(model, e, q, r)
    assert np.linalg.norm(du - ref) <= 1e-9 * np.linalg.norm(ref)


def _max_errors(history) -> list[float]:
    return [float(np.abs(rec.result.e).max()) for rec in history.trials]


@pytest.mark.parametrize("linearize", ["trial", "desired"])
def test_learns_the_paper_case_faster_than_the_switched_law(linearize: str) -> None:
    dist = pd_ilc.PaperDisturbance()
    kw = dict(n_trials=3, duration=1.0, dt=1e-3, disturbance=dist)
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize=linearize)
    assert isinstance(law, LearningLaw)
    mine = _max_errors(run_ilc(ROBOT, TRAJ, law, **kw))
    switched = _max_errors(run_ilc(ROBOT, TRAJ, SwitchedPDLaw(210.0, 210.0), **kw))
    fixed = _max_errors(run_ilc(ROBOT, TRAJ, FixedPDLaw(210.0, 210.0), **kw))
    assert mine[0] == pytest.approx(switched[0], rel=1e-12)  # same first trial (u = 0)
    # Measured: 6.0e-2, 5.3e-4, 1.5e-7 rad; switched 6.0e-2, 1.8e-2, 2.2e-3.
    assert mine[1] < 1e-3 < switched[1]
    assert mine[2] < 1e-6
    assert mine[2] < 1e-3 * switched[2] and mine[2] < 1e-3 * fixed[2]


def test_torque_limit_projects_the_feedforward() -> None:
    limit = np.array([60.0, 20.0])
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, torque_limit=limit)
    hist = run_ilc(ROBOT, TRAJ, law, n_trials=2, duration=0.5, dt=1e-3, torque_limit=limit)
    ff = hist.trials[1].feedforward
    assert np.all(np.abs(ff) <= limit)
    assert np.any(np.isclose(np.abs(ff), limit))  # the limit is active
    assert law.describe()["torque_limit"] == [60.0, 20.0]


def test_bad_weights_name_the_fix() -> None:
    with pytest.raises(ConfigError, match=r"r must be positive for every joint, got \[0.0, 0.0\]"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, r=0.0).check(3, 2)
    with pytest.raises(ConfigError, match="q_position must be non-negative"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, q_position=[-1.0, 1.0]).check(3, 2)
    with pytest.raises(ShapeError, match=r"q_velocity must be a scalar or one weight per joint"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, q_velocity=[1.0, 1.0, 1.0]).check(3, 2)
    with pytest.raises(ConfigError, match="all zero"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, q_position=0.0, q_velocity=0.0).check(3, 2)
    with pytest.raises(ConfigError, match=r"linearize must be one of \['desired', 'trial'\]"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize="qd")
    with pytest.raises(ShapeError, match="the law's model robot has 2 joints but the run has 6"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0).check(3, 6)
    model = lift_desired(ROBOT, TRAJ, np.linspace(0.0, 0.01, 11), kp=210.0, kd=210.0)
    with pytest.raises(ShapeError, match=r"error must have shape \(11, 4\)"):
        norm_optimal_step(model, np.zeros((11, 2)), np.ones(4), np.ones(2))
