"""The robust certificate: dense checks at the grid points, and simulations of the plants."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from _plants import wrist_identification

from pd_ilc.analysis.certificate import certify
from pd_ilc.analysis.confidence_box import confidence_box
from pd_ilc.analysis.robust import AXES_ONLY, GRID_ONLY, certify_robust
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError, DivergenceError, RobotModelError
from pd_ilc.ilc import (
    FixedPDLaw,
    NormOptimalLaw,
    PDFeedbackLaw,
    QFilteredPDLaw,
    SwitchedPDLaw,
    run_ilc,
)
from pd_ilc.ilc.laws.registry import make_law
from pd_ilc.ilc.lifted import lift_desired
from pd_ilc.model.parameter_set import MassScaleRange, ParameterSet, PayloadRange
from pd_ilc.sim.result import time_grid

EXPERIMENT = load_experiment(Path(__file__).parents[2] / "examples" / "ur5.toml")
UR5, MOTION = EXPERIMENT.robot, EXPERIMENT.trajectory
BASE = EXPERIMENT.base_law()
PAYLOAD = PayloadRange(frame="tool0", low=0.0, high=3.0)


def _norm_optimal(r: float = 1e-11) -> NormOptimalLaw:
    law = make_law(
        "norm-optimal",
        kp0=BASE.kp0,
        kd0=BASE.kd0,
        robot=UR5,
        trajectory=MOTION,
        options={"linearize": "desired", "r": r},
    )
    assert isinstance(law, NormOptimalLaw)
    return law


def _dense_learning(law, t: np.ndarray, nv: int) -> np.ndarray:
    """L as an explicit (N nv, N 2 nv) matrix, from the law's model (never the plant)."""
    n = t.size
    g = law.gains(0, nv)
    if isinstance(law, NormOptimalLaw):
        g0 = lift_desired(UR5, MOTION, t, kp=g.kp, kd=g.kd).dense()
        q = np.diag(np.tile(law.q_diag(nv), n))
        r = np.diag(np.tile(np.broadcast_to(law.r, (nv,)), n))
        return np.linalg.solve(g0.T @ q @ g0 + r, g0.T @ q)
    return np.kron(np.eye(n), np.concatenate([g.kp, g.kd], axis=1))


@pytest.mark.parametrize(
    "law", [FixedPDLaw(BASE.kp0, BASE.kd0), _norm_optimal(1e-9)], ids=["fixed", "norm-optimal"]
)
def test_the_worst_case_at_the_grid_points_equals_dense_numpy(law) -> None:
    """Every grid point's norm and radius, from numpy.linalg on A = I - L G_plant."""
    duration, dt, nv = 0.04, 1e-3, UR5.nv
    t = time_grid(duration, dt)
    size = (t.size - 1) * nv
    box = ParameterSet(
        (
            PayloadRange(frame="tool0", low=0.0, high=4.0),
            MassScaleRange(link="wrist_3_link", low=0.3, high=1.0),
        )
    )
    cert = certify_robust(
        UR5, MOTION, law, box, n_trials=2, duration=duration, dt=dt, grid=2, refine=0,
        iterations=size,
    )  # fmt: skip
    assert len(cert.points) == 4 and cert.bound == GRID_ONLY
    learning = _dense_learning(law, t, nv)
    g = law.gains(0, nv)
    dense_norms = []
    for point in cert.points:
        plant = box.plant(UR5, point.values)
        lifted = lift_desired(plant, MOTION, t, kp=g.kp, kd=g.kd).dense()
        a = (np.eye(t.size * nv) - learning @ lifted)[nv:, nv:]  # samples 1 .. N-1
        norm = np.linalg.norm(a, 2)
        if isinstance(law, FixedPDLaw):
            # block lower triangular: the radius is that of its diagonal blocks
            blocks = np.array([a[k : k + nv, k : k + nv] for k in range(0, size, nv)])
            radius = np.abs(np.linalg.eigvals(blocks)).max()
        else:
            radius = np.abs(np.linalg.eigvals(a)).max()
        assert point.norm == pytest.approx(norm, rel=1e-9)
        assert point.spectral_radius == pytest.approx(radius, rel=1e-9)
        dense_norms.append(norm)
    assert cert.norm == pytest.approx(max(dense_norms), rel=1e-9)
    assert cert.worst.values == cert.points[int(np.argmax(dense_norms))].values
    # the plants differ from the law's model: the norms are not all equal
    assert max(dense_norms) - min(dense_norms) > 1e-6


def test_a_range_where_the_law_diverges_has_its_worst_norm_where_the_simulation_diverges() -> None:
    """Norm-optimal ILC learning from the URDF while the wrist's last link is lighter."""
    law = _norm_optimal()
    kw = {"n_trials": 10, "duration": 0.3, "dt": 1e-3}
    box = ParameterSet((MassScaleRange(link="wrist_3_link", low=0.2, high=1.0),))
    cert = certify_robust(UR5, MOTION, law, box, grid=5, refine=1, **kw)
    assert cert.norm > 1.0 and cert.verdict == "not convergent"
    assert cert.worst.values == (0.2,)
    assert any("edge" in w for w in cert.warnings)
    growth = {}
    for scale in (0.2, 0.4, 0.8, 1.0):
        try:
            history = run_ilc(box.plant(UR5, (scale,)), MOTION, law, **kw)
        except DivergenceError:
            growth[scale] = np.inf
            continue
        errors = [float(np.abs(rec.result.e).max()) for rec in history.trials]
        growth[scale] = errors[-1] / min(errors)
    at = {p.values[0]: p for p in cert.points}
    assert growth[0.2] == np.inf  # the simulation diverges ...
    assert growth[0.4] > 10.0  # ... or its error grows again
    for scale in (0.8, 1.0):  # ... where the certificate's norm is < 1 it does not
        assert growth[scale] == pytest.approx(1.0, abs=0.1)
        assert at[scale].norm < 1.0
    assert at[0.2].norm > at[0.4].norm > 1.0


def test_a_range_where_every_plant_converges_monotonically_has_a_norm_below_1() -> None:
    law = _norm_optimal()
    duration, dt = 0.1, 1e-3
    box = ParameterSet((PAYLOAD,))
    cert = certify_robust(
        UR5, MOTION, law, box, n_trials=6, duration=duration, dt=dt, grid=3, refine=1,
        iterations=120,
    )  # fmt: skip
    assert cert.norm < 1.0 and cert.monotonic and cert.verdict == "monotonic"
    assert cert.worst.values == (3.0,)  # the heaviest payload is the worst
    for payload in (0.0, 1.5, 3.0):
        history = run_ilc(box.plant(UR5, (payload,)), MOTION, law, n_trials=6, duration=duration)
        errors = [float(np.abs(rec.result.e).max()) for rec in history.trials]
        assert all(b < a for a, b in itertools.pairwise(errors)), errors
    # the Lanczos norm has converged: it is not below the radius anywhere, and it is
    # numpy's at the worst point
    assert not any("not converged" in w for w in cert.warnings)
    t, nv, g = time_grid(duration, dt), UR5.nv, law.gains(0, UR5.nv)
    lifted = lift_desired(box.plant(UR5, (3.0,)), MOTION, t, kp=g.kp, kd=g.kd).dense()
    a = (np.eye(t.size * nv) - _dense_learning(law, t, nv) @ lifted)[nv:, nv:]
    assert cert.norm == pytest.approx(np.linalg.norm(a, 2), rel=1e-6)


def test_refinement_halves_the_spacing_next_to_the_worst_point() -> None:
    law = FixedPDLaw(BASE.kp0, BASE.kd0)
    box = ParameterSet((PayloadRange(frame="tool0", low=0.0, high=8.0),))
    kw = {"n_trials": 2, "duration": 0.05, "dt": 1e-3}
    coarse = certify_robust(UR5, MOTION, law, box, grid=5, refine=0, **kw)
    fine = certify_robust(UR5, MOTION, law, box, grid=5, refine=2, **kw)
    assert coarse.resolution == (2.0,)
    assert fine.refinements == 2 and fine.resolution == (0.5,)
    added = [p for p in fine.points if p.refined]
    assert len(added) == len(fine.points) - 5 >= 2
    assert fine.norm >= coarse.norm
    # each refined point lies next to the worst of the points before it
    assert all(abs(p.values[0] - fine.worst.values[0]) <= 1.0 for p in added)


def test_switched_gains_evaluate_one_pair_per_distinct_gain_and_report_the_worst() -> None:
    kw = {"n_trials": 4, "duration": 0.05, "dt": 1e-3, "grid": 2, "refine": 0}
    box = ParameterSet((PAYLOAD,))
    switched = certify_robust(UR5, MOTION, SwitchedPDLaw(BASE.kp0, BASE.kd0), box, **kw)
    fixed = certify_robust(UR5, MOTION, FixedPDLaw(BASE.kp0, BASE.kd0), box, **kw)
    assert switched.pairs == (0, 1, 2) and fixed.pairs == (0,)
    assert {p.trial for p in fixed.points} == {0}
    assert switched.points[0].products == 3 * fixed.points[0].products


def test_the_result_is_a_frozen_json_document(tmp_path) -> None:
    box = ParameterSet((PAYLOAD,))
    cert = certify_robust(
        UR5, MOTION, FixedPDLaw(BASE.kp0, BASE.kd0), box, n_trials=2, duration=0.05,
        dt=1e-3, grid=3, refine=1,
    )  # fmt: skip
    path = cert.save(tmp_path / "robust.json")
    document = json.loads(path.read_text())
    assert document == json.loads(json.dumps(cert.to_dict()))
    assert document["bound"] == "grid only"
    assert document["worst"] == {"payload:tool0": cert.worst.values[0]}
    assert document["resolution"] == {"payload:tool0": cert.resolution[0]}
    assert document["parameters"][0]["target"] == "tool0"
    assert document["parameters"][0]["offset"] == [0.0, 0.0, 0.0]
    # the worst is at an end (0 kg): one neighbour to refine towards
    assert len(document["points"]) == len(cert.points) == 3 + 1
    assert [p["refined"] for p in document["points"]] == [False, False, False, True]
    with pytest.raises(AttributeError):
        cert.law = "other"  # type: ignore[misc]


def test_bad_input_is_refused_with_the_fix() -> None:
    kw = {"n_trials": 2, "duration": 0.05, "dt": 1e-3}
    box = ParameterSet((PAYLOAD,))
    law = FixedPDLaw(BASE.kp0, BASE.kd0)
    with pytest.raises(ConfigError, match="does not update its feedforward linearly"):
        certify_robust(UR5, MOTION, PDFeedbackLaw(BASE.kp0, BASE.kd0), box, **kw)
    with pytest.raises(ConfigError, match="parameters must be a ParameterSet"):
        certify_robust(UR5, MOTION, law, [PAYLOAD], **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="at least 2 points per parameter"):
        certify_robust(UR5, MOTION, law, box, grid=1, **kw)
    with pytest.raises(ConfigError, match="refine"):
        certify_robust(UR5, MOTION, law, box, refine=-1, **kw)
    with pytest.raises(RobotModelError, match="no frame 'gripper'"):
        other = ParameterSet((PayloadRange(frame="gripper", low=0.0, high=1.0),))
        certify_robust(UR5, MOTION, law, other, **kw)
    with pytest.raises(ConfigError, match="at least 2 trials"):
        certify_robust(UR5, MOTION, law, box, n_trials=1, duration=0.05, dt=1e-3)


@pytest.mark.parametrize(
    "law",
    [
        FixedPDLaw(BASE.kp0, BASE.kd0),
        QFilteredPDLaw(BASE.kp0, BASE.kd0, cutoff=20.0),
        _norm_optimal(1e-9),
    ],
    ids=["fixed", "q-filtered", "norm-optimal"],
)
def test_under_a_sampled_controller_each_plant_is_certified_on_its_sampled_loop(law) -> None:
    """At the URDF's point the robust norm is pd_ilc.certify's on the sampled loop."""
    from pd_ilc.analysis.certificate import certify
    from pd_ilc.model.controller import JointController

    duration, dt = 0.04, 1e-3
    size = (time_grid(duration, dt).size - 1) * UR5.nv
    controller = JointController(frequency=1000.0, hold="zoh", delay=1)
    kw = {"n_trials": 2, "duration": duration, "dt": dt, "iterations": size}
    box = ParameterSet((PayloadRange(frame="tool0", low=0.0, high=2.0),))
    sampled = certify_robust(UR5, MOTION, law, box, grid=2, refine=0, controller=controller, **kw)
    continuous = certify_robust(UR5, MOTION, law, box, grid=2, refine=0, **kw)
    nominal = certify(UR5, MOTION, law, controller=controller, **kw).pairs[0]
    at_urdf = next(p for p in sampled.points if p.values == (0.0,))
    assert at_urdf.norm == pytest.approx(nominal.norm, rel=1e-9)
    # the loop matters: the continuous PD's map is another one
    cont = next(p for p in continuous.points if p.values == (0.0,))
    assert abs(cont.norm - at_urdf.norm) > 1e-6 * at_urdf.norm
    many = ParameterSet(
        tuple(
            MassScaleRange(link=f"{j}_link", low=0.5, high=1.5)
            for j in ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
        )
    )
    message = (
        r"a grid of 5 x 5 x 5 x 5 x 5 x 5 values over 6 parameters is 1.56e\+04 points \(at "
        r"most 10000\); search the box along its axes \(search='axes', --search axes: 14"
    )
    with pytest.raises(ConfigError, match=message):
        certify_robust(UR5, MOTION, law, many, grid=5, **kw)
    with pytest.raises(ConfigError, match=r"search must be one of \['grid', 'axes'\]"):
        certify_robust(UR5, MOTION, law, box, search="random", **kw)


@pytest.fixture(scope="module")
def identified():
    """The identified UR5 (a 2 s trial: its wrist body and friction) and its 2-sigma box."""
    robot, ident = wrist_identification()
    box = confidence_box(ident, 2.0, vary=["wrist_3_link.m*", "*.viscous"])
    return ident.robot_model(robot), box


def test_the_axis_search_evaluates_the_centre_each_end_and_the_worse_vertex(identified) -> None:
    """2 n + 1 points on the axes, then the vertex; each norm is certify's for that plant."""
    plant, box = identified
    law = FixedPDLaw(BASE.kp0, BASE.kd0)
    duration, dt, n = 0.03, 1e-3, box.size
    size = (time_grid(duration, dt).size - 1) * plant.nv
    kw = {"n_trials": 2, "duration": duration, "dt": dt, "iterations": size}
    cert = certify_robust(plant, MOTION, law, box, refine=0, search="axes", **kw)
    assert n == 10 and len(cert.points) == 2 * n + 2
    assert cert.bound == AXES_ONLY and cert.search == "axes" and cert.grid == (3,) * n
    centre = cert.points[0].values
    assert centre == box.nominal
    ends = {p.values: p.norm for p in cert.points[1 : 2 * n + 1]}
    for i, item in enumerate(box.ranges):
        for end in (item.low, item.high):
            assert (*centre[:i], end, *centre[i + 1 :]) in ends
    vertex = cert.points[-1]
    for i, item in enumerate(box.ranges):
        low = ends[(*centre[:i], item.low, *centre[i + 1 :])]
        high = ends[(*centre[:i], item.high, *centre[i + 1 :])]
        assert vertex.values[i] == (item.low if low > high else item.high)
    assert cert.norm == max(p.norm for p in cert.points)
    # the plants differ: the search saw something to compare
    assert max(ends.values()) - min(ends.values()) > 1e-9
    # at a point, the robust norm is the single-plant certificate's (the PD law's L takes no
    # model, so certifying the plant itself is the same map)
    for point in (cert.points[0], cert.points[2 * n], vertex):
        single = certify(box.plant(plant, point.values), MOTION, law, **kw)
        assert point.norm == pytest.approx(single.pairs[0].norm, rel=1e-9)
        assert point.spectral_radius == pytest.approx(single.pairs[0].spectral_radius, rel=1e-9)


def test_refinement_after_the_axis_search_moves_halfway_back_to_the_centre(identified) -> None:
    plant, box = identified
    law = FixedPDLaw(BASE.kp0, BASE.kd0)
    kw = {"n_trials": 2, "duration": 0.04, "dt": 1e-3, "search": "axes"}
    coarse = certify_robust(plant, MOTION, law, box, refine=0, **kw)
    fine = certify_robust(plant, MOTION, law, box, refine=1, **kw)
    widths = tuple(r.high - r.low for r in box.ranges)
    worst = coarse.worst.values
    assert worst == coarse.points[-1].values  # the vertex is the worst
    assert coarse.resolution == pytest.approx(widths, rel=1e-12)  # nothing else on its lines
    added = [p for p in fine.points if p.refined]
    assert len(added) == box.size and fine.refinements == 1
    centre = box.nominal
    for p in added:
        (i,) = [k for k in range(box.size) if p.values[k] != worst[k]]
        assert p.values[i] == pytest.approx(0.5 * (worst[i] + centre[i]), rel=1e-15)
    assert fine.norm >= coarse.norm
