"""Norm-optimal ILC: the Riccati step against the dense lifted solution, and learning."""

from __future__ import annotations

import itertools
from pathlib import Path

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


# -- constrained norm-optimal ILC ---------------------------------------------------------


def _binding_ur5(duration=0.1):
    """The UR5 example's motion with shoulder_lift's limit 5 % below what it needs."""
    from pd_ilc.config.experiment import load_experiment
    from pd_ilc.ilc.gains import default_gains
    from pd_ilc.model.trajectory import sample

    exp = load_experiment(Path(__file__).parents[3] / "examples" / "ur5.toml")
    robot, traj = exp.robot, exp.trajectory
    gains = default_gains(robot, traj, duration)
    t = np.arange(0.0, duration + 1e-9, 1e-3)
    ref = sample(traj, t, nv=robot.nv)
    need = robot.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq)
    limit = np.array(robot.effort_limit, dtype=float)
    limit[1] = 0.95 * np.abs(need[:, 1]).max()  # 34.9 N m against 36.7
    return robot, traj, gains.kp0, gains.kd0, limit


def _q_norms(history, q):
    return [
        float(np.sqrt(np.sum(q * np.concatenate([tr.result.e, tr.result.de], axis=1) ** 2)))
        for tr in history.trials
    ]


def test_constrained_updates_keep_the_limits_and_reach_the_feasible_optimum() -> None:
    from _dense_qp import dense_constrained_step

    from pd_ilc.ilc.laws.base import previous_feedforward
    from pd_ilc.ilc.laws.model_based import stacked_error

    robot, traj, kp, kd, limit = _binding_ur5()
    rate = 1000.0  # [N m/s], against 17 000-50 000 that clipped updates reach
    kw = dict(n_trials=6, duration=0.1, dt=1e-3, torque_limit=limit)
    hard = NormOptimalLaw(robot, traj, kp, kd, r=1e-8, torque_limit=limit, max_torque_rate=rate)
    clip = NormOptimalLaw(robot, traj, kp, kd, r=1e-8, torque_limit=limit, constraints="clip")
    hist = run_ilc(robot, traj, hard, **kw)
    clipped = run_ilc(robot, traj, clip, **kw)
    q = np.concatenate([np.ones(6), 1e-2 * np.ones(6)])
    norms, clip_norms = _q_norms(hist, q), _q_norms(clipped, q)
    # Measured: 0.2019, 0.0374, 0.0373, 0.0373, 0.0373, 0.0373 (the limit binds: the error
    # stalls); clipped 0.2019, 0.152, 0.0486, 0.0489, 0.0497, 0.0490.
    assert all(b <= 1.01 * a for a, b in itertools.pairwise(norms))
    assert norms[-1] < 0.2 * norms[0] and norms[-1] < 0.8 * clip_norms[-1]
    dt = np.diff(hist.t)[:, None]
    for tr in hist.trials[1:]:
        u, tau = tr.feedforward, tr.result.torque
        assert np.all(np.abs(u) <= limit)
        assert np.all(np.abs(np.diff(u, axis=0)) <= rate * dt * (1 + 1e-9))
        # the applied torque: its rate as the lifted model predicts it, to its error
        assert np.all(np.abs(np.diff(tau, axis=0)) <= rate * dt * (1 + 1e-3))
        status = hard.update_status(tr.index)
        assert status is not None and status.converged and status.active[1] > 0
    assert any(
        np.abs(np.diff(tr.feedforward, axis=0)).max() > 10 * rate * 1e-3
        for tr in clipped.trials[1:]
    )
    # The reports: the share of each command on the limit, the stall, and why.
    summary = hist.summary()["trials"]
    # shoulder_lift's applied torque is held at the limit (its command is not: Kp e + Kd e'
    # makes up the rest)
    assert summary[5]["saturated_fraction"][1] > 0.5
    assert 0.0 < summary[5]["command_at_limit_fraction"][1] < summary[5]["saturated_fraction"][1]
    assert summary[5]["stalled_at_limit"] and not summary[1]["stalled_at_limit"]
    assert summary[5]["update"]["tracking_feasible"] is False
    assert hist.trials[5].update == summary[5]["update"]
    # Converging: the error is stalled (the limit binds) and the command's change falls,
    # measured 34.9, 2.51, 0.41, 0.19, 0.10 N m, then 0.077 (R = 1e-8 makes the last
    # directions slow, as for the proximal-point iteration norm-optimal ILC is) ...
    assert max(norms[3:]) - min(norms[3:]) < 1e-4 * norms[-1]
    changes = [
        np.abs(b.feedforward - a.feedforward).max() for a, b in itertools.pairwise(hist.trials)
    ]
    last = hist.trials[-1]
    # the command the law learns from: recovered from the record (= the one it wrote,
    # but where the plant clipped a torque the model had at the limit)
    u_last = previous_feedforward(last.result, hard.gains(5, 6), hist.t.size, 6)
    assert np.abs(u_last - last.feedforward).max() < 1e-2
    u_next = hard.feedforward(6, last.result, hist.t.size, 6)
    changes.append(np.abs(u_next - u_last).max())
    assert all(b < a for a, b in itertools.pairwise(changes)) and changes[-1] < 3e-3 * changes[0]
    # ... and each update is the optimum of the dense QP of the same linearised problem.
    model = hard._state["model"]
    ref, value = dense_constrained_step(
        model,
        stacked_error(last.result),
        q,
        np.full(6, 1e-8),
        np.asarray(last.result.torque),
        u_last,
        limit,
        np.full(6, rate),
    )
    from pd_ilc.ilc.constrained import objective

    e_last = stacked_error(last.result)
    mine = objective(model, e_last, q, np.full(6, 1e-8), u_next - u_last)
    assert mine == pytest.approx(value, rel=1e-8) and mine <= value * (1 + 1e-12)
    # The updates agree to 3e-6-2e-5 N m (measured; the dense solve varies there): on
    # wrist_3 (least inertia) and on the last two samples (which move the motion only
    # through Gam1, O(h^2)), R = 1e-8 leaves directions whose cost such a change moves by
    # 1e-16 of J, below the dense solver's tolerance; at R = 1e-6 the two agree to 1e-6 N m
    # (tests/ilc/test_constrained.py).
    np.testing.assert_allclose(u_next - u_last, ref, rtol=0.0, atol=1e-4)


def test_hard_constraints_that_never_bind_give_the_riccati_update_bit_for_bit() -> None:
    limit = np.array([1e4, 1e4])
    kw = dict(n_trials=3, duration=0.5, dt=1e-3, torque_limit=limit)
    runs = [
        run_ilc(ROBOT, TRAJ, NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, **extra), **kw)
        for extra in ({"torque_limit": limit, "max_torque_rate": 1e7}, {})
    ]
    assert np.array_equal(runs[0].feedforward, runs[1].feedforward)
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, torque_limit=limit)
    run_ilc(ROBOT, TRAJ, law, **kw)
    assert law.update_status(2).describe()["solver"] == "riccati"


def test_bad_constraint_settings_name_the_fix() -> None:
    with pytest.raises(ConfigError, match=r'constraints = "hard" keeps a torque limit, but'):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, constraints="hard")
    with pytest.raises(ConfigError, match=r"max_torque_rate is kept only with constraints"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, max_torque_rate=100.0)
    with pytest.raises(ConfigError, match=r"constraints must be one of \['hard', 'clip'\]"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, torque_limit=[1, 1], constraints="soft")
    with pytest.raises(ConfigError, match=r"max_torque_rate must be positive for every joint"):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, torque_limit=[1, 1], max_torque_rate=-1.0)


def _motion_limits_run(n_trials=2, **limits):
    """The paper arm for 1 s at r = 1e-6: trial 0 overshoots qd (1.0206 against 1.0 rad on
    joint1), and the free update predicts trial 1 at 1.0044 rad and 3.44 rad/s."""
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, r=1e-6, **limits)
    hist = run_ilc(ROBOT, TRAJ, law, n_trials=n_trials, duration=1.0, dt=1e-3)
    return law, hist


def test_position_and_velocity_limits_bind_on_the_prediction_and_the_next_trial() -> None:
    from pd_ilc.ilc.constrained import _states

    upper, speed = 1.002, 3.2  # [rad], [rad/s]: above qd's 1.0 and 3.0, below the update's
    law, hist = _motion_limits_run(
        position_limits=([-1.5, -1.5], [upper, 1.5]), velocity_limits=[speed, 10.0]
    )
    _, free = _motion_limits_run()
    assert free.trials[1].result.q[:, 0].max() > upper + 2e-3  # 1.00445 rad unconstrained
    assert np.abs(free.trials[1].result.dq[:, 0]).max() > speed + 0.2  # 3.443 rad/s
    status = law.update_status(1)
    assert status is not None and status.solver == "clarabel" and status.polished
    assert status.active_position[0] > 0 and status.active_velocity[0] > 0
    assert status.active_position[1] == status.active_velocity[1] == 0
    described = hist.trials[1].update
    assert described["active_position_constraints"] == list(status.active_position)
    # The prediction (trial 0's motion + the model's change) keeps the bounds ...
    model = law._state["model"]  # along trial 0: the last update of a 2-trial run
    before, after = hist.trials[0], hist.trials[1]
    x = _states(model, np.asarray(after.feedforward) - np.asarray(before.feedforward))
    predicted_q = before.result.q + x[:, :2]
    predicted_dq = before.result.dq + x[:, 2:]
    assert predicted_q[:, 0].max() <= upper * (1 + 1e-9)
    assert np.abs(predicted_dq[:, 0]).max() <= speed * (1 + 1e-9)
    # ... and the simulated trial 1 within the linearisation's error (1.4e-4 rad on this
    # update, free): measured 1.0020086 rad (8.6e-6 past) and 3.19987 rad/s.
    assert after.result.q[:, 0].max() <= upper + 2e-5
    assert np.abs(after.result.dq[:, 0]).max() <= speed + 1e-3
    assert np.abs(after.result.q - predicted_q).max() < 2e-4


def test_motion_limits_that_never_bind_give_the_riccati_update_bit_for_bit() -> None:
    law, hist = _motion_limits_run(n_trials=3, position_limits="urdf", velocity_limits="urdf")
    _, free = _motion_limits_run(n_trials=3)
    assert np.array_equal(hist.feedforward, free.feedforward)
    for j in (1, 2):
        status = law.update_status(j)
        assert status.solver == "riccati" and status.active_position == (0, 0)
        assert status.active_velocity == (0, 0)
    assert law.describe()["position_limits"] == [[-6.2832, -6.2832], [6.2832, 6.2832]]
    assert law.describe()["velocity_limits"] == [20.0, 20.0]


@pytest.mark.parametrize(
    ("limits", "match"),
    [
        (
            {"position_limits": ([np.nan, -1.0], [1.0, 1.0])},
            r"joint 'joint1' has a non-finite position limit \[nan, 1.0\]",
        ),
        (
            {"position_limits": ([-1.0, 1.0], [1.0, 0.5])},
            r"joint 'joint2' has position limits reversed or empty: lower 1.0 >= upper 0.5",
        ),
        (
            {"velocity_limits": [3.0, 0.0]},
            r"joint 'joint2' has velocity limit 0.0 \[rad/s or m/s\]; give a positive",
        ),
        (
            {"velocity_limits": [3.0, 2.0, 1.0]},
            r"velocity_limits needs one value per joint \(2\), got \[3.0, 2.0, 1.0\]",
        ),
        ({"position_limits": "URDF"}, r'position_limits must be "urdf" or a pair'),
        (
            {"position_limits": "urdf", "constraints": "clip", "torque_limit": [9.0, 9.0]},
            r"position_limits and velocity_limits are kept as hard constraints, not by a clip",
        ),
    ],
)
def test_bad_motion_limits_name_the_joint_the_value_and_the_fix(limits, match) -> None:
    with pytest.raises(ConfigError, match=match):
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, **limits)


def test_motion_limits_that_qd_or_the_start_leaves_are_refused_before_a_trial() -> None:
    law = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, position_limits=([-1.5, -1.5], [0.5, 1.5]))
    seen = []
    with pytest.raises(
        ConfigError,
        match=r"the desired trajectory leaves the position limits at joint 'joint1': position "
        r"0.999999 rad at t = 0.524 s, beyond its upper position limit 0.5 rad; no update can",
    ):
        run_ilc(ROBOT, TRAJ, law, n_trials=2, duration=1.0, progress=seen.append)
    assert seen == [] and law.update_status(1) is None  # nothing ran
    slow = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, velocity_limits=2.5)
    with pytest.raises(ConfigError, match=r"velocity 3 rad/s at t = 0 s, beyond its velocity"):
        run_ilc(ROBOT, TRAJ, slow, n_trials=2, duration=1.0)
    wide = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, position_limits=([-1.5, -1.5], [1.5, 1.5]))
    with pytest.raises(
        ConfigError,
        match=r"the arm's start \(initial_state\) leaves the position limits at joint 'joint2':"
        r" position 1.6 rad at t = 0 s, beyond its upper position limit 1.5 rad",
    ):
        run_ilc(
            ROBOT, TRAJ, wide, n_trials=2, duration=1.0, initial_state=([0.0, 1.6], [3.0, 0.0])
        )


def test_experiment_files_take_motion_limits_and_refuse_bad_ones(tmp_path) -> None:
    from pd_ilc.config.experiment import load_experiment

    head = (
        '[robot]\nsource = "paper"\n[trajectory]\ntype = "paper"\n[run]\ntrials = 2\n'
        'duration = 1.0\n[[case]]\nlaw = "norm-optimal"\nkp0 = 210.0\nkd0 = 210.0\n'
    )
    path = tmp_path / "limits.toml"
    path.write_text(
        head
        + 'position_limits = { lower = -1.5, upper = [1.002, 1.5] }\nvelocity_limits = "urdf"\n',
        encoding="utf-8",
    )
    law = load_experiment(path).cases[0].law
    assert law.describe()["position_limits"] == [[-1.5, -1.5], [1.002, 1.5]]
    assert law.describe()["velocity_limits"] == [20.0, 20.0]
    path.write_text(head + "position_limits = { lower = -1.5, upper = 0.5 }\n", encoding="utf-8")
    with pytest.raises(
        ConfigError,
        match=r"line 12: .case.position_limits.: the desired trajectory leaves the position "
        r"limits at joint 'joint1'",
    ):
        load_experiment(path)
    path.write_text(head + "position_limits = { lower = -1.5 }\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"position_limits needs both lower and upper"):
        load_experiment(path)
    path.write_text(head + "velocity_limits = -1.0\n", encoding="utf-8")
    with pytest.raises(
        ConfigError, match=r"'case.velocity_limits': joint 'joint1' has velocity limit -1.0"
    ):
        load_experiment(path)
