"""A trial's log as a CSV file or as arrays: :class:`TrialLog`, read and written.

Internal to :mod:`pd_ilc.session.recorded`, which documents the format and re-exports these.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_paths
from .._validation import FloatArray, frozen
from ..errors import ConfigError

#: The quantities of a log, their column prefixes and units.
_QUANTITIES = (("q", "rad"), ("dq", "rad/s"), ("tau", "N m"))


@dataclass(frozen=True)
class TrialLog:
    """A trial's log as read (time order as logged, columns in the robot's joint order).

    Attributes:
        t: (m,) time from the trial's start [s].
        q: (m, nv) joint angles [rad].
        dq: (m, nv) joint speeds [rad/s].
        tau: (m, nv) applied torque [N m].
        trial: the ``# trial = j`` header, or None (arrays given without one).
        command: the ``# command = <sha256>`` header, or None.
        lines: (m,) the file line of each row, or None (arrays: rows are "samples").
        source: the file, or "" for arrays.
        stamps: (m,) a bag's stamp of each row [ns, the bag's clock], or None.
        topic: a bag's topic the rows came from ("" for a file or arrays).
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    tau: FloatArray
    trial: int | None = None
    command: str | None = None
    lines: tuple[int, ...] | None = None
    source: str = ""
    stamps: tuple[int, ...] | None = None
    topic: str = ""

    def where(self, k: int) -> str:
        """Row ``k`` for a message: ``"log.csv, line 12"``, ``"sample 10"`` or a bag's stamp."""
        if self.stamps is not None:
            seconds, ns = divmod(self.stamps[k], 10**9)
            return f"{self.source}, topic {self.topic} at stamp {seconds}.{ns:09d} s"
        if self.lines is None:
            return f"sample {k}"
        return f"{self.source}, line {self.lines[k]}"


def log_columns(joint_names: Sequence[str]) -> list[str]:
    """The header of a log: ``t``, then ``q_<joint>``, ``dq_<joint>``, ``tau_<joint>``."""
    return ["t"] + [f"{p}_{name}" for p, _ in _QUANTITIES for name in joint_names]


def log_csv(
    t: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    tau: ArrayLike,
    joint_names: Sequence[str],
    *,
    trial: int,
    command: str,
) -> str:
    """A log as CSV text (the format above); values with 17 significant digits."""
    arrays = [np.asarray(a, dtype=np.float64) for a in (q, dq, tau)]
    table = np.column_stack([np.asarray(t, dtype=np.float64), *arrays])
    lines = ["# pd-ilc log", f"# trial = {int(trial)}", f"# command = {command}"]
    lines.append(", ".join(log_columns(joint_names)))
    lines.extend(",".join(repr(x) for x in row) for row in table.tolist())
    return "\n".join(lines) + "\n"


def read_log(path: str | Path, joint_names: Sequence[str]) -> TrialLog:
    """Read a log file (columns by name; checked for cells, header and columns).

    Args:
        path: the CSV file.
        joint_names: the robot's joints; the log's columns are taken in this order.

    The file is UTF-8 text, with or without a byte-order mark (spreadsheet programs add
    one), with LF or CRLF line endings.

    Raises:
        ConfigError: unreadable file, an empty or binary file (not UTF-8 text, or a NUL
            byte), a line longer than :data:`MAX_LINE` characters, a bad header, a missing,
            extra or misnamed column, a row of the wrong length, a non-numeric or
            non-finite cell (line and column named).
    """
    check_paths(path=path)
    file = Path(path)
    text = _log_text(file)
    headers: dict[str, tuple[int, str]] = {}
    rows: list[tuple[int, list[str]]] = []
    for number, row in _csv_rows(text, file):
        if not row or not "".join(row).strip():
            continue
        first = row[0].strip()
        if first.startswith("#"):
            key, eq, value = ",".join(row).lstrip("# ").partition("=")
            if eq:
                headers[key.strip().lower()] = (number, value.strip())
            continue
        rows.append((number, [cell.strip() for cell in row]))
    if not rows:
        raise ConfigError(
            f"{file} holds no header row; a log starts with the command's '# trial = j' and "
            f"'# command = ...' lines, then the header {', '.join(log_columns(joint_names))}",
            name="log",
            value=str(file),
        )
    (header_line, header), body = rows[0], rows[1:]
    order = _column_order(header, joint_names, f"{file}, line {header_line}")
    if not body:
        raise ConfigError(
            f"{file} has a header but no data rows; log the whole trial", name="log", value=0
        )
    width = len(header)
    for number, row in body:
        if len(row) != width:
            raise ConfigError(
                f"{file}, line {number}: {len(row)} values, expected {width} (as in the "
                f"header, line {header_line}); every row needs t and each joint's q, dq, tau",
                name="row",
                value=number,
            )
    values = _parse_cells(body, header, str(file))
    table = values[:, order]
    nv = len(joint_names)
    return TrialLog(
        t=frozen(table[:, 0].copy()),
        q=frozen(table[:, 1 : 1 + nv].copy()),
        dq=frozen(table[:, 1 + nv : 1 + 2 * nv].copy()),
        tau=frozen(table[:, 1 + 2 * nv :].copy()),
        trial=_header_int(headers, "trial", file),
        command=headers["command"][1] if "command" in headers else None,
        lines=tuple(number for number, _ in body),
        source=str(file),
    )


def log_from_arrays(
    t: ArrayLike,
    q: ArrayLike,
    dq: ArrayLike,
    tau: ArrayLike,
    nv: int,
    *,
    trial: int | None = None,
    command: str | None = None,
) -> TrialLog:
    """A log given as arrays (``session.record(t, q, dq, tau)``), shapes and cells checked.

    Raises:
        ConfigError: an array of the wrong shape, or a non-numeric or non-finite value
            (its sample and joint named).
    """
    time = _array(t, "t")
    if time.ndim != 1 or time.size < 2:
        raise ConfigError(
            f"t must be a 1-D array of at least two times [s], got shape {time.shape}",
            name="t",
            value=time.shape,
        )
    arrays = {}
    for name, value in (("q", q), ("dq", dq), ("tau", tau)):
        array = _array(value, name)
        if array.shape != (time.size, nv):
            raise ConfigError(
                f"{name} has shape {array.shape}, expected {(time.size, nv)} (one row per "
                f"time of t, one column per joint in the robot's order)",
                name=name,
                value=array.shape,
            )
        arrays[name] = array
    for name, array in (("t", time[:, None]), *arrays.items()):
        bad = np.argwhere(~np.isfinite(array))
        if bad.size:
            k, i = bad[0]
            joint = "" if name == "t" else f", joint {i}"
            raise ConfigError(
                f"sample {k}{joint}: {name} is {array[k, i]}; a log holds finite numbers only "
                "(drop or repair the sample)",
                name=name,
                value=int(k),
            )
    return TrialLog(
        t=frozen(time.copy()),
        q=frozen(arrays["q"].copy()),
        dq=frozen(arrays["dq"].copy()),
        tau=frozen(arrays["tau"].copy()),
        trial=trial,
        command=command,
    )


# -- parsing ------------------------------------------------------------------------------

#: Longest line of a log [characters]: a row holds 1 + 3 nv numbers of at most ~25
#: characters, so a longer line is no log row (a file of another kind, or a lost newline).
MAX_LINE = 65_536


def _log_text(file: Path) -> str:
    """The log's text: UTF-8 (a byte-order mark dropped), checked to be a text file."""
    try:
        data = file.read_bytes()
    except OSError as exc:
        raise ConfigError(
            f"cannot read the log {file}: {exc.strerror}", name="log", value=str(file)
        ) from None
    if not data.strip():
        raise ConfigError(
            f"{file}, line 1: the log is empty ({len(data)} bytes); a log holds the command's "
            "'# trial = j' and '# command = ...' lines, a header and one row per sample: log "
            "the trial again",
            name="log",
            value=str(file),
        )
    try:
        text = data.decode("utf-8-sig")  # spreadsheet programs write a byte-order mark
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"{file}, line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 text; a log is "
            "a CSV text file (is this a binary file, or text in another encoding? save it "
            "as UTF-8)",
            name="log",
            value=line,
        ) from None
    nul = text.find("\0")
    if nul >= 0:
        line = text.count("\n", 0, nul) + 1
        raise ConfigError(
            f"{file}, line {line}: a NUL byte; a log is a CSV text file, this looks like a "
            "binary file",
            name="log",
            value=line,
        )
    return text


def _csv_rows(text: str, file: Path) -> Iterator[tuple[int, list[str]]]:
    """The CSV rows of ``text`` with their line numbers; an over-long line is refused."""
    lines = text.split("\n")  # LF or CRLF (the CR is dropped below); no other breaks
    for number, line in enumerate(lines, start=1):
        if len(line) > MAX_LINE:
            raise ConfigError(
                f"{file}, line {number}: a line of {len(line):,} characters, longer than the "
                f"{MAX_LINE:,} a log row takes (t and q, dq, tau of each joint); is this a "
                "log? (a lost line break, or a file of another kind)",
                name="log",
                value=number,
            )
    reader = csv.reader(line.removesuffix("\r") for line in lines)
    try:
        for row in reader:
            yield reader.line_num, row
    except csv.Error as exc:
        raise ConfigError(
            f"{file}, line {reader.line_num}: not a CSV row ({exc}); a log holds numbers "
            "separated by commas",
            name="log",
            value=reader.line_num,
        ) from None


def _column_order(header: list[str], joint_names: Sequence[str], where: str) -> list[int]:
    """Indices of t, q_*, dq_*, tau_* (robot order) in ``header``; refuse other columns."""
    expected = log_columns(joint_names)
    seen: dict[str, int] = {}
    for m, name in enumerate(header):
        if name in seen:
            raise ConfigError(
                f"{where}: column {name!r} appears twice; each column once",
                name="header",
                value=name,
            )
        seen[name] = m
    missing = [c for c in expected if c not in seen]
    extra = [c for c in header if c not in expected]
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"no column {missing}")
        if extra:
            parts.append(f"unknown column {extra}")
        raise ConfigError(
            f"{where}: the header has {' and '.join(parts)}; the robot's joints are "
            f"{list(joint_names)} and a log has exactly the columns {', '.join(expected)} "
            "(any order: columns are taken by name)",
            name="header",
            value=missing or extra,
        )
    return [seen[c] for c in expected]


def _parse_cells(body: list[tuple[int, list[str]]], header: list[str], file: str) -> FloatArray:
    """The data rows as floats; the first bad cell named by line and column."""
    try:
        values = np.array([row for _, row in body], dtype=np.float64)
    except ValueError:
        for number, row in body:
            for m, cell in enumerate(row):
                try:
                    float(cell)
                except ValueError:
                    raise ConfigError(
                        f"{file}, line {number}, column {header[m]!r}: {cell!r} is not a "
                        "number; a log holds numbers only (units in the header comment)",
                        name=header[m],
                        value=cell,
                    ) from None
        raise
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        k, m = bad[0]
        number = body[k][0]
        raise ConfigError(
            f"{file}, line {number}, column {header[m]!r}: {body[k][1][m]!r} is not a finite "
            "number (a sensor dropout?); repair or drop the row (a dropped row is "
            "interpolated over)",
            name=header[m],
            value=number,
        )
    return values


def _header_int(headers: dict[str, tuple[int, str]], key: str, file: Path) -> int | None:
    if key not in headers:
        return None
    number, value = headers[key]
    try:
        return int(value)
    except ValueError:
        raise ConfigError(
            f"{file}, line {number}: '# {key} = {value}' is not a trial number; copy the "
            "command's header line",
            name=key,
            value=value,
        ) from None


def _array(value: ArrayLike, name: str) -> FloatArray:
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be an array of numbers, got {type(value).__name__}",
            name=name,
            value=None,
        ) from None


__all__ = ["TrialLog", "log_columns", "log_csv", "log_from_arrays", "read_log"]
