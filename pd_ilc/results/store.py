"""Crash-safe result folders: the names of pd-ilc 0.1's ``store`` module, kept here.

The folder is read by :mod:`pd_ilc.results.folder`, written by the one writer
:mod:`pd_ilc.results.writer` (``ResultStore`` is :class:`~pd_ilc.results.writer.ResultWriter`)
and filled by ``pd-ilc run --out`` through :mod:`pd_ilc.results.run_folder`.
"""

from __future__ import annotations

from .folder import FORMAT, FORMAT_VERSION, MANIFEST, CaseState, load_results, read_trials
from .run_folder import StoredProgress, experiment_fingerprint, run_stored, store_case
from .writer import ResultWriter

#: The result folder writer under its pd-ilc 0.1 name.
ResultStore = ResultWriter

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MANIFEST",
    "CaseState",
    "ResultStore",
    "StoredProgress",
    "experiment_fingerprint",
    "load_results",
    "read_trials",
    "run_stored",
    "store_case",
]
