"""What the commands print: tables that fit the terminal, 0-based trials, an honest ETA."""

from __future__ import annotations

import argparse
import json
import re

import numpy as np
import pytest
from _arms import chain_urdf, smooth_motion

import pd_ilc
from pd_ilc.cli._format import TABLE_WIDTH, Progress, trial_line, trial_table, write_report


@pytest.fixture(scope="module")
def paper_history(paper_robot):
    law = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    return pd_ilc.run_ilc(paper_robot, pd_ilc.paper_trajectory(), law, n_trials=3, duration=0.2)


@pytest.fixture(scope="module")
def chain_history(tmp_path_factory):
    path = chain_urdf(tmp_path_factory.mktemp("chain") / "chain.urdf", 12)
    robot = pd_ilc.load_robot(path)
    law = pd_ilc.FixedPDLaw(kp=200.0, kd=40.0)
    motion = smooth_motion(np.zeros(robot.nv), amplitude=0.05)
    return pd_ilc.run_ilc(robot, motion, law, n_trials=2, duration=0.1)


def test_tables_fit_the_terminal_for_any_number_of_joints(paper_history, chain_history):
    for history in (paper_history, chain_history):
        table = trial_table([history])
        assert max(len(line) for line in table.splitlines()) <= TABLE_WIDTH
        rows = [line for line in table.splitlines() if re.match(r"\s+\d+ \|", line)]
        assert [int(r.split("|")[0]) for r in rows] == list(range(history.n_trials))


def test_a_wide_table_names_the_worst_joint_and_its_value(chain_history):
    table = trial_table([chain_history])
    for record, row in zip(chain_history.trials, table.splitlines()[3:], strict=True):
        err = record.metrics.max_abs_error
        worst = chain_history.joint_names[int(np.argmax(err))]
        cells = [c.strip() for c in row.split("|")]
        assert float(cells[2]) == pytest.approx(err.max(), rel=1e-3)
        assert cells[3] == worst


def test_progress_counts_trials_from_zero(paper_history, capsys):
    record = paper_history.trials[1]
    line = trial_line("switched", 1, 3, record)
    assert line.startswith("[switched] trial 1 of 0-2 (beta 2) max|e| = ")
    assert f"{record.metrics.max_abs_error.max():.3g} rad" in line


def test_time_left_after_resume_counts_only_the_trials_run_now(paper_history, capsys):
    """Resumed at trial 2 of 0-9: after one trial the ETA is 7 of those trials, not 7/3."""
    progress = Progress("case")
    progress.start -= 10.0  # 10 s for the one trial run in this process
    progress(2, 10, paper_history.trials[2])
    left = float(re.search(r"~\s*([\d.]+) s left", capsys.readouterr().err).group(1))
    assert left == pytest.approx(70.0, rel=0.01)


def test_write_report_writes_json_and_figure_where_asked_and_says_where(tmp_path, capsys):
    drawn = []

    def save_figure(path):
        drawn.append(path.name)
        path.write_bytes(b"png")

    args = argparse.Namespace(json=tmp_path / "r.json", plot=tmp_path / "f.png")
    write_report(args, {"a": [1.5, 2]}, save_figure)
    assert json.loads((tmp_path / "r.json").read_text()) == {"a": [1.5, 2]}
    assert (tmp_path / "f.png").read_bytes() == b"png" and drawn == ["f.png"]
    assert capsys.readouterr().out.split("\n")[:2] == [
        f"wrote {tmp_path / 'r.json'}",
        f"wrote {tmp_path / 'f.png'}",
    ]
    write_report(argparse.Namespace(json=None, plot=None), {"b": 1}, save_figure)
    assert drawn == ["f.png"] and capsys.readouterr().out == ""
