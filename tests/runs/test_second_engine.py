"""MuJoCo as a second engine: the same experiments learn the same on both.

MuJoCo (RK4, 4 steps per 1 ms grid step, the PD law applied at every stage, or, under the
arm's sampled controller, its held torque written to data.ctrl once per tick) and pd-ilc's
own simulator (RODAS3 on Pinocchio's ABA) share only the URDF: agreement of the learning
curves checks both. The issue asks for 2 % over trials 0-2; they agree far closer.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from pd_ilc.analysis import UnstableGainsWarning
from pd_ilc.cli.main import main
from pd_ilc.config.experiment import bundled_experiment, load_experiment
from pd_ilc.config.sweep import load_sweep
from pd_ilc.results import run_sweep
from pd_ilc.runs import compare, run_experiment, standard_scenarios
from pd_ilc.sim.mujoco import MujocoPlant

ROOT = Path(__file__).parents[2]
AGREE = 0.02  # the bound on the relative difference of max |e| per trial


def _on_mujoco(source: Path, tmp_path: Path) -> Path:
    """A copy of an experiment file that runs on MuJoCo."""
    path = tmp_path / f"{source.stem}_mujoco.toml"
    path.write_text(
        source.read_text(encoding="utf-8") + '\n[plant]\nengine = "mujoco"\n', encoding="utf-8"
    )
    return path


def _held(source: Path, tmp_path: Path, delay: int) -> Path:
    """A copy of an experiment file whose arm runs a 1 kHz zero-order-hold PD."""
    path = tmp_path / f"{source.stem}_zoh{delay}.toml"
    path.write_text(
        source.read_text(encoding="utf-8")
        + f'\n[controller]\nfrequency = 1000.0\nhold = "zoh"\ndelay = {delay}\n',
        encoding="utf-8",
    )
    return path


def _per_trial(history) -> np.ndarray:
    return history.metric("max_abs_error").max(axis=1)


def test_the_paper_case_learns_the_same_on_mujoco(tmp_path):
    paper = bundled_experiment("paper")
    ours = load_experiment(paper).replace(n_trials=3)
    theirs = load_experiment(_on_mujoco(paper, tmp_path)).replace(n_trials=3)
    assert isinstance(theirs.settings.plant, MujocoPlant)
    a, b = run_experiment(ours), run_experiment(theirs)
    for case in ("switched", "fixed"):
        e_ours, e_mujoco = _per_trial(a.histories[case]), _per_trial(b.histories[case])
        np.testing.assert_allclose(e_mujoco, e_ours, rtol=AGREE)
        assert b.histories[case].metadata["plant"]["engine"] == "mujoco"
    # Table 1 (trial j = 1) on MuJoCo, to the four digits the README prints.
    assert round(_per_trial(b.histories["fixed"])[1], 4) == 0.0822
    assert round(_per_trial(b.histories["switched"])[1], 4) == 0.0434


def test_pd_ilc_run_of_the_ur5_example_on_mujoco(tmp_path, capsys):
    example = ROOT / "examples" / "ur5.toml"
    out = tmp_path / "out"
    assert (
        main(["run", str(_on_mujoco(example, tmp_path)), "--out", str(out), "--no-figures"]) == 0
    )
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    on_mujoco = np.array([max(t["max_abs_error"]) for t in summary["cases"]["ur5"]["trials"]])
    ours = _per_trial(run_experiment(load_experiment(example)).histories["ur5"])
    np.testing.assert_allclose(on_mujoco[:3], ours[:3], rtol=AGREE)
    assert on_mujoco.size == 6 and on_mujoco[5] <= on_mujoco[0] / 1000  # learns on MuJoCo
    manifest = json.loads((out / "ur5.json").read_text())
    assert manifest["metadata"]["plant"]["engine"] == "mujoco"


def _small(tmp_path: Path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(
        'name = "small"\n[robot]\nsource = "paper"\n[trajectory]\ntype = "paper"\n'
        "[run]\ntrials = 2\nduration = 0.5\n"
        '[[case]]\nname = "switched"\nlaw = "switched"\nschedule = "paper"\n'
        "kp0 = 210.0\nkd0 = 210.0\n[disturbance]\npaper = { amplitude = 1.0 }\n",
        encoding="utf-8",
    )
    return path


def test_compare_runs_its_scenarios_on_the_experiments_engine(tmp_path):
    small = _small(tmp_path)
    runs = {}
    for name, path in (("pd-ilc", small), ("mujoco", _on_mujoco(small, tmp_path))):
        experiment = load_experiment(path)
        scenarios = standard_scenarios(experiment, ["repeatable", "measurement-noise"])
        runs[name] = compare(experiment, ["switched", "fixed"], scenarios)
    for key, outcome in runs["mujoco"].outcomes.items():
        assert outcome.history is not None
        assert outcome.history.metadata["plant"]["engine"] == "mujoco", key
        np.testing.assert_allclose(
            outcome.position_error, runs["pd-ilc"].outcomes[key].position_error, rtol=AGREE
        )


def test_a_sweep_over_a_mujoco_experiment_runs_on_mujoco(tmp_path):
    small = _on_mujoco(_small(tmp_path), tmp_path)
    rows = {}
    for name, base in (("mujoco", small.name), ("pd-ilc", "small.toml")):
        sweep = tmp_path / f"sweep_{name}.toml"
        sweep.write_text(
            f'base = "{base}"\n[parameters]\ngain_scale = [1.0, 2.0]\n', encoding="utf-8"
        )
        table = run_sweep(load_sweep(sweep))
        assert (table.status == "ok").all()
        rows[name] = table.sort_values(["point", "trial"]).max_abs_error.to_numpy()
    np.testing.assert_allclose(rows["mujoco"], rows["pd-ilc"], rtol=AGREE)
    assert not np.allclose(rows["mujoco"], rows["pd-ilc"], rtol=1e-14, atol=0)  # two engines


# A trial on MuJoCo (RK4, four substeps) agrees with pd-ilc's sampled plant to 1e-11 of
# max |e| (tests/sim/mujoco/test_plant.py); through a few trials of a converging law that
# difference is carried from trial to trial, not amplified: ten times it, on the scale of
# trial 0's error, bounds every trial's max |e|.
HELD_AGREE = 1e-10


@pytest.mark.parametrize(
    ("example", "cases"), [("paper", ("switched", "fixed")), ("ur5", ("ur5",))]
)
def test_ilc_through_the_sampled_controller_learns_the_same_on_mujoco(tmp_path, example, cases):
    # The paper case has a disturbance (applied at every RK4 stage), the UR5 none (no
    # Python between the ticks); delay 0, where both laws converge on both arms.
    source = bundled_experiment("paper") if example == "paper" else ROOT / "examples" / "ur5.toml"
    held = _held(source, tmp_path, 0)
    short = {"n_trials": 3, "duration": 2.0}
    ours = load_experiment(held).replace(**short)
    theirs = load_experiment(_on_mujoco(held, tmp_path)).replace(**short)
    assert isinstance(theirs.settings.plant, MujocoPlant)
    assert ours.settings.controller.sampled
    # The paper schedule's beta = 4 (trial 2) fails the frozen-time check on the paper arm
    # at 1 kHz: the runs warn and run it all the same, on both engines alike.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableGainsWarning)
        a, b = run_experiment(ours), run_experiment(theirs)
    continuous = run_experiment(load_experiment(source).replace(**short))
    for case in cases:
        e_ours, e_mujoco = _per_trial(a.histories[case]), _per_trial(b.histories[case])
        np.testing.assert_allclose(e_mujoco, e_ours, rtol=0, atol=HELD_AGREE * e_ours[0])
        assert e_mujoco[2] < e_mujoco[0] / 10  # it learns
        # Not vacuous: the hold changes what is learnt by far more than the engines differ.
        e_continuous = _per_trial(continuous.histories[case])
        assert np.abs(e_continuous - e_ours)[1:].min() > 1e3 * HELD_AGREE * e_ours[0]
