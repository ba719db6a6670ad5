"""laws/pd.py: the paper's switched law, the fixed-gain baseline, their gains."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.sim import TrialResult


def _result(torque):
    n = torque.shape[0]
    zeros = np.zeros_like(torque)
    return TrialResult(
        t=np.arange(n) * 1e-3,
        q=zeros,
        dq=zeros,
        e=zeros,
        de=zeros,
        torque=torque,
        n_steps_taken=n,
        max_error_ratio=0.0,
    )


def test_switched_gains_scale_the_base_gains():
    law = pd_ilc.SwitchedPDLaw(kp0=[210.0, 100.0], kd0=50.0)
    law.check(6, 2)
    g = law.gains(3, 2)
    assert g.beta == 6.0
    np.testing.assert_array_equal(g.kp, np.diag([1260.0, 600.0]))
    np.testing.assert_array_equal(g.kd, 300.0 * np.eye(2))
    assert not g.kp.flags.writeable


def test_feedforward_is_the_previous_trials_torque():
    law = pd_ilc.SwitchedPDLaw(kp0=1.0, kd0=1.0)
    np.testing.assert_array_equal(law.feedforward(0, None, 5, 2), np.zeros((5, 2)))
    torque = np.arange(10.0).reshape(5, 2)
    ff = law.feedforward(1, _result(torque), 5, 2)
    np.testing.assert_array_equal(ff, torque)
    ff[0, 0] = 99.0  # the law hands out a copy, never the record itself
    assert torque[0, 0] == 0.0


def test_fixed_law_has_beta_one_everywhere():
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    for j in range(6):
        g = law.gains(j, 2)
        assert g.beta == 1.0
        np.testing.assert_array_equal(g.kp, 210.0 * np.eye(2))


def test_sequence_schedules_are_accepted_and_checked():
    law = pd_ilc.SwitchedPDLaw(kp0=1.0, kd0=1.0, schedule=[1.0, 1.5, 3.0])
    law.check(3, 2)
    assert law.gains(2, 2).beta == 3.0
    with pytest.raises(
        ConfigError, match=r"the gain schedule has 3 entries but 4 trials were asked for"
    ):
        law.check(4, 2)


def test_decreasing_schedule_is_refused_with_the_values():
    law = pd_ilc.SwitchedPDLaw(kp0=1.0, kd0=1.0, schedule=[1.0, 4.0, 3.0])
    with pytest.raises(ConfigError, match=r"must increase.*beta\(1\) = 4.0 and beta\(2\) = 3.0"):
        law.check(3, 2)


def test_beta_at_most_one_after_the_first_trial_is_refused():
    law = pd_ilc.SwitchedPDLaw(kp0=1.0, kd0=1.0, schedule=lambda j: 0.5 + 0.5 * j)
    with pytest.raises(
        ConfigError, match=r"beta\(1\) = 1.0 but the paper's law needs beta\(j\) > 1"
    ):
        law.check(3, 2)


def test_non_positive_definite_base_gains_are_refused():
    with pytest.raises(
        ConfigError, match=r"kp0 must be positive definite, but its smallest eigenvalue is -2"
    ):
        pd_ilc.SwitchedPDLaw(kp0=[[1.0, 0.0], [0.0, -2.0]], kd0=1.0).check(2, 2)
    with pytest.raises(
        ConfigError, match=r"kd must be positive definite, but its smallest eigenvalue is 0"
    ):
        pd_ilc.FixedPDLaw(kp=1.0, kd=0.0).check(2, 2)


def test_schedule_of_the_wrong_kind():
    with pytest.raises(
        ConfigError,
        match=r"schedule must be one of \['paper', 'doubling'\], a list of numbers or a "
        r"function of the trial index, got 3",
    ):
        pd_ilc.SwitchedPDLaw(kp0=1.0, kd0=1.0, schedule=3)  # type: ignore[arg-type]
