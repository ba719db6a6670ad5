"""Every law of the registry can be named in an experiment file, a sweep and a comparison,
and gives the history of the same law built by hand."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import pd_ilc
from pd_ilc.config.experiment import load_experiment
from pd_ilc.config.paper import resolve_experiment
from pd_ilc.config.sweep import load_sweep
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import (
    LAWS,
    DTypeLaw,
    FixedPDLaw,
    GradientLaw,
    LearningLaw,
    NormOptimalLaw,
    PDFeedbackLaw,
    PTypeLaw,
    QFilteredPDLaw,
    QSwitchedPDLaw,
    SwitchedPDLaw,
    paper_schedule,
)
from pd_ilc.runs import sweep as sw
from pd_ilc.runs.compare import compare
from pd_ilc.runs.experiments import run_experiment
from pd_ilc.runs.scenarios import Scenario

K, D = 120.0, 60.0  # base gains Kp0, Kd0 [N m/rad, N m s/rad]


def by_hand(kind: str, kp: float = K, kd: float = D) -> LearningLaw:
    """The registry's law ``kind`` on gains (kp, kd), built from its class (the model-based
    ones on the paper's arm and qd, as the paper case's files give them)."""
    arm = {"robot": pd_ilc.load_robot("paper"), "trajectory": pd_ilc.paper_trajectory()}
    return {
        "switched": lambda: SwitchedPDLaw(kp0=kp, kd0=kd, schedule=paper_schedule),
        "fixed": lambda: FixedPDLaw(kp=kp, kd=kd),
        "pd-feedback": lambda: PDFeedbackLaw(kp=kp, kd=kd),
        "p-type": lambda: PTypeLaw(learning_gain=kp, kp=kp, kd=kd),
        "d-type": lambda: DTypeLaw(learning_gain=kd, kp=kp, kd=kd),
        "q-filtered": lambda: QFilteredPDLaw(kp=kp, kd=kd, cutoff=10.0),
        "q-switched": lambda: QSwitchedPDLaw(kp=kp, kd=kd, cutoff=10.0, schedule=paper_schedule),
        "norm-optimal": lambda: NormOptimalLaw(kp=kp, kd=kd, **arm),
        "gradient": lambda: GradientLaw(kp=kp, kd=kd, **arm),
    }[kind]()


def test_the_table_covers_the_registry():
    assert {by_hand(kind).name for kind in LAWS} == set(LAWS)


def _assert_same(a: pd_ilc.History, b: pd_ilc.History) -> None:
    assert len(a.trials) == len(b.trials)
    for x, y in zip(a.trials, b.trials, strict=True):
        assert x.beta == y.beta
        np.testing.assert_array_equal(x.result.q, y.result.q)
        np.testing.assert_array_equal(x.result.torque, y.result.torque)


def _experiment(folder: Path) -> Path:
    cases = "".join(
        f'[[case]]\nname = "{kind}"\nlaw = "{kind}"\nkp0 = {K}\nkd0 = {D}\n' for kind in LAWS
    )
    path = folder / "laws.toml"
    path.write_text(
        textwrap.dedent(
            """\
            name = "laws"
            [robot]
            source = "paper"
            [trajectory]
            type = "paper"
            [run]
            trials = 3
            duration = 0.3
            [disturbance]
            paper = { amplitude = 1.0 }
            """
        )
        + cases,
        encoding="utf-8",
    )
    return path


def test_every_law_in_an_experiment_file(tmp_path, paper_robot):
    result = run_experiment(_experiment(tmp_path))
    assert list(result.histories) == list(LAWS)
    for kind, history in result.histories.items():
        alone = pd_ilc.run_ilc(
            paper_robot,
            pd_ilc.paper_trajectory(),
            by_hand(kind),
            n_trials=3,
            duration=0.3,
            disturbance=pd_ilc.PaperDisturbance(1.0),
            name=kind,
        )
        _assert_same(history, alone)
        assert history.metadata["law"]["law"] == alone.metadata["law"]["law"]


def test_case_keys_are_checked_per_law(tmp_path):
    path = _experiment(tmp_path)
    text = path.read_text()
    bad = text.replace('law = "p-type"\n', 'law = "p-type"\nschedule = "paper"\n')
    path.write_text(bad)
    with pytest.raises(ConfigError, match=r"'case\.schedule': the p-type law has no schedule"):
        load_experiment(path)
    path.write_text(text.replace('law = "fixed"\n', 'law = "fixed"\nq_cutoff = 5.0\n'))
    with pytest.raises(ConfigError, match=r"'case\.q_cutoff': the fixed law has no Q filter"):
        load_experiment(path)
    path.write_text(text.replace('law = "fixed"', 'law = "ilc"'))
    with pytest.raises(ConfigError, match=r"'case\.law': must be one of 'switched', 'fixed'"):
        load_experiment(path)
    path.write_text(text.replace('law = "q-filtered"\n', 'law = "q-filtered"\nq_cutoff = 5.0\n'))
    law = load_experiment(path).run_of("q-filtered").law
    assert isinstance(law, QFilteredPDLaw) and law.cutoff == 5.0


def test_every_law_in_a_sweep(tmp_path, paper_robot):
    names = ", ".join(f'"{kind}"' for kind in LAWS)
    path = tmp_path / "sweep.toml"
    path.write_text(
        f'base = "paper"\n[run]\ntrials = 2\nduration = 0.3\n[parameters]\nlaw = [{names}]\n',
        encoding="utf-8",
    )
    spec = load_sweep(path)
    assert spec.figure_axes()[2] == "law"
    results = sw.run_points(spec, spec.points())
    # a point runs with the experiment's integrator, as `pd-ilc run` of it does
    kw = {"n_trials": 2, "duration": 0.3}
    for result in results:
        kind = result["params"]["law"]
        assert result["status"] == "ok" and result["law"] == kind
        history = pd_ilc.run_ilc(
            paper_robot,
            pd_ilc.paper_trajectory(),
            by_hand(kind, 210.0, 210.0),
            disturbance=pd_ilc.PaperDisturbance(1.0),
            **kw,
        )
        errors = [t["max_abs_error"] for t in result["trials"]]
        np.testing.assert_array_equal(errors, history.metric("max_abs_error"))
        assert [t["beta"] for t in result["trials"]] == [tr.beta for tr in history.trials]


def test_a_bad_law_in_a_sweep_names_it(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('base = "paper"\n[parameters]\nlaw = ["ilc"]\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"'parameters\.law': must be one of \['switched'"):
        load_sweep(path)
    path.write_text(
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.1\n'
        '[parameters]\nlaw = ["p-type"]\nschedule = ["paper"]\n',
        encoding="utf-8",
    )
    spec = load_sweep(path)
    (result,) = sw.run_points(spec, spec.points())
    assert result["status"] == "failed"
    assert "the p-type law has no schedule" in result["error"]


def test_every_law_in_a_comparison(paper_robot):
    experiment = resolve_experiment("paper")
    res = compare(
        experiment, list(LAWS), [Scenario("repeatable", "test")], n_trials=2, duration=0.3
    )
    for kind in LAWS:
        alone = pd_ilc.run_ilc(
            paper_robot,
            pd_ilc.paper_trajectory(),
            by_hand(kind, 210.0, 210.0),
            n_trials=2,
            duration=0.3,
            disturbance=pd_ilc.PaperDisturbance(1.0),
        )
        history = res.outcome("repeatable", kind).history
        assert history is not None
        _assert_same(history, alone)
