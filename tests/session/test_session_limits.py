"""IlcSession within the arm's limits: projected commands, and a rate bound no command meets.

The case: examples/ur5.toml on 2 s at 1 kHz (one tick of delay), shoulder_lift's torque
limit 52 N m (the motion needs 41.2 N m on the URDF, 53.4 N m with the 2 kg tool the plant
carries and the URDF lacks), the rate bound 30 000 N m/s, and ``[session] clip = true``.
The robot is tests/_sampled_arm.py (the plain sampled loop, not pd-ilc's plant).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _sampled_arm import run_sampled_arm

from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import NormOptimalLaw
from pd_ilc.ilc.loop import run_ilc
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.model.robot import load_robot
from pd_ilc.model.trajectory import paper_trajectory
from pd_ilc.session import IlcSession

ROOT = Path(__file__).resolve().parents[2]
LIMIT = np.array([150.0, 52.0, 150.0, 28.0, 28.0, 28.0])  # [N m]
RATE = 30000.0  # [N m/s]


def ur5_text(law: str, *extra: str, trials: int = 6, rate: float = RATE) -> str:
    """examples/ur5.toml on 2 s with ``law``, shoulder_lift's limit 52 N m, the rate bound."""
    text = (ROOT / "examples" / "ur5.toml").read_text(encoding="utf-8")
    text = text.replace("trials = 6", f"trials = {trials}")
    text = text.replace("duration = 5.0", "duration = 2.0")
    text = text.replace('torque_limit = "urdf"', f"torque_limit = {LIMIT.tolist()}")
    text = text.replace('law = "switched"', f'law = "{law}"')
    if law != "switched":
        text = text.replace('schedule = "paper"\n', "")
    text += "".join(f"{line}\n" for line in extra)
    text += "\n[controller]\nfrequency = 1000.0\ndelay = 1\n"
    return text + f"\n[session]\nmax_torque_rate = {rate!r}\nclip = true\n"


def command_columns(csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """The grid and the feedforward columns of a command CSV, read as a robot reads them."""
    lines = [line for line in csv.read_text().splitlines() if not line.startswith("#")]
    header = [c.strip() for c in lines[0].split(",")]
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    columns = [i for i, name in enumerate(header) if name.startswith("tff_")]
    return table[:, 0], table[:, columns]


def run_session(tmp_path: Path, text: str, n_trials: int):
    """Every trial on the plain arm with the tool; per trial (error, command CSV, record)."""
    (tmp_path / "ur5.toml").write_text(text, encoding="utf-8")
    trials = []
    with IlcSession.start(tmp_path / "ur5.toml", tmp_path / "session") as session:
        plant = with_payload(session.experiment.robot, 2.0, "tool0")
        for _ in range(n_trials):
            command = session.command
            csv = tmp_path / f"trial_{command.trial}.csv"
            csv.write_bytes(session.command_file("csv").read_bytes())
            t, q, dq, tau = run_sampled_arm(command, plant)
            record = session.record(t, q, dq, tau)
            trials.append((float(record.metrics.max_abs_error.max()), csv, command, record))
        assert session.complete  # never dead-ends: every trial got a command
        summary = session.history.summary()["trials"]
    return trials, summary


def check_commands_meet_both_bounds(trials) -> None:
    """Each written command within the limit and the rate, its step from zero included."""
    for _, csv, _, _ in trials:
        t, u = command_columns(csv)
        assert np.all(np.abs(u).max(axis=0) <= LIMIT), csv.name
        steps = np.diff(np.vstack([np.zeros(6), u]), axis=0)  # zero before the trial
        dt = np.diff(t)
        rates = np.abs(steps) / np.concatenate([dt[:1], dt])[:, None]
        assert rates.max() <= RATE * (1 + 1e-9), (csv.name, rates.max(axis=0))


def test_the_switched_law_goes_on_with_projected_commands_and_reports_the_stall(tmp_path):
    trials, summary = run_session(tmp_path, ur5_text("switched", 'beta_max = "stable"'), 6)
    check_commands_meet_both_bounds(trials)
    errors = np.array([e for e, *_ in trials])
    # Measured max |e| [rad]: 0.1966, 0.1464, 0.1526, 0.1525, 0.1525, 0.1525: shoulder_lift
    # holds on its limit over half the trial, and the error stalls there.
    assert errors[-1] < 0.8 * errors[0]
    assert max(errors[3:]) - min(errors[3:]) < 1e-3 * errors[-1]
    # Trial 3's command (the replayed torque) changes at 30 801 N m/s at one step: the
    # session projects it (by 0.35 N m) and says so, in the command and in the trial.
    projected = [command.trial for _, _, command, _ in trials if command.clipped]
    assert projected == [3, 4, 5]
    for _, _, command, record in trials:
        report = record.update["command"]
        assert report == command.projection
        assert report["projected"] == bool(command.clipped)
        if command.clipped:
            assert command.clipped.startswith("shoulder_lift_joint projected by up to ")
            assert report["moved"][1] > 0.0 and report["at_rate"][1] >= 1
            assert report["moved"][0] == report["moved"][2] == 0.0
    assert trials[3][3].update["command"]["moved"][1] == pytest.approx(0.3455, abs=1e-3)
    # The reports: shoulder_lift's command on its limit about half the trial, the stall,
    # and why exact tracking does not fit the limits (the step from zero at t = 0).
    for entry in summary[1:]:
        assert 0.45 < entry["command_at_limit_fraction"][1] < 0.55
        assert entry["command_at_limit_fraction"][0] == 0.0
    assert [entry.get("stalled_at_limit") for entry in summary] == [
        None, False, False, True, True, True
    ]  # fmt: skip
    update = summary[5]["update"]
    assert update["tracking_feasible"] is False
    assert update["tracking"].startswith(
        "shoulder_lift_joint needs -35.9625 N m at t = 0 s, from 0 N m before it: 35962.5 N m/s"
    )
    # The reports are in the folder: the trial files keep them, and the history.
    with IlcSession.open(tmp_path / "session") as again:
        assert again.history.trials[4].update == trials[4][3].update
    stored = json.loads((tmp_path / "session" / "ur5.json").read_text())
    assert stored["summary"]["trials"][5]["update"]["command"]["projected"] is True


@pytest.mark.slow
def test_norm_optimal_ilc_goes_on_with_projected_commands(tmp_path):
    # Two constrained updates on 2000 samples: about 10 s each on a loaded 2-core machine.
    trials, summary = run_session(tmp_path, ur5_text("norm-optimal", trials=3), 3)
    check_commands_meet_both_bounds(trials)
    errors = [e for e, *_ in trials]
    # Measured: 0.1966, 0.2176, 0.1341 rad; each later command projected on shoulder_lift
    # (its start from zero: the law's command starts at the -36 N m the motion needs).
    assert errors[-1] < 0.8 * errors[0]
    for _, _, command, record in trials[1:]:
        assert command.clipped.startswith("shoulder_lift_joint projected by up to ")
        assert record.update["command"]["projected"]
        assert record.update["command"]["at_rate"][1] >= 1
    assert summary[2]["command_at_limit_fraction"][1] > 0.2


# -- a rate bound no command meets ------------------------------------------------------


def folder_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file()) if folder.exists() else []


def test_a_rate_bound_no_command_meets_is_refused_at_the_start(tmp_path):
    # shoulder_lift needs 31.5 N m at least over the motion (36 N m at t = 0): from zero,
    # a feedforward reaches it somewhere only at 15.727 N m/s or more.
    (tmp_path / "ur5.toml").write_text(ur5_text("switched", rate=10.0), encoding="utf-8")
    with pytest.raises(ConfigError) as refused:
        IlcSession.start(tmp_path / "ur5.toml", tmp_path / "session")
    message = str(refused.value)
    assert message == (
        "no command meets the rate bound on joint 'shoulder_lift_joint': the feedforward "
        "starts from zero (nothing is added before the trial), and at 10 N m/s it stays "
        "below the torque the motion needs at every time of the trial (-35.96 N m at t = 0, "
        "where it holds the arm against gravity; 31.47 N m at least), reaching 20.01 N m by "
        "its end: it needs at least 15.73 N m/s, 10 N m/s given (a bound in N m/s); nothing "
        "was written; raise the session's max_torque_rate ([session] max_torque_rate, or "
        "max_torque_rate= of IlcSession.start and record, --max-torque-rate of pd-ilc "
        "learn) to at least 15.73 N m/s"
    )
    assert refused.value.name == "max_torque_rate" and refused.value.value == 10.0
    assert folder_files(tmp_path / "session") == []
    # Just above it the session starts (its commands are projected, not refused).
    (tmp_path / "ur5.toml").write_text(ur5_text("switched", rate=16.0), encoding="utf-8")
    with IlcSession.start(tmp_path / "ur5.toml", tmp_path / "session") as session:
        assert session.command.trial == 0


def test_a_change_to_a_rate_bound_no_command_meets_writes_nothing(tmp_path):
    (tmp_path / "ur5.toml").write_text(ur5_text("switched", trials=3), encoding="utf-8")
    with IlcSession.start(tmp_path / "ur5.toml", tmp_path / "session") as session:
        plant = with_payload(session.experiment.robot, 2.0, "tool0")
        t, q, dq, tau = run_sampled_arm(session.command, plant)
        before = {p: p.read_bytes() for p in folder_files(session.folder)}
        with pytest.raises(ConfigError, match=r"10 N m/s given \(a bound in N m/s\); nothing was"):
            session.record(t, q, dq, tau, max_torque_rate=10.0)
        assert {p: p.read_bytes() for p in folder_files(session.folder)} == before
        assert session.next_trial == 0


def test_a_rate_bound_no_command_meets_on_the_paper_arm(tmp_path):
    # The paper's motion on 0.2 s: joint 1 needs 5.9 N m at least; 29.05 N m/s reach it.
    text = (
        '[robot]\nsource = "paper"\n[trajectory]\ntype = "paper"\n'
        "[run]\ntrials = 2\nduration = 0.2\ndt = 0.002\ntorque_limit = [300.0, 100.0]\n"
        '[controller]\nhold = "continuous"\n[[case]]\nname = "switched"\nlaw = "switched"\n'
        "[session]\nmax_torque_rate = [20.0, 1000.0]\n"
    )
    (tmp_path / "paper.toml").write_text(text, encoding="utf-8")
    with pytest.raises(
        ConfigError,
        match=r"on joint 'joint1': .* it needs at least 29\.06 N m/s, 20 N m/s given",
    ):
        IlcSession.start(tmp_path / "paper.toml", tmp_path / "session")
    assert folder_files(tmp_path / "session") == []


def test_the_in_process_run_refuses_the_same_bound():
    robot, traj = load_robot("paper"), paper_trajectory()
    law = NormOptimalLaw(robot, traj, 200.0, 20.0, torque_limit=300.0, max_torque_rate=20.0)
    with pytest.raises(
        ConfigError,
        match=r"on joint 'joint1': .* 29\.06 N m/s, 20 N m/s given \(a bound in N m/s\); raise "
        r"max_torque_rate of case 'norm-optimal' to at least 29\.06 N m/s",
    ):
        run_ilc(robot, traj, law, n_trials=2, duration=0.2, dt=0.002)
    # Above the least rate the run goes on (the law keeps the bound in its updates).
    law = NormOptimalLaw(robot, traj, 200.0, 20.0, torque_limit=300.0, max_torque_rate=1e4)
    history = run_ilc(robot, traj, law, n_trials=2, duration=0.2, dt=0.002)
    steps = np.abs(np.diff(history.trials[1].feedforward, axis=0))
    assert steps.max() <= 1e4 * 0.002 * (1 + 1e-9)
