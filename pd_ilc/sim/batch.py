"""B independent trials of one robot on one grid: :func:`simulate_batch` and its members.

A batch is the same algorithm over a pool of members, not a second algorithm: every member
is prepared as :func:`~pd_ilc.sim.trial.prepare_trial` prepares a single trial and stepped
by :func:`~pd_ilc.sim.trial.run_prepared` with the arithmetic it gets alone (on the native
backend each member runs through the C++ kernel, ``num_threads`` at a time; on the NumPy
one the members are stepped together, one ``pin.abaInParallel`` call per stage), so
:func:`simulate_batch` reproduces :func:`~pd_ilc.sim.trial.simulate_trial` member by
member.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_argument, check_arguments
from .._validation import FloatArray, positive_int
from ..errors import ConfigError, DivergenceError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from .integrators import Integrator, as_integrator
from .plant import SimulatedPlant, plant_schedule, run_on_plants
from .prepare import prepare_trial
from .result import TrialResult, check_grid
from .settings import TrialSettings


@dataclass(frozen=True)
class TrialSpec:
    """One member of a batch of trials (the arguments of ``simulate_trial``).

    Attributes:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        feedforward: (n_steps, nv) torque on the grid [N m]; default zeros.
        settings: the member's conditions (disturbance, initial state, torque limit,
            measurement noise, plant: :class:`~pd_ilc.sim.settings.TrialSettings`); default
            none of them.
    """

    kp: ArrayLike
    kd: ArrayLike
    feedforward: ArrayLike | None = None
    settings: TrialSettings = field(default_factory=TrialSettings)

    def __post_init__(self) -> None:
        check_argument(self.settings, "trial_settings")
        if self.settings is None:
            object.__setattr__(self, "settings", TrialSettings())


def simulate_batch(
    robot: RobotModel,
    trajectory: Trajectory,
    specs: Sequence[TrialSpec],
    *,
    t: ArrayLike,
    integrator: Integrator | None = None,
    num_threads: int = 1,
) -> list[TrialResult]:
    """Simulate B independent trials of one robot on one grid, stepped together.

    Args:
        robot: the plant (of the members whose settings name no plant of their own).
        trajectory: the desired motion qd(t), shared by all members.
        specs: one :class:`TrialSpec` per member.
        t: (n_steps,) output grid [s].
        integrator: settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        num_threads: threads of Pinocchio's batched ABA, or of the C++ kernel (results do
            not depend on it).

    Returns:
        One :class:`~pd_ilc.sim.result.TrialResult` per spec, as ``simulate_trial`` gives it.

    Raises:
        ConfigError, ShapeError, NonFiniteError: bad input (the message names the member).
        DivergenceError: a member diverged; ``.trial`` is the member's index (the first one
            that failed, in order).
    """
    check_arguments(robot=robot, trajectory=trajectory, trial_specs=specs)
    if not specs:
        raise ConfigError("specs is empty; give at least one TrialSpec", name="specs", value=0)
    threads = positive_int(num_threads, "num_threads")
    grid = check_grid(t)
    nominal = SimulatedPlant(robot)  # the members without a plant of their own: one batch
    jobs = []
    for i, spec in enumerate(specs):
        if not isinstance(spec, TrialSpec):
            raise ConfigError(
                f"specs[{i}] must be a TrialSpec, got {spec!r}", name="specs", value=spec
            )
        plant = (
            nominal
            if spec.settings.plant is None
            else plant_schedule(robot, spec.settings.plant)(0)
        )
        prepared = prepare_trial(
            plant.robot,
            trajectory,
            grid,
            kp=spec.kp,
            kd=spec.kd,
            feedforward=spec.feedforward,
            settings=spec.settings,
        )
        jobs.append((plant, prepared))
    outcomes = run_on_plants(jobs, grid, as_integrator(integrator), threads)
    results = []
    for i, outcome in enumerate(outcomes):
        if isinstance(outcome, DivergenceError):
            raise DivergenceError(
                f"batch member {i}: {outcome}", cause=outcome.cause, time=outcome.time, trial=i
            ) from outcome
        results.append(outcome)
    return results


def stack_results(results: Sequence[TrialResult]) -> dict[str, FloatArray]:
    """The batch's series stacked, e.g. ``"q"``: (B, n_steps, nv), for vectorised analysis."""
    if not results:
        raise ConfigError("results is empty", name="results", value=0)
    return {
        name: np.stack([getattr(r, name) for r in results])
        for name in ("q", "dq", "e", "de", "torque")
    }
