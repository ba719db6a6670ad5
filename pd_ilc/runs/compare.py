"""Comparison and robustness study: several learning laws over several scenarios.

An :class:`~pd_ilc.config.experiment.Experiment` gives the robot, the task, the nominal
disturbance, the trials and the base gains Kp0, Kd0 (:meth:`Experiment.base_law
<pd_ilc.config.experiment.Experiment.base_law>`); :func:`resolve_experiment` reads
``"paper"`` or an experiment file. A :class:`~pd_ilc.runs.scenarios.Scenario` says what
changes in the runs; :func:`~pd_ilc.runs.scenarios.standard_scenarios` builds the study's
six. :func:`compare` runs every law (an object, or a name of the law registry
:data:`pd_ilc.ilc.laws.LAWS` built on the base gains) in every scenario through the runner
and returns a :class:`Comparison`, whose tables (CSV, Markdown) and figures
(:mod:`pd_ilc.plots`) are what the study reports.

Every number in a comparison is a trial metric of a :class:`~pd_ilc.ilc.history.History`:
``position_error`` = max over joints of max_t |e| [rad] (the history's ``max_abs_error``),
``velocity_error`` = max over joints of max_t |e'| [rad/s], ``rms_error`` = max over
joints of the RMS of e [rad]; the true errors, also when the controller saw noisy
measurements.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._arguments import check_argument, check_arguments
from .._files import atomic_write_text
from .._validation import FloatArray, as_gain_matrix, frozen
from ..config.experiment import Experiment
from ..errors import ConfigError, DivergenceError
from ..ilc.history import History, TrialRecord
from ..ilc.laws import LAWS, LearningLaw
from .runner import RunSpecOutcome, run_specs
from .scenarios import (
    SCENARIO_NAMES,
    PayloadChange,
    ScaledDisturbance,
    Scenario,
    standard_scenarios,
)

#: Progress callback of :func:`compare`: (scenario, law, trial, n_trials, record).
CompareProgress = Callable[[str, str, int, int, TrialRecord], None]

METRICS = ("position_error", "velocity_error", "rms_error")
_UNITS = {"position_error": "rad", "velocity_error": "rad/s", "rms_error": "rad"}
#: The laws ``pd-ilc compare`` runs by default: those of :data:`pd_ilc.ilc.laws.LAWS` but
#: the model-based ones, which cost a lifted model per trial (a comparison can name any).
DEFAULT_LAWS: tuple[str, ...] = tuple(k for k, info in LAWS.items() if not info.model_based)


def named_law(name: str, experiment: Experiment) -> LearningLaw:
    """The registry law ``name`` built on the experiment's base gains (and schedule).

    Raises:
        ConfigError: an unknown name (the message lists the names), or the experiment has
            no base gains.
    """
    base = experiment.base_law()
    nv = experiment.robot.nv
    matrices = replace(
        base, kp0=as_gain_matrix(base.kp0, nv, "kp0"), kd0=as_gain_matrix(base.kd0, nv, "kd0")
    )
    return matrices.as_kind(name).build()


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
            atomic_write_text(Path(path), text)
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
    scenario: str, law: str, n_trials: int, done: RunSpecOutcome, keep: bool
) -> RunOutcome:
    values = {m: np.full(n_trials, np.nan) for m in METRICS}
    for r in done.records:
        m = r.metrics
        values["position_error"][r.index] = float(m.max_abs_error.max())
        values["velocity_error"][r.index] = float(m.max_abs_velocity_error.max())
        values["rms_error"][r.index] = float(m.rms_error.max())
    error = done.error
    return RunOutcome(
        scenario=scenario,
        law=law,
        history=done.history if keep else None,
        position_error=frozen(values["position_error"]),
        velocity_error=frozen(values["velocity_error"]),
        rms_error=frozen(values["rms_error"]),
        diverged_trial=None if error is None else getattr(error, "trial", None),
        message="" if error is None else str(error),
    )


def compare(
    case: Experiment,
    laws: Sequence[LearningLaw | str],
    scenarios: Sequence[Scenario] | None = None,
    *,
    n_trials: int | None = None,
    duration: float | None = None,
    keep_histories: bool = True,
    progress: CompareProgress | None = None,
) -> Comparison:
    """Run every law in every scenario (:func:`pd_ilc.runs.runner.run_specs`).

    A run whose trial diverges is kept, with its errors up to that trial and NaN after
    (a diverging law is a result, not an error). Runs that can share a batch (the laws of
    the scenarios without a plant of their own) are stepped together.

    Args:
        case: the experiment (robot, trajectory, base gains, trials, grid).
        laws: laws, or names of :data:`pd_ilc.ilc.laws.LAWS` built on the experiment's
            base gains; names must be unique.
        scenarios: default :func:`~pd_ilc.runs.scenarios.standard_scenarios` (case).
        n_trials: override the experiment's number of trials.
        duration: override the experiment's trial length [s].
        keep_histories: keep every full history in the outcomes (memory: about
            n_steps x nv x 6 floats per trial).
        progress: callback after each trial.

    Returns:
        The comparison.

    Raises:
        ConfigError: a bad law, scenario or setting (the message names it).
    """
    check_argument(case, "experiment", "case")
    check_arguments(law_names=laws, scenarios=scenarios)
    built = [named_law(x, case) if isinstance(x, str) else x for x in laws]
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
    run_case = case.replace(
        n_trials=case.settings.n_trials if n_trials is None else n_trials,
        duration=case.settings.duration if duration is None else duration,
    )
    pairs = [(scenario, law) for scenario in chosen for law in built]
    specs = [scenario.run_spec(run_case, law) for scenario, law in pairs]

    def report(index: int, j: int, n: int, record: TrialRecord) -> None:
        if progress is not None:
            scenario, law = pairs[index]
            progress(scenario.name, law.name, j, n, record)

    done = run_specs(specs, progress=report, failures=(DivergenceError,))
    outcomes = {
        (scenario.name, law.name): _outcome(
            scenario.name, law.name, run_case.settings.n_trials, result, keep_histories
        )
        for (scenario, law), result in zip(pairs, done, strict=True)
    }
    metadata = {
        "robot": {"name": case.robot.name, "source": case.robot.source, "nv": case.robot.nv},
        "duration": run_case.settings.duration,
        "dt": run_case.settings.dt,
        "laws": {law.name: law.describe() for law in built},
    }
    return Comparison(
        case=case.name,
        laws=tuple(names),
        scenarios=chosen,
        n_trials=run_case.settings.n_trials,
        outcomes=outcomes,
        metadata=metadata,
    )


__all__ = [
    "DEFAULT_LAWS",
    "METRICS",
    "SCENARIO_NAMES",
    "CompareProgress",
    "Comparison",
    "PayloadChange",
    "RunOutcome",
    "ScaledDisturbance",
    "Scenario",
    "compare",
    "named_law",
    "standard_scenarios",
]
