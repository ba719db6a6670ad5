"""The convergence certificate: dense checks and predicted vs observed next-trial errors."""

from __future__ import annotations

import numpy as np
import pytest

import pd_ilc
from pd_ilc.analysis._learning import learning_operator
from pd_ilc.analysis.certificate import certify
from pd_ilc.analysis.map_norm import _operator, map_norm_and_radius
from pd_ilc.errors import ConfigError
from pd_ilc.ilc import (
    DTypeLaw,
    FixedPDLaw,
    GradientLaw,
    NormOptimalLaw,
    PDFeedbackLaw,
    PTypeLaw,
    QFilteredPDLaw,
    SwitchedPDLaw,
    run_ilc,
)
from pd_ilc.ilc.laws.registry import make_law
from pd_ilc.ilc.lifted import lift_desired

ROBOT = pd_ilc.load_robot("paper")
TRAJ = pd_ilc.paper_trajectory()


def _laws():
    return [
        FixedPDLaw(210.0, 210.0),
        FixedPDLaw(2100.0, 2100.0),
        PTypeLaw(learning_gain=2000.0, kp=210.0, kd=210.0),
        DTypeLaw(learning_gain=210.0, kp=210.0, kd=210.0),
        NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize="desired", r=1e-10),
        GradientLaw(ROBOT, TRAJ, 210.0, 210.0, linearize="desired", gamma=3e5),
    ]


@pytest.mark.parametrize("law", _laws(), ids=lambda law: type(law).__name__)
def test_norm_and_radius_equal_dense_numpy(law) -> None:
    t = np.linspace(0.0, 0.05, 51)
    g = law.gains(0, 2)
    model = lift_desired(ROBOT, TRAJ, t, kp=g.kp, kd=g.kd)
    learn = learning_operator(law, 0, model, 2)
    a, at = _operator(model, learn)
    size = a.shape[0]
    dense = a.matmat(np.eye(size))
    np.testing.assert_allclose(at.matmat(np.eye(size)), dense.T, rtol=0, atol=1e-10)
    radius, norm, _ = map_norm_and_radius(model, learn, iterations=size)
    assert norm == pytest.approx(np.linalg.norm(dense, 2), rel=1e-9)
    if learn.samplewise is not None:
        # Block lower triangular: the radius is that of the diagonal blocks (the dense
        # eigensolver is not accurate for this non-normal matrix).
        assert not np.triu(dense, 2).any()
        blocks = np.array([dense[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] for k in range(50)])
        assert radius == pytest.approx(np.abs(np.linalg.eigvals(blocks)).max(), rel=1e-12)
    else:
        assert radius == pytest.approx(np.abs(np.linalg.eigvals(dense)).max(), rel=1e-9)
    # 20 Lanczos steps already give the norm from below within 1e-3 here.
    _, norm20, sweeps20 = map_norm_and_radius(model, learn)
    assert norm20 <= norm * (1 + 1e-12) and norm20 >= norm * (1 - 1e-3)
    assert sweeps20 >= 80


@pytest.mark.parametrize(
    "law", [FixedPDLaw(210.0, 210.0), SwitchedPDLaw(210.0, 210.0)], ids=["fixed", "switched"]
)
def test_predicted_next_error_matches_the_simulation(law) -> None:
    kw = dict(n_trials=4, duration=0.5, dt=1e-3)
    history = run_ilc(ROBOT, TRAJ, law, disturbance=pd_ilc.PaperDisturbance(), **kw)
    cert = certify(ROBOT, TRAJ, law, history=history, **kw)
    assert [p.trial for p in cert.pairs] == [0, 1, 2]
    for pair in cert.pairs[1:]:  # once errors are small (trial >= 1)
        assert pair.predicted == pytest.approx(pair.observed, rel=0.2)
        assert pair.spectral_radius < 1.0 and pair.norm < 1.0 and pair.monotonic
    switch = [p.switch_norm for p in cert.pairs]
    if isinstance(law, FixedPDLaw):
        assert switch == [0.0, 0.0, 0.0]
    else:
        assert all(s > 0 for s in switch)
        # Higher gains: faster asymptotic rate per trial.
        radii = [p.spectral_radius for p in cert.pairs]
        assert radii[2] < radii[1] < radii[0]
    assert cert.to_dict()["law"] == law.name


def test_laws_not_linear_in_the_error_are_refused() -> None:
    kw = dict(n_trials=3, duration=0.05, dt=1e-3)
    with pytest.raises(ConfigError, match="does not update its feedforward linearly"):
        certify(ROBOT, TRAJ, PDFeedbackLaw(210.0, 210.0), **kw)
    with pytest.raises(ConfigError, match="give it a fixed gamma"):
        certify(ROBOT, TRAJ, GradientLaw(ROBOT, TRAJ, 210.0, 210.0), **kw)
    with pytest.raises(ConfigError, match="at least 2 trials"):
        certify(ROBOT, TRAJ, FixedPDLaw(210.0, 210.0), n_trials=1, duration=0.05, dt=1e-3)


@pytest.mark.parametrize(("cutoff", "order"), [(10.0, 4), (100.0, 2), (30.0, 1)])
def test_q_filter_transpose_equals_the_dense_transpose(cutoff, order) -> None:
    law = QFilteredPDLaw(210.0, 210.0, cutoff=cutoff, order=order)
    n = 51
    dense = law.filter(np.eye(n), 1e-3)  # column k: Q of the unit vector at sample k
    np.testing.assert_allclose(law.filter_transpose(np.eye(n), 1e-3), dense.T, rtol=0, atol=1e-10)
    x = np.random.default_rng(3).standard_normal((n, 2))
    np.testing.assert_allclose(law.filter_transpose(x, 1e-3), dense.T @ x, rtol=0, atol=1e-10)
    assert np.abs(dense - dense.T).max() > 0.1  # the edge padding: Q is not symmetric


@pytest.mark.parametrize("kind", ["q-filtered", "q-switched"])
def test_q_filtered_map_equals_dense_numpy(kind) -> None:
    """A_j = Q (I - K_j G_j) on all samples, from dense numpy matrices of Q, K and G."""
    law = make_law(kind, kp0=210.0, kd0=210.0)
    n, nv, j = 51, 2, 2
    t = np.linspace(0.0, 0.05, n)
    g = law.gains(j, nv)
    model = lift_desired(ROBOT, TRAJ, t, kp=g.kp, kd=g.kd)
    learn = learning_operator(law, j, model, nv)
    size = n * nv
    lifted = model.apply(np.eye(size).reshape(n, nv, size)).reshape(n * 2 * nv, size)
    feedback = np.kron(np.eye(n), np.concatenate([g.kp, g.kd], axis=1))
    q = np.kron(law.filter(np.eye(n), 1e-3), np.eye(nv))
    expected = q @ (np.eye(size) - feedback @ lifted)
    a, at = _operator(model, learn)
    assert a.shape == (size, size)
    np.testing.assert_allclose(a.matmat(np.eye(size)), expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(at.matmat(np.eye(size)), expected.T, rtol=0, atol=1e-9)
    radius, norm, _ = map_norm_and_radius(model, learn)
    assert norm == pytest.approx(np.linalg.norm(expected, 2), rel=1e-6)
    assert radius == pytest.approx(np.abs(np.linalg.eigvals(expected)).max(), rel=1e-9)


@pytest.mark.parametrize("kind", ["q-filtered", "q-switched"])
def test_q_filtered_prediction_matches_the_simulation(kind) -> None:
    law = make_law(kind, kp0=210.0, kd0=210.0)
    kw = dict(n_trials=4, duration=0.5, dt=1e-3)
    history = run_ilc(ROBOT, TRAJ, law, disturbance=pd_ilc.PaperDisturbance(), **kw)
    cert = certify(ROBOT, TRAJ, law, history=history, **kw)
    for pair in cert.pairs[1:]:  # once errors are small (trial >= 1)
        assert pair.predicted == pytest.approx(pair.observed, rel=0.2)
        assert pair.filter_norm is not None and pair.filter_norm > 0  # Q keeps part of u*
    # filtfilt's odd edge extension makes ||Q|| about 3 here: the map is no contraction.
    assert all(pair.norm > 1.0 and not pair.monotonic for pair in cert.pairs)
    assert cert.warnings


def test_sampled_loop_certificate_finds_the_band_where_the_replay_grows() -> None:
    from pd_ilc.ilc.gains import default_gains
    from pd_ilc.model.controller import JointController
    from pd_ilc.model.trajectory import SumOfSines

    robot = pd_ilc.load_robot("ur5")
    traj = SumOfSines(
        amplitudes=np.full((6, 1), 0.4),
        frequencies=np.full((6, 1), 2 * np.pi / 5.0),
        phases=np.linspace(0.0, np.pi, 6)[:, None],
        offsets=np.array([0.0, -1.2, 1.5, -1.5, -1.57, 0.0]),
    )
    gains = default_gains(robot, traj, 5.0)
    controller = JointController(1000.0, "zoh", 1)
    settings = dict(n_trials=3, duration=0.5, dt=1e-3, controller=controller)
    replay = make_law("switched", kp0=gains.kp0, kd0=gains.kd0, schedule="paper", beta_max=2.0)
    filtered = make_law("q-switched", kp0=gains.kp0, kd0=gains.kd0, schedule="paper", beta_max=2.0)
    certificates = {}
    for law in (replay, filtered):
        history = run_ilc(robot, traj, law, **settings)
        cert = certify(
            robot,
            traj,
            law,
            history=history,
            n_trials=3,
            duration=0.5,
            dt=1e-3,
            controller=controller,
            frequencies=12,
        )
        for pair in cert.pairs:  # the sampled model predicts the sampled trials
            assert abs(pair.predicted - pair.observed) <= 0.05 * pair.observed
        certificates[law.name] = cert
    switched = certificates[replay.name]
    # each tick replays where it was read: S (I - K G) has S on its diagonal (radius 1)
    assert [p.spectral_radius for p in switched.pairs] == [1.0, 1.0]
    assert sum("spectral radius 1, the hold's" in w for w in switched.warnings) == 2
    low, high = switched.pairs[1].growth_band
    assert 5.0 < low < 50.0 < 200.0 < high <= 500.0
    assert switched.pairs[1].peak_gain > 2.0
    assert any("exceeds 1 from" in w for w in switched.warnings)
    assert all(p.growth_band is None for p in certificates[filtered.name].pairs)
    assert certificates[filtered.name].to_dict()["pairs"][0]["growth_band"] is None


@pytest.mark.parametrize("constraints", ["hard", "clip"])
def test_a_law_with_a_torque_limit_is_certified_away_from_active_limits(constraints) -> None:
    kw = dict(n_trials=2, duration=0.05, dt=1e-3)
    plain = NormOptimalLaw(ROBOT, TRAJ, 210.0, 210.0, linearize="desired", r=1e-10)
    limited = NormOptimalLaw(
        ROBOT,
        TRAJ,
        210.0,
        210.0,
        linearize="desired",
        r=1e-10,
        torque_limit=[80.0, 40.0],
        constraints=constraints,
    )
    free, kept = certify(ROBOT, TRAJ, plain, **kw), certify(ROBOT, TRAJ, limited, **kw)
    # the linear map is the same: the limits change only what is said about it
    assert kept.pairs[0].norm == pytest.approx(free.pairs[0].norm, rel=1e-12)
    assert not any("torque limit" in w for w in free.warnings)
    (said,) = [w for w in kept.warnings if "torque limit" in w]
    assert f"({constraints!r})" in said and "no limit is active" in said
