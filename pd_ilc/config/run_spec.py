"""One learning run, described: the one description every front door builds its runs from.

An experiment file's cases (:meth:`pd_ilc.config.experiment.Experiment.runs`), the paper case,
a comparison's laws in a scenario and a sweep's points all become :class:`RunSpec` values;
:func:`pd_ilc.runs.runner.run_specs` runs them (compatible ones as one batch). A
:class:`LawSpec` is a law of the registry (:mod:`pd_ilc.ilc.laws.registry`) by name with
the base gains it is built from, so that a comparison or a sweep can build another law, or
scaled gains, from the same case.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import check_arguments
from ..errors import ConfigError
from ..ilc.history import TrialRecord
from ..ilc.laws import ALL_LAWS, MODEL_LAWS, Q_CUTOFF, LearningLaw, ScheduleLike, make_law
from ..ilc.loop import LearningRun, PlantSchedule, ProgressCallback
from ..model.disturbance import Disturbance
from ..model.noise import MeasurementNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim import Integrator
from ..sim.integrators import default_integrator


@dataclass(frozen=True, eq=False)
class LawSpec:
    """A law of the registry by name, with the base gains and schedule it is built from.

    Attributes:
        kind: a name of :data:`pd_ilc.ilc.laws.LAWS` (``"switched"``, ``"p-type"``, ...).
        kp0: base position gain Kp0: scalar, (nv,) or (nv, nv) [N m/rad].
        kd0: base velocity gain Kd0, same forms [N m s/rad].
        schedule: beta(j) of a law that switches its gains (a name, values or a function);
            None: the law's default (the paper's for a switching law).
        q_cutoff: cut-off of the Q filter [Hz] (``"q-filtered"``, ``"q-switched"``).
        options: keyword arguments of a model-based law (``"norm-optimal"``,
            ``"gradient"``: weights, ``linearize``, ...; :data:`pd_ilc.ilc.laws.MODEL_OPTIONS`).
        robot: the arm a model-based law learns from (None for the other laws).
        trajectory: qd(t) of a model-based law.
    """

    kind: str
    kp0: ArrayLike
    kd0: ArrayLike
    schedule: ScheduleLike | None = None
    q_cutoff: float = Q_CUTOFF
    options: Mapping[str, Any] = field(default_factory=dict)
    robot: RobotModel | None = None
    trajectory: Trajectory | None = None

    def __post_init__(self) -> None:
        if self.kind not in ALL_LAWS:
            raise ConfigError(
                f"unknown law {self.kind!r}; choose from {list(ALL_LAWS)}",
                name="law",
                value=self.kind,
            )

    @property
    def takes_schedule(self) -> bool:
        """Whether the law switches its gains with a schedule beta(j)."""
        return ALL_LAWS[self.kind].takes_schedule

    def build(self, name: str | None = None) -> LearningLaw:
        """The law (:func:`pd_ilc.ilc.laws.make_law`), labelled ``name`` (default its kind)."""
        model: dict[str, Any] = {}
        if self.kind in MODEL_LAWS:
            model = {"robot": self.robot, "trajectory": self.trajectory, "options": self.options}
        return make_law(
            self.kind,
            kp0=self.kp0,
            kd0=self.kd0,
            schedule=self.schedule if self.takes_schedule else None,
            name=name,
            q_cutoff=self.q_cutoff,
            **model,
        )

    def as_kind(self, kind: str) -> LawSpec:
        """The law ``kind`` on the same base gains (and schedule, where ``kind`` takes one).

        A model-based law's options are kept only for a law of the same kind.
        """
        known = kind in ALL_LAWS
        schedule = self.schedule if known and ALL_LAWS[kind].takes_schedule else None
        options = self.options if kind == self.kind else {}
        return dataclasses.replace(self, kind=kind, schedule=schedule, options=options)

    def scaled(self, factor: float) -> LawSpec:
        """The same law with ``factor`` times the base gains."""
        return dataclasses.replace(
            self,
            kp0=np.asarray(self.kp0, dtype=float) * factor,
            kd0=np.asarray(self.kd0, dtype=float) * factor,
        )


@dataclass(frozen=True, eq=False)
class RunSpec:
    """One learning run: what to simulate, with which law, for how many trials.

    Attributes:
        robot: the nominal robot (the controller's model; the simulated one unless
            ``plant`` says otherwise).
        trajectory: the desired motion qd(t), repeated in every trial.
        law: the learning law.
        name: the run's name (the history's case name); default the law's name.
        n_trials: trials j = 0 .. n_trials - 1.
        duration: trial length [s].
        dt: output grid step [s].
        integrator: simulator settings.
        disturbance: Ta(t) (with ``for_trial``: a new realisation per trial), or None.
        measurement_noise: noise on what the controller measures, or None.
        plant: the simulated robot (one, or a function of the trial index), or None.
        torque_limit: (nv,) saturation [N m], or None.
        initial_state: (q0, dq0), each (nv,), or None (on the trajectory).
        law_spec: the registry law and base gains ``law`` was built from, or None.
        label: free text that travels with the run (a comparison's scenario).
    """

    robot: RobotModel
    trajectory: Trajectory
    law: LearningLaw
    name: str = ""
    n_trials: int = 6
    duration: float = 5.0
    dt: float = 1e-3
    integrator: Integrator = field(default_factory=default_integrator)
    disturbance: Disturbance | None = None
    measurement_noise: MeasurementNoise | None = None
    plant: PlantSchedule | None = None
    torque_limit: Any = None
    initial_state: tuple[Any, Any] | None = None
    law_spec: LawSpec | None = None
    label: str = ""

    def __post_init__(self) -> None:
        check_arguments(
            robot=self.robot,
            trajectory=self.trajectory,
            law=self.law,
            n_trials=self.n_trials,
            plant=self.plant,
        )
        if not self.name:
            object.__setattr__(self, "name", self.law.name)
        if int(self.n_trials) != self.n_trials or self.n_trials < 1:
            raise ConfigError(
                f"n_trials must be a positive integer, got {self.n_trials!r}",
                name="n_trials",
                value=self.n_trials,
            )
        if self.integrator is None:
            object.__setattr__(self, "integrator", default_integrator())

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    @property
    def batch_key(self) -> Hashable:
        """Runs with equal keys are stepped as one batch of the learning loop.

        A batch shares the nominal robot, the trajectory, the grid, the number of trials
        and the integrator (the same objects); each member keeps its own law, disturbance,
        noise, torque limit, initial state, plant and resume point.
        """
        return (
            id(self.robot),
            id(self.trajectory),
            int(self.n_trials),
            float(self.duration),
            float(self.dt),
            self.integrator,
        )

    def member(
        self,
        *,
        resume_from: Sequence[TrialRecord] = (),
        progress: ProgressCallback | None = None,
    ) -> LearningRun:
        """This run as a member of the learning loop (:func:`pd_ilc.ilc.loop.learn`).

        The shared settings (robot, trajectory, grid, trials, integrator) go to ``learn``
        itself; every other setting is the member's own.
        """
        return LearningRun(
            law=self.law,
            name=self.name,
            disturbance=self.disturbance,
            initial_state=self.initial_state,
            measurement_noise=self.measurement_noise,
            torque_limit=self.torque_limit,
            plant=self.plant,
            resume_from=tuple(resume_from),
            progress=progress,
        )


#: Progress of a set of runs: (run index, trial, n_trials, record).
RunProgress = Callable[[int, int, int, TrialRecord], None]

__all__ = ["LawSpec", "RunProgress", "RunSpec"]
