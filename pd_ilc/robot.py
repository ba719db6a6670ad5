"""Robot model: a URDF loaded into Pinocchio, and the dynamics the rest of pd-ilc needs.

All dynamics come from Pinocchio (ABA, RNEA, CRBA, Coriolis matrix, generalized gravity);
pd-ilc writes none by hand.

Coordinates: pd-ilc works in *joint coordinates* ``theta`` of size ``nv`` (one angle [rad]
or displacement [m] per degree of freedom). For arms whose joints are all revolute or
prismatic, Pinocchio's configuration ``q`` (size ``nq``) is ``theta`` itself; for continuous
joints (``nq = 2`` per joint, ``(cos, sin)``) the configuration is
``pin.integrate(model, neutral, theta)``, so errors ``theta_d - theta`` are differences in
the tangent space and never differences of configurations.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ._validation import FloatArray, frozen
from .errors import RobotFileNotFoundError, RobotModelError

#: Bundled robots: name -> URDF file in ``urdf/``.
BUNDLED_ROBOTS: dict[str, str] = {
    "paper": "paper_two_link.urdf",
    "paper-textbook": "paper_two_link_textbook.urdf",
}

# Joint models pd-ilc can drive: one degree of freedom each, commutative, so that the
# tangent-space coordinates integrate exactly (q = integrate(neutral, theta)).
_SUPPORTED_JOINTS = (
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


def bundled_urdf_path(name: str) -> Path:
    """Path of a bundled URDF by robot name (``"paper"``, ``"paper-textbook"``).

    Raises:
        RobotFileNotFoundError: the name is not bundled (the message lists the names).
    """
    if name not in BUNDLED_ROBOTS:
        raise RobotFileNotFoundError(
            f"no bundled robot named {name!r}; bundled robots are {sorted(BUNDLED_ROBOTS)}",
            source=name,
        )
    return Path(str(resources.files("pd_ilc.urdf").joinpath(BUNDLED_ROBOTS[name])))


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A fixed-base manipulator loaded in Pinocchio.

    Attributes:
        model: the Pinocchio model (do not modify it; build a new RobotModel instead).
        name: a short name (the bundled name, or the URDF's robot name).
        source: where it came from (a path or a name), for provenance in results.
    """

    model: pin.Model
    name: str
    source: str
    data: pin.Data = field(init=False, repr=False)
    _identity_config: bool = field(init=False, repr=False)
    _neutral: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.model.nv == 0:
            raise RobotModelError(
                f"robot {self.name!r} has no degree of freedom to control", source=self.source
            )
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            kind = joint.shortname()
            if kind not in _SUPPORTED_JOINTS:
                joint_name = self.model.names[joint_id]
                hint = (
                    "the base is floating: load it as a fixed-base arm"
                    if kind == "JointModelFreeFlyer"
                    else "lock it, or replace it by revolute/prismatic joints"
                )
                raise RobotModelError(
                    f"joint {joint_name!r} of {self.source} is of type {kind}, which pd-ilc "
                    f"cannot drive ({hint}); supported: revolute, continuous, prismatic",
                    source=self.source,
                )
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

    def inverse_dynamics(
        self, theta: FloatArray, dtheta: FloatArray, ddtheta: FloatArray
    ) -> FloatArray:
        """RNEA: the torque D q'' + C q' + G [N m], (nv,)."""
        q = self.configuration(theta)
        return np.array(pin.rnea(self.model, self.data, q, dtheta, ddtheta))

    def forward_dynamics(
        self, theta: FloatArray, dtheta: FloatArray, tau: FloatArray
    ) -> FloatArray:
        """ABA: the acceleration q'' [rad/s^2] for torque tau [N m], (nv,)."""
        q = self.configuration(theta)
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


def _check_xml(path: Path) -> str:
    """Parse the URDF as XML first, so a syntax error reports its line."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotModelError(
            f"cannot read URDF {path}: {exc.strerror}", source=str(path)
        ) from exc
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, column = exc.position
        raise RobotModelError(
            f"URDF {path} is not well-formed XML at line {line}, column {column}: {exc.msg}",
            source=str(path),
        ) from exc
    if root.tag != "robot":
        raise RobotModelError(
            f"URDF {path} has root element <{root.tag}>, expected <robot>", source=str(path)
        )
    return str(root.get("name", path.stem))


def load_robot(source: str | Path, *, gravity: float | None = None) -> RobotModel:
    """Load a robot from a URDF path or a bundled name.

    Args:
        source: a path to a ``.urdf`` file, or a bundled name (``"paper"``,
            ``"paper-textbook"``).
        gravity: magnitude g [m/s^2] of gravity along -z; default Pinocchio's 9.81.

    Returns:
        The robot.

    Raises:
        RobotFileNotFoundError: no such file or bundled name.
        RobotModelError: the file is not a valid URDF, or has a joint pd-ilc cannot drive.
    """
    text = str(source)
    if isinstance(source, str) and source in BUNDLED_ROBOTS:
        path = bundled_urdf_path(source)
        name = source
    else:
        path = Path(source)
        if not path.is_file():
            raise RobotFileNotFoundError(
                f"URDF file {path} does not exist; give a path to a .urdf file or one of the "
                f"bundled names {sorted(BUNDLED_ROBOTS)}",
                source=text,
            )
        name = ""
    robot_name = _check_xml(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(
            f"Pinocchio cannot build a model from {path}: {exc}", source=text
        ) from exc
    if gravity is not None:
        g = float(gravity)
        if not np.isfinite(g) or g < 0:
            raise RobotModelError(
                f"gravity must be a finite magnitude >= 0 [m/s^2], got {gravity!r}", source=text
            )
        model.gravity.linear = np.array([0.0, 0.0, -g])
    return RobotModel(model=model, name=name or robot_name, source=text)
