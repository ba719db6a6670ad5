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


class ArgumentTypeError(ConfigError, TypeError):
    """An argument is of the wrong type: None, a string, a function ... where a robot goes.

    A :class:`ConfigError` too (so also a ``ValueError``): code that catches ConfigError
    for a bad argument keeps working, and ``except TypeError`` catches it as Python's own.

    Attributes:
        name: the argument.
        value: what came.
        expected: what the argument takes, as the message says it.
    """

    def __init__(
        self,
        message: str,
        *,
        name: str | None = None,
        value: Any = None,
        expected: str | None = None,
    ) -> None:
        super().__init__(message, name=name, value=value)
        self.expected = expected


class UnknownNameError(PdIlcError, KeyError):
    """A name that is none of the known ones (a metric, a case, ...).

    Attributes:
        name: the argument.
        value: the name that came.
        choices: the known names.
    """

    def __init__(
        self,
        message: str,
        *,
        name: str | None = None,
        value: Any = None,
        choices: tuple[str, ...] = (),
    ) -> None:
        super().__init__(message)
        self.name = name
        self.value = value
        self.choices = tuple(choices)

    def __str__(self) -> str:  # KeyError's own shows the repr of its argument
        return str(self.args[0])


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


class DivergedTrialError(DivergenceError):
    """A trial logged on a real arm diverged: its error passed the bound, or it was cut short.

    Attributes:
        reason: ``"max_error"`` or ``"cut_short"``.
        details: the JSON-able facts (:class:`pd_ilc.session.diverged.DivergedTrial`).
    """

    def __init__(
        self, message: str, *, reason: str, time: float, trial: int, details: dict[str, object]
    ) -> None:
        super().__init__(message, cause="control", time=time, trial=trial)
        self.reason = reason
        self.details = details


class UnstableGainsError(ConfigError):
    """Gains whose sampled joint loop fails the frozen-time stability check.

    Attributes:
        scale: the largest factor (< 1) on the gains that passes, or 0 when none was found.
        radius: the largest spectral radius of the loop with the gains as given.
        trial: the trial whose gains failed, when known.
        beta: that trial's gain scale beta(j), when known.
        beta_max: the largest stable beta for the same base gains (0 when even beta = 1
            fails), when known.
    """

    def __init__(
        self,
        message: str,
        *,
        scale: float,
        radius: float,
        trial: int | None = None,
        beta: float | None = None,
        beta_max: float | None = None,
    ) -> None:
        super().__init__(message, name="kp0", value=radius)
        self.scale = scale
        self.radius = radius
        self.trial = trial
        self.beta = beta
        self.beta_max = beta_max


class IdentificationError(PdIlcError, ValueError):
    """Recorded trials that cannot identify the parameters asked for.

    A parameter set the motion cannot tell apart (rank-deficient), too few samples, a
    trial that diverged, or an estimate no physical arm has (negative friction).

    Attributes:
        parameters: the parameters concerned (``"payload.m"``, ``"shoulder_pan_joint.viscous"``).
        trial: the trial concerned (its position among the trials given), when one is.
    """

    def __init__(
        self, message: str, *, parameters: tuple[str, ...] = (), trial: int | None = None
    ) -> None:
        super().__init__(message)
        self.parameters = tuple(parameters)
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


class StorageError(PdIlcError, OSError):
    """A file could not be written: no room, a size limit, a quota, or no write permission.

    The disk is full, the file would exceed the process's file-size limit (``ulimit -f``)
    or the user's quota, or the place is read-only or not writable. Raised by every write
    pd-ilc makes (:func:`pd_ilc._files.storage_faults`). What was written before stays
    valid: a result folder or a session can be continued once there is room (the message
    says how).

    Attributes:
        errno: the operating system's error number (``errno.ENOSPC``, ``errno.EFBIG``, ...).
        path: the file (or folder) that was being written.
        needed: the bytes the file needed, or None where that is not known.
        way_on: what to do once the cause is fixed (``--resume``, reopening the session).
    """

    def __init__(
        self,
        message: str,
        *,
        errno: int | None = None,
        path: str | None = None,
        needed: int | None = None,
        way_on: str | None = None,
    ) -> None:
        super().__init__(message)
        self.errno = errno
        self.filename = path
        self.path = path
        self.needed = needed
        self.way_on = way_on

    def __str__(self) -> str:
        return str(self.args[0])

    def __reduce__(self) -> tuple[Any, ...]:
        options = {"errno": self.errno, "path": self.path, "needed": self.needed}
        return (_rebuild_storage_error, (str(self), options, self.way_on))


def _rebuild_storage_error(
    message: str, options: dict[str, Any], way_on: str | None
) -> StorageError:
    return StorageError(message, way_on=way_on, **options)
