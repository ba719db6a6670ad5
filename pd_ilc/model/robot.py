"""Robot model: a URDF loaded into Pinocchio, and the dynamics the rest of pd-ilc needs.

All dynamics come from Pinocchio (ABA, RNEA, CRBA, Coriolis matrix, generalized gravity);
pd-ilc writes none by hand.

Coordinates: pd-ilc works in *joint coordinates* ``theta`` of size ``nv`` (one angle [rad]
or displacement [m] per degree of freedom). For arms whose joints are all revolute or
prismatic, Pinocchio's configuration ``q`` (size ``nq``) is ``theta`` itself; for continuous
joints (``nq = 2`` per joint, ``(cos, sin)``) the configuration is
``pin.integrate(model, neutral, theta)``, so errors ``theta_d - theta`` are differences in
the tangent space and never differences of configurations.

The URDF file behind a name or path is found by :mod:`pd_ilc.model.urdf_sources` (whose
public names are importable from here too).

Joint friction (:class:`~pd_ilc.model.friction.JointFriction`) is part of the model when
:attr:`RobotModel.friction` is set: the dynamics here, the simulators, the lifted model and
the linearisation all add its torque ``tau_f(q')`` to the joint torque. Without it (None,
the default) the dynamics are the URDF's rigid bodies alone.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._arguments import check_argument
from .._validation import FloatArray, as_float_array, frozen
from ..errors import ConfigError, RobotModelError
from .friction import JointFriction
from .urdf_checks import (
    captured_c_stderr,
    check_model_physics,
    check_urdf_physics,
    compare_masses,
)
from .urdf_sources import (
    BUNDLED_ROBOTS,
    bundled_urdf_path,
    read_urdf_xml,
    resolve_package_path,
    resolve_source,
)

__all__ = [
    "BUNDLED_ROBOTS",
    "RobotModel",
    "bundled_urdf_path",
    "load_robot",
    "resolve_package_path",
]

#: Joint models pd-ilc can drive: one degree of freedom each, commutative, so that the
#: tangent-space coordinates integrate exactly (q = integrate(neutral, theta)). The C++
#: kernel rebuilds each by its index here (pd_ilc.sim.kernel.JOINT_CODES).
SUPPORTED_JOINTS = (
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
)


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A fixed-base manipulator loaded in Pinocchio.

    Attributes:
        model: the Pinocchio model (do not modify it; build a new RobotModel instead).
        name: a short name (the bundled name, or the URDF's robot name).
        source: where it came from (a path or a name), for provenance in results.
        urdf_path: the URDF file the model was built from (for viewers), if any.
        package_dirs: folders that resolve the URDF's ``package://NAME/...`` mesh paths
            (``package://NAME/rest`` is ``DIR/NAME/rest`` for one of them).
        locked_joints: joints of the URDF that are not controlled, with the joint
            coordinates [rad or m] they are locked at (a reduced model), as
            ``((name, (value, ...)), ...)``.
        full_model: the Pinocchio model of the whole URDF when joints are locked, else None.
        reference_configuration: (full_model.nq,) configuration of ``full_model`` that
            holds the locked joints' values, else None.
        friction: the joints' friction, added to the torque in every dynamics computation;
            None: none (the URDF's rigid bodies alone).
    """

    model: pin.Model
    name: str
    source: str
    urdf_path: str | None = None
    package_dirs: tuple[str, ...] = ()
    locked_joints: tuple[tuple[str, tuple[float, ...]], ...] = ()
    full_model: pin.Model | None = field(default=None, repr=False)
    reference_configuration: FloatArray | None = field(default=None, repr=False)
    # Out of the repr: the provenance records it only when set (pd_ilc.ilc.provenance).
    friction: JointFriction | None = field(default=None, repr=False)
    data: pin.Data = field(init=False, repr=False)
    _identity_config: bool = field(init=False, repr=False)
    _neutral: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        check_argument(self.model, "model")
        if self.model.nv == 0:
            raise RobotModelError(
                f"robot {self.name!r} has no degree of freedom to control", source=self.source
            )
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            kind = joint.shortname()
            if kind not in SUPPORTED_JOINTS:
                joint_name = self.model.names[joint_id]
                hint = (
                    "it is a floating base: pd-ilc drives fixed-base arms only; fix the base "
                    "(make the URDF's root joint 'fixed', or load_robot(..., fixed_base=True) "
                    "for an example-robot-data robot whose loader adds a free-flyer), or lock "
                    "it (load_robot(..., locked={...}))"
                    if kind == "JointModelFreeFlyer"
                    else "lock it with load_robot(..., locked={"
                    f"{str(joint_name)!r}: value}}), or replace it by revolute/prismatic joints"
                )
                raise RobotModelError(
                    f"joint {joint_name!r} of {self.source} is of type {kind}, which pd-ilc "
                    f"cannot drive; {hint}; supported: revolute, continuous, prismatic",
                    source=self.source,
                )
        check_model_physics(self.model, self.source)
        dirs = self.package_dirs
        check_argument(dirs, "package_dirs")
        object.__setattr__(self, "package_dirs", tuple(str(d) for d in dirs))
        if self.friction is not None:
            check_argument(self.friction, "friction")
            if self.friction.nv != self.model.nv:
                raise ConfigError(
                    f"robot {self.name!r} has {self.model.nv} joints but the friction gives "
                    f"{self.friction.nv} values of each; give one viscous and one coulomb "
                    "value per controlled joint",
                    name="friction",
                    value=self.friction.nv,
                )
        if self.reference_configuration is not None:
            ref = as_float_array(self.reference_configuration, "reference_configuration")
            object.__setattr__(self, "reference_configuration", frozen(ref))
        object.__setattr__(self, "data", self.model.createData())
        object.__setattr__(self, "_identity_config", self.model.nq == self.model.nv)
        object.__setattr__(self, "_neutral", frozen(np.array(pin.neutral(self.model))))

    # -- sizes and names -------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of degrees of freedom (size of theta, velocities and torques)."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints, in the order of theta."""
        return tuple(str(n) for n in list(self.model.names)[1:])

    @property
    def effort_limit(self) -> FloatArray:
        """Effort limits from the URDF [N m or N], (nv,)."""
        return np.array(self.model.effortLimit, dtype=np.float64)

    @property
    def velocity_limit(self) -> FloatArray:
        """Velocity limits from the URDF [rad/s or m/s], (nv,)."""
        return np.array(self.model.velocityLimit, dtype=np.float64)

    @property
    def position_limits(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper joint-coordinate limits, each (nv,); +-inf for continuous."""
        lower = np.full(self.nv, -np.inf)
        upper = np.full(self.nv, np.inf)
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            if joint.nq == joint.nv:
                lower[joint.idx_v] = self.model.lowerPositionLimit[joint.idx_q]
                upper[joint.idx_v] = self.model.upperPositionLimit[joint.idx_q]
        return lower, upper

    # -- coordinates -----------------------------------------------------------------
    def configuration(self, theta: FloatArray) -> FloatArray:
        """Pinocchio configuration q (nq,) of joint coordinates theta (nv,)."""
        if self._identity_config:
            return theta
        return np.asarray(pin.integrate(self.model, self._neutral, theta))

    def full_configuration(self, theta: FloatArray) -> FloatArray:
        """Configuration of the whole URDF (locked joints at their values), for viewers.

        Args:
            theta: (nv,) joint coordinates of the controlled joints.

        Returns:
            (full_model.nq,) configuration, or ``configuration(theta)`` when nothing is
            locked.
        """
        q = self.configuration(np.asarray(theta, dtype=np.float64))
        if self.full_model is None or self.reference_configuration is None:
            return q
        full = np.array(self.reference_configuration)
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            full_joint = self.full_model.joints[
                self.full_model.getJointId(self.model.names[joint_id])
            ]
            full[full_joint.idx_q : full_joint.idx_q + joint.nq] = q[
                joint.idx_q : joint.idx_q + joint.nq
            ]
        return full

    def difference(self, theta_a: FloatArray, theta_b: FloatArray) -> FloatArray:
        """Tangent-space difference ``q_b - q_a`` (pin.difference) of joint coordinates, (nv,)."""
        return np.asarray(
            pin.difference(self.model, self.configuration(theta_a), self.configuration(theta_b))
        )

    # -- dynamics (all from Pinocchio) -----------------------------------------------
    def mass_matrix(self, theta: FloatArray) -> FloatArray:
        """Joint-space inertia D(theta) = M(q) [kg m^2], (nv, nv), symmetric."""
        m = np.array(pin.crba(self.model, self.data, self.configuration(theta)))
        # Pinocchio 2 filled only the upper triangle; symmetrise so both versions agree.
        return np.triu(m) + np.triu(m, 1).T

    def coriolis_matrix(self, theta: FloatArray, dtheta: FloatArray) -> FloatArray:
        """Coriolis/centrifugal matrix C(theta, theta') with D' - 2C skew, (nv, nv)."""
        q = self.configuration(theta)
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, q, dtheta))

    def gravity(self, theta: FloatArray) -> FloatArray:
        """Generalized gravity G(theta) [N m], (nv,)."""
        q = self.configuration(theta)
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q))

    def friction_torque(self, dtheta: FloatArray) -> FloatArray:
        """The friction torque tau_f(q') [N m], shape of ``dtheta``; zeros without friction."""
        if self.friction is None:
            return np.zeros_like(np.asarray(dtheta, dtype=np.float64))
        return self.friction.torque(dtheta)

    def inverse_dynamics(
        self, theta: FloatArray, dtheta: FloatArray, ddtheta: FloatArray
    ) -> FloatArray:
        """RNEA: the torque D q'' + C q' + G - tau_f(q') [N m], (nv,)."""
        q = self.configuration(theta)
        tau = np.array(pin.rnea(self.model, self.data, q, dtheta, ddtheta))
        if self.friction is not None:
            tau -= self.friction.torque(dtheta)
        return tau

    def forward_dynamics(
        self, theta: FloatArray, dtheta: FloatArray, tau: FloatArray
    ) -> FloatArray:
        """ABA: the acceleration q'' [rad/s^2] for torque tau [N m] (plus tau_f), (nv,)."""
        q = self.configuration(theta)
        if self.friction is not None:
            tau = np.asarray(tau, dtype=np.float64) + self.friction.torque(dtheta)
        return np.array(pin.aba(self.model, self.data, q, dtheta, tau))

    def inverse_dynamics_trajectory(
        self, theta: FloatArray, dtheta: FloatArray, ddtheta: FloatArray
    ) -> FloatArray:
        """RNEA along a sampled trajectory; inputs and output (n_steps, nv)."""
        return np.stack(
            [
                self.inverse_dynamics(a, b, c)
                for a, b, c in zip(theta, dtheta, ddtheta, strict=True)
            ]
        )

    def energy(self, theta: FloatArray, dtheta: FloatArray) -> tuple[float, float]:
        """Kinetic and potential energy [J] from Pinocchio."""
        q = self.configuration(theta)
        kinetic = float(pin.computeKineticEnergy(self.model, self.data, q, dtheta))
        potential = float(pin.computePotentialEnergy(self.model, self.data, q))
        return kinetic, potential


def _locked_reference(
    model: pin.Model,
    joints: Sequence[str] | None,
    locked: Mapping[str, float | Sequence[float]] | None,
    text: str,
) -> tuple[list[int], FloatArray, tuple[tuple[str, tuple[float, ...]], ...]]:
    """Joint ids to lock, the reference configuration, and the locked values."""
    names = [str(n) for n in list(model.names)[1:]]
    locked = dict(locked or {})
    for name in [*(joints or []), *locked]:
        if name not in names:
            raise RobotModelError(
                f"robot {text} has no joint {name!r}; its joints are {names}", source=text
            )
    if joints is not None:
        if len(set(joints)) != len(joints):
            raise RobotModelError(f"joints {list(joints)} name a joint twice", source=text)
        both = sorted(set(joints) & set(locked))
        if both:
            raise RobotModelError(
                f"joints {both} are both controlled (joints=) and locked (locked=); "
                "choose one for each",
                source=text,
            )
        to_lock = [n for n in names if n not in joints]
    else:
        to_lock = [n for n in names if n in locked]
    theta = np.zeros(model.nv)
    values: list[tuple[str, tuple[float, ...]]] = []
    for name in to_lock:
        joint = model.joints[model.getJointId(name)]
        try:
            value = locked.get(name, np.zeros(joint.nv))
            raw = np.atleast_1d(np.asarray(value, dtype=np.float64))
        except (TypeError, ValueError):
            raw = np.full(joint.nv + 1, np.nan)  # reported below, as a wrong value
        if raw.shape != (joint.nv,) or not np.all(np.isfinite(raw)):
            raise RobotModelError(
                f"locked value of joint {name!r} must be {joint.nv} finite number(s) "
                f"(joint coordinates [rad or m]), got {locked.get(name)!r}",
                source=text,
            )
        theta[joint.idx_v : joint.idx_v + joint.nv] = raw
        values.append((name, tuple(float(x) for x in raw)))
    reference = np.asarray(pin.integrate(model, pin.neutral(model), theta), dtype=np.float64)
    ids = [int(model.getJointId(n)) for n in to_lock]
    return ids, reference, tuple(values)


def _build_quietly(path: Path, source: str) -> tuple[pin.Model, str]:
    """Pinocchio's model of a URDF, and what urdfdom printed (kept off the terminal)."""
    error: Exception | None = None
    model: pin.Model | None = None
    with captured_c_stderr() as said:
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            error = exc
    told = said[0] if said else ""
    if model is None:
        detail = f"; urdfdom said: {told}" if told else ""
        raise RobotModelError(
            f"Pinocchio cannot build a model from {path}: {error}{detail}", source=source
        ) from error
    return model, told


def _check_mimic(
    model: pin.Model, mimic: Mapping[str, str], lock_ids: Sequence[int], source: str
) -> None:
    """Refuse a controlled joint that mimics another: pd-ilc does not model the coupling."""
    locked = {str(model.names[i]) for i in lock_ids}
    for joint, leader in mimic.items():
        if joint in locked or not model.existJointName(joint):
            continue
        raise RobotModelError(
            f"joint {joint!r} of {source} mimics joint {leader!r} (<mimic>), which pd-ilc "
            "does not model: it would drive the two independently; lock it "
            f"(load_robot(..., locked={{{joint!r}: value}}), or joints=[...] without it), or "
            "remove the <mimic> element to control it as a joint of its own",
            source=source,
        )


def load_robot(
    source: str | Path,
    *,
    gravity: float | None = None,
    joints: Sequence[str] | None = None,
    locked: Mapping[str, float | Sequence[float]] | None = None,
    fixed_base: bool = False,
    package_dirs: Sequence[str | Path] | None = None,
    friction: JointFriction | str | None = None,
) -> RobotModel:
    """Load a fixed-base robot from a URDF path, a bundled name or an example-robot-data name.

    Args:
        source: a path to a ``.urdf`` file (``package://`` meshes are resolved against the
            folders above it, see :attr:`RobotModel.package_dirs`), a bundled name
            (``"paper"``, ``"paper-textbook"``), or an example-robot-data name (``"ur5"``,
            ``"panda"``, ``"kinova"``, ``"z1"``, ``"xarm7"``, ...).
        gravity: magnitude g [m/s^2] of gravity along -z; default Pinocchio's 9.81.
        joints: the joints to control, by URDF name; every other joint is locked (a
            Pinocchio reduced model). Default: all joints not in ``locked``. theta follows
            the URDF's (Pinocchio's) joint order, whatever the order given here.
        locked: joint name -> the joint coordinate(s) [rad or m] it is locked at; joints
            locked without a value here stay at 0 (Pinocchio's neutral configuration).
        fixed_base: example-robot-data robots whose loader adds a free-flyer root (e.g.
            ``so100``) raise RobotModelError unless this is True; then the base is bolted to
            the world, as the URDF itself describes it.
        package_dirs: extra folders for ``package://`` paths (searched first).
        friction: the joints' friction: a :class:`~pd_ilc.model.friction.JointFriction`
            (one value per controlled joint), ``"urdf"`` for the URDF's ``<dynamics
            damping friction>`` of the controlled joints (viscous [N m s/rad] and Coulomb
            [N m], smoothed with the default velocity scale), or None (default) for none;
            the URDF's values are taken only when asked, so that a URDF with small values
            does not change the dynamics unasked.

    Returns:
        The robot.

    Raises:
        RobotFileNotFoundError: no such file or robot name.
        RobotModelError: the file is not a valid URDF, the base floats, a joint name is
            unknown, or a controlled joint is of a type pd-ilc cannot drive (the message
            names the joint and the fix).
        ConfigError: ``friction`` is neither a JointFriction, ``"urdf"`` nor None, or does
            not have one value per controlled joint.
    """
    if friction is not None and not isinstance(friction, JointFriction) and friction != "urdf":
        raise ConfigError(
            f"friction must be a JointFriction, 'urdf' (the URDF's <dynamics damping "
            f"friction>) or None, got {friction!r}",
            name="friction",
            value=friction,
        )
    if not isinstance(source, (str, os.PathLike)):
        raise RobotModelError(
            f"load_robot needs a robot: a URDF path, a bundled name {sorted(BUNDLED_ROBOTS)} or "
            f"an example-robot-data name (e.g. 'ur5'), got {source!r} "
            f"({type(source).__name__})",
            source=repr(source),
        )
    if locked is not None and not isinstance(locked, Mapping):
        raise RobotModelError(
            f"locked must map joint names to the values they are locked at, e.g. "
            f"locked={{'joint2': 0.0}}, got {locked!r} ({type(locked).__name__}); to lock "
            "joints at 0, give locked={name: 0.0 for name in names}, or list the joints to "
            "control with joints=[...]",
            source=str(source),
        )
    if joints is not None and (
        isinstance(joints, str) or not all(isinstance(n, str) for n in joints)
    ):
        raise RobotModelError(
            f"joints must be a list of joint names, e.g. joints=['joint1'], got {joints!r}",
            source=str(source),
        )
    text = str(source)
    resolved = resolve_source(source)
    if resolved.free_flyer and not fixed_base:
        raise RobotModelError(
            f"example-robot-data robot {text!r} has a floating base: its loader adds a "
            "free-flyer root joint 'root_joint' (JointModelFreeFlyer), and pd-ilc drives "
            "fixed-base arms only; pass fixed_base=True (experiment file: fixed_base = true) "
            "to bolt its base to the world, or choose a fixed-base arm",
            source=text,
        )
    path = resolved.path
    root, xml_text = read_urdf_xml(path)
    robot_name = str(root.get("name", path.stem))
    facts = check_urdf_physics(root, xml_text, path)
    full, said = _build_quietly(path, text)
    compare_masses(full, facts, text, said)
    if said:  # urdfdom's remarks on a model that passed every check: keep them
        print(f"pd-ilc: urdfdom, loading {path}: {said}", file=sys.stderr)
    if gravity is not None:
        g = float(gravity)
        if not np.isfinite(g) or g < 0:
            raise RobotModelError(
                f"gravity must be a finite magnitude >= 0 [m/s^2], got {gravity!r}", source=text
            )
        full.gravity.linear = np.array([0.0, 0.0, -g])
    lock_ids, reference, values = _locked_reference(full, joints, locked, text)
    _check_mimic(full, facts.mimic, lock_ids, text)
    if lock_ids:
        model = pin.buildReducedModel(full, lock_ids, reference)
        model.gravity = full.gravity
    else:
        model = full
    dirs = tuple(str(Path(d)) for d in (package_dirs or ())) + resolved.package_dirs
    if friction == "urdf":
        friction = JointFriction(np.array(model.damping), np.array(model.friction))
    return RobotModel(
        model=model,
        name=resolved.name or robot_name,
        source=text,
        urdf_path=str(path),
        package_dirs=tuple(dict.fromkeys(dirs)),
        locked_joints=values,
        full_model=full if lock_ids else None,
        reference_configuration=reference if lock_ids else None,
        friction=friction if isinstance(friction, JointFriction) else None,
    )
