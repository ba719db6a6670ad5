"""pd-ilc speed benchmarks: one command, a table, and a JSON file.

Run:  python benchmarks/run_benchmarks.py [--repeats 3] [--duration 1.0] [--out FILE.json]

Per robot (paper arm, UR5, Panda arm, a 30-joint chain), all in this process, medians
over ``--repeats``: pd-ilc's single RODAS3 trial on the 1 ms grid, stepped in C++
(``pd_ilc.sim._kernel``, "native") and in NumPy ("python"), the native trial with long steps
(``Rodas3(rtol=1e-4, atol=1e-6, max_stride=32)``, "long"), its batched trial (batch of 32,
time per trial: the NumPy batch stepper, and native members on ``--threads`` threads), the
plain Python RK4 loop over pin.aba at 1 ms, and MuJoCo's ``rollout`` where MuJoCo loads the
URDF; the state error of RK4 and of the long steps against a converged reference. Then the
equal-stability case (paper arm at the paper's gain 2100, where RK4 needs dt <= 2e-4) and
how time grows with batch size, trial length and joints.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import gains_for, median_time, rk4_trial, robot_named, smooth_trajectory, write_report

import pd_ilc
from pd_ilc.sim import TrialSettings, TrialSpec, simulate_batch

ROBOTS = ("paper", "ur5", "panda", "chain30")


def _case(name):
    robot = robot_named(name)
    if name == "paper":
        return robot, pd_ilc.paper_trajectory(), np.full(2, 210.0), pd_ilc.PaperDisturbance()
    return robot, smooth_trajectory(robot), gains_for(robot), None


def _mujoco_rollout(name, duration, batch, repeats):
    """Passive MuJoCo rollout of the same URDF (a URDF carries no actuators, so no PD law)."""
    try:
        import mujoco
        from mujoco import rollout
    except ImportError:
        return None, "mujoco not installed"
    if name != "paper":
        return None, (
            "skipped: only the bundled paper URDF is loaded into MuJoCo (UR5/Panda meshes use "
            "package:// paths MuJoCo does not resolve; the chain is built in code)"
        )
    path = pd_ilc.model.robot.bundled_urdf_path("paper")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with its compiler message
        return None, f"MuJoCo cannot load it: {exc}"
    model.opt.timestep = 1e-3
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(model)
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.zeros((batch, size))
    nstep = round(duration / 1e-3)
    t = median_time(lambda: rollout.rollout(model, data, state, nstep=nstep), repeats)
    return t / batch, "passive rollout, RK4 at 1 ms, one thread"


def _reference_error(robot, traj, gain, dist, duration, states):
    """Max state error against RODAS3 at rtol 1e-9 on a 0.25 ms grid (converged); inf if
    ``states`` is not finite (a blown-up RK4)."""
    if not np.all(np.isfinite(states)):
        return float("inf")
    fine = pd_ilc.simulate_trial(
        robot,
        traj,
        t=pd_ilc.time_grid(duration, 2.5e-4),
        kp=gain,
        kd=gain,
        disturbance=dist,
        integrator=pd_ilc.Rodas3(rtol=1e-9, atol=1e-11, max_halvings=20),
    )
    ref = np.hstack([fine.q, fine.dq])
    stride = (ref.shape[0] - 1) // (states.shape[0] - 1)
    return float(np.abs(states - ref[::stride]).max())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=1.0, help="trial length [s]")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2, help="for the native batch")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results.json"))
    args = parser.parse_args(argv)
    d, reps, nb = args.duration, args.repeats, args.batch
    t = pd_ilc.time_grid(d, 1e-3)
    results: dict = {
        "duration_s": d,
        "repeats": reps,
        "batch": nb,
        "threads": args.threads,
        "robots": {},
    }
    header = (
        f"{'robot':8} {'nv':>3} {'native':>8} {'python':>8} {'long':>7} {'batch py':>8} "
        f"{'batch nat':>9} {'RK4 1ms':>8} {'MuJoCo':>7} {'err RK4':>8} {'err long':>8} "
        f"{'RK4/nat':>7} {'RK4/long':>8} {'py/b.py':>7} {'nat/b.nat':>9}"
    )
    native = pd_ilc.Rodas3(backend="auto")
    python = pd_ilc.Rodas3(backend="python")
    has_native = native.resolved_backend() == "native"
    long_steps = pd_ilc.Rodas3(rtol=1e-4, atol=1e-6, max_stride=32) if has_native else None
    results["single_backend"] = native.resolved_backend()
    print(f"time per {d:g} s trial at 1 kHz [ms], median of {reps}; batch of {nb}")
    print(
        f"native: one trial in C++ (pd_ilc.sim._kernel; here {native.resolved_backend()}), "
        "python: the NumPy single trial, long: native with long steps at rtol 1e-4; "
        f"batch py: per trial in the NumPy batch, batch nat: per trial, native members on "
        f"{args.threads} threads; err: max state error vs RODAS3 at rtol 1e-9"
    )
    print(header)
    for name in ROBOTS:
        robot, traj, gain, dist = _case(name)

        def single(settings, robot=robot, traj=traj, gain=gain, dist=dist):
            return pd_ilc.simulate_trial(
                robot, traj, t=t, kp=gain, kd=gain, disturbance=dist, integrator=settings
            )

        single_nat = median_time(lambda: single(native), reps)
        single_py = median_time(lambda: single(python), reps)
        specs = [
            TrialSpec(kp=gain * (1 + 0.01 * i), kd=gain, settings=TrialSettings(disturbance=dist))
            for i in range(nb)
        ]

        def batch(settings, threads, robot=robot, traj=traj, specs=specs):
            return simulate_batch(
                robot, traj, specs, t=t, integrator=settings, num_threads=threads
            )

        batched_py = median_time(lambda: batch(python, 1), reps) / nb
        batched_nat = median_time(lambda: batch(native, args.threads), reps) / nb
        rk4 = median_time(lambda: rk4_trial(robot, traj, gain, 1e-3, d, dist), reps)
        with np.errstate(over="ignore", invalid="ignore"):
            rk4_err = _reference_error(
                robot, traj, gain, dist, d, rk4_trial(robot, traj, gain, 1e-3, d, dist)
            )
        if long_steps is not None:
            long_s = median_time(lambda: single(long_steps), reps)
            res = single(long_steps)
            long_err = _reference_error(robot, traj, gain, dist, d, np.hstack([res.q, res.dq]))
        else:
            long_s = long_err = float("nan")
        mj, mj_note = _mujoco_rollout(name, d, nb, reps)
        row = {
            "nv": robot.nv,
            "single_s": single_nat,
            "single_python_s": single_py,
            "single_long_steps_s": long_s,
            "batched_python_per_trial_s": batched_py,
            "batched_native_per_trial_s": batched_nat,
            "batched_native_threads": args.threads,
            "rk4_1ms_s": rk4,
            "rk4_1ms_error": rk4_err,
            "long_steps_error": long_err,
            "mujoco_per_trial_s": mj,
            "mujoco_note": mj_note,
            "rk4_over_single": rk4 / single_nat,
            "rk4_over_long_steps": rk4 / long_s,
            "rk4_over_single_python": rk4 / single_py,
            "single_python_over_batched_python": single_py / batched_py,
            "single_over_batched_native": single_nat / batched_nat,
        }
        results["robots"][name] = row
        mjs = "-" if mj is None else f"{1e3 * mj:7.1f}"
        print(
            f"{name:8} {robot.nv:3d} {1e3 * single_nat:8.1f} {1e3 * single_py:8.1f} "
            f"{1e3 * long_s:7.1f} {1e3 * batched_py:8.1f} {1e3 * batched_nat:9.1f} "
            f"{1e3 * rk4:8.1f} {mjs:>7} {rk4_err:8.1e} {long_err:8.1e} "
            f"{rk4 / single_nat:7.2f} {rk4 / long_s:8.2f} {single_py / batched_py:7.2f} "
            f"{single_nat / batched_nat:9.2f}"
        )
        if mj is None:
            print(f"         MuJoCo: {mj_note}")

    # Equal accuracy and stability: the paper arm at gains 210 and 2100.
    print("\npaper arm, equal stability: max state error vs a converged reference, time [ms]")
    robot, traj, _, dist = _case("paper")
    acc = {}
    for g in (210.0, 2100.0):
        res = pd_ilc.simulate_trial(robot, traj, t=t, kp=g, kd=g, disturbance=dist)
        ours = median_time(
            lambda g=g: pd_ilc.simulate_trial(robot, traj, t=t, kp=g, kd=g, disturbance=dist), reps
        )
        ours_err = _reference_error(robot, traj, g, dist, d, np.hstack([res.q, res.dq]))
        dt_rk4 = 1e-3 if g < 1260 else 2e-4
        with np.errstate(over="ignore", invalid="ignore"):
            out = rk4_trial(robot, traj, np.full(2, g), dt_rk4, d, dist)
        stride = round(1e-3 / dt_rk4)
        rk4_err = _reference_error(robot, traj, g, dist, d, out[::stride])
        rk4_t = median_time(
            lambda g=g, s=dt_rk4: rk4_trial(robot, traj, np.full(2, g), s, d, dist), reps
        )
        with np.errstate(over="ignore", invalid="ignore"):
            blow = rk4_trial(robot, traj, np.full(2, g), 1e-3, d, dist)
        stable_1ms = bool(np.all(np.isfinite(blow)) and np.abs(blow).max() < 1e3)
        long_t = long_err = float("nan")
        if has_native:
            fine_long = pd_ilc.Rodas3(rtol=1e-6, atol=1e-8, max_stride=32)
            lr = pd_ilc.simulate_trial(
                robot, traj, t=t, kp=g, kd=g, disturbance=dist, integrator=fine_long
            )
            long_err = _reference_error(robot, traj, g, dist, d, np.hstack([lr.q, lr.dq]))
            long_t = median_time(
                lambda g=g: pd_ilc.simulate_trial(
                    robot, traj, t=t, kp=g, kd=g, disturbance=dist, integrator=fine_long
                ),
                reps,
            )
        acc[str(g)] = {
            "long_steps_rtol_1e-6_s": long_t,
            "long_steps_rtol_1e-6_error": long_err,
            "rodas3_s": ours,
            "rodas3_error": ours_err,
            "rodas3_steps": res.n_steps_taken,
            "rk4_dt": dt_rk4,
            "rk4_s": rk4_t,
            "rk4_error": rk4_err,
            "rk4_1ms_stable": stable_1ms,
            "rk4_over_rodas3": rk4_t / ours,
        }
        print(
            f"  gain {g:6.0f}: RODAS3 ({native.resolved_backend()}) 1 ms grid "
            f"{1e3 * ours:7.1f} ms (err {ours_err:.1e}); "
            f"RK4 dt {dt_rk4:g} {1e3 * rk4_t:7.1f} ms (err {rk4_err:.1e}); "
            f"RK4 at 1 ms stable: {stable_1ms}; ratio {rk4_t / ours:.2f}"
        )
        print(
            f"               long steps at rtol 1e-6 {1e3 * long_t:7.1f} ms (err {long_err:.1e}); "
            f"ratio {rk4_t / long_t:.2f}"
        )
    results["equal_accuracy_paper"] = acc

    # Growth with batch size, trial length and joints.
    print("\ngrowth (paper arm unless noted), time per trial [ms]")
    robot, traj, gain, dist = _case("paper")
    grow: dict = {"batch": {}, "duration": {}, "joints": {}}
    for b in (1, 4, 16, nb):
        specs = [TrialSpec(kp=gain, kd=gain, settings=TrialSettings(disturbance=dist))] * b
        tb = (
            median_time(
                lambda s=specs: simulate_batch(robot, traj, s, t=t, integrator=python), reps
            )
            / b
        )
        grow["batch"][b] = tb
    print("  batch size  " + "  ".join(f"{b}: {1e3 * v:.1f}" for b, v in grow["batch"].items()))
    for dur in (0.25 * d, 0.5 * d, d):
        tt = pd_ilc.time_grid(dur, 1e-3)
        grow["duration"][dur] = median_time(
            lambda tt=tt: pd_ilc.simulate_trial(
                robot, traj, t=tt, kp=gain, kd=gain, disturbance=dist
            ),
            reps,
        )
    print(
        "  duration [s] " + "  ".join(f"{k:g}: {1e3 * v:.1f}" for k, v in grow["duration"].items())
    )
    for n in (2, 6, 12, 30):
        r = robot_named(f"chain{n}")
        tr, g = smooth_trajectory(r), gains_for(r)
        grow["joints"][n] = median_time(
            lambda r=r, tr=tr, g=g: pd_ilc.simulate_trial(r, tr, t=t, kp=g, kd=g), reps
        )
    print(
        "  joints (chain) " + "  ".join(f"{k}: {1e3 * v:.1f}" for k, v in grow["joints"].items())
    )
    results["growth"] = {k: {str(a): b for a, b in v.items()} for k, v in grow.items()}
    write_report(args.out, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
