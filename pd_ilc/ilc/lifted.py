"""The lifted model of one trial: the derivative G of the simulated motion w.r.t. the feedforward.

Inside a trial the plant is ``q'' = ABA(q, q', sat(Kp e + Kd e' + u) - Ta)`` with the
feedforward ``u`` replayed by linear interpolation between grid samples (see
:mod:`pd_ilc.sim.trial`). Linearised along a reference motion (q, q', q'') (the desired
one, or the last trial's), the deviation ``dx = (dq, dq')`` obeys

    dx' = A(t) dx + B(t) du,   A = [[0, I], [a_q - M^-1 F Kp, a_v - M^-1 F Kd]],
                               B = [[0], [M^-1 F]],

with ``a_q = dABA/dq``, ``a_v = dABA/dq'`` from Pinocchio's analytic derivatives
(``computeRNEADerivatives`` at (q, q', q''): ``a_q = -M^-1 dRNEA/dq``, ``a_v = -M^-1
dRNEA/dq'``) and ``F`` = diag(1 where the torque is not saturated, 0 where it is). With
joint friction (:attr:`~pd_ilc.model.robot.RobotModel.friction`) the inverse dynamics is
``RNEA - tau_f(q')``, so ``a_v`` gains ``-M^-1 diag(damping(q'))`` (both backends).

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

**Backends.** The C++ kernel (``pd_ilc/_native/lifted.cpp``, the default when it is built)
lifts the grid intervals on :data:`LIFT_THREADS` threads and runs the sweeps and the
norm-optimal Riccati recursion (:func:`lift_and_solve` runs that recursion right behind
the lift); NumPy (``backend="python"``, :mod:`pd_ilc.ilc._lifted_numpy`) is the reference
the kernel is tested against (1e-12), about 10x slower.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import (
    FloatArray,
    as_float_array,
    as_gain_matrix,
    check_finite,
    check_one_of,
    check_shape,
    frozen,
)
from ..errors import ConfigError, RobotModelError, ShapeError
from ..model.controller import JointController
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample
from ..sim.kernel import kernel
from ..sim.native import kernel_module, native_available, unavailable_reason
from ..sim.result import TrialResult, check_grid
from ..sim.sampled import grid_step
from ._lifted_numpy import lift_numpy
from ._lifted_sampled import lift_sampled_numpy, tick_free, trial_accelerations

#: Largest G (rows x columns) that :meth:`LiftedModel.dense` forms.
MAX_DENSE = 4_000_000

#: Who builds a lifted model and runs its sweeps: ``"auto"`` is the C++ kernel when it was
#: built (:func:`pd_ilc.sim.native_available`), else NumPy.
BACKENDS = ("native", "python")

#: Threads the C++ lift splits the grid intervals over (each interval is independent; the
#: NumPy path is batched instead).
LIFT_THREADS = min(2, os.cpu_count() or 1)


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


def native_norm_optimal(model: LiftedModel, lin: FloatArray, weights: FloatArray) -> FloatArray:
    """The norm-optimal Riccati recursion on the C++ kernel (a model with backend "native").

    Args:
        model: the lifted model.
        lin: (n_steps, nz + nv) the linear term of the LQ cost per sample (nz the model's
            :attr:`~LiftedModel.n_state`; zero on the states past the motion).
        weights: (nz + nv,) its diagonal weights (Q on (e, e'), zeros, then R).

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
    check_one_of(backend, ("auto", *BACKENDS), "backend")
    if backend == "native":
        _module()
    return backend


@dataclass(frozen=True)
class LiftedModel:
    """The discretised linearisation of one trial (all arrays read-only).

    The state of the model has nz components, the motion (dq, dq') always first: nz = 2 nv
    for the continuous PD, ``(3 + delay) nv`` for a sampled controller (the held torque
    and the delay line follow, :mod:`pd_ilc.ilc._lifted_sampled`). :meth:`apply` and
    :meth:`adjoint` speak of the motion only.

    Attributes:
        t: (n_steps,) the trial's grid [s].
        phi: (n_steps - 1, nz, nz) state transition of each grid interval.
        gam0: (n_steps - 1, nz, nv) response to the feedforward at the interval's start
            [rad/(N m), rad/(N m s)].
        gam1: (n_steps - 1, nz, nv) response to the feedforward at its end (zero for a
            sampled controller, whose tick holds its torque).
        kp: (nv, nv) position gain of the trial [N m/rad].
        kd: (nv, nv) velocity gain [N m s/rad].
        backend: who runs the sweeps and the norm-optimal Riccati recursion on it:
            ``"native"`` (the C++ kernel, which also built the arrays) or ``"python"``
            (NumPy). A native model used where the kernel is not available (e.g. unpickled
            on another machine) runs them on NumPy (:attr:`runs_native`), equal to 1e-12.
        controller: the sampled joint controller the model is of, or None (the continuous
            PD).
    """

    t: FloatArray
    phi: FloatArray
    gam0: FloatArray
    gam1: FloatArray
    kp: FloatArray
    kd: FloatArray
    backend: str = "python"
    controller: JointController | None = None

    def __post_init__(self) -> None:
        check_one_of(self.backend, BACKENDS, "backend")

    @property
    def runs_native(self) -> bool:
        """Whether the sweeps and the Riccati recursion run on the C++ kernel here."""
        return self.backend == "native" and native_available()

    @property
    def n_state(self) -> int:
        """nz, the size of the model's state (>= 2 nv; the motion first)."""
        return int(self.phi.shape[1])

    @property
    def reaching(self) -> FloatArray:
        """(n_steps,) booleans: the feedforward samples that move the arm within the grid.

        All of them for the continuous PD; under a sampled controller the tick samples
        whose reading acts before the last grid point (the others are never read, or
        their torque acts after the trial).
        """
        n = self.n_steps
        if self.controller is None:
            return frozen(np.ones(n, dtype=bool))
        m = self.controller.check_grid(grid_step(self.t))
        mask = np.zeros(n, dtype=bool)
        ticks = np.arange(0, n, m)
        mask[ticks[ticks + self.controller.delay * m <= n - 2]] = True
        return frozen(mask)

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
        if self.runs_native:
            out = _module().lifted_apply(self.phi, self.gam0, self.gam1, u)
            if self.n_state > 2 * self.nv:  # the sweep returns the whole state
                out = np.ascontiguousarray(out[:, : 2 * self.nv])
            return out[:, :, 0] if single else out
        drive = np.matmul(self.gam0, u[:-1]) + np.matmul(self.gam1, u[1:])
        s = 2 * self.nv
        out = np.zeros((self.n_steps, s, u.shape[2]))
        x = np.zeros((self.n_state, u.shape[2]))
        phi = self.phi
        for k in range(self.n_steps - 1):
            x = phi[k] @ x + drive[k]
            out[k + 1] = x[:s]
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
        if self.runs_native:
            if self.n_state > 2 * self.nv:  # the sweep takes weights on the whole state
                full = np.zeros((self.n_steps, self.n_state, arr.shape[2]))
                full[:, : 2 * self.nv] = arr
                arr = full
            out = _module().lifted_adjoint(self.phi, self.gam0, self.gam1, arr)
            return out[:, :, 0] if single else out
        n, s = self.n_steps, 2 * self.nv
        p = np.zeros((n, self.n_state, arr.shape[2]))  # p[k] = dJ/dx_k, k >= 1
        lam = p[n - 1]
        lam[:s] = arr[n - 1]
        phi_t = np.swapaxes(self.phi, 1, 2)
        for k in range(n - 2, 0, -1):
            lam = phi_t[k] @ lam
            lam[:s] += arr[k]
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
    controller: JointController | None = None,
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
            about 1e-13 relative); the kernel is about 10x faster.
        controller: the arm's joint controller; with ``hold = "zoh"`` the model of the
            sampled loop (:mod:`pd_ilc.ilc._lifted_sampled`), whose ``ddq`` may
            also be (n_steps - 1, 2, nv): the acceleration at the start and at the end of
            each grid interval (it jumps at the ticks with the held torque), and whose
            ``saturated`` row (i + delay) m marks tick i's reading. None, or
            ``hold = "continuous"``: the continuous PD.

    Returns:
        Phi, Gam0, Gam1 of every grid interval.

    Raises:
        ShapeError: an array does not match (n_steps, nv).
        NonFiniteError: the motion holds a NaN or an infinity.
        ConfigError: a bad grid, gain or backend.
        RobotModelError: the dynamics along the motion are not finite, or a mass matrix
            is not positive definite (C++ kernel).
    """
    if controller is not None and controller.sampled:
        return _lift_sampled(robot, t, q, dq, ddq, kp, kd, saturated, controller, backend)
    inputs = LiftInputs.checked(robot, t, q, dq, ddq, kp=kp, kd=kd, saturated=saturated)
    return inputs.lift(robot, backend)


def _lift_sampled(
    robot: RobotModel,
    t: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    ddq: ArrayLike,
    kp: ArrayLike,
    kd: ArrayLike,
    saturated: ArrayLike | None,
    controller: JointController,
    backend: str,
) -> LiftedModel:
    """:func:`lift` under a sampled controller (the C++ kernel's lift_sampled, or NumPy)."""
    grid = check_grid(t)
    n, nv = grid.size, robot.nv
    period = controller.check_grid(grid_step(grid))
    acc = check_finite(as_float_array(ddq, "ddq"), "ddq")
    if acc.shape == (n - 1, 2, nv):
        acc0, acc1 = acc[:, 0], acc[:, 1]
    else:
        check_shape(acc, (n, nv), "ddq")
        acc0, acc1 = acc[:-1], acc[1:]
    inputs = LiftInputs.checked(
        robot, grid, q, dq, np.zeros((n, nv)), kp=kp, kd=kd, saturated=saturated
    )
    arrays = (
        inputs.t,
        inputs.q,
        inputs.dq,
        np.ascontiguousarray(acc0),
        np.ascontiguousarray(acc1),
        inputs.kp,
        inputs.kd,
    )
    if resolve_backend(backend) == "native":
        free = np.ascontiguousarray(tick_free(inputs.free, period, controller.delay))
        try:
            phi, gam0, gam1 = kernel(robot).lift_sampled(
                *arrays, free, period, controller.delay, LIFT_THREADS
            )
        except RuntimeError as exc:  # dynamics not finite, or a mass matrix not positive
            raise RobotModelError(
                f"{robot.name}: {exc}; check the inertias of its URDF", source=robot.name
            ) from exc
        used = "native"
    else:
        phi, gam0, gam1 = lift_sampled_numpy(robot, *arrays, inputs.free, period, controller.delay)
        used = "python"
    return replace(inputs.model(phi, gam0, gam1, used), controller=controller)


@dataclass(frozen=True)
class LiftInputs:
    """The checked inputs of :func:`lift` (shapes as there; ``free`` is 1 - saturated)."""

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    kp: FloatArray
    kd: FloatArray
    free: FloatArray

    @classmethod
    def checked(
        cls,
        robot: RobotModel,
        t: ArrayLike,
        q: ArrayLike,
        dq: ArrayLike,
        ddq: ArrayLike,
        *,
        kp: ArrayLike,
        kd: ArrayLike,
        saturated: ArrayLike | None = None,
    ) -> LiftInputs:
        """Check the arguments of :func:`lift` (which it documents and raises for)."""
        grid = check_grid(t)
        nv, n = robot.nv, grid.size
        arrays = [
            np.ascontiguousarray(
                check_finite(check_shape(as_float_array(value, name), (n, nv), name), name)
            )
            for value, name in ((q, "q"), (dq, "dq"), (ddq, "ddq"))
        ]
        free = np.ones((n, nv))
        if saturated is not None:
            sat = check_shape(np.asarray(saturated, dtype=bool), (n, nv), "saturated")
            free = np.where(sat, 0.0, 1.0)
        return cls(
            grid,
            arrays[0],
            arrays[1],
            arrays[2],
            np.ascontiguousarray(as_gain_matrix(kp, nv, "kp", semidefinite=True)),
            np.ascontiguousarray(as_gain_matrix(kd, nv, "kd", semidefinite=True)),
            free,
        )

    @classmethod
    def of_trial(
        cls,
        robot: RobotModel,
        result: TrialResult,
        *,
        kp: ArrayLike,
        kd: ArrayLike,
        torque_limit: ArrayLike | None = None,
    ) -> LiftInputs:
        """The inputs of :func:`lift_trial` (see there)."""
        ddq = np.gradient(np.asarray(result.dq), np.asarray(result.t), axis=0, edge_order=2)
        saturated = None
        if torque_limit is not None:
            limit = np.broadcast_to(as_float_array(torque_limit, "torque_limit"), (robot.nv,))
            saturated = np.abs(np.asarray(result.torque)) >= limit * (1.0 - 1e-12)
        return cls.checked(
            robot, result.t, result.q, result.dq, ddq, kp=kp, kd=kd, saturated=saturated
        )

    def arrays(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(t, q, dq, ddq, kp, kd, free), the order both backends take."""
        return (self.t, self.q, self.dq, self.ddq, self.kp, self.kd, self.free)

    def lift(self, robot: RobotModel, backend: str) -> LiftedModel:
        """The lifted model of these inputs, built by ``backend`` (as :func:`lift`)."""
        if resolve_backend(backend) == "native":
            phi, gam0, gam1 = _native(robot, "lift", self.arrays())
            return self.model(phi, gam0, gam1, "native")
        return self.model(*lift_numpy(robot, *self.arrays()), "python")

    def model(
        self, phi: FloatArray, gam0: FloatArray, gam1: FloatArray, backend: str
    ) -> LiftedModel:
        """The lifted model of these inputs from its interval maps."""
        return LiftedModel(
            t=frozen(self.t.copy()),
            phi=frozen(phi),
            gam0=frozen(gam0),
            gam1=frozen(gam1),
            kp=frozen(self.kp.copy()),
            kd=frozen(self.kd.copy()),
            backend=backend,
        )


def _native(robot: RobotModel, call: str, arrays: tuple[Any, ...]) -> Any:
    """``Kernel.<call>(*arrays, LIFT_THREADS)`` of the robot's C++ kernel."""
    try:
        return getattr(kernel(robot), call)(*arrays, LIFT_THREADS)
    except RuntimeError as exc:  # dynamics not finite, or a mass matrix not positive definite
        raise RobotModelError(
            f"{robot.name}: {exc}; check the inertias of its URDF", source=robot.name
        ) from exc


def lift_and_solve(
    robot: RobotModel, inputs: LiftInputs, lin: FloatArray, weights: FloatArray
) -> tuple[LiftedModel, FloatArray]:
    """:func:`lift` and the norm-optimal Riccati recursion on it, in one C++ call.

    The recursion runs backwards in time behind the lift's threads, which take the grid
    intervals from the end (the results are bit for bit those of the two calls one after
    the other); with :data:`LIFT_THREADS` = 2 on two cores the pair costs about 0.8 of the
    two calls.

    Args:
        robot: the arm.
        inputs: the lift's checked inputs.
        lin: (n_steps, 3 nv) the linear term of the LQ cost per sample.
        weights: (3 nv,) its diagonal weights (Q on (e, e'), then R).

    Returns:
        The lifted model (backend "native") and the (n_steps, nv) feedforward change [N m]
        (:func:`pd_ilc.ilc.laws.norm_optimal.norm_optimal_step`).
    """
    phi, gam0, gam1, du = _native(
        robot, "lift_norm_optimal", (*inputs.arrays(), np.ascontiguousarray(lin), weights)
    )
    return inputs.model(phi, gam0, gam1, "native"), du


def lift_desired(
    robot: RobotModel,
    trajectory: Trajectory,
    t: ArrayLike,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    backend: str = "auto",
    controller: JointController | None = None,
) -> LiftedModel:
    """The lifted model linearised along the desired motion (qd, qd', qd'').

    Args:
        robot: the arm.
        trajectory: qd(t).
        t: (n_steps,) the trial's grid [s].
        kp: position gain [N m/rad].
        kd: velocity gain [N m s/rad].
        backend: as :func:`lift`.
        controller: the arm's joint controller, as :func:`lift` (along qd the held loop
            is linearised at qd'' at both ends of every interval).

    Returns:
        :func:`lift` along qd.
    """
    grid = check_grid(t)
    ref = sample(trajectory, grid, nv=robot.nv)
    return lift(
        robot, grid, ref.q, ref.dq, ref.ddq, kp=kp, kd=kd, backend=backend, controller=controller
    )


def lift_trial(
    robot: RobotModel,
    result: TrialResult,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    torque_limit: ArrayLike | None = None,
    backend: str = "auto",
    controller: JointController | None = None,
) -> LiftedModel:
    """The lifted model linearised along a recorded trial's motion.

    The acceleration is the second-order finite difference of the recorded velocity
    (``numpy.gradient``, error O(dt^2)), so neither the disturbance nor the plant's exact
    torque is needed. Under a sampled controller, whose held torque makes the acceleration
    jump at the ticks, it is the model's ``ABA`` under the recorded torque at both ends of
    each interval, shifted by the interval's mean unexplained acceleration (what the
    recorded velocity says the model misses: a disturbance, a model error).

    Args:
        robot: the arm (the model of the plant).
        result: the recorded trial (its q, q' and, with a limit, its torque).
        kp: position gain of the trial to be modelled [N m/rad].
        kd: its velocity gain [N m s/rad].
        torque_limit: (nv,) saturation [N m]: joints whose recorded torque is at the limit
            are modelled as saturated; default none.
        backend: as :func:`lift`.
        controller: the arm's joint controller, as :func:`lift`.

    Returns:
        :func:`lift` along the trial.
    """
    inputs = LiftInputs.of_trial(robot, result, kp=kp, kd=kd, torque_limit=torque_limit)
    if controller is None or not controller.sampled:
        return inputs.lift(robot, backend)
    acc0, acc1 = trial_accelerations(
        robot, inputs.t, inputs.q, inputs.dq, np.asarray(result.torque, dtype=np.float64)
    )
    saturated = None if torque_limit is None else inputs.free == 0.0
    return lift(
        robot,
        inputs.t,
        inputs.q,
        inputs.dq,
        np.stack([acc0, acc1], axis=1),
        kp=inputs.kp,
        kd=inputs.kd,
        saturated=saturated,
        backend=backend,
        controller=controller,
    )
