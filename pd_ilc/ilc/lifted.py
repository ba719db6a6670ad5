"""The lifted model of one trial: the derivative G of the simulated motion w.r.t. the feedforward.

Inside a trial the plant is ``q'' = ABA(q, q', sat(Kp e + Kd e' + u) - Ta)`` with the
feedforward ``u`` replayed by linear interpolation between grid samples (see
:mod:`pd_ilc.sim.trial`). Linearised along a reference motion (q, q', q'') (the desired
one, or the last trial's), the deviation ``dx = (dq, dq')`` obeys

    dx' = A(t) dx + B(t) du,   A = [[0, I], [a_q - M^-1 F Kp, a_v - M^-1 F Kd]],
                               B = [[0], [M^-1 F]],

with ``a_q = dABA/dq``, ``a_v = dABA/dq'`` from Pinocchio's analytic derivatives
(``computeRNEADerivatives`` at (q, q', q''): ``a_q = -M^-1 dRNEA/dq``, ``a_v = -M^-1
dRNEA/dq'``) and ``F`` = diag(1 where the torque is not saturated, 0 where it is).

**Discretisation**, exact in the linear interpolation of ``u``: over grid interval k the
augmented state ``z = (dx, du_k, du_{k+1} - du_k)`` obeys ``z' = A~(t) z`` with
``A~ = [[A, B, 0], [0, 0, I/h], [0, 0, 0]]``; A~ is taken linear in t between its grid
values A~_k, A~_k+1 and stepped with the fourth-order Magnus exponential
``expm(h/2 (A~_k + A~_k+1) + h^2/12 [A~_k+1, A~_k])`` (exact for any A~ that is constant,
fourth order otherwise; no step-size limit for stiff loops). Its first block row gives

    dx_{k+1} = Phi_k dx_k + Gam0_k du_k + Gam1_k du_{k+1},       dx_0 = 0

(the initial state does not depend on the feedforward). ``G`` maps the feedforward samples
``du`` (n_steps, nv) [N m] to the motion samples ``dy = dx`` (n_steps, 2 nv) = (dq, dq')
[rad, rad/s]; the tracking error (e, e') = (qd - q, qd' - q') changes by ``-G du``.

:meth:`LiftedModel.apply` (``G v``, forward sweep) and :meth:`LiftedModel.adjoint`
(``G^T w``, adjoint sweep) cost O(n_steps nv^2) each after the O(n_steps nv^3) set-up of
:func:`lift`; :meth:`LiftedModel.dense` forms G for short horizons only (tests).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, as_gain_matrix, check_shape, frozen
from ..errors import ConfigError, RobotModelError, ShapeError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample
from ..sim.kernel import kernel
from ..sim.native import kernel_module, native_available, unavailable_reason
from ..sim.result import TrialResult, check_grid

#: Largest G (rows x columns) that :meth:`LiftedModel.dense` forms.
MAX_DENSE = 4_000_000

#: Who builds a lifted model and runs its sweeps: ``"auto"`` is the C++ kernel when it was
#: built (:func:`pd_ilc.sim.native_available`), else NumPy.
BACKENDS = ("native", "python")


def _module() -> Any:
    module = kernel_module()[0]
    if module is None:
        raise ConfigError(
            f"backend='native' needs the C++ kernel, which cannot be used here "
            f"({unavailable_reason()}); use backend='python'",
            name="backend",
            value="native",
        )
    return module


#: Threads the C++ lift splits the grid intervals over (each interval is independent; the
#: NumPy path is batched instead).
LIFT_THREADS = min(2, os.cpu_count() or 1)


def native_norm_optimal(model: LiftedModel, lin: FloatArray, weights: FloatArray) -> FloatArray:
    """The norm-optimal Riccati recursion on the C++ kernel (a model with backend "native").

    Args:
        model: the lifted model.
        lin: (n_steps, 3 nv) the linear term of the LQ cost per sample.
        weights: (3 nv,) its diagonal weights (Q on (e, e'), then R).

    Returns:
        (n_steps, nv) the feedforward change [N m]; see
        :func:`pd_ilc.ilc.laws.norm_optimal.norm_optimal_step`.
    """
    result: FloatArray = _module().norm_optimal(model.phi, model.gam0, model.gam1, lin, weights)
    return result


def resolve_backend(backend: str) -> str:
    """``"native"`` or ``"python"`` for a requested ``"auto"``, ``"native"`` or ``"python"``.

    Raises:
        ConfigError: an unknown backend, or ``"native"`` without the C++ kernel.
    """
    if backend == "auto":
        return "native" if native_available() else "python"
    if backend not in BACKENDS:
        raise ConfigError(
            f"backend must be one of ['auto', 'native', 'python'], got {backend!r}",
            name="backend",
            value=backend,
        )
    if backend == "native":
        _module()
    return backend


@dataclass(frozen=True)
class LiftedModel:
    """The discretised linearisation of one trial (all arrays read-only).

    Attributes:
        t: (n_steps,) the trial's grid [s].
        phi: (n_steps - 1, 2 nv, 2 nv) state transition of each grid interval.
        gam0: (n_steps - 1, 2 nv, nv) response to the feedforward at the interval's start
            [rad/(N m), rad/(N m s)].
        gam1: (n_steps - 1, 2 nv, nv) response to the feedforward at its end.
        kp: (nv, nv) position gain of the trial [N m/rad].
        kd: (nv, nv) velocity gain [N m s/rad].
        backend: who runs the sweeps and the norm-optimal Riccati recursion on it:
            ``"native"`` (the C++ kernel, which also built the arrays) or ``"python"``
            (NumPy).
    """

    t: FloatArray
    phi: FloatArray
    gam0: FloatArray
    gam1: FloatArray
    kp: FloatArray
    kd: FloatArray
    backend: str = "python"

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ConfigError(
                f"backend must be one of {list(BACKENDS)}, got {self.backend!r}",
                name="backend",
                value=self.backend,
            )

    @property
    def n_steps(self) -> int:
        """Number of grid samples N."""
        return int(self.t.size)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.kp.shape[0])

    def _input(self, v: ArrayLike, name: str) -> FloatArray:
        arr = as_float_array(v, name)
        if arr.shape[:2] != (self.n_steps, self.nv) or arr.ndim not in (2, 3):
            raise ShapeError(
                f"{name} must have shape ({self.n_steps}, {self.nv}) (feedforward samples "
                f"[N m]), or ({self.n_steps}, {self.nv}, m) for m of them, got {arr.shape}",
                name=name,
                value=arr.shape,
            )
        return arr

    def apply(self, v: ArrayLike) -> FloatArray:
        """G v: the motion (dq, dq') caused by the feedforward change v (forward sweep).

        Args:
            v: (n_steps, nv) feedforward samples [N m], or (n_steps, nv, m) for m at once.

        Returns:
            (n_steps, 2 nv) [rad, rad/s] (or (n_steps, 2 nv, m)); row 0 is zero.
        """
        u = self._input(v, "v")
        single = u.ndim == 2
        if single:
            u = u[:, :, None]
        if self.backend == "native":
            out = _module().lifted_apply(self.phi, self.gam0, self.gam1, u)
            return out[:, :, 0] if single else out
        drive = np.matmul(self.gam0, u[:-1]) + np.matmul(self.gam1, u[1:])
        out = np.zeros((self.n_steps, 2 * self.nv, u.shape[2]))
        x = out[0]
        phi = self.phi
        for k in range(self.n_steps - 1):
            x = phi[k] @ x + drive[k]
            out[k + 1] = x
        return out[:, :, 0] if single else out

    def adjoint(self, w: ArrayLike) -> FloatArray:
        """G^T w: the feedforward-space gradient of <w, G v> (adjoint sweep).

        Args:
            w: (n_steps, 2 nv) weights on the motion samples (dq, dq') [1/rad, s/rad], or
                (n_steps, 2 nv, m).

        Returns:
            (n_steps, nv) [1/(N m)] (or (n_steps, nv, m)).
        """
        arr = as_float_array(w, "w")
        if arr.shape[:2] != (self.n_steps, 2 * self.nv) or arr.ndim not in (2, 3):
            raise ShapeError(
                f"w must have shape ({self.n_steps}, {2 * self.nv}) (weights on (q, q') "
                f"samples), or ({self.n_steps}, {2 * self.nv}, m), got {arr.shape}",
                name="w",
                value=arr.shape,
            )
        single = arr.ndim == 2
        if single:
            arr = arr[:, :, None]
        if self.backend == "native":
            out = _module().lifted_adjoint(self.phi, self.gam0, self.gam1, arr)
            return out[:, :, 0] if single else out
        n = self.n_steps
        p = np.empty((n, 2 * self.nv, arr.shape[2]))  # p[k] = dJ/dx_k, k >= 1
        lam = arr[n - 1].copy()
        p[n - 1] = lam
        phi_t = np.swapaxes(self.phi, 1, 2)
        for k in range(n - 2, 0, -1):
            lam = arr[k] + phi_t[k] @ lam
            p[k] = lam
        out = np.zeros((n, self.nv, arr.shape[2]))
        out[:-1] += np.matmul(np.swapaxes(self.gam0, 1, 2), p[1:])
        out[1:] += np.matmul(np.swapaxes(self.gam1, 1, 2), p[1:])
        return out[:, :, 0] if single else out

    def dense(self) -> FloatArray:
        """G as a dense (n_steps 2 nv, n_steps nv) matrix (short horizons only).

        Rows are (k, [q, q'] component) in C order, columns (k, joint).

        Raises:
            ConfigError: G would have more than :data:`MAX_DENSE` entries; use
                :meth:`apply` and :meth:`adjoint`.
        """
        rows, cols = 2 * self.nv * self.n_steps, self.nv * self.n_steps
        if rows * cols > MAX_DENSE:
            raise ConfigError(
                f"a dense G of {rows} x {cols} is too large (limit {MAX_DENSE} entries); use "
                "LiftedModel.apply / adjoint, or a shorter horizon",
                name="n_steps",
                value=self.n_steps,
            )
        eye = np.eye(cols).reshape(self.n_steps, self.nv, cols)
        return self.apply(eye).reshape(rows, cols)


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


def _continuous(
    robot: RobotModel,
    q: FloatArray,
    dq: FloatArray,
    ddq: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    free: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """A(t_k) (n, 2nv, 2nv) and B(t_k) (n, 2nv, nv) at the linearisation points."""
    model = robot.model
    data = model.createData()
    n, nv = q.shape
    mass = np.empty((n, nv, nv))
    rhs = np.empty((n, nv, 3 * nv))  # [dRNEA/dq | dRNEA/dq' | F]
    for k in range(n):
        config = robot.configuration(q[k])
        dtau_dq, dtau_dv, m = pin.computeRNEADerivatives(model, data, config, dq[k], ddq[k])
        mass[k] = np.triu(m) + np.triu(m, 1).T  # Pinocchio 2 filled the upper triangle only
        rhs[k, :, :nv] = dtau_dq
        rhs[k, :, nv : 2 * nv] = dtau_dv
    rhs[:, :, 2 * nv :] = free[:, :, None] * np.eye(nv)
    sol = np.linalg.solve(mass, rhs)  # M^-1 [dRNEA/dq | dRNEA/dq' | F], one batched solve
    minv_f = sol[:, :, 2 * nv :]
    a = np.zeros((n, 2 * nv, 2 * nv))
    a[:, :nv, nv:] = np.eye(nv)
    a[:, nv:, :nv] = -sol[:, :, :nv] - minv_f @ kp
    a[:, nv:, nv:] = -sol[:, :, nv : 2 * nv] - minv_f @ kd
    b = np.zeros((n, 2 * nv, nv))
    b[:, nv:] = minv_f
    return a, b


def lift(
    robot: RobotModel,
    t: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    ddq: ArrayLike,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    saturated: ArrayLike | None = None,
    backend: str = "auto",
) -> LiftedModel:
    """The lifted model of a trial linearised along the motion (q, q', q'').

    Args:
        robot: the arm (the model of the plant).
        t: (n_steps,) the trial's grid [s].
        q: (n_steps, nv) joint coordinates of the reference motion [rad].
        dq: (n_steps, nv) its velocities [rad/s].
        ddq: (n_steps, nv) its accelerations [rad/s^2].
        kp: the trial's position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: its velocity gain, same forms [N m s/rad].
        saturated: (n_steps, nv) booleans, True where the applied torque is at its limit
            (the torque then does not respond); default none.
        backend: ``"auto"`` (the C++ kernel when built), ``"native"`` or ``"python"``; the
            model keeps it for its sweeps. Both compute the same formulas (agreeing to
            about 1e-13 relative); the kernel is 10-30x faster.

    Returns:
        Phi, Gam0, Gam1 of every grid interval.

    Raises:
        ShapeError: an array does not match (n_steps, nv).
        ConfigError: a bad grid or gain.
    """
    grid = check_grid(t)
    nv = robot.nv
    n = grid.size
    arrays = []
    for value, name in ((q, "q"), (dq, "dq"), (ddq, "ddq")):
        arrays.append(check_shape(as_float_array(value, name), (n, nv), name))
    Kp = as_gain_matrix(kp, nv, "kp", semidefinite=True)
    Kd = as_gain_matrix(kd, nv, "kd", semidefinite=True)
    free = np.ones((n, nv))
    if saturated is not None:
        sat = check_shape(np.asarray(saturated, dtype=bool), (n, nv), "saturated")
        free = np.where(sat, 0.0, 1.0)
    if resolve_backend(backend) == "native":
        try:
            phi, gam0, gam1 = kernel(robot).lift(
                grid,
                *arrays,
                np.ascontiguousarray(Kp),
                np.ascontiguousarray(Kd),
                free,
                LIFT_THREADS,
            )
        except RuntimeError as exc:  # a mass matrix that is not positive definite
            raise RobotModelError(
                f"{robot.name}: {exc}; check the inertias of its URDF", source=robot.name
            ) from exc
        return LiftedModel(
            t=frozen(grid.copy()),
            phi=frozen(phi),
            gam0=frozen(gam0),
            gam1=frozen(gam1),
            kp=frozen(Kp),
            kd=frozen(Kd),
            backend="native",
        )
    a, b = _continuous(robot, arrays[0], arrays[1], arrays[2], Kp, Kd, free)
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
    return LiftedModel(
        t=frozen(grid.copy()),
        phi=frozen(np.ascontiguousarray(phi)),
        gam0=frozen(np.ascontiguousarray(e1 - e2)),
        gam1=frozen(np.ascontiguousarray(e2)),
        kp=frozen(Kp),
        kd=frozen(Kd),
    )


def lift_desired(
    robot: RobotModel,
    trajectory: Trajectory,
    t: ArrayLike,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    backend: str = "auto",
) -> LiftedModel:
    """The lifted model linearised along the desired motion (qd, qd', qd'').

    Args:
        robot: the arm.
        trajectory: qd(t).
        t: (n_steps,) the trial's grid [s].
        kp: position gain [N m/rad].
        kd: velocity gain [N m s/rad].
        backend: as :func:`lift`.

    Returns:
        :func:`lift` along qd.
    """
    grid = check_grid(t)
    ref = sample(trajectory, grid, nv=robot.nv)
    return lift(robot, grid, ref.q, ref.dq, ref.ddq, kp=kp, kd=kd, backend=backend)


def lift_trial(
    robot: RobotModel,
    result: TrialResult,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    torque_limit: ArrayLike | None = None,
    backend: str = "auto",
) -> LiftedModel:
    """The lifted model linearised along a recorded trial's motion.

    The acceleration is the second-order finite difference of the recorded velocity
    (``numpy.gradient``, error O(dt^2)), so neither the disturbance nor the plant's exact
    torque is needed.

    Args:
        robot: the arm (the model of the plant).
        result: the recorded trial (its q, q' and, with a limit, its torque).
        kp: position gain of the trial to be modelled [N m/rad].
        kd: its velocity gain [N m s/rad].
        torque_limit: (nv,) saturation [N m]: joints whose recorded torque is at the limit
            are modelled as saturated; default none.
        backend: as :func:`lift`.

    Returns:
        :func:`lift` along the trial.
    """
    ddq = np.gradient(np.asarray(result.dq), np.asarray(result.t), axis=0, edge_order=2)
    saturated = None
    if torque_limit is not None:
        limit = np.broadcast_to(as_float_array(torque_limit, "torque_limit"), (robot.nv,))
        saturated = np.abs(np.asarray(result.torque)) >= limit * (1.0 - 1e-12)
    return lift(
        robot,
        result.t,
        result.q,
        result.dq,
        ddq,
        kp=kp,
        kd=kd,
        saturated=saturated,
        backend=backend,
    )
