"""Constrained norm-optimal updates: the norm-optimal step as a sparse QP within the limits.

The norm-optimal step (:func:`pd_ilc.ilc.laws.norm_optimal.norm_optimal_step`) minimises

    J(du) = sum_k ||e_k - y_k||_Q^2 + ||du_k||_R^2,   y = G du

on the lifted model (:class:`~pd_ilc.ilc.lifted.LiftedModel`). :func:`constrained_step`
minimises the same J subject to the arm's limits, as the lifted model predicts them:

- the **applied torque** ``tau_k + d tau_k`` within ``+-torque_limit``, where ``tau`` is the
  last trial's applied torque and ``d tau_k = Tx_k x_k + Tu_k du_k`` its change
  (:func:`torque_response`: for the continuous PD ``-Kp dq_k - Kd dq'_k + du_k``, the
  torque that ``Kp e + Kd e' + u`` becomes when the motion moves by ``G du``);
- its **rate**, ``|tau_{k+1} - tau_k| <= max_torque_rate (t_{k+1} - t_k)``;
- the **command** ``u_k + du_k`` (the feedforward written to the arm) within the same
  limit and rate;
- optionally the **joint positions** ``q_k + dq_k`` within ``[lower, upper]`` and the
  **joint velocities** ``|q'_k + dq'_k| <= velocity_limit``, where (q, q') is the last
  trial's measured motion and (dq, dq') the model's predicted change (the first 2 nv
  components of its state, affine in du). The first sample's rows are left out: there the
  change is zero (x_0 = 0) whatever the update, and the start is checked before a run.

**Formulation.** Stage-wise and sparse: the variables are, per grid sample, the change
``du_k`` (nv) and the model's state ``x_k`` (nz, whose first 2 nv components are the motion
(dq, dq')), the dynamics ``x_{k+1} = Phi_k x_k + Gam0_k du_k + Gam1_k du_{k+1}``, ``x_0 =
0`` are equality constraints, and the Hessian is diagonal (Q on the motion, R on du). Its
size grows linearly with the horizon: N (nv + nz) variables, N nz equalities and at most
6 N nv inequalities, never the dense (N nv)^2 matrix of G^T Q G.

**Solver.** Clarabel (interior point, sparse), polished on its active set to the exact
optimum there (:mod:`pd_ilc.ilc._qp`); warm-started by the previous update's active set,
whose KKT system is solved first and kept when it is optimal. Measured
(``benchmarks/bench_constrained.py``): Clarabel takes 10-20 iterations; ProxQP (sparse)
hundreds on the same problem (R = 1e-6 against Q = 1), OSQP (ADMM) does not reach 1e-9
in 50 000.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_finite, frozen
from ..errors import ConfigError, ShapeError
from ..model.limits import check_joint_bounds
from ._qp import ACTIVE_SLACK, ActiveSet, solve_qp
from .feasible import ON_BOUND
from .lifted import LiftedModel

if TYPE_CHECKING:
    import scipy.sparse as sparse


@dataclass(frozen=True)
class Limits:
    """The limits a constrained update keeps, per joint (arrays read-only).

    At least one of the torque limit, the position limits and the velocity limit is given.

    Attributes:
        torque_limit: (nv,) bound on the applied torque and on the command [N m], or None.
        max_torque_rate: (nv,) bound on their rates [N m/s], or None (no rate bound; only
            with a torque limit).
        position_lower: (nv,) lower bound on the predicted joint positions [rad or m], or
            None (no position limits; given together with ``position_upper``).
        position_upper: (nv,) their upper bound [rad or m], or None.
        velocity_limit: (nv,) bound on the predicted joint speeds [rad/s or m/s], or None.
    """

    torque_limit: FloatArray | None = None
    max_torque_rate: FloatArray | None = None
    position_lower: FloatArray | None = None
    position_upper: FloatArray | None = None
    velocity_limit: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in ("torque_limit", "max_torque_rate"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = check_finite(as_float_array(value, name), name)
            arr = np.atleast_1d(arr)
            if arr.ndim != 1 or np.any(arr <= 0):
                unit = "N m" if name == "torque_limit" else "N m/s"
                raise ConfigError(
                    f"{name} must be positive and finite for every joint [{unit}], got "
                    f"{arr.tolist()}; give positive bounds",
                    name=name,
                    value=arr.tolist(),
                )
            object.__setattr__(self, name, frozen(arr))
        if self.max_torque_rate is not None and self.torque_limit is None:
            raise ConfigError(
                "max_torque_rate bounds the rate of a limited torque, but torque_limit is "
                "None; give a torque_limit, or drop max_torque_rate",
                name="max_torque_rate",
                value=self.max_torque_rate.tolist(),
            )
        lower, upper, velocity = check_joint_bounds(
            None,
            lower=self.position_lower,
            upper=self.position_upper,
            velocity=self.velocity_limit,
        )
        object.__setattr__(self, "position_lower", lower)
        object.__setattr__(self, "position_upper", upper)
        object.__setattr__(self, "velocity_limit", velocity)
        if self.torque_limit is None and lower is None and velocity is None:
            raise ConfigError(
                "Limits holds no limit; give a torque_limit, position limits or a velocity_limit",
                name="torque_limit",
                value=None,
            )

    @property
    def limits_torque(self) -> bool:
        """Whether the torque (and the command) is bounded."""
        return self.torque_limit is not None

    @property
    def limits_position(self) -> bool:
        """Whether the joint positions are bounded."""
        return self.position_lower is not None

    @property
    def limits_velocity(self) -> bool:
        """Whether the joint velocities are bounded."""
        return self.velocity_limit is not None

    def per_joint(self, nv: int) -> tuple[FloatArray, FloatArray | None]:
        """(limit, rate) broadcast to (nv,) each (an infinite limit where none is set)."""
        if self.torque_limit is None:
            return np.full(nv, np.inf), None
        limit = np.broadcast_to(self.torque_limit, (nv,)).copy()
        rate = None
        if self.max_torque_rate is not None:
            rate = np.broadcast_to(self.max_torque_rate, (nv,)).copy()
        return limit, rate

    def motion(self, nv: int) -> tuple[FloatArray | None, FloatArray | None, FloatArray | None]:
        """(lower, upper, velocity limit) broadcast to (nv,) each, None where unset."""
        out = []
        for value in (self.position_lower, self.position_upper, self.velocity_limit):
            out.append(None if value is None else np.broadcast_to(value, (nv,)).copy())
        return out[0], out[1], out[2]


@dataclass(frozen=True)
class UpdateStatus:
    """How a constrained update was computed (JSON-able through :meth:`describe`).

    Attributes:
        solver: ``"riccati"`` (the unconstrained update met every limit), ``"clarabel"``
            or ``"active-set"`` (the previous trial's active set gave the optimum).
        converged: the QP solver reached its tolerance (True for Riccati).
        iterations: the solver's iterations (0 for Riccati).
        active: (nv,) constraints active at the solution per joint (applied torque,
            its rate, command and its rate together).
        active_position: (nv,) position constraints active per joint, or None (no
            position limits).
        active_velocity: (nv,) velocity constraints active per joint, or None (no
            velocity limit).
        objective: J of the update (``||e - G du||_Q^2 + ||du||_R^2``).
        seconds: the solver's wall time [s].
        polished: the solution was polished on the solver's active set (exact there).
        tracking_feasible: whether the torque that tracks qd exactly (the model's inverse
            dynamics along it) is within the limits, or None (not checked): False means
            the error cannot reach zero, whatever the law.
    """

    solver: str
    converged: bool
    iterations: int
    active: tuple[int, ...]
    objective: float
    seconds: float = 0.0
    polished: bool = False
    tracking_feasible: bool | None = None
    active_position: tuple[int, ...] | None = None
    active_velocity: tuple[int, ...] | None = None

    def describe(self) -> dict[str, Any]:
        """JSON-able (the position and velocity counts only where those limits are set)."""
        motion = {}
        if self.active_position is not None:
            motion["active_position_constraints"] = list(self.active_position)
        if self.active_velocity is not None:
            motion["active_velocity_constraints"] = list(self.active_velocity)
        return {
            "solver": self.solver,
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "active_constraints": list(self.active),
            "objective": float(self.objective),
            "seconds": float(self.seconds),
            "polished": bool(self.polished),
            "tracking_feasible": self.tracking_feasible,
            **motion,
        }


def torque_response(model: LiftedModel) -> tuple[FloatArray, FloatArray]:
    """The change of the applied torque with the model's state and the update, per sample.

    ``d tau_k = Tx_k x_k + Tu_k du_k``. For the continuous PD (``tau = Kp e + Kd e' + u``
    with e = qd - q) ``Tx_k = [-Kp, -Kd, 0]``, ``Tu_k = I``; under a sampled controller the
    held torque is part of the state, and these rows read it.

    Returns:
        (tx (n_steps, nv, nz), tu (n_steps, nv, nv)).
    """
    n, nv = model.n_steps, model.nv
    nz = model.phi.shape[1]
    controller = model.controller
    if controller is not None and controller.sampled:
        # The sampled loop's state holds the torque that acts over each interval (its rows
        # 2 nv .. 3 nv, :mod:`pd_ilc.ilc._lifted_sampled`): the one acting over [t_k, t_k+1)
        # is that of z_{k+1} = Phi_k z_k + Gam0_k du_k (Gam1 = 0 under a hold). The last
        # row's (what would act from the last grid point on) is the held torque of z_{n-1}
        # between ticks; at a tick, the reading there (no delay) or the line's oldest.
        held = np.zeros((nv, nz))
        held[:, 2 * nv : 3 * nv] = np.eye(nv)
        tx = np.empty((n, nv, nz))
        tu = np.zeros((n, nv, nv))
        tx[:-1] = held @ model.phi
        tu[:-1] = held @ model.gam0
        tx[-1] = held
        m = controller.check_grid(float(model.t[1] - model.t[0]))
        if (n - 1) % m == 0:
            tx[-1] = 0.0
            if controller.delay == 0:
                tx[-1, :, :nv] = -model.kp
                tx[-1, :, nv : 2 * nv] = -model.kd
                tu[-1] = np.eye(nv)
            else:
                tx[-1, :, 3 * nv : 4 * nv] = np.eye(nv)
        return tx, tu
    row = np.zeros((nv, nz))
    row[:, :nv] = -model.kp
    row[:, nv : 2 * nv] = -model.kd
    return np.broadcast_to(row, (n, nv, nz)), np.broadcast_to(np.eye(nv), (n, nv, nv))


def predicted_torque(model: LiftedModel, torque: FloatArray, du: FloatArray) -> FloatArray:
    """(n_steps, nv) the applied torque the model predicts after the update du [N m]."""
    x = _states(model, du)
    tx, tu = torque_response(model)
    return torque + np.einsum("kij,kj->ki", tx, x) + np.einsum("kij,kj->ki", tu, du)


def _states(model: LiftedModel, du: FloatArray) -> FloatArray:
    """(n_steps, nz) the model's state under du (x_0 = 0)."""
    n = model.n_steps
    x = np.zeros((n, model.phi.shape[1]))
    drive = np.einsum("kij,kj->ki", model.gam0, du[:-1]) + np.einsum(
        "kij,kj->ki", model.gam1, du[1:]
    )
    for k in range(n - 1):
        x[k + 1] = model.phi[k] @ x[k] + drive[k]
    return x


def objective(
    model: LiftedModel, error: FloatArray, q_diag: FloatArray, r_diag: FloatArray, du: FloatArray
) -> float:
    """J(du) = sum_k ||e_k - y_k||_Q^2 + ||du_k||_R^2 on the model (y the first 2 nv rows)."""
    y = _states(model, du)[:, : 2 * model.nv]
    return float(np.sum(q_diag * (error - y) ** 2) + np.sum(r_diag * du**2))


def violations(
    model: LiftedModel,
    torque: FloatArray,
    command: FloatArray,
    du: FloatArray,
    limits: Limits,
    motion: FloatArray | None = None,
) -> bool:
    """Whether the update du breaks a limit on the predicted torque, command or motion.

    Args:
        model: the lifted model.
        torque: (n_steps, nv) the last trial's applied torque [N m].
        command: (n_steps, nv) its command [N m].
        du: (n_steps, nv) the update [N m].
        limits: the bounds.
        motion: (n_steps, 2 nv) the last trial's measured (q, q') [rad, rad/s]; needed
            with position or velocity limits.
    """
    if limits.limits_torque:
        limit, rate = limits.per_joint(model.nv)
        tau = predicted_torque(model, torque, du)
        u = command + du
        dt = np.diff(model.t)[:, None]
        for signal in (tau, u):
            if np.any(np.abs(signal) > limit * (1 + ON_BOUND)):
                return True
            if rate is not None and np.any(
                np.abs(np.diff(signal, axis=0)) > rate * dt * (1 + ON_BOUND)
            ):
                return True
    if not (limits.limits_position or limits.limits_velocity):
        return False
    nv = model.nv
    base = _checked_motion(motion, model.n_steps, nv)
    # The first sample's change is zero whatever du (x_0 = 0): not the update's to keep.
    predicted = (base + _states(model, du)[:, : 2 * nv])[1:]
    lower, upper, velocity = limits.motion(nv)
    if lower is not None and upper is not None:
        mid, half = 0.5 * (upper + lower), 0.5 * (upper - lower)
        if np.any(np.abs(predicted[:, :nv] - mid) > half * (1 + ON_BOUND)):
            return True
    return velocity is not None and bool(
        np.any(np.abs(predicted[:, nv:]) > velocity * (1 + ON_BOUND))
    )


def _checked_motion(motion: ArrayLike | None, n: int, nv: int) -> FloatArray:
    """The measured (q, q') as an (n, 2 nv) finite array, or an error."""
    if motion is None:
        raise ConfigError(
            "position and velocity limits bound the last trial's motion plus its predicted "
            "change, but no motion was given; pass motion = (n_steps, 2 nv) (q, q')",
            name="motion",
            value=None,
        )
    arr = check_finite(as_float_array(motion, "motion"), "motion")
    if arr.shape != (n, 2 * nv):
        raise ShapeError(
            f"motion must have shape ({n}, {2 * nv}) ((q, q') per sample), got {arr.shape}",
            name="motion",
            value=arr.shape,
        )
    return arr


#: The kinds of the QP's inequality rows (:attr:`_Problem.kind_of_row`).
TORQUE_ROW, POSITION_ROW, VELOCITY_ROW = 0, 1, 2


@dataclass(frozen=True)
class _Problem:
    """The stage-wise QP as the solver takes it: min 1/2 w'Hw + g'w, Aw = b, l <= Cw <= u."""

    h: sparse.csc_matrix
    g: FloatArray
    a: sparse.csc_matrix
    b: FloatArray
    c: sparse.csc_matrix
    lower: FloatArray
    upper: FloatArray
    scale: FloatArray  # (nv,) torque units per joint: du_i = scale_i * w_du_i
    nv: int
    nz: int
    n: int
    joint_of_row: np.ndarray  # (n_in,) the joint each inequality row limits
    kind_of_row: np.ndarray  # (n_in,) what it limits: TORQUE_ROW, POSITION_ROW, VELOCITY_ROW


def build_problem(
    model: LiftedModel,
    error: FloatArray,
    q_diag: FloatArray,
    r_diag: FloatArray,
    torque: FloatArray,
    command: FloatArray,
    limits: Limits,
    motion: FloatArray | None = None,
) -> _Problem:
    """The constrained norm-optimal step as a sparse QP (see the module's docstring).

    Variables per stage k, in order: ``du_k / scale`` (nv) then ``x_k`` (nz); torques are
    scaled by the joints' limits so every bound is O(1) (by 1 N m without a torque
    limit), positions by half their range and velocities by their bound. The arguments
    are :func:`solve_constrained`'s (``motion`` checked).
    """
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse

    n, nv = model.n_steps, model.nv
    nz = model.phi.shape[1]
    m = nv + nz
    limit, rate = limits.per_joint(nv)
    scale = limit if limits.limits_torque else np.ones(nv)
    # Objective: R (scaled) on du, Q on the motion part of x; the linear term -Q e.
    hdiag = np.zeros((n, m))
    hdiag[:, :nv] = r_diag * scale**2
    hdiag[:, nv : nv + 2 * nv] = q_diag
    g = np.zeros((n, m))
    g[:, nv : nv + 2 * nv] = -q_diag * error
    h = sparse.diags(hdiag.reshape(-1), format="csc")
    # Dynamics: x_0 = 0; x_{k+1} - Phi_k x_k - Gam0_k du_k - Gam1_k du_{k+1} = 0.
    a = _dynamics(model, scale, n, nv, nz)
    rows: list[Any] = []
    lower: list[FloatArray] = []
    upper: list[FloatArray] = []
    joints: list[np.ndarray] = []
    if limits.limits_torque:
        _torque_rows(model, torque, command, limit, rate, scale, rows, lower, upper, joints)
    kinds = [np.full(r.shape[0], TORQUE_ROW) for r in rows]
    if limits.limits_position or limits.limits_velocity:
        base = _checked_motion(motion, n, nv)
        q_low, q_high, velocity = limits.motion(nv)
        pick = np.zeros((n, nv, nz))
        zero_u = np.zeros((n, nv, nv))
        bounds = []
        if q_low is not None and q_high is not None:
            half = 0.5 * (q_high - q_low)
            bounds.append((0, POSITION_ROW, half, q_low, q_high))
        if velocity is not None:
            bounds.append((nv, VELOCITY_ROW, velocity, -velocity, velocity))
        for offset, kind, unit, low, high in bounds:
            # s_k = (motion + dx_k) / unit within [low, high] / unit, for k >= 1 (x_0 = 0).
            pick[:] = 0.0
            pick[:, :, offset : offset + nv] = np.eye(nv)
            cur = sparse.diags(np.tile(1.0 / unit, n)) @ _signal_rows(pick, zero_u, scale, m)
            level = (base[:, offset : offset + nv] / unit).reshape(-1)
            rows.append(cur[nv:])
            lower.append((np.tile(low / unit, n) - level)[nv:])
            upper.append((np.tile(high / unit, n) - level)[nv:])
            joints.append(np.tile(np.arange(nv), n - 1))
            kinds.append(np.full(nv * (n - 1), kind))
    c = sparse.vstack(rows, format="csc")
    return _Problem(
        h=h,
        g=g.reshape(-1),
        a=a,
        b=np.zeros(a.shape[0]),
        c=c,
        lower=np.concatenate(lower),
        upper=np.concatenate(upper),
        scale=scale,
        nv=nv,
        nz=nz,
        n=n,
        joint_of_row=np.concatenate(joints),
        kind_of_row=np.concatenate(kinds),
    )


def _torque_rows(
    model: LiftedModel,
    torque: FloatArray,
    command: FloatArray,
    limit: FloatArray,
    rate: FloatArray | None,
    scale: FloatArray,
    rows: list[Any],
    lower: list[FloatArray],
    upper: list[FloatArray],
    joints: list[np.ndarray],
) -> None:
    """Append the rows on the applied torque and on the command (and their rates)."""
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse

    n, nv = model.n_steps, model.nv
    m = nv + model.phi.shape[1]
    # Inequalities on the applied torque and on the command, each s = S w + s0 [N m],
    # in units of the joint's limit: the box |s_k| <= 1, the rate |s_k+1 - s_k| <= r dt.
    tx, tu = torque_response(model)
    eye = np.broadcast_to(np.eye(nv), tu.shape)
    per_row = np.tile(1.0 / limit, n)
    diff = sparse.kron(
        sparse.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n)),
        sparse.eye(nv),
        format="csr",
    )
    for sx, su, s0 in ((tx, tu, torque), (np.zeros_like(tx), eye, command)):
        cur = sparse.diags(per_row) @ _signal_rows(sx, su, scale, m)
        level = (s0 / limit).reshape(-1)
        rows.append(cur)
        lower.append(-1.0 - level)
        upper.append(1.0 - level)
        joints.append(np.tile(np.arange(nv), n))
        if rate is not None:
            band = (rate * np.diff(model.t)[:, None] / limit).reshape(-1)
            rows.append(diff @ cur)
            lower.append(-band - diff @ level)
            upper.append(band - diff @ level)
            joints.append(np.tile(np.arange(nv), n - 1))
    if np.array_equal(tu[0], np.eye(nv)):
        # At t = 0 (x_0 = 0) the applied torque's row and the command's are the same row
        # du_0: one row with both bounds keeps the active set non-degenerate.
        box = 2 if rate is not None else 1
        lower[0][:nv] = np.maximum(lower[0][:nv], lower[box][:nv])
        upper[0][:nv] = np.minimum(upper[0][:nv], upper[box][:nv])
        rows[box], lower[box], upper[box] = rows[box][nv:], lower[box][nv:], upper[box][nv:]
        joints[box] = joints[box][nv:]


def _signal_rows(sx: FloatArray, su: FloatArray, scale: FloatArray, m: int) -> sparse.csr_matrix:
    """(n nv, n m) the map from the variables to ``Sx_k x_k + Su_k du_k`` per stage."""
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse

    n, nv = sx.shape[:2]
    block = np.concatenate([su * scale[None, None, :], sx], axis=2)  # (n, nv, m)
    k, i, j = np.meshgrid(np.arange(n), np.arange(nv), np.arange(m), indexing="ij")
    return sparse.csr_matrix(
        (block.reshape(-1), ((k * nv + i).reshape(-1), (k * m + j).reshape(-1))),
        shape=(n * nv, n * m),
    )


def _dynamics(
    model: LiftedModel, scale: FloatArray, n: int, nv: int, nz: int
) -> sparse.csr_matrix:
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse

    m = nv + nz
    eye = sparse.eye(nz, format="coo")
    r0 = eye.row
    c0 = nv + eye.col  # x_0 = 0
    rows_list = [r0]
    cols_list = [c0]
    vals_list = [eye.data]
    k = np.arange(n - 1)
    base_row = nz + k * nz  # row block of interval k
    ii, jj = np.meshgrid(np.arange(nz), np.arange(nz), indexing="ij")
    # + x_{k+1}
    rows_list.append((base_row[:, None] + np.arange(nz)).reshape(-1))
    cols_list.append(((k + 1)[:, None] * m + nv + np.arange(nz)).reshape(-1))
    vals_list.append(np.ones((n - 1) * nz))
    # - Phi_k x_k
    rows_list.append((base_row[:, None, None] + ii).reshape(-1))
    cols_list.append((k[:, None, None] * m + nv + jj).reshape(-1))
    vals_list.append(-model.phi.reshape(-1))
    iu, ju = np.meshgrid(np.arange(nz), np.arange(nv), indexing="ij")
    # - Gam0_k du_k - Gam1_k du_{k+1} (du scaled)
    for offset, gam in ((0, model.gam0), (1, model.gam1)):
        rows_list.append((base_row[:, None, None] + iu).reshape(-1))
        cols_list.append(((k + offset)[:, None, None] * m + ju).reshape(-1))
        vals_list.append(-(gam * scale[None, None, :]).reshape(-1))
    return sparse.csr_matrix(
        (np.concatenate(vals_list), (np.concatenate(rows_list), np.concatenate(cols_list))),
        shape=(n * nz, n * m),
    )


def solve_constrained(
    model: LiftedModel,
    error: ArrayLike,
    q_diag: ArrayLike,
    r_diag: ArrayLike,
    *,
    torque: ArrayLike,
    command: ArrayLike,
    limits: Limits,
    warm: ActiveSet | None = None,
    motion: ArrayLike | None = None,
) -> tuple[FloatArray, UpdateStatus, ActiveSet]:
    """The norm-optimal step within the limits, by Clarabel on the stage-wise QP.

    Args:
        model: the lifted model of the next trial (any state size nz >= 2 nv; the motion
            is its first 2 nv components).
        error: (n_steps, 2 nv) the error (e, e') to remove [rad, rad/s].
        q_diag: (2 nv,) weights of (e, e') [1/rad^2, s^2/rad^2].
        r_diag: (nv,) weights of the feedforward change [1/(N m)^2].
        torque: (n_steps, nv) the applied torque of the trial the model is taken along
            (the prediction's base) [N m].
        command: (n_steps, nv) the feedforward u_j the step is added to [N m].
        limits: the bounds to keep.
        warm: the active set of the last update (tried first), or None.
        motion: (n_steps, 2 nv) the measured (q, q') of the trial the model is taken
            along [rad, rad/s] (the base of the predicted motion), with position or
            velocity limits.

    Returns:
        du (n_steps, nv) [N m], its status, and its active set (the next warm start).

    Raises:
        ConfigError: the limits leave no feasible update on the model (Clarabel calls the
            QP infeasible).
        MissingDependencyError: ``clarabel`` is not installed (``pip install
            "pd-ilc[qp]"``).
    """
    n, nv = model.n_steps, model.nv
    arrays = []
    for value, name, cols in (
        (error, "error", 2 * nv),
        (torque, "torque", nv),
        (command, "command", nv),
    ):
        arr = check_finite(as_float_array(value, name), name)
        if arr.shape != (n, cols):
            raise ShapeError(
                f"{name} must have shape ({n}, {cols}), got {arr.shape}",
                name=name,
                value=arr.shape,
            )
        arrays.append(arr)
    e, tau, u = arrays
    qd = np.asarray(q_diag, dtype=np.float64)
    rd = np.asarray(r_diag, dtype=np.float64)
    base = None
    if limits.limits_position or limits.limits_velocity:
        base = _checked_motion(motion, n, nv)
    problem = build_problem(model, e, qd, rd, tau, u, limits, base)
    res = solve_qp(
        problem.h,
        problem.g,
        problem.a,
        problem.b,
        problem.c,
        problem.lower,
        problem.upper,
        needed_by="constrained norm-optimal ILC",
        warm=warm,
    )
    if res.infeasible:
        if not (limits.limits_position or limits.limits_velocity):
            raise ConfigError(
                f"no update keeps the applied torque and the command within the limits on "
                f"the lifted model (Clarabel: {res.status}); raise the torque limit or the "
                "rate bound, or lower the gains (the feedback alone needs more than the limit)",
                name="torque_limit",
                value=None if limits.torque_limit is None else limits.torque_limit.tolist(),
            )
        raise ConfigError(
            f"no update keeps the predicted motion (and the torque) within the limits on "
            f"the lifted model (Clarabel: {res.status}): the last trial's motion leaves a "
            "position or velocity limit where the update cannot move it back (near the "
            "start, or beyond the torque limit); widen the position or velocity limits, "
            "or raise the torque limit",
            name="position_limits" if limits.limits_position else "velocity_limits",
            value=None,
        )
    w = res.x.reshape(n, nv + problem.nz)
    du = w[:, :nv] * problem.scale
    z = res.z
    if res.polished:
        active_rows = z != 0.0
    else:  # an interior point: the rows within the solver's tolerance of a bound
        values = problem.c @ res.x
        slack = np.minimum(problem.upper - values, values - problem.lower)
        active_rows = slack < ACTIVE_SLACK
    counts = {}
    for kind in (TORQUE_ROW, POSITION_ROW, VELOCITY_ROW):
        rows = problem.joint_of_row[active_rows & (problem.kind_of_row == kind)]
        counts[kind] = tuple(int(a) for a in np.bincount(rows, minlength=nv))
    info = UpdateStatus(
        solver="active-set" if res.iterations == 0 else "clarabel",
        converged=res.solved,
        iterations=res.iterations,
        active=counts[TORQUE_ROW],
        objective=objective(model, e, qd, rd, du),
        seconds=res.seconds,
        polished=res.polished,
        active_position=counts[POSITION_ROW] if limits.limits_position else None,
        active_velocity=counts[VELOCITY_ROW] if limits.limits_velocity else None,
    )
    return du, info, res.active


__all__ = [
    "POSITION_ROW",
    "TORQUE_ROW",
    "VELOCITY_ROW",
    "Limits",
    "UpdateStatus",
    "build_problem",
    "objective",
    "predicted_torque",
    "solve_constrained",
    "torque_response",
    "violations",
]
