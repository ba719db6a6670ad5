"""``pd-ilc certify``: the certificate of an experiment file's cases."""

from __future__ import annotations

import json

from _toml import PAPER_TRAJECTORY, ROBOT, case_table, experiment_text, run_table, table

from pd_ilc.cli.main import main

EXPERIMENT = experiment_text(
    "cert",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=3, duration=0.3),
    table("disturbance", paper={"amplitude": 1.0}),
    case_table("switched", law="switched"),
    case_table("qf", law="pd-feedback"),
)


def test_certify_prints_json_and_plot(tmp_path, capsys) -> None:
    path = tmp_path / "cert.toml"
    path.write_text(EXPERIMENT, encoding="utf-8")
    out_json, out_png = tmp_path / "c.json", tmp_path / "c.png"
    code = main(
        ["certify", str(path), "--observe", "--json", str(out_json), "--plot", str(out_png)]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "case 'switched' (law switched):" in text
    assert "case 'qf': not certified" in text and "does not update its feedforward" in text
    report = json.loads(out_json.read_text(encoding="utf-8"))
    pairs = report["switched"]["pairs"]
    assert [p["trial"] for p in pairs] == [0, 1]
    assert abs(pairs[1]["predicted"] / pairs[1]["observed"] - 1) < 0.2
    assert report["qf"]["certified"] is False
    assert out_png.stat().st_size > 0


def test_certify_unknown_case_is_an_error(tmp_path, capsys) -> None:
    path = tmp_path / "cert.toml"
    path.write_text(EXPERIMENT, encoding="utf-8")
    assert main(["certify", str(path), "--case", "nope"]) == 2
    assert "has no case 'nope'" in capsys.readouterr().err
