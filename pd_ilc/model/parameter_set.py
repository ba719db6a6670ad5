"""Sets of plants: a box of physical parameters, each a range, and the plant at a point of it.

A robust certificate (:mod:`pd_ilc.analysis.robust`) asks whether a law converges for every
plant of a set, while the law keeps the nominal model. The set is a box: one
:class:`ParameterRange` per parameter, each a closed interval [low, high] of one number
that changes the nominal robot through :mod:`pd_ilc.model.plant_changes`:

- :class:`PayloadRange`: a rigid payload of ``low`` .. ``high`` [kg] at a frame;
- :class:`MassScaleRange`: the mass and inertia of the body a link belongs to, times
  ``low`` .. ``high``;
- :mod:`pd_ilc.model.estimate_ranges`: one identified parameter (an inertial parameter
  of a body, a joint's friction coefficient) about its estimate.

Every range has the same small interface (``name``, ``unit``, ``low``, ``high``,
``nominal``, :meth:`~ParameterRange.check`, :meth:`~ParameterRange.apply`), so another kind
of range is one more class; :class:`ParameterSet` builds the plant at a point by applying
the ranges in order.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_argument
from .._validation import as_float_array, check_finite, check_shape, real_number
from ..errors import ArgumentTypeError, ConfigError, RobotModelError
from .plant_changes import _frame_id, scale_inertias, with_payload
from .robot import RobotModel


@dataclass(frozen=True, kw_only=True)
class ParameterRange:
    """One parameter of a plant and its closed interval [low, high] (the shared part).

    Subclasses set ``kind``, ``_unit`` (or override :attr:`unit`), ``stage`` (ranges
    apply in increasing stage: the links' own inertias before what is attached to them),
    ``minimum`` (the smallest physical value) with ``open_minimum`` (whether the minimum
    itself is excluded), and define :attr:`target`, :attr:`nominal` and :meth:`apply`.

    Attributes:
        low: the interval's lower end (in :attr:`unit`).
        high: its upper end, > low.
    """

    kind: ClassVar[str] = ""
    _unit: ClassVar[str] = ""
    stage: ClassVar[int] = 0
    minimum: ClassVar[float] = -np.inf
    open_minimum: ClassVar[bool] = False

    low: float
    high: float

    def __post_init__(self) -> None:
        low = real_number(self.low, f"the lower end of {self.name}'s range")
        high = real_number(self.high, f"the upper end of {self.name}'s range")
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ConfigError(
                f"the range of {self.name} must have finite ends, got {low:g} .. {high:g} "
                f"[{self.unit}]",
                name=self.name,
                value=(low, high),
            )
        if high < low:
            raise ConfigError(
                f"the range of {self.name} is reversed: {low:g} .. {high:g} [{self.unit}]; "
                f"give the lower end first ({high:g} .. {low:g})",
                name=self.name,
                value=(low, high),
            )
        if high == low:
            raise ConfigError(
                f"the range of {self.name} is empty: {low:g} .. {high:g} [{self.unit}]; give "
                "a lower end below the upper end",
                name=self.name,
                value=(low, high),
            )
        below = low <= self.minimum if self.open_minimum else low < self.minimum
        if below:
            bound = ">" if self.open_minimum else ">="
            raise ConfigError(
                f"the range of {self.name} reaches {low:g} [{self.unit}], but a {self.kind} "
                f"must be {bound} {self.minimum:g}; start the range at a physical value",
                name=self.name,
                value=(low, high),
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @property
    def unit(self) -> str:
        """The unit of ``low``, ``high`` and the parameter's values."""
        return self._unit

    @property
    def target(self) -> str:
        """What the parameter changes (a frame, a link)."""
        raise NotImplementedError

    @property
    def name(self) -> str:
        """``"<kind>:<target>"``, e.g. ``"payload:tool0"``."""
        return f"{self.kind}:{self.target}"

    @property
    def nominal(self) -> float:
        """The value at which the plant is the nominal robot."""
        raise NotImplementedError

    def check(self, robot: RobotModel) -> None:
        """Raise RobotModelError if ``robot`` has no such target (the message lists them)."""
        raise NotImplementedError

    def apply(self, robot: RobotModel, value: float) -> RobotModel:
        """``robot`` changed by this parameter at ``value`` (a new model)."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "kind": self.kind,
            "target": self.target,
            "unit": self.unit,
            "low": self.low,
            "high": self.high,
        }


@dataclass(frozen=True, kw_only=True)
class PayloadRange(ParameterRange):
    """A rigid payload of ``low`` .. ``high`` [kg] at ``frame`` (:func:`with_payload`).

    Attributes:
        frame: a frame of the model (a URDF link or joint name, e.g. ``"tool0"``).
        offset: (3,) the payload's centre of mass in the frame [m]; default the origin.
    """

    kind: ClassVar[str] = "payload"
    _unit: ClassVar[str] = "kg"
    stage: ClassVar[int] = 1  # after the links' scales: a payload is not scaled
    minimum: ClassVar[float] = 0.0

    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        check_argument(self.frame, "frame")
        lever = check_finite(as_float_array(self.offset, "offset"), "offset")
        object.__setattr__(self, "offset", tuple(check_shape(lever, (3,), "offset").tolist()))
        super().__post_init__()

    @property
    def target(self) -> str:
        """The frame the payload is attached to."""
        return self.frame

    @property
    def nominal(self) -> float:
        """No payload: 0 kg."""
        return 0.0

    def check(self, robot: RobotModel) -> None:
        """Raise RobotModelError if the frame does not exist or is fixed to the world."""
        with_payload(robot, 0.0, self.frame, offset=self.offset)

    def apply(self, robot: RobotModel, value: float) -> RobotModel:
        """``robot`` carrying ``value`` [kg] at the frame."""
        return with_payload(robot, value, self.frame, offset=self.offset)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {**super().describe(), "offset": list(self.offset)}


@dataclass(frozen=True, kw_only=True)
class MassScaleRange(ParameterRange):
    """The mass and inertia of the body a link belongs to, times ``low`` .. ``high``.

    The body is what the link's parent joint moves: the link with every link fixed to it
    (Pinocchio merges links joined by fixed joints into one body), scaled about its centre
    of mass (:func:`scale_inertias`).

    Attributes:
        link: a frame of the model (a URDF link, or a joint name for the body it moves).
    """

    kind: ClassVar[str] = "mass-scale"
    _unit: ClassVar[str] = "factor"
    minimum: ClassVar[float] = 0.0
    open_minimum: ClassVar[bool] = True

    link: str

    def __post_init__(self) -> None:
        check_argument(self.link, "link")
        super().__post_init__()

    @property
    def target(self) -> str:
        """The link whose body is scaled."""
        return self.link

    @property
    def nominal(self) -> float:
        """The URDF's inertia: 1."""
        return 1.0

    def joint(self, robot: RobotModel) -> str:
        """The name of the joint that moves the link's body.

        Raises:
            RobotModelError: no such frame, or one fixed to the world.
        """
        frame = robot.model.frames[_frame_id(robot, self.link)]
        joint = int(frame.parentJoint)
        if joint == 0:
            raise RobotModelError(
                f"link {self.link!r} is fixed to the world, so scaling it changes no joint's "
                "load; give a link that moves",
                source=robot.source,
            )
        return str(robot.model.names[joint])

    def check(self, robot: RobotModel) -> None:
        """Raise RobotModelError if the link does not exist or does not move."""
        self.joint(robot)

    def apply(self, robot: RobotModel, value: float) -> RobotModel:
        """``robot`` with the link's body scaled by ``value``."""
        return scale_inertias(robot, {self.joint(robot): value}, name=robot.name)


def _stage(pair: tuple[ParameterRange, float]) -> int:
    return pair[0].stage


@dataclass(frozen=True)
class ParameterSet:
    """A box of plant parameters: the product of their ranges.

    Attributes:
        ranges: one :class:`ParameterRange` per parameter, at least one, names unique.
    """

    ranges: tuple[ParameterRange, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.ranges, tuple | list):
            raise ArgumentTypeError(
                f"ranges must be a tuple of ParameterRange values, e.g. (PayloadRange(frame="
                f"'tool0', low=0.0, high=3.0),), got {type(self.ranges).__name__}",
                name="ranges",
                value=self.ranges,
                expected="a tuple of ParameterRange values",
            )
        ranges = tuple(self.ranges)
        if not ranges:
            raise ConfigError(
                "a parameter set needs at least one range (e.g. a PayloadRange)",
                name="ranges",
                value=(),
            )
        for item in ranges:
            if not isinstance(item, ParameterRange):
                raise ConfigError(
                    f"a parameter set holds ParameterRange values (PayloadRange, "
                    f"MassScaleRange), got {type(item).__name__}",
                    name="ranges",
                    value=type(item).__name__,
                )
        names = [r.name for r in ranges]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ConfigError(
                f"the parameter set names {twice} more than once; give each parameter one range",
                name="ranges",
                value=twice,
            )
        object.__setattr__(self, "ranges", ranges)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameters' names, in order."""
        return tuple(r.name for r in self.ranges)

    @property
    def units(self) -> tuple[str, ...]:
        """Their units."""
        return tuple(r.unit for r in self.ranges)

    @property
    def nominal(self) -> tuple[float, ...]:
        """The values at which the plant is the nominal robot."""
        return tuple(r.nominal for r in self.ranges)

    @property
    def size(self) -> int:
        """The number of parameters."""
        return len(self.ranges)

    def check(self, robot: RobotModel) -> None:
        """Raise RobotModelError if a range's frame or link is not ``robot``'s."""
        check_argument(robot, "robot")
        for item in self.ranges:
            item.check(robot)

    def plant(self, robot: RobotModel, values: ArrayLike) -> RobotModel:
        """The nominal ``robot`` changed by every parameter at ``values``.

        The ranges apply by stage (links scaled first, then the payloads attached), so a
        payload is never scaled with the link it hangs on.

        Args:
            robot: the nominal robot (not modified).
            values: (n_parameters,) one value per range, within it.

        Raises:
            ConfigError: a value outside its range, or the wrong number of values.
        """
        point = self.checked_point(values)
        changed = robot
        for item, value in sorted(zip(self.ranges, point, strict=True), key=_stage):
            changed = item.apply(changed, value)
        text = ", ".join(f"{n}={v:g}" for n, v in zip(self.names, point, strict=True))
        return dataclasses.replace(changed, name=f"{robot.name}[{text}]")

    def checked_point(self, values: ArrayLike) -> tuple[float, ...]:
        """``values`` as a tuple of floats, one per range and within it."""
        arr = check_finite(as_float_array(values, "values"), "values")
        check_shape(arr, (self.size,), "values")
        for item, value in zip(self.ranges, arr, strict=True):
            span = 1e-12 * max(1.0, abs(item.high - item.low))
            if not item.low - span <= value <= item.high + span:
                raise ConfigError(
                    f"{item.name} = {value:g} [{item.unit}] is outside its range "
                    f"{item.low:g} .. {item.high:g}",
                    name=item.name,
                    value=float(value),
                )
        return tuple(float(v) for v in arr)

    def grid(self, points: int | Sequence[int]) -> list[tuple[float, ...]]:
        """The tensor grid: ``points`` evenly spaced values per range, ends included.

        Args:
            points: values per range (>= 2), one number for all or one per range.

        Returns:
            Every combination, the last range varying fastest.
        """
        counts = self.counts(points)
        axes: Iterable[Sequence[float]] = [
            np.linspace(r.low, r.high, n).tolist()
            for r, n in zip(self.ranges, counts, strict=True)
        ]
        return [tuple(p) for p in itertools.product(*axes)]

    def counts(self, points: int | Sequence[int]) -> tuple[int, ...]:
        """``points`` as one count per range, each checked >= 2."""
        if isinstance(points, int | np.integer):
            counts = [points] * self.size
        elif isinstance(points, tuple | list):
            counts = list(points)
        else:
            raise ArgumentTypeError(
                f"grid must be a number of points per parameter (e.g. 5) or one per parameter "
                f"(e.g. (5, 3)), got {type(points).__name__}",
                name="grid",
                value=points,
                expected="an integer >= 2, or a tuple of them",
            )
        if len(counts) != self.size:
            raise ConfigError(
                f"give one grid size for all {self.size} parameters or one each, got "
                f"{len(counts)}",
                name="grid",
                value=list(counts),
            )
        for n in counts:
            if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
                raise ConfigError(
                    f"a grid needs at least 2 points per parameter (the range's ends), got {n!r}",
                    name="grid",
                    value=n,
                )
        return tuple(int(n) for n in counts)

    def describe(self) -> list[dict[str, Any]]:
        """JSON-able description: one entry per range."""
        return [item.describe() for item in self.ranges]


__all__ = [
    "MassScaleRange",
    "ParameterRange",
    "ParameterSet",
    "PayloadRange",
]
