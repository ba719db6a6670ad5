"""The benchmark scripts run end to end and write their JSON (tiny sizes; no timings are
asserted, only that every number they report is there and the accuracies are sane)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).parents[1] / "benchmarks"


def _run(script: str, *args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(BENCH / script), *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_bench_trial_reports_equal_accuracy(tmp_path):
    out = tmp_path / "trial.json"
    printed = _run("bench_trial.py", "--repeats", "1", "--duration", "0.2", "--out", str(out))
    report = json.loads(out.read_text())
    for name in ("paper", "ur5"):
        row = report["robots"][name]
        assert f"{name}:" in printed
        assert 0 < row["rk4_error"] < 1e-2
        errors = [r["error"] for r in row["pd_ilc"]]
        assert all(0 <= e < 1e-2 for e in errors)
        assert all(r["seconds"] > 0 and r["rk4_over_this"] > 0 for r in row["pd_ilc"])
        # the default setting's error is within its rtol (1e-6), so a pick exists
        assert row["within_tolerance"] is not None


@pytest.mark.slow
def test_run_benchmarks_writes_every_robot(tmp_path):
    out = tmp_path / "results.json"
    _run(
        "run_benchmarks.py",
        *("--repeats", "1", "--duration", "0.02", "--batch", "2", "--out", str(out)),
    )
    report = json.loads(out.read_text())
    assert set(report["robots"]) == {"paper", "ur5", "panda", "chain30"}
    for row in report["robots"].values():
        assert row["single_s"] > 0 and row["batched_native_per_trial_s"] > 0
    assert set(report["growth"]) == {"batch", "duration", "joints"}


def test_bench_noise_reports_every_setting(tmp_path):
    out = tmp_path / "noise.json"
    _run("bench_noise.py", "--repeats", "1", "--duration", "0.1", "--out", str(out))
    report = json.loads(out.read_text())
    for rows in report["robots"].values():
        assert len(rows) == 4
        for row in rows:
            assert row["seconds"] > 0 and row["steps"] >= 1 and 0 <= row["q_error"] < 1e-3


def test_bench_chains_reports_equal_accuracy(tmp_path):
    out = tmp_path / "chains.json"
    printed = _run(
        "bench_chains.py",
        *("--repeats", "1", "--duration", "0.02", "--joints", "2", "6", "--out", str(out)),
    )
    report = json.loads(out.read_text())
    assert set(report["chains"]) == {"chain2", "chain6"}
    for name, row in report["chains"].items():
        assert f"{name} (nv" in printed
        assert row["default"]["seconds"] > 0 and row["default"]["n_steps_taken"] >= 1
        assert row["rodas3_grid"]["steps"] >= 20  # RODAS3 steps on the grid: 20 intervals
        assert 0 <= row["default"]["q_error"] < 1e-4
        assert row["reference"]["q_change_at_rtol_1e-10"] < 1e-8
        eq = row["rk4_equal_accuracy"]
        assert eq is not None and eq["q_error"] <= row["default"]["q_error"]
        assert eq["default_over_rk4"] > 0
        assert 0 <= row["tracking_error_rad"] < 0.1
        assert np.isfinite(row["max_real_eigenvalue_per_s"])
        # pd-ilc's own default gains: a stable loop along the motion, tracked, accurate
        dg = row["under_default_gains"]
        assert dg["max_real_eigenvalue_per_s"] < 0 and dg["tracking_error_rad"] < 0.1
        assert dg["n_steps_taken"] >= 1 and 0 <= dg["q_error"] < 1e-4
        assert dg["stiffness_per_s"] > 0
        # an ILC trial after the first (a learned feedforward): accurate as well
        lf = dg["learned_feedforward"]
        assert lf["n_steps_taken"] >= 1 and 0 <= lf["q_error"] < 1e-4
        # SciPy's and pd-ilc's BDF on the same trials: converge as rtol tightens
        bdfs = (row["scipy_bdf"], dg["scipy_bdf"], row["kernel_bdf"], dg["kernel_bdf"])
        for bdf in (*bdfs, lf["kernel_bdf"]):
            assert [b["rtol"] for b in bdf] == [1e-6, 1e-8]
            assert bdf[1]["q_error"] < bdf[0]["q_error"] < 1e-4
            assert bdf[1]["n_steps_taken"] > bdf[0]["n_steps_taken"] >= 1


def test_bench_robust_reports_every_law_and_growth(tmp_path):
    out = tmp_path / "robust.json"
    printed = _run(
        "bench_robust.py",
        *("--repeats", "1", "--duration", "0.05", "--grids", "2", "3", "--parameters", "2"),
        *("--out", str(out)),
    )
    report = json.loads(out.read_text())
    assert report["trial_s"] > 0 and "one simulated trial" in printed
    rows = report["payload_range"]
    assert set(rows) == {"switched (the example's)", "fixed", "norm-optimal (qd)"}
    assert rows["switched (the example's)"]["pairs"] == 5 and rows["fixed"]["pairs"] == 1
    for row in rows.values():
        assert row["points"] == 7 and row["trials_worth"] > 0  # grid 5, 2 refinements
        assert row["verdict"] in {"monotonic", "asymptotic", "not convergent"}
    assert [r["points"] for r in report["growth"]["grid"].values()] == [2, 3]
    assert [r["points"] for r in report["growth"]["parameters"].values()] == [3, 9]


def test_bench_sampled_lift_reports_the_update_and_the_trial(tmp_path):
    out = tmp_path / "sampled_lift.json"
    args = ("--repeats", "1", "--duration", "0.2", "--out", str(out))
    printed = _run("bench_sampled_lift.py", *args)
    report = json.loads(out.read_text())
    assert "update / trial" in printed
    assert report["sampled"]["n_state"] == 4 * 6 and report["continuous"]["n_state"] == 12
    for row in (report["sampled"], report["continuous"]):
        assert row["trial_seconds"] > 0 and row["update_seconds"] > 0
        assert np.isfinite(row["update_max_abs_nm"]) and row["update_over_trial"] > 0


def test_bench_identification_reports_times_and_accuracy(tmp_path):
    out = tmp_path / "identification.json"
    printed = _run(
        "bench_identification.py", "--repeats", "1", "--duration", "1.0", "--out", str(out)
    )
    report = json.loads(out.read_text())
    assert "identification / simulation" in printed
    assert report["simulate_s"] > 0 and report["identify_s"] > 0
    assert report["identify_over_simulate"] > 0 and report["target"] == 1.0
    assert report["mass_error"] < 0.02 and report["friction_error"] < 0.05


def _report_module():
    sys.path.insert(0, str(BENCH))
    try:
        import report
    finally:
        sys.path.remove(str(BENCH))
    return report


def test_every_report_renders_from_its_json():
    report = _report_module()
    for key, entry in report.REPORTS.items():
        text = report.section(key)
        assert f"benchmarks/{entry.file}" in text and "| ---" in text, key


def test_constrained_tables_hold_the_json_numbers_and_the_verdict():
    report = _report_module()
    data = report.load("constrained_results.json")
    horizons, rates = report.constrained_tables(data)
    assert len(horizons.rows) == len(data["horizons"]) and len(rates.rows) == len(
        data["rates_at_2s"]
    )
    for row, run in zip(horizons.rows, data["horizons"], strict=True):
        assert len(row) == len(horizons.header)
        assert row[3] == report.num(run["constrained_update_seconds"], 3)
        assert row[5].startswith(f"{run['update_over_trial']:.0f} / ")
        assert row[7] == str(sum(run["status"]["active_constraints"]))
    met = sum(r["update_over_trial"] <= 10 for r in data["horizons"] + data["rates_at_2s"])
    assert f"met in {met} of {len(horizons.rows) + len(rates.rows)} runs" in horizons.caption
    # a run the limits left infeasible is a row of its own, not an error
    infeasible = {"duration_s": 2.0, "rate_bound": 1.0, "infeasible": "no feasible update"}
    _, more = report.constrained_tables(
        {**data, "rates_at_2s": [*data["rates_at_2s"], infeasible]}
    )
    assert more.rows[-1][:2] == ["1", "infeasible"] and len(more.rows[-1]) == len(more.header)
