"""What the laws that learn from the lifted model of the trial share: :class:`ModelBasedLaw`.

Both :class:`~.norm_optimal.NormOptimalLaw` and :class:`~.gradient.GradientLaw` keep the
PD feedback (fixed gains Kp, Kd) and change the replayed feedforward by a step computed on
the lifted model G of the next trial (:mod:`pd_ilc.ilc.lifted`), linearised along qd once
(``linearize="desired"``) or along the previous trial's motion (``"trial"``), from the
error e = (e, e') per sample weighted per joint. Each law defines only its step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import (
    FloatArray,
    as_float_array,
    check_finite,
    check_one_of,
    positive_int,
)
from ...errors import ConfigError, ShapeError
from ...model.controller import JointController
from ...model.robot import RobotModel
from ...model.trajectory import Trajectory
from ...sim import TrialResult, simulate_trial
from ..identification import IdentificationSet, check_identification_set, identify
from ..lifted import LiftedModel, lift_desired, lift_trial
from .base import (
    TrialGains,
    check_gain,
    listed,
    measured_errors,
    previous_feedforward,
    trial_gains,
)

#: The linearisations a model-based law offers.
LINEARIZATIONS = ("desired", "trial")
#: When a law on the identified model fits it: before every update, or once after trial 0.
REFITS = ("every-trial", "first")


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


def check_weight(value: ArrayLike, name: str, *, positive: bool) -> None:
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


@dataclass(frozen=True, eq=False)
class ModelBasedLaw:
    """The shared part of the laws that learn from the lifted model (fixed PD gains).

    Subclasses set ``kind`` (their registry name: the default ``name`` and the ``"law"``
    of :meth:`describe`), give ``name`` its default and define :meth:`step`.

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
        controller: the arm's joint controller: with ``hold = "zoh"`` the law learns on
            the lifted model of the sampled loop and simulates it in its model iterations
            (:class:`~pd_ilc.model.controller.JointController`); None: the continuous PD.
        model_iterations: updates per trial. 1: one step on the lifted model. k > 1: k - 1
            more steps, each on the model simulated with the last candidate feedforward
            (the error predicted as ``e_j + e_model(u) - e_model(u_j)``, re-linearised
            along the model's motion): Newton's method on the model, which removes the
            nonlinearity of the first, large update (costs 2 model trials and one lifted
            model per extra step; the model starts on qd and has no disturbance).
        name: label in results.
        identify: learn on the arm identified from the trials instead of ``robot``: the
            parameters to fit (:class:`~pd_ilc.ilc.identification.IdentificationSet`: a
            payload, link bodies, joint friction) from the recorded trials before each
            update (:func:`~pd_ilc.ilc.identification.identify`), the law's model then the
            identified robot; None: ``robot`` itself. The plant stays what it is.
        refit: ``"every-trial"`` (fit again from every trial so far before each update) or
            ``"first"`` (fit once, from trial 0, and keep it).
    """

    kind: ClassVar[str]

    robot: RobotModel
    trajectory: Trajectory
    kp: ArrayLike
    kd: ArrayLike
    q_position: ArrayLike = 1.0
    q_velocity: ArrayLike = 1e-2
    linearize: str = "trial"
    torque_limit: ArrayLike | None = None
    model_iterations: int = 1
    name: str = ""
    controller: JointController | None = None
    identify: IdentificationSet | None = None
    refit: str = "every-trial"
    _cache: dict[tuple[int, float, float, int], LiftedModel] = field(
        default_factory=dict, init=False, repr=False
    )
    # The identified model: the trials seen, the current fit and which model each trial's
    # update used (mutable state of a run, like the lifted models' cache).
    _fits: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        check_gain(self.kp, "kp")
        check_gain(self.kd, "kd")
        for value, name in ((self.q_position, "q_position"), (self.q_velocity, "q_velocity")):
            check_weight(value, name, positive=False)
        positive_int(self.model_iterations, "model_iterations")
        check_one_of(self.linearize, LINEARIZATIONS, "linearize")
        check_one_of(self.refit, REFITS, "refit")
        if self.identify is not None and not isinstance(self.identify, IdentificationSet):
            raise ConfigError(
                "identify must be an IdentificationSet (e.g. IdentificationSet(payload="
                f"'tool0', friction=True)) or None, got {self.identify!r:.80}",
                name="identify",
                value=self.identify,
            )
        if self.controller is not None and not isinstance(self.controller, JointController):
            raise ConfigError(
                "controller must be a JointController (e.g. JointController(1000.0, "
                f'"zoh", 1)) or None, got {self.controller!r:.80}',
                name="controller",
                value=self.controller,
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
        trial_gains(self.kp, self.kd, nv)
        self.q_diag(nv)
        positive_int(self.model_iterations, "model_iterations")
        self._check_step(nv)
        self._limit(nv)
        if self.identify is not None:
            check_identification_set(self.robot, self.identify)

    def _check_step(self, nv: int) -> None:
        """Validate the law's own step settings (subclasses)."""

    def _limit(self, nv: int) -> FloatArray | None:
        if self.torque_limit is None:
            return None
        return diagonal_weight(self.torque_limit, nv, "torque_limit", positive=True)

    def gains(self, trial: int, nv: int) -> TrialGains:
        """The same gains in every trial (beta = 1)."""
        return trial_gains(self.kp, self.kd, nv)

    def model(self, previous: TrialResult) -> LiftedModel:
        """The lifted model G of the next trial (along qd, or along ``previous``)."""
        if self.linearize == "trial":
            return self.model_along(previous)
        g = self.gains(0, self.robot.nv)
        t = np.asarray(previous.t)
        key = (t.size, float(t[0]), float(t[-1]), int(self._fits.get("version", 0)))
        if key not in self._cache:
            self._cache[key] = lift_desired(
                self.model_robot, self.trajectory, t, kp=g.kp, kd=g.kd, controller=self.controller
            )
        return self._cache[key]

    @property
    def model_robot(self) -> RobotModel:
        """The robot the law learns on: ``robot``, or the one identified from the trials."""
        robot: RobotModel = self._fits.get("robot", self.robot)
        return robot

    def model_used(self, trial: int) -> dict[str, Any] | None:
        """Which model trial ``trial``'s update used (None: ``robot``, no identification)."""
        used: dict[str, Any] | None = self._fits.get("used", {}).get(trial)
        return used

    def _refit(self, trial: int, previous: TrialResult) -> None:
        """Identify the arm from the trials so far before trial ``trial``'s update."""
        if self.identify is None:
            return
        seen: dict[int, TrialResult] = self._fits.setdefault("seen", {})
        seen[trial - 1] = previous
        if self.refit == "every-trial" or "fit" not in self._fits:
            trials = [seen[k] for k in sorted(seen)]
            hold = "zoh" if previous.controller is not None else "continuous"
            fit = identify(self.robot, trials, self.identify, hold=hold)
            self._fits["fit"] = fit
            self._fits["robot"] = fit.robot_model(self.robot)
            self._fits["version"] = int(self._fits.get("version", 0)) + 1
            self._fits["from"] = sorted(seen)
        fit = self._fits["fit"]
        self._fits.setdefault("used", {})[trial] = {
            "identified": fit.summary(),
            "from_trials": list(self._fits["from"]),
        }

    def step(self, model: LiftedModel, error: FloatArray, nv: int) -> FloatArray:
        """The feedforward change (n_steps, nv) [N m] from the error (subclasses)."""
        raise NotImplementedError

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """u_{j+1} = u_j + step(e_j), projected on the torque limit (zeros before trial 1)."""
        if previous is None:
            return np.zeros((n_steps, nv))
        self._refit(trial, previous)
        u_j = previous_feedforward(previous, self.gains(trial - 1, nv), n_steps, nv)
        e_j = stacked_error(previous)
        if self.linearize == "trial":
            change = self.step_along(previous, e_j, nv)
        else:
            change = self.step(self.model(previous), e_j, nv)
        u = self._feasible(trial, previous, e_j, u_j, change, nv)
        if self.model_iterations > 1:
            base = self._simulate(previous, u_j)
            for _ in range(self.model_iterations - 1):
                trial_u = self._simulate(previous, u)
                predicted = e_j + stacked_error(trial_u) - stacked_error(base)
                change = self.step_along(trial_u, predicted, nv)
                u = self._feasible(trial, trial_u, predicted, u, change, nv)
        return u

    def _feasible(
        self,
        trial: int,
        along: TrialResult,
        error: FloatArray,
        command: FloatArray,
        change: FloatArray,
        nv: int,
    ) -> FloatArray:
        """The next command from the unconstrained change: clipped to the torque limit.

        Laws that keep the limits another way (constrained norm-optimal ILC) override it.
        """
        return self._project(command + change, nv)

    def model_along(self, along: TrialResult) -> LiftedModel:
        """The lifted model G along the motion of the trial ``along``."""
        g = self.gains(0, self.robot.nv)
        return lift_trial(
            self.model_robot,
            along,
            kp=g.kp,
            kd=g.kd,
            torque_limit=self.torque_limit,
            controller=self.controller,
        )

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
            self.model_robot,
            self.trajectory,
            t=np.asarray(previous.t),
            kp=g.kp,
            kd=g.kd,
            feedforward=u,
            torque_limit=self.torque_limit,
            controller=self.controller,
        )

    def _weights(self) -> dict[str, Any]:
        return {
            "q_position": listed(self.q_position),
            "q_velocity": listed(self.q_velocity),
        }

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {
            "law": self.kind,
            "name": self.name,
            "model": self.robot.name,
            "kp": listed(self.kp),
            "kd": listed(self.kd),
            **self._weights(),
            "linearize": self.linearize,
            "model_iterations": int(self.model_iterations),
            "torque_limit": None if self.torque_limit is None else listed(self.torque_limit),
            **({} if self.controller is None else {"controller": self.controller.describe()}),
            **({} if self.identify is None else self._identify_entry()),
        }

    def _identify_entry(self) -> dict[str, Any]:
        """What describe records of an identified model (only when one is asked for)."""
        assert self.identify is not None
        return {
            "identify": {
                "payload": self.identify.payload,
                "links": list(self.identify.links),
                "friction": self.identify.friction,
                "velocity_scale": self.identify.velocity_scale,
            },
            "refit": self.refit,
        }
