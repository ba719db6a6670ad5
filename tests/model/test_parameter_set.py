"""Boxes of plant parameters: their grids, the plant at a point, and the refused ranges."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError, RobotModelError
from pd_ilc.model.parameter_set import MassScaleRange, ParameterSet, PayloadRange
from pd_ilc.model.plant_changes import scale_inertias, with_payload

UR5 = load_experiment(Path(__file__).parents[2] / "examples" / "ur5.toml").robot


def test_the_grid_spans_each_range_with_its_ends() -> None:
    box = ParameterSet(
        (
            PayloadRange(frame="tool0", low=0.0, high=3.0),
            MassScaleRange(link="wrist_3_link", low=0.5, high=1.0),
        )
    )
    points = box.grid((4, 2))
    assert len(points) == 8
    assert points[0] == (0.0, 0.5) and points[-1] == (3.0, 1.0)
    assert sorted({p[0] for p in points}) == [0.0, 1.0, 2.0, 3.0]
    assert box.names == ("payload:tool0", "mass-scale:wrist_3_link")
    assert box.units == ("kg", "factor")
    assert box.nominal == (0.0, 1.0)


def test_the_plant_is_the_payload_on_the_scaled_link_not_a_scaled_payload() -> None:
    box = ParameterSet(
        (
            PayloadRange(frame="tool0", low=0.0, high=3.0),
            MassScaleRange(link="wrist_3_link", low=0.5, high=1.0),
        )
    )
    plant = box.plant(UR5, (2.0, 0.5))
    expected = with_payload(scale_inertias(UR5, {"wrist_3_joint": 0.5}), 2.0, "tool0")
    q = np.linspace(-1.0, 1.0, UR5.nv)
    np.testing.assert_allclose(plant.mass_matrix(q), expected.mass_matrix(q), rtol=0, atol=1e-12)
    wrist = UR5.model.getJointId("wrist_3_joint")
    assert plant.model.inertias[wrist].mass == pytest.approx(
        0.5 * UR5.model.inertias[wrist].mass + 2.0, rel=1e-12
    )
    assert "payload:tool0=2" in plant.name
    # the nominal robot is not modified
    assert UR5.model.inertias[wrist].mass == pytest.approx(0.1879)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: PayloadRange(frame="tool0", low=3.0, high=1.0), r"reversed: 3 \.\. 1 \[kg\]"),
        (lambda: PayloadRange(frame="tool0", low=2.0, high=2.0), r"is empty: 2 \.\. 2"),
        (lambda: PayloadRange(frame="tool0", low=-1.0, high=2.0), r"reaches -1 \[kg\].*>= 0"),
        (lambda: MassScaleRange(link="forearm_link", low=0.0, high=1.0), r"must be > 0"),
        (lambda: PayloadRange(frame="tool0", low=0.0, high=np.inf), r"finite ends"),
        (lambda: ParameterSet(()), r"at least one range"),
        (
            lambda: ParameterSet(
                (
                    PayloadRange(frame="tool0", low=0.0, high=1.0),
                    PayloadRange(frame="tool0", low=1.0, high=2.0),
                )
            ),
            r"names \['payload:tool0'\] more than once",
        ),
    ],
)
def test_bad_ranges_are_refused_by_value(make, message) -> None:
    with pytest.raises(ConfigError, match=message):
        make()


def test_unknown_frames_and_links_are_refused_with_the_robots_names() -> None:
    with pytest.raises(RobotModelError, match=r"no frame 'gripper'.*'tool0'"):
        ParameterSet((PayloadRange(frame="gripper", low=0.0, high=1.0),)).check(UR5)
    with pytest.raises(RobotModelError, match=r"no frame 'hand_link'.*'wrist_3_link'"):
        ParameterSet((MassScaleRange(link="hand_link", low=0.5, high=1.0),)).check(UR5)
    with pytest.raises(RobotModelError, match=r"'base_link' is fixed to the world"):
        ParameterSet((MassScaleRange(link="base_link", low=0.5, high=1.0),)).check(UR5)


def test_points_outside_the_box_and_bad_grids_are_refused() -> None:
    box = ParameterSet((PayloadRange(frame="tool0", low=0.0, high=3.0),))
    with pytest.raises(ConfigError, match=r"payload:tool0 = 4 \[kg\] is outside its range"):
        box.plant(UR5, (4.0,))
    with pytest.raises(ConfigError, match="at least 2 points per parameter"):
        box.grid(1)
    with pytest.raises(ConfigError, match="one grid size for all 1 parameters or one each"):
        box.grid((3, 3))
