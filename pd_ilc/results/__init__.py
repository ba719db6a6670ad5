"""results: result folders (crash-safe, resumable), written by one writer, and sweep tables.

- :mod:`~pd_ilc.results.writer`: :class:`ResultWriter`, the one writer (manifest with
  checksums, atomic files, resume, figures, summary); :mod:`~pd_ilc.results.folder` reads.
- :mod:`~pd_ilc.results.run_folder` (``pd-ilc run``), :mod:`~pd_ilc.results.reports`
  (``paper``, ``compare``), :mod:`~pd_ilc.results.sweep_folder` (``sweep``): each command's
  folder, through the writer.
- :mod:`~pd_ilc.results.tables`: the sweep table and its views.
- :mod:`~pd_ilc.results.identification`: identification from a folder's stored trials
  (``pd-ilc identify``).
"""

from .folder import MANIFEST, CaseState, ResultFolder, load_results, read_trials
from .identification import identify_folder
from .reports import write_comparison, write_histories, write_paper
from .run_folder import experiment_fingerprint, finish_run, run_stored, store_case
from .sweep_folder import run_sweep
from .tables import RUN_COLUMNS, final_rows, pivot, read_table, sweep_table
from .writer import FileProducer, ResultWriter, add_files, write_file

__all__ = [
    "MANIFEST",
    "RUN_COLUMNS",
    "CaseState",
    "FileProducer",
    "ResultFolder",
    "ResultWriter",
    "add_files",
    "experiment_fingerprint",
    "final_rows",
    "finish_run",
    "identify_folder",
    "load_results",
    "pivot",
    "read_table",
    "read_trials",
    "run_stored",
    "run_sweep",
    "store_case",
    "sweep_table",
    "write_comparison",
    "write_file",
    "write_histories",
    "write_paper",
]
