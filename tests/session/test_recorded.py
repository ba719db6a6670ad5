"""A recorded trial's log: parsing by column name, resampling accuracy, the checks."""

from __future__ import annotations

import numpy as np
import pytest

from pd_ilc.errors import ConfigError
from pd_ilc.session.recorded import (
    DEGREES_MIN_ERROR,
    check_units,
    log_csv,
    log_from_arrays,
    read_log,
    recorded_trial,
    resample_log,
)
from pd_ilc.sim import time_grid

NAMES = ("joint1", "joint2")
GRID = time_grid(1.0, 2e-3)
SHA = "ab" * 32


def motion(t):
    """q = [sin 3t, cos 3t] and its derivative (the paper's qd)."""
    q = np.column_stack([np.sin(3 * t), np.cos(3 * t)])
    dq = np.column_stack([3 * np.cos(3 * t), -3 * np.sin(3 * t)])
    return q, dq


def jittered(rate=500.0, jitter=2e-4, seed=0, duration=1.0):
    rng = np.random.default_rng(seed)
    n = round(duration * rate) + 1
    t = np.arange(n) / rate + rng.uniform(-jitter, jitter, n)
    return np.clip(t, 0.0, duration)


def test_hermite_q_is_fourth_order_and_linear_torque_second_order():
    """Resampling sin 3t from a jittered log: the error falls as h^4 (q) and h^2 (tau)."""
    errors_q, errors_tau = [], []
    for rate in (500.0, 1000.0, 2000.0):
        t = jittered(rate, jitter=0.1 / rate)
        q, dq = motion(t)
        tau = np.sin(5 * t)[:, None] * np.ones((1, 2))
        qg, _, taug = resample_log(t, q, dq, tau, GRID)
        q_true, _ = motion(GRID)
        errors_q.append(np.abs(qg - q_true).max())
        errors_tau.append(np.abs(taug - np.sin(5 * GRID)[:, None]).max())
    orders_q = np.log2(np.array(errors_q[:-1]) / np.array(errors_q[1:]))
    orders_tau = np.log2(np.array(errors_tau[:-1]) / np.array(errors_tau[1:]))
    assert np.all(orders_q > 3.5), orders_q
    assert np.all((orders_tau > 1.7) & (orders_tau < 2.5)), orders_tau
    assert errors_q[0] < 1e-9  # 500 Hz: far below a learned trial's error (1e-5 rad)


def test_known_feedforward_is_not_smeared():
    """A feedforward with a kink at every grid time comes back exactly from a jittered log."""
    rng = np.random.default_rng(1)
    ff = rng.normal(0.0, 10.0, (GRID.size, 2))  # kinks everywhere (linear between samples)
    t = jittered(seed=2)
    q, dq = motion(t)
    tau_log = np.column_stack([np.interp(t, GRID, ff[:, i]) for i in range(2)]) + 1.0
    _, _, plain = resample_log(t, q, dq, tau_log, GRID)
    _, _, known = resample_log(t, q, dq, tau_log, GRID, feedforward=ff)
    assert np.abs(known - (ff + 1.0)).max() < 1e-12
    assert np.abs(plain - (ff + 1.0)).max() > 1.0  # linear interpolation alone smears it


def test_recorded_trial_fields():
    t = jittered()
    q, dq = motion(t)
    tau = np.ones((t.size, 2))
    qd, dqd = motion(GRID)
    log = log_from_arrays(t, q + 1e-3, dq, tau, 2)
    result = recorded_trial(
        log, grid=GRID, qd=qd, dqd=dqd, joint_names=NAMES, trial=0, command=SHA
    )
    np.testing.assert_allclose(result.e, -1e-3, atol=1e-9)
    np.testing.assert_allclose(result.de, 0.0, atol=1e-4)
    np.testing.assert_allclose(result.torque, 1.0)
    assert result.n_steps_taken == t.size and result.max_error_ratio == 0.0
    assert not result.q.flags.writeable


def test_columns_by_name_in_any_order(tmp_path):
    t = jittered()
    q, dq = motion(t)
    tau = np.column_stack([np.full(t.size, 1.0), np.full(t.size, 2.0)])
    text = log_csv(t, q, dq, tau, NAMES, trial=4, command=SHA)
    lines = text.splitlines()
    header = [c.strip() for c in lines[3].split(",")]
    order = np.random.default_rng(0).permutation(len(header))
    shuffled = [*lines[:3], ", ".join(header[m] for m in order)]
    shuffled += [",".join(row.split(",")[m] for m in order) for row in lines[4:]]
    (tmp_path / "a.csv").write_text(text)
    (tmp_path / "b.csv").write_text("\n".join(shuffled) + "\n")
    a, b = read_log(tmp_path / "a.csv", NAMES), read_log(tmp_path / "b.csv", NAMES)
    for name in ("t", "q", "dq", "tau"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.q, q)  # repr: the CSV gives the floats back exactly
    assert (a.trial, a.command, a.lines[0]) == (4, SHA, 5)
    np.testing.assert_array_equal(a.tau[:, 1], 2.0)


def test_degrees_rule_has_no_false_alarm_on_a_joint_at_rest():
    """qd = 0 and small errors in radians are not degrees; the same motion in degrees is."""
    qd = np.zeros((GRID.size, 2))
    q = 1e-3 * np.sin(7 * GRID)[:, None] * np.ones((1, 2))
    check_units(q, np.zeros_like(q), qd, qd, NAMES)  # radians: accepted
    big = np.column_stack([0.5 * np.sin(3 * GRID), np.cos(3 * GRID)])
    with pytest.raises(ConfigError, match=r"column q_joint1 looks like degrees"):
        check_units(np.degrees(big), np.zeros_like(big), big, np.zeros_like(big), NAMES)
    assert np.degrees(0.5) - 0.5 > DEGREES_MIN_ERROR


@pytest.mark.parametrize(
    ("bom", "newline"),
    [(True, "\n"), (False, "\r\n"), (True, "\r\n")],
    ids=["bom", "crlf", "both"],
)
def test_a_log_with_a_byte_order_mark_or_crlf_reads_as_the_plain_one(tmp_path, bom, newline):
    t = np.linspace(0.0, 0.1, 11)
    q = np.column_stack([np.sin(t), np.cos(t)])
    text = log_csv(t, q, 2 * q, 3 * q, ["a", "b"], trial=2, command="c0ffee")
    plain, other = tmp_path / "plain.csv", tmp_path / "other.csv"
    plain.write_text(text)
    other.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.replace("\n", newline).encode())
    a, b = read_log(plain, ["a", "b"]), read_log(other, ["a", "b"])
    assert (b.trial, b.command, b.lines) == (a.trial, a.command, a.lines) == (2, "c0ffee", b.lines)
    for name in ("t", "q", "dq", "tau"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
