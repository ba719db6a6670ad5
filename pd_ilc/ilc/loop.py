"""The learning loop: J trials of one or many learning runs, trial j of all of them at once.

One loop, :func:`learn`: before trial j every run's law gives its gains and feedforward
(from the run's trial j-1), then trial j of all runs is simulated as one batch per plant
(:func:`~pd_ilc.sim.run_prepared`: each member with the arithmetic it gets alone), and each
run records its trial. A run that diverges stops there; the others go on. A single run is
a batch of one: :func:`run_ilc`; :func:`run_ilc_batch` is the batch that raises.

The members of a batch (:class:`LearningRun`) share the robot, the trajectory, the time
grid and the integrator, and may differ in everything else: law, disturbance, initial
state, measurement noise, saturation, plant (e.g. a payload) and the trials they resume
from.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._arguments import check_arguments
from .._validation import FloatArray, positive_int
from ..errors import ConfigError, DivergenceError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, TrajectorySamples, sample
from ..sim import (
    PreparedTrial,
    RunSettings,
    TrialResult,
    TrialSettings,
    check_grid,
    prepare_trial,
)
from ..sim.plant import Plant, check_schedules, plant_schedule, run_on_plants
from .feasible import check_rate_reaches
from .history import History, TrialRecord
from .initial import InitialFeedforward, initial_feedforward
from .laws import LearningLaw
from .provenance import run_metadata
from .step import TrialInputs, trial_inputs

__all__ = [
    "LearningOutcome",
    "LearningRun",
    "ProgressCallback",
    "learn",
    "run_ilc",
    "run_ilc_batch",
]

#: Called after each trial with (trial index, number of trials, the record).
ProgressCallback = Callable[[int, int, TrialRecord], None]


@dataclass(frozen=True)
class LearningRun:
    """One learning run of a batch: a law and what differs from the batch's settings.

    Attributes:
        law: the learning law (gains per trial, feedforward from the previous trial).
        name: case name in the history; default the law's name.
        settings: this run's own trial conditions
            (:class:`~pd_ilc.sim.settings.TrialSettings`: disturbance, initial state,
            measurement noise, torque limit, plant); a field left at None takes the value
            of the settings given to :func:`learn` for all runs.
        resume_from: trials 0 .. k-1 of an earlier, interrupted run with the same settings
            (e.g. read back by :mod:`pd_ilc.results`): kept as they are, and the run
            continues at trial k, fed by trial k-1. Every random part is seeded per trial,
            so the result equals the uninterrupted run bit for bit.
        progress: callback after each trial of this run (for progress bars; the loop
            itself never prints).
        initial_feedforward: what trial 0's feedforward starts from
            (:func:`pd_ilc.ilc.initial.initial_feedforward`): None or ``"zero"`` (the
            paper's), ``"inverse-dynamics"`` (RNEA of the nominal robot along qd), or the
            (n_steps, nv) samples [N m].
    """

    law: LearningLaw
    name: str | None = None
    settings: TrialSettings | None = None
    resume_from: Sequence[TrialRecord] = ()
    progress: ProgressCallback | None = None
    initial_feedforward: InitialFeedforward = None

    def __post_init__(self) -> None:
        check_arguments(law=self.law, resume_from=self.resume_from, trial_settings=self.settings)
        object.__setattr__(self, "resume_from", tuple(self.resume_from))


@dataclass(frozen=True)
class LearningOutcome:
    """What one run of :func:`learn` gave.

    Attributes:
        history: the completed trials (all ``n_trials`` of them when ``error`` is None;
            the trials before the one that diverged otherwise, possibly none).
        error: the divergence that stopped the run (``.trial`` is the trial index), or
            None when every trial completed.
    """

    history: History
    error: DivergenceError | None = None


def learn(
    robot: RobotModel,
    trajectory: Trajectory,
    runs: Sequence[LearningRun],
    settings: RunSettings | None = None,
    *,
    num_threads: int = 1,
    stop_at_divergence: bool = False,
    **keys: Any,
) -> list[LearningOutcome]:
    """Run ``n_trials`` trials of every learning run, trial j of all runs together.

    Args:
        robot: the nominal robot (the plant unless a run's settings say otherwise).
        trajectory: the desired motion qd(t), repeated in every trial of every run.
        runs: the learning runs (:class:`LearningRun`), at least one.
        settings: the runs' settings (:class:`~pd_ilc.sim.settings.RunSettings`: trials,
            duration, dt, integrator, and the trial conditions of the runs that do not set
            their own); default its defaults (6 trials of 5 s on a 1 ms grid, Rodas4P2).
        num_threads: threads of the C++ kernel or of Pinocchio's batched ABA (the results
            do not depend on it).
        stop_at_divergence: stop every run at the first trial in which one diverges (the
            runs keep the trials before it; fail fast, as :func:`run_ilc_batch` does);
            default False: only the diverging run stops.
        **keys: settings as keywords (e.g. ``n_trials=3``), over ``settings``.

    Returns:
        One :class:`LearningOutcome` per run, in order.

    Raises:
        ConfigError: bad settings (the message names them).
    """
    shared = RunSettings.build(settings, **keys)
    check_arguments(robot=robot, trajectory=trajectory, runs=runs)
    check_schedules(
        shared.n_trials, shared.plant, *(run.settings.plant for run in runs if run.settings)
    )
    if not runs:
        raise ConfigError("runs is empty; give at least one LearningRun", name="runs", value=0)
    threads = positive_int(num_threads, "num_threads")
    n_trials = shared.n_trials
    t = shared.grid
    grid = check_grid(t)
    nv = robot.nv
    reference = sample(trajectory, t, nv=nv)
    members = []
    need: FloatArray | None = None
    for i, run in enumerate(runs):
        if not isinstance(run, LearningRun):
            raise ConfigError(
                f"runs[{i}] must be a LearningRun, got {run!r:.80}", name="runs", value=i
            )
        run.law.check(n_trials, nv)
        rate = getattr(run.law, "max_torque_rate", None)
        if rate is not None:  # a bound no command meets is refused as a session refuses it
            if need is None:
                need = robot.inverse_dynamics_trajectory(reference.q, reference.dq, reference.ddq)
            check_rate_reaches(
                need,
                t,
                rate,
                robot.joint_names,
                fix=f"raise max_torque_rate of case {run.name or run.law.name!r}",
            )
        own = shared.with_conditions(run.settings)
        # Laws with limits on the motion refuse a qd or a start outside them (optional).
        check_motion = getattr(run.law, "check_motion", None)
        if callable(check_motion):
            check_motion(t, own.initial_state)
        members.append(
            _Member(
                name=run.name or run.law.name,
                law=run.law,
                settings=own,
                plant_of=plant_schedule(robot, own.plant),
                progress=run.progress,
                records=resumed_records(run.resume_from, n_trials, t, nv),
                initial=initial_feedforward(run.initial_feedforward, robot, reference),
                initial_kind=run.initial_feedforward,
            )
        )

    for j in range(n_trials):
        active = [m for m in members if m.error is None and len(m.records) == j]
        if not active:
            continue
        trials = [_prepare(m, j, trajectory, reference, grid, nv) for m in active]
        outcomes = run_on_plants(
            [(tr.plant, tr.prepared) for tr in trials], grid, shared.integrator, threads
        )
        failed = [isinstance(o, DivergenceError) for o in outcomes]
        for trial, outcome in zip(trials, outcomes, strict=True):
            if isinstance(outcome, DivergenceError):
                trial.member.error = _trial_error(j, trial.inputs.gains.beta, outcome)
        if stop_at_divergence and any(failed):
            break
        for trial, outcome in zip(trials, outcomes, strict=True):
            if isinstance(outcome, TrialResult):
                _record(trial, j, outcome, n_trials)

    return [
        LearningOutcome(
            history=History(
                name=m.name,
                trials=tuple(m.records),
                qd=reference.q,
                dqd=reference.dq,
                joint_names=robot.joint_names,
                metadata=run_metadata(
                    robot, trajectory, m.law, m.settings, initial=m.initial_kind
                ),
            ),
            error=m.error,
        )
        for m in members
    ]


def run_ilc(
    robot: RobotModel,
    trajectory: Trajectory,
    law: LearningLaw,
    settings: RunSettings | None = None,
    *,
    name: str | None = None,
    progress: ProgressCallback | None = None,
    resume_from: Sequence[TrialRecord] = (),
    initial_feedforward: InitialFeedforward = None,
    **keys: Any,
) -> History:
    """Run ``n_trials`` trials of ``law`` and return the history: :func:`learn` of one run.

    Args:
        robot: the plant (unless the settings name another).
        trajectory: the desired motion qd(t), repeated in every trial.
        law: the learning law (gains per trial, feedforward from the previous trial).
        settings: the run's settings (:class:`~pd_ilc.sim.settings.RunSettings`:
            ``n_trials``, ``duration`` [s], ``dt`` [s], ``integrator``, ``disturbance``,
            ``initial_state``, ``torque_limit`` [N m], ``measurement_noise``, ``plant``);
            default its defaults (6 trials of 5 s on a 1 ms grid, Rodas4P2).
        name: case name in the history; default the law's name.
        progress: optional callback after each trial.
        resume_from: trials 0 .. k-1 of an interrupted run (see
            :attr:`LearningRun.resume_from`).
        initial_feedforward: what trial 0's feedforward starts from (see
            :attr:`LearningRun.initial_feedforward`); default zero.
        **keys: settings as keywords (e.g. ``n_trials=3, torque_limit=robot.effort_limit``),
            over ``settings``.

    Returns:
        The :class:`~pd_ilc.ilc.history.History` of all trials.

    Raises:
        ConfigError: bad settings (the message names them).
        DivergenceError: a trial diverged; ``.trial`` says which.
    """
    shared = RunSettings.build(settings, **keys)
    check_arguments(robot=robot, trajectory=trajectory)
    run = LearningRun(
        law=law,
        name=name,
        resume_from=resume_from,
        progress=progress,
        initial_feedforward=initial_feedforward,
    )
    (outcome,) = learn(robot, trajectory, [run], shared)
    if outcome.error is not None:
        raise outcome.error
    return outcome.history


def run_ilc_batch(
    robot: RobotModel,
    trajectory: Trajectory,
    laws: Sequence[LearningLaw | LearningRun],
    settings: RunSettings | None = None,
    *,
    num_threads: int = 1,
    **keys: Any,
) -> list[History]:
    """Run several learning runs on one robot together; raise if one diverges.

    :func:`learn` that stops at the first divergence and raises it: each history is the
    one :func:`run_ilc` returns for that run alone (same records, same metadata).

    Args:
        robot: the plant (of the runs that do not set their own).
        trajectory: the desired motion, the same for all.
        laws: one learning law, or a :class:`LearningRun`, per run.
        settings: the runs' settings (see :func:`learn`).
        num_threads: threads of the C++ kernel or of Pinocchio's batched ABA.
        **keys: settings as keywords, over ``settings``.

    Returns:
        One :class:`~pd_ilc.ilc.history.History` per run, in order.

    Raises:
        ConfigError: bad settings.
        DivergenceError: a run's trial diverged (the first such trial; of the first run
            in order at that trial); ``.trial`` is the trial index and the message names
            the run.
    """
    shared = RunSettings.build(settings, **keys)
    check_arguments(robot=robot, trajectory=trajectory, laws=laws)
    if not laws:
        raise ConfigError("laws is empty; give at least one law", name="laws", value=0)
    runs = [law if isinstance(law, LearningRun) else LearningRun(law=law) for law in laws]
    outcomes = learn(
        robot, trajectory, runs, shared, num_threads=num_threads, stop_at_divergence=True
    )
    for e, outcome in enumerate(outcomes):
        if outcome.error is not None:
            raise DivergenceError(
                f"experiment {e} ({outcome.history.name}), {outcome.error}",
                cause=outcome.error.cause,
                time=outcome.error.time,
                trial=outcome.error.trial,
            ) from outcome.error
    return [outcome.history for outcome in outcomes]


# -- the loop -----------------------------------------------------------------------------


@dataclass
class _Member:
    """A run inside the loop: its settings resolved against the shared ones, its trials."""

    name: str
    law: LearningLaw
    settings: RunSettings
    plant_of: Callable[[int], Plant]
    progress: ProgressCallback | None
    records: list[TrialRecord]
    initial: FloatArray | None = None
    initial_kind: InitialFeedforward = None
    error: DivergenceError | None = None

    @property
    def previous(self) -> TrialResult | None:
        """The result that feeds the next trial (None before the first)."""
        return self.records[-1].result if self.records else None


@dataclass(frozen=True)
class _Trial:
    """Trial j of one member, prepared for the simulator."""

    member: _Member
    inputs: TrialInputs
    plant: Plant
    prepared: PreparedTrial


def _prepare(
    member: _Member,
    j: int,
    trajectory: Trajectory,
    reference: TrajectorySamples,
    grid: FloatArray,
    nv: int,
) -> _Trial:
    """Trial j of a member: the law's gains and feedforward, the plant, the sampled inputs.

    ``reference`` is the trajectory sampled on the grid, once per run.
    """
    inputs = trial_inputs(
        member.law, j, member.previous, reference.t.size, nv, initial=member.initial
    )
    plant = member.plant_of(j)
    prepared = prepare_trial(
        plant.robot,
        trajectory,
        grid,
        kp=inputs.gains.kp,
        kd=inputs.gains.kd,
        feedforward=inputs.feedforward,
        settings=member.settings,
        trial=j,
        reference=reference,
    )
    return _Trial(member, inputs, plant, prepared)


def _trial_error(j: int, beta: float, outcome: DivergenceError) -> DivergenceError:
    """The simulator's divergence, named with the trial and its beta."""
    error = DivergenceError(
        f"trial {j} (beta = {beta:g}): {outcome}",
        cause=outcome.cause,
        time=outcome.time,
        trial=j,
    )
    error.__cause__ = outcome
    return error


def _record(trial: _Trial, j: int, result: TrialResult, n_trials: int) -> None:
    """Append trial j to its member's records and report it."""
    record = trial.inputs.record(result)
    trial.member.records.append(record)
    if trial.member.progress is not None:
        trial.member.progress(j, n_trials, record)


def resumed_records(
    resume_from: Sequence[TrialRecord], n_trials: int, t: FloatArray, nv: int
) -> list[TrialRecord]:
    """Check the trials a run resumes from: indices 0 .. k-1, this run's grid and joints."""
    records = list(resume_from)
    if len(records) > n_trials:
        raise ConfigError(
            f"resume_from holds {len(records)} trials but the run has only {n_trials}",
            name="resume_from",
            value=len(records),
        )
    for j, record in enumerate(records):
        if not isinstance(record, TrialRecord) or record.index != j:
            raise ConfigError(
                f"resume_from[{j}] must be the TrialRecord of trial {j}, got {record!r:.80}",
                name="resume_from",
                value=j,
            )
        grid = record.result.t
        if grid.shape != t.shape or not np.array_equal(grid, t):
            raise ConfigError(
                f"trial {j} of resume_from has another time grid ({grid.size} samples) than "
                f"this run ({t.size} samples of dt over the duration); resume with the "
                "run's own duration and dt",
                name="resume_from",
                value=j,
            )
        if record.result.torque.shape != (t.size, nv):
            raise ConfigError(
                f"trial {j} of resume_from has torques of shape {record.result.torque.shape}, "
                f"expected {(t.size, nv)} for this robot",
                name="resume_from",
                value=j,
            )
    return records
