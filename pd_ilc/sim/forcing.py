"""The time-only part of the closed loop of one trial (the forcing), on the grid and between.

The commanded torque is ``c(t) - Kp q - Kd q'`` with ``c = Kp qd + Kd qd' + g``; ``g`` (the
feedforward minus the gains times the measurement noise) is known on the output grid and
replayed by linear interpolation, ``qd`` and the disturbance ``Ta`` are evaluated where a
step needs them. Both backends read the forcing from here: the NumPy stepper directly, the
C++ kernel as grid arrays plus midpoint tables and callbacks for halved intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import FloatArray, check_finite, check_shape
from ..errors import ShapeError
from ..model.disturbance import Disturbance, NoDisturbance
from ..model.trajectory import Trajectory, TrajectorySamples, sample


@dataclass(frozen=True)
class Point:
    """The exogenous inputs at one time: c, dc/dt [N m, N m/s]; Ta, dTa/dt."""

    c: FloatArray
    dc: FloatArray
    ta: FloatArray
    dta: FloatArray

    def take(self, rows: np.ndarray) -> Point:
        """The members ``rows`` of a stacked point (fields (m, nv))."""
        return Point(c=self.c[rows], dc=self.dc[rows], ta=self.ta[rows], dta=self.dta[rows])


class Forcing:
    """Everything in the closed loop of one trial that depends on time only.

    The commanded torque is ``c(t) - Kp q - Kd q'`` with the exogenous part
    ``c = Kp qd + Kd qd' + g`` and ``g = Tff - Kp n_q - Kd n_q'`` known on the grid
    (feedforward and measurement noise, replayed by linear interpolation).
    """

    def __init__(
        self,
        trajectory: Trajectory,
        disturbance: Disturbance,
        t: FloatArray,
        grid_torque: FloatArray,
        kp: FloatArray,
        kd: FloatArray,
        reference: TrajectorySamples | None = None,
    ) -> None:
        self.trajectory = trajectory
        self.disturbance = disturbance
        self.nv = kp.shape[0]
        self.t = t
        self.g = grid_torque
        self.kp, self.kd = kp, kd
        ref = sample(trajectory, t, nv=self.nv) if reference is None else reference
        if reference is not None and not np.array_equal(reference.t, t):
            raise ShapeError(
                f"the reference was sampled on {reference.t.size} times, not on this trial's "
                f"grid of {t.size}; sample it on the grid (pd_ilc.model.trajectory.sample)",
                name="reference",
                value=reference.t.size,
            )
        self.qd, self.dqd = ref.q, ref.dq
        self.c = ref.q @ kp.T + ref.dq @ kd.T + grid_torque
        # dc/dt without the slope of g (that one is constant per interval, added per step).
        self.dc_smooth = ref.dq @ kp.T + ref.ddq @ kd.T
        # dc/dt at the start of each grid interval k, with the slope of g there: (n - 1, nv).
        self.dc0 = self.dc_smooth[:-1] + np.diff(grid_torque, axis=0) / np.diff(t)[:, None]
        self.ta = self._disturbance(t)
        self.dta = self._disturbance_rate(t)

    def _disturbance(self, t: FloatArray) -> FloatArray:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # checked below
            value = np.asarray(self.disturbance.evaluate(t), dtype=np.float64)
        check_shape(value, (t.size, self.nv), "disturbance(t)")
        check_finite(value, "disturbance(t)")
        return value

    def _disturbance_rate(self, t: FloatArray) -> FloatArray:
        if isinstance(self.disturbance, NoDisturbance):
            return np.zeros((t.size, self.nv))
        eps = 1e-6
        return (self._disturbance(t + eps) - self._disturbance(t - eps)) / (2 * eps)

    def slope(self, k: int) -> FloatArray:
        """D g/dt on grid interval k (g is linear there)."""
        return (self.g[k + 1] - self.g[k]) / (self.t[k + 1] - self.t[k])

    def at(self, time: float, k: int, fraction: float) -> Point:
        """The forcing at ``time`` = t_k + fraction (t_k+1 - t_k) (for halved intervals)."""
        tt = np.array([time])
        ref = sample(self.trajectory, tt, nv=self.nv)
        g = (1.0 - fraction) * self.g[k] + fraction * self.g[k + 1]
        return Point(
            c=self.kp @ ref.q[0] + self.kd @ ref.dq[0] + g,
            dc=self.kp @ ref.dq[0] + self.kd @ ref.ddq[0] + self.slope(k),
            ta=self._disturbance(tt)[0],
            dta=self._disturbance_rate(tt)[0],
        )

    def exogenous(self, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The exogenous torques at arbitrary times, vectorised (for fixed-step engines).

        ``g`` is interpolated linearly on the grid as :meth:`at` does (held constant
        outside it), so at a grid time ``c`` is ``self.c`` there.

        Args:
            times: (m,) times [s], within the grid.

        Returns:
            (c, ta): ``c = Kp qd + Kd qd' + g`` and the disturbance Ta, each (m, nv) [N m].
        """
        tt = np.asarray(times, dtype=np.float64)
        ref = sample(self.trajectory, tt, nv=self.nv)
        if self.t.size == 1:
            g = np.broadcast_to(self.g[0], (tt.size, self.nv))
        else:
            k = np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, self.t.size - 2)
            frac = np.clip((tt - self.t[k]) / (self.t[k + 1] - self.t[k]), 0.0, 1.0)[:, None]
            g = (1.0 - frac) * self.g[k] + frac * self.g[k + 1]
        return ref.q @ self.kp.T + ref.dq @ self.kd.T + g, self._disturbance(tt)

    def midpoints(self, depth: int, start: int = 0, stop: int | None = None) -> Point:
        """The forcing at the midpoints of all sub-intervals of one halving depth.

        At depth d every grid interval k is split into m = 2**(d-1) sub-intervals; entry
        [k - start, j] is :meth:`at` at the midpoint of sub-interval j of grid interval k,
        with the times and fractions formed as the halving recursion forms them, for the
        grid intervals start <= k < stop (default all). Each field is (stop - start, m, nv).
        """
        stop = self.t.size - 1 if stop is None else stop
        t = self.t[start : stop + 1]
        n = t.size - 1
        h = t[1:] - t[:-1]
        begin = t[:-1, None]
        frac0 = np.zeros((n, 1))
        for _ in range(depth - 1):  # split every sub-interval in two, in order
            begin = np.stack([begin, begin + 0.5 * h[:, None]], axis=2).reshape(n, -1)
            frac1 = frac0 + 1.0 / frac0.shape[1]
            frac0 = np.stack([frac0, 0.5 * (frac0 + frac1)], axis=2).reshape(n, -1)
            h = 0.5 * h
        m = begin.shape[1]
        tm = (begin + 0.5 * h[:, None]).ravel()
        frac = (frac0 + 0.5 / m).ravel()[:, None]
        k = np.repeat(np.arange(start, stop), m)
        ref = sample(self.trajectory, tm, nv=self.nv)
        g = (1.0 - frac) * self.g[k] + frac * self.g[k + 1]
        slope = (self.g[k + 1] - self.g[k]) / (self.t[k + 1] - self.t[k])[:, None]
        shape = (n, m, self.nv)
        return Point(
            c=(ref.q @ self.kp.T + ref.dq @ self.kd.T + g).reshape(shape),
            dc=(ref.dq @ self.kp.T + ref.ddq @ self.kd.T + slope).reshape(shape),
            ta=self._disturbance(tm).reshape(shape),
            dta=self._disturbance_rate(tm).reshape(shape),
        )
