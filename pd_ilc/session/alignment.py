"""A bag's trial in the trial's time: which trial it is, and when it started.

A robot logs ``sensor_msgs/msg/JointState`` in absolute time (a ROS 2 bag, see
:func:`read_bag`); the trial starts somewhere in it, and nothing in the joint states names
pd-ilc's command. :func:`bag_log` reads the bag and gives the :class:`TrialLog` of the
trial (time from its start, the command's trial index and sha256), which the session checks
and resamples like a CSV log.

Which trial: the runner's start message on ``/pd_ilc/command`` (``std_msgs/msg/String``
with the command's lines ``# trial = j`` and ``# command = <sha256>``), or the user's
statement (:class:`BagOptions` ``trial`` and ``command``, then checked against the pending
command). A bag with neither is refused.

When it started (:class:`Alignment`), in this order:

- ``"given"``: :class:`BagOptions` ``start`` [ns, the bag's clock];
- ``"message"``: the start message's ``# start = <ns>`` line (else its receive time): exact
  to the stamp;
- ``"fit"`` (:func:`fit_start`): the logged positions cross-correlated with the command's
  desired motion (the mean squared mismatch over every start the bag allows), then refined
  with the command's PD law: the logged effort is Kp (qd - q) + Kd (qd' - q') + tff at the
  right start, which the tracking error does not bias (a fit on positions alone takes a
  lagging arm's lag for the start); each joint's effort scale is fitted with it (a
  measured effort, a torque constant) and stated. The fit states its uncertainty (:data:`SIGMAS`
  standard deviations of the least-squares estimate, plus the stamps' 1 ns) and its
  residuals, and is refused when the positions match at two distinct starts
  (:data:`AMBIGUITY_RATIO`), do not pin a start (:data:`CONTRAST`), or the effort does not
  follow the PD law (:data:`LAW_TOLERANCE`: a measured effort, a delayed or held
  controller): give the start, or record the start message, then.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..errors import ConfigError
from ._log_bag import (
    START_TOPIC,
    STATE_TOPIC,
    BagOptions,
    JointStates,
    StartMessage,
    read_bag,
    stamp_text,
)
from ._log_csv import TrialLog
from .commands import Command

#: How the start was found.
METHODS = ("given", "message", "fit")
#: A fit is ambiguous when the position mismatch has a second, distinct minimum below this
#: factor times the best one (or times its rise over one log step, when that is larger: the
#: mismatch's resolution).
AMBIGUITY_RATIO = 4.0
#: A fit needs the best position mismatch below this fraction of its median over the
#: starts the bag allows (else the motion does not pin a start: the arm stood still).
CONTRAST = 0.25
#: The fit's refinement needs the PD law to explain the logged effort to this relative
#: root-mean-square mismatch.
LAW_TOLERANCE = 1e-2
#: The fit's uncertainty in standard deviations of the least-squares estimate.
SIGMAS = 3.0
#: Half-width [s] of the refinement around the positions' start (a tracking lag of up to
#: this much is corrected), at most a quarter of the trial.
SEARCH = 0.1
#: Grid points of the positions' cross-correlation (the command's grid thinned to these).
CORRELATION_POINTS = 200


@dataclass(frozen=True)
class Alignment:
    """Where the trial starts in a bag, and how sure that is.

    Attributes:
        start: the trial's start [ns, the bag's clock].
        method: ``"given"``, ``"message"`` or ``"fit"``.
        uncertainty: the start's uncertainty [s] (0 when given or from the message).
        residual: root-mean-square of q - qd over the trial from ``start`` [rad].
        torque_residual: root-mean-square of the logged effort minus the command's PD law
            [N m] (the fit's residual), or None.
        effort_scale: (nv,) the logged effort over the PD law's, per joint (fitted with the
            start; 1 for the applied effort), or None.
    """

    start: int
    method: str
    uncertainty: float = 0.0
    residual: float | None = None
    torque_residual: float | None = None
    effort_scale: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(
                f"alignment method {self.method!r} is not one of {', '.join(METHODS)}",
                name="method",
                value=self.method,
            )
        object.__setattr__(self, "start", int(self.start))

    def describe(self) -> dict[str, Any]:
        """JSON-able (stored beside the trial)."""
        return {
            "start_ns": self.start,
            "start": stamp_text(self.start),
            "method": self.method,
            "uncertainty": self.uncertainty,
            "residual": self.residual,
            "torque_residual": self.torque_residual,
            "effort_scale": None if self.effort_scale is None else list(self.effort_scale),
        }

    @classmethod
    def from_description(cls, data: dict[str, Any]) -> Alignment:
        """The alignment :meth:`describe` gave (as stored beside a trial)."""
        scale = data.get("effort_scale")
        return cls(
            start=int(data["start_ns"]),
            method=str(data["method"]),
            uncertainty=float(data["uncertainty"]),
            residual=data.get("residual"),
            torque_residual=data.get("torque_residual"),
            effort_scale=None if scale is None else tuple(float(x) for x in scale),
        )

    def summary(self) -> str:
        """One line for a terminal."""
        how = {"given": "as given", "message": "from the runner's start message", "fit": ""}
        text = f"trial start at {stamp_text(self.start)} s"
        if self.method == "fit":
            scale = ", ".join(f"{x:.4g}" for x in self.effort_scale or ())
            text += (
                f" fitted +-{self.uncertainty * 1e6:.3g} us (PD-law residual "
                f"{self.torque_residual:.3g} N m rms, effort scale {scale})"
            )
        else:
            text += f" {how[self.method]}"
        if self.residual is not None:
            text += f"; rms |q - qd| = {self.residual:.3g} rad"
        return text


def bag_log(
    path: str | Path, joint_names: Sequence[str], command: Command, options: BagOptions
) -> tuple[TrialLog, Alignment, JointStates]:
    """The trial a bag recorded, in the trial's time, with the trial and command it names.

    Args:
        path: the bag's folder.
        joint_names: the robot's joints.
        command: the pending command (its desired motion and PD law for a fit, its trial
            and sha256 for the messages).
        options: topics, stamps and what the user states (trial, command, start).

    Returns:
        The log (time from the trial's start [s]), the alignment, the joint states read.

    Raises:
        ConfigError: a bad bag (see :func:`read_bag`), one that names no trial, a start
            message that contradicts the user, or a fit that is refused.
    """
    states = read_bag(path, joint_names, options)
    trial, sha = identify(states, options, command)
    alignment = align(states, command, options.start)
    return states.log(alignment.start, trial, sha), alignment, states


def identify(states: JointStates, options: BagOptions, command: Command) -> tuple[int, str]:
    """The trial and command a bag is of: its start message's, else the user's.

    Raises:
        ConfigError: neither, or both and they disagree.
    """
    message: StartMessage | None = states.start
    fix = (
        f"the runner publishes the command's lines '# trial = j' and '# command = <sha256>' "
        f"on {START_TOPIC} (std_msgs/msg/String) at the trial's start, or state them: "
        f"--trial {command.trial} --command {command.sha256} (the pending command's)"
    )
    if message is None:
        if options.trial is None or options.command is None:
            raise ConfigError(
                f"{states.source} names no trial: no start message on {START_TOPIC}, and "
                f"{'no --trial' if options.trial is None else 'no --command'} was given; {fix}",
                name="trial",
                value=None,
            )
        return int(options.trial), str(options.command)
    for name, stated, recorded in (
        ("trial", options.trial, message.trial),
        ("command", options.command, message.command),
    ):
        if stated is not None and stated != recorded:
            raise ConfigError(
                f"{states.source}: the start message on {START_TOPIC} says {name} "
                f"{recorded}, but --{name} {stated} was given; drop --{name} (the bag names "
                "its trial) or give the bag of that trial",
                name=name,
                value=stated,
            )
    return message.trial, message.command


def align(states: JointStates, command: Command, start: int | None = None) -> Alignment:
    """The trial's start: ``start`` [ns] if given, else the start message's, else fitted."""
    if start is not None:
        return _with_residual(Alignment(start, "given"), states, command)
    if states.start is not None:
        return _with_residual(Alignment(states.start.start, "message"), states, command)
    return fit_start(states, command)


def fit_start(states: JointStates, command: Command) -> Alignment:
    """Fit the trial's start: positions cross-correlated, then refined by the PD law.

    Raises:
        ConfigError: the bag is shorter than the trial, the fit is ambiguous, the motion
            does not pin a start, or the effort does not follow the command's PD law.
    """
    origin = int(states.stamps[0])
    t = states.seconds(origin)
    grid = command.t - command.t[0]
    duration = float(grid[-1])
    step = float(np.median(np.diff(t)))
    lo, hi = float(t[0]), float(t[-1]) - duration
    topic = states.topic
    if hi < lo:
        raise ConfigError(
            f"{states.source}, topic {topic}: {t[-1] - t[0]:.6g} s of joint states, shorter "
            f"than the trial ({duration:g} s); record the whole trial",
            name="t",
            value=float(t[-1] - t[0]),
        )
    offsets = np.arange(lo, hi + 0.5 * step, step)
    mismatch = _position_mismatch(t, states.q, offsets, grid, command.qd)
    best = int(np.argmin(mismatch))
    fix = (
        "give the trial's start (--start SECONDS, in the bag's clock), or record the runner's "
        f"start message on {START_TOPIC} (with '# start = <ns>')"
    )
    typical = float(np.median(mismatch))
    if not mismatch[best] < CONTRAST * typical:
        raise ConfigError(
            f"{states.source}, topic {topic}: the positions match the command's motion "
            f"about as well at every start (best {np.sqrt(mismatch[best]):.3g} rad rms, "
            f"typical {np.sqrt(typical):.3g}): the motion does not pin the start; {fix}",
            name="start",
            value=None,
        )
    rival = _rival(mismatch, best)
    # Minima compared between the sampled offsets (a valley narrower than a log step).
    at_best, low_best = _vertex(mismatch, offsets, best)
    if rival is not None:
        at_rival, low_rival = _vertex(mismatch, offsets, rival)
        # the best's value, or the mismatch's resolution: its rise over one log step
        near = mismatch[max(best - 1, 0) : best + 2]
        if low_rival < AMBIGUITY_RATIO * max(low_best, float(np.sort(near)[1] - near.min())):
            starts = [stamp_text(origin + round(x * 1e9)) for x in (at_best, at_rival)]
            raise ConfigError(
                f"{states.source}, topic {topic}: ambiguous fit: the positions match the "
                f"command's motion from {starts[0]} s ({np.sqrt(low_best):.3g} rad rms) and "
                f"from {starts[1]} s ({np.sqrt(low_rival):.3g} rad rms); {fix}",
                name="start",
                value=starts,
            )
    coarse = at_best
    tau, sigma, law_rms, effort_rms, gain = _law_fit(states, t, command, coarse, lo, hi, step)
    if not law_rms <= LAW_TOLERANCE * effort_rms:
        start_q = stamp_text(origin + round(coarse * 1e9))
        raise ConfigError(
            f"{states.source}, topic {topic}: the logged effort does not follow the command's "
            f"PD law Kp (qd - q) + Kd (qd' - q') + tff (rms mismatch {law_rms:.3g} N m of "
            f"{effort_rms:.3g} N m at the best start; a measured effort, or a delayed "
            f"controller), so the start is known only from the positions ({start_q} s, biased "
            f"by the tracking lag); {fix}, or name the commanded effort's topic "
            "(--effort-topic)",
            name="start",
            value=start_q,
        )
    alignment = Alignment(
        start=origin + round(tau * 1e9),
        method="fit",
        uncertainty=SIGMAS * sigma + 1e-9,
        torque_residual=law_rms,
        effort_scale=tuple(float(g) for g in gain),
    )
    return _with_residual(alignment, states, command)


def _position_mismatch(
    t: FloatArray, q: FloatArray, offsets: FloatArray, grid: FloatArray, qd: FloatArray
) -> FloatArray:
    """Mean squared q(offset + grid) - qd(grid) per offset (q linear between log rows)."""
    stride = max(1, grid.size // CORRELATION_POINTS)
    g, target = grid[::stride], qd[::stride]
    out = np.zeros(offsets.size)
    chunk = max(1, 200_000 // g.size)
    for a in range(0, offsets.size, chunk):
        times = (offsets[a : a + chunk, None] + g[None, :]).ravel()
        total = np.zeros(times.size)
        rows = times.size // g.size
        for i in range(q.shape[1]):
            total += (np.interp(times, t, q[:, i]) - np.tile(target[:, i], rows)) ** 2
        out[a : a + chunk] = total.reshape(-1, g.size).mean(axis=1) / q.shape[1]
    return out


def _vertex(mismatch: FloatArray, offsets: FloatArray, k: int) -> tuple[float, float]:
    """The parabola's vertex through the minimum ``k`` and its neighbours: (offset, value)."""
    if k == 0 or k == mismatch.size - 1:
        return float(offsets[k]), float(mismatch[k])
    a, b, c = mismatch[k - 1], mismatch[k], mismatch[k + 1]
    curvature = a - 2 * b + c
    if curvature <= 0:
        return float(offsets[k]), float(b)
    shift = 0.5 * (a - c) / curvature  # [steps], within +-0.5 at a sampled minimum
    value = b - 0.125 * (a - c) ** 2 / curvature
    step = offsets[k + 1] - offsets[k]
    return float(offsets[k] + shift * step), max(float(value), 0.0)


def _rival(mismatch: FloatArray, best: int) -> int | None:
    """The lowest local minimum separated from ``best`` by a rise (twice the higher)."""
    m = mismatch
    inner = (m[1:-1] <= m[:-2]) & (m[1:-1] <= m[2:])
    minima = [k + 1 for k in np.flatnonzero(inner)]
    if m.size > 1:
        minima += [k for k, o in ((0, 1), (m.size - 1, m.size - 2)) if m[k] < m[o]]
    rivals = []
    for k in minima:
        if k == best:
            continue
        a, b = sorted((k, best))
        if m[a : b + 1].max() > 2.0 * max(m[k], m[best]):
            rivals.append(k)
    return min(rivals, key=lambda k: m[k]) if rivals else None


def _law_fit(
    states: JointStates,
    t: FloatArray,
    command: Command,
    coarse: float,
    lo: float,
    hi: float,
    step: float,
) -> tuple[float, float, float, float, FloatArray]:
    """Offset [s] minimising the PD law's mismatch near ``coarse``: sigma, rms, scales."""
    from scipy.interpolate import CubicHermiteSpline
    from scipy.optimize import minimize_scalar

    grid = command.t - command.t[0]
    duration = float(grid[-1])
    qd = CubicHermiteSpline(grid, command.qd, command.dqd, axis=0)
    dqd = qd.derivative()
    half = min(SEARCH, duration / 4)
    inside = (t - coarse >= half) & (t - coarse <= duration - half)
    if command.torque_limit is not None:  # a saturated sample holds no law
        inside &= np.all(np.abs(states.tau) < 0.999 * command.torque_limit, axis=1)
    times, q, dq, tau = t[inside], states.q[inside], states.dq[inside], states.tau[inside]
    if times.size < 10:
        raise ConfigError(
            f"{states.source}, topic {states.topic}: {times.size} unsaturated samples inside "
            "the trial, too few to fit its start; give the start (--start SECONDS)",
            name="start",
            value=int(times.size),
        )
    kp, kd, ff = command.kp, command.kd, command.feedforward

    def law(offset: float) -> FloatArray:
        s = times - offset
        out = (qd(s) - q) @ kp.T + (dqd(s) - dq) @ kd.T
        return out + np.column_stack([np.interp(s, grid, ff[:, i]) for i in range(ff.shape[1])])

    def scales(u: FloatArray) -> FloatArray:
        # Each joint's effort may be scaled (a measured effort, a torque constant): the
        # scale is fitted with the start, so that it does not bias the start.
        power = np.sum(u * u, axis=0)
        safe = power > 1e-300
        return np.where(safe, np.sum(tau * u, axis=0) / np.where(safe, power, 1.0), 1.0)

    def residual(offset: float) -> FloatArray:
        u = law(offset)
        return (tau - u * scales(u)).ravel()

    def cost(offset: float) -> float:
        r = residual(offset)
        return float(r @ r)

    low, high = max(lo, coarse - half), min(hi, coarse + half)
    scan = np.arange(low, high + 0.125 * step, 0.25 * step)
    costs = np.array([cost(x) for x in scan])
    k = int(np.argmin(costs))
    bounds = (scan[max(k - 1, 0)], scan[min(k + 1, scan.size - 1)])
    found = minimize_scalar(cost, bounds=bounds, method="bounded", options={"xatol": 1e-12})
    offset = float(found.x)
    u = law(offset)
    gain = scales(u)
    r = (tau - u * gain).ravel()
    # Gauss-Newton covariance of (offset, scale per joint): the start's variance with the
    # scales free (a lag-like tracking error makes the two nearly interchangeable).
    delta = 1e-6  # [s] a central difference for d law / d offset
    slope = (law(offset + delta) - law(offset - delta)) / (2 * delta) * gain
    nv = u.shape[1]
    jac = np.zeros((r.size, 1 + nv))
    jac[:, 0] = slope.ravel()
    for i in range(nv):
        column = np.zeros_like(u)
        column[:, i] = u[:, i]
        jac[:, 1 + i] = column.ravel()
    dof = max(r.size - 1 - nv, 1)
    covariance = np.linalg.pinv(jac.T @ jac) * (float(r @ r) / dof)
    law_rms = float(np.sqrt(np.mean(r**2)))
    effort_rms = float(np.sqrt(np.mean(tau**2)))
    return offset, float(np.sqrt(max(covariance[0, 0], 0.0))), law_rms, effort_rms, gain


def _with_residual(alignment: Alignment, states: JointStates, command: Command) -> Alignment:
    """``alignment`` with rms |q - qd| over the trial (q linear between rows)."""
    t = states.seconds(alignment.start)
    grid = command.t - command.t[0]
    inside = (grid >= t[0]) & (grid <= t[-1])
    if not inside.any():
        return alignment
    q = np.column_stack([np.interp(grid[inside], t, states.q[:, i]) for i in range(command.nv)])
    rms = float(np.sqrt(np.mean((q - command.qd[inside]) ** 2)))
    return dataclasses.replace(alignment, residual=rms)


__all__ = [
    "AMBIGUITY_RATIO",
    "CONTRAST",
    "LAW_TOLERANCE",
    "METHODS",
    "SEARCH",
    "SIGMAS",
    "START_TOPIC",
    "STATE_TOPIC",
    "Alignment",
    "BagOptions",
    "align",
    "bag_log",
    "fit_start",
    "identify",
    "read_bag",
]
