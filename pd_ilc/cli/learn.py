"""``pd-ilc learn``: learn on a real arm through files (:class:`~pd_ilc.results.IlcSession`).

- ``pd-ilc learn EXPERIMENT.toml --out DIR``: start; writes trial 0's command.
- ``pd-ilc learn DIR --record LOG.csv``: store the trial the log recorded, write the next
  command.
- ``pd-ilc learn DIR``: where the session is.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ._format import add_no_figures, output_folder, positive_float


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
    p.add_argument("--record", type=Path, default=None, help="the log of the pending trial")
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
            for flag, value in (("--clip", args.clip), ("--max-torque-rate", args.max_torque_rate))
            if value is not None
        ]
        if asked and args.record is None:
            raise ConfigError(
                f"{' and '.join(asked)} change a session's settings from the next command on, "
                "and the pending command is already written: give them with the log of the "
                f"pending trial (pd-ilc learn {target} --record LOG.csv {' '.join(asked)} ...)",
                name=asked[0].lstrip("-").replace("-", "_"),
                value=str(target),
            )
        finished = None
        with IlcSession.open(target) as session:
            if args.record is not None:
                record = session.record_log(
                    args.record, clip=args.clip, max_torque_rate=args.max_torque_rate
                )
                worst = float(record.metrics.max_abs_error.max())
                print(
                    f"trial {record.index}: max|e| = {worst:.4g} rad (per joint "
                    f"{', '.join(f'{x:.3g}' for x in record.metrics.max_abs_error)}), from "
                    f"{record.result.n_steps_taken} log rows; stored in {target}"
                )
                if session.complete:
                    finished = (session.experiment, session.case, session.history)
            _status(session)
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
    command = session.command
    note = f" (clipped: {command.clipped})" if command.clipped else ""
    print(
        f"next: run trial {done}'s command {session.command_file('csv')} (or .npz){note} on "
        "the robot and log it: a CSV with the lines\n"
        f"  # trial = {done}\n  # command = {command.sha256}\n"
        "then the header t, q_<joint>..., dq_<joint>..., tau_<joint>... "
        f"({', '.join(command.joint_names)}); then\n"
        f"  pd-ilc learn {session.folder} --record LOG.csv"
    )


__all__ = ["add", "learn"]
