"""An identification's confidence box: its ends, its choice of parameters, its refusals."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pinocchio as pin
import pytest
from _plants import wrist_identification

from pd_ilc.analysis.confidence_box import confidence_box, largest_consistent_sigma
from pd_ilc.errors import ConfigError
from pd_ilc.model.estimate_ranges import FrictionRange, InertialParameterRange


@pytest.fixture(scope="module")
def identified():
    robot, ident = wrist_identification()
    return robot, ident, ident.robot_model(robot)


def test_the_box_is_each_estimate_plus_minus_k_std_in_the_identifications_order(identified):
    _, ident, _ = identified
    box = confidence_box(ident, 2.5, vary=["wrist_3_link.m*", "*.viscous", "*.coulomb"])
    wanted = [n for n in ident.parameter_names if ".I" not in n]
    assert [r.target for r in box.ranges] == wanted and box.size == 16
    at = {n: i for i, n in enumerate(ident.parameter_names)}
    for item in box.ranges:
        i = at[item.target]
        assert item.low == pytest.approx(ident.estimate[i] - 2.5 * ident.std[i], rel=1e-14)
        assert item.high == pytest.approx(ident.estimate[i] + 2.5 * ident.std[i], rel=1e-14)
        assert item.nominal == pytest.approx(ident.estimate[i], rel=1e-14)
    assert isinstance(box.ranges[0], InertialParameterRange) and box.units[:2] == ("kg", "kg m")
    assert isinstance(box.ranges[-1], FrictionRange) and box.units[-1] == "N m"


def test_the_plant_at_the_estimates_is_the_identified_robot(identified):
    _, ident, plant = identified
    box = confidence_box(ident, 2.0, vary=["wrist_3_link.m*", "*.coulomb"])
    centre = box.plant(plant, box.nominal)
    for j in range(plant.nv + 1):
        np.testing.assert_allclose(
            centre.model.inertias[j].toDynamicParameters(),
            plant.model.inertias[j].toDynamicParameters(),
            rtol=0,
            atol=1e-14,
        )
    np.testing.assert_allclose(centre.friction.coulomb, plant.friction.coulomb, rtol=1e-15)


def test_parameters_without_uncertainty_are_left_out(identified):
    _, ident, _ = identified
    covariance = np.array(ident.covariance)
    first = ident.parameter_names.index("shoulder_pan_joint.viscous")
    covariance[first, :] = covariance[:, first] = 0.0
    certain = dataclasses.replace(ident, covariance=covariance)
    box = confidence_box(certain, 1.0, vary=["*.viscous"])
    assert "friction:shoulder_pan_joint.viscous" not in box.names and box.size == 5
    with pytest.raises(ConfigError, match="no chosen identified parameter has a nonzero"):
        confidence_box(certain, 1.0, vary=["shoulder_pan_joint.viscous"])


def test_a_mass_that_would_go_negative_is_refused_with_the_parameter_and_the_fix(identified):
    _, ident, _ = identified
    (link,) = ident.links
    limit = link.parameters[0] / link.std[0]
    message = (
        r"wrist_3_link.m = 0.28\d* - 2000 x .* kg at -2000 sigma: a mass must be > 0; lower "
        r"sigma \(--sigma\) to below " + f"{limit:.4g}"
    )
    with pytest.raises(ConfigError, match=message) as exc:
        confidence_box(ident, 2000.0, vary=["wrist_3_link.m"])
    assert exc.value.name == "wrist_3_link.m"


def test_negative_friction_is_refused_never_clipped(identified):
    _, ident, _ = identified
    message = (
        r"shoulder_pan_joint.viscous = 0.7\d* - 500 x .* at -500 sigma: a friction "
        r"coefficient must be >= 0; lower sigma"
    )
    with pytest.raises(ConfigError, match=message):
        confidence_box(ident, 500.0, vary=["*.viscous"])


def test_a_body_box_with_an_unphysical_vertex_is_refused_at_the_exact_sigma(identified):
    """The pseudo-inertia at every vertex: positive definite below the limit, not above it."""
    _, ident, _ = identified
    (link,) = ident.links
    limit, _ = largest_consistent_sigma(link.parameters, link.std, range(10))
    assert 0.0 < limit < 2.0
    message = (
        r"wrist_3_link's inertial parameters at 2 sigma are no physical body at the box's "
        r"vertex .* lower sigma \(--sigma\) to below .*its mass and first moment alone stay "
        r"consistent: 'wrist_3_link.m\*'"
    )
    with pytest.raises(ConfigError, match=message):
        confidence_box(ident, 2.0)

    def smallest(k: float) -> float:
        out = np.inf
        for s in itertools.product((-1.0, 1.0), repeat=10):
            params = link.parameters + k * np.array(s) * link.std
            matrix = pin.PseudoInertia.FromDynamicParameters(params).toMatrix()
            out = min(out, float(np.linalg.eigvalsh(matrix).min()))
        return out

    assert smallest(0.99 * limit) > 0.0 > smallest(1.01 * limit)
    box = confidence_box(ident, 0.99 * limit, vary=["wrist_3_link.*"])
    assert box.size == 10


@pytest.mark.parametrize("sigma", [0.0, -1.0, float("nan"), float("inf"), True, "2"])
def test_sigma_must_be_a_finite_positive_number(identified, sigma):
    with pytest.raises(ConfigError, match=r"sigma .* must be a finite number > 0, e.g. 2, got"):
        confidence_box(identified[1], sigma)


def test_a_pattern_that_names_nothing_lists_the_parameters(identified):
    message = r"'payload.m' names no identified parameter; .*'wrist_3_link.m'"
    with pytest.raises(ConfigError, match=message):
        confidence_box(identified[1], 1.0, vary=["payload.m"])
