"""The sampled stability check (pd_ilc.analysis.sampled_stability) and the capped schedule."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

import pd_ilc
from pd_ilc.analysis.sampled_stability import (
    DEFAULT_MIN_DECAY,
    sampled_loop,
    sampled_stability,
    stable_beta,
)
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError, DivergenceError, UnstableGainsError
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.controller import JointController
from pd_ilc.model.trajectory import sample

PHASES = [[0.0], [0.6283], [1.2566], [1.8850], [2.5133], [3.1416]]
#: Small motions about q = 0, where the UR5's M^-1 diag(M) is largest (the postures of the
#: sampled-loop notes: q = 0 to 0.6 rad).
NEAR_ZERO = pd_ilc.SumOfSines(
    amplitudes=[[0.3]] * 6, frequencies=[[np.pi]] * 6, phases=PHASES, offsets=[0.0] * 6
)
#: examples/ur5.toml's motion around a bent posture, 5 s.
BENT = pd_ilc.SumOfSines(
    amplitudes=[[0.4]] * 6,
    frequencies=[[2 * np.pi / 5]] * 6,
    phases=PHASES,
    offsets=[0.0, -1.2, 1.5, -1.5, -1.57, 0.0],
)
KHZ = JointController(1000.0, "zoh", 0)
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ur5():
    return pd_ilc.load_robot("ur5")


@pytest.fixture(scope="module")
def gains50(ur5):
    """Kp0 = Kd0 = 50 diag(M(0)) [N m/rad, N m s/rad]."""
    m0 = pin.crba(ur5.model, ur5.model.createData(), ur5.configuration(np.zeros(6)))
    return 50.0 * np.diag(np.diag(m0))


def explicit_loop(robot, trajectory, t, h, delay, kp, kd):
    """The closed loop over one tick at qd(t), written out: A, B, expm, the delay line."""
    model, data = robot.model, robot.model.createData()
    nv = robot.nv
    ref = sample(trajectory, np.array([t]), nv=nv)
    q = robot.configuration(ref.q[0])
    tau = pin.rnea(model, data, q, ref.dq[0], ref.ddq[0])
    ddq_dq, ddq_dv, minv = pin.computeABADerivatives(model, data, q, ref.dq[0], tau)
    minv = np.triu(minv) + np.triu(minv, 1).T
    a = np.block([[np.zeros((nv, nv)), np.eye(nv)], [ddq_dq, ddq_dv]])
    b = np.vstack([np.zeros((nv, nv)), minv])
    big = np.zeros((3 * nv, 3 * nv))
    big[: 2 * nv, : 2 * nv] = a
    big[: 2 * nv, 2 * nv :] = b
    e = scipy.linalg.expm(big * h)
    phi, gamma = e[: 2 * nv, : 2 * nv], e[: 2 * nv, 2 * nv :]
    k = np.hstack([kp, kd])
    if delay == 0:
        return phi - gamma @ k
    # state [x_i, u_{i-d}, ..., u_{i-1}]
    n = 2 * nv + delay * nv
    loop = np.zeros((n, n))
    loop[: 2 * nv, : 2 * nv] = phi
    loop[: 2 * nv, 2 * nv : 3 * nv] = gamma
    for j in range(delay - 1):
        r0 = 2 * nv + j * nv
        loop[r0 : r0 + nv, r0 + nv : r0 + 2 * nv] = np.eye(nv)
    loop[n - nv :, : 2 * nv] = -k
    return loop


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_eigenvalues_match_an_explicit_expm_of_the_block_matrix(ur5, gains50, delay):
    controller = JointController(500.0, "zoh", delay)
    loop = sampled_loop(ur5, BENT, controller, 5.0, n_points=5)
    kp, kd = 3.0 * gains50, 2.0 * gains50
    matrices = loop.matrices(kp, kd)
    assert matrices.shape == (5, (2 + delay) * 6, (2 + delay) * 6)
    result = loop.check(kp, kd)
    for k, t in enumerate(loop.t):
        explicit = explicit_loop(ur5, BENT, t, 1.0 / 500.0, delay, kp, kd)
        mine = np.sort_complex(np.linalg.eigvals(matrices[k]))
        theirs = np.sort_complex(np.linalg.eigvals(explicit))
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-9)
        assert result.radius[k] == pytest.approx(np.abs(theirs).max(), abs=1e-9)
    assert result.bound == pytest.approx(math.exp(-DEFAULT_MIN_DECAY / 500.0))


def test_ur5_radius_passes_one_between_beta_4_and_6(ur5, gains50):
    loop = sampled_loop(ur5, NEAR_ZERO, KHZ, 0.5)
    four, six = loop.check(4 * gains50, 4 * gains50), loop.check(6 * gains50, 6 * gains50)
    assert four.stable
    # the slowest mode, exp(-h Kp/Kd) with Kp = Kd: within 1e-3 of 1 whatever beta
    assert four.max_radius == pytest.approx(math.exp(-1e-3), abs=1e-5)
    assert not six.stable
    assert six.radius.min() > 1.5 and six.max_radius < 1.8  # unstable at every point
    # the mode that grows: negative real (it flips sign every tick), the elbow most
    assert six.worst_eigenvalue.real < -1.5 and abs(six.worst_eigenvalue.imag) < 1e-9
    assert int(np.argmax(np.abs(six.worst_mode))) == 2
    assert np.abs(six.worst_mode).max() == pytest.approx(1.0)
    beta = stable_beta(loop, gains50, gains50)
    assert 4.0 < beta < 6.0
    assert loop.check(beta * gains50, beta * gains50).stable
    assert not loop.check(1.002 * beta * gains50, 1.002 * beta * gains50).stable


def test_the_bent_motion_of_the_example_fails_at_beta_6_near_t_3(ur5, gains50):
    check = sampled_stability(ur5, BENT, KHZ, 6 * gains50, 6 * gains50, 5.0, n_points=51)
    assert not check.stable
    assert 1.0 < check.max_radius < 1.05 and 2.9 < check.worst_t < 3.3
    assert (check.radius < check.bound).sum() >= 45  # it fails in a short stretch only
    loop = sampled_loop(ur5, BENT, KHZ, 5.0, n_points=51)
    assert 4.0 < stable_beta(loop, gains50, gains50) < 6.0


def test_no_stable_beta_says_by_how_much_to_lower_the_gains(ur5):
    # the default gains at 500 Hz with one tick of delay: unstable from beta = 1
    gains = default_gains(ur5, BENT, 5.0)
    loop = sampled_loop(ur5, BENT, JointController(500.0, "zoh", 1), 5.0)
    with pytest.raises(
        UnstableGainsError,
        match=r"no beta >= 1 keeps the sampled loop stable \(500 Hz, delay 1 ticks\): at "
        r"beta = 1 its spectral radius reaches 1\.0\d+ at t = .* lower Kp0 and Kd0 by a "
        r"factor of 1\.0\d+",
    ) as info:
        stable_beta(loop, gains.kp0, gains.kd0)
    scale = info.value.scale
    assert 0.9 < scale < 1.0
    assert loop.check(scale * gains.kp0, scale * gains.kd0).stable
    # the same gains at 1 kHz without delay are stable up to beta ~ 4
    fast = sampled_loop(ur5, BENT, KHZ, 5.0)
    assert 3.5 < stable_beta(fast, gains.kp0, gains.kd0) < 4.5


def test_a_continuous_controller_is_refused(ur5):
    with pytest.raises(ConfigError, match=r"needs a sampled controller"):
        sampled_loop(ur5, BENT, JointController(hold="continuous"), 1.0)
    with pytest.raises(ConfigError, match=r"min_decay = -1 must be a rate >= 0"):
        sampled_loop(ur5, BENT, KHZ, 1.0, n_points=2).check(1.0, 1.0, min_decay=-1)


def _run_away(history_or_error, robot):
    """The first trial whose speeds pass 10 times the URDF's limit, or that diverged."""
    if isinstance(history_or_error, DivergenceError):
        return history_or_error.trial
    speeds = np.abs(history_or_error.dq).max(axis=(1, 2))
    fast = np.flatnonzero(speeds > 10 * robot.velocity_limit.max())
    return int(fast[0]) if fast.size else None


def _learn(robot, law, controller, n_trials):
    try:
        return pd_ilc.run_ilc(
            robot, NEAR_ZERO, law, n_trials=n_trials, duration=0.3, dt=1e-3, controller=controller
        )
    except DivergenceError as exc:
        return exc


@pytest.mark.parametrize(("frequency", "predicted"), [(1000.0, 3), (500.0, 2)])
def test_the_uncapped_law_runs_away_at_the_trial_the_check_predicts(
    ur5, gains50, frequency, predicted
):
    controller = JointController(frequency, "zoh", 0)
    beta = stable_beta(sampled_loop(ur5, NEAR_ZERO, controller, 0.3), gains50, gains50)
    law = pd_ilc.SwitchedPDLaw(kp0=gains50, kd0=gains50)
    betas = law.betas(predicted + 1)
    assert [b > beta for b in betas].index(True) == predicted  # beta(j) = 1, 2, 4, 6
    outcome = _learn(ur5, law, controller, predicted + 1)
    assert _run_away(outcome, ur5) == predicted


def test_a_stable_cap_learns_where_the_uncapped_law_runs_away(ur5, gains50, tmp_path):
    path = tmp_path / "ur5.toml"
    gain = [float(g) for g in np.diag(gains50)]
    path.write_text(
        f"""
name = "ur5-capped"
[robot]
source = "ur5"
[trajectory]
type = "sum_of_sines"
amplitudes = {[[0.3]] * 6}
frequencies = {[[np.pi]] * 6}
phases = {PHASES}
offsets = {[0.0] * 6}
[run]
trials = 5
duration = 0.3
dt = 0.001
[controller]
frequency = 1000.0
[[case]]
law = "switched"
kp0 = {gain}
kd0 = {gain}
beta_max = "stable"
""",
        encoding="utf-8",
    )
    experiment = load_experiment(path)
    (case,) = experiment.cases
    expected = stable_beta(sampled_loop(ur5, NEAR_ZERO, KHZ, 0.3), gains50, gains50)
    assert case.law.beta_max == pytest.approx(expected)
    assert case.law.betas(5) == [1.0, 2.0, 4.0, expected, expected]
    history = _learn(ur5, case.law, KHZ, 5)
    assert _run_away(history, ur5) is None
    errors = np.abs(history.e).max(axis=(1, 2))
    assert np.all(np.diff(errors) < 0), errors


def test_a_capped_schedule_rises_to_the_cap_and_stays():
    law = pd_ilc.SwitchedPDLaw(1.0, 1.0, beta_max=5.0)
    assert law.betas(6) == [1.0, 2.0, 4.0, 5.0, 5.0, 5.0]
    law.check(6, 2)
    assert law.describe()["beta_max"] == 5.0
    q = pd_ilc.QSwitchedPDLaw(1.0, 1.0, cutoff=5.0, beta_max=3.0)
    assert q.betas(4) == [1.0, 2.0, 3.0, 3.0]
    q.check(4, 2)
    assert np.allclose(q.gains(3, 2).kp, 3.0 * np.eye(2))
    assert pd_ilc.make_law("q-switched", kp0=1.0, kd0=1.0, beta_max=3.0).beta_max == 3.0
    with pytest.raises(
        ConfigError,
        match=r"the schedule must increase until it reaches beta_max = 5 and then stay there",
    ):
        pd_ilc.SwitchedPDLaw(1.0, 1.0, schedule=[1.0, 3.0, 2.0], beta_max=5.0).check(3, 2)
    with pytest.raises(ConfigError, match=r"the fixed law has no schedule to cap"):
        pd_ilc.make_law("fixed", kp0=1.0, kd0=1.0, beta_max=3.0)


def test_at_500_hz_the_cap_needs_the_q_filter_across_trials(ur5, gains50):
    # The cap keeps each trial's frozen loops stable, not the learning across trials: the
    # unfiltered replay of the last torque grows from trial 3 on at 500 Hz, the q-switched
    # law's 10 Hz filter keeps it down.
    controller = JointController(500.0, "zoh", 0)
    beta = stable_beta(sampled_loop(ur5, NEAR_ZERO, controller, 0.3), gains50, gains50)
    assert 2.0 < beta < 2.5
    switched = _learn(ur5, pd_ilc.SwitchedPDLaw(gains50, gains50, beta_max=beta), controller, 8)
    filtered = _learn(
        ur5, pd_ilc.QSwitchedPDLaw(gains50, gains50, cutoff=10.0, beta_max=beta), controller, 8
    )
    assert _run_away(filtered, ur5) is None
    assert np.abs(filtered.e).max(axis=(1, 2))[-1] < 2e-3
    assert _run_away(switched, ur5) is not None
    assert np.abs(switched.e[:3]).max() < 0.11  # the first three trials, before it grows


def test_friction_damps_the_frozen_loop(ur5, gains50):
    """With joint friction, the frozen loop's A has dq''/dq' = d ABA(q, q', rnea - tau_f)/dq'
    (finite differences of the robot's forward dynamics)."""
    from pd_ilc.model.friction import JointFriction
    from pd_ilc.model.plant_changes import with_friction

    friction = JointFriction([0.8] * 6, [0.5] * 6, 0.1)
    robot = with_friction(ur5, friction)
    controller = JointController(500.0, "zoh", 0)
    loop = sampled_loop(robot, BENT, controller, 5.0, n_points=1)
    ref = sample(BENT, np.array([0.0]), nv=6)
    tau = robot.inverse_dynamics(ref.q[0], ref.dq[0], ref.ddq[0])
    h = 1e-6
    cols = []
    for i in range(6):
        dv = np.zeros(6)
        dv[i] = h
        plus = robot.forward_dynamics(ref.q[0], ref.dq[0] + dv, tau)
        minus = robot.forward_dynamics(ref.q[0], ref.dq[0] - dv, tau)
        cols.append((plus - minus) / (2 * h))
    ddq_dv = np.stack(cols, axis=1)
    model, data = ur5.model, ur5.model.createData()
    q = ur5.configuration(ref.q[0])
    rigid_tau = pin.rnea(model, data, q, ref.dq[0], ref.ddq[0])
    ddq_dq, _, minv = pin.computeABADerivatives(model, data, q, ref.dq[0], rigid_tau)
    minv = np.triu(minv) + np.triu(minv, 1).T
    a = np.block([[np.zeros((6, 6)), np.eye(6)], [ddq_dq, ddq_dv]])
    big = np.zeros((18, 18))
    big[:12, :12] = a
    big[:12, 12:] = np.vstack([np.zeros((6, 6)), minv])
    e = scipy.linalg.expm(big * controller.period)
    np.testing.assert_allclose(loop.phi[0], e[:12, :12], rtol=0, atol=1e-9)
    np.testing.assert_allclose(loop.gamma[0], e[:12, 12:], rtol=0, atol=1e-12)
    rigid = sampled_loop(ur5, BENT, controller, 5.0, n_points=1)
    assert np.abs(rigid.phi[0] - loop.phi[0]).max() > 1e-4


# -- default gains that know the controller -----------------------------------------------


@pytest.fixture(scope="module")
def example():
    return load_experiment(ROOT / "examples" / "ur5.toml")


def test_default_gains_without_a_controller_or_when_they_pass_are_todays(example):
    from pd_ilc.analysis.sampled_gains import sampled_default_gains

    today = default_gains(example.robot, example.trajectory, 5.0)
    for controller in (None, JointController(hold="continuous"), KHZ):  # 1 kHz passes at 1
        gains = sampled_default_gains(example.robot, example.trajectory, 5.0, controller)
        assert np.array_equal(gains.kp0, today.kp0) and np.array_equal(gains.kd0, today.kd0)
        assert gains.how == today.how


def test_default_gains_are_lowered_until_the_sampled_loop_passes(example):
    from pd_ilc.analysis.sampled_gains import (
        DEFAULT_GAINS_HEADROOM,
        LoweredGainsWarning,
        sampled_default_gains,
    )

    slow = JointController(500.0, "zoh", 1)
    loop = sampled_loop(example.robot, example.trajectory, slow, 5.0)
    today = default_gains(example.robot, example.trajectory, 5.0)
    assert not loop.check(today.kp0, today.kd0).stable  # the inertia-based gains fail
    with pytest.warns(LoweredGainsWarning, match=r"then times 0\.49\d*: at beta = 1 the sampled"):
        gains = sampled_default_gains(example.robot, example.trajectory, 5.0, slow)
    scale = gains.kd0[0, 0] / today.kd0[0, 0]
    np.testing.assert_allclose(gains.kd0, scale * today.kd0, rtol=1e-15)
    np.testing.assert_allclose(gains.kp0, scale * today.kp0, rtol=1e-15)  # K = Kp0/Kd0 kept
    assert "(500 Hz, a delay of 1 tick) reached a spectral radius of 1.00" in gains.how
    # They pass up to beta = 2 and no further: the largest lowering that does.
    assert loop.check(
        DEFAULT_GAINS_HEADROOM * gains.kp0, DEFAULT_GAINS_HEADROOM * gains.kd0
    ).stable
    beta = stable_beta(loop, gains.kp0, gains.kd0)
    assert DEFAULT_GAINS_HEADROOM <= beta < DEFAULT_GAINS_HEADROOM * (1 + 2 * 1e-3)


def test_an_experiments_default_gains_follow_its_controller(tmp_path):
    from pd_ilc.analysis.sampled_gains import LoweredGainsWarning, sampled_default_gains

    text = (ROOT / "examples" / "ur5.toml").read_text(encoding="utf-8")
    path = tmp_path / "ur5.toml"
    path.write_text(
        text.replace('law = "switched"', 'law = "q-switched"')
        + 'beta_max = "stable"\n[controller]\nfrequency = 500.0\ndelay = 1\n',
        encoding="utf-8",
    )
    with pytest.warns(LoweredGainsWarning):
        experiment = load_experiment(path)
    with pytest.warns(LoweredGainsWarning):
        expected = sampled_default_gains(
            experiment.robot, experiment.trajectory, 5.0, JointController(500.0, "zoh", 1)
        )
    (case,) = experiment.cases
    gains = case.law.gains(0, 6)  # trial 0: beta = 1, the base gains
    np.testing.assert_array_equal(gains.kp, expected.kp0)
    np.testing.assert_array_equal(gains.kd, expected.kd0)
    assert case.law.beta_max == pytest.approx(2.0, rel=2e-3)  # room for beta(1) = 2
