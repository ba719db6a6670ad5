"""results: result folders (crash-safe, resumable) and the sweep tables."""

from .sweep_folder import run_sweep
from .tables import RUN_COLUMNS, final_rows, pivot, read_table, sweep_table

__all__ = ["RUN_COLUMNS", "final_rows", "pivot", "read_table", "run_sweep", "sweep_table"]
