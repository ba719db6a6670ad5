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

from .._arguments import check_arguments
from ..ilc.history import TrialRecord
from ..ilc.initial import InitialFeedforward
from ..ilc.laws import LAWS, Q_CUTOFF, LearningLaw, ScheduleLike, law_info, make_law
from ..ilc.loop import LearningRun, ProgressCallback
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim.settings import RUN_KEYS, RunSettings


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
        beta_max: the cap of the schedule (a number; an experiment's ``"stable"`` is
            resolved to one where the case is built); None: no cap.
        options: keyword arguments of a model-based law (``"norm-optimal"``,
            ``"gradient"``: weights, ``linearize``, ...; :attr:`pd_ilc.ilc.laws.LawInfo.options`).
        robot: the arm a model-based law learns from (None for the other laws).
        trajectory: qd(t) of a model-based law.
    """

    kind: str
    kp0: ArrayLike
    kd0: ArrayLike
    schedule: ScheduleLike | None = None
    q_cutoff: float = Q_CUTOFF
    beta_max: float | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    robot: RobotModel | None = None
    trajectory: Trajectory | None = None

    def __post_init__(self) -> None:
        law_info(self.kind)

    @property
    def takes_schedule(self) -> bool:
        """Whether the law switches its gains with a schedule beta(j)."""
        return LAWS[self.kind].takes_schedule

    def build(self, name: str | None = None) -> LearningLaw:
        """The law (:func:`pd_ilc.ilc.laws.make_law`), labelled ``name`` (default its kind)."""
        model: dict[str, Any] = {}
        if LAWS[self.kind].model_based:
            model = {"robot": self.robot, "trajectory": self.trajectory, "options": self.options}
        return make_law(
            self.kind,
            kp0=self.kp0,
            kd0=self.kd0,
            schedule=self.schedule if self.takes_schedule else None,
            beta_max=self.beta_max if self.takes_schedule else None,
            name=name,
            q_cutoff=self.q_cutoff,
            **model,
        )

    def as_kind(self, kind: str) -> LawSpec:
        """The law ``kind`` on the same base gains (and schedule, where ``kind`` takes one).

        A model-based law's options are kept only for a law of the same kind.
        """
        known = kind in LAWS
        schedule = self.schedule if known and LAWS[kind].takes_schedule else None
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
            ``settings.plant`` says otherwise).
        trajectory: the desired motion qd(t), repeated in every trial.
        law: the learning law.
        name: the run's name (the history's case name); default the law's name.
        settings: trials, grid, integrator and trial conditions
            (:class:`~pd_ilc.sim.settings.RunSettings`); default its defaults.
        law_spec: the registry law and base gains ``law`` was built from, or None.
        label: free text that travels with the run (a comparison's scenario).
        initial_feedforward: what trial 0's feedforward starts from
            (:attr:`pd_ilc.ilc.loop.LearningRun.initial_feedforward`); default zero.
    """

    robot: RobotModel
    trajectory: Trajectory
    law: LearningLaw
    name: str = ""
    settings: RunSettings = field(default_factory=RunSettings)
    law_spec: LawSpec | None = None
    label: str = ""
    initial_feedforward: InitialFeedforward = None

    def __post_init__(self) -> None:
        check_arguments(
            robot=self.robot,
            trajectory=self.trajectory,
            law=self.law,
            run_settings=self.settings,
        )
        if not self.name:
            object.__setattr__(self, "name", self.law.name)

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with some fields changed; settings' keys change its settings.

        ``spec.replace(law=..., n_trials=3)`` changes the law and the settings' trials.
        """
        own = {k: v for k, v in changes.items() if k not in RUN_KEYS}
        keys = {k: v for k, v in changes.items() if k in RUN_KEYS}
        if keys:
            own["settings"] = self.settings.replace(**keys)
        return dataclasses.replace(self, **own)

    @property
    def batch_key(self) -> Hashable:
        """Runs with equal keys are stepped as one batch of the learning loop.

        A batch shares the nominal robot, the trajectory, the grid, the number of trials
        and the integrator (the same objects); each member keeps its own law, disturbance,
        noise, torque limit, initial state, plant and resume point.
        """
        s = self.settings
        return (
            id(self.robot),
            id(self.trajectory),
            int(s.n_trials),
            float(s.duration),
            float(s.dt),
            s.integrator,
        )

    def member(
        self,
        *,
        resume_from: Sequence[TrialRecord] = (),
        progress: ProgressCallback | None = None,
    ) -> LearningRun:
        """This run as a member of the learning loop (:func:`pd_ilc.ilc.loop.learn`).

        The shared settings (robot, trajectory, grid, trials, integrator) go to ``learn``
        itself (:attr:`~pd_ilc.sim.settings.RunSettings.shared`); the trial conditions are
        the member's own.
        """
        return LearningRun(
            law=self.law,
            name=self.name,
            settings=self.settings.conditions,
            resume_from=tuple(resume_from),
            progress=progress,
            initial_feedforward=self.initial_feedforward,
        )


#: Progress of a set of runs: (run index, trial, n_trials, record).
RunProgress = Callable[[int, int, int, TrialRecord], None]

__all__ = ["LawSpec", "RunProgress", "RunSpec"]
