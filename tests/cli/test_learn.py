"""pd-ilc learn: start, record, status; errors are one line and exit 2."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from _toml import CONTINUOUS, PAPER_TRAJECTORY, ROBOT, experiment_text, run_table

from pd_ilc.cli.main import main
from pd_ilc.results import read_trials
from pd_ilc.session import read_command
from pd_ilc.session.recorded import log_csv

EXPERIMENT = experiment_text(
    "learn-cli",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=2, duration=0.2, dt=0.002, torque_limit=[300.0, 100.0]),
    CONTINUOUS,
)


@pytest.fixture
def started(tmp_path, capsys):
    path = tmp_path / "exp.toml"
    path.write_text(EXPERIMENT)
    out = tmp_path / "session"
    assert main(["learn", str(path), "--out", str(out)]) == 0
    return path, out, capsys.readouterr().out


def good_log(out, path, trial, error=1e-3):
    command = read_command(out / "commands" / f"trial_{trial:04d}.npz")
    t = command.t
    q = command.qd - error
    path.write_text(
        log_csv(
            t,
            q,
            command.dqd,
            np.ones_like(q),
            command.joint_names,
            trial=trial,
            command=command.sha256,
        )
    )
    return path


def test_start_prints_the_command_and_what_to_do(started):
    _, out, text = started
    command = read_command(out / "commands" / "trial_0000.csv")
    assert "case 'learn-cli'" in text and "2 trials of 0.2 s" in text
    assert "|tff| <= 300, 100 N m, |d tff/dt| <= 6e+04, 2e+04 N m/s (refused beyond)" in text
    assert f"# command = {command.sha256}" in text
    assert f"pd-ilc learn {out} --record LOG.csv" in text


def test_record_stores_the_trial_and_writes_the_next_command(started, tmp_path, capsys):
    _, out, _ = started
    log = good_log(out, tmp_path / "log0.csv", 0, error=2e-3)
    assert main(["learn", str(out), "--record", str(log)]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^trial 0: max\|e\| = 0\.002 rad .*from 101 log rows", text, re.M)
    assert "trial_0001.csv" in text
    assert len(read_trials(out, "learn-cli")) == 1
    log = good_log(out, tmp_path / "log1.csv", 1)
    assert main(["learn", str(out), "--record", str(log)]) == 0
    assert f"complete: the history is {out / 'learn-cli'}.npz" in capsys.readouterr().out
    assert main(["learn", str(out)]) == 0
    status = capsys.readouterr().out
    assert "2 of 2 trials recorded" in status and "max|e| per trial [rad]: 0.002, 0.001" in status


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (
            ["{out}", "--record", "{log}"],
            r"is a log of trial 1, but the session waits for trial 0",
        ),
        (["{exp}"], r"starting a session from .* needs --out DIR"),
        (["{exp}", "--out", "{out}"], r"already holds a pd-ilc result .*`pd-ilc learn"),
        (["{exp}", "--out", "{tmp}/new", "--record", "{log}"], r"--record goes with a session"),
        (["{tmp}/nothing"], r"is neither an experiment file nor a session folder"),
        (["{exp}", "--out", "{tmp}/other", "--case", "nope"], r"has no case 'nope'"),
        (
            ["{out}", "--clip"],
            r"--clip change a session's settings from the next command on, and the pending "
            r"command is already written: give them with the log of the pending trial",
        ),
    ],
)
def test_errors_are_one_line_exit_2(started, tmp_path, capsys, words, message):
    exp, out, _ = started
    log = good_log(out, tmp_path / "log.csv", 0)
    log.write_text(log.read_text().replace("# trial = 0", "# trial = 1"))
    argv = [w.format(out=out, log=log, exp=exp, tmp=tmp_path) for w in words]
    before = sorted(p.name for p in out.rglob("*"))
    assert main(["learn", *argv]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(rf"pd-ilc learn: error: .*{message}.*\n", err, re.S)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert sorted(p.name for p in out.rglob("*")) == before


def test_a_complete_session_folder_is_read_like_a_run(started, tmp_path, capsys):
    from pd_ilc.results import load_results

    _, out, _ = started
    for j in range(2):
        log = good_log(out, tmp_path / f"log{j}.csv", j, error=1e-3 * (2 - j))
        assert main(["learn", str(out), "--record", str(log)]) == 0
    printed = capsys.readouterr().out
    history = load_results(out)["learn-cli"]
    np.testing.assert_allclose(history.e[:, :, 0].max(axis=1), [2e-3, 1e-3])
    # The last trial draws the figures `pd-ilc run` draws, listed in the manifest.
    figures = sorted(out.glob("*.png"))
    assert figures and f"{len(figures)} figures:" in printed
    manifest = json.loads((out / "manifest.json").read_text())
    assert all(f.name in manifest["files"] for f in figures)
    assert history.metadata["plant"]["engine"] == "recorded"
    page = tmp_path / "page.html"
    assert main(["export-html", str(out), "--case", "learn-cli", str(page)]) == 0
    assert page.stat().st_size > 10_000 and "learning page" in capsys.readouterr().out


def test_start_says_which_simulation_tables_a_session_ignores(tmp_path, capsys):
    path = tmp_path / "sim.toml"
    path.write_text(
        EXPERIMENT + '[disturbance]\npaper = { amplitude = 1.0 }\n[plant]\nengine = "mujoco"\n'
    )
    assert main(["learn", str(path), "--out", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert (
        "note: [disturbance], [plant] describe simulations; the real arm is the plant of a "
        "session, so they are not used\n"
    ) in out
    plain = tmp_path / "plain.toml"
    plain.write_text(EXPERIMENT)
    assert main(["learn", str(plain), "--out", str(tmp_path / "p")]) == 0
    assert "note:" not in capsys.readouterr().out


def test_no_figures_leaves_the_complete_session_without_pngs(started, tmp_path, capsys):
    _, out, _ = started
    for j in range(2):
        log = good_log(out, tmp_path / f"log{j}.csv", j)
        assert main(["learn", str(out), "--record", str(log), "--no-figures"]) == 0
    assert not list(out.glob("*.png")) and "figures:" not in capsys.readouterr().out


def test_a_session_stopped_by_a_limit_goes_on_with_a_recorded_change(started, tmp_path, capsys):
    """--max-torque-rate or --clip with --record: a change of the session's settings from
    the next command on, stored (checksummed) in the folder and shown by `pd-ilc learn DIR`."""
    from pd_ilc.errors import HistoryFormatError
    from pd_ilc.session import IlcSession

    _, out, _ = started
    log = good_log(out, tmp_path / "log0.csv", 0)
    command = read_command(out / "commands" / "trial_0000.npz")
    # A torque step of 150 N m in one 2 ms step: 75 000 N m/s over the default 60 000.
    tau = np.column_stack([np.where(command.t > 0.1, 150.0, 0.0), np.zeros(command.t.size)])
    text = log_csv(
        command.t,
        command.qd - 1e-3,
        command.dqd,
        tau,
        command.joint_names,
        trial=0,
        command=command.sha256,
    )
    log.write_text(text)
    assert main(["learn", str(out), "--record", str(log)]) == 2
    assert "beyond the bound 60000 N m/s" in capsys.readouterr().err
    argv = ["learn", str(out), "--record", str(log), "--max-torque-rate", "1e5"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "settings changed from trial 1 on: max_torque_rate = 1e+05, 1e+05" in printed
    following = read_command(out / "commands" / "trial_0001.npz")
    np.testing.assert_array_equal(following.max_torque_rate, [1e5, 1e5])
    manifest = json.loads((out / "manifest.json").read_text())
    assert "settings/from_trial_0001.json" in manifest["files"]
    with IlcSession.open(out) as session:  # the change is part of the folder
        np.testing.assert_array_equal(session.settings.max_torque_rate, [1e5, 1e5])
        np.testing.assert_array_equal(session.settings_for(0).max_torque_rate, [6e4, 2e4])
    change = out / "settings" / "from_trial_0001.json"
    change.write_text(change.read_text().replace("100000.0", "1000000.0"))
    with pytest.raises(HistoryFormatError, match=r"from_trial_0001\.json"):
        IlcSession.open(out)


def bag_of(out, folder, trial, *, start_message=True, epoch=1_750_000_000_123_456_789):
    """A bag of the trial's motion (q = qd - 1e-3, the PD law's effort), absolute stamps."""
    from _rosbag import write_bag

    command = read_command(out / "commands" / f"trial_{trial:04d}.npz")
    t = np.arange(-0.05, command.t[-1] + 0.05, 1e-3)
    inside = np.clip(t, 0.0, command.t[-1])
    qd = np.column_stack([np.interp(inside, command.t, c) for c in command.qd.T])
    dqd = np.column_stack([np.interp(inside, command.t, c) for c in command.dqd.T])
    q = qd - 1e-3
    tau = (qd - q) @ command.kp.T
    stamps = epoch + np.round(t * 1e9).astype(np.int64)
    text = f"# trial = {trial}\n# command = {command.sha256}\n# start = {epoch}\n"
    return write_bag(
        folder,
        command.joint_names,
        stamps,
        q,
        dqd,
        tau,
        start=text if start_message else None,
        start_at=epoch,
    )


def test_record_a_bag_prints_its_alignment(started, tmp_path, capsys):
    _, out, _ = started
    bag = bag_of(out, tmp_path / "bag0", 0)
    assert main(["learn", str(out), "--record", str(bag), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert re.search(
        r"bag .*bag0: 3\d\d stamps on /joint_states \(header stamps\); trial start at "
        r"1750000000\.123456789 s from the runner's start message; rms \|q - qd\| = 0\.001 rad",
        text,
    ), text
    assert "trial 0: max|e| = 0.001 rad" in text
    bag = bag_of(out, tmp_path / "bag1", 1, start_message=False)
    command = read_command(out / "commands" / "trial_0001.npz")
    argv = ["learn", str(out), "--record", str(bag), "--trial", "1", "--command", command.sha256]
    argv += ["--start", "1750000000.123456789", "--no-figures"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "trial start at 1750000000.123456789 s as given; rms |q - qd|" in text
    assert "complete" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--topic", "/joint_states"], r"--topic read a ROS 2 bag, but --record .*log\.csv \(a "),
        (["--start", "soon"], r"argument --start: expected a time in seconds of the bag's clock"),
        (["--command", "abc"], r"argument --command: expected the command's sha256"),
    ],
)
def test_bag_options_need_a_bag(started, tmp_path, capsys, extra, message):
    _, out, _ = started
    log = good_log(out, tmp_path / "log.csv", 0)
    code = 0
    try:
        code = main(["learn", str(out), "--record", str(log), *extra])
    except SystemExit as exc:  # argparse refuses a bad value itself
        code = int(exc.code or 0)
    assert code == 2
    assert re.search(message, capsys.readouterr().err)


def test_the_pending_command_as_a_bag(started, tmp_path, capsys):
    _, out, _ = started
    assert main(["learn", str(out), "--command-bag", str(tmp_path / "cmd0")]) == 0
    assert f"trial 0's command as a ROS 2 bag (JointTrajectory): {tmp_path / 'cmd0'}" in (
        capsys.readouterr().out
    )
    from_bag = read_command(tmp_path / "cmd0")
    assert from_bag.sha256 == read_command(out / "commands" / "trial_0000.npz").sha256


def test_a_diverged_log_stops_the_session_until_its_settings_change(started, tmp_path, capsys):
    _, out, _ = started
    command = read_command(out / "commands" / "trial_0000.npz")
    t = command.t
    q = command.qd + 1e-4 * np.exp(50.0 * t)[:, None]  # runs away: 2.2 rad at 0.2 s
    log = tmp_path / "log0.csv"
    log.write_text(
        log_csv(
            t,
            q,
            command.dqd,
            np.ones_like(q),
            command.joint_names,
            trial=0,
            command=command.sha256,
        )
    )
    assert main(["learn", str(out), "--record", str(log)]) == 1
    text = capsys.readouterr().out
    assert text.startswith("trial 0 diverged on the arm: |qd - q| on joint 'joint1' passed")
    assert "stopped: trial 0 diverged" in text and "--gain-scale" in text
    assert (out / "diverged" / "trial_0000_0.json").is_file()
    assert main(["learn", str(out)]) == 0
    assert "stopped: trial 0 diverged" in capsys.readouterr().out
    assert main(["learn", str(out), "--gain-scale", "0.5"]) == 0
    text = capsys.readouterr().out
    assert "settings changed from trial 0 on; its command is written again" in text
    assert "settings changed from trial 0 on: gain_scale = 0.5" in text
    again = read_command(out / "commands" / "trial_0000.npz")
    np.testing.assert_allclose(again.kp, 0.5 * command.kp)
    assert main(["learn", str(out), "--record", str(good_log(out, tmp_path / "l.csv", 0))]) == 0
