"""The runner: a batch equals its members run alone; failures, progress and resume."""

from __future__ import annotations

import numpy as np
import pytest
from _laws import BlowupLaw

import pd_ilc
from pd_ilc.config.run_spec import RunSpec
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.ilc.laws import FixedPDLaw, PTypeLaw, SwitchedPDLaw
from pd_ilc.model.disturbance import RandomDisturbance
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.runs.runner import run_specs
from pd_ilc.runs.scenarios import PayloadChange, with_last_link_payload
from pd_ilc.sim import RunSettings

TRAJECTORY = pd_ilc.paper_trajectory()


def _specs(robot: pd_ilc.RobotModel) -> list[RunSpec]:
    """Members that differ in all a batch lets them differ in."""
    loaded = with_last_link_payload(robot, 1.5)
    base = RunSpec(
        robot,
        TRAJECTORY,
        SwitchedPDLaw(210.0, 210.0),
        settings=RunSettings(n_trials=3, duration=0.3),
    )
    return [
        base,
        base.replace(law=FixedPDLaw(kp=100.0, kd=50.0), disturbance=pd_ilc.PaperDisturbance(2.0)),
        base.replace(
            law=PTypeLaw(learning_gain=80.0, kp=80.0, kd=40.0),
            disturbance=RandomDisturbance(std=0.5, bandwidth=3.0, seed=3, nv=2),
            measurement_noise=GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=1),
        ),
        base.replace(name="start-off", initial_state=(np.array([0.05, 1.0]), np.zeros(2))),
        base.replace(name="limited", torque_limit=np.array([40.0, 20.0])),
        base.replace(name="loaded", plant=loaded),
        base.replace(name="changes", plant=PayloadChange(robot, loaded, 1)),
    ]


def _same(a: pd_ilc.History, b: pd_ilc.History) -> None:
    assert a.name == b.name and a.metadata == b.metadata
    assert len(a.trials) == len(b.trials)
    for x, y in zip(a.trials, b.trials, strict=True):
        np.testing.assert_array_equal(x.result.q, y.result.q)
        np.testing.assert_array_equal(x.result.torque, y.result.torque)
        np.testing.assert_array_equal(x.feedforward, y.feedforward)


def test_a_batch_equals_its_members_alone(paper_robot):
    specs = _specs(paper_robot)
    assert len({spec.batch_key for spec in specs}) == 1  # one batch
    batched = run_specs(specs)
    for spec, outcome in zip(specs, batched, strict=True):
        (alone,) = run_specs([spec])
        assert outcome.spec is spec and outcome.ok
        _same(outcome.result(), alone.result())
        # and the learning loop's own single run
        direct = pd_ilc.run_ilc(
            spec.robot,
            spec.trajectory,
            spec.law,
            n_trials=3,
            duration=0.3,
            name=spec.name,
            disturbance=spec.settings.disturbance,
            initial_state=spec.settings.initial_state,
            measurement_noise=spec.settings.measurement_noise,
            plant=spec.settings.plant,
            torque_limit=spec.settings.torque_limit,
        )
        _same(outcome.result(), direct)


def test_runs_that_cannot_share_a_batch_get_their_own(paper_robot):
    base = RunSpec(
        paper_robot, TRAJECTORY, FixedPDLaw(kp=100.0, kd=50.0), settings=RunSettings(n_trials=2)
    )
    keys = {
        base.batch_key,
        base.replace(duration=1.0).batch_key,
        base.replace(n_trials=3).batch_key,
        base.replace(integrator=pd_ilc.Rodas3(rtol=1e-5)).batch_key,
        base.replace(trajectory=pd_ilc.paper_trajectory()).batch_key,
    }
    assert len(keys) == 5
    assert base.replace(law=SwitchedPDLaw(1.0, 1.0)).batch_key == base.batch_key


def test_failures_are_outcomes_and_progress_reports_each_trial_once(paper_robot):
    good = RunSpec(
        paper_robot, TRAJECTORY, FixedPDLaw(kp=100.0, kd=50.0), settings=RunSettings(n_trials=3)
    )
    good = good.replace(duration=0.2)
    bad = good.replace(law=BlowupLaw())
    seen: list[tuple[int, int]] = []
    out = run_specs(
        [bad, good], failures=(DivergenceError,), progress=lambda i, j, n, r: seen.append((i, j))
    )
    assert sorted(seen) == [(0, 0), (1, 0), (1, 1), (1, 2)]
    assert not out[0].ok and out[0].history is None and len(out[0].records) == 1
    assert isinstance(out[0].error, DivergenceError) and out[0].error.trial == 1
    assert out[1].ok and len(out[1].result().trials) == 3
    with pytest.raises(DivergenceError, match=r"trial 1 \(beta = 1\)"):
        run_specs([bad, good])
    with pytest.raises(DivergenceError, match=r"trial 1"):
        out[0].result()


def test_a_bad_member_fails_alone_when_asked(paper_robot):
    """A batch that raises (not a divergence) runs again one by one: only that run fails."""
    good = RunSpec(
        paper_robot, TRAJECTORY, FixedPDLaw(kp=100.0, kd=50.0), settings=RunSettings(n_trials=2)
    )
    good = good.replace(duration=0.2)
    bad = good.replace(law=SwitchedPDLaw(100.0, 50.0, schedule=[1.0, 0.5]))
    with pytest.raises(ConfigError, match=r"beta\(1\) = 0\.5"):
        run_specs([good, bad])
    first, second = run_specs([good, bad], failures=(Exception,))
    assert first.ok and not second.ok and second.records == ()
    assert isinstance(second.error, ConfigError)


def test_resume_continues_bit_for_bit(paper_robot):
    spec = RunSpec(
        paper_robot, TRAJECTORY, SwitchedPDLaw(210.0, 210.0), settings=RunSettings(n_trials=3)
    )
    spec = spec.replace(duration=0.3, disturbance=pd_ilc.PaperDisturbance(1.0))
    full = run_specs([spec])[0].result()
    other = spec.replace(law=FixedPDLaw(kp=210.0, kd=210.0))
    seen: list[tuple[int, int]] = []
    resumed, fresh = run_specs(
        [spec, other],
        resume=[full.trials[:2], ()],
        progress=lambda i, j, n, r: seen.append((i, j)),
    )
    _same(resumed.result(), full)
    assert resumed.result().trials[0] is full.trials[0]
    assert sorted(seen) == [(0, 2), (1, 0), (1, 1), (1, 2)]
    assert fresh.ok
    with pytest.raises(ConfigError, match=r"resume has 1 entries for 2 runs"):
        run_specs([spec, other], resume=[()])
