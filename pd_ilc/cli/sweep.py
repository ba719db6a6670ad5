"""``pd-ilc sweep``: a parameter sweep (TOML) in-process, on local processes or on Dask."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ._format import add_no_figures, output_folder, positive_int


def add(sub: Any) -> None:
    """Add the ``sweep`` subcommand to ``sub``."""
    p = sub.add_parser(
        "sweep", help="run a parameter sweep (TOML) in-process, on local processes or on Dask"
    )
    p.add_argument("sweep", type=Path, help="the sweep file (.toml)")
    p.add_argument(
        "--out",
        type=output_folder(),
        required=True,
        help="result folder: one file per finished point, results.parquet/.csv, figures",
    )
    p.add_argument(
        "--backend",
        choices=["batched", "processes", "dask"],
        default="batched",
        help="batched: this process (compatible points stepped together); processes: a local "
        "process pool; dask: a Dask scheduler (--scheduler), or a local cluster on 127.0.0.1 "
        "without one. Same metrics on every backend",
    )
    p.add_argument("--scheduler", help="Dask scheduler address, tcp://HOST:PORT (8786 default)")
    p.add_argument("--workers", type=positive_int, help="processes (default: CPU count)")
    p.add_argument("--chunk-size", type=positive_int, help="points per task (default: automatic)")
    p.add_argument(
        "--max-points",
        type=positive_int,
        help="allow a sweep of more points than 100000 (the file's [run] max_points, if any)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in --out: run only the points that are not on disk",
    )
    add_no_figures(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep into ``--out``, add its figures, print the final errors."""
    from ..config.sweep import load_sweep
    from ..results import run_sweep

    if args.scheduler and args.backend != "dask":
        print("pd-ilc sweep: error: --scheduler needs --backend dask", file=sys.stderr)
        return 2
    sweep = load_sweep(args.sweep, max_points=args.max_points)
    n_points = sweep.n_points
    print(
        f"sweep {sweep.name}: {n_points} points x {sweep.trials or 'base'} trials, "
        f"backend {args.backend}",
        file=sys.stderr,
    )
    table = run_sweep(
        sweep,
        args.out,
        backend=args.backend,
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        chunk_size=args.chunk_size,
        progress=_sweep_progress(sweep.name),
    )
    from ..plots import save_sweep_figures
    from ..results import add_files, final_rows

    final = final_rows(table)
    failed = final[final["status"] != "ok"]
    x, y, by = sweep.figure_axes()
    figures = (
        []
        if x is None or not args.figures
        else add_files(args.out, lambda d: save_sweep_figures(table, d, x=x, y=y, by=by))
    )
    ok = final[final["status"] == "ok"]
    spread = (
        f"final max |e| from {ok['max_abs_error'].min():.3g} to "
        f"{ok['max_abs_error'].max():.3g} rad"
        if len(ok)
        else "no point completed"
    )
    print(f"{len(final)} points, {len(failed)} failed; {spread}")
    for _, row in failed.head(5).iterrows():
        print(f"  point {row['point']} failed: {row['error']}")
    print(f"wrote {args.out / 'results.parquet'}, {args.out / 'results.csv'}")
    for path in figures:
        print(f"  {path}")
    if len(final) and not len(ok):
        # A sweep with no result is a failed command, not a result (scripts test the code).
        print(
            f"pd-ilc sweep: error: all {len(final)} points failed (the first: "
            f"{failed['error'].iloc[0]}); see {args.out / 'results.csv'}",
            file=sys.stderr,
        )
        return 1
    return 0


def _sweep_progress(name: str) -> Any:
    """The sweep's progress: a bar of points on a terminal, else a line per chunk."""
    from . import _progress

    task: list[int] = []

    def report(state: Any) -> None:
        if _progress.mode() == "none":
            return
        if not _progress.bar_available():
            print(f"[sweep] {state}", file=sys.stderr, flush=True)
            return
        bars = _progress.bars()
        if not task:
            task.append(bars.add(f"sweep {name}", total=state.total))
        bars.update(task[0], state.done, f"{state.failed} failed")

    return report
