"""RunSpec and LawSpec, and the runs an experiment describes."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.config.experiment import bundled_experiment, load_experiment
from pd_ilc.config.run_spec import LawSpec, RunSpec
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.laws import FixedPDLaw, SwitchedPDLaw, paper_schedule
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.sim import RunSettings

TRAJECTORY = pd_ilc.paper_trajectory()


def test_law_spec_builds_the_registry_law():
    spec = LawSpec("switched", kp0=210.0, kd0=100.0)
    law = spec.build("mine")
    assert isinstance(law, SwitchedPDLaw) and law.name == "mine"
    assert law.schedule is paper_schedule
    fixed = spec.as_kind("fixed")
    assert fixed.schedule is None and isinstance(fixed.build(), FixedPDLaw)
    doubled = spec.scaled(2.0).build()
    assert isinstance(doubled, SwitchedPDLaw)
    np.testing.assert_array_equal(doubled.kp0, 420.0)
    with pytest.raises(ConfigError, match=r"unknown law 'ilc'; choose from \['switched'"):
        LawSpec("ilc", kp0=1.0, kd0=1.0)
    with pytest.raises(ConfigError, match=r"n_trials must be a positive integer, got 0"):
        RunSpec(pd_ilc.load_robot("paper"), TRAJECTORY, law, settings=RunSettings(n_trials=0))


def test_an_experiment_describes_one_run_per_case():
    exp = load_experiment(bundled_experiment("paper"))
    runs = exp.runs()
    assert [r.name for r in runs] == ["switched", "fixed"]
    for run, case in zip(runs, exp.cases, strict=True):
        assert run.law is case.law and run.law_spec is case.law_spec
        assert (run.robot, run.trajectory, run.settings.disturbance) == (
            exp.robot,
            exp.trajectory,
            exp.settings.disturbance,
        )
        assert (run.settings.n_trials, run.settings.duration, run.settings.dt) == (6, 5.0, 1e-3)
        assert run.settings.integrator == exp.settings.integrator
    assert len({r.batch_key for r in runs}) == 1
    assert exp.run_of("fixed").law is exp.cases[1].law
    with pytest.raises(ConfigError, match=r"experiment 'paper' has no case 'nope'; its cases"):
        exp.run_of("nope")
    base = exp.base_law()
    assert (base.kind, base.kp0, base.kd0, base.schedule) == (
        "switched",
        210.0,
        210.0,
        paper_schedule,
    )


def test_a_run_becomes_one_member_of_the_loop(paper_robot):
    noise = GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=2)
    spec = RunSpec(
        paper_robot,
        TRAJECTORY,
        FixedPDLaw(kp=1.0, kd=1.0),
        settings=RunSettings(measurement_noise=noise, torque_limit=np.array([5.0, 5.0])),
    )
    member = spec.member(progress=print)
    assert member.name == "fixed" and member.law is spec.law
    assert member.settings.measurement_noise is noise and member.progress is print
    np.testing.assert_array_equal(member.settings.torque_limit, [5.0, 5.0])
    assert member.resume_from == () and member.settings.plant is None
