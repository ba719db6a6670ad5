"""Progress of long commands: a bar (rich) when asked or on a terminal, else lines, or none."""

from __future__ import annotations

import re

import pytest
from _toml import PAPER_TRAJECTORY, ROBOT, case_table, experiment_text, run_table

from pd_ilc.cli import _progress
from pd_ilc.cli.main import main

SMALL = experiment_text(
    "small",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=3, duration=0.3),
    case_table("switched"),
    case_table("fixed", law="fixed"),
)


@pytest.fixture
def experiment(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL, encoding="utf-8")
    return path


def _plain(text: str) -> str:
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text)


def test_lines_by_default_off_a_terminal(experiment, capsys, monkeypatch):
    monkeypatch.delenv("PD_ILC_PROGRESS", raising=False)
    assert _progress.mode() == "lines"  # pytest's stderr is not a terminal
    assert main(["run", str(experiment), "--no-figures"]) == 0
    err = capsys.readouterr().err
    for case in ("switched", "fixed"):
        for j in range(3):
            assert re.search(rf"\[{case}\] trial {j} of 0-2 \(beta \S+\) max\|e\| = ", err)


def test_a_bar_per_run_when_asked(experiment, capsys, monkeypatch):
    monkeypatch.setenv("PD_ILC_PROGRESS", "bar")
    assert main(["run", str(experiment), "--no-figures"]) == 0
    err = _plain(capsys.readouterr().err)
    assert "[switched] trial" not in err  # no lines under a bar
    for case in ("switched", "fixed"):
        assert re.search(rf"{case}\s.*3/3 trial 2: max\|e\| \S+ rad \(joint \d\)", err), err


def test_none_is_silent_and_a_bad_mode_is_auto(experiment, capsys, monkeypatch):
    monkeypatch.setenv("PD_ILC_PROGRESS", "none")
    assert main(["run", str(experiment), "--no-figures"]) == 0
    assert "trial" not in capsys.readouterr().err
    monkeypatch.setenv("PD_ILC_PROGRESS", "sparkles")
    assert _progress.mode() == "lines"


def test_a_sweep_bar_counts_points(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PD_ILC_PROGRESS", "bar")
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.2\n[parameters]\n'
        "gain_scale = [1.0, 2.0, -1.0]\n",
        encoding="utf-8",
    )
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "o"), "--no-figures"]) == 0
    err = _plain(capsys.readouterr().err)
    assert re.search(r"sweep \S+\s.*3/3 1 failed", err), err
