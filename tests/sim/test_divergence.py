"""What a failed trial is blamed on: the messages and the input's share, on small arrays.

(The same diagnosis end to end, from both backends, is in ``test_trial.py``.)
"""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.errors import DivergenceError
from pd_ilc.sim import Rodas3
from pd_ilc.sim.divergence import (
    INPUT_FACTOR,
    SANE_RANGE,
    control_error,
    input_error,
    integrator_error,
)

T = np.linspace(0.0, 0.01, 11)  # (11,) [s]
EFFORT = np.array([10.0, 100.0])  # [N m]
NAMES = ("shoulder", "elbow")


def _failure(time: float, cause: str = "integrator") -> DivergenceError:
    return DivergenceError("the stepper's own report", cause=cause, time=time, trial=3)


def test_control_and_integrator_errors_name_the_cause_and_the_fix():
    control = control_error(0.25, np.array([0.1, 2e3]), np.array([5.0, 3.0]))
    assert control.cause == "control" and control.time == 0.25
    assert str(control).startswith(
        "the closed loop diverged at t = 0.25 s (|e| max 2e+03, |q'| max 5) while the "
        "integrator met its tolerance: the control ran away; lower the gains"
    )
    failed = integrator_error(Rodas3(rtol=1e-7, atol=1e-9), 0.5, 2.5e-7)
    assert failed.cause == "integrator" and failed.time == 0.5
    assert str(failed).startswith(
        "the integrator cannot meet rtol = 1e-07, atol = 1e-09 at t = 0.5 s even with steps "
        "of 2.5e-07 s: the integrator failed, not the control; loosen the tolerance"
    )
    assert SANE_RANGE.max_error == 1e3 and SANE_RANGE.max_velocity == 1e4


def test_a_disturbance_far_above_the_effort_limit_is_blamed_on_the_input():
    ta = np.zeros((T.size, 2))
    ta[4, 1] = -(INPUT_FACTOR + 1) * EFFORT[1]  # 11 x elbow's limit at t = 4 ms
    ta[2, 0] = 0.5 * INPUT_FACTOR * EFFORT[0]  # 5 x the shoulder's: plausible
    failure = _failure(0.006)
    blamed = input_error(failure, ta, T, EFFORT, NAMES)
    assert blamed.cause == "input" and blamed.time == 0.006 and blamed.trial == 3
    assert blamed.__cause__ is failure
    assert str(blamed).startswith(
        "the disturbance reaches |Ta| = 1.1e+03 N m on joint 'elbow' at t = 0.004 s, 11 times "
        "its effort limit (100 N m), and the trial failed at t = 0.006 s (the integrator "
        "could not meet its tolerance): the input is to blame"
    )
    control = input_error(_failure(0.006, "control"), ta, T, EFFORT, NAMES)
    assert "(the closed loop left the sane range)" in str(control)


@pytest.mark.parametrize(
    ("case", "ratio", "effort", "at"),
    [
        ("at the factor", INPUT_FACTOR, EFFORT, 4),  # not above it
        ("after the failure", 2 * INPUT_FACTOR, EFFORT, 8),  # failed in (4 ms, 5 ms]
        ("unknown limits", 2 * INPUT_FACTOR, np.array([0.0, np.inf]), 4),
    ],
)
def test_otherwise_the_failure_stands(case, ratio, effort, at):
    ta = np.zeros((T.size, 2))
    ta[at, 0] = ratio * EFFORT[0]
    failure = _failure(0.0045)
    assert input_error(failure, ta, T, effort, NAMES) is failure, case
