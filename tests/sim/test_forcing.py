"""The forcing of a trial (pd_ilc.sim.forcing): the midpoint tables the C++ kernel reads."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.sim import TrialSettings, prepare

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()


def _halving_forcing(robot, t):
    """The forcing of a trial with unequal gains, a disturbance and a fast feedforward."""
    return prepare.prepare_trial(
        robot,
        TRAJ,
        t,
        kp=[210.0, 300.0],
        kd=250.0,
        settings=TrialSettings(disturbance=DIST),
        feedforward=np.outer(np.sin(40 * t), [1.0, -2.0]),
    ).forcing


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_midpoint_tables_equal_the_points_the_halving_asks(paper_robot, depth):
    """The tables the kernel reads hold exactly the forcing Forcing.at gives at the times
    and fractions the halving recursion forms (t0 + h/2 of each sub-interval, in order)."""
    t = pd_ilc.time_grid(0.01, 1e-3)
    forcing = _halving_forcing(paper_robot, t)
    table = forcing.midpoints(depth)
    assert table.c.shape == (t.size - 1, 2 ** (depth - 1), 2)

    def visit(t0, h, f0, f1, d, out):
        fm, tm = 0.5 * (f0 + f1), t0 + 0.5 * h
        if d == depth:
            out.append((tm, fm))
            return
        visit(t0, 0.5 * h, f0, fm, d + 1, out)
        visit(tm, 0.5 * h, fm, f1, d + 1, out)

    for k in (0, 4, t.size - 2):
        points: list = []
        visit(float(t[k]), float(t[k + 1] - t[k]), 0.0, 1.0, 1, points)
        for j, (tm, fm) in enumerate(points):
            p = forcing.at(tm, k, fm)
            for name in ("c", "dc", "ta", "dta"):
                np.testing.assert_array_equal(getattr(table, name)[k, j], getattr(p, name))


@pytest.mark.parametrize("depth", [1, 2])
def test_midpoint_table_blocks_are_slices_of_the_whole_table(paper_robot, depth):
    """The kernel asks the tables block by block (only where it halves): each block holds
    exactly the rows of the whole table."""
    t = pd_ilc.time_grid(0.2, 1e-3)
    forcing = _halving_forcing(paper_robot, t)
    whole = forcing.midpoints(depth)
    for start, stop in ((0, 64), (64, 128), (192, t.size - 1)):
        block = forcing.midpoints(depth, start, stop)
        for name in ("c", "dc", "ta", "dta"):
            np.testing.assert_array_equal(getattr(block, name), getattr(whole, name)[start:stop])


def test_a_reference_sampled_once_gives_the_forcing_sampled_per_trial(paper_robot):
    """The learning loop samples qd on the grid once per run and hands it to every trial:
    the forcing is the same arrays as when each trial samples it, and a reference sampled
    on another grid is refused."""
    from pd_ilc.model.trajectory import sample

    t = pd_ilc.time_grid(0.05, 1e-3)
    kw = {"kp": 210.0, "kd": 210.0, "settings": TrialSettings(disturbance=DIST)}
    own = prepare.prepare_trial(paper_robot, TRAJ, t, **kw).forcing
    shared = prepare.prepare_trial(
        paper_robot, TRAJ, t, reference=sample(TRAJ, t, nv=2), **kw
    ).forcing
    for name in ("qd", "dqd", "c", "dc_smooth", "dc0", "ta", "dta"):
        np.testing.assert_array_equal(getattr(shared, name), getattr(own, name))
    other = sample(TRAJ, pd_ilc.time_grid(0.05, 5e-4), nv=2)
    with pytest.raises(pd_ilc.errors.ShapeError, match="not on this trial's grid of 51"):
        prepare.prepare_trial(paper_robot, TRAJ, t, reference=other, **kw)
