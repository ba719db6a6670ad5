"""Sweep backends: a sweep's points run in this process, a process pool, or on Dask.

A sweep (:mod:`pd_ilc.config.sweep`: the file, its points, each point's
:class:`~pd_ilc.config.run_spec.RunSpec`) runs here: :class:`SweepBackend` runs points and
yields their results (JSON-able dicts, one per point) without writing anything;
:func:`pd_ilc.results.run_sweep` stores them in a result folder and returns the table.
Backends: ``"batched"`` (in this process), ``"processes"`` (a local process pool) and
``"dask"`` (a ``distributed.Client``, or the address of a running scheduler). Every backend
runs its chunks of points with the same function, :func:`run_points`, which hands them to
the runner (:func:`pd_ilc.runs.runner.run_specs`: compatible points as one batch), whose
arithmetic per point does not depend on the other points of its batch, so the metrics are
the same bit for bit on every backend. Workers build each base experiment (robot model,
trajectory) once and keep it in a module-level cache.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any

from .._optional import optional_import
from .._validation import check_one_of, positive_int
from ..config.run_spec import RunSpec
from ..config.sweep import Point, Sweep, base_experiment, point_run
from ..errors import ConfigError
from ..ilc.history import TrialRecord
from .runner import run_specs

BACKENDS = ("batched", "processes", "dask")
POINT_FORMAT = "pd-ilc-sweep-point"
SWEEP_FORMAT = "pd-ilc-sweep"
FORMAT_VERSION = 1


def _host() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _trial_entry(record: TrialRecord) -> dict[str, Any]:
    m = record.metrics
    return {
        "trial": int(record.index),
        "beta": float(record.beta),
        "max_abs_error": [float(x) for x in m.max_abs_error],
        "max_abs_velocity_error": [float(x) for x in m.max_abs_velocity_error],
        "rms_error": [float(x) for x in m.rms_error],
    }


def _result(
    point: Point,
    *,
    case: str | None,
    law: str | None,
    n_trials: int | None,
    trials: Sequence[dict[str, Any]],
    error: BaseException | None,
    wall_time: float,
) -> dict[str, Any]:
    """A point's outcome as JSON-able data (what a point file holds)."""
    failed_trial = None
    if error is not None and n_trials is not None:
        failed_trial = getattr(error, "trial", None)
        if failed_trial is None:
            failed_trial = len(trials)
    return {
        "format": POINT_FORMAT,
        "point": point.index,
        "params": dict(point.params),
        "case": case,
        "law": law,
        "n_trials": n_trials,
        "trials": list(trials),
        "status": "ok" if error is None else "failed",
        "error": "" if error is None else f"{type(error).__name__}: {error}",
        "failed_trial": failed_trial,
        "wall_time": float(wall_time),
        "host": _host(),
    }


def _die_with_parent(parent: int) -> None:
    """Make this worker process die with its parent (pid ``parent``), even on SIGKILL.

    On Linux the kernel sends the worker SIGKILL when its parent exits
    (``prctl(PR_SET_PDEATHSIG)``); a parent that already died is noticed by the worker's
    parent pid. Elsewhere the pool's own shutdown is relied on.
    """
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL))
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)


def _init_worker(sweep: Sweep, parent: int | None = None) -> None:
    """Process-pool initializer: die with the parent, build the base experiments once."""
    if parent is not None:
        _die_with_parent(parent)
    for base in sweep.bases:
        base_experiment(base)


def run_points(sweep: Sweep, points: Sequence[Point]) -> list[dict[str, Any]]:
    """Run a chunk of points; one JSON-able result per point, in order (every backend's task).

    Each point becomes its run (:func:`pd_ilc.config.sweep.point_run`) and the runner steps
    compatible runs as one batch, each with the arithmetic it gets alone, so the results
    do not depend on how the points were chunked. Errors (``Exception``) are caught per
    point (a bad parameter, a divergence: a failed result); KeyboardInterrupt is not.
    """
    results: dict[int, dict[str, Any]] = {}
    specs: list[RunSpec] = []
    ran: list[Point] = []
    for point in points:
        start = time.perf_counter()
        try:
            specs.append(point_run(sweep, point))
        except Exception as exc:  # a bad parameter is a failed row
            results[point.index] = _result(
                point,
                case=point.params.get("case"),
                law=None,
                n_trials=None,
                trials=[],
                error=exc,
                wall_time=time.perf_counter() - start,
            )
            continue
        ran.append(point)
    outcomes = run_specs(specs, failures=(Exception,)) if specs else []
    for point, outcome in zip(ran, outcomes, strict=True):
        spec = outcome.spec
        results[point.index] = _result(
            point,
            case=spec.name,
            law=None if spec.law_spec is None else spec.law_spec.kind,
            n_trials=spec.settings.n_trials,
            trials=[_trial_entry(r) for r in outcome.records],
            error=outcome.error,
            wall_time=outcome.wall_time,
        )
    return [results[p.index] for p in points]


# -- progress and backends -----------------------------------------------------------------
@dataclass(frozen=True)
class SweepProgress:
    """Where a sweep stands, after each finished chunk.

    Attributes:
        done: points finished in this run.
        total: points this run has to do (the missing ones when resuming).
        failed: finished points that failed.
        reused: points already on disk (resume), not run again.
        elapsed: time since the run started [s].
        eta: estimated time left [s], None before the first point.
    """

    done: int
    total: int
    failed: int
    reused: int
    elapsed: float
    eta: float | None

    def __str__(self) -> str:
        eta = "?" if self.eta is None else f"{self.eta:.0f} s"
        extra = f", {self.reused} from disk" if self.reused else ""
        return (
            f"{self.done}/{self.total} points ({self.failed} failed{extra}), "
            f"{self.elapsed:.0f} s elapsed, ~{eta} left"
        )


SweepProgressCallback = Callable[[SweepProgress], None]


def _chunks(points: Sequence[Point], size: int) -> list[list[Point]]:
    return [list(points[i : i + size]) for i in range(0, len(points), size)]


def _batched(
    sweep: Sweep, chunks: list[list[Point]]
) -> Generator[list[dict[str, Any]], None, None]:
    for chunk in chunks:
        yield run_points(sweep, chunk)


def _processes(
    sweep: Sweep, chunks: list[list[Point]], workers: int
) -> Generator[list[dict[str, Any]], None, None]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("spawn")  # no fork of a threaded parent
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_init_worker,
        initargs=(sweep, os.getpid()),
    ) as pool:
        futures = [pool.submit(run_points, sweep, chunk) for chunk in chunks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def _dask(
    sweep: Sweep, chunks: list[list[Point]], client: Any, scheduler: str | None, workers: int
) -> Generator[list[dict[str, Any]], None, None]:
    distributed = optional_import("distributed", "the dask sweep backend")
    own = client is None
    cluster = None
    if own and scheduler:
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except OSError as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {scheduler}: {exc}; check the address "
                "(tcp://HOST:PORT) and that `dask scheduler` runs there",
                name="scheduler",
                value=scheduler,
            ) from exc
    elif own:
        # No scheduler given: a local cluster of worker processes, on loopback only (Dask's
        # TCP has no authentication) and without a dashboard, stopped with the sweep.
        cluster = distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,  # the simulation holds the GIL
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
    try:
        futures = [
            client.submit(run_points, sweep, chunk, pure=False, retries=2) for chunk in chunks
        ]
        try:
            for future in distributed.as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()


def _dask_workers(client: Any) -> int:
    return max(1, len(client.scheduler_info().get("workers", {})))


@dataclass(frozen=True)
class SweepBackend:
    """Where a sweep's points run, and in chunks of how many (validated when built).

    Attributes:
        name: ``"batched"`` (this process), ``"processes"`` (a local pool of ``workers``
            processes) or ``"dask"`` (``client``, or a new client of ``scheduler``, or
            else a local cluster of ``workers`` processes on 127.0.0.1, closed after).
        client: a ``distributed.Client`` for the dask backend (not closed here).
        scheduler: address ``tcp://HOST:PORT`` of a Dask scheduler (when no client).
        workers: processes of the processes backend or the local Dask cluster; default
            the CPU count.
        chunk_size: points per task; default 8 in-process, else about four tasks per
            worker (at most 8 points each).

    Raises:
        ConfigError: an unknown backend, or workers / chunk_size not a positive integer.
    """

    name: str = "batched"
    client: Any = None
    scheduler: str | None = None
    workers: int | None = None
    chunk_size: int | None = None

    def __post_init__(self) -> None:
        check_one_of(self.name, BACKENDS, "backend")
        for name in ("workers", "chunk_size"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, positive_int(getattr(self, name), name))

    def stream(
        self, sweep: Sweep, points: Sequence[Point]
    ) -> Generator[list[dict[str, Any]], None, None]:
        """Run ``points`` and yield each finished chunk's point results (:func:`run_points`).

        Chunks arrive in the order they finish (not the points' order). Nothing is written:
        :func:`pd_ilc.results.run_sweep` stores them. Close the generator to stop the pool
        or cancel the Dask tasks.
        """
        n_workers = self.workers or os.cpu_count() or 1
        if self.name == "dask" and self.client is not None:
            n_workers = _dask_workers(self.client)
        size = self.chunk_size
        if size is None:
            size = (
                8 if self.name == "batched" else max(1, min(8, -(-len(points) // (4 * n_workers))))
            )
        chunks = _chunks(points, size)
        if self.name == "batched":
            return _batched(sweep, chunks)
        if self.name == "processes":
            return _processes(sweep, chunks, n_workers)
        return _dask(sweep, chunks, self.client, self.scheduler, n_workers)


__all__ = ["BACKENDS", "SweepBackend", "SweepProgress", "SweepProgressCallback", "run_points"]
