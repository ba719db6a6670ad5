"""The ILC engine: run J trials of a learning law on a robot and return the history."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .._files import package_version
from .._validation import frozen, positive_float
from ..errors import ConfigError, DivergenceError
from ..ilc.laws import LearningLaw
from ..model.disturbance import Disturbance, NoDisturbance, for_trial
from ..model.noise import MeasurementNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample
from ..sim.simulate import Integrator, Rodas3, TrialResult, simulate_trial, time_grid
from .history import History, TrialRecord

#: Called after each trial with (trial index, number of trials, the record).
ProgressCallback = Callable[[int, int, TrialRecord], None]
#: The plant of each trial: one robot for all, or a function of the trial index.
PlantSchedule = RobotModel | Callable[[int], RobotModel]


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
    """Run ``n_trials`` trials of ``law`` and return the history.

    Args:
        robot: the plant.
        trajectory: the desired motion qd(t), repeated in every trial.
        law: the learning law (gains per trial, feedforward from the previous trial).
        n_trials: number of trials J; trials are j = 0 .. J-1 (the paper's six: 0..5).
        duration: trial length tf [s].
        dt: output grid step [s] (the feedforward is stored and replayed on it).
        disturbance: Ta(t); default none. A disturbance with a ``for_trial(j)`` method
            (e.g. :class:`~pd_ilc.model.disturbance.RandomDisturbance`) acts with its own
            realisation in each trial (non-repeatable); any other is the same in every
            trial (repeatable).
        initial_state: (q0, dq0) each (nv,), the same in every trial; default on the
            trajectory (the paper's assumption 2).
        integrator: simulator settings; default :class:`~pd_ilc.sim.simulate.Rodas3` ().
        name: case name in the history; default the law's name.
        progress: optional callback after each trial (for progress bars; the engine
            itself never prints).
        plant: the simulated robot when it differs from ``robot`` (model error, a
            payload): one RobotModel, or a function of the trial index (a payload that
            changes between trials). It must have robot's degrees of freedom.
        measurement_noise: noise on the q, q' the controller sees, per trial.
        torque_limit: (nv,) saturation of the applied torque [N m]; default none.
        resume_from: trials 0 .. k-1 of an earlier, interrupted run with the same
            settings (e.g. read back by :mod:`pd_ilc.results.store`): they are kept as they are
            and the run continues at trial k, fed by trial k-1. Every random part is
            seeded per trial, so the result equals the uninterrupted run bit for bit.

    Returns:
        The :class:`~pd_ilc.ilc.history.History` of all trials.

    Raises:
        ConfigError: bad settings (the message names them).
        DivergenceError: a trial diverged; ``.trial`` says which.
    """
    if int(n_trials) != n_trials or n_trials < 1:
        raise ConfigError(
            f"n_trials must be a positive integer, got {n_trials!r}",
            name="n_trials",
            value=n_trials,
        )
    n_trials = int(n_trials)
    positive_float(duration, "duration")
    t = time_grid(duration, dt)
    nv = robot.nv
    law.check(n_trials, nv)
    settings = integrator if integrator is not None else Rodas3()
    dist = disturbance if disturbance is not None else NoDisturbance(nv)
    reference = sample(trajectory, t, nv=nv)
    plant_of = _plant_schedule(robot, plant)

    records = _resumed_records(resume_from, n_trials, t, nv)
    previous: TrialResult | None = records[-1].result if records else None
    for j in range(len(records), n_trials):
        gains = law.gains(j, nv)
        feedforward = law.feedforward(j, previous, t.size, nv)
        noise = None if measurement_noise is None else measurement_noise.sample(j, t, nv)
        try:
            result = simulate_trial(
                plant_of(j),
                trajectory,
                t=t,
                kp=gains.kp,
                kd=gains.kd,
                feedforward=feedforward,
                disturbance=for_trial(dist, j),
                initial_state=initial_state,
                integrator=settings,
                torque_limit=torque_limit,
                measurement_noise=noise,
            )
        except DivergenceError as exc:
            raise DivergenceError(
                f"trial {j} (beta = {gains.beta:g}): {exc}",
                cause=exc.cause,
                time=exc.time,
                trial=j,
            ) from exc
        record = TrialRecord(
            index=j,
            beta=gains.beta,
            kp=gains.kp,
            kd=gains.kd,
            feedforward=frozen(np.array(feedforward)),
            result=result,
        )
        records.append(record)
        previous = result
        if progress is not None:
            progress(j, n_trials, record)

    metadata = {
        "robot": {"name": robot.name, "source": robot.source, "nv": nv},
        "law": law.describe(),
        "integrator": settings.describe(),
        "dt": dt,
        "duration": duration,
        "n_trials": n_trials,
        "trajectory": describe(trajectory),
        "disturbance": describe(dist),
        "plant": "nominal" if plant is None else describe(plant),
        "measurement_noise": None if measurement_noise is None else describe(measurement_noise),
        "torque_limit": None if torque_limit is None else np.asarray(torque_limit, float).tolist(),
        "initial_state": None
        if initial_state is None
        else [np.asarray(x, float).tolist() for x in initial_state],
        "pd_ilc_version": package_version(),
    }
    return History(
        name=name or law.name,
        trials=tuple(records),
        qd=reference.q,
        dqd=reference.dq,
        joint_names=robot.joint_names,
        metadata=metadata,
    )


def describe(obj: object) -> dict[str, Any] | str:
    """A JSON-able description of a trajectory or disturbance (dataclass fields or repr)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {"type": type(obj).__name__}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(value, np.ndarray):
                out[f.name] = value.tolist()
            elif isinstance(value, (int, float, str, bool)) or value is None:
                out[f.name] = value
            else:
                out[f.name] = repr(value)
        return out
    return repr(obj)


def _resumed_records(
    resume_from: Sequence[TrialRecord], n_trials: int, t: np.ndarray, nv: int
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


def _plant_schedule(robot: RobotModel, plant: PlantSchedule | None) -> Callable[[int], RobotModel]:
    """Normalise the plant argument to a checked function of the trial index."""
    if plant is None:
        return lambda j: robot
    if isinstance(plant, RobotModel):
        fixed = plant
        schedule: Callable[[int], RobotModel] = lambda j: fixed  # noqa: E731
    elif callable(plant):
        schedule = plant
    else:
        raise ConfigError(
            f"plant must be a RobotModel or a function of the trial index, got {plant!r}",
            name="plant",
            value=plant,
        )

    def checked(j: int) -> RobotModel:
        model = schedule(j)
        if not isinstance(model, RobotModel) or model.nv != robot.nv:
            raise ConfigError(
                f"the plant of trial {j} must be a RobotModel with {robot.nv} degrees of "
                f"freedom like the nominal robot, got {model!r}",
                name="plant",
                value=model,
            )
        return model

    return checked
