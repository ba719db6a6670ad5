"""`pd-ilc export-html` / `play` find the history in a result folder, or say what it holds."""

from __future__ import annotations

from pathlib import Path

from _toml import MINIMUM_JERK, ROBOT, case_table, experiment_text, run_table

from pd_ilc.cli.main import main

ONE_CASE = experiment_text(
    "one", ROBOT, MINIMUM_JERK, run_table(trials=2, duration=0.2), case_table("only"), spaced=True
)


def _run_folder(tmp_path: Path) -> Path:
    path = tmp_path / "one.toml"
    path.write_text(ONE_CASE, encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    return out


def test_a_folder_with_one_case_shows_that_case(tmp_path, capsys):
    out = _run_folder(tmp_path)
    capsys.readouterr()
    page = tmp_path / "page.html"
    assert main(["export-html", str(out), str(page)]) == 0
    assert f"wrote {page}" in capsys.readouterr().out and page.stat().st_size > 0


def test_a_missing_case_lists_the_folders_cases(tmp_path, capsys):
    out = _run_folder(tmp_path)
    capsys.readouterr()
    page = tmp_path / "page.html"
    assert main(["export-html", str(out), str(page), "--case", "switched"]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"pd-ilc export-html: error: {out} has no case 'switched'; its cases: only; "
        "choose one with --case\n"
    )
    assert not page.exists()


def test_a_folder_that_does_not_exist_is_named(tmp_path, capsys):
    missing = tmp_path / "nothing"
    assert main(["export-html", str(missing), str(tmp_path / "p.html")]) == 2
    assert capsys.readouterr().err == (
        f"pd-ilc export-html: error: {missing} is not a folder; give a result folder written "
        "by `pd-ilc paper --out` or `pd-ilc run --out`\n"
    )
