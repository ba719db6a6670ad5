"""Every learning law and gain schedule by name: the one registry of pd-ilc.

Experiment files, comparisons and sweeps name laws and schedules with these strings, and
build them with :func:`make_law` from the base gains Kp0, Kd0:

- ``switched``: :class:`~.pd.SwitchedPDLaw` (kp0, kd0, schedule; default the paper's);
- ``fixed``: :class:`~.pd.FixedPDLaw` (kp = kp0, kd = kd0);
- ``pd-feedback``: :class:`~.pd.FeedbackOnlyLaw` (kp = kp0, kd = kd0);
- ``p-type``: :class:`~.offline.PTypeILCLaw` (L = kp0, kp = kp0, kd = kd0);
- ``d-type``: :class:`~.offline.DTypeILCLaw` (L = kd0, kp = kp0, kd = kd0);
- ``q-filtered``: :class:`~.qfilter.QFilteredPDLaw` (kp0, kd0, cut-off ``q_cutoff``,
  beta = 1);
- ``q-switched``: :class:`~.qfilter.QFilteredPDLaw` (kp0, kd0, cut-off, schedule; default
  the paper's).

The laws that learn from the lifted model of the arm (:data:`MODEL_LAWS`) are built by the
same :func:`make_law`, given the ``robot`` and ``trajectory`` and their ``options``
(:data:`MODEL_OPTIONS`):

- ``norm-optimal``: :class:`~.norm_optimal.NormOptimalLaw` (kp = kp0, kd = kd0);
- ``gradient``: :class:`~.gradient.GradientLaw` (kp = kp0, kd = kd0).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from numbers import Real
from types import MappingProxyType
from typing import Any

from numpy.typing import ArrayLike

from ..._validation import check_arguments
from ...errors import ConfigError
from ...model.robot import RobotModel
from ...model.trajectory import Trajectory
from .base import LearningLaw, Schedule, doubling_schedule, paper_schedule
from .gradient import GradientLaw
from .norm_optimal import NormOptimalLaw
from .offline import DTypeILCLaw, PTypeILCLaw
from .pd import FeedbackOnlyLaw, FixedPDLaw, SwitchedPDLaw
from .qfilter import QFilteredPDLaw

#: Cut-off [Hz] of the Q filter of the "q-filtered" and "q-switched" laws.
Q_CUTOFF = 10.0

#: Gain schedules by name (an experiment file's ``schedule = "paper"``).
SCHEDULES: Mapping[str, Schedule] = MappingProxyType(
    {"paper": paper_schedule, "doubling": doubling_schedule}
)

#: What :func:`resolve_schedule` accepts: a name of :data:`SCHEDULES`, one beta per trial,
#: or a function of the trial index.
ScheduleLike = str | Sequence[float] | Schedule


@dataclass(frozen=True)
class LawInfo:
    """One entry of :data:`LAWS`.

    Attributes:
        description: one line for listings (``pd-ilc compare --help``, reports).
        takes_schedule: whether the law switches its gains with a schedule beta(j).
    """

    description: str
    takes_schedule: bool


#: Every law by name, in the order listings show them.
LAWS: Mapping[str, LawInfo] = MappingProxyType(
    {
        "switched": LawInfo(
            "the paper's PD-ILC with gain switching: beta(j) Kp0, beta(j) Kd0", True
        ),
        "fixed": LawInfo(
            "PD-ILC with fixed gains Kp0, Kd0 (the paper's 'traditional method')", False
        ),
        "pd-feedback": LawInfo("PD feedback Kp0, Kd0 without learning", False),
        "p-type": LawInfo(
            "P-type ILC, Tff^j = Tff^{j-1} + Kp0 e^{j-1}, with PD feedback Kp0, Kd0", False
        ),
        "d-type": LawInfo(
            "D-type ILC, Tff^j = Tff^{j-1} + Kd0 e'^{j-1}, with PD feedback Kp0, Kd0", False
        ),
        "q-filtered": LawInfo(
            f"fixed-gain PD-ILC with a {Q_CUTOFF:g} Hz zero-phase Q filter", False
        ),
        "q-switched": LawInfo(
            f"the paper's switched PD-ILC with a {Q_CUTOFF:g} Hz zero-phase Q filter", True
        ),
    }
)


#: The laws that learn from the lifted model (they need the robot and the trajectory).
MODEL_LAWS: Mapping[str, LawInfo] = MappingProxyType(
    {
        "norm-optimal": LawInfo(
            "norm-optimal ILC on the lifted model (Riccati), PD feedback Kp0, Kd0", False
        ),
        "gradient": LawInfo(
            "gradient ILC, Tff^j = Tff^{j-1} + gamma G^T Q e^{j-1}, PD feedback Kp0, Kd0", False
        ),
    }
)

#: The options each model-based law takes (keyword arguments of its class).
MODEL_OPTIONS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "norm-optimal": (
            "q_position",
            "q_velocity",
            "r",
            "linearize",
            "torque_limit",
            "model_iterations",
        ),
        "gradient": (
            "q_position",
            "q_velocity",
            "gamma",
            "linearize",
            "torque_limit",
            "model_iterations",
        ),
    }
)

#: Every law make_law builds: :data:`LAWS` then :data:`MODEL_LAWS`.
ALL_LAWS: Mapping[str, LawInfo] = MappingProxyType({**LAWS, **MODEL_LAWS})


def resolve_schedule(value: ScheduleLike) -> Schedule | tuple[float, ...]:
    """A gain schedule from its name, its values or a function.

    Args:
        value: a name of :data:`SCHEDULES` (``"paper"``, ``"doubling"``), a sequence of
            numbers beta(0), beta(1), ... (one per trial), or a function of the trial
            index returning beta(j).

    Returns:
        The function (a named one from :data:`SCHEDULES`, or ``value`` itself) or the
        values as a tuple of floats.

    Raises:
        ConfigError: an unknown name (the message lists the names), a sequence holding
            something else than numbers, or another kind of value.
    """
    if isinstance(value, str):
        if value not in SCHEDULES:
            raise ConfigError(
                f"unknown schedule {value!r}; choose from {list(SCHEDULES)} or give one "
                "beta per trial (a list of numbers)",
                name="schedule",
                value=value,
            )
        return SCHEDULES[value]
    if isinstance(value, Sequence):
        if not all(isinstance(b, Real) and not isinstance(b, bool) for b in value):
            raise ConfigError(
                f"expected a list of numbers beta(0), beta(1), ..., got {list(value)!r}",
                name="schedule",
                value=value,
            )
        return tuple(float(b) for b in value)
    if callable(value):
        return value
    raise ConfigError(
        f"schedule must be one of {list(SCHEDULES)}, a list of numbers or a function of the "
        f"trial index, got {value!r}",
        name="schedule",
        value=value,
    )


def make_law(
    kind: str,
    *,
    kp0: ArrayLike,
    kd0: ArrayLike,
    schedule: ScheduleLike | None = None,
    name: str | None = None,
    q_cutoff: float = Q_CUTOFF,
    robot: RobotModel | None = None,
    trajectory: Trajectory | None = None,
    options: Mapping[str, Any] | None = None,
) -> LearningLaw:
    """Build the law named ``kind`` (see :data:`LAWS`) from the base gains.

    Args:
        kind: a name of :data:`LAWS`.
        kp0: base position gain Kp0: scalar, (nv,) or (nv, nv) [N m/rad].
        kd0: base velocity gain Kd0, same forms [N m s/rad].
        schedule: beta(j) of a law that switches its gains (as :func:`resolve_schedule`
            takes it); default the paper's. Only for laws with ``takes_schedule``.
        name: label in results; default the law's own (its ``kind``).
        q_cutoff: cut-off of the Q filter [Hz] (``"q-filtered"``, ``"q-switched"``).
        robot: the model of the arm (laws of :data:`MODEL_LAWS` only).
        trajectory: qd(t) (laws of :data:`MODEL_LAWS` only).
        options: keyword arguments of a model-based law (:data:`MODEL_OPTIONS`).

    Returns:
        The law, as its class builds it (``check`` it against the run's trials).

    Raises:
        ConfigError: an unknown ``kind`` (the message lists the names), a schedule given
            to a law without one, or a bad schedule or cut-off.
        ArgumentTypeError: ``kind`` is not a string.
    """
    check_arguments(law_name=kind)
    if kind in MODEL_LAWS:
        return _model_law(kind, kp0, kd0, schedule, name, robot, trajectory, options)
    if options:
        raise ConfigError(
            f"the {kind} law takes no options, got {sorted(options)}; options are for "
            f"{list(MODEL_LAWS)}",
            name="options",
            value=dict(options),
        )
    if kind not in LAWS:
        raise ConfigError(
            f"unknown law {kind!r}; choose from {list(ALL_LAWS)}", name="law", value=kind
        )
    if schedule is not None and not LAWS[kind].takes_schedule:
        switching = [k for k, info in LAWS.items() if info.takes_schedule]
        raise ConfigError(
            f"the {kind} law has no schedule (beta = 1); leave the schedule out, or use one "
            f"of {switching}",
            name="schedule",
            value=schedule,
        )
    beta = paper_schedule if schedule is None else resolve_schedule(schedule)
    named: dict[str, Any] = {} if name is None else {"name": name}
    makers: dict[str, Callable[[], LearningLaw]] = {
        "switched": lambda: SwitchedPDLaw(kp0=kp0, kd0=kd0, schedule=beta, **named),
        "fixed": lambda: FixedPDLaw(kp=kp0, kd=kd0, **named),
        "pd-feedback": lambda: FeedbackOnlyLaw(kp=kp0, kd=kd0, **named),
        "p-type": lambda: PTypeILCLaw(learning_gain=kp0, kp=kp0, kd=kd0, **named),
        "d-type": lambda: DTypeILCLaw(learning_gain=kd0, kp=kp0, kd=kd0, **named),
        "q-filtered": lambda: QFilteredPDLaw(kp=kp0, kd=kd0, cutoff=q_cutoff, **named),
        "q-switched": lambda: QFilteredPDLaw(
            kp=kp0, kd=kd0, cutoff=q_cutoff, schedule=beta, name=name or "q-switched"
        ),
    }
    return makers[kind]()


def _model_law(
    kind: str,
    kp0: ArrayLike,
    kd0: ArrayLike,
    schedule: ScheduleLike | None,
    name: str | None,
    robot: RobotModel | None,
    trajectory: Trajectory | None,
    options: Mapping[str, Any] | None,
) -> LearningLaw:
    """A law of :data:`MODEL_LAWS` (see :func:`make_law`)."""
    if schedule is not None:
        raise ConfigError(
            f"the {kind} law has no schedule (fixed gains); leave the schedule out",
            name="schedule",
            value=schedule,
        )
    if robot is None or trajectory is None:
        raise ConfigError(
            f"the {kind} law learns from a model of the arm: give make_law robot= and trajectory=",
            name="robot",
            value=None,
        )
    opts = dict(options or {})
    unknown = sorted(set(opts) - set(MODEL_OPTIONS[kind]))
    if unknown:
        raise ConfigError(
            f"unknown option(s) {unknown} of the {kind} law; it takes {list(MODEL_OPTIONS[kind])}",
            name="options",
            value=unknown,
        )
    if name is not None:
        opts["name"] = name
    cls = NormOptimalLaw if kind == "norm-optimal" else GradientLaw
    return cls(robot=robot, trajectory=trajectory, kp=kp0, kd=kd0, **opts)
