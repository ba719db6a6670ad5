"""The arm's sampled joint loop, simulated: :func:`run_sampled` (the NumPy side).

With a :class:`~pd_ilc.model.controller.JointController` of ``hold = "zoh"`` the PD runs as
the robot runs it. At each tick i (grid index k_i = i m, with the period m grid steps) the
controller reads the state with that grid point's measurement noise and computes

    tau_i = sat(Kp (qd_k - q_m) + Kd (qd'_k - q_m') + Tff_k),

the feedforward sample of the tick included. tau_i acts ``delay`` ticks later, held
constant over the whole tick (a zero-order hold). Before the first reading has come
through the delay line (ticks i < delay), the torque of tick 0's reading acts, as if the
controller had been holding the start of the motion before the trial began.

Between ticks the torque is constant and the loop open, so each grid interval is
integrated as ``q'' = ABA(q, q', tau - Ta(t) + tau_f(q'))`` (the disturbance evaluated in
time within the interval, tau_f the robot's joint friction if it has any) by SciPy's
explicit Dormand-Prince 8(5,3) (``solve_ivp(method="DOP853")``), with the integrator
settings' ``rtol`` and ``atol`` (the method they name, e.g. Rodas4P2, steps the continuous
PD only): a smooth, non-stiff segment, where an explicit method with error control suits.
On the native backend the C++ kernel steps sampled trials instead
(:func:`~pd_ilc.sim.kernel.run_native_sampled`, with Dormand-Prince 5(4)); this function
is its reference and the fallback where the kernel is missing.

The recorded :attr:`~pd_ilc.sim.result.TrialResult.torque` row k is the torque that acts
over [t_k, t_k+1) (the last row: the one that would act from the last grid point on), what
the next trial replays.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validation import FloatArray
from ..errors import ConfigError, DivergenceError
from ..model.disturbance import NoDisturbance
from ..model.robot import RobotModel
from . import divergence
from .divergence import control_error, integrator_error
from .integrators import Integrator
from .prepared import PreparedTrial, trial_result
from .result import TrialResult


def grid_step(grid: FloatArray) -> float:
    """The step of a uniform grid [s] (a sampled controller's ticks need one).

    Raises:
        ConfigError: the grid is not uniform.
    """
    steps = np.diff(grid)
    dt = float(steps.mean())
    if np.max(np.abs(steps - dt)) > 1e-9 * max(dt, abs(float(grid[-1]))):
        raise ConfigError(
            "a sampled controller (hold = 'zoh') needs a uniform grid, got steps from "
            f"{steps.min():g} s to {steps.max():g} s; use an evenly spaced t",
            name="t",
            value=grid,
        )
    return dt


def run_sampled(
    robot: RobotModel, grid: FloatArray, tr: PreparedTrial, settings: Integrator
) -> TrialResult | DivergenceError:
    """Step one prepared trial under its sampled controller.

    Args:
        robot: the plant.
        grid: (n_steps,) uniform output grid [s], the one the trial was prepared on.
        tr: the trial, with a ``hold = "zoh"`` controller.
        settings: the integrator settings (their ``rtol`` and ``atol`` are used).

    Returns:
        The recorded trial, or the :class:`~pd_ilc.errors.DivergenceError` that ended it
        (the state left the sane range, or the integrator failed).
    """
    # scipy.integrate loads scipy.sparse: here, so that importing pd_ilc stays light.
    from scipy.integrate import solve_ivp

    controller = tr.controller
    if controller is None or not controller.sampled:
        raise ConfigError(
            "run_sampled steps trials with a hold = 'zoh' controller only",
            name="controller",
            value=controller,
        )
    m = controller.check_grid(grid_step(grid))
    f = tr.forcing
    nv = tr.kp.shape[0]
    n = grid.size
    model, data = robot.model, robot.model.createData()
    friction = robot.friction
    ta_free = isinstance(f.disturbance, NoDisturbance)
    sane = divergence.SANE_RANGE

    states = np.empty((n, 2 * nv))
    states[0] = tr.y0
    applied = np.empty((n, nv))
    readings: list[FloatArray] = []  # the delay line: tau of each tick so far
    held = np.zeros(nv)
    n_steps = 0

    def rhs(time: float, y: FloatArray, tau: FloatArray) -> FloatArray:
        torque = tau if ta_free else tau - f.exogenous(np.array([time]))[1][0]
        q, v = y[:nv], y[nv:]
        if friction is not None:
            torque = torque + friction.torque(v)
        a = pin.aba(model, data, robot.configuration(q), v, torque)
        return np.concatenate([v, a])

    for k in range(n):
        y = states[k]
        if k % m == 0:  # a tick: read (c[k] holds the reference, Tff_k and the noise)
            tau = f.c[k] - tr.kp @ y[:nv] - tr.kd @ y[nv:]
            if tr.limit is not None:
                tau = np.clip(tau, -tr.limit, tr.limit)
            readings.append(tau)
            held = readings[max(len(readings) - 1 - controller.delay, 0)]
        applied[k] = held
        if k == n - 1:
            break
        with np.errstate(over="ignore", invalid="ignore"):
            sol = solve_ivp(
                rhs,
                (float(grid[k]), float(grid[k + 1])),
                y,
                method="DOP853",
                rtol=settings.rtol,
                atol=settings.atol,
                args=(held,),
            )
        y1 = sol.y[:, -1]
        n_steps += int(sol.t.size - 1)
        if not sol.success:
            return integrator_error(settings, float(grid[k]), float(grid[k + 1] - grid[k]))
        err = np.abs(f.qd[k + 1] - y1[:nv])
        vel = np.abs(y1[nv:])
        if not (
            np.isfinite(y1).all() and vel.max() < sane.max_velocity and err.max() < sane.max_error
        ):
            return control_error(float(grid[k + 1]), err, vel)
        states[k + 1] = y1

    # solve_ivp accepts a step only when its error estimate is within the tolerance and does
    # not report the ratio: 1 is its bound.
    return trial_result(grid, tr, states, n_steps, 1.0, applied=applied)


__all__ = ["grid_step", "run_sampled"]
