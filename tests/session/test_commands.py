"""Command files (CSV and NPZ, checksum) and the hardware safety check."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pd_ilc.errors import ConfigError
from pd_ilc.session.commands import (
    Command,
    check_feedforward,
    command_csv,
    command_npz,
    default_torque_rate,
    projection_report,
    read_command,
)
from pd_ilc.sim import time_grid

T = time_grid(0.1, 2e-3)
NAMES = ("shoulder", "elbow")


def make_command(trial=3, feedforward=None):
    rng = np.random.default_rng(trial)
    n = T.size
    return Command(
        trial=trial,
        t=T,
        qd=rng.normal(size=(n, 2)),
        dqd=rng.normal(size=(n, 2)),
        kp=np.diag([420.0, 420.0]),
        kd=np.diag([420.0, 410.0]),
        feedforward=rng.normal(size=(n, 2)) if feedforward is None else feedforward,
        q0=[0.1, 0.2],
        dq0=[0.0, 0.0],
        joint_names=NAMES,
        beta=2.0,
        torque_limit=[150.0, 28.0],
        max_torque_rate=[15000.0, 2800.0],
    )


def test_csv_and_npz_give_the_command_back_bit_for_bit(tmp_path):
    command = make_command()
    (tmp_path / "c.npz").write_bytes(command_npz(command))
    (tmp_path / "c.csv").write_text(command_csv(command))
    for name in ("c.npz", "c.csv"):
        back = read_command(tmp_path / name)
        assert back.sha256 == command.sha256
        np.testing.assert_array_equal(back.feedforward, command.feedforward)
        np.testing.assert_array_equal(back.kd, command.kd)
        assert back.joint_names == NAMES and back.trial == 3 and back.beta == 2.0
    text = (tmp_path / "c.csv").read_text().splitlines()
    assert text[:3] == ["# pd-ilc command", "# trial = 3", f"# command = {command.sha256}"]
    header = [c.strip() for c in next(x for x in text if not x.startswith("#")).split(",")]
    assert header == ["t", *(f"{p}_{n}" for p in ("qd", "dqd", "tff") for n in NAMES)]


def test_checksum_covers_arrays_and_trial():
    a = make_command()
    ff = np.array(a.feedforward)
    ff[5, 1] += 1e-12
    assert make_command(feedforward=ff).sha256 != a.sha256
    assert make_command(trial=3).sha256 == a.sha256
    assert len(a.sha256) == 64


@pytest.mark.parametrize("name", ["c.npz", "c.csv"])
def test_altered_command_refused(tmp_path, name):
    command = make_command()
    (tmp_path / "c.npz").write_bytes(command_npz(command))
    (tmp_path / "c.csv").write_text(command_csv(command))
    if name == "c.csv":
        lines = (tmp_path / name).read_text().splitlines()
        cells = lines[-1].split(",")
        cells[-1] = "0.5"
        lines[-1] = ",".join(cells)
        (tmp_path / name).write_text("\n".join(lines) + "\n")
    else:
        data = dict(np.load(tmp_path / name, allow_pickle=False))
        data["feedforward"] = data["feedforward"] * 2
        np.savez(tmp_path / name, allow_pickle=False, **data)
    with pytest.raises(ConfigError, match=r"does not match its checksum .* altered"):
        read_command(tmp_path / name)


def test_default_rate_is_the_full_range_in_10_ms():
    np.testing.assert_allclose(default_torque_rate([150.0, 28.0]), [30000.0, 5600.0])


def test_torque_over_the_limit_is_refused_naming_joint_time_value_limit():
    ff = np.zeros((T.size, 2))
    ff[20, 1] = 30.5
    with pytest.raises(
        ConfigError,
        match=r"trial 2's feedforward on joint 'elbow' is 30\.5 N m at t = 0\.04 s, beyond its "
        r"torque limit 28 N m; nothing was written",
    ):
        check_feedforward(
            ff, T, NAMES, torque_limit=[150, 28], max_torque_rate=[1e9, 1e9], trial=2
        )


def test_rate_over_the_bound_is_refused():
    ff = np.zeros((T.size, 2))
    ff[10:, 0] = 40.0  # 40 N m in one 2 ms step: 20000 N m/s
    with pytest.raises(
        ConfigError,
        match=r"joint 'shoulder' changes at 20000 N m/s between t = 0\.018 and 0\.02 s, beyond "
        r"the bound 15000 N m/s",
    ):
        check_feedforward(ff, T, NAMES, torque_limit=[150, 28], max_torque_rate=[15000, 2800])


def test_clip_projects_on_both_limits_and_says_what_it_did():
    rng = np.random.default_rng(0)
    ff = rng.normal(0.0, 60.0, (T.size, 2))
    limit, rate = np.array([150.0, 28.0]), np.array([15000.0, 2800.0])
    out, note = check_feedforward(
        ff, T, NAMES, torque_limit=limit, max_torque_rate=rate, clip=True
    )
    assert np.all(np.abs(out) <= limit)
    assert np.all(np.abs(np.diff(out, axis=0)) / np.diff(T)[:, None] <= rate * (1 + 1e-9))
    assert "elbow projected by up to" in note and "samples on the limit" in note
    assert "steps on the rate bound" in note
    # the nearest feasible command: no sample clip then rate pass comes closer
    clipped = np.clip(ff, -limit, limit)
    for k in range(1, T.size):
        step = rate * (T[k] - T[k - 1])
        clipped[k] = clipped[k - 1] + np.clip(clipped[k] - clipped[k - 1], -step, step)
    assert np.all(np.sum((out - ff) ** 2, axis=0) < np.sum((clipped - ff) ** 2, axis=0))
    untouched, empty = check_feedforward(
        ff * 0.0, T, NAMES, torque_limit=limit, max_torque_rate=rate, clip=True
    )
    assert empty == "" and not untouched.any()


def test_the_step_from_zero_into_the_first_sample_is_bounded_too():
    # The robot adds no feedforward before the trial: tff(0) = 40 N m is a 40 N m step.
    ff = np.full((T.size, 2), 1.0)
    ff[:, 0] = 40.0
    with pytest.raises(
        ConfigError,
        match=r"trial 1's feedforward on joint 'shoulder' starts at 40 N m at t = 0 s, from "
        r"zero before the trial \(the robot adds none then\): 20000 N m/s over the first "
        r"0\.002 s, beyond the bound 15000 N m/s; nothing was written",
    ):
        check_feedforward(
            ff, T, NAMES, torque_limit=[150, 28], max_torque_rate=[15000, 2800], trial=1
        )
    out, note = check_feedforward(
        ff, T, NAMES, torque_limit=[150, 28], max_torque_rate=[15000, 2800], clip=True
    )
    # the nearest command within the bound from zero: a ramp of 30 N m per step to 40 N m
    np.testing.assert_allclose(out[:3, 0], [30.0, 40.0, 40.0], atol=1e-6)
    np.testing.assert_array_equal(out[:, 1], ff[:, 1])
    assert note.startswith("shoulder projected by up to 10 N m") and "elbow" not in note
    report = projection_report(
        ff, out, T, torque_limit=[150.0, 28.0], max_torque_rate=[15000.0, 2800.0]
    )
    assert report["projected"] is True
    assert report["moved"] == pytest.approx([10.0, 0.0], abs=1e-6)
    assert report["at_rate"] == [1, 0] and report["at_limit"] == [0, 0]
    assert report["rate_fraction"][0] == pytest.approx(1 / T.size)


def test_the_projection_report_is_in_both_files(tmp_path):
    ff = np.zeros((T.size, 2))
    ff[:, 1] = 28.0
    ff[0, 1] = 5.0  # 5 N m from zero, then 23 N m in one step: beyond 5.6 N m per step
    out, note = check_feedforward(
        ff, T, NAMES, torque_limit=[150, 28], max_torque_rate=[15000, 2800], clip=True
    )
    report = projection_report(
        ff, out, T, torque_limit=[150.0, 28.0], max_torque_rate=[15000.0, 2800.0]
    )
    assert report["at_rate"][1] >= 4 and report["at_limit"][1] > T.size // 2
    fields = {name: getattr(make_command(), name) for name in ("trial", "t", "qd", "dqd")}
    fields.update(kp=np.eye(2), kd=np.eye(2), q0=[0.0, 0.0], dq0=[0.0, 0.0])
    command = Command(
        **fields, feedforward=out, joint_names=NAMES, clipped=note, projection=report
    )
    (tmp_path / "c.npz").write_bytes(command_npz(command))
    (tmp_path / "c.csv").write_text(command_csv(command))
    assert f"# projection = {json.dumps(report)}" in (tmp_path / "c.csv").read_text()
    for name in ("c.npz", "c.csv"):
        back = read_command(tmp_path / name)
        assert back.projection == report and back.clipped == note
    # a command written before commands reported it reads as None
    assert read_command_bytes(tmp_path, make_command()).projection is None


def read_command_bytes(tmp_path, command):
    path = tmp_path / "old.npz"
    path.write_bytes(command_npz(command))
    return read_command(path)
