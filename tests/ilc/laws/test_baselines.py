"""Baseline laws (feedback only, P/D-type, Q-filtered): each first update is its equation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt, freqz

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import DTypeLaw, PDFeedbackLaw, PTypeLaw, QFilteredPDLaw, QSwitchedPDLaw
from pd_ilc.sim import TrialResult

NV = 2
KP = np.diag([30.0, 12.0])
KD = np.diag([5.0, 2.0])
L = np.array([[4.0, 1.0], [1.0, 3.0]])


def _record(n: int = 7, *, noise: bool = False, seed: int = 3) -> tuple[TrialResult, np.ndarray]:
    """A trial with known errors and feedforward: torque = Kp e_m + Kd e_m' + ff."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.06, n)
    e, de, ff = (rng.standard_normal((n, NV)) for _ in range(3))
    q_noise = 0.1 * rng.standard_normal((n, NV)) if noise else None
    dq_noise = 0.1 * rng.standard_normal((n, NV)) if noise else None
    e_m = e - (q_noise if noise else 0.0)
    de_m = de - (dq_noise if noise else 0.0)
    torque = e_m @ KP.T + de_m @ KD.T + ff
    zeros = np.zeros((n, NV))
    rec = TrialResult(
        t=t,
        q=zeros,
        dq=zeros,
        e=e,
        de=de,
        torque=torque,
        n_steps_taken=n - 1,
        max_error_ratio=0.0,
        q_noise=q_noise,
        dq_noise=dq_noise,
    )
    return rec, ff


def test_feedback_only_never_learns():
    law = PDFeedbackLaw(kp=KP, kd=KD)
    rec, _ = _record()
    law.check(4, NV)
    np.testing.assert_array_equal(law.feedforward(1, rec, 7, NV), np.zeros((7, NV)))
    np.testing.assert_array_equal(law.feedforward(0, None, 7, NV), np.zeros((7, NV)))
    g = law.gains(3, NV)
    np.testing.assert_array_equal(g.kp, KP)
    np.testing.assert_array_equal(g.kd, KD)
    assert g.beta == 1.0


@pytest.mark.parametrize("noise", [False, True])
def test_p_type_update(noise):
    law = PTypeLaw(learning_gain=L, kp=KP, kd=KD)
    rec, ff = _record(noise=noise)
    np.testing.assert_array_equal(law.feedforward(0, None, 7, NV), np.zeros((7, NV)))
    got = law.feedforward(1, rec, 7, NV)
    e_m = rec.e - (rec.q_noise if noise else 0.0)
    np.testing.assert_allclose(got, ff + e_m @ L.T, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("noise", [False, True])
def test_d_type_update(noise):
    law = DTypeLaw(learning_gain=L, kp=KP, kd=KD)
    rec, ff = _record(noise=noise)
    got = law.feedforward(1, rec, 7, NV)
    de_m = rec.de - (rec.dq_noise if noise else 0.0)
    np.testing.assert_allclose(got, ff + de_m @ L.T, rtol=1e-12, atol=1e-12)


def test_offline_laws_default_to_no_feedback():
    law = PTypeLaw(learning_gain=2.0)
    g = law.gains(0, NV)
    np.testing.assert_array_equal(g.kp, np.zeros((NV, NV)))
    np.testing.assert_array_equal(g.kd, np.zeros((NV, NV)))
    # Without feedback the whole recorded torque is the previous feedforward.
    rec, _ = _record()
    np.testing.assert_allclose(
        law.feedforward(1, rec, 7, NV), rec.torque + 2.0 * rec.e, rtol=1e-12
    )


def test_q_filter_update_is_filtfilt_of_the_previous_torque():
    law = QFilteredPDLaw(kp=KP, kd=KD, cutoff=40.0, order=3)
    rec, _ = _record(n=301)
    dt = rec.t[1] - rec.t[0]
    b, a = butter(3, 40.0, fs=1.0 / dt)
    np.testing.assert_allclose(
        law.feedforward(1, rec, 301, NV), filtfilt(b, a, rec.torque, axis=0), rtol=1e-12
    )
    np.testing.assert_array_equal(law.feedforward(0, None, 301, NV), np.zeros((301, NV)))


def test_q_filter_is_zero_phase_low_pass():
    """A tone far below the cut-off passes unshifted; one far above is removed."""
    law = QFilteredPDLaw(kp=1.0, kd=1.0, cutoff=10.0, order=4)
    dt = 1e-3
    t = np.arange(0.0, 4.0, dt)
    low = np.sin(2 * np.pi * 1.0 * t)
    high = np.sin(2 * np.pi * 100.0 * t)
    out = law.filter(np.stack([low, low + high], axis=1), dt)
    inner = slice(500, -500)  # away from the edges' padding
    # Gain |H(1 Hz)|^2 of the forward-backward filter, from the filter's own response.
    b, a = butter(4, 10.0, fs=1 / dt)
    _, h = freqz(b, a, worN=[1.0], fs=1 / dt)
    gain = float(np.abs(h[0]) ** 2)
    np.testing.assert_allclose(out[inner, 0], gain * low[inner], atol=1e-6)
    np.testing.assert_allclose(out[inner, 1], out[inner, 0], atol=1e-6)


def test_q_switched_gains_follow_the_schedule():
    law = QSwitchedPDLaw(kp=KP, kd=KD, cutoff=5.0)
    assert law.schedule is pd_ilc.paper_schedule
    assert law.gains(0, NV).beta == 1.0
    np.testing.assert_array_equal(law.gains(3, NV).kp, 6.0 * KP)
    np.testing.assert_array_equal(law.gains(3, NV).kd, 6.0 * KD)
    doubling = QSwitchedPDLaw(kp=KP, kd=KD, cutoff=5.0, schedule="doubling")
    np.testing.assert_array_equal(doubling.gains(3, NV).kp, 8.0 * KP)
    assert law.describe()["schedule"] == "paper_schedule"
    fixed = QFilteredPDLaw(kp=KP, kd=KD, cutoff=5.0)
    assert fixed.gains(3, NV).beta == 1.0 and "schedule" not in fixed.describe()
    # the same filter: the learned torque of both laws is Q[T^{j-1}]
    rec, _ = _record(n=64)
    np.testing.assert_array_equal(
        law.feedforward(1, rec, 64, NV), fixed.feedforward(1, rec, 64, NV)
    )


def test_first_update_through_the_engine(paper_robot):
    """In a real run, trial 1 replays exactly L e^0 (P-type, no feedback)."""
    law = PTypeLaw(learning_gain=50.0)
    h = pd_ilc.run_ilc(
        paper_robot, pd_ilc.paper_trajectory(), law, n_trials=2, duration=0.3, dt=1e-3
    )
    np.testing.assert_array_equal(h.trials[0].feedforward, 0.0)
    np.testing.assert_allclose(h.trials[1].feedforward, 50.0 * h.trials[0].result.e, rtol=1e-12)


def test_errors_name_the_value():
    with pytest.raises(ConfigError, match="cutoff must be a positive frequency"):
        QFilteredPDLaw(kp=1.0, kd=1.0, cutoff=-1.0)
    with pytest.raises(ConfigError, match="order must be an integer in"):
        QFilteredPDLaw(kp=1.0, kd=1.0, cutoff=1.0, order=0)
    law = QFilteredPDLaw(kp=1.0, kd=1.0, cutoff=600.0)
    with pytest.raises(ConfigError, match="below the Nyquist frequency 500 Hz"):
        law.filter(np.zeros((100, 2)), 1e-3)
    with pytest.raises(ConfigError, match="learning_gain must be positive definite"):
        PTypeLaw(learning_gain=0.0).check(2, NV)
    with pytest.raises(ConfigError, match="kp must be positive semi-definite"):
        DTypeLaw(learning_gain=1.0, kp=-1.0).check(2, NV)
    with pytest.raises(ConfigError, match=r"beta\(1\) = -1.0 must be finite and positive"):
        QSwitchedPDLaw(kp=1.0, kd=1.0, cutoff=1.0, schedule=[1.0, -1.0]).check(2, NV)
