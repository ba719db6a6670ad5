"""pd-ilc identify: a result folder's trials in, a table and --json out; errors are one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _plants import (
    PAYLOAD_MASS,
    VISCOUS,
    logged,
    sampled_trial,
    true_friction,
    ur5_case,
    ur5_plant,
)

from pd_ilc.cli.main import main
from pd_ilc.ilc.history import TrialRecord
from pd_ilc.ilc.identified import Identification
from pd_ilc.results.writer import ResultWriter

CONTROLLER = {"frequency": 1000.0, "hold": "zoh", "delay": 0}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A run folder holding one trial of the UR5 example on the payload-and-friction plant.

    The case is incomplete (no history), so the folder does not name its robot.
    """
    robot, trajectory, t, gains = ur5_case(2.0)
    trial = sampled_trial(
        robot, ur5_plant(robot), true_friction(6), trajectory, t, gains.kp0, gains.kd0
    )
    record = TrialRecord(
        index=0,
        result=logged(trial, 0),
        kp=gains.kp0,
        kd=gains.kd0,
        beta=1.0,
        feedforward=np.zeros_like(trial.torque),
    )
    root = tmp_path_factory.mktemp("identify") / "run"
    store = ResultWriter.create(
        root, fingerprint={"name": "ur5", "controller": CONTROLLER}, cases={"ur5": 2}
    )
    store.write_trial("ur5", record)
    store.release()
    return root


def test_table_and_json(folder, tmp_path, capsys):
    out = tmp_path / "identified.json"
    args = ["identify", str(folder), "--robot", "ur5", "--payload", "tool0", "--friction"]
    assert main([*args, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "torque hold zoh" in text  # from the folder's sampled controller
    assert "payload at tool0: 2" in text
    row = next(line for line in text.splitlines() if line.startswith("payload.m "))
    assert abs(float(row.split()[1]) - PAYLOAD_MASS) < 0.02 * PAYLOAD_MASS
    assert "shoulder_pan_joint.viscous" in text and "N m s/rad" in text
    assert "fit per trial" in text
    ident = Identification.load(out)
    np.testing.assert_allclose(ident.friction.friction.viscous, VISCOUS, rtol=0.05)
    assert json.loads(out.read_text())["format"] == "pd-ilc-identification"


def test_unknown_frame_is_one_line_and_writes_nothing(folder, tmp_path, capsys):
    out = tmp_path / "identified.json"
    code = main(
        ["identify", str(folder), "--robot", "ur5", "--payload", "tool9", "--json", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("pd-ilc identify: error: robot ur5 has no frame 'tool9'")
    assert not out.exists()


def test_rank_deficient_set_is_refused(folder, capsys):
    code = main(["identify", str(folder), "--robot", "ur5", "--link", "shoulder_link"])
    err = capsys.readouterr().err
    assert code == 2
    assert "cannot identify" in err and "shoulder_link.Ixx" in err


def test_folder_without_its_robot_asks_for_one(folder, capsys):
    assert main(["identify", str(folder), "--friction"]) == 2
    assert "does not say which robot" in capsys.readouterr().err


def test_nothing_to_identify(folder, capsys):
    assert main(["identify", str(folder), "--robot", "ur5"]) == 2
    assert "nothing to identify" in capsys.readouterr().err


def test_unknown_trial(folder, capsys):
    assert main(["identify", str(folder), "--robot", "ur5", "--friction", "--trial", "3"]) == 2
    assert "not trial 3" in capsys.readouterr().err


def test_not_a_result_folder(tmp_path, capsys):
    assert main(["identify", str(tmp_path), "--friction"]) == 2
    assert "not a pd-ilc result folder" in capsys.readouterr().err


def test_run_folder_names_its_robot_and_hold(tmp_path, capsys):
    """`pd-ilc run` with a payload plant and a sampled controller, then identify it as is."""
    experiment = tmp_path / "ur5.toml"
    text = Path("examples/ur5.toml").read_text(encoding="utf-8")
    text = text.replace("trials = 6\nduration = 5.0", "trials = 1\nduration = 1.0")
    text = text.replace(
        "[[case]]",
        '[plant]\npayload = { frame = "tool0", mass = 2.0 }\n\n'
        '[controller]\nfrequency = 1000.0\nhold = "zoh"\n\n[[case]]',
    )
    experiment.write_text(text, encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(experiment), "--out", str(out), "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["identify", str(out), "--payload", "tool0"]) == 0
    printed = capsys.readouterr().out
    assert "identification of ur5" in printed and "torque hold zoh" in printed
    row = next(line for line in printed.splitlines() if line.startswith("payload.m "))
    assert abs(float(row.split()[1]) - 2.0) < 0.02 * 2.0


def test_a_session_folder_is_identified_from_its_recorded_logs(tmp_path, capsys):
    """pd-ilc learn's folder: the logs of a plain sampled arm carrying the tool."""
    from _sampled_arm import run_sampled_arm

    from pd_ilc.session import IlcSession

    root = Path(__file__).resolve().parents[2]
    text = (root / "examples" / "ur5.toml").read_text(encoding="utf-8")
    text = text.replace("trials = 6", "trials = 2").replace("duration = 5.0", "duration = 1.0")
    path = tmp_path / "ur5.toml"
    path.write_text(text + "\n[controller]\nfrequency = 1000.0\ndelay = 1\n", encoding="utf-8")
    with IlcSession.start(path, tmp_path / "session") as session:
        plant = ur5_plant(session.experiment.robot)
        session.record(*run_sampled_arm(session.command, plant))
        folder = session.folder
    out = tmp_path / "identified.json"
    # The session's fingerprint names its experiment, hence the robot: no --robot needed.
    assert main(["identify", str(folder), "--payload", "tool0", "--json", str(out)]) == 0
    said = capsys.readouterr().out
    assert "torque hold zoh" in said  # the session's [controller]
    ident = Identification.load(out)
    assert ident.payload is not None
    # Read as held over each tick, the noise-free log gives the tool to 7e-8 relative;
    # read as continuous (what a session's log was taken as) it was 2.8e-4 off.
    assert abs(ident.payload.mass - PAYLOAD_MASS) < 1e-5 * PAYLOAD_MASS, ident.payload.mass
    assert [fit.trial for fit in ident.trials] == [0]
