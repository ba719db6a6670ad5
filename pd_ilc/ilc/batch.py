"""Batched experiments: B independent trials or learning runs of one robot, stepped together.

Users of ILC compare many experiments (gains, schedules, disturbances, seeds, initial
errors, laws). Here the B experiments share one time grid and one robot, and every RODAS3
step of the whole batch costs one ``pin.abaInParallel`` call per stage (C++, optionally on
several threads) and one batched Schur solve, instead of B Python-level steps. The
Jacobian stays exact: Pinocchio's analytic ABA derivatives, one call per member (there is
no batched derivatives call; finite differences through ``abaInParallel`` would cost 2 nv
evaluations per member and lose the Rosenbrock method's exact Jacobian).

Each member is stepped with the arithmetic it gets alone, so :func:`simulate_batch`
reproduces :func:`~pd_ilc.sim.simulate.simulate_trial` and :func:`run_ilc_batch` reproduces
:func:`~pd_ilc.ilc.engine.run_ilc` (to rounding, far below the integrator's tolerance).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._files import package_version
from .._validation import frozen, positive_float
from ..errors import ConfigError, DivergenceError
from ..ilc.engine import ProgressCallback, describe
from ..ilc.laws import LearningLaw
from ..model.disturbance import Disturbance, NoDisturbance, for_trial
from ..model.noise import MeasurementNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample
from ..sim import (
    Integrator,
    Rodas3,
    TrialResult,
    check_grid,
    check_threads,
    prepare_trial,
    run_prepared,
    time_grid,
)
from ..sim import TrialSpec as TrialSpec  # moved to pd_ilc.sim; the old path still imports
from ..sim import simulate_batch as simulate_batch
from ..sim import stack_results as stack_results
from .history import History, TrialRecord


@dataclass(frozen=True)
class Experiment:
    """One learning run of a batch: a law and what differs from the batch's shared settings.

    Fields left at None take the value given to :func:`run_ilc_batch` for all experiments.

    Attributes:
        law: the learning law.
        name: case name in the history; default the law's name.
        disturbance: Ta(t) (a ``for_trial`` method makes it non-repeatable).
        initial_state: (q0, dq0), each (nv,), the same in every trial.
        measurement_noise: noise on what the controller sees, per trial.
        torque_limit: (nv,) saturation [N m].
        progress: callback after each trial of this experiment.
    """

    law: LearningLaw
    name: str | None = None
    disturbance: Disturbance | None = None
    initial_state: tuple[Any, Any] | None = None
    measurement_noise: MeasurementNoise | None = None
    torque_limit: Any = None
    progress: ProgressCallback | None = None


def run_ilc_batch(
    robot: RobotModel,
    trajectory: Trajectory,
    laws: Sequence[LearningLaw | Experiment],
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
    """Run several learning experiments on one robot together, trial by trial.

    Trial j of every experiment is simulated in one batch (:func:`simulate_batch`), then
    every law computes its next feedforward. Each history is the one
    :func:`~pd_ilc.ilc.engine.run_ilc` returns for that experiment alone (same records, same
    metadata, to rounding).

    Args:
        robot: the plant (the same for all experiments).
        trajectory: the desired motion, the same for all.
        laws: one learning law, or an :class:`Experiment`, per experiment.
        n_trials: trials per experiment (j = 0 .. n_trials - 1).
        duration: trial length [s].
        dt: output grid step [s].
        disturbance: shared Ta(t) for experiments that do not set their own.
        initial_state: shared (q0, dq0) for experiments that do not set their own.
        integrator: simulator settings; default :class:`~pd_ilc.sim.simulate.Rodas3` ().
        measurement_noise: shared measurement noise.
        torque_limit: shared (nv,) saturation [N m].
        num_threads: threads of Pinocchio's batched ABA.

    Returns:
        One :class:`~pd_ilc.ilc.history.History` per experiment, in order.

    Raises:
        ConfigError: bad settings.
        DivergenceError: an experiment's trial diverged; ``.trial`` is the trial index and
            the message names the experiment.
    """
    if not laws:
        raise ConfigError("laws is empty; give at least one law", name="laws", value=0)
    if int(n_trials) != n_trials or n_trials < 1:
        raise ConfigError(
            f"n_trials must be a positive integer, got {n_trials!r}",
            name="n_trials",
            value=n_trials,
        )
    n_trials = int(n_trials)
    threads = check_threads(num_threads)
    positive_float(duration, "duration")
    t = time_grid(duration, dt)
    nv = robot.nv
    settings = integrator if integrator is not None else Rodas3()
    experiments = [law if isinstance(law, Experiment) else Experiment(law=law) for law in laws]
    for ex in experiments:
        ex.law.check(n_trials, nv)

    def pick(own: Any, shared: Any) -> Any:
        return own if own is not None else shared

    dists = [pick(ex.disturbance, disturbance) or NoDisturbance(nv) for ex in experiments]
    starts = [pick(ex.initial_state, initial_state) for ex in experiments]
    noises = [pick(ex.measurement_noise, measurement_noise) for ex in experiments]
    limits = [pick(ex.torque_limit, torque_limit) for ex in experiments]
    reference = sample(trajectory, t, nv=nv)

    records: list[list[TrialRecord]] = [[] for _ in experiments]
    previous: list[TrialResult | None] = [None] * len(experiments)
    grid = check_grid(t)
    for j in range(n_trials):
        gains = [ex.law.gains(j, nv) for ex in experiments]
        feedforwards = [
            ex.law.feedforward(j, previous[e], t.size, nv) for e, ex in enumerate(experiments)
        ]
        prepared = [
            prepare_trial(
                robot,
                trajectory,
                grid,
                kp=gains[e].kp,
                kd=gains[e].kd,
                feedforward=feedforwards[e],
                disturbance=for_trial(dists[e], j),
                initial_state=starts[e],
                torque_limit=limits[e],
                measurement_noise=None if noises[e] is None else noises[e].sample(j, t, nv),
            )
            for e in range(len(experiments))
        ]
        outcomes = run_prepared(robot, grid, prepared, settings, threads)
        for e, outcome in enumerate(outcomes):
            if isinstance(outcome, DivergenceError):
                label = experiments[e].name or experiments[e].law.name
                raise DivergenceError(
                    f"experiment {e} ({label}), trial {j} (beta = {gains[e].beta:g}): {outcome}",
                    cause=outcome.cause,
                    time=outcome.time,
                    trial=j,
                ) from outcome
        for e, outcome in enumerate(outcomes):
            assert isinstance(outcome, TrialResult)
            record = TrialRecord(
                index=j,
                beta=gains[e].beta,
                kp=gains[e].kp,
                kd=gains[e].kd,
                feedforward=frozen(np.array(feedforwards[e])),
                result=outcome,
            )
            records[e].append(record)
            previous[e] = outcome
            callback = experiments[e].progress
            if callback is not None:
                callback(j, n_trials, record)

    histories = []
    for e, ex in enumerate(experiments):
        metadata = {
            "robot": {"name": robot.name, "source": robot.source, "nv": nv},
            "law": ex.law.describe(),
            "integrator": settings.describe(batch_size=len(experiments)),
            "dt": dt,
            "duration": duration,
            "n_trials": n_trials,
            "trajectory": describe(trajectory),
            "disturbance": describe(dists[e]),
            "plant": "nominal",
            "measurement_noise": None if noises[e] is None else describe(noises[e]),
            "torque_limit": None if limits[e] is None else np.asarray(limits[e], float).tolist(),
            "initial_state": None
            if starts[e] is None
            else [np.asarray(x, float).tolist() for x in starts[e]],
            "pd_ilc_version": package_version(),
        }
        histories.append(
            History(
                name=ex.name or ex.law.name,
                trials=tuple(records[e]),
                qd=reference.q,
                dqd=reference.dq,
                joint_names=robot.joint_names,
                metadata=metadata,
            )
        )
    return histories
