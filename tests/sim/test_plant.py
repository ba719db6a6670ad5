"""The plant protocol: pd-ilc's simulator is one plant; the loop takes any other."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ArgumentTypeError, ConfigError
from pd_ilc.ilc.loop import LearningRun, learn, run_ilc
from pd_ilc.model.plant_changes import scale_inertias
from pd_ilc.sim import TrialSettings, run_prepared
from pd_ilc.sim.plant import Plant, SimulatedPlant, as_plant

TRAJ = pd_ilc.paper_trajectory()
KW = {"n_trials": 3, "duration": 0.3, "disturbance": pd_ilc.PaperDisturbance()}
LAW = pd_ilc.SwitchedPDLaw(kp0=210.0, kd0=210.0)


@dataclass(frozen=True)
class _Heavier:
    """A plant that is not pd-ilc's: it runs a heavier arm and counts its calls."""

    robot: pd_ilc.RobotModel
    calls: list[int]

    def run(self, grid, trials, settings, threads):
        self.calls.append(len(trials))
        return run_prepared(scale_inertias(self.robot, 1.3), grid, list(trials), settings, 1)

    def describe(self) -> dict[str, Any]:
        return {"engine": "heavier", "robot": self.robot.name}


def _max_errors(history: pd_ilc.History) -> np.ndarray:
    return np.array([np.abs(r.result.e).max() for r in history.trials])


def test_a_robot_model_is_the_simulated_plant_bit_for_bit(paper_robot):
    plain = run_ilc(paper_robot, TRAJ, LAW, **KW)
    wrapped = run_ilc(paper_robot, TRAJ, LAW, plant=SimulatedPlant(paper_robot), **KW)
    for a, b in zip(plain.trials, wrapped.trials, strict=True):
        np.testing.assert_array_equal(a.result.q, b.result.q)
        np.testing.assert_array_equal(a.result.torque, b.result.torque)
    assert isinstance(as_plant(paper_robot), SimulatedPlant)
    assert isinstance(SimulatedPlant(paper_robot), Plant)


def test_the_loop_runs_any_plant_and_records_its_description(paper_robot):
    calls: list[int] = []
    other = _Heavier(paper_robot, calls)
    got = run_ilc(paper_robot, TRAJ, LAW, plant=other, **KW)
    # The same heavier arm as pd-ilc's own plant (a model error) learns the same.
    heavy = run_ilc(paper_robot, TRAJ, LAW, plant=scale_inertias(paper_robot, 1.3), **KW)
    np.testing.assert_array_equal(_max_errors(got), _max_errors(heavy))
    assert not np.array_equal(_max_errors(got), _max_errors(run_ilc(paper_robot, TRAJ, LAW, **KW)))
    assert calls == [1, 1, 1]  # one call per trial
    assert got.metadata["plant"] == {"engine": "heavier", "robot": paper_robot.name}


def test_members_on_one_plant_are_one_batch(paper_robot):
    calls: list[int] = []
    other = _Heavier(paper_robot, calls)
    runs = [
        LearningRun(LAW, name="a", settings=TrialSettings(plant=other)),
        LearningRun(LAW, name="b", settings=TrialSettings(plant=other)),
    ]
    outcomes = learn(paper_robot, TRAJ, runs, **KW)
    assert calls == [2, 2, 2]
    np.testing.assert_array_equal(
        _max_errors(outcomes[0].history), _max_errors(outcomes[1].history)
    )


def test_a_plant_schedule_may_mix_models_and_plants(paper_robot):
    calls: list[int] = []
    other = _Heavier(paper_robot, calls)
    heavy = scale_inertias(paper_robot, 1.3)
    got = run_ilc(paper_robot, TRAJ, LAW, plant=lambda j: other if j == 1 else heavy, **KW)
    same = run_ilc(paper_robot, TRAJ, LAW, plant=heavy, **KW)
    np.testing.assert_array_equal(_max_errors(got), _max_errors(same))
    assert calls == [1]


def test_a_bad_plant_is_named(paper_robot):
    with pytest.raises(ConfigError, match=r"a plant must be a RobotModel or have robot, run"):
        as_plant("ur5")
    with pytest.raises(
        ArgumentTypeError,
        match=r"^robot must be a RobotModel, e\.g\. pd_ilc\.load_robot\('paper'\), got 'ur5' "
        r"\(str\)$",
    ):
        SimulatedPlant("ur5")  # type: ignore[arg-type]

    @dataclass(frozen=True)
    class _Lossy(_Heavier):
        def run(self, grid, trials, settings, threads):
            return []

    with pytest.raises(ConfigError, match=r"returned 0 outcomes for 1 trials"):
        run_ilc(paper_robot, TRAJ, LAW, plant=_Lossy(paper_robot, []), **KW)


def test_a_plant_change_after_the_last_trial_is_refused_before_any_trial(paper_robot):
    from pd_ilc.model.plant_changes import PayloadSchedule
    from pd_ilc.sim.plant import check_schedules

    late = PayloadSchedule(paper_robot, "tool", {99: 2.0})
    check_schedules(100, None, paper_robot, lambda j: paper_robot, late)  # all within
    match = r"changes the plant at trial 99, but the run has 3 trials \(0 \.\. 2\)"
    with pytest.raises(ConfigError, match=match):
        run_ilc(paper_robot, TRAJ, LAW, plant=late, **KW)
    calls: list[Any] = []
    member = LearningRun(
        LAW, settings=TrialSettings(plant=late), progress=lambda *record: calls.append(record)
    )
    with pytest.raises(ConfigError, match=match):  # a member's own plant, in learn
        learn(paper_robot, TRAJ, [member], **KW)
    assert calls == []  # refused before trial 0
