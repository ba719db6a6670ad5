"""``pd-ilc run``: run an experiment described in a TOML file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._version import __version__
from ._format import (
    Progress,
    add_no_figures,
    output_folder,
    print_written,
    saturation_lines,
    trial_table,
)


def add(sub: Any) -> None:
    """Add the ``run`` subcommand to ``sub``."""
    p = sub.add_parser("run", help="run an experiment described in a TOML file")
    p.add_argument("experiment", type=Path, help="the experiment file (.toml)")
    p.add_argument(
        "--out", type=output_folder(), help="write histories, figures (PNG) and summary.json here"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last complete trial (each trial is written "
        "as it completes; the resumed histories equal an uninterrupted run)",
    )
    add_no_figures(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the experiment (crash-safe into ``--out``), print its trials."""
    from ..config.experiment import load_experiment
    from ..runs.experiments import run_experiment

    exp = load_experiment(args.experiment)
    print(
        f"pd-ilc {__version__}: experiment {exp.name!r} ({args.experiment}), robot "
        f"{exp.robot.name} ({exp.robot.nv} joints), {len(exp.cases)} case(s) of "
        f"{exp.settings.n_trials} trials of {exp.settings.duration:g} s, "
        f"dt = {exp.settings.dt:g} s",
        flush=True,
    )
    if args.out is None:
        if args.resume:
            print(
                "pd-ilc run: error: --resume needs --out DIR (the run to continue)",
                file=sys.stderr,
            )
            return 2
        result = run_experiment(exp, progress=lambda name: Progress(name))
        _print_trials(list(result.histories.values()))
        return 0
    from ..results import finish_run, run_stored

    # Crash-safe: each trial is on disk (manifest + checksums) as soon as it completes.
    store, result = run_stored(
        exp, args.out, resume=args.resume, progress=lambda name: Progress(name)
    )
    _print_trials(list(result.histories.values()))
    from ..plots import save_experiment_figures

    draw = (lambda d: save_experiment_figures(result, d)) if args.figures else None
    figures = finish_run(store, result, figures=draw)
    print_written(args.out, f"histories {'/'.join(result.histories)}", figures)
    return 0


def _print_trials(histories: list[Any]) -> None:
    print(trial_table(histories))
    for line in saturation_lines(histories):
        print(line, file=sys.stderr)
