"""[plant] engine: which engine runs an experiment's trials, checked when the file is read."""

from __future__ import annotations

from pathlib import Path

import pytest
from _toml import MINIMUM_JERK, ROBOT, case_table, experiment_text, run_table

from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import ConfigError
from pd_ilc.sim.mujoco import MujocoPlant

BASE = experiment_text(
    "engine",
    ROBOT,
    MINIMUM_JERK,
    run_table(trials=2, duration=0.2),
    case_table("switched"),
    spaced=True,
)


def _load(tmp_path: Path, plant: str):
    path = tmp_path / "exp.toml"
    path.write_text(BASE + "\n[plant]\n" + plant, encoding="utf-8")
    return load_experiment(path)


def test_engine_mujoco_gives_the_mujoco_plant(tmp_path):
    experiment = _load(tmp_path, 'engine = "mujoco"\nmujoco = { substeps = 3 }\n')
    plant = experiment.settings.plant
    assert isinstance(plant, MujocoPlant) and plant.substeps == 3
    assert plant.robot is experiment.robot
    (run,) = experiment.runs()
    assert run.settings.plant is plant  # every case runs on it


def test_engine_pd_ilc_is_the_default(tmp_path):
    assert _load(tmp_path, 'engine = "pd-ilc"\n').settings.plant is None


@pytest.mark.parametrize(
    ("plant", "message"),
    [
        ('engine = "bullet"\n', r"line 21: 'plant.engine': must be one of \['pd-ilc', 'mujoco'\]"),
        ("mujoco = { substeps = 2 }\n", r"'plant.mujoco': applies only with engine = \"mujoco\""),
        (
            'engine = "mujoco"\nscale = 1.2\n',
            r"'plant.scale': cannot be combined with engine = \"mujoco\": MuJoCo compiles the "
            "URDF file as it is",
        ),
        (
            'engine = "mujoco"\nmujoco = { step = 2 }\n',
            r"'plant.mujoco.step': unknown key; allowed here: \['integrator', 'substeps'\]",
        ),
    ],
)
def test_bad_engine_tables_name_the_line(tmp_path, plant, message):
    with pytest.raises(ConfigError, match=message):
        _load(tmp_path, plant)
