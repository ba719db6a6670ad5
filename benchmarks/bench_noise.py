"""A trial with measurement noise: the default Rodas4P2 against RODAS3 on the grid.

Run:  python benchmarks/bench_noise.py [--repeats 3] [--duration 5] [--out FILE.json]

Measurement noise (1e-4 rad, 1e-3 rad/s, seed 0) enters the replayed forcing sample by
sample, so the forcing has a kink at every grid point. For the paper arm (gain 210, its
disturbance) and UR5 (inertia-scaled PD, a smooth SumOfSines motion), trials of
``--duration`` s on the 1 kHz grid, medians over ``--repeats``: the time, the integrator
steps and the largest q error against RODAS3 at rtol 1e-10 on the grid, for the default
``Rodas4P2()`` and ``Rodas3()`` at rtol 1e-6, and both at rtol 1e-4.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import gains_for, median_time, robot_named, smooth_trajectory, write_report

import pd_ilc

SETTINGS = (
    ("rodas4p2, rtol 1e-6 (default)", pd_ilc.Rodas4P2()),
    ("rodas3 grid, rtol 1e-6", pd_ilc.Rodas3()),
    ("rodas4p2, rtol 1e-4", pd_ilc.Rodas4P2(rtol=1e-4, atol=1e-6)),
    ("rodas3 grid, rtol 1e-4", pd_ilc.Rodas3(rtol=1e-4, atol=1e-6)),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    t = pd_ilc.time_grid(args.duration, 1e-3)
    report: dict = {"duration_s": args.duration, "repeats": args.repeats, "robots": {}}
    rng = np.random.default_rng(0)
    for name in ("paper", "ur5"):
        robot = robot_named(name)
        if name == "paper":
            traj, gain, dist = (
                pd_ilc.paper_trajectory(),
                np.full(2, 210.0),
                pd_ilc.PaperDisturbance(),
            )
        else:
            traj, gain, dist = smooth_trajectory(robot), gains_for(robot), None
        nv = robot.nv
        noise = (
            1e-4 * rng.standard_normal((t.size, nv)),
            1e-3 * rng.standard_normal((t.size, nv)),
        )

        def trial(settings, robot=robot, traj=traj, gain=gain, dist=dist, noise=noise):
            return pd_ilc.simulate_trial(
                robot,
                traj,
                t=t,
                kp=gain,
                kd=gain,
                disturbance=dist,
                measurement_noise=noise,
                integrator=settings,
            )

        ref = trial(pd_ilc.Rodas3(rtol=1e-10, atol=1e-12))
        print(f"\n{name}: {args.duration:g} s at 1 kHz with measurement noise")
        rows = []
        for label, settings in SETTINGS:
            res = trial(settings)
            seconds = median_time(lambda: trial(settings), args.repeats)
            error = float(np.abs(res.q - ref.q).max())
            rows.append(
                {
                    "setting": label,
                    "seconds": seconds,
                    "steps": res.n_steps_taken,
                    "q_error": error,
                }
            )
            print(
                f"  {label:30} {1e3 * seconds:8.1f} ms {res.n_steps_taken:7d} steps "
                f"q error {error:.1e}"
            )
        report["robots"][name] = rows
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
