"""The identification tests' plant, written apart from pd-ilc's simulator (not a test module).

The UR5 example carrying a payload, with joint friction, run by the plain sampled loop of
tests/_sampled_arm.py (:func:`sampled_trial`: a tick per grid step, the feedforward the
nominal robot's inverse dynamics of the reference).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _sampled_arm import sampled_trial as sampled_trial  # the identification tests' trial

import pd_ilc
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_payload
from pd_ilc.sim.result import TrialResult

#: The payload of the tests: 2 kg, a cylinder (radius 4 cm, length 10 cm) 5 cm out along
#: tool0's z axis, tilted by 0.3 rad about x, as a tool would be.
PAYLOAD_MASS = 2.0
PAYLOAD_OFFSET = (0.01, -0.02, 0.05)
VISCOUS = 0.8
COULOMB = 0.5


def payload_inertia() -> np.ndarray:
    """(3, 3) the tool's rotational inertia about its centre in tool0's axes [kg m^2]."""
    cylinder = pin.Inertia.FromCylinder(PAYLOAD_MASS, 0.04, 0.10).inertia
    tilt = pin.utils.rotate("x", 0.3)
    return tilt @ cylinder @ tilt.T


def ur5_case(duration: float = 2.0):
    """The UR5 example (examples/ur5.toml): robot, trajectory, grid, gains."""
    experiment = pd_ilc.load_experiment("examples/ur5.toml")
    robot = experiment.robot
    t = pd_ilc.time_grid(duration, 1e-3)
    gains = default_gains(robot, experiment.trajectory, duration)
    return robot, experiment.trajectory, t, gains


def ur5_plant(robot: pd_ilc.RobotModel, *, point_mass: bool = False) -> pd_ilc.RobotModel:
    """The UR5 carrying the test payload at tool0 (a point mass at its centre if asked)."""
    return with_payload(
        robot,
        PAYLOAD_MASS,
        "tool0",
        offset=PAYLOAD_OFFSET,
        inertia=None if point_mass else payload_inertia(),
    )


def logged(trial: TrialResult, seed: int, q_std: float = 1e-6, dq_std: float = 1e-4):
    """``trial`` as a logger records it: noise on q [rad] and q' [rad/s], seeded."""
    import dataclasses

    rng = np.random.default_rng(seed)
    return dataclasses.replace(
        trial,
        q_noise=q_std * rng.standard_normal(trial.q.shape),
        dq_noise=dq_std * rng.standard_normal(trial.dq.shape),
    )


def true_friction(nv: int) -> JointFriction:
    """The plants' friction: viscous 0.8 N m s/rad, Coulomb 0.5 N m on every joint."""
    return JointFriction(np.full(nv, VISCOUS), np.full(nv, COULOMB))


def wrist_identification(duration: float = 2.0):
    """The UR5 example and what one logged trial identifies of it: (robot, identification).

    The plant's wrist_3_link body is 1.5 times the URDF's, with :func:`true_friction`; the
    trial (``duration`` [s], seed 0) identifies that body's ten parameters and the friction.
    """
    import dataclasses

    from pd_ilc.ilc.identification import IdentificationSet, identify

    robot, trajectory, t, gains = ur5_case(duration)
    model = robot.model.copy()
    joint = model.getJointId("wrist_3_joint")
    body = robot.model.inertias[joint].copy()
    model.inertias[joint] = pin.Inertia(1.5 * body.mass, body.lever, 1.5 * body.inertia)
    plant = dataclasses.replace(robot, model=model)
    trial = sampled_trial(
        robot, plant, true_friction(robot.nv), trajectory, t, gains.kp0, gains.kd0
    )
    wanted = IdentificationSet(links=("wrist_3_link",), friction=True)
    return robot, identify(robot, logged(trial, 0), wanted, hold="zoh")
