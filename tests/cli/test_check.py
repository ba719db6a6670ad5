"""`pd-ilc check`: the eq. 10 verdict printed, its JSON and its figure written."""

from __future__ import annotations

import json

import pytest

from pd_ilc.cli.main import main


def test_check_paper_prints_the_verdict_and_writes_json_and_png(tmp_path, capsys):
    out_json, out_png = tmp_path / "c.json", tmp_path / "c.png"
    assert main(["check", "paper", "--json", str(out_json), "--plot", str(out_png)]) == 0
    text = capsys.readouterr().out
    assert "verdict (eq10): NOT satisfied" in text  # the paper's own gains fail eq. 10
    report = json.loads(out_json.read_text(encoding="utf-8"))
    eq10 = report["readings"]["eq10"]
    assert eq10["lr_min"] == pytest.approx(-19.6, abs=0.05)
    assert eq10["min_scale"] == pytest.approx(1.389, abs=1e-3)
    assert report["satisfied"] is False
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
