"""Eq. 10 on the paper's example, against an independent computation in the test."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import pd_ilc
from pd_ilc.analysis.conditions import (
    READINGS,
    check_conditions,
    evaluate_conditions,
    gain_ratio,
    margins,
    min_scale,
)
from pd_ilc.analysis.linearize import linearize
from pd_ilc.errors import ConfigError

DT = 1e-2  # a coarser grid than the CLI's, for speed; both sides use the same one
T = np.linspace(0.0, 5.0, 501)


@pytest.fixture(scope="module")
def lin():
    return linearize(pd_ilc.load_robot("paper"), pd_ilc.paper_trajectory(), T)


def _independent(kd0: np.ndarray, k: float, sign: float) -> dict[str, float]:
    """Eq. 10 evaluated point by point with direct Pinocchio calls and numpy loops.

    C1' comes from np.gradient of C1 on a fine grid around each sample.
    """
    robot = pd_ilc.load_robot("paper")
    model, data = robot.model, robot.model.createData()
    traj = pd_ilc.paper_trajectory()

    def mats(t: float):
        q, v, a = (x[0] for x in traj.evaluate(np.array([t])))
        dq_, dv_, m = pin.computeRNEADerivatives(model, data, q, v, a)
        c = np.array(pin.computeCoriolisMatrix(model, data, q, v))
        return np.array(m), c, np.array(dv_) - c, np.array(dq_)

    lp, lr, nrm = [], [], []
    h = 1e-4
    for t in T:
        D, C, C1, F = mats(t)
        around = np.stack([mats(t + o * h)[2] for o in (-1, 0, 1)])
        C1_dot = np.gradient(around, h, axis=0)[1]
        A = kd0 + 2 * C1 - 2 * k * D
        B = kd0 + 2 * C + sign * 2 * F / k - 2 * C1_dot / k
        lp.append(min(np.linalg.eigh(0.5 * (A + A.T))[0]))
        lr.append(min(np.linalg.eigh(0.5 * (B + B.T))[0]))
        nrm.append(max(np.linalg.svd(F / k - (C + C1 - k * D), compute_uv=False)))
    lp_min, lr_min, n_max = min(lp), min(lr), max(nrm)
    return {
        "lp_min": lp_min,
        "t_lp_min": float(T[int(np.argmin(lp))]),
        "lr_min": lr_min,
        "coupling_margin": lp_min * lr_min - n_max**2,
        "satisfied": lp_min > 0 and lr_min > 0 and lp_min * lr_min >= n_max**2,
    }


@pytest.mark.parametrize("reading", sorted(READINGS))
@pytest.mark.parametrize("gain", [210.0, 600.0])
def test_margins_match_independent_computation(lin, reading, gain):
    kd0 = gain * np.eye(2)
    ours = margins(lin, kd0, 1.0, reading=reading)
    theirs = _independent(kd0, 1.0, READINGS[reading])
    assert ours.lp_min == pytest.approx(theirs["lp_min"], rel=1e-9)
    assert ours.t_lp_min == pytest.approx(theirs["t_lp_min"])
    assert ours.lr_min == pytest.approx(theirs["lr_min"], rel=1e-6, abs=1e-6)
    assert ours.coupling_margin == pytest.approx(theirs["coupling_margin"], rel=1e-6)
    assert ours.satisfied == theirs["satisfied"]


def test_readings_differ_only_in_lr(lin):
    report = evaluate_conditions(lin, 210.0, 1.0)
    eq10, proof = report.readings["eq10"], report.readings["proof"]
    np.testing.assert_array_equal(eq10.lp, proof.lp)
    np.testing.assert_array_equal(eq10.coupling_norm, proof.coupling_norm)
    # lr_eq10 + lr_proof >= 2 l_min(Kd0 + 2C - 2C1'/K) by Weyl, and they are not equal.
    assert not np.allclose(eq10.lr, proof.lr)
    assert report.verdict_reading == "eq10"
    assert report.lr_min == eq10.lr_min


def test_far_down_scale_fails_and_min_scale_is_the_threshold(lin):
    kd0 = 210.0 * np.eye(2)
    for reading in READINGS:
        assert not margins(lin, 0.01 * kd0, 1.0, reading=reading).satisfied
        assert margins(lin, 100.0 * kd0, 1.0, reading=reading).satisfied
        s = min_scale(lin, kd0, 1.0, reading=reading)
        assert 0.01 < s < 100.0
        # Just below fails, just above passes, checked by the independent computation.
        assert not _independent(kd0 * s * (1 - 1e-6), 1.0, READINGS[reading])["satisfied"]
        assert _independent(kd0 * s * (1 + 1e-6), 1.0, READINGS[reading])["satisfied"]


def test_lp_threshold_is_a_generalised_eigenvalue(lin):
    """lp(s) > 0 iff s > lambda_max(-Kd0^-1/2 sym(2 C1 - 2 K D) Kd0^-1/2), per t."""
    kd0 = np.diag([150.0, 300.0])
    a = 2 * lin.C1 - 2 * lin.D
    sym = 0.5 * (a + np.swapaxes(a, 1, 2))
    w = np.diag(1 / np.sqrt(np.diag(kd0)))
    s_lp = max(np.linalg.eigvalsh(-w @ m @ w).max() for m in sym)
    assert margins(lin, kd0 * s_lp * (1 + 1e-9), 1.0).lp_min > 0
    assert margins(lin, kd0 * s_lp * (1 - 1e-6), 1.0).lp_min < 0
    # min_scale needs lp > 0 at least.
    assert min_scale(lin, kd0, 1.0) >= s_lp * (1 - 1e-9)


def test_report_summary_is_json_ready(lin):
    import json

    summary = evaluate_conditions(lin, 210.0, 1.0).summary()
    text = json.dumps(summary)
    for key in ("lp_min", "lr_min", "coupling_margin", "satisfied", "min_scale"):
        assert key in summary
    assert set(summary["readings"]) == {"eq10", "proof"}
    assert "sufficient" in summary["note"] and "first-order" in summary["note"]
    assert json.loads(text)["verdict_reading"] == "eq10"


def test_check_conditions_from_gains(paper_robot):
    report = check_conditions(
        paper_robot, pd_ilc.paper_trajectory(), kp0=420.0, kd0=210.0, duration=5.0, dt=0.05
    )
    assert report.k == pytest.approx(2.0)
    assert report.t.size == 101


def test_errors_name_the_problem(lin):
    with pytest.raises(ConfigError, match="not a scalar multiple K Kd0"):
        gain_ratio([100.0, 200.0], 100.0, 2)
    with pytest.raises(ConfigError, match="unknown reading 'minus'"):
        margins(lin, 210.0, 1.0, reading="minus")
    with pytest.raises(ConfigError, match="K must be a finite positive number"):
        margins(lin, 210.0, -1.0)
    with pytest.raises(ConfigError, match="kd0 must be positive definite"):
        evaluate_conditions(lin, -5.0, 1.0)
