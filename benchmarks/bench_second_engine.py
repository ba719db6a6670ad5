"""The second engine: the same experiments on pd-ilc's plant and on MuJoCo.

Run:  python benchmarks/bench_second_engine.py [--substeps 4] [--out FILE.json]

For the paper case (both laws) and the UR5 example: max |e| per trial on each engine and
their relative difference, and the wall time per trial of each engine (one run each, so
the times are one sample; the ratio is what to read). MuJoCo runs RK4 with ``--substeps``
steps per grid step, the PD law applied at every stage.

Then the UR5 example under the arm's sampled controller (1 kHz, zero-order hold, delay 0)
for three trials (from trial 3 on, the paper's schedule raises the gains beyond what the
sampled loop keeps stable, and both engines diverge alike), the same on both engines:
pd-ilc's sampled plant at its default tolerance, MuJoCo with the held torque written to
``data.ctrl`` once per tick, at one substep and at ``--substeps``. The relative difference
of max |e| says how close each MuJoCo setting is; the time per trial is the best of
``--repeats`` runs of the experiment.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _report import write_report

import pd_ilc
from pd_ilc.config.experiment import bundled_experiment, load_experiment
from pd_ilc.model.controller import JointController
from pd_ilc.runs import run_experiment

ROOT = Path(__file__).parents[1]
#: The arm's controller of the sampled rows: 1 kHz, zero-order hold, no delay.
HELD = JointController(1000.0, "zoh", 0)
#: Trials of the sampled rows (the paper schedule's gains stay stable in trials 0-2).
HELD_TRIALS = 3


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


def _sampled_rows(substeps: int, repeats: int) -> list[dict[str, object]]:
    """The UR5 example under :data:`HELD` on pd-ilc's plant and on MuJoCo (data.ctrl)."""
    ours = load_experiment(ROOT / "examples" / "ur5.toml").replace(
        controller=HELD, n_trials=HELD_TRIALS
    )
    e_ours, s_ours = _best(ours, repeats)
    rows = []
    for steps in sorted({1, substeps}):
        mujoco = ours.replace(plant=pd_ilc.MujocoPlant(ours.robot, substeps=steps))
        e_mujoco, s_mujoco = _best(mujoco, repeats)
        a, b = np.array(e_ours["ur5"]), np.array(e_mujoco["ur5"])
        rows.append(
            {
                "experiment": "ur5",
                "case": "ur5",
                "controller": HELD.describe(),
                "mujoco_substeps": steps,
                "max_abs_error_pd_ilc": a.tolist(),
                "max_abs_error_mujoco": b.tolist(),
                "relative_difference": (np.abs(b - a) / a).tolist(),
                "seconds_per_trial_pd_ilc": s_ours,
                "seconds_per_trial_mujoco": s_mujoco,
                "ratio": s_mujoco / s_ours,
            }
        )
        print(f"\nur5 under a {HELD.frequency:g} Hz zoh PD, MuJoCo {steps} substep(s):")
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            print(f"  {j}  {x:.4e}  {y:.4e}  {abs(y - x) / x:.1e}")
        print(
            f"  time per trial: pd-ilc {s_ours:.3f} s, MuJoCo {s_mujoco:.3f} s "
            f"({s_mujoco / s_ours:.2f}x)"
        )
    return rows


def _best(
    experiment: pd_ilc.config.experiment.Experiment, repeats: int
) -> tuple[dict[str, list[float]], float]:
    """The errors of one run and the best time per trial over ``repeats`` runs."""
    runs = [_timed(experiment) for _ in range(repeats)]
    return runs[0][0], min(seconds for _, seconds in runs)


def main(argv: list[str] | None = None) -> int:
    """Print the agreement tables; ``--out`` also writes them as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--substeps", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3, help="runs of each sampled row")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = []
    for label, path in (
        ("paper", bundled_experiment("paper")),
        ("ur5", ROOT / "examples" / "ur5.toml"),
    ):
        ours = load_experiment(path)
        mujoco = ours.replace(plant=pd_ilc.MujocoPlant(ours.robot, substeps=args.substeps))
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
    payload = {
        "mujoco_substeps": args.substeps,
        "mujoco_integrator": "RK4",
        "rows": rows,
        "sampled_rows": _sampled_rows(args.substeps, args.repeats),
    }
    write_report(args.out, payload)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
