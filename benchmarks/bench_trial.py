"""Time per trial: pd-ilc's RODAS3 trial vs a plain Python RK4 loop over pin.aba at 1 ms.

Run:  python benchmarks/bench_trial.py [--repeats 3]

For the paper arm (its Section 5 case, gain 210) and UR5 (inertia-scaled PD, a smooth
SumOfSines motion), 5 s at 1 kHz, both in this process; prints the medians and the ratio.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse

import numpy as np
from _common import gains_for, median_time, rk4_trial, robot_named, smooth_trajectory

import pd_ilc


def case(name: str):
    robot = robot_named(name)
    if name == "paper":
        return robot, pd_ilc.paper_trajectory(), np.full(2, 210.0), pd_ilc.PaperDisturbance()
    return robot, smooth_trajectory(robot), gains_for(robot), None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args(argv)
    t = pd_ilc.time_grid(args.duration, 1e-3)
    print(f"{'robot':8} {'pd-ilc trial [ms]':>18} {'RK4 1 ms [ms]':>14} {'ratio RK4/pd-ilc':>17}")
    for name in ("paper", "ur5"):
        robot, traj, gain, dist = case(name)

        def ours():
            return pd_ilc.simulate_trial(robot, traj, t=t, kp=gain, kd=gain, disturbance=dist)

        ta = median_time(ours, args.repeats)
        tb = median_time(
            lambda: rk4_trial(robot, traj, gain, 1e-3, args.duration, dist), args.repeats
        )
        print(f"{name:8} {1e3 * ta:18.1f} {1e3 * tb:14.1f} {tb / ta:17.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
