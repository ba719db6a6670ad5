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

from .._validation import FloatArray, check_seed, check_shape
from ..errors import ArgumentTypeError, ConfigError, ShapeError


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
        numeric = isinstance(
            self.amplitude, (int, float, np.integer, np.floating)
        ) and not isinstance(self.amplitude, bool)
        if not numeric or not np.isfinite(self.amplitude):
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


@dataclass(frozen=True)
class RandomDisturbance:
    """A non-repeatable, band-limited random torque disturbance, reproducible by seed.

    Each joint gets a sum of ``n_components`` sinusoids with frequencies uniform in
    (0, bandwidth] and random phases, scaled to the standard deviation ``std``: a smooth
    (C-infinity) stand-in for coloured noise that the integrator can evaluate anywhere.
    :meth:`for_trial` gives trial j its own realisation, drawn from the seed sequence
    ``(seed, j)``, so a run is reproducible and trials differ.

    Args:
        std: (nv,) or scalar standard deviation [N m].
        bandwidth: highest frequency [Hz].
        seed: base seed.
        nv: number of joints.
        n_components: sinusoids per joint.
        trial: the realisation index (set by :meth:`for_trial`).
    """

    std: float | tuple[float, ...]
    bandwidth: float
    seed: int
    nv: int
    n_components: int = 32
    trial: int = 0

    def __post_init__(self) -> None:
        try:
            std = np.broadcast_to(np.asarray(self.std, dtype=np.float64), (self.nv,))
        except (TypeError, ValueError):
            raise ConfigError(
                f"std must be a number or {self.nv} numbers (one per joint) [N m], "
                f"got {self.std!r}",
                name="std",
                value=self.std,
            ) from None
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ConfigError(
                f"std must be finite and >= 0 for each of the {self.nv} joints, got {self.std!r}",
                name="std",
                value=self.std,
            )
        if not np.isfinite(self.bandwidth) or self.bandwidth <= 0:
            raise ConfigError(
                f"bandwidth must be a positive frequency [Hz], got {self.bandwidth!r}",
                name="bandwidth",
                value=self.bandwidth,
            )
        check_seed(self.seed, "seed")
        check_seed(self.trial, "trial")
        if self.n_components < 1:
            raise ConfigError(
                f"n_components must be >= 1, got {self.n_components!r}",
                name="n_components",
                value=self.n_components,
            )
        object.__setattr__(self, "std", tuple(float(s) for s in std))
        rng = np.random.default_rng(np.random.SeedSequence([int(self.seed), int(self.trial)]))
        shape = (self.nv, self.n_components)
        object.__setattr__(self, "_omega", 2 * np.pi * self.bandwidth * rng.uniform(0, 1, shape))
        object.__setattr__(self, "_phase", rng.uniform(0, 2 * np.pi, shape))
        # A sum of N unit sinusoids with random phases has variance N/2.
        scale = np.asarray(self.std)[:, None] * np.sqrt(2.0 / self.n_components)
        object.__setattr__(self, "_scale", scale)

    def for_trial(self, trial: int) -> RandomDisturbance:
        """The realisation of trial ``trial``."""
        return RandomDisturbance(
            std=self.std,
            bandwidth=self.bandwidth,
            seed=self.seed,
            nv=self.nv,
            n_components=self.n_components,
            trial=trial,
        )

    def evaluate(self, t: FloatArray) -> FloatArray:
        """Ta at ``t: (n_t,)``, (n_t, nv) [N m]."""
        time = np.atleast_1d(np.asarray(t, dtype=np.float64))
        omega: FloatArray = self._omega  # type: ignore[attr-defined]
        phase: FloatArray = self._phase  # type: ignore[attr-defined]
        scale: FloatArray = self._scale  # type: ignore[attr-defined]
        return (scale[None] * np.sin(time[:, None, None] * omega[None] + phase[None])).sum(axis=2)


@dataclass(frozen=True)
class SumDisturbance:
    """The sum of several disturbances (e.g. a repeatable one plus a random one)."""

    parts: tuple[Disturbance, ...]

    def __post_init__(self) -> None:
        if not self.parts:
            raise ConfigError("SumDisturbance needs at least one part", name="parts", value=())
        sizes = {p.nv for p in self.parts}
        if len(sizes) != 1:
            raise ConfigError(
                f"all parts must have the same number of joints, got {sorted(sizes)}",
                name="parts",
                value=sorted(sizes),
            )

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.parts[0].nv

    def for_trial(self, trial: int) -> SumDisturbance:
        """Each part's realisation for ``trial`` (repeatable parts stay as they are)."""
        return SumDisturbance(tuple(for_trial(p, trial) for p in self.parts))

    def evaluate(self, t: FloatArray) -> FloatArray:
        """Sum of the parts at ``t``, (n_t, nv) [N m]."""
        out = self.parts[0].evaluate(t)
        for p in self.parts[1:]:
            out = out + p.evaluate(t)
        return out


def for_trial(disturbance: Disturbance, trial: int) -> Disturbance:
    """The disturbance acting in trial ``trial``: its own realisation if it has one."""
    method = getattr(disturbance, "for_trial", None)
    return method(trial) if callable(method) else disturbance


def check_disturbance(disturbance: object, nv: int) -> Disturbance:
    """``disturbance`` if it is a :class:`Disturbance` of ``nv`` joints, else raise.

    Raises:
        ArgumentTypeError: a plain function (the message says to wrap it in
            :class:`CallableDisturbance`) or another kind of value.
        ShapeError: another number of joints than the robot's.
    """
    if not isinstance(disturbance, Disturbance) or isinstance(disturbance, type):
        hint = (
            f"wrap the function: disturbance=CallableDisturbance(f, nv={nv}) (f(t: (n_t,)) -> "
            f"(n_t, {nv}) [N m])"
            if callable(disturbance)
            else "give a PaperDisturbance, RandomDisturbance, CallableDisturbance(f, nv), ... "
            "or None"
        )
        raise ArgumentTypeError(
            f"disturbance must be a Disturbance (with .nv and .evaluate(t)), got "
            f"{disturbance!r:.80} ({type(disturbance).__name__}); {hint}",
            name="disturbance",
            value=disturbance,
            expected="a Disturbance",
        )
    if disturbance.nv != nv:
        raise ShapeError(
            f"the disturbance has {disturbance.nv} joints but the robot has {nv}",
            name="disturbance",
            value=disturbance.nv,
        )
    return disturbance


def highest_frequency(disturbance: Disturbance) -> float:
    """The highest frequency [Hz] a disturbance is known to hold (0 if none is known)."""
    if isinstance(disturbance, RandomDisturbance):
        return float(disturbance.bandwidth)
    if isinstance(disturbance, SumDisturbance):
        return max(highest_frequency(p) for p in disturbance.parts)
    return 0.0


def check_resolved(disturbance: Disturbance, dt: float) -> None:
    """Raise ConfigError if a random disturbance lies above the grid's Nyquist frequency.

    The grid (step ``dt`` [s]) resolves frequencies below ``1 / (2 dt)``; a disturbance
    above it aliases in the recorded torque and the feedforward, and makes the integrator
    take steps far below the grid.
    """
    band = highest_frequency(disturbance)
    nyquist = 0.5 / dt
    if band >= nyquist:
        raise ConfigError(
            f"the random disturbance's bandwidth {band:g} Hz is not below the grid's Nyquist "
            f"frequency {nyquist:g} Hz (dt = {dt:g} s): the grid cannot represent it; lower "
            f"the bandwidth below {nyquist:g} Hz (a tenth of it, {nyquist / 10:g} Hz, to "
            f"resolve it well), or choose dt < {0.5 / band:.3g} s",
            name="bandwidth",
            value=band,
        )
