"""The NumPy reference arithmetic of the lifted model (:mod:`pd_ilc.ilc.lifted`).

A(t_k), B(t_k) from Pinocchio's RNEA derivatives at every grid point, then each interval's
fourth-order Magnus exponential of the augmented matrix, all intervals at once with one
batched Pade approximant. The C++ kernel (``pd_ilc/_native/lifted.cpp``) computes the
same formulas interval by interval; tests hold the two together to 1e-12.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validation import FloatArray
from ..model.robot import RobotModel

_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)


def _expm(a: FloatArray) -> FloatArray:
    """Matrix exponentials of a stack (m, n, n): Pade 13 with scaling and squaring.

    Higham (2005)'s degree-13 approximant with one scaling for the whole stack (the
    largest 1-norm brought below theta_13 = 5.37), in batched NumPy: many small matrices
    at once, where scipy.linalg.expm loops over them.
    """
    norm = float(np.abs(a).sum(axis=1).max()) if a.size else 0.0
    squarings = max(0, int(np.ceil(np.log2(norm / 5.371920351148152)))) if norm > 0 else 0
    x = a / 2.0**squarings
    b = _PADE13
    eye = np.broadcast_to(np.eye(a.shape[1]), a.shape)
    x2 = x @ x
    x4 = x2 @ x2
    x6 = x4 @ x2
    u = x @ (
        x6 @ (b[13] * x6 + b[11] * x4 + b[9] * x2) + b[7] * x6 + b[5] * x4 + b[3] * x2 + b[1] * eye
    )
    v = x6 @ (b[12] * x6 + b[10] * x4 + b[8] * x2) + b[6] * x6 + b[4] * x4 + b[2] * x2 + b[0] * eye
    r = np.linalg.solve(v - u, v + u)
    for _ in range(squarings):
        r = r @ r
    return np.asarray(r, dtype=np.float64)


def open_loop(
    robot: RobotModel, q: FloatArray, dq: FloatArray, ddq: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The open loop at n points (q, q', q''): A (n, 2 nv, 2 nv) and M^-1 (n, nv, nv).

    ``A = [[0, I], [-M^-1 dRNEA/dq, -M^-1 dRNEA/dq']]`` from Pinocchio's analytic
    derivatives, the inverse dynamics ``RNEA - tau_f(q')`` where the robot has joint
    friction (d/dq' then gains diag(damping(q'))). The continuous PD's loop
    (:func:`_continuous`) and the sampled loop's (:mod:`pd_ilc.ilc._lifted_sampled`) both
    close it.
    """
    model = robot.model
    data = model.createData()
    n, nv = q.shape
    mass = np.empty((n, nv, nv))
    rhs = np.empty((n, nv, 3 * nv))  # [dRNEA/dq | dRNEA/dq' | I]
    for k in range(n):
        config = robot.configuration(q[k])
        dtau_dq, dtau_dv, m = pin.computeRNEADerivatives(model, data, config, dq[k], ddq[k])
        mass[k] = np.triu(m) + np.triu(m, 1).T  # Pinocchio 2 filled the upper triangle only
        rhs[k, :, :nv] = dtau_dq
        rhs[k, :, nv : 2 * nv] = dtau_dv
    if robot.friction is not None:
        rhs[:, :, nv : 2 * nv] += robot.friction.damping(dq)[:, None, :] * np.eye(nv)
    rhs[:, :, 2 * nv :] = np.eye(nv)
    sol = np.linalg.solve(mass, rhs)  # M^-1 [dRNEA/dq | dRNEA/dq' | I], one batched solve
    a = np.zeros((n, 2 * nv, 2 * nv))
    a[:, :nv, nv:] = np.eye(nv)
    a[:, nv:, :nv] = -sol[:, :, :nv]
    a[:, nv:, nv:] = -sol[:, :, nv : 2 * nv]
    minv: FloatArray = np.ascontiguousarray(sol[:, :, 2 * nv :])
    return a, minv


def _continuous(
    robot: RobotModel,
    q: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    free: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """A(t_k) (n, 2nv, 2nv) and B(t_k) (n, 2nv, nv) at the linearisation points.

    The open loop closed by the PD, ``B = [0; M^-1 F]`` with F = diag(free).
    """
    a, minv = open_loop(robot, q, dq, ddq)
    nv = q.shape[1]
    minv_f = minv * free[:, None, :]
    a[:, nv:, :nv] -= minv_f @ kp
    a[:, nv:, nv:] -= minv_f @ kd
    b = np.zeros((q.shape[0], 2 * nv, nv))
    b[:, nv:] = minv_f
    return a, b


def lift_numpy(
    robot: RobotModel,
    grid: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    free: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Phi, Gam0, Gam1 of every grid interval (checked inputs; see :func:`~.lifted.lift`).

    Args:
        robot: the arm.
        grid: (n,) the grid [s].
        q: (n, nv) the reference motion [rad].
        dq: (n, nv) its velocities [rad/s].
        ddq: (n, nv) its accelerations [rad/s^2].
        kp: (nv, nv) the trial's position gain [N m/rad].
        kd: (nv, nv) its velocity gain [N m s/rad].
        free: (n, nv) 1 where the torque responds, 0 where it is saturated.

    Returns:
        phi (n - 1, 2 nv, 2 nv), gam0 and gam1 (n - 1, 2 nv, nv), C-contiguous.
    """
    n, nv = q.shape
    a, b = _continuous(robot, q, dq, ddq, kp, kd, free)
    h = np.diff(grid)
    s = 2 * nv
    big = np.zeros((n, 2 * s, 2 * s))  # A~ at each grid point, without the 1/h block
    big[:, :s, :s] = a
    big[:, :s, s : s + nv] = b
    a0, a1 = big[:-1].copy(), big[1:].copy()
    slope = np.eye(nv)[None] / h[:, None, None]
    a0[:, s : s + nv, s + nv :] = slope
    a1[:, s : s + nv, s + nv :] = slope
    omega = 0.5 * h[:, None, None] * (a0 + a1) + (h**2 / 12.0)[:, None, None] * (a1 @ a0 - a0 @ a1)
    e = _expm(omega)
    phi = e[:, :s, :s]
    e1 = e[:, :s, s : s + nv]
    e2 = e[:, :s, s + nv :]
    return (
        np.ascontiguousarray(phi),
        np.ascontiguousarray(e1 - e2),
        np.ascontiguousarray(e2),
    )
