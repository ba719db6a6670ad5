"""Norm-optimal ILC (Amann, Owens & Rogers 1996) on the lifted model of the trial.

Trial j+1 keeps the PD feedback (fixed gains Kp, Kd) and replays the feedforward

    u_{j+1} = argmin_u ||e_{j+1}||_Q^2 + ||u - u_j||_R^2,   e_{j+1} = e_j - G (u - u_j),

with G the lifted model of trial j+1's closed loop (:mod:`pd_ilc.ilc.lifted`), linearised
along qd once (``linearize="desired"``) or along trial j's motion (``"trial"``, a
Newton-like update), e = (e, e') per sample and the weights diagonal per joint:
``||e||_Q^2 = sum_k sum_i (q_position_i e_ki^2 + q_velocity_i e'_ki^2)``,
``||du||_R^2 = sum_k sum_i r_i du_ki^2``. The minimiser ``(G^T Q G + R)^-1 G^T Q e_j`` is
computed without forming G, by the time-varying Riccati recursion of the equivalent
LQ problem (:func:`norm_optimal_step`: a backward pass, then a forward pass, O(N nv^3)).
With a torque limit the update keeps the limits (``constraints="hard"``, the default
there): the unconstrained update where it keeps them (bit for bit), else the constrained
optimum of the same problem on the lifted model, with the applied torque (as the model
predicts it), the command and, with ``max_torque_rate``, their rates within the bounds
(:mod:`pd_ilc.ilc.constrained`). ``constraints="clip"`` clips the unconstrained update
per sample and joint instead (not the constrained optimum; it can break a rate bound).
``position_limits`` and ``velocity_limits`` (the URDF's, or given per joint) bound the
predicted motion of the next trial the same way (hard constraints, with or without a
torque limit).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._arguments import check_argument
from ..._validation import FloatArray, check_one_of
from ...errors import ConfigError, ShapeError
from ...model.controller import JointController
from ...model.limits import (
    check_joint_bounds,
    check_motion_in_bounds,
    urdf_position_limits,
    urdf_velocity_limit,
)
from ...model.robot import RobotModel
from ...model.trajectory import sample
from ...sim import TrialResult
from ..constrained import Limits, UpdateStatus, solve_constrained, violations
from ..lifted import (
    LiftedModel,
    LiftInputs,
    lift_and_solve,
    lift_trial,
    native_norm_optimal,
    resolve_backend,
)
from .base import listed
from .model_based import ModelBasedLaw, check_weight, diagonal_weight

#: How the norm-optimal law keeps a torque limit: the constrained optimum, or a clip.
CONSTRAINTS = ("hard", "clip")


def _checked_error(error: ArrayLike, n: int, nv: int) -> FloatArray:
    """The error (e, e') as an (n, 2 nv) float array, or a ShapeError."""
    e = np.asarray(error, dtype=np.float64)
    if e.shape != (n, 2 * nv):
        raise ShapeError(
            f"error must have shape ({n}, {2 * nv}) ((e, e') per sample), got {e.shape}",
            name="error",
            value=e.shape,
        )
    return e


def _lq_terms(
    error: FloatArray, q_diag: ArrayLike, r_diag: ArrayLike, rhs: ArrayLike | None
) -> tuple[FloatArray, FloatArray]:
    """(lin (n, 3 nv), weights (3 nv,)) of the LQ problem of :func:`norm_optimal_step`."""
    n, s = error.shape
    nv = s // 2
    qd = np.asarray(q_diag, dtype=np.float64)
    lin = np.zeros((n, s + nv))
    lin[:, :s] = -qd * error
    if rhs is not None:
        lin[:, s:] = -np.asarray(rhs, dtype=np.float64).reshape(n, nv)
    return lin, np.concatenate([qd, np.asarray(r_diag, dtype=np.float64)])


def _padded(
    lin: FloatArray, weights: FloatArray, s: int, nv: int
) -> tuple[FloatArray, FloatArray]:
    """The LQ terms on the motion and du spread over a state of s >= 2 nv (zeros between)."""
    full_lin = np.zeros((lin.shape[0], s + nv, *lin.shape[2:]))
    full_lin[:, : 2 * nv] = lin[:, : 2 * nv]
    full_lin[:, s:] = lin[:, 2 * nv :]
    full_w = np.zeros(s + nv)
    full_w[: 2 * nv] = weights[: 2 * nv]
    full_w[s:] = weights[2 * nv :]
    return full_lin, full_w


def norm_optimal_step(
    model: LiftedModel,
    error: ArrayLike,
    q_diag: ArrayLike,
    r_diag: ArrayLike,
    rhs: ArrayLike | None = None,
) -> FloatArray:
    """The norm-optimal change of feedforward ``(G^T Q G + R)^-1 G^T Q e`` by Riccati.

    The problem ``min_du sum_k (x_k - e_k)^T Q (x_k - e_k) + du_k^T R du_k`` with
    ``x_{k+1} = Phi_k x_k + Gam0_k du_k + Gam1_k du_{k+1}``, ``x_0 = 0`` is an LQ problem in
    the state ``z_k = (x_k, du_k)`` with input ``du_{k+1}``: its value function
    ``z^T P_k z + 2 s_k^T z`` follows backwards, then the optimal inputs forwards. The
    model's state x may be larger than the motion (a sampled controller's held torque and
    delay line, :attr:`~pd_ilc.ilc.lifted.LiftedModel.n_state`); Q weighs the motion only.

    Args:
        model: the lifted model G of the next trial.
        error: (n_steps, 2 nv) the error (e, e') to remove [rad, rad/s], or (n_steps,
            2 nv, c) for c of them (one backward pass on NumPy).
        q_diag: (2 nv,) weights of (e, e') per sample [1/rad^2, s^2/rad^2], >= 0.
        r_diag: (nv,) weights of the feedforward change [1/(N m)^2], > 0.
        rhs: (n_steps, nv) added to ``G^T Q e`` (then the result solves
            ``(G^T Q G + R) du = G^T Q e + rhs``), or (n_steps, nv, c); default none.

    Returns:
        (n_steps, nv) the feedforward change du [N m] (or (n_steps, nv, c)).
    """
    n, nv = model.n_steps, model.nv
    arr = np.asarray(error, dtype=np.float64)
    if arr.ndim == 3 and arr.shape[:2] == (n, 2 * nv):  # several errors at once
        extra = None if rhs is None else np.asarray(rhs, dtype=np.float64)
        if model.runs_native:
            columns = [
                norm_optimal_step(model, arr[:, :, c], q_diag, r_diag, _column(extra, c))
                for c in range(arr.shape[2])
            ]
            return np.stack(columns, axis=2)
        terms = [
            _lq_terms(arr[:, :, c], q_diag, r_diag, _column(extra, c)) for c in range(arr.shape[2])
        ]
        lin = np.stack([term[0] for term in terms], axis=2)
        return _riccati(model, lin, terms[0][1]) if terms else np.zeros((n, nv, 0))
    e = _checked_error(error, n, nv)
    lin, weights = _lq_terms(e, q_diag, r_diag, rhs)
    if model.runs_native:
        if model.n_state > 2 * nv:
            lin, weights = _padded(lin, weights, model.n_state, nv)
        return native_norm_optimal(model, np.ascontiguousarray(lin), weights)
    return _riccati(model, lin[:, :, None], weights)[:, :, 0]


def _column(arr: FloatArray | None, c: int) -> FloatArray | None:
    return None if arr is None else arr[:, :, c]


def _riccati(model: LiftedModel, lin: FloatArray, weights: FloatArray) -> FloatArray:
    """The NumPy recursion of :func:`norm_optimal_step` for c problems at once.

    Args:
        model: the lifted model.
        lin: (n_steps, 3 nv, c) the linear terms (one LQ problem per column).
        weights: (3 nv,) the diagonal weights.

    Returns:
        (n_steps, nv, c) [N m].
    """
    n, nv = model.n_steps, model.nv
    s = model.n_state
    m = s + nv
    if s > 2 * nv:  # the states past the motion (a held torque, a delay line) cost nothing
        lin, weights = _padded(lin, weights, s, nv)
    cols = lin.shape[2]
    w = np.diag(weights)
    gains = np.empty((n - 1, nv, m))
    offsets = np.empty((n - 1, nv, cols))
    f = np.zeros((m, m))
    h = np.zeros((m, nv))
    h[s:] = np.eye(nv)
    p = w.copy()
    sv = lin[n - 1].copy()
    for k in range(n - 2, -1, -1):
        f[:s, :s] = model.phi[k]
        f[:s, s:] = model.gam0[k]
        h[:s] = model.gam1[k]
        ph = p @ h
        hph = h.T @ ph
        sol = np.linalg.solve(hph, np.concatenate([ph.T @ f, h.T @ sv], axis=1))
        gains[k], offsets[k] = sol[:, :m], sol[:, m:]
        fph = f.T @ ph
        p = w + f.T @ p @ f - fph @ gains[k]
        p = 0.5 * (p + p.T)
        sv = lin[k] + f.T @ sv - fph @ offsets[k]
    du = np.empty((n, nv, cols))
    du[0] = -np.linalg.solve(p[s:, s:], sv[s:])
    z = np.zeros((m, cols))
    z[s:] = du[0]
    for k in range(n - 1):
        du[k + 1] = -(gains[k] @ z) - offsets[k]
        x = model.phi[k] @ z[:s] + model.gam0[k] @ z[s:] + model.gam1[k] @ du[k + 1]
        z = np.concatenate([x, du[k + 1]])
    return du


def norm_optimal_update(
    robot: RobotModel,
    along: TrialResult,
    error: ArrayLike,
    q_diag: ArrayLike,
    r_diag: ArrayLike,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    torque_limit: ArrayLike | None = None,
    backend: str = "auto",
    controller: JointController | None = None,
) -> tuple[LiftedModel, FloatArray]:
    """:func:`~pd_ilc.ilc.lifted.lift_trial` along ``along``, then :func:`norm_optimal_step`.

    On the C++ kernel both run in one call, the Riccati recursion behind the lift's threads
    (:func:`~pd_ilc.ilc.lifted.lift_and_solve`: the same numbers, about 0.8 of the time
    on two cores); on NumPy one after the other.

    Args:
        robot: the model of the plant.
        along: the trial whose motion the model is linearised along.
        error: (n_steps, 2 nv) the error (e, e') to remove [rad, rad/s].
        q_diag: (2 nv,) weights of (e, e') [1/rad^2, s^2/rad^2].
        r_diag: (nv,) weights of the feedforward change [1/(N m)^2].
        kp: position gain of the trial to be modelled [N m/rad].
        kd: its velocity gain [N m s/rad].
        torque_limit: (nv,) [N m], as :func:`~pd_ilc.ilc.lifted.lift_trial`.
        backend: ``"auto"``, ``"native"`` or ``"python"``.
        controller: the arm's joint controller (a sampled one: its lifted model,
            :func:`~pd_ilc.ilc.lifted.lift_trial`, then the recursion, one after the
            other).

    Returns:
        The lifted model and the (n_steps, nv) feedforward change du [N m].

    Raises:
        ShapeError: the error or the recorded motion has the wrong shape.
        ConfigError: a bad gain or backend.
    """
    if controller is not None and controller.sampled:
        model = lift_trial(
            robot,
            along,
            kp=kp,
            kd=kd,
            torque_limit=torque_limit,
            backend=backend,
            controller=controller,
        )
        return model, norm_optimal_step(model, error, q_diag, r_diag)
    inputs = LiftInputs.of_trial(robot, along, kp=kp, kd=kd, torque_limit=torque_limit)
    if resolve_backend(backend) == "python":
        model = inputs.lift(robot, "python")
        return model, norm_optimal_step(model, error, q_diag, r_diag)
    e = _checked_error(error, inputs.t.size, robot.nv)
    return lift_and_solve(robot, inputs, *_lq_terms(e, q_diag, r_diag, None))


@dataclass(frozen=True, eq=False)
class NormOptimalLaw(ModelBasedLaw):
    """Norm-optimal ILC; named ``"norm-optimal"`` in the registry.

    ``u_{j+1} = u_j + (G^T Q G + R)^-1 G^T Q e_j``, by the Riccati recursion; with a
    torque limit, the same problem's optimum within the limits.

    Takes the arguments of :class:`~pd_ilc.ilc.laws.model_based.ModelBasedLaw`, and:

    Args:
        r: weight of the feedforward change per joint, scalar or (nv,) [1/(N m)^2], > 0;
            smaller learns faster (R -> 0 inverts G), larger is more cautious.
        constraints: how a ``torque_limit`` is kept: ``"hard"`` (the default where a
            limit is set: the applied torque the lifted model predicts, the command and,
            with ``max_torque_rate``, their rates within the bounds, by a sparse QP solved
            only when the unconstrained update would cross one) or ``"clip"`` (the
            unconstrained update clipped per sample).
        max_torque_rate: bound on the rate of the applied torque and of the command,
            scalar or (nv,) [N m/s], with ``constraints="hard"``; default none.
        position_limits: bounds on the predicted joint positions of the next trial (the
            last trial's measured q plus the model's change): ``"urdf"`` (the robot's) or
            a pair (lower, upper), each scalar or (nv,) [rad or m]; default none. Kept as
            hard constraints (the QP runs only when the unconstrained update crosses one).
        velocity_limits: bound on the predicted joint speeds ``|q'|``: ``"urdf"`` or
            scalar or (nv,) [rad/s or m/s]; default none.
    """

    kind: ClassVar[str] = "norm-optimal"

    r: ArrayLike = 1e-12
    constraints: str | None = None
    max_torque_rate: ArrayLike | None = None
    position_limits: str | tuple[ArrayLike, ArrayLike] | None = None
    velocity_limits: str | ArrayLike | None = None
    name: str = kind
    _state: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_weight(self.r, "r", positive=True)
        if self.constraints is not None:
            check_one_of(self.constraints, CONSTRAINTS, "constraints")
        motion = self.position_limits is not None or self.velocity_limits is not None
        if self.constraints == "hard" and self.torque_limit is None and not motion:
            raise ConfigError(
                'constraints = "hard" keeps a torque limit, but the law has none; give '
                'torque_limit (in an experiment, [run] torque_limit) or drop "constraints"',
                name="constraints",
                value=self.constraints,
            )
        if motion and self.constraints == "clip":
            raise ConfigError(
                "position_limits and velocity_limits are kept as hard constraints, not by a "
                'clip; give constraints = "hard" (or drop it), or drop the motion limits',
                name="constraints",
                value=self.constraints,
            )
        if motion:  # checked here, against the robot's joints
            check_argument(self.robot, "robot")
            self.motion_limits()
        if self.max_torque_rate is not None:
            if self.mode != "hard" or self.torque_limit is None:
                raise ConfigError(
                    'max_torque_rate is kept only with constraints = "hard" (and a torque '
                    "limit); give a torque_limit, or drop max_torque_rate",
                    name="max_torque_rate",
                    value=self.max_torque_rate,
                )
            check_weight(self.max_torque_rate, "max_torque_rate", positive=True)

    @property
    def mode(self) -> str | None:
        """``"hard"``, ``"clip"``, or None (no limit at all)."""
        motion = self.position_limits is not None or self.velocity_limits is not None
        if self.torque_limit is None and not motion:
            return None
        return "hard" if self.constraints is None else self.constraints

    def motion_limits(self) -> tuple[FloatArray | None, FloatArray | None, FloatArray | None]:
        """(lower, upper, velocity) bounds of the predicted motion, (nv,) each or None.

        Raises:
            ConfigError: a bound is not finite, reversed or not positive, has the wrong
                length, or the URDF gives none for a joint (the message names it).
        """
        robot = self.robot
        nv = robot.nv
        lower = upper = velocity = None
        raw = self.position_limits
        if isinstance(raw, str):
            if raw != "urdf":
                raise ConfigError(
                    f'position_limits must be "urdf" or a pair (lower, upper), got {raw!r}',
                    name="position_limits",
                    value=raw,
                )
            lower, upper = urdf_position_limits(robot)
        elif raw is not None:
            if not isinstance(raw, (tuple, list)) or len(raw) != 2:
                raise ConfigError(
                    "position_limits must be a pair (lower, upper) of one bound per joint "
                    f'[rad or m] (or "urdf"), got {raw!r:.80}',
                    name="position_limits",
                    value=raw,
                )
            lower, upper = (self._per_joint(b, nv, "position_limits") for b in raw)
        speed = self.velocity_limits
        if isinstance(speed, str):
            if speed != "urdf":
                raise ConfigError(
                    f'velocity_limits must be "urdf" or bounds per joint, got {speed!r}',
                    name="velocity_limits",
                    value=speed,
                )
            velocity = urdf_velocity_limit(robot)
        elif speed is not None:
            velocity = self._per_joint(speed, nv, "velocity_limits")
        return check_joint_bounds(robot.joint_names, lower=lower, upper=upper, velocity=velocity)

    @staticmethod
    def _per_joint(value: ArrayLike, nv: int, name: str) -> FloatArray:
        try:
            arr = np.atleast_1d(np.array(value, dtype=np.float64))
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"{name} must be numbers, one per joint, got {value!r:.80}",
                name=name,
                value=value,
            ) from exc
        if arr.size == 1:
            return np.full(nv, float(arr[0]))
        if arr.shape != (nv,):
            raise ConfigError(
                f"{name} needs one value per joint ({nv}), got {arr.tolist()}",
                name=name,
                value=arr.tolist(),
            )
        return arr

    def check_motion(self, t: ArrayLike, initial_state: tuple[Any, Any] | None = None) -> None:
        """Refuse motion limits that no update can keep: qd or the arm's start leaves them.

        Args:
            t: (n_steps,) the trial's grid [s].
            initial_state: the arm's (q0, dq0) [rad, rad/s], or None (it starts on qd).

        Raises:
            ConfigError: the desired trajectory leaves a position or velocity limit (the
                message names the joint, the time and the value), or the start does.
        """
        lower, upper, velocity = self.motion_limits()
        if lower is None and velocity is None:
            return
        grid = np.asarray(t, dtype=np.float64)
        names = self.robot.joint_names
        ref = sample(self.trajectory, grid, nv=self.robot.nv)
        bounds = {"lower": lower, "upper": upper, "velocity": velocity}
        check_motion_in_bounds(
            names,
            ref.t,
            ref.q,
            ref.dq,
            **bounds,
            what="the desired trajectory",
            fix="no update can track it within the limits: widen the limits, or move the "
            "motion inside them",
        )
        if initial_state is not None:
            q0, dq0 = (np.asarray(x, dtype=np.float64) for x in initial_state)
            check_motion_in_bounds(
                names,
                grid[:1],
                q0[None, :],
                dq0[None, :],
                **bounds,
                what="the arm's start (initial_state)",
                fix="no update moves the start: give an initial_state within the limits, or "
                "widen them",
            )

    def _check_step(self, nv: int) -> None:
        diagonal_weight(self.r, nv, "r", positive=True)
        if self.max_torque_rate is not None:
            diagonal_weight(self.max_torque_rate, nv, "max_torque_rate", positive=True)
        self.motion_limits()

    def step(self, model: LiftedModel, error: FloatArray, nv: int) -> FloatArray:
        """(G^T Q G + R)^-1 G^T Q e by the Riccati recursion."""
        self._state["model"] = model
        return norm_optimal_step(
            model, error, self.q_diag(nv), diagonal_weight(self.r, nv, "r", positive=True)
        )

    def step_along(self, along: TrialResult, error: FloatArray, nv: int) -> FloatArray:
        """The lift along ``along`` and the step in one pass (:func:`norm_optimal_update`)."""
        g = self.gains(0, nv)
        r = diagonal_weight(self.r, nv, "r", positive=True)
        # With hard constraints the next trial's torque stays within the limit, so the
        # model of that trial has no saturated samples (the last trial's may have had).
        limit = None if self.mode == "hard" else self.torque_limit
        q = self.q_diag(nv)
        model, du = norm_optimal_update(
            self.model_robot,
            along,
            error,
            q,
            r,
            kp=g.kp,
            kd=g.kd,
            torque_limit=limit,
            controller=self.controller,
        )
        self._state["model"] = model
        return du

    def _feasible(
        self,
        trial: int,
        along: TrialResult,
        error: FloatArray,
        command: FloatArray,
        change: FloatArray,
        nv: int,
    ) -> FloatArray:
        """The unconstrained update where it keeps the limits, else the constrained one."""
        if self.mode != "hard":
            return super()._feasible(trial, along, error, command, change, nv)
        model: LiftedModel = self._state["model"]
        limit = self._limit(nv)
        rate = None
        if self.max_torque_rate is not None:
            rate = diagonal_weight(self.max_torque_rate, nv, "max_torque_rate", positive=True)
        lower, upper, velocity = self.motion_limits()
        limits = Limits(limit, rate, lower, upper, velocity)
        torque = np.asarray(along.torque, dtype=np.float64)
        motion = None
        if lower is not None or velocity is not None:
            # As measured (what the error the law learns from is taken from).
            q, dq = np.asarray(along.q), np.asarray(along.dq)
            if along.q_noise is not None:
                q = q + along.q_noise
            if along.dq_noise is not None:
                dq = dq + along.dq_noise
            motion = np.hstack([q, dq])
        feasible = self._tracking_feasible(model.t, limits, nv)
        if not violations(model, torque, command, change, limits, motion):
            none = (0,) * nv
            free = UpdateStatus(
                "riccati",
                True,
                0,
                none,
                float("nan"),
                tracking_feasible=feasible,
                active_position=None if lower is None else none,
                active_velocity=None if velocity is None else none,
            )
            self._record(trial, free)
            return command + change
        du, status, active = solve_constrained(
            model,
            error,
            self.q_diag(nv),
            diagonal_weight(self.r, nv, "r", positive=True),
            torque=torque,
            command=command,
            limits=limits,
            warm=self._state.get("active"),
            motion=motion,
        )
        self._state["active"] = active
        self._record(trial, dataclasses.replace(status, tracking_feasible=feasible))
        if limit is None:
            return command + du
        # The solution meets the bounds to rounding (1e-12); the clip removes that.
        return np.clip(command + du, -limit, limit)

    def _tracking_feasible(self, t: FloatArray, limits: Limits, nv: int) -> bool:
        """Whether the torque of exact tracking (inverse dynamics along qd) meets the limits."""
        version = int(self._fits.get("version", 0))  # the identified model's, if any
        key = f"tracking {t.size} {float(t[0])!r} {float(t[-1])!r} {version}"
        if key not in self._state:
            ref = sample(self.trajectory, t, nv=nv)
            need = self.model_robot.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq)
            limit, rate = limits.per_joint(nv)
            ok = bool(np.all(np.abs(need) <= limit))
            if rate is not None:
                ok = ok and bool(
                    np.all(np.abs(np.diff(need, axis=0)) <= rate * np.diff(t)[:, None])
                )
            self._state[key] = ok
        return bool(self._state[key])

    def _record(self, trial: int, status: UpdateStatus) -> None:
        statuses = self._state.setdefault("status", {})
        # With model iterations, the trial's last update is the one it runs.
        statuses[trial] = status

    def update_status(self, trial: int) -> UpdateStatus | None:
        """How trial ``trial``'s command was computed (None: no limit, or not computed)."""
        status: UpdateStatus | None = self._state.get("status", {}).get(trial)
        return status

    def _weights(self) -> dict[str, Any]:
        described = {**super()._weights(), "r": listed(self.r)}
        if self.mode is not None:
            described["constraints"] = self.mode
        if self.max_torque_rate is not None:
            described["max_torque_rate"] = listed(self.max_torque_rate)
        lower, upper, velocity = self.motion_limits()
        if lower is not None and upper is not None:
            described["position_limits"] = [lower.tolist(), upper.tolist()]
        if velocity is not None:
            described["velocity_limits"] = velocity.tolist()
        return described
