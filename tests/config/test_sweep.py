"""Sweep files: the format (every key and type checked, errors name the line), expansion."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from pd_ilc.config import sweep as sw
from pd_ilc.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def _write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_unknown_key_names_key_and_line(tmp_path):
    path = _write(tmp_path, 'base = "paper"\n\n[parameters]\npayload_mas = [1.0]\n')
    with pytest.raises(ConfigError, match=r"line 4: 'parameters.payload_mas': unknown parameter"):
        sw.load_sweep(path)
    path = _write(tmp_path, 'base = "paper"\nsamples = 3\n')
    with pytest.raises(ConfigError, match=r"line 2: 'samples': unknown key"):
        sw.load_sweep(path)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            '[parameters]\ngain_scale = ["big"]\n',
            r"line 4: 'parameters.gain_scale': expected numbers",
        ),
        ("[parameters]\nschedule = [[]]\n", r"'parameters.schedule': expected strings or lists"),
        ("[parameters]\npayload_mass = [1.0]\n", r"payload_mass': needs a \[payload\] table"),
        ('[parameters]\ncase = ["nope"]\n', r"base 'base' has no case 'nope'"),
        ('[parameters]\nrobot = ["ur5"]\n', r"'ur5' is not a key of base"),
        ("[parameters]\ngain_scale = []\n", r"the list of values is empty"),
        ("[random]\nseed = 1\ngain_scale = { uniform = [1.0, 2.0] }\n", r"need samples = N"),
        (
            "[random]\nsamples = 2\ngain_scale = { normal = [1.0, 2.0] }\n",
            r"'random.gain_scale.normal': unknown key",
        ),
        ("[random]\nsamples = 2\ngain_scale = { uniform = [2.0, 1.0] }\n", r"low < high"),
        ('[figure]\nx = "payload_mass"\n', r"'figure.x': 'payload_mass' is not a varied"),
    ],
)
def test_bad_sweep_files(tmp_path, body, message):
    path = _write(tmp_path, 'base = "paper"\n\n' + body)
    with pytest.raises(ConfigError, match=message):
        sw.load_sweep(path)


def test_base_must_stay_beside_the_sweep_and_scale_needs_a_disturbance(tmp_path):
    path = _write(tmp_path, 'base = "../elsewhere.toml"\n')
    with pytest.raises(ConfigError, match=r"leaves the experiment's folder"):
        sw.load_sweep(path)
    _write(tmp_path, '[robot]\nsource = "paper"\n', name="calm.toml")
    path = _write(tmp_path, 'base = "calm.toml"\n[parameters]\ndisturbance_amplitude = [1.0]\n')
    with pytest.raises(ConfigError, match=r"has no \[disturbance\] to scale"):
        sw.load_sweep(path)


def test_grid_and_random_expansion(tmp_path):
    text = """\
        base = "paper"
        [parameters]
        gain_scale = { start = 0.5, stop = 2.0, num = 4 }
        schedule = ["fixed", "paper"]
        [random]
        samples = 3
        seed = 7
        seed_unused = 1
        """
    with pytest.raises(ConfigError, match=r"'random.seed_unused': unknown key"):
        sw.load_sweep(_write(tmp_path, text))
    text = text.replace("seed_unused = 1", "initial_error = { uniform = [-0.1, 0.1] }")
    spec = sw.load_sweep(_write(tmp_path, text))
    points = spec.points()
    assert len(points) == 4 * 2 * 3
    assert [p.index for p in points] == list(range(24))
    np.testing.assert_array_equal(
        sorted({p.params["gain_scale"] for p in points}), np.linspace(0.5, 2.0, 4)
    )
    # the last grid parameter varies fastest, then the samples
    assert [p.params["schedule"] for p in points[:6]] == ["fixed"] * 3 + ["paper"] * 3
    draws = [p.params["initial_error"] for p in points[:3]]
    assert all(-0.1 <= d <= 0.1 for d in draws) and len(set(draws)) == 3
    assert [p.params["initial_error"] for p in points[3:6]] == draws  # crossed with the grid
    again = sw.load_sweep(_write(tmp_path, text)).points()
    assert again == points  # seeded: the same points every time
    other = sw.load_sweep(_write(tmp_path, text.replace("seed = 7", "seed = 8"))).points()
    assert [p.params["initial_error"] for p in other[:3]] != draws


def test_shipped_studies_load():
    paper = sw.load_sweep(ROOT / "sweeps" / "paper_robustness.toml")
    assert len(paper.points()) == 32
    assert paper.figure_axes() == ("payload_mass", "disturbance_amplitude", "schedule")
    ur5 = sw.load_sweep(ROOT / "sweeps" / "ur5_robustness.toml")
    assert {p.params["schedule"] for p in ur5.points()} == {"fixed", "paper"}
