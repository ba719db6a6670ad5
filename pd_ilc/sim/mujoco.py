"""A second, independent engine: the robot's URDF compiled into MuJoCo (:class:`MujocoPlant`).

The URDF file behind a :class:`~pd_ilc.model.robot.RobotModel` is compiled into MuJoCo
(the optional extra ``pd-ilc[mujoco]``, the official ``mujoco`` package) as the same rigid
bodies pd-ilc's simulator steps: every ``<visual>`` and ``<collision>`` element is removed
(MuJoCo cannot read Collada meshes, and contacts play no part), so is ``<dynamics>``
(Pinocchio's ABA ignores damping and friction), ``<mimic>`` too; contacts, joint limits and
all constraints are disabled, there is no armature, and gravity is Pinocchio's. A joint the
robot locks becomes a fixed joint at its locked value (its origin turned or moved along its
axis). At compile time MuJoCo's inverse dynamics (``mj_inverse``) is compared with
Pinocchio's RNEA at seeded random states, so a plant edited in Python (a payload, scaled
inertias), which is not in the URDF file, is refused instead of silently simulated as the
file.

The closed loop is pd-ilc's (:class:`~pd_ilc.sim.prepare.PreparedTrial`): the applied
torque ``tau = clip(c(t) - Kp q - Kd q', -limit, limit)``, ``c = Kp qd + Kd qd' + g`` with
``g`` (feedforward and measurement noise) linearly interpolated on the grid, and the
dynamics see ``tau - Ta(t)``. It is applied in MuJoCo's control callback, which MuJoCo calls
at every stage of its integrator (RK4: at t, t + h/2, t + h/2, t + h with that stage's
state), so RK4 integrates the continuous closed loop, not a zero-order hold. ``c`` and
``Ta`` are precomputed on the half steps. MuJoCo's integrators step with a fixed step
``h = dt / substeps``; there is no error estimate (``max_error_ratio`` is 0.0).

The callback is global to the process (``mujoco.set_mjcb_control``): a plant runs its trials
one after the other and is not thread-safe; ``run`` restores the previous callback.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import FloatArray, check_argument, positive_int, shown
from ..errors import ArgumentTypeError, ConfigError, DivergenceError, RobotModelError
from ..model.robot import RobotModel
from ..model.urdf_sources import read_urdf_xml
from . import integrators
from .prepare import PreparedTrial, trial_result
from .result import TrialResult, check_grid

#: MuJoCo's integrators by the names :class:`MujocoPlant` accepts.
INTEGRATORS = {
    "RK4": "mjINT_RK4",
    "Euler": "mjINT_EULER",
    "implicitfast": "mjINT_IMPLICITFAST",
    "implicit": "mjINT_IMPLICIT",
}
#: MuJoCo steps per grid interval by default (RK4; see :class:`MujocoPlant`).
DEFAULT_SUBSTEPS = 4
#: Largest relative difference of mj_inverse and pin.rnea the compile-time check accepts.
SELF_CHECK_RTOL = 1e-8
#: Largest relative spread of a grid's steps accepted as uniform.
UNIFORM_RTOL = 1e-6
# Grid intervals whose half-step inputs are precomputed at once (bounds the memory).
_BLOCK = 256
# Off: contacts, limits, every constraint, passive forces, and the reset to qpos0 after a
# bad state (reported as a divergence instead).
_DISABLED = "CONTACT CONSTRAINT LIMIT EQUALITY FRICTIONLOSS SPRING DAMPER AUTORESET"
_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_INERTIA")
_INSTALL_HINT = 'pip install "pd-ilc[mujoco]"'


def import_mujoco() -> Any:
    """The ``mujoco`` module, imported on first use.

    Raises:
        ConfigError: it is not installed (the message gives the install command).
    """
    try:
        import mujoco
    except ImportError as exc:
        raise ConfigError(
            f"the MuJoCo plant needs the mujoco package, which is not installed: "
            f"{_INSTALL_HINT} (or pip install mujoco)",
            name="mujoco",
            value=None,
        ) from exc
    return mujoco


def mujoco_urdf(robot: RobotModel) -> str:
    """The robot's URDF as MuJoCo compiles it (the module docstring says what changes).

    Raises:
        RobotModelError: the robot has no URDF file, or locks a joint that is not
            revolute, continuous or prismatic.
    """
    if robot.urdf_path is None:
        raise RobotModelError(
            f"robot {robot.name!r} has no URDF file (urdf_path is None); the MuJoCo plant "
            "compiles the URDF file, so load the robot with load_robot(path)",
            source=robot.source,
        )
    root, _ = read_urdf_xml(Path(robot.urdf_path))
    for parent in root.iter():
        for child in list(parent):
            if child.tag in ("visual", "collision", "dynamics", "mimic"):
                parent.remove(child)
    joints = {j.get("name"): j for j in root.iter("joint") if j.get("type") is not None}
    for name, values in robot.locked_joints:
        if name not in joints:
            raise RobotModelError(
                f"robot {robot.name!r} locks joint {name!r}, which its URDF {robot.urdf_path} "
                "no longer has; load the robot again from the file",
                source=robot.source,
            )
        _fix_joint(joints[name], values, robot.source)
    for old in root.findall("mujoco"):
        root.remove(old)
    compiler = ET.SubElement(ET.SubElement(root, "mujoco"), "compiler")
    compiler.set("discardvisual", "true")
    compiler.set("fusestatic", "false")
    return ET.tostring(root, encoding="unicode")


def _floats(text: str | None, default: tuple[float, float, float]) -> FloatArray:
    return np.array([float(x) for x in text.split()] if text else default, dtype=np.float64)


def _fix_joint(joint: ET.Element, values: tuple[float, ...], source: str) -> None:
    """Make a locked joint fixed at ``values``: its origin turned/moved along its axis."""
    kind = joint.get("type")
    if kind not in ("revolute", "continuous", "prismatic") or len(values) != 1:
        raise RobotModelError(
            f"locked joint {joint.get('name')!r} of {source} is of type {kind!r}: the MuJoCo "
            "plant fixes locked revolute, continuous and prismatic joints only; make it "
            "'fixed' in the URDF at the pose it is locked at",
            source=source,
        )
    axis_el = joint.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0))
    axis = axis / np.linalg.norm(axis)
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
    rotation = np.asarray(pin.rpy.rpyToMatrix(_floats(origin.get("rpy"), (0.0, 0.0, 0.0))))
    if kind == "prismatic":
        xyz = xyz + rotation @ (axis * values[0])
    else:
        rotation = rotation @ np.asarray(pin.exp3(axis * values[0]))
    rpy = np.asarray(pin.rpy.matrixToRpy(rotation))
    origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
    origin.set("rpy", " ".join(repr(float(x)) for x in rpy))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "calibration", "safety_controller"):
        for child in joint.findall(tag):
            joint.remove(child)


@dataclass(frozen=True)
class CompiledRobot:
    """The robot in MuJoCo, and where pd-ilc's joints are in it.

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
        ConfigError: mujoco is not installed.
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
        model = mujoco.MjModel.from_xml_string(mujoco_urdf(robot))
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
    names = robot.joint_names
    found = [str(model.joint(i).name) for i in range(model.njnt)]
    if model.nv != robot.nv or sorted(found) != sorted(names):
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
    return CompiledRobot(model, qpos, dof, identity, worst)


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
        theirs = robot.inverse_dynamics(q, v, a)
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


class _Control:
    """The trial's PD law plus feedforward as MuJoCo's control callback (at every stage).

    ``callback`` is a closure over ``data``'s arrays (per stage: two copies, a product, a
    clip); ``load`` hands it the inputs of the next block of half steps.
    """

    def __init__(
        self, tr: PreparedTrial, compiled: CompiledRobot, data: Any, t0: float, half: float
    ) -> None:
        nv, limit = tr.kp.shape[0], tr.limit
        gains = np.hstack([tr.kp, tr.kd])  # tau = c - [Kp Kd] (q, q')
        y = np.empty(2 * nv)
        qpos, qvel, force = data.qpos, data.qvel, data.qfrc_applied
        whole = slice(None)  # views, cheaper than index arrays, when the orders agree
        sel = whole if compiled.identity else compiled.qpos
        dsel = whole if compiled.identity else compiled.dof
        high = np.full(nv, np.inf) if limit is None else limit
        low = -high
        inv_half = 1.0 / half
        dot, sub, minimum, maximum = np.dot, np.subtract, np.minimum, np.maximum
        base = 0
        c = ta = u = np.zeros((1, nv))
        tau = np.empty(nv)

        def load(first: int, c_new: FloatArray, ta_new: FloatArray) -> None:
            nonlocal base, c, ta, u
            base, c, ta, u = first, c_new, ta_new, c_new - ta_new

        def free(model: Any, d: Any) -> None:  # identity map, no torque limit
            i = int((d.time - t0) * inv_half + 0.5) - base
            y[:nv] = qpos
            y[nv:] = qvel
            sub(u[i], dot(gains, y), out=force)

        def general(model: Any, d: Any) -> None:
            i = int((d.time - t0) * inv_half + 0.5) - base
            y[:nv] = qpos[sel]
            y[nv:] = qvel[dsel]
            sub(c[i], dot(gains, y), out=tau)
            minimum(maximum(tau, low, out=tau), high, out=tau)
            force[dsel] = tau - ta[i]

        self.load = load
        self.callback = free if compiled.identity and limit is None else general


@dataclass(frozen=True)
class MujocoPlant:
    """The robot's URDF in MuJoCo, stepped by MuJoCo's integrator: a second engine.

    Satisfies :class:`pd_ilc.sim.plant.Plant`. With RK4 the difference to the exact trial
    falls as ``h**4`` (``h = dt / substeps``). Measured with the default 4 substeps of a
    1 ms grid against RODAS3 at rtol 1e-9 to 1e-11: max |e| agrees to 1e-9 relative and q
    to 5e-8 of max |e| on the paper arm at gains 210 and 2100 and on the UR5 at its default
    gains; one substep (h = 1 ms) is unstable on the paper arm at 2100. ``"Euler"``,
    ``"implicitfast"`` and ``"implicit"`` are first order here: MuJoCo's implicit
    integrators treat only actuator and damping forces implicitly, and the PD law enters as
    an applied force. Not thread-safe: the control and warning callbacks are global.

    Attributes:
        robot: the robot; its URDF file (``robot.urdf_path``) is what MuJoCo compiles.
        substeps: MuJoCo steps per grid interval (timestep ``dt / substeps``).
        integrator: MuJoCo's integrator, one of :data:`INTEGRATORS`.
    """

    robot: RobotModel
    substeps: int = DEFAULT_SUBSTEPS
    integrator: str = "RK4"

    def __post_init__(self) -> None:
        check_argument(self.robot, "robot")
        object.__setattr__(self, "substeps", positive_int(self.substeps, "substeps"))
        if not isinstance(self.integrator, str):
            raise ArgumentTypeError(
                f"integrator must be one of MuJoCo's {list(INTEGRATORS)}, got "
                f"{shown(self.integrator)}",
                name="integrator",
                value=self.integrator,
                expected=f"one of {list(INTEGRATORS)}",
            )
        if self.integrator not in INTEGRATORS:
            raise ConfigError(
                f"integrator must be one of MuJoCo's {list(INTEGRATORS)}, got {self.integrator!r}",
                name="integrator",
                value=self.integrator,
            )
        if self.robot.urdf_path is None:
            mujoco_urdf(self.robot)  # raises, naming the fix

    @cached_property
    def compiled(self) -> CompiledRobot:
        """The compiled and checked model (built on first use, once per plant)."""
        return compile_robot(self.robot)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("compiled", None)  # rebuilt where it is unpickled
        return state

    def run(
        self,
        grid: FloatArray,
        trials: Sequence[PreparedTrial],
        settings: object = None,
        threads: int = 1,
    ) -> list[TrialResult | DivergenceError]:
        """Run the trials one after the other in MuJoCo.

        Args:
            grid: (n_steps,) uniform output grid [s].
            trials: the trials' prepared inputs (on ``grid``).
            settings: ignored (pd-ilc's integrator settings; MuJoCo steps with its own).
            threads: ignored (the control callback is global to the process).

        Returns:
            One outcome per trial: the recorded trial (``max_error_ratio`` 0.0: MuJoCo has
            no error estimate), or the :class:`~pd_ilc.errors.DivergenceError` that stopped
            it; the others go on.

        Raises:
            ConfigError: the grid is not uniform, or mujoco is not installed.
            RobotModelError: the URDF does not compile or does not match the robot.
        """
        mujoco = import_mujoco()
        grid = check_grid(grid)
        steps = np.diff(grid)
        dt = float(steps.mean())
        if float(np.abs(steps - dt).max()) > UNIFORM_RTOL * dt:
            raise ConfigError(
                f"the MuJoCo plant steps a uniform grid (dt / substeps per step), but the grid's "
                f"steps range from {steps.min():.6g} to {steps.max():.6g} s; use a uniform "
                "grid (time_grid(duration, dt))",
                name="grid",
                value=grid,
            )
        compiled = self.compiled
        compiled.model.opt.timestep = dt / self.substeps
        compiled.model.opt.integrator = int(
            getattr(mujoco.mjtIntegrator, INTEGRATORS[self.integrator])
        )
        data = mujoco.MjData(compiled.model)
        said: list[str] = []  # MuJoCo's warnings, kept for the divergence they explain
        previous = mujoco.get_mjcb_control(), mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(said.append)
        try:
            with np.errstate(all="ignore"):  # a run-away trial is reported, not warned about
                return [self._run_one(mujoco, data, grid, dt, tr, said) for tr in trials]
        finally:
            mujoco.set_mjcb_control(previous[0])
            mujoco.set_mju_user_warning(previous[1])

    def _run_one(
        self,
        mujoco: Any,
        data: Any,
        grid: FloatArray,
        dt: float,
        tr: PreparedTrial,
        said: list[str],
    ) -> TrialResult | DivergenceError:
        compiled, s = self.compiled, self.substeps
        nv, n = self.robot.nv, grid.size
        mujoco.mj_resetData(compiled.model, data)
        said.clear()
        data.time = float(grid[0])
        data.qpos[compiled.qpos] = tr.y0[:nv]
        data.qvel[compiled.dof] = tr.y0[nv:]
        half = dt / (2 * s)
        control = _Control(tr, compiled, data, float(grid[0]), half)
        mujoco.set_mjcb_control(control.callback)
        states = np.empty((n, 2 * nv))
        states[0] = tr.y0
        qsel, dsel = compiled.qpos, compiled.dof
        sane = integrators.SANE_RANGE
        warnings = [(w, int(getattr(mujoco.mjtWarning, w))) for w in _WARNINGS]
        for k0 in range(0, n - 1, _BLOCK):
            k1 = min(k0 + _BLOCK, n - 1)
            j = np.arange(2 * s * k0, 2 * s * k1 + 1)
            c, ta = tr.forcing.exogenous(grid[0] + j * half)
            control.load(2 * s * k0, c, ta)
            for k in range(k0, k1):
                mujoco.mj_step(compiled.model, data, s)
                states[k + 1, :nv] = data.qpos[qsel]
                states[k + 1, nv:] = data.qvel[dsel]
            block = states[k0 + 1 : k1 + 1]
            err = np.abs(tr.forcing.qd[k0 + 1 : k1 + 1] - block[:, :nv]).max(axis=1)
            vel = np.abs(block[:, nv:]).max(axis=1)
            ok = (err < sane.max_error) & (vel < sane.max_velocity)
            warned = [name for name, w in warnings if data.warning[w].number > 0]
            if not ok.all() or warned:
                i = int(np.argmin(ok)) if not ok.all() else k1 - k0 - 1
                why = f"{', '.join(warned)}: {said[0]}" if said else ", ".join(warned)
                return self._divergence(float(grid[k0 + 1 + i]), err[i], vel[i], why, dt)
        return trial_result(grid, tr, states, (n - 1) * s, 0.0)

    def _divergence(
        self, time: float, err: float, vel: float, warned: str, dt: float
    ) -> DivergenceError:
        h = dt / self.substeps
        said = f"; MuJoCo warned {warned}" if warned else ""
        return DivergenceError(
            f"the closed loop diverged in MuJoCo at t = {time:.4g} s (|e| max {err:.3g}, "
            f"|q'| max {vel:.3g}{said}) with {self.integrator} steps of {h:.3g} s: lower the "
            "gains or the schedule, check the feedforward and disturbance, or, if pd-ilc's "
            "simulator runs the same trial, take more substeps (a fixed-step explicit "
            "integrator is unstable on a stiff loop)",
            cause="control",
            time=time,
        )

    def describe(self) -> dict[str, Any]:
        """``{"engine": "mujoco", "mujoco_version", "integrator", "substeps", "robot", ...}``."""
        return {
            "engine": "mujoco",
            "mujoco_version": str(import_mujoco().__version__),
            "integrator": self.integrator,
            "substeps": self.substeps,
            "robot": self.robot.name,
            "source": self.robot.source,
        }


__all__ = [
    "DEFAULT_SUBSTEPS",
    "INTEGRATORS",
    "CompiledRobot",
    "MujocoPlant",
    "compile_robot",
    "import_mujoco",
    "mujoco_urdf",
]
