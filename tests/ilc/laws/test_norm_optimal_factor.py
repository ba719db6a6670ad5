"""The factored norm-optimal step: equal to the Riccati recursion it factors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ShapeError
from pd_ilc.ilc.laws.norm_optimal import norm_optimal_step
from pd_ilc.ilc.laws.norm_optimal_factor import factor_norm_optimal
from pd_ilc.ilc.lifted import lift_desired
from pd_ilc.model.controller import JointController

ROBOT = pd_ilc.load_robot("paper")
TRAJ = pd_ilc.paper_trajectory()
Q = np.array([1.0, 2.0, 1e-2, 3e-2])
R = np.array([1e-6, 4e-6])


def _models(controller: JointController | None) -> list:
    t = np.linspace(0.0, 0.199, 200)
    model = lift_desired(ROBOT, TRAJ, t, kp=210.0, kd=210.0, controller=controller)
    return [model, dataclasses.replace(model, backend="python")]


@pytest.mark.parametrize(
    "controller", [None, JointController(250.0, "zoh", 1)], ids=["continuous", "sampled"]
)
def test_the_factored_step_equals_the_recursion_on_both_backends(controller) -> None:
    rng = np.random.default_rng(5)
    for model in _models(controller):
        factor = factor_norm_optimal(model, Q, R)
        n = model.n_steps
        e = rng.standard_normal((n, 4)) * 1e-2
        rhs = rng.standard_normal((n, 2))
        cases = [
            (factor.solve(e), norm_optimal_step(model, e, Q, R)),
            (factor.solve(e, rhs), norm_optimal_step(model, e, Q, R, rhs=rhs)),
        ]
        many = rng.standard_normal((n, 4, 3))
        cases.append((factor.solve(many), norm_optimal_step(model, many, Q, R)))
        for got, want in cases:
            assert got.shape == want.shape
            assert np.linalg.norm(got - want) <= 1e-10 * np.linalg.norm(want)


def test_a_bad_error_shape_is_refused() -> None:
    factor = factor_norm_optimal(_models(None)[0], Q, R)
    with pytest.raises(ShapeError, match=r"error must have shape \(200, 4\)"):
        factor.solve(np.zeros((199, 4)))
