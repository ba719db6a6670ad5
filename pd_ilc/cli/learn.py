"""``pd-ilc learn``: learn on a real arm through files (:class:`~pd_ilc.results.IlcSession`).

- ``pd-ilc learn EXPERIMENT.toml --out DIR``: start; writes trial 0's command.
- ``pd-ilc learn DIR --record LOG.csv``: store the trial the log recorded, write the next
  command; ``--record BAG/`` reads a ROS 2 bag (``pd-ilc[ros]``: ``--topic``, ``--stamp``,
  ``--effort-topic``, ``--velocity``, ``--trial``/``--command``, ``--start``).
- ``pd-ilc learn DIR``: where the session is.
- ``pd-ilc learn DIR --beta-max B --gain-scale S``: after a diverged trial, change the
  settings and write the trial's command again.

A log that shows the arm diverging is stored as a diverged trial: the command prints why
and what to change, and exits with status 1.
"""

from __future__ import annotations

import argparse
import decimal
import re
from pathlib import Path
from typing import Any

from ..errors import ConfigError, DivergedTrialError
from ._format import add_no_figures, nonnegative_int, output_folder, positive_float

#: The options that read a ROS 2 bag (``--record BAG/``): ``args`` name -> BagOptions field
#: (``--command`` is stored as ``command_sha``: ``args.command`` is the subcommand's name).
BAG_OPTIONS = {
    "topic": "topic",
    "stamp": "stamp",
    "effort_topic": "effort_topic",
    "velocity": "velocity",
    "trial": "trial",
    "command_sha": "command",
    "start": "start",
}


def stamp_ns(text: str) -> int:
    """A time in a bag's clock, in seconds (``1735035000.123456789``), as integer ns."""
    try:
        value = decimal.Decimal(text.strip())
    except decimal.InvalidOperation:
        value = decimal.Decimal("NaN")
    if not value.is_finite():
        raise argparse.ArgumentTypeError(
            f"expected a time in seconds of the bag's clock (e.g. 1735035000.123456789), got "
            f"{text!r}"
        )
    return int((value * 10**9).to_integral_value(decimal.ROUND_HALF_EVEN))


def sha256_text(text: str) -> str:
    """A command's sha256: 64 hexadecimal digits."""
    if not re.fullmatch(r"[0-9a-f]{64}", text.strip().lower()):
        raise argparse.ArgumentTypeError(
            f"expected the command's sha256 (64 hexadecimal digits, its '# command = ...' "
            f"line), got {text!r}"
        )
    return text.strip().lower()


def add(sub: Any) -> None:
    """Add the ``learn`` subcommand to ``sub``."""
    p = sub.add_parser(
        "learn",
        help="learn on a real arm through files: write a trial's command, read its log",
        description="Start a session (EXPERIMENT.toml --out DIR: writes trial 0's command), "
        "record a trial (DIR --record LOG.csv: stores it, writes the next command), or show "
        "a session (DIR).",
    )
    p.add_argument("target", type=Path, help="an experiment file (.toml) or a session folder")
    p.add_argument("--out", type=output_folder(), help="the new session's folder")
    p.add_argument("--case", default=None, help="the experiment's case (default its first)")
    p.add_argument(
        "--record",
        type=Path,
        default=None,
        help="the log of the pending trial: a CSV file, or a ROS 2 bag's folder (pd-ilc[ros])",
    )
    p.add_argument(
        "--command-bag",
        type=output_folder("--command-bag"),
        default=None,
        help="also write the pending command as a ROS 2 bag (a JointTrajectory for "
        "ros2_control, the gains in its metadata) into this new folder (pd-ilc[ros])",
    )
    bag = p.add_argument_group("ROS 2 bags (--record BAG/)")
    bag.add_argument(
        "--topic", default=None, help="the sensor_msgs/JointState topic (default /joint_states)"
    )
    bag.add_argument(
        "--stamp",
        choices=("header", "receive"),
        default=None,
        help="the messages' header stamps (default) or the bag's receive times",
    )
    bag.add_argument(
        "--effort-topic",
        default=None,
        help="a JointState topic of the commanded effort, instead of --topic's effort",
    )
    bag.add_argument(
        "--velocity",
        choices=("logged", "positions"),
        default=None,
        help="the logged velocities (default), or differentiated from the positions",
    )
    bag.add_argument(
        "--trial",
        type=nonnegative_int,
        default=None,
        help="the trial the bag is of (when it holds no start message on /pd_ilc/command)",
    )
    bag.add_argument(
        "--command",
        dest="command_sha",
        type=sha256_text,
        default=None,
        help="the sha256 of the command it ran (with --trial)",
    )
    bag.add_argument(
        "--start",
        type=stamp_ns,
        default=None,
        help="the trial's start [s, the bag's clock] (default the start message's, else fitted)",
    )
    p.add_argument(
        "--max-torque-rate",
        type=positive_float,
        default=None,
        help="bound on |d tff/dt| [N m/s] (default [session] max_torque_rate, else each "
        "joint's full range, 2 x its torque limit, in 10 ms); with --record, a change of the "
        "session's bound from the next command on (recorded in the folder)",
    )
    p.add_argument(
        "--clip",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="project commands on the limits (the nearest feasible command) instead of "
        "refusing them (default [session] clip); "
        "with --record, a change of the session's setting from the next command on",
    )
    p.add_argument(
        "--beta-max",
        type=positive_float,
        default=None,
        help="cap the gain scale beta the robot runs (the law's gains times min(beta, B) / "
        "beta): with --record from the next command on; alone, after a diverged trial, from "
        "that trial on (its command is written again)",
    )
    p.add_argument(
        "--gain-scale",
        type=positive_float,
        default=None,
        help="scale the gains the robot runs (after --beta-max); with --record or after a "
        "diverged trial, as --beta-max",
    )
    add_no_figures(p)
    p.set_defaults(func=learn)


def learn(args: argparse.Namespace) -> int:
    """Start, record into, or show a session."""
    from ..session import IlcSession

    target: Path = args.target
    if target.is_dir():
        if args.out is not None or args.case is not None:
            raise ConfigError(
                f"{target} is a session folder; --out and --case start a new session from "
                "an experiment file (pd-ilc learn EXPERIMENT.toml --out DIR)",
                name="out",
                value=str(target),
            )
        asked = [
            flag
            for flag, value in (
                ("--clip", args.clip),
                ("--max-torque-rate", args.max_torque_rate),
                ("--beta-max", args.beta_max),
                ("--gain-scale", args.gain_scale),
            )
            if value is not None
        ]
        changes = {
            "clip": args.clip,
            "max_torque_rate": args.max_torque_rate,
            "beta_max": args.beta_max,
            "gain_scale": args.gain_scale,
        }
        if asked and args.record is None:
            with IlcSession.open(target) as session:
                if session.stopped is not None:
                    command = session.change(**changes)
                    print(
                        f"settings changed from trial {command.trial} on; its command is "
                        f"written again (beta = {command.beta:g})"
                    )
                    _status(session)
                    return 0
            raise ConfigError(
                f"{' and '.join(asked)} change a session's settings from the next command on, "
                "and the pending command is already written: give them with the log of the "
                f"pending trial (pd-ilc learn {target} --record LOG.csv {' '.join(asked)} ...)",
                name=asked[0].lstrip("-").replace("-", "_"),
                value=str(target),
            )
        options = _bag_options(args)
        finished = None
        with IlcSession.open(target) as session:
            if args.record is not None:
                try:
                    record = session.record_log(args.record, **changes, bag=options)
                except DivergedTrialError as exc:
                    print(str(exc))
                    _status(session)
                    return 1
                source = session.log_source(record.index)
                if source is not None:
                    print(_bag_summary(source))
                worst = float(record.metrics.max_abs_error.max())
                print(
                    f"trial {record.index}: max|e| = {worst:.4g} rad (per joint "
                    f"{', '.join(f'{x:.3g}' for x in record.metrics.max_abs_error)}), from "
                    f"{record.result.n_steps_taken} log rows; stored in {target}"
                )
                if session.complete:
                    finished = (session.experiment, session.case, session.history)
            _status(session)
            if args.command_bag is not None:
                _write_command_bag(session, args.command_bag)
        if finished is not None and args.figures:  # the last trial: the run's figures
            _figures(target, *finished)
        return 0
    if not target.is_file():
        raise ConfigError(
            f"{target} is neither an experiment file nor a session folder",
            name="target",
            value=str(target),
        )
    if args.record is not None:
        raise ConfigError(
            "--record goes with a session folder (pd-ilc learn DIR --record LOG.csv); start "
            "the session first with pd-ilc learn EXPERIMENT.toml --out DIR",
            name="record",
            value=str(args.record),
        )
    if args.out is None:
        raise ConfigError(
            f"starting a session from {target} needs --out DIR (the session's folder)",
            name="out",
            value=None,
        )
    with IlcSession.start(
        target, args.out, case=args.case, max_torque_rate=args.max_torque_rate, clip=args.clip
    ) as session:
        exp = session.experiment
        print(
            f"session of experiment {exp.name!r}, case {session.case!r}: robot "
            f"{exp.robot.name} ({exp.robot.nv} joints), {exp.settings.n_trials} trials of "
            f"{exp.settings.duration:g} s, dt = {exp.settings.dt:g} s, in {args.out}"
        )
        ignored = [
            f"[{name}]"
            for name, value in (
                ("disturbance", exp.settings.disturbance),
                ("noise", exp.settings.measurement_noise),
                ("plant", exp.settings.plant),
            )
            if value is not None
        ]
        if ignored:
            print(
                f"note: {', '.join(ignored)} describe simulations; the real arm is the plant "
                "of a session, so they are not used"
            )
        limit = session.settings
        print(
            f"limits: |tff| <= {_vector(limit.torque_limit)} N m, |d tff/dt| <= "
            f"{_vector(limit.max_torque_rate)} N m/s ({'clipped' if limit.clip else 'refused'}"
            " beyond)"
        )
        _status(session)
    return 0


def _write_command_bag(session: Any, folder: Path) -> None:
    """The pending command as a JointTrajectory bag (refused once the session is complete)."""
    from ..session import command_bag

    command = session.command  # raises when complete
    command_bag(command, folder)
    print(f"trial {command.trial}'s command as a ROS 2 bag (JointTrajectory): {folder}")


def _bag_options(args: argparse.Namespace) -> Any:
    """The bag options asked for (None: none), refused without a bag folder to read."""
    from ..session import BagOptions

    asked = {
        field: getattr(args, name)
        for name, field in BAG_OPTIONS.items()
        if getattr(args, name) is not None
    }
    if not asked:
        return None
    flags = " ".join(f"--{name.replace('_', '-')}" for name in asked)
    if args.record is None or not args.record.is_dir():
        what = "no --record" if args.record is None else f"--record {args.record} (a file)"
        raise ConfigError(
            f"{flags} read a ROS 2 bag, but {what} was given; give the bag's folder "
            f"(pd-ilc learn {args.target} --record BAG/ {flags} ...)",
            name=next(iter(asked)),
            value=str(args.record),
        )
    return BagOptions(**asked)


def _bag_summary(source: dict[str, Any]) -> str:
    """What a bag was read as: messages, lost stamps, the alignment."""
    from ..session import Alignment

    text = (
        f"bag {source['bag']}: {source['messages']} stamps on {source['topic']} "
        f"({source['stamp']} stamps"
    )
    if source["dropped_stamps"]:
        text += f", {source['dropped_stamps']} incomplete left out"
    return f"{text}); {Alignment.from_description(source['alignment']).summary()}"


def _figures(folder: Path, experiment: Any, case: str, history: Any) -> None:
    """The figures ``pd-ilc run`` draws, into the complete session's folder (its manifest)."""
    from ..config.experiment import ExperimentResult
    from ..plots import save_experiment_figures
    from ..results import add_files

    result = ExperimentResult(experiment, {case: history})
    paths = add_files(folder, lambda d: save_experiment_figures(result, d))
    print(f"{len(paths)} figures:")
    for path in paths:
        print(f"  {path}")


def _vector(values: Any) -> str:
    return ", ".join(f"{x:.4g}" for x in values)


def _status(session: Any) -> None:
    """Where the session is, and what to do next."""
    done = session.next_trial
    print(f"{done} of {session.n_trials} trials recorded in {session.folder}")
    for change in session.changes:
        what = ", ".join(
            f"{k} = {_vector(v) if isinstance(v, list) else str(v).lower()}"
            for k, v in change.changes.items()
        )
        print(f"settings changed from trial {change.from_trial} on: {what}")
    if done:
        errors = [float(r.metrics.max_abs_error.max()) for r in session.history.trials]
        print("max|e| per trial [rad]: " + ", ".join(f"{e:.3g}" for e in errors))
    if session.complete:
        print(f"complete: the history is {session.folder / session.case}.npz")
        return
    stopped = session.stopped
    if stopped is not None:
        print(
            f"stopped: {stopped['message']}; no command is written until the settings "
            f"change: {stopped['advice']}"
        )
        return
    command = session.command
    note = f" (clipped: {command.clipped})" if command.clipped else ""
    print(
        f"next: run trial {done}'s command {session.command_file('csv')} (or .npz){note} on "
        "the robot and log it: a CSV with the lines\n"
        f"  # trial = {done}\n  # command = {command.sha256}\n"
        "then the header t, q_<joint>..., dq_<joint>..., tau_<joint>... "
        f"({', '.join(command.joint_names)}); then\n"
        f"  pd-ilc learn {session.folder} --record LOG.csv\n"
        "(or record a ROS 2 bag with both lines on /pd_ilc/command: --record BAG/)"
    )


__all__ = ["add", "learn"]
