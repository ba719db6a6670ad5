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


UR5_CONTROLLER = """
name = "ur5-sampled"
[robot]
source = "ur5"
[trajectory]
type = "sum_of_sines"
amplitudes = [[0.4], [0.4], [0.4], [0.4], [0.4], [0.4]]
frequencies = [[1.2566], [1.2566], [1.2566], [1.2566], [1.2566], [1.2566]]
phases = [[0.0], [0.6283], [1.2566], [1.8850], [2.5133], [3.1416]]
offsets = [0.0, -1.2, 1.5, -1.5, -1.57, 0.0]
[run]
trials = 3
duration = 5.0
dt = 0.001
[controller]
frequency = {frequency}
delay = {delay}
"""


def test_check_reports_the_stable_beta_range_of_the_sampled_loop(tmp_path, capsys):
    path = tmp_path / "ur5.toml"
    path.write_text(UR5_CONTROLLER.format(frequency=1000.0, delay=0), encoding="utf-8")
    out_json = tmp_path / "c.json"
    assert main(["check", str(path), "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "sampled loop (1000 Hz, hold zoh, delay 0): stable for beta in [1, 3.9" in text
    assert "a frozen-time check" in text
    summary = json.loads(out_json.read_text(encoding="utf-8"))["sampled_loop"]
    assert 3.9 < summary["stable_beta"] < 4.0


def test_check_says_when_no_beta_is_stable(tmp_path, capsys):
    from pd_ilc.config.experiment import load_experiment
    from pd_ilc.ilc.gains import default_gains

    # The inertia-based gains, given as the user's: at 500 Hz with a delay they fail.
    plain = tmp_path / "plain.toml"
    plain.write_text(UR5_CONTROLLER.split("[controller]")[0], encoding="utf-8")
    experiment = load_experiment(plain)
    gains = default_gains(experiment.robot, experiment.trajectory, 5.0)
    case = (
        f"[[case]]\nkp0 = {gains.kp0.diagonal().tolist()}\nkd0 = {gains.kd0.diagonal().tolist()}\n"
    )
    path = tmp_path / "ur5.toml"
    path.write_text(UR5_CONTROLLER.format(frequency=500.0, delay=1) + case, encoding="utf-8")
    assert main(["check", str(path)]) == 0
    text = capsys.readouterr().out
    assert "sampled loop (500 Hz, hold zoh, delay 1): NOT stable at beta = 1" in text
    assert "lower Kp0 and Kd0 by a factor of 1.0" in text


def test_check_of_the_default_gains_lowered_for_the_controller(tmp_path, capsys):
    from pd_ilc.analysis.sampled_gains import LoweredGainsWarning

    path = tmp_path / "ur5.toml"
    path.write_text(UR5_CONTROLLER.format(frequency=500.0, delay=1), encoding="utf-8")
    with pytest.warns(LoweredGainsWarning, match=r"then times 0\.49"):
        assert main(["check", str(path)]) == 0
    text = capsys.readouterr().out
    assert "sampled loop (500 Hz, hold zoh, delay 1): stable for beta in [1, 2" in text
