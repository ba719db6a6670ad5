"""The model-based benchmark script runs end to end and writes its JSON (tiny sizes)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).parents[1] / "benchmarks"


def test_bench_model_based_smoke(tmp_path):
    out = tmp_path / "mb.json"
    args = ["--duration", "0.2", "--trials", "3", "--repeats", "1", "--growth", "0.1"]
    args += ["--joints", "paper", "--out", str(out)]
    done = subprocess.run(
        [sys.executable, str(BENCH / "bench_model_based.py"), *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    for case in ("paper", "ur5"):
        rows = report["trials"][case]
        assert set(rows) >= {"norm-optimal (trial)", "switched", "fixed", "gradient"}
        # norm-optimal is below the switched law from trial 1 on
        assert (
            rows["norm-optimal (trial)"]["max_abs_error"][2] < rows["switched"]["max_abs_error"][2]
        )
    assert report["ur5_costs"]["norm_optimal_update_s"] > 0
    assert set(report["growth"]) == {"duration", "joints"}
