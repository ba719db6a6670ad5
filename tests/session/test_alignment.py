"""The start of a trial in a bag: a fit refused when ambiguous, unpinned or off the PD law."""

from __future__ import annotations

import numpy as np
import pytest
from _rosbag import NAMES, experiment, motion, write_bag

from pd_ilc.errors import ConfigError
from pd_ilc.session import BagOptions, IlcSession
from pd_ilc.session.alignment import Alignment, bag_log


@pytest.fixture(scope="module")
def command(tmp_path_factory):
    root = tmp_path_factory.mktemp("align")
    with IlcSession.start(experiment(root, 1000.0), root / "s") as session:
        return session.command


def fitted(command, bag):
    return bag_log(bag, NAMES, command, BagOptions(trial=0, command=command.sha256))


def test_the_same_motion_twice_is_ambiguous(command, tmp_path):
    _, stamps, _, q, dq, tau = motion(command, 1000.0, seed=5)
    again = stamps + (stamps[-1] - stamps[0]) + 10**6  # the arm ran it a second time
    twice = [np.concatenate(pair) for pair in ((stamps, again), (q, q), (dq, dq), (tau, tau))]
    bag = write_bag(tmp_path / "b", NAMES, *twice)
    with pytest.raises(
        ConfigError,
        match=r"topic /joint_states: ambiguous fit: the positions match the command's motion "
        r"from \d+\.\d{9} s \(.* rad rms\) and from \d+\.\d{9} s .*give the trial's start "
        r"\(--start SECONDS, in the bag's clock\), or record the runner's start message",
    ):
        fitted(command, bag)


def test_an_arm_at_rest_does_not_pin_the_start(command, tmp_path):
    _, stamps, _, q, dq, tau = motion(command, 1000.0, seed=6)
    bag = write_bag(tmp_path / "b", NAMES, stamps, 0 * q + 0.3, 0 * dq, tau)
    with pytest.raises(ConfigError, match=r"about as well at every start .* does not pin the"):
        fitted(command, bag)


def test_an_effort_off_the_pd_law_is_refused(command, tmp_path):
    _, stamps, _, q, dq, tau = motion(command, 1000.0, seed=7)
    noise = np.random.default_rng(0).normal(0.0, 1.0, tau.shape)  # not the law's effort
    bag = write_bag(tmp_path / "b", NAMES, stamps, q, dq, tau + noise)
    with pytest.raises(
        ConfigError,
        match=r"the logged effort does not follow the command's PD law .*rms mismatch .* so the "
        r"start is known only from the positions \(\d+\.\d{9} s, biased by the tracking lag\)",
    ):
        fitted(command, bag)


def test_an_effort_topic_replaces_the_states_effort(command, tmp_path):
    start, stamps, _, q, dq, tau = motion(command, 1000.0, seed=8)
    states = write_bag(tmp_path / "b", NAMES, stamps, q, dq, 0 * tau + 123.0)
    commanded = write_bag(tmp_path / "c", NAMES, stamps, q, dq, tau, topic="/effort")
    options = BagOptions(trial=0, command=command.sha256, start=start)
    log, _, _ = bag_log(states, NAMES, command, options)
    assert np.all(log.tau == 123.0)
    # one bag holding both topics, as a recorder of both writes it
    from _rosbag import STORE, joint_state
    from rosbags.rosbag2 import Writer

    both = tmp_path / "both"
    with Writer(both, version=8) as writer:
        a = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=STORE)
        b = writer.add_connection("/effort", "sensor_msgs/msg/JointState", typestore=STORE)
        for k, stamp in enumerate(stamps):
            for conn, effort in ((a, 0 * tau[k] + 123.0), (b, tau[k])):
                msg = joint_state(NAMES, int(stamp), q[k], dq[k], effort)
                writer.write(conn, int(stamp), STORE.serialize_cdr(msg, conn.msgtype))
    assert commanded.exists()
    options = BagOptions(trial=0, command=command.sha256, start=start, effort_topic="/effort")
    log, _, _ = bag_log(both, NAMES, command, options)
    np.testing.assert_array_equal(log.tau, tau)


def test_alignment_is_checked_and_described():
    with pytest.raises(ConfigError, match=r"alignment method 'guess' is not one of given"):
        Alignment(0, "guess")
    text = Alignment(1_700_000_000_000_000_001, "given").summary()
    assert text == "trial start at 1700000000.000000001 s as given"
    fit = Alignment(5 * 10**9, "fit", 2.5e-6, 1e-3, 0.02, (1.0, 0.98))
    assert Alignment.from_description(fit.describe()) == fit
    assert fit.summary() == (
        "trial start at 5.000000000 s fitted +-2.5 us (PD-law residual 0.02 N m rms, effort "
        "scale 1, 0.98); rms |q - qd| = 0.001 rad"
    )
    with pytest.raises(ConfigError, match=r"stamp = 'bag' is not one of header, receive"):
        BagOptions(stamp="bag")
    with pytest.raises(ConfigError, match=r"topic = 'joint_states' is not a ROS topic"):
        BagOptions(topic="joint_states")
