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
        e: (n_steps, nv) position error qd - q [rad].
        de: (n_steps, nv) velocity error qd' - q' [rad/s].
        torque: (n_steps, nv) applied torque T = Kp e + Kd e' + Tff [N m] (before the
            disturbance), to be replayed by the next trial.
        n_steps_taken: integrator steps, counting sub-steps of halved intervals.
        max_error_ratio: largest accepted local error estimate over its tolerance (<= 1).
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    e: FloatArray
    de: FloatArray
    torque: FloatArray
    n_steps_taken: int
    max_error_ratio: float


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
    """Everything in the closed loop that depends on time only, with lazy refinement."""

    def __init__(
        self,
        trajectory: Trajectory,
        disturbance: Disturbance,
        t: FloatArray,
        feedforward: FloatArray,
        kp: FloatArray,
        kd: FloatArray,
    ) -> None:
        self.trajectory = trajectory
        self.disturbance = disturbance
        self.t = t
        self.feedforward = feedforward
        self.kp, self.kd = kp, kd
        ref = sample(trajectory, t, nv=kp.shape[0])
        self.qd, self.dqd = ref.q, ref.dq
        dist = self._disturbance(t)
        # u(t) = Kp qd + Kd qd' + Tff - Ta : the exogenous part of the torque.
        self.u = ref.q @ kp.T + ref.dq @ kd.T + feedforward - dist
        # du/dt without the feedforward slope (that one is added per interval).
        self.du_smooth = ref.dq @ kp.T + ref.ddq @ kd.T - self._disturbance_rate(t)

    def _disturbance(self, t: FloatArray) -> FloatArray:
        value = np.asarray(self.disturbance.evaluate(t), dtype=np.float64)
        check_shape(value, (t.size, self.kp.shape[0]), "disturbance(t)")
        check_finite(value, "disturbance(t)")
        return value

    def _disturbance_rate(self, t: FloatArray) -> FloatArray:
        if isinstance(self.disturbance, NoDisturbance):
            return np.zeros((t.size, self.kp.shape[0]))
        eps = 1e-6
        return (self._disturbance(t + eps) - self._disturbance(t - eps)) / (2 * eps)

    def at(
        self, time: float, k: int, fraction: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """qd, qd', u, du/dt (smooth part) at ``time`` = t_k + fraction (t_k+1 - t_k)."""
        tt = np.array([time])
        ref = sample(self.trajectory, tt, nv=self.kp.shape[0])
        tff = (1.0 - fraction) * self.feedforward[k] + fraction * self.feedforward[k + 1]
        u = self.kp @ ref.q[0] + self.kd @ ref.dq[0] + tff - self._disturbance(tt)[0]
        du = self.kp @ ref.dq[0] + self.kd @ ref.ddq[0] - self._disturbance_rate(tt)[0]
        return ref.q[0], ref.dq[0], u, du


def simulate_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    *,
    t: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    feedforward: FloatArray | None = None,
    disturbance: Disturbance | None = None,
    initial_state: tuple[FloatArray, FloatArray] | None = None,
    integrator: Rodas3 | None = None,
) -> TrialResult:
    """Simulate one trial of the PD-feedback + feedforward closed loop.

    Args:
        robot: the plant (its Pinocchio model gives the dynamics).
        trajectory: the desired motion qd(t).
        t: (n_steps,) output grid [s], uniform, starting anywhere.
        kp: (nv, nv) position gain [N m/rad] (scalars and vectors are accepted too).
        kd: (nv, nv) velocity gain [N m s/rad].
        feedforward: (n_steps, nv) torque Tff on the grid [N m]; default zeros.
        disturbance: Ta(t); default none.
        initial_state: (q0, dq0), each (nv,); default on the trajectory (qd(0), qd'(0)).
        integrator: settings; default :class:`Rodas3` ().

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
    Kp = as_gain_matrix(kp, nv, "kp")
    Kd = as_gain_matrix(kd, nv, "kd")
    n = grid.size
    if feedforward is None:
        tff = np.zeros((n, nv))
    else:
        tff = check_finite(
            check_shape(as_float_array(feedforward, "feedforward"), (n, nv), "feedforward"),
            "feedforward",
        )
    dist = disturbance if disturbance is not None else NoDisturbance(nv)
    if dist.nv != nv:
        raise ShapeError(
            f"the disturbance has {dist.nv} joints but the robot has {nv}",
            name="disturbance",
            value=dist.nv,
        )
    forcing = _Forcing(trajectory, dist, grid, tff, Kp, Kd)
    if initial_state is None:
        q0, v0 = forcing.qd[0].copy(), forcing.dqd[0].copy()
    else:
        q0 = check_finite(check_shape(as_float_array(initial_state[0], "q0"), (nv,), "q0"), "q0")
        v0 = check_finite(
            check_shape(as_float_array(initial_state[1], "dq0"), (nv,), "dq0"), "dq0"
        )

    stepper = _Stepper(robot, Kp, Kd, settings)
    y = np.concatenate([q0, v0])
    states = np.empty((n, 2 * nv))
    states[0] = y
    for k in range(n - 1):
        u0, u1 = forcing.u[k], forcing.u[k + 1]
        h = grid[k + 1] - grid[k]
        du = forcing.du_smooth[k] + (tff[k + 1] - tff[k]) / h
        y = stepper.interval(grid[k], h, y, u0, u1, du, forcing, k, depth=0, frac0=0.0, frac1=1.0)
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
    e = forcing.qd - q
    de = forcing.dqd - dq
    torque = e @ Kp.T + de @ Kd.T + tff
    return TrialResult(
        t=frozen(grid.copy()),
        q=frozen(np.ascontiguousarray(q)),
        dq=frozen(np.ascontiguousarray(dq)),
        e=frozen(e),
        de=frozen(de),
        torque=frozen(torque),
        n_steps_taken=stepper.steps,
        max_error_ratio=stepper.max_ratio,
    )


class _Stepper:
    """RODAS3 steps of the closed loop y = (q, q'), with interval halving."""

    def __init__(
        self, robot: RobotModel, kp: FloatArray, kd: FloatArray, settings: Rodas3
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = robot.nv
        self.kp, self.kd = kp, kd
        self.settings = settings
        self.steps = 0
        self.max_ratio = 0.0
        n = self.nv
        self._jac = np.zeros((2 * n, 2 * n))
        self._jac[:n, n:] = np.eye(n)
        self._eye = np.eye(2 * n)

    def _accel(self, y: FloatArray, u: FloatArray) -> FloatArray:
        n = self.nv
        tau = u - self.kp @ y[:n] - self.kd @ y[n:]
        q = self.robot.configuration(y[:n])
        return np.asarray(pin.aba(self.model, self.data, q, y[n:], tau))

    def step(
        self, h: float, y0: FloatArray, u0: FloatArray, u1: FloatArray, du0: FloatArray
    ) -> tuple[FloatArray, float]:
        """One RODAS3 step of size h; returns the new state and its error ratio."""
        n = self.nv
        q0, v0 = y0[:n], y0[n:]
        tau0 = u0 - self.kp @ q0 - self.kd @ v0
        da_dq, da_dv, minv = pin.computeABADerivatives(
            self.model, self.data, self.robot.configuration(q0), v0, tau0
        )
        a0 = np.array(self.data.ddq)
        jac = self._jac
        jac[n:, :n] = da_dq - minv @ self.kp
        jac[n:, n:] = da_dv - minv @ self.kd
        w_inv = np.linalg.inv(self._eye / (h * _GAMMA) - jac)
        f0 = np.concatenate([v0, a0])
        ft = np.concatenate([np.zeros(n), minv @ du0])
        k1 = w_inv @ (f0 + (h * _GAMMA1) * ft)
        k2 = w_inv @ (f0 + (_C21 / h) * k1 + (h * _GAMMA2) * ft)
        y3 = y0 + 2.0 * k1
        f3 = np.concatenate([y3[n:], self._accel(y3, u1)])
        k3 = w_inv @ (f3 + (_C31 * k1 + _C32 * k2) / h)
        y4 = y3 + k3
        f4 = np.concatenate([y4[n:], self._accel(y4, u1)])
        k4 = w_inv @ (f4 + (_C41 * k1 + _C42 * k2 + _C43 * k3) / h)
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
        u0: FloatArray,
        u1: FloatArray,
        du0: FloatArray,
        forcing: _Forcing,
        k: int,
        *,
        depth: int,
        frac0: float,
        frac1: float,
    ) -> FloatArray:
        """Advance over [t0, t0 + h]; halve it while the error estimate is too large."""
        y1, ratio = self.step(h, y0, u0, u1, du0)
        if ratio <= 1.0 and np.isfinite(ratio):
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
        # Halve: the forcing at the midpoint (feedforward interpolated linearly in [t_k, t_k+1]).
        frac_mid = 0.5 * (frac0 + frac1)
        tm = t0 + 0.5 * h
        _, _, um, dum_smooth = forcing.at(tm, k, frac_mid)
        slope = (forcing.feedforward[k + 1] - forcing.feedforward[k]) / (
            forcing.t[k + 1] - forcing.t[k]
        )
        du_mid = dum_smooth + slope
        y_mid = self.interval(
            t0, 0.5 * h, y0, u0, um, du0, forcing, k, depth=depth + 1, frac0=frac0, frac1=frac_mid
        )
        u_end = u1
        return self.interval(
            tm,
            0.5 * h,
            y_mid,
            um,
            u_end,
            du_mid,
            forcing,
            k,
            depth=depth + 1,
            frac0=frac_mid,
            frac1=frac1,
        )
