"""The robust certificate over a payload range, in simulated trials' worth.

Run:  python benchmarks/bench_robust.py [--duration 5] [--repeats 3] [--out FILE.json]

On the UR5 example (``examples/ur5.toml``: default gains, URDF torque limit, 6 trials),
``--duration`` s at 1 kHz:

1. The cost of one simulated trial of the example (the C++ kernel, no feedforward, the
   torque limit), median over ``--repeats``: the unit of the other rows.
2. A 1-D payload range, 0 .. 3 kg at ``tool0`` (the default grid of 5 and 2 refinement
   rounds), for the example's switched law (five trial pairs with distinct gains), the
   fixed law on the same base gains (one pair) and norm-optimal ILC along qd (one pair;
   its radius by ARPACK): seconds, points, sweeps, and that time in trials.
3. The bound between grid points (``curvature=True``, :mod:`pd_ilc.analysis.robust_bound`)
   for the fixed and norm-optimal laws on the same range: the grid's largest norm, the
   bound, the curvature along the payload, and what the bound costs on top.
4. Growth with the grid (the fixed law, no refinement: 3, 5, 9, 17 points) and with the
   number of parameters (grid 3: the payload, then a mass scale of ``wrist_3_link``, then
   one of ``forearm_link``: 3, 9, 27 points), and the same boxes searched along their
   axes (``search="axes"``: 2 n + 2 points, at most; a vertex already evaluated is not
   evaluated again).

Prints the tables; ``--out`` writes them as JSON.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from _common import median_time, write_report

import pd_ilc
from pd_ilc.analysis.robust import certify_robust
from pd_ilc.config.experiment import load_experiment
from pd_ilc.ilc import make_law
from pd_ilc.model.parameter_set import MassScaleRange, ParameterSet, PayloadRange

ROOT = Path(__file__).parents[1]
PAYLOAD = PayloadRange(frame="tool0", low=0.0, high=3.0)
EXTRA = (
    MassScaleRange(link="wrist_3_link", low=0.5, high=1.5),
    MassScaleRange(link="forearm_link", low=0.8, high=1.2),
)
TARGET_TRIALS = 30


def _laws(experiment):
    base = experiment.base_law()
    robot, trajectory = experiment.robot, experiment.trajectory
    return {
        "switched (the example's)": experiment.run_of(experiment.cases[0].name).law,
        "fixed": make_law("fixed", kp0=base.kp0, kd0=base.kd0),
        "norm-optimal (qd)": make_law(
            "norm-optimal", kp0=base.kp0, kd0=base.kd0, robot=robot, trajectory=trajectory,
            options={"linearize": "desired"},
        ),
    }  # fmt: skip


def _timed(experiment, law, box, duration, **options):
    """(seconds, certificate) of one robust certificate."""
    start = time.perf_counter()
    cert = certify_robust(
        experiment.robot, experiment.trajectory, law, box,
        n_trials=experiment.settings.n_trials, duration=duration, dt=experiment.settings.dt,
        **options,
    )  # fmt: skip
    return time.perf_counter() - start, cert


def _row(seconds, cert, trial_s):
    return {
        "seconds": seconds,
        "points": len(cert.points),
        "pairs": len(cert.pairs),
        "sweeps": sum(p.products for p in cert.points),
        "trials_worth": seconds / trial_s,
        "norm": cert.norm,
        "spectral_radius": cert.spectral_radius,
        "worst": list(cert.worst.values),
        "verdict": cert.verdict,
        "bound": cert.bound,
        "bound_norm": None if cert.between is None else cert.between.norm,
        "curvature": None if cert.between is None else list(cert.between.curvature),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--grids", type=int, nargs="+", default=[3, 5, 9, 17])
    parser.add_argument("--parameters", type=int, default=3, help="up to 3")
    parser.add_argument("--out", type=Path, default=None, help="also write JSON here")
    args = parser.parse_args(argv)
    experiment = load_experiment(ROOT / "examples" / "ur5.toml")
    robot, trajectory, settings = experiment.robot, experiment.trajectory, experiment.settings
    gains = experiment.run_of(experiment.cases[0].name).law.gains(0, robot.nv)
    grid = pd_ilc.time_grid(args.duration, settings.dt)

    def trial():
        return pd_ilc.simulate_trial(
            robot, trajectory, t=grid, kp=gains.kp, kd=gains.kd,
            torque_limit=settings.torque_limit,
        )  # fmt: skip

    trial()
    trial_s = median_time(trial, args.repeats)
    print(f"ur5 {args.duration:g} s: one simulated trial {trial_s * 1e3:.1f} ms")

    box = ParameterSet((PAYLOAD,))
    one_d = {}
    for name, law in _laws(experiment).items():
        seconds, cert = _timed(experiment, law, box, args.duration)
        one_d[name] = _row(seconds, cert, trial_s)
        r = one_d[name]
        print(
            f"payload 0-3 kg, {name}: {seconds:.2f} s = {r['trials_worth']:.0f} trials "
            f"({r['points']} points x {r['pairs']} pairs), norm {cert.norm:.4f} at "
            f"{cert.worst.values[0]:g} kg, radius {cert.spectral_radius:.4f}: {cert.verdict}"
        )

    bounds = {}
    for name in ("fixed", "norm-optimal (qd)"):
        law = _laws(experiment)[name]
        seconds, cert = _timed(experiment, law, box, args.duration, curvature=True)
        bounds[name] = _row(seconds, cert, trial_s)
        assert cert.between is not None
        print(
            f"bound between grid points, {name}: grid max {cert.norm:.4f}, bound "
            f"{cert.between.norm:.4f} (curvature {cert.between.curvature[0]:.4g} /kg^2), "
            f"{seconds:.2f} s = {bounds[name]['trials_worth']:.0f} trials with the bound"
        )

    fixed = _laws(experiment)["fixed"]
    by_grid = {}
    for n in args.grids:
        seconds, cert = _timed(experiment, fixed, box, args.duration, grid=n, refine=0)
        by_grid[str(n)] = _row(seconds, cert, trial_s)
        print(f"grid {n}: {seconds:.2f} s = {by_grid[str(n)]['trials_worth']:.0f} trials")
    by_parameters = {}
    for count in range(1, min(args.parameters, 1 + len(EXTRA)) + 1):
        many = ParameterSet((PAYLOAD, *EXTRA[: count - 1]))
        seconds, cert = _timed(experiment, fixed, many, args.duration, grid=3, refine=0)
        by_parameters[str(count)] = _row(seconds, cert, trial_s)
        print(
            f"{count} parameters ({len(cert.points)} points): {seconds:.2f} s = "
            f"{by_parameters[str(count)]['trials_worth']:.0f} trials"
        )
    by_axes = {}
    for count in range(1, min(args.parameters, 1 + len(EXTRA)) + 1):
        many = ParameterSet((PAYLOAD, *EXTRA[: count - 1]))
        seconds, cert = _timed(experiment, fixed, many, args.duration, search="axes", refine=0)
        by_axes[str(count)] = _row(seconds, cert, trial_s)
        print(
            f"{count} parameters, axis search ({len(cert.points)} points): {seconds:.2f} s = "
            f"{by_axes[str(count)]['trials_worth']:.0f} trials"
        )
    report = {
        "robot": "ur5",
        "duration_s": args.duration,
        "n_trials": settings.n_trials,
        "payload_range_kg": [PAYLOAD.low, PAYLOAD.high],
        "target_trials": TARGET_TRIALS,
        "trial_s": trial_s,
        # NumPy's BLAS threads: on a loaded machine one thread spares the Lanczos steps'
        # re-orthogonalisation the threads' hand-offs (several times faster there)
        "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "payload_range": one_d,
        "bound_between_grid_points": bounds,
        "growth": {"grid": by_grid, "parameters": by_parameters, "axes": by_axes},
    }
    write_report(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
