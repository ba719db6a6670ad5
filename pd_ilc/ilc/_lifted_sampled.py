"""The NumPy arithmetic of the sampled joint loop's lifted model (:mod:`pd_ilc.ilc.lifted`).

Under a :class:`~pd_ilc.model.controller.JointController` with ``hold = "zoh"`` (period m
grid steps, ``delay`` d ticks; :mod:`pd_ilc.sim.sampled`) the loop is open between ticks:
over grid interval k the torque is the held one, h, and the deviation dx = (dq, dq') obeys

    dx' = A(t) dx + B(t) h,   A = [[0, I], [a_q, a_v]],   B = [[0], [M^-1]],

with ``a_q = -M^-1 dRNEA/dq``, ``a_v = -M^-1 dRNEA/dq'`` at the interval's motion (the
acceleration is the one under the held torque, so it jumps at the ticks: each interval
takes its own accelerations at its two ends). With h constant over the interval, ``(dx, h)``
obeys ``z' = [[A, B], [0, 0]] z``, stepped exactly as the continuous model is, by the
fourth-order Magnus exponential of that matrix taken linear in t over the interval.

The state of the lifted model is ``z = (dx, h, l_1 .. l_d)`` (nz = (3 + d) nv): the held
torque and the delay line of the readings not yet acting, oldest first. At a tick
(grid index k = i m) the controller reads, before the interval is stepped,

    r_i = F_i (du_k - Kp dq_k - Kd dq'_k),

the feedforward change du_k of the tick's sample included (F_i = 1 where reading i is not
saturated), and the line moves on: ``h <- l_1, l_j <- l_j+1, l_d <- r_i`` (``h <- r_i``
without a delay). At tick 0 the reading also fills the whole line (before the line is
full, tick 0's torque acts, as in the simulator). Hence, over interval k,

    z_{k+1} = Phi_k z_k + Gam0_k du_k,    Gam1_k = 0,

with ``Phi_k = E_k J_k``, ``Gam0_k = E_k U_k`` at a tick (J_k, U_k the reading's jump) and
``Phi_k = E_k``, ``Gam0_k = 0`` between ticks: the feedforward samples that are not tick
samples have no effect (the controller never reads them). The C++ kernel
(``pd_ilc/_native/lifted_sampled.cpp``) computes the same formulas, interval by interval;
tests hold the two together to 1e-12.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validation import FloatArray
from ..model.robot import RobotModel
from ._lifted_numpy import _expm, open_loop


def state_size(nv: int, delay: int) -> int:
    """The state size (3 + delay) nv: the motion (2 nv), the held torque, the delay line."""
    return (3 + delay) * nv


def tick_free(free: FloatArray, period: int, delay: int) -> FloatArray:
    """(n_ticks, nv): 1 where reading i is not saturated.

    Reading i acts first at grid index (i + delay) period, where the recorded torque is
    reading i's; a reading that never acts within the grid counts as free.
    """
    n, nv = free.shape
    ticks = np.arange(0, n, period)
    index = ticks + delay * period
    out = np.ones((ticks.size, nv))
    inside = index < n
    out[inside] = free[index[inside]]
    return out


def hold_flow(
    robot: RobotModel,
    grid: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    acc0: FloatArray,
    acc1: FloatArray,
) -> FloatArray:
    """(n - 1, 3 nv, 3 nv): expm of each interval's held loop, E = [[Exx, Exh], [0, I]].

    Args:
        robot: the arm.
        grid: (n,) the grid [s].
        q: (n, nv) the motion [rad].
        dq: (n, nv) its velocities [rad/s].
        acc0: (n - 1, nv) the acceleration at each interval's start [rad/s^2].
        acc1: (n - 1, nv) the acceleration at its end (under the same held torque).
    """
    n, nv = q.shape
    s = 2 * nv
    # Both ends of every interval in one batch: starts, then ends.
    a, minv = open_loop(
        robot,
        np.concatenate([q[:-1], q[1:]]),
        np.concatenate([dq[:-1], dq[1:]]),
        np.concatenate([acc0, acc1]),
    )
    big = np.zeros((2 * (n - 1), s + nv, s + nv))
    big[:, :s, :s] = a
    big[:, nv:s, s:] = minv  # B = [0; M^-1]
    a0, a1 = big[: n - 1], big[n - 1 :]
    h = np.diff(grid)[:, None, None]
    omega = 0.5 * h * (a0 + a1) + (h**2 / 12.0) * (a1 @ a0 - a0 @ a1)
    return _expm(omega)


def lift_sampled_numpy(
    robot: RobotModel,
    grid: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    acc0: FloatArray,
    acc1: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    free: FloatArray,
    period: int,
    delay: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Phi (n - 1, nz, nz), Gam0 and Gam1 (n - 1, nz, nv) of the sampled loop.

    Args:
        robot: the arm.
        grid: (n,) the uniform grid [s].
        q: (n, nv) the reference motion [rad].
        dq: (n, nv) its velocities [rad/s].
        acc0: (n - 1, nv) its acceleration at each interval's start [rad/s^2].
        acc1: (n - 1, nv) at each interval's end, under the interval's held torque.
        kp: (nv, nv) the controller's position gain [N m/rad].
        kd: (nv, nv) its velocity gain [N m s/rad].
        free: (n, nv) 1 where the recorded torque is not saturated (see :func:`tick_free`).
        period: grid steps per tick m.
        delay: ticks between a reading and its torque acting d.

    Returns:
        phi, gam0, gam1 (gam1 zero), C-contiguous.
    """
    n, nv = q.shape
    s = 2 * nv
    nz = state_size(nv, delay)
    flow = hold_flow(robot, grid, q, dq, acc0, acc1)
    e = np.zeros((n - 1, nz, nz))
    e[:, : s + nv, : s + nv] = flow
    e[:, s + nv :, s + nv :] = np.eye(nz - s - nv)
    phi = e.copy()
    gam0 = np.zeros((n - 1, nz, nv))
    gain = np.concatenate([kp, kd], axis=1)  # (nv, 2 nv)
    # The jump of a tick: J (nz, nz) on the state, U (nz, nv) on du, times F_i per reading.
    shift = np.zeros((nz, nz))
    shift[:s, :s] = np.eye(s)
    if delay:
        shift[s : nz - nv, s + nv :] = np.eye(nz - s - nv)  # h <- l_1, l_j <- l_j+1
    newest = slice(nz - nv, nz)  # where the reading goes: l_d, or h without a delay
    f_ticks = tick_free(free, period, delay)
    for i, k in enumerate(range(0, n - 1, period)):
        f = f_ticks[i]
        jump = shift.copy()
        jump[newest, :s] = -f[:, None] * gain
        take = np.zeros((nz, nv))
        take[newest] = np.diag(f)
        if k == 0:  # the first reading fills the held torque and the whole line
            take[s:nz] = np.tile(np.diag(f), (delay + 1, 1))
            jump[s:nz] = 0.0
            jump[s:nz, :s] = np.tile(-f[:, None] * gain, (delay + 1, 1))
        phi[k] = e[k] @ jump
        gam0[k] = e[k] @ take
    return (
        np.ascontiguousarray(phi),
        np.ascontiguousarray(gam0),
        np.zeros((n - 1, nz, nv)),
    )


def trial_accelerations(
    robot: RobotModel, grid: FloatArray, q: FloatArray, dq: FloatArray, torque: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(acc0, acc1) (n - 1, nv) of a recorded sampled trial at each interval's two ends.

    ``ABA(q, q', tau_k)`` at both ends under the interval's recorded torque, each shifted
    by the interval's unexplained mean acceleration ``(q'_k+1 - q'_k) / h - (acc0 + acc1)
    / 2`` (a disturbance, a model error; O(h^2) without either), so the model need not know
    the disturbance.
    """
    model = robot.model
    data = model.createData()
    n, nv = q.shape
    acc0 = np.empty((n - 1, nv))
    acc1 = np.empty((n - 1, nv))
    for k in range(n - 1):
        tau = torque[k]
        acc0[k] = pin.aba(model, data, robot.configuration(q[k]), dq[k], tau)
        acc1[k] = pin.aba(model, data, robot.configuration(q[k + 1]), dq[k + 1], tau)
    residual = np.diff(dq, axis=0) / np.diff(grid)[:, None] - 0.5 * (acc0 + acc1)
    return acc0 + residual, acc1 + residual
