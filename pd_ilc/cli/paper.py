"""``pd-ilc paper``: reproduce the paper's Section 5 (switched vs fixed gains)."""

from __future__ import annotations

import argparse
from typing import Any

from .._version import __version__
from ._format import (
    Progress,
    add_no_figures,
    output_folder,
    positive_float,
    positive_int,
    print_written,
    table1_text,
    trial_table,
)


def add(sub: Any) -> None:
    """Add the ``paper`` subcommand to ``sub``."""
    p = sub.add_parser("paper", help="reproduce the paper's Section 5 (switched vs fixed gains)")
    p.add_argument(
        "--out",
        type=output_folder(),
        help="write histories, Figures 2-7 (PNG) and summary.json here",
    )
    p.add_argument(
        "--variant", choices=["paper", "textbook"], default="paper", help="arm parameters"
    )
    p.add_argument(
        "--trials", type=positive_int, default=6, help="number of trials (default 6: j = 0..5)"
    )
    p.add_argument(
        "--dt", type=positive_float, default=1e-3, help="output grid step [s] (default 1e-3)"
    )
    p.add_argument(
        "--rtol", type=positive_float, default=1e-6, help="integrator relative tolerance"
    )
    add_no_figures(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the paper case, print its trials and Table 1, and write ``--out``."""
    from ..config.paper import paper_case
    from ..runs.experiments import run_paper
    from ..sim.integrators import default_integrator

    case = paper_case(args.variant, n_trials=args.trials, dt=args.dt)
    print(
        f"pd-ilc {__version__}: paper Section 5, variant {args.variant!r}, "
        f"{case.n_trials} trials of {case.duration:g} s, dt = {case.dt:g} s, "
        f"Kp0 = Kd0 = {case.gain:g} I",
        flush=True,
    )
    result = run_paper(
        case,
        integrator=default_integrator(rtol=args.rtol),
        progress=Progress("switched"),
        progress_fixed=Progress("fixed"),
    )
    print(trial_table([result.switched, result.fixed]))
    if case.n_trials >= 2:
        print(table1_text(result.table1(trial=1)))
    if args.out is not None:
        from ..plots import save_paper_figures
        from ..results import write_paper

        draw = (lambda d: save_paper_figures(result, d)) if args.figures else None
        figures = write_paper(result, args.out, figures=draw)
        print_written(args.out, "histories switched/fixed", figures)
    return 0
