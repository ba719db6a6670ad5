"""Joint friction in the MuJoCo plant: damping for the viscous part, frictionloss for Coulomb.

The viscous part is the same torque in both engines, so the trials agree as closely as
without friction (1e-6 of max |e|; measured 6e-11). MuJoCo's Coulomb friction is a soft
constraint, not pd-ilc's ``c tanh(q' / v_s)``: on the paper arm (Coulomb 0.5 and 0.3 N m,
gains 210, 1 s) the positions differ by 3.8 % of what the Coulomb part changes them
(4e-5 rad of 1.06e-3 rad) and the velocities by 36 %, whatever the substeps or v_s, so the
test holds them to 6 % and 50 %.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pd_ilc.config.paper import paper_case
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_friction
from pd_ilc.sim import Rodas3, TrialResult, TrialSettings, prepare_trial, simulate_trial, time_grid
from pd_ilc.sim.mujoco import MujocoPlant, compile_robot

VISCOUS = JointFriction([0.8, 0.5], [0.0, 0.0])
BOTH = JointFriction([0.8, 0.5], [0.5, 0.3])
GRID = time_grid(1.0, 1e-3)
GAINS = {"kp": 210.0, "kd": 210.0}


@pytest.fixture(scope="module")
def paper():
    return paper_case()


def _pd_ilc(robot, trajectory):
    return simulate_trial(
        robot, trajectory, t=GRID, integrator=Rodas3(rtol=1e-9, atol=1e-11), **GAINS
    )


def _mujoco(robot, trajectory):
    prepared = prepare_trial(robot, trajectory, GRID, settings=TrialSettings(), **GAINS)
    (outcome,) = MujocoPlant(robot).run(GRID, [prepared])
    assert isinstance(outcome, TrialResult), outcome
    return outcome


def test_the_friction_is_in_the_compiled_model(paper):
    rigid = compile_robot(paper.robot).model
    assert not rigid.dof_damping.any() and not rigid.dof_frictionloss.any()
    model = compile_robot(with_friction(paper.robot, BOTH)).model
    np.testing.assert_array_equal(model.dof_damping, BOTH.viscous)
    np.testing.assert_array_equal(model.dof_frictionloss, BOTH.coulomb)
    bits = mujoco.mjtDisableBit
    for off in ("mjDSBL_DAMPER", "mjDSBL_FRICTIONLOSS", "mjDSBL_CONSTRAINT"):
        assert not model.opt.disableflags & int(getattr(bits, off)), off
    for still in ("mjDSBL_CONTACT", "mjDSBL_LIMIT", "mjDSBL_EQUALITY"):
        assert model.opt.disableflags & int(getattr(bits, still)), still


def test_viscous_friction_agrees_with_pd_ilc(paper):
    robot = with_friction(paper.robot, VISCOUS)
    ref, got = _pd_ilc(robot, paper.trajectory), _mujoco(robot, paper.trajectory)
    scale = np.abs(ref.e).max()
    assert np.abs(got.q - ref.q).max() <= 1e-6 * scale
    rigid = _pd_ilc(paper.robot, paper.trajectory)
    assert np.abs(rigid.q - ref.q).max() > 1e-2 * scale  # the damping matters


def test_coulomb_friction_differs_from_pd_ilc_by_what_was_measured(paper):
    viscous = with_friction(paper.robot, VISCOUS)
    both = with_friction(paper.robot, BOTH)
    ref_v, ref = _pd_ilc(viscous, paper.trajectory), _pd_ilc(both, paper.trajectory)
    got_v, got = _mujoco(viscous, paper.trajectory), _mujoco(both, paper.trajectory)
    effect_q, effect_dq = np.abs(ref.q - ref_v.q).max(), np.abs(ref.dq - ref_v.dq).max()
    assert effect_q > 1e-3  # the Coulomb part moves the arm [rad]
    assert np.abs(got.q - ref.q).max() <= 0.06 * effect_q
    assert np.abs(got.dq - ref.dq).max() <= 0.5 * effect_dq
    # MuJoCo's frictionloss acts: its own trial moves as pd-ilc's Coulomb part says.
    assert np.abs(got.q - got_v.q).max() >= 0.9 * effect_q
