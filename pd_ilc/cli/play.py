"""``pd-ilc play`` and ``pd-ilc export-html``: a history in 3-D (meshcat), live or as HTML.

Both give the learning page (:mod:`pd_ilc.viewer.page`: the scene beside the errors, with
its trial picker and play/pause/speed); ``play`` also serves the live meshcat scene.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ._format import nonnegative_int, output_file, positive_float


def _add_playback_options(p: Any) -> None:
    p.add_argument("dir", type=Path, help="a results folder written by `pd-ilc paper --out`")
    p.add_argument(
        "--case",
        default=None,
        help="which history in DIR (default: switched, or DIR's only case)",
    )
    p.add_argument(
        "--trial",
        type=nonnegative_int,
        default=None,
        help="the trial shown first (default: each trial in turn, from 0)",
    )
    p.add_argument(
        "--speed", type=positive_float, default=1.0, help="playback speed (default 1: real time)"
    )
    p.add_argument(
        "--robot",
        default=None,
        help="robot to draw (bundled name, URDF path or example-robot-data name); "
        "default the one recorded in the history",
    )


def _history(folder: Path, case: str | None) -> Any:
    """The history ``case`` of a result folder (or of a folder of saved histories)."""
    from ..errors import ConfigError
    from ..ilc.history import History
    from ..results import ResultFolder
    from ..results.folder import MANIFEST

    if not folder.is_dir():
        raise ConfigError(
            f"{folder} is not a folder; give a result folder written by `pd-ilc paper --out` "
            "or `pd-ilc run --out`",
            name="dir",
            value=str(folder),
        )
    if not (folder / MANIFEST).is_file():  # histories saved with History.save
        return History.load(folder / (case or "switched"))
    names = [c.name for c in ResultFolder.open(folder).cases()]
    if case is None:
        case = "switched" if "switched" in names or len(names) != 1 else names[0]
    if case not in names:
        held = f"its cases: {', '.join(names)}" if names else "it holds no case"
        raise ConfigError(
            f"{folder} has no case {case!r}; {held}; choose one with --case",
            name="case",
            value=case,
        )
    return ResultFolder.open(folder).history(case)


def _playback(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from ..viewer import PlaybackOptions, load_visual_robot

    history = _history(args.dir, args.case)
    robot = load_visual_robot(args.robot) if args.robot else None
    return history, robot, PlaybackOptions(trial=args.trial, speed=args.speed)


def add_play(sub: Any) -> None:
    """Add the ``play`` subcommand to ``sub``."""
    p = sub.add_parser("play", help="serve a history live in meshcat (Ctrl-C stops)")
    _add_playback_options(p)
    p.add_argument(
        "--log", type=output_file("--log"), default=None, help="meshcat server log file"
    )
    p.add_argument(
        "--page",
        type=output_file("--page"),
        default=None,
        help="also write the learning page here (default a temporary .html file)",
    )
    p.set_defaults(func=play)


def play(args: argparse.Namespace) -> int:
    """Serve the history in meshcat until Ctrl-C."""
    import tempfile

    from .._files import storage_faults
    from ..viewer import export_html as write_html
    from ..viewer import serve_history

    history, robot, options = _playback(args)
    page = args.page
    if page is None:
        with storage_faults(tempfile.gettempdir()):
            page = Path(tempfile.mkdtemp(prefix="pd_ilc_play_")) / f"{history.name}.html"
    write_html(history, page, robot, options)
    print(f"learning page (no server needed): {page.resolve().as_uri()}", flush=True)
    with serve_history(history, robot, options, log_path=args.log) as (server, info):
        try:  # from the first line on: Ctrl-C as soon as the URL shows stops cleanly
            print(
                f"serving {args.dir / history.name} "
                f"({len(options.trials(history.n_trials))} trial(s), "
                f"{info.playback.duration:.1f} s at speed {options.speed:g}); open\n"
                f"{server.web_url}\n"
                f"(meshcat server pid {server.pid}, log {server.log_path}); Ctrl-C stops",
                flush=True,
            )
            while server.process is not None and server.process.poll() is None:
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("stopping the meshcat server", flush=True)
            return 0
    print("pd-ilc play: the meshcat server exited; see its log", file=sys.stderr)
    return 1


def add_export_html(sub: Any) -> None:
    """Add the ``export-html`` subcommand to ``sub``."""
    p = sub.add_parser(
        "export-html", help="write a history as one self-contained HTML page (meshcat)"
    )
    _add_playback_options(p)
    p.add_argument("out", type=output_file("OUT"), help="the .html file to write")
    p.set_defaults(func=export_html)


def export_html(args: argparse.Namespace) -> int:
    """Write the history as one HTML page."""
    from ..viewer import export_html as write_html

    history, robot, options = _playback(args)
    path = write_html(history, args.out, robot, options)
    size = path.stat().st_size / 1e6
    print(
        f"wrote {path} ({size:.1f} MB): the learning page; open it in a browser (no server needed)"
    )
    return 0
