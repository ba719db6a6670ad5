"""Is the arm's sampled PD loop stable along qd? :func:`sampled_stability`, :func:`stable_beta`.

A joint controller at rate 1/h with a zero-order hold
(:class:`~pd_ilc.model.controller.JointController`) holds each tick's torque until the next
tick. Linearised at a point (qd, qd', tau) of the motion, with tau the inverse dynamics of
qd, the arm is ``x' = A x + B u`` on x = [dq, dq'] (deviations from qd), with

    A = [[0, I], [dq''/dq, dq''/dq']],   B = [0; M^-1]

from Pinocchio's ``computeABADerivatives`` (with joint friction, dq''/dq' gains
``-M^-1 diag(damping(qd'))``). Over one tick the hold makes this exact:
``expm([[A, B], [0, 0]] h) = [[Phi, Gamma], [0, I]]`` and ``x_{i+1} = Phi x_i + Gamma
u_{i-d}``, the torque read d ticks earlier (the controller's ``delay``). The PD closes
the loop with ``u_i = -K x_i``, ``K = [Kp, Kd]``; with a delay, the d torques still in the
delay line are states too, so the loop matrix is (2 nv + d nv) square.

The check asks every such frozen-time loop, at a few dozen points of the trial, for a
spectral radius below the bound ``exp(-min_decay h)``: every mode decays at least at
``min_decay`` [1/s] (by default 0.1 /s, a bound of 1 - 1e-4 at 1 kHz). The margin is a
rate rather than a fixed distance from 1 because the slowest mode of a PD loop sits near
``exp(-h Kp/Kd)``, within ``h Kp/Kd`` of 1 whatever the gains' scale.

It is a frozen-time check: each loop is the arm frozen at one point of the motion. Passing
it is necessary along the motion, not a proof that the time-varying loop is stable (a
loop whose frozen matrices are all stable may still grow if they change fast); failing
it at one point means that the sampled loop diverges near that posture.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_gain_matrix, frozen, positive_float
from ..errors import ConfigError, UnstableGainsError
from ..model.controller import JointController
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample

#: Points of the trial the check linearises at, by default.
DEFAULT_POINTS = 40

#: The slowest decay [1/s] every frozen-time mode must have, by default: the radius bound
#: is exp(-DEFAULT_MIN_DECAY h), 1 - 1e-4 at 1 kHz.
DEFAULT_MIN_DECAY = 0.1

#: Relative resolution of :func:`stable_beta`'s bisection.
BETA_TOLERANCE = 1e-3

#: The largest beta :func:`stable_beta` searches up to; a loop still stable there is
#: reported as stable for every beta (infinity).
BETA_SEARCH_LIMIT = 1e4


@dataclass(frozen=True)
class SampledLoop:
    """The arm's exactly discretised open loop over one tick, at points along qd.

    The gains do not enter Phi and Gamma, so one SampledLoop closes the loop for any Kp,
    Kd (:meth:`matrices`, :meth:`check`) at the cost of an eigenvalue problem per point.

    Attributes:
        t: (n_points,) times of the points [s].
        phi: (n_points, 2 nv, 2 nv) Phi = expm(A h), state over one tick.
        gamma: (n_points, 2 nv, nv) Gamma = int_0^h expm(A s) ds B, held torque over one
            tick [per N m].
        controller: the joint controller (rate, hold, delay).
    """

    t: FloatArray
    phi: FloatArray
    gamma: FloatArray
    controller: JointController

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.gamma.shape[2])

    def matrices(self, kp: ArrayLike, kd: ArrayLike) -> FloatArray:
        """The closed loop's matrices, (n_points, n, n) with n = (2 + delay) nv.

        The state is [x_i, u_{i-d}, ..., u_{i-1}]: ``x_{i+1} = Phi x_i + Gamma u_{i-d}``,
        the line shifts by one and takes ``u_i = -[Kp, Kd] x_i``.

        Args:
            kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
            kd: velocity gain, same forms [N m s/rad].
        """
        nv, d = self.nv, self.controller.delay
        k = np.hstack([as_gain_matrix(kp, nv, "kp"), as_gain_matrix(kd, nv, "kd")])
        n_x = 2 * nv
        size = n_x + d * nv
        out = np.zeros((self.t.size, size, size))
        if d == 0:
            out[:] = self.phi - self.gamma @ k
            return out
        out[:, :n_x, :n_x] = self.phi
        out[:, :n_x, n_x : n_x + nv] = self.gamma  # the oldest torque in the line acts
        for slot in range(d - 1):  # the line moves up by one
            row, col = n_x + slot * nv, n_x + (slot + 1) * nv
            out[:, row : row + nv, col : col + nv] = np.eye(nv)
        out[:, n_x + (d - 1) * nv :, :n_x] = -k  # the newest torque, read now
        return out

    def check(
        self, kp: ArrayLike, kd: ArrayLike, *, min_decay: float = DEFAULT_MIN_DECAY
    ) -> SampledStability:
        """The frozen-time check of the loop closed with Kp, Kd (see the module).

        Args:
            kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
            kd: velocity gain, same forms [N m s/rad].
            min_decay: the slowest decay [1/s] a mode may have (>= 0).
        """
        rate = _min_decay(min_decay)
        matrices = self.matrices(kp, kd)
        eigenvalues, vectors = np.linalg.eig(matrices)
        moduli = np.abs(eigenvalues)
        radius = moduli.max(axis=1)
        worst = int(np.argmax(radius))
        which = int(np.argmax(moduli[worst]))
        mode = vectors[worst, : self.nv, which]  # its joint positions
        scale = mode[np.argmax(np.abs(mode))]
        if abs(scale) > 0:
            mode = mode / scale
        return SampledStability(
            t=frozen(self.t.copy()),
            radius=frozen(radius),
            bound=math.exp(-rate * self.controller.period),
            worst_eigenvalue=complex(eigenvalues[worst, which]),
            worst_mode=frozen(np.asarray(mode, dtype=np.complex128)),
            controller=self.controller,
            min_decay=rate,
        )


@dataclass(frozen=True)
class SampledStability:
    """The frozen-time check of a sampled PD loop along qd (arrays read-only).

    Attributes:
        t: (n_points,) times of the points checked [s].
        radius: (n_points,) spectral radius of the closed loop over one tick at each.
        bound: the radius every point must stay below, exp(-min_decay h).
        worst_eigenvalue: the eigenvalue of largest modulus over all the points.
        worst_mode: (nv,) the joint-position part of its eigenvector, scaled so that its
            largest entry is 1 (which joints move in the mode that grows).
        controller: the controller checked.
        min_decay: the slowest decay [1/s] allowed.
    """

    t: FloatArray
    radius: FloatArray
    bound: float
    worst_eigenvalue: complex
    worst_mode: np.ndarray
    controller: JointController
    min_decay: float

    @property
    def worst(self) -> int:
        """The index of the point of largest radius."""
        return int(np.argmax(self.radius))

    @property
    def worst_t(self) -> float:
        """The time of the point of largest radius [s]."""
        return float(self.t[self.worst])

    @property
    def max_radius(self) -> float:
        """The largest radius over the points."""
        return float(self.radius[self.worst])

    @property
    def stable(self) -> bool:
        """The verdict: every point's radius is below :attr:`bound`."""
        return self.max_radius < self.bound

    def describe(self) -> dict[str, object]:
        """JSON-able summary: the verdict, the worst point and its mode."""
        return {
            "stable": self.stable,
            "max_radius": self.max_radius,
            "bound": self.bound,
            "worst_t": self.worst_t,
            "worst_mode": np.abs(self.worst_mode).tolist(),
            "min_decay": self.min_decay,
            "controller": self.controller.describe(),
            "note": "frozen-time check: necessary along the motion, not a proof of stability "
            "of the time-varying loop",
        }


def _min_decay(value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ConfigError(
            f"min_decay = {value!r} must be a rate >= 0 [1/s], e.g. {DEFAULT_MIN_DECAY}",
            name="min_decay",
            value=value,
        )
    if not math.isfinite(value):
        raise ConfigError(
            f"min_decay = {value!r} must be finite [1/s]", name="min_decay", value=value
        )
    return float(value)


def _sampled(controller: JointController) -> JointController:
    if not isinstance(controller, JointController) or not controller.sampled:
        raise ConfigError(
            "the sampled stability check needs a sampled controller, e.g. "
            f'JointController(1000.0, "zoh", 0), got {controller!r}',
            name="controller",
            value=controller,
        )
    return controller


def sampled_loop(
    robot: RobotModel,
    trajectory: Trajectory,
    controller: JointController,
    duration: float,
    *,
    n_points: int = DEFAULT_POINTS,
) -> SampledLoop:
    """Linearise the arm at ``n_points`` evenly spaced points of [0, duration] and discretise.

    Args:
        robot: the arm (its rigid-body dynamics: Pinocchio's ABA).
        trajectory: qd(t).
        controller: a ``hold = "zoh"`` controller (its period h and delay).
        duration: the trial's length [s].
        n_points: how many points (>= 1), ends included.

    Raises:
        ConfigError: a continuous controller, a non-positive duration or number of points.
    """
    from scipy.linalg import expm

    controller = _sampled(controller)
    length = positive_float(duration, "duration")
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 1:
        raise ConfigError(
            f"n_points = {n_points!r} must be a whole number >= 1, e.g. {DEFAULT_POINTS}",
            name="n_points",
            value=n_points,
        )
    t = np.linspace(0.0, length, n_points)
    ref = sample(trajectory, t, nv=robot.nv)
    model, data = robot.model, robot.model.createData()
    nv, h = robot.nv, controller.period
    phi = np.empty((n_points, 2 * nv, 2 * nv))
    gamma = np.empty((n_points, 2 * nv, nv))
    block = np.zeros((3 * nv, 3 * nv))
    block[:nv, nv : 2 * nv] = np.eye(nv)
    for k in range(n_points):
        q = robot.configuration(ref.q[k])
        tau = pin.rnea(model, data, q, ref.dq[k], ref.ddq[k])
        ddq_dq, ddq_dv, minv = pin.computeABADerivatives(model, data, q, ref.dq[k], tau)
        # Pinocchio may fill only the upper triangle of M^-1.
        m = np.asarray(minv)
        m = np.triu(m) + np.triu(m, 1).T
        block[nv : 2 * nv, :nv] = ddq_dq
        block[nv : 2 * nv, nv : 2 * nv] = ddq_dv
        if robot.friction is not None:
            # The applied torque is rnea - tau_f, so ABA sees rnea; tau_f(q') damps q'.
            block[nv : 2 * nv, nv : 2 * nv] -= m * robot.friction.damping(ref.dq[k])
        block[nv : 2 * nv, 2 * nv :] = m
        discrete = expm(block * h)
        phi[k] = discrete[: 2 * nv, : 2 * nv]
        gamma[k] = discrete[: 2 * nv, 2 * nv :]
    return SampledLoop(t=frozen(t), phi=frozen(phi), gamma=frozen(gamma), controller=controller)


def sampled_stability(
    robot: RobotModel,
    trajectory: Trajectory,
    controller: JointController,
    kp: ArrayLike,
    kd: ArrayLike,
    duration: float,
    *,
    n_points: int = DEFAULT_POINTS,
    min_decay: float = DEFAULT_MIN_DECAY,
) -> SampledStability:
    """The frozen-time check of the sampled PD loop with gains Kp, Kd along qd.

    Every point's spectral radius must be below exp(-min_decay h) (see the module). A
    frozen-time check: necessary along the motion, not a proof for the time-varying loop.

    Args:
        robot: the arm.
        trajectory: qd(t).
        controller: a ``hold = "zoh"`` controller.
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        duration: the trial's length [s].
        n_points: points of [0, duration] checked.
        min_decay: the slowest decay [1/s] a mode may have.
    """
    loop = sampled_loop(robot, trajectory, controller, duration, n_points=n_points)
    return loop.check(kp, kd, min_decay=min_decay)


def _largest_passing(
    loop: SampledLoop, kp0: FloatArray, kd0: FloatArray, lo: float, hi: float, min_decay: float
) -> float:
    """Bisection between a passing ``lo`` and a failing ``hi`` (relative BETA_TOLERANCE)."""
    while hi - lo > BETA_TOLERANCE * lo:
        mid = 0.5 * (lo + hi)
        if loop.check(mid * kp0, mid * kd0, min_decay=min_decay).stable:
            lo = mid
        else:
            hi = mid
    return lo


def stable_beta(
    loop: SampledLoop,
    kp0: ArrayLike,
    kd0: ArrayLike,
    *,
    min_decay: float = DEFAULT_MIN_DECAY,
) -> float:
    """The largest beta >= 1 whose gains beta Kp0, beta Kd0 pass :meth:`SampledLoop.check`.

    Found by bisection (relative resolution :data:`BETA_TOLERANCE`) between beta = 1 and
    the first failing beta of 2, 4, 8, ...; it assumes that the loops pass from 1 up to
    that beta (the radius grows with the gains once the hold dominates). Infinity when
    beta = :data:`BETA_SEARCH_LIMIT` still passes. A frozen-time check: the loop's
    stability is necessary, not proven, below the returned beta.

    Args:
        loop: the arm's sampled open loop along qd (:func:`sampled_loop`).
        kp0: base position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd0: base velocity gain, same forms [N m s/rad].
        min_decay: the slowest decay [1/s] a mode may have.

    Raises:
        UnstableGainsError: beta = 1 already fails; the message says by which factor to
            lower Kp0 and Kd0 (its ``scale`` attribute: the largest passing scale < 1, or
            0 when none of 1/2, 1/4, ... down to 1e-4 passes).
    """
    nv = loop.nv
    kp = as_gain_matrix(kp0, nv, "kp0")
    kd = as_gain_matrix(kd0, nv, "kd0")
    base = loop.check(kp, kd, min_decay=min_decay)
    if not base.stable:
        scale = 0.5
        while scale > 1e-4 and not loop.check(scale * kp, scale * kd, min_decay=min_decay).stable:
            scale *= 0.5
        if scale > 1e-4:
            scale = _largest_passing(loop, kp, kd, scale, 2.0 * scale, min_decay)
            advice = (
                f"lower Kp0 and Kd0 by a factor of {1.0 / scale:.3g} (to {scale:.3g} times "
                "theirs) or less"
            )
        else:
            scale = 0.0
            advice = (
                "Kp0 and Kd0 scaled by 1/2, 1/4, ... down to 1e-4 fail too, so lowering the "
                "gains alone does not help; check the controller's rate and delay, the arm "
                "and qd"
            )
        c = loop.controller
        raise UnstableGainsError(
            f"no beta >= 1 keeps the sampled loop stable ({c.frequency:g} Hz, delay "
            f"{c.delay} ticks): at beta = 1 its spectral radius reaches {base.max_radius:.6g} "
            f"at t = {base.worst_t:.3g} s, above the bound {base.bound:.6g} (modes decaying "
            f"at {base.min_decay:g} /s at least); {advice}",
            scale=scale,
            radius=base.max_radius,
        )
    hi = 2.0
    while loop.check(hi * kp, hi * kd, min_decay=min_decay).stable:
        if hi >= BETA_SEARCH_LIMIT:
            return math.inf
        hi *= 2.0
    return _largest_passing(loop, kp, kd, hi / 2.0, hi, min_decay)


class UnstableGainsWarning(UserWarning):
    """A simulation runs a trial whose sampled loop fails the frozen-time check.

    Simulating an unstable loop is legitimate (to see how it grows); the warning says which
    trial, with the facts a refused session command names.
    """


def describe_mode(stability: SampledStability, joint_names: Sequence[str]) -> str:
    """The growing mode's joints, largest first: ``"elbow_joint 1, shoulder_lift_joint 0.62"``.

    Joints whose share of the mode's positions (largest 1) is below 0.1 are left out.
    """
    share = np.abs(stability.worst_mode)
    order = [int(i) for i in np.argsort(-share, kind="stable") if share[i] >= 0.1]
    return ", ".join(f"{joint_names[i]} {share[i]:.2g}" for i in order)


def check_trial_gains(
    loop: SampledLoop,
    kp: ArrayLike,
    kd: ArrayLike,
    *,
    trial: int,
    beta: float,
    joint_names: Sequence[str],
    min_decay: float = DEFAULT_MIN_DECAY,
) -> SampledStability:
    """Trial ``trial``'s gains beta Kp0, beta Kd0 through :meth:`SampledLoop.check`.

    Args:
        loop: the arm's sampled open loop along qd (:func:`sampled_loop`).
        kp: the trial's position gain (nv, nv) [N m/rad].
        kd: its velocity gain [N m s/rad].
        trial: the trial index (for the message).
        beta: its gain scale; the base gains are kp / beta, kd / beta.
        joint_names: (nv,) the joints (the growing mode is named by them).
        min_decay: the slowest decay [1/s] a mode may have.

    Returns:
        The check (stable).

    Raises:
        UnstableGainsError: the loop fails the check; the message names the trial, beta,
            the radius, the joint-space mode that grows and the largest stable beta for
            the same base gains (its ``beta_max``), or how much to lower them when even
            beta = 1 fails.
    """
    stability = loop.check(kp, kd, min_decay=min_decay)
    if stability.stable:
        return stability
    base = float(beta) if beta > 0 else 1.0
    kp0 = np.asarray(kp, dtype=np.float64) / base
    kd0 = np.asarray(kd, dtype=np.float64) / base
    try:
        largest = stable_beta(loop, kp0, kd0, min_decay=min_decay)
        advice = (
            f"the largest stable beta for these base gains is {largest:.4g} (cap the schedule "
            f'there: beta_max = "stable" or beta_max = {math.floor(largest * 100) / 100:g})'
        )
    except UnstableGainsError as exc:
        largest = 0.0
        advice = f"no beta >= 1 is stable for these base gains: {exc}"
    c = loop.controller
    raise UnstableGainsError(
        f"trial {trial}'s gains (beta = {beta:g}) fail the sampled loop's stability check "
        f"({c.frequency:g} Hz, zoh, a delay of {c.delay} tick{'' if c.delay == 1 else 's'}): "
        "its spectral radius reaches "
        f"{stability.max_radius:.6g} at t = {stability.worst_t:.3g} s, above the bound "
        f"{stability.bound:.6g} (every mode decaying at {stability.min_decay:g} /s at least); "
        f"the mode that grows moves {describe_mode(stability, joint_names)}; {advice}. "
        "A frozen-time check: necessary along the motion, not a proof for the time-varying "
        "loop",
        scale=largest / base,
        radius=stability.max_radius,
        trial=trial,
        beta=float(beta),
        beta_max=largest,
    )


__all__ = [
    "BETA_TOLERANCE",
    "DEFAULT_MIN_DECAY",
    "DEFAULT_POINTS",
    "SampledLoop",
    "SampledStability",
    "UnstableGainsWarning",
    "check_trial_gains",
    "describe_mode",
    "sampled_loop",
    "sampled_stability",
    "stable_beta",
]
