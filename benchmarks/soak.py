"""Soak: 200 trials of a UR5 with random disturbances; memory stays flat, time per trial constant.

Runs one long learning run (Q-filtered PD-ILC, a new band-limited random torque disturbance
in every trial, measurement noise) through :func:`pd_ilc.run_ilc`, optionally writing every
trial to a crash-safe result folder (:mod:`pd_ilc.results`) as ``pd-ilc run --out`` does, and
reports per trial:

- the wall time of the trial [s] (first vs last trials, and the linear trend);
- Python-traced memory (tracemalloc: NumPy's buffers are traced) and the process RSS
  (/proc/self/status VmRSS). The history the engine returns keeps every trial by design,
  so memory must grow by exactly the size of one trial record per trial; the report gives
  the growth per trial, the record's own size and the excess (a leak would show there).

Not part of the test suite (it takes a few minutes); no timing is asserted anywhere.

    python benchmarks/soak.py                      # 200 trials of 1 s, the defaults
    python benchmarks/soak.py --trials 50 --store /tmp/soak --json soak.json
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from _report import write_report

import pd_ilc
from pd_ilc.ilc.laws import QFilteredPDLaw
from pd_ilc.model.disturbance import RandomDisturbance
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.model.trajectory import SumOfSines


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def record_bytes(record: pd_ilc.TrialRecord) -> int:
    """Bytes of the arrays one trial record holds."""
    r = record.result
    arrays = [record.kp, record.kd, record.feedforward, r.t, r.q, r.dq, r.e, r.de, r.torque]
    arrays += [a for a in (r.q_noise, r.dq_noise) if a is not None]
    m = record.metrics
    arrays += [m.max_abs_error, m.max_abs_velocity_error, m.rms_error]
    return sum(a.nbytes for a in arrays)


def slope(y: list[float]) -> float:
    """Least-squares slope of y against its index (per trial)."""
    x = np.arange(len(y), dtype=float)
    return float(np.polyfit(x, np.asarray(y, dtype=float), 1)[0])


def soak_run(
    args: argparse.Namespace, n_trials: int, traced: bool, stream: bool = False
) -> dict[str, list[float]]:
    """One run of ``n_trials``; per-trial wall time, memory growth, record size, max|e|.

    ``stream=True`` replays the engine's loop keeping only the previous trial (what a
    run that writes each trial to disk needs), so nothing is kept and memory must be flat.
    """
    robot = pd_ilc.load_robot("ur5")
    nv = robot.nv
    trajectory = SumOfSines(
        amplitudes=[[0.3], [0.2], [0.3], [0.3], [0.3], [0.3]],
        frequencies=[[2 * np.pi / args.duration]] * nv,
        offsets=[0.0, -1.2, 1.2, 0.0, 1.5, 0.0],
    )
    law = QFilteredPDLaw(
        kp=[400.0, 400.0, 300.0, 60.0, 60.0, 30.0],
        kd=[40.0, 40.0, 30.0, 6.0, 6.0, 3.0],
        cutoff=5.0,
    )
    disturbance = RandomDisturbance(std=args.std, bandwidth=5.0, seed=args.seed, nv=nv)
    noise = GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=args.seed + 1)
    store = None
    if args.store is not None and not traced and not stream:
        from pd_ilc.results import ResultWriter

        fingerprint = {k: str(v) for k, v in vars(args).items()}
        store = ResultWriter.create(args.store, fingerprint=fingerprint, cases={"soak": n_trials})
    out: dict[str, list[float]] = {"time": [], "memory": [], "record": [], "max_abs_error": []}
    gc.collect()
    if traced:
        tracemalloc.start()
    memory = (lambda: tracemalloc.get_traced_memory()[0]) if traced else rss_bytes
    start_memory = memory()
    clock = [time.perf_counter()]
    label = "traced" if traced else "stream RSS" if stream else "RSS"

    def progress(j: int, n: int, record: pd_ilc.TrialRecord) -> None:
        if store is not None:
            store.write_trial("soak", record)
        now = time.perf_counter()
        out["time"].append(now - clock[0])
        out["memory"].append(memory() - start_memory)
        out["record"].append(0 if stream else record_bytes(record))
        out["max_abs_error"].append(float(record.metrics.max_abs_error.max()))
        if j % 20 == 0 or j == n - 1:
            print(
                f"[{label}] trial {j + 1:4d}/{n}: {out['time'][-1]:6.3f} s, memory "
                f"{out['memory'][-1] / 1e6:8.2f} MB, max|e| {out['max_abs_error'][-1]:.3e} rad",
                file=sys.stderr,
                flush=True,
            )
        clock[0] = time.perf_counter()

    if stream:
        _stream(robot, trajectory, law, n_trials, args, disturbance, noise, progress)
        return out
    history = pd_ilc.run_ilc(
        robot,
        trajectory,
        law,
        n_trials=n_trials,
        duration=args.duration,
        dt=args.dt,
        disturbance=disturbance,
        measurement_noise=noise,
        name="soak",
        progress=progress,
    )
    if traced:
        tracemalloc.stop()
    if store is not None:
        store.write_history(history)
    return out


def _stream(robot, trajectory, law, n_trials, args, disturbance, noise, progress) -> None:
    """The engine's trial loop, keeping only the previous trial."""
    t = pd_ilc.time_grid(args.duration, args.dt)
    nv = robot.nv
    previous = None
    for j in range(n_trials):
        gains = law.gains(j, nv)
        feedforward = law.feedforward(j, previous, t.size, nv)
        result = pd_ilc.simulate_trial(
            robot,
            trajectory,
            t=t,
            kp=gains.kp,
            kd=gains.kd,
            feedforward=feedforward,
            disturbance=disturbance.for_trial(j),
            measurement_noise=noise.sample(j, t, nv),
        )
        record = pd_ilc.TrialRecord(
            index=j,
            beta=gains.beta,
            kp=gains.kp,
            kd=gains.kd,
            feedforward=feedforward,
            result=result,
        )
        progress(j, n_trials, record)
        previous = result
        del record


def memory_summary(run: dict[str, list[float]], warmup: int) -> dict[str, float]:
    """Growth per trial (fit after the warm-up), the record's size, and the excess [bytes]."""
    per_trial = statistics.mean(run["record"])
    growth = slope(run["memory"][warmup:])
    return {
        "record_bytes_per_trial": per_trial,
        "growth_bytes_per_trial": growth,
        "excess_bytes_per_trial": growth - per_trial,
        "total_mb": run["memory"][-1] / 1e6,
        "warmup_mb": run["memory"][warmup] / 1e6,
        "after_warmup_mb": (run["memory"][-1] - run["memory"][warmup]) / 1e6,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200, help="trials of the timed/RSS run")
    parser.add_argument(
        "--stream-trials", type=int, default=100, help="trials of the run that keeps none"
    )
    parser.add_argument(
        "--traced-trials", type=int, default=15, help="trials of the tracemalloc run (slower)"
    )
    parser.add_argument("--duration", type=float, default=1.0, help="trial length [s]")
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--std", type=float, default=2.0, help="disturbance std [N m]")
    parser.add_argument("--store", type=Path, help="also write each trial to this result folder")
    parser.add_argument("--json", type=Path, help="write the numbers here")
    parser.add_argument("--warmup", type=int, default=10, help="trials left out of the fits")
    args = parser.parse_args(argv)

    # The run that keeps nothing goes first, on a fresh heap: after the main run, memory
    # freed by its history would absorb (hide) a leak.
    stream_run = (
        soak_run(args, args.stream_trials, traced=False, stream=True)
        if args.stream_trials
        else None
    )
    main_run = soak_run(args, args.trials, traced=False)
    traced_run = soak_run(args, args.traced_trials, traced=True) if args.traced_trials else None

    times = main_run["time"]
    w = min(args.warmup, max(0, args.trials - 3))
    k = max(1, min(20, (args.trials - w) // 4))
    first, last = statistics.median(times[w : w + k]), statistics.median(times[-k:])
    trend = 100 * slope(times[w:]) / statistics.mean(times[w:])
    rss = memory_summary(main_run, w)
    report: dict[str, object] = {
        "robot": "ur5",
        "trials": args.trials,
        "duration_s": args.duration,
        "dt_s": args.dt,
        "store": None if args.store is None else str(args.store),
        "rss": rss,
        "time_first_trials_median_s": first,
        "time_last_trials_median_s": last,
        "time_last_over_first": last / first,
        "time_trend_per_100_trials_fraction": trend,
        "max_abs_error_first_last_rad": [
            main_run["max_abs_error"][0],
            main_run["max_abs_error"][-1],
        ],
    }
    print(
        f"\nsoak: {args.trials} trials of {args.duration:g} s on a UR5, Q-filtered PD-ILC, a new "
        f"random disturbance (std {args.std:g} N m) and measurement noise in every trial; "
        f"integrator {pd_ilc.Rodas3().describe()}"
        + ("" if args.store is None else f", every trial written to {args.store}")
    )
    print(
        f"  time per trial: median of trials {w + 1}-{w + k} {first:.3f} s, of the last {k} "
        f"{last:.3f} s: ratio {last / first:.3f}; linear trend {trend:+.1%} per 100 trials"
    )
    print(
        f"  RSS: +{rss['growth_bytes_per_trial'] / 1e3:.1f} kB per trial for a "
        f"{rss['record_bytes_per_trial'] / 1e3:.1f} kB trial record (the history keeps every "
        f"trial): excess {rss['excess_bytes_per_trial'] / 1e3:+.1f} kB per trial; "
        f"+{rss['total_mb']:.1f} MB after {args.trials} trials"
    )
    if stream_run is not None:
        sw = min(args.warmup, max(0, args.stream_trials - 3))
        streamed = memory_summary(stream_run, sw)
        report["stream_rss"] = streamed | {"trials": args.stream_trials}
        print(
            f"  RSS, keeping no trial ({args.stream_trials} trials, the engine's loop): "
            f"{streamed['growth_bytes_per_trial'] / 1e3:+.1f} kB per trial; "
            f"{streamed['after_warmup_mb']:+.2f} MB from trial {sw + 1} to "
            f"{args.stream_trials} (the first {sw + 1} trials, warm-up: "
            f"{streamed['warmup_mb']:+.1f} MB)"
        )
    if traced_run is not None:
        tw = min(args.warmup, max(0, args.traced_trials - 3))
        traced = memory_summary(traced_run, tw)
        report["tracemalloc"] = traced | {"trials": args.traced_trials}
        print(
            f"  tracemalloc ({args.traced_trials} trials): +"
            f"{traced['growth_bytes_per_trial'] / 1e3:.1f} kB per trial for a "
            f"{traced['record_bytes_per_trial'] / 1e3:.1f} kB record: excess "
            f"{traced['excess_bytes_per_trial'] / 1e3:+.2f} kB per trial"
        )
    errors = main_run["max_abs_error"]
    print(f"  max|e|: trial 0 {errors[0]:.3e} rad, trial {args.trials - 1} {errors[-1]:.3e} rad")
    write_report(args.json, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
