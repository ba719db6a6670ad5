"""Sampling a trajectory: its shapes are checked against the robot (model.trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ShapeError
from pd_ilc.model.splines import minimum_jerk
from pd_ilc.model.trajectory import sample


def test_shapes_are_checked_against_the_robot():
    robot = pd_ilc.load_robot("paper")
    traj = minimum_jerk([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 1.0)
    with pytest.raises(ShapeError, match="the trajectory has 3 joints but the robot has 2"):
        sample(traj, np.linspace(0, 1, 5), nv=robot.nv)
    with pytest.raises(ShapeError, match=r"end has shape \(3,\), expected \(2,\)"):
        minimum_jerk([0.0, 0.0], [1.0, 1.0, 1.0], 1.0)
