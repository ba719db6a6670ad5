"""The folder a sweep writes, and :func:`run_sweep`: run a sweep's points and store them.

With ``out=DIR`` every finished point is written at once (``DIR/points/NNNNNN.json``,
atomically), so ``resume=True`` runs only the points that are missing; at the end the table
(:func:`pd_ilc.results.tables.sweep_table`) is written as ``DIR/results.parquet`` and
``DIR/results.csv``. The points themselves run in :mod:`pd_ilc.runs.sweep`
(:class:`~pd_ilc.runs.sweep.SweepBackend`), which writes nothing.
"""

from __future__ import annotations

import io
import json
import time
from collections.abc import Generator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._files import make_folder, package_version
from .._optional import optional_import
from ..config.sweep import Point, Sweep, load_sweep
from ..errors import ConfigError, HistoryFormatError
from ..runs.sweep import (
    FORMAT_VERSION,
    POINT_FORMAT,
    SWEEP_FORMAT,
    SweepBackend,
    SweepProgress,
    SweepProgressCallback,
)
from .folder import MANIFEST
from .tables import sweep_table
from .writer import ResultWriter

if TYPE_CHECKING:
    import pandas as pd


class _Folder:
    """A sweep's result folder, written by :class:`~pd_ilc.results.writer.ResultWriter`.

    ``DIR/manifest.json`` (kind ``"sweep"``, the sweep's fingerprint), ``DIR/sweep.json``
    (the fingerprint and the sweep file), ``DIR/points/NNNNNN.json`` (one per point, written
    atomically; each names the sweep's fingerprint and its point, so they check themselves
    and are not listed one by one), and at the end ``results.parquet`` / ``results.csv``.
    """

    def __init__(self, root: Path, sweep: Sweep, resume: bool) -> None:
        self.root = root
        self.fingerprint = sweep.fingerprint()
        head = root / "sweep.json"
        has_manifest = (root / MANIFEST).exists()
        if has_manifest:
            ResultWriter(root, ResultWriter.read_manifest(root)).check_kind("sweep")
        if has_manifest or head.exists():
            if not resume:
                raise ConfigError(
                    f"{root} already holds a sweep ({head}); continue it with --resume "
                    "(resume=True), or choose another output folder",
                    name="out",
                    value=str(root),
                )
            recorded = self._recorded(root, head, has_manifest)
            if recorded != self.fingerprint:
                raise ConfigError(
                    f"{root} holds another sweep (its fingerprint differs: the sweep file, a "
                    "base experiment or a setting changed); resume it with the same files, or "
                    "choose another output folder",
                    name="out",
                    value=str(root),
                )
        if has_manifest:
            self.writer = ResultWriter.open(root)
            self.writer.remove_temporaries()
        else:  # a new folder, or one of pd-ilc 0.1 (sweep.json and points, no manifest)
            self.writer = ResultWriter.create(
                root,
                kind="sweep",
                fingerprint={
                    "sweep": self.fingerprint,
                    "name": sweep.name,
                    "n_points": len(sweep.points()),
                },
            )
        if "sweep.json" not in self.writer.files:
            body = {
                "format": SWEEP_FORMAT,
                "format_version": FORMAT_VERSION,
                "pd_ilc_version": package_version(),
                "name": sweep.name,
                "source": sweep.source,
                "fingerprint": self.fingerprint,
                "n_points": len(sweep.points()),
                "sweep_file": sweep.text,
            }
            self.writer.write_json("sweep.json", body)
        with self.writer.writing():
            make_folder(root / "points")

    @staticmethod
    def _recorded(root: Path, head: Path, has_manifest: bool) -> Any:
        """The fingerprint of the sweep the folder holds."""
        if has_manifest:
            return ResultWriter.read_manifest(root)["fingerprint"].get("sweep")
        try:
            recorded = json.loads(head.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise HistoryFormatError(f"{head} is not readable JSON ({exc}); run again") from exc
        return recorded.get("fingerprint") if isinstance(recorded, dict) else None

    def path(self, index: int) -> Path:
        return self.root / self._rel(index)

    @staticmethod
    def _rel(index: int) -> str:
        return f"points/{index:06d}.json"

    def completed(self, points: Sequence[Point]) -> dict[int, dict[str, Any]]:
        """The point files on disk, checked against the sweep (a mismatch is an error)."""
        done = {}
        for point in points:
            path = self.path(point.index)
            if not path.exists():
                continue
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as exc:
                raise HistoryFormatError(
                    f"{path} is not readable JSON ({exc}); delete it to run that point again"
                ) from exc
            if (
                not isinstance(data, dict)
                or data.get("format") != POINT_FORMAT
                or data.get("fingerprint") != self.fingerprint
                or data.get("point") != point.index
                or data.get("params") != _jsonable(dict(point.params))
            ):
                raise HistoryFormatError(
                    f"{path} does not belong to this sweep (another point, sweep or format); "
                    "delete it to run that point again"
                )
            done[point.index] = data
        return done

    def write(self, result: Mapping[str, Any]) -> None:
        body = {**result, "fingerprint": self.fingerprint}
        self.writer.write_json(self._rel(int(result["point"])), body, listed=False, indent=1)

    def write_table(self, table: pd.DataFrame) -> tuple[Path, Path]:
        """Write the table (parquet and CSV), then mark the folder complete."""
        buffer = io.BytesIO()
        table.to_parquet(buffer, index=False)
        parquet = self.writer.write_bytes("results.parquet", buffer.getvalue())
        csv_path = self.writer.write_text("results.csv", table.to_csv(index=False))
        self.writer.finish(None)
        return parquet, csv_path


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj))


def run_sweep(
    sweep: Sweep | str | Path,
    out: str | Path | None = None,
    *,
    backend: str = "batched",
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    chunk_size: int | None = None,
    progress: SweepProgressCallback | None = None,
) -> pd.DataFrame:
    """Run a sweep and return its table (:func:`sweep_table`).

    Args:
        sweep: a parsed sweep, or the path of its TOML file.
        out: result folder; each point is written there when it finishes, and the table as
            ``results.parquet`` and ``results.csv`` at the end. None: nothing is written.
        backend: ``"batched"`` (this process), ``"processes"`` (a local pool of ``workers``
            processes) or ``"dask"`` (``client``, or a new client of ``scheduler``).
        client: a ``distributed.Client`` for the dask backend (not closed here).
        scheduler: address ``tcp://HOST:PORT`` of a Dask scheduler (when no client).
        workers: processes of the processes backend; default the CPU count.
        resume: continue the sweep in ``out``: run only the points not on disk.
        chunk_size: points per task; default 8 in-process, else about four tasks per
            worker (at most 8 points each).
        progress: called after each finished chunk with a :class:`SweepProgress`.

    Raises:
        ConfigError: a bad backend or setting, or ``out`` holds another sweep (or this one
            without ``resume``).
        MissingDependencyError: pandas (or, for the dask backend, distributed) is not
            installed; the message names the extra.
        HistoryFormatError: a point file in ``out`` is unreadable or altered.
    """
    optional_import("pandas", "sweeps")  # for the table at the end: refused now, not then
    spec = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    runner = SweepBackend(
        backend, client=client, scheduler=scheduler, workers=workers, chunk_size=chunk_size
    )
    if resume and out is None:
        raise ConfigError(
            "resume needs the result folder (out=DIR, CLI --out DIR)", name="resume", value=True
        )
    points = spec.points()
    folder = None if out is None else _Folder(Path(out), spec, resume)
    done = {} if folder is None else folder.completed(points)
    todo = [p for p in points if p.index not in done]
    stream = runner.stream(spec, todo)
    results = dict(done)
    start = time.perf_counter()
    try:
        try:
            _consume(stream, folder, results, progress, start, len(todo), len(done))
        finally:
            stream.close()  # stops the pool or cancels the Dask tasks on an interruption
        table = sweep_table(spec, results.values())
        if folder is not None:
            folder.write_table(table)
    finally:
        if folder is not None:
            folder.writer.release()  # the folder's lock
    return table


def _consume(
    stream: Generator[list[dict[str, Any]], None, None],
    folder: _Folder | None,
    results: dict[int, dict[str, Any]],
    progress: SweepProgressCallback | None,
    start: float,
    total: int,
    reused: int,
) -> None:
    """Store each finished point (on disk first), then report progress."""
    finished = failed = 0
    for chunk_results in stream:
        for result in chunk_results:
            if folder is not None:
                folder.write(result)
            results[int(result["point"])] = result
            finished += 1
            failed += result["status"] != "ok"
        if progress is not None:
            elapsed = time.perf_counter() - start
            progress(
                SweepProgress(
                    done=finished,
                    total=total,
                    failed=failed,
                    reused=reused,
                    elapsed=elapsed,
                    eta=elapsed / finished * (total - finished) if finished else None,
                )
            )


__all__ = ["run_sweep"]
