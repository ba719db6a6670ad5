"""Model-based learning (issue 13): trials to 1e-5 rad, and the cost of an update.

Run:  python benchmarks/bench_model_based.py [--duration 5] [--trials 8] [--repeats 3]
      [--out FILE.json]

1. Trials to reach max |e| <= 1e-5 rad, on the paper's case (gain 210, its disturbance)
   and the UR5 example (examples/ur5.toml: default gains, URDF torque limit): norm-optimal
   ILC along the trial's motion (one update, and two: ``model_iterations=2``) and along
   qd, gradient ILC (exact line search) and the
   paper's switched law and fixed PD-ILC; the max |e| of every trial.
2. On the UR5's trial: the cost of one norm-optimal update (lifted model + Riccati, as
   the law runs it: the Riccati recursion behind the lift's ``LIFT_THREADS`` threads; and
   one after the other on one thread) and of the certificate of one trial pair
   (20 Lanczos steps), next to the cost of simulating the trial (C++ kernel), medians
   over ``--repeats``.
3. Growth of the update's cost with the horizon (1, 2, 5, 10 s on the UR5) and with the
   joints (paper 2, UR5 6, Panda 7, a 30-link chain; 1 s).

Prints the tables; ``--out`` writes them as JSON.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import gains_for, median_time, robot_named, smooth_trajectory, write_report

import pd_ilc
from pd_ilc._validation import as_gain_matrix
from pd_ilc.analysis._learning import learning_operator
from pd_ilc.analysis.map_norm import map_norm_and_radius
from pd_ilc.config.experiment import load_experiment
from pd_ilc.ilc import learn, lifted, make_law
from pd_ilc.ilc.laws.model_based import stacked_error
from pd_ilc.ilc.laws.norm_optimal import norm_optimal_step, norm_optimal_update
from pd_ilc.ilc.lifted import lift_desired, lift_trial
from pd_ilc.ilc.loop import LearningRun

ROOT = Path(__file__).parents[1]
TARGET = 1e-5
LAWS = (
    ("norm-optimal (trial)", "norm-optimal", {"linearize": "trial"}),
    ("norm-optimal (trial, 2)", "norm-optimal", {"linearize": "trial", "model_iterations": 2}),
    ("norm-optimal (qd)", "norm-optimal", {"linearize": "desired"}),
    ("gradient", "gradient", {"linearize": "trial"}),
    ("switched", "switched", {}),
    ("fixed", "fixed", {}),
)


def _cases(duration: float) -> dict[str, dict]:
    robot = pd_ilc.load_robot("paper")
    ur5 = load_experiment(ROOT / "examples" / "ur5.toml")
    base = ur5.base_law()
    return {
        "paper": dict(
            robot=robot,
            trajectory=pd_ilc.paper_trajectory(),
            kp0=210.0,
            kd0=210.0,
            disturbance=pd_ilc.PaperDisturbance(),
            torque_limit=None,
            duration=duration,
        ),
        "ur5": dict(
            robot=ur5.robot,
            trajectory=ur5.trajectory,
            kp0=base.kp0,
            kd0=base.kd0,
            disturbance=None,
            torque_limit=ur5.settings.torque_limit,
            duration=duration,
        ),
    }


def trials_to_target(case: dict, n_trials: int) -> dict[str, dict]:
    """max |e| per trial and the first trial at or below TARGET, per law."""
    runs = []
    for label, kind, options in LAWS:
        opts = dict(options)
        model: dict = {}
        if kind in ("norm-optimal", "gradient"):
            if case["torque_limit"] is not None:
                opts["torque_limit"] = case["torque_limit"]
            model = {"robot": case["robot"], "trajectory": case["trajectory"], "options": opts}
        law = make_law(kind, kp0=case["kp0"], kd0=case["kd0"], name=label, **model)
        runs.append(LearningRun(law=law, name=label))
    outcomes = learn(
        case["robot"],
        case["trajectory"],
        runs,
        n_trials=n_trials,
        duration=case["duration"],
        dt=1e-3,
        disturbance=case["disturbance"],
        torque_limit=case["torque_limit"],
    )
    out = {}
    for (label, _, _), outcome in zip(LAWS, outcomes, strict=True):
        errors = [float(np.abs(r.result.e).max()) for r in outcome.history.trials]
        reached = next((j for j, e in enumerate(errors) if e <= TARGET), None)
        out[label] = {"max_abs_error": errors, "first_trial_at_target": reached}
    return out


def update_costs(robot, trajectory, kp, kd, duration: float, repeats: int) -> dict[str, float]:
    """Seconds: one simulated trial, one norm-optimal update, one certificate pair."""
    t = np.linspace(0.0, duration, round(duration / 1e-3) + 1)
    result = pd_ilc.simulate_trial(robot, trajectory, t=t, kp=kp, kd=kd)
    nv = robot.nv
    q = np.concatenate([np.ones(nv), np.full(nv, 1e-2)])
    r = np.full(nv, 1e-12)

    def update() -> None:  # as NormOptimalLaw(linearize="trial") does it
        norm_optimal_update(robot, result, stacked_error(result), q, r, kp=kp, kd=kd)

    def sequential() -> None:  # the lift, then the Riccati recursion
        model = lift_trial(robot, result, kp=kp, kd=kd)
        norm_optimal_step(model, stacked_error(result), q, r)

    law = make_law("fixed", kp0=kp, kd0=kd)

    def certificate() -> None:
        model = lift_desired(robot, trajectory, t, kp=kp, kd=kd)
        map_norm_and_radius(model, learning_operator(law, 0, model, nv))

    sim = median_time(lambda: pd_ilc.simulate_trial(robot, trajectory, t=t, kp=kp, kd=kd), repeats)
    threads = lifted.LIFT_THREADS
    try:  # the update on one thread at a time (a trial is simulated on one)
        lifted.LIFT_THREADS = 1
        single = median_time(sequential, repeats)
    finally:
        lifted.LIFT_THREADS = threads
    return {
        "simulate_s": sim,
        "lift_threads": threads,
        "norm_optimal_update_s": median_time(update, repeats),
        "norm_optimal_update_1_thread_s": single,
        "certificate_pair_s": median_time(certificate, repeats),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="trial length [s]")
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--growth", type=float, nargs="*", default=[1.0, 2.0, 5.0, 10.0])
    parser.add_argument("--joints", nargs="*", default=["paper", "ur5", "panda", "chain30"])
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    report: dict = {"target_rad": TARGET, "trials": {}}
    cases = _cases(args.duration)
    for name, case in cases.items():
        rows = trials_to_target(case, args.trials)
        report["trials"][name] = rows
        print(f"{name}: trials to max |e| <= {TARGET:g} rad ({args.duration:g} s)")
        for label, row in rows.items():
            errs = " ".join(f"{e:.1e}" for e in row["max_abs_error"])
            print(f"  {label:<22} first j = {row['first_trial_at_target']!s:>4}   {errs}")
    ur5 = cases["ur5"]
    kp = as_gain_matrix(ur5["kp0"], 6, "kp0")
    kd = as_gain_matrix(ur5["kd0"], 6, "kd0")
    costs = update_costs(ur5["robot"], ur5["trajectory"], kp, kd, args.duration, args.repeats)
    report["ur5_costs"] = costs
    print(
        f"ur5 {args.duration:g} s: simulate {costs['simulate_s']:.3f} s, norm-optimal update "
        f"{costs['norm_optimal_update_s']:.3f} s "
        f"({costs['norm_optimal_update_s'] / costs['simulate_s']:.2f} trials; on one thread "
        f"{costs['norm_optimal_update_1_thread_s'] / costs['simulate_s']:.2f}), certificate "
        f"pair {costs['certificate_pair_s']:.3f} s "
        f"({costs['certificate_pair_s'] / costs['simulate_s']:.2f} trials)"
    )
    growth: dict = {"duration": {}, "joints": {}}
    for duration in args.growth:
        c = update_costs(ur5["robot"], ur5["trajectory"], kp, kd, duration, 1)
        growth["duration"][f"{duration:g}"] = c
        print(f"  N = {round(duration / 1e-3)}: update {c['norm_optimal_update_s']:.3f} s")
    for name in args.joints:
        robot = robot_named(name)
        traj = smooth_trajectory(robot)
        gain = np.diag(gains_for(robot))
        c = update_costs(robot, traj, gain, gain, min(1.0, args.duration), 1)
        growth["joints"][name] = {"nv": robot.nv, **c}
        print(
            f"  {name} (nv = {robot.nv}): update {c['norm_optimal_update_s']:.3f} s, "
            f"simulate {c['simulate_s']:.3f} s"
        )
    report["growth"] = growth
    write_report(args.out, report)


if __name__ == "__main__":
    main()
