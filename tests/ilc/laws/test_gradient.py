"""Gradient ILC through the adjoint sweep."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.ilc import run_ilc
from pd_ilc.ilc.laws.gradient import GradientLaw, gradient_step
from pd_ilc.ilc.lifted import lift_desired

ROBOT = pd_ilc.load_robot("paper")
TRAJ = pd_ilc.paper_trajectory()


def test_step_is_the_dense_gradient_and_the_exact_line_search() -> None:
    t = np.linspace(0.0, 0.1, 101)
    model = lift_desired(ROBOT, TRAJ, t, kp=210.0, kd=210.0)
    e = np.random.default_rng(5).standard_normal((101, 4)) * 1e-2
    q = np.array([1.0, 1.0, 1e-2, 1e-2])
    g = model.dense()
    qf = np.tile(q, 101)
    grad = (g.T @ (qf * e.ravel())).reshape(101, 2)
    np.testing.assert_allclose(gradient_step(model, e, q, 3.0), 3.0 * grad, rtol=1e-12)
    du = gradient_step(model, e, q, "exact")

    def cost(gamma: float) -> float:
        r = e.ravel() - gamma * (g @ grad.ravel())
        return float(np.sum(qf * r * r))

    gamma = float(du.ravel() @ grad.ravel() / (grad.ravel() @ grad.ravel()))
    assert cost(gamma) < cost(0.9 * gamma) and cost(gamma) < cost(1.1 * gamma)
    assert cost(gamma) < cost(0.0)


def test_weighted_error_decreases_every_trial_on_the_paper_case() -> None:
    law = GradientLaw(ROBOT, TRAJ, 210.0, 210.0, linearize="desired")
    hist = run_ilc(
        ROBOT, TRAJ, law, n_trials=4, duration=0.5, dt=1e-3, disturbance=pd_ilc.PaperDisturbance()
    )
    q = law.q_diag(2)
    costs = [
        float(np.sum(q * np.concatenate([r.result.e, r.result.de], axis=1) ** 2))
        for r in hist.trials
    ]
    assert all(b < a for a, b in itertools.pairwise(costs))
    assert law.describe()["gamma"] == "exact"


def test_bad_step_names_the_fix() -> None:
    for bad in (0.0, -1.0, "line", float("nan"), True):
        with pytest.raises(ConfigError, match="gamma must be 'exact' or a positive number"):
            GradientLaw(ROBOT, TRAJ, 210.0, 210.0, gamma=bad).check(3, 2)
