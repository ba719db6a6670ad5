"""Repeatable torque disturbances Ta(t).

The paper's plant (eq. 1) is ``D q'' + C q' + G + Ta = T``: the disturbance enters on the
left, i.e. it *subtracts* from the applied torque. Every disturbance follows one protocol,
:class:`Disturbance`: ``evaluate(t: (n_t,)) -> (n_t, nv)`` [N m]. Repeatable means the same
function of time in every trial.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, check_shape
from .errors import ConfigError


@runtime_checkable
class Disturbance(Protocol):
    """A torque disturbance Ta(t) of ``nv`` joints."""

    @property
    def nv(self) -> int:
        """Number of joints."""
        ...

    def evaluate(self, t: FloatArray) -> FloatArray:
        """Ta at times ``t: (n_t,)`` [s], (n_t, nv) [N m]."""
        ...


@dataclass(frozen=True)
class NoDisturbance:
    """Ta(t) = 0."""

    nv: int

    def evaluate(self, t: FloatArray) -> FloatArray:
        """Zeros, (n_t, nv)."""
        return np.zeros((np.size(t), self.nv))


@dataclass(frozen=True)
class PaperDisturbance:
    """The paper's Section 5 disturbance Ta = [0.3 a sin t, 0.1 a (1 - e^-t)] [N m].

    Args:
        amplitude: the paper's ``a`` (1 in the reference case).
    """

    amplitude: float = 1.0
    nv: int = 2

    def __post_init__(self) -> None:
        if not np.isfinite(self.amplitude):
            raise ConfigError(
                f"disturbance amplitude must be finite, got {self.amplitude!r}",
                name="amplitude",
                value=self.amplitude,
            )
        if self.nv != 2:
            raise ConfigError(
                f"the paper's disturbance is for the 2-link arm (nv = 2), got nv = {self.nv}",
                name="nv",
                value=self.nv,
            )

    def evaluate(self, t: FloatArray) -> FloatArray:
        """Ta at ``t: (n_t,)``, (n_t, 2) [N m]."""
        time = np.asarray(t, dtype=np.float64)
        a = self.amplitude
        return np.stack([0.3 * a * np.sin(time), 0.1 * a * (1.0 - np.exp(-time))], axis=-1)


@dataclass(frozen=True)
class CallableDisturbance:
    """A disturbance from a callable ``f(t: (n_t,)) -> (n_t, nv)`` [N m]."""

    function: Callable[[FloatArray], ArrayLike]
    nv: int

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise ConfigError(
                f"disturbance must be callable, got {self.function!r}",
                name="disturbance",
                value=self.function,
            )

    def evaluate(self, t: FloatArray) -> FloatArray:
        """Ta at ``t``, (n_t, nv) [N m]."""
        time = np.atleast_1d(np.asarray(t, dtype=np.float64))
        value = np.asarray(self.function(time), dtype=np.float64)
        if value.ndim == 1 and self.nv == 1:
            value = value[:, None]
        return check_shape(value, (time.size, self.nv), "disturbance(t)")
