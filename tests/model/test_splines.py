"""Quintic / minimum-jerk motions and C3 splines through waypoints (pd_ilc.model.splines)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from pd_ilc.errors import ConfigError
from pd_ilc.model.splines import Quintic, SplineTrajectory, derivative_jumps, minimum_jerk
from pd_ilc.model.trajectory import check_derivatives, sample


def test_minimum_jerk_is_the_closed_form_profile():
    start, end, T = np.array([0.0, 1.0]), np.array([1.0, -1.0]), 2.0
    t = np.linspace(0, T, 41)
    q, dq, ddq = minimum_jerk(start, end, T).evaluate(t)
    tau = t / T
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    np.testing.assert_allclose(q, start + np.outer(s, end - start), atol=1e-12)
    np.testing.assert_allclose(dq, np.outer(ds, end - start), atol=1e-12)
    np.testing.assert_allclose(ddq, np.outer(dds, end - start), atol=1e-10)


def test_quintic_meets_its_boundary_conditions_and_derivatives():
    traj = Quintic([0.0], [1.0], 1.5, start_velocity=[0.5], end_acceleration=[-2.0])
    q, dq, ddq = traj.evaluate(np.array([0.0, 1.5]))
    np.testing.assert_allclose(q[:, 0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(dq[:, 0], [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(ddq[:, 0], [0.0, -2.0], atol=1e-10)
    assert check_derivatives(traj, np.linspace(0.1, 1.4, 30)) < 1e-6


def test_spline_is_c3_and_a_cubic_is_detected_as_not():
    times = [0.0, 1.0, 2.5, 4.0, 5.0]
    points = [[0, 0], [1, 0.5], [-0.5, 1], [0.3, 0.2], [0, 0]]
    spline = SplineTrajectory(times, points)
    jumps = spline.continuity_jumps(order=5)
    assert np.all(jumps[:4] < 1e-6), jumps  # C3 (in fact C4)
    assert jumps[5] > 1e-2  # a quintic's 5th derivative jumps: the check can fail
    cubic = make_interp_spline(times, np.asarray(points, float), k=3)
    assert derivative_jumps(cubic, np.array([1.0, 2.5, 4.0]), 3)[3] > 1e-2
    q, dq, _ = spline.evaluate(np.array(times))
    np.testing.assert_allclose(q, points, atol=1e-12)
    np.testing.assert_allclose(dq[[0, -1]], 0, atol=1e-12)  # clamped: rest to rest
    assert check_derivatives(spline, np.linspace(0.1, 4.9, 50)) < 1e-6
    with pytest.raises(ConfigError, match="degree must be an integer >= 4"):
        SplineTrajectory(times, points, degree=3)


def test_spline_beyond_its_waypoints_is_reported_with_the_time():
    spline = SplineTrajectory([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]])
    with pytest.raises(ConfigError, match=r"qd is nan at t = 2\.5 s"):
        sample(spline, np.linspace(0, 2.5, 6))
