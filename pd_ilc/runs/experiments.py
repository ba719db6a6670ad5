"""Running an experiment's cases, and the paper's reference case, through the runner."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .._arguments import check_arguments
from ..config.experiment import Experiment, ExperimentResult, load_experiment
from ..config.paper import PaperCase, PaperResult, paper_case
from ..config.run_spec import RunSpec
from ..ilc.history import TrialRecord
from ..ilc.loop import ProgressCallback
from ..sim import Integrator
from .runner import run_specs


def _progress_of(callbacks: list[ProgressCallback | None]) -> Callable[..., None]:
    def report(index: int, j: int, n: int, record: TrialRecord) -> None:
        callback = callbacks[index]
        if callback is not None:
            callback(j, n, record)

    return report


def run_experiment(
    experiment: Experiment | str | Path,
    *,
    progress: Callable[[str], ProgressCallback | None] | None = None,
) -> ExperimentResult:
    """Run every case of an experiment (the cases share a batch: one robot, one grid).

    Args:
        experiment: a built experiment, or the path of its TOML file.
        progress: optional factory case name -> per-trial callback (for the CLI).

    Raises:
        DivergenceError: a case diverged (as :func:`pd_ilc.ilc.loop.run_ilc` says it).
    """
    check_arguments(experiment_source=experiment)
    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    specs = exp.runs()
    callbacks = [None if progress is None else progress(s.name) for s in specs]
    outcomes = run_specs(specs, progress=_progress_of(callbacks))
    histories = {}
    for outcome in outcomes:
        assert outcome.history is not None  # no failures are caught: errors propagate
        histories[outcome.spec.name] = outcome.history
    return ExperimentResult(experiment=exp, histories=histories)


def run_paper(
    case: PaperCase | None = None,
    *,
    integrator: Integrator | None = None,
    progress: ProgressCallback | None = None,
    progress_fixed: ProgressCallback | None = None,
) -> PaperResult:
    """Run the reference case with switched and with fixed gains.

    The two runs are stepped together as one batch (on two threads where the machine has
    them), which gives the same histories as two :func:`~pd_ilc.ilc.loop.run_ilc` calls.

    Args:
        case: the case; default :func:`pd_ilc.config.paper.paper_case` ().
        integrator: simulator settings; default the experiment file's.
        progress: per-trial callback of the switched run.
        progress_fixed: per-trial callback of the fixed run.
    """
    check_arguments(paper_case=case, integrator=integrator)
    case = case if case is not None else paper_case()
    specs: list[RunSpec] = [case.run("switched"), case.run("fixed")]
    if integrator is not None:
        specs = [spec.replace(integrator=integrator) for spec in specs]
    switched, fixed = run_specs(specs, progress=_progress_of([progress, progress_fixed]))
    assert switched.history is not None and fixed.history is not None
    return PaperResult(switched=switched.history, fixed=fixed.history)


__all__ = ["run_experiment", "run_paper"]
