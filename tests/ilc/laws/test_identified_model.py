"""Model-based laws that learn on the arm identified from the trials (identify=...)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from _toml import table

import pd_ilc
from pd_ilc.errors import RobotModelError
from pd_ilc.ilc.gains import default_gains
from pd_ilc.ilc.identification import IdentificationSet
from pd_ilc.model.controller import JointController
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_friction, with_payload
from pd_ilc.sim import RunSettings

ROOT = Path(__file__).resolve().parents[3]
DURATION = 2.0
KHZ_DELAY = JointController(1000.0, "zoh", 1)
PAYLOAD_AND_FRICTION = IdentificationSet(payload="tool0", friction=True)


@pytest.fixture(scope="module")
def case():
    """The UR5 example's motion (2 s) on a plant with a 2 kg tool and joint friction."""
    experiment = pd_ilc.load_experiment(ROOT / "examples" / "ur5.toml")
    robot, trajectory = experiment.robot, experiment.trajectory
    tool = with_payload(robot, 2.0, "tool0", offset=(0.0, 0.0, 0.05))
    plant = with_friction(tool, JointFriction(np.full(6, 0.8), np.full(6, 0.5)))
    gains = default_gains(robot, trajectory, DURATION)
    settings = RunSettings(
        n_trials=5, duration=DURATION, dt=1e-3, controller=KHZ_DELAY, plant=plant
    )
    return robot, trajectory, gains, settings


def _run(case, **options):
    robot, trajectory, gains, settings = case
    law = pd_ilc.NormOptimalLaw(
        robot,
        trajectory,
        kp=gains.kp0,
        kd=gains.kd0,
        controller=KHZ_DELAY,
        r=1e-8,
        model_iterations=4,
        **options,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the frozen-time check's warnings, if any
        history = pd_ilc.run_ilc(robot, trajectory, law, settings)
    return history, np.array([np.abs(r.result.e).max() for r in history.trials])


def test_the_identified_model_learns_what_the_urdf_cannot(case):
    # A sampled 1 kHz loop with a tick of delay, 2 kg and friction the URDF lacks: on the
    # identified model the error falls at every trial and below 1e-5 rad by trial 4; the
    # URDF's model, beside it, stalls above 1e-3 rad.
    identified, e_id = _run(case, identify=PAYLOAD_AND_FRICTION)
    _, e_urdf = _run(case)
    assert np.all(np.diff(e_id) < 0), e_id
    assert e_id[4] <= 1e-5, e_id
    assert e_urdf[4] > 1e-3, e_urdf
    # the history says which model each update used: fitted on the trials so far
    model = identified.trials[2].update["model"]
    assert model["from_trials"] == [0, 1]
    assert model["identified"]["parameters"]["payload.m"] == pytest.approx(2.0, rel=0.02)
    viscous = [model["identified"]["parameters"][f"{j}.viscous"] for j in case[0].joint_names]
    np.testing.assert_allclose(viscous, 0.8, rtol=0.05)
    assert "model" not in (identified.trials[0].update or {})  # trial 0: no update yet
    assert identified.metadata["law"]["identify"]["payload"] == "tool0"


def test_refit_first_keeps_the_fit_of_trial_0(case):
    history, errors = _run(case, identify=PAYLOAD_AND_FRICTION, refit="first")
    assert [r.update["model"]["from_trials"] for r in history.trials[1:]] == [[0]] * 4
    assert errors[-1] < 1e-5


def test_an_unknown_frame_is_refused_before_any_trial(case):
    robot, trajectory, gains, _ = case
    law = pd_ilc.NormOptimalLaw(
        robot, trajectory, kp=gains.kp0, kd=gains.kd0, identify=IdentificationSet(payload="tool9")
    )
    with pytest.raises(RobotModelError, match="tool9"):
        law.check(3, robot.nv)
    with pytest.raises(pd_ilc.errors.ConfigError, match="refit"):
        pd_ilc.NormOptimalLaw(robot, trajectory, kp=1.0, kd=1.0, refit="never")


def test_an_experiment_case_identifies(tmp_path):
    from _toml import MINIMUM_JERK, ROBOT, case_table, experiment_text, run_table

    from pd_ilc.config.experiment import load_experiment

    text = experiment_text(
        "identified",
        ROBOT,
        MINIMUM_JERK,
        run_table(trials=2, duration=0.5),
        table("plant", payload={"frame": "tool", "mass": 1.0}),
        case_table("id", law="norm-optimal", identify={"payload": "tool", "friction": True}),
    )
    path = tmp_path / "exp.toml"
    path.write_text(text)
    (case,) = load_experiment(path).cases
    assert case.law.identify == IdentificationSet(payload="tool", friction=True)
    bad = text.replace("friction = true", "frction = true")
    path.write_text(bad)
    with pytest.raises(pd_ilc.errors.ConfigError, match=r"'case\.identify\.frction': unknown key"):
        load_experiment(path)
