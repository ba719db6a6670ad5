"""The folders of ``pd-ilc paper --out`` and ``pd-ilc compare --out``, through the one writer.

A paper folder holds the two histories (``switched.npz/.json``, ``fixed.npz/.json``, which
``pd-ilc play`` / ``export-html`` and :func:`~pd_ilc.results.folder.load_results` read),
Figures 2-7 and ``summary.json``. A comparison folder holds ``comparison.csv`` (long),
``comparison_summary.csv`` (wide), ``comparison.md``, the figures and ``comparison.json``
(its summary). Both have a manifest with every file's checksum; running the command again
into the same folder replaces the previous result of the same kind.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .._files import package_version
from ..config.paper import PaperResult
from ..ilc.history import History
from ..runs.compare import Comparison
from .writer import FileProducer, ResultWriter


def write_histories(
    out: str | Path,
    histories: Sequence[History],
    summary: Mapping[str, Any],
    *,
    kind: str,
    figures: FileProducer | None = None,
) -> tuple[ResultWriter, list[Path]]:
    """Write complete histories, their figures and ``summary.json``, replacing a previous run.

    Args:
        out: the result folder.
        histories: the cases, each saved as ``<name>.npz`` / ``<name>.json``.
        summary: JSON-able summary, written last.
        kind: the folder's kind (``"paper"``).
        figures: ``figures(folder)`` writes the figures into ``folder``, returns their paths.

    Returns:
        The writer and the figures' paths.
    """
    writer = ResultWriter.create(
        out,
        kind=kind,
        fingerprint=_fingerprint(kind, histories),
        cases={h.name: h.n_trials for h in histories},
        replace=True,
    )
    for history in histories:
        writer.write_history(history)
    written = [] if figures is None else writer.write_files(figures)
    writer.finish(summary)
    return writer, written


def write_paper(
    result: PaperResult, out: str | Path, *, figures: FileProducer | None = None
) -> list[Path]:
    """Write a :class:`~pd_ilc.config.paper.PaperResult` into ``out``; return the figures' paths.

    Args:
        result: the paper run (``switched`` and ``fixed`` histories, ``summary()``).
        out: the result folder (created; a previous paper folder there is replaced).
        figures: ``figures(folder)`` writes Figures 2-7 into ``folder`` and returns their
            paths (e.g. ``lambda d: save_paper_figures(result, d)``).

    Raises:
        ConfigError: ``out`` holds a result of another kind (a run, a comparison, a sweep).
    """
    _, written = write_histories(
        out, [result.switched, result.fixed], result.summary(), kind="paper", figures=figures
    )
    return written


def write_comparison(
    result: Comparison, out: str | Path, *, figures: FileProducer | None = None
) -> list[Path]:
    """Write a :class:`~pd_ilc.runs.compare.Comparison`'s tables into ``out``.

    Args:
        result: the comparison.
        out: the result folder (created; a previous comparison folder there is replaced).
        figures: ``figures(folder)`` writes the comparison figures into ``folder`` and
            returns their paths (e.g. ``lambda d: save_comparison_figures(result, d)``).

    Returns:
        The figures' paths.

    Raises:
        ConfigError: ``out`` holds a result of another kind (a run, a paper run, a sweep).
    """
    writer = ResultWriter.create(
        out,
        kind="compare",
        fingerprint={
            "case": result.case,
            "laws": list(result.laws),
            "scenarios": list(result.scenario_names),
            "n_trials": result.n_trials,
            "pd_ilc_version": package_version(),
        },
        replace=True,
    )
    writer.write_text("comparison.csv", result.to_csv())
    writer.write_text("comparison_summary.csv", result.to_csv(long=False))
    writer.write_text("comparison.md", result.to_markdown())
    written = [] if figures is None else writer.write_files(figures)
    writer.finish(result.summary(), name="comparison.json")
    return written


def _fingerprint(kind: str, histories: Sequence[History]) -> dict[str, Any]:
    return {
        "kind": kind,
        "cases": [h.name for h in histories],
        "n_trials": {h.name: h.n_trials for h in histories},
        "pd_ilc_version": package_version(),
    }


__all__ = ["write_comparison", "write_histories", "write_paper"]
