"""``pd-ilc compare``: several learning laws over several scenarios (robustness study)."""

from __future__ import annotations

import argparse
from typing import Any

from .._version import __version__
from ._format import (
    Progress,
    add_no_figures,
    csv_names,
    output_folder,
    positive_float,
    positive_int,
    table1_text,
)


def add(sub: Any) -> None:
    """Add the ``compare`` subcommand to ``sub``."""
    from ..ilc.laws import LAWS
    from ..runs.compare import DEFAULT_LAWS, SCENARIO_NAMES

    p = sub.add_parser(
        "compare",
        help="run several learning laws over several scenarios (robustness study)",
        description="Laws: "
        + "; ".join(f"{k}: {info.description}" for k, info in LAWS.items())
        + ". Scenarios: "
        + ", ".join(SCENARIO_NAMES)
        + ".",
    )
    p.add_argument("experiment", help="an experiment TOML file, or 'paper'")
    p.add_argument(
        "--laws",
        type=csv_names,
        default=list(DEFAULT_LAWS),
        help=f"comma-separated laws (default: {','.join(DEFAULT_LAWS)})",
    )
    p.add_argument(
        "--scenarios",
        type=csv_names,
        default=list(SCENARIO_NAMES),
        help=f"comma-separated scenarios (default all: {','.join(SCENARIO_NAMES)})",
    )
    p.add_argument("--trials", type=positive_int, help="number of trials (default the case's)")
    p.add_argument("--duration", type=positive_float, help="trial length [s] (default the case's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random scenarios")
    p.add_argument(
        "--out", type=output_folder(), help="write tables (CSV, Markdown, JSON) and figures here"
    )
    add_no_figures(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the comparison, print its table (and Table 1's pair), write ``--out``."""
    from ..config.paper import resolve_experiment
    from ..runs.compare import compare, standard_scenarios

    case = resolve_experiment(args.experiment)
    if args.trials is not None:
        case = case.replace(n_trials=args.trials)
    scenarios = standard_scenarios(case, args.scenarios, seed=args.seed)
    n_trials = case.settings.n_trials
    print(
        f"pd-ilc {__version__}: compare on {case.name!r}: {len(args.laws)} laws x "
        f"{len(scenarios)} scenarios x {n_trials} trials",
        flush=True,
    )
    runs: dict[str, Progress] = {}

    def progress(scenario: str, law: str, j: int, n: int, record: Any) -> None:
        label = f"{scenario} / {law}"
        runs.setdefault(label, Progress(label))(j, n, record)  # a bar per run on a terminal

    result = compare(
        case,
        args.laws,
        scenarios,
        duration=args.duration,
        keep_histories=False,
        progress=progress,
    )
    print()
    print(result.to_markdown())
    for o in result.outcomes.values():
        if o.diverged:
            print(f"{o.scenario} / {o.law}: diverged at trial {o.diverged_trial}")
    names = result.scenario_names
    pair = {"fixed", "switched"} <= set(result.laws)
    if case.name == "paper" and "repeatable" in names and pair and n_trials >= 2:
        print(table1_text(result.table1(), compact=True))
    if args.out is not None:
        from ..plots import save_comparison_figures
        from ..results import write_comparison

        figures = write_comparison(
            result,
            args.out,
            figures=(lambda d: save_comparison_figures(result, d)) if args.figures else None,
        )
        print("\nwrote comparison.csv, comparison_summary.csv, comparison.md, comparison.json")
        print(f"and {len(figures)} figures in {args.out}")
    return 0
