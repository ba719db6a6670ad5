"""The robot compiled into MuJoCo and checked against Pinocchio (:func:`compile_robot`).

The rewritten URDF (:func:`~pd_ilc.sim.mujoco.urdf.mujoco_urdf`) is compiled with
contacts, joint limits and all constraints disabled, no armature and no damping,
Pinocchio's gravity, and no clip of actuator force at the URDF's effort limits (the trial's
torque limit saturates the controller). pd-ilc's joints are found in it by name, and each
gets a motor actuator (gear 1, in pd-ilc's joint order, ``ctrl`` unlimited until a trial
sets its torque limit), through which a sampled controller's held torque acts
(``data.ctrl``). Then MuJoCo's inverse dynamics (``mj_inverse``) is compared with
Pinocchio's RNEA at seeded random states, so a plant edited in Python (a payload, scaled
inertias), which is not in the URDF file, is refused instead of silently simulated as the
file.

The robot's joint friction (:attr:`~pd_ilc.model.robot.RobotModel.friction`) is added after
that check, as MuJoCo models it: the viscous part as each joint's ``damping`` (the same
torque, ``-b q'``), the Coulomb part as its ``frictionloss``, a soft constraint solved with
the rest of the dynamics (``solreffriction`` and ``solimpfriction`` at MuJoCo's defaults),
not pd-ilc's smoothed ``c tanh(q' / v_s)``. Only passive damping and this friction are
switched back on; contacts, limits and equality constraints stay off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._optional import optional_import
from ...errors import RobotModelError
from ...model.friction import JointFriction
from ...model.robot import RobotModel
from .urdf import mujoco_urdf

#: Largest relative difference of mj_inverse and pin.rnea the compile-time check accepts.
SELF_CHECK_RTOL = 1e-8
# Off: contacts, limits, every constraint, passive forces, and the reset to qpos0 after a
# bad state (reported as a divergence instead).
_DISABLED = "CONTACT CONSTRAINT LIMIT EQUALITY FRICTIONLOSS SPRING DAMPER AUTORESET"


def import_mujoco() -> Any:
    """The ``mujoco`` module, imported on first use.

    Raises:
        MissingDependencyError: it is not installed (the message names the extra).
    """
    return optional_import("mujoco", "the MuJoCo plant")


@dataclass(frozen=True)
class CompiledRobot:
    """The robot in MuJoCo, and where pd-ilc's joints are in it.

    Actuator i is a motor on pd-ilc's joint i (gear 1): ``data.ctrl[i]`` is its torque
    [N m].

    Attributes:
        model: the ``mujoco.MjModel``.
        qpos: (nv,) index into qpos of each of pd-ilc's joints, in pd-ilc's order.
        dof: (nv,) index into qvel / qfrc of each.
        identity: the two orders are the same (then whole arrays are used).
        self_check: the largest relative difference of mj_inverse and pin.rnea found.
    """

    model: Any
    qpos: np.ndarray
    dof: np.ndarray
    identity: bool
    self_check: float


def compile_robot(robot: RobotModel) -> CompiledRobot:
    """The robot's URDF compiled into MuJoCo, its joints mapped by name, and checked.

    Raises:
        MissingDependencyError: mujoco is not installed.
        RobotModelError: MuJoCo cannot compile the URDF, its joints are not the robot's,
            or its inverse dynamics differs from Pinocchio's (the message names the joint).
    """
    mujoco = import_mujoco()
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)  # someone else's callback has no business here
    try:
        return _compile(mujoco, robot)
    finally:
        mujoco.set_mjcb_control(previous)


def _compile(mujoco: Any, robot: RobotModel) -> CompiledRobot:
    try:
        spec = mujoco.MjSpec.from_string(mujoco_urdf(robot))
        _add_motors(mujoco, spec, robot.joint_names)
        model = spec.compile()
    except ValueError as exc:
        raise RobotModelError(
            f"MuJoCo cannot compile the URDF {robot.urdf_path} of {robot.name!r}: {exc}",
            source=robot.source,
        ) from exc
    for flag in _DISABLED.split():
        model.opt.disableflags |= int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag}"))
    model.opt.gravity[:] = np.asarray(robot.model.gravity.linear, dtype=np.float64)
    model.dof_armature[:] = 0.0
    model.dof_damping[:] = 0.0
    # MuJoCo makes a URDF joint's effort limit its actuatorfrcrange, a silent clip of the
    # motors' torque: the trial's own torque limit saturates the controller instead.
    model.jnt_actfrclimited[:] = 0
    names = robot.joint_names
    found = [str(model.joint(i).name) for i in range(model.njnt)]
    if model.nv != robot.nv or sorted(found) != sorted(names) or model.nu != robot.nv:
        raise RobotModelError(
            f"MuJoCo compiled the URDF of {robot.name!r} with joints {found} "
            f"(nv = {model.nv}), but the robot controls {list(names)}; the MuJoCo plant "
            "needs the same joints",
            source=robot.source,
        )
    ids = [found.index(n) for n in names]
    kinds = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    bad = [n for n, i in zip(names, ids, strict=True) if int(model.jnt_type[i]) not in kinds]
    if bad:
        raise RobotModelError(
            f"joints {bad} of {robot.name!r} are not hinges or slides in MuJoCo",
            source=robot.source,
        )
    qpos = np.array([model.jnt_qposadr[i] for i in ids], dtype=np.intp)
    dof = np.array([model.jnt_dofadr[i] for i in ids], dtype=np.intp)
    identity = bool((qpos == np.arange(robot.nv)).all() and (dof == qpos).all())
    compiled = CompiledRobot(model, qpos, dof, identity, 0.0)
    worst = _self_check(mujoco, robot, compiled)
    if robot.friction is not None:
        _add_friction(mujoco, model, dof, robot.friction)
    return CompiledRobot(model, qpos, dof, identity, worst)


def _add_friction(mujoco: Any, model: Any, dof: np.ndarray, friction: JointFriction) -> None:
    """The joints' viscous friction as MuJoCo's damping, the Coulomb part as frictionloss."""
    model.dof_damping[dof] = friction.viscous
    model.dof_frictionloss[dof] = friction.coulomb
    bits = mujoco.mjtDisableBit
    model.opt.disableflags &= ~int(bits.mjDSBL_DAMPER)
    if np.any(friction.coulomb > 0.0):
        # frictionloss is a constraint: the constraint solver runs, for it alone.
        model.opt.disableflags &= ~int(bits.mjDSBL_FRICTIONLOSS)
        model.opt.disableflags &= ~int(bits.mjDSBL_CONSTRAINT)


def _add_motors(mujoco: Any, spec: Any, names: tuple[str, ...]) -> None:
    """A motor actuator (gear 1, ctrl unlimited) on each of pd-ilc's joints, in its order."""
    present = {str(j.name) for j in spec.joints}
    for name in names:
        if name not in present:
            continue  # the check after compiling names the joints that differ
        motor = spec.add_actuator()
        motor.name = name
        motor.target = name
        motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
        motor.gear[0] = 1.0
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        motor.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _self_check(mujoco: Any, robot: RobotModel, compiled: CompiledRobot) -> float:
    """mj_inverse against pin.rnea at seeded random (q, q', q''); the largest difference."""
    model = compiled.model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(20261216)
    worst, where = 0.0, (0, 0, 0.0, 0.0)
    for sample in range(5):
        q = rng.uniform(-math.pi, math.pi, robot.nv)
        v, a = rng.normal(size=(2, robot.nv))
        data.qpos[compiled.qpos] = q
        data.qvel[compiled.dof] = v
        data.qacc[compiled.dof] = a
        mujoco.mj_inverse(model, data)
        mine = np.array(data.qfrc_inverse[compiled.dof])
        # The rigid bodies alone: MuJoCo's friction is added after this check.
        theirs = robot.inverse_dynamics(q, v, a) + robot.friction_torque(v)
        diff = np.abs(mine - theirs)
        rel = float(diff.max() / max(float(np.abs(theirs).max()), 1e-300))
        if not rel <= worst:
            worst = rel
            j = int(np.argmax(diff))
            where = (sample, j, float(mine[j]), float(theirs[j]))
    if not worst <= SELF_CHECK_RTOL:
        sample, j, mine_j, theirs_j = where
        raise RobotModelError(
            f"the MuJoCo model of {robot.name!r} is not the robot's: at random state {sample} "
            f"the inverse dynamics of joint {robot.joint_names[j]!r} is {mine_j:.10g} N m in "
            f"MuJoCo and {theirs_j:.10g} N m in Pinocchio (relative difference {worst:.3g}, "
            f"accepted {SELF_CHECK_RTOL:g}). The MuJoCo plant compiles the URDF file "
            f"{robot.urdf_path}; a robot edited in Python (with_payload, scale_inertias, ...) "
            "is not in that file: write the edited model to a URDF and load it, or use "
            "pd-ilc's own simulator for it",
            source=robot.source,
        )
    return worst


__all__ = ["SELF_CHECK_RTOL", "CompiledRobot", "compile_robot", "import_mujoco"]
