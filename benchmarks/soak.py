"""Soak: long runs, memory, and kills at random moments (not a test: it takes many minutes).

Four parts, each skipped when its size is 0:

- ``--trials`` (default 200): trials of a UR5 with a new band-limited random torque
  disturbance in every trial and measurement noise (Q-filtered PD-ILC, :func:`pd_ilc.run_ilc`),
  and the same loop keeping no trial, and a tracemalloc run: the wall time per trial and
  the memory (RSS from /proc/self/status; tracemalloc traces NumPy's buffers). The history
  keeps every trial by design, so memory must grow by the size of one trial record per trial;
  the report gives the growth, the record's own size and the excess (a leak would show there).
- ``--paper-trials`` (default 1000): the paper case (two-link arm, switched gains
  beta(j) = 2j, 5 s trials on the 1 ms grid) run for that many trials, RSS sampled after
  each trial: its growth per trial beyond the trial record the history stores.
- ``--sweep-points`` (default 10000): a sweep of that many points (gain scale x disturbance
  amplitude on the paper arm, short runs) into a result folder, RSS sampled after each
  chunk: its growth per point, beside the size of what the sweep keeps of a point.
- ``--kills`` (default 50): ``pd-ilc run EXPERIMENT --out DIR`` (the paper arm with a random
  disturbance and noise, every trial written as it completes, figures at the end) killed
  with SIGKILL at a random moment, then ``--resume``: each resumed folder must equal the
  uninterrupted run bit for bit (every array of every trial, the metadata, summary.json).

No timing is asserted anywhere.

    python benchmarks/soak.py --json benchmarks/soak_results.json     # everything
    python benchmarks/soak.py --trials 0 --paper-trials 0 --sweep-points 0 --kills 5
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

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


def paper_soak(n_trials: int, warmup: int, traced: bool = False) -> dict[str, object]:
    """The paper case for ``n_trials`` trials; memory after each trial beyond the record.

    Memory is the RSS, or with ``traced`` what tracemalloc traces (Python objects and
    NumPy's buffers: what the allocator keeps for reuse does not count there).
    """
    from pd_ilc.config.paper import paper_case
    from pd_ilc.runs import run_specs

    spec = paper_case().run("switched").replace(n_trials=n_trials)
    run: dict[str, list[float]] = {"time": [], "memory": [], "record": [], "max_abs_error": []}
    gc.collect()
    if traced:
        tracemalloc.start()
    memory = (lambda: tracemalloc.get_traced_memory()[0]) if traced else rss_bytes
    start = memory()
    clock = [time.perf_counter()]
    label = "paper traced" if traced else "paper"

    def progress(i: int, j: int, n: int, record: pd_ilc.TrialRecord) -> None:
        now = time.perf_counter()
        run["time"].append(now - clock[0])
        run["memory"].append(memory() - start)
        run["record"].append(record_bytes(record))
        run["max_abs_error"].append(float(record.metrics.max_abs_error.max()))
        if j % 100 == 0 or j == n - 1:
            print(
                f"[{label}] trial {j + 1:5d}/{n}: {run['time'][-1]:6.3f} s, memory "
                f"{run['memory'][-1] / 1e6:8.1f} MB, max|e| {run['max_abs_error'][-1]:.3e} rad",
                file=sys.stderr,
                flush=True,
            )
        clock[0] = time.perf_counter()

    t0 = time.perf_counter()
    (outcome,) = run_specs([spec], progress=progress)
    wall = time.perf_counter() - t0
    if traced:
        tracemalloc.stop()
    history = outcome.result()
    w = min(warmup, max(0, n_trials - 3))
    rss = memory_summary(run, w)
    times = run["time"]
    return {
        "case": "paper (two-link arm, switched gains beta(j) = 2j, 5 s trials, dt = 1 ms)",
        "trials": n_trials,
        "wall_time_s": wall,
        "time_per_trial_first_last_s": [
            statistics.median(times[w : w + 20]),
            statistics.median(times[-20:]),
        ],
        "memory": "tracemalloc" if traced else "RSS",
        "growth": rss,
        "history_bytes": sum(run["record"]),
        "max_abs_error_first_last_rad": [run["max_abs_error"][0], run["max_abs_error"][-1]],
        "trials_in_history": history.n_trials,
    }


SWEEP_FILE = """\
name = "soak"
base = "paper"
[run]
trials = {trials}
duration = {duration}
max_points = {points}
[parameters]
gain_scale = [{scales}]
disturbance_amplitude = [{amplitudes}]
"""


def sweep_soak(n_points: int, warmup: int, trials: int, duration: float) -> dict[str, object]:
    """A sweep of ``n_points`` points into a result folder; RSS after each chunk."""
    from pd_ilc.results import run_sweep

    side = max(1, round(n_points**0.5))
    other = max(1, n_points // side)
    folder = Path(tempfile.mkdtemp(prefix="pd-ilc-soak-sweep-"))
    path = folder / "soak.toml"
    path.write_text(
        SWEEP_FILE.format(
            trials=trials,
            duration=duration,
            points=side * other,
            scales=", ".join(f"{0.5 + 1.5 * k / max(1, side - 1):.6g}" for k in range(side)),
            amplitudes=", ".join(f"{10.0 * k / max(1, other - 1):.6g}" for k in range(other)),
        )
    )
    samples: list[tuple[int, int]] = []
    gc.collect()
    start = rss_bytes()

    def progress(state: Any) -> None:
        done = int(state.done)
        samples.append((done, rss_bytes() - start))
        if len(samples) % 100 == 0:
            print(
                f"[sweep] {state}; RSS {samples[-1][1] / 1e6:+.1f} MB", file=sys.stderr, flush=True
            )

    t0 = time.perf_counter()
    try:
        table = run_sweep(path, folder / "out", progress=progress)
        wall = time.perf_counter() - t0
        points = sorted((folder / "out" / "points").glob("*.json"))
        point_bytes = statistics.mean(p.stat().st_size for p in points) if points else 0.0
        failed = int((table.groupby("point")["status"].first() != "ok").sum())
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    usable = [s for s in samples if s[0] > warmup] or samples
    x = np.array([d for d, _ in usable], dtype=float)
    y = np.array([m for _, m in usable], dtype=float)
    growth = float(np.polyfit(x, y, 1)[0]) if len(usable) > 2 else float("nan")
    return {
        "points": side * other,
        "trials_per_point": trials,
        "duration_s": duration,
        "wall_time_s": wall,
        "failed_points": failed,
        "rss_growth_bytes_per_point": growth,
        "point_file_bytes": point_bytes,
        "rss_total_mb": samples[-1][1] / 1e6 if samples else 0.0,
        "rss_after_warmup_mb": (usable[-1][1] - usable[0][1]) / 1e6 if usable else 0.0,
    }


KILL_EXPERIMENT = """\
name = "soak-kill"
[robot]
source = "paper"
[trajectory]
type = "paper"
[run]
trials = {trials}
duration = {duration}
dt = 0.001
seed = 11
[[case]]
name = "switched"
law = "switched"
kp0 = 210.0
kd0 = 210.0
[disturbance]
paper = {{ amplitude = 1.0 }}
random = {{ std = 0.5, bandwidth = 5.0 }}
[noise]
q_std = 1e-4
dq_std = 1e-3
"""


def _same_folder(a: Path, b: Path) -> list[str]:
    """How the result folder ``a`` differs from ``b`` (empty: bit for bit the same)."""
    from pd_ilc.results import load_results

    diffs = []
    ha, hb = load_results(a), load_results(b)
    if list(ha) != list(hb):
        return [f"cases {list(ha)} != {list(hb)}"]
    for name in ha:
        x, y = ha[name], hb[name]
        if x.metadata != y.metadata or x.n_trials != y.n_trials:
            diffs.append(f"{name}: metadata or trials")
        for tx, ty in zip(x.trials, y.trials, strict=False):
            for field in ("kp", "kd", "feedforward"):
                if not np.array_equal(getattr(tx, field), getattr(ty, field)):
                    diffs.append(f"{name} trial {tx.index}: {field}")
            for field in ("t", "q", "dq", "e", "de", "torque", "q_noise", "dq_noise"):
                if not np.array_equal(getattr(tx.result, field), getattr(ty.result, field)):
                    diffs.append(f"{name} trial {tx.index}: {field}")
            if (tx.beta, tx.result.n_steps_taken) != (ty.beta, ty.result.n_steps_taken):
                diffs.append(f"{name} trial {tx.index}: beta or steps")
    if (a / "summary.json").read_bytes() != (b / "summary.json").read_bytes():
        diffs.append("summary.json")
    return diffs


def _phase(out: Path) -> str:
    """Where a killed run stood: no folder, no manifest, k trials, complete cases, complete."""
    manifest = out / "manifest.json"
    if not out.exists():
        return "before the folder"
    try:
        data = json.loads(manifest.read_text())
    except (OSError, json.JSONDecodeError):
        return "before the manifest"
    if data.get("complete"):
        return "after the summary"
    case = data["cases"]["switched"]
    if case["complete"]:
        return "after the history (figures or summary)"
    return f"after {case['trials_complete']} trials"


def kill_soak(n_kills: int, seed: int, trials: int, duration: float) -> dict[str, object]:
    """``n_kills`` runs killed at a random moment, each resumed and compared bit for bit."""
    folder = Path(tempfile.mkdtemp(prefix="pd-ilc-soak-kill-"))
    exp = folder / "exp.toml"
    exp.write_text(KILL_EXPERIMENT.format(trials=trials, duration=duration))
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cli = [sys.executable, "-m", "pd_ilc.cli", "run", str(exp), "--out"]
    rng = random.Random(seed)
    outcomes: dict[str, int] = {}
    mismatches: list[str] = []
    try:
        reference = folder / "reference"
        t0 = time.perf_counter()
        subprocess.run([*cli, str(reference)], env=env, check=True, capture_output=True)
        full_time = time.perf_counter() - t0
        for k in range(n_kills):
            out = folder / f"run{k:03d}"
            delay = rng.uniform(0.0, full_time)
            proc = subprocess.Popen(
                [*cli, str(out)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
            )
            time.sleep(delay)
            killed = proc.poll() is None
            if killed:
                proc.send_signal(signal.SIGKILL)
            proc.wait()
            phase = _phase(out) if killed else "finished before the kill"
            outcomes[phase] = outcomes.get(phase, 0) + 1
            resumed = subprocess.run(
                [*cli, str(out), "--resume"], env=env, capture_output=True, text=True
            )
            if resumed.returncode != 0:
                mismatches.append(
                    f"kill {k} ({phase}): --resume exit {resumed.returncode}: "
                    f"{resumed.stderr.strip().splitlines()[-1:]}"
                )
                continue
            diffs = _same_folder(out, reference)
            if diffs:
                mismatches.append(f"kill {k} ({phase}): {diffs[:5]}")
            print(
                f"[kill] {k + 1:3d}/{n_kills}: at {delay:5.2f} s, {phase}; resumed "
                f"{'equal' if not diffs else 'DIFFERENT'}",
                file=sys.stderr,
                flush=True,
            )
            shutil.rmtree(out, ignore_errors=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {
        "kills": n_kills,
        "experiment": f"paper arm, {trials} trials of {duration:g} s, random disturbance and "
        "noise (seeded per trial), figures at the end",
        "uninterrupted_run_s": full_time,
        "kill_moment": f"uniform in [0, {full_time:.2f} s] after the start, seed {seed}",
        "killed_at": dict(sorted(outcomes.items())),
        "resumed_equal_bit_for_bit": n_kills - len(mismatches),
        "mismatches": mismatches,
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
    parser.add_argument("--paper-trials", type=int, default=1000, help="trials of the paper case")
    parser.add_argument("--sweep-points", type=int, default=10000, help="points of the sweep")
    parser.add_argument("--sweep-trials", type=int, default=2, help="trials of a sweep point")
    parser.add_argument("--sweep-duration", type=float, default=0.2, help="a point's trial [s]")
    parser.add_argument("--kills", type=int, default=50, help="runs killed and resumed")
    parser.add_argument("--kill-trials", type=int, default=12, help="trials of a killed run")
    parser.add_argument("--kill-duration", type=float, default=1.0, help="its trials [s]")
    parser.add_argument(
        "--paper-traced-trials", type=int, default=100, help="trials of the paper tracemalloc run"
    )
    parser.add_argument(
        "--part",
        choices=PARTS,
        help="run this part only, in this process (default: each part in a fresh process, "
        "so that memory one part freed does not hide another's growth)",
    )
    args = parser.parse_args(argv)
    if args.part is None:
        return _all_parts(args)
    report: dict[str, object] = {}
    if args.part == "kills":
        report["kills"] = kills = kill_soak(
            args.kills, args.seed, args.kill_trials, args.kill_duration
        )
        print(
            f"\nkills: {kills['resumed_equal_bit_for_bit']} of {args.kills} killed runs resumed "
            f"equal to the uninterrupted run bit for bit; killed {kills['killed_at']}"
        )
    if args.part == "paper":
        report["paper"] = paper_soak(args.paper_trials, args.warmup)
        if args.paper_traced_trials:
            report["paper_tracemalloc"] = paper_soak(
                args.paper_traced_trials, args.warmup, traced=True
            )
        for key, kind in (("paper", "RSS"), ("paper_tracemalloc", "tracemalloc")):
            if key in report:
                part: Any = report[key]
                growth = part["growth"]
                print(
                    f"\npaper case, {part['trials']} trials in {part['wall_time_s']:.0f} s: "
                    f"{kind} +{growth['growth_bytes_per_trial'] / 1e3:.1f} kB per trial for a "
                    f"{growth['record_bytes_per_trial'] / 1e3:.1f} kB trial record: excess "
                    f"{growth['excess_bytes_per_trial'] / 1e3:+.1f} kB per trial"
                )
    if args.part == "sweep":
        report["sweep"] = sweep = sweep_soak(
            args.sweep_points, 100, args.sweep_trials, args.sweep_duration
        )
        print(
            f"\nsweep, {sweep['points']} points in {sweep['wall_time_s']:.0f} s "
            f"({sweep['failed_points']} failed): RSS "
            f"{sweep['rss_growth_bytes_per_point'] / 1e3:+.2f} kB per point (a point file is "
            f"{sweep['point_file_bytes'] / 1e3:.1f} kB)"
        )
    if args.part != "ur5":
        _write(args.json, report)
        return 0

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
    ur5: dict[str, object] = {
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
        ur5["stream_rss"] = streamed | {"trials": args.stream_trials}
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
        ur5["tracemalloc"] = traced | {"trials": args.traced_trials}
        print(
            f"  tracemalloc ({args.traced_trials} trials): +"
            f"{traced['growth_bytes_per_trial'] / 1e3:.1f} kB per trial for a "
            f"{traced['record_bytes_per_trial'] / 1e3:.1f} kB record: excess "
            f"{traced['excess_bytes_per_trial'] / 1e3:+.2f} kB per trial"
        )
    errors = main_run["max_abs_error"]
    print(f"  max|e|: trial 0 {errors[0]:.3e} rad, trial {args.trials - 1} {errors[-1]:.3e} rad")
    _write(args.json, {"ur5": ur5})
    return 0


#: The parts, in the order they run; each is skipped when its size is 0.
PARTS = ("kills", "paper", "sweep", "ur5")
_SIZES = {"kills": "kills", "paper": "paper_trials", "sweep": "sweep_points", "ur5": "trials"}


def _all_parts(args: argparse.Namespace) -> int:
    """Each part in a fresh process (its own heap), their reports merged into one."""
    report: dict[str, object] = {
        "python": sys.version.split()[0],
        "cpus": os.cpu_count(),
        "pd_ilc_version": pd_ilc.__version__,
        "parts": {},
    }
    started = time.perf_counter()
    words = [  # this run's settings, for each part's process
        f"--{key.replace('_', '-')}={value}"
        for key, value in vars(args).items()
        if key not in ("json", "part", "store")
    ]
    if args.store is not None:
        words.append(f"--store={args.store}")
    for part in PARTS:
        if not getattr(args, _SIZES[part]):
            continue
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / f"{part}.json"
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, __file__, *words, "--part", part, "--json", str(out)], check=True
            )
            found = json.loads(out.read_text())
        found[part] = found.get(part, {}) | {"part_wall_time_s": time.perf_counter() - t0}
        parts: Any = report["parts"]
        parts.update(found)
    report["wall_time_s"] = time.perf_counter() - started
    _write(args.json, report)
    return 0


def _write(path: Path | None, report: dict[str, object]) -> None:
    write_report(path, report)  # with the command, the machine and the date


if __name__ == "__main__":
    raise SystemExit(main())
