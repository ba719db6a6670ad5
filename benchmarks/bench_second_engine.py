"""The second engine (issue 14): the same experiments on pd-ilc's plant and on MuJoCo.

Run:  python benchmarks/bench_second_engine.py [--substeps 4] [--out FILE.json]

For the paper case (both laws) and the UR5 example: max |e| per trial on each engine and
their relative difference, and the wall time per trial of each engine (one run each, so
the times are one sample; the ratio is what to read). MuJoCo runs RK4 with ``--substeps``
steps per grid step, the PD law applied at every stage.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
from _report import write_report

import pd_ilc
from pd_ilc.config.experiment import bundled_experiment, load_experiment
from pd_ilc.runs import run_experiment

ROOT = Path(__file__).parents[1]


def _timed(
    experiment: pd_ilc.config.experiment.Experiment,
) -> tuple[dict[str, list[float]], float]:
    t0 = time.perf_counter()
    result = run_experiment(experiment)
    seconds = time.perf_counter() - t0
    n = sum(h.n_trials for h in result.histories.values())
    errors = {
        name: h.metric("max_abs_error").max(axis=1).tolist()
        for name, h in result.histories.items()
    }
    return errors, seconds / n


def main(argv: list[str] | None = None) -> int:
    """Print the agreement table; ``--out`` also writes it as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--substeps", type=int, default=4)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = []
    for label, path in (
        ("paper", bundled_experiment("paper")),
        ("ur5", ROOT / "examples" / "ur5.toml"),
    ):
        ours = load_experiment(path)
        mujoco = dataclasses.replace(
            ours, plant=pd_ilc.MujocoPlant(ours.robot, substeps=args.substeps)
        )
        e_ours, s_ours = _timed(ours)
        e_mujoco, s_mujoco = _timed(mujoco)
        for case in e_ours:
            a, b = np.array(e_ours[case]), np.array(e_mujoco[case])
            rows.append(
                {
                    "experiment": label,
                    "case": case,
                    "max_abs_error_pd_ilc": a.tolist(),
                    "max_abs_error_mujoco": b.tolist(),
                    "relative_difference": (np.abs(b - a) / a).tolist(),
                    "seconds_per_trial_pd_ilc": s_ours,
                    "seconds_per_trial_mujoco": s_mujoco,
                }
            )
            print(f"\n{label} / {case}: trial, max|e| pd-ilc, max|e| MuJoCo, relative difference")
            for j, (x, y) in enumerate(zip(a, b, strict=True)):
                print(f"  {j}  {x:.4e}  {y:.4e}  {abs(y - x) / x:.1e}")
        print(
            f"  time per trial: pd-ilc {s_ours:.3f} s, MuJoCo {s_mujoco:.3f} s "
            f"({s_mujoco / s_ours:.1f}x)"
        )
    payload = {"mujoco_substeps": args.substeps, "mujoco_integrator": "RK4", "rows": rows}
    write_report(args.out, payload)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
