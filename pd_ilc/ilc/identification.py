"""Identification from recorded trials: a payload, link bodies and joint friction.

Every trial pd-ilc stores holds what identification needs: the joint angles q, speeds q'
and the applied torque tau on the time grid. The rigid-body torque is linear in the
inertial parameters (Pinocchio's joint-torque regressor Y(q, q', q''), ten columns per
body) and the friction torque linear in its coefficients, so the torque the URDF misses is

    tau - RNEA_urdf(q, q', q'') = Y_body(q, q', q'') d_pi + diag(q') b + diag(tanh(q'/v_s)) c

with ``d_pi`` what the chosen bodies add to the URDF's (a payload's own ten parameters, a
link body's change), ``b`` the viscous and ``c`` the Coulomb coefficients of
:class:`~pd_ilc.model.friction.JointFriction` (the plant's friction torque is
``-(b q' + c tanh(q'/v_s))``, which the motors overcome). :func:`identify` solves it by
least squares, in four steps:

1. **Differentiation.** One zero-phase filter G takes every signal: the cubic
   Savitzky-Golay differentiator (:func:`scipy.signal.savgol_filter`, ``deriv=1``) applied
   to the signal's integral. So q'' = G(q'), and the torque, q' and the Coulomb column
   tanh(q'/v_s) pass through the same filter, which keeps the equations (linear in q'')
   true after filtering; nothing is delayed against the torque. The window is the
   shortest whose smoothing has a -3 dB bandwidth of at most ``bandwidth`` [Hz] (default
   :data:`DEFAULT_BANDWIDTH`, the bandwidth reported). A torque recorded by a sampled
   controller (``hold = "zoh"``: row k acts over [t_k, t_k+1)) is integrated as the
   staircase it is, exactly; read as samples, it would lead the motion by half a step, a
   bias of tau' dt / 2 that correlates with q' (the viscous column). The filters' edges
   are dropped, and the samples decimated to twice the bandwidth (the Nyquist rate of
   what the filter lets through).
2. **Instrumental-variable least squares.** The differentiated noise of q' enters the
   regressor and the torque residual together (through the arm's inertia), which biases
   ordinary least squares; the instruments, the same regressor through a differentiator
   :data:`INSTRUMENT_WINDOWS` times longer, are nearly free of it. The covariance of the
   estimate is a sandwich (Newey-West) estimate over the residuals, which stay correlated
   over the filter's memory.
3. **Physical consistency.** Each identified body (a payload; a link body with the URDF's
   part) must have a positive definite pseudo-inertia (positive mass, positive definite
   inertia, the triangle inequalities), and friction must be >= 0. An estimate that is
   consistent is kept. Otherwise the fit is solved again over the consistent set: each
   body in Pinocchio's log-Cholesky parameters (:class:`pinocchio.LogCholeskyParameters`,
   consistent for every value) and friction bounded at 0, minimising the residual
   (through the triangular factor of the least-squares problem, so without revisiting
   the samples). A constrained fit is chosen over a projection because the projection
   (the nearest consistent parameters) ignores which directions the data determine
   well; the constrained fit moves the estimate along the poorly determined ones. A
   small payload's rotational inertia is the usual case: it is barely excited, and its
   estimate often falls just outside the consistent set. The standard deviations stay
   those of the unconstrained estimate.
4. **Report.** Per trial: the RMS torque residual per joint, the condition number of the
   trial's regressor (columns scaled to unit norm) and the parameters its motion cannot
   excite.

Refused, before anything is stored (:class:`~pd_ilc.errors.IdentificationError`): a
parameter set the trials cannot identify (rank-deficient; the message names the
parameters and why), too few samples, a trial that diverged (non-finite values), an
estimate of negative friction beyond its uncertainty; an unknown frame or link is a
:class:`~pd_ilc.errors.RobotModelError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._arguments import check_argument
from .._validation import FloatArray, check_one_of, positive_float
from ..errors import ConfigError, IdentificationError, RobotModelError
from ..model.friction import VELOCITY_SCALE, JointFriction
from ..model.robot import RobotModel
from ..sim.result import TrialResult
from ._consistency import (
    consistent,
    pseudo_inertia_eigenvalues,
)
from ._differentiator import filter_at, integral, savgol, savgol_window
from .history import TrialRecord
from .identified import (
    INERTIAL_NAMES,
    FrictionEstimate,
    Identification,
    InertialEstimate,
    TrialFit,
    parameter_names,
)

#: Default -3 dB bandwidth of the differentiator [Hz]: well above a trial's motion and
#: its PD loop (a few Hz), well below a 1 kHz grid's Nyquist frequency.
DEFAULT_BANDWIDTH = 40.0
#: Singular values of the scaled regressor below this fraction of the largest: the
#: parameter set is rank-deficient (a combination of the parameters would need a million
#: times the torque of the best-determined one to show).
RANK_TOLERANCE = 1e-6
#: Below this fraction of the largest: directions a trial's motion barely excites.
WEAK_EXCITATION = 1e-3
#: A parameter counts as part of a weak or null direction when its component is above this.
DIRECTION_SHARE = 0.1
#: The instruments' differentiator is this many times longer than the fit's.
INSTRUMENT_WINDOWS = 4
#: Equations (samples x joints) needed per identified parameter.
EQUATIONS_PER_PARAMETER = 5
#: How a recorded torque row is read: the torque at t_k, or held over [t_k, t_k+1).
HOLDS = ("continuous", "zoh")


@dataclass(frozen=True)
class IdentificationSet:
    """Which parameters to identify.

    Attributes:
        payload: a frame carrying a payload the URDF lacks (its mass, centre of mass and
            inertia: ten parameters), or None.
        links: links (URDF link names, or the joints that move them) whose bodies' ten
            parameters are identified (as changes from the URDF's).
        friction: identify viscous and Coulomb friction per joint.
        velocity_scale: the Coulomb part's regularisation velocity v_s [rad/s].
    """

    payload: str | None = None
    links: tuple[str, ...] = ()
    friction: bool = False
    velocity_scale: float = VELOCITY_SCALE

    def __post_init__(self) -> None:
        if self.payload is not None and not isinstance(self.payload, str):
            raise ConfigError(
                f"payload must be a frame name or None, got {self.payload!r}",
                name="payload",
                value=self.payload,
            )
        if isinstance(self.links, str):
            object.__setattr__(self, "links", (self.links,))
        links = tuple(self.links)
        if not all(isinstance(link, str) for link in links):
            raise ConfigError(
                f"links must be link names, got {list(links)!r}", name="links", value=links
            )
        if len(set(links)) != len(links):
            raise ConfigError(
                f"links {list(links)} names a link twice; name each once",
                name="links",
                value=links,
            )
        object.__setattr__(self, "links", links)
        if not isinstance(self.friction, bool):
            raise ConfigError(
                f"friction must be True or False, got {self.friction!r}",
                name="friction",
                value=self.friction,
            )
        object.__setattr__(
            self, "velocity_scale", positive_float(self.velocity_scale, "velocity_scale")
        )
        if self.payload is None and not links and not self.friction:
            raise ConfigError(
                "the parameter set is empty; choose a payload frame, links or friction "
                "(e.g. IdentificationSet(payload='tool0', friction=True))",
                name="parameters",
                value=None,
            )


@dataclass(frozen=True)
class _Body:
    """One identified body: its columns in the regressor and its URDF part."""

    kind: str
    name: str
    joint: int
    transform: FloatArray  # (10, 10): the body's parameters -> its joint body's
    urdf: FloatArray  # (10,) the URDF's part (zero for a payload)


def identify(
    robot: RobotModel,
    trials: TrialResult | TrialRecord | Sequence[TrialResult | TrialRecord],
    parameters: IdentificationSet,
    *,
    hold: str = "continuous",
    bandwidth: float = DEFAULT_BANDWIDTH,
) -> Identification:
    """Identify a payload, link bodies and friction from recorded trials.

    The q and q' used are what a logger has: the recorded ones plus the trial's
    measurement noise where it holds one (``q_noise``, ``dq_noise``).

    Args:
        robot: the nominal robot (the URDF); the trials' joints.
        trials: one trial or several (:class:`~pd_ilc.sim.result.TrialResult`, or
            :class:`~pd_ilc.ilc.history.TrialRecord` whose index names it in the report),
            each on a uniform grid.
        parameters: what to identify.
        hold: ``"continuous"`` (the torque row k is the torque at t_k: a logged torque, a
            continuous PD) or ``"zoh"`` (row k acts over [t_k, t_k+1): a sampled
            controller's, as pd-ilc's sampled loop records it).
        bandwidth: the differentiator's -3 dB bandwidth [Hz].

    Returns:
        The :class:`~pd_ilc.ilc.identified.Identification`.

    Raises:
        RobotModelError: a frame or link the robot does not have (the message lists them).
        IdentificationError: a rank-deficient set (the parameters named, and why), too
            few samples, a diverged trial, negative friction beyond its uncertainty.
        ConfigError: a bad hold or bandwidth, trials of another robot.
    """
    check_argument(robot, "robot")
    check_one_of(hold, HOLDS, "hold")
    bandwidth = positive_float(bandwidth, "bandwidth")
    if not isinstance(parameters, IdentificationSet):
        raise ConfigError(
            f"parameters must be a IdentificationSet, got {parameters!r}",
            name="parameters",
            value=parameters,
        )
    records = _records(trials)
    bodies = _bodies(robot, parameters)
    names = _names(robot, bodies, parameters.friction)
    data = robot.model.createData()
    blocks = []
    filters = []
    for position, (index, result) in enumerate(records):
        samples, reference, differentiator, step = _samples(
            robot, result, position, hold, bandwidth, parameters.velocity_scale
        )
        filters.append((*differentiator, step))
        rows, rhs = _equations(robot, data, samples, bodies, parameters)
        instruments, _ = _equations(robot, data, reference, bodies, parameters, with_rhs=False)
        blocks.append(_Block(index, rows, rhs, instruments))
    # Trials on different grids get different windows; the report gives the first's.
    return _fit(robot, blocks, bodies, names, parameters, filters[0], hold)


# -- inputs ---------------------------------------------------------------------------------


def _records(
    trials: TrialResult | TrialRecord | Sequence[TrialResult | TrialRecord],
) -> list[tuple[int, TrialResult]]:
    items = [trials] if isinstance(trials, (TrialResult, TrialRecord)) else list(trials)
    if not items:
        raise IdentificationError("no trial to identify from; give at least one trial")
    out = []
    for position, item in enumerate(items):
        if isinstance(item, TrialRecord):
            out.append((item.index, item.result))
        elif isinstance(item, TrialResult):
            out.append((position, item))
        else:
            raise ConfigError(
                f"trial {position} is a {type(item).__name__}, not a TrialResult or a TrialRecord",
                name="trials",
                value=item,
            )
    return out


def _joint_of(robot: RobotModel, name: str, what: str) -> int:
    """The joint whose body a frame (or a joint name) belongs to."""
    model = robot.model
    if model.existFrame(name):
        joint = int(model.frames[model.getFrameId(name)].parentJoint)
    elif model.existJointName(name):
        joint = int(model.getJointId(name))
    else:
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise RobotModelError(
            f"robot {robot.name} has no {what} {name!r}; its links (body frames) are "
            f"{bodies}, its joints {list(robot.joint_names)}",
            source=robot.source,
        )
    if joint == 0:
        raise RobotModelError(
            f"{what} {name!r} of robot {robot.name} is fixed to the world: it loads no joint, "
            "so the trials cannot identify it; choose a frame on a moving link",
            source=robot.source,
        )
    return joint


def check_identification_set(robot: RobotModel, parameters: IdentificationSet) -> None:
    """Check that ``robot`` has the frames and links ``parameters`` names, before any fit.

    Raises:
        RobotModelError: a frame or link the robot does not have (the message lists them).
        IdentificationError: a payload and a link on the same body (rank-deficient).
    """
    _bodies(robot, parameters)


def _bodies(robot: RobotModel, parameters: IdentificationSet) -> list[_Body]:
    model = robot.model
    bodies = []
    if parameters.payload is not None:
        joint = _joint_of(robot, parameters.payload, "frame")
        placement = model.frames[model.getFrameId(parameters.payload)].placement
        bodies.append(
            _Body("payload", parameters.payload, joint, placement_map(placement), np.zeros(10))
        )
    for link in parameters.links:
        joint = _joint_of(robot, link, "link")
        urdf = np.array(model.inertias[joint].toDynamicParameters())
        bodies.append(_Body("link", link, joint, np.eye(10), urdf))
    seen: dict[int, str] = {}
    for body in bodies:
        if body.joint in seen:
            raise IdentificationError(
                f"{seen[body.joint]} and {body.kind} {body.name!r} are on the same body (the "
                f"one joint {model.names[body.joint]!r} moves): their parameters reach the "
                "torques through the same ten regressor columns, so no motion can tell them "
                "apart (rank-deficient); identify one of them",
                parameters=tuple(parameter_names(body.name)),
            )
        seen[body.joint] = f"{body.kind} {body.name!r}"
    return bodies


def _names(robot: RobotModel, bodies: Sequence[_Body], friction: bool) -> list[str]:
    names = []
    for body in bodies:
        names += parameter_names("payload" if body.kind == "payload" else body.name)
    if friction:
        names += [f"{j}.viscous" for j in robot.joint_names]
        names += [f"{j}.coulomb" for j in robot.joint_names]
    return names


def placement_map(placement: pin.SE3) -> FloatArray:
    """The (10, 10) matrix taking a body's parameters in a frame to its joint's frame.

    Pinocchio's ``placement.act(inertia)`` as a linear map of the dynamic parameters
    (mass, first moment, inertia about the origin): with R, p the frame's rotation and
    origin in the joint frame, m' = m, h' = R h + m p and
    I' = R I R^T + 2 (p . R h) 1 - R h p^T - p (R h)^T + m (|p|^2 1 - p p^T).
    """
    rotation, p = np.array(placement.rotation), np.array(placement.translation)
    out = np.zeros((10, 10))
    for k in range(10):
        e = np.zeros(10)
        e[k] = 1.0
        m, h = e[0], e[1:4]
        inertia = np.array([[e[4], e[5], e[7]], [e[5], e[6], e[8]], [e[7], e[8], e[9]]])
        rh = rotation @ h
        moved = (
            rotation @ inertia @ rotation.T
            + 2.0 * float(p @ rh) * np.eye(3)
            - np.outer(rh, p)
            - np.outer(p, rh)
            + m * (float(p @ p) * np.eye(3) - np.outer(p, p))
        )
        out[:, k] = [m, *(rh + m * p), *moved[np.triu_indices(3)][[0, 1, 3, 2, 4, 5]]]
    return out


@dataclass(frozen=True)
class _Samples:
    """A trial's filtered signals at the samples the fit uses: each (n, nv)."""

    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    tau: FloatArray
    tanh: FloatArray  # G(tanh(q'/v_s)), the Coulomb columns


def _samples(
    robot: RobotModel,
    result: TrialResult,
    position: int,
    hold: str,
    bandwidth: float,
    velocity_scale: float,
) -> tuple[_Samples, _Samples, tuple[int, float], int]:
    """Filter and differentiate one trial.

    Returns:
        Its samples, those of its reference motion, the filter's window and bandwidth, and
        the decimation step.
    """
    nv = robot.nv
    t = np.asarray(result.t)
    q = np.array(result.q) + (0.0 if result.q_noise is None else result.q_noise)
    dq = np.array(result.dq) + (0.0 if result.dq_noise is None else result.dq_noise)
    tau = np.array(result.torque)
    if q.ndim != 2 or q.shape[1] != nv:
        raise ConfigError(
            f"trial {position} has {q.shape[-1]} joints, robot {robot.name} has {nv}; "
            "identify with the robot the trials were recorded on",
            name="trials",
            value=q.shape,
        )
    for name, series in (("q", q), ("dq", dq), ("torque", tau)):
        bad = ~np.isfinite(series)
        if bad.any():
            k, j = (int(i) for i in np.argwhere(bad)[0])
            raise IdentificationError(
                f"trial {position} diverged: its {name}[{k}, {j}] (joint "
                f"{robot.joint_names[j]}) is {series[k, j]} at t = {t[k]:g} s; identify from "
                "trials that completed",
                trial=position,
            )
    steps = np.diff(t)
    dt = float(steps.mean()) if steps.size else 0.0
    window = savgol_window(bandwidth, dt) if dt > 0 else (0, 0.0)
    if t.size < 2 or dt <= 0:
        raise IdentificationError(
            f"trial {position} has {t.size} samples on its grid; give a recorded trial",
            trial=position,
        )
    if np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise ConfigError(
            f"trial {position} is not on a uniform grid (steps {steps.min():g} to "
            f"{steps.max():g} s); identification differentiates on a uniform grid",
            name="trials",
            value=position,
        )
    # Every signal goes through one filter G, the differentiator applied to the signal's
    # integral: q'' = G(q') is the derivative of q', and G(tau) is the torque through the
    # same filter, so that the equations, linear in q'', still hold after filtering.
    if hold == "zoh":  # the integral of the held torque, exact at the ticks
        torque_integral = np.vstack([np.zeros((1, nv)), np.cumsum(tau[:-1], axis=0) * dt])
    else:
        torque_integral = integral(tau, dt)
    # The instruments' differentiator: INSTRUMENT_WINDOWS times longer, so its q'' holds
    # little of the differentiated noise (which grows with the bandwidth cubed).
    wide = INSTRUMENT_WINDOWS * window[0] + (INSTRUMENT_WINDOWS + 1) % 2
    if t.size < wide + 2 * window[0]:
        raise IdentificationError(
            f"trial {position} has {t.size} samples; at {bandwidth:g} Hz the "
            f"differentiator's window is {window[0]} samples and its instruments' "
            f"{wide}: identification needs at least {wide + 2 * window[0]}; give a longer "
            "trial or a higher bandwidth",
            trial=position,
        )
    step = max(1, int(np.floor(1.0 / (2.0 * window[1] * dt))))
    used = np.arange(wide // 2 + 1, t.size - wide // 2 - 1, step)
    # What G takes, side by side: q' (for q''), and the integrals of q', tau, tanh(q'/v_s).
    differentiated = np.hstack(
        [dq, integral(dq, dt), torque_integral, integral(np.tanh(dq / velocity_scale), dt)]
    )

    def signals(size: int) -> _Samples:
        smooth, derivative = savgol(size, dt)
        ddq, speed, torque, tanh = np.split(filter_at(differentiated, derivative, used), 4, axis=1)
        return _Samples(q=filter_at(q, smooth, used), dq=speed, ddq=ddq, tau=torque, tanh=tanh)

    return signals(window[0]), signals(wide), window, step


def _equations(
    robot: RobotModel,
    data: pin.Data,
    samples: _Samples,
    bodies: Sequence[_Body],
    parameters: IdentificationSet,
    *,
    with_rhs: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """The rows A (n nv, p) and right-hand side b (n nv,) of one trial's samples.

    Without ``with_rhs`` the right-hand side is left zero (the instruments need none).
    """
    model, nv = robot.model, robot.nv
    n = samples.q.shape[0]
    n_params = 10 * len(bodies) + (2 * nv if parameters.friction else 0)
    rows = np.zeros((n, nv, n_params))
    rhs = np.zeros((n, nv))
    columns = [slice(10 * (body.joint - 1), 10 * body.joint) for body in bodies]
    joint_columns = np.zeros((n, nv, 10 * len(bodies)))
    configs = samples.q if robot.nq == nv else [robot.configuration(q) for q in samples.q]
    # The URDF's torque is its regressor times its parameters, plus the rotors' armature
    # (as pin.rnea has it): RNEA without a second pass over the tree.
    urdf = np.concatenate(
        [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
    )
    armature = np.asarray(model.armature)
    for k in range(n):
        v, a = samples.dq[k], samples.ddq[k]
        regressor = pin.computeJointTorqueRegressor(model, data, configs[k], v, a)
        for i, part in enumerate(columns):
            joint_columns[k, :, 10 * i : 10 * (i + 1)] = regressor[:, part]
        if with_rhs:
            rhs[k] = samples.tau[k] - regressor @ urdf - armature * a
    for i, body in enumerate(bodies):  # the joint body's parameters -> the chosen body's
        part = slice(10 * i, 10 * (i + 1))
        rows[:, :, part] = np.einsum("kjc,cb->kjb", joint_columns[:, :, part], body.transform)
    if parameters.friction:
        first = 10 * len(bodies)
        diagonal = np.arange(nv)
        rows[:, diagonal, first + diagonal] = samples.dq
        # G(tanh(q'/v_s)), not tanh(G(q')/v_s): at a reversal the tanh is as fast as the
        # filter, and the torque holds the former.
        rows[:, diagonal, first + nv + diagonal] = samples.tanh
    return rows.reshape(n * nv, n_params), rhs.reshape(n * nv)


@dataclass(frozen=True)
class _Block:
    """One trial's equations: rows A, right-hand side b, instruments Z (n nv rows each)."""

    trial: int
    rows: FloatArray
    rhs: FloatArray
    instruments: FloatArray


# -- the fit --------------------------------------------------------------------------------


def _directions(
    matrix: FloatArray, names: Sequence[str], *below: float
) -> tuple[float, list[list[str]]]:
    """Condition number of ``matrix`` (columns scaled) and the parameters of weak directions.

    Args:
        matrix: (n, p) the rows.
        names: the p parameters' names.
        *below: thresholds on the singular values, relative to the largest.

    Returns:
        The condition number, and for each threshold the parameters with a share above
        :data:`DIRECTION_SHARE` in a direction below it (or a zero column).
    """
    norms = np.linalg.norm(matrix, axis=0)
    largest = float(norms.max()) if norms.size else 0.0
    zero = norms <= RANK_TOLERANCE * largest
    scaled = matrix / np.where(zero, 1.0, norms)
    scaled[:, zero] = 0.0
    # From the small Gram matrix (p x p): its eigenvalues are the squared singular values,
    # accurate to about 1e-16 of the largest, which RANK_TOLERANCE (squared) stays above.
    values, vectors = np.linalg.eigh(_gram(scaled, scaled))  # ascending: the weak ones first
    singular = np.sqrt(np.clip(values[::-1], 0.0, None))
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")
    found = []
    for threshold in below:
        directions = vectors[:, : int((singular < threshold * singular[0]).sum())].T
        involved = zero | np.any(np.abs(directions) > DIRECTION_SHARE, axis=0)
        found.append([name for name, hit in zip(names, involved, strict=True) if hit])
    return condition, found


def _gram(a: FloatArray, b: FloatArray) -> FloatArray:
    """a^T b of two tall matrices (n, p), without BLAS.

    These products are small (p of a few tens); a threaded BLAS spends more time waking
    its threads than computing them, and far more on a loaded machine.
    """
    result: FloatArray = np.einsum("ni,nj->ij", a, b)
    return result


def _rank_check(matrix: FloatArray, names: Sequence[str], dependent: Sequence[str]) -> None:
    """Refuse parameters that act on no torque, or that act only in combinations."""
    norms = np.linalg.norm(matrix, axis=0)
    silent = [n for n, norm in zip(names, norms, strict=True) if norm <= 1e-12 * norms.max()]
    if silent:
        raise IdentificationError(
            f"the trials cannot identify {silent}: they do not act on any joint torque in "
            "these trials (a body moved by few joints exposes only some of its parameters, "
            "e.g. the first link of an arm turns about one fixed axis, so only its inertia "
            "about that axis acts; a joint that never moves shows no friction); drop them "
            "from the set, or record a motion that moves every joint",
            parameters=tuple(silent),
        )
    if dependent:
        raise IdentificationError(
            f"the trials cannot tell {dependent} apart: on these trials their regressor "
            "columns are linearly dependent (rank-deficient), so only combinations of them "
            "act on the torques (the arm's structure, or a motion that moves too few joints "
            "or too little); drop some of them from the set, or record a richer motion",
            parameters=tuple(dependent),
        )


def _instrumental(
    blocks: Sequence[_Block], nv: int, lags: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Instrumental-variable least squares: the estimate, its covariance, a metric.

    The estimate is (Z^T A)^-1 Z^T b, with Z the rows of the same samples through a
    differentiator :data:`INSTRUMENT_WINDOWS` times longer (the instruments: nearly free of
    the differentiated noise). Ordinary least squares on A is biased by that noise, which
    enters both A and b through q'' and is correlated between them through the arm's
    inertia. The joints are not weighted by their residuals: such weights, estimated
    from the same noise, biased the estimate by more than its standard deviation in
    tests.

    The covariance is the sandwich (Newey-West) estimate B^-1 S B^-T, B = Z^T A and S the
    Bartlett-weighted sum of the scores' products up to ``lags`` samples apart within
    each trial: the filtered residuals stay correlated over the filter's memory
    (negatively, for a differentiator's noise), which sigma^2 B^-1 would ignore. On the
    tests' noise it errs on the safe side, by about a factor of two.

    Args:
        blocks: the trials' equations (rows sample-major, nv per sample).
        nv: joints per sample.
        lags: the residuals' correlation length [samples].

    Returns:
        The estimate (p,), its covariance (p, p), and R (p, p) upper triangular with
        R^T R = A^T A: |R (x - estimate)|^2 is how much worse x fits the data.
    """
    matrix = np.vstack([block.rows for block in blocks])
    rhs = np.concatenate([block.rhs for block in blocks])
    instruments = np.vstack([block.instruments for block in blocks])
    n_rows, n_params = matrix.shape
    n = n_rows // nv
    bread = np.linalg.inv(_gram(instruments, matrix))
    estimate = bread @ np.einsum("ni,n->i", instruments, rhs)
    # The score of each sample (p,): its instruments times its residual.
    residual = rhs - np.einsum("ni,i->n", matrix, estimate)
    scores = (residual[:, None] * instruments).reshape(n, nv, n_params).sum(axis=1)
    meat = np.zeros((n_params, n_params))
    start = 0
    for block in blocks:
        size = block.rows.shape[0] // nv
        g = scores[start : start + size]
        start += size
        meat += _gram(g, g)
        for lag in range(1, min(lags, size - 1) + 1):
            cross = _gram(g[lag:], g[:-lag])
            meat += (1.0 - lag / (lags + 1)) * (cross + cross.T)
    scale = n_rows / max(n_rows - n_params, 1)  # the small-sample correction of sigma^2
    covariance: FloatArray = scale * bread @ meat @ bread.T
    metric = np.linalg.cholesky(_gram(matrix, matrix)).T
    return np.asarray(estimate, np.float64), 0.5 * (covariance + covariance.T), metric


def _fit(
    robot: RobotModel,
    blocks: Sequence[_Block],
    bodies: Sequence[_Body],
    names: Sequence[str],
    parameters: IdentificationSet,
    differentiator: tuple[int, float, int],
    hold: str,
) -> Identification:
    window, achieved, step = differentiator
    nv = robot.nv
    matrix = np.vstack([block.rows for block in blocks])
    n_params = len(names)
    if matrix.shape[0] < EQUATIONS_PER_PARAMETER * n_params:
        raise IdentificationError(
            f"too few samples: the trials give {matrix.shape[0] // nv} samples x {nv} joints "
            f"= {matrix.shape[0]} equations for {n_params} parameters; identification needs "
            f"at least {EQUATIONS_PER_PARAMETER} per parameter "
            f"({EQUATIONS_PER_PARAMETER * n_params}); give longer or more trials, or fewer "
            "parameters",
            parameters=tuple(names),
        )
    condition, (dependent, weak) = _directions(matrix, names, RANK_TOLERANCE, WEAK_EXCITATION)
    _rank_check(matrix, names, dependent)
    # The filter's memory in used samples.
    estimate, covariance, metric = _instrumental(blocks, nv, int(np.ceil(window / step)))
    estimate, consistency = consistent(
        estimate, covariance, metric, [body.urdf for body in bodies], parameters.friction, names
    )
    std = np.sqrt(np.diag(covariance))
    fits = []
    for block in blocks:
        residual = (block.rhs - block.rows @ estimate).reshape(-1, nv)
        if len(blocks) > 1:  # one trial's report is the whole fit's
            condition, (weak,) = _directions(block.rows, names, WEAK_EXCITATION)
        fits.append(
            TrialFit(
                trial=block.trial,
                n_samples=residual.shape[0],
                residual_rms=np.sqrt((residual**2).mean(axis=0)),
                condition_number=condition,
                poorly_excited=tuple(weak),
            )
        )
    estimates = []
    values = estimate.copy()
    for i, body in enumerate(bodies):
        part = slice(10 * i, 10 * (i + 1))
        values[part] = body.urdf + estimate[part]
        estimates.append(
            InertialEstimate(
                kind=body.kind,
                name=body.name,
                joint=str(robot.model.names[body.joint]),
                parameters=values[part],
                std=std[part],
                urdf=body.urdf,
            )
        )
    friction = None
    if parameters.friction:
        first = 10 * len(bodies)
        friction = FrictionEstimate(
            friction=JointFriction(
                np.maximum(estimate[first : first + nv], 0.0),
                np.maximum(estimate[first + nv :], 0.0),
                parameters.velocity_scale,
            ),
            viscous_std=std[first : first + nv],
            coulomb_std=std[first + nv :],
        )
    payload = next((e for e in estimates if e.kind == "payload"), None)
    return Identification(
        robot=robot.name,
        joint_names=robot.joint_names,
        parameter_names=tuple(names),
        estimate=values,
        covariance=covariance,
        payload=payload,
        links=tuple(e for e in estimates if e.kind == "link"),
        friction=friction,
        trials=tuple(fits),
        bandwidth=achieved,
        window=window,
        hold=hold,
        consistency=consistency,
    )


__all__ = [
    "DEFAULT_BANDWIDTH",
    "HOLDS",
    "INERTIAL_NAMES",
    "IdentificationSet",
    "check_identification_set",
    "identify",
    "placement_map",
    "pseudo_inertia_eigenvalues",
    "savgol_window",
]
