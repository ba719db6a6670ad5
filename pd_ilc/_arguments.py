"""Checks of argument types at the public entry points (private).

:func:`check_arguments`, :func:`check_paths` and :func:`check_name` raise
:class:`~pd_ilc.errors.ArgumentTypeError` (a ``TypeError``) or
:class:`~pd_ilc.errors.UnknownNameError` (a ``KeyError``) naming the argument, what came
and what is expected, instead of the ``AttributeError`` or ``TypeError`` that the first use
of the value would raise deep inside. The checks of values are :mod:`pd_ilc._validation`'s.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import os
import sys
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any

from ._validation import positive_float, positive_int, shown
from .errors import ArgumentTypeError, ConfigError, UnknownNameError


@dataclass(frozen=True)
class _Kind:
    """What an argument of the public API takes.

    Attributes:
        classes: the classes accepted, by import path (``"pd_ilc.model.robot.RobotModel"``):
            this module sits below them all, so they are looked up when a check runs (in
            ``sys.modules``, where the caller's own imports have put them).
        expected: what the message says is expected, with an example.
        none: None is accepted (the default of an optional argument).
        function: any callable is accepted (a function of the trial index).
        strings: any string is accepted (a name the callee checks).
        sequence: a list or tuple of such values (not a string or a mapping).
        label: the argument's name in the message (default the kind's).
        item: what an item of a sequence is, for the message (``"a LearningRun"``).
    """

    classes: tuple[str, ...]
    expected: str
    none: bool = False
    function: bool = False
    strings: bool = False
    sequence: bool = False
    label: str | None = None
    item: str = "one of them"


_LAW = "pd_ilc.ilc.laws.base.LearningLaw"
_LAW_EXAMPLE = "SwitchedPDLaw(kp0=210.0, kd0=210.0) or make_law('switched', kp0=210.0, kd0=210.0)"
_ROBOT = "pd_ilc.model.robot.RobotModel"
_PLANT = "pd_ilc.sim.plant.Plant"

#: The arguments :func:`check_arguments` checks, by kind (the keyword it is given as).
KINDS: dict[str, _Kind] = {
    "robot": _Kind((_ROBOT,), "a RobotModel, e.g. pd_ilc.load_robot('paper')"),
    "trajectory": _Kind(
        ("pd_ilc.model.trajectory.Trajectory",),
        "a trajectory (with .nv and .evaluate(t)), e.g. pd_ilc.paper_trajectory() or "
        "SumOfSines(amplitudes=..., frequencies=...)",
    ),
    "law": _Kind((_LAW,), f"a learning law, e.g. {_LAW_EXAMPLE}"),
    "laws": _Kind(
        (_LAW, "pd_ilc.ilc.loop.LearningRun"),
        f"a list of learning laws (or LearningRun), e.g. [{_LAW_EXAMPLE}]",
        sequence=True,
        item="a learning law or a LearningRun",
    ),
    "law_names": _Kind(
        (_LAW,),
        "a list of learning laws or law names, e.g. ['switched', 'fixed']",
        strings=True,
        sequence=True,
        item="a learning law or a law name",
        label="laws",
    ),
    "runs": _Kind(
        ("pd_ilc.ilc.loop.LearningRun",),
        "a list of LearningRun, e.g. [LearningRun(law=SwitchedPDLaw(210.0, 210.0))]",
        sequence=True,
        item="a LearningRun",
    ),
    "resume_from": _Kind(
        ("pd_ilc.ilc.history.TrialRecord",),
        "a list of TrialRecord (trials 0 .. k-1 of an interrupted run), e.g. history.trials",
        sequence=True,
        item="a TrialRecord",
    ),
    "plant": _Kind(
        (_ROBOT, _PLANT),
        "a RobotModel, a Plant or a function of the trial index giving either (e.g. "
        "MujocoPlant(robot), PayloadSchedule(robot, 'tool0', {3: 2.0})), or None",
        none=True,
        function=True,
    ),
    "integrator": _Kind(
        ("pd_ilc.sim.integrators.Integrator",),
        "Rodas4P2(...), Rodas3(...), Dopri5(...), Bdf(...) or one of their names ['rodas4p2', "
        "'rodas3', 'dopri5', 'bdf'], e.g. integrator=Rodas4P2(rtol=1e-8)",
        none=True,
        strings=True,
    ),
    "experiment": _Kind(
        ("pd_ilc.config.experiment.Experiment",),
        "an Experiment, e.g. pd_ilc.load_experiment('arm.toml')",
    ),
    "experiment_source": _Kind(
        ("pd_ilc.config.experiment.Experiment", "os.PathLike"),
        "an Experiment or the path of its TOML file, e.g. 'arm.toml'",
        strings=True,
        label="experiment",
    ),
    "frame": _Kind((), "a frame name (a URDF link or joint name, e.g. 'tool0')", strings=True),
    "link": _Kind((), "a link name (a URDF link, e.g. 'wrist_3_link')", strings=True),
    "joint": _Kind((), "a joint name (a URDF joint, e.g. 'elbow_joint')", strings=True),
    "changes": _Kind(
        ("collections.abc.Mapping",),
        "a mapping {first trial: payload mass [kg]}, e.g. {3: 2.0}",
    ),
    "law_name": _Kind((), "a law name, e.g. 'switched'", strings=True, label="kind"),
    "trial_settings": _Kind(
        ("pd_ilc.sim.settings.TrialSettings",),
        "a TrialSettings (or None), e.g. TrialSettings(torque_limit=robot.effort_limit)",
        none=True,
        label="settings",
    ),
    "run_settings": _Kind(
        ("pd_ilc.sim.settings.RunSettings",),
        "a RunSettings, e.g. RunSettings(n_trials=6, duration=5.0)",
        label="settings",
    ),
    "trial_specs": _Kind(
        ("pd_ilc.sim.batch.TrialSpec",),
        "a list of TrialSpec, e.g. [TrialSpec(kp=210.0, kd=210.0)]",
        sequence=True,
        item="a TrialSpec",
        label="specs",
    ),
    "run_specs": _Kind(
        ("pd_ilc.config.run_spec.RunSpec",),
        "a list of RunSpec, e.g. experiment.runs()",
        sequence=True,
        item="a RunSpec",
        label="specs",
    ),
    "scenarios": _Kind(
        ("pd_ilc.runs.scenarios.Scenario",),
        "a list of Scenario (e.g. standard_scenarios(experiment)), or None",
        none=True,
        sequence=True,
        item="a Scenario",
    ),
    "names": _Kind(
        (),
        "a list of names, or None",
        none=True,
        strings=True,
        sequence=True,
        item="a name (a string)",
    ),
    "linearization": _Kind(
        ("pd_ilc.analysis.linearize.Linearization",),
        "a Linearization, e.g. linearize(robot, trajectory, t)",
        label="lin",
    ),
    "paper_case": _Kind(
        ("pd_ilc.config.paper.PaperCase",),
        "a PaperCase (e.g. pd_ilc.config.paper.paper_case()), or None",
        none=True,
        label="case",
    ),
    "model": _Kind(
        ("pinocchio.Model",),
        "a pinocchio.Model (pd_ilc.load_robot builds the RobotModel around one)",
    ),
    "friction": _Kind(
        ("pd_ilc.model.friction.JointFriction",),
        "a JointFriction (e.g. JointFriction(viscous=[0.8] * nv, coulomb=[0.5] * nv)), or None",
        none=True,
    ),
    "package_dirs": _Kind(
        ("os.PathLike",),
        "a list of folders (str or pathlib.Path) that package:// mesh paths resolve in",
        strings=True,
        sequence=True,
        item="a folder (a str or a pathlib.Path)",
    ),
    "result": _Kind(
        ("pd_ilc.sim.result.TrialResult",),
        "a TrialResult (a trial's outcome, e.g. simulate_trial(...))",
    ),
}


def _classes(kind: _Kind) -> tuple[type, ...]:
    found = []
    for path in kind.classes:
        module, _, name = path.rpartition(".")
        loaded = sys.modules.get(module) or importlib.import_module(module)
        found.append(getattr(loaded, name))
    return tuple(found)


def _accepted(value: Any, kind: _Kind, classes: tuple[type, ...]) -> bool:
    if value is None:
        return kind.none
    if isinstance(value, str):
        return kind.strings
    if isinstance(value, type):  # a class where an instance goes (runtime protocols pass it)
        return False
    if isinstance(value, classes):
        return True
    return kind.function and callable(value)


def check_argument(value: Any, kind: str, name: str | None = None) -> Any:
    """Return ``value`` if it is of ``kind`` (:data:`KINDS`), else raise ArgumentTypeError.

    Args:
        value: the argument as given.
        kind: its kind, a key of :data:`KINDS`.
        name: the argument's name in the message (default the kind's label).

    Raises:
        ArgumentTypeError: the message names the argument, what came and what is expected.
    """
    spec = KINDS[kind]
    label = name or spec.label or kind
    classes = _classes(spec)
    if spec.sequence and value is not None:
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Collection):
            raise ArgumentTypeError(
                f"{label} must be {spec.expected}, got {shown(value)}",
                name=label,
                value=value,
                expected=spec.expected,
            )
        items = dataclasses.replace(spec, none=False, sequence=False)  # None is not an item
        for i, item in enumerate(value):
            if not _accepted(item, items, classes):
                raise ArgumentTypeError(
                    f"{label}[{i}] must be {spec.item}, got {shown(item)}",
                    name=label,
                    value=item,
                    expected=spec.expected,
                )
        return value
    if not _accepted(value, spec, classes):
        raise ArgumentTypeError(
            f"{label} must be {spec.expected}, got {shown(value)}",
            name=label,
            value=value,
            expected=spec.expected,
        )
    return value


#: Checks of scalars, by the name they are given as (:func:`check_arguments`).
_SCALARS: dict[str, Callable[[Any, str], Any]] = {
    "n_trials": positive_int,
    "duration": positive_float,
    "dt": positive_float,
}


def check_arguments(**values: Any) -> None:
    """Check each argument against its kind, the keyword it is given as (:data:`KINDS`).

    ``check_arguments(robot=robot, trajectory=trajectory)`` at the top of an entry point;
    ``n_trials``, ``duration`` and ``dt`` are checked as numbers.

    Raises:
        ArgumentTypeError: an argument of the wrong type (named, with what is expected).
        ConfigError: a number out of its domain.
    """
    for kind, value in values.items():
        if kind in _SCALARS:
            _SCALARS[kind](value, kind)
        else:
            check_argument(value, kind)


def check_paths(**paths: Any) -> None:
    """Check that each argument is a path: a ``str`` or an ``os.PathLike`` (``pathlib.Path``).

    Raises:
        ArgumentTypeError: another type (None, bytes, a number, ...), named by its keyword.
    """
    for name, value in paths.items():
        if not isinstance(value, (str, os.PathLike)) or isinstance(value, bytes):
            expected = "a path (a str or a pathlib.Path), e.g. 'results/run1'"
            raise ArgumentTypeError(
                f"{name} must be {expected}, got {shown(value)}",
                name=name,
                value=value,
                expected=expected,
            )
        if not os.fspath(value).strip():
            raise ConfigError(
                f"{name} is an empty path ({os.fspath(value)!r}); give a file or folder name",
                name=name,
                value=value,
            )


def check_name(value: Any, choices: Collection[str], name: str, *, what: str) -> str:
    """Return ``value`` if it is one of ``choices``, else raise.

    Args:
        value: the name as given.
        choices: the known names, in the order the message lists them.
        name: the argument's name.
        what: what the names name, for the message (``"metric"``).

    Raises:
        ArgumentTypeError: not a string.
        UnknownNameError: a string that is none of ``choices`` (a ``KeyError``).
    """
    known = tuple(choices)
    if not isinstance(value, str):
        raise ArgumentTypeError(
            f"{name} must be a {what} name, one of {list(known)}, got {shown(value)}",
            name=name,
            value=value,
            expected=f"one of {list(known)}",
        )
    if value not in known:
        close = difflib.get_close_matches(value, known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UnknownNameError(
            f"unknown {what} {value!r}{hint}; choose from {list(known)}",
            name=name,
            value=value,
            choices=known,
        )
    return value


__all__ = [
    "KINDS",
    "check_argument",
    "check_arguments",
    "check_name",
    "check_paths",
]
