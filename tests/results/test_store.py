"""Crash-safe result folders: a real SIGKILL and resume, checksums, atomic writes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pd_ilc._files import atomic_write, check_case_name
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError, HistoryFormatError
from pd_ilc.ilc.history import History
from pd_ilc.results import (
    MANIFEST,
    ResultWriter,
    experiment_fingerprint,
    load_results,
    read_trials,
    run_stored,
)
from pd_ilc.runs import run_experiment

# The paper arm with everything that could make a resumed run differ if it were not
# seeded per trial: a random (non-repeatable) disturbance and measurement noise.
EXPERIMENT = """\
name = "kill-test"
[robot]
source = "paper"
[trajectory]
type = "paper"
[run]
trials = {trials}
duration = {duration}
dt = 0.001
seed = 11
[[case]]
name = "switched"
law = "switched"
kp0 = 210.0
kd0 = 210.0
{extra}
[disturbance]
paper = {{ amplitude = 1.0 }}
random = {{ std = 0.5, bandwidth = 5.0 }}
[noise]
q_std = 1e-4
dq_std = 1e-3
"""
FIXED_CASE = """
[[case]]
name = "fixed"
law = "fixed"
kp0 = 210.0
kd0 = 210.0
"""


def write_experiment(folder: Path, *, trials: int = 4, duration: float = 1.0, extra: str = ""):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "exp.toml"
    path.write_text(EXPERIMENT.format(trials=trials, duration=duration, extra=extra))
    return path


def assert_histories_identical(a: History, b: History) -> None:
    """Bit for bit: every array of every trial, and the metadata."""
    assert a.name == b.name
    assert a.n_trials == b.n_trials
    assert a.metadata == b.metadata
    assert a.joint_names == b.joint_names
    assert np.array_equal(a.qd, b.qd) and np.array_equal(a.dqd, b.dqd)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert ta.index == tb.index and ta.beta == tb.beta
        for name in ("kp", "kd", "feedforward"):
            assert np.array_equal(getattr(ta, name), getattr(tb, name)), name
        ra, rb = ta.result, tb.result
        for name in ("t", "q", "dq", "e", "de", "torque", "q_noise", "dq_noise"):
            assert np.array_equal(getattr(ra, name), getattr(rb, name)), name
        assert ra.n_steps_taken == rb.n_steps_taken
        assert ra.max_error_ratio == rb.max_error_ratio


def trials_complete(out: Path) -> int:
    try:
        manifest = json.loads((out / MANIFEST).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return 0
    return int(manifest["cases"]["switched"]["trials_complete"])


def snapshot(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*")}


N_KILL = 12


def test_sigkill_mid_trial_then_resume_equals_uninterrupted(tmp_path):
    exp_dir = tmp_path / "exp"
    # Twelve trials of 1 s: whatever the integrator backend's speed, ten trials are still to
    # run when the poll sees trial 1 on disk, so the kill lands in the middle of a trial.
    exp_path = write_experiment(exp_dir, trials=N_KILL)
    out = tmp_path / "out"
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp), "MPLBACKEND": "Agg"}
    before = snapshot(exp_dir)
    command = [sys.executable, "-m", "pd_ilc.cli", "run", str(exp_path), "--out", str(out)]
    proc = subprocess.Popen(
        command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 120
    while trials_complete(out) < 2:  # trials 0 and 1 are on disk; trial 2 is running
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        assert time.monotonic() < deadline, "the run wrote no trial in 120 s"
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    if proc.stderr is not None:
        proc.stderr.close()
    killed_at = trials_complete(out)
    assert 2 <= killed_at < N_KILL, killed_at  # killed before the run finished
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["complete"] is False
    assert not (out / "summary.json").exists()
    with pytest.raises(HistoryFormatError, match=r"incomplete .* --resume"):
        load_results(out)
    # The complete trials read back with their checksums.
    assert [r.index for r in read_trials(out, "switched")] == list(range(killed_at))

    resumed = subprocess.run(
        [*command, "--resume"], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
    assert resumed.returncode == 0, resumed.stderr
    # Only the trials after the kill ran again.
    assert f"trial {killed_at - 1} of 0-{N_KILL - 1} " not in resumed.stderr
    assert f"trial {killed_at} of 0-{N_KILL - 1} " in resumed.stderr

    uninterrupted = run_experiment(load_experiment(exp_path)).histories["switched"]
    histories = load_results(out)
    assert list(histories) == ["switched"]
    assert_histories_identical(histories["switched"], uninterrupted)
    assert json.loads((out / "summary.json").read_text())["cases"]["switched"]["trials"]
    # Safe by default: nothing written beside the experiment, in the cwd or in TMPDIR.
    assert snapshot(exp_dir) == before
    assert list(cwd.iterdir()) == []
    assert list(tmp.iterdir()) == []
    assert not (out / "trials").exists()  # per-trial files are folded into the history


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A two-case run of three short trials, uninterrupted, and its folder."""
    folder = tmp_path_factory.mktemp("short")
    exp = load_experiment(write_experiment(folder, trials=3, duration=0.2, extra=FIXED_CASE))
    store, result = run_stored(exp, folder / "out")
    store.finish(result.summary())
    return exp, folder / "out", result


@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_resume_from_every_trial_is_bit_identical(short_run, tmp_path, k):
    exp, _, full = short_run
    # Emulate a kill after k trials of the first case: a fresh folder holding only those.
    killed = tmp_path / "killed"
    partial = ResultWriter.create(
        killed,
        fingerprint=experiment_fingerprint(exp),
        cases={c.name: exp.settings.n_trials for c in exp.cases},
    )
    for record in full.histories["switched"].trials[:k]:
        partial.write_trial("switched", record)
    _, resumed = run_stored(exp, killed, resume=True)
    for name in ("switched", "fixed"):
        assert_histories_identical(resumed.histories[name], full.histories[name])


def test_resume_of_a_complete_or_missing_run(short_run, tmp_path):
    exp, out, full = short_run
    store, again = run_stored(exp, out, resume=True)  # nothing left to run
    assert store.complete
    assert_histories_identical(again.histories["fixed"], full.histories["fixed"])
    _, fresh = run_stored(exp, tmp_path / "new", resume=True)  # nothing to resume: a new run
    assert_histories_identical(fresh.histories["switched"], full.histories["switched"])


def test_existing_run_is_not_overwritten(short_run):
    exp, out, _ = short_run
    with pytest.raises(ConfigError, match=r"already holds a run .* --resume"):
        run_stored(exp, out)


def test_resume_with_another_experiment_is_refused(short_run, tmp_path):
    _, out, _ = short_run
    other = load_experiment(write_experiment(tmp_path, trials=4, duration=0.2, extra=FIXED_CASE))
    with pytest.raises(ConfigError, match=r"holds a run of other inputs .*'n_trials'"):
        run_stored(other, out, resume=True)


def test_resume_after_the_urdf_changed_is_refused(tmp_path):
    from pd_ilc.model.robot import bundled_urdf_path

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(bundled_urdf_path("paper").read_text())
    text = EXPERIMENT.format(trials=2, duration=0.1, extra="").replace(
        '"paper"\n[traj', '"arm.urdf"\n[traj'
    )
    (tmp_path / "exp.toml").write_text(text)
    exp = load_experiment(tmp_path / "exp.toml")
    ResultWriter.create(
        tmp_path / "out", fingerprint=experiment_fingerprint(exp), cases={"switched": 2}
    )
    urdf.write_text(urdf.read_text().replace('<mass value="10.0"', '<mass value="11.0"'))
    changed = load_experiment(tmp_path / "exp.toml")
    with pytest.raises(ConfigError, match=r"holds a run of other inputs .*'urdf_sha256'"):
        run_stored(changed, tmp_path / "out", resume=True)


def copy_folder(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_tampered_file_is_named(short_run, tmp_path):
    _, out, _ = short_run
    folder = copy_folder(out, tmp_path / "copy")
    path = folder / "fixed.npz"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped bit pattern, same size
    path.write_bytes(bytes(data))
    with pytest.raises(HistoryFormatError, match=r"fixed\.npz does not match its SHA-256"):
        load_results(folder)


def test_truncated_file_is_named(short_run, tmp_path):
    _, out, _ = short_run
    folder = copy_folder(out, tmp_path / "copy")
    path = folder / "switched.json"
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(HistoryFormatError, match=r"switched\.json has 100 bytes but \d+ were"):
        load_results(folder)


def test_missing_file_is_named(short_run, tmp_path):
    _, out, _ = short_run
    folder = copy_folder(out, tmp_path / "copy")
    (folder / "summary.json").unlink()
    with pytest.raises(HistoryFormatError, match=r"summary\.json is listed .* but missing"):
        ResultWriter.open(folder)


def test_tampered_trial_file_is_named(short_run, tmp_path):
    exp, _, full = short_run
    killed = ResultWriter.create(
        tmp_path / "killed",
        fingerprint=experiment_fingerprint(exp),
        cases={"switched": 3, "fixed": 3},
    )
    path = killed.write_trial("switched", full.histories["switched"].trials[0])
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(HistoryFormatError, match=r"trial_0000\.npz has \d+ bytes"):
        run_stored(exp, tmp_path / "killed", resume=True)


def test_edited_manifest_is_detected(short_run, tmp_path):
    _, out, _ = short_run
    folder = copy_folder(out, tmp_path / "copy")
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["cases"]["fixed"]["n_trials"] = 99
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(
        HistoryFormatError, match=r"manifest\.json does not match its own checksum"
    ):
        load_results(folder)
    (folder / MANIFEST).write_text('{"format": "pd-ilc-results", ')
    with pytest.raises(HistoryFormatError, match=r"manifest\.json is not valid JSON"):
        load_results(folder)
    (folder / MANIFEST).unlink()
    with pytest.raises(HistoryFormatError, match=r"manifest\.json does not exist"):
        load_results(folder)


def test_pickled_arrays_are_refused(short_run, tmp_path):
    exp, _, _ = short_run
    killed = ResultWriter.create(
        tmp_path / "killed",
        fingerprint=experiment_fingerprint(exp),
        cases={"switched": 3, "fixed": 3},
    )
    rel = "trials/switched/trial_0000.npz"
    path = killed.root / rel
    path.parent.mkdir(parents=True)
    with open(path, "wb") as f:
        np.savez(f, t=np.array([object()], dtype=object))  # a pickle inside, as an attacker
    killed._add(rel)
    killed._manifest["cases"]["switched"]["trials_complete"] = 1
    killed._write_manifest()
    with pytest.raises(HistoryFormatError, match=r"trial_0000\.npz cannot be read: .*pickle"):
        read_trials(killed.root, "switched")


@pytest.mark.parametrize(
    "name", ["../evil", "/etc/x", "a/b", ".hidden", "", "x" * 101, "a..b", "a.b", "-x"]
)
def test_case_names_that_are_paths_are_refused(name):
    with pytest.raises(ConfigError, match=r"must be a plain file name"):
        check_case_name(name)


@pytest.mark.parametrize("name", ["switched", "fixed", "kp_2-x", "A1", "x" * 100])
def test_plain_case_names_are_kept(name):
    assert check_case_name(name) == name


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    path = tmp_path / "a.json"
    path.write_text("old")

    def fail(f):
        f.write("half of the new")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(path, fail, binary=False)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]  # no temporary left
    atomic_write(path, lambda f: f.write("new"), binary=False)
    assert path.read_text() == "new"
    assert (path.stat().st_mode & 0o777) == 0o644


def test_resume_removes_the_temporary_file_of_a_killed_write(short_run, tmp_path):
    exp, _, full = short_run
    killed = ResultWriter.create(
        tmp_path / "killed",
        fingerprint=experiment_fingerprint(exp),
        cases={c.name: exp.settings.n_trials for c in exp.cases},
    )
    killed.write_trial("switched", full.histories["switched"].trials[0])
    # SIGKILL during the write of trial 1: its temporary file, never renamed, never listed.
    stale = killed.root / "trials" / "switched" / ".trial_0001.npz.k7x2.tmp"
    stale.write_bytes(b"half a trial")
    _, resumed = run_stored(exp, killed.root, resume=True)
    assert not stale.exists()
    assert not (killed.root / "trials").exists()
    assert_histories_identical(resumed.histories["switched"], full.histories["switched"])


def test_cli_resume_needs_out(tmp_path, capsys):
    from pd_ilc.cli.main import main

    exp = write_experiment(tmp_path, trials=1, duration=0.1)
    assert main(["run", str(exp), "--resume"]) == 2
    assert "--resume needs --out" in capsys.readouterr().err
