"""IlcSession on a sampled arm: the UR5 example at 1 kHz with one tick of delay.

The robot is tests/_sampled_arm.py, a plain sampled loop written from the command alone
(RK4 at tick / 16 over pin.aba, a zero-order hold and the delay line), not pd-ilc's plant.
A short motion (0.3 s of examples/ur5.toml's) keeps it fast.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _sampled_arm import run_sampled_arm

from pd_ilc.analysis.sampled_stability import sampled_loop, stable_beta
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError, DivergedTrialError, UnstableGainsError
from pd_ilc.results import read_trials
from pd_ilc.runs.runner import run_specs
from pd_ilc.session import IlcSession
from pd_ilc.session.commands import Command, read_command
from pd_ilc.session.recorded import check_units, log_from_arrays, recorded_trial

ROOT = Path(__file__).resolve().parents[2]
CONTROLLER = "\n[controller]\nfrequency = 1000.0\ndelay = 1\n"


def ur5_text(law: str, *extra: str, trials: int = 8) -> str:
    """examples/ur5.toml on 0.3 s with ``law``, its case's extra lines and the controller."""
    text = (ROOT / "examples" / "ur5.toml").read_text(encoding="utf-8")
    text = text.replace("trials = 6", f"trials = {trials}")
    text = text.replace("duration = 5.0", "duration = 0.3")
    text = text.replace('law = "switched"', f'law = "{law}"')
    return text + "".join(f"{line}\n" for line in extra) + CONTROLLER


def start(tmp_path: Path, text: str) -> IlcSession:
    path = tmp_path / "ur5.toml"
    path.write_text(text, encoding="utf-8")
    return IlcSession.start(path, tmp_path / "session")


def folder_bytes(folder: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def round_trip(session: IlcSession) -> float:
    """Run the pending command on the plain arm, record it; the trial's max |e| [rad]."""
    command = session.command
    t, q, dq, tau = run_sampled_arm(command, session.experiment.robot)
    record = session.record(t, q, dq, tau)
    return float(record.metrics.max_abs_error.max())


def test_q_switched_with_a_stable_cap_falls_monotonically(tmp_path):
    # At the default 10 Hz cut-off the error levels off at 5e-4 rad from trial 3 and creeps
    # up by about 1 % over trials 3-7 (in pd-ilc's own sampled simulation too): 20 Hz.
    text = ur5_text("q-switched", 'beta_max = "stable"', "q_cutoff = 20.0")
    with start(tmp_path, text) as session:
        law = session.run.law
        errors = [round_trip(session) for _ in range(8)]
        assert session.complete
        stored = read_trials(session.folder, "ur5")
    errors = np.array(errors)
    assert np.all(np.diff(errors) < 0), errors
    assert errors[-1] < 0.01 * errors[0]
    # The cap is the largest stable beta of the controller's loop, and the robot ran it.
    assert 4.0 < law.beta_max < 4.5
    assert [r.beta for r in stored] == law.betas(8)
    # pd-ilc's sampled simulation of the same experiment gives the same trials.
    (outcome,) = run_specs([load_experiment(tmp_path / "ur5.toml").runs()[0]])
    simulated = np.array([float(r.metrics.max_abs_error.max()) for r in outcome.records])
    np.testing.assert_allclose(errors, simulated, rtol=2e-3)


def test_every_command_states_the_controller_and_the_feedforwards_hold(tmp_path):
    with start(tmp_path, ur5_text("q-switched", 'beta_max = "stable"', trials=2)) as session:
        csv = session.command_file("csv")
        header = [line for line in csv.read_text().splitlines() if line.startswith("#")]
        assert '# controller = {"frequency": 1000.0, "hold": "zoh", "delay": 1}' in header
        assert any(
            line.startswith("# tff hold = \"zoh: each tick's sample tff(t_i) held until the next")
            for line in header
        )
        command = read_command(csv)
        assert command.controller == session.controller
        assert read_command(session.command_file("npz")).sha256 == command.sha256
    # The checksum covers the controller: the same arrays for another arm are another command.
    fields = {name: getattr(command, name) for name in ("trial", "t", "qd", "dqd", "kp", "kd")}
    fields.update(feedforward=command.feedforward, q0=command.q0, dq0=command.dq0)
    fields.update(joint_names=command.joint_names)
    other = Command(**fields, controller=None)
    assert other.sha256 != command.sha256


def test_the_uncapped_switched_law_is_refused_before_its_first_unstable_command(tmp_path):
    with start(tmp_path, ur5_text("switched")) as session:
        loop = sampled_loop(
            session.experiment.robot, session.experiment.trajectory, session.controller, 0.3
        )
        law = session.run.law
        largest = stable_beta(loop, law.kp0, law.kd0)
        assert 4.0 < largest < 6.0  # beta(3) = 6 is the first unstable one
        round_trip(session)
        round_trip(session)
        command = session.command
        t, q, dq, tau = run_sampled_arm(command, session.experiment.robot)
        before = folder_bytes(session.folder)
        with pytest.raises(UnstableGainsError) as refused:
            session.record(t, q, dq, tau)
        message = str(refused.value)
        assert message.startswith("trial 3's gains (beta = 6) fail the sampled loop's stability")
        assert "1000 Hz, zoh, a delay of 1 tick" in message
        assert "the mode that grows moves wrist_1_joint 1, elbow_joint 0.8" in message
        assert f"the largest stable beta for these base gains is {largest:.4g}" in message
        assert "nothing was written: record trial 2's log again with a cap" in message
        assert refused.value.trial == 3 and refused.value.beta == 6.0
        assert refused.value.beta_max == pytest.approx(largest)
        assert folder_bytes(session.folder) == before
        assert session.next_trial == 2
        # The way on the message names: the same log with a cap from trial 3 on.
        session.record(t, q, dq, tau, beta_max=4.0)
        assert session.command.beta == 4.0
        np.testing.assert_allclose(session.command.kp, 4.0 * law.kp0)


def diverging_log(session: IlcSession, factor: float, stop_error: float):
    """The pending command run by an arm whose gains are ``factor`` times the command's."""
    command = session.command
    fields = {name: getattr(command, name) for name in ("trial", "t", "qd", "dqd", "q0", "dq0")}
    wrong = Command(
        **fields,
        kp=factor * command.kp,
        kd=factor * command.kd,
        feedforward=command.feedforward,
        joint_names=command.joint_names,
        torque_limit=None,
        controller=command.controller,
    )
    return run_sampled_arm(wrong, session.experiment.robot, stop_error=stop_error)


def test_a_diverged_log_is_stored_as_diverged_and_the_session_stops(tmp_path):
    with start(tmp_path, ur5_text("switched", trials=4)) as session:
        round_trip(session)
        folder = session.folder
        t, q, dq, tau = diverging_log(session, 3.0, stop_error=5.0)  # beta 6's gains
        # Read as today's units check reads it, this log "looks like degrees".
        grid_q = np.column_stack([np.interp(session.t, t, q[:, i]) for i in range(6)])
        grid_dq = np.column_stack([np.interp(session.t, t, dq[:, i]) for i in range(6)])
        with pytest.raises(ConfigError, match=r"looks like degrees"):
            names = session.experiment.robot.joint_names
            check_units(grid_q, grid_dq, session.qd, session.dqd, names)
        with pytest.raises(DivergedTrialError) as diverged:
            session.record(t, q, dq, tau)
        message = str(diverged.value)
        assert message.startswith("trial 1 diverged on the arm: |qd - q| on joint")
        assert "passed max_error = 0.6283" in message  # a tenth of the elbow's 2 pi range
        assert "this trial's gains (beta = 2) pass the frozen-time check (its largest" in message
        assert "lower the gains (e.g. gain_scale = 0.5)" in message
        assert diverged.value.cause == "control" and diverged.value.trial == 1
        entry = json.loads((folder / "diverged" / "trial_0001_0.json").read_text())
        assert entry["reason"] == "max_error" and entry["beta"] == 2.0
        np.testing.assert_array_equal(np.load(folder / "diverged" / "trial_0001_0.npz")["q"], q)
        assert session.stopped is not None and session.next_trial == 1
        assert len(read_trials(folder, "ur5")) == 1
        # No further command until the settings change.
        before = folder_bytes(folder)
        with pytest.raises(ConfigError, match=r"is stopped: trial 1 diverged on the arm"):
            session.record(t, q, dq, tau)
        with pytest.raises(ConfigError, match=r"is stopped: .* until the settings change"):
            session.command_file()
        assert folder_bytes(folder) == before
    with IlcSession.open(folder) as again:  # the stop is in the folder
        assert again.stopped is not None
        command = again.change(gain_scale=0.5)
        assert command.trial == 1 and command.beta == 2.0
        np.testing.assert_allclose(command.kp, 0.5 * 2.0 * again.run.law.kp0)
        assert again.stopped is None
        assert again.command.sha256 == command.sha256
        assert round_trip(again) < 0.05
        assert again.next_trial == 2
        (kept,) = again.history.metadata["session"]["diverged"]
        assert (kept["trial"], kept["reason"], kept["beta"]) == (1, "max_error", 2.0)


def test_a_protective_stop_is_a_diverged_trial(tmp_path):
    with start(tmp_path, ur5_text("switched", trials=3)) as session:
        # The arm stops when the error passes 0.3 rad, below max_error (1.26 rad).
        t, q, dq, tau = diverging_log(session, 6.0, stop_error=0.3)
        assert t[-1] < 0.29
        with pytest.raises(DivergedTrialError, match=r"trial 0 was cut short on the arm"):
            session.record(t, q, dq, tau)
        assert session.stopped["reason"] == "cut_short"


def test_a_log_in_degrees_is_still_one(tmp_path):
    with start(tmp_path, ur5_text("switched", trials=2)) as session:
        t, q, dq, tau = run_sampled_arm(session.command, session.experiment.robot)
        with pytest.raises(ConfigError, match=r"column q_\w+ looks like degrees"):
            session.record(t, np.degrees(q), dq, tau)
        assert not session.diverged


def test_recorded_trial_checks_divergence_before_units(tmp_path):
    with start(tmp_path, ur5_text("switched", trials=2)) as session:
        t, q, dq, tau = diverging_log(session, 6.0, stop_error=5.0)
        log = log_from_arrays(t, q, dq, tau, 6)
        command = session.command
        options = dict(
            grid=session.t,
            qd=session.qd,
            dqd=session.dqd,
            joint_names=session.experiment.robot.joint_names,
            trial=0,
            command=command.sha256,
        )
        with pytest.raises(DivergedTrialError, match=r"trial 0 diverged on the arm"):
            recorded_trial(log, max_error=np.full(6, 1.0), **options)


def test_a_noisy_sampled_arm_learns_as_the_in_process_run_within_the_noise():
    """Norm-optimal ILC through a session whose robot is the plain sampled loop with
    encoder noise (1e-6 rad, 1e-4 rad/s): each trial's max |e| is the in-process run's
    within twice the spread that 10 noise seeds give the in-process run."""
    import tempfile

    from pd_ilc.model.noise import GaussianNoise

    # norm-optimal ILC's last samples move fast on this short motion: no rate bound here
    text = ur5_text("norm-optimal", trials=4).replace('schedule = "paper"\n', "")
    text += "\n[session]\nmax_torque_rate = 1e7\n"
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "ur5.toml").write_text(text, encoding="utf-8")
        experiment = load_experiment(folder / "ur5.toml")
        spec = experiment.runs()[0]
        in_process = []
        for seed in range(10):
            noise = GaussianNoise(q_std=1e-6, dq_std=1e-4, seed=seed)
            (outcome,) = run_specs([spec.replace(measurement_noise=noise)])
            in_process.append([float(np.abs(r.result.e_measured).max()) for r in outcome.records])
        in_process = np.array(in_process)  # (seeds, trials)
        rng = np.random.default_rng(2026)
        session_errors = []
        with IlcSession.start(folder / "ur5.toml", folder / "session") as session:
            n, nv = session.t.size, experiment.robot.nv
            for _ in range(4):
                noise = (rng.normal(0, 1e-6, (n, nv)), rng.normal(0, 1e-4, (n, nv)))
                t, q, dq, tau = run_sampled_arm(session.command, experiment.robot, noise=noise)
                record = session.record(t, q, dq, tau)
                session_errors.append(float(np.abs(record.result.e).max()))
    spread = in_process.max(axis=0) - in_process.min(axis=0)
    centre = np.median(in_process, axis=0)
    assert np.all(np.abs(np.array(session_errors) - centre) <= 2 * spread), (
        session_errors,
        centre,
        spread,
    )
    assert session_errors[-1] < 1e-2 * session_errors[0]  # it learns through the noise
