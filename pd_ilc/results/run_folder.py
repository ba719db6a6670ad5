"""``pd-ilc run EXPERIMENT.toml --out DIR``: an experiment into a crash-safe, resumable folder.

:func:`run_stored` writes each trial as soon as it completes (``trials/<case>/...``) and each
complete case as its History; :func:`finish_run` adds the figures and the summary. With
``resume=True`` the complete trials are read back (checksums verified) and the run continues
with the next one, fed by the last one's torque. The learning loop is deterministic given
that torque and every random part is seeded per trial (``SeedSequence([seed, j])``), so the
resumed history equals an uninterrupted one bit for bit.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .._arguments import check_arguments, check_paths
from .._files import check_case_name, package_version, sha256_file
from ..config.cases import Case
from ..config.experiment import Experiment, ExperimentResult
from ..ilc.history import History, TrialRecord
from ..ilc.loop import ProgressCallback
from ..runs.runner import run_specs
from .folder import MANIFEST
from .writer import FileProducer, ResultWriter


def experiment_fingerprint(experiment: Experiment) -> dict[str, Any]:
    """What a resumed run must share with the one that started: the inputs, by checksum.

    Args:
        experiment: the experiment (:class:`~pd_ilc.config.experiment.Experiment`).
    """
    source = Path(experiment.source) if experiment.source else None
    digest = sha256_file(source) if source is not None and source.is_file() else None
    urdf = Path(experiment.robot.urdf_path) if experiment.robot.urdf_path else None
    controller = experiment.settings.controller
    # Only when set, so that folders of runs without one keep the fingerprint they had.
    own = {} if controller is None else {"controller": controller.describe()}
    return {
        "name": experiment.name,
        "experiment_sha256": digest,
        "urdf_sha256": sha256_file(urdf) if urdf is not None and urdf.is_file() else None,
        "pd_ilc_version": package_version(),
        "robot": experiment.robot.name,
        "nv": experiment.robot.nv,
        "n_trials": experiment.settings.n_trials,
        "duration": experiment.settings.duration,
        "dt": experiment.settings.dt,
        "integrator": experiment.settings.integrator.describe(),
        "cases": {c.name: c.law.describe() for c in experiment.cases},
        **own,
    }


StoredProgress = Callable[[str], ProgressCallback | None]


def run_stored(
    experiment: Experiment,
    out: str | Path,
    *,
    resume: bool = False,
    progress: StoredProgress | None = None,
) -> tuple[ResultWriter, ExperimentResult]:
    """Run an experiment into a crash-safe result folder, or resume a killed run there.

    Each case's trials are written as they complete; a complete case is saved as its
    History (``<case>.npz`` / ``<case>.json``). The summary is left to the caller
    (:func:`finish_run`), which adds the figures first.

    Args:
        experiment: a :class:`~pd_ilc.config.experiment.Experiment`.
        out: the result folder.
        resume: continue the run in ``out`` from its last complete trial (a fresh run if
            ``out`` holds none yet); without it, ``out`` must not hold a run.
        progress: optional factory case name -> per-trial callback (trials run now only).

    Returns:
        The store and the :class:`~pd_ilc.config.experiment.ExperimentResult`.

    Raises:
        ConfigError: ``out`` holds a run and ``resume`` is False, or the run there has other
            inputs, or a case name is not a plain file name.
        HistoryFormatError: a file in ``out`` is damaged (named).
        DivergenceError: a trial diverged (the trials before it are on disk).
    """
    check_arguments(experiment=experiment)
    check_paths(out=out)
    folder = Path(out)
    fingerprint = experiment_fingerprint(experiment)
    cases = {check_case_name(c.name): experiment.settings.n_trials for c in experiment.cases}
    new_folder = not folder.exists()
    if resume and (folder / MANIFEST).exists():
        store = ResultWriter.open(folder)
        store.check_kind("run")
        store.check_fingerprint(fingerprint)
        store.remove_temporaries()
    else:
        store = ResultWriter.create(folder, fingerprint=fingerprint, cases=cases)
    histories: dict[str, History] = {}
    try:
        for case in experiment.cases:
            if store.case(case.name).complete:
                histories[case.name] = store.history(case.name)
                continue
            done = store.trials(case.name)
            histories[case.name] = store_case(store, experiment, case, done, progress)
    except BaseException:
        store.release()
        if not store.files:  # refused in its first trial: leave no manifest-only folder
            _remove_empty_run(store.root, remove_folder=new_folder)
        raise
    return store, ExperimentResult(experiment=experiment, histories=histories)


def _remove_empty_run(folder: Path, *, remove_folder: bool) -> None:
    """Remove the manifest of a run that wrote nothing (and the folder, if it made it)."""
    with contextlib.suppress(OSError):  # a read-only folder: the error that ended the run tells
        (folder / MANIFEST).unlink(missing_ok=True)
    if remove_folder:
        with contextlib.suppress(OSError):  # not empty: something else is in it
            folder.rmdir()


def store_case(
    store: ResultWriter,
    experiment: Experiment,
    case: Case,
    done: Sequence[TrialRecord],
    progress: StoredProgress | None,
) -> History:
    """Run one case from ``done`` on, writing each trial, then save its History.

    The case runs through :func:`pd_ilc.runs.runner.run_specs` (its
    :meth:`~pd_ilc.config.experiment.Experiment.run_of`), resumed from ``done``.
    """
    name = case.name
    shown = None if progress is None else progress(name)

    def on_trial(j: int, n: int, record: TrialRecord) -> None:
        store.write_trial(name, record)
        if shown is not None:
            shown(j, n, record)

    (outcome,) = run_specs(
        [experiment.run_of(case)],
        resume=[tuple(done)],
        progress=lambda i, j, n, record: on_trial(j, n, record),
    )
    history = outcome.result()
    store.write_history(history)
    return history


def finish_run(
    writer: ResultWriter, result: ExperimentResult, *, figures: FileProducer | None = None
) -> list[Path]:
    """Add a finished run's figures and its ``summary.json``; mark the folder complete.

    Args:
        writer: the folder :func:`run_stored` returned.
        result: the :class:`~pd_ilc.config.experiment.ExperimentResult` it returned.
        figures: ``figures(folder)`` writes the figures into ``folder`` and returns their
            paths (e.g. ``lambda d: save_experiment_figures(result, d)``).

    Returns:
        The figures' paths in the result folder.
    """
    written = [] if figures is None else writer.write_files(figures)
    writer.finish(result.summary())
    return written


__all__ = ["StoredProgress", "experiment_fingerprint", "finish_run", "run_stored", "store_case"]
