"""The command a session writes next: the law's trial within the session's settings.

:class:`~pd_ilc.session.IlcSession` asks the law for trial j's feedforward and gains
(:func:`pd_ilc.ilc.step.trial_inputs`), then, here:

- refuses a rate bound under which no feedforward from zero (the robot adds none before
  the trial) reaches what the motion needs on some joint (:func:`check_command_rate`);
- caps and scales the gains as the session's settings say (:func:`session_gains`) and
  refuses gains that fail the sampled loop's stability check, naming the way on
  (:func:`check_session_gains`);
- refuses a feedforward beyond the limits, or projects it on them with ``clip``, and
  records what the projection moved (:func:`command_for`).

Each stored trial then reports its command's share on the limits and whether exact
tracking fits them at all (:func:`trial_report`, :func:`tracking_infeasible`). Nothing here
writes: the session writes the command only once every check has passed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..analysis.sampled_stability import SampledLoop, check_trial_gains
from ..errors import UnstableGainsError
from ..ilc.feasible import check_rate_reaches, first_violation
from ..ilc.laws import TrialGains
from ..model.controller import JointController
from .commands import FEEDFORWARD_BEFORE, Command, check_feedforward, projection_report
from .settings import SessionSettings


@dataclass(frozen=True)
class CommandGrid:
    """What every command of a session shares (arrays read-only).

    Attributes:
        t: (n_steps,) the grid [s].
        qd: (n_steps, nv) the desired motion [rad].
        dqd: (n_steps, nv) its velocity [rad/s].
        joint_names: the robot's joints, in order.
        initial_state: (q0, dq0) where the trial starts, or None (at qd(0), qd'(0)).
        controller: the arm's joint controller the commands state, or None.
    """

    t: FloatArray
    qd: FloatArray
    dqd: FloatArray
    joint_names: tuple[str, ...]
    initial_state: tuple[FloatArray, FloatArray] | None
    controller: JointController | None


def check_command_rate(
    need: FloatArray, t: FloatArray, settings: SessionSettings, joint_names: tuple[str, ...]
) -> None:
    """Refuse a rate bound no command from zero meets (``need``: (n_steps, nv) [N m]).

    Raises:
        ConfigError: on some joint the bound never lets the feedforward reach ``need``
            (:func:`~pd_ilc.ilc.feasible.check_rate_reaches`).
    """
    check_rate_reaches(
        need,
        t,
        settings.max_torque_rate,
        joint_names,
        fix=(
            "nothing was written; raise the session's max_torque_rate ([session] "
            "max_torque_rate, or max_torque_rate= of IlcSession.start and record, "
            "--max-torque-rate of pd-ilc learn)"
        ),
    )


def session_gains(gains: TrialGains, settings: SessionSettings) -> TrialGains:
    """The law's gains with the session's cap (``beta_max``) and scale (``gain_scale``)."""
    factor = settings.scaled(gains.beta)
    if factor == 1.0:
        return gains
    beta = gains.beta if settings.beta_max is None else min(gains.beta, settings.beta_max)
    return TrialGains(kp=factor * gains.kp, kd=factor * gains.kd, beta=beta)


def check_session_gains(
    loop: SampledLoop | None,
    j: int,
    gains: TrialGains,
    joint_names: tuple[str, ...],
    folder: Path | None,
) -> None:
    """Refuse trial j's gains where the sampled loop fails the stability check.

    ``loop``: the arm's sampled open loop along qd (None: a continuous PD, not checked).
    ``folder``: the session's folder, named in the way on (None before it exists, at
    trial 0, whose way on is a new session).

    Raises:
        UnstableGainsError: the check's finding, with the way on: a cap from trial j on
            (the largest stable beta, rounded down), or lower base gains.
    """
    if loop is None:
        return
    try:
        check_trial_gains(
            loop, gains.kp, gains.kd, trial=j, beta=gains.beta, joint_names=joint_names
        )
    except UnstableGainsError as exc:
        cap = math.floor((exc.beta_max or 0.0) * 100) / 100
        if j == 0 or not cap >= 1.0:
            fix = (
                "lower kp0 and kd0 (or cap the schedule: beta_max) in the experiment's "
                "[[case]] and start a new session"
            )
        else:
            fix = (
                f"record trial {j - 1}'s log again with a cap from trial {j} on "
                f"(record_log(LOG, beta_max={cap:g}), pd-ilc learn {folder or 'DIR'} --record "
                f"LOG --beta-max {cap:g}) or lower gains (gain_scale)"
            )
        raise UnstableGainsError(
            f"{exc}; nothing was written: {fix}",
            scale=exc.scale,
            radius=exc.radius,
            trial=exc.trial,
            beta=exc.beta,
            beta_max=exc.beta_max,
        ) from None


def command_for(
    j: int,
    feedforward: FloatArray,
    gains: TrialGains,
    settings: SessionSettings,
    *,
    grid: CommandGrid,
    loop: SampledLoop | None,
    folder: Path | None,
) -> Command:
    """Trial j's command: the gains checked, the feedforward within the limits.

    Args:
        j: the trial.
        feedforward: (n_steps, nv) the law's feedforward [N m].
        gains: the gains the robot runs (:func:`session_gains`).
        settings: the session's settings for trial j.
        grid: what the session's commands share.
        loop: the sampled open loop for the stability check, or None.
        folder: the session's folder (named in the way on), or None before it exists.

    Raises:
        UnstableGainsError: the gains fail the sampled loop's stability check.
        ConfigError: the feedforward is beyond the limits and ``clip`` is off.
    """
    check_session_gains(loop, j, gains, grid.joint_names, folder)
    safe, clipped = check_feedforward(
        feedforward,
        grid.t,
        grid.joint_names,
        torque_limit=settings.torque_limit,
        max_torque_rate=settings.max_torque_rate,
        clip=settings.clip,
        trial=j,
    )
    report = projection_report(
        feedforward,
        safe,
        grid.t,
        torque_limit=settings.torque_limit,
        max_torque_rate=settings.max_torque_rate,
    )
    start = grid.initial_state
    return Command(
        trial=j,
        t=grid.t,
        qd=grid.qd,
        dqd=grid.dqd,
        kp=gains.kp,
        kd=gains.kd,
        feedforward=safe,
        q0=grid.qd[0] if start is None else start[0],
        dq0=grid.dqd[0] if start is None else start[1],
        joint_names=grid.joint_names,
        beta=gains.beta,
        torque_limit=settings.torque_limit,
        max_torque_rate=settings.max_torque_rate,
        clipped=clipped,
        controller=grid.controller,
        projection=report,
    )


def tracking_infeasible(
    need: FloatArray, t: FloatArray, settings: SessionSettings, joint_names: tuple[str, ...]
) -> str:
    """Why the feedforward of exact tracking breaks the limits, or "" (it meets them).

    ``need`` (n_steps, nv) [N m]: the experiment's robot model's inverse dynamics along qd.
    Within ``torque_limit``, and its steps within the rate bound, the one from zero before
    the trial into t = 0 included. Not "": no command can make the error vanish, whatever
    the law. A plant the model lacks (e.g. a tool) can make exact tracking infeasible where
    this says "".
    """
    return first_violation(
        need,
        t,
        settings.torque_limit,
        settings.max_torque_rate,
        joint_names,
        before=np.full(need.shape[1], FEEDFORWARD_BEFORE),
    )


def trial_report(command: Command, tracking: str) -> dict[str, Any] | None:
    """A stored trial's report: its command on the limits, what projecting it moved.

    ``tracking``: :func:`tracking_infeasible` for the trial's settings. None for a command
    written before commands reported their projection.
    """
    if command.projection is None:
        return None
    report = dict(command.projection)
    return {
        "command": report,
        # For History.summary's stall report: the command's samples on a bound.
        "active_constraints": [
            a + r for a, r in zip(report["at_limit"], report["at_rate"], strict=True)
        ],
        "tracking_feasible": not tracking,
        **({"tracking": tracking} if tracking else {}),
    }
