"""The first commands (issue 15, item 3): wall time of ``pd-ilc paper`` and ``pd-ilc run``.

Run:  python benchmarks/bench_commands.py [--repeats 3] [--out FILE.json]

Each command runs as a new process (import, trials, figures, files), as a user types it,
into a fresh temporary ``--out`` folder; prints the median wall time over ``--repeats``.
Targets: ``pd-ilc paper --out DIR`` <= 3 s, ``pd-ilc run examples/ur5.toml --out DIR`` <= 4 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import write_report

ROOT = Path(__file__).parents[1]
COMMANDS = {
    "pd-ilc paper --out DIR": ["paper"],
    "pd-ilc paper --out DIR --no-figures": ["paper", "--no-figures"],
    "pd-ilc run examples/ur5.toml --out DIR": ["run", str(ROOT / "examples" / "ur5.toml")],
    "pd-ilc run examples/ur5.toml --out DIR --no-figures": [
        "run",
        str(ROOT / "examples" / "ur5.toml"),
        "--no-figures",
    ],
}


def _time(words: list[str]) -> float:
    with tempfile.TemporaryDirectory(prefix="pd-ilc-bench-") as folder:
        command = [sys.executable, "-m", "pd_ilc.cli", *words, "--out", str(Path(folder) / "o")]
        env = {**os.environ, "PD_ILC_PROGRESS": "none"}
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, env=env)
        return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    """Print the median wall time of each command; ``--out`` writes them as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    results = {}
    for label, words in COMMANDS.items():
        times = [_time(words) for _ in range(args.repeats)]
        results[label] = round(statistics.median(times), 2)
        print(f"{results[label]:6.2f} s  {label}  (runs: {', '.join(f'{t:.2f}' for t in times)})")
    write_report(args.out, {"repeats": args.repeats, "seconds": results})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
