"""Time per trial at equal accuracy: pd-ilc's trial vs a plain Python RK4 loop.

Run:  python benchmarks/bench_trial.py [--repeats 5] [--duration 5] [--out FILE.json]

For the paper arm (its Section 5 case at gain 210, RK4 stable at 1 ms there, and at the
paper's gain 2100, where RK4 at 1 ms blows up and runs at dt = 0.2 ms) and UR5
(inertia-scaled PD, a smooth SumOfSines motion), trials of ``--duration`` s on the 1 kHz
grid, all in this process, medians over ``--repeats``:

- the plain Python RK4 loop over ``pin.aba`` (the issue's baseline), and its state error
  against a converged reference (RODAS3 at rtol 1e-11);
- pd-ilc's default trial (``Rodas4P2()``: C++, free steps, rtol 1e-6), the former default
  (``Rodas3()`` on the grid, C++) and the NumPy one;
- pd-ilc's ``Rodas4P2``, long RODAS3 steps (``Rodas3(max_stride=32)``), the explicit
  ``Dopri5`` and the multistep ``Bdf`` (all in C++), each over a ladder of tolerances, with
  its error against the same reference.

Two accuracy criteria pick the fastest pd-ilc setting: "as accurate as RK4" (its error at
most RK4's) and "within its tolerance" (its error at most its own rtol; the states are of
order 1 rad, rad/s).

Prints the table and the ratios; ``--out`` writes them as JSON.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import gains_for, median_time, rk4_trial, robot_named, smooth_trajectory, write_report

import pd_ilc

LADDER = ((1e-3, 1e-5), (1e-4, 1e-6), (1e-5, 1e-7), (1e-6, 1e-8), (1e-7, 1e-9))
DOPRI = ((1e-5, 1e-7), (1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10))
Rodas4P2 = ((1e-4, 1e-6), (1e-5, 1e-7), (1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10))
BDF = ((1e-6, 1e-8), (1e-7, 1e-9), (1e-8, 1e-10))


#: RK4's step per case [s]: 1 ms, except at gain 2100, where it blows up (from 1260 on).
RK4_DT = {"paper": 1e-3, "paper-2100": 2e-4, "ur5": 1e-3}


def case(name: str):
    if name.startswith("paper"):
        gain = 2100.0 if name == "paper-2100" else 210.0
        robot = robot_named("paper")
        return robot, pd_ilc.paper_trajectory(), np.full(2, gain), pd_ilc.PaperDisturbance()
    robot = robot_named(name)
    return robot, smooth_trajectory(robot), gains_for(robot), None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    t = pd_ilc.time_grid(args.duration, 1e-3)
    native = pd_ilc.sim.native_available()
    if not native:
        print("the C++ kernel pd_ilc.sim._kernel is not built: timing the NumPy trial only")
    report: dict = {"duration_s": args.duration, "repeats": args.repeats, "robots": {}}
    for name in ("paper", "paper-2100", "ur5"):
        robot, traj, gain, dist = case(name)

        def trial(settings, robot=robot, traj=traj, gain=gain, dist=dist):
            return pd_ilc.simulate_trial(
                robot, traj, t=t, kp=gain, kd=gain, disturbance=dist, integrator=settings
            )

        ref = trial(pd_ilc.Rodas3(rtol=1e-11, atol=1e-13))
        reference = np.hstack([ref.q, ref.dq])

        def error(states: np.ndarray) -> float:
            return float(np.abs(states - reference).max())

        dt = RK4_DT[name]
        every = round(1e-3 / dt)  # RK4's states on the 1 ms grid
        rk4_s = median_time(lambda: rk4_trial(robot, traj, gain, dt, args.duration, dist), 3)
        rk4_err = error(rk4_trial(robot, traj, gain, dt, args.duration, dist)[::every])
        rows = []
        default = pd_ilc.sim.integrators.default_integrator()
        settings_list = [(f"default ({default.name}, rtol 1e-6)", default)]
        if native:
            settings_list.append(("rodas3 grid, rtol 1e-6 (C++)", pd_ilc.Rodas3()))
        settings_list.append(("numpy (grid, rtol 1e-6)", pd_ilc.Rodas3(backend="python")))
        if native:
            for rtol, atol in Rodas4P2:
                label = f"rodas4p2, rtol {rtol:g}"
                settings_list.append((label, pd_ilc.Rodas4P2(rtol=rtol, atol=atol)))
            for rtol, atol in LADDER:
                label = f"long steps, rtol {rtol:g}"
                settings_list.append((label, pd_ilc.Rodas3(rtol=rtol, atol=atol, max_stride=32)))
            for rtol, atol in DOPRI:
                label = f"dopri5, rtol {rtol:g}"
                settings_list.append((label, pd_ilc.Dopri5(rtol=rtol, atol=atol)))
            for rtol, atol in BDF:
                label = f"bdf, rtol {rtol:g}"
                settings_list.append((label, pd_ilc.Bdf(rtol=rtol, atol=atol)))
        for label, settings in settings_list:
            res = trial(settings)
            seconds = median_time(lambda: trial(settings), args.repeats)
            rows.append(
                {
                    "setting": label,
                    "integrator": settings.describe(),
                    "seconds": seconds,
                    "error": error(np.hstack([res.q, res.dq])),
                    "steps": res.n_steps_taken,
                    "rk4_over_this": rk4_s / seconds,
                }
            )
        equal = [r for r in rows if r["error"] <= rk4_err]
        within = [r for r in rows if r["error"] <= r["integrator"]["rtol"]]
        best = min(equal, key=lambda r: r["seconds"]) if equal else None
        best_tol = min(within, key=lambda r: r["seconds"]) if within else None
        print(
            f"\n{name}: {args.duration:g} s at 1 kHz; plain Python RK4, dt = {dt * 1e3:g} ms: "
            f"{1e3 * rk4_s:.1f} ms, state error {rk4_err:.1e} (vs RODAS3 at rtol 1e-11)"
        )
        print(f"  {'pd-ilc setting':28} {'ms':>8} {'error':>9} {'steps':>6} {'RK4/this':>9}")
        for r in rows:
            picks = (("as accurate as RK4", best), ("within rtol", best_tol))
            marks = [m for m, b in picks if r is b]
            mark = f"  <- fastest {', '.join(marks)}" if marks else ""
            print(
                f"  {r['setting']:28} {1e3 * r['seconds']:8.1f} {r['error']:9.1e} "
                f"{r['steps']:6d} {r['rk4_over_this']:9.2f}{mark}"
            )
        first = rows[0]
        default_ok = first["error"] <= rk4_err
        print(
            f"  default: {first['rk4_over_this']:.2f}x faster than RK4, error "
            f"{first['error']:.1e} ({'at most' if default_ok else 'above'} RK4's)"
        )
        report["robots"][name] = {
            "nv": robot.nv,
            "rk4_dt": dt,
            "default": first["setting"],
            "rk4_over_default": first["rk4_over_this"],
            "default_as_accurate_as_rk4": default_ok,
            "rk4_seconds": rk4_s,
            "rk4_error": rk4_err,
            "pd_ilc": rows,
            "as_accurate_as_rk4": None if best is None else best["setting"],
            "rk4_over_pd_ilc_as_accurate": None if best is None else best["rk4_over_this"],
            "within_tolerance": None if best_tol is None else best_tol["setting"],
            "rk4_over_pd_ilc_within_tolerance": None
            if best_tol is None
            else best_tol["rk4_over_this"],
        }
        for label, b in (("as accurate as RK4", best), ("within its tolerance", best_tol)):
            if b is None:
                print(f"  {label}: no pd-ilc setting")
            else:
                print(f"  {label}: {b['rk4_over_this']:.2f}x faster than RK4 ({b['setting']})")
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
