"""The paper's Section 5 reference case, and its Table 1 comparison.

Wang, Dong, Wang (2018), Section 5: the 2-link arm, qd = [sin 3t, cos 3t], tf = 5 s,
Ta = [0.3 sin t, 0.1 (1 - e^-t)], Kp0 = Kd0 = diag(210, 210), beta(j) = 2 j with
beta(0) = 1, six trials j = 0..5, started on the desired trajectory. The "traditional
method" it compares against is PD-type ILC with the fixed gains Kp0, Kd0.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..ilc.batch import Experiment, run_ilc_batch
from ..ilc.engine import ProgressCallback
from ..ilc.history import History
from ..ilc.laws import FixedPDLaw, SwitchedPDLaw, paper_schedule
from ..model.disturbance import PaperDisturbance
from ..model.robot import RobotModel, load_robot
from ..model.trajectory import SumOfSines, paper_trajectory
from ..sim.simulate import Integrator

#: The paper's Table 1 (max |e| and |e'| of trial j = 1, read from the printed table).
PAPER_TABLE1 = {
    "fixed": {"position_error": 0.11, "velocity_error": 0.26},
    "switched": {"position_error": 0.05, "velocity_error": 0.11},
}
VARIANTS = {"paper": ("paper", None), "textbook": ("paper-textbook", 9.8)}


@dataclass(frozen=True)
class PaperCase:
    """Everything that defines the reference run.

    Attributes:
        robot: the 2-link arm.
        trajectory: qd = [sin 3t, cos 3t].
        disturbance: the paper's Ta with amplitude a.
        gain: the base gain of Kp0 = Kd0 = gain I [N m/rad, N m s/rad].
        n_trials: 6 (j = 0..5).
        duration: 5 s.
        dt: output grid [s].
        variant: ``"paper"`` (printed values) or ``"textbook"`` (r2 = 0.25, g = 9.8).
    """

    robot: RobotModel
    trajectory: SumOfSines
    disturbance: PaperDisturbance
    gain: float = 210.0
    n_trials: int = 6
    duration: float = 5.0
    dt: float = 1e-3
    variant: str = "paper"

    def switched_law(self) -> SwitchedPDLaw:
        """The paper's law: beta(0) = 1, beta(j) = 2 j."""
        return SwitchedPDLaw(
            kp0=self.gain, kd0=self.gain, schedule=paper_schedule, name="switched"
        )

    def fixed_law(self) -> FixedPDLaw:
        """The traditional method: the same law with beta = 1 throughout."""
        return FixedPDLaw(kp=self.gain, kd=self.gain, name="fixed")


def paper_case(
    variant: str = "paper", *, n_trials: int = 6, dt: float = 1e-3, amplitude: float = 1.0
) -> PaperCase:
    """Build the reference case.

    Args:
        variant: ``"paper"`` or ``"textbook"``.
        n_trials: number of trials (the paper's 6).
        dt: output grid step [s].
        amplitude: the disturbance amplitude a.
    """
    if variant not in VARIANTS:
        raise ConfigError(
            f"unknown variant {variant!r}; choose from {sorted(VARIANTS)}",
            name="variant",
            value=variant,
        )
    source, gravity = VARIANTS[variant]
    return PaperCase(
        robot=load_robot(source, gravity=gravity),
        trajectory=paper_trajectory(),
        disturbance=PaperDisturbance(amplitude=amplitude),
        n_trials=n_trials,
        dt=dt,
        variant=variant,
    )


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


def run_paper(
    case: PaperCase | None = None,
    *,
    integrator: Integrator | None = None,
    progress: ProgressCallback | None = None,
    progress_fixed: ProgressCallback | None = None,
) -> PaperResult:
    """Run the reference case with switched and with fixed gains.

    The two runs are stepped together as one batch (:func:`~pd_ilc.ilc.batch.run_ilc_batch`,
    on two threads where the machine has them), which gives the same histories as two
    :func:`~pd_ilc.ilc.engine.run_ilc` calls, faster.
    """
    case = case if case is not None else paper_case()
    histories = run_ilc_batch(
        case.robot,
        case.trajectory,
        [
            Experiment(law=case.switched_law(), progress=progress),
            Experiment(law=case.fixed_law(), progress=progress_fixed),
        ],
        n_trials=case.n_trials,
        duration=case.duration,
        dt=case.dt,
        disturbance=case.disturbance,
        integrator=integrator,
        num_threads=min(2, os.cpu_count() or 1),
    )
    switched, fixed = histories
    return PaperResult(switched=switched, fixed=fixed)
