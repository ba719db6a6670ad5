"""The paper's Section 5 reference case, read from its experiment file, and Table 1.

Wang, Dong, Wang (2018), Section 5: the 2-link arm, qd = [sin 3t, cos 3t], tf = 5 s,
Ta = [0.3 sin t, 0.1 (1 - e^-t)], Kp0 = Kd0 = diag(210, 210), beta(j) = 2 j with
beta(0) = 1, six trials j = 0..5, started on the desired trajectory. The "traditional
method" it compares against is PD-type ILC with the fixed gains Kp0, Kd0. All of it is
written once, in the bundled experiment ``pd_ilc/config/experiments/paper.toml``;
:func:`paper_case` reads it (and applies a variant or an override), and
:func:`pd_ilc.runs.experiments.run_paper` runs its two cases.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._arguments import check_paths
from ..errors import ConfigError
from ..ilc.history import History
from ..ilc.laws import LearningLaw
from ..model.disturbance import Disturbance
from ..model.robot import RobotModel, load_robot
from ..model.trajectory import Trajectory
from .experiment import Experiment, bundled_experiment, load_experiment
from .run_spec import RunSpec

#: The paper's Table 1 (max |e| and |e'| of trial j = 1, read from the printed table).
PAPER_TABLE1 = {
    "fixed": {"position_error": 0.11, "velocity_error": 0.26},
    "switched": {"position_error": 0.05, "velocity_error": 0.11},
}
#: Variant -> (robot source, gravity [m/s^2] or None for the robot's own).
VARIANTS = {"paper": ("paper", None), "textbook": ("paper-textbook", 9.8)}


@dataclass(frozen=True)
class PaperCase:
    """The reference run: the bundled ``paper`` experiment, in a variant.

    Attributes:
        experiment: the experiment (cases ``switched`` and ``fixed``).
        variant: ``"paper"`` (printed values) or ``"textbook"`` (r2 = 0.25, g = 9.8).
    """

    experiment: Experiment
    variant: str = "paper"

    @property
    def robot(self) -> RobotModel:
        """The 2-link arm."""
        return self.experiment.robot

    @property
    def trajectory(self) -> Trajectory:
        """The desired motion, qd = [sin 3t, cos 3t]."""
        return self.experiment.trajectory

    @property
    def disturbance(self) -> Disturbance:
        """The paper's Ta with amplitude a."""
        assert self.experiment.settings.disturbance is not None  # paper.toml has one
        return self.experiment.settings.disturbance

    @property
    def gain(self) -> float:
        """The base gain of Kp0 = Kd0 = gain I [N m/rad, N m s/rad]."""
        return float(self.experiment.base_law().kp0)  # type: ignore[arg-type]

    @property
    def n_trials(self) -> int:
        """Number of trials (6: j = 0..5)."""
        return self.experiment.settings.n_trials

    @property
    def duration(self) -> float:
        """Trial length [s] (5 s)."""
        return self.experiment.settings.duration

    @property
    def dt(self) -> float:
        """Output grid step [s]."""
        return self.experiment.settings.dt

    def switched_law(self) -> LearningLaw:
        """The paper's law: beta(0) = 1, beta(j) = 2 j."""
        return self.run("switched").law

    def fixed_law(self) -> LearningLaw:
        """The traditional method: the same law with beta = 1 throughout."""
        return self.run("fixed").law

    def run(self, case: str) -> RunSpec:
        """The run of case ``"switched"`` or ``"fixed"``."""
        return self.experiment.run_of(case)


def paper_case(
    variant: str = "paper", *, n_trials: int = 6, dt: float = 1e-3, amplitude: float = 1.0
) -> PaperCase:
    """Build the reference case from the bundled experiment ``paper``.

    Args:
        variant: ``"paper"`` or ``"textbook"`` (its robot; the name becomes
            ``"paper-textbook"``).
        n_trials: number of trials (the paper's 6).
        dt: output grid step [s].
        amplitude: the disturbance amplitude a.

    Raises:
        ConfigError: an unknown variant (the message lists them).
    """
    if variant not in VARIANTS:
        raise ConfigError(
            f"unknown variant {variant!r}; choose from {sorted(VARIANTS)}",
            name="variant",
            value=variant,
        )
    experiment = load_experiment(bundled_experiment("paper"))
    changes: dict[str, Any] = {"n_trials": n_trials, "dt": dt}
    source, gravity = VARIANTS[variant]
    if variant != "paper":
        changes["robot"] = load_robot(source, gravity=gravity)
        changes["name"] = f"paper-{variant}"
    if amplitude != 1.0:
        changes["disturbance"] = dataclasses.replace(
            experiment.settings.disturbance,  # type: ignore[type-var]
            amplitude=amplitude,
        )
    return PaperCase(experiment=experiment.replace(**changes), variant=variant)


def resolve_experiment(source: str | Path, *, variant: str = "paper") -> Experiment:
    """An experiment by what the command line calls it: ``"paper"`` or a TOML file.

    Args:
        source: ``"paper"`` (the reference case, :func:`paper_case` (variant)), or the path
            of an experiment file (:func:`pd_ilc.config.experiment.load_experiment`).
        variant: for ``"paper"``: ``"paper"`` (printed values) or ``"textbook"``.

    Raises:
        ConfigError: the file is invalid (the message names the key and its line).
    """
    check_paths(source=source)
    if str(source) == "paper":
        return paper_case(variant).experiment
    return load_experiment(Path(source))


@dataclass(frozen=True)
class PaperResult:
    """The two histories of the reference case."""

    switched: History
    fixed: History

    def summary(self) -> dict[str, Any]:
        """``summary.json``: ``{"cases": {"switched": {...}, "fixed": {...}}}``."""
        return {"cases": {"switched": self.switched.summary(), "fixed": self.fixed.summary()}}

    def table1(self, trial: int = 1) -> dict[str, dict[str, float]]:
        """Table 1 as reproduced: max over joints of max |e| and max |e'| at ``trial``."""
        out = {}
        for name, hist in (("fixed", self.fixed), ("switched", self.switched)):
            m = hist.trials[trial].metrics
            out[name] = {
                "position_error": float(m.max_abs_error.max()),
                "velocity_error": float(m.max_abs_velocity_error.max()),
            }
        return out


__all__ = [
    "PAPER_TABLE1",
    "VARIANTS",
    "PaperCase",
    "PaperResult",
    "paper_case",
    "resolve_experiment",
]
