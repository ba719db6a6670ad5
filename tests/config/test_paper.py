"""The paper's Section 5 reproduced: per-trial convergence and Table 1.

What the paper prints (Table 1, read as the max |e| and |e'| of trial j = 1 over both
joints): traditional 0.11 rad / 0.26 rad/s, gain switching 0.05 rad / 0.11 rad/s.
What pd-ilc gets (pd-ilc paper, RODAS3 at rtol 1e-6, 1 ms grid): traditional
0.082 / 0.256, gain switching 0.043 / 0.135. The test holds the ordering strictly and
the magnitudes to within a factor of two of the printed values (the paper's Simulink
solver and torque interpolation are not fully specified).
"""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.config.paper import PAPER_TABLE1, paper_case


def test_max_error_decreases_strictly_over_trials_0_to_3(paper_result):
    for hist in (paper_result.switched, paper_result.fixed):
        for metric in ("max_abs_error", "max_abs_velocity_error"):
            values = hist.metric(metric)  # (n_trials, 2)
            assert np.all(np.diff(values[:4], axis=0) < 0), (hist.name, metric, values)


def test_switching_beats_fixed_gains_at_trial_1(paper_result):
    sw, fx = paper_result.switched.trials[1].metrics, paper_result.fixed.trials[1].metrics
    assert np.all(sw.max_abs_error < fx.max_abs_error)
    assert np.all(sw.max_abs_velocity_error < fx.max_abs_velocity_error)


@pytest.mark.parametrize("method", ["fixed", "switched"])
@pytest.mark.parametrize("quantity", ["position_error", "velocity_error"])
def test_table1_magnitudes_match_the_paper(paper_result, method, quantity):
    ours = paper_result.table1(trial=1)[method][quantity]
    printed = PAPER_TABLE1[method][quantity]
    assert printed / 2 < ours < printed * 2, (method, quantity, ours, printed)


def test_paper_claims_on_later_trials(paper_result):
    """ "Perfect" position tracking from the second learning update on, and velocity error
    decreasing to the last trial; the switched gains end far below the fixed ones."""
    sw = paper_result.switched
    assert sw.trials[2].metrics.max_abs_error.max() < 0.01
    assert np.all(np.diff(sw.metric("max_abs_velocity_error"), axis=0) < 0)
    assert np.all(
        sw.trials[-1].metrics.max_abs_error
        < paper_result.fixed.trials[-1].metrics.max_abs_error / 10
    )


def test_gains_follow_the_papers_schedule(paper_result):
    assert [tr.beta for tr in paper_result.switched.trials] == [1.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    assert [tr.kp[0, 0] for tr in paper_result.switched.trials] == [
        210.0,
        420.0,
        840.0,
        1260.0,
        1680.0,
        2100.0,
    ]
    assert all(tr.beta == 1.0 for tr in paper_result.fixed.trials)


def test_summary_has_the_documented_shape(paper_result):
    summary = paper_result.summary()
    assert set(summary) == {"cases"}
    assert set(summary["cases"]) == {"switched", "fixed"}
    trials = summary["cases"]["switched"]["trials"]
    assert [t["trial"] for t in trials] == list(range(6))
    assert set(trials[0]) == {
        "trial",
        "beta",
        "max_abs_error",
        "max_abs_velocity_error",
        "rms_error",
    }
    assert all(len(t["max_abs_error"]) == 2 for t in trials)


def test_textbook_variant_uses_r2_quarter_and_g_9_8():
    case = paper_case("textbook")
    g = case.robot.model.gravity.linear
    np.testing.assert_allclose(g, [0.0, 0.0, -9.8])
    # m2 r2 l1 = 5 * 0.25 * 1: the off-diagonal of D at q2 = pi/2 is i2 = 0.3 + 5 * 0.25^2
    assert case.robot.mass_matrix(np.array([0.0, np.pi / 2]))[0, 1] == pytest.approx(
        0.3 + 5 * 0.0625
    )
