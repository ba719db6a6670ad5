"""The feasible command: the nearest feedforward within a torque limit and a rate bound."""

import cvxpy as cp
import numpy as np
import pytest

from pd_ilc.errors import ConfigError
from pd_ilc.ilc.feasible import (
    check_rate_reaches,
    feasible,
    first_violation,
    least_torque_rate,
    project_command,
)

T = np.linspace(0.0, 0.5, 501)  # 1 kHz


def _command(seed=0):
    rng = np.random.default_rng(seed)
    base = np.stack([80 * np.sin(2 * np.pi * T), 30 * np.sign(np.sin(40 * T))], axis=1)
    return base + rng.normal(0.0, 5.0, base.shape)


def _nearest(u, limit, step):
    """The same projection as a dense QP (cvxpy, Clarabel at tight tolerances)."""
    x = cp.Variable(u.size)
    problem = cp.Problem(
        cp.Minimize(cp.sum_squares(x - u)), [cp.abs(x) <= limit, cp.abs(cp.diff(x)) <= step]
    )
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return x.value, problem.value


def test_the_projection_is_the_nearest_feasible_command():
    u = _command()
    limit, rate = np.array([60.0, 25.0]), np.array([3000.0, 800.0])
    out = project_command(u, T, limit, rate, joint_names=["a", "b"])
    assert feasible(out.command, T, limit, rate)
    assert np.all(np.abs(out.command) <= limit)
    assert np.all(np.abs(np.diff(out.command, axis=0)) <= rate * 1e-3 * (1 + 1e-12))
    for i in range(2):
        ref, value = _nearest(u[:, i], limit[i], rate[i] * 1e-3)
        assert np.sum((out.command[:, i] - u[:, i]) ** 2) <= value * (1 + 1e-8)
        np.testing.assert_allclose(out.command[:, i], ref, atol=1e-5)
    assert out.at_limit[0] > 0 and out.at_rate[1] > 0
    assert "a projected by up to" in out.note(["a", "b"])


def test_clipping_breaks_the_rate_bound_the_projection_keeps_it():
    u = np.zeros((501, 1))
    u[200:] = 100.0  # a step: clipped to the limit it is still a step
    clipped = np.clip(u, -50.0, 50.0)
    assert not feasible(clipped, T, np.array([50.0]), np.array([5000.0]))
    out = project_command(u, T, 50.0, 5000.0)
    assert feasible(out.command, T, np.array([50.0]), np.array([5000.0]))
    # the nearest ramp reaches the limit 10 ms after the step (50 N m at 5 N m per step)
    assert out.command[-1, 0] == pytest.approx(50.0)
    assert out.at_rate == (10,)


def test_a_feasible_command_is_returned_unchanged():
    u = 0.1 * _command()
    out = project_command(u, T, 100.0, 1e5)
    assert np.array_equal(out.command, u) and not out.changed and out.note(["a", "b"]) == ""
    assert not out.command.flags.writeable


def test_pins_hold_and_infeasible_pins_are_refused_naming_the_joint():
    u = _command()
    out = project_command(u, T, 100.0, 3000.0, start=[10.0, -5.0], end=[0.0, 0.0])
    np.testing.assert_allclose(out.command[0], [10.0, -5.0], atol=1e-9)
    np.testing.assert_allclose(out.command[-1], [0.0, 0.0], atol=1e-9)
    with pytest.raises(ConfigError, match=r"start at 120 N m on joint 'b', beyond its torque"):
        project_command(u, T, 100.0, 3000.0, start=[0.0, 120.0], joint_names=["a", "b"])
    with pytest.raises(
        ConfigError, match=r"from 0 to 90 N m on joint '1', but its rate bound reaches only 50"
    ):
        project_command(u, T, 100.0, 100.0, start=[0.0, 0.0], end=[0.0, 90.0])


@pytest.mark.parametrize(
    ("limit", "rate", "match"),
    [
        (0.0, 100.0, r"torque_limit must be positive and finite for every joint \[N m\], got 0"),
        (10.0, -1.0, r"max_torque_rate must be positive and finite .*\[N m/s\], got -1"),
        (np.inf, 100.0, r"torque_limit holds a non-finite value inf"),
    ],
)
def test_bad_bounds_are_refused(limit, rate, match):
    with pytest.raises(ConfigError, match=match):
        project_command(_command(), T, limit, rate)


def test_a_command_from_zero_is_the_nearest_whose_first_step_is_bounded_too():
    u = _command(1) + np.array([50.0, 0.0])  # joint a starts near 50 N m
    limit, rate = np.array([100.0, 40.0]), np.array([3000.0, 800.0])
    out = project_command(u, T, limit, rate, before=[0.0, 0.0])
    assert feasible(out.command, T, limit, rate, before=np.zeros(2))
    assert not feasible(u, T, limit, rate, before=np.zeros(2))
    for i in range(2):  # the same problem with the zero sample before t[0], by cvxpy
        x = cp.Variable(u.shape[0])
        step = rate[i] * 1e-3
        constraints = [cp.abs(x) <= limit[i], cp.abs(cp.diff(x)) <= step, cp.abs(x[0]) <= step]
        cp.Problem(cp.Minimize(cp.sum_squares(x - u[:, i])), constraints).solve(
            solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12
        )
        np.testing.assert_allclose(out.command[:, i], x.value, atol=1e-5)
    assert abs(out.command[0, 0]) <= 3.0 * (1 + 1e-12)  # 3 N m per step from zero
    assert out.at_rate[0] >= 1  # the first step is on the bound, and counted


def test_the_least_rate_from_zero_and_the_error_below_it():
    t = np.linspace(0.0, 1.0, 11)  # 0.1 s steps
    need = np.column_stack([np.full(11, 20.0), np.linspace(5.0, -5.0, 11)])
    # joint 0: 20 N m at every time, reached at t_k only at 20 / (t_k + 0.1) N m/s, least
    # at the end: 20 / 1.1; joint 1 needs 0 at t = 0.5 s: any bound reaches it there.
    np.testing.assert_allclose(least_torque_rate(need, t), [20.0 / 1.1, 0.0])
    check_rate_reaches(need, t, [18.2, 1e-3], ["a", "b"])  # 18.2 > 18.18...
    with pytest.raises(ConfigError) as refused:
        check_rate_reaches(need, t, [18.0, 1.0], ["a", "b"], fix="raise it")
    assert str(refused.value) == (
        "no command meets the rate bound on joint 'a': the feedforward starts from zero "
        "(nothing is added before the trial), and at 18 N m/s it stays below the torque the "
        "motion needs at every time of the trial (20 N m at t = 0, where it holds the arm "
        "against gravity; 20 N m at least), reaching 19.8 N m by its end: it needs at least "
        "18.19 N m/s, 18 N m/s given (a bound in N m/s); raise it to at least 18.19 N m/s"
    )
    assert refused.value.value == 18.0


def test_the_first_violation_in_words():
    t = np.linspace(0.0, 0.01, 11)
    names = ["a", "b"]
    u = np.zeros((11, 2))
    assert first_violation(u, t, np.array([1.0, 1.0]), np.array([100.0, 100.0]), names) == ""
    u[5, 1] = 2.0
    assert first_violation(u, t, np.array([1.0, 3.0]), np.array([1e3, 1e3]), names) == (
        "b needs 2000 N m/s between t = 0.004 and 0.005 s, beyond the rate bound 1000 N m/s"
    )
    assert first_violation(u, t, np.array([1.0, 1.5]), np.array([1e3, 1e4]), names) == (
        "b needs 2 N m at t = 0.005 s, beyond its torque limit 1.5 N m"
    )
    u[:, 0] = 0.5
    assert first_violation(
        u, t, np.array([1.0, 3.0]), np.array([1e2, 1e4]), names, before=np.zeros(2)
    ) == ("a needs 0.5 N m at t = 0 s, from 0 N m before it: 500 N m/s, beyond the rate bound "
          "100 N m/s")  # fmt: skip
