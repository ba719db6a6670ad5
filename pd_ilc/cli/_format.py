"""What the commands share: argparse types, report files, progress lines, the tables."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

# -- argparse types (they reject a bad value by name) -----------------------------------------


def _number(text: str, convert: Callable[[str], Any], ok: Callable[[Any], bool], what: str) -> Any:
    try:
        value = convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return int(_number(text, int, lambda v: v >= 1, "a positive integer"))


def positive_float(text: str) -> float:
    """A number > 0."""
    return float(_number(text, float, lambda v: v > 0, "a positive number"))


def nonnegative_int(text: str) -> int:
    """A trial index >= 0."""
    return int(_number(text, int, lambda v: v >= 0, "a trial index >= 0"))


def csv_names(text: str) -> list[str]:
    """A comma-separated list of names (at least one)."""
    names = [x.strip() for x in text.split(",") if x.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of names, got {text!r}")
    return names


class OutputPathError(Exception):
    """An output path refused while the command line is parsed.

    Not a ``ValueError``, so argparse lets it through: :func:`pd_ilc.cli.main.main` prints
    it as one line ``pd-ilc <command>: error: ...`` and exits with status 2 (argparse would
    add its usage text).
    """


def _output(option: str, *, folder: bool) -> Callable[[str], Path]:
    def convert(text: str) -> Path:
        from .._files import check_output_path
        from ..errors import ConfigError

        try:
            return check_output_path(text, folder=folder, what=option)
        except ConfigError as exc:
            raise OutputPathError(str(exc)) from None

    convert.__name__ = "output folder" if folder else "output file"
    return convert


def output_folder(option: str = "--out") -> Callable[[str], Path]:
    """The argparse type of an output folder (``--out``): checked before anything runs.

    Args:
        option: the option's name, for the message.
    """
    return _output(option, folder=True)


def output_file(option: str) -> Callable[[str], Path]:
    """The argparse type of an output file (``--json``, ``--plot``, an ``.html`` page)."""
    return _output(option, folder=False)


def add_no_figures(parser: argparse.ArgumentParser) -> None:
    """The ``--no-figures`` switch of the commands that write figures into ``--out``."""
    parser.add_argument(
        "--no-figures",
        dest="figures",
        action="store_false",
        help="write the data only (no PNG figures: faster)",
    )


def write_report(
    args: argparse.Namespace, report: Any, save_figure: Callable[[Path], object]
) -> None:
    """Write ``--json`` (``report`` as JSON) and ``--plot`` (``save_figure(path)``) if given.

    Each file is written atomically (:func:`pd_ilc.results.write_file`) and its path printed.
    """
    from ..results import write_file

    if args.json is not None:
        text = json.dumps(report, indent=2)
        write_file(args.json, lambda path: path.write_text(text, encoding="utf-8"))
        print(f"wrote {args.json}")
    if args.plot is not None:
        write_file(args.plot, save_figure)
        print(f"wrote {args.plot}")


# -- progress and tables ----------------------------------------------------------------------
#: The width the terminal tables keep to [characters].
TABLE_WIDTH = 100


def trial_line(label: str, j: int, n: int, record: Any, extra: str = "") -> str:
    """One progress line: trial j of 0 .. n-1, beta, max |e| and the worst joint.

    Trials count from 0, as in the paper, the tables, the JSON files and the figures.
    """
    err = record.metrics.max_abs_error
    worst = int(err.argmax())
    return (
        f"[{label}] trial {j} of 0-{n - 1} (beta {record.beta:g}) "
        f"max|e| = {err[worst]:.3g} rad (joint {worst}){extra}"
    )


class Progress:
    """Per-trial progress on stderr: a bar on a terminal, else lines with elapsed time and ETA.

    ``PD_ILC_PROGRESS`` = ``auto`` | ``bar`` | ``lines`` | ``none`` chooses
    (:mod:`pd_ilc.cli._progress`).

    The ETA counts only the trials run by this process: after ``--resume`` the trials read
    from disk are not in the rate.
    """

    def __init__(self, label: str, total_runs: int = 1) -> None:
        self.label = label
        self.start = time.perf_counter()
        self.total_runs = total_runs
        self._first: int | None = None
        self._task: int | None = None

    def __call__(self, j: int, n: int, record: Any) -> None:
        from . import _progress

        if _progress.mode() == "none":
            return
        if _progress.bar_available():  # a terminal: one bar per run (rich)
            bars = _progress.bars()
            if self._task is None:  # a resumed run starts at the trial it resumes from
                self._task = bars.add(self.label, total=n, completed=j)
            bars.update(self._task, j + 1, _progress.status_of(record))
            return
        if self._first is None:
            self._first = j
        elapsed = time.perf_counter() - self.start
        eta = elapsed / (j - self._first + 1) * (n - j - 1)
        extra = f"   {elapsed:5.1f} s elapsed, ~{eta:4.1f} s left"
        print(trial_line(self.label, j, n, record, extra), file=sys.stderr, flush=True)


def _per_joint_table(hist: Any) -> list[str]:
    names = hist.joint_names
    head = " | ".join(
        [f"max|e| {n} [rad]" for n in names] + [f"max|e'| {n} [rad/s]" for n in names]
    )
    lines = [f"{'trial':>5} | {'beta':>5} | {head}"]
    for tr in hist.trials:
        m = tr.metrics
        cells = [
            f"{x:>{len(f'max|e| {n} [rad]')}.3e}"
            for x, n in zip(m.max_abs_error, names, strict=True)
        ]
        cells += [
            f"{x:>{len(f'max|e| {n} [rad/s]') + 1}.3e}"
            for x, n in zip(m.max_abs_velocity_error, names, strict=True)
        ]
        lines.append(f"{tr.index:>5} | {tr.beta:>5g} | " + " | ".join(cells))
    return lines


def _worst_joint_table(hist: Any) -> list[str]:
    names = hist.joint_names
    width = min(max(len("worst joint"), *(len(n) for n in names)), 24)
    velocity = "max|e'| [rad/s]"
    lines = [
        f"{'trial':>5} | {'beta':>5} | {'max|e| [rad]':>12} | {'worst joint':<{width}} | "
        f"{velocity:>15} | {'worst joint':<{width}}"
    ]
    for tr in hist.trials:
        m = tr.metrics
        i, k = int(m.max_abs_error.argmax()), int(m.max_abs_velocity_error.argmax())
        lines.append(
            f"{tr.index:>5} | {tr.beta:>5g} | {m.max_abs_error[i]:>12.3e} | "
            f"{names[i][:width]:<{width}} | {m.max_abs_velocity_error[k]:>15.3e} | "
            f"{names[k][:width]:<{width}}"
        )
    return lines


def trial_table(histories: Sequence[Any]) -> str:
    """Per case, one line per trial: beta and max |e|, max |e'|.

    Per joint where that fits in :data:`TABLE_WIDTH` columns (the paper's arm); otherwise
    the largest over the joints and the worst joint's name (the per-joint values are in
    the written files: ``summary.json`` and the histories).
    """
    lines = []
    for hist in histories:
        table = _per_joint_table(hist)
        if max(len(line) for line in table) > TABLE_WIDTH:
            table = _worst_joint_table(hist)
        lines += [f"\n{hist.name}", *table]
    return "\n".join(lines)


#: A joint at its torque limit for more than this share of a trial is reported.
SATURATED_SHARE = 0.5


def saturation_lines(histories: Sequence[Any], share: float = SATURATED_SHARE) -> list[str]:
    """A warning per case whose torque limit held a joint for most of a trial.

    The run is valid, but its errors then say more about the limit than about the law.
    """
    import numpy as np  # the histories hold NumPy arrays already

    lines = []
    for hist in histories:
        saturation = hist.saturation
        if saturation is None or not np.any(saturation > share):
            continue
        j, i = np.unravel_index(int(np.argmax(saturation)), saturation.shape)
        limit = float(np.asarray(hist.metadata["torque_limit"])[i])
        trials = [int(k) for k in np.flatnonzero((saturation > share).any(axis=1))]
        lines.append(
            f"warning: {hist.name}: joint {hist.joint_names[i]} is at its torque limit "
            f"({limit:g} N m) for {saturation[j, i]:.0%} of trial {j} (trials over "
            f"{share:.0%}: {', '.join(map(str, trials))}); the arm cannot follow the "
            "trajectory with this limit: raise torque_limit or slow the trajectory"
        )
    return lines


#: Table 1's rows: law key -> the method's name in ``pd-ilc paper``'s table.
TABLE1_METHODS = {"fixed": "traditional (fixed)", "switched": "ILC, gain switching"}


def table1_text(table: Mapping[str, Mapping[str, float]], *, compact: bool = False) -> str:
    """The paper's Table 1 as pd-ilc reproduces it, beside the values the paper prints.

    Args:
        table: law (``"fixed"``, ``"switched"``) -> ``{"position_error": [rad],
            "velocity_error": [rad/s]}`` at trial j = 1 (``PaperResult.table1()``,
            ``Comparison.table1()``).
        compact: the two-line form ``pd-ilc compare`` prints under its tables (the
            repeatable scenario), instead of ``pd-ilc paper``'s table with a header.

    Returns:
        The lines, starting with a blank line and the title.
    """
    from ..config.paper import PAPER_TABLE1

    rows = [(key, label, table[key], PAPER_TABLE1[key]) for key, label in TABLE1_METHODS.items()]
    if compact:
        lines = ["", "Table 1 pair (repeatable scenario, trial j = 1, max over joints):"]
        lines += [
            f"  {key:<9} {ours['position_error']:.4f} rad  "
            f"{ours['velocity_error']:.4f} rad/s   (paper prints "
            f"{theirs['position_error']:.2f} / {theirs['velocity_error']:.2f})"
            for key, _, ours, theirs in rows
        ]
        return "\n".join(lines)
    lines = ["", "Table 1 (trial j = 1, max over joints):"]
    lines.append(f"{'method':<22} {'position [rad]':>15} {'velocity [rad/s]':>17}   paper prints")
    lines += [
        f"{label:<22} {ours['position_error']:>15.4f} {ours['velocity_error']:>17.4f}   "
        f"{theirs['position_error']:.2f} / {theirs['velocity_error']:.2f}"
        for _, label, ours, theirs in rows
    ]
    return "\n".join(lines)


def print_written(out: Any, what: str, figures: Sequence[Any]) -> None:
    """The closing lines of ``run`` and ``paper``: the summary, the histories, the figures."""
    print(f"\nwrote {out / 'summary.json'}, {what} (.npz + .json), {len(figures)} figures:")
    for path in figures:
        print(f"  {path}")


def print_controller(controller: Any) -> None:
    """Say which loop the certificate is of, where the arm's controller is sampled."""
    if controller is not None and controller.sampled:
        print(
            f"on the lifted model of the sampled joint loop: {controller.frequency:g} Hz, "
            f"zero-order hold, delay {controller.delay} tick(s)"
        )
