"""Chains of N joints: pd-ilc's default trial vs a plain Python RK4 loop at equal accuracy.

Run:  python benchmarks/bench_chains.py [--repeats 3] [--duration 1] [--joints 2 6 12 30]
                                        [--out FILE.json]

Every chain is built by the same generator, ``_common._chain(n)`` (revolute links of
0.2 m and 1 kg, axes alternating y/z; ``robot_named("chain30")`` is this chain, while
``robot_named("chain6")`` is Pinocchio's sample manipulator and is not used here), with the
benchmarks' inertia-scaled gains (``gains_for``, Kp = Kd) and smooth motion
(``smooth_trajectory``), on the 1 ms grid, all in this process. Per chain:

- a reference, RODAS3 at rtol 1e-9 on the grid, checked against rtol 1e-10 (the difference
  is printed: it bounds the reference's own error);
- pd-ilc's default (``Rodas4P2()``: free steps, rtol 1e-6; median time, error, integrator
  steps against the grid's intervals) and the former default ``Rodas3()`` on the grid
  (its steps beyond the intervals are halved sub-steps and rejected attempts);
- ``Rodas3(rtol, atol=rtol/100, max_stride=32)`` at rtol 1e-4, 1e-5, 1e-6;
- the plain RK4 loop (``_common.rk4_trial``) at dt = 1e-3, 5e-4, 2.5e-4, 1e-4, ... (each run
  once: time, error, or "blows up") down to the first dt at which it is as accurate as the
  default, which is then timed as a median of ``--repeats`` (of 1 if one run takes more
  than 10 s); the ratio default / RK4 at equal accuracy;
- why: the largest |eigenvalue| of the closed loop's Jacobian at the start (the stiffness:
  RK4 is stable for dt <= 2.785 / |lambda| on a real negative eigenvalue), and the cost of
  one ``pin.computeABADerivatives`` and one ``pin.aba`` call (timed from Python) against the
  kernel's time per step;
- whether the loop tracks: the default trial's max |qd - q| [rad] and the largest real part
  of the closed loop's eigenvalues at 11 of its states (> 0: unstable there);
- the same chain under pd-ilc's own default gains (``pd_ilc.ilc.default_gains``: from the
  largest inertia along the motion, Kp = 5 Kd), which a user gets when giving none: its
  stiffness, real parts, tracking, and the default's time, steps and error against its own
  RODAS3 reference (no RK4: it would need dt below 2.8 / |lambda|max), and the same for an
  ILC trial after the first (trial 0's torque replayed as the feedforward);
- SciPy's variable-order BDF (``solve_ivp(method="BDF")``, the exact Jacobian from
  ``pin.computeABADerivatives``, pure Python) on both gain rules at rtol 1e-6 and 1e-8
  (atol rtol / 100): steps, Jacobians, time, error on the grid from its dense output; a
  multistep method, against which the one-step default's growth in steps is measured;
  and pd-ilc's own ``Bdf`` (the same method in the C++ kernel) at the same tolerances.

The error is max |q - q_ref| over the grid and joints [rad] ("as accurate": RK4's is at
most the default's); the state error (q and q') is reported beside it.
"""

# The timed lambdas run inside their loop iteration (median_time calls them at once).
# ruff: noqa: B023

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from _common import _chain, gains_for, median_time, rk4_trial, smooth_trajectory, write_report

import pd_ilc

RK4_DTS = (1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5, 2.5e-5, 1e-5, 5e-6, 2.5e-6, 1e-6, 5e-7)
LONG_RTOLS = (1e-4, 1e-5, 1e-6)
BDF_RTOLS = (1e-6, 1e-8)
RK4_STABILITY = 2.785  # RK4's stability interval on the negative real axis
DEFAULT = pd_ilc.sim.integrators.default_integrator()
#: ABA calls per step of the default besides its one ABA-derivatives call (Rodas4P2: the
#: stages 2-6; RODAS3, without the kernel: 2).
ABAS_PER_STEP = 5 if DEFAULT.name == "rodas4p2" else 2


def chain(n: int) -> pd_ilc.RobotModel:
    return pd_ilc.RobotModel(model=_chain(n), name=f"chain{n}", source=f"chain of {n} links")


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _per_call(fn, calls: int = 2000) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def closed_loop_jacobian(model, data, q, v, tau, kp, kd) -> np.ndarray:
    """d(q', q'')/d(q, q') of the PD loop at the state (q, v) under torque tau, (2 nv, 2 nv)
    [1/s, 1/s^2] (kp, kd: (nv,) diagonal gains), from Pinocchio's ABA derivatives."""
    pin.computeABADerivatives(model, data, q, v, tau)
    minv = np.asarray(data.Minv)
    minv = np.triu(minv) + np.triu(minv, 1).T
    n = model.nv
    jac = np.zeros((2 * n, 2 * n))
    jac[:n, n:] = np.eye(n)
    jac[n:, :n] = data.ddq_dq - minv * kp
    jac[n:, n:] = data.ddq_dv - minv * kd
    return jac


def eigenvalues(robot, q, v, tau, kp, kd) -> np.ndarray:
    """Eigenvalues of the closed loop's Jacobian at the state (q, v) under torque tau [1/s]."""
    model = robot.model
    return np.linalg.eigvals(closed_loop_jacobian(model, model.createData(), q, v, tau, kp, kd))


def stiffness(robot, trajectory, kp, kd) -> float:
    """Largest |eigenvalue| of the closed loop's Jacobian at t = 0 [1/s] (on the reference,
    where the PD torque is zero)."""
    q, v, _ = (x[0] for x in trajectory.evaluate(np.zeros(1)))
    return float(np.abs(eigenvalues(robot, q, v, np.zeros(robot.nv), kp, kd)).max())


def largest_real_part(robot, result, kp, kd, samples: int = 11) -> float:
    """The largest real part of the closed loop's eigenvalues at ``samples`` of the trial's
    grid states, under the torque applied there [1/s]; > 0: the loop is unstable there."""
    picks = np.linspace(0, result.t.size - 1, samples).round().astype(int)
    return max(
        float(eigenvalues(robot, result.q[k], result.dq[k], result.torque[k], kp, kd).real.max())
        for k in picks
    )


def scipy_bdf(robot, traj, kp, kd, t, rtol: float, reference: np.ndarray) -> dict:
    """SciPy's BDF on the same trial (exact c(t) = Kp qd + Kd qd', the exact Jacobian)."""
    from scipy.integrate import solve_ivp

    model, data, n = robot.model, robot.model.createData(), robot.nv

    def torque(time, y):
        qd, dqd, _ = (x[0] for x in traj.evaluate(np.array([time])))
        return kp * (qd - y[:n]) + kd * (dqd - y[n:])

    def f(time, y):
        return np.concatenate([y[n:], pin.aba(model, data, y[:n], y[n:], torque(time, y))])

    def jac(time, y):
        return closed_loop_jacobian(model, data, y[:n], y[n:], torque(time, y), kp, kd)

    q0, v0, _ = (x[0] for x in traj.evaluate(t[:1]))
    y0 = np.concatenate([q0, v0])
    span = (float(t[0]), float(t[-1]))
    kw = {"method": "BDF", "jac": jac, "rtol": rtol, "atol": rtol / 100, "dense_output": True}
    sol, seconds = _timed(lambda: solve_ivp(f, span, y0, **kw))
    diff = np.abs(sol.sol(t).T - reference)
    return {
        "rtol": rtol,
        "seconds": seconds,
        "n_steps_taken": int(sol.t.size - 1),
        "jacobians": int(sol.njev),
        "rhs_calls": int(sol.nfev),
        "q_error": float(diff[:, :n].max()),
        "state_error": float(diff.max()),
    }


def kernel_bdf(trial, reps, reference: np.ndarray, nv: int) -> list[dict]:
    """pd-ilc's own ``Bdf`` (in the C++ kernel) at BDF_RTOLS: median time, steps, error."""
    rows = []
    for rtol in BDF_RTOLS:
        settings = pd_ilc.Bdf(rtol=rtol, atol=rtol / 100)
        seconds = median_time(lambda: trial(settings), reps)
        res = trial(settings)
        diff = np.abs(np.hstack([res.q, res.dq]) - reference)
        rows.append(
            {
                "rtol": rtol,
                "seconds": seconds,
                "n_steps_taken": res.n_steps_taken,
                "q_error": float(diff[:, :nv].max()),
                "state_error": float(diff.max()),
            }
        )
    return rows


def _print_bdf(rows: list[dict], who: str = "SciPy BDF") -> None:
    for b in rows:
        calls = f" ({b['jacobians']} Jacobians, {b['rhs_calls']} f)" if "jacobians" in b else ""
        print(
            f"    {who} rtol {b['rtol']:g}: {1e3 * b['seconds']:.1f} ms, "
            f"{b['n_steps_taken']} steps{calls}, "
            f"err {b['q_error']:.1e} (state {b['state_error']:.1e})"
        )


def under_default_gains(robot, traj, t, reps) -> dict:
    """The chain under pd-ilc's default gains: spectrum, tracking, the default's cost."""
    base = pd_ilc.ilc.default_gains(robot, traj, float(t[-1] - t[0]))
    kp, kd = np.diag(base.kp0), np.diag(base.kd0)

    def trial(settings, feedforward=None):
        return pd_ilc.simulate_trial(
            robot, traj, t=t, kp=kp, kd=kd, feedforward=feedforward, integrator=settings
        )

    tight = pd_ilc.Rodas3(rtol=1e-9, atol=1e-11, max_halvings=22)
    ref, ref_s = _timed(lambda: trial(tight))
    seconds = median_time(lambda: trial(DEFAULT), reps)
    res = trial(DEFAULT)
    diff = np.abs(np.hstack([res.q - ref.q, res.dq - ref.dq]))
    reference = np.hstack([ref.q, ref.dq])
    # An ILC trial after the first: trial 0's torque replayed (the PD-type laws' trial 1 at
    # equal learning and feedback gains), linear between its samples, so with a kink at
    # every grid point.
    feedforward = np.asarray(ref.torque)
    ref1 = trial(tight, feedforward)
    reference1 = np.hstack([ref1.q, ref1.dq])

    def learned(settings):
        return trial(settings, feedforward)

    seconds1 = median_time(lambda: learned(DEFAULT), reps)
    res1 = learned(DEFAULT)
    diff1 = np.abs(np.hstack([res1.q, res1.dq]) - reference1)
    return {
        "scipy_bdf": [scipy_bdf(robot, traj, kp, kd, t, r, reference) for r in BDF_RTOLS],
        "kernel_bdf": kernel_bdf(trial, reps, reference, robot.nv),
        "learned_feedforward": {
            "what": "trial 0's torque replayed as the feedforward (linear between samples)",
            "reference_steps": ref1.n_steps_taken,
            "seconds": seconds1,
            "n_steps_taken": res1.n_steps_taken,
            "q_error": float(diff1[:, : robot.nv].max()),
            "state_error": float(diff1.max()),
            "kernel_bdf": kernel_bdf(learned, reps, reference1, robot.nv),
        },
        "how": base.how,
        "kd_min": float(kd.min()),
        "kd_max": float(kd.max()),
        "stiffness_per_s": stiffness(robot, traj, kp, kd),
        "max_real_eigenvalue_per_s": largest_real_part(robot, res, kp, kd),
        "tracking_error_rad": float(np.abs(res.e).max()),
        "reference_seconds": ref_s,
        "reference_steps": ref.n_steps_taken,
        "seconds": seconds,
        "n_steps_taken": res.n_steps_taken,
        "q_error": float(diff[:, : robot.nv].max()),
        "state_error": float(diff.max()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=1.0, help="trial length [s]")
    parser.add_argument("--joints", type=int, nargs="+", default=[2, 6, 12, 30])
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    d, reps = args.duration, args.repeats
    t = pd_ilc.time_grid(d, 1e-3)
    native = pd_ilc.sim.native_available()
    report: dict = {
        "duration_s": d,
        "repeats": reps,
        "generator": "benchmarks/_common.py _chain(n)",
        "default": DEFAULT.describe(),
        "chains": {},
    }
    print(f"{d:g} s trials at 1 kHz; times [ms]; err = max |q - q_ref| [rad]")
    for n in args.joints:
        robot = chain(n)
        traj, gain = smooth_trajectory(robot), gains_for(robot)

        def trial(settings, robot=robot, traj=traj, gain=gain):
            return pd_ilc.simulate_trial(robot, traj, t=t, kp=gain, kd=gain, integrator=settings)

        ref, ref_s = _timed(lambda: trial(pd_ilc.Rodas3(rtol=1e-9, atol=1e-11, max_halvings=22)))
        check = trial(pd_ilc.Rodas3(rtol=1e-10, atol=1e-12, max_halvings=24))
        ref_states = np.hstack([ref.q, ref.dq])

        def errors(states: np.ndarray, ref_states=ref_states, nv=robot.nv) -> tuple[float, float]:
            if not np.all(np.isfinite(states)):
                return float("inf"), float("inf")
            diff = np.abs(states - ref_states)
            return float(diff[:, :nv].max()), float(diff.max())

        ref_change = errors(np.hstack([check.q, check.dq]))
        default_s = median_time(lambda: trial(DEFAULT), reps)
        res = trial(DEFAULT)
        default_err = errors(np.hstack([res.q, res.dq]))
        grid_s = median_time(lambda: trial(pd_ilc.Rodas3()), reps)
        grid = trial(pd_ilc.Rodas3())
        grid_err = errors(np.hstack([grid.q, grid.dq]))
        row: dict = {
            "nv": robot.nv,
            "max_gain": float(gain.max()),
            "min_gain": float(gain.min()),
            "stiffness_per_s": stiffness(robot, traj, gain, gain),
            "tracking_error_rad": float(np.abs(res.e).max()),
            "max_real_eigenvalue_per_s": largest_real_part(robot, res, gain, gain),
            "reference": {
                "settings": "Rodas3(rtol=1e-9, atol=1e-11), 1 ms grid",
                "seconds": ref_s,
                "n_steps_taken": ref.n_steps_taken,
                "q_change_at_rtol_1e-10": ref_change[0],
                "state_change_at_rtol_1e-10": ref_change[1],
            },
            "rodas3_grid": {
                "seconds": grid_s,
                "q_error": grid_err[0],
                "state_error": grid_err[1],
                "steps": grid.n_steps_taken,
            },
            "default": {
                "seconds": default_s,
                "q_error": default_err[0],
                "state_error": default_err[1],
                "n_steps_taken": res.n_steps_taken,
                "grid_intervals": len(t) - 1,
                "steps_per_interval": res.n_steps_taken / (len(t) - 1),
                "seconds_per_step": default_s / res.n_steps_taken,
            },
            "long_steps": [],
            "rk4": [],
        }
        row["rk4_stable_dt_estimate"] = RK4_STABILITY / row["stiffness_per_s"]
        print(
            f"\nchain{n} (nv {robot.nv}, gains {gain.min():.3g}..{gain.max():.4g}, "
            f"|lambda|max {row['stiffness_per_s']:.3g}/s, RK4 stable for dt <~ "
            f"{row['rk4_stable_dt_estimate']:.2g} s)"
        )
        print(
            f"  tracking: max |qd - q| {row['tracking_error_rad']:.3g} rad; largest real part "
            f"of the loop's eigenvalues along the trial {row['max_real_eigenvalue_per_s']:.3g}/s"
        )
        print(
            f"  reference rtol 1e-9: {1e3 * ref_s:.0f} ms, {ref.n_steps_taken} steps; "
            f"change at rtol 1e-10: q {ref_change[0]:.1e}, state {ref_change[1]:.1e}"
        )
        print(
            f"  Rodas3() on the grid (the former default): {1e3 * grid_s:.1f} ms, err "
            f"{grid_err[0]:.1e}, {grid.n_steps_taken} steps\n"
            f"  default {DEFAULT.name}: {1e3 * default_s:.1f} ms, err {default_err[0]:.1e} "
            f"(state {default_err[1]:.1e}), {res.n_steps_taken} steps for {len(t) - 1} "
            f"intervals ({row['default']['steps_per_interval']:.2f} per interval), "
            f"{1e6 * row['default']['seconds_per_step']:.1f} us per step"
        )
        if native:
            for rtol in LONG_RTOLS:
                settings = pd_ilc.Rodas3(rtol=rtol, atol=rtol / 100, max_stride=32)
                long_s = median_time(lambda: trial(settings), reps)
                lr = trial(settings)
                err = errors(np.hstack([lr.q, lr.dq]))
                row["long_steps"].append(
                    {
                        "rtol": rtol,
                        "seconds": long_s,
                        "q_error": err[0],
                        "state_error": err[1],
                        "n_steps_taken": lr.n_steps_taken,
                    }
                )
                print(
                    f"  Rodas3(rtol={rtol:g}, max_stride=32): {1e3 * long_s:.1f} ms, err "
                    f"{err[0]:.1e} (state {err[1]:.1e}), {lr.n_steps_taken} steps"
                )
        row["scipy_bdf"] = [
            scipy_bdf(robot, traj, gain, gain, t, r, ref_states) for r in BDF_RTOLS
        ]
        _print_bdf(row["scipy_bdf"])
        row["kernel_bdf"] = kernel_bdf(trial, reps, ref_states, robot.nv)
        _print_bdf(row["kernel_bdf"], "pd-ilc Bdf")
        match = None
        for dt in RK4_DTS:
            with np.errstate(over="ignore", invalid="ignore"):
                out, rk4_s = _timed(lambda: rk4_trial(robot, traj, gain, dt, d))
            states = out[:: round(1e-3 / dt)]
            blew = bool(not np.all(np.isfinite(out)) or np.abs(out).max() > 1e3)
            err = (float("inf"), float("inf")) if blew else errors(states)
            entry = {"dt": dt, "seconds_one_run": rk4_s, "blows_up": blew}
            entry.update(q_error=err[0], state_error=err[1])
            row["rk4"].append(entry)
            what = "blows up" if blew else f"err {err[0]:.1e} (state {err[1]:.1e})"
            print(f"  RK4 dt {dt:g}: {1e3 * rk4_s:.1f} ms (one run), {what}")
            if not blew and err[0] <= default_err[0]:
                match = entry
                break
        if match is not None:
            dt = match["dt"]
            n_rep = reps if match["seconds_one_run"] < 10 else 1
            rk4_s = median_time(lambda: rk4_trial(robot, traj, gain, dt, d), n_rep)
            row["rk4_equal_accuracy"] = {
                "dt": dt,
                "seconds": rk4_s,
                "repeats": n_rep,
                "q_error": match["q_error"],
                "default_over_rk4": default_s / rk4_s,
            }
            print(
                f"  RK4 as accurate as the default: dt {dt:g}, {1e3 * rk4_s:.1f} ms "
                f"(median of {n_rep}); default / RK4 = {default_s / rk4_s:.3f}"
            )
        else:
            row["rk4_equal_accuracy"] = None
            print(f"  RK4 not as accurate as the default down to dt {RK4_DTS[-1]:g}")
        # Cost per call, from Python (a call's overhead ~ 1 us included).
        model, data = robot.model, robot.model.createData()
        q, v, tau = np.full(n, 0.1), np.full(n, 0.1), np.ones(n)
        row["aba_derivatives_call_s"] = _per_call(
            lambda: pin.computeABADerivatives(model, data, q, v, tau)
        )
        row["aba_call_s"] = _per_call(lambda: pin.aba(model, data, q, v, tau))
        dyn = row["aba_derivatives_call_s"] + ABAS_PER_STEP * row["aba_call_s"]
        row["rest_per_step_s"] = row["default"]["seconds_per_step"] - dyn
        print(
            f"  per call: computeABADerivatives {1e6 * row['aba_derivatives_call_s']:.1f} us, "
            f"aba {1e6 * row['aba_call_s']:.1f} us; per kernel step (1 ABA derivatives + "
            f"{ABAS_PER_STEP} ABA) {1e6 * dyn:.1f} us of "
            f"{1e6 * row['default']['seconds_per_step']:.1f} us, "
            f"the rest (dense {n}x{n} LU, solves, products, sub-grid forcing) "
            f"{1e6 * row['rest_per_step_s']:.1f} us"
        )
        dg = row["under_default_gains"] = under_default_gains(robot, traj, t, reps)
        print(
            f"  under pd-ilc's default gains (Kd {dg['kd_min']:.3g}..{dg['kd_max']:.4g}): "
            f"|lambda|max {dg['stiffness_per_s']:.3g}/s, largest real part "
            f"{dg['max_real_eigenvalue_per_s']:.3g}/s, max |qd - q| "
            f"{dg['tracking_error_rad']:.3g} rad; default {1e3 * dg['seconds']:.1f} ms, "
            f"{dg['n_steps_taken']} steps, err {dg['q_error']:.1e} (state "
            f"{dg['state_error']:.1e}) against RODAS3 rtol 1e-9 ({dg['reference_steps']} steps)"
        )
        _print_bdf(dg["scipy_bdf"])
        _print_bdf(dg["kernel_bdf"], "pd-ilc Bdf")
        lf = dg["learned_feedforward"]
        print(
            f"  an ILC trial after the first ({lf['what']}): default "
            f"{1e3 * lf['seconds']:.1f} ms, {lf['n_steps_taken']} steps, err "
            f"{lf['q_error']:.1e} (state {lf['state_error']:.1e})"
        )
        _print_bdf(lf["kernel_bdf"], "pd-ilc Bdf")
        report["chains"][f"chain{n}"] = row
    print("\nscaling: joints, default [ms], RK4 at equal accuracy [ms], default / RK4")
    for row in report["chains"].values():
        eq = row["rk4_equal_accuracy"]
        rk4 = "-" if eq is None else f"{1e3 * eq['seconds']:.1f}"
        ratio = "-" if eq is None else f"{eq['default_over_rk4']:.3f}"
        print(f"  {row['nv']:3d} {1e3 * row['default']['seconds']:9.1f} {rk4:>9} {ratio:>7}")
    print(
        "under pd-ilc's default gains: joints, default [ms], steps, max |qd - q| [rad]; "
        "with a learned feedforward: [ms], steps"
    )
    for row in report["chains"].values():
        dg = row["under_default_gains"]
        lf = dg["learned_feedforward"]
        print(
            f"  {row['nv']:3d} {1e3 * dg['seconds']:9.1f} {dg['n_steps_taken']:6d} "
            f"{dg['tracking_error_rad']:9.3g} {1e3 * lf['seconds']:9.1f} {lf['n_steps_taken']:6d}"
        )
    for key, who in (("scipy_bdf", "SciPy BDF"), ("kernel_bdf", "pd-ilc Bdf")):
        print(f"{who} (gains_for | default gains): joints, rtol, [ms], steps, err")
        for row in report["chains"].values():
            pairs = zip(row[key], row["under_default_gains"][key], strict=True)
            for a, b in pairs:
                print(
                    f"  {row['nv']:3d} {a['rtol']:g} | {1e3 * a['seconds']:7.1f} "
                    f"{a['n_steps_taken']:5d} {a['q_error']:.1e} | {1e3 * b['seconds']:7.1f} "
                    f"{b['n_steps_taken']:5d} {b['q_error']:.1e}"
                )
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
