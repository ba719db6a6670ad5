"""Every learning law by name: the one table of pd-ilc's laws, :data:`LAWS`.

Experiment files, comparisons, sweeps and sessions name laws with these strings, and
build them with :func:`make_law` from the base gains Kp0, Kd0. A law's name is its class's
``kind``: the key of :data:`LAWS`, the law's default ``name`` and the ``"law"`` of its
``describe()``. Its class is that name in CamelCase followed by ``Law``, with ``PD``
before ``Law`` for the four laws that learn the paper's way, the whole torque of the
previous trial (``q-switched`` -> :class:`QSwitchedPDLaw`, ``p-type`` -> :class:`PTypeLaw`):

- ``switched``: :class:`~.pd.SwitchedPDLaw` (kp0, kd0, schedule; default the paper's);
- ``fixed``: :class:`~.pd.FixedPDLaw` (kp = kp0, kd = kd0);
- ``pd-feedback``: :class:`~.pd.PDFeedbackLaw` (kp = kp0, kd = kd0);
- ``p-type``: :class:`~.offline.PTypeLaw` (L = kp0, kp = kp0, kd = kd0);
- ``d-type``: :class:`~.offline.DTypeLaw` (L = kd0, kp = kp0, kd = kd0);
- ``q-filtered``: :class:`~.qfilter.QFilteredPDLaw` (kp0, kd0, cut-off ``q_cutoff``);
- ``q-switched``: :class:`~.qfilter.QSwitchedPDLaw` (kp0, kd0, cut-off, schedule; default
  the paper's);
- ``norm-optimal``: :class:`~.norm_optimal.NormOptimalLaw` (kp = kp0, kd = kd0);
- ``gradient``: :class:`~.gradient.GradientLaw` (kp = kp0, kd = kd0).

The last two learn from the lifted model of the arm (:attr:`LawInfo.model_based`):
:func:`make_law` builds them given the ``robot``, the ``trajectory`` and their
``options`` (:attr:`LawInfo.options`). The gain schedules are :mod:`.schedules`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, Protocol, cast

from numpy.typing import ArrayLike

from ..._arguments import check_arguments
from ..._validation import shown
from ...errors import ArgumentTypeError, ConfigError
from ...model.robot import RobotModel
from ...model.trajectory import Trajectory
from .base import LearningLaw
from .gradient import GradientLaw
from .model_based import ModelBasedLaw
from .norm_optimal import NormOptimalLaw
from .offline import DTypeLaw, PTypeLaw
from .pd import FixedPDLaw, PDFeedbackLaw, SwitchedPDLaw
from .qfilter import QFilteredPDLaw, QSwitchedPDLaw
from .schedules import ScheduleLike

#: Cut-off [Hz] of the Q filter of the "q-filtered" and "q-switched" laws.
Q_CUTOFF = 10.0

#: How the base gains Kp0, Kd0 become a law class's gain arguments.
BaseGainMap = Callable[[ArrayLike, ArrayLike], dict[str, ArrayLike]]


def _base(kp0: ArrayLike, kd0: ArrayLike) -> dict[str, ArrayLike]:
    """The switched law scales the base gains themselves."""
    return {"kp0": kp0, "kd0": kd0}


def _feedback(kp0: ArrayLike, kd0: ArrayLike) -> dict[str, ArrayLike]:
    """PD feedback Kp = Kp0, Kd = Kd0."""
    return {"kp": kp0, "kd": kd0}


def _p_type(kp0: ArrayLike, kd0: ArrayLike) -> dict[str, ArrayLike]:
    """L = Kp0 on e and PD feedback Kp0, Kd0: with D-type, the fixed law's update."""
    return {"learning_gain": kp0, "kp": kp0, "kd": kd0}


def _d_type(kp0: ArrayLike, kd0: ArrayLike) -> dict[str, ArrayLike]:
    """L = Kd0 on e' and PD feedback Kp0, Kd0."""
    return {"learning_gain": kd0, "kp": kp0, "kd": kd0}


class _NamedLaw(LearningLaw, Protocol):
    """A law of the table: a learning law whose class names it."""

    kind: ClassVar[str]


@dataclass(frozen=True)
class LawInfo:
    """One law of :data:`LAWS`: what it is and how :func:`make_law` builds it.

    Attributes:
        description: one line for listings (``pd-ilc compare --help``, reports).
        law_class: the class :func:`make_law` builds; its ``kind`` is the law's name.
        base_gains: how the base gains Kp0, Kd0 become the class's gain arguments.
        options: the keyword arguments of ``law_class`` that :func:`make_law` passes on
            from its ``options`` (the model-based laws' weights, ``linearize``, ...).

    What the law takes besides is read from its class: :attr:`takes_schedule`,
    :attr:`takes_q_cutoff`, :attr:`model_based`.

    Raises:
        ConfigError: an option that is no argument of the class.
    """

    description: str
    law_class: type[_NamedLaw]
    base_gains: BaseGainMap
    options: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        unknown = sorted(set(self.options) - set(self._arguments()))
        if unknown:
            raise ConfigError(
                f"options {unknown} are no arguments of {self.law_class.__name__}; list its "
                "keyword arguments only",
                name="options",
                value=unknown,
            )

    def _arguments(self) -> tuple[str, ...]:
        return tuple(inspect.signature(self.law_class).parameters)

    @property
    def kind(self) -> str:
        """The law's name (the class's ``kind``)."""
        return self.law_class.kind

    @property
    def takes_schedule(self) -> bool:
        """Whether the law switches its gains with a schedule beta(j) (it has a ``schedule``)."""
        return "schedule" in self._arguments()

    @property
    def model_based(self) -> bool:
        """Whether the law learns from the lifted model (it needs the robot and qd)."""
        return issubclass(self.law_class, ModelBasedLaw)

    @property
    def takes_q_cutoff(self) -> bool:
        """Whether the law has a Q filter, whose cut-off :func:`make_law` sets."""
        return issubclass(self.law_class, QFilteredPDLaw)


_TABLE = (
    LawInfo(
        "the paper's PD-ILC with gain switching: beta(j) Kp0, beta(j) Kd0",
        SwitchedPDLaw,
        _base,
    ),
    LawInfo(
        "PD-ILC with fixed gains Kp0, Kd0 (the paper's 'traditional method')",
        FixedPDLaw,
        _feedback,
    ),
    LawInfo("PD feedback Kp0, Kd0 without learning", PDFeedbackLaw, _feedback),
    LawInfo(
        "P-type ILC, Tff^j = Tff^{j-1} + Kp0 e^{j-1}, with PD feedback Kp0, Kd0",
        PTypeLaw,
        _p_type,
    ),
    LawInfo(
        "D-type ILC, Tff^j = Tff^{j-1} + Kd0 e'^{j-1}, with PD feedback Kp0, Kd0",
        DTypeLaw,
        _d_type,
    ),
    LawInfo(
        f"fixed-gain PD-ILC with a {Q_CUTOFF:g} Hz zero-phase Q filter",
        QFilteredPDLaw,
        _feedback,
    ),
    LawInfo(
        f"the paper's switched PD-ILC with a {Q_CUTOFF:g} Hz zero-phase Q filter",
        QSwitchedPDLaw,
        _feedback,
    ),
    LawInfo(
        "norm-optimal ILC on the lifted model (Riccati; within the torque limits, a QP), "
        "PD feedback Kp0, Kd0",
        NormOptimalLaw,
        _feedback,
        options=(
            "q_position",
            "q_velocity",
            "r",
            "linearize",
            "torque_limit",
            "model_iterations",
            "controller",
            "constraints",
            "max_torque_rate",
            "position_limits",
            "velocity_limits",
            "identify",
            "refit",
        ),
    ),
    LawInfo(
        "gradient ILC, Tff^j = Tff^{j-1} + gamma G^T Q e^{j-1}, PD feedback Kp0, Kd0",
        GradientLaw,
        _feedback,
        options=(
            "q_position",
            "q_velocity",
            "gamma",
            "linearize",
            "torque_limit",
            "model_iterations",
            "controller",
            "identify",
            "refit",
        ),
    ),
)

#: Every law by name, in the order listings show them (the name is the class's ``kind``).
LAWS: Mapping[str, LawInfo] = MappingProxyType({info.kind: info for info in _TABLE})


def law_info(kind: str) -> LawInfo:
    """The entry of :data:`LAWS` named ``kind``.

    Raises:
        ConfigError: an unknown name (the message lists the names).
    """
    if kind not in LAWS:
        raise ConfigError(
            f"unknown law {kind!r}; choose from {list(LAWS)}", name="law", value=kind
        )
    return LAWS[kind]


def make_law(
    kind: str,
    *,
    kp0: ArrayLike,
    kd0: ArrayLike,
    schedule: ScheduleLike | None = None,
    beta_max: float | None = None,
    name: str | None = None,
    q_cutoff: float = Q_CUTOFF,
    robot: RobotModel | None = None,
    trajectory: Trajectory | None = None,
    options: Mapping[str, Any] | None = None,
) -> LearningLaw:
    """Build the law named ``kind`` from the base gains.

    Args:
        kind: a name of :data:`LAWS` (any of them, model-based ones included).
        kp0: base position gain Kp0: scalar, (nv,) or (nv, nv) [N m/rad].
        kd0: base velocity gain Kd0, same forms [N m s/rad].
        schedule: beta(j) of a law that switches its gains (as
            :func:`~.schedules.resolve_schedule` takes it); default the paper's. Only for
            laws with ``takes_schedule``.
        beta_max: the cap of that schedule (it increases until the cap, then stays);
            None: no cap. Only for laws with ``takes_schedule``.
        name: label in results; default the law's own (its ``kind``).
        q_cutoff: cut-off of the Q filter [Hz] (laws with ``takes_q_cutoff``; the others
            ignore it).
        robot: the model of the arm (model-based laws only).
        trajectory: qd(t) (model-based laws only).
        options: keyword arguments of a law's class, among its :attr:`LawInfo.options`.

    Returns:
        The law, as its class builds it (``check`` it against the run's trials).

    Raises:
        ConfigError: an unknown ``kind`` (the message lists the names), a schedule or
            beta_max given to a law without one, an option the law does not take, a model-based law
            without the robot or qd, or a bad schedule or cut-off.
    """
    check_arguments(law_name=kind)
    info = law_info(kind)
    arguments: dict[str, Any] = {**info.base_gains(kp0, kd0), **_options(info, options)}
    for key, value, what in (
        ("schedule", schedule, "schedule (beta = 1); leave the schedule out"),
        ("beta_max", beta_max, "schedule to cap (beta = 1); leave beta_max out"),
    ):
        if value is None:
            continue
        if not info.takes_schedule:
            switching = [k for k, other in LAWS.items() if other.takes_schedule]
            raise ConfigError(
                f"the {kind} law has no {what}, or use one of {switching}",
                name=key,
                value=value,
            )
        arguments[key] = value
    if info.takes_q_cutoff:
        arguments["cutoff"] = q_cutoff
    if info.model_based:
        if robot is None or trajectory is None:
            raise ConfigError(
                f"the {kind} law learns from a model of the arm: give make_law robot= and "
                "trajectory=",
                name="robot",
                value=None,
            )
        arguments.update(robot=robot, trajectory=trajectory)
    if name is not None:
        arguments["name"] = name
    return cast(Callable[..., LearningLaw], info.law_class)(**arguments)


def _options(info: LawInfo, options: Mapping[str, Any] | None) -> dict[str, Any]:
    """``options`` checked against the law's (see :func:`make_law`)."""
    given = dict(options or {})
    unknown = sorted(set(given) - set(info.options))
    if unknown and not info.options:
        with_options = [k for k, other in LAWS.items() if other.options]
        raise ConfigError(
            f"the {info.kind} law takes no options, got {sorted(given)}; options are for "
            f"{with_options}",
            name="options",
            value=given,
        )
    if unknown:
        raise ConfigError(
            f"unknown option(s) {unknown} of the {info.kind} law; it takes {list(info.options)}",
            name="options",
            value=unknown,
        )
    return given


def check_law(law: object, name: str = "law") -> None:
    """Raise ArgumentTypeError unless ``law`` is a :class:`~.base.LearningLaw`.

    None, a name, a class, ... are not; the message names the laws of :data:`LAWS`.
    """
    if isinstance(law, LearningLaw) and not isinstance(law, type):
        return
    expected = (
        "a learning law, e.g. SwitchedPDLaw(kp0=210.0, kd0=210.0) or "
        f"make_law('switched', kp0=210.0, kd0=210.0) (laws: {list(LAWS)})"
    )
    raise ArgumentTypeError(
        f"{name} must be {expected}, got {shown(law)}", name=name, value=law, expected=expected
    )
