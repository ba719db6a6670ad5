"""Sweep tables: one row per point and trial, and the views the plots and the CLI take of it.

:func:`sweep_table` turns the point results of :func:`pd_ilc.runs.sweep.run_points` into a
pandas DataFrame; :func:`final_rows` keeps each point's last trial; :func:`pivot` lays a
metric over one or two parameters; :func:`read_table` reads the table a sweep folder holds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._optional import optional_import
from ..config.sweep import NUMERIC_PARAMETERS, Sweep
from ..errors import ConfigError, HistoryFormatError

if TYPE_CHECKING:
    import pandas as pd

_METRICS = ("max_abs_error", "max_abs_velocity_error", "rms_error")
#: Columns that are not results of the computation (left out when comparing backends).
RUN_COLUMNS = ("wall_time", "host")


def sweep_table(sweep: Sweep, results: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """The sweep's table: one row per point and trial, sorted by point and trial.

    Columns: ``point``; one per varied parameter (a list-valued schedule as its JSON text);
    ``case``, ``law`` (``"switched"`` or ``"fixed"``); ``trial`` (j, 0-based; for a point
    that failed before its first trial: <NA>); ``beta``; ``max_abs_error``,
    ``max_abs_velocity_error`` [rad, rad/s] and ``rms_error`` [rad], each the largest over
    the joints, and per joint k (the robot's order) ``max_abs_error_k``,
    ``max_abs_velocity_error_k``, ``rms_error_k``; ``trials_to_tolerance`` (trials run up to
    and including the first with ``max_abs_error`` <= the tolerance, <NA> if none);
    ``status`` (the point's: ``"ok"`` or ``"failed"``) and ``error`` (its message, ``""``
    when ok); ``wall_time`` [s] (the point's compute time; a batch's time is shared
    equally) and ``host`` (``hostname:pid`` of the worker). A failed point keeps the rows of
    the trials it completed and has one row for the trial that failed, with NaN metrics.
    """
    pd = optional_import("pandas", "sweep tables")
    items = sorted(results, key=lambda r: int(r["point"]))
    nv = max((len(t["max_abs_error"]) for r in items for t in r["trials"]), default=0)
    names = sweep.parameter_names
    rows: list[dict[str, Any]] = []
    for r in items:
        params = {n: r["params"].get(n) for n in names}
        if isinstance(params.get("schedule"), list):
            params["schedule"] = json.dumps(params["schedule"])
        per_trial = [max(t["max_abs_error"]) for t in r["trials"]]
        reached = next((j + 1 for j, e in enumerate(per_trial) if e <= sweep.tolerance), None)
        common = {
            "status": r["status"],
            "error": r["error"],
            "wall_time": r["wall_time"],
            "host": r["host"],
        }
        head = {"point": int(r["point"]), **params, "case": r["case"], "law": r["law"]}
        entries: list[dict[str, Any]] = list(r["trials"])
        if r["status"] != "ok":
            entries.append({"trial": r["failed_trial"], "beta": math.nan})
        for t in entries:
            row: dict[str, Any] = {**head, "trial": t["trial"], "beta": t["beta"]}
            for metric in _METRICS:
                values = t.get(metric)
                row[metric] = max(values) if values else math.nan
                for k in range(nv):
                    row[f"{metric}_{k}"] = values[k] if values and k < len(values) else math.nan
            row["trials_to_tolerance"] = reached
            row.update(common)
            rows.append(row)
    columns = ["point", *names, "case", "law", "trial", "beta"]
    columns += [m for m in _METRICS] + [f"{m}_{k}" for m in _METRICS for k in range(nv)]
    columns += ["trials_to_tolerance", "status", "error", "wall_time", "host"]
    table = pd.DataFrame(rows, columns=columns)
    table["point"] = table["point"].astype("int64")
    for col in ("trial", "trials_to_tolerance"):
        table[col] = table[col].astype("Int64")
    floats = ["beta", *[c for c in columns if c.startswith(_METRICS)], "wall_time"]
    floats += [n for n in names if n in NUMERIC_PARAMETERS]
    for col in floats:
        table[col] = table[col].astype("float64")
    if "seed" in names:
        table["seed"] = table["seed"].astype("int64")
    for col in ["case", "law", "status", "error", "host"] + [
        n for n in names if n in ("schedule", "case", "robot")
    ]:
        table[col] = table[col].astype("string")
    return table


def final_rows(table: pd.DataFrame) -> pd.DataFrame:
    """One row per point: its last trial (for a failed point, the row of the trial that failed).

    Args:
        table: a sweep table (:func:`sweep_table`).
    """
    order = table.sort_values(["point", "trial"], na_position="last", kind="stable")
    return order.groupby("point", sort=True).tail(1).reset_index(drop=True)


def pivot(
    table: pd.DataFrame,
    x: str,
    y: str | None = None,
    *,
    metric: str = "max_abs_error",
    where: Mapping[str, Any] | None = None,
) -> tuple[list[Any], list[Any], np.ndarray]:
    """The final ``metric`` over one or two parameters, for line plots and heatmaps.

    Points that share a cell (parameters not in x, y or ``where`` vary) give the cell their
    largest value (the worst case); a cell with a failed point is NaN.

    Args:
        table: a sweep table.
        x: the parameter along the columns.
        y: the parameter along the rows, or None (one row).
        metric: a metric column, e.g. ``"max_abs_error"`` [rad] or ``"rms_error_0"``.
        where: parameter -> value: keep only those points (e.g. ``{"schedule": "fixed"}``).

    Returns:
        x values, y values (``[None]`` without y), and (n_y, n_x) cell values.

    Raises:
        ConfigError: an unknown column, or no point left after ``where``.
    """
    final = final_rows(table)
    for name in [x, metric, *([] if y is None else [y]), *(where or {})]:
        if name not in final.columns:
            raise ConfigError(
                f"{name!r} is not a column of the sweep table; columns: {list(final.columns)}",
                name="column",
                value=name,
            )
    for name, value in (where or {}).items():
        final = final[final[name] == value]
    if final.empty:
        raise ConfigError(
            f"no point of the sweep has {dict(where or {})}", name="where", value=where
        )
    xs = sorted(final[x].dropna().unique().tolist())
    ys: list[Any] = [None] if y is None else sorted(final[y].dropna().unique().tolist())
    values = np.full((len(ys), len(xs)), np.nan)
    for i, yv in enumerate(ys):
        for k, xv in enumerate(xs):
            cell = (
                final[final[x] == xv] if y is None else final[(final[x] == xv) & (final[y] == yv)]
            )
            if len(cell) and bool((cell["status"] == "ok").all()):
                values[i, k] = float(cell[metric].max())
    return xs, ys, values


def read_table(out: str | Path) -> pd.DataFrame:
    """The table a finished sweep wrote (``DIR/results.parquet``).

    Raises:
        HistoryFormatError: there is no table (the sweep did not finish: resume it).
        MissingDependencyError: pandas is not installed (the message names the extra).
    """
    pd = optional_import("pandas", "sweep tables")
    path = Path(out) / "results.parquet"
    if not path.is_file():
        raise HistoryFormatError(
            f"{path} does not exist: the sweep in {out} has not finished; run it again with "
            "--resume"
        )
    return pd.read_parquet(path)


__all__ = ["RUN_COLUMNS", "final_rows", "pivot", "read_table", "sweep_table"]
