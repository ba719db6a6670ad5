"""User gains in every form, and the default that scales with the arm."""

from __future__ import annotations

import numpy as np
import pytest
from _arms import smooth_motion

import pd_ilc
from pd_ilc.errors import ConfigError, ShapeError
from pd_ilc.ilc.gains import default_gains, inertia_scale, resolve_gains, user_gains
from pd_ilc.model.plant_changes import scale_inertias


def test_user_gains_from_scalars_vectors_and_matrices():
    a = user_gains(3.0, [1.0, 2.0], 2)
    np.testing.assert_array_equal(a.kp0, 3 * np.eye(2))
    np.testing.assert_array_equal(a.kd0, np.diag([1.0, 2.0]))
    b = user_gains(np.diag([4.0, 5.0]), 1.0, 2)
    np.testing.assert_array_equal(b.kp0, np.diag([4.0, 5.0]))
    with pytest.raises(ShapeError, match=r"kp0 has shape \(3,\), expected \(2,\)"):
        user_gains([1.0, 2.0, 3.0], 1.0, 2)
    with pytest.raises(ConfigError, match="kd0 must be positive definite"):
        user_gains(1.0, -1.0, 2)
    robot = pd_ilc.load_robot("paper")
    with pytest.raises(ConfigError, match="give both kp0 and kd0, or neither"):
        resolve_gains(robot, pd_ilc.paper_trajectory(), 1.0, kp0=1.0)


def test_default_gains_scale_with_the_inertia_and_satisfy_the_matrix_condition():
    robot = pd_ilc.load_robot("ur5")
    traj = smooth_motion([0.0, -1.2, 1.5, -1.5, -1.57, 0.0])
    gains = default_gains(robot, traj, 5.0)
    heavy = scale_inertias(robot, 3.0)
    heavy_gains = default_gains(heavy, traj, 5.0)
    # Three times the mass: three times the gains, joint by joint.
    np.testing.assert_allclose(heavy_gains.kd0, 3 * gains.kd0, rtol=1e-9)
    np.testing.assert_allclose(gains.kp0, 5.0 * gains.kd0)
    np.testing.assert_allclose(
        np.diag(gains.kd0) / inertia_scale(robot, traj, 5.0),
        np.diag(gains.kd0)[0] / inertia_scale(robot, traj, 5.0)[0],
    )
    # Kd0 - 2 K D positive definite along the motion (the paper's eq. 10, first line).
    from pd_ilc.model.trajectory import sample

    for q in sample(traj, np.linspace(0, 5, 26), nv=6).q:
        m = robot.mass_matrix(q)
        assert np.linalg.eigvalsh(gains.kd0 - 2 * 5.0 * m).min() > 0
