"""Measurement noise on what the controller sees, reproducible per trial.

The PD feedback and the learning law act on measured q + n_q and q' + n_q'; the plant
moves on its true state. Every noise model follows one protocol, :class:`MeasurementNoise`:
``sample(trial, t, nv) -> (n_q, n_q')``, each ``(n_steps, nv)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_seed, frozen
from ..errors import ConfigError


@runtime_checkable
class MeasurementNoise(Protocol):
    """Noise samples on the output grid for one trial."""

    def sample(self, trial: int, t: FloatArray, nv: int) -> tuple[FloatArray, FloatArray]:
        """Noise on q [rad] and on q' [rad/s] at the grid ``t: (n_steps,)``."""
        ...


@dataclass(frozen=True)
class GaussianNoise:
    """White Gaussian noise per grid sample, independent per joint and trial.

    Trial j draws from the seed sequence ``(seed, j)``: the same seed gives the same run,
    another seed another one.

    Args:
        q_std: standard deviation on q [rad].
        dq_std: standard deviation on q' [rad/s].
        seed: base seed.
    """

    q_std: float
    dq_std: float
    seed: int = 0

    def __post_init__(self) -> None:
        check_seed(self.seed, "seed")
        for name in ("q_std", "dq_std"):
            value = getattr(self, name)
            if not _is_number(value) or not np.isfinite(value) or value < 0:
                raise ConfigError(
                    f"{name} must be a finite standard deviation >= 0, got {value!r}",
                    name=name,
                    value=value,
                )

    def sample(self, trial: int, t: FloatArray, nv: int) -> tuple[FloatArray, FloatArray]:
        """Noise on q and q' for ``trial``, each (n_steps, nv)."""
        rng = np.random.default_rng(np.random.SeedSequence([int(self.seed), int(trial)]))
        shape = (np.size(t), nv)
        return self.q_std * rng.standard_normal(shape), self.dq_std * rng.standard_normal(shape)


@dataclass(frozen=True, eq=False)
class SampledNoise:
    """Given noise samples, the same in every trial (e.g. recorded from a sensor).

    The arrays are checked against the grid where a trial is prepared (their shape must be
    (n_steps, nv), their values finite).

    Args:
        q_noise: (n_steps, nv) noise on q [rad].
        dq_noise: (n_steps, nv) noise on q' [rad/s].
    """

    q_noise: ArrayLike
    dq_noise: ArrayLike

    def __post_init__(self) -> None:
        for name in ("q_noise", "dq_noise"):  # copies: never the caller's arrays
            object.__setattr__(self, name, frozen(as_float_array(getattr(self, name), name)))

    def sample(self, trial: int, t: FloatArray, nv: int) -> tuple[FloatArray, FloatArray]:
        """The given samples, whatever the trial (checked by the caller)."""
        return np.asarray(self.q_noise), np.asarray(self.dq_noise)


def _is_number(value: object) -> bool:
    """A real number (not a bool, not a string)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
