"""A fresh install (issue 15): README command 1's ``pip install .`` in a new venv, timed.

Run:  python benchmarks/bench_install.py [--out FILE.json] [--keep]

Clones the repository's committed state into a temporary folder (a checkout's own
``build/`` folder would let setuptools reuse its object files), creates a virtual
environment there, runs ``python -m pip install <clone>`` in it under ``/usr/bin/time -v``
(GNU time) and prints the wall time and the peak resident memory of the largest process
(the C++ compiler, when the kernel builds), then checks that the installed package imports
its C++ kernel. The pip cache is used as it is (a first install on a new machine also
downloads the wheels).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import write_report

ROOT = Path(__file__).parents[1]


def main(argv: list[str] | None = None) -> int:
    """Print wall time and peak memory of a fresh install; ``--out`` writes them as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--keep", action="store_true", help="keep the venv (its path is printed)")
    args = parser.parse_args(argv)
    gnu_time = shutil.which("time") or "/usr/bin/time"
    folder = Path(tempfile.mkdtemp(prefix="pd-ilc-install-"))
    try:
        source = folder / "pd-ilc"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(source)], check=True)
        subprocess.run([sys.executable, "-m", "venv", str(folder / "venv")], check=True)
        python = folder / "venv" / "bin" / "python"
        start = time.perf_counter()
        done = subprocess.run(
            [gnu_time, "-v", str(python), "-m", "pip", "install", "-q", str(source)],
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - start
        if done.returncode != 0:
            print(done.stdout, done.stderr, sep="\n", file=sys.stderr)
            return 1
        peak = re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)
        peak_mb = int(peak.group(1)) / 1024 if peak else float("nan")
        probe = subprocess.run(
            [str(python), "-c", "import pd_ilc.sim.native as n; print(n.native_available())"],
            capture_output=True,
            text=True,
            cwd=folder,
        )
        native = probe.stdout.strip() == "True"
        print(
            f"fresh install: {wall:.0f} s wall, peak memory {peak_mb:.0f} MB, C++ kernel {native}"
        )
        payload = {
            "wall_seconds": round(wall, 1),
            "peak_memory_mb": round(peak_mb),
            "native_kernel": native,
        }
        write_report(args.out, payload)
    finally:
        if args.keep:
            print(f"kept {folder / 'venv'}")
        else:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
