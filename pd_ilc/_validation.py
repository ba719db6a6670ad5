"""Input checks shared by the public classes and functions (private).

Two kinds: checks of values (arrays, gains, positive numbers) and checks of types at the
public entry points (:func:`check_arguments`, :func:`check_paths`, :func:`check_name`),
which raise :class:`~pd_ilc.errors.ArgumentTypeError` (a ``TypeError``) or
:class:`~pd_ilc.errors.UnknownNameError` (a ``KeyError``) naming the argument, what came
and what is expected, instead of the ``AttributeError`` or ``TypeError`` that the first use
of the value would raise deep inside.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import math
import os
import sys
import types
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ArgumentTypeError, ConfigError, NonFiniteError, ShapeError, UnknownNameError

FloatArray = NDArray[np.float64]


def frozen(array: FloatArray) -> FloatArray:
    """Return ``array`` marked read-only (it must be owned, not a caller's array)."""
    array.setflags(write=False)
    return array


def as_float_array(value: ArrayLike, name: str) -> FloatArray:
    """Convert to a float64 array (a copy), raising :class:`ConfigError` if impossible."""
    try:
        array = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            f"{name} must be numeric, got {value!r} ({type(value).__name__})",
            name=name,
            value=value,
        ) from exc
    return array


def check_finite(array: FloatArray, name: str) -> FloatArray:
    """Raise :class:`NonFiniteError` naming the first non-finite entry of ``array``."""
    bad = ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise NonFiniteError(
            f"{name} holds a non-finite value {float(array[index])} at index {index}; "
            "every input must be finite (check the data that produced it)",
            name=name,
            value=array[index],
        )
    return array


def check_shape(array: FloatArray, shape: tuple[int | None, ...], name: str) -> FloatArray:
    """Raise :class:`ShapeError` unless ``array.shape`` matches ``shape`` (None = any)."""
    ok = array.ndim == len(shape) and all(
        want is None or want == got for want, got in zip(shape, array.shape, strict=False)
    )
    if not ok:
        cells = ["any" if s is None else str(s) for s in shape]
        pretty = "(" + ", ".join(cells) + ("," if len(cells) == 1 else "") + ")"
        raise ShapeError(
            f"{name} has shape {array.shape}, expected {pretty}",
            name=name,
            value=array.shape,
        )
    return array


def as_gain_matrix(
    value: ArrayLike, nv: int, name: str, *, semidefinite: bool = False
) -> FloatArray:
    """Turn a scalar, a vector of nv or an (nv, nv) matrix into a checked gain matrix.

    The matrix must be symmetric positive definite, as the paper requires of Kp0 and Kd0
    (positive semi-definite with ``semidefinite=True``: zero gains switch feedback off).

    Returns:
        (nv, nv) read-only array.
    """
    array = check_finite(as_float_array(value, name), name)
    if array.ndim == 0:
        matrix = float(array) * np.eye(nv)
    elif array.ndim == 1:
        check_shape(array, (nv,), name)
        matrix = np.diag(array)
    else:
        matrix = check_shape(array, (nv, nv), name)
    if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=1e-12):
        raise ConfigError(
            f"{name} must be symmetric, got {matrix.tolist()}; give a scalar, a vector of "
            f"{nv} diagonal entries or a symmetric matrix",
            name=name,
            value=matrix,
        )
    eig_min = float(np.linalg.eigvalsh(matrix).min())
    if eig_min < 0.0 or (eig_min == 0.0 and not semidefinite):
        kind = "positive semi-definite" if semidefinite else "positive definite"
        raise ConfigError(
            f"{name} must be {kind}, but its smallest eigenvalue is {eig_min:g} "
            f"(value {matrix.tolist()}); use positive gains",
            name=name,
            value=matrix,
        )
    return frozen(np.array(matrix, dtype=np.float64))


def real_number(value: Any, name: str) -> float:
    """Return ``value`` as a float if it is a real number, else raise ArgumentTypeError.

    Booleans, strings, None, arrays and other objects are refused (``True`` and ``"1"`` are
    not numbers here); NaN and infinity pass (the callers bound the value).
    """
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()  # a NumPy scalar in an array: a number
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ArgumentTypeError(
            f"{name} must be a number, got {shown(value)}",
            name=name,
            value=value,
            expected="a number",
        )
    return float(value)


def positive_float(value: Any, name: str) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ConfigError.

    Booleans and strings are refused (``True`` and ``"1"`` are not numbers here):
    :class:`~pd_ilc.errors.ArgumentTypeError`.
    """
    number = real_number(value, name)
    if not np.isfinite(number) or number <= 0.0:
        raise ConfigError(
            f"{name} must be a finite positive number, got {value!r}", name=name, value=value
        )
    return number


def positive_int(value: Any, name: str) -> int:
    """Return ``value`` as an int if it is a whole number >= 1, else raise ConfigError.

    Whole floats (``6.0``) are accepted; booleans, strings and NaN are not.
    """
    return whole_number(value, name, minimum=1, what="a positive integer")


def whole_number(value: Any, name: str, *, minimum: int = 0, what: str | None = None) -> int:
    """Return ``value`` as an int if it is a whole number >= ``minimum``, else raise.

    Whole floats (``6.0``) are accepted; NaN is not.

    Raises:
        ArgumentTypeError: not a number (a string, None, a boolean, an object).
        ConfigError: a number that is not whole, or below ``minimum``.
    """
    expected = what or f"an integer >= {minimum}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ArgumentTypeError(
            f"{name} must be {expected}, got {shown(value)}",
            name=name,
            value=value,
            expected=expected,
        )
    whole = isinstance(value, (int, np.integer))
    if isinstance(value, (float, np.floating)) and np.isfinite(value):
        whole = float(value).is_integer()
    if not whole or value < minimum:
        raise ConfigError(f"{name} must be {expected}, got {value!r}", name=name, value=value)
    return int(value)


def check_one_of(value: Any, choices: Iterable[Any], name: str) -> None:
    """Raise ConfigError unless ``value`` is one of ``choices`` (the message lists them)."""
    allowed = list(choices)
    if value not in allowed:
        raise ConfigError(
            f"{name} must be one of {allowed}, got {value!r}", name=name, value=value
        )


def check_seed(value: Any, name: str) -> int:
    """Return ``value`` as an int if it is an integer >= 0 (an entry of a SeedSequence).

    Raises:
        ArgumentTypeError: not a number.
        ConfigError: a number that is not whole, or negative.
    """
    return whole_number(value, name, what="an integer >= 0 (NumPy's SeedSequence)")


# -- types at the public entry points -------------------------------------------------------


def shown(value: Any) -> str:
    """``value`` for a message: its repr (cut at 80 characters) and its type."""
    if isinstance(value, type):
        return f"the class {value.__name__} (an instance is needed: {value.__name__}(...))"
    if isinstance(value, (types.FunctionType, types.BuiltinFunctionType, types.MethodType)):
        return f"the function {value.__qualname__}"
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return f"{text} ({type(value).__name__})"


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


def finite_float(value: Any, name: str) -> float:
    """Return ``value`` as a float if it is a finite number, else raise ConfigError."""
    number = real_number(value, name)
    if not math.isfinite(number):
        raise ConfigError(f"{name} must be a finite number, got {value!r}", name=name, value=value)
    return number
