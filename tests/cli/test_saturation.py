"""A torque limit that holds a joint most of the trial: valid, but said in the output and
the summary (History.saturation, ``saturated_fraction``, a warning of `pd-ilc run`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from _toml import ROBOT, SATURATING_MOVE, case_table, experiment_text, run_table

import pd_ilc
from pd_ilc.cli.main import main


def _write(tmp_path: Path, limit1: float) -> Path:
    """The saturating move with joint 1's torque limited to ``limit1`` [N m]."""
    limits = run_table(trials=2, duration=0.5, torque_limit=[limit1, 2000.0])
    text = experiment_text(
        "sat", ROBOT, SATURATING_MOVE, limits, case_table("switched"), spaced=True
    )
    path = tmp_path / "sat.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_saturation_counts_the_samples_at_the_limit(paper_robot):
    traj = pd_ilc.paper_trajectory()
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    limit = np.array([20.0, 1e4])
    hist = pd_ilc.run_ilc(paper_robot, traj, law, n_trials=2, duration=0.5, torque_limit=limit)
    counted = np.array(
        [
            [
                np.count_nonzero(
                    np.isclose(np.abs(tr.result.torque[:, i]), limit[i], rtol=1e-9, atol=0.0)
                )
                / tr.result.t.size
                for i in range(2)
            ]
            for tr in hist.trials
        ]
    )
    np.testing.assert_array_equal(hist.saturation, counted)
    assert hist.saturation[0, 0] > 0 and hist.saturation[:, 1].max() == 0.0  # joint 2: free
    summary = hist.summary()["trials"]
    assert [s["saturated_fraction"] for s in summary] == hist.saturation.tolist()
    free = pd_ilc.run_ilc(paper_robot, traj, law, n_trials=1, duration=0.5)
    assert free.saturation is None and "saturated_fraction" not in free.summary()["trials"][0]


def test_run_warns_when_the_limit_holds_most_of_a_trial(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(_write(tmp_path, 5.0)), "--out", str(out), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert (
        "warning: switched: joint joint1 is at its torque limit (5 N m) for 100% of trial 1 "
        "(trials over 50%: 0, 1); the arm cannot follow the trajectory with this limit: "
        "raise torque_limit or slow the trajectory"
    ) in err
    summary = json.loads((out / "summary.json").read_text())
    fractions = [t["saturated_fraction"] for t in summary["cases"]["switched"]["trials"]]
    assert all(f[0] > 0.95 and f[1] == 0.0 for f in fractions)


def test_run_is_silent_when_the_limit_is_not_reached(tmp_path, capsys):
    assert main(["run", str(_write(tmp_path, 2000.0)), "--no-figures"]) == 0
    assert "torque limit" not in capsys.readouterr().err
