"""Point-to-point motions and splines through waypoints, for any number of joints.

:class:`Quintic` (and :func:`minimum_jerk`, its rest-to-rest case) moves between two joint
vectors; :class:`SplineTrajectory` interpolates waypoints with a B-spline of degree >= 4,
so qd is at least C3 (the paper's assumption 1); :func:`derivative_jumps` checks that.
Both follow the :class:`~pd_ilc.model.trajectory.Trajectory` protocol.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._validation import (
    FloatArray,
    as_float_array,
    check_finite,
    check_shape,
    frozen,
    real_number,
)
from ..errors import ConfigError
from ._time import as_time, joint_vector


@dataclass(frozen=True)
class Quintic:
    """Point-to-point quintic from ``start`` to ``end`` in ``duration``, held outside.

    qd(t) = start + (end - start) s(tau) with tau = (t - t_start) / duration in [0, 1];
    with zero boundary velocities and accelerations (the defaults) s is the
    minimum-jerk profile 10 tau^3 - 15 tau^4 + 6 tau^5. Inside [t_start, t_start +
    duration] qd is C-infinity; outside, it is held at ``start`` / ``end`` (run trials over
    exactly the motion's interval to keep the paper's assumption 1).

    Args:
        start: (nv,) initial joint coordinates [rad or m].
        end: (nv,) final joint coordinates [rad or m].
        duration: motion time [s].
        t_start: time the motion starts [s].
        start_velocity: (nv,) [rad/s]; default zeros.
        end_velocity: (nv,) [rad/s]; default zeros.
        start_acceleration: (nv,) [rad/s^2]; default zeros.
        end_acceleration: (nv,) [rad/s^2]; default zeros.
    """

    start: ArrayLike
    end: ArrayLike
    duration: float
    t_start: float = 0.0
    start_velocity: ArrayLike | None = None
    end_velocity: ArrayLike | None = None
    start_acceleration: ArrayLike | None = None
    end_acceleration: ArrayLike | None = None
    nv: int = field(init=False)

    def __post_init__(self) -> None:
        start = joint_vector(self.start, "start")
        nv = start.size
        end = joint_vector(self.end, "end", nv)
        real_number(self.duration, "duration")
        real_number(self.t_start, "t_start")
        if not np.isfinite(self.duration) or self.duration <= 0:
            raise ConfigError(
                f"duration must be a positive time [s], got {self.duration!r}",
                name="duration",
                value=self.duration,
            )
        if not np.isfinite(self.t_start):
            raise ConfigError(
                f"t_start must be finite [s], got {self.t_start!r}",
                name="t_start",
                value=self.t_start,
            )
        object.__setattr__(self, "start", frozen(start))
        object.__setattr__(self, "end", frozen(end))
        for name in ("start_velocity", "end_velocity", "start_acceleration", "end_acceleration"):
            raw = getattr(self, name)
            vec = np.zeros(nv) if raw is None else joint_vector(raw, name, nv)
            object.__setattr__(self, name, frozen(vec))
        object.__setattr__(self, "nv", nv)
        try:
            with np.errstate(all="ignore"):
                coefficients = self._solve()
        except np.linalg.LinAlgError:
            coefficients = np.full((6, nv), np.nan)
        if not np.all(np.isfinite(coefficients)):
            raise ConfigError(
                f"the quintic from {start.tolist()} to {end.tolist()} over {self.duration!r} s "
                "overflows (its coefficients are not finite); give a duration and joint "
                "values of physical size",
                name="duration",
                value=self.duration,
            )
        object.__setattr__(self, "_coefficients", frozen(coefficients))

    def _solve(self) -> FloatArray:
        """(6, nv) coefficients c_k of q(s) = sum c_k s^k, s = t - t_start in [0, T]."""
        T = np.float64(self.duration)  # float64 powers overflow to inf, not OverflowError
        q0, q1 = np.asarray(self.start), np.asarray(self.end)
        v0, v1 = np.asarray(self.start_velocity), np.asarray(self.end_velocity)
        a0, a1 = np.asarray(self.start_acceleration), np.asarray(self.end_acceleration)
        # Conditions at s = 0 fix c0, c1, c2; the three at s = T give a 3x3 system.
        A = np.array(
            [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
        )
        rhs = np.stack([q1 - q0 - v0 * T - 0.5 * a0 * T**2, v1 - v0 - a0 * T, a1 - a0])  # (3, nv)
        c345 = np.linalg.solve(A, rhs)
        return np.vstack([q0, v0, 0.5 * a0, c345])

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t: (n_t,)``, each (n_t, nv)."""
        time = as_time(t)
        c: FloatArray = self._coefficients  # type: ignore[attr-defined]
        s = np.clip(time - self.t_start, 0.0, float(self.duration))[:, None]
        inside = ((time >= self.t_start) & (time <= self.t_start + self.duration))[:, None]
        q = sum(c[k] * s**k for k in range(6))
        dq = sum(k * c[k] * s ** (k - 1) for k in range(1, 6))
        ddq = sum(k * (k - 1) * c[k] * s ** (k - 2) for k in range(2, 6))
        # Held outside the motion: the boundary position, zero velocity and acceleration.
        return (
            np.asarray(q, dtype=np.float64),
            np.where(inside, dq, 0.0),
            np.where(inside, ddq, 0.0),
        )


def minimum_jerk(
    start: ArrayLike, end: ArrayLike, duration: float, t_start: float = 0.0
) -> Quintic:
    """Rest-to-rest minimum-jerk motion (a quintic with zero boundary velocity/acceleration)."""
    return Quintic(start=start, end=end, duration=duration, t_start=t_start)


_SPLINE_BOUNDARIES = ("clamped", "natural")
# The boundary conditions below set at most 6 derivatives per end, so k - 1 <= 12.
_MAX_SPLINE_DEGREE = 13


@dataclass(frozen=True)
class SplineTrajectory:
    """An interpolating B-spline through joint waypoints, of degree >= 4 (so at least C3).

    A spline of degree k is k - 1 times continuously differentiable at its knots; the
    default k = 5 (quintic) gives C4, more than the paper's assumption 1 asks (C3).
    Boundary conditions: ``"clamped"`` sets velocity and acceleration to zero at both ends
    (rest to rest; k = 5 needs two conditions per end), ``"natural"`` sets the 3rd and
    4th derivatives to zero there. Outside [times[0], times[-1]] it is undefined (NaN),
    so a trial longer than the waypoints is reported by :func:`sample`.

    Args:
        times: (n_points,) strictly increasing [s].
        waypoints: (n_points, nv) joint coordinates [rad or m].
        degree: spline degree k (4 or more; odd degrees are standard).
        boundary: ``"clamped"`` or ``"natural"``.
    """

    times: ArrayLike
    waypoints: ArrayLike
    degree: int = 5
    boundary: str = "clamped"
    nv: int = field(init=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import make_interp_spline

        times = check_shape(
            check_finite(as_float_array(self.times, "times"), "times"), (None,), "times"
        )
        points = check_finite(as_float_array(self.waypoints, "waypoints"), "waypoints")
        if points.ndim == 1:
            points = points[:, None]
        check_shape(points, (times.size, None), "waypoints")
        if times.size < 2:
            raise ConfigError(
                f"waypoint times must be at least two, got {times.size}",
                name="times",
                value=times,
            )
        if np.any(np.diff(times) <= 0):
            bad = int(np.argmax(np.diff(times) <= 0)) + 1
            raise ConfigError(
                f"waypoint times must strictly increase; times[{bad}] = {times[bad]:g} s is "
                f"not after times[{bad - 1}] = {times[bad - 1]:g} s",
                name="times",
                value=times,
            )
        real_number(self.degree, "degree")
        if (
            not np.isfinite(self.degree)
            or int(self.degree) != self.degree
            or not 4 <= self.degree <= _MAX_SPLINE_DEGREE
        ):
            raise ConfigError(
                f"degree must be an integer >= 4 so that qd is three times continuously "
                f"differentiable (the paper's assumption 1), and at most {_MAX_SPLINE_DEGREE}, "
                f"got {self.degree!r}; use 5",
                name="degree",
                value=self.degree,
            )
        if self.boundary not in _SPLINE_BOUNDARIES:
            raise ConfigError(
                f"boundary must be one of {_SPLINE_BOUNDARIES}, got {self.boundary!r}",
                name="boundary",
                value=self.boundary,
            )
        k = int(self.degree)
        n_left = (k - 1) // 2
        n_right = k - 1 - n_left
        orders = (1, 2, 3, 4, 5, 6) if self.boundary == "clamped" else (3, 4, 5, 6, 7, 8)
        zeros = np.zeros(points.shape[1])
        bc = ([(o, zeros) for o in orders[:n_left]], [(o, zeros) for o in orders[:n_right]])
        if times.size + n_left + n_right < k + 1:
            raise ConfigError(
                f"{times.size} waypoints are too few for a degree-{k} spline; give more",
                name="waypoints",
                value=times.size,
            )
        try:
            spline = make_interp_spline(times, points, k=k, bc_type=bc, axis=0)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ConfigError(
                f"no degree-{k} spline passes through these {times.size} waypoints ({exc}); "
                "give more waypoints or use degree 5",
                name="waypoints",
                value=times.size,
            ) from exc
        object.__setattr__(self, "times", frozen(times))
        object.__setattr__(self, "waypoints", frozen(points))
        object.__setattr__(self, "degree", k)
        object.__setattr__(self, "nv", points.shape[1])
        object.__setattr__(self, "_spline", spline)
        object.__setattr__(self, "_derivatives", tuple(spline.derivative(o) for o in range(1, 4)))

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t: (n_t,)``, each (n_t, nv).

        NaN outside [times[0], times[-1]] (by a relative margin of 1e-12).
        """
        time = as_time(t)
        t0, t1 = float(np.asarray(self.times)[0]), float(np.asarray(self.times)[-1])
        margin = 1e-12 * max(1.0, abs(t1 - t0))
        inside = (time >= t0 - margin) & (time <= t1 + margin)
        clipped = np.clip(time, t0, t1)
        d1, d2, _ = self._derivatives  # type: ignore[attr-defined]
        out = []
        for f in (self._spline, d1, d2):  # type: ignore[attr-defined]
            value = np.asarray(f(clipped), dtype=np.float64)
            out.append(np.where(inside[:, None], value, np.nan))
        return out[0], out[1], out[2]

    def third_derivative(self, t: FloatArray) -> FloatArray:
        """The third derivative qd''' at ``t: (n_t,)``, (n_t, nv) [rad/s^3]."""
        third = self._derivatives[2]  # type: ignore[attr-defined]
        return np.asarray(third(as_time(t)), dtype=np.float64)

    def continuity_jumps(self, order: int = 3) -> FloatArray:
        """Jumps of the derivatives 0..order across the interior knots.

        Returns:
            (order + 1,) the largest |f^(m)(knot+) - f^(m)(knot-)| over knots and joints,
            for m = 0..order, each relative to max |f^(m)| on the waypoint interval
            (0 for a function that is C^order, up to rounding).
        """
        spline = self._spline  # type: ignore[attr-defined]
        knots = np.unique(spline.t[spline.k : -spline.k])[1:-1]
        return derivative_jumps(spline, knots, order)


def derivative_jumps(spline: object, knots: FloatArray, order: int) -> FloatArray:
    """Relative jumps of a scipy BSpline's derivatives 0..order at ``knots``.

    The one-sided limits of f^(m) at a knot x are extrapolated linearly from both sides,
    f(x-) ~ 2 f(x - h) - f(x - 2h) and f(x+) ~ 2 f(x + h) - f(x + 2h), with h = 1e-5 of
    the span (error O(h^2) for a piecewise polynomial): about 1e-8 where f^(m) is
    continuous, of order one where it jumps.

    Returns:
        (order + 1,) max over knots and joints of |f^(m)(x+) - f^(m)(x-)| / max |f^(m)|.
    """
    from scipy.interpolate import BSpline

    if not isinstance(spline, BSpline):
        raise ConfigError(f"expected a scipy BSpline, got {spline!r}", name="spline", value=spline)
    lo, hi = float(spline.t[spline.k]), float(spline.t[-spline.k - 1])
    h = 1e-5 * (hi - lo)
    grid = np.linspace(lo, hi, 2001)
    out = np.zeros(order + 1)
    for m in range(order + 1):
        f = spline.derivative(m) if m else spline
        scale = float(np.abs(f(grid)).max()) or 1.0
        worst = 0.0
        for x in np.asarray(knots, dtype=np.float64):
            left = 2 * f(x - h) - f(x - 2 * h)
            right = 2 * f(x + h) - f(x + 2 * h)
            worst = max(worst, float(np.abs(right - left).max()))
        out[m] = worst / scale
    return out
