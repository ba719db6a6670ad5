"""What runs one trial of a learning run: the :class:`Plant` protocol, and pd-ilc's own.

A plant takes what trials need (the time grid and, per trial, a
:class:`~pd_ilc.sim.PreparedTrial`: the desired motion, the trial's PD gains, the
feedforward samples, the torque limit, the initial state and the measured noise) and gives
what they recorded (a :class:`~pd_ilc.sim.TrialResult`: t, q, q', the applied torque), or
the :class:`~pd_ilc.errors.DivergenceError` that stopped one of them. The learning loop,
the result folders, resume, comparisons and sweeps take any plant:

- :class:`SimulatedPlant`: pd-ilc's own simulator (Pinocchio's ABA stepped by RODAS3 in
  C++ or NumPy); a bare :class:`~pd_ilc.model.robot.RobotModel` given as a plant means this.
- :class:`pd_ilc.sim.mujoco.MujocoPlant`: the same URDF in MuJoCo, a second engine.

A real arm is not a plant of the loop (its trials happen outside the process, between two
commands); :class:`pd_ilc.session.IlcSession` learns on it through files.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from .._arguments import check_argument
from .._validation import FloatArray, positive_int
from ..errors import ArgumentTypeError, ConfigError, DivergenceError
from ..model.robot import RobotModel
from .backend import run_prepared
from .integrators import Integrator
from .prepared import PreparedTrial
from .result import TrialResult


@runtime_checkable
class Plant(Protocol):
    """Runs trials: prepared inputs on a grid in, recorded trials out.

    Attributes:
        robot: the plant's rigid-body model (its joints are the nominal robot's); the
            loop prepares the trials' inputs with it.
    """

    @property
    def robot(self) -> RobotModel:
        """The plant's model (nv and joint order as the nominal robot's)."""
        ...

    def run(
        self,
        grid: FloatArray,
        trials: Sequence[PreparedTrial],
        settings: Integrator,
        threads: int,
    ) -> list[TrialResult | DivergenceError]:
        """Run independent trials on one grid.

        Args:
            grid: (n_steps,) output grid [s].
            trials: the trials' prepared inputs.
            settings: pd-ilc's integrator settings (a plant with its own integrator may
                ignore them, and says so in :meth:`describe`).
            threads: threads the plant may use.

        Returns:
            One outcome per trial, in order: the recorded trial on ``grid``, or the
            divergence that stopped it (the others go on).
        """
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-able provenance: the engine, its version and settings, the robot."""
        ...


@dataclass(frozen=True)
class SimulatedPlant:
    """pd-ilc's own simulator on a robot model (the default plant).

    Attributes:
        robot: the simulated robot (the nominal one, or one with a model error).
    """

    robot: RobotModel

    def __post_init__(self) -> None:
        check_argument(self.robot, "robot")

    def run(
        self,
        grid: FloatArray,
        trials: Sequence[PreparedTrial],
        settings: Integrator,
        threads: int,
    ) -> list[TrialResult | DivergenceError]:
        """The trials stepped by :func:`~pd_ilc.sim.run_prepared`."""
        return run_prepared(self.robot, grid, list(trials), settings, threads)

    def describe(self) -> dict[str, Any]:
        """``{"engine": "pd-ilc", "robot": ...}``."""
        return {"engine": "pd-ilc", "robot": self.robot.name, "source": self.robot.source}


def as_plant(value: object) -> Plant:
    """A plant from a :class:`Plant` or a bare robot model (pd-ilc's simulator on it).

    Raises:
        ArgumentTypeError: ``value`` is neither.
    """
    if isinstance(value, RobotModel):
        return SimulatedPlant(value)
    if isinstance(value, Plant):
        return value
    raise ArgumentTypeError(
        f"a plant must be a RobotModel or have robot, run(grid, trials, settings, threads) "
        f"and describe() (pd_ilc.sim.plant.Plant), got {value!r:.80}",
        name="plant",
        value=value,
    )


def run_on_plants(
    jobs: Sequence[tuple[Plant, PreparedTrial]],
    grid: FloatArray,
    settings: Integrator,
    threads: int,
) -> list[TrialResult | DivergenceError]:
    """Trials on their plants, the trials of one plant as one batch; outcomes in order.

    One :meth:`Plant.run` per plant, in order of first appearance.

    Raises:
        ConfigError: a plant did not return one outcome per trial.
    """
    groups: dict[int, list[int]] = {}
    for k, (plant, _) in enumerate(jobs):
        groups.setdefault(id(plant), []).append(k)
    outcomes: list[TrialResult | DivergenceError | None] = [None] * len(jobs)
    for indices in groups.values():
        plant = jobs[indices[0]][0]
        batch = [jobs[k][1] for k in indices]
        results = plant.run(grid, batch, settings, threads)
        if len(results) != len(batch):
            raise ConfigError(
                f"plant {plant!r:.60} returned {len(results)} outcomes for {len(batch)} "
                "trials; a Plant's run() gives one per trial",
                name="plant",
                value=plant,
            )
        for k, outcome in zip(indices, results, strict=True):
            outcomes[k] = outcome
    return [o for o in outcomes if o is not None]


#: The plant of each trial: one for all, or a function of the trial index. A bare robot
#: model is pd-ilc's simulator on it (:class:`SimulatedPlant`).
PlantSchedule = RobotModel | Plant | Callable[[int], RobotModel | Plant]


def plant_schedule(robot: RobotModel, plant: PlantSchedule | None) -> Callable[[int], Plant]:
    """Normalise the plant argument to a checked function of the trial index."""
    if plant is None:
        nominal = SimulatedPlant(robot)
        return lambda j: nominal
    check_argument(plant, "plant")
    if isinstance(plant, (RobotModel, Plant)):
        fixed = as_plant(plant)
        schedule: Callable[[int], object] = lambda j: fixed  # noqa: E731
    else:
        schedule = plant
    wrapped: dict[int, SimulatedPlant] = {}  # one plant per robot model: trials batch by it

    def checked(j: int) -> Plant:
        model = schedule(j)
        if isinstance(model, RobotModel):
            model = wrapped.setdefault(id(model), SimulatedPlant(model))
        if not isinstance(model, Plant) or model.robot.nv != robot.nv:
            raise ConfigError(
                f"the plant of trial {j} must be a RobotModel or a Plant with {robot.nv} "
                f"degrees of freedom like the nominal robot, got {model!r:.80}",
                name="plant",
                value=model,
            )
        return model

    return checked


def check_schedules(n_trials: int, *plants: PlantSchedule | None) -> None:
    """Raise ConfigError if a plant schedule changes the plant after the run's last trial.

    A schedule that knows the trials it changes the plant at says so with a method
    ``check_trials(n_trials)`` (:class:`~pd_ilc.model.plant_changes.PayloadSchedule` has
    one); any other plant, or a plain function of the trial index, is taken as it is.

    Args:
        n_trials: trials of the run (j = 0 .. n_trials - 1).
        plants: the plants of the run's members (None: the nominal robot).

    Raises:
        ConfigError: a change at a trial >= n_trials (the trial and the run's length named).
    """
    n = positive_int(n_trials, "n_trials")
    for plant in plants:
        check = getattr(plant, "check_trials", None)
        if callable(check) and not isinstance(plant, type):
            check(n)


__all__ = [
    "Plant",
    "PlantSchedule",
    "SimulatedPlant",
    "as_plant",
    "check_schedules",
    "plant_schedule",
    "run_on_plants",
]
