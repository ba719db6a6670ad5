"""A trial under the arm's sampled controller: the C++ kernel against a plain RK4 loop.

Run:  python benchmarks/bench_sampled.py [--repeats 3] [--duration 5] [--out FILE.json]

UR5 (inertia-scaled PD, a SumOfSines motion about its working pose, no feedforward),
``--duration`` s on the 1 kHz grid under a 1 kHz zero-order-hold PD with one tick of
delay. Timed, from one run (medians over ``--repeats``; the Python loops once):

- the kernel's sampled trial (Dormand-Prince 5(4) per grid interval) at the loosest
  tolerance of a ladder whose largest q error is at most the RK4 loop's;
- the plain fixed-step loop with the same hold (RK4 at tick/16 over ``pin.aba``, written
  here as a careful user would);
- the NumPy reference of the sampled loop (SciPy DOP853 per grid interval) at the
  default tolerance;
- the continuous PD with the default integrator (``simulate_trial`` without a controller).

Errors are the largest |q - q_ref| against the NumPy reference at rtol 1e-12, atol 1e-13
(an independent method, SciPy's DOP853); the errors of the two references against each
other are about as small as that of the RK4 loop, so "at most the RK4 loop's" is read to
within 1e-13 rad (round-off of a 5 s trial).
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from _common import median_time, write_report

import pd_ilc
from pd_ilc.ilc.gains import default_gains
from pd_ilc.model.controller import JointController
from pd_ilc.model.trajectory import sample
from pd_ilc.sim.integrators import default_integrator

DT = 1e-3  # the grid step and the controller's period [s]
DELAY = 1  # ticks
SUBSTEPS = 16  # the RK4 loop's steps per tick
ROUND_OFF = 1e-13  # [rad]: errors below this are the references' round-off
UR5_TRAJ = pd_ilc.SumOfSines(
    amplitudes=[[0.4]] * 6,
    frequencies=[[2 * np.pi / 5]] * 6,
    phases=[[0.0], [0.6283], [1.2566], [1.8850], [2.5133], [3.1416]],
    offsets=[0.0, -1.2, 1.5, -1.5, -1.57, 0.0],
)
# The kernel's tolerances tried (rtol, atol), loosest first.
LADDER = ((1e-6, 1e-8), (1e-8, 1e-10), (1e-10, 1e-12), (1e-12, 1e-13))


def plain_zoh_loop(robot, grid, kp, kd, delay):
    """RK4 at tick/16 over pin.aba with a zero-order hold and a delay line: q (n, nv).

    At each tick (every grid point) the PD reads the state; the torque read ``delay`` ticks
    earlier acts, held over the tick; before the first reading comes through, tick 0's.
    The reference is sampled once beforehand (the loop is not charged for it).
    """
    model, data = robot.model, robot.model.createData()
    ref = sample(UR5_TRAJ, grid, nv=robot.nv)
    nv, n = robot.nv, grid.size
    h = (grid[1] - grid[0]) / SUBSTEPS
    aba = pin.aba
    q, v = ref.q[0].copy(), ref.dq[0].copy()
    qs, line = np.empty((n, nv)), []
    for k in range(n):
        qs[k] = q
        line.append(kp @ (ref.q[k] - q) + kd @ (ref.dq[k] - v))
        held = line[max(len(line) - 1 - delay, 0)]
        if k == n - 1:
            break
        for _ in range(SUBSTEPS):
            k1v, k1a = v, aba(model, data, q, v, held)
            k2v = v + 0.5 * h * k1a
            k2a = aba(model, data, q + 0.5 * h * k1v, k2v, held)
            k3v = v + 0.5 * h * k2a
            k3a = aba(model, data, q + 0.5 * h * k2v, k3v, held)
            k4v = v + h * k3a
            k4a = aba(model, data, q + h * k3v, k4v, held)
            q = q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            v = v + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
    return qs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    if not pd_ilc.sim.native_available():
        raise SystemExit("the C++ kernel pd_ilc.sim._kernel is not built")
    robot = pd_ilc.load_robot("ur5")
    grid = pd_ilc.time_grid(args.duration, DT)
    gains = default_gains(robot, UR5_TRAJ, 5.0)
    kp, kd = np.asarray(gains.kp0), np.asarray(gains.kd0)
    controller = JointController(1.0 / DT, "zoh", DELAY)

    def trial(integrator, held=True):
        return pd_ilc.simulate_trial(
            robot, UR5_TRAJ, t=grid, kp=kp, kd=kd, integrator=integrator,
            controller=controller if held else None,
        )  # fmt: skip

    reference = trial(pd_ilc.Rodas3(rtol=1e-12, atol=1e-13, backend="python"))

    def error(q):
        return float(np.abs(q - reference.q).max())

    start = time.perf_counter()
    rk4_q = plain_zoh_loop(robot, grid, kp, kd, DELAY)
    rk4_seconds = time.perf_counter() - start
    rk4_error = error(rk4_q)

    ladder = []
    for rtol, atol in LADDER:
        settings = pd_ilc.Rodas3(rtol=rtol, atol=atol)
        result = trial(settings)
        seconds = median_time(lambda: trial(settings), args.repeats)
        row = {
            "rtol": rtol,
            "atol": atol,
            "seconds": seconds,
            "steps": result.n_steps_taken,
            "max_q_error_rad": error(result.q),
        }
        ladder.append(row)
    bound = max(rk4_error, ROUND_OFF)
    matched = next((r for r in ladder if r["max_q_error_rad"] <= bound), ladder[-1])

    numpy_settings = pd_ilc.Rodas3(backend="python")
    start = time.perf_counter()
    numpy_result = trial(numpy_settings)
    numpy_seconds = time.perf_counter() - start

    default = default_integrator()
    continuous_seconds = median_time(lambda: trial(default, held=False), args.repeats)

    report = {
        "robot": "ur5",
        "duration_s": args.duration,
        "controller": controller.describe(),
        "repeats": args.repeats,
        "rk4_loop": {"substeps_per_tick": SUBSTEPS, "seconds": rk4_seconds,
                     "max_q_error_rad": rk4_error},
        "kernel_ladder": ladder,
        "kernel_matched": matched,
        "kernel_meets_rk4_accuracy": matched["max_q_error_rad"] <= bound,
        "numpy_reference": {"seconds": numpy_seconds,
                            "max_q_error_rad": error(numpy_result.q),
                            "rtol": numpy_settings.rtol, "atol": numpy_settings.atol},
        "continuous_default": {"integrator": default.describe(), "seconds": continuous_seconds},
        "speedup_over_rk4_loop": rk4_seconds / matched["seconds"],
        "ratio_to_continuous_default": matched["seconds"] / continuous_seconds,
        "speedup_over_numpy_reference": numpy_seconds / matched["seconds"],
    }  # fmt: skip
    print(f"UR5, {args.duration:g} s at 1 kHz, zoh, delay {DELAY}")
    print(f"  RK4 loop (tick/{SUBSTEPS}): {rk4_seconds:8.3f} s  max q error {rk4_error:.2e} rad")
    for r in ladder:
        print(
            f"  kernel rtol {r['rtol']:.0e}:  {r['seconds']:8.4f} s  "
            f"max q error {r['max_q_error_rad']:.2e} rad  ({r['steps']} steps)"
        )
    print(f"  NumPy reference:     {numpy_seconds:8.3f} s")
    print(f"  continuous default:  {continuous_seconds:8.4f} s")
    print(
        f"  matched kernel (rtol {matched['rtol']:.0e}): "
        f"{report['speedup_over_rk4_loop']:.1f}x faster than the RK4 loop, "
        f"{report['ratio_to_continuous_default']:.2f}x the continuous default"
    )
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
