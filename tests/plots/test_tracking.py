"""The tracking and convergence figures: handles returned, drawn where asked, log axes."""

from __future__ import annotations

import dataclasses

import matplotlib.pyplot as plt
import numpy as np

import pd_ilc
from pd_ilc.plots.tracking import plot_convergence


def _history(paper_robot) -> pd_ilc.History:
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    return pd_ilc.run_ilc(paper_robot, pd_ilc.paper_trajectory(), law, n_trials=3, duration=0.2)


def test_convergence_is_drawn_per_run_and_joint_on_a_log_axis(paper_robot):
    history = _history(paper_robot)
    _, ax = plt.subplots()
    lines = plot_convergence([history, history], ax=ax)
    assert len(lines) == 2 * history.nv and {line.axes for line in lines} == {ax}
    np.testing.assert_array_equal(lines[0].get_ydata(), history.metric("max_abs_error")[:, 0])
    assert ax.get_yscale() == "log"
    plt.close("all")


def test_an_error_that_is_zero_in_every_trial_is_drawn_linear_without_warning(paper_robot):
    """A perfectly tracked series (e.g. a recorded velocity equal to qd') has no log axis:
    under pytest's warnings-as-errors, a log axis of zeros would raise."""
    history = _history(paper_robot)
    zero = [
        dataclasses.replace(
            tr, result=dataclasses.replace(tr.result, de=np.zeros_like(tr.result.de))
        )
        for tr in history.trials
    ]
    flat = dataclasses.replace(history, trials=tuple(zero))
    _, ax = plt.subplots()
    plot_convergence(flat, metric="max_abs_velocity_error", ax=ax)
    assert ax.get_yscale() == "linear"
    plt.close("all")
