"""The cases of an experiment file: ``[[case]]`` tables, each a named law of the registry.

A case names a law (:data:`pd_ilc.ilc.laws.LAWS`), its base gains (default: from the
arm's inertia along qd), its schedule and, for the model-based laws, their options; it
becomes a :class:`Case`, whose :class:`~pd_ilc.config.run_spec.LawSpec` lets a comparison or
a sweep build any other law on the same gains.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._files import check_case_name
from ..errors import ConfigError
from ..ilc.gains import DEFAULT_RATIO, resolve_gains
from ..ilc.identification import IdentificationSet
from ..ilc.initial import INITIAL_FEEDFORWARDS
from ..ilc.laws import LAWS, Q_CUTOFF, SCHEDULES, LawInfo, LearningLaw
from ..ilc.laws.schedules import check_beta_max
from ..model.controller import JointController
from ..model.friction import VELOCITY_SCALE
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from .keys import Key, lookup
from .run_spec import LawSpec
from .toml import NUMBER, TomlReader, is_number


def _option_default(name: str) -> Any:
    """The default of a model-based law's option, read from the law's class."""
    for info in LAWS.values():
        parameter = inspect.signature(info.law_class).parameters.get(name)
        if info.model_based and parameter is not None:
            return parameter.default
    raise KeyError(name)


def _laws(has: Callable[[LawInfo], bool]) -> str:
    """The names of the laws of the table that ``has``, for a key's description."""
    return ", ".join(name for name, info in LAWS.items() if has(info))


def _takers(option: str) -> str:
    """The laws that take a model-based option, for its description."""
    return _laws(lambda info: option in info.options)


#: The keys of a [[case]] table.
CASE_KEYS: dict[str, Key] = {
    "name": Key(
        (str,),
        'the case\'s name, its key in results ("summary.json" "cases")',
        default_text="the experiment's name for a single case, else case0, case1, ...",
    ),
    "law": Key((str,), "the law, a name of pd_ilc.LAWS", default="switched"),
    "schedule": Key(
        (str, list),
        "the gain schedule: "
        + ", ".join(f'"{name}"' for name in SCHEDULES)
        + f" or [beta(0), beta(1), ...] ({_laws(lambda info: info.takes_schedule)})",
        default="paper",
    ),
    "beta_max": Key(
        (int, float, str),
        'the cap of the schedule, a number or "stable" (the largest beta the sampled '
        "[controller] loop passes the stability check with) "
        f"({_laws(lambda info: info.takes_schedule)})",
        default_text="none: the schedule is not capped",
    ),
    "initial_feedforward": Key(
        (str,),
        'what trial 0\'s feedforward starts from: "zero" (the paper\'s) or "inverse-dynamics" '
        "(RNEA of the robot along qd: the PD and the learning correct what the model misses)",
        default="zero",
    ),
    "kp0": Key(
        (int, float, list),
        "the base proportional gain: a number, one per joint or a matrix",
        "N m/rad",
        default_text="from the arm's inertia along qd (pd_ilc.ilc.gains.default_gains), "
        "lowered where a sampled [controller] loop needs it "
        "(pd_ilc.analysis.sampled_gains.sampled_default_gains)",
    ),
    "kd0": Key(
        (int, float, list),
        "the base derivative gain: a number, one per joint or a matrix",
        "N m s/rad",
        default_text=f"from the arm's inertia along qd, with kp0 = {DEFAULT_RATIO:g} kd0 [1/s]",
    ),
    "q_cutoff": Key(
        NUMBER,
        f"the cut-off of the Q filter ({_laws(lambda info: info.takes_q_cutoff)})",
        "Hz",
        default=Q_CUTOFF,
    ),
    "linearize": Key(
        (str,),
        'the lifted model along "trial" (the last one) or "desired" (qd) '
        f"({_takers('linearize')})",
        default=_option_default("linearize"),
    ),
    "q_position": Key(
        (int, float, list),
        f"the weight of the position error, one or one per joint ({_takers('q_position')})",
        "1/rad^2",
        default=_option_default("q_position"),
    ),
    "q_velocity": Key(
        (int, float, list),
        f"the weight of the velocity error, one or one per joint ({_takers('q_velocity')})",
        "s^2/rad^2",
        default=_option_default("q_velocity"),
    ),
    "r": Key(
        (int, float, list),
        f"the weight of the change of the feedforward ({_takers('r')})",
        "1/(N m)^2",
        default=_option_default("r"),
    ),
    "gamma": Key(
        (int, float, str),
        f'the step: "exact" (a line search) or a number ({_takers("gamma")})',
        default=_option_default("gamma"),
    ),
    "model_iterations": Key(
        (int,),
        f"Newton steps on the model per trial ({_takers('model_iterations')})",
        default=_option_default("model_iterations"),
    ),
    "constraints": Key(
        (str,),
        f'how [run] torque_limit is kept: "hard" (the constrained optimum; the default '
        f'with a limit) or "clip" ({_takers("constraints")})',
        default_text='"hard" with a torque limit',
    ),
    "max_torque_rate": Key(
        (int, float, list),
        "the bound on the rates of the applied torque and of the command, one or one per "
        f'joint, with constraints = "hard" ({_takers("max_torque_rate")})',
        "N m/s",
        default_text="none",
    ),
    "position_limits": Key(
        (str, dict),
        'bounds on the predicted joint positions of the next trial: "urdf" or '
        "{ lower = [...], upper = [...] } (one or one per joint), kept as hard constraints "
        f"({_takers('position_limits')})",
        "rad",
        default_text="none",
    ),
    "velocity_limits": Key(
        (str, int, float, list),
        'the bound on the predicted joint speeds: "urdf", one or one per joint, kept as '
        f"hard constraints ({_takers('velocity_limits')})",
        "rad/s",
        default_text="none",
    ),
    "identify": Key(
        (dict,),
        "learn on the arm identified from the trials: the parameters to fit, "
        '{ payload = "FRAME", links = ["LINK", ...], friction = true } (any of them; '
        f"velocity_scale [rad/s] for the Coulomb part) ({_takers('identify')})",
        default_text="none: the law learns on the URDF",
    ),
    "refit": Key(
        (str,),
        'with identify: fit before "every-trial" update, or once, after the "first" trial '
        f"({_takers('refit')})",
        default="every-trial",
    ),
}

#: The keys of a case's ``identify = { ... }``.
IDENTIFY_KEYS: dict[str, Key] = {
    "payload": Key((str,), "a frame carrying a payload the URDF lacks", default_text="none"),
    "links": Key((list,), "links whose bodies are identified", default_text="none"),
    "friction": Key((bool,), "identify viscous and Coulomb friction per joint", default=False),
    "velocity_scale": Key(
        NUMBER, "the Coulomb part's regularisation velocity", "rad/s", default=VELOCITY_SCALE
    ),
}


@dataclass(frozen=True)
class Case:
    """One learning run of an experiment: a named law.

    Attributes:
        name: the case's name (its key in results).
        law: the learning law.
        law_spec: the registry law and base gains ``law`` was built from (None for a law
            given as an object).
        initial_feedforward: what trial 0's feedforward starts from: ``"zero"`` or
            ``"inverse-dynamics"`` (:mod:`pd_ilc.ilc.initial`).
    """

    name: str
    law: LearningLaw
    law_spec: LawSpec | None = None
    initial_feedforward: str = "zero"


def build_cases(
    reader: TomlReader,
    raw: list[Any],
    robot: RobotModel,
    trajectory: Trajectory,
    duration: float,
    default_name: str,
    n_trials: int = 1,
    torque_limit: Any = None,
    controller: JointController | None = None,
) -> tuple[Case, ...]:
    """The cases of an experiment's ``[[case]]`` tables, checked key by key, in file order.

    Args:
        reader: the file's key checker (errors name the file, line and key).
        raw: the ``[[case]]`` tables (empty: one switched case named ``default_name``).
        robot: the arm (default gains from its inertia along qd; model-based laws).
        trajectory: qd(t).
        duration: trial length [s] (for the default gains).
        default_name: the name of a single unnamed case.
        n_trials: trials per case (a schedule must cover them).
        torque_limit: (nv,) saturation [N m] a model-based law respects, or None.
        controller: the arm's joint controller (``beta_max = "stable"`` checks its loop).

    Raises:
        ConfigError: a bad key, law, schedule, gain or option (named with its line).
    """
    entries = list(raw) or [{}]
    cases: list[Case] = []
    for k, entry in enumerate(entries):
        where = ("case",)
        if not isinstance(entry, dict):
            raise reader.error((), "case", f"expected [[case]] tables, got {entry!r}")
        reader.check(entry, CASE_KEYS, where)
        name = str(entry.get("name", default_name if len(entries) == 1 else f"case{k}"))
        if any(c.name == name for c in cases):
            raise reader.error(where, "name", f"two cases are named {name!r}; names are keys")
        try:
            check_case_name(name)
        except ConfigError as exc:
            raise reader.error(where, "name", str(exc), name) from exc
        kind = lookup(entry, CASE_KEYS, "law")
        if kind not in LAWS:
            raise reader.error(
                where, "law", f"must be one of {', '.join(map(repr, LAWS))}; got {kind!r}"
            )
        try:
            if "kp0" in entry or "kd0" in entry or controller is None:
                gains = resolve_gains(
                    robot, trajectory, duration, entry.get("kp0"), entry.get("kd0")
                )
            else:  # the default gains, lowered where the sampled loop needs it
                gains = _sampled_defaults(robot, trajectory, duration, controller)
        except ConfigError as exc:
            raise reader.error(where, exc.name or "kp0", str(exc), exc.value) from exc
        schedule = _read_schedule(reader, entry, kind)
        if "q_cutoff" in entry and not LAWS[kind].takes_q_cutoff:
            raise reader.error(where, "q_cutoff", f"the {kind} law has no Q filter")
        beta_max = _read_beta_max(
            reader, entry, kind, (robot, trajectory, duration, controller), gains
        )
        law_spec = LawSpec(
            kind=kind,
            kp0=_scalar_if_isotropic(gains.kp0),
            kd0=_scalar_if_isotropic(gains.kd0),
            schedule=schedule,
            beta_max=beta_max,
            q_cutoff=float(entry["q_cutoff"]) if "q_cutoff" in entry else Q_CUTOFF,
            **_model_options(reader, entry, kind, robot, trajectory, torque_limit, controller),
        )
        try:
            law = law_spec.build(name)
        except ConfigError as exc:
            raise reader.error(where, exc.name or "law", str(exc), exc.value) from exc
        try:
            law.check(n_trials, robot.nv)
        except ConfigError as exc:
            own_key = LAWS[kind].model_based or exc.name == "beta_max"
            key = exc.name if own_key and exc.name else "schedule"
            raise reader.error(where, key, str(exc), exc.value) from exc
        initial = lookup(entry, CASE_KEYS, "initial_feedforward")
        if initial not in INITIAL_FEEDFORWARDS:
            raise reader.error(
                where,
                "initial_feedforward",
                f"must be one of {', '.join(map(repr, INITIAL_FEEDFORWARDS))}, got {initial!r}",
            )
        cases.append(Case(name=name, law=law, law_spec=law_spec, initial_feedforward=initial))
    return tuple(cases)


def _sampled_defaults(
    robot: RobotModel, trajectory: Trajectory, duration: float, controller: JointController
) -> Any:
    """The default gains for the controller (:func:`~pd_ilc.analysis.sampled_default_gains`)."""
    from ..analysis.sampled_gains import sampled_default_gains

    return sampled_default_gains(robot, trajectory, duration, controller)


def _read_schedule(reader: TomlReader, entry: dict[str, Any], kind: str) -> Any:
    """A case's schedule: a name of the registry or a list of numbers; None when absent."""
    where = ("case",)
    if not LAWS[kind].takes_schedule:
        if "schedule" in entry:
            raise reader.error(where, "schedule", f"the {kind} law has no schedule (beta = 1)")
        return None
    raw = lookup(entry, CASE_KEYS, "schedule")
    if isinstance(raw, str):
        if raw not in SCHEDULES:
            raise reader.error(
                where,
                "schedule",
                f"must be one of {sorted(SCHEDULES)} or an array, got {raw!r}",
            )
        return SCHEDULES[raw]
    if not all(is_number(b) for b in raw):
        raise reader.error(
            where,
            "schedule",
            f"expected an array of numbers beta(0), beta(1), ..., got {raw!r}",
            raw,
        )
    return [float(b) for b in raw]


def _read_beta_max(
    reader: TomlReader,
    entry: dict[str, Any],
    kind: str,
    arm: tuple[RobotModel, Trajectory, float, JointController | None],
    gains: Any,
) -> float | None:
    """A case's cap of the schedule: a number, ``"stable"`` resolved, or None when absent.

    ``"stable"`` is the largest beta whose gains pass the sampled stability check
    (:func:`pd_ilc.analysis.stable_beta`) with the experiment's controller; infinity (no
    cap) when every beta up to the search limit passes.
    """
    where = ("case",)
    if "beta_max" not in entry:
        return None
    raw = entry["beta_max"]
    if not LAWS[kind].takes_schedule:
        raise reader.error(where, "beta_max", f"the {kind} law has no schedule to cap", raw)
    if isinstance(raw, str):
        if raw != "stable":
            raise reader.error(
                where,
                "beta_max",
                f'must be a number or "stable", got {raw!r}',
                raw,
            )
        return _stable_cap(reader, arm, gains)
    try:
        return check_beta_max(raw)
    except ConfigError as exc:
        raise reader.error(where, "beta_max", str(exc), raw) from exc


def _stable_cap(
    reader: TomlReader,
    arm: tuple[RobotModel, Trajectory, float, JointController | None],
    gains: Any,
) -> float | None:
    """``beta_max = "stable"``: the largest stable beta of the controller's loop."""
    from ..analysis.sampled_stability import sampled_loop, stable_beta
    from ..errors import UnstableGainsError

    robot, trajectory, duration, controller = arm
    if controller is None or not controller.sampled:
        raise reader.error(
            ("case",),
            "beta_max",
            'beta_max = "stable" needs the arm\'s sampled joint controller: add a '
            '[controller] table (e.g. frequency = 1000.0, hold = "zoh", delay = 0), or give '
            "beta_max a number",
            "stable",
        )
    loop = sampled_loop(robot, trajectory, controller, duration)
    try:
        beta = stable_beta(loop, gains.kp0, gains.kd0)
    except UnstableGainsError as exc:
        raise reader.error(("case",), "beta_max", str(exc), "stable") from exc
    return None if beta == float("inf") else beta


def _model_options(
    reader: TomlReader,
    entry: dict[str, Any],
    kind: str,
    robot: RobotModel,
    trajectory: Trajectory,
    torque_limit: Any,
    controller: JointController | None = None,
) -> dict[str, Any]:
    """The LawSpec fields of the arm and of a model-based law's options.

    A model-based law is given the experiment's torque limit and its sampled joint
    controller (it learns on the lifted model of the loop the arm runs).
    """
    allowed = LAWS[kind].options
    for key in (
        "linearize",
        "q_position",
        "q_velocity",
        "r",
        "gamma",
        "model_iterations",
        "constraints",
        "max_torque_rate",
        "position_limits",
        "velocity_limits",
        "identify",
        "refit",
    ):
        if key in entry and key not in allowed:
            raise reader.error(
                ("case",), key, f"the {kind} law has no option {key!r} (options: {list(allowed)})"
            )
    # Every case carries the arm, so that a comparison or a sweep can build a model-based
    # law from it.
    fields: dict[str, Any] = {"robot": robot, "trajectory": trajectory}
    if LAWS[kind].model_based:
        options = {key: entry[key] for key in allowed if key in entry}
        if "identify" in entry:
            options["identify"] = _identify_set(reader, entry["identify"])
        if isinstance(entry.get("position_limits"), dict):
            options["position_limits"] = _position_pair(reader, entry["position_limits"])
        if torque_limit is not None:
            options["torque_limit"] = torque_limit
        if controller is not None and controller.sampled:
            options["controller"] = controller
        fields["options"] = options
    return fields


#: The keys of a case's ``position_limits = { ... }``.
POSITION_LIMIT_KEYS: dict[str, Key] = {
    "lower": Key(
        (int, float, list), "the lower bounds, one or one per joint", "rad", default_text="none"
    ),
    "upper": Key(
        (int, float, list), "the upper bounds, one or one per joint", "rad", default_text="none"
    ),
}


def _position_pair(reader: TomlReader, raw: dict[str, Any]) -> tuple[Any, Any]:
    """A case's ``position_limits = { lower = ..., upper = ... }`` as the pair."""
    where = ("case", "position_limits")
    reader.check(raw, POSITION_LIMIT_KEYS, where)
    for key in ("lower", "upper"):
        if key not in raw:
            raise reader.error(
                where,
                key,
                "position_limits needs both lower and upper (one or one per joint) [rad]",
            )
    return raw["lower"], raw["upper"]


def _identify_set(reader: TomlReader, raw: Any) -> IdentificationSet:
    """A case's ``identify = { ... }`` as the parameters to identify."""
    where = ("case", "identify")
    if not isinstance(raw, dict):
        raise reader.error(
            ("case",), "identify", 'expected a table, e.g. { payload = "tool0", friction = true }'
        )
    reader.check(raw, IDENTIFY_KEYS, where)
    try:
        return IdentificationSet(
            payload=raw.get("payload"),
            links=tuple(raw.get("links", ())),
            friction=bool(lookup(raw, IDENTIFY_KEYS, "friction")),
            velocity_scale=float(lookup(raw, IDENTIFY_KEYS, "velocity_scale")),
        )
    except ConfigError as exc:
        raise reader.error(where, exc.name or "identify", str(exc), exc.value) from exc


def _scalar_if_isotropic(matrix: np.ndarray) -> Any:
    """A scalar gain when the matrix is c I (so the law describes itself as the paper's)."""
    diag = np.diag(matrix)
    if np.allclose(matrix, np.diag(diag), rtol=0, atol=0) and np.all(diag == diag[0]):
        return float(diag[0])
    return matrix


__all__ = ["CASE_KEYS", "POSITION_LIMIT_KEYS", "Case", "build_cases"]
