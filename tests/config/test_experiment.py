"""Experiment files: round trip through `pd-ilc run`, the bundled paper case, bad files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from _toml import MINIMUM_JERK, ROBOT, case_table, experiment_text, run_table, table

from pd_ilc.cli.main import main
from pd_ilc.config.experiment import bundled_experiment, load_experiment
from pd_ilc.errors import ConfigError, RobotFileNotFoundError
from pd_ilc.ilc.history import History
from pd_ilc.runs import run_experiment
from pd_ilc.sim import Rodas3
from pd_ilc.sim.integrators import default_integrator

SMALL = experiment_text(
    "small",
    ROBOT,
    MINIMUM_JERK,
    run_table(trials=3, duration=0.5, seed=4),
    case_table("switched"),
    case_table("default-fixed", law="fixed", kp0=None, kd0=None),
    table("disturbance", random={"std": 1.0, "bandwidth": 2.0}),
    table("plant", payload={"frame": "tool", "mass": 1.0}),
    spaced=True,
)


def _write(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_file_run_summary(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["cases"]) == ["switched", "default-fixed"]
    assert [t["trial"] for t in summary["cases"]["switched"]["trials"]] == [0, 1, 2]
    again = History.load(out / "switched")
    assert again.summary() == summary["cases"]["switched"]
    assert (out / "comparison.png").is_file() and (out / "switched_position_error.png").is_file()
    # The same file runs the same (seeded disturbance), and learns.
    rerun = run_experiment(path)
    assert rerun.summary() == summary
    worst = again.metric("max_abs_error").max(axis=1)
    assert worst[2] < worst[0]
    assert "experiment 'small'" in capsys.readouterr().out


def test_bundled_paper_experiment_is_the_paper_case(paper_result):
    # run_paper steps its two cases as one batch, the experiment one case after the other:
    # with the same (default) backend, the same bits
    experiment = load_experiment(bundled_experiment("paper"))
    result = run_experiment(experiment)
    assert json.dumps(result.summary()) == json.dumps(paper_result.summary())
    np.testing.assert_array_equal(
        result.histories["fixed"].trials[-1].result.q, paper_result.fixed.trials[-1].result.q
    )


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        (("seed = 4", "seed = 4\nsede = 5"), ConfigError, r"line 15: 'run\.sede': unknown key"),
        (
            ("trials = 3", 'trials = "3"'),
            ConfigError,
            r"line 12: 'run\.trials': expected an integer",
        ),
        (
            ('source = "paper"', 'source = "paper"\ngravity = "down"'),
            ConfigError,
            r"line 5: 'robot\.gravity': expected an integer or a number, got a string 'down'",
        ),
        (("mass = 1.0 }", "mass = 1.0, colour = 3 }"), ConfigError, r"'plant\.payload\.colour'"),
        (
            ('source = "paper"', 'source = "nope"'),
            RobotFileNotFoundError,
            r"line 4: 'robot\.source'",
        ),
        (
            ('source = "paper"', 'source = "../outside.urdf"'),
            ConfigError,
            "leaves the experiment's folder",
        ),
        (("seed = 4", "seed = 4\nmax_stride = 0"), ConfigError, r"'run\.max_stride'"),
        (("seed = 4", 'seed = 4\nmethod = "rk4"'), ConfigError, r"'run\.method'.*dopri5"),
    ],
)
def test_bad_files_name_the_key_and_line(tmp_path, change, error, message):
    path = _write(tmp_path, SMALL.replace(*change, 1))
    with pytest.raises(error, match=message):
        load_experiment(path)


def test_long_steps_from_the_file(tmp_path):
    """[run] max_stride reaches the integrator (and so its provenance)."""
    exp = load_experiment(_write(tmp_path, SMALL.replace("seed = 4", "seed = 4\nmax_stride = 16")))
    assert exp.settings.integrator.max_stride == 16
    default = load_experiment(_write(tmp_path, SMALL)).settings.integrator
    assert default == default_integrator()  # Rodas4P2 in free steps where the kernel is
    rodas3 = SMALL.replace("seed = 4", 'seed = 4\nmethod = "rodas3"')
    assert load_experiment(_write(tmp_path, rodas3)).settings.integrator == Rodas3()  # grid steps
    explicit = load_experiment(
        _write(tmp_path, SMALL.replace("seed = 4", 'seed = 4\nmethod = "dopri5"'))
    )
    assert explicit.settings.integrator.describe()["method"] == "dopri5"
    assert explicit.settings.integrator.max_stride == 32


def test_missing_robot_and_invalid_toml(tmp_path, capsys):
    no_robot = SMALL.replace('[robot]\nsource = "paper"\n', "")
    with pytest.raises(ConfigError, match=r"missing \[robot\] table"):
        load_experiment(_write(tmp_path, no_robot))
    assert main(["run", str(_write(tmp_path, no_robot))]) == 2
    assert "missing [robot] table" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_experiment(_write(tmp_path, "name = \n"))


def test_the_readme_example_parses(tmp_path):
    example = Path(__file__).parents[2] / "examples" / "ur5.toml"
    copy = tmp_path / "ur5.toml"
    shutil.copy(example, copy)
    exp = load_experiment(copy)
    assert exp.robot.nv == 6 and exp.cases[0].name == "ur5"
    np.testing.assert_array_equal(exp.settings.torque_limit, [150, 150, 150, 28, 28, 28])


def test_controller_table_reaches_the_runs(tmp_path):
    """[controller] is the settings' controller; the history and the folder record it."""
    from pd_ilc.analysis.sampled_stability import UnstableGainsWarning
    from pd_ilc.model.controller import JointController

    text = experiment_text(
        "held",
        ROBOT,
        MINIMUM_JERK,
        run_table(trials=2, duration=0.2, dt=0.0005),
        case_table("switched"),
        table("controller", frequency=1000.0, hold="zoh", delay=1),
    )
    exp = load_experiment(_write(tmp_path, text))
    assert exp.settings.controller == JointController(1000.0, "zoh", 1)
    out = tmp_path / "out"
    # Kp0 = Kd0 = 210 on the paper's arm: beta(1) = 2 fails the sampled loop's check.
    with pytest.warns(UnstableGainsWarning, match=r"trial 1's gains \(beta = 2\) fail"):
        assert main(["run", str(_write(tmp_path, text)), "--out", str(out)]) == 0
    history = History.load(out / "switched")
    assert history.metadata["controller"] == {"frequency": 1000.0, "hold": "zoh", "delay": 1}
    # 1 kHz on a 0.5 ms grid: each tick's torque acts over two grid steps.
    torque = history.trials[0].result.torque
    assert np.array_equal(torque[1:-1:2], torque[0:-2:2])
    assert not np.array_equal(torque[1:-1:2], torque[2::2])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["fingerprint"]["controller"]["delay"] == 1
    plain = load_experiment(_write(tmp_path, text.split("[controller]")[0]))
    assert plain.settings.controller is None


def test_initial_feedforward_of_a_case(tmp_path):
    """A case's ``initial_feedforward`` reaches its run; a misspelt kind names the line."""
    text = experiment_text(
        "model-start",
        ROBOT,
        MINIMUM_JERK,
        run_table(trials=2, duration=0.3),
        case_table("model", initial_feedforward="inverse-dynamics"),
        case_table("zero"),
    )
    exp = load_experiment(_write(tmp_path, text))
    result = run_experiment(exp)
    model, zero = result.histories["model"], result.histories["zero"]
    assert model.metadata["initial_feedforward"] == "inverse-dynamics"
    assert "initial_feedforward" not in zero.metadata
    assert np.abs(model.trials[0].result.e).max() < 1e-2 * np.abs(zero.trials[0].result.e).max()
    bad = text.replace('"inverse-dynamics"', '"rnea"')
    with pytest.raises(ConfigError, match=r"line \d+: 'case\.initial_feedforward'.*'zero'"):
        load_experiment(_write(tmp_path, bad))
