"""PD-type ILC with a zero-phase low-pass Q filter on the learned torque.

:class:`QFilteredPDLaw` keeps its gains, :class:`QSwitchedPDLaw` switches them as the
paper's law does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import FloatArray
from ...errors import ConfigError
from ...sim import TrialResult
from .base import TrialGains, check_gain, listed, replay_previous_torque, trial_gains
from .schedules import (
    Schedule,
    capped_values,
    check_beta_max,
    check_positive_beta,
    describe_schedule,
    paper_schedule,
    resolve_schedule,
)


@dataclass(frozen=True)
class QFilteredPDLaw:
    """PD-type ILC with a zero-phase low-pass Q filter; named ``"q-filtered"`` in the registry.

    ``T^j = Kp e^j + Kd e'^j + Q[T^{j-1}]``, ``T^{-1} = 0``, where Q is a Butterworth
    low-pass of order ``order`` and cut-off ``cutoff`` applied forwards and backwards
    (``scipy.signal.filtfilt``: zero phase, squared magnitude response). Q keeps
    high-frequency content (measurement noise, non-repeatable disturbances) from
    accumulating trial after trial, the standard remedy, at the price of not learning
    what lies above the cut-off. :class:`QSwitchedPDLaw` switches the gains too.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        cutoff: cut-off frequency of Q [Hz], below the grid's Nyquist frequency.
        order: Butterworth order (the filtfilt response has twice this order).
        name: label in results.
    """

    kind: ClassVar[str] = "q-filtered"

    kp: ArrayLike
    kd: ArrayLike
    cutoff: float
    order: int = 4
    name: str = kind

    def __post_init__(self) -> None:
        check_gain(self.kp, "kp")
        check_gain(self.kd, "kd")
        number = isinstance(self.cutoff, Real) and not isinstance(self.cutoff, bool)
        if not number or not np.isfinite(self.cutoff) or self.cutoff <= 0:
            raise ConfigError(
                f"cutoff must be a positive frequency [Hz], got {self.cutoff!r}",
                name="cutoff",
                value=self.cutoff,
            )
        whole = not isinstance(self.order, bool) and (
            isinstance(self.order, Integral)
            or (isinstance(self.order, Real) and float(self.order).is_integer())
        )
        if not whole or not 1 <= self.order <= 10:
            raise ConfigError(
                f"order must be an integer in [1, 10], got {self.order!r}",
                name="order",
                value=self.order,
            )

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains (symmetric positive definite)."""
        trial_gains(self.kp, self.kd, nv)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same gains in every trial (beta = 1)."""
        return trial_gains(self.kp, self.kd, nv)

    def _coefficients(self, dt: float, n_steps: int) -> tuple[FloatArray, FloatArray, int]:
        """(b, a, padlen) of the Butterworth filter on a grid of ``n_steps`` samples.

        Raises:
            ConfigError: the cut-off is not below the Nyquist frequency 1 / (2 dt), or
                the signal is too short for the filter's edge padding.
        """
        from scipy.signal import butter

        nyquist = 0.5 / dt
        if self.cutoff >= nyquist:
            raise ConfigError(
                f"cutoff {self.cutoff:g} Hz must lie below the Nyquist frequency "
                f"{nyquist:g} Hz of the grid (dt = {dt:g} s); lower it or refine dt",
                name="cutoff",
                value=self.cutoff,
            )
        b, a = butter(int(self.order), self.cutoff, btype="low", fs=1.0 / dt)
        padlen = 3 * max(len(a), len(b))
        if n_steps <= padlen:
            raise ConfigError(
                f"the trial has {n_steps} samples, too few for filtfilt's padding of "
                f"{padlen}; use a longer trial or a lower order",
                name="order",
                value=self.order,
            )
        return np.asarray(b, dtype=np.float64), np.asarray(a, dtype=np.float64), padlen

    def filter(self, torque: FloatArray, dt: float) -> FloatArray:
        """Q[torque]: zero-phase Butterworth low-pass along time, (n_steps, nv) [N m].

        Raises:
            ConfigError: the cut-off is not below the Nyquist frequency 1 / (2 dt), or
                the signal is too short for the filter's edge padding.
        """
        from scipy.signal import filtfilt

        b, a, _ = self._coefficients(dt, torque.shape[0])
        return np.asarray(filtfilt(b, a, torque, axis=0), dtype=np.float64)

    def filter_transpose(self, signal: FloatArray, dt: float) -> FloatArray:
        """Q^T[signal]: the exact transpose of :meth:`filter` along time, (n_steps, m).

        ``filtfilt`` is linear: ``Q = C J F1 J F1 E`` with E its odd edge extension by
        ``padlen`` samples, F1 ``lfilter`` started from ``zi`` times the first sample (the
        zero-state response F plus ``r x_0``, r the response to ``zi``), J time reversal and
        C the crop back to the trial. Its transpose applies the transposed steps in reverse
        order; ``F^T = J F J`` (F is lower-triangular Toeplitz). O(n_steps) per column.

        Raises:
            ConfigError: as :meth:`filter`.
        """
        from scipy.signal import lfilter, lfilter_zi

        w = np.asarray(signal, dtype=np.float64)
        n = w.shape[0]
        b, a, p = self._coefficients(dt, n)
        size = n + 2 * p
        zero_input = lfilter(b, a, np.zeros(size), zi=lfilter_zi(b, a))[0]

        def f1_transpose(v: FloatArray) -> FloatArray:
            out = np.asarray(lfilter(b, a, v[::-1], axis=0), dtype=np.float64)[::-1].copy()
            out[0] += np.tensordot(zero_input, v, axes=(0, 0))
            return out

        g = np.zeros((size, *w.shape[1:]))
        g[p : p + n] = w[::-1]  # J C^T w (C^T pads with zeros; J reverses)
        g = f1_transpose(g)[::-1]  # J F1^T
        g = f1_transpose(g)  # F1^T
        x = g[p : p + n].copy()  # E^T: the middle, plus the odd extensions' parts
        left, right = g[:p], g[p + n :]
        x[0] += 2.0 * left.sum(axis=0)
        x[p:0:-1] -= left
        x[-1] += 2.0 * right.sum(axis=0)
        x[n - 2 : n - 2 - p : -1] -= right
        return x

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Q[T^{j-1}], the previous trial's applied torque low-passed (zeros at first)."""
        if previous is None:
            return np.zeros((n_steps, nv))
        torque = replay_previous_torque(previous, n_steps, nv)
        dt = float(previous.t[1] - previous.t[0])
        return self.filter(torque, dt)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self.kind,
            "name": self.name,
            "kp": listed(self.kp),
            "kd": listed(self.kd),
            "cutoff": float(self.cutoff),
            "order": int(self.order),
        }


@dataclass(frozen=True)
class QSwitchedPDLaw(QFilteredPDLaw):
    """The paper's switched PD-ILC with a Q filter; named ``"q-switched"`` in the registry.

    The filter of :class:`QFilteredPDLaw` with the gains of the paper's law:
    ``T^j = beta(j) (Kp e^j + Kd e'^j) + Q[T^{j-1}]``, ``T^{-1} = 0``.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        cutoff: cut-off frequency of Q [Hz], below the grid's Nyquist frequency.
        order: Butterworth order (the filtfilt response has twice this order).
        name: label in results.
        schedule: beta(j): a name of :data:`~pd_ilc.ilc.laws.SCHEDULES`, a callable of the
            trial index or a sequence (one per trial); default
            :func:`~pd_ilc.ilc.laws.paper_schedule`. Each beta(j) must be finite and
            positive.
        beta_max: the cap of beta(j), or None: beta(j) = min(schedule(j), beta_max), so
            the schedule increases until the cap and then stays there (e.g. the largest
            beta the sampled loop stays stable with, :func:`pd_ilc.analysis.stable_beta`).
    """

    kind: ClassVar[str] = "q-switched"

    name: str = kind
    schedule: Schedule | Sequence[float] = field(default=paper_schedule)
    beta_max: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "schedule", resolve_schedule(self.schedule))
        object.__setattr__(self, "beta_max", check_beta_max(self.beta_max))

    def betas(self, n_trials: int) -> list[float]:
        """beta(0), ..., beta(n_trials - 1), capped at ``beta_max``."""
        return capped_values(self.schedule, n_trials, self.beta_max)

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains and that beta(j) is finite and positive.

        The schedule need not increase here; with a cap it is min(schedule(j), beta_max):
        it follows the schedule until the cap and then stays there.
        """
        super().check(n_trials, nv)
        for j, beta in enumerate(self.betas(n_trials)):
            check_positive_beta(j, beta)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """beta(trial) Kp and beta(trial) Kd."""
        beta = self.betas(trial + 1)[trial]
        return trial_gains(self.kp, self.kd, nv, beta)

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        capped = {} if self.beta_max is None else {"beta_max": self.beta_max}
        return {**super().describe(), "schedule": describe_schedule(self.schedule), **capped}
