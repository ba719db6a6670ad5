"""Trajectories read from CSV files: a spline through the rows (time, one column per joint)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ShapeError
from .splines import SplineTrajectory


def load_csv_trajectory(
    path: str | Path,
    *,
    joint_names: Sequence[str] | None = None,
    degree: int = 5,
    boundary: str = "clamped",
) -> SplineTrajectory:
    """A spline through waypoints or samples read from a CSV file.

    The file has a header row ``t, <joint>, <joint>, ...`` (time [s] first, then one
    column per joint [rad or m]) and one row per waypoint or sample; ``#`` starts a
    comment line. With ``joint_names`` (e.g. ``robot.joint_names``) the columns are taken
    by name in that order, so the file may order them differently, and every joint must
    be present.

    Raises:
        ConfigError: the file is missing, a header or a cell is wrong (the message gives
            the line), or a joint is missing.
    """
    import csv

    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            f"cannot read trajectory CSV {file}: {exc.strerror}", name="path", value=str(file)
        ) from exc
    rows = [
        (number, row)
        for number, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and not row[0].lstrip().startswith("#")
    ]
    if len(rows) < 3:
        raise ConfigError(
            f"trajectory CSV {file} needs a header and at least two rows, got {len(rows)} lines",
            name="path",
            value=str(file),
        )
    header = [h.strip() for h in rows[0][1]]
    if len(header) < 2 or header[0] not in ("t", "time"):
        raise ConfigError(
            f"{file}, line {rows[0][0]}: the header must be 't, <joint names...>', got {header}",
            name="header",
            value=header,
        )
    values = np.empty((len(rows) - 1, len(header)))
    for k, (number, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ConfigError(
                f"{file}, line {number}: {len(row)} values, expected {len(header)} "
                f"(as in the header {header})",
                name="row",
                value=number,
            )
        for m, cell in enumerate(row):
            try:
                values[k, m] = float(cell)
            except ValueError:
                raise ConfigError(
                    f"{file}, line {number}, column {header[m]!r}: {cell.strip()!r} is not a "
                    "number",
                    name=header[m],
                    value=cell,
                ) from None
            if not np.isfinite(values[k, m]):
                raise ConfigError(
                    f"{file}, line {number}, column {header[m]!r}: {cell.strip()!r} is not "
                    "finite; every time and joint value must be a finite number",
                    name=header[m],
                    value=cell,
                )
    lines = [number for number, _ in rows[1:]]
    times = values[:, 0]
    for k in range(1, times.size):
        if not times[k] > times[k - 1]:
            raise ConfigError(
                f"{file}, line {lines[k]}: time {times[k]:g} s is not after "
                f"{times[k - 1]:g} s (line {lines[k - 1]}); the rows' times must strictly "
                "increase (one row per time, in order)",
                name=header[0],
                value=float(times[k]),
            )
    columns = header[1:]
    if joint_names is not None:
        missing = [n for n in joint_names if n not in columns]
        if missing:
            raise ShapeError(
                f"{file} has no column for joints {missing}; its columns are {columns}, the "
                f"robot's joints {list(joint_names)}",
                name="joint_names",
                value=missing,
            )
        order = [1 + columns.index(n) for n in joint_names]
    else:
        order = list(range(1, len(header)))
    try:
        return SplineTrajectory(
            times=values[:, 0], waypoints=values[:, order], degree=degree, boundary=boundary
        )
    except ConfigError as exc:
        raise ConfigError(f"{file}: {exc}", name=exc.name, value=exc.value) from exc
