"""The bound between grid points: dense second differences and a fine dense grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pd_ilc.analysis.robust import GRID_ONLY, certify_robust
from pd_ilc.analysis.robust_bound import CURVATURE
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError
from pd_ilc.ilc import FixedPDLaw, NormOptimalLaw
from pd_ilc.ilc.laws.registry import make_law
from pd_ilc.ilc.lifted import lift_desired
from pd_ilc.model.parameter_set import MassScaleRange, ParameterSet, PayloadRange
from pd_ilc.sim.result import time_grid

EXPERIMENT = load_experiment(Path(__file__).parents[2] / "examples" / "ur5.toml")
UR5, MOTION = EXPERIMENT.robot, EXPERIMENT.trajectory
BASE = EXPERIMENT.base_law()
PAYLOAD = ParameterSet((PayloadRange(frame="tool0", low=0.0, high=3.0),))
DURATION, DT = 0.04, 1e-3
T = time_grid(DURATION, DT)
SIZE = (T.size - 1) * UR5.nv


def _norm_optimal() -> NormOptimalLaw:
    law = make_law(
        "norm-optimal", kp0=BASE.kp0, kd0=BASE.kd0, robot=UR5, trajectory=MOTION,
        options={"linearize": "desired", "r": 1e-9},
    )  # fmt: skip
    assert isinstance(law, NormOptimalLaw)
    return law


LAWS = [FixedPDLaw(BASE.kp0, BASE.kd0), _norm_optimal()]


def _dense_map(law, box: ParameterSet, values: tuple[float, ...]) -> np.ndarray:
    """A(theta) = I - L G(theta) on samples 1 .. N-1, dense (L from the law's model)."""
    nv, n = UR5.nv, T.size
    g = law.gains(0, nv)
    if isinstance(law, NormOptimalLaw):
        g0 = lift_desired(UR5, MOTION, T, kp=g.kp, kd=g.kd).dense()
        q = np.diag(np.tile(law.q_diag(nv), n))
        r = np.diag(np.tile(np.broadcast_to(law.r, (nv,)), n))
        learning = np.linalg.solve(g0.T @ q @ g0 + r, g0.T @ q)
    else:
        learning = np.kron(np.eye(n), np.concatenate([g.kp, g.kd], axis=1))
    plant = box.plant(UR5, values)
    lifted = lift_desired(plant, MOTION, T, kp=g.kp, kd=g.kd).dense()
    return (np.eye(n * nv) - learning @ lifted)[nv:, nv:]


def _certify(law, box: ParameterSet, grid, refine: int = 0):
    return certify_robust(
        UR5, MOTION, law, box, n_trials=2, duration=DURATION, dt=DT, grid=grid,
        refine=refine, iterations=SIZE, curvature=True,
    )  # fmt: skip


@pytest.mark.parametrize("law", LAWS, ids=["fixed", "norm-optimal"])
def test_the_curvature_is_the_dense_second_difference_and_the_bound_covers_a_fine_grid(
    law,
) -> None:
    coarse = _certify(law, PAYLOAD, 3)
    assert coarse.bound == CURVATURE and coarse.between is not None
    maps = {v: _dense_map(law, PAYLOAD, (v,)) for v in (0.0, 1.5, 3.0)}
    second = np.linalg.norm(maps[0.0] - 2.0 * maps[1.5] + maps[3.0], 2) / 1.5**2
    assert coarse.between.curvature[0] == pytest.approx(second, rel=1e-9)
    grid_max = max(np.linalg.norm(a, 2) for a in maps.values())
    assert coarse.norm == pytest.approx(grid_max, rel=1e-9)
    assert coarse.between.norm == pytest.approx(grid_max + 1.5**2 / 8.0 * second, rel=1e-9)
    fine = max(np.linalg.norm(_dense_map(law, PAYLOAD, (v,)), 2) for v in np.linspace(0, 3, 31))
    assert coarse.norm <= fine * (1 + 1e-12) and fine <= coarse.between.norm
    document = coarse.to_dict()
    assert document["bound"] == CURVATURE
    assert document["bound_norm"] == coarse.between.norm
    assert document["curvature"] == {"payload:tool0": coarse.between.curvature[0]}
    # a finer grid: a smaller bound, still above the fine maximum
    finer = _certify(law, PAYLOAD, 5)
    assert fine <= finer.between.norm < coarse.between.norm


def test_refined_points_split_the_cells_of_a_one_pair_law() -> None:
    law = LAWS[0]
    plain, refined = _certify(law, PAYLOAD, 3), _certify(law, PAYLOAD, 3, refine=2)
    assert refined.between is not None and plain.between is not None
    assert refined.between.widths[0] < plain.between.widths[0]
    assert refined.between.norm <= plain.between.norm + 1e-12


def test_fewer_than_three_values_along_a_parameter_leave_it_grid_only() -> None:
    box = ParameterSet(
        (
            PayloadRange(frame="tool0", low=0.0, high=3.0),
            MassScaleRange(link="wrist_3_link", low=0.5, high=1.0),
        )
    )
    cert = _certify(LAWS[0], box, (3, 2))
    assert cert.bound == GRID_ONLY and cert.between is None
    assert cert.to_dict()["bound_norm"] is None
    two = _certify(LAWS[0], box, (3, 3))
    assert two.bound == CURVATURE and two.between is not None
    assert len(two.between.curvature) == 2 and min(two.between.curvature) > 0.0
    assert two.between.norm > two.norm


def test_a_curvature_that_is_not_a_bool_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"curvature must be True .* got 'yes'"):
        certify_robust(
            UR5, MOTION, LAWS[0], PAYLOAD, n_trials=2, duration=DURATION, dt=DT,
            curvature="yes",  # type: ignore[arg-type]
        )  # fmt: skip
