"""The one learning loop: members with their own plant, resume point and fate in a batch."""

from __future__ import annotations

import numpy as np
import pytest
from _same import assert_same_result

import pd_ilc
from pd_ilc.errors import ConfigError, DivergenceError
from pd_ilc.ilc.laws import PTypeLaw
from pd_ilc.ilc.loop import LearningOutcome, LearningRun, learn, run_ilc, run_ilc_batch
from pd_ilc.model.disturbance import RandomDisturbance, SumDisturbance
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.model.plant_changes import scale_inertias
from pd_ilc.sim import RunSettings, TrialSettings

TRAJ = pd_ilc.paper_trajectory()
DIST = pd_ilc.PaperDisturbance()
KW = {"n_trials": 3, "duration": 0.3, "disturbance": DIST}
SERIES = ("q", "dq", "e", "de", "torque")


def _assert_identical(a: pd_ilc.History, b: pd_ilc.History) -> None:
    """Bit for bit: same name, metadata, gains, feedforwards and recorded series."""
    assert a.name == b.name
    assert a.metadata == b.metadata
    assert a.n_trials == b.n_trials
    np.testing.assert_array_equal(a.qd, b.qd)
    for ra, rb in zip(a.trials, b.trials, strict=True):
        assert ra.index == rb.index and ra.beta == rb.beta
        np.testing.assert_array_equal(ra.kp, rb.kp)
        np.testing.assert_array_equal(ra.kd, rb.kd)
        np.testing.assert_array_equal(ra.feedforward, rb.feedforward)
        for s in SERIES:
            np.testing.assert_array_equal(getattr(ra.result, s), getattr(rb.result, s), s)
        assert ra.result.n_steps_taken == rb.result.n_steps_taken


class _RunawayLaw(pd_ilc.FixedPDLaw):
    """Fixed gains, and a huge destabilising feedforward in trial 1."""

    def feedforward(self, trial, previous, n_steps, nv):
        return np.full((n_steps, nv), 1e7 if trial == 1 else 0.0)


@pytest.fixture(scope="module")
def heavy(paper_robot):
    return scale_inertias(paper_robot, 1.3)


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_member_with_its_own_plant_equals_its_run_alone(paper_robot, heavy, backend):
    kw = {**KW, "integrator": pd_ilc.Rodas3(backend=backend)}
    switched = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)
    fixed = pd_ilc.FixedPDLaw(kp=300.0, kd=300.0)
    outcomes = learn(
        paper_robot,
        TRAJ,
        [
            LearningRun(switched),
            LearningRun(fixed, settings=TrialSettings(plant=heavy), name="heavy"),
        ],
        **kw,
    )
    assert [o.error for o in outcomes] == [None, None]
    _assert_identical(outcomes[0].history, run_ilc(paper_robot, TRAJ, switched, **kw))
    alone = run_ilc(paper_robot, TRAJ, fixed, plant=heavy, name="heavy", **kw)
    _assert_identical(outcomes[1].history, alone)
    # The plant is recorded as what was simulated, not as the nominal robot.
    assert outcomes[0].history.metadata["plant"] == "nominal"
    plant_meta = outcomes[1].history.metadata["plant"]
    assert plant_meta != "nominal" and plant_meta["name"] == heavy.name
    # The heavier arm tracks differently.
    assert not np.array_equal(
        outcomes[1].history.trials[0].result.q,
        run_ilc(paper_robot, TRAJ, fixed, **kw).trials[0].result.q,
    )


def test_plant_schedule_per_trial_in_a_batch(paper_robot, heavy):
    """A member whose plant changes between trials joins the nominal batch when they agree."""
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    schedule = lambda j: heavy if j >= 1 else paper_robot  # noqa: E731
    outcomes = learn(
        paper_robot,
        TRAJ,
        [LearningRun(law), LearningRun(law, settings=TrialSettings(plant=schedule), name="b")],
        **KW,
    )
    alone = run_ilc(paper_robot, TRAJ, law, plant=schedule, name="b", **KW)
    _assert_identical(outcomes[1].history, alone)
    np.testing.assert_array_equal(
        outcomes[0].history.trials[0].result.q, outcomes[1].history.trials[0].result.q
    )
    assert outcomes[1].history.metadata["plant"] != "nominal"


def test_shared_plant_is_recorded(paper_robot, heavy):
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    (outcome,) = learn(paper_robot, TRAJ, [LearningRun(law)], plant=heavy, **KW)
    assert outcome.history.metadata["plant"]["name"] == heavy.name
    _assert_identical(outcome.history, run_ilc(paper_robot, TRAJ, law, plant=heavy, **KW))


def test_resume_in_a_batch_equals_the_uninterrupted_run(paper_robot):
    noise = GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=5)
    runs = [
        LearningRun(
            pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0),
            settings=TrialSettings(measurement_noise=noise),
        ),
        LearningRun(pd_ilc.QFilteredPDLaw(kp=300.0, kd=300.0, cutoff=20.0)),
    ]
    full = learn(paper_robot, TRAJ, runs, **KW)
    resumed = learn(
        paper_robot,
        TRAJ,
        [
            LearningRun(
                runs[0].law,
                settings=TrialSettings(measurement_noise=noise),
                resume_from=full[0].history.trials[:2],
            ),
            LearningRun(runs[1].law, resume_from=full[1].history.trials[:1]),
        ],
        **KW,
    )
    for a, b in zip(resumed, full, strict=True):
        _assert_identical(a.history, b.history)
    assert resumed[0].history.trials[0] is full[0].history.trials[0]


def test_diverging_member_stops_and_the_others_finish(paper_robot):
    good = [pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0), pd_ilc.FixedPDLaw(kp=300.0, kd=300.0)]
    runs = [LearningRun(good[0]), LearningRun(_RunawayLaw(kp=10.0, kd=10.0)), LearningRun(good[1])]
    outcomes = learn(paper_robot, TRAJ, runs, **KW)
    assert all(isinstance(o, LearningOutcome) for o in outcomes)
    bad = outcomes[1]
    assert isinstance(bad.error, DivergenceError)
    assert bad.error.trial == 1 and bad.error.cause == "control"
    assert str(bad.error).startswith("trial 1 (beta = 1): the closed loop diverged")
    assert bad.history.n_trials == 1 and bad.history.trials[0].index == 0
    for outcome, law in zip((outcomes[0], outcomes[2]), good, strict=True):
        assert outcome.error is None
        _assert_identical(outcome.history, run_ilc(paper_robot, TRAJ, law, **KW))
    # Alone, the same run raises the same error; a batch raises it naming the member.
    with pytest.raises(DivergenceError, match=r"^trial 1 \(beta = 1\): the closed") as alone:
        run_ilc(paper_robot, TRAJ, runs[1].law, **KW)
    assert str(alone.value) == str(bad.error) and alone.value.time == bad.error.time
    with pytest.raises(
        DivergenceError, match=r"^experiment 1 \(fixed\), trial 1 \(beta = 1\): the closed"
    ) as batched:
        run_ilc_batch(paper_robot, TRAJ, [good[0], runs[1].law, good[1]], **KW)
    assert batched.value.trial == 1 and batched.value.time == bad.error.time
    # Failing fast: every run stops at that trial and keeps the trials before it.
    fast = learn(paper_robot, TRAJ, runs, stop_at_divergence=True, **KW)
    assert [o.history.n_trials for o in fast] == [1, 1, 1]
    assert [o.error is None for o in fast] == [True, False, True]
    assert str(fast[1].error) == str(bad.error)
    np.testing.assert_array_equal(
        fast[2].history.trials[0].result.q, outcomes[2].history.trials[0].result.q
    )


def test_divergence_in_the_first_trial_leaves_an_empty_history(paper_robot):
    class Runaway0(pd_ilc.FixedPDLaw):
        def feedforward(self, trial, previous, n_steps, nv):
            return np.full((n_steps, nv), 1e7)

    (outcome,) = learn(paper_robot, TRAJ, [LearningRun(Runaway0(kp=10.0, kd=10.0))], **KW)
    assert outcome.error is not None and outcome.error.trial == 0
    assert outcome.history.n_trials == 0


def test_bad_runs_name_the_value(paper_robot):
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    with pytest.raises(ConfigError, match="runs is empty; give at least one LearningRun"):
        learn(paper_robot, TRAJ, [])
    with pytest.raises(ConfigError, match=r"runs\[0\] must be a LearningRun, got FixedPDLaw"):
        learn(paper_robot, TRAJ, [law])  # type: ignore[list-item]
    with pytest.raises(ConfigError, match=r"n_trials must be a positive integer, got 1\.5"):
        learn(paper_robot, TRAJ, [LearningRun(law)], n_trials=1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="num_threads must be a positive integer"):
        learn(paper_robot, TRAJ, [LearningRun(law)], num_threads=0)
    with pytest.raises(
        ConfigError, match=r"the plant of trial 0 must be a RobotModel or a Plant with 2"
    ):
        learn(
            paper_robot,
            TRAJ,
            [LearningRun(law, settings=TrialSettings(plant=lambda j: "ur5"))],
            duration=0.05,
        )
    done = run_ilc(paper_robot, TRAJ, law, n_trials=2, duration=0.05).trials
    with pytest.raises(ConfigError, match="resume_from holds 2 trials but the run has only 1"):
        learn(paper_robot, TRAJ, [LearningRun(law, resume_from=done)], n_trials=1, duration=0.05)
    with pytest.raises(ConfigError, match="trial 0 of resume_from has another time grid"):
        learn(paper_robot, TRAJ, [LearningRun(law, resume_from=done)], duration=0.1)


def test_the_settings_are_declared_once_and_every_front_door_takes_them(paper_robot):
    """learn, run_ilc and run_ilc_batch take one RunSettings (its keys as keyword
    conveniences, declared once as its fields); LearningRun holds a run's own conditions
    as a TrialSettings (in the spirit of python-control's kwargs test)."""
    import dataclasses
    import inspect

    from pd_ilc.sim import RUN_KEYS, TRIAL_KEYS, RunSettings, TrialSettings

    assert tuple(f.name for f in dataclasses.fields(RunSettings)) == RUN_KEYS
    assert set(TRIAL_KEYS) < set(RUN_KEYS)
    assert {"n_trials", "duration", "dt", "integrator"} == set(RUN_KEYS) - set(TRIAL_KEYS)
    for door in (learn, run_ilc, run_ilc_batch):
        params = inspect.signature(door).parameters
        assert params["settings"].default is None
        assert params["keys"].kind is inspect.Parameter.VAR_KEYWORD
        assert not set(params) & set(RUN_KEYS), door.__name__  # no second declaration
    assert {f.name for f in dataclasses.fields(LearningRun)} == {
        "law",
        "name",
        "settings",
        "resume_from",
        "progress",
        "initial_feedforward",  # a learning input (trial 0's Tff), not a trial condition
    }
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    limit = np.array([40.0, 15.0])
    by_keys = run_ilc(paper_robot, TRAJ, law, n_trials=2, duration=0.2, torque_limit=limit)
    by_object = run_ilc(
        paper_robot, TRAJ, law, RunSettings(n_trials=2, duration=0.2, torque_limit=limit)
    )
    _assert_same_history(by_keys, by_object)
    member = LearningRun(law, settings=TrialSettings(torque_limit=limit))
    (batch,) = learn(paper_robot, TRAJ, [member], n_trials=2, duration=0.2)
    _assert_same_history(batch.history, by_keys)
    with pytest.raises(ConfigError, match=r"unknown setting 'torque_limt' \(did you mean "):
        run_ilc(paper_robot, TRAJ, law, torque_limt=limit)


# -- run_ilc_batch: several runs, raising (what pd-ilc 0.1's batch did) ------------------
PYTHON = pd_ilc.Rodas3(backend="python")


def _assert_same_history(a, b):
    assert a.name == b.name
    assert a.metadata == b.metadata
    assert a.n_trials == b.n_trials
    np.testing.assert_array_equal(a.qd, b.qd)
    for ra, rb in zip(a.trials, b.trials, strict=True):
        assert ra.index == rb.index and ra.beta == rb.beta
        np.testing.assert_array_equal(ra.kp, rb.kp)
        np.testing.assert_allclose(ra.feedforward, rb.feedforward, rtol=0, atol=1e-10)
        assert_same_result(ra.result, rb.result, tol=1e-12)


@pytest.mark.slow
def test_run_ilc_batch_equals_run_ilc(paper_robot):
    """Laws, schedules, non-repeatable disturbances, noise seeds and initial errors differ."""
    x0 = (np.array([0.02, 1.01]), np.array([3.0, 0.1]))
    rand = SumDisturbance((DIST, RandomDisturbance(std=1.0, bandwidth=4.0, seed=7, nv=2)))
    experiments = [
        LearningRun(law=pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)),
        LearningRun(
            law=pd_ilc.FixedPDLaw(kp=210.0, kd=210.0), settings=TrialSettings(initial_state=x0)
        ),
        LearningRun(
            law=PTypeLaw(learning_gain=300.0, kp=300.0, kd=300.0),
            settings=TrialSettings(
                disturbance=rand, measurement_noise=GaussianNoise(q_std=1e-4, dq_std=1e-3, seed=5)
            ),
            name="p-noisy",
        ),
        pd_ilc.SwitchedPDLaw(kp0=100.0, kd0=150.0, schedule=[1.0, 3.0, 9.0], name="fast"),
    ]
    kw = {"n_trials": 3, "duration": 0.3, "disturbance": DIST}
    batch = run_ilc_batch(paper_robot, TRAJ, experiments, num_threads=2, integrator=PYTHON, **kw)
    singles = []
    for ex in experiments:
        if isinstance(ex, LearningRun):
            singles.append(
                pd_ilc.run_ilc(
                    paper_robot,
                    TRAJ,
                    ex.law,
                    RunSettings(integrator=PYTHON, **kw).with_conditions(ex.settings),
                    name=ex.name,
                )
            )
        else:
            singles.append(pd_ilc.run_ilc(paper_robot, TRAJ, ex, integrator=PYTHON, **kw))
    for a, b in zip(batch, singles, strict=True):
        _assert_same_history(a, b)


def test_progress_callbacks_per_experiment(paper_robot):
    seen: list[tuple[str, int]] = []
    laws = [
        LearningRun(
            law=pd_ilc.FixedPDLaw(kp=210.0, kd=210.0),
            progress=lambda j, n, r: seen.append(("a", j)),
        ),
        LearningRun(
            law=pd_ilc.FixedPDLaw(kp=300.0, kd=300.0),
            progress=lambda j, n, r: seen.append(("b", j)),
        ),
    ]
    run_ilc_batch(paper_robot, TRAJ, laws, n_trials=2, duration=0.1)
    assert sorted(seen) == [("a", 0), ("a", 1), ("b", 0), ("b", 1)]


def test_an_empty_batch_names_the_value(paper_robot):
    with pytest.raises(ConfigError, match="laws is empty"):
        run_ilc_batch(paper_robot, TRAJ, [])


def test_a_history_records_the_locked_joints_of_its_robot(tmp_path):
    """So that the robot can be loaded (and drawn) again as it was: locked at its values."""
    arm = pd_ilc.load_robot("paper", joints=["joint1"], locked={"joint2": 0.3})
    traj = pd_ilc.SumOfSines(
        amplitudes=[[0.2]], frequencies=[[3.0]], phases=[[0.0]], offsets=[0.0]
    )
    law = pd_ilc.FixedPDLaw(kp=210.0, kd=210.0)
    history = run_ilc(arm, traj, law, n_trials=1, duration=0.05)
    recorded = history.metadata["robot"]
    assert recorded["locked"] == {"joint2": [0.3]}
    history.save(tmp_path / "h")
    again = pd_ilc.History.load(tmp_path / "h").metadata["robot"]
    same = pd_ilc.load_robot(again["source"], joints=["joint1"], locked=again["locked"])
    assert same.locked_joints == arm.locked_joints
    full = run_ilc(pd_ilc.load_robot("paper"), TRAJ, law, n_trials=1, duration=0.05)
    assert "locked" not in full.metadata["robot"]  # nothing locked, nothing recorded
