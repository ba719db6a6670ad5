"""examples/ros_runner.py: a command replayed on the simulated arm, its bag recorded.

The runner (rosbags only, run through its main()) records what a ros2_control arm would: absolute
stamps, jitter, the arm at rest before and after, the start message. The session gives the
trial the same run's CSV gives (the bag's stamps are the log's times rounded to 1 ns), and
without the start message the fitted start is within its stated uncertainty.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from _toml import (
    CONTINUOUS,
    PAPER_TRAJECTORY,
    ROBOT,
    case_table,
    experiment_text,
    run_table,
    table,
)

from pd_ilc.cli.main import main
from pd_ilc.model.robot import load_robot
from pd_ilc.results import read_trials
from pd_ilc.session import BagOptions, IlcSession
from pd_ilc.session._command_ros import command_bag

ROOT = Path(__file__).resolve().parents[2]
RUNNER = ROOT / "examples" / "ros_runner.py"
ROBOT_SCRIPT = ROOT / "examples" / "external_robot.py"
START = 1_766_000_000_987_654_321  # [ns] the trial's start in the bag's clock
EXPERIMENT = experiment_text(
    "ros-runner",
    ROBOT,
    PAPER_TRAJECTORY,
    # the stand-in arm is continuous (examples/external_robot.py), logged at the grid's rate
    run_table(trials=2, duration=0.3, dt=2e-3, torque_limit=[2000.0, 2000.0]),
    case_table("pd", law="switched"),
    CONTINUOUS,
    table("session", max_torque_rate=1e7),
)


@pytest.fixture(scope="module")
def started(tmp_path_factory):
    root = tmp_path_factory.mktemp("runner")
    (root / "arm.toml").write_text(EXPERIMENT)
    IlcSession.start(root / "arm.toml", root / "session").close()
    return root


def load(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def runner():
    return load(RUNNER)


def run_runner(runner, capsys, command, out, *extra):
    argv = [str(command), "--robot", "paper", "--out", str(out), "--start-time", str(START)]
    assert runner.main([*argv, "--seed", "3", *extra]) == 0
    return capsys.readouterr().out


def test_the_runners_bag_gives_the_trial_of_its_csv(started, runner, tmp_path, capsys):
    folder = started / "session"
    command = folder / "commands" / "trial_0000.npz"
    out = run_runner(runner, capsys, command, tmp_path / "bag0", "--split", "--storage", "sqlite3")
    assert "trial 0: 151 joint states at 500 Hz from 1766000000.987654321 s" in out
    assert main(["learn", str(folder), "--record", str(tmp_path / "bag0"), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "trial start at 1766000000.987654321 s from the runner's start message" in text
    from_bag = read_trials(folder, "pd")[0].result
    # the same run, logged to CSV by the external robot script
    robot = load(ROBOT_SCRIPT)
    with IlcSession.start(started / "arm.toml", tmp_path / "csv") as session:
        cmd = session.command
        t, q, dq, tau = robot.run_command(cmd, load_robot("paper"), rate=500.0, seed=3)
        from_csv = session.record_log(robot.write_log(tmp_path / "log.csv", cmd, t, q, dq, tau))
    # stamps are the log's times to the nearest ns: |q'| x 0.5 ns apart at most
    np.testing.assert_allclose(from_bag.q, from_csv.result.q, rtol=0, atol=5e-9)
    np.testing.assert_allclose(from_bag.torque, from_csv.result.torque, rtol=0, atol=1e-5)


def test_the_fitted_start_of_a_bag_without_start_message_from_a_command_bag(
    started, runner, tmp_path, capsys
):
    folder = started / "session"
    with IlcSession.open(folder) as session:
        command = session.command
        bag = tmp_path / "bag"
        trajectory = command_bag(command, tmp_path / "command")  # the JointTrajectory bag
        run_runner(runner, capsys, trajectory, bag, "--no-start-message")
        options = BagOptions(trial=command.trial, command=command.sha256)
        session.record_log(tmp_path / "bag", bag=options)
        alignment = session.log_source(command.trial)["alignment"]
    assert alignment["method"] == "fit"
    error = abs(alignment["start_ns"] - START) * 1e-9
    assert error <= alignment["uncertainty"] < 1e-4, (error, alignment)
