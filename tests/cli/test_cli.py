"""The command line, run as a user would."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from pd_ilc.cli.main import main


def test_paper_writes_table_figures_histories_and_summary(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--trials", "2", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "Table 1 (trial j = 1, max over joints):" in captured.out
    assert "traditional (fixed)" in captured.out and "ILC, gain switching" in captured.out
    assert "[switched] trial 1 of 0-1" in captured.err  # progress goes to stderr, 0-based
    summary = json.loads((out / "summary.json").read_text())
    assert [t["trial"] for t in summary["cases"]["fixed"]["trials"]] == [0, 1]
    for name in (
        "fig2_final_tracking",
        "fig3_position_tracking",
        "fig4_velocity_tracking",
        "fig5_position_error",
        "fig6_velocity_error",
        "fig7_fixed_vs_switched",
    ):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 10_000
    for case in ("switched", "fixed"):
        assert (out / f"{case}.npz").is_file() and (out / f"{case}.json").is_file()


def test_bad_arguments_are_named(capsys):
    with pytest.raises(SystemExit) as info:
        main(["paper", "--trials", "0"])
    assert info.value.code == 2
    assert "expected a positive integer, got 0" in capsys.readouterr().err


def test_console_script_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "pd_ilc.cli", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert proc.stdout.startswith("pd-ilc ")


def test_no_figures_writes_the_data_and_no_png(tmp_path, capsys):
    from pd_ilc.results import load_results

    out = tmp_path / "paper"
    assert main(["paper", "--trials", "2", "--out", str(out), "--no-figures"]) == 0
    assert "0 figures" in capsys.readouterr().out
    assert not list(out.glob("*.png"))
    histories = load_results(out)  # the manifest's checksums verify
    assert sorted(histories) == ["fixed", "switched"]
    assert histories["switched"].n_trials == 2


@pytest.mark.parametrize("figures", [True, False])
def test_paper_out_relative_to_the_working_folder(tmp_path, monkeypatch, capsys, figures):
    """README command 1 gives a relative --out (results/paper)."""
    from pd_ilc.results import load_results

    monkeypatch.chdir(tmp_path)
    argv = ["paper", "--trials", "2", "--out", "results/paper"]
    assert main(argv + ([] if figures else ["--no-figures"])) == 0
    out = tmp_path / "results" / "paper"
    assert len(list(out.glob("fig*.png"))) == (6 if figures else 0)
    assert sorted(load_results(out)) == ["fixed", "switched"]
    assert not list(out.glob(".files.*"))  # no staging folder left behind


def test_a_reader_that_goes_away_is_no_traceback():
    """`pd-ilc paper | head -1`: the pipe closes under the command; it ends quietly, 0."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "pd_ilc.cli", "paper", "--no-figures"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    proc.stdout.close()  # the reader is gone before the first line
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert proc.returncode == 0


@pytest.mark.parametrize(
    ("error", "message"),
    [
        (OSError(5, "Input/output error", "/dev/sdz"), r"Input/output error \(/dev/sdz\)"),
        (MemoryError(), r"out of memory; use fewer trials, a coarser dt or a shorter duration"),
    ],
    ids=["os-error", "memory-error"],
)
def test_an_environment_fault_is_one_error_line(monkeypatch, capsys, error, message):
    """A fault of the machine (not pd-ilc's own kind) is still no traceback: exit 2."""
    from pd_ilc.cli import run as run_command

    def fail(args):
        raise error

    monkeypatch.setattr(run_command, "run", fail)  # main() builds its parser on each call
    assert main(["run", "exp.toml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pd-ilc run: error: ") and err.count("\n") == 1, err
    assert re.search(message, err), err
