"""Norm-optimal ILC: the Riccati step against the dense lifted solution, and learning."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import pd_ilc
from pd_ilc.errors import ConfigError, ShapeError
from pd_ilc.ilc import FixedPDLaw, LearningLaw, SwitchedPDLaw, run_ilc
from pd_ilc.ilc.laws.norm_optimal import NormOptimalLaw, norm_optimal_step
from pd_ilc.ilc.lifted import lift_desired

ROBOT = pd_ilc.load_robot("paper")
TRAJ = pd_ilc.paper_trajectory()


def _dense_solution(model, e, q_diag, r_diag):
    g = model.dense()
    n = model.n_steps
    qf = np.tile(q_diag, n)
    a = g.T @ (qf[:, None] * g) + np.diag(np.tile(r_diag, n))
    return np.linalg.solve(a, g.T @ (qf * e.ravel())).reshape(n, model.nv)


@pytest.mark.parametrize(
    ("q_diag", "r_diag"),
    [([1.0, 1.0, 0.0, 0.0], [1e-8, 1e-8]), ([1.0, 2.0, 1e-2, 3e-2], [1e-6, 4e-6])],
)
def test_riccati_equals_the_dense_lifted_solution(q_diag, r_diag) -> None:
    t = np.linspace(0.0, 0.199, 200)  # N = 200
    model = lift_desired(ROBOT, TRAJ, t, kp=210.0, kd=210.0)
    e = np.random.default_rng(3).standard_normal((200, 4)) * 1e-2
    q, r = np.array(q_diag), np.array(r_diag)
    du = norm_optimal_step(model, e, q, r)
    ref = _dense_solution(model, e, q, r)
    assert np.linalg.norm(du - ref) <= 1e-9 * np.linalg.norm(ref)


def _max_errors(history) -> list[float]:
    return [float(np.abs(rec.result.e).max()) for rec in history.trials]


@pytest.mark.parametrize("linearize", ["trial", "desired"])
def test_learns_the_paper_case_faster_than_the_switched_law(linearize: str) -> None:
    dist = pd_ilc.PaperDisturbance()
    kw = dict(n_trials=3, duration=1.0, dt=1e-3, disturbance=dist)
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize=linearize)
    assert isinstance(law, LearningLaw)
    mine = _max_errors(run_ilc(ROBOT, TRAJ, law, **kw))
    switched = _max_errors(run_ilc(ROBOT, TRAJ, SwitchedPDLaw(210.0, 210.0), **kw))
    fixed = _max_errors(run_ilc(ROBOT, TRAJ, FixedPDLaw(210.0, 210.0), **kw))
    assert mine[0] == pytest.approx(switched[0], rel=1e-12)  # same first trial (u = 0)
    # Measured: 6.0e-2, 5.3e-4, 1.5e-7 rad; switched 6.0e-2, 1.8e-2, 2.2e-3.
    assert mine[1] < 1e-3 < switched[1]
    assert mine[2] < 1e-6
    assert mine[2] < 1e-3 * switched[2] and mine[2] < 1e-3 * fixed[2]


def test_torque_limit_projects_the_feedforward() -> None:
    limit = np.array([60.0, 20.0])
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, torque_limit=limit)
    hist = run_ilc(ROBOT, TRAJ, law, n_trials=2, duration=0.5, dt=1e-3, torque_limit=limit)
    ff = hist.trials[1].feedforward
    assert np.all(np.abs(ff) <= limit)
    assert np.any(np.isclose(np.abs(ff), limit))  # the limit is active
    assert law.describe()["torque_limit"] == [60.0, 20.0]


def test_bad_weights_name_the_fix() -> None:
    with pytest.raises(ConfigError, match=r"r must be positive for every joint, got \[0.0\]"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, r=0.0).check(3, 2)
    with pytest.raises(ConfigError, match="q_position must be non-negative"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, q_position=[-1.0, 1.0]).check(3, 2)
    with pytest.raises(ShapeError, match=r"q_velocity must be a scalar or one weight per joint"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, q_velocity=[1.0, 1.0, 1.0]).check(3, 2)
    with pytest.raises(ConfigError, match="all zero"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, q_position=0.0, q_velocity=0.0).check(3, 2)
    with pytest.raises(ConfigError, match=r"linearize must be one of \['desired', 'trial'\]"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize="qd")
    with pytest.raises(ShapeError, match="the law's model robot has 2 joints but the run has 6"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0).check(3, 6)
    model = lift_desired(ROBOT, TRAJ, np.linspace(0.0, 0.01, 11), kp=210.0, kd=210.0)
    with pytest.raises(ShapeError, match=r"error must have shape \(11, 4\)"):
        norm_optimal_step(model, np.zeros((11, 2)), np.ones(4), np.ones(2))


def test_registry_and_experiment_files_name_the_model_based_laws(tmp_path) -> None:
    from pd_ilc.config.experiment import load_experiment
    from pd_ilc.ilc.laws import LAWS, GradientLaw, make_law

    assert [kind for kind, info in LAWS.items() if info.model_based] == [
        "norm-optimal",
        "gradient",
    ]
    law = make_law(
        "norm-optimal",
        kp0=210.0,
        kd0=210.0,
        robot=ROBOT,
        trajectory=TRAJ,
        options={"r": 1e-10, "linearize": "desired"},
        name="mine",
    )
    assert isinstance(law, NormOptimalLaw) and law.name == "mine" and law.r == 1e-10
    grad = make_law("gradient", kp0=210.0, kd0=210.0, robot=ROBOT, trajectory=TRAJ)
    assert isinstance(grad, GradientLaw)
    with pytest.raises(ConfigError, match="learns from a model of the arm: give make_law robot="):
        make_law("norm-optimal", kp0=210.0, kd0=210.0)
    with pytest.raises(ConfigError, match=r"unknown option\(s\) \['gamma'\] of the norm-optimal"):
        make_law(
            "norm-optimal", kp0=1.0, kd0=1.0, robot=ROBOT, trajectory=TRAJ, options={"gamma": 1}
        )
    with pytest.raises(ConfigError, match=r"the fixed law takes no options, got \['r'\]"):
        make_law("fixed", kp0=1.0, kd0=1.0, options={"r": 1.0})
    path = tmp_path / "no.toml"
    path.write_text(
        '[robot]\nsource = "paper"\n[trajectory]\ntype = "paper"\n[run]\ntrials = 2\n'
        "duration = 0.2\ntorque_limit = [300.0, 100.0]\n"
        '[[case]]\nname = "no"\nlaw = "norm-optimal"\nkp0 = 210.0\nkd0 = 210.0\n'
        'linearize = "desired"\nq_velocity = [0.0, 1e-3]\nr = 1e-10\n'
        '[[case]]\nname = "grad"\nlaw = "gradient"\nkp0 = 210.0\nkd0 = 210.0\ngamma = 2.0\n',
        encoding="utf-8",
    )
    exp = load_experiment(path)
    no, grad_case = (c.law for c in exp.cases)
    assert isinstance(no, NormOptimalLaw) and no.linearize == "desired"
    assert no.describe()["q_velocity"] == [0.0, 1e-3]
    assert no.describe()["torque_limit"] == [300.0, 100.0]
    assert isinstance(grad_case, GradientLaw) and grad_case.gamma == 2.0
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[robot]\nsource = "paper"\n[trajectory]\ntype = "paper"\n'
        '[[case]]\nlaw = "fixed"\nr = 1e-10\n',
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match="the fixed law has no option 'r'"):
        load_experiment(bad)
    bad.write_text(
        '[robot]\nsource = "paper"\n[trajectory]\ntype = "paper"\n'
        '[[case]]\nlaw = "norm-optimal"\nr = -1.0\n',
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match=r"case\.r.*r must be positive"):
        load_experiment(bad)


@pytest.mark.parametrize("linearize", ["trial", "desired"])
def test_converges_monotonically_on_a_plant_unlike_its_model(linearize: str) -> None:
    """Model: the nominal arm. Plant: a payload of 40 % of link 2's mass at its centre of
    mass, and every link mass and inertia x1.1."""
    from pd_ilc.model.plant_changes import scale_inertias
    from pd_ilc.runs.scenarios import with_last_link_payload

    m2 = ROBOT.model.inertias[ROBOT.model.njoints - 1].mass
    plant = scale_inertias(with_last_link_payload(ROBOT, 0.4 * m2), 1.1)
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize=linearize)
    kw = dict(n_trials=6, duration=1.0, dt=1e-3, disturbance=pd_ilc.PaperDisturbance())
    nominal = _max_errors(run_ilc(ROBOT, TRAJ, law, **kw))
    perturbed = _max_errors(run_ilc(ROBOT, TRAJ, law, plant=plant, **kw))
    # Measured (trial): nominal 6.0e-2, 5.3e-4, 1.5e-7, ...; perturbed 9.9e-2, 1.5e-2,
    # 3.1e-3, 5.4e-4, 9.2e-5, 2.0e-5: linear (about x0.2 per trial) instead of quadratic.
    assert all(b < 0.25 * a for a, b in itertools.pairwise(perturbed))

    def first_below(errors: list[float], level: float) -> int:
        return next(j for j, e in enumerate(errors) if e <= level)

    assert first_below(nominal, 1e-4) == 2
    assert first_below(perturbed, 1e-4) == 4  # two trials slower


def test_model_iterations_remove_the_nonlinearity_of_the_first_update() -> None:
    kw = dict(n_trials=2, duration=1.0, dt=1e-3, disturbance=pd_ilc.PaperDisturbance())
    one = _max_errors(run_ilc(ROBOT, TRAJ, NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0), **kw))
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, model_iterations=2)
    two = _max_errors(run_ilc(ROBOT, TRAJ, law, **kw))
    assert two[0] == one[0]
    assert two[1] < 0.1 * one[1]  # measured: 2.9e-6 vs 5.3e-4 rad (Newton on the model)
    assert law.describe()["model_iterations"] == 2
    with pytest.raises(ConfigError, match="model_iterations"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, model_iterations=0).check(2, 2)
