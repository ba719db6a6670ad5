"""Joint friction in experiment files: [robot] friction and [plant] friction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError
from pd_ilc.ilc.provenance import run_metadata

BASE = """\
[robot]
source = "paper"
{robot}

[run]
trials = 2
duration = 0.2

[[case]]
name = "switched"
law = "switched"
kp0 = 210.0
kd0 = 210.0
{plant}
"""


def _load(tmp_path: Path, robot: str = "", plant: str = ""):
    path = tmp_path / "exp.toml"
    path.write_text(BASE.format(robot=robot, plant=plant), encoding="utf-8")
    return load_experiment(path)


def test_the_robots_friction_from_the_file(tmp_path):
    exp = _load(
        tmp_path,
        "friction = { viscous = [0.8, 0.5], coulomb = 0.4, velocity_scale = 0.02 }",
    )
    friction = exp.robot.friction
    np.testing.assert_array_equal(friction.viscous, [0.8, 0.5])
    np.testing.assert_array_equal(friction.coulomb, [0.4, 0.4])  # one for every joint
    assert friction.velocity_scale == 0.02
    assert exp.settings.plant is None  # the plant is the robot, friction and all
    meta = run_metadata(exp.robot, exp.trajectory, exp.cases[0].law, exp.settings)
    assert meta["robot"]["friction"] == friction.describe()
    # Defaults: no Coulomb part, the default velocity scale.
    only = _load(tmp_path, "friction = { viscous = 1.0 }").robot.friction
    assert only.coulomb.tolist() == [0.0, 0.0] and only.velocity_scale == 0.01


def test_no_friction_keeps_the_provenance(tmp_path):
    exp = _load(tmp_path)
    assert exp.robot.friction is None
    meta = run_metadata(exp.robot, exp.trajectory, exp.cases[0].law, exp.settings)
    assert "friction" not in meta["robot"] and "friction" not in str(meta["plant"])


def test_the_urdfs_friction_is_opt_in(tmp_path):
    exp = _load(tmp_path, 'friction = "urdf"')
    assert exp.robot.friction is not None and exp.robot.friction.is_zero  # the paper URDF's


def test_a_plant_with_friction_the_robot_lacks(tmp_path):
    exp = _load(tmp_path, plant="[plant]\nfriction = { viscous = 0.8, coulomb = [0.5, 0.3] }")
    assert exp.robot.friction is None
    plant = exp.settings.plant
    np.testing.assert_array_equal(plant.friction.coulomb, [0.5, 0.3])
    meta = run_metadata(exp.robot, exp.trajectory, exp.cases[0].law, exp.settings)
    assert "friction" not in meta["robot"]
    assert meta["plant"]["friction"] == plant.friction.describe()
    # "none": the plant without the robot's friction.
    bare = _load(tmp_path, "friction = { viscous = 0.8 }", '[plant]\nfriction = "none"')
    assert bare.robot.friction is not None and bare.settings.plant.friction is None


@pytest.mark.parametrize(
    ("robot", "plant", "match"),
    [
        (
            "friction = { viscous = [0.8, -0.5] }",
            "",
            r"line 3: 'robot\.friction\.viscous': friction viscous\[1\] = -0\.5 is negative; "
            r"friction dissipates energy, so give values >= 0",
        ),
        (
            "friction = { coulomb = -1.0 }",
            "",
            r"'robot\.friction\.coulomb': friction coulomb\[0\] = -1 is negative",
        ),
        (
            "friction = { viscous = nan }",
            "",
            r"'robot\.friction\.viscous': .*finite",
        ),
        (
            "friction = { viscous = [0.8, inf] }",
            "",
            r"'robot\.friction\.viscous': expected 2 finite numbers \(one per joint\)",
        ),
        (
            "friction = { viscous = [0.8] }",
            "",
            r"'robot\.friction\.viscous': expected 2 finite numbers \(one per joint\), "
            r"got \[0\.8\]",
        ),
        (
            "friction = { viscous = 0.8, velocity_scale = 0.0 }",
            "",
            r"'robot\.friction\.velocity_scale': .*velocity_scale",
        ),
        (
            "friction = { damping = 0.8 }",
            "",
            r"'robot\.friction\.damping': unknown key; allowed here: "
            r"\['coulomb', 'velocity_scale', 'viscous'\]",
        ),
        (
            'friction = "yes"',
            "",
            r"'robot\.friction': must be a table \{ viscous = \[\.\.\.\], coulomb = \[\.\.\.\], "
            r'velocity_scale = 0\.01 \} or "urdf", got \'yes\'',
        ),
        (
            "",
            '[plant]\nfriction = "urdff"',
            r"'plant\.friction': must be a table .* or \"urdf\" or \"none\", got 'urdff'",
        ),
    ],
)
def test_bad_friction_names_the_key_value_and_fix(tmp_path, robot, plant, match):
    with pytest.raises(ConfigError, match=match):
        _load(tmp_path, robot, plant)
