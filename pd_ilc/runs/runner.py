"""The one runner: learning runs, stepped as one batch where they are compatible.

:func:`run_specs` takes :class:`~pd_ilc.config.run_spec.RunSpec` values (an experiment's
cases, the paper case, a comparison's laws, a sweep's points, a resumed result folder),
groups those with equal :attr:`~pd_ilc.config.run_spec.RunSpec.batch_key` and runs each group
with one call of the learning loop, :func:`pd_ilc.ilc.loop.learn` (a run alone is a batch
of one). It is the only place that decides which runs share a batch; the results do not
depend on that choice (each member is stepped with the arithmetic it gets alone).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from functools import partial

from .._arguments import check_arguments
from ..config.run_spec import RunProgress, RunSpec
from ..errors import ConfigError, DivergenceError
from ..ilc.history import History, TrialRecord
from ..ilc.loop import learn
from .stability import warn_unstable_runs

#: The runner's per-trial collector: (spec index, trial, n_trials, record).
_Collect = Callable[[int, int, int, TrialRecord], None]


@dataclass(frozen=True, eq=False)
class RunSpecOutcome:
    """What one run gave: its history, or the error it stopped with and the trials before.

    Attributes:
        spec: the run.
        history: the full history, or None if the run failed.
        records: the trials completed, in order (all of them when it did not fail).
        error: the exception the run stopped with (one of ``failures``), or None.
        wall_time: its compute time [s] (a batch's time is shared equally).
    """

    spec: RunSpec
    history: History | None
    records: tuple[TrialRecord, ...]
    error: BaseException | None
    wall_time: float

    @property
    def ok(self) -> bool:
        """The run completed."""
        return self.error is None

    def result(self) -> History:
        """The history; raises the run's error if it failed."""
        if self.error is not None:
            raise self.error
        assert self.history is not None
        return self.history


def default_threads() -> int:
    """Threads of a batch: two where the machine has them."""
    return min(2, os.cpu_count() or 1)


def run_specs(
    specs: Sequence[RunSpec],
    *,
    resume: Sequence[Sequence[TrialRecord]] | None = None,
    progress: RunProgress | None = None,
    failures: tuple[type[BaseException], ...] = (),
    num_threads: int | None = None,
) -> list[RunSpecOutcome]:
    """Run every spec; one outcome per spec, in order.

    Specs with the same batch key run as one batch. A diverging run stops at its trial
    and the others go on. A batch that raises (an error of ``failures`` other than a
    divergence, e.g. a bad input found at trial j) is run again one by one, so that only
    the failing run fails. Each trial of each run is reported to ``progress`` once. A run
    on a sampled arm whose gains fail the stability check runs, with one
    :class:`~pd_ilc.analysis.sampled_stability.UnstableGainsWarning`
    (:func:`~pd_ilc.runs.stability.warn_unstable_runs`).

    Args:
        specs: the runs.
        resume: per spec, the trials 0 .. k-1 of an interrupted run to continue from
            (:attr:`pd_ilc.ilc.loop.LearningRun.resume_from`; empty: from the start).
        progress: called after each trial with (spec index, trial, n_trials, record).
        failures: exception types that end a run as a failed outcome (``error`` set)
            instead of propagating, e.g. ``(DivergenceError,)``; with the default (none)
            the first error is raised, as :func:`pd_ilc.ilc.loop.run_ilc` raises it.
        num_threads: threads of a batch; default :func:`default_threads`.

    Returns:
        One :class:`RunSpecOutcome` per spec.

    Raises:
        ConfigError: ``resume`` does not have one entry per spec.
        Exception: a run's error that is not one of ``failures``.
    """
    check_arguments(run_specs=specs)
    if resume is not None and len(resume) != len(specs):
        raise ConfigError(
            f"resume has {len(resume)} entries for {len(specs)} runs; give one per run "
            "(an empty one for a run that starts afresh)",
            name="resume",
            value=len(resume),
        )
    resumed = [tuple(r) for r in resume] if resume is not None else [()] * len(specs)
    warn_unstable_runs(specs)
    threads = default_threads() if num_threads is None else num_threads
    reported = [0] * len(specs)  # trials of each run already passed to `progress`

    def collect(index: int, j: int, n: int, record: TrialRecord) -> None:
        if progress is not None and j >= reported[index]:
            reported[index] = j + 1
            progress(index, j, n, record)

    groups: dict[Hashable, list[int]] = {}
    for index, spec in enumerate(specs):
        groups.setdefault(spec.batch_key, []).append(index)
    outcomes: dict[int, RunSpecOutcome] = {}
    for members in groups.values():
        if len(members) == 1:
            done = {members[0]: _alone(specs, members[0], resumed, collect, threads, failures)}
        else:
            try:
                done = _learn(specs, members, resumed, collect, threads)
            except failures:  # one by one: only the failing run fails
                done = {i: _alone(specs, i, resumed, collect, threads, failures) for i in members}
        for index in members:
            outcome = done[index]
            if outcome.error is not None and not isinstance(outcome.error, failures):
                raise outcome.error
            outcomes[index] = outcome
    return [outcomes[i] for i in range(len(specs))]


def _learn(
    specs: Sequence[RunSpec],
    members: Sequence[int],
    resumed: Sequence[tuple[TrialRecord, ...]],
    collect: _Collect,
    threads: int,
) -> dict[int, RunSpecOutcome]:
    """One group as one call of the learning loop."""
    first = specs[members[0]]
    start = time.perf_counter()
    results = learn(
        first.robot,
        first.trajectory,
        [specs[i].member(resume_from=resumed[i], progress=partial(collect, i)) for i in members],
        first.settings.shared,
        num_threads=threads,
    )
    share = (time.perf_counter() - start) / len(members)
    done = {}
    for index, result in zip(members, results, strict=True):
        history = result.history
        error: DivergenceError | None = result.error
        done[index] = RunSpecOutcome(
            spec=specs[index],
            history=None if error is not None else history,
            records=history.trials,
            error=error,
            wall_time=share,
        )
    return done


def _alone(
    specs: Sequence[RunSpec],
    index: int,
    resumed: Sequence[tuple[TrialRecord, ...]],
    collect: _Collect,
    threads: int,
    failures: tuple[type[BaseException], ...],
) -> RunSpecOutcome:
    """One run as a batch of one; an error of ``failures`` is its outcome."""
    done: list[TrialRecord] = list(resumed[index])

    def keep(i: int, j: int, n: int, record: TrialRecord) -> None:
        done.append(record)
        collect(i, j, n, record)

    start = time.perf_counter()
    try:
        return _learn(specs, [index], resumed, keep, threads)[index]
    except failures as exc:
        return RunSpecOutcome(specs[index], None, tuple(done), exc, time.perf_counter() - start)


__all__ = ["RunSpecOutcome", "default_threads", "run_specs"]
