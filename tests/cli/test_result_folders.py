"""Every command's --out folder comes from the one writer; Table 1 is printed by one function."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest
from _toml import PAPER_TRAJECTORY, ROBOT, case_table, experiment_text, run_table

import pd_ilc.cli._format as fmt
from pd_ilc._files import sha256_file
from pd_ilc.cli import compare as compare_cmd
from pd_ilc.cli import paper as paper_cmd
from pd_ilc.cli.main import main
from pd_ilc.ilc.history import History
from pd_ilc.results import MANIFEST, ResultFolder, load_results, read_table

EXPERIMENT = experiment_text(
    "tiny-run",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=2, duration=0.3, dt=0.001),
    case_table("switched", law="switched"),
)

SWEEP = """\
name = "tiny"
base = "paper"
[run]
trials = 2
duration = 0.3
[parameters]
gain_scale = [1.0, 2.0]
schedule = ["fixed", "paper"]
"""


def written_by_the_writer(out: Path, kind: str) -> dict:
    """The folder's manifest, of ``kind``, complete; every listed file verifies."""
    folder = ResultFolder.open(out)  # sizes and SHA-256 of every listed file
    assert folder.kind == kind and folder.complete
    manifest = json.loads((out / MANIFEST).read_text())
    for rel, entry in manifest["files"].items():
        assert sha256_file(out / rel) == entry["sha256"], rel
    hidden = [p for p in out.rglob(".*")]
    assert hidden == [], hidden  # no temporary left behind
    return manifest["files"]


def table1_of(histories: dict[str, History]) -> dict[str, dict[str, float]]:
    out = {}
    for key in ("fixed", "switched"):
        m = histories[key].trials[1].metrics
        out[key] = {
            "position_error": float(np.max(m.max_abs_error)),
            "velocity_error": float(np.max(m.max_abs_velocity_error)),
        }
    return out


def test_paper_folder(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--trials", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    files = written_by_the_writer(out, "paper")
    assert {"switched.npz", "switched.json", "fixed.npz", "fixed.json", "summary.json"} <= set(
        files
    )
    assert sum(name.endswith(".png") for name in files) == 6
    histories = load_results(out)  # a paper folder reads like a run folder
    assert History.load(out / "switched").n_trials == 2  # and as pd-ilc play reads it
    assert fmt.table1_text(table1_of(histories)) + "\n" in printed
    # run again into the same folder: the previous paper result is replaced
    assert main(["paper", "--trials", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    assert written_by_the_writer(out, "paper") == files


def test_compare_folder(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", "paper", "--laws", "fixed,switched", "--scenarios", "repeatable"]
    assert main([*argv, "--trials", "2", "--duration", "0.5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    files = written_by_the_writer(out, "compare")
    expected = {"comparison.csv", "comparison_summary.csv", "comparison.md", "comparison.json"}
    assert expected <= set(files) and any(name.endswith(".png") for name in files)
    summary = json.loads((out / "comparison.json").read_text())
    table = {
        r["law"]: {
            "position_error": r["position_error"][1],
            "velocity_error": r["velocity_error"][1],
        }
        for r in summary["runs"]
        if r["scenario"] == "repeatable"
    }
    assert fmt.table1_text(table, compact=True) + "\n" in printed
    # a comparison does not overwrite another kind of result
    paper_like = tmp_path / "other"
    assert (
        main(["run", str(_write(tmp_path, EXPERIMENT, "e.toml")), "--out", str(paper_like)]) == 0
    )
    assert main([*argv, "--trials", "2", "--duration", "0.5", "--out", str(paper_like)]) == 2
    assert "holds a pd-ilc run result, and a compare replaces only a compare" in (
        capsys.readouterr().err
    )


def test_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(_write(tmp_path, EXPERIMENT, "e.toml")), "--out", str(out)]) == 0
    capsys.readouterr()
    files = written_by_the_writer(out, "run")
    assert {"switched.npz", "switched.json", "summary.json"} <= set(files)
    assert any(name.endswith(".png") for name in files)
    assert list(load_results(out)) == ["switched"]


def test_sweep_folder(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", str(_write(tmp_path, SWEEP, "s.toml")), "--out", str(out)]) == 0
    capsys.readouterr()
    files = written_by_the_writer(out, "sweep")
    assert {"sweep.json", "results.parquet", "results.csv"} <= set(files)
    assert any(name.endswith(".png") for name in files)
    assert len(list((out / "points").glob("*.json"))) == 4 and len(read_table(out)) == 8


# -- Table 1: one definition, the text each command printed ---------------------------------
TABLE = {
    "fixed": {"position_error": 0.08221234, "velocity_error": 0.25641},
    "switched": {"position_error": 0.0412345, "velocity_error": 0.1098765},
}


def test_table1_text_is_what_paper_printed():
    assert fmt.table1_text(TABLE) == (
        "\nTable 1 (trial j = 1, max over joints):\n"
        "method                  position [rad]  velocity [rad/s]   paper prints\n"
        "traditional (fixed)             0.0822            0.2564   0.11 / 0.26\n"
        "ILC, gain switching             0.0412            0.1099   0.05 / 0.11"
    )


def test_table1_text_is_what_compare_printed():
    assert fmt.table1_text(TABLE, compact=True) == (
        "\nTable 1 pair (repeatable scenario, trial j = 1, max over joints):\n"
        "  fixed     0.0822 rad  0.2564 rad/s   (paper prints 0.11 / 0.26)\n"
        "  switched  0.0412 rad  0.1099 rad/s   (paper prints 0.05 / 0.11)"
    )


@pytest.mark.parametrize("command", [paper_cmd, compare_cmd])
def test_both_commands_print_table1_with_the_one_function(command):
    assert command.table1_text is fmt.table1_text


def _write(folder: Path, text: str, name: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path
