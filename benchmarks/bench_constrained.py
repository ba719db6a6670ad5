"""Constrained norm-optimal ILC: one update within the limits against one simulated trial.

Run:  python benchmarks/bench_constrained.py [--durations 1 2 5] [--out FILE.json]

The UR5 example (``examples/ur5.toml``'s motion and default gains, 1 kHz) with
shoulder_pan's torque limit 10 % below the peak the motion needs (a dynamic
peak: shoulder_lift's gravity torque below its need over seconds makes the arm sag until
the PD feedback alone passes twice the limit, and no command is feasible) and a rate bound on every
joint: trial 0 is simulated (no feedforward), then trial 1's command is computed by
``NormOptimalLaw(constraints="hard")`` from it (the lift, the unconstrained Riccati update,
its check, the sparse QP and its polish), cold (no previous active set), and the same
update again warm (the previous active set given). Reported per horizon: the update's
wall time, the simulated trial's, their ratio (target <= 10), the QP's size, iterations
and active constraints; then, at 2 s, how the time grows with the active constraints (the
rate bound from loose to tight); and the three sparse solvers on the same QP at N = 200.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import median_time, write_report

import pd_ilc
from pd_ilc.config.experiment import load_experiment
from pd_ilc.ilc.constrained import Limits, build_problem
from pd_ilc.ilc.gains import default_gains
from pd_ilc.ilc.laws.model_based import stacked_error
from pd_ilc.ilc.laws.norm_optimal import NormOptimalLaw
from pd_ilc.model.trajectory import sample

ROOT = Path(__file__).parents[1]
RATE = 1000.0  # [N m/s]


def _case(duration: float):
    exp = load_experiment(ROOT / "examples" / "ur5.toml")
    robot, traj = exp.robot, exp.trajectory
    gains = default_gains(robot, traj, duration)
    t = pd_ilc.time_grid(duration, 1e-3)
    ref = sample(traj, t, nv=robot.nv)
    need = robot.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq)
    limit = np.array(robot.effort_limit, dtype=float)
    limit[0] = 0.9 * np.abs(need[:, 0]).max()
    return robot, traj, gains, t, limit


def _trial(robot, traj, gains, t, limit, u=None):
    return pd_ilc.simulate_trial(
        robot, traj, t=t, kp=gains.kp0, kd=gains.kd0, feedforward=u, torque_limit=limit
    )


def _update(duration: float, rate: float, repeats: int) -> dict[str, object]:
    robot, traj, gains, t, limit = _case(duration)
    trial_s = median_time(lambda: _trial(robot, traj, gains, t, limit), repeats)
    first = _trial(robot, traj, gains, t, limit)

    def law() -> NormOptimalLaw:
        return NormOptimalLaw(
            robot, traj, gains.kp0, gains.kd0, r=1e-8, torque_limit=limit, max_torque_rate=rate
        )

    free = NormOptimalLaw(robot, traj, gains.kp0, gains.kd0, r=1e-8)
    riccati_s = median_time(lambda: free.feedforward(1, first, t.size, robot.nv), repeats)
    start = time.perf_counter()
    cold = law()
    try:
        u1 = cold.feedforward(1, first, t.size, robot.nv)
    except pd_ilc.ConfigError as exc:  # the limits leave no feasible update
        print(f"{duration:4.1f} s, rate {rate:7.0f}: {exc}")
        return {"duration_s": duration, "rate_bound": rate, "infeasible": str(exc)}
    cold_s = time.perf_counter() - start
    status = cold.update_status(1)
    # warm: the same update again with the first one's active set
    start = time.perf_counter()
    cold.feedforward(1, first, t.size, robot.nv)
    warm_s = time.perf_counter() - start
    warm = cold.update_status(1)
    second = _trial(robot, traj, gains, t, limit, u1)
    q = cold.q_diag(robot.nv)
    rows = {
        "duration_s": duration,
        "n_steps": int(t.size),
        "rate_bound": rate,
        "trial_seconds": trial_s,
        "riccati_update_seconds": riccati_s,
        "constrained_update_seconds": cold_s,
        "update_over_trial": cold_s / trial_s,
        "warm_update_seconds": warm_s,
        "warm_solver": warm.solver if warm else None,
        "status": status.describe() if status else None,
        "error_q_trial0": float(np.sqrt(np.sum(q * stacked_error(first) ** 2))),
        "error_q_trial1": float(np.sqrt(np.sum(q * stacked_error(second) ** 2))),
    }
    print(
        f"{duration:4.1f} s, rate {rate:7.0f}: update {cold_s:7.2f} s (warm {warm_s:6.2f} s), "
        f"trial {trial_s:6.3f} s, ratio {cold_s / trial_s:7.1f}, "
        f"active {status.active if status else None}"
    )
    return rows


def _solvers() -> dict[str, object]:
    """Clarabel, ProxQP (sparse) and OSQP on the QP of the first update at N = 200."""
    import clarabel
    import osqp
    import proxsuite
    import scipy.sparse as sp

    robot, traj, gains, t, limit = _case(0.2)
    first = _trial(robot, traj, gains, t, limit)
    law = NormOptimalLaw(robot, traj, gains.kp0, gains.kd0, r=1e-8, torque_limit=limit)
    law.feedforward(1, first, t.size, robot.nv)
    model = law._state["model"]
    from pd_ilc.ilc.laws.base import previous_feedforward

    u0 = previous_feedforward(first, law.gains(0, robot.nv), t.size, robot.nv)
    p = build_problem(
        model,
        stacked_error(first),
        law.q_diag(robot.nv),
        np.full(robot.nv, 1e-8),
        np.asarray(first.torque),
        u0,
        Limits(limit, np.full(robot.nv, RATE)),
    )
    out: dict[str, object] = {"variables": p.h.shape[0], "inequalities": p.c.shape[0]}
    a, c = sp.csc_matrix(p.a), sp.csc_matrix(p.c)
    start = time.perf_counter()
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(
        sp.triu(p.h, format="csc"),
        p.g,
        sp.vstack([a, c, -c], format="csc"),
        np.concatenate([p.b, p.upper, -p.lower]),
        [clarabel.ZeroConeT(a.shape[0]), clarabel.NonnegativeConeT(2 * c.shape[0])],
        settings,
    ).solve()
    out["clarabel"] = {
        "seconds": time.perf_counter() - start,
        "iterations": sol.iterations,
        "status": str(sol.status),
    }
    start = time.perf_counter()
    qp = proxsuite.proxqp.sparse.QP(p.h.shape[0], a.shape[0], c.shape[0])
    qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.max_iter = 1e-10, 0.0, 20000
    qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-12
    qp.init(sp.csc_matrix(p.h), p.g, a, p.b, c, p.lower, p.upper)
    qp.solve()
    out["proxqp_sparse"] = {
        "seconds": time.perf_counter() - start,
        "iterations": qp.results.info.iter,
        "status": str(qp.results.info.status),
    }
    start = time.perf_counter()
    m = osqp.OSQP()
    m.setup(
        sp.triu(p.h, format="csc"),
        p.g,
        sp.vstack([a, c], format="csc"),
        np.concatenate([p.b, p.lower]),
        np.concatenate([p.b, p.upper]),
        verbose=False,
        eps_abs=1e-9,
        eps_rel=1e-9,
        max_iter=50000,
        polishing=True,
    )
    res = m.solve()
    out["osqp"] = {
        "seconds": time.perf_counter() - start,
        "iterations": res.info.iter,
        "status": str(res.info.status),
    }
    print("solvers at N = 200:", out)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the update and trial times; ``--out`` writes them as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[1.0, 2.0, 5.0])
    parser.add_argument("--rates", type=float, nargs="+", default=[30000.0, 3000.0, 300.0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--solvers", action="store_true", help="also time Clarabel, ProxQP and OSQP at N = 200"
    )
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    horizons = [_update(d, RATE, args.repeats) for d in args.durations]
    rates = [_update(2.0, r, args.repeats) for r in args.rates]
    report: dict[str, object] = {
        "rate_bound": RATE,
        "horizons": horizons,
        "rates_at_2s": rates,
    }
    if args.solvers:
        report["solvers_n200"] = _solvers()
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
