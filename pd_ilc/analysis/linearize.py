"""Linearisation of the arm along the desired trajectory (the paper's eq. 9).

Linearising ``D(q) q'' + C(q, q') q' + G(q) = T`` to first order along qd(t) gives, for
the tracking error e = qd - q (Wang, Dong, Wang 2018, Section 3.1),

    D(t) e'' + [C(t) + C1(t)] e' + F(t) e - Ta(t) = H(t) - T^j(t)            (eq. 9)

    D(t)  = D(qd)                           C(t)  = C(qd, qd')
    C1(t) = dC/dq' qd' + dG/dq'   at qd      F(t)  = dD/dq qd'' + dC/dq qd' + dG/dq at qd
    H(t)  = D(qd) qd'' + C(qd, qd') qd' + G(qd)      (the inverse dynamics of qd)

Every matrix comes from Pinocchio's analytic algorithms, evaluated at (qd, qd', qd''):
``D = crba``, ``C = computeCoriolisMatrix`` (the factorisation with D' - 2C
skew-symmetric), ``C + C1 = d(RNEA)/dq'`` and ``F = d(RNEA)/dq`` from
``computeRNEADerivatives``, ``H = rnea``. So C1 is ``d(RNEA)/dq' - C``; note that C1, like
C, depends on the choice of the Coriolis factorisation (their sum does not).

With joint friction (:attr:`~pd_ilc.model.robot.RobotModel.friction`) the left side gains
``-tau_f(q')``: H is the inverse dynamics ``RNEA - tau_f(qd')`` and C1 gains the friction's
damping ``diag(-dtau_f/dq')`` at qd' (viscous plus the smoothed Coulomb slope), which the
conditions (:mod:`pd_ilc.analysis.conditions`) then see.

The condition lr of eq. 10 also needs ``C1'(t) = dC1/dt`` along qd. It is obtained by
differentiation in time: a central difference of C1 evaluated (analytically) at
``t +- time_step`` on the trajectory itself (error O(time_step^2)), not from the grid.

Shapes are time-major: matrices ``(n_t, nv, nv)``, vectors ``(n_t, nv)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import FloatArray, frozen, positive_float
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample

#: Default step [s] of the central difference that gives C1'(t).
DEFAULT_TIME_STEP = 1e-4


@dataclass(frozen=True)
class Linearization:
    """The matrices of eq. 9 sampled along qd (all arrays read-only).

    Attributes:
        t: (n_t,) times [s].
        D: (n_t, nv, nv) inertia D(qd) [kg m^2], symmetric.
        C: (n_t, nv, nv) Coriolis matrix C(qd, qd') [kg m^2/s].
        C1: (n_t, nv, nv) dC/dq' qd' + dG/dq' at qd [kg m^2/s] (plus the friction's
            damping, if the robot has friction).
        F: (n_t, nv, nv) d(RNEA)/dq at (qd, qd', qd'') [N m/rad].
        H: (n_t, nv) inverse dynamics of qd [N m] (friction included).
        C1_dot: (n_t, nv, nv) C1'(t), the time derivative of C1 along qd [kg m^2/s^2].
        time_step: the central-difference step used for C1_dot [s].
    """

    t: FloatArray
    D: FloatArray
    C: FloatArray
    C1: FloatArray
    F: FloatArray
    H: FloatArray
    C1_dot: FloatArray
    time_step: float

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.D.shape[1])

    @property
    def n_t(self) -> int:
        """Number of time samples."""
        return int(self.t.size)


def _pointwise(
    robot: RobotModel, q: FloatArray, dq: FloatArray, ddq: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """D, C, C1, F, H at each sample; inputs (n_t, nv)."""
    model = robot.model
    data = model.createData()
    n_t, nv = q.shape
    D = np.empty((n_t, nv, nv))
    C = np.empty((n_t, nv, nv))
    C1 = np.empty((n_t, nv, nv))
    F = np.empty((n_t, nv, nv))
    H = np.empty((n_t, nv))
    for k in range(n_t):
        config = robot.configuration(q[k])
        dtau_dq, dtau_dv, dtau_da = pin.computeRNEADerivatives(model, data, config, dq[k], ddq[k])
        # Pinocchio 2 filled only the upper triangle of M; symmetrise for both versions.
        m = np.array(dtau_da)
        D[k] = np.triu(m) + np.triu(m, 1).T
        F[k] = dtau_dq
        C[k] = pin.computeCoriolisMatrix(model, data, config, dq[k])
        C1[k] = np.asarray(dtau_dv) - C[k]
        H[k] = pin.rnea(model, data, config, dq[k], ddq[k])
    if robot.friction is not None:
        C1 += robot.friction.damping(dq)[:, None, :] * np.eye(nv)
        H -= robot.friction.torque(dq)
    return D, C, C1, F, H


def _c1_only(robot: RobotModel, trajectory: Trajectory, t: FloatArray) -> FloatArray:
    ref = sample(trajectory, t, nv=robot.nv)
    return _pointwise(robot, ref.q, ref.dq, ref.ddq)[2]


def linearize(
    robot: RobotModel,
    trajectory: Trajectory,
    t: ArrayLike,
    *,
    time_step: float = DEFAULT_TIME_STEP,
) -> Linearization:
    """Linearise the robot along ``trajectory`` on the times ``t`` (eq. 9).

    Args:
        robot: the arm.
        trajectory: the desired motion qd(t) (three times differentiable, the paper's
            assumption 1; C1' needs qd''').
        t: (n_t,) times [s] at which to evaluate.
        time_step: step [s] of the central difference in time that gives C1'.

    Returns:
        D, C, C1, F, H and C1' on ``t``.

    Raises:
        ShapeError: the trajectory does not have one coordinate per robot joint.
        NonFiniteError: the trajectory is not finite on ``t``.
        ConfigError: ``time_step`` is not a positive number.
    """
    h = positive_float(time_step, "time_step")
    ref = sample(trajectory, np.asarray(t, dtype=np.float64), nv=robot.nv)
    D, C, C1, F, H = _pointwise(robot, ref.q, ref.dq, ref.ddq)
    C1_dot = (_c1_only(robot, trajectory, ref.t + h) - _c1_only(robot, trajectory, ref.t - h)) / (
        2.0 * h
    )
    return Linearization(
        t=ref.t,
        D=frozen(D),
        C=frozen(C),
        C1=frozen(C1),
        F=frozen(F),
        H=frozen(H),
        C1_dot=frozen(C1_dot),
        time_step=h,
    )
