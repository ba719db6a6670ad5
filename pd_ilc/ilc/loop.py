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

from .._validation import FloatArray, check_arguments, frozen, positive_float, positive_int
from ..errors import ConfigError, DivergenceError
from ..model.disturbance import Disturbance, NoDisturbance, for_trial
from ..model.noise import MeasurementNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, TrajectorySamples, sample
from ..sim import (
    Integrator,
    PreparedTrial,
    TrialResult,
    check_grid,
    prepare_trial,
    time_grid,
)
from ..sim.integrators import as_integrator
from ..sim.plant import Plant, PlantSchedule, check_schedules, plant_schedule, run_on_plants
from ._inputs import describe, resumed_records, run_metadata
from .history import History, TrialRecord
from .laws import LearningLaw, TrialGains
from .laws.base import check_law

__all__ = [
    "LearningOutcome",
    "LearningRun",
    "ProgressCallback",
    "describe",
    "learn",
    "run_ilc",
    "run_ilc_batch",
]

#: Called after each trial with (trial index, number of trials, the record).
ProgressCallback = Callable[[int, int, TrialRecord], None]


@dataclass(frozen=True)
class LearningRun:
    """One learning run of a batch: a law and what differs from the batch's shared settings.

    Fields left at None take the value given to :func:`learn` for all runs.

    Attributes:
        law: the learning law (gains per trial, feedforward from the previous trial).
        name: case name in the history; default the law's name.
        disturbance: Ta(t); one with a ``for_trial(j)`` method (e.g.
            :class:`~pd_ilc.model.disturbance.RandomDisturbance`) acts with its own
            realisation in each trial (non-repeatable), any other is the same in every trial.
        initial_state: (q0, dq0), each (nv,), the same in every trial; default on the
            trajectory (the paper's assumption 2).
        measurement_noise: noise on the q, q' the controller sees, per trial.
        torque_limit: (nv,) saturation of the applied torque [N m].
        plant: what runs the trials when it is not pd-ilc's simulator on the nominal
            robot: a RobotModel (a model error, a payload), another engine
            (:class:`~pd_ilc.sim.plant.Plant`, e.g.
            :class:`~pd_ilc.sim.mujoco.MujocoPlant`), or a function of the trial index
            giving either (a payload that changes between trials), with the nominal
            robot's degrees of freedom.
        resume_from: trials 0 .. k-1 of an earlier, interrupted run with the same settings
            (e.g. read back by :mod:`pd_ilc.results`): kept as they are, and the run
            continues at trial k, fed by trial k-1. Every random part is seeded per trial,
            so the result equals the uninterrupted run bit for bit.
        progress: callback after each trial of this run (for progress bars; the loop
            itself never prints).
    """

    law: LearningLaw
    name: str | None = None
    disturbance: Disturbance | None = None
    initial_state: tuple[Any, Any] | None = None
    measurement_noise: MeasurementNoise | None = None
    torque_limit: Any = None
    plant: PlantSchedule | None = None
    resume_from: Sequence[TrialRecord] = ()
    progress: ProgressCallback | None = None

    def __post_init__(self) -> None:
        check_arguments(law=self.law, plant=self.plant, resume_from=self.resume_from)
        check_law(self.law)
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
    *,
    n_trials: int = 6,
    duration: float = 5.0,
    dt: float = 1e-3,
    disturbance: Disturbance | None = None,
    initial_state: tuple[Any, Any] | None = None,
    integrator: Integrator | None = None,
    measurement_noise: MeasurementNoise | None = None,
    torque_limit: Any = None,
    plant: PlantSchedule | None = None,
    num_threads: int = 1,
    stop_at_divergence: bool = False,
) -> list[LearningOutcome]:
    """Run ``n_trials`` trials of every learning run, trial j of all runs together.

    Args:
        robot: the nominal robot (the plant unless a run or ``plant`` says otherwise).
        trajectory: the desired motion qd(t), repeated in every trial of every run.
        runs: the learning runs (:class:`LearningRun`), at least one.
        n_trials: number of trials J; trials are j = 0 .. J-1 (the paper's six: 0..5).
        duration: trial length tf [s].
        dt: output grid step [s] (the feedforward is stored and replayed on it).
        disturbance: Ta(t) of the runs that do not set their own; default none.
        initial_state: (q0, dq0) of the runs that do not set their own.
        integrator: simulator settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        measurement_noise: noise of the runs that do not set their own.
        torque_limit: (nv,) saturation [N m] of the runs that do not set their own.
        plant: the plant of the runs that do not set their own (see
            :attr:`LearningRun.plant`); default ``robot``.
        num_threads: threads of the C++ kernel or of Pinocchio's batched ABA (the results
            do not depend on it).
        stop_at_divergence: stop every run at the first trial in which one diverges (the
            runs keep the trials before it; fail fast, as :func:`run_ilc_batch` does);
            default False: only the diverging run stops.

    Returns:
        One :class:`LearningOutcome` per run, in order.

    Raises:
        ConfigError: bad settings (the message names them).
    """
    check_arguments(
        robot=robot, trajectory=trajectory, runs=runs, plant=plant, integrator=integrator
    )
    check_schedules(n_trials, plant, *(run.plant for run in runs))
    if not runs:
        raise ConfigError("runs is empty; give at least one LearningRun", name="runs", value=0)
    n_trials = positive_int(n_trials, "n_trials")
    threads = positive_int(num_threads, "num_threads")
    positive_float(duration, "duration")
    t = time_grid(duration, dt)
    grid = check_grid(t)
    nv = robot.nv
    settings = as_integrator(integrator)
    members = []
    for i, run in enumerate(runs):
        if not isinstance(run, LearningRun):
            raise ConfigError(
                f"runs[{i}] must be a LearningRun, got {run!r:.80}", name="runs", value=i
            )
        run.law.check(n_trials, nv)
        own_plant = run.plant if run.plant is not None else plant
        members.append(
            _Member(
                name=run.name or run.law.name,
                law=run.law,
                disturbance=_pick(_pick(run.disturbance, disturbance), NoDisturbance(nv)),
                initial_state=_pick(run.initial_state, initial_state),
                measurement_noise=_pick(run.measurement_noise, measurement_noise),
                torque_limit=_pick(run.torque_limit, torque_limit),
                plant=own_plant,
                plant_of=plant_schedule(robot, own_plant),
                progress=run.progress,
                records=resumed_records(run.resume_from, n_trials, t, nv),
            )
        )
    reference = sample(trajectory, t, nv=nv)

    for j in range(n_trials):
        active = [m for m in members if m.error is None and len(m.records) == j]
        if not active:
            continue
        trials = [_prepare(m, j, trajectory, reference, grid, nv) for m in active]
        outcomes = run_on_plants(
            [(tr.plant, tr.prepared) for tr in trials], grid, settings, threads
        )
        failed = [isinstance(o, DivergenceError) for o in outcomes]
        for trial, outcome in zip(trials, outcomes, strict=True):
            if isinstance(outcome, DivergenceError):
                trial.member.error = _trial_error(j, trial.gains.beta, outcome)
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
                    robot,
                    trajectory,
                    m.law,
                    settings,
                    dt=dt,
                    duration=duration,
                    n_trials=n_trials,
                    disturbance=m.disturbance,
                    plant=m.plant,
                    measurement_noise=m.measurement_noise,
                    torque_limit=m.torque_limit,
                    initial_state=m.initial_state,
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
    *,
    n_trials: int = 6,
    duration: float = 5.0,
    dt: float = 1e-3,
    disturbance: Disturbance | None = None,
    initial_state: tuple[Any, Any] | None = None,
    integrator: Integrator | None = None,
    name: str | None = None,
    progress: ProgressCallback | None = None,
    plant: PlantSchedule | None = None,
    measurement_noise: MeasurementNoise | None = None,
    torque_limit: Any = None,
    resume_from: Sequence[TrialRecord] = (),
) -> History:
    """Run ``n_trials`` trials of ``law`` and return the history: :func:`learn` of one run.

    Args:
        robot: the plant.
        trajectory: the desired motion qd(t), repeated in every trial.
        law: the learning law (gains per trial, feedforward from the previous trial).
        n_trials: number of trials J; trials are j = 0 .. J-1 (the paper's six: 0..5).
        duration: trial length tf [s].
        dt: output grid step [s] (the feedforward is stored and replayed on it).
        disturbance: Ta(t); default none (see :attr:`LearningRun.disturbance`).
        initial_state: (q0, dq0) each (nv,), the same in every trial; default on the
            trajectory (the paper's assumption 2).
        integrator: simulator settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        name: case name in the history; default the law's name.
        progress: optional callback after each trial.
        plant: the simulated robot when it differs from ``robot`` (see
            :attr:`LearningRun.plant`).
        measurement_noise: noise on the q, q' the controller sees, per trial.
        torque_limit: (nv,) saturation of the applied torque [N m]; default none.
        resume_from: trials 0 .. k-1 of an interrupted run (see
            :attr:`LearningRun.resume_from`).

    Returns:
        The :class:`~pd_ilc.ilc.history.History` of all trials.

    Raises:
        ConfigError: bad settings (the message names them).
        DivergenceError: a trial diverged; ``.trial`` says which.
    """
    check_arguments(robot=robot, trajectory=trajectory)
    run = LearningRun(
        law=law,
        name=name,
        disturbance=disturbance,
        initial_state=initial_state,
        measurement_noise=measurement_noise,
        torque_limit=torque_limit,
        plant=plant,
        resume_from=resume_from,
        progress=progress,
    )
    (outcome,) = learn(
        robot,
        trajectory,
        [run],
        n_trials=n_trials,
        duration=duration,
        dt=dt,
        integrator=integrator,
    )
    if outcome.error is not None:
        raise outcome.error
    return outcome.history


def run_ilc_batch(
    robot: RobotModel,
    trajectory: Trajectory,
    laws: Sequence[LearningLaw | LearningRun],
    *,
    n_trials: int = 6,
    duration: float = 5.0,
    dt: float = 1e-3,
    disturbance: Disturbance | None = None,
    initial_state: tuple[Any, Any] | None = None,
    integrator: Integrator | None = None,
    measurement_noise: MeasurementNoise | None = None,
    torque_limit: Any = None,
    num_threads: int = 1,
) -> list[History]:
    """Run several learning runs on one robot together; raise if one diverges.

    :func:`learn` that stops at the first divergence and raises it: each history is the
    one :func:`run_ilc` returns for that run alone (same records, same metadata).

    Args:
        robot: the plant (of the runs that do not set their own).
        trajectory: the desired motion, the same for all.
        laws: one learning law, or a :class:`LearningRun`, per run.
        n_trials: trials per run (j = 0 .. n_trials - 1).
        duration: trial length [s].
        dt: output grid step [s].
        disturbance: shared Ta(t) for runs that do not set their own.
        initial_state: shared (q0, dq0) for runs that do not set their own.
        integrator: simulator settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        measurement_noise: shared measurement noise.
        torque_limit: shared (nv,) saturation [N m].
        num_threads: threads of the C++ kernel or of Pinocchio's batched ABA.

    Returns:
        One :class:`~pd_ilc.ilc.history.History` per run, in order.

    Raises:
        ConfigError: bad settings.
        DivergenceError: a run's trial diverged (the first such trial; of the first run
            in order at that trial); ``.trial`` is the trial index and the message names
            the run.
    """
    check_arguments(robot=robot, trajectory=trajectory, laws=laws)
    if not laws:
        raise ConfigError("laws is empty; give at least one law", name="laws", value=0)
    runs = [law if isinstance(law, LearningRun) else LearningRun(law=law) for law in laws]
    outcomes = learn(
        robot,
        trajectory,
        runs,
        n_trials=n_trials,
        duration=duration,
        dt=dt,
        disturbance=disturbance,
        initial_state=initial_state,
        integrator=integrator,
        measurement_noise=measurement_noise,
        torque_limit=torque_limit,
        num_threads=num_threads,
        stop_at_divergence=True,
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
    disturbance: Disturbance
    initial_state: tuple[Any, Any] | None
    measurement_noise: MeasurementNoise | None
    torque_limit: Any
    plant: PlantSchedule | None
    plant_of: Callable[[int], Plant]
    progress: ProgressCallback | None
    records: list[TrialRecord]
    error: DivergenceError | None = None

    @property
    def previous(self) -> TrialResult | None:
        """The result that feeds the next trial (None before the first)."""
        return self.records[-1].result if self.records else None


@dataclass(frozen=True)
class _Trial:
    """Trial j of one member, prepared for the simulator."""

    member: _Member
    gains: TrialGains
    feedforward: FloatArray
    plant: Plant
    prepared: PreparedTrial


def _pick(own: Any, shared: Any) -> Any:
    return own if own is not None else shared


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
    t = reference.t
    gains = member.law.gains(j, nv)
    feedforward = member.law.feedforward(j, member.previous, t.size, nv)
    noise = member.measurement_noise
    plant = member.plant_of(j)
    prepared = prepare_trial(
        plant.robot,
        trajectory,
        grid,
        kp=gains.kp,
        kd=gains.kd,
        feedforward=feedforward,
        disturbance=for_trial(member.disturbance, j),
        initial_state=member.initial_state,
        torque_limit=member.torque_limit,
        measurement_noise=None if noise is None else noise.sample(j, t, nv),
        reference=reference,
    )
    return _Trial(member, gains, feedforward, plant, prepared)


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
    record = TrialRecord(
        index=j,
        beta=trial.gains.beta,
        kp=trial.gains.kp,
        kd=trial.gains.kd,
        feedforward=frozen(np.array(trial.feedforward)),
        result=result,
    )
    trial.member.records.append(record)
    if trial.member.progress is not None:
        trial.member.progress(j, n_trials, record)
