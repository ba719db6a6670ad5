"""The comparison / robustness study: Table 1 ordering, scenarios, tables and figures."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _laws import BlowupLaw

import pd_ilc
from pd_ilc.config.paper import PAPER_TABLE1, resolve_experiment
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import LAWS, FixedPDLaw
from pd_ilc.runs.compare import (
    DEFAULT_LAWS,
    SCENARIO_NAMES,
    Comparison,
    Scenario,
    compare,
    named_law,
    standard_scenarios,
)
from pd_ilc.runs.scenarios import with_last_link_payload


@pytest.fixture(scope="module")
def case():
    return resolve_experiment("paper")


@pytest.fixture(scope="module")
def table1_run(case) -> Comparison:
    """The reference case, trials 0 and 1 (all Table 1 needs), full 5 s."""
    scenarios = standard_scenarios(case, ["repeatable"])
    return compare(case, ["fixed", "switched"], scenarios, n_trials=2)


def test_table1_ordering_matches_the_paper(table1_run):
    table = table1_run.table1()
    # Paper: switched below fixed at trial 1 in both position and velocity.
    assert table["switched"]["position_error"] < table["fixed"]["position_error"]
    assert table["switched"]["velocity_error"] < table["fixed"]["velocity_error"]
    for law in ("fixed", "switched"):
        for key in ("position_error", "velocity_error"):
            assert PAPER_TABLE1[law][key] / 2 < table[law][key] < 2 * PAPER_TABLE1[law][key]


def test_a_scenario_batch_equals_its_laws_run_one_by_one(case):
    """compare steps the laws of a scenario as one batch: the same histories as run_ilc."""
    short = case.replace(n_trials=2, duration=0.3)
    scenarios = standard_scenarios(short, ["initial-error", "measurement-noise"])
    res = compare(short, ["fixed", "switched", "p-type"], scenarios)
    for scenario in scenarios:
        options = scenario.run_options(short)
        for name in ("fixed", "switched", "p-type"):
            alone = pd_ilc.run_ilc(
                short.robot,
                short.trajectory,
                named_law(name, short),
                n_trials=2,
                duration=0.3,
                dt=short.settings.dt,
                name=f"{name} / {scenario.name}",
                **options,
            )
            batched = res.outcome(scenario.name, name).history
            assert batched is not None and batched.metadata == alone.metadata
            for a, b in zip(batched.trials, alone.trials, strict=True):
                np.testing.assert_array_equal(a.result.q, b.result.q)
                np.testing.assert_array_equal(a.result.torque, b.result.torque)


def test_table1_equals_a_direct_run(case, table1_run):
    h = pd_ilc.run_ilc(
        case.robot,
        case.trajectory,
        FixedPDLaw(kp=case.base_law().kp0, kd=case.base_law().kd0),
        n_trials=2,
        duration=case.settings.duration,
        dt=case.settings.dt,
        disturbance=case.settings.disturbance,
    )
    m = h.trials[1].metrics
    assert table1_run.table1()["fixed"]["position_error"] == float(m.max_abs_error.max())
    assert table1_run.table1()["fixed"]["velocity_error"] == float(m.max_abs_velocity_error.max())


@pytest.fixture(scope="module")
def study(case) -> Comparison:
    """Every scenario, four laws, three short trials (0.5 s) on the paper's arm."""
    short = case.replace(n_trials=3, duration=0.5)
    return compare(
        short, ["fixed", "pd-feedback", "p-type", "q-filtered"], standard_scenarios(short)
    )


def test_study_has_every_run(study):
    assert study.scenario_names == SCENARIO_NAMES
    assert len(study.outcomes) == len(SCENARIO_NAMES) * 4
    for o in study.outcomes.values():
        assert not o.diverged
        assert o.position_error.shape == (3,)
        assert np.isfinite(o.position_error).all()


def test_feedback_only_sees_what_each_scenario_changes(study):
    """Without learning, a trial differs from the last only if the scenario changes it."""

    def err(s: str) -> np.ndarray:
        return study.outcome(s, "pd-feedback").position_error

    for s in ("repeatable", "initial-error", "large-disturbance"):
        assert err(s)[1] == err(s)[0] and err(s)[2] == err(s)[0]
    for s in ("random-disturbance", "measurement-noise"):
        assert err(s)[1] != err(s)[0] and err(s)[2] != err(s)[1]
    # Payload from trial n_trials // 2 = 1 on: trial 0 nominal, trials 1 and 2 loaded.
    p = err("payload")
    assert p[0] == err("repeatable")[0] and p[1] != p[0] and p[2] == p[1]
    # Starting 0.05 rad off the trajectory shows in the error at t = 0.
    assert err("initial-error")[0] >= 0.05
    # Five times the disturbance gives a larger error under the same feedback.
    assert err("large-disturbance")[0] > err("repeatable")[0]


def test_learning_laws_improve_on_the_repeatable_case(study):
    for law in ("fixed", "p-type", "q-filtered"):
        e = study.outcome("repeatable", law).position_error
        assert e[2] < e[0]


def test_tables(study, tmp_path):
    rows = study.rows()
    assert len(rows) == len(SCENARIO_NAMES) * 4 * 3
    assert set(rows[0]) == {
        "scenario",
        "law",
        "trial",
        "position_error",
        "velocity_error",
        "rms_error",
        "diverged",
    }
    text = study.to_csv(tmp_path / "c.csv")
    assert (tmp_path / "c.csv").read_text() == text
    assert text.splitlines()[0] == (
        "scenario,law,trial,position_error,velocity_error,rms_error,diverged"
    )
    wide = study.to_csv(long=False).splitlines()
    assert wide[0].startswith("scenario,law,position_error_j1,velocity_error_j1,")
    assert len(wide) == 1 + len(SCENARIO_NAMES) * 4
    md = study.to_markdown().splitlines()
    assert md[0].startswith("| scenario | law | max abs e, trial 1 [rad]")
    assert len(md) == 2 + len(SCENARIO_NAMES) * 4
    first = study.outcome("repeatable", "fixed").position_error[1]
    assert f"{first:.4f}" in md[2]
    json.dumps(study.summary())


def test_divergence_is_a_result_not_a_crash(case):
    seen: list[tuple[str, str, int]] = []
    res = compare(
        case,
        [BlowupLaw(), "pd-feedback"],
        [Scenario("repeatable", "test")],
        n_trials=3,
        duration=0.2,
        progress=lambda s, law, j, n, record: seen.append((s, law, j)),
    )
    # The scenario's batch stopped at the divergence and its laws ran again one by one:
    # each trial is reported once.
    assert sorted(seen) == sorted(
        [("repeatable", "blowup", 0)] + [("repeatable", "pd-feedback", j) for j in range(3)]
    )
    o = res.outcome("repeatable", "blowup")
    assert o.diverged and o.diverged_trial == 1 and o.history is None
    assert np.isfinite(o.position_error[0]) and np.isnan(o.position_error[1:]).all()
    assert "trial 1" in o.message
    assert "diverged" in res.to_markdown()
    assert res.summary()["runs"][0]["position_error"][1] is None
    assert not res.outcome("repeatable", "pd-feedback").diverged


def test_every_named_law_builds(case):
    for name in LAWS:
        law = named_law(name, case)
        law.check(6, 2)
        assert law.name == name


def test_the_default_laws_are_those_without_a_model():
    """Every law but the two that cost a lifted model per trial, in the table's order."""
    assert tuple(k for k in LAWS if k not in ("norm-optimal", "gradient")) == DEFAULT_LAWS
    assert len(DEFAULT_LAWS) == 7 and "q-switched" in DEFAULT_LAWS


def test_errors_name_the_problem(case):
    with pytest.raises(ConfigError, match="unknown law 'ilc'; choose from"):
        named_law("ilc", case)
    with pytest.raises(ConfigError, match=r"unknown scenario\(s\) \['storm'\]"):
        standard_scenarios(case, ["storm"])
    with pytest.raises(ConfigError, match="unique law names"):
        compare(case, ["fixed", "fixed"], [Scenario("a", "b")], n_trials=1, duration=0.1)
    with pytest.raises(ConfigError, match="payload mass must be positive"):
        with_last_link_payload(case.robot, 0.0)


def test_figures(study, tmp_path):
    from pd_ilc.plots import plot_comparison, plot_comparison_grid, save_comparison_figures

    lines = plot_comparison(study, "payload", metric="velocity_error")
    assert [ln.get_label() for ln in lines] == list(study.laws)
    np.testing.assert_array_equal(
        lines[0].get_ydata(), study.outcome("payload", study.laws[0]).velocity_error
    )
    grid = plot_comparison_grid(study)
    assert len(grid) == 2 * len(SCENARIO_NAMES) * len(study.laws)
    two = Comparison(
        case=study.case,
        laws=study.laws,
        scenarios=study.scenarios[:2],
        n_trials=study.n_trials,
        outcomes=study.outcomes,
        metadata=study.metadata,
    )
    paths = save_comparison_figures(two, tmp_path)
    assert [p.name for p in paths] == [
        "comparison_grid.png",
        "comparison_repeatable.png",
        "comparison_initial-error.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)
