"""Writing a benchmark's JSON report, with what was run, where and when.

Every report gets three keys beside its numbers, read by the documentation's benchmark
page: ``command`` (the command line that produced it), ``machine`` (OS, processor, CPU
count, Python) and ``date`` (UTC, ISO 8601). Kept free of pd-ilc imports, so that the
install benchmark can use it before pd-ilc is installed.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import platform
import shlex
import sys
from pathlib import Path


def _processor() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> str:
    """The machine a benchmark ran on, in one line."""
    return (
        f"{platform.platform()}; {_processor()}; {os.cpu_count()} CPUs; "
        f"Python {platform.python_version()}"
    )


def command(argv: list[str] | None = None) -> str:
    """The command line of this process, as it could be typed again."""
    words = list(sys.argv if argv is None else argv)
    if words:
        script = Path(words[0])
        with contextlib.suppress(ValueError):  # a script outside the working folder
            script = script.resolve().relative_to(Path.cwd())
        words[0] = script.as_posix()
    return shlex.join(["python", *words])


def measured() -> dict[str, str]:
    """``{"command", "machine", "date"}`` for this run."""
    date = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    return {"command": command(), "machine": machine(), "date": date.isoformat()}


def write_report(path: Path | None, report: dict) -> None:
    """Write a benchmark's report as JSON to ``path`` (its folder made), if one is given.

    The report's own ``command``, ``machine`` and ``date`` keys are replaced by this run's.
    """
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**report, **measured()}, indent=2) + "\n", encoding="utf-8")
    print(f"\nwrote {path}")
