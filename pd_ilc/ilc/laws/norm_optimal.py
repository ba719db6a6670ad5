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
With a torque limit the result is projected on the box ``|u| <= limit`` (clipped per
sample and joint); the simulator saturates the applied torque anyway.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import (
    FloatArray,
    as_float_array,
    as_gain_matrix,
    check_finite,
    positive_int,
)
from ...errors import ConfigError, ShapeError
from ...model.robot import RobotModel
from ...model.trajectory import Trajectory
from ...sim import TrialResult, simulate_trial
from ..lifted import (
    LiftedModel,
    LiftInputs,
    lift_and_solve,
    lift_desired,
    lift_trial,
    native_norm_optimal,
    resolve_backend,
)
from .base import TrialGains, check_gain, measured_errors, previous_feedforward

#: The linearisations a model-based law offers.
LINEARIZATIONS = ("desired", "trial")


def diagonal_weight(value: ArrayLike, nv: int, name: str, *, positive: bool) -> FloatArray:
    """A per-joint weight (scalar or (nv,)) as a checked (nv,) array.

    Raises:
        ShapeError: neither a scalar nor (nv,).
        ConfigError: negative, or zero where ``positive``, or not finite.
    """
    arr = check_finite(as_float_array(value, name), name)
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise ShapeError(
            f"{name} must be a scalar or one weight per joint ({nv}), got shape {arr.shape}",
            name=name,
            value=arr.shape,
        )
    bad = arr <= 0 if positive else arr < 0
    if np.any(bad):
        kind = "positive" if positive else "non-negative"
        raise ConfigError(
            f"{name} must be {kind} for every joint, got {arr.tolist()}; give {kind} weights",
            name=name,
            value=arr,
        )
    return arr.copy()


def _check_weight(value: ArrayLike, name: str, *, positive: bool) -> None:
    """A weight when the law is built (nv unknown): a scalar or a vector of them."""
    arr = check_finite(as_float_array(value, name), name)
    if arr.ndim > 1:
        raise ShapeError(
            f"{name} must be a scalar or one weight per joint, got shape {arr.shape}",
            name=name,
            value=arr.shape,
        )
    diagonal_weight(arr, max(arr.size, 1) if arr.ndim else 1, name, positive=positive)


def stacked_error(previous: TrialResult) -> FloatArray:
    """(n_steps, 2 nv) the measured (e, e') of a recorded trial [rad, rad/s]."""
    e, de = measured_errors(previous)
    return np.concatenate([e, de], axis=1)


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
    ``z^T P_k z + 2 s_k^T z`` follows backwards, then the optimal inputs forwards.

    Args:
        model: the lifted model G of the next trial.
        error: (n_steps, 2 nv) the error (e, e') to remove [rad, rad/s].
        q_diag: (2 nv,) weights of (e, e') per sample [1/rad^2, s^2/rad^2], >= 0.
        r_diag: (nv,) weights of the feedforward change [1/(N m)^2], > 0.
        rhs: (n_steps, nv) added to ``G^T Q e`` (then the result solves
            ``(G^T Q G + R) du = G^T Q e + rhs``); default none.

    Returns:
        (n_steps, nv) the feedforward change du [N m].
    """
    n, nv = model.n_steps, model.nv
    s = 2 * nv
    m = s + nv
    e = _checked_error(error, n, nv)
    lin, weights = _lq_terms(e, q_diag, r_diag, rhs)
    if model.runs_native:
        return native_norm_optimal(model, lin, weights)
    w = np.diag(weights)
    gains = np.empty((n - 1, nv, m))
    offsets = np.empty((n - 1, nv))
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
        sol = np.linalg.solve(hph, np.concatenate([ph.T @ f, (h.T @ sv)[:, None]], axis=1))
        gains[k], offsets[k] = sol[:, :m], sol[:, m]
        fph = f.T @ ph
        p = w + f.T @ p @ f - fph @ gains[k]
        p = 0.5 * (p + p.T)
        sv = lin[k] + f.T @ sv - fph @ offsets[k]
    du = np.empty((n, nv))
    du[0] = -np.linalg.solve(p[s:, s:], sv[s:])
    z = np.zeros(m)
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

    Returns:
        The lifted model and the (n_steps, nv) feedforward change du [N m].

    Raises:
        ShapeError: the error or the recorded motion has the wrong shape.
        ConfigError: a bad gain or backend.
    """
    inputs = LiftInputs.of_trial(robot, along, kp=kp, kd=kd, torque_limit=torque_limit)
    if resolve_backend(backend) == "python":
        model = inputs.lift(robot, "python")
        return model, norm_optimal_step(model, error, q_diag, r_diag)
    e = _checked_error(error, inputs.t.size, robot.nv)
    return lift_and_solve(robot, inputs, *_lq_terms(e, q_diag, r_diag, None))


@dataclass(frozen=True, eq=False)
class ModelBasedLaw:
    """The shared part of the laws that learn from the lifted model (fixed PD gains).

    Args:
        robot: the model of the plant (may differ from the simulated plant).
        trajectory: qd(t), as the run tracks it.
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        q_position: weight of the position error per joint, scalar or (nv,) [1/rad^2], >= 0.
        q_velocity: weight of the velocity error per joint [s^2/rad^2], >= 0.
        linearize: ``"desired"`` (G along qd, built once) or ``"trial"`` (G along the
            previous trial's motion, rebuilt every trial).
        torque_limit: (nv,) [N m]: the feedforward is clipped to it (and saturated joints
            of the previous trial are modelled as such); default none.
        model_iterations: updates per trial. 1: one step on the lifted model. k > 1: k - 1
            more steps, each on the model simulated with the last candidate feedforward
            (the error predicted as ``e_j + e_model(u) - e_model(u_j)``, re-linearised
            along the model's motion): Newton's method on the model, which removes the
            nonlinearity of the first, large update (costs 2 model trials and one lifted
            model per extra step; the model starts on qd and has no disturbance).
        name: label in results.
    """

    robot: RobotModel
    trajectory: Trajectory
    kp: ArrayLike
    kd: ArrayLike
    q_position: ArrayLike = 1.0
    q_velocity: ArrayLike = 1e-2
    linearize: str = "trial"
    torque_limit: ArrayLike | None = None
    model_iterations: int = 1
    name: str = "model-based"
    _cache: dict[tuple[int, float, float], LiftedModel] = field(
        default_factory=dict, init=False, repr=False
    )
    _law: ClassVar[str] = ""

    def __post_init__(self) -> None:
        check_gain(self.kp, "kp")
        check_gain(self.kd, "kd")
        for value, name in ((self.q_position, "q_position"), (self.q_velocity, "q_velocity")):
            _check_weight(value, name, positive=False)
        positive_int(self.model_iterations, "model_iterations")
        if self.linearize not in LINEARIZATIONS:
            raise ConfigError(
                f"linearize must be one of {list(LINEARIZATIONS)}, got {self.linearize!r}",
                name="linearize",
                value=self.linearize,
            )

    def q_diag(self, nv: int) -> FloatArray:
        """(2 nv,) the error weights per sample: position then velocity.

        Raises:
            ConfigError: a weight is negative, or all are zero.
        """
        qp = diagonal_weight(self.q_position, nv, "q_position", positive=False)
        qv = diagonal_weight(self.q_velocity, nv, "q_velocity", positive=False)
        q = np.concatenate([qp, qv])
        if not np.any(q > 0):
            raise ConfigError(
                "q_position and q_velocity are all zero, so no error is weighted; give a "
                "positive q_position",
                name="q_position",
                value=q.tolist(),
            )
        return q

    def check(self, n_trials: int, nv: int) -> None:
        """Validate the gains, weights and limit for ``nv`` joints.

        Raises:
            ConfigError: a gain is not positive definite, a weight is out of range, or the
                model robot does not have ``nv`` joints.
        """
        if self.robot.nv != nv:
            raise ShapeError(
                f"the law's model robot has {self.robot.nv} joints but the run has {nv}; "
                "give the law the robot of the run",
                name="robot",
                value=self.robot.nv,
            )
        as_gain_matrix(self.kp, nv, "kp")
        as_gain_matrix(self.kd, nv, "kd")
        self.q_diag(nv)
        positive_int(self.model_iterations, "model_iterations")
        self._check_step(nv)
        self._limit(nv)

    def _check_step(self, nv: int) -> None:
        """Validate the law's own step settings (subclasses)."""

    def _limit(self, nv: int) -> FloatArray | None:
        if self.torque_limit is None:
            return None
        return diagonal_weight(self.torque_limit, nv, "torque_limit", positive=True)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same gains in every trial (beta = 1)."""
        return TrialGains(
            kp=as_gain_matrix(self.kp, nv, "kp"), kd=as_gain_matrix(self.kd, nv, "kd"), beta=1.0
        )

    def model(self, previous: TrialResult) -> LiftedModel:
        """The lifted model G of the next trial (along qd, or along ``previous``)."""
        if self.linearize == "trial":
            return self.model_along(previous)
        g = self.gains(0, self.robot.nv)
        t = np.asarray(previous.t)
        key = (t.size, float(t[0]), float(t[-1]))
        if key not in self._cache:
            self._cache[key] = lift_desired(self.robot, self.trajectory, t, kp=g.kp, kd=g.kd)
        return self._cache[key]

    def step(self, model: LiftedModel, error: FloatArray, nv: int) -> FloatArray:
        """The feedforward change (n_steps, nv) [N m] from the error (subclasses)."""
        raise NotImplementedError

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """u_{j+1} = u_j + step(e_j), projected on the torque limit (zeros before trial 1)."""
        if previous is None:
            return np.zeros((n_steps, nv))
        g = self.gains(trial - 1, nv)
        u_j = previous_feedforward(previous, g.kp, g.kd, n_steps, nv)
        e_j = stacked_error(previous)
        if self.linearize == "trial":
            change = self.step_along(previous, e_j, nv)
        else:
            change = self.step(self.model(previous), e_j, nv)
        u = self._project(u_j + change, nv)
        if self.model_iterations > 1:
            base = self._simulate(previous, u_j)
            for _ in range(self.model_iterations - 1):
                trial_u = self._simulate(previous, u)
                predicted = e_j + stacked_error(trial_u) - stacked_error(base)
                u = self._project(u + self.step_along(trial_u, predicted, nv), nv)
        return u

    def model_along(self, along: TrialResult) -> LiftedModel:
        """The lifted model G along the motion of the trial ``along``."""
        g = self.gains(0, self.robot.nv)
        return lift_trial(self.robot, along, kp=g.kp, kd=g.kd, torque_limit=self.torque_limit)

    def step_along(self, along: TrialResult, error: FloatArray, nv: int) -> FloatArray:
        """:meth:`step` on :meth:`model_along` (the norm-optimal law: in one pass)."""
        return self.step(self.model_along(along), error, nv)

    def _project(self, u: FloatArray, nv: int) -> FloatArray:
        limit = self._limit(nv)
        return u if limit is None else np.clip(u, -limit, limit)

    def _simulate(self, previous: TrialResult, u: FloatArray) -> TrialResult:
        """The model's trial under feedforward u (on qd at t = 0, no disturbance)."""
        g = self.gains(0, self.robot.nv)
        return simulate_trial(
            self.robot,
            self.trajectory,
            t=np.asarray(previous.t),
            kp=g.kp,
            kd=g.kd,
            feedforward=u,
            torque_limit=self.torque_limit,
        )

    def _weights(self) -> dict[str, Any]:
        return {
            "q_position": np.asarray(self.q_position, dtype=float).tolist(),
            "q_velocity": np.asarray(self.q_velocity, dtype=float).tolist(),
        }

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self._law,
            "name": self.name,
            "model": self.robot.name,
            "kp": np.asarray(self.kp, dtype=float).tolist(),
            "kd": np.asarray(self.kd, dtype=float).tolist(),
            **self._weights(),
            "linearize": self.linearize,
            "model_iterations": int(self.model_iterations),
            "torque_limit": None
            if self.torque_limit is None
            else np.asarray(self.torque_limit, dtype=float).tolist(),
        }


@dataclass(frozen=True, eq=False)
class NormOptimalLaw(ModelBasedLaw):
    """Norm-optimal ILC: ``u_{j+1} = u_j + (G^T Q G + R)^-1 G^T Q e_j`` (by Riccati).

    Takes the arguments of :class:`ModelBasedLaw`, and:

    Args:
        r: weight of the feedforward change per joint, scalar or (nv,) [1/(N m)^2], > 0;
            smaller learns faster (R -> 0 inverts G), larger is more cautious.
    """

    r: ArrayLike = 1e-12
    name: str = "norm-optimal"
    _law: ClassVar[str] = "norm-optimal-ilc"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_weight(self.r, "r", positive=True)

    def _check_step(self, nv: int) -> None:
        diagonal_weight(self.r, nv, "r", positive=True)

    def step(self, model: LiftedModel, error: FloatArray, nv: int) -> FloatArray:
        """(G^T Q G + R)^-1 G^T Q e by the Riccati recursion."""
        return norm_optimal_step(
            model, error, self.q_diag(nv), diagonal_weight(self.r, nv, "r", positive=True)
        )

    def step_along(self, along: TrialResult, error: FloatArray, nv: int) -> FloatArray:
        """The lift along ``along`` and the step in one pass (:func:`norm_optimal_update`)."""
        g = self.gains(0, nv)
        r = diagonal_weight(self.r, nv, "r", positive=True)
        limit = self.torque_limit
        q = self.q_diag(nv)
        return norm_optimal_update(
            self.robot, along, error, q, r, kp=g.kp, kd=g.kd, torque_limit=limit
        )[1]

    def _weights(self) -> dict[str, Any]:
        return {**super()._weights(), "r": np.asarray(self.r, dtype=float).tolist()}
