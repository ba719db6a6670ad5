"""The ``pd-ilc`` command line: parse, call the library, print.

Each subcommand is a pair ``_add_<name>(subparsers)`` / ``_cmd_<name>(args) -> int``;
heavy imports happen inside the command that needs them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._version import __version__
from ..errors import PdIlcError


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value}")
    return value


class _Progress:
    """Per-trial progress lines on stderr, with elapsed time and an ETA."""

    def __init__(self, label: str, total_runs: int = 1) -> None:
        self.label = label
        self.start = time.perf_counter()
        self.total_runs = total_runs

    def __call__(self, j: int, n: int, record: Any) -> None:
        elapsed = time.perf_counter() - self.start
        eta = elapsed / (j + 1) * (n - j - 1)
        err = ", ".join(f"{x:.3g}" for x in record.metrics.max_abs_error)
        print(
            f"[{self.label}] trial {j + 1}/{n} (beta {record.beta:g}) max|e| = [{err}] rad "
            f"  {elapsed:5.1f} s elapsed, ~{eta:4.1f} s left",
            file=sys.stderr,
            flush=True,
        )


def _trial_table(histories: Sequence[Any]) -> str:
    lines = []
    for hist in histories:
        names = hist.joint_names
        head = " | ".join(
            [f"max|e| {n} [rad]" for n in names] + [f"max|e'| {n} [rad/s]" for n in names]
        )
        lines.append(f"\n{hist.name}")
        lines.append(f"{'trial':>5} | {'beta':>5} | {head}")
        for tr in hist.trials:
            m = tr.metrics
            cells = [
                f"{x:>{len(f'max|e| {n} [rad]')}.3e}"
                for x, n in zip(m.max_abs_error, names, strict=True)
            ]
            cells += [
                f"{x:>{len(f'max|e| {n} [rad/s]') + 1}.3e}"
                for x, n in zip(m.max_abs_velocity_error, names, strict=True)
            ]
            lines.append(f"{tr.index:>5} | {tr.beta:>5g} | " + " | ".join(cells))
    return "\n".join(lines)


# -- paper -----------------------------------------------------------------------------
def _add_paper(sub: Any) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's Section 5 (switched vs fixed gains)")
    p.add_argument(
        "--out", type=Path, help="write histories, Figures 2-7 (PNG) and summary.json here"
    )
    p.add_argument(
        "--variant", choices=["paper", "textbook"], default="paper", help="arm parameters"
    )
    p.add_argument(
        "--trials", type=_positive_int, default=6, help="number of trials (default 6: j = 0..5)"
    )
    p.add_argument(
        "--dt", type=_positive_float, default=1e-3, help="output grid step [s] (default 1e-3)"
    )
    p.add_argument(
        "--rtol", type=_positive_float, default=1e-6, help="integrator relative tolerance"
    )
    p.set_defaults(func=_cmd_paper)


def _cmd_paper(args: argparse.Namespace) -> int:
    from ..sim.simulate import Rodas3
    from ..spec.paper import PAPER_TABLE1, paper_case, run_paper

    case = paper_case(args.variant, n_trials=args.trials, dt=args.dt)
    print(
        f"pd-ilc {__version__}: paper Section 5, variant {args.variant!r}, "
        f"{case.n_trials} trials of {case.duration:g} s, dt = {case.dt:g} s, "
        f"Kp0 = Kd0 = {case.gain:g} I",
        flush=True,
    )
    result = run_paper(
        case,
        integrator=Rodas3(rtol=args.rtol),
        progress=_Progress("switched"),
        progress_fixed=_Progress("fixed"),
    )
    print(_trial_table([result.switched, result.fixed]))
    if case.n_trials >= 2:
        table = result.table1(trial=1)
        print("\nTable 1 (trial j = 1, max over joints):")
        print(f"{'method':<22} {'position [rad]':>15} {'velocity [rad/s]':>17}   paper prints")
        for key, label in (("fixed", "traditional (fixed)"), ("switched", "ILC, gain switching")):
            ours, theirs = table[key], PAPER_TABLE1[key]
            print(
                f"{label:<22} {ours['position_error']:>15.4f} {ours['velocity_error']:>17.4f}   "
                f"{theirs['position_error']:.2f} / {theirs['velocity_error']:.2f}"
            )
    if args.out is not None:
        from ..plots.figures import save_paper_figures

        out: Path = args.out
        out.mkdir(parents=True, exist_ok=True)
        result.switched.save(out / "switched")
        result.fixed.save(out / "fixed")
        (out / "summary.json").write_text(json.dumps(result.summary(), indent=2), encoding="utf-8")
        figures = save_paper_figures(result, out)
        print(
            f"\nwrote {out / 'summary.json'}, histories switched/fixed (.npz + .json), "
            f"{len(figures)} figures:"
        )
        for path in figures:
            print(f"  {path}")
    return 0


# -- play / export-html ----------------------------------------------------------------
def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a trial index >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a trial index >= 0, got {value}")
    return value


def _add_playback_options(p: Any) -> None:
    p.add_argument("dir", type=Path, help="a results folder written by `pd-ilc paper --out`")
    p.add_argument(
        "--case", default="switched", help="which history in DIR (default switched: DIR/switched)"
    )
    p.add_argument(
        "--trial", type=_nonnegative_int, default=None, help="play only this trial (default all)"
    )
    p.add_argument(
        "--speed", type=_positive_float, default=1.0, help="playback speed (default 1: real time)"
    )
    p.add_argument(
        "--robot",
        default=None,
        help="robot to draw (bundled name, URDF path or example-robot-data name); "
        "default the one recorded in the history",
    )


def _playback(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from ..ilc.history import History
    from ..viewer.scene import PlaybackOptions, load_visual_robot

    history = History.load(args.dir / args.case)
    robot = load_visual_robot(args.robot) if args.robot else None
    return history, robot, PlaybackOptions(trial=args.trial, speed=args.speed)


def _add_play(sub: Any) -> None:
    p = sub.add_parser("play", help="serve a history live in meshcat (Ctrl-C stops)")
    _add_playback_options(p)
    p.add_argument("--log", type=Path, default=None, help="meshcat server log file")
    p.set_defaults(func=_cmd_play)


def _cmd_play(args: argparse.Namespace) -> int:
    from ..viewer.scene import serve_history

    history, robot, options = _playback(args)
    with serve_history(history, robot, options, log_path=args.log) as (server, info):
        print(
            f"serving {args.dir / args.case} ({len(options.trials(history.n_trials))} trial(s), "
            f"{info.playback.duration:.1f} s at speed {options.speed:g}); open\n"
            f"{server.web_url}\n"
            f"(meshcat server pid {server.pid}, log {server.log_path}); Ctrl-C stops",
            flush=True,
        )
        try:
            while server.process is not None and server.process.poll() is None:
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("stopping the meshcat server", flush=True)
            return 0
    print("pd-ilc play: the meshcat server exited; see its log", file=sys.stderr)
    return 1


def _add_export_html(sub: Any) -> None:
    p = sub.add_parser(
        "export-html", help="write a history as one self-contained HTML page (meshcat)"
    )
    _add_playback_options(p)
    p.add_argument("out", type=Path, help="the .html file to write")
    p.set_defaults(func=_cmd_export_html)


def _cmd_export_html(args: argparse.Namespace) -> int:
    from ..viewer.scene import export_html

    history, robot, options = _playback(args)
    path = export_html(history, args.out, robot, options)
    size = path.stat().st_size / 1e6
    print(f"wrote {path} ({size:.1f} MB); open it in a browser (no server needed)")
    return 0


# -- check / compare (analysis) ---------------------------------------------------------
def _add_check(sub: Any) -> None:
    p = sub.add_parser(
        "check",
        help="evaluate the paper's sufficient gain conditions (eq. 10) along qd",
        description="Evaluate eq. 10 (sufficient, first-order conditions) for Kd0 and "
        "K = Kp0/Kd0 along the desired trajectory, under both readings of the sign of F/K, "
        "and the smallest scale s such that s Kd0 satisfies them.",
    )
    p.add_argument("experiment", help="an experiment TOML file, or 'paper'")
    p.add_argument("--json", type=Path, help="write the report as JSON here")
    p.add_argument("--plot", type=Path, help="write a PNG of the margins along t here")
    p.add_argument(
        "--reading",
        choices=["eq10", "proof"],
        default="eq10",
        help="sign of F/K in lr for the verdict: 'eq10' (-2F/K, default) or 'proof' (+2F/K)",
    )
    p.add_argument(
        "--dt", type=_positive_float, help="evaluation grid step [s] (default the experiment's)"
    )
    p.set_defaults(func=_cmd_check)


def _cmd_check(args: argparse.Namespace) -> int:
    from ..analysis.conditions import check_conditions
    from ..runs.compare import load_case

    case = load_case(args.experiment)
    report = check_conditions(
        case.robot,
        case.trajectory,
        kp0=case.kp0,
        kd0=case.kd0,
        duration=case.duration,
        dt=case.dt if args.dt is None else args.dt,
        verdict_reading=args.reading,
    )
    print(
        f"pd-ilc {__version__}: eq. 10 for {case.name!r} along qd on [0, {case.duration:g}] s "
        f"({report.t.size} samples), K = {report.k:g}"
    )
    print(f"{'reading':<8} {'lp_min':>10} {'lr_min':>10} {'coupling':>12} {'ok':>5} {'min s':>8}")
    for name, m in report.readings.items():
        tag = "  <- verdict" if name == report.verdict_reading else ""
        print(
            f"{name:<8} {m.lp_min:>10.4g} {m.lr_min:>10.4g} {m.coupling_margin:>12.4g} "
            f"{'yes' if m.satisfied else 'no':>5} {report.min_scales[name]:>8.4g}{tag}"
        )
    v = report.verdict
    print(
        f"lp min at t = {v.t_lp_min:.3f} s, lr min at t = {v.t_lr_min:.3f} s, coupling norm "
        f"max at t = {v.t_coupling_norm_max:.3f} s"
    )
    verdict = "satisfied" if report.satisfied else "NOT satisfied"
    print(f"verdict ({report.verdict_reading}): {verdict}")
    print(f"note: {report.note}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report.summary(), indent=2), encoding="utf-8")
        print(f"wrote {args.json}")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..plots.figures import plot_conditions

        fig = plt.figure(figsize=(11.5, 6.5))
        plot_conditions(report, axes=fig.subplots(2, 1, sharex=True))
        fig.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=110)
        plt.close(fig)
        print(f"wrote {args.plot}")
    return 0


def _csv_names(text: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of names, got {text!r}")
    return names


def _add_compare(sub: Any) -> None:
    from ..runs.compare import LAW_NAMES, SCENARIO_NAMES

    p = sub.add_parser(
        "compare",
        help="run several learning laws over several scenarios (robustness study)",
        description="Laws: "
        + "; ".join(f"{k}: {v}" for k, v in LAW_NAMES.items())
        + ". Scenarios: "
        + ", ".join(SCENARIO_NAMES)
        + ".",
    )
    p.add_argument("experiment", help="an experiment TOML file, or 'paper'")
    p.add_argument(
        "--laws",
        type=_csv_names,
        default=list(LAW_NAMES),
        help=f"comma-separated laws (default all: {','.join(LAW_NAMES)})",
    )
    p.add_argument(
        "--scenarios",
        type=_csv_names,
        default=list(SCENARIO_NAMES),
        help=f"comma-separated scenarios (default all: {','.join(SCENARIO_NAMES)})",
    )
    p.add_argument("--trials", type=_positive_int, help="number of trials (default the case's)")
    p.add_argument(
        "--duration", type=_positive_float, help="trial length [s] (default the case's)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random scenarios")
    p.add_argument("--out", type=Path, help="write tables (CSV, Markdown, JSON) and figures here")
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..runs.compare import compare, load_case, standard_scenarios

    case = load_case(args.experiment)
    if args.trials is not None:
        case = replace(case, n_trials=args.trials)
    scenarios = standard_scenarios(case, args.scenarios, seed=args.seed)
    n_trials = case.n_trials
    print(
        f"pd-ilc {__version__}: compare on {case.name!r}: {len(args.laws)} laws x "
        f"{len(scenarios)} scenarios x {n_trials} trials",
        flush=True,
    )
    start = time.perf_counter()

    def progress(scenario: str, law: str, j: int, n: int, record: Any) -> None:
        print(
            f"[{scenario} / {law}] trial {j + 1}/{n} max|e| = "
            f"{record.metrics.max_abs_error.max():.3g} rad  "
            f"({time.perf_counter() - start:5.1f} s elapsed)",
            file=sys.stderr,
            flush=True,
        )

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
        from ..spec.paper import PAPER_TABLE1

        table = result.table1()
        print("\nTable 1 pair (repeatable scenario, trial j = 1, max over joints):")
        for key in ("fixed", "switched"):
            ours, theirs = table[key], PAPER_TABLE1[key]
            print(
                f"  {key:<9} {ours['position_error']:.4f} rad  "
                f"{ours['velocity_error']:.4f} rad/s   (paper prints "
                f"{theirs['position_error']:.2f} / {theirs['velocity_error']:.2f})"
            )
    if args.out is not None:
        from ..plots.figures import save_comparison_figures

        out: Path = args.out
        out.mkdir(parents=True, exist_ok=True)
        result.to_csv(out / "comparison.csv")
        result.to_csv(out / "comparison_summary.csv", long=False)
        (out / "comparison.md").write_text(result.to_markdown(), encoding="utf-8")
        (out / "comparison.json").write_text(
            json.dumps(result.summary(), indent=2), encoding="utf-8"
        )
        figures = save_comparison_figures(result, out)
        print("\nwrote comparison.csv, comparison_summary.csv, comparison.md, comparison.json")
        print(f"and {len(figures)} figures in {out}")
    return 0


# -- run ---------------------------------------------------------------------------------
def _add_run(sub: Any) -> None:
    p = sub.add_parser("run", help="run an experiment described in a TOML file")
    p.add_argument("experiment", type=Path, help="the experiment file (.toml)")
    p.add_argument("--out", type=Path, help="write histories, figures (PNG) and summary.json here")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last complete trial (each trial is written "
        "as it completes; the resumed histories equal an uninterrupted run)",
    )
    p.set_defaults(func=_cmd_run)


def _cmd_run(args: argparse.Namespace) -> int:
    from ..spec.experiment import load_experiment, run_experiment

    exp = load_experiment(args.experiment)
    print(
        f"pd-ilc {__version__}: experiment {exp.name!r} ({args.experiment}), robot "
        f"{exp.robot.name} ({exp.robot.nv} joints), {len(exp.cases)} case(s) of "
        f"{exp.n_trials} trials of {exp.duration:g} s, dt = {exp.dt:g} s",
        flush=True,
    )
    if args.out is None:
        if args.resume:
            print(
                "pd-ilc run: error: --resume needs --out DIR (the run to continue)",
                file=sys.stderr,
            )
            return 2
        result = run_experiment(exp, progress=lambda name: _Progress(name))
    else:
        from ..results.store import run_stored

        # Crash-safe: each trial is on disk (manifest + checksums) as soon as it completes.
        store, result = run_stored(
            exp, args.out, resume=args.resume, progress=lambda name: _Progress(name)
        )
    print(_trial_table(list(result.histories.values())))
    if args.out is not None:
        from ..plots.experiment import save_experiment_figures

        out: Path = args.out
        figures = save_experiment_figures(result, out)
        store.record_files(figures)
        store.finish(result.summary())
        print(
            f"\nwrote {out / 'summary.json'}, histories {'/'.join(result.histories)} "
            f"(.npz + .json), {len(figures)} figures:"
        )
        for path in figures:
            print(f"  {path}")
    return 0


def _add_sweep(sub: Any) -> None:
    p = sub.add_parser(
        "sweep", help="run a parameter sweep (TOML) in-process, on local processes or on Dask"
    )
    p.add_argument("sweep", type=Path, help="the sweep file (.toml)")
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="result folder: one file per finished point, results.parquet/.csv, figures",
    )
    p.add_argument(
        "--backend",
        choices=["batched", "processes", "dask"],
        default="batched",
        help="batched: this process (compatible points stepped together); processes: a local "
        "process pool; dask: a Dask scheduler (--scheduler). Same metrics on every backend",
    )
    p.add_argument("--scheduler", help="Dask scheduler address, tcp://HOST:PORT (8786 default)")
    p.add_argument("--workers", type=_positive_int, help="processes (default: CPU count)")
    p.add_argument("--chunk-size", type=_positive_int, help="points per task (default: automatic)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in --out: run only the points that are not on disk",
    )
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..results.sweep_folder import run_sweep
    from ..runs.sweep import load_sweep

    if args.scheduler and args.backend != "dask":
        print("pd-ilc sweep: error: --scheduler needs --backend dask", file=sys.stderr)
        return 2
    sweep = load_sweep(args.sweep)
    n_points = len(sweep.points())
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
        progress=lambda state: print(f"[sweep] {state}", file=sys.stderr, flush=True),
    )
    from ..plots.figures import save_sweep_figures
    from ..results.tables import final_rows

    final = final_rows(table)
    failed = final[final["status"] != "ok"]
    x, y, by = sweep.figure_axes()
    figures = [] if x is None else save_sweep_figures(table, args.out, x=x, y=y, by=by)
    print(
        f"{len(final)} points, {len(failed)} failed; final max |e| from "
        f"{final['max_abs_error'].min():.3g} to {final['max_abs_error'].max():.3g} rad"
    )
    for _, row in failed.head(5).iterrows():
        print(f"  point {row['point']} failed: {row['error']}")
    print(f"wrote {args.out / 'results.parquet'}, {args.out / 'results.csv'}")
    for path in figures:
        print(f"  {path}")
    return 0


_COMMANDS = [
    _add_paper,
    _add_play,
    _add_export_html,
    _add_check,
    _add_compare,
    _add_run,
    _add_sweep,
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="pd-ilc", description="PD-type iterative learning control on Pinocchio"
    )
    parser.add_argument("--version", action="version", version=f"pd-ilc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in _COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pd-ilc``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except PdIlcError as exc:
        print(f"pd-ilc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
