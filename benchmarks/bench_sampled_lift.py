"""One norm-optimal update on the lifted model of the sampled loop, against one sampled trial.

Run:  python benchmarks/bench_sampled_lift.py [--repeats 3] [--duration 5] [--out FILE.json]

The UR5 example (examples/ur5.toml: default gains, the URDF's torque limit) for
``--duration`` s on the 1 kHz grid, under a 1 kHz zero-order-hold PD with one tick of
delay. Timed (medians over ``--repeats``):

- one simulated sampled trial (the C++ kernel, the default integrator settings), the
  trial the law is linearised along;
- the lifted model of the sampled loop along it (``lift_trial`` with the controller,
  NumPy);
- the norm-optimal Riccati step on that model (NumPy, state (3 + delay) nv);
- one norm-optimal update as the law runs it (``norm_optimal_update``: the two);
- the same update and trial for the continuous PD (the C++ kernel's lift and Riccati
  recursion), for comparison.

The ratio reported is the update's time over the sampled trial's.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import median_time, write_report

import pd_ilc
from pd_ilc._validation import as_gain_matrix
from pd_ilc.config.experiment import load_experiment
from pd_ilc.ilc.laws.model_based import stacked_error
from pd_ilc.ilc.laws.norm_optimal import norm_optimal_step, norm_optimal_update
from pd_ilc.ilc.lifted import lift_trial
from pd_ilc.model.controller import JointController

ROOT = Path(__file__).parents[1]
DELAY = 1  # ticks


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    experiment = load_experiment(ROOT / "examples" / "ur5.toml")
    robot, trajectory = experiment.robot, experiment.trajectory
    base = experiment.base_law()
    kp = as_gain_matrix(base.kp0, robot.nv, "kp0")
    kd = as_gain_matrix(base.kd0, robot.nv, "kd0")
    limit = experiment.settings.torque_limit
    dt = experiment.settings.dt
    grid = pd_ilc.time_grid(args.duration, dt)
    controller = JointController(1.0 / dt, "zoh", DELAY)
    nv = robot.nv
    q = np.concatenate([np.ones(nv), 1e-2 * np.ones(nv)])
    r = np.full(nv, 1e-12)

    def trial(held: bool):
        return pd_ilc.simulate_trial(
            robot, trajectory, t=grid, kp=kp, kd=kd, torque_limit=limit,
            controller=controller if held else None,
        )  # fmt: skip

    report: dict = {
        "robot": robot.name,
        "duration_s": args.duration,
        "controller": controller.describe(),
        "repeats": args.repeats,
    }
    for held in (True, False):
        along = trial(held)
        error = stacked_error(along)
        own = controller if held else None

        def update():
            return norm_optimal_update(
                robot, along, error, q, r, kp=kp, kd=kd, torque_limit=limit, controller=own
            )

        model, du = update()
        row = {
            "trial_seconds": median_time(lambda: trial(held), args.repeats),
            "update_seconds": median_time(update, args.repeats),
            "n_state": model.n_state,
            "update_max_abs_nm": float(np.abs(du).max()),
        }
        if held:
            row["lift_seconds"] = median_time(
                lambda: lift_trial(
                    robot, along, kp=kp, kd=kd, torque_limit=limit, controller=controller
                ),
                args.repeats,
            )
            row["riccati_seconds"] = median_time(
                lambda: norm_optimal_step(model, error, q, r), args.repeats
            )
        row["update_over_trial"] = row["update_seconds"] / row["trial_seconds"]
        report["sampled" if held else "continuous"] = row
        label = f"{controller.frequency:g} Hz zoh, delay {DELAY}" if held else "continuous PD"
        print(
            f"{label}: trial {row['trial_seconds'] * 1e3:.1f} ms, norm-optimal update "
            f"{row['update_seconds'] * 1e3:.1f} ms (state {row['n_state']}): update / trial "
            f"{row['update_over_trial']:.2f}"
        )
        if held:
            print(
                f"  of which the lift {row['lift_seconds'] * 1e3:.1f} ms, the Riccati step "
                f"{row['riccati_seconds'] * 1e3:.1f} ms"
            )
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
