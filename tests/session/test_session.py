"""IlcSession: six rounds through files with the external robot equal the in-process loop.

The "robot" is examples/external_robot.py (pd-ilc's plant behind files, a 500 Hz log with
+-0.2 ms timestamp jitter and sensor noise). Without noise and jitter the round trip gives
the in-process loop's errors to the integrators' accuracy; with them, it stays within the
spread that the same sensor noise causes in the in-process loop itself.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import subprocess
import sys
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

import pd_ilc
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import LAWS
from pd_ilc.ilc.loop import run_ilc
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.results import load_results, read_trials
from pd_ilc.session import IlcSession, read_session_table

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "external_robot.py"
CASES = ("switched", "norm-optimal")
# The integrator the external script simulates its arm with (examples/external_robot.py):
# the in-process loops below use it too, so that the round trip is compared with the same
# plant simulation and differs only by what goes through the files.
SCRIPT_INTEGRATOR = pd_ilc.Rodas3(rtol=1e-8, atol=1e-10)
EXPERIMENT = experiment_text(
    "round-trip",
    ROBOT,
    PAPER_TRAJECTORY,
    run_table(trials=6, duration=1.0, dt=0.002),
    CONTINUOUS,
    case_table("switched", law="switched"),
    case_table("norm-optimal", law="norm-optimal"),
)


@pytest.fixture(scope="module")
def robot_script():
    spec = importlib.util.spec_from_file_location("external_robot", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def experiment_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("exp") / "round_trip.toml"
    path.write_text(EXPERIMENT)
    return path


@pytest.fixture(scope="module")
def arm(robot_script):
    from pd_ilc.model.robot import load_robot

    return load_robot("paper")


def max_errors(history_or_records):
    trials = getattr(history_or_records, "trials", history_or_records)
    return np.array([float(r.metrics.max_abs_error.max()) for r in trials])


def run_rounds(session, robot_script, arm, rounds=None, *, via_file=True, **noise):
    """Rounds of command -> robot -> log -> record; the records."""
    records = []
    for _ in range(rounds or session.n_trials - session.next_trial):
        command = session.command
        t, q, dq, tau = robot_script.run_command(command, arm, seed=7, **noise)
        if via_file:
            log = robot_script.write_log(
                session.folder.parent / f"log_{command.trial}.csv", command, t, q, dq, tau
            )
            records.append(session.record_log(log))
        else:
            records.append(session.record(t, q, dq, tau))
    return records


@pytest.fixture(scope="module")
def loop(experiment_file):
    """Per case: the in-process loop's max|e| per trial, and the spread noise causes in it."""
    exp = load_experiment(experiment_file)
    out = {}
    for case in CASES:
        law = exp.run_of(case).law
        options = {
            "n_trials": 6,
            "duration": exp.settings.duration,
            "dt": exp.settings.dt,
            "integrator": SCRIPT_INTEGRATOR,
        }
        clean = max_errors(run_ilc(exp.robot, exp.trajectory, law, **options))
        spread = 0.0
        for seed in (0, 1):
            noise = GaussianNoise(q_std=1e-6, dq_std=1e-4, seed=seed)
            noisy = run_ilc(exp.robot, exp.trajectory, law, measurement_noise=noise, **options)
            measured = np.array([np.abs(r.result.e_measured).max() for r in noisy.trials])
            spread = max(spread, float(np.abs(measured - clean).max()))
        out[case] = (clean, spread)
    return out


@pytest.fixture(scope="module")
def sessions(experiment_file, robot_script, arm, tmp_path_factory):
    """Per case: a complete six-round session (noise and jitter on) and its commands."""
    out = {}
    for case in CASES:
        folder = tmp_path_factory.mktemp(case) / "session"
        shas = []
        with IlcSession.start(experiment_file, folder, case=case) as session:
            for _ in range(6):
                shas.append(session.command.sha256)
                run_rounds(session, robot_script, arm, 1)
            assert session.complete
        out[case] = (folder, shas)
    return out


@pytest.mark.parametrize("case", CASES)
def test_round_trip_within_the_noise_of_the_in_process_loop(case, sessions, loop):
    folder, _ = sessions[case]
    history = load_results(folder)[case]
    clean, spread = loop[case]
    difference = np.abs(max_errors(history) - clean)
    assert 1e-7 < spread < 3e-5  # the noise matters, and is small beside trial 0's 6e-2
    assert np.all(difference <= 2.0 * spread), (difference, spread)
    assert max_errors(history)[-1] < 2e-3 * max_errors(history)[0]  # it learned


@pytest.mark.parametrize("case", CASES)
def test_noise_free_round_trip_equals_the_loop(
    case, experiment_file, robot_script, arm, loop, tmp_path
):
    with IlcSession.start(experiment_file, tmp_path / "s", case=case) as session:
        records = run_rounds(
            session, robot_script, arm, via_file=False, jitter=0.0, q_std=0.0, dq_std=0.0
        )
    np.testing.assert_allclose(max_errors(records), loop[case][0], rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("law", list(LAWS))
def test_every_law_of_the_registry(law, robot_script, arm, tmp_path):
    """Each law through files (no noise, no jitter) gives the in-process loop's trials."""
    path = tmp_path / "exp.toml"
    case = f'[[case]]\nname = "c"\nlaw = "{law}"\nkp0 = 210.0\nkd0 = 210.0\n'
    path.write_text(
        EXPERIMENT.split("[[case]]")[0]
        .replace("trials = 6", "trials = 3")
        .replace("duration = 1.0", "duration = 0.4")
        + case
    )
    exp = load_experiment(path)
    history = run_ilc(
        exp.robot,
        exp.trajectory,
        exp.run_of("c").law,
        n_trials=3,
        duration=0.4,
        dt=2e-3,
        integrator=SCRIPT_INTEGRATOR,
    )
    with IlcSession.start(path, tmp_path / "s") as session:
        records = run_rounds(
            session, robot_script, arm, via_file=False, jitter=0.0, q_std=0.0, dq_std=0.0
        )
    np.testing.assert_allclose(max_errors(records), max_errors(history), rtol=1e-5, atol=1e-8)
    for ours, theirs in zip(records, history.trials, strict=True):
        # The integrators' tolerances (1e-9 rad) times the gains; a model-based law inverts
        # its lifted model (r = 1e-12) and amplifies them further.
        share = 1e-3 if LAWS[law].model_based else 1e-5
        scale = float(np.abs(theirs.feedforward).max())
        np.testing.assert_allclose(ours.feedforward, theirs.feedforward, atol=share * scale)
        assert ours.beta == theirs.beta


def test_round_trip_on_mujoco(experiment_file, robot_script, arm, loop, tmp_path):
    """The robot on MuJoCo (a second engine) against the in-process loop on MuJoCo."""
    from pd_ilc.sim.mujoco import MujocoPlant  # mujoco is in the test extra: never skipped

    exp = load_experiment(experiment_file)
    law = exp.run_of("switched").law
    in_process = run_ilc(
        exp.robot, exp.trajectory, law, n_trials=6, duration=1.0, dt=2e-3, plant=MujocoPlant(arm)
    )
    with IlcSession.start(experiment_file, tmp_path / "s") as session:
        records = run_rounds(session, robot_script, arm, engine="mujoco")
    spread = loop["switched"][1]
    difference = np.abs(max_errors(records) - max_errors(in_process))
    assert np.all(difference <= 2.0 * spread), (difference, spread)


def test_reopened_session_continues_identically(
    experiment_file, robot_script, arm, sessions, tmp_path
):
    folder = tmp_path / "session"
    with IlcSession.start(experiment_file, folder) as first:
        run_rounds(first, robot_script, arm, 3)
    shas = []
    with IlcSession.open(folder) as again:  # a new object: everything from the folder
        assert again.next_trial == 3
        for _ in range(3):
            shas.append(again.command.sha256)
            run_rounds(again, robot_script, arm, 1)
    reference_folder, reference_shas = sessions["switched"]
    assert shas == reference_shas[3:]
    a, b = load_results(folder)["switched"], load_results(reference_folder)["switched"]
    np.testing.assert_array_equal(a.torque, b.torque)
    np.testing.assert_array_equal(a.e, b.e)


def test_a_kill_inside_a_round_is_finished_on_open(
    experiment_file, robot_script, arm, sessions, tmp_path, monkeypatch
):
    folder = tmp_path / "session"
    session = IlcSession.start(experiment_file, folder)
    run_rounds(session, robot_script, arm, 1)

    def killed(self, command):
        raise KeyboardInterrupt  # after trial 1 is stored, before command 2 is written

    with monkeypatch.context() as m:
        m.setattr(IlcSession, "_write_command", killed)
        with pytest.raises(KeyboardInterrupt):
            run_rounds(session, robot_script, arm, 1)
    session.close()
    assert len(read_trials(folder, "switched")) == 2
    assert not (folder / "commands" / "trial_0002.npz").exists()
    with IlcSession.open(folder) as again:
        assert again.next_trial == 2
        assert again.command.sha256 == sessions["switched"][1][2]


def test_one_round_in_other_processes(experiment_file, robot_script, arm, sessions, tmp_path):
    """The script and `pd-ilc learn` as processes: the same trial as in-process."""
    folder = tmp_path / "session"
    with IlcSession.start(experiment_file, folder) as session:
        run_rounds(session, robot_script, arm, 3)
    log = tmp_path / "log3.csv"
    command = folder / "commands" / "trial_0003.csv"
    robot = [sys.executable, str(SCRIPT), str(command), "--robot", "paper", "--out", str(log)]
    done = subprocess.run([*robot, "--seed", "7"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    learn = [sys.executable, "-m", "pd_ilc.cli", "learn", str(folder), "--record", str(log)]
    done = subprocess.run(learn, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "trial 3: max|e| = " in done.stdout and "trial_0004.csv" in done.stdout
    ours = read_trials(folder, "switched")[3]
    reference = load_results(sessions["switched"][0])["switched"].trials[3]
    np.testing.assert_array_equal(ours.result.q, reference.result.q)


def test_bad_log_leaves_the_folder_as_it_was(experiment_file, robot_script, arm, tmp_path):
    folder = tmp_path / "session"
    with IlcSession.start(experiment_file, folder) as session:
        run_rounds(session, robot_script, arm, 1)
        before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
        command = session.command
        t, q, dq, tau = robot_script.run_command(command, arm)
        with pytest.raises(ConfigError, match=r"looks like degrees"):
            session.record(t, np.degrees(q), dq, tau)
        after = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
        assert after == before
        assert session.next_trial == 1


def test_session_table_and_limits(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[session]\nmax_torque_rate = [1e4, 2e3]\nclip = true\n")
    table = read_session_table(path)
    assert table["clip"] is True
    np.testing.assert_array_equal(table["max_torque_rate"], [1e4, 2e3])
    path.write_text("[session]\nmax_torque_rate = -1.0\n")
    with pytest.raises(
        ConfigError, match=r"line 2: 'session.max_torque_rate': must be a positive"
    ):
        read_session_table(path)
    path.write_text("[session]\nclip = 1\n")
    with pytest.raises(ConfigError, match=r"'session.clip': expected a boolean"):
        read_session_table(path)


def test_the_experiment_files_session_table_sets_the_limits(experiment_file, tmp_path, capsys):
    """[session] is part of the experiment file: loaded (and checked) with it, used by the
    session, and accepted (ignored) by `pd-ilc run`."""
    from pd_ilc.cli.main import main
    from pd_ilc.config.experiment import load_experiment

    path = tmp_path / "with_session.toml"
    path.write_text(
        experiment_file.read_text() + "\n[session]\nmax_torque_rate = [1e4, 2e3]\nclip = true\n"
    )
    np.testing.assert_array_equal(load_experiment(path).session["max_torque_rate"], [1e4, 2e3])
    with IlcSession.start(path, tmp_path / "s") as session:
        np.testing.assert_array_equal(session.settings.max_torque_rate, [1e4, 2e3])
        assert session.settings.clip is True
    assert main(["run", str(path), "--no-figures"]) == 0
    capsys.readouterr()


def test_a_command_over_the_limit_is_refused_and_nothing_written(experiment_file, tmp_path):
    folder = tmp_path / "session"
    # Trial 0's feedforward is zero: a rate bound cannot refuse it, so trial 1's is checked.
    session = IlcSession.start(experiment_file, folder, max_torque_rate=1.0)
    t = session.t
    q, dq = session.qd, session.dqd
    tau = 50.0 * np.sin(20 * t)[:, None] * np.ones((1, 2))
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    with pytest.raises(ConfigError, match=r"trial 1's feedforward on joint 'joint1' changes at"):
        session.record(t, q, dq, tau)
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    # A change asked with a log that is refused is not stored either.
    with pytest.raises(ConfigError, match=r"trial 1's feedforward on joint 'joint1' changes at"):
        session.record(t, q, dq, tau, max_torque_rate=2.0)
    with pytest.raises(ConfigError, match=r"max_torque_rate must be positive and finite"):
        session.record(t, q, dq, tau, max_torque_rate=-1.0)
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    # ... and one the next command meets is: the session goes on, projecting from trial 1 on.
    session.record(t, q, dq, tau, clip=True)
    assert "steps on the rate bound" in session.command.clipped
    assert [c.describe() for c in session.changes] == [
        {"from_trial": 1, "changes": {"clip": True}}
    ]
    assert session.settings.clip and not session.settings_for(0).clip
    session.close()
    clipped = IlcSession.start(experiment_file, tmp_path / "clip", max_torque_rate=1.0, clip=True)
    clipped.record(t, q, dq, tau)
    assert "joint1 projected by up to" in clipped.command.clipped
    assert np.abs(np.diff(clipped.command.feedforward, axis=0)).max() <= 1.0 * 2e-3 + 1e-12
    clipped.close()


def test_a_case_that_starts_from_the_model_sends_its_inverse_dynamics(tmp_path):
    from pd_ilc.ilc.initial import inverse_dynamics
    from pd_ilc.model.trajectory import sample

    text = experiment_text(
        "model-start",
        ROBOT,
        PAPER_TRAJECTORY,
        run_table(trials=2, duration=0.5, dt=0.002),
        table("controller", frequency=500.0, hold="zoh"),
        case_table(
            "model", law="switched", beta_max="stable", initial_feedforward="inverse-dynamics"
        ),
    )
    path = tmp_path / "exp.toml"
    path.write_text(text)
    with IlcSession.start(path, tmp_path / "s") as session:
        command = session.command
        exp = load_experiment(path)
        ref = sample(exp.trajectory, command.t, nv=2)
        np.testing.assert_array_equal(command.feedforward, inverse_dynamics(exp.robot, ref))


def _sha256_before_controllers(command):
    """A command's checksum as written before commands stated their controller."""
    digest = hashlib.sha256()
    header = ["pd-ilc command", command.trial, list(command.joint_names)]
    digest.update(json.dumps(header).encode())
    for name in ("t", "qd", "dqd", "kp", "kd", "feedforward", "q0", "dq0"):
        array = np.ascontiguousarray(getattr(command, name), dtype="<f8")
        digest.update(f"{name}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def test_a_folder_written_before_controllers_reads_as_continuous(
    robot_script, arm, tmp_path, monkeypatch
):
    """A session folder as sessions wrote it before they asked for [controller]."""
    from pd_ilc.session import session as session_module
    from pd_ilc.session.commands import command_csv
    from pd_ilc.session.settings import SessionSettings

    path = tmp_path / "old.toml"
    path.write_text(EXPERIMENT.replace(CONTINUOUS, "").replace("trials = 6", "trials = 3"))
    folder = tmp_path / "session"

    def old_describe(self):
        return {
            "torque_limit": self.torque_limit.tolist(),
            "max_torque_rate": self.max_torque_rate.tolist(),
            "clip": bool(self.clip),
            "max_gap_steps": self.max_gap_steps,
        }

    def old_csv(command):
        return "".join(
            line
            for line in command_csv(command).splitlines(keepends=True)
            if not line.startswith("# tff hold")
        )

    with monkeypatch.context() as m:  # the writer as it was: no controller, no max_error
        m.setattr(session_module, "_check_controller", lambda experiment: None)
        m.setattr(SessionSettings, "describe", old_describe)
        m.setattr(session_module, "command_csv", old_csv)
        with IlcSession.start(path, folder, case="switched") as old:
            run_rounds(old, robot_script, arm, 1)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert "max_error" not in manifest["fingerprint"]["session"]
    assert "tff hold" not in (folder / "commands" / "trial_0001.csv").read_text()
    with pytest.raises(ConfigError, match=r"has no \[controller\] table, and a real arm runs"):
        IlcSession.start(path, tmp_path / "new")
    with IlcSession.open(folder) as again:
        assert again.controller is None
        command = again.command
        assert command.controller is None
        assert command.feedforward_hold == "linear between grid times"
        assert command.sha256 == _sha256_before_controllers(command)
        run_rounds(again, robot_script, arm)
        assert again.complete
        assert (
            'tff hold = "linear between grid times"'
            in (folder / "commands" / "trial_0002.csv").read_text()
        )
