"""Exceptions raised by pd-ilc.

Every error the library raises on purpose derives from :class:`PdIlcError`, and also from
the built-in exception it refines, so ``except ValueError`` keeps working for callers that
do not know pd-ilc. Messages say what was wrong, the offending value, and what to do.
"""

from __future__ import annotations

from typing import Any


class PdIlcError(Exception):
    """Base class of every error pd-ilc raises on purpose."""


class ConfigError(PdIlcError, ValueError):
    """A configuration value is out of its domain (a gain, a schedule, a step, ...).

    Attributes:
        name: the parameter that was wrong.
        value: the offending value.
    """

    def __init__(self, message: str, *, name: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.name = name
        self.value = value


class ShapeError(ConfigError):
    """An array has the wrong shape for the robot or the time grid."""


class NonFiniteError(ConfigError):
    """An input array holds NaN or infinity."""


class RobotModelError(PdIlcError, ValueError):
    """A robot description could not be loaded or is not supported.

    Attributes:
        source: the path or name that was asked for.
    """

    def __init__(self, message: str, *, source: str | None = None) -> None:
        super().__init__(message)
        self.source = source


class RobotFileNotFoundError(RobotModelError, FileNotFoundError):
    """A URDF file (or a bundled robot name) does not exist."""


class DivergenceError(PdIlcError, ArithmeticError):
    """A trial's state became non-finite or left the sane range.

    Attributes:
        cause: ``"integrator"`` when the integrator could not meet its tolerance (the
            numerical method failed), ``"control"`` when the integrator was accurate but
            the closed loop itself ran away (gains, schedule, learned feedforward),
            ``"input"`` when an input the user gave was implausible before the failure (a
            disturbance far above the joints' effort limits).
        trial: the trial index, when known.
        time: the time at which it happened [s].
    """

    def __init__(
        self,
        message: str,
        *,
        cause: str,
        time: float,
        trial: int | None = None,
    ) -> None:
        super().__init__(message)
        self.cause = cause
        self.time = time
        self.trial = trial


class HistoryFormatError(PdIlcError, ValueError):
    """A saved history is truncated, tampered with, or of an unknown format."""


class MissingDependencyError(PdIlcError, ImportError):
    """An optional dependency is not installed; the message names the extra that installs it.

    Attributes:
        name: the module that could not be imported (as :class:`ImportError`'s).
        extra: the pd-ilc extra that installs it (``pip install "pd-ilc[<extra>]"``).
    """

    def __init__(self, message: str, *, name: str, extra: str) -> None:
        super().__init__(message, name=name)
        self.extra = extra


class ViewerError(PdIlcError, RuntimeError):
    """The meshcat viewer could not do its job (its server did not start, or is gone)."""
