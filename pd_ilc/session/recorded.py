"""A trial recorded on a real arm: its log read, checked and resampled onto the time grid.

A session (:class:`pd_ilc.session.IlcSession`) writes trial j's command; the robot
runs it and logs it. The log is a CSV file::

    # pd-ilc log                       (free comment lines are allowed)
    # trial = 3                        copied from the command: a log of another trial,
    # command = 5f0c...e1              or of another command, is refused
    t, q_joint1, q_joint2, dq_joint1, dq_joint2, tau_joint1, tau_joint2
    0.0000, 0.0, 1.0, 3.0, 0.0, 12.5, -3.1
    0.0021, ...

``t`` is the time from the trial's start [s]; ``q_<joint>`` the joint angles [rad],
``dq_<joint>`` the speeds [rad/s], ``tau_<joint>`` the torque the drive APPLIED [N m] (the
robot's PD plus the feedforward, after any saturation). Columns are taken by name, in any
order; every joint of the robot needs its three columns, and no other column is allowed.
The log may have any rate at or above the grid's, with timestamp jitter, or the rate of
the robot's joint controller when the experiment's ``[controller]`` states one below the
grid's (a 500 Hz arm on a 1 ms grid); gaps are then counted in the controller's ticks.
A ROS 2 bag is read into the same log (:mod:`pd_ilc.session.alignment`).

Resampling (:func:`resample_log`): q by cubic Hermite interpolation through the logged
(q, q') pairs (error O(h^4) in the log step h, where linear interpolation of q would be
O(h^2 q''): 4e-6 rad at 500 Hz for |q''| = 9 rad/s^2, as large as a learned trial's
error), q' and the torque linearly (O(h^2); the torque is what the next trial replays and
the learning laws read no derivative of it). For a log step h the errors are at most
h^4/384 max|q''''| (q), h^2/8 max|q'''| (q') and h^2/8 max|d^2(tau - tff)/dt^2| (torque)
(:func:`resampling_accuracy`): at 500 Hz (h = 2 ms; 4 ms across a lost sample) 4.2e-14
(6.7e-13) and 5e-7 (2e-6) times those derivatives, 3.4e-12 rad (5.4e-11) and 1.4e-5 rad/s
(5.4e-5) for sin 3t. The torque's feedforward part is known
exactly (the command's, linear between grid times): only the rest, the robot's feedback,
is interpolated. A grid time up to :data:`EDGE_STEPS` grid steps
outside the log (timestamp jitter at the ends) is extrapolated from the nearest interval.

The checks (:func:`recorded_trial`), each a :class:`~pd_ilc.errors.ConfigError` naming the
line (or sample) or column and the fix: NaN or non-numeric cell; time not increasing
(duplicate or backwards); a gap longer than :data:`MAX_GAP_STEPS` grid steps; a rate below
the grid's (median log step more than :data:`RATE_SLACK` x dt); a log that does not cover
the trial; missing, extra or misnamed columns; degrees instead of radians
(:func:`check_units`); a log of another trial or command. Before the checks of its content,
a log that shows the arm diverging (its error past ``max_error``, or cut short with the
error growing: :mod:`pd_ilc.session.diverged`) raises
:class:`~pd_ilc.errors.DivergedTrialError`: a result, not a bad log.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, frozen
from ..errors import ConfigError
from ..model.controller import JointController
from ..sim import TrialResult
from ._log_csv import TrialLog, log_columns, log_csv, log_from_arrays, read_log
from ._units import DEGREES_MIN_ERROR, DEGREES_MIN_SPEED_ERROR, DEGREES_RATIO
from .diverged import check_divergence

#: Longest gap between two log rows [grid steps] that is interpolated over.
MAX_GAP_STEPS = 3.0
#: The median log step may exceed dt by this factor (timestamp jitter) before the log's
#: rate counts as below the grid's.
RATE_SLACK = 1.05
#: How far [grid steps] the log may start after 0 or end before the duration (jitter).
EDGE_STEPS = 0.25


def recorded_trial(
    log: TrialLog,
    *,
    grid: FloatArray,
    qd: FloatArray,
    dqd: FloatArray,
    joint_names: Sequence[str],
    trial: int,
    command: str,
    feedforward: FloatArray | None = None,
    max_gap_steps: float = MAX_GAP_STEPS,
    controller: JointController | None = None,
    max_error: FloatArray | None = None,
) -> TrialResult:
    """The trial a log recorded, checked and resampled onto the grid.

    Args:
        log: the log (:func:`read_log` or :func:`log_from_arrays`).
        grid: (n,) the trial's time grid [s].
        qd: (n, nv) desired angles on the grid [rad].
        dqd: (n, nv) desired speeds [rad/s].
        joint_names: the robot's joints (for messages).
        trial: the trial the log must be of.
        command: the sha256 of the command it must have run.
        feedforward: (n, nv) the command's feedforward [N m] (see :func:`resample_log`),
            or None.
        max_gap_steps: longest gap interpolated over [grid steps] (controller ticks, for a
            controller slower than the grid).
        controller: the robot's joint controller: a sampled one's rate [Hz] is the rate a
            log may have below the grid's, and the trial records it (the laws read its
            torques where they were read); None or continuous: neither.
        max_error: (nv,) the |qd - q| past which the trial counts as diverged (checked
            first, :func:`~pd_ilc.session.diverged.check_divergence`), or None: not checked.

    Returns:
        The :class:`~pd_ilc.sim.TrialResult` on the grid: q, q' and the applied torque
        resampled, e = qd - q, e' = qd' - q', ``n_steps_taken`` the number of log rows,
        ``max_error_ratio`` 0 (no integrator).

    Raises:
        ConfigError: the log is of another trial or command, its time is not increasing,
            has a gap, is too slow or too short, or it is in degrees (named).
        DivergedTrialError: the log shows the arm diverging (its facts attached).
    """
    check_identity(log, trial, command)
    if max_error is not None and np.all(np.diff(log.t) > 0):
        edge = EDGE_STEPS * float(np.median(np.diff(grid)))
        names = list(joint_names)
        diverged = check_divergence(
            log.t, log.q, grid, qd, names, trial=trial, max_error=max_error, edge=edge
        )
        if diverged is not None:
            raise diverged.as_error()
    sampled = controller if controller is not None and controller.sampled else None
    check_times(log, grid, max_gap_steps, None if sampled is None else sampled.frequency)
    q, dq, tau = resample_log(log.t, log.q, log.dq, log.tau, grid, feedforward)
    check_units(q, dq, qd, dqd, joint_names, log.source or "the log")
    return TrialResult(
        t=frozen(np.array(grid, dtype=np.float64)),
        q=frozen(q),
        dq=frozen(dq),
        e=frozen(qd - q),
        de=frozen(dqd - dq),
        torque=frozen(tau),
        n_steps_taken=int(log.t.size),
        max_error_ratio=0.0,
        controller=sampled,
    )


def check_identity(log: TrialLog, trial: int, command: str) -> None:
    """Refuse a log of another trial or of another command (its header lines)."""
    where = log.source or "the log"
    fix = (
        f"run trial {trial}'s command (its files hold '# trial = {trial}' and "
        f"'# command = {command}') and copy both lines into the log's header"
    )
    if log.stamps is not None:  # a bag: the runner's start message, or --trial/--command
        fix = (
            f"run trial {trial}'s command (its files hold '# trial = {trial}' and "
            f"'# command = {command}') and record the bag with the runner's start message, "
            "or give the bag of that trial"
        )
    if log.lines is not None and log.trial is None:
        raise ConfigError(f"{where} has no '# trial = j' line; {fix}", name="trial", value=None)
    if log.trial is not None and log.trial != trial:
        raise ConfigError(
            f"{where} is a log of trial {log.trial}, but the session waits for trial "
            f"{trial}; {fix}",
            name="trial",
            value=log.trial,
        )
    if log.lines is not None and log.command is None:
        raise ConfigError(
            f"{where} has no '# command = <sha256>' line; {fix}", name="command", value=None
        )
    if log.command is not None and log.command != command:
        raise ConfigError(
            f"{where} ran command {log.command[:16]}..., not trial {trial}'s command "
            f"{command[:16]}... (another session, or a command written again); {fix}",
            name="command",
            value=log.command,
        )


def check_times(
    log: TrialLog,
    grid: FloatArray,
    max_gap_steps: float = MAX_GAP_STEPS,
    robot_rate: float | None = None,
) -> None:
    """The log's time: increasing, no long gap, a rate at or above the grid's, the whole trial.

    Args:
        log: the log.
        grid: (n,) the trial's grid [s].
        max_gap_steps: the longest gap [log steps: the grid's, or the controller's ticks
            when ``robot_rate`` is below the grid's].
        robot_rate: the robot's controller rate [Hz], or None (the log must be at the
            grid's rate or above).

    Raises:
        ConfigError: naming the rows (lines or samples), the times and the bound.
    """
    t = log.t
    grid_dt = float(np.median(np.diff(grid)))
    # A controller slower than the grid logs at its own rate: that is the log's step.
    dt = grid_dt if robot_rate is None else max(grid_dt, 1.0 / float(robot_rate))
    step_text = f"dt = {dt * 1e3:.4g} ms" if dt == grid_dt else f"tick {dt * 1e3:.4g} ms"
    whose = "the grid's" if dt == grid_dt else "the robot's controller's"
    unit = "grid steps" if dt == grid_dt else "controller ticks"
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0])
        what = "repeats" if steps[k] == 0 else "goes back from"
        raise ConfigError(
            f"{log.where(k + 1)}: t = {t[k + 1]:.6g} s {what} t = {t[k]:.6g} s of "
            f"{log.where(k)}; the time column must increase (one row per sample, in time "
            "order: drop duplicated rows, sort by time)",
            name="t",
            value=float(t[k + 1]),
        )
    median = float(np.median(steps))
    if median > RATE_SLACK * dt:
        hint = ""
        if 0.1 * dt <= median / 1e3 <= RATE_SLACK * dt:
            hint = " (is t in milliseconds? give it in seconds)"
        raise ConfigError(
            f"{log.source or 'the log'} is sampled at {1 / median:.4g} Hz (median step "
            f"{median * 1e3:.4g} ms), below {whose} {1 / dt:.4g} Hz ({step_text}){hint}; log "
            f"at {1 / dt:.4g} Hz or faster, or use a coarser dt in the experiment (a "
            "controller slower than the grid: state its rate, [controller] frequency)",
            name="t",
            value=median,
        )
    gap = np.flatnonzero(steps > max_gap_steps * dt)
    if gap.size:
        k = int(gap[0])
        raise ConfigError(
            f"{log.where(k)} to {log.where(k + 1)}: a gap of {steps[k] * 1e3:.4g} ms (t = "
            f"{t[k]:.6g} to {t[k + 1]:.6g} s), longer than {max_gap_steps:g} {unit} "
            f"({max_gap_steps * dt * 1e3:.4g} ms); samples were lost: run the trial again "
            "(or allow longer gaps: [session] max_gap_steps)",
            name="t",
            value=float(steps[k]),
        )
    edge = EDGE_STEPS * dt
    start, end = float(grid[0]), float(grid[-1])
    if t[0] > start + edge or t[-1] < end - edge:
        raise ConfigError(
            f"{log.source or 'the log'} covers t = {t[0]:.6g} to {t[-1]:.6g} s, but the trial "
            f"runs from {start:g} to {end:g} s (allowed: {edge * 1e3:.3g} ms short at each "
            "end); log the whole trial, from its start",
            name="t",
            value=(float(t[0]), float(t[-1])),
        )


def resample_log(
    t: FloatArray,
    q: FloatArray,
    dq: FloatArray,
    tau: FloatArray,
    grid: FloatArray,
    feedforward: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """q, q', torque on the grid: q cubic Hermite through (q, q'), q' and torque linear.

    With the trial's ``feedforward`` (known exactly: linear between grid times), only the
    rest of the torque (the robot's feedback, tau - tff at the log times) is interpolated
    and tff is added back on the grid: the kinks tff has at every grid time are not
    smeared over by a log whose times are not the grid's.

    Args:
        t: (m,) increasing log times [s].
        q: (m, nv) joint angles [rad].
        dq: (m, nv) joint speeds [rad/s].
        tau: (m, nv) applied torque [N m].
        grid: (n,) the times to resample at [s]; those outside [t[0], t[-1]] are
            extrapolated from the first or last interval.
        feedforward: (n, nv) the trial's feedforward on ``grid`` [N m], or None.

    Returns:
        (q, dq, tau) each (n, nv).
    """
    if feedforward is not None:
        at_log = np.column_stack(
            [np.interp(t, grid, feedforward[:, i]) for i in range(feedforward.shape[1])]
        )
        q_grid, dq_grid, feedback = resample_log(t, q, dq, tau - at_log, grid)
        return q_grid, dq_grid, feedback + feedforward
    k = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 2)
    h = (t[k + 1] - t[k])[:, None]
    s = (grid - t[k])[:, None] / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s**2 * (3 - 2 * s)
    h11 = s**2 * (s - 1)
    q_grid = h00 * q[k] + h10 * h * dq[k] + h01 * q[k + 1] + h11 * h * dq[k + 1]
    dq_grid = (1 - s) * dq[k] + s * dq[k + 1]
    tau_grid = (1 - s) * tau[k] + s * tau[k + 1]
    return q_grid, dq_grid, tau_grid


def resampling_accuracy(
    step: float, d4q: ArrayLike, d3q: ArrayLike, d2feedback: ArrayLike = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The largest errors of :func:`resample_log` for a log step ``step`` [s].

    The cubic Hermite interpolant through (q, q') on an interval of length h is within
    h^4/384 max|q''''| of q; linear interpolation within h^2/8 max|f''| of f (f = q' and the
    torque's feedback part tau - tff).

    Args:
        step: the longest log step h [s] (twice the rate's step across a lost sample).
        d4q: bound on |q''''| [rad/s^4] (a number or one per joint).
        d3q: bound on |q'''| [rad/s^3].
        d2feedback: bound on |d^2 (tau - tff)/dt^2| [N m/s^2].

    Returns:
        The bounds on the q [rad], q' [rad/s] and torque [N m] errors.
    """
    h = float(step)
    return (
        np.asarray(d4q, dtype=np.float64) * h**4 / 384.0,
        np.asarray(d3q, dtype=np.float64) * h**2 / 8.0,
        np.asarray(d2feedback, dtype=np.float64) * h**2 / 8.0,
    )


def check_units(
    q: FloatArray,
    dq: FloatArray,
    qd: FloatArray,
    dqd: FloatArray,
    joint_names: Sequence[str],
    where: str = "the log",
) -> None:
    """Refuse angles (speeds) in degrees: far from qd, but close to it once times pi/180.

    A joint's log is in degrees when max |q - qd| > :data:`DEGREES_MIN_ERROR` rad (a
    tracking error no PD-controlled trial has) while max |q pi/180 - qd| is less than
    :data:`DEGREES_RATIO` times that; the same for q' with
    :data:`DEGREES_MIN_SPEED_ERROR` rad/s.
    """
    scale = math.pi / 180.0
    for prefix, values, desired, bound, unit in (
        ("q", q, qd, DEGREES_MIN_ERROR, "rad"),
        ("dq", dq, dqd, DEGREES_MIN_SPEED_ERROR, "rad/s"),
    ):
        as_is = np.abs(values - desired).max(axis=0)
        converted = np.abs(values * scale - desired).max(axis=0)
        for i, name in enumerate(joint_names):
            if as_is[i] > bound and converted[i] < DEGREES_RATIO * as_is[i]:
                raise ConfigError(
                    f"{where}: column {prefix}_{name} looks like degrees: it is up to "
                    f"{as_is[i]:.4g} from the command's {prefix}d, but within "
                    f"{converted[i]:.3g} of it once multiplied by pi/180; log "
                    f"{'angles' if prefix == 'q' else 'speeds'} in {unit}",
                    name=f"{prefix}_{name}",
                    value=float(as_is[i]),
                )


__all__ = [
    "DEGREES_MIN_ERROR",
    "DEGREES_MIN_SPEED_ERROR",
    "DEGREES_RATIO",
    "EDGE_STEPS",
    "MAX_GAP_STEPS",
    "RATE_SLACK",
    "TrialLog",
    "check_identity",
    "check_times",
    "check_units",
    "log_columns",
    "log_csv",
    "log_from_arrays",
    "read_log",
    "recorded_trial",
    "resample_log",
    "resampling_accuracy",
]
