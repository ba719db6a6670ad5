"""Progress of long commands: a bar on a terminal (rich), one line per step otherwise.

``PD_ILC_PROGRESS`` chooses: ``auto`` (default: a bar when stderr is a terminal), ``bar``,
``lines`` (logs, CI) or ``none``. The bar shows every run of a command (each case of
``pd-ilc run``, both laws of ``pd-ilc paper``, the points of a sweep) with the trial
reached, its max |e|, the elapsed time and the time left; lines say the same, one per trial.
"""

from __future__ import annotations

import atexit
import os
import sys
from typing import Any

MODES = ("auto", "bar", "lines", "none")


def mode() -> str:
    """What ``PD_ILC_PROGRESS`` asks for, ``auto`` resolved against stderr."""
    chosen = os.environ.get("PD_ILC_PROGRESS", "auto").strip().lower()
    if chosen not in MODES:
        chosen = "auto"
    if chosen == "auto":
        return "bar" if sys.stderr.isatty() else "lines"
    return chosen


class _Bars:
    """One rich display for the command, one task per run; stopped when all finish."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        force = os.environ.get("PD_ILC_PROGRESS", "").strip().lower() == "bar"
        console = Console(file=sys.stderr, force_terminal=force or None)
        self.display = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=console,
            transient=False,
        )
        self.totals: dict[int, int] = {}  # the open tasks and their totals
        self.started = False

    def add(self, label: str, total: int, completed: int = 0) -> int:
        if not self.started:
            self.display.start()
            self.started = True
            atexit.register(self.stop)
        task = int(self.display.add_task(label, total=total, completed=completed, status=""))
        self.totals[task] = total
        return task

    def update(self, task: int, completed: int, status: str) -> None:
        self.display.update(task, completed=completed, status=status)  # type: ignore[arg-type]
        if completed >= self.totals.get(task, completed + 1):
            del self.totals[task]
            if not self.totals:
                self.stop()

    def stop(self) -> None:
        if self.started:
            self.display.stop()
            self.started = False


_BARS: _Bars | None = None


def bars() -> _Bars:
    """The command's display (built on first use)."""
    global _BARS
    if _BARS is None or not _BARS.started:
        _BARS = _Bars()
    return _BARS


def bar_available() -> bool:
    """Whether a bar is asked for and rich imports."""
    if mode() != "bar":
        return False
    try:
        import rich  # noqa: F401
    except ImportError:
        return False
    return True


def status_of(record: Any) -> str:
    """The bar's status text for a trial's record: max |e| and the worst joint."""
    err = record.metrics.max_abs_error
    worst = int(err.argmax())
    return f"trial {record.index}: max|e| {err[worst]:.3g} rad (joint {worst})"


__all__ = ["MODES", "bar_available", "bars", "mode", "status_of"]
