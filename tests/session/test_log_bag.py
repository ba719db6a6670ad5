"""ROS 2 bags as a session's logs: the same trial as the CSV of the same motion, or refused.

Each bag is written here with rosbags as a ros2_control arm records one: JointState in
absolute time (a random epoch), +-0.2 ms stamp jitter, optionally the joints split over
two messages per tick and one message in 1000 lost, MCAP or SQLite, 1 kHz or 500 Hz (a
500 Hz controller on a 1 ms grid). The motion is the command's own PD law applied to a
lagging arm, so the logged effort is what the robot applied.
"""

from __future__ import annotations

import numpy as np
import pytest
from _rosbag import JITTER, NAMES, experiment, motion, start_text, write_bag

from pd_ilc.errors import ConfigError
from pd_ilc.results import read_trials
from pd_ilc.session import BagOptions, IlcSession
from pd_ilc.session.recorded import log_csv, resampling_accuracy


def files(folder):
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module", params=[1000.0, 500.0], ids=["1kHz", "500Hz"])
def setup(request, tmp_path_factory):
    rate = request.param
    root = tmp_path_factory.mktemp(f"bags{rate:g}")
    path = experiment(root, rate)
    return rate, path, root


def new_session(path, folder):
    return IlcSession.start(path, folder)


@pytest.mark.parametrize("storage", ["mcap", "sqlite"])
def test_bag_gives_the_trial_of_the_csv(setup, storage, tmp_path):
    """Start message, split joints, one message in 1000 lost: the CSV's trial, to the bound."""
    rate, path, _ = setup
    with new_session(path, tmp_path / "csv") as by_csv, new_session(path, tmp_path / "bag") as s:
        command = s.command
        start, stamps, t, q, dq, tau = motion(command, rate, seed=1)
        log = tmp_path / "log.csv"
        log.write_text(log_csv(t, q, dq, tau, NAMES, trial=command.trial, command=command.sha256))
        reference = by_csv.record_log(log)
        lost = 2 * (stamps.size // 2) + 1  # the second half of the middle stamp
        bag = write_bag(
            tmp_path / "trial0",
            NAMES,
            stamps,
            q,
            dq,
            tau,
            storage=storage,
            split=True,
            drop=[lost],
            start=start_text(command, start),
            start_at=start + 40_000,
        )
        record = s.record_log(bag)
        source = s.log_source(0)
    assert source["alignment"]["method"] == "message"
    assert source["alignment"]["start_ns"] == start  # exact to the stamp
    assert source["dropped_stamps"] == 1 and source["messages"] == stamps.size - 1
    # the lost stamp doubles one log step: the bag's resampling error there plus the CSV's
    # (the paper's qd = sin 3t, cos 3t: |q''''| = 81, |q'''| = 27)
    step = 2 * (1 / rate + 2 * JITTER)
    wide, narrow = (resampling_accuracy(h, 3.0**4, 3.0**3) for h in (step, step / 2))
    bound_q, bound_dq = wide[0] + narrow[0], wide[1] + narrow[1]
    ours, theirs = record.result, reference.result
    assert np.abs(ours.q - theirs.q).max() <= bound_q + 1e-15
    assert np.abs(ours.dq - theirs.dq).max() <= bound_dq
    assert np.abs(ours.q - theirs.q).max() > 0  # the lost stamp did change something
    far = np.abs(ours.t - (stamps[stamps.size // 2] - start) * 1e-9) > 3 / rate
    np.testing.assert_array_equal(ours.q[far], theirs.q[far])  # elsewhere bit for bit
    stored = read_trials(tmp_path / "bag", "pd")[0]
    np.testing.assert_array_equal(stored.result.q, ours.q)


@pytest.mark.parametrize("scale", [1.0, 1.1])
def test_fitted_start_within_its_uncertainty(setup, scale, tmp_path):
    """No start message: --trial/--command and a fitted start, within the stated +-.

    ``scale``: the logged effort is the applied one times this (a measured effort); the fit
    finds the scale and the start is still within its stated uncertainty.
    """
    rate, path, _ = setup
    with new_session(path, tmp_path / "bag") as s:
        command = s.command
        start, stamps, _, q, dq, tau = motion(command, rate, seed=2)
        bag = write_bag(tmp_path / "trial0", NAMES, stamps, q, dq, tau * scale)
        options = BagOptions(trial=0, command=command.sha256)
        s.record_log(bag, bag=options)
        alignment = s.log_source(0)["alignment"]
    assert alignment["method"] == "fit"
    error = abs(alignment["start_ns"] - start) * 1e-9
    assert error <= alignment["uncertainty"], (error, alignment)
    assert alignment["uncertainty"] < 1e-4  # [s] far below the 3 ms lag a q-only fit keeps
    np.testing.assert_allclose(alignment["effort_scale"], scale, rtol=0.02)
    assert alignment["residual"] > 1e-3  # the lag's tracking error [rad], reported


def test_given_start_and_receive_stamps(setup, tmp_path):
    rate, path, _ = setup
    with new_session(path, tmp_path / "bag") as s:
        command = s.command
        start, stamps, _, q, dq, tau = motion(command, rate, seed=3)
        bag = write_bag(tmp_path / "b", NAMES, stamps, q, dq, tau, receive_delay=0, split=True)
        options = BagOptions(trial=0, command=command.sha256, start=start, stamp="receive")
        record = s.record_log(bag, bag=options)
        source = s.log_source(0)
    # a tick's two halves, received 50 us apart, are one stamp: the first one's time
    assert source["messages"] == stamps.size and source["dropped_stamps"] == 0
    assert source["alignment"]["method"] == "given"
    assert source["alignment"]["start_ns"] == start
    assert record.metrics.max_abs_error.max() > 0


# -- bad bags: a clear error naming topic, time and fix; nothing stored -------------------


@pytest.fixture
def pending(tmp_path):
    """A 1 kHz session, its command and a good motion for it."""
    path = experiment(tmp_path, 1000.0)
    with new_session(path, tmp_path / "session") as s:
        yield s, s.command, motion(s.command, 1000.0, seed=4)


def refused(session, bag, match, **options):
    before = files(session.folder)
    with pytest.raises(ConfigError, match=match):
        session.record_log(bag, bag=BagOptions(**options) if options else None)
    assert files(session.folder) == before
    assert session.next_trial == 0


def test_wrong_robot(pending, tmp_path):
    s, command, (_start, stamps, _, q, dq, tau) = pending
    bag = write_bag(
        tmp_path / "b", ("shoulder", "elbow"), stamps, q, dq, tau, start=start_text(command)
    )
    refused(
        s,
        bag,
        r"topic /joint_states names the joints \['elbow', 'shoulder'\], the robot's are "
        r"\['joint1', 'joint2'\].*a bag of another robot\? Record the experiment's robot",
    )


def test_wrong_trial_and_command(pending, tmp_path):
    s, command, (start, stamps, _, q, dq, tau) = pending
    text = f"# trial = 3\n# command = {command.sha256}\n# start = {start}\n"
    bag = write_bag(tmp_path / "b", NAMES, stamps, q, dq, tau, start=text, start_at=start)
    refused(s, bag, r"is a log of trial 3, but the session waits for trial 0; run trial 0's")
    text = f"# trial = 0\n# command = {'ab' * 32}\n# start = {start}\n"
    bag = write_bag(tmp_path / "c", NAMES, stamps, q, dq, tau, start=text, start_at=start)
    refused(s, bag, r"ran command abababababababab\.\.\., not trial 0's command")
    bag = write_bag(tmp_path / "d", NAMES, stamps, q, dq, tau)
    refused(
        s,
        bag,
        r"names no trial: no start message on /pd_ilc/command, and no --trial was given; the "
        rf"runner publishes .* or state them: --trial 0 --command {command.sha256}",
    )


def test_no_messages_and_no_topic(pending, tmp_path):
    s, _command, (_start, stamps, _, q, dq, tau) = pending
    empty = write_bag(tmp_path / "b", NAMES, stamps[:0], q[:0], dq[:0], tau[:0])
    refused(s, empty, r"topic /joint_states: no messages; record the robot's joint states")
    bag = write_bag(tmp_path / "c", NAMES, stamps, q, dq, tau, topic="/arm/joint_states")
    refused(
        s,
        bag,
        r"has no topic /joint_states; its topics: /arm/joint_states "
        r"\(sensor_msgs/msg/JointState\)\. Name the robot's joint states with --topic TOPIC",
    )
    (tmp_path / "not_a_bag").mkdir()
    refused(
        s,
        tmp_path / "not_a_bag",
        r"not_a_bag is not a readable rosbag2 bag \(.*\); give the bag's folder",
    )


def test_time_jump_backwards(pending, tmp_path):
    s, command, (start, stamps, _, q, dq, tau) = pending
    jumped = stamps.copy()
    jumped[400:] -= 10**9  # the clock went back a second
    text = start_text(command, start)  # the robot's clock jumps, the recorder's does not
    bag = write_bag(tmp_path / "b", NAMES, jumped, q, dq, tau, start=text, received=stamps)
    stamp = jumped[400]
    refused(
        s,
        bag,
        rf"topic /joint_states at stamp {stamp // 10**9}\.{stamp % 10**9:09d} s: the time goes "
        r"back 0\.99\d+ s from stamp .*record the trial again into a bag of its own",
    )


def test_gap_longer_than_the_session_allows(pending, tmp_path):
    s, command, (start, stamps, _, q, dq, tau) = pending
    keep = np.r_[0:500, 510 : stamps.size]  # 10 ms lost inside the trial
    bag = write_bag(
        tmp_path / "b",
        NAMES,
        stamps[keep],
        q[keep],
        dq[keep],
        tau[keep],
        start=start_text(command, start),
    )
    refused(
        s,
        bag,
        r"topic /joint_states at stamp \d+\.\d{9} s to .* at stamp \d+\.\d{9} s: a gap of "
        r"1\d\.\d+ ms .* longer than 3 grid steps \(3 ms\); samples were lost: run the trial",
    )


def test_empty_velocity_or_effort(pending, tmp_path):
    s, command, (start, stamps, _, q, dq, tau) = pending
    bag = write_bag(
        tmp_path / "b", NAMES, stamps, q, dq[:, :0], tau, start=start_text(command, start)
    )
    refused(
        s,
        bag,
        r"at stamp \d+\.\d{9} s: no velocity values for the 2 joints \['joint1', 'joint2'\]; "
        r".*or take them from the positions \(--velocity positions\)",
    )
    record = s.record_log(bag, bag=BagOptions(velocity="positions"))
    assert s.log_source(0)["velocity"] == "positions"
    assert record.metrics.max_abs_error.max() < 0.1


def test_a_robot_rate_below_the_grids_needs_the_controller(pending, tmp_path):
    """500 Hz on a 1 ms grid without [controller]: refused, naming the fix."""
    s, command, _ = pending
    start, stamps, _, q, dq, tau = motion(command, 500.0, seed=9)
    bag = write_bag(tmp_path / "b", NAMES, stamps, q, dq, tau, start=start_text(command, start))
    refused(
        s,
        bag,
        r"b is sampled at (49|50)\d\.?\d* Hz .*below the grid's 1000 Hz \(dt = 1 ms\); log "
        r"at 1000 Hz or faster, .*state its rate, \[controller\] frequency\)",
    )


def test_bag_options_are_checked(pending, tmp_path):
    s, _, _ = pending
    with pytest.raises(ConfigError, match=r"command = 'abc' \(str\) is not a command's sha256"):
        BagOptions(command="abc")
    with pytest.raises(ConfigError, match=r"trial must be an integer >= 0, got -1"):
        BagOptions(trial=-1)
    with pytest.raises(TypeError, match=r"start must be a whole number of ns in the bag's clock"):
        BagOptions(start="now")
    with pytest.raises(TypeError, match=r"bag must be a pd_ilc\.session\.BagOptions or None"):
        s.record_log(tmp_path, bag={"topic": "/joint_states"})


def test_without_rosbags_the_message_names_the_extra(pending, tmp_path, monkeypatch):
    import sys

    from pd_ilc.errors import MissingDependencyError

    s, _, _ = pending
    monkeypatch.setitem(sys.modules, "rosbags", None)  # as if not installed
    with pytest.raises(MissingDependencyError, match=r'pip install "pd-ilc\[ros\]"'):
        s.record_log(tmp_path)
