"""Simulations of a sampled arm whose gains fail the stability check run, with one warning."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from pd_ilc.analysis.sampled_stability import UnstableGainsWarning
from pd_ilc.config.experiment import load_experiment
from pd_ilc.runs.runner import run_specs

ROOT = Path(__file__).resolve().parents[2]


def ur5(tmp_path: Path, case: str, controller: str) -> Path:
    """examples/ur5.toml on 0.2 s, 4 trials, with ``case`` lines and ``controller``."""
    text = (ROOT / "examples" / "ur5.toml").read_text(encoding="utf-8")
    text = text.replace("trials = 6", "trials = 4").replace("duration = 5.0", "duration = 0.2")
    path = tmp_path / "ur5.toml"
    path.write_text(text + case + controller, encoding="utf-8")
    return path


KHZ_DELAYED = "\n[controller]\nfrequency = 1000.0\ndelay = 1\n"


def test_the_uncapped_switched_law_runs_with_one_warning_naming_the_trial(tmp_path):
    experiment = load_experiment(ur5(tmp_path, "", KHZ_DELAYED))
    with pytest.warns(UnstableGainsWarning) as caught:
        (outcome,) = run_specs(experiment.runs(), failures=(Exception,))
    assert len(caught) == 1
    message = str(caught[0].message)
    assert message.startswith("run 'ur5': trial 3's gains (beta = 6) fail the sampled loop's")
    assert "the mode that grows moves wrist_1_joint 1" in message
    assert "the largest stable beta for these base gains is 4.2" in message
    assert message.endswith(
        "The simulation runs it all the same (a session would refuse the command)"
    )
    assert len(outcome.records) >= 3  # it ran: trials 0-2 at least


@pytest.mark.parametrize(
    ("case", "controller"),
    [
        ('beta_max = "stable"\n', KHZ_DELAYED),
        ("", ""),  # the continuous PD: nothing to check
        ("", '\n[controller]\nhold = "continuous"\n'),
    ],
)
def test_a_stable_cap_or_a_continuous_arm_runs_without_a_warning(tmp_path, case, controller):
    experiment = load_experiment(ur5(tmp_path, case, controller))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnstableGainsWarning)
        (outcome,) = run_specs(experiment.runs())
    assert outcome.ok
