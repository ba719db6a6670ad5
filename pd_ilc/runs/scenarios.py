"""The scenarios of a comparison: what changes in the runs beyond the experiment.

A :class:`Scenario` says what the runs of one scenario see (disturbance, initial state,
plant, measurement noise, integrator) and turns an experiment and a law into the
:class:`~pd_ilc.config.run_spec.RunSpec` of that law in that scenario
(:meth:`Scenario.run_spec`, the one place a comparison builds its runs);
:func:`standard_scenarios` builds the robustness study's six.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_arguments
from .._validation import FloatArray
from ..config.experiment import Experiment
from ..config.run_spec import RunSpec
from ..errors import ConfigError
from ..ilc.laws import LearningLaw
from ..model.disturbance import (
    Disturbance,
    NoDisturbance,
    RandomDisturbance,
    SumDisturbance,
    for_trial,
)
from ..model.noise import GaussianNoise, MeasurementNoise
from ..model.plant_changes import with_payload
from ..model.robot import RobotModel
from ..model.trajectory import sample
from ..sim import Integrator, Rodas3
from ..sim.plant import PlantSchedule


@dataclass(frozen=True)
class ScaledDisturbance:
    """``factor`` times another disturbance (a larger amplitude), per trial if it is."""

    parent: Disturbance
    factor: float

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.parent.nv

    def for_trial(self, trial: int) -> ScaledDisturbance:
        """The scaled realisation of ``trial``."""
        return ScaledDisturbance(for_trial(self.parent, trial), self.factor)

    def evaluate(self, t: FloatArray) -> FloatArray:
        """The scaled disturbance at ``t``, (n_t, nv) [N m]."""
        return self.factor * np.asarray(self.parent.evaluate(t), dtype=np.float64)


def with_last_link_payload(
    robot: RobotModel, mass: float, lever: ArrayLike | None = None
) -> RobotModel:
    """The robot with a point mass on its last link (the ``payload`` scenario's plant).

    :func:`pd_ilc.model.plant_changes.with_payload` at the frame of the last joint, with
    the payload at ``lever`` in that frame; the difference is only the address (the last
    link, not a named frame) and the default place (the link's centre of mass).

    Args:
        robot: the nominal arm (not modified).
        mass: payload mass [kg], > 0.
        lever: (3,) position of the payload in the last joint's frame [m]; default the
            last body's centre of mass.

    Returns:
        A new :class:`~pd_ilc.model.robot.RobotModel` named ``"<name>+payload"``.

    Raises:
        ConfigError: the mass is not positive and finite.
    """
    if not np.isfinite(mass) or mass <= 0:
        raise ConfigError(
            f"payload mass must be positive [kg], got {mass!r}", name="mass", value=mass
        )
    last = robot.model.njoints - 1
    where = robot.model.inertias[last].lever if lever is None else lever
    loaded = with_payload(robot, float(mass), str(robot.model.names[last]), offset=where)
    return dataclasses.replace(loaded, name=f"{robot.name}+payload")


class PayloadChange:
    """Plant schedule: the nominal robot before trial ``from_trial``, the loaded one after.

    Callable with the trial index, as :func:`~pd_ilc.ilc.loop.run_ilc`'s ``plant`` takes it.
    """

    def __init__(self, nominal: RobotModel, loaded: RobotModel, from_trial: int) -> None:
        self.nominal = nominal
        self.loaded = loaded
        self.from_trial = int(from_trial)

    def __call__(self, trial: int) -> RobotModel:
        """The plant of ``trial``."""
        return self.loaded if trial >= self.from_trial else self.nominal

    def check_trials(self, n_trials: int) -> None:
        """Raise ConfigError if the change comes after the last trial of ``n_trials``."""
        if self.from_trial >= n_trials:
            raise ConfigError(
                f"the payload change comes at trial {self.from_trial}, but the run has "
                f"{n_trials} trials (0 .. {n_trials - 1}): it would never happen; change it "
                f"within 0 .. {n_trials - 1}, or run more trials",
                name="from_trial",
                value=self.from_trial,
            )

    def __repr__(self) -> str:
        return (
            f"PayloadChange({self.nominal.name!r} -> {self.loaded.name!r} "
            f"from trial {self.from_trial})"
        )


@dataclass(frozen=True, eq=False)
class Scenario:
    """What the runs of one scenario see, beyond the experiment.

    Attributes:
        name: short label (a column/row key in tables).
        description: one line for tables and figures.
        disturbance: Ta acting in the runs (``None``: the experiment's); one with a
            ``for_trial`` method is non-repeatable.
        initial_state: (q0, dq0) each (nv,), the same in every trial; None: on qd.
        plant: the simulated robot, another engine, or a function of the trial index;
            None: the experiment's plant (its ``[plant]`` table; the nominal robot on
            pd-ilc's simulator when it has none).
        measurement_noise: noise on what the controller measures; None: none.
        integrator: simulator settings for this scenario; None: the experiment's.
    """

    name: str
    description: str
    disturbance: Disturbance | None = None
    initial_state: tuple[Any, Any] | None = None
    plant: PlantSchedule | None = None
    measurement_noise: MeasurementNoise | None = None
    integrator: Integrator | None = None

    def _settings(self, experiment: Experiment) -> dict[str, Any]:
        """What this scenario sets of a run of ``experiment`` (the rest is the file's)."""
        disturbance = self.disturbance
        if disturbance is None:
            disturbance = experiment.settings.disturbance or NoDisturbance(experiment.robot.nv)
        integrator = self.integrator or experiment.settings.integrator
        return {
            "disturbance": disturbance,
            "initial_state": self.initial_state,
            "plant": self.plant if self.plant is not None else experiment.settings.plant,
            "measurement_noise": self.measurement_noise,
            "integrator": integrator,
        }

    def run_spec(self, experiment: Experiment, law: LearningLaw) -> RunSpec:
        """The run of ``law`` in this scenario, named ``"<law> / <scenario>"``.

        The experiment gives the robot, the trajectory, the trials, the grid, the
        integrator, the nominal disturbance and the plant (engine or model error) of the
        scenarios without their own; its noise, torque limit and initial state are not
        used: the scenario sets those.
        """
        return RunSpec(
            robot=experiment.robot,
            trajectory=experiment.trajectory,
            law=law,
            name=f"{law.name} / {self.name}",
            settings=experiment.settings.shared.replace(**self._settings(experiment)),
            label=self.name,
        )

    def run_options(self, experiment: Experiment) -> dict[str, Any]:
        """Keyword arguments of :func:`~pd_ilc.ilc.loop.run_ilc` this scenario sets."""
        return self._settings(experiment)


SCENARIO_NAMES: tuple[str, ...] = (
    "repeatable",
    "initial-error",
    "large-disturbance",
    "random-disturbance",
    "measurement-noise",
    "payload",
)


def standard_scenarios(
    experiment: Experiment,
    names: Sequence[str] | None = None,
    *,
    seed: int = 0,
    initial_error: float = 0.05,
    disturbance_factor: float = 5.0,
    random_std: float = 1.0,
    random_bandwidth: float = 2.0,
    noise_q_std: float = 1e-3,
    noise_dq_std: float = 1e-2,
    payload_fraction: float = 0.4,
    noise_integrator: Integrator | None = None,
) -> tuple[Scenario, ...]:
    """The robustness study's scenarios for ``experiment``.

    - ``repeatable``: the experiment's disturbance, the same in every trial (the paper).
    - ``initial-error``: every trial starts ``initial_error`` [rad] off qd(0) on every
      joint (breaks the paper's assumption 2).
    - ``large-disturbance``: the experiment's disturbance times ``disturbance_factor``.
    - ``random-disturbance``: the experiment's disturbance plus a non-repeatable band-limited
      random torque (std ``random_std`` [N m], up to ``random_bandwidth`` [Hz]), a new
      realisation every trial.
    - ``measurement-noise``: white Gaussian noise on the measured q and q'
      (``noise_q_std`` [rad], ``noise_dq_std`` [rad/s]). A new sample every grid step
      makes the forcing rough and RODAS3 halves its steps many times at the default
      tolerance, so this scenario integrates with ``noise_integrator`` (default
      rtol 1e-4, atol 1e-6; on the paper's case its errors agree with rtol 1e-6 to
      about 1e-5 rad, far below the noise itself).
    - ``payload``: from trial ``n_trials // 2`` on, a point mass of ``payload_fraction`` times
      the last body's mass sits at its centre of mass.

    Args:
        experiment: the experiment (for nv, qd(0), the nominal disturbance and the robot).
        names: which scenarios, in order; default all of :data:`SCENARIO_NAMES`.
        seed: seed of every random scenario (reproducible).
        initial_error: initial position offset on every joint [rad].
        disturbance_factor: amplitude factor of ``large-disturbance``.
        random_std: standard deviation of the random torque [N m].
        random_bandwidth: its highest frequency [Hz].
        noise_q_std: measurement noise on q [rad].
        noise_dq_std: measurement noise on q' [rad/s].
        payload_fraction: payload mass over the last body's mass.
        noise_integrator: integrator of ``measurement-noise``; default
            ``Rodas3(rtol=1e-4, atol=1e-6)``.

    Raises:
        ConfigError: an unknown scenario name (the message lists them).
    """
    check_arguments(experiment=experiment, names=names)
    chosen = list(SCENARIO_NAMES) if names is None else list(names)
    unknown = [n for n in chosen if n not in SCENARIO_NAMES]
    if unknown:
        raise ConfigError(
            f"unknown scenario(s) {unknown}; choose from {list(SCENARIO_NAMES)}",
            name="scenarios",
            value=unknown,
        )
    robot = experiment.robot
    nv = robot.nv
    nominal = experiment.settings.disturbance or NoDisturbance(nv)
    out = []
    for name in chosen:
        if name == "repeatable":
            out.append(Scenario(name, "repeatable disturbance (the paper's setting)"))
        elif name == "initial-error":
            ref = sample(experiment.trajectory, np.array([0.0]), nv=nv)
            q0 = ref.q[0] + initial_error
            out.append(
                Scenario(
                    name,
                    f"every trial starts {initial_error:g} rad off qd(0)",
                    initial_state=(q0, ref.dq[0].copy()),
                )
            )
        elif name == "large-disturbance":
            out.append(
                Scenario(
                    name,
                    f"repeatable disturbance x{disturbance_factor:g}",
                    disturbance=ScaledDisturbance(nominal, disturbance_factor),
                )
            )
        elif name == "random-disturbance":
            rand = RandomDisturbance(std=random_std, bandwidth=random_bandwidth, seed=seed, nv=nv)
            out.append(
                Scenario(
                    name,
                    f"+ random torque, std {random_std:g} N m, <= {random_bandwidth:g} Hz, "
                    "new every trial",
                    disturbance=SumDisturbance((nominal, rand)),
                )
            )
        elif name == "measurement-noise":
            out.append(
                Scenario(
                    name,
                    f"measurement noise, std {noise_q_std:g} rad / {noise_dq_std:g} rad/s",
                    measurement_noise=GaussianNoise(
                        q_std=noise_q_std, dq_std=noise_dq_std, seed=seed
                    ),
                    integrator=noise_integrator
                    if noise_integrator is not None
                    else Rodas3(rtol=1e-4, atol=1e-6),
                )
            )
        else:  # payload
            last_mass = float(robot.model.inertias[robot.model.njoints - 1].mass)
            mass = payload_fraction * last_mass
            loaded = with_last_link_payload(robot, mass)
            from_trial = max(1, experiment.settings.n_trials // 2)
            out.append(
                Scenario(
                    name,
                    f"+{mass:g} kg payload on the last link from trial {from_trial}",
                    plant=PayloadChange(robot, loaded, from_trial),
                )
            )
    return tuple(out)


__all__ = [
    "SCENARIO_NAMES",
    "PayloadChange",
    "ScaledDisturbance",
    "Scenario",
    "standard_scenarios",
    "with_last_link_payload",
]
