"""The paper's sufficient gain conditions (eq. 10), evaluated along the desired trajectory.

With the linearisation of :mod:`pd_ilc.analysis.linearize` (eq. 9) and Kp0 = K Kd0 (K > 0 a scalar
here), the paper (Wang, Dong, Wang 2018, Section 4) states that the PD-type ILC converges
if, for all t in [0, tf],

    lp(t) = l_min(Kd0 + 2 C1 - 2 K D) > 0
    lr(t) = l_min(Kd0 + 2 C -+ 2 F/K - 2 C1'/K) > 0
    lp lr >= || F/K - (C + C1 - K D) ||max^2

What this module computes, and how to read it:

- **Symmetric parts.** The matrices are not symmetric (C, C1, F are not), and the
  conditions come from quadratic forms x^T M x, which only see the symmetric part. So
  ``l_min(M)`` is the smallest eigenvalue of ``(M + M^T) / 2``.
- **The norm** is the spectral norm (largest singular value) of the non-symmetric matrix.
- **Uniform in t.** lp and lr enter as constants of the proof: the verdict uses
  ``lp_min = min_t lp(t)``, ``lr_min = min_t lr(t)`` and ``coupling_margin =
  lp_min lr_min - max_t ||.||^2``. The weaker pointwise quantity
  ``min_t [lp(t) lr(t) - ||.(t)||^2]`` is reported too, but it is not the verdict.
- **Two readings of the sign of F/K.** Minus signs are lost in the paper's extracted
  text: eq. 10 reads ``-2 F/K`` in lr, the proof's quadratic form w prints ``+2 F/K``.
  Both are computed: reading ``"eq10"`` (``-2 F/K``, the default verdict) and
  ``"proof"`` (``+2 F/K``). Every report names the reading its verdict uses.
- **Joint friction.** A robot with friction (:attr:`~pd_ilc.model.robot.RobotModel.friction`)
  has its damping in C1 (and C1'), so it enters lp, lr and the coupling as a damping of
  the error dynamics would.
- **Sufficient, first order.** These are *sufficient* conditions, derived from a *first
  order* (Taylor) linearisation along qd: failing them does not mean the law diverges
  (the paper's own example fails them, see the docs' explanation), and passing them guarantees
  convergence only as far as the linearisation holds (small errors, exact repetition).

The smallest scale: with K fixed, lp and lr are nondecreasing in s when Kd0 is replaced
by s Kd0 (Kd0 is positive definite; Weyl's inequality) and the coupling norm does not
depend on s, so the set of scales that satisfy the conditions is a half-line (s*, inf).
:func:`min_scale` finds s* by bisection.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_arguments
from .._validation import FloatArray, as_gain_matrix, frozen, positive_float
from ..analysis.linearize import Linearization, linearize
from ..errors import ConfigError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim import time_grid

#: The two readings of the sign of the F/K term in lr: name -> sign of 2 F/K.
READINGS: dict[str, float] = {"eq10": -1.0, "proof": +1.0}
#: The reading the verdict uses unless told otherwise (eq. 10 as printed).
DEFAULT_READING = "eq10"
_NOTE = (
    "sufficient, first-order conditions (eq. 10 of Wang, Dong, Wang 2018, from a first-order "
    "linearisation along qd): failing them does not imply divergence; l_min is the smallest "
    "eigenvalue of the symmetric part, the norm is the spectral norm"
)


def _sym(m: FloatArray) -> FloatArray:
    return 0.5 * (m + np.swapaxes(m, -1, -2))


def _lmin(m: FloatArray) -> FloatArray:
    """Smallest eigenvalue of the symmetric part of each (nv, nv) matrix, (n_t,)."""
    return np.asarray(np.linalg.eigvalsh(_sym(m))[..., 0], dtype=np.float64)


def _check_reading(reading: str) -> float:
    if reading not in READINGS:
        raise ConfigError(
            f"unknown reading {reading!r} of the sign of F/K; choose from {sorted(READINGS)} "
            "('eq10': -2 F/K as eq. 10 prints it, 'proof': +2 F/K as the proof's w prints it)",
            name="reading",
            value=reading,
        )
    return READINGS[reading]


def gain_ratio(kp0: ArrayLike, kd0: ArrayLike, nv: int) -> float:
    """The scalar K with Kp0 = K Kd0 that the paper's proof assumes.

    Args:
        kp0: base position gain (scalar, (nv,) or (nv, nv)) [N m/rad].
        kd0: base velocity gain, same forms [N m s/rad].
        nv: number of joints.

    Returns:
        K [1/s].

    Raises:
        ConfigError: Kp0 is not a scalar multiple of Kd0 (the conditions here need one K).
    """
    kp = as_gain_matrix(kp0, nv, "kp0")
    kd = as_gain_matrix(kd0, nv, "kd0")
    k = float(np.trace(kp) / np.trace(kd))
    if not np.allclose(kp, k * kd, rtol=1e-9, atol=1e-12):
        raise ConfigError(
            f"Kp0 = {kp.tolist()} is not a scalar multiple K Kd0 of Kd0 = {kd.tolist()}; the "
            "paper's conditions assume Kp0 = K Kd0 with a scalar K > 0: choose Kp0 that way",
            name="kp0",
            value=kp,
        )
    return k


@dataclass(frozen=True)
class _Terms:
    """The gain-independent parts of the three conditions, per time sample."""

    lp_rest: FloatArray  # 2 C1 - 2 K D
    lr_rest: dict[str, FloatArray]  # 2 C -+ 2 F/K - 2 C1'/K per reading
    norm: FloatArray  # ||F/K - (C + C1 - K D)||_2, (n_t,)


def _terms(lin: Linearization, k: float) -> _Terms:
    base = 2.0 * lin.C - 2.0 * lin.C1_dot / k
    coupling = lin.F / k - (lin.C + lin.C1 - k * lin.D)
    return _Terms(
        lp_rest=2.0 * lin.C1 - 2.0 * k * lin.D,
        lr_rest={name: base + sign * 2.0 * lin.F / k for name, sign in READINGS.items()},
        norm=np.linalg.norm(coupling, ord=2, axis=(1, 2)),
    )


@dataclass(frozen=True)
class Margins:
    """The three conditions of eq. 10 under one reading, along t (arrays read-only).

    Attributes:
        reading: ``"eq10"`` (-2 F/K in lr) or ``"proof"`` (+2 F/K).
        lp: (n_t,) lp(t) [N m s/rad].
        lr: (n_t,) lr(t) [N m s/rad].
        coupling_norm: (n_t,) ||F/K - (C + C1 - K D)||_2 at t [N m s/rad].
        lp_min: min_t lp [N m s/rad]; ``t_lp_min`` where it is attained [s].
        lr_min: min_t lr [N m s/rad]; ``t_lr_min`` where [s].
        coupling_norm_max: max_t of the norm; ``t_coupling_norm_max`` where [s].
        coupling_margin: lp_min lr_min - coupling_norm_max^2 [(N m s/rad)^2] (the paper's
            uniform form; >= 0 needed).
        pointwise_coupling_margin: min_t [lp lr - norm^2] (weaker, for information);
            ``t_pointwise_coupling_margin`` where [s].
        satisfied: lp_min > 0, lr_min > 0 and coupling_margin >= 0.
    """

    reading: str
    lp: FloatArray
    lr: FloatArray
    coupling_norm: FloatArray
    lp_min: float
    t_lp_min: float
    lr_min: float
    t_lr_min: float
    coupling_norm_max: float
    t_coupling_norm_max: float
    coupling_margin: float
    pointwise_coupling_margin: float
    t_pointwise_coupling_margin: float
    satisfied: bool

    def summary(self) -> dict[str, Any]:
        """JSON-able scalars (no time series)."""
        return {
            "reading": self.reading,
            "lp_min": self.lp_min,
            "t_lp_min": self.t_lp_min,
            "lr_min": self.lr_min,
            "t_lr_min": self.t_lr_min,
            "coupling_norm_max": self.coupling_norm_max,
            "t_coupling_norm_max": self.t_coupling_norm_max,
            "coupling_margin": self.coupling_margin,
            "pointwise_coupling_margin": self.pointwise_coupling_margin,
            "t_pointwise_coupling_margin": self.t_pointwise_coupling_margin,
            "satisfied": self.satisfied,
        }


def _margins(t: FloatArray, terms: _Terms, kd0: FloatArray, reading: str) -> Margins:
    lp = _lmin(kd0[None] + terms.lp_rest)
    lr = _lmin(kd0[None] + terms.lr_rest[reading])
    norm = terms.norm
    i_lp, i_lr, i_n = int(np.argmin(lp)), int(np.argmin(lr)), int(np.argmax(norm))
    pointwise = lp * lr - norm**2
    i_pw = int(np.argmin(pointwise))
    lp_min, lr_min, norm_max = float(lp[i_lp]), float(lr[i_lr]), float(norm[i_n])
    margin = lp_min * lr_min - norm_max**2
    return Margins(
        reading=reading,
        lp=frozen(lp),
        lr=frozen(lr),
        coupling_norm=frozen(np.array(norm)),
        lp_min=lp_min,
        t_lp_min=float(t[i_lp]),
        lr_min=lr_min,
        t_lr_min=float(t[i_lr]),
        coupling_norm_max=norm_max,
        t_coupling_norm_max=float(t[i_n]),
        coupling_margin=float(margin),
        pointwise_coupling_margin=float(pointwise[i_pw]),
        t_pointwise_coupling_margin=float(t[i_pw]),
        satisfied=bool(lp_min > 0.0 and lr_min > 0.0 and margin >= 0.0),
    )


def margins(
    lin: Linearization, kd0: ArrayLike, k: float, *, reading: str = DEFAULT_READING
) -> Margins:
    """Evaluate the three conditions of eq. 10 along the linearisation.

    Args:
        lin: the linearisation along qd (:func:`~pd_ilc.analysis.linearize.linearize`).
        kd0: base velocity gain Kd0 (scalar, (nv,) or (nv, nv)) [N m s/rad].
        k: K > 0 with Kp0 = K Kd0 [1/s].
        reading: ``"eq10"`` (-2 F/K in lr) or ``"proof"`` (+2 F/K).

    Returns:
        The margins along t and their extremes.

    Raises:
        ConfigError: a gain is not positive definite, K is not positive, or the reading
            is unknown.
    """
    _check_reading(reading)
    kd = as_gain_matrix(kd0, lin.nv, "kd0")
    kk = positive_float(k, "K")
    return _margins(lin.t, _terms(lin, kk), kd, reading)


def _satisfied_at(t: FloatArray, terms: _Terms, kd0: FloatArray, s: float, reading: str) -> bool:
    return _margins(t, terms, s * kd0, reading).satisfied


def min_scale(
    lin: Linearization,
    kd0: ArrayLike,
    k: float,
    *,
    reading: str = DEFAULT_READING,
    rtol: float = 1e-9,
    max_scale: float = 1e12,
) -> float:
    """The smallest s such that s Kd0 (with Kp0 = K s Kd0) satisfies eq. 10.

    The conditions are monotone in s (see the module docstring), so bisection between a
    failing and a passing scale converges to the threshold s*.

    Args:
        lin: the linearisation along qd.
        kd0: base velocity gain Kd0 [N m s/rad].
        k: K > 0 [1/s], kept fixed.
        reading: which sign of F/K (``"eq10"`` or ``"proof"``).
        rtol: relative width of the final bracket.
        max_scale: give up (return inf) if even this scale fails.

    Returns:
        A passing scale within ``rtol`` (relative) of s*; 0.0 if the conditions hold even
        with Kd0 = 0; ``inf`` if they fail at ``max_scale``.
    """
    _check_reading(reading)
    kd = as_gain_matrix(kd0, lin.nv, "kd0")
    kk = positive_float(k, "K")
    tol = positive_float(rtol, "rtol")
    terms = _terms(lin, kk)
    if _satisfied_at(lin.t, terms, kd, 0.0, reading):
        return 0.0
    hi = 1.0
    while not _satisfied_at(lin.t, terms, kd, hi, reading):
        hi *= 2.0
        if hi > max_scale:
            return float("inf")
    lo = hi / 2.0
    while lo > 0.0 and _satisfied_at(lin.t, terms, kd, lo, reading):
        lo /= 2.0
        if lo < 1e-300:
            return 0.0
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if _satisfied_at(lin.t, terms, kd, mid, reading):
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True)
class ConditionReport:
    """Eq. 10 along qd under both readings, the verdict, and the smallest scales.

    Attributes:
        t: (n_t,) times [s].
        kd0: (nv, nv) the Kd0 evaluated [N m s/rad].
        k: K [1/s] (Kp0 = K Kd0).
        verdict_reading: the reading the verdict (``satisfied``, ``lr_min``, ...) uses.
        readings: reading name -> its :class:`Margins`.
        min_scales: reading name -> smallest s such that s Kd0 satisfies it.
        note: what the conditions are (sufficient, first order).
    """

    t: FloatArray
    kd0: FloatArray
    k: float
    verdict_reading: str
    readings: dict[str, Margins]
    min_scales: dict[str, float]
    note: str = field(default=_NOTE)

    @property
    def verdict(self) -> Margins:
        """The margins of the verdict's reading."""
        return self.readings[self.verdict_reading]

    @property
    def lp_min(self) -> float:
        """min_t lp [N m s/rad] (does not depend on the reading)."""
        return self.verdict.lp_min

    @property
    def lr_min(self) -> float:
        """min_t lr [N m s/rad] under the verdict's reading."""
        return self.verdict.lr_min

    @property
    def coupling_margin(self) -> float:
        """lp_min lr_min - max ||.||^2 under the verdict's reading."""
        return self.verdict.coupling_margin

    @property
    def satisfied(self) -> bool:
        """Whether Kd0 satisfies eq. 10 under the verdict's reading."""
        return self.verdict.satisfied

    @property
    def min_scale(self) -> float:
        """Smallest s such that s Kd0 satisfies eq. 10 under the verdict's reading."""
        return self.min_scales[self.verdict_reading]

    def summary(self) -> dict[str, Any]:
        """JSON-able summary: the verdict's scalars first, then every reading."""
        return {
            "lp_min": self.lp_min,
            "lr_min": self.lr_min,
            "coupling_margin": self.coupling_margin,
            "satisfied": self.satisfied,
            "min_scale": self.min_scale,
            "verdict_reading": self.verdict_reading,
            "kd0": self.kd0.tolist(),
            "K": self.k,
            "t_range": [float(self.t[0]), float(self.t[-1])],
            "n_t": int(self.t.size),
            "readings": {
                name: {**m.summary(), "min_scale": self.min_scales[name]}
                for name, m in self.readings.items()
            },
            "note": self.note,
        }


def evaluate_conditions(
    lin: Linearization,
    kd0: ArrayLike,
    k: float,
    *,
    verdict_reading: str = DEFAULT_READING,
) -> ConditionReport:
    """Eq. 10 under both readings of the F/K sign, with the smallest passing scales.

    Args:
        lin: the linearisation along qd.
        kd0: base velocity gain Kd0 [N m s/rad].
        k: K > 0 with Kp0 = K Kd0 [1/s].
        verdict_reading: the reading whose result is the verdict (default ``"eq10"``).

    Returns:
        The report (see :class:`ConditionReport`).
    """
    check_arguments(linearization=lin)
    _check_reading(verdict_reading)
    kd = as_gain_matrix(kd0, lin.nv, "kd0")
    kk = positive_float(k, "K")
    return ConditionReport(
        t=lin.t,
        kd0=kd,
        k=kk,
        verdict_reading=verdict_reading,
        readings={name: margins(lin, kd, kk, reading=name) for name in READINGS},
        min_scales={name: min_scale(lin, kd, kk, reading=name) for name in READINGS},
    )


def check_conditions(
    robot: RobotModel,
    trajectory: Trajectory,
    *,
    kp0: ArrayLike,
    kd0: ArrayLike,
    duration: float,
    dt: float = 1e-3,
    verdict_reading: str = DEFAULT_READING,
) -> ConditionReport:
    """Linearise along qd on [0, duration] and evaluate eq. 10 for Kp0, Kd0.

    Args:
        robot: the arm.
        trajectory: the desired motion qd(t).
        kp0: base position gain; must be K Kd0 for a scalar K [N m/rad].
        kd0: base velocity gain [N m s/rad].
        duration: tf [s].
        dt: grid step [s] of the evaluation.
        verdict_reading: ``"eq10"`` (default) or ``"proof"``.

    Returns:
        The report.
    """
    check_arguments(robot=robot, trajectory=trajectory, duration=duration, dt=dt)
    k = gain_ratio(kp0, kd0, robot.nv)
    lin = linearize(robot, trajectory, time_grid(duration, dt))
    return evaluate_conditions(lin, kd0, k, verdict_reading=verdict_reading)
