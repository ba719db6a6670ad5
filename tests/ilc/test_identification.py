"""Identification from recorded trials, on a plant written apart from pd-ilc's (tests/_plants)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from _plants import (
    COULOMB,
    PAYLOAD_MASS,
    PAYLOAD_OFFSET,
    VISCOUS,
    logged,
    payload_inertia,
    sampled_trial,
    true_friction,
    ur5_case,
    ur5_plant,
)

from pd_ilc.errors import ConfigError, IdentificationError, RobotModelError
from pd_ilc.ilc.history import TrialRecord
from pd_ilc.ilc.identification import (
    IdentificationSet,
    identify,
    placement_map,
    pseudo_inertia_eigenvalues,
    savgol_window,
)
from pd_ilc.ilc.identified import Identification
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.plant_changes import with_friction

SEEDS = range(20)
PAYLOAD_AND_FRICTION = IdentificationSet(payload="tool0", friction=True)


@pytest.fixture(scope="module")
def case():
    return ur5_case(2.0)


@pytest.fixture(scope="module")
def clean_trial(case):
    """One 2 s trial of the UR5 example on the plant with payload and friction, noise-free."""
    robot, trajectory, t, gains = case
    return sampled_trial(
        robot, ur5_plant(robot), true_friction(robot.nv), trajectory, t, gains.kp0, gains.kd0
    )


def _truth(robot) -> np.ndarray:
    payload = pin.Inertia(PAYLOAD_MASS, np.array(PAYLOAD_OFFSET), payload_inertia())
    return np.concatenate(
        [payload.toDynamicParameters(), np.full(robot.nv, VISCOUS), np.full(robot.nv, COULOMB)]
    )


@pytest.fixture(scope="module")
def seeded(case, clean_trial):
    """The trial identified with 20 draws of logger noise (the trial is simulated once)."""
    robot = case[0]
    return [
        identify(robot, logged(clean_trial, seed), PAYLOAD_AND_FRICTION, hold="zoh")
        for seed in SEEDS
    ]


def test_payload_mass_within_2_percent_and_friction_within_5_percent(case, seeded):
    for ident in seeded:
        assert abs(ident.payload.mass - PAYLOAD_MASS) <= 0.02 * PAYLOAD_MASS
        friction = ident.friction.friction
        np.testing.assert_allclose(friction.viscous, VISCOUS, rtol=0.05)
        np.testing.assert_allclose(friction.coulomb, COULOMB, rtol=0.05)
        np.testing.assert_allclose(ident.payload.com, PAYLOAD_OFFSET, atol=2e-3)


def test_standard_deviations_cover_the_truth_within_two_sigma(case, seeded):
    """For the mass and every friction coefficient: truth within 2 sigma in >= 17 of 20 seeds."""
    robot = case[0]
    truth = _truth(robot)
    names = seeded[0].parameter_names
    checked = [names.index("payload.m")] + [
        i for i, n in enumerate(names) if n.endswith((".viscous", ".coulomb"))
    ]
    z = np.array([(ident.estimate - truth) / ident.std for ident in seeded])
    covered = (np.abs(z[:, checked]) <= 2.0).sum(axis=0)
    assert covered.min() >= 17, dict(zip([names[i] for i in checked], covered, strict=True))
    # The std devs are not inflated either: the spread over the seeds is of their size.
    spread = np.array([ident.estimate for ident in seeded]).std(axis=0)[checked]
    reported = np.mean([ident.std for ident in seeded], axis=0)[checked]
    assert np.all(spread < 2.0 * reported)


def test_report_of_the_trial(case, seeded):
    ident = seeded[0]
    (fit,) = ident.trials
    assert fit.trial == 0
    assert fit.residual_rms.shape == (case[0].nv,)
    # Noise of 1e-4 rad/s differentiated at 40 Hz: residuals of centi-N m, no bias left.
    assert np.all(fit.residual_rms < 0.05)
    assert 1.0 < fit.condition_number < 1e3
    assert fit.poorly_excited == ()
    assert ident.bandwidth <= 40.0
    assert ident.window % 2 == 1
    assert ident.consistency in ("least squares", "log-Cholesky")
    assert pseudo_inertia_eigenvalues(ident.payload.parameters).min() > 0


def test_zero_order_hold_centring_removes_the_half_step_bias(case, clean_trial):
    """Read as instantaneous, the held torque leads the motion by dt/2: a larger error."""
    robot = case[0]
    truth = _truth(robot)
    held = identify(robot, clean_trial, PAYLOAD_AND_FRICTION, hold="zoh")
    sampled = identify(robot, clean_trial, PAYLOAD_AND_FRICTION, hold="continuous")
    viscous = slice(10, 10 + robot.nv)
    error_held = np.abs(held.estimate[viscous] - truth[viscous]).max()
    error_sampled = np.abs(sampled.estimate[viscous] - truth[viscous]).max()
    assert error_held < 0.01 * VISCOUS
    assert error_sampled > 2.0 * error_held


def test_a_point_mass_is_made_consistent_by_the_log_cholesky_fit(case):
    """A point mass is on the boundary of the consistent set: least squares leaves it."""
    robot, trajectory, t, gains = case
    plant = ur5_plant(robot, point_mass=True)
    trial = sampled_trial(
        robot, plant, true_friction(robot.nv), trajectory, t, gains.kp0, gains.kd0
    )
    results = [
        identify(robot, logged(trial, seed), PAYLOAD_AND_FRICTION, hold="zoh") for seed in range(3)
    ]
    assert "log-Cholesky" in {r.consistency for r in results}
    for ident in results:
        assert pseudo_inertia_eigenvalues(ident.payload.parameters).min() > 0
        assert np.linalg.eigvalsh(ident.payload.rotational_inertia).min() > -1e-12
        assert abs(ident.payload.mass - PAYLOAD_MASS) <= 0.02 * PAYLOAD_MASS


def test_identified_robot_model_reproduces_the_plant_torques(case, seeded):
    robot = case[0]
    ident = seeded[0]
    before = [robot.model.inertias[j].toDynamicParameters() for j in range(1, 7)]
    identified = ident.robot_model(robot)
    assert identified.friction is ident.friction.friction
    # the plant's rigid bodies with its joint friction: what the identified model is
    plant = with_friction(ur5_plant(robot), true_friction(robot.nv))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v, a = rng.uniform(-1, 1, (3, robot.nv))
        expected = plant.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(identified.inverse_dynamics(q, v, a), expected, atol=0.02)
    after = [robot.model.inertias[j].toDynamicParameters() for j in range(1, 7)]
    np.testing.assert_array_equal(after, before)  # the nominal is untouched


def test_link_identification_recovers_a_heavier_wrist(case):
    """The wrist's body made 1.5 times heavier in the plant: --link wrist_3_link finds it."""
    robot, trajectory, t, gains = case
    model = robot.model.copy()
    joint = model.getJointId("wrist_3_joint")
    body = robot.model.inertias[joint].copy()
    model.inertias[joint] = pin.Inertia(1.5 * body.mass, body.lever, 1.5 * body.inertia)
    plant = dataclasses.replace(robot, model=model)
    trial = sampled_trial(robot, plant, JointFriction.zero(6), trajectory, t, gains.kp0, gains.kd0)
    ident = identify(
        robot, logged(trial, 0), IdentificationSet(links=("wrist_3_link",)), hold="zoh"
    )
    (link,) = ident.links
    assert link.joint == "wrist_3_joint"
    np.testing.assert_allclose(link.urdf, body.toDynamicParameters())
    assert abs(link.mass - 1.5 * body.mass) <= 0.02 * body.mass
    assert ident.payload is None and ident.friction is None


def test_save_and_load_round_trip(tmp_path, seeded):
    ident = seeded[0]
    path = ident.save(tmp_path / "sub" / "identified.json")
    back = Identification.load(path)
    np.testing.assert_array_equal(back.estimate, ident.estimate)
    np.testing.assert_array_equal(back.covariance, ident.covariance)
    np.testing.assert_array_equal(back.payload.parameters, ident.payload.parameters)
    np.testing.assert_array_equal(back.friction.friction.viscous, ident.friction.friction.viscous)
    assert back.trials[0].condition_number == ident.trials[0].condition_number
    assert back.describe() == ident.describe()


def test_load_refuses_another_file(tmp_path):
    from pd_ilc.errors import HistoryFormatError

    path = tmp_path / "other.json"
    path.write_text('{"format": "something-else"}', encoding="utf-8")
    with pytest.raises(HistoryFormatError, match="not a pd-ilc identification"):
        Identification.load(path)


def test_placement_map_is_pinocchios_act():
    rng = np.random.default_rng(3)
    for _ in range(5):
        quaternion = pin.Quaternion(*rng.normal(size=4)).normalized()
        placement = pin.SE3(quaternion.matrix(), rng.normal(size=3))
        root = rng.normal(size=(3, 3))
        body = pin.Inertia(rng.uniform(0.5, 3.0), rng.normal(size=3), root @ root.T)
        expected = placement.act(body).toDynamicParameters()
        got = placement_map(placement) @ body.toDynamicParameters()
        np.testing.assert_allclose(got, expected, atol=1e-12)


def test_savgol_window_meets_the_bandwidth():
    window, achieved = savgol_window(40.0, 1e-3)
    assert achieved <= 40.0
    shorter, _ = savgol_window(achieved * 1.2, 1e-3)
    assert shorter < window
    with pytest.raises(ConfigError, match="Nyquist"):
        savgol_window(300.0, 1e-3)


def test_trial_records_are_named_by_their_index(case, clean_trial):
    robot = case[0]
    record = TrialRecord(
        index=4,
        result=clean_trial,
        kp=np.eye(6),
        kd=np.eye(6),
        beta=1.0,
        feedforward=np.zeros_like(clean_trial.torque),
    )
    ident = identify(robot, [record], PAYLOAD_AND_FRICTION, hold="zoh")
    assert ident.trials[0].trial == 4


# -- bad input ------------------------------------------------------------------------------


def test_unknown_frame_lists_the_links(case, clean_trial):
    with pytest.raises(RobotModelError, match=r"no frame 'tool9'.*wrist_3_link"):
        identify(case[0], clean_trial, IdentificationSet(payload="tool9"))
    with pytest.raises(RobotModelError, match="no link 'elbow'"):
        identify(case[0], clean_trial, IdentificationSet(links=("elbow",)))


def test_frame_fixed_to_the_world_is_refused(case, clean_trial):
    with pytest.raises(RobotModelError, match="fixed to the world"):
        identify(case[0], clean_trial, IdentificationSet(payload="base_link"))


def test_rank_deficient_link_names_its_parameters(case, clean_trial):
    """The first link turns about a fixed z axis: only its Izz acts on the torques."""
    with pytest.raises(IdentificationError, match=r"shoulder_link\.m.*do not act") as info:
        identify(case[0], clean_trial, IdentificationSet(links=("shoulder_link",)))
    assert "shoulder_link.Izz" not in info.value.parameters
    assert "shoulder_link.Ixx" in info.value.parameters


def test_payload_and_link_on_one_body_are_refused(case, clean_trial):
    with pytest.raises(IdentificationError, match=r"same body.*wrist_3_joint.*rank-deficient"):
        identify(case[0], clean_trial, IdentificationSet(payload="tool0", links=("wrist_3_link",)))


def test_too_few_samples(case, clean_trial):
    short = dataclasses.replace(
        clean_trial,
        **{f: getattr(clean_trial, f)[:40] for f in ("t", "q", "dq", "e", "de", "torque")},
    )
    with pytest.raises(IdentificationError, match=r"trial 0 has 40 samples.*window.*27"):
        identify(case[0], short, PAYLOAD_AND_FRICTION)
    middle = dataclasses.replace(
        clean_trial,
        **{f: getattr(clean_trial, f)[:200] for f in ("t", "q", "dq", "e", "de", "torque")},
    )
    with pytest.raises(IdentificationError, match="too few samples"):
        identify(case[0], middle, PAYLOAD_AND_FRICTION)


def test_diverged_trial(case, clean_trial):
    q = np.array(clean_trial.q)
    q[1500, 2] = np.nan
    with pytest.raises(IdentificationError, match=r"trial 0 diverged.*q\[1500, 2\].*t = 1.5 s"):
        identify(case[0], dataclasses.replace(clean_trial, q=q), PAYLOAD_AND_FRICTION)


def test_negative_friction_is_refused(case):
    """A torque logged with the wrong sign of friction: the fit finds it feeding energy in."""
    robot, trajectory, t, gains = case
    trial = sampled_trial(
        robot, ur5_plant(robot), true_friction(6), trajectory, t, gains.kp0, gains.kd0
    )
    # The torque as if friction pushed along the motion: tau - 2 tau_f(q').
    friction = true_friction(6)
    wrong = np.array(trial.torque) + 2.0 * friction.torque(trial.dq)
    with pytest.raises(IdentificationError, match="negative friction") as info:
        identify(robot, dataclasses.replace(trial, torque=wrong), PAYLOAD_AND_FRICTION)
    assert any(p.endswith(".viscous") for p in info.value.parameters)


def test_bad_parameter_sets():
    with pytest.raises(ConfigError, match="parameter set is empty"):
        IdentificationSet()
    with pytest.raises(ConfigError, match="velocity_scale must be a finite positive"):
        IdentificationSet(friction=True, velocity_scale=float("nan"))
    with pytest.raises(ConfigError, match="velocity_scale must be a finite positive"):
        IdentificationSet(friction=True, velocity_scale=-0.01)
    with pytest.raises(ConfigError, match="names a link twice"):
        IdentificationSet(links=("a", "a"))


def test_bad_hold_and_bandwidth(case, clean_trial):
    with pytest.raises(ConfigError, match="hold must be one of"):
        identify(case[0], clean_trial, PAYLOAD_AND_FRICTION, hold="foh")
    with pytest.raises(ConfigError, match="bandwidth must be a finite positive"):
        identify(case[0], clean_trial, PAYLOAD_AND_FRICTION, bandwidth=0.0)
