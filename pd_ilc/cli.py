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

from ._version import __version__
from .errors import PdIlcError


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
    from .paper import PAPER_TABLE1, paper_case, run_paper
    from .simulate import Rodas3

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
        from .plots import save_paper_figures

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
    from .history import History
    from .viewer import PlaybackOptions, load_visual_robot

    history = History.load(args.dir / args.case)
    robot = load_visual_robot(args.robot) if args.robot else None
    return history, robot, PlaybackOptions(trial=args.trial, speed=args.speed)


def _add_play(sub: Any) -> None:
    p = sub.add_parser("play", help="serve a history live in meshcat (Ctrl-C stops)")
    _add_playback_options(p)
    p.add_argument("--log", type=Path, default=None, help="meshcat server log file")
    p.set_defaults(func=_cmd_play)


def _cmd_play(args: argparse.Namespace) -> int:
    from .viewer import serve_history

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
    from .viewer import export_html

    history, robot, options = _playback(args)
    path = export_html(history, args.out, robot, options)
    size = path.stat().st_size / 1e6
    print(f"wrote {path} ({size:.1f} MB); open it in a browser (no server needed)")
    return 0


_COMMANDS = [_add_paper, _add_play, _add_export_html]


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
