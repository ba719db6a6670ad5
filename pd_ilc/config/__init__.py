"""What to run, as data: experiments and sweeps read from TOML, the paper case, one run.

Nothing here runs a trial: :mod:`pd_ilc.runs` does, from the :class:`RunSpec` values an
:class:`Experiment` (or a sweep point) describes.
"""

from .experiment import Case, Experiment, ExperimentResult, bundled_experiment, load_experiment
from .paper import PAPER_TABLE1, PaperCase, PaperResult, paper_case, resolve_experiment
from .run_spec import LawSpec, RunProgress, RunSpec
from .sweep import Point, Sweep, load_sweep, point_run
from .toml import TomlReader, read_toml_document

__all__ = [
    "PAPER_TABLE1",
    "Case",
    "Experiment",
    "ExperimentResult",
    "LawSpec",
    "PaperCase",
    "PaperResult",
    "Point",
    "RunProgress",
    "RunSpec",
    "Sweep",
    "TomlReader",
    "bundled_experiment",
    "load_experiment",
    "load_sweep",
    "paper_case",
    "point_run",
    "read_toml_document",
    "resolve_experiment",
]
