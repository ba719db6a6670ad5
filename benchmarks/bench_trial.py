"""Time per trial: pd-ilc's RODAS3 trial vs a plain Python RK4 loop over pin.aba at 1 ms.

Run:  python benchmarks/bench_trial.py [--repeats 3]

For the paper arm (its Section 5 case, gain 210) and UR5 (inertia-scaled PD, a smooth
SumOfSines motion), 5 s at 1 kHz, all in this process: the RODAS3 trial stepped in C++
(``Rodas3(backend="native")``, the default when built) and in NumPy
(``backend="python"``), and the RK4 loop; prints the medians and the ratios.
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
    backends = ["native", "python"] if pd_ilc.simulate.native_available() else ["python"]
    if len(backends) == 1:
        print("the C++ kernel pd_ilc._rodas3 is not built: timing the NumPy trial only")
    print(
        f"{'robot':8} {'native [ms]':>12} {'python [ms]':>12} {'RK4 1 ms [ms]':>14} "
        f"{'RK4/native':>11} {'RK4/python':>11} {'python/native':>14}"
    )
    for name in ("paper", "ur5"):
        robot, traj, gain, dist = case(name)
        times = {}
        for backend in backends:
            settings = pd_ilc.Rodas3(backend=backend)
            times[backend] = median_time(
                lambda: pd_ilc.simulate_trial(
                    robot, traj, t=t, kp=gain, kd=gain, disturbance=dist, integrator=settings
                ),
                args.repeats,
            )
        tb = median_time(
            lambda: rk4_trial(robot, traj, gain, 1e-3, args.duration, dist), args.repeats
        )
        tn = times.get("native", float("nan"))
        tp = times["python"]
        print(
            f"{name:8} {1e3 * tn:12.1f} {1e3 * tp:12.1f} {1e3 * tb:14.1f} "
            f"{tb / tn:11.2f} {tb / tp:11.2f} {tp / tn:14.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
