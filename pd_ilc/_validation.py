"""Checks of input values shared by the public classes and functions (private).

Arrays, gains, positive and whole numbers, seeds, one of a set of choices; the checks of
argument *types* at the public entry points are in :mod:`pd_ilc._arguments`.
"""

from __future__ import annotations

import math
import types
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ArgumentTypeError, ConfigError, NonFiniteError, ShapeError

FloatArray = NDArray[np.float64]
#: Indices into an array (e.g. the samples an operator acts on).
IndexArray = NDArray[np.intp]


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


def finite_float(value: Any, name: str) -> float:
    """Return ``value`` as a float if it is a finite number, else raise ConfigError."""
    number = real_number(value, name)
    if not math.isfinite(number):
        raise ConfigError(f"{name} must be a finite number, got {value!r}", name=name, value=value)
    return number
