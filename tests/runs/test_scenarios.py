"""The scenarios of a comparison: what each sets of a run, and the payload plant."""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.config.paper import resolve_experiment
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import FixedPDLaw
from pd_ilc.model.disturbance import NoDisturbance, SumDisturbance
from pd_ilc.runs.scenarios import (
    PayloadChange,
    ScaledDisturbance,
    Scenario,
    standard_scenarios,
    with_last_link_payload,
)


def test_payload_adds_mass_and_gravity_torque(paper_robot):
    loaded = with_last_link_payload(paper_robot, 2.0)
    assert loaded.model.inertias[2].mass == pytest.approx(7.0)
    assert paper_robot.model.inertias[2].mass == pytest.approx(5.0)  # not modified
    q = np.array([0.3, -0.4])
    # A point mass m at r2 = 0.5 m on link 2 (l1 = 1 m) adds the gravity torques
    # m g (l1 cos q1 + r2 cos(q1 + q2)) and m g r2 cos(q1 + q2).
    m, g = 2.0, 9.81
    extra = [m * g * (np.cos(q[0]) + 0.5 * np.cos(q.sum())), m * g * 0.5 * np.cos(q.sum())]
    np.testing.assert_allclose(loaded.gravity(q) - paper_robot.gravity(q), extra, rtol=1e-12)


def test_a_scenario_sets_what_it_changes_and_keeps_the_rest():
    exp = resolve_experiment("paper")
    law = FixedPDLaw(kp=100.0, kd=50.0)
    by_name = {s.name: s for s in standard_scenarios(exp, seed=3)}
    plain = by_name["repeatable"].run_spec(exp, law)
    assert plain.name == "fixed / repeatable" and plain.label == "repeatable"
    mine, theirs = plain.settings, exp.settings
    assert mine.disturbance is theirs.disturbance and mine.plant is None
    assert (mine.n_trials, mine.duration, mine.dt) == (theirs.n_trials, theirs.duration, theirs.dt)
    assert mine.integrator == theirs.integrator and mine.torque_limit is None
    large = by_name["large-disturbance"].run_spec(exp, law).settings
    assert isinstance(large.disturbance, ScaledDisturbance) and large.disturbance.factor == 5.0
    assert isinstance(
        by_name["random-disturbance"].run_spec(exp, law).settings.disturbance, SumDisturbance
    )
    noisy = by_name["measurement-noise"].run_spec(exp, law).settings
    assert noisy.measurement_noise is not None and noisy.integrator.rtol == 1e-4
    payload = by_name["payload"].run_spec(exp, law).settings
    assert isinstance(payload.plant, PayloadChange) and payload.plant.from_trial == 3
    assert payload.plant(2) is exp.robot and payload.plant(3).name == "paper+payload"
    start = by_name["initial-error"].run_spec(exp, law).settings
    assert start.initial_state is not None
    np.testing.assert_allclose(start.initial_state[0], [0.05, 1.05])
    calm = Scenario("calm", "no disturbance").run_spec(exp.replace(disturbance=None), law).settings
    assert isinstance(calm.disturbance, NoDisturbance)
    assert by_name["repeatable"].run_options(exp)["disturbance"] is exp.settings.disturbance


def test_payload_mass_must_be_positive(paper_robot):
    with pytest.raises(ConfigError, match=r"payload mass must be positive \[kg\], got -1"):
        with_last_link_payload(paper_robot, -1.0)
