"""Ranges of identified parameters: one estimate moved within [low, high], the rest held.

An identification (:class:`pd_ilc.ilc.identified.Identification`) gives the arm's
identified robot and, per parameter, an estimate and its standard deviation; its
confidence box (:func:`pd_ilc.analysis.confidence_box.confidence_box`) is a
:class:`~pd_ilc.model.parameter_set.ParameterSet` of the ranges here. Each range moves ONE
identified parameter of the identified robot, away from its estimate, and leaves every
other parameter where the identification put it:

- :class:`InertialParameterRange`: one of a body's ten dynamic parameters
  (:data:`INERTIAL_NAMES`: the mass [kg], the first moment m c [kg m], the rotational
  inertia about the frame's origin [kg m^2], in the frame's axes; Pinocchio's order), of
  a payload at a frame or of a link's body in its joint's frame;
- :class:`FrictionRange`: a joint's viscous [N m s/rad] or Coulomb [N m] coefficient of
  :class:`~pd_ilc.model.friction.JointFriction`.

The ranges apply to the identified robot, the one whose parameters are at their estimates
(:meth:`~pd_ilc.ilc.identified.Identification.robot_model`): at its estimate, a range
changes nothing. Moving one dynamic parameter is linear in Pinocchio's parameters, so the
changes of several ranges of one body add up exactly, in any order.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from .._arguments import check_argument
from .._validation import as_float_array, check_finite, check_shape, real_number
from ..errors import ConfigError, RobotModelError
from .friction import JointFriction
from .parameter_set import ParameterRange
from .plant_changes import _frame_id
from .robot import RobotModel

#: The ten inertial parameters of a body, in Pinocchio's order (``toDynamicParameters``).
INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: Their units.
INERTIAL_UNITS = ("kg", "kg m", "kg m", "kg m", *(["kg m^2"] * 6))
#: The coefficients of joint friction a :class:`FrictionRange` moves, and their units.
FRICTION_UNITS = {"viscous": "N m s/rad", "coulomb": "N m"}


@dataclass(frozen=True, kw_only=True)
class InertialParameterRange(ParameterRange):
    """One dynamic parameter of an identified body, within ``low`` .. ``high``.

    The body is a payload at ``frame``, or a link's body (then ``frame`` is the name of its
    joint, whose frame the parameters are in). At a value, the body is the identified one
    (``body_estimate``) with that one parameter replaced, placed at ``frame`` on the
    frame's joint (Pinocchio's ``placement.act``), in place of the identified body.

    Attributes:
        body: what the body is, for the name: ``"payload"`` or the link's name.
        frame: the frame the parameters are expressed in (the payload's frame, or the
            link's joint).
        parameter: which of :data:`INERTIAL_NAMES`.
        body_estimate: (10,) the body's identified parameters (the value at
            :attr:`nominal` is ``body_estimate[parameter]``).
    """

    kind: ClassVar[str] = "inertial"

    body: str
    frame: str
    parameter: str
    body_estimate: tuple[float, ...]

    def __post_init__(self) -> None:
        check_argument(self.body, "link", "body")
        check_argument(self.frame, "frame")
        if self.parameter not in INERTIAL_NAMES:
            raise ConfigError(
                f"an inertial parameter is one of {list(INERTIAL_NAMES)}, got {self.parameter!r}",
                name="parameter",
                value=self.parameter,
            )
        estimate = check_finite(as_float_array(self.body_estimate, "body_estimate"), "estimate")
        check_shape(estimate, (10,), "body_estimate")
        object.__setattr__(self, "body_estimate", tuple(estimate.tolist()))
        super().__post_init__()
        if self.parameter == "m" and self.low <= 0.0:
            raise ConfigError(
                f"the range of {self.name} reaches {self.low:g} [kg], but a body's mass must "
                "be > 0; start the range above 0 (a narrower confidence box)",
                name=self.name,
                value=(self.low, self.high),
            )

    @property
    def index(self) -> int:
        """The parameter's position among the body's ten."""
        return INERTIAL_NAMES.index(self.parameter)

    @property
    def unit(self) -> str:
        """kg, kg m or kg m^2."""
        return INERTIAL_UNITS[self.index]

    @property
    def target(self) -> str:
        """``"<body>.<parameter>"``, the identification's name of it."""
        return f"{self.body}.{self.parameter}"

    @property
    def nominal(self) -> float:
        """The estimate."""
        return self.body_estimate[self.index]

    def _placement(self, robot: RobotModel) -> tuple[int, pin.SE3]:
        frame = robot.model.frames[_frame_id(robot, self.frame)]
        joint = int(frame.parentJoint)
        if joint == 0:
            raise RobotModelError(
                f"frame {self.frame!r} of {self.name} is fixed to the world, so its body loads "
                "no joint; give the identification's robot",
                source=robot.source,
            )
        return joint, frame.placement

    def check(self, robot: RobotModel) -> None:
        """Raise RobotModelError if the frame does not exist or is fixed to the world."""
        self._placement(robot)

    def apply(self, robot: RobotModel, value: float) -> RobotModel:
        """``robot`` (the identified one) with the parameter at ``value``.

        Raises:
            ConfigError: ``value`` not a finite number, or a mass <= 0.
        """
        value = real_number(value, self.name)
        if not np.isfinite(value) or (self.parameter == "m" and value <= 0.0):
            raise ConfigError(
                f"{self.name} = {value:g} [{self.unit}] is not a physical value",
                name=self.name,
                value=value,
            )
        joint, placement = self._placement(robot)
        estimate = np.array(self.body_estimate)
        moved = estimate.copy()
        moved[self.index] = value
        model = robot.model.copy()
        # The joint's body holds the identified body (and what else the link carries):
        # take the identified one out, put the moved one in, in the dynamic parameters,
        # where a sum of bodies is linear (a difference of pin.Inertia is not defined when
        # nothing else is on the joint: zero mass).
        before = placement.act(pin.Inertia.FromDynamicParameters(estimate))
        after = placement.act(pin.Inertia.FromDynamicParameters(moved))
        total = (
            model.inertias[joint].toDynamicParameters()
            - before.toDynamicParameters()
            + after.toDynamicParameters()
        )
        model.inertias[joint] = pin.Inertia.FromDynamicParameters(total)
        return dataclasses.replace(robot, model=model)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            **super().describe(),
            "body": self.body,
            "frame": self.frame,
            "parameter": self.parameter,
            "estimate": self.nominal,
        }


@dataclass(frozen=True, kw_only=True)
class FrictionRange(ParameterRange):
    """A joint's identified friction coefficient, within ``low`` .. ``high`` (>= 0).

    Attributes:
        joint: the joint's name.
        coefficient: ``"viscous"`` [N m s/rad] or ``"coulomb"`` [N m].
        estimate: the identified value (the robot's, at :attr:`nominal`).
    """

    kind: ClassVar[str] = "friction"
    minimum: ClassVar[float] = 0.0

    joint: str
    coefficient: str
    estimate: float

    def __post_init__(self) -> None:
        check_argument(self.joint, "joint")
        if self.coefficient not in FRICTION_UNITS:
            raise ConfigError(
                f"a friction coefficient is one of {list(FRICTION_UNITS)}, got "
                f"{self.coefficient!r}",
                name="coefficient",
                value=self.coefficient,
            )
        object.__setattr__(self, "estimate", real_number(self.estimate, "estimate"))
        super().__post_init__()

    @property
    def unit(self) -> str:
        """N m s/rad or N m."""
        return FRICTION_UNITS[self.coefficient]

    @property
    def target(self) -> str:
        """``"<joint>.<coefficient>"``, the identification's name of it."""
        return f"{self.joint}.{self.coefficient}"

    @property
    def nominal(self) -> float:
        """The estimate."""
        return self.estimate

    def _position(self, robot: RobotModel) -> tuple[int, JointFriction]:
        names = list(robot.joint_names)
        if self.joint not in names:
            raise RobotModelError(
                f"robot {robot.name} has no joint {self.joint!r} (of {self.name}); its joints "
                f"are {names}",
                source=robot.source,
            )
        if robot.friction is None:
            raise RobotModelError(
                f"robot {robot.name} has no joint friction for {self.name} to move; give the "
                "identified robot (Identification.robot_model)",
                source=robot.source,
            )
        return names.index(self.joint), robot.friction

    def check(self, robot: RobotModel) -> None:
        """Raise RobotModelError if the robot lacks the joint or has no friction."""
        self._position(robot)

    def apply(self, robot: RobotModel, value: float) -> RobotModel:
        """``robot`` (the identified one) with the coefficient at ``value``."""
        position, friction = self._position(robot)
        viscous, coulomb = np.array(friction.viscous), np.array(friction.coulomb)
        (viscous if self.coefficient == "viscous" else coulomb)[position] = value
        changed = JointFriction(viscous, coulomb, friction.velocity_scale)
        return dataclasses.replace(robot, friction=changed)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            **super().describe(),
            "joint": self.joint,
            "coefficient": self.coefficient,
            "estimate": self.estimate,
        }


__all__ = [
    "FRICTION_UNITS",
    "INERTIAL_NAMES",
    "INERTIAL_UNITS",
    "FrictionRange",
    "InertialParameterRange",
]
