"""What a trial and a run take besides the law: :class:`TrialSettings`, :class:`RunSettings`.

These are the one declaration of the settings that every front door takes: the simulator
(:func:`~pd_ilc.sim.simulate_trial`, :func:`~pd_ilc.sim.simulate_batch`), the learning
loop (:func:`~pd_ilc.ilc.learn`, :func:`~pd_ilc.ilc.run_ilc`,
:func:`~pd_ilc.ilc.run_ilc_batch`, :class:`~pd_ilc.ilc.LearningRun`), the runner's
:class:`~pd_ilc.config.RunSpec`, the experiment read from a TOML file and the session on a
real arm. Each front door takes a settings object and, for convenience, the same settings
as keywords (``run_ilc(robot, qd, law, n_trials=3, torque_limit=...)``), which build one
with :meth:`TrialSettings.build` / :meth:`RunSettings.build`; the keys are these classes'
fields, listed once in :data:`TRIAL_KEYS` and :data:`RUN_KEYS`.

A :class:`RunSettings` is a :class:`TrialSettings` (the conditions of its trials) plus what
makes the run: the number of trials, the time grid and the integrator.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from .._arguments import check_argument
from .._validation import FloatArray, as_float_array, frozen, positive_int
from ..errors import ConfigError
from ..model.controller import JointController
from ..model.disturbance import Disturbance
from ..model.noise import MeasurementNoise, SampledNoise
from .integrators import Integrator, as_integrator
from .plant import PlantSchedule
from .result import time_grid

_Settings = TypeVar("_Settings", bound="TrialSettings")


@dataclass(frozen=True, eq=False, kw_only=True)
class TrialSettings:
    """The conditions a trial runs under, besides the law's gains and feedforward.

    Every field may be None: no disturbance, the start on the trajectory, no saturation,
    exact measurements, pd-ilc's simulator on the nominal robot. In a batch of learning
    runs, a run's own field that is None takes the batch's
    (:meth:`RunSettings.with_conditions`).

    Attributes:
        disturbance: Ta(t) [N m]; one with a ``for_trial(j)`` method (e.g.
            :class:`~pd_ilc.model.disturbance.RandomDisturbance`) acts with its own
            realisation in each trial of a learning run (non-repeatable), any other is the
            same in every trial.
        initial_state: (q0, dq0), each (nv,) [rad or m, rad/s or m/s], the same in every
            trial; None: on the trajectory (qd(0), qd'(0), the paper's assumption 2).
        torque_limit: (nv,) symmetric saturation of the applied torque [N m], e.g. the
            URDF's ``robot.effort_limit``.
        measurement_noise: noise on the q, q' the controller sees (the plant moves on its
            true state): a :class:`~pd_ilc.model.noise.MeasurementNoise` sampled per trial,
            or a pair (q_noise, dq_noise) of (n_steps, nv) arrays [rad, rad/s], the same in
            every trial (kept as a :class:`~pd_ilc.model.noise.SampledNoise`).
        plant: what runs the trials when it is not pd-ilc's simulator on the nominal
            robot: a :class:`~pd_ilc.model.robot.RobotModel` (a model error, a payload),
            another engine (:class:`~pd_ilc.sim.plant.Plant`, e.g.
            :class:`~pd_ilc.sim.mujoco.MujocoPlant`), or a function of the trial index
            giving either, with the nominal robot's degrees of freedom.
        controller: the arm's own joint controller
            (:class:`~pd_ilc.model.controller.JointController`: its rate, hold and delay);
            None, or ``hold = "continuous"``, is the continuous PD.
    """

    disturbance: Disturbance | None = None
    # Array-likes are accepted and kept as read-only float arrays (copies).
    initial_state: tuple[FloatArray, FloatArray] | None = None
    torque_limit: FloatArray | None = None
    measurement_noise: MeasurementNoise | None = None  # or a pair of arrays, see above
    plant: PlantSchedule | None = None
    controller: JointController | None = None

    def __post_init__(self) -> None:
        if self.controller is not None and not isinstance(self.controller, JointController):
            raise ConfigError(
                "controller must be a JointController (e.g. JointController(1000.0, "
                f'"zoh", 1)) or None, got {self.controller!r:.80}',
                name="controller",
                value=self.controller,
            )
        # Shapes need the robot's nv and are checked where a trial is prepared
        # (pd_ilc.sim.prepare); here what needs no robot, and copies of the caller's arrays.
        if self.torque_limit is not None:
            limit = as_float_array(self.torque_limit, "torque_limit")
            object.__setattr__(self, "torque_limit", frozen(limit))
        start = self.initial_state
        # A pair is kept as copies; anything else is refused where a trial is prepared,
        # with a message that knows the robot's joints (sim.prepare.check_initial_state).
        if isinstance(start, (tuple, list)) and len(start) == 2:
            pair = tuple(
                frozen(as_float_array(x, n)) for x, n in zip(start, ("q0", "dq0"), strict=True)
            )
            object.__setattr__(self, "initial_state", pair)
        check_argument(self.plant, "plant")
        noise = self.measurement_noise
        if isinstance(noise, (tuple, list)):
            if len(noise) != 2:
                raise ConfigError(
                    "measurement_noise must be a MeasurementNoise or a pair (q_noise, dq_noise) "
                    f"of (n_steps, nv) arrays [rad, rad/s], got {len(noise)} items",
                    name="measurement_noise",
                    value=noise,
                )
            object.__setattr__(self, "measurement_noise", SampledNoise(noise[0], noise[1]))
        elif noise is not None and not isinstance(noise, MeasurementNoise):
            raise ConfigError(
                "measurement_noise must be a MeasurementNoise (e.g. GaussianNoise) or a pair "
                f"(q_noise, dq_noise) of (n_steps, nv) arrays, got {noise!r:.80}",
                name="measurement_noise",
                value=noise,
            )

    @classmethod
    def build(
        cls: type[_Settings], settings: TrialSettings | None = None, **keys: Any
    ) -> _Settings:
        """Settings from an object and keyword settings (the keywords win).

        Args:
            settings: the settings to start from (a :class:`TrialSettings` gives this
                class's defaults for what it lacks); None: the defaults.
            **keys: fields of this class (:data:`TRIAL_KEYS`, :data:`RUN_KEYS`).

        Raises:
            ConfigError: a key that is not a setting (the message lists them).
        """
        names = _field_names(cls)
        unknown = sorted(set(keys) - set(names))
        if unknown:
            close = difflib.get_close_matches(unknown[0], names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"unknown setting {unknown[0]!r}{hint}; {cls.__name__} takes {', '.join(names)}",
                name=unknown[0],
                value=keys[unknown[0]],
            )
        if settings is None:
            return cls(**keys) if keys else cls()
        check_argument(settings, "trial_settings")
        if type(settings) is cls and not keys:
            return settings
        base = {n: getattr(settings, n) for n in names if hasattr(settings, n)}
        return cls(**{**base, **keys})

    def replace(self: _Settings, **changes: Any) -> _Settings:
        """A copy with some fields changed (``dataclasses.replace``, keys checked)."""
        return type(self).build(self, **changes)

    @property
    def conditions(self) -> TrialSettings:
        """The trial conditions alone (a :class:`TrialSettings`)."""
        if type(self) is TrialSettings:
            return self
        return TrialSettings(**{n: getattr(self, n) for n in TRIAL_KEYS})


@dataclass(frozen=True, eq=False, kw_only=True)
class RunSettings(TrialSettings):
    """What a learning run takes besides its law: its trials' conditions and its grid.

    Attributes:
        n_trials: number of trials J; trials are j = 0 .. J-1 (the paper's six: 0..5).
        duration: trial length tf [s].
        dt: output grid step [s] (the feedforward is stored and replayed on it).
        integrator: simulator settings; None gives
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++), a
            method name (``"rodas3"``, ...) that method's defaults.
        (the rest): the trials' conditions, see :class:`TrialSettings`.
    """

    n_trials: int = 6
    duration: float = 5.0
    dt: float = 1e-3
    integrator: Integrator = None  # type: ignore[assignment]  # None: the default, set below

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "n_trials", positive_int(self.n_trials, "n_trials"))
        time_grid(self.duration, self.dt)  # duration a whole multiple of dt, both positive
        object.__setattr__(self, "integrator", as_integrator(self.integrator))

    @property
    def shared(self) -> RunSettings:
        """What a batch of runs shares: trials, grid and integrator, no trial conditions."""
        return RunSettings(
            n_trials=self.n_trials,
            duration=self.duration,
            dt=self.dt,
            integrator=self.integrator,
        )

    def with_conditions(self, own: TrialSettings | None) -> RunSettings:
        """These settings with a run's own trial conditions where it sets them."""
        if own is None:
            return self
        changes = {n: getattr(own, n) for n in TRIAL_KEYS if getattr(own, n) is not None}
        return dataclasses.replace(self, **changes) if changes else self

    @property
    def grid(self) -> FloatArray:
        """(n_steps,) output grid [s]: 0 .. duration in steps of dt."""
        return time_grid(self.duration, self.dt)

    @property
    def n_samples(self) -> int:
        """Samples of the grid per trial (duration / dt + 1)."""
        return int(self.grid.size)


def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


#: The keys of a trial's conditions (:class:`TrialSettings`), in declaration order.
TRIAL_KEYS: tuple[str, ...] = _field_names(TrialSettings)
#: The keys of a run's settings (:class:`RunSettings`): the trial keys and the run's own.
RUN_KEYS: tuple[str, ...] = _field_names(RunSettings)


def describe_settings(settings: TrialSettings) -> Mapping[str, Any]:
    """The JSON-able arrays of ``settings`` (torque limit, initial state) as lists."""
    limit, start = settings.torque_limit, settings.initial_state
    return {
        "torque_limit": None if limit is None else np.asarray(limit, float).tolist(),
        "initial_state": None if start is None else [np.asarray(x, float).tolist() for x in start],
    }


__all__ = ["RUN_KEYS", "TRIAL_KEYS", "RunSettings", "TrialSettings", "describe_settings"]
