"""Comparison and robustness study: several learning laws over several scenarios.

A :class:`Case` is what an experiment defines (robot, trajectory, nominal disturbance, base
gains Kp0, Kd0, trials, duration, grid); :func:`load_case` builds one from ``"paper"`` or
an experiment file. A :class:`Scenario` says what changes in the runs (disturbance,
initial state, plant, measurement noise); :func:`standard_scenarios` builds the study's
six. :func:`compare` runs every law in every scenario and returns a :class:`Comparison`,
whose tables (CSV, Markdown) and figures (:mod:`pd_ilc.plots.figures`) are what the study reports.

Every number in a comparison is a trial metric of a :class:`~pd_ilc.ilc.history.History`:
``position_error`` = max over joints of max_t |e| [rad], ``velocity_error`` = max over
joints of max_t |e'| [rad/s], ``rms_error`` = max over joints of the RMS of e [rad]; the
true errors, also when the controller saw noisy measurements.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_gain_matrix, frozen
from ..errors import ConfigError, DivergenceError
from ..ilc.batch import Experiment, run_ilc_batch
from ..ilc.engine import run_ilc
from ..ilc.history import History, TrialRecord
from ..ilc.laws import (
    DTypeILCLaw,
    FeedbackOnlyLaw,
    FixedPDLaw,
    LearningLaw,
    PTypeILCLaw,
    QFilteredPDLaw,
    Schedule,
    SwitchedPDLaw,
    paper_schedule,
)
from ..model.disturbance import (
    Disturbance,
    NoDisturbance,
    RandomDisturbance,
    SumDisturbance,
    for_trial,
)
from ..model.noise import GaussianNoise, MeasurementNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample
from ..sim.simulate import Integrator, Rodas3

#: Progress callback of :func:`compare`: (scenario, law, trial, n_trials, record).
CompareProgress = Callable[[str, str, int, int, TrialRecord], None]

METRICS = ("position_error", "velocity_error", "rms_error")
_UNITS = {"position_error": "rad", "velocity_error": "rad/s", "rms_error": "rad"}


# -- the case ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Case:
    """What an experiment defines: the plant, the task and the base gains.

    Attributes:
        name: a label (``"paper"``, or the experiment's name).
        robot: the arm.
        trajectory: the desired motion qd(t).
        disturbance: the nominal (repeatable) disturbance Ta(t); None for none.
        kp0: (nv, nv) base position gain [N m/rad].
        kd0: (nv, nv) base velocity gain [N m s/rad].
        n_trials: number of trials.
        duration: trial length [s].
        dt: output grid step [s].
        schedule: beta(j) of the switched law; default the paper's.
        integrator: simulator settings; default :class:`~pd_ilc.sim.simulate.Rodas3` ().
    """

    name: str
    robot: RobotModel
    trajectory: Trajectory
    disturbance: Disturbance | None
    kp0: ArrayLike
    kd0: ArrayLike
    n_trials: int = 6
    duration: float = 5.0
    dt: float = 1e-3
    schedule: Schedule | Sequence[float] = field(default=paper_schedule)
    integrator: Integrator | None = None

    def __post_init__(self) -> None:
        nv = self.robot.nv
        object.__setattr__(self, "kp0", as_gain_matrix(self.kp0, nv, "kp0"))
        object.__setattr__(self, "kd0", as_gain_matrix(self.kd0, nv, "kd0"))
        if int(self.n_trials) != self.n_trials or self.n_trials < 1:
            raise ConfigError(
                f"n_trials must be a positive integer, got {self.n_trials!r}",
                name="n_trials",
                value=self.n_trials,
            )

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.robot.nv

    @property
    def nominal_disturbance(self) -> Disturbance:
        """The case's disturbance, :class:`~pd_ilc.model.disturbance.NoDisturbance` if none."""
        return self.disturbance if self.disturbance is not None else NoDisturbance(self.nv)


def load_case(source: str | Path, *, variant: str = "paper") -> Case:
    """Load an experiment into a :class:`Case`.

    Args:
        source: ``"paper"`` (the reference case, :func:`pd_ilc.spec.paper.paper_case`), or the
            path of an experiment TOML file (read by :mod:`pd_ilc.spec.experiment`; see
            :func:`_case_from_experiment` for what is taken from it).
        variant: for ``"paper"``: ``"paper"`` (printed values) or ``"textbook"``.

    Raises:
        ConfigError: the experiment file is invalid or has no PD gains.
    """
    if str(source) == "paper":
        from ..spec.paper import paper_case

        pc = paper_case(variant)
        return Case(
            name="paper" if variant == "paper" else f"paper-{variant}",
            robot=pc.robot,
            trajectory=pc.trajectory,
            disturbance=pc.disturbance,
            kp0=pc.gain,
            kd0=pc.gain,
            n_trials=pc.n_trials,
            duration=pc.duration,
            dt=pc.dt,
            schedule=paper_schedule,
        )
    return _case_from_experiment(Path(source))


def _case_from_experiment(path: Path) -> Case:
    """Adapter to :mod:`pd_ilc.spec.experiment`: the file's robot, task, disturbance and run.

    The base gains (and schedule) are those of the file's first switched case, else of
    its first case. The file's noise, plant, torque limit and initial state are not used:
    the scenarios set those.
    """
    from ..spec.experiment import load_experiment

    exp = load_experiment(path)
    laws = [c.law for c in exp.cases]
    switched = [law for law in laws if isinstance(law, SwitchedPDLaw)]
    law: Any = switched[0] if switched else laws[0] if laws else None
    kp0 = getattr(law, "kp0", getattr(law, "kp", None))
    kd0 = getattr(law, "kd0", getattr(law, "kd", None))
    if kp0 is None or kd0 is None:
        raise ConfigError(
            f"experiment {path} has no case with PD gains (kp0/kd0) to compare laws with; "
            "add a [[case]] with law = 'switched' or 'fixed'",
            name="case",
            value=str(path),
        )
    return Case(
        name=exp.name,
        robot=exp.robot,
        trajectory=exp.trajectory,
        disturbance=exp.disturbance,
        kp0=kp0,
        kd0=kd0,
        n_trials=exp.n_trials,
        duration=exp.duration,
        dt=exp.dt,
        schedule=law.schedule if isinstance(law, SwitchedPDLaw) else paper_schedule,
        integrator=exp.integrator,
    )


# -- laws by name -----------------------------------------------------------------------
#: Default cut-off [Hz] of the Q filter of the ``q-filtered`` laws.
Q_CUTOFF = 10.0

LAW_NAMES: dict[str, str] = {
    "switched": "the paper's PD-ILC with gain switching: beta(j) Kp0, beta(j) Kd0",
    "fixed": "PD-ILC with fixed gains Kp0, Kd0 (the paper's 'traditional method')",
    "pd-feedback": "PD feedback Kp0, Kd0 without learning",
    "p-type": "P-type ILC, Tff^j = Tff^{j-1} + Kp0 e^{j-1}, with PD feedback Kp0, Kd0",
    "d-type": "D-type ILC, Tff^j = Tff^{j-1} + Kd0 e'^{j-1}, with PD feedback Kp0, Kd0",
    "q-filtered": f"fixed-gain PD-ILC with a {Q_CUTOFF:g} Hz zero-phase Q filter",
    "q-switched": f"the paper's switched PD-ILC with a {Q_CUTOFF:g} Hz zero-phase Q filter",
}


def make_law(name: str, case: Case) -> LearningLaw:
    """A law by name (see :data:`LAW_NAMES`), with the case's base gains.

    Raises:
        ConfigError: unknown name (the message lists the names).
    """
    kp, kd = case.kp0, case.kd0
    makers: dict[str, Callable[[], LearningLaw]] = {
        "switched": lambda: SwitchedPDLaw(kp0=kp, kd0=kd, schedule=case.schedule),
        "fixed": lambda: FixedPDLaw(kp=kp, kd=kd),
        "pd-feedback": lambda: FeedbackOnlyLaw(kp=kp, kd=kd),
        "p-type": lambda: PTypeILCLaw(learning_gain=kp, kp=kp, kd=kd),
        "d-type": lambda: DTypeILCLaw(learning_gain=kd, kp=kp, kd=kd),
        "q-filtered": lambda: QFilteredPDLaw(kp=kp, kd=kd, cutoff=Q_CUTOFF),
        "q-switched": lambda: QFilteredPDLaw(
            kp=kp, kd=kd, cutoff=Q_CUTOFF, schedule=case.schedule, name="q-switched"
        ),
    }
    if name not in makers:
        raise ConfigError(
            f"unknown law {name!r}; choose from {list(LAW_NAMES)}", name="law", value=name
        )
    return makers[name]()


# -- scenarios --------------------------------------------------------------------------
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


def with_payload(robot: RobotModel, mass: float, lever: ArrayLike | None = None) -> RobotModel:
    """The robot with a point mass added to its last body.

    Args:
        robot: the nominal arm (not modified).
        mass: payload mass [kg], > 0.
        lever: (3,) position of the payload in the last joint's frame [m]; default the
            last body's centre of mass.

    Returns:
        A new :class:`~pd_ilc.model.robot.RobotModel` named ``"<name>+payload"``.
    """
    if not np.isfinite(mass) or mass <= 0:
        raise ConfigError(
            f"payload mass must be positive [kg], got {mass!r}", name="mass", value=mass
        )
    model = pin.Model(robot.model)
    last = model.njoints - 1
    inertia = model.inertias[last]
    where = np.array(inertia.lever if lever is None else lever, dtype=np.float64)
    model.inertias[last] = inertia + pin.Inertia(float(mass), where, np.zeros((3, 3)))
    return RobotModel(model=model, name=f"{robot.name}+payload", source=robot.source)


class PayloadChange:
    """Plant schedule: the nominal robot before trial ``from_trial``, the loaded one after.

    Callable with the trial index, as :func:`~pd_ilc.ilc.engine.run_ilc`'s ``plant`` takes it.
    """

    def __init__(self, nominal: RobotModel, loaded: RobotModel, from_trial: int) -> None:
        self.nominal = nominal
        self.loaded = loaded
        self.from_trial = int(from_trial)

    def __call__(self, trial: int) -> RobotModel:
        """The plant of ``trial``."""
        return self.loaded if trial >= self.from_trial else self.nominal

    def __repr__(self) -> str:
        return (
            f"PayloadChange({self.nominal.name!r} -> {self.loaded.name!r} "
            f"from trial {self.from_trial})"
        )


@dataclass(frozen=True, eq=False)
class Scenario:
    """What the runs of one scenario see, beyond the case.

    Attributes:
        name: short label (a column/row key in tables).
        description: one line for tables and figures.
        disturbance: Ta acting in the runs (``None``: the case's nominal one); one with a
            ``for_trial`` method is non-repeatable.
        initial_state: (q0, dq0) each (nv,), the same in every trial; None: on qd.
        plant: the simulated robot, or a function of the trial index; None: the case's.
        measurement_noise: noise on what the controller measures; None: none.
        integrator: simulator settings for this scenario; None: the case's.
    """

    name: str
    description: str
    disturbance: Disturbance | None = None
    initial_state: tuple[Any, Any] | None = None
    plant: RobotModel | Callable[[int], RobotModel] | None = None
    measurement_noise: MeasurementNoise | None = None
    integrator: Integrator | None = None

    def run_options(self, case: Case) -> dict[str, Any]:
        """Keyword arguments of :func:`~pd_ilc.ilc.engine.run_ilc` for this scenario."""
        return {
            "disturbance": self.disturbance
            if self.disturbance is not None
            else case.nominal_disturbance,
            "initial_state": self.initial_state,
            "plant": self.plant,
            "measurement_noise": self.measurement_noise,
            "integrator": self.integrator if self.integrator is not None else case.integrator,
        }


SCENARIO_NAMES: tuple[str, ...] = (
    "repeatable",
    "initial-error",
    "large-disturbance",
    "random-disturbance",
    "measurement-noise",
    "payload",
)


def standard_scenarios(
    case: Case,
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
    """The robustness study's scenarios for ``case``.

    - ``repeatable``: the case's disturbance, the same in every trial (the paper).
    - ``initial-error``: every trial starts ``initial_error`` [rad] off qd(0) on every
      joint (breaks the paper's assumption 2).
    - ``large-disturbance``: the case's disturbance times ``disturbance_factor``.
    - ``random-disturbance``: the case's disturbance plus a non-repeatable band-limited
      random torque (std ``random_std`` [N m], up to ``random_bandwidth`` [Hz]), a new
      realisation every trial.
    - ``measurement-noise``: white Gaussian noise on the measured q and q'
      (``noise_q_std`` [rad], ``noise_dq_std`` [rad/s]). A new sample every grid step
      makes the forcing rough and RODAS3 halves its steps many times at the default
      tolerance, so this scenario integrates with ``noise_integrator`` (default
      rtol 1e-4, atol 1e-6; on the paper's case its errors agree with rtol 1e-6 to
      about 1e-5 rad, far below the noise itself).
    - ``payload``: from trial ``case.n_trials // 2`` on, a point mass of ``payload_fraction``
      times the last body's mass sits at its centre of mass.

    Args:
        case: the case (for nv, qd(0), the nominal disturbance and the robot).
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
    chosen = list(SCENARIO_NAMES) if names is None else list(names)
    unknown = [n for n in chosen if n not in SCENARIO_NAMES]
    if unknown:
        raise ConfigError(
            f"unknown scenario(s) {unknown}; choose from {list(SCENARIO_NAMES)}",
            name="scenarios",
            value=unknown,
        )
    nv = case.nv
    nominal = case.nominal_disturbance
    out = []
    for name in chosen:
        if name == "repeatable":
            out.append(Scenario(name, "repeatable disturbance (the paper's setting)"))
        elif name == "initial-error":
            ref = sample(case.trajectory, np.array([0.0]), nv=nv)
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
            last_mass = float(case.robot.model.inertias[case.robot.model.njoints - 1].mass)
            mass = payload_fraction * last_mass
            loaded = with_payload(case.robot, mass)
            from_trial = max(1, case.n_trials // 2)
            out.append(
                Scenario(
                    name,
                    f"+{mass:g} kg payload on the last link from trial {from_trial}",
                    plant=PayloadChange(case.robot, loaded, from_trial),
                )
            )
    return tuple(out)


# -- running and results ----------------------------------------------------------------
@dataclass(frozen=True)
class RunOutcome:
    """One law in one scenario: its per-trial errors, and the history if it finished.

    Attributes:
        scenario: scenario name.
        law: law name.
        history: the full history, or None if a trial diverged.
        position_error: (n_trials,) max over joints of max_t |e| [rad]; NaN from the
            trial that diverged on.
        velocity_error: (n_trials,) max over joints of max_t |e'| [rad/s]; NaN likewise.
        rms_error: (n_trials,) max over joints of the RMS of e [rad]; NaN likewise.
        diverged_trial: the trial that diverged, or None.
        message: the divergence message, or "".
    """

    scenario: str
    law: str
    history: History | None
    position_error: FloatArray
    velocity_error: FloatArray
    rms_error: FloatArray
    diverged_trial: int | None = None
    message: str = ""

    @property
    def diverged(self) -> bool:
        """Whether a trial diverged."""
        return self.diverged_trial is not None

    def metric(self, name: str) -> FloatArray:
        """One of :data:`METRICS`, (n_trials,)."""
        if name not in METRICS:
            raise ConfigError(
                f"unknown metric {name!r}; choose from {list(METRICS)}", name="metric", value=name
            )
        return np.asarray(getattr(self, name))


@dataclass(frozen=True, eq=False)
class Comparison:
    """Every law in every scenario (see :func:`compare`).

    Attributes:
        case: the case's name.
        laws: law names, in order.
        scenarios: the scenarios, in order.
        n_trials: trials per run.
        outcomes: (scenario name, law name) -> :class:`RunOutcome`.
        metadata: JSON-able provenance (robot, duration, dt, law descriptions).
    """

    case: str
    laws: tuple[str, ...]
    scenarios: tuple[Scenario, ...]
    n_trials: int
    outcomes: dict[tuple[str, str], RunOutcome]
    metadata: dict[str, Any]

    @property
    def scenario_names(self) -> tuple[str, ...]:
        """Scenario names, in order."""
        return tuple(s.name for s in self.scenarios)

    def outcome(self, scenario: str, law: str) -> RunOutcome:
        """The run of ``law`` in ``scenario``.

        Raises:
            ConfigError: no such run (the message lists the scenarios and laws).
        """
        key = (scenario, law)
        if key not in self.outcomes:
            raise ConfigError(
                f"no run of law {law!r} in scenario {scenario!r}; scenarios "
                f"{list(self.scenario_names)}, laws {list(self.laws)}",
                name="outcome",
                value=key,
            )
        return self.outcomes[key]

    def rows(self) -> list[dict[str, Any]]:
        """Long table: one row per scenario, law and trial."""
        out = []
        for s in self.scenario_names:
            for law in self.laws:
                o = self.outcomes[(s, law)]
                for j in range(self.n_trials):
                    out.append(
                        {
                            "scenario": s,
                            "law": law,
                            "trial": j,
                            **{m: float(o.metric(m)[j]) for m in METRICS},
                            "diverged": o.diverged and j >= (o.diverged_trial or 0),
                        }
                    )
        return out

    def summary_rows(self, trials: Sequence[int] | None = None) -> list[dict[str, Any]]:
        """Wide table: one row per scenario and law; errors at ``trials`` (default 1, last).

        Column names are ``position_error_j<j>`` and ``velocity_error_j<j>``.
        """
        chosen = self._trials(trials)
        out = []
        for s in self.scenario_names:
            for law in self.laws:
                o = self.outcomes[(s, law)]
                row: dict[str, Any] = {"scenario": s, "law": law}
                for j in chosen:
                    row[f"position_error_j{j}"] = float(o.position_error[j])
                    row[f"velocity_error_j{j}"] = float(o.velocity_error[j])
                row["diverged_trial"] = "" if o.diverged_trial is None else o.diverged_trial
                out.append(row)
        return out

    def _trials(self, trials: Sequence[int] | None) -> list[int]:
        if trials is None:
            return sorted({min(1, self.n_trials - 1), self.n_trials - 1})
        bad = [j for j in trials if not 0 <= j < self.n_trials]
        if bad:
            raise ConfigError(
                f"trials {bad} are out of range 0..{self.n_trials - 1}", name="trials", value=bad
            )
        return list(trials)

    def to_csv(self, path: str | Path | None = None, *, long: bool = True) -> str:
        """The long (default) or wide table as CSV; written to ``path`` when given."""
        rows = self.rows() if long else self.summary_rows()
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        text = buffer.getvalue()
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    def to_markdown(self, trials: Sequence[int] | None = None) -> str:
        """The wide table as Markdown: max |e| [rad] / max |e'| [rad/s] per trial shown."""
        chosen = self._trials(trials)
        head = ["scenario", "law"]
        for j in chosen:
            head += [f"max abs e, trial {j} [rad]", f"max abs e', trial {j} [rad/s]"]
        lines = [
            "| " + " | ".join(head) + " |",
            "|" + "|".join(["---", "---"] + ["---:"] * (2 * len(chosen))) + "|",
        ]
        for s in self.scenario_names:
            for law in self.laws:
                o = self.outcomes[(s, law)]
                cells = [s, law]
                for j in chosen:
                    cells += [_fmt(o.position_error[j]), _fmt(o.velocity_error[j])]
                lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def table1(
        self, scenario: str = "repeatable", laws: Sequence[str] = ("fixed", "switched")
    ) -> dict[str, dict[str, float]]:
        """The paper's Table 1 pair: trial j = 1 errors of ``laws`` in ``scenario``.

        Returns:
            law -> {"position_error": [rad], "velocity_error": [rad/s]}.
        """
        if self.n_trials < 2:
            raise ConfigError(
                "Table 1 needs trial j = 1: run at least 2 trials", name="n_trials", value=1
            )
        out = {}
        for law in laws:
            o = self.outcome(scenario, law)
            out[law] = {
                "position_error": float(o.position_error[1]),
                "velocity_error": float(o.velocity_error[1]),
            }
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-able: metadata, scenarios, and every run's per-trial errors."""
        return {
            "case": self.case,
            "n_trials": self.n_trials,
            "laws": list(self.laws),
            "scenarios": {s.name: s.description for s in self.scenarios},
            "metadata": self.metadata,
            "runs": [
                {
                    "scenario": o.scenario,
                    "law": o.law,
                    **{m: [_json_float(x) for x in o.metric(m)] for m in METRICS},
                    "diverged_trial": o.diverged_trial,
                    "message": o.message,
                }
                for o in self.outcomes.values()
            ],
        }


def _fmt(x: float) -> str:
    return "diverged" if not np.isfinite(x) else f"{x:.4f}" if x >= 1e-3 else f"{x:.2e}"


def _json_float(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _outcome(
    scenario: str,
    law: str,
    records: list[TrialRecord],
    n_trials: int,
    history: History | None,
    error: DivergenceError | None,
) -> RunOutcome:
    values = {m: np.full(n_trials, np.nan) for m in METRICS}
    for r in records:
        m = r.metrics
        values["position_error"][r.index] = float(m.max_abs_error.max())
        values["velocity_error"][r.index] = float(m.max_abs_velocity_error.max())
        values["rms_error"][r.index] = float(m.rms_error.max())
    return RunOutcome(
        scenario=scenario,
        law=law,
        history=history,
        position_error=frozen(values["position_error"]),
        velocity_error=frozen(values["velocity_error"]),
        rms_error=frozen(values["rms_error"]),
        diverged_trial=None if error is None else error.trial,
        message="" if error is None else str(error),
    )


def _run_scenario_batch(
    case: Case,
    laws: Sequence[LearningLaw],
    scenario: Scenario,
    options: dict[str, Any],
    common: dict[str, Any],
    collect: Callable[..., None],
) -> list[History] | None:
    """Every law of one scenario as one batch, or None where a batch cannot be used.

    The batch is :func:`~pd_ilc.ilc.batch.run_ilc_batch` on two threads; None for a scenario
    with its own plant (a batch has one robot) or when a member diverged.
    """
    if options["plant"] is not None:
        return None
    try:
        return run_ilc_batch(
            case.robot,
            case.trajectory,
            [
                Experiment(
                    law=law,
                    name=f"{law.name} / {scenario.name}",
                    progress=partial(collect, law=law.name),
                )
                for law in laws
            ],
            disturbance=options["disturbance"],
            initial_state=options["initial_state"],
            measurement_noise=options["measurement_noise"],
            integrator=options["integrator"],
            num_threads=min(2, os.cpu_count() or 1),
            **common,
        )
    except DivergenceError:
        return None


def compare(
    case: Case,
    laws: Sequence[LearningLaw | str],
    scenarios: Sequence[Scenario] | None = None,
    *,
    n_trials: int | None = None,
    duration: float | None = None,
    keep_histories: bool = True,
    progress: CompareProgress | None = None,
) -> Comparison:
    """Run every law in every scenario.

    A run whose trial diverges is kept, with its errors up to that trial and NaN after
    (a diverging law is a result, not an error).

    Args:
        case: the case (robot, trajectory, gains, trials, grid).
        laws: laws, or names of :data:`LAW_NAMES` built with the case's gains; names
            must be unique.
        scenarios: default :func:`standard_scenarios` (case).
        n_trials: override the case's number of trials.
        duration: override the case's trial length [s].
        keep_histories: keep every full history in the outcomes (memory: about
            n_steps x nv x 6 floats per trial).
        progress: callback after each trial.

    Returns:
        The comparison.

    Raises:
        ConfigError: a bad law, scenario or setting (the message names it).
    """
    built = [make_law(x, case) if isinstance(x, str) else x for x in laws]
    names = [law.name for law in built]
    if not built or len(set(names)) != len(names):
        raise ConfigError(
            f"give at least one law and unique law names, got {names}", name="laws", value=names
        )
    chosen = tuple(standard_scenarios(case) if scenarios is None else scenarios)
    scen_names = [s.name for s in chosen]
    if not chosen or len(set(scen_names)) != len(scen_names):
        raise ConfigError(
            f"give at least one scenario and unique scenario names, got {scen_names}",
            name="scenarios",
            value=scen_names,
        )
    run_case = replace(
        case,
        n_trials=case.n_trials if n_trials is None else n_trials,
        duration=case.duration if duration is None else duration,
    )
    outcomes: dict[tuple[str, str], RunOutcome] = {}
    for scenario in chosen:
        options = scenario.run_options(run_case)
        records: dict[str, list[TrialRecord]] = {law.name: [] for law in built}
        reported = dict.fromkeys(records, 0)  # trials already passed to `progress`

        def collect(
            j: int,
            n: int,
            record: TrialRecord,
            s: str = scenario.name,
            records: dict[str, list[TrialRecord]] = records,
            reported: dict[str, int] = reported,
            *,
            law: str,
        ) -> None:
            records[law].append(record)
            if progress is not None and j >= reported[law]:
                reported[law] = j + 1
                progress(s, law, j, n, record)

        common: dict[str, Any] = {
            "n_trials": run_case.n_trials,
            "duration": run_case.duration,
            "dt": run_case.dt,
        }
        histories = _run_scenario_batch(run_case, built, scenario, options, common, collect)
        if histories is not None:
            for law, done in zip(built, histories, strict=True):
                outcomes[(scenario.name, law.name)] = _outcome(
                    scenario.name,
                    law.name,
                    records[law.name],
                    run_case.n_trials,
                    done if keep_histories else None,
                    None,
                )
            continue
        # One by one (a plant scenario, or a member diverged: each run gets its own
        # outcome; the runs repeat the batch's trials bit for bit, not reported again).
        for law in built:
            records[law.name] = []
            history: History | None = None
            error: DivergenceError | None = None
            try:
                history = run_ilc(
                    run_case.robot,
                    run_case.trajectory,
                    law,
                    name=f"{law.name} / {scenario.name}",
                    progress=partial(collect, law=law.name),
                    **common,
                    **options,
                )
            except DivergenceError as exc:
                error = exc
            outcomes[(scenario.name, law.name)] = _outcome(
                scenario.name,
                law.name,
                records[law.name],
                run_case.n_trials,
                history if keep_histories else None,
                error,
            )
    metadata = {
        "robot": {"name": case.robot.name, "source": case.robot.source, "nv": case.nv},
        "duration": run_case.duration,
        "dt": run_case.dt,
        "laws": {law.name: law.describe() for law in built},
    }
    return Comparison(
        case=case.name,
        laws=tuple(names),
        scenarios=chosen,
        n_trials=run_case.n_trials,
        outcomes=outcomes,
        metadata=metadata,
    )
