"""Plant simulation of one trial: the robot under PD feedback plus a replayed feedforward.

Inside trial j the applied torque is

    T(t) = Kp e(t) + Kd e'(t) + Tff(t),     e = qd - q,

with ``Tff`` the feedforward (the previous trial's torque T^{j-1} in the paper's law), and
the plant is ``q'' = ABA(q, q', T - Ta)`` (the disturbance enters on the left of eq. 1).
``Tff`` is known on the output grid and replayed by linear interpolation in time.

The integrator is RODAS3 (Sandu et al. 1997; Hairer & Wanner, *Solving ODEs II*): a
linearly-implicit Rosenbrock method, order 3, L-stable and stiffly accurate, with an
embedded order-2 error estimate. Its Jacobian is exact, from Pinocchio's analytic ABA
derivatives plus the PD gains, so high gains (stiff closed loops) cost no stability: where
classical RK4 at 1 ms blows up from Kp = Kd = 1260 on, RODAS3 does not. Steps are aligned
with the output grid (RODAS3 evaluates only at the ends of a step, where the feedforward is
sampled, and the linearly interpolated feedforward is smooth inside each step); a grid
interval whose error estimate exceeds the tolerance is halved, recursively.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._validation import (
    FloatArray,
    as_float_array,
    as_gain_matrix,
    check_finite,
    check_shape,
    frozen,
    positive_float,
)
from .disturbance import Disturbance, NoDisturbance
from .errors import ConfigError, DivergenceError, ShapeError
from .robot import RobotModel
from .trajectory import Trajectory, sample

# RODAS3 in the form  (I/(h g) - J) K_i = f(t + a_i h, y + sum A_ij K_j) + sum C_ij/h K_j
#                                         + h gamma_i f_t,   y1 = y + sum M_i K_i.
_GAMMA = 0.5
_C21, _C31, _C32, _C41, _C42, _C43 = 4.0, 1.0, -1.0, 1.0, -1.0, -8.0 / 3.0
_GAMMA1, _GAMMA2 = 0.5, 1.5
# Sane bounds: past these the closed loop has run away (no arm moves like that).
_MAX_VELOCITY = 1e4  # [rad/s or m/s]
_MAX_ERROR = 1e3  # [rad or m]


@dataclass(frozen=True)
class Rodas3:
    """Integrator settings for :func:`simulate_trial`.

    Attributes:
        rtol: relative tolerance on the local error of each grid interval.
        atol: absolute tolerance [rad, rad/s] on the same.
        max_halvings: how many times one grid interval may be halved (2**max_halvings
            sub-steps at most) before the trial is declared an integrator failure.
    """

    rtol: float = 1e-6
    atol: float = 1e-8
    max_halvings: int = 12

    def __post_init__(self) -> None:
        positive_float(self.rtol, "rtol")
        positive_float(self.atol, "atol")
        if int(self.max_halvings) != self.max_halvings or not 0 <= self.max_halvings <= 30:
            raise ConfigError(
                f"max_halvings must be an integer in [0, 30], got {self.max_halvings!r}",
                name="max_halvings",
                value=self.max_halvings,
            )

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        return "rodas3"

    def describe(self) -> dict[str, float | int | str]:
        """JSON-able description."""
        return {
            "method": self.name,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_halvings": self.max_halvings,
        }


@dataclass(frozen=True)
class TrialResult:
    """What one trial recorded on the output grid (all arrays read-only, time-major).

    Attributes:
        t: (n_steps,) [s].
        q: (n_steps, nv) joint coordinates [rad].
        dq: (n_steps, nv) velocities [rad/s].
        e: (n_steps, nv) true position error qd - q [rad].
        de: (n_steps, nv) true velocity error qd' - q' [rad/s].
        torque: (n_steps, nv) applied torque [N m] (before the disturbance):
            T = sat(Kp e_m + Kd e_m' + Tff), with e_m the *measured* error, to be replayed
            by the next trial.
        n_steps_taken: integrator steps, counting sub-steps of halved intervals.
        max_error_ratio: largest accepted local error estimate over its tolerance (<= 1).
        q_noise: (n_steps, nv) measurement noise on q the controller saw [rad], or None.
        dq_noise: (n_steps, nv) measurement noise on q' [rad/s], or None.
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    e: FloatArray
    de: FloatArray
    torque: FloatArray
    n_steps_taken: int
    max_error_ratio: float
    q_noise: FloatArray | None = None
    dq_noise: FloatArray | None = None

    @property
    def e_measured(self) -> FloatArray:
        """(n_steps, nv) the position error as measured: qd - (q + noise) [rad]."""
        return self.e if self.q_noise is None else self.e - self.q_noise

    @property
    def de_measured(self) -> FloatArray:
        """(n_steps, nv) the velocity error as measured [rad/s]."""
        return self.de if self.dq_noise is None else self.de - self.dq_noise


def time_grid(duration: float, dt: float) -> FloatArray:
    """Output grid 0, dt, ..., duration [s]; ``duration`` must be a multiple of ``dt``."""
    duration = positive_float(duration, "duration")
    dt = positive_float(dt, "dt")
    n = round(duration / dt)
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise ConfigError(
            f"duration {duration} s is not a whole multiple of dt = {dt} s; "
            "choose dt that divides the duration",
            name="dt",
            value=dt,
        )
    return np.linspace(0.0, duration, n + 1)


class _Forcing:
    """Everything in the closed loop that depends on time only, with lazy refinement.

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
    ) -> None:
        self.trajectory = trajectory
        self.disturbance = disturbance
        self.nv = kp.shape[0]
        self.t = t
        self.g = grid_torque
        self.kp, self.kd = kp, kd
        ref = sample(trajectory, t, nv=self.nv)
        self.qd, self.dqd = ref.q, ref.dq
        self.c = ref.q @ kp.T + ref.dq @ kd.T + grid_torque
        # dc/dt without the slope of g (that one is constant per interval, added per step).
        self.dc_smooth = ref.dq @ kp.T + ref.ddq @ kd.T
        self.ta = self._disturbance(t)
        self.dta = self._disturbance_rate(t)

    def _disturbance(self, t: FloatArray) -> FloatArray:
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

    def at(self, time: float, k: int, fraction: float) -> _Point:
        """The forcing at ``time`` = t_k + fraction (t_k+1 - t_k) (for halved intervals)."""
        tt = np.array([time])
        ref = sample(self.trajectory, tt, nv=self.nv)
        g = (1.0 - fraction) * self.g[k] + fraction * self.g[k + 1]
        return _Point(
            c=self.kp @ ref.q[0] + self.kd @ ref.dq[0] + g,
            dc=self.kp @ ref.dq[0] + self.kd @ ref.ddq[0] + self.slope(k),
            ta=self._disturbance(tt)[0],
            dta=self._disturbance_rate(tt)[0],
        )

    def grid_point(self, k: int, interval: int) -> _Point:
        """The forcing at grid point k, with the slope of g on grid interval ``interval``."""
        return _Point(
            c=self.c[k],
            dc=self.dc_smooth[k] + self.slope(interval),
            ta=self.ta[k],
            dta=self.dta[k],
        )


@dataclass(frozen=True)
class _Point:
    """The exogenous inputs at one time: c, dc/dt [N m, N m/s]; Ta, dTa/dt."""

    c: FloatArray
    dc: FloatArray
    ta: FloatArray
    dta: FloatArray


def _grid_input(value: ArrayLike | None, n: int, nv: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    return check_finite(check_shape(as_float_array(value, name), (n, nv), name), name)


def simulate_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    *,
    t: FloatArray,
    kp: ArrayLike,
    kd: ArrayLike,
    feedforward: ArrayLike | None = None,
    disturbance: Disturbance | None = None,
    initial_state: tuple[ArrayLike, ArrayLike] | None = None,
    integrator: Rodas3 | None = None,
    torque_limit: ArrayLike | None = None,
    measurement_noise: tuple[ArrayLike, ArrayLike] | None = None,
) -> TrialResult:
    """Simulate one trial of the PD-feedback + feedforward closed loop.

    Args:
        robot: the plant (its Pinocchio model gives the dynamics).
        trajectory: the desired motion qd(t).
        t: (n_steps,) output grid [s], increasing, starting anywhere.
        kp: (nv, nv) position gain [N m/rad] (scalars and vectors are accepted too);
            symmetric positive semi-definite (zero switches the feedback off).
        kd: (nv, nv) velocity gain [N m s/rad], likewise.
        feedforward: (n_steps, nv) torque Tff on the grid [N m]; default zeros.
        disturbance: Ta(t); default none.
        initial_state: (q0, dq0), each (nv,); default on the trajectory (qd(0), qd'(0)).
        integrator: settings; default :class:`Rodas3` ().
        torque_limit: (nv,) symmetric saturation of the applied torque [N m], e.g. the
            URDF's ``robot.effort_limit``; default none.
        measurement_noise: (q_noise, dq_noise), each (n_steps, nv) [rad, rad/s], added to
            what the controller measures (linearly interpolated between samples); the
            recorded errors ``e``, ``de`` stay the true ones.

    Returns:
        The recorded trial.

    Raises:
        ShapeError, NonFiniteError, ConfigError: bad input (the message names it).
        DivergenceError: the state left the sane range (``cause="control"``) or the
            integrator could not meet its tolerance (``cause="integrator"``).
    """
    nv = robot.nv
    settings = integrator if integrator is not None else Rodas3()
    grid = check_finite(check_shape(as_float_array(t, "t"), (None,), "t"), "t")
    if grid.size < 2 or np.any(np.diff(grid) <= 0):
        raise ConfigError(
            "t must be an increasing grid of at least two times", name="t", value=grid
        )
    Kp = as_gain_matrix(kp, nv, "kp", semidefinite=True)
    Kd = as_gain_matrix(kd, nv, "kd", semidefinite=True)
    n = grid.size
    tff = _grid_input(feedforward, n, nv, "feedforward")
    tff = np.zeros((n, nv)) if tff is None else tff
    q_noise = dq_noise = None
    if measurement_noise is not None:
        q_noise = _grid_input(measurement_noise[0], n, nv, "q_noise")
        dq_noise = _grid_input(measurement_noise[1], n, nv, "dq_noise")
    limit = None
    if torque_limit is not None:
        limit = check_finite(
            check_shape(as_float_array(torque_limit, "torque_limit"), (nv,), "torque_limit"),
            "torque_limit",
        )
        if np.any(limit <= 0):
            raise ConfigError(
                f"torque_limit must be positive for every joint, got {limit.tolist()}",
                name="torque_limit",
                value=limit,
            )
    dist = disturbance if disturbance is not None else NoDisturbance(nv)
    if dist.nv != nv:
        raise ShapeError(
            f"the disturbance has {dist.nv} joints but the robot has {nv}",
            name="disturbance",
            value=dist.nv,
        )
    grid_torque = tff.copy()
    if q_noise is not None and dq_noise is not None:
        grid_torque -= q_noise @ Kp.T + dq_noise @ Kd.T
    forcing = _Forcing(trajectory, dist, grid, grid_torque, Kp, Kd)
    if initial_state is None:
        q0, v0 = forcing.qd[0].copy(), forcing.dqd[0].copy()
    else:
        q0 = check_finite(check_shape(as_float_array(initial_state[0], "q0"), (nv,), "q0"), "q0")
        v0 = check_finite(
            check_shape(as_float_array(initial_state[1], "dq0"), (nv,), "dq0"), "dq0"
        )

    stepper = _Stepper(robot, Kp, Kd, limit, settings)
    y = np.concatenate([q0, v0])
    states = np.empty((n, 2 * nv))
    states[0] = y
    for k in range(n - 1):
        p0 = forcing.grid_point(k, k)
        p1 = forcing.grid_point(k + 1, k)
        y = stepper.interval(grid[k], grid[k + 1] - grid[k], y, p0, p1, forcing, k, 0.0, 1.0, 0)
        e = forcing.qd[k + 1] - y[:nv]
        if not (
            np.isfinite(y).all()
            and np.abs(y[nv:]).max() < _MAX_VELOCITY
            and np.abs(e).max() < _MAX_ERROR
        ):
            raise DivergenceError(
                f"the closed loop diverged at t = {grid[k + 1]:.4g} s "
                f"(|e| max {np.abs(e).max():.3g}, "
                f"|q'| max {np.abs(y[nv:]).max():.3g}) while the integrator met its tolerance: "
                "the control ran away; lower the gains or the schedule, or check the "
                "feedforward and disturbance",
                cause="control",
                time=float(grid[k + 1]),
            )
        states[k + 1] = y

    q = states[:, :nv]
    dq = states[:, nv:]
    torque = forcing.c - q @ Kp.T - dq @ Kd.T
    if limit is not None:
        torque = np.clip(torque, -limit, limit)
    return TrialResult(
        t=frozen(grid.copy()),
        q=frozen(np.ascontiguousarray(q)),
        dq=frozen(np.ascontiguousarray(dq)),
        e=frozen(forcing.qd - q),
        de=frozen(forcing.dqd - dq),
        torque=frozen(torque),
        n_steps_taken=stepper.steps,
        max_error_ratio=stepper.max_ratio,
        q_noise=None if q_noise is None else frozen(q_noise),
        dq_noise=None if dq_noise is None else frozen(dq_noise),
    )


class _Stepper:
    """RODAS3 steps of the closed loop y = (q, q'), with interval halving."""

    def __init__(
        self,
        robot: RobotModel,
        kp: FloatArray,
        kd: FloatArray,
        limit: FloatArray | None,
        settings: Rodas3,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = robot.nv
        self.kp, self.kd = kp, kd
        self.limit = limit
        self.settings = settings
        self.steps = 0
        self.max_ratio = 0.0
        n = self.nv
        self._jac = np.zeros((2 * n, 2 * n))
        self._jac[:n, n:] = np.eye(n)
        self._eye = np.eye(2 * n)

    def _torque(self, y: FloatArray, c: FloatArray) -> FloatArray:
        n = self.nv
        tau = c - self.kp @ y[:n] - self.kd @ y[n:]
        return tau if self.limit is None else np.clip(tau, -self.limit, self.limit)

    def _rhs(self, y: FloatArray, c: FloatArray, ta: FloatArray) -> FloatArray:
        n = self.nv
        q = self.robot.configuration(y[:n])
        acc = pin.aba(self.model, self.data, q, y[n:], self._torque(y, c) - ta)
        return np.concatenate([y[n:], acc])

    def step(self, h: float, y0: FloatArray, p0: _Point, p1: _Point) -> tuple[FloatArray, float]:
        """One RODAS3 step of size h from (t0, y0); returns the new state, error ratio."""
        n = self.nv
        q0, v0 = y0[:n], y0[n:]
        tau0 = p0.c - self.kp @ q0 - self.kd @ v0
        kp, kd, dc = self.kp, self.kd, p0.dc
        if self.limit is not None:
            # Saturated joints do not respond to the state: zero rows of dT/dy.
            free = (np.abs(tau0) < self.limit).astype(np.float64)
            kp, kd, dc = free[:, None] * kp, free[:, None] * kd, free * dc
            tau0 = np.clip(tau0, -self.limit, self.limit)
        da_dq, da_dv, minv = pin.computeABADerivatives(
            self.model, self.data, self.robot.configuration(q0), v0, tau0 - p0.ta
        )
        a0 = np.array(self.data.ddq)
        jac = self._jac
        jac[n:, :n] = da_dq - minv @ kp
        jac[n:, n:] = da_dv - minv @ kd
        w_inv = np.linalg.inv(self._eye / (h * _GAMMA) - jac)
        f0 = np.concatenate([v0, a0])
        ft = np.concatenate([np.zeros(n), minv @ (dc - p0.dta)])
        k1 = w_inv @ (f0 + (h * _GAMMA1) * ft)
        k2 = w_inv @ (f0 + (_C21 / h) * k1 + (h * _GAMMA2) * ft)
        y3 = y0 + 2.0 * k1
        k3 = w_inv @ (self._rhs(y3, p1.c, p1.ta) + (_C31 * k1 + _C32 * k2) / h)
        y4 = y3 + k3
        k4 = w_inv @ (self._rhs(y4, p1.c, p1.ta) + (_C41 * k1 + _C42 * k2 + _C43 * k3) / h)
        y1 = y4 + k4
        scale = self.settings.atol + self.settings.rtol * np.maximum(np.abs(y0), np.abs(y1))
        ratio = float(np.max(np.abs(k4) / scale))
        self.steps += 1
        return y1, ratio

    def interval(
        self,
        t0: float,
        h: float,
        y0: FloatArray,
        p0: _Point,
        p1: _Point,
        forcing: _Forcing,
        k: int,
        frac0: float,
        frac1: float,
        depth: int,
    ) -> FloatArray:
        """Advance over [t0, t0 + h] inside grid interval k; halve while the error is large."""
        y1, ratio = self.step(h, y0, p0, p1)
        if ratio <= 1.0:
            self.max_ratio = max(self.max_ratio, ratio)
            return y1
        if depth >= self.settings.max_halvings:
            raise DivergenceError(
                f"the integrator cannot meet rtol = {self.settings.rtol:g}, atol = "
                f"{self.settings.atol:g} at t = {t0:.4g} s even with steps of {h:.3g} s "
                f"(error ratio {ratio:.3g}): the integrator failed, not the control; loosen "
                "the tolerance, raise max_halvings, or use a finer output grid dt",
                cause="integrator",
                time=float(t0),
            )
        frac_mid = 0.5 * (frac0 + frac1)
        tm = t0 + 0.5 * h
        pm = forcing.at(tm, k, frac_mid)
        y_mid = self.interval(t0, 0.5 * h, y0, p0, pm, forcing, k, frac0, frac_mid, depth + 1)
        return self.interval(tm, 0.5 * h, y_mid, pm, p1, forcing, k, frac_mid, frac1, depth + 1)
