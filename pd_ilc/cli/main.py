"""The ``pd-ilc`` command line: the parser of every subcommand, and the entry point.

Each subcommand is a module (:mod:`.paper`, :mod:`.run`, :mod:`.compare`, :mod:`.sweep`,
:mod:`.check`, :mod:`.certify`, :mod:`.play` for ``play`` and ``export-html``,
:mod:`.learn`, :mod:`.identify`) with ``add(subparsers)`` and a command ``(args) -> int``
that parses, calls the library and prints; heavy imports happen inside the command that
needs them. Shared printing and argparse types: :mod:`._format`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .._version import __version__
from ..errors import PdIlcError
from . import certify, check, compare, identify, learn, paper, play, run, sweep
from ._format import OutputPathError

_COMMANDS = [
    paper.add,
    play.add_play,
    play.add_export_html,
    check.add,
    certify.add,
    compare.add,
    run.add,
    sweep.add,
    learn.add,
    identify.add,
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
    try:
        args = parser.parse_args(argv)
    except OutputPathError as exc:  # an output path, refused before anything runs
        words = list(sys.argv[1:] if argv is None else argv)
        command = next((w for w in words if not w.startswith("-")), "")
        print(f"pd-ilc {command}: error: {exc}", file=sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except PdIlcError as exc:
        print(f"pd-ilc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`pd-ilc ... | head`): the work is done (and stored), the
        # rest of the output has nowhere to go. Python's documented recipe: point stdout
        # at devnull so that the exit does not raise again while flushing.
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # the environment (a device, a limit), not the input: no traceback
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"pd-ilc {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            f"pd-ilc {args.command}: error: out of memory; use fewer trials, a coarser dt or "
            "a shorter duration",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
