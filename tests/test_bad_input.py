"""Every row of docs/bad_input.md: the error class and its message (match=), one test each."""

from __future__ import annotations

import ast
import dataclasses
import json
import re
import sys
import warnings
from argparse import Namespace
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from _plants import wrist_identification
from _toml import PAPER_TRAJECTORY, SATURATING_MOVE, case_table, experiment_text, run_table
from _toml import ROBOT as ROBOT_TOML

import pd_ilc
from pd_ilc.analysis.confidence_box import confidence_box
from pd_ilc.cli.certify_robust import identification as robust_identification
from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import (
    ConfigError,
    DivergenceError,
    HistoryFormatError,
    NonFiniteError,
    PdIlcError,
    RobotFileNotFoundError,
    RobotModelError,
    ShapeError,
)
from pd_ilc.ilc.identification import IdentificationSet
from pd_ilc.ilc.laws import FixedPDLaw, SwitchedPDLaw
from pd_ilc.ilc.lifted import lift
from pd_ilc.model.controller import JointController
from pd_ilc.model.disturbance import CallableDisturbance, PaperDisturbance, RandomDisturbance
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.limits import LimitWarning, check_trajectory_limits
from pd_ilc.model.noise import GaussianNoise
from pd_ilc.model.parameter_set import ParameterSet, PayloadRange
from pd_ilc.model.robot import bundled_urdf_path, load_robot
from pd_ilc.model.trajectory import (
    AnalyticTrajectory,
    SplineTrajectory,
    SumOfSines,
    paper_trajectory,
    sample,
)
from pd_ilc.sim import Dopri5, Rodas3, simulate_trial, time_grid

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "bad_input.md"
PAPER_URDF = bundled_urdf_path("paper").read_text(encoding="utf-8")
T = time_grid(0.2, 1e-3)
#: An experiment with a [plant] table left open for the engine rows to fill.
ENGINE_TOML = (
    ROBOT_TOML
    + PAPER_TRAJECTORY
    + run_table(trials=2, duration=0.2)
    + case_table("switched")
    + "[plant]\n"
)
#: The columns of a table of refusals: a call of (tmp_path, robot), the error and its message.
ROW = ("call", "error", "message")


@pytest.fixture(scope="module")
def robot():
    return load_robot("paper")


@pytest.fixture
def refused(tmp_path, robot):
    """Check a row: its call raises the error, a PdIlcError, with its message (match=)."""

    def check(call: Callable, error: type[Exception], message: str) -> Exception:
        with pytest.raises(error, match=message) as info:
            call(tmp_path, robot)
        assert isinstance(info.value, PdIlcError)
        return info.value

    return check


def urdf(tmp_path: Path, text: str, name: str = "arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def experiment(tmp_path: Path, text: str, name: str = "exp.toml") -> Callable[[], object]:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return lambda: load_experiment(path)


def trial(robot, **kwargs):
    options = {"t": T, "kp": 210.0, "kd": 210.0, **kwargs}
    return simulate_trial(robot, paper_trajectory(), **options)


# -- rows that are one call and one error: (id, call(tmp_path, robot), error, match) -------
def _cases() -> list[tuple[str, Callable, type[Exception], str]]:
    mj = '[trajectory]\ntype = "minimum_jerk"\nstart = [0, 0]\nend = [1, 1]\nmotion_time = 2.0\n'
    return [
        (
            "urdf-malformed-xml",
            lambda p, r: load_robot(urdf(p, PAPER_URDF.replace("</link>", "</lnk>", 1))),
            RobotModelError,
            r"not well-formed XML at line \d+, column \d+: mismatched tag",
        ),
        (
            "urdf-not-robot",
            lambda p, r: load_robot(urdf(p, "<foo/>")),
            RobotModelError,
            r"has root element <foo>, expected <robot>",
        ),
        (
            "urdf-no-link",
            lambda p, r: load_robot(urdf(p, '<robot name="x"></robot>')),
            RobotModelError,
            r"has no <link> element",
        ),
        (
            "urdf-unknown-joint-type",
            lambda p, r: load_robot(
                urdf(p, PAPER_URDF.replace('type="revolute"', 'type="banana"', 1))
            ),
            RobotModelError,
            r"joint 'joint1' \(line \d+\) has type 'banana', which is not a URDF joint type; "
            r"use one of \['continuous'",
        ),
        (
            "urdf-missing-file",
            lambda p, r: load_robot(p / "nope.urdf"),
            RobotFileNotFoundError,
            r"nope\.urdf does not exist; give a path to a \.urdf file, one of the bundled names",
        ),
        (
            "urdf-floating-base",
            lambda p, r: load_robot(
                urdf(p, PAPER_URDF.replace('type="revolute"', 'type="floating"', 1))
            ),
            RobotModelError,
            r"JointModelFreeFlyer.*it is a floating base: pd-ilc drives fixed-base arms only; "
            r"fix the base",
        ),
        (
            "robot-free-flyer-loader",
            lambda p, r: load_robot("so100"),
            RobotModelError,
            r"'so100' has a floating base.*pass fixed_base=True",
        ),
        (
            "urdf-unsupported-joint",
            lambda p, r: load_robot(
                urdf(p, PAPER_URDF.replace('type="revolute"', 'type="planar"', 1))
            ),
            RobotModelError,
            r"joint 'joint1' .* JointModelPlanar, which pd-ilc cannot drive; lock it with "
            r"load_robot\(\.\.\., locked=",
        ),
        (
            "robot-unknown-joint",
            lambda p, r: load_robot("paper", locked={"elbow": 0.0}),
            RobotModelError,
            r"has no joint 'elbow'; its joints are \['joint1', 'joint2'\]",
        ),
        (
            "robot-locked-value",
            lambda p, r: load_robot("paper", locked={"joint2": "x"}),
            RobotModelError,
            r"locked value of joint 'joint2' must be 1 finite number\(s\).*got 'x'",
        ),
        (
            "robot-gravity",
            lambda p, r: load_robot("paper", gravity=float("nan")),
            RobotModelError,
            r"gravity must be a finite magnitude >= 0 \[m/s\^2\], got nan",
        ),
        (
            "robot-friction-negative",
            experiment_call(
                ROBOT_TOML
                + "friction = { viscous = [0.8, -0.5] }\n"
                + PAPER_TRAJECTORY
                + run_table(trials=2, duration=0.2)
                + case_table("switched")
            ),
            ConfigError,
            r"line \d+: 'robot\.friction\.viscous': friction viscous\[1\] = -0\.5 is negative; "
            r"friction dissipates energy, so give values >= 0",
        ),
        (
            "robot-friction-non-finite",
            lambda p, r: JointFriction([0.8, float("nan")], [0.0, 0.0]),
            ConfigError,
            r"viscous holds a non-finite value nan",
        ),
        (
            "shape-gain",
            lambda p, r: SwitchedPDLaw([1.0, 2.0, 3.0], 210.0).check(3, 2),
            ShapeError,
            r"kp0 has shape \(3,\), expected \(2,\)",
        ),
        (
            "shape-trajectory",
            lambda p, r: sample(SumOfSines([[1.0]] * 3, [[1.0]] * 3), T, nv=2),
            ShapeError,
            r"the trajectory has 3 joints but the robot has 2; give one coordinate per",
        ),
        (
            "shape-feedforward",
            lambda p, r: trial(r, feedforward=np.zeros((T.size, 3))),
            ShapeError,
            rf"feedforward has shape \({T.size}, 3\), expected \({T.size}, 2\)",
        ),
        (
            "shape-initial-state",
            lambda p, r: trial(r, initial_state=([0.0, 1.0, 0.0], [3.0, 0.0])),
            ShapeError,
            r"q0 has shape \(3,\), expected \(2,\)",
        ),
        (
            "shape-disturbance",
            lambda p, r: trial(
                r, disturbance=CallableDisturbance(lambda t: np.zeros((t.size, 3)), 3)
            ),
            ShapeError,
            r"the disturbance has 3 joints but the robot has 2",
        ),
        (
            "grid-not-multiple",
            lambda p, r: time_grid(1.0, 0.3),
            ConfigError,
            r"duration 1\.0 s is not a whole multiple of dt = 0\.3 s; choose dt that divides",
        ),
        (
            "gain-negative",
            lambda p, r: SwitchedPDLaw(-1.0, 210.0).check(3, 2),
            ConfigError,
            r"kp0 must be positive definite, but its smallest eigenvalue is -1 .*use positive",
        ),
        (
            "gain-indefinite",
            lambda p, r: FixedPDLaw([[1.0, 2.0], [2.0, 1.0]], 210.0).check(3, 2),
            ConfigError,
            r"kp must be positive definite, but its smallest eigenvalue is -1",
        ),
        (
            "gain-not-symmetric",
            lambda p, r: SwitchedPDLaw(210.0, [[1.0, 2.0], [0.0, 1.0]]).check(3, 2),
            ConfigError,
            r"kd0 must be symmetric, got \[\[1\.0, 2\.0\], \[0\.0, 1\.0\]\]; give a scalar",
        ),
        (
            "schedule-not-above-one",
            lambda p, r: SwitchedPDLaw(1.0, 1.0, schedule=[1.0, 1.0, 2.0]).check(3, 2),
            ConfigError,
            r"beta\(1\) = 1\.0 but the paper's law needs beta\(j\) > 1 after the first trial",
        ),
        (
            "schedule-not-increasing",
            lambda p, r: SwitchedPDLaw(1.0, 1.0, schedule=[1.0, 3.0, 2.0]).check(3, 2),
            ConfigError,
            r"the schedule must increase .* beta\(1\) = 3\.0 and beta\(2\) = 2\.0",
        ),
        (
            "schedule-too-short",
            lambda p, r: SwitchedPDLaw(1.0, 1.0, schedule=[1.0, 2.0]).check(3, 2),
            ConfigError,
            r"the gain schedule has 2 entries but 3 trials were asked for; give one beta per",
        ),
        (
            "schedule-not-finite",
            lambda p, r: SwitchedPDLaw(1.0, 1.0, schedule=[1.0, np.inf]).check(2, 2),
            ConfigError,
            r"beta\(1\) = inf must be finite and positive",
        ),
        (
            "trajectory-spline-not-c3",
            lambda p, r: SplineTrajectory([0, 1, 2], [[0, 0], [1, 1], [0, 0]], degree=3),
            ConfigError,
            r"degree must be an integer >= 4 so that qd is three times continuously",
        ),
        (
            "trajectory-hold-not-c3",
            experiment_call(ROBOT_TOML + mj + "[run]\nduration = 5.0\n"),
            ConfigError,
            r"line 7: 'trajectory\.motion_time': the motion runs over \[0, 2\] s but the trial "
            r"over \[0, 5\] s; .*not three times differentiable",
        ),
        (
            "trajectory-times",
            lambda p, r: SplineTrajectory([0, 2, 1], [[0, 0], [1, 1], [0, 0]]),
            ConfigError,
            r"waypoint times must strictly increase; times\[2\] = 1 s is not after "
            r"times\[1\] = 2 s$",
        ),
        (
            "trajectory-velocity-limit",
            lambda p, r: check_trajectory_limits(
                load_robot("ur5"), SumOfSines([[1.0]] * 6, [[5.0]] * 6), T
            ),
            ConfigError,
            r"joint 'shoulder_pan_joint': desired \|qd'\| = 5 rad/s .* exceeds its URDF "
            r"velocity limit 3\.15",
        ),
        (
            "nan-gain",
            lambda p, r: SwitchedPDLaw(np.nan, 210.0).check(3, 2),
            NonFiniteError,
            r"kp0 holds a non-finite value nan",
        ),
        (
            "nan-feedforward",
            lambda p, r: trial(r, feedforward=np.full((T.size, 2), np.nan)),
            NonFiniteError,
            r"feedforward holds a non-finite value nan at index \(0, 0\)",
        ),
        (
            "nan-initial-state",
            lambda p, r: trial(r, initial_state=([np.inf, 1.0], [3.0, 0.0])),
            NonFiniteError,
            r"q0 holds a non-finite value inf at index \(0,\)",
        ),
        (
            "nan-disturbance",
            lambda p, r: trial(
                r, disturbance=CallableDisturbance(lambda t: np.full((t.size, 2), np.nan), 2)
            ),
            NonFiniteError,
            r"disturbance\(t\) holds a non-finite value nan",
        ),
        (
            "nan-trajectory-parameters",
            lambda p, r: SplineTrajectory([0, 1, 2], [[0, 0], [np.nan, 1], [0, 0]]),
            NonFiniteError,
            r"waypoints holds a non-finite value nan at index \(1, 0\)",
        ),
        (
            "nan-lift-motion",
            lambda p, r: lift(
                r,
                T,
                np.full((T.size, 2), np.nan),
                np.zeros((T.size, 2)),
                np.zeros((T.size, 2)),
                kp=210.0,
                kd=210.0,
            ),
            NonFiniteError,
            r"q holds a non-finite value nan at index \(0, 0\)",
        ),
        (
            "file-not-toml",
            experiment_call('[robot\nsource = "paper"\n'),
            ConfigError,
            r"is not valid TOML: .*\(at line 1, column 7\)",
        ),
        (
            "file-unknown-key",
            experiment_call(ROBOT_TOML + "[run]\ntrails = 3\n"),
            ConfigError,
            r"line 4: 'run\.trails': unknown key; allowed here: \['atol', 'dt'",
        ),
        (
            "file-wrong-type",
            experiment_call(ROBOT_TOML + '[run]\ntrials = "3"\n'),
            ConfigError,
            r"line 4: 'run\.trials': expected an integer, got a string '3'",
        ),
        (
            "file-path-outside",
            experiment_call('[robot]\nsource = "../../elsewhere/arm.urdf"\n'),
            ConfigError,
            r"line 2: 'robot\.source': path '\.\./\.\./elsewhere/arm\.urdf' leaves the "
            r"experiment's folder",
        ),
        (
            "file-no-robot",
            experiment_call('name = "x"\n'),
            ConfigError,
            r"missing \[robot\] table; every experiment needs one",
        ),
        (
            "file-case-name-path",
            experiment_call(ROBOT_TOML + '[[case]]\nname = "../x"\n'),
            ConfigError,
            r"line 4: 'case\.name': case name '\.\./x' names files in the result folder, so "
            r"it must be a plain file name",
        ),
        (
            "file-duration-inf",
            experiment_call(ROBOT_TOML + "[run]\nduration = inf\n"),
            ConfigError,
            r"line 4: 'run\.duration': must be a finite positive number \[s\], got inf",
        ),
        (
            "plant-engine-unknown",
            experiment_call(ENGINE_TOML + 'engine = "bullet"\n'),
            ConfigError,
            r"line 13: 'plant\.engine': must be one of \['pd-ilc', 'mujoco'\]",
        ),
        (
            "plant-engine-edits",
            experiment_call(
                ENGINE_TOML + 'engine = "mujoco"\npayload = { frame = "tool", mass = 1.0 }\n'
            ),
            ConfigError,
            r"'plant\.payload': cannot be combined with engine = \"mujoco\": MuJoCo compiles "
            r"the URDF file as it is, and this edits the model in Python; edit the URDF itself, "
            r"or use engine = \"pd-ilc\"",
        ),
        (
            "robust-range-reversed",
            lambda p, r: PayloadRange(frame="tool0", low=3.0, high=1.0),
            ConfigError,
            r"the range of payload:tool0 is reversed: 3 \.\. 1 \[kg\]; give the lower end "
            r"first \(1 \.\. 3\)",
        ),
        (
            "robust-range-empty",
            lambda p, r: PayloadRange(frame="tool0", low=2.0, high=2.0),
            ConfigError,
            r"the range of payload:tool0 is empty: 2 \.\. 2 \[kg\]; give a lower end below",
        ),
        (
            "robust-negative-mass",
            lambda p, r: PayloadRange(frame="tool0", low=-1.0, high=2.0),
            ConfigError,
            r"reaches -1 \[kg\], but a payload must be >= 0; start the range at a physical",
        ),
        (
            "robust-unknown-frame",
            lambda p, r: ParameterSet((PayloadRange(frame="gripper", low=0.0, high=1.0),)).check(
                r
            ),
            RobotModelError,
            r"robot paper has no frame 'gripper'; its body frames are \[.*'tool'\]",
        ),
        (
            "robust-sigma-without-identification",
            lambda p, r: robust_identification(
                Namespace(payload=None, mass_scale=None, identified=None, sigma=2.0, vary=None)
            ),
            ConfigError,
            r"--sigma 2 needs an identification: give --identified FILE \(what `pd-ilc "
            r"identify --json FILE` wrote\) with it, or a range with --payload or --mass-scale",
        ),
        (
            "robust-identified-unphysical",
            lambda p, r: confidence_box(wrist_identification()[1], 2000.0, vary="*.m"),
            ConfigError,
            r"wrist_3_link\.m = 0\.28\d* - 2000 x \d.* kg at -2000 sigma: a mass must be > 0; "
            r"lower sigma \(--sigma\) to below \d+",
        ),
        (
            "divergence-integrator",
            lambda p, r: trial(
                r, kp=1e9, kd=1e9, integrator=Rodas3(rtol=1e-12, atol=1e-14, max_halvings=0)
            ),
            DivergenceError,
            r"the integrator cannot meet rtol = 1e-12, atol = 1e-14 .* the integrator failed, "
            r"not the control",
        ),
    ]


def experiment_call(text: str) -> Callable:
    return lambda p, r: experiment(p, text)()


CASES = _cases()


@pytest.mark.parametrize(ROW, [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_row(call, error, message, refused):
    refused(call, error, message)


# -- rows that need more than one call ------------------------------------------------------
def test_urdf_missing_mesh(tmp_path):
    text = re.sub(
        r"<geometry>.*?</geometry>",
        '<geometry><mesh filename="package://nopkg/meshes/x.stl"/></geometry>',
        PAPER_URDF,
        count=1,
        flags=re.S,
    )
    path = urdf(tmp_path, text)
    assert load_robot(path).nv == 2  # the dynamics need no mesh
    from pd_ilc.viewer import load_visual_robot

    with pytest.raises(RobotModelError, match=r"visual model of .* Mesh .*x\.stl could not"):
        load_visual_robot(path)


def test_urdf_continuous_joints(tmp_path):
    path = urdf(tmp_path, PAPER_URDF.replace('type="revolute"', 'type="continuous"'))
    robot = load_robot(path)
    assert (robot.nq, robot.nv) == (4, 2)
    result = trial(robot)
    assert np.isfinite(result.q).all() and np.isfinite(result.torque).all()
    # The same arm with revolute joints (theta = q): the same motion, to integrator accuracy.
    reference = trial(load_robot("paper"))
    np.testing.assert_allclose(result.q, reference.q, atol=1e-6)


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            experiment_call(ROBOT_TOML + "[run]\ntrials = 3\n[[case]]\nschedule = [1, 0.5, 2]\n"),
            ConfigError,
            r"line 6: 'case\.schedule': beta\(1\) = 0\.5 but",
            id="values",
        ),
        pytest.param(
            experiment_call(ROBOT_TOML + '[[case]]\nschedule = ["a", 2]\n'),
            ConfigError,
            r"'case\.schedule': expected an array of numbers",
            id="words",
        ),
    ],
)
def test_schedule_in_file(call, error, message, refused):
    refused(call, error, message)


def test_trajectory_not_finite():
    spline = SplineTrajectory([0.0, 0.1, 0.15], [[0, 0], [1, 1], [0, 0]])  # ends before T
    with pytest.raises(NonFiniteError, match=r"the desired trajectory qd is nan at t = 0\.151 s"):
        sample(spline, T, nv=2)
    root = AnalyticTrajectory(
        lambda t: np.stack([np.sqrt(np.abs(t)), t], -1),
        lambda t: np.stack([0.5 / np.sqrt(np.abs(t)), np.ones_like(t)], -1),
        lambda t: np.stack([np.zeros_like(t), np.zeros_like(t)], -1),
        nv=2,
    )
    with (
        np.errstate(divide="ignore"),
        pytest.raises(NonFiniteError, match=r"qd' is inf at t = 0 s, joint 0"),
    ):
        sample(root, T, nv=2)


def test_trajectory_position_limit(robot):
    big = SumOfSines([[10.0], [1.0]], [[1.0], [1.0]])
    t = time_grid(2.0, 1e-3)
    with pytest.raises(
        ConfigError,
        match=r"joint 'joint1': desired qd = 10 rad \(or m\) at t = 1\.571 s exceeds its URDF "
        r"upper position limit 6\.2832",
    ):
        check_trajectory_limits(robot, big, t)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = check_trajectory_limits(robot, big, t, on_violation="warn")
    assert found and all(issubclass(w.category, LimitWarning) for w in caught)


def test_nan_settings():
    with pytest.raises(ConfigError, match=r"duration must be a finite positive number, got nan"):
        time_grid(float("nan"), 1e-3)
    with pytest.raises(ConfigError, match=r"rtol must be a finite positive number, got inf"):
        Rodas3(rtol=float("inf"))
    with pytest.raises(ConfigError, match=r"q_std must be a finite standard deviation >= 0"):
        GaussianNoise(q_std=float("nan"), dq_std=0.0)
    with pytest.raises(ConfigError, match=r"std must be finite and >= 0 for each of the 2"):
        RandomDisturbance(std=float("inf"), bandwidth=1.0, seed=0, nv=2)
    # ... and values of the wrong kind (a fuzz finding: a table inside the std array).
    with pytest.raises(ConfigError, match=r"std must be a number or 2 numbers .*got \[1\.0, \{"):
        RandomDisturbance(std=[1.0, {"a": 1}], bandwidth=1.0, seed=0, nv=2)
    with pytest.raises(ConfigError, match=r"q_std must be a finite standard deviation >= 0"):
        GaussianNoise(q_std="0.1", dq_std=0.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"disturbance amplitude must be finite, got 'big'"):
        PaperDisturbance(amplitude="big")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            lambda p, r: Rodas3(max_stride=0),
            ConfigError,
            r"max_stride must be an integer in \[1, 100000\], got 0",
            id="max-stride",
        ),
        pytest.param(
            lambda p, r: Rodas3(max_stride=8, backend="python"),
            ConfigError,
            r"max_stride = 8 needs the C\+\+ kernel",
            id="stride-python",
        ),
        pytest.param(
            lambda p, r: Dopri5(backend="python"),
            ConfigError,
            r"Dopri5 runs in the C\+\+ kernel only",
            id="dopri5-python",
        ),
        pytest.param(
            lambda p, r: pd_ilc.Rodas4P2(backend="python"),
            ConfigError,
            r"Rodas4P2 runs in the C\+\+ kernel only",
            id="rodas4p2-python",
        ),
        pytest.param(
            experiment_call(
                experiment_text(
                    "e",
                    ROBOT_TOML,
                    PAPER_TRAJECTORY,
                    run_table(trials=1, duration=0.1, method="euler"),
                )
            ),
            ConfigError,
            r"line 9: 'run\.method': must be one of 'rodas4p2', 'rodas3', 'dopri5', 'bdf', "
            r"got 'euler'",
            id="file",
        ),
    ],
)
def test_integrator_settings(call, error, message, refused):
    refused(call, error, message)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        pytest.param(
            "[run]\nduration = nan\n",
            r"line 4: 'run\.duration': must be positive, got nan",
            id="duration",
        ),
        pytest.param(
            "[[case]]\nkp0 = inf\nkd0 = 1.0\n",
            r"line 4: 'case\.kp0': kp0 holds a non-finite value",
            id="gain",
        ),
        pytest.param(
            "[run]\ninitial_state = { q0 = [nan, 0.0] }\n",
            r"'run\.initial_state\.q0': expected 2 finite",
            id="initial-state",
        ),
    ],
)
def test_nan_in_file(text, message, refused):
    refused(experiment_call(ROBOT_TOML + text), ConfigError, message)


def test_file_not_utf8(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_bytes(b'[robot]\nsource = "\xff\xfe"\n')
    with pytest.raises(ConfigError, match=r"exp\.toml is not UTF-8 text \(byte 18\)"):
        load_experiment(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        pytest.param(
            "[run]\ntrials = 10000000000000000000\n",
            r"'run\.trials': must be at most 100000",
            id="trials",
        ),
        pytest.param(
            "[run]\nduration = 5.0\ndt = 1e-9\n",
            r"'run\.dt': duration / dt = 5e\+09 samples per trial",
            id="samples",
        ),
    ],
)
def test_file_absurd_size(text, message, refused):
    refused(experiment_call(ROBOT_TOML + text), ConfigError, message)


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            experiment_call(ROBOT_TOML + "[run]\nseed = -1\n"),
            ConfigError,
            r"line 4: 'run\.seed': must be an integer >= 0, got -1",
            id="file",
        ),
        pytest.param(
            lambda p, r: GaussianNoise(q_std=0.1, dq_std=0.1, seed=-1),
            ConfigError,
            r"seed must be an integer >= 0 .*got -1",
            id="noise",
        ),
        pytest.param(
            lambda p, r: RandomDisturbance(std=1.0, bandwidth=1.0, seed=-2, nv=2),
            ConfigError,
            r"seed must be an integer >= 0 .*got -2",
            id="disturbance",
        ),
    ],
)
def test_seed_negative(call, error, message, refused):
    refused(call, error, message)


def _code(folder: Path) -> str:
    """Python that would create ``folder / "PWNED"``, were it ever evaluated."""
    return f"__import__('os').system('touch {folder / 'PWNED'}')"


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            lambda p, r: experiment(p, f'[robot]\nsource = "{_code(p)}"\nname_is_code = 1\n')(),
            ConfigError,
            r"'robot\.name_is_code': unknown key",
            id="key",
        ),
        pytest.param(
            lambda p, r: experiment(p, f'name = "{_code(p)}"\n[robot]\nsource = "{_code(p)}"\n')(),
            RobotFileNotFoundError,
            r"line 3: 'robot\.source': URDF file",
            id="values",
        ),
    ],
)
def test_file_code_is_data(call, error, message, refused, tmp_path):
    refused(call, error, message)
    assert not (tmp_path / "PWNED").exists()


def test_divergence_control(robot):
    class Runaway(pd_ilc.FixedPDLaw):  # a law whose feedforward blows up in trial 1
        def feedforward(self, trial, previous, n_steps, nv):
            return np.full((n_steps, nv), 1e7 if trial else 0.0)

    with pytest.raises(
        DivergenceError, match=r"trial 1 \(beta = 1\): the closed loop diverged"
    ) as info:
        pd_ilc.run_ilc(robot, paper_trajectory(), Runaway(210.0, 210.0), n_trials=2, duration=0.2)
    assert (info.value.cause, info.value.trial) == ("control", 1)
    assert "the control ran away; lower the gains or the schedule" in str(info.value)


def test_divergence_input(robot):
    push = CallableDisturbance(lambda t: np.full((t.size, 2), 1e7), 2)  # 2000x the effort
    with pytest.raises(
        DivergenceError,
        match=r"trial 0 \(beta = 1\): the disturbance reaches \|Ta\| = 1e\+07 N m on joint "
        r"'joint1' at t = 0 s, 2e\+03 times its effort limit \(5000 N m\), and the trial "
        r"failed at .* the input is to blame, not the integrator or the control",
    ) as info:
        pd_ilc.run_ilc(
            robot,
            paper_trajectory(),
            SwitchedPDLaw(210.0, 210.0),
            n_trials=2,
            duration=0.2,
            disturbance=push,
        )
    assert (info.value.cause, info.value.trial) == ("input", 0)


# -- result folders -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def result_folder(tmp_path_factory):
    from pd_ilc.results import run_stored

    folder = tmp_path_factory.mktemp("results")
    (folder / "exp.toml").write_text(ROBOT_TOML + "[run]\ntrials = 2\nduration = 0.1\n")
    exp = load_experiment(folder / "exp.toml")
    store, result = run_stored(exp, folder / "out")
    store.finish(result.summary())
    return exp, folder / "out"


def test_results_tampered(result_folder, tmp_path):
    import shutil

    from pd_ilc.results import load_results

    out = shutil.copytree(result_folder[1], tmp_path / "out")
    path = out / "exp.npz"
    data = bytearray(path.read_bytes())
    data[-1] ^= 0x01  # one bit of the last byte
    path.write_bytes(bytes(data))
    with pytest.raises(HistoryFormatError, match=r"exp\.npz does not match its SHA-256"):
        load_results(out)
    path.write_bytes(path.read_bytes()[:50])
    with pytest.raises(HistoryFormatError, match=r"exp\.npz has 50 bytes but \d+ were written"):
        load_results(out)
    path.unlink()
    with pytest.raises(HistoryFormatError, match=r"exp\.npz is listed in .* but missing"):
        load_results(out)


def test_results_manifest(result_folder, tmp_path):
    import shutil

    from pd_ilc.results import load_results

    out = shutil.copytree(result_folder[1], tmp_path / "out")
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["complete"] = False
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(HistoryFormatError, match=r"does not match its own checksum"):
        load_results(out)
    (out / "manifest.json").write_text("{")
    with pytest.raises(HistoryFormatError, match=r"manifest\.json is not valid JSON"):
        load_results(out)
    (out / "manifest.json").unlink()
    with pytest.raises(HistoryFormatError, match=r"manifest\.json does not exist"):
        load_results(out)


def test_results_pickle(tmp_path):
    stem = tmp_path / "h"
    with open(stem.with_suffix(".npz"), "wb") as f:
        np.savez(f, t=np.array([object()], dtype=object))
    (stem.with_suffix(".json")).write_text(
        json.dumps({"format": "pd-ilc-history", "format_version": 1})
    )
    with pytest.raises(HistoryFormatError, match=r"h\.npz cannot be read .*allow_pickle=False"):
        pd_ilc.History.load(stem)


def test_results_inconsistent(result_folder, tmp_path):
    history = pd_ilc.History.load(result_folder[1] / "exp")
    history.save(tmp_path / "h")
    with np.load(tmp_path / "h.npz", allow_pickle=False) as npz:
        arrays = {k: np.array(npz[k]) for k in npz.files}
    arrays["q"] = arrays["q"][:1]  # one trial of q, two of everything else
    with open(tmp_path / "h.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(
        HistoryFormatError, match=r"h is inconsistent \(IndexError: .*was altered or mixed"
    ):
        pd_ilc.History.load(tmp_path / "h")


def test_results_other_run(result_folder, tmp_path):
    from pd_ilc.results import run_stored

    (tmp_path / "exp.toml").write_text(ROBOT_TOML + "[run]\ntrials = 3\nduration = 0.1\n")
    other = load_experiment(tmp_path / "exp.toml")
    with pytest.raises(ConfigError, match=r"holds a run of other inputs \(they differ in"):
        run_stored(other, result_folder[1], resume=True)


def test_results_existing_run(result_folder):
    from pd_ilc.results import run_stored

    exp, out = result_folder
    before = (out / "manifest.json").read_bytes()
    with pytest.raises(ConfigError, match=r"already holds a run .* continue it with --resume"):
        run_stored(exp, out)
    assert (out / "manifest.json").read_bytes() == before


def test_cli_exit_status(tmp_path, capsys):
    from pd_ilc.cli.main import main

    path = tmp_path / "exp.toml"
    path.write_text(ROBOT_TOML + "[run]\ntrails = 3\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"^pd-ilc run: error: .*'run\.trails': unknown key", err, re.M)
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing written for a file that does not load


# -- the arm's controller ([controller], JointController) -----------------------------------
CONTROLLER_TOML = ROBOT_TOML + PAPER_TRAJECTORY + run_table(trials=2, duration=0.2, dt=0.001)


def controller_file(tmp_path: Path, table: str) -> Path:
    path = tmp_path / "exp.toml"
    path.write_text(
        CONTROLLER_TOML + case_table("switched") + "[controller]\n" + table, encoding="utf-8"
    )
    return path


def refused_file(tmp_path: Path, table: str, message: str, capsys) -> None:
    """The file is refused at load with ``message``, and ``pd-ilc run`` writes nothing."""
    from pd_ilc.cli.main import main

    path = controller_file(tmp_path, table)
    with pytest.raises(ConfigError, match=message):
        load_experiment(path)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        pytest.param(
            "frequency = -1000.0\n",
            r"line \d+: 'controller\.frequency': controller frequency = -1000\.0 Hz must be "
            r"positive and finite; give the controller's rate in Hz",
            id="negative",
        ),
        pytest.param(
            "frequency = 0\n", r"'controller\.frequency': .*= 0 Hz must be positive", id="zero"
        ),
        pytest.param(
            "frequency = inf\n", r"'controller\.frequency': .*= inf Hz must be", id="inf"
        ),
        pytest.param(
            'hold = "zoh"\n',
            r"'controller\.frequency': controller frequency is missing",
            id="none",
        ),
    ],
)
def test_controller_frequency(table, message, tmp_path, capsys):
    refused_file(tmp_path, table, message, capsys)


def test_controller_frequency_api(robot):
    with pytest.raises(ConfigError, match=r"frequency = nan Hz must be positive and finite"):
        JointController(float("nan"))
    with pytest.raises(ConfigError, match=r"frequency = '1k' is not a number"):
        JointController("1k")  # type: ignore[arg-type]


def test_controller_period(tmp_path, capsys, robot):
    refused_file(
        tmp_path,
        "frequency = 300.0\n",
        r"line \d+: 'controller\.frequency': controller frequency = 300 Hz has a period of "
        r"0\.00333333 s, not a whole multiple of the grid step dt = 0\.001 s; choose dt",
        capsys,
    )
    with pytest.raises(ConfigError, match=r"300 Hz .* not a whole multiple"):
        pd_ilc.run_ilc(
            robot,
            paper_trajectory(),
            FixedPDLaw(kp=1.0, kd=1.0),
            n_trials=1,
            duration=0.1,
            controller=JointController(300.0),
        )


@pytest.mark.parametrize(
    ("table", "message"),
    [
        pytest.param(
            "frequency = 1000.0\ndelay = -1\n",
            r"'controller\.delay': controller delay = -1 must be a whole number of ticks >= 0",
            id="negative",
        ),
        pytest.param(
            "frequency = 1000.0\ndelay = 1.5\n",
            r"'controller\.delay': controller delay = 1\.5 must be a whole number of ticks",
            id="fraction",
        ),
    ],
)
def test_controller_delay(table, message, tmp_path, capsys):
    refused_file(tmp_path, table, message, capsys)


def test_controller_hold(tmp_path, capsys):
    refused_file(
        tmp_path,
        'frequency = 1000.0\nhold = "zho"\n',
        r"'controller\.hold': controller hold = 'zho' is not a hold; use one of 'zoh', "
        r"'continuous'",
        capsys,
    )
    with pytest.raises(ConfigError, match=r"hold = 'ZOH' is not a hold"):
        JointController(1000.0, "ZOH")


def test_controller_mujoco(robot):
    from pd_ilc.sim.mujoco import MujocoPlant

    with pytest.raises(
        ConfigError,
        match=r"controller frequency = 300 Hz has a period of 0\.00333333 s, not a whole "
        r"multiple of the grid step dt = 0\.001 s",
    ):
        trial(robot, plant=MujocoPlant(robot), controller=JointController(300.0))


# -- a capped schedule (beta_max) -----------------------------------------------------------
def capped_file(
    tmp_path: Path, beta_max: object, controller: str = "frequency = 1000.0\n"
) -> Path:
    path = tmp_path / "exp.toml"
    text = CONTROLLER_TOML + case_table("capped", "switched", beta_max=beta_max)
    path.write_text(text + ("[controller]\n" + controller if controller else ""), "utf-8")
    return path


@pytest.mark.parametrize(
    ("beta_max", "message"),
    [
        pytest.param(
            -1.0,
            r"line \d+: 'case\.beta_max': beta_max = -1\.0 must be a finite number > 0",
            id="negative",
        ),
        pytest.param(0, r"'case\.beta_max': beta_max = 0 must be a finite number > 0", id="zero"),
        pytest.param(
            "stabel", r"'case\.beta_max': must be a number or \"stable\", got 'stabel'", id="typo"
        ),
        pytest.param(
            1.0,
            r"'case\.beta_max': beta_max = 1 but the paper's law needs beta\(j\) > 1 after the "
            r"first trial; cap the schedule above 1",
            id="one",
        ),
    ],
)
def test_beta_max_value(beta_max, message, tmp_path):
    with pytest.raises(ConfigError, match=message):
        load_experiment(capped_file(tmp_path, beta_max))


def test_beta_max_api():
    for value, message in [
        (-2.0, r"beta_max = -2\.0 must be a finite number > 0"),
        (float("inf"), r"beta_max = inf must be a finite number > 0"),
        (True, r"beta_max = True is not a number"),
        ("4", r"beta_max = '4' is not a number"),
        ("stable", r'beta_max = "stable" is resolved where a run is built from an experiment'),
    ]:
        with pytest.raises(ConfigError, match=message):
            SwitchedPDLaw(1.0, 1.0, beta_max=value)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"the fixed law has no schedule to cap"):
        pd_ilc.make_law("fixed", kp0=1.0, kd0=1.0, beta_max=2.0)


def test_beta_max_stable_without_controller(tmp_path):
    with pytest.raises(
        ConfigError,
        match=r"'case\.beta_max': beta_max = \"stable\" needs the arm's sampled joint "
        r"controller: add a \[controller\] table",
    ):
        load_experiment(capped_file(tmp_path, "stable", controller=""))


def test_beta_max_stable_none(tmp_path):
    # 210 on the paper's arm at 100 Hz: unstable at beta = 1, stable at 2/3 of it
    path = capped_file(tmp_path, "stable", "frequency = 100.0\n")
    with pytest.raises(
        ConfigError,
        match=r"'case\.beta_max': no beta >= 1 keeps the sampled loop stable \(100 Hz, delay 0 "
        r"ticks\): at beta = 1 its spectral radius reaches .* lower Kp0 and Kd0 by a factor "
        r"of 1\.48 \(to 0\.677 times theirs\) or less",
    ):
        load_experiment(path)


# -- the table and the tests agree; the package is safe by default -------------------------
def test_every_table_row_has_a_test():
    rows = set(re.findall(r"^\| `([a-z0-9-]+)` \|", TABLE.read_text(encoding="utf-8"), re.M))
    parametrized = {c[0] for c in CASES}
    functions = {
        name[len("test_") :].replace("_", "-")
        for name, value in globals().items()
        if name.startswith("test_") and callable(value)
    }
    tested = parametrized | functions
    assert rows - tested == set(), "rows without a test"
    assert parametrized - rows == set(), "parametrized rows missing from the table"
    assert len(rows) >= 50


def _calls(tree: ast.AST) -> list[tuple[str, ast.Call]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            name = (
                func.id
                if isinstance(func, ast.Name)
                else f"{getattr(func.value, 'id', '?')}.{func.attr}"
                if isinstance(func, ast.Attribute)
                else ""
            )
            out.append((name, node))
    return out


def test_no_eval_exec_or_pickle_in_the_package():
    package = ROOT / "pd_ilc"
    for path in sorted(package.rglob("*.py")):
        source = path.read_text(encoding="utf-8")
        tree = ast.parse(source)
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert not any(n.split(".")[0] in ("pickle", "marshal", "shelve") for n in names)
        for name, call in _calls(tree):
            assert name not in ("eval", "exec", "compile", "__import__"), f"{path}: {name}"
            if name == "np.load":
                flags = {k.arg: k.value for k in call.keywords}
                assert "allow_pickle" in flags, (
                    f"{path}:{call.lineno} np.load without allow_pickle"
                )
                value = flags["allow_pickle"]
                assert isinstance(value, ast.Constant) and value.value is False, path


# -- physically invalid robots (issue 16, class 1): refused at load, naming link or joint --
LINK1_MASS = '<mass value="10.0"/>'
LINK1_INERTIA = 'ixx="0.01" ixy="0" ixz="0" iyy="0.83" iyz="0" izz="0.83"'
JOINT1_AXIS = '<axis xyz="0 -1 0"/>'
JOINT2_ORIGIN = '<origin xyz="1.0 0 0" rpy="0 0 0"/>'
JOINT1_LIMIT = 'lower="-6.2832" upper="6.2832"'


def _mutant(tmp_path: Path, old: str, new: str) -> Path:
    assert old in PAPER_URDF
    return urdf(tmp_path, PAPER_URDF.replace(old, new, 1))


def test_urdf_negative_mass(tmp_path):
    path = _mutant(tmp_path, LINK1_MASS, '<mass value="-10.0"/>')
    with pytest.raises(
        RobotModelError,
        match=r"link 'link1' \(line 32\) has mass -10 kg; a mass must be a finite number >= 0 "
        r"\[kg\] \(0 for a massless link\); correct the link's <inertial>",
    ):
        load_robot(path)


def test_urdf_inertia_not_psd(tmp_path):
    path = _mutant(tmp_path, LINK1_INERTIA, LINK1_INERTIA.replace('iyy="0.83"', 'iyy="-0.83"'))
    with pytest.raises(
        RobotModelError,
        match=r"link 'link1' \(line 32\) has an inertia that is not positive semi-definite: "
        r"its principal moments are \[-0\.83, 0\.01, 0\.83\] kg m\^2 \(each must be >= 0\)",
    ):
        load_robot(path)


def test_urdf_inertia_triangle(tmp_path):
    path = _mutant(tmp_path, LINK1_INERTIA, LINK1_INERTIA.replace('izz="0.83"', 'izz="2.0"'))
    with pytest.raises(
        RobotModelError,
        match=r"link 'link1' \(line 32\) has principal moments of inertia \[0\.01, 0\.83, 2\] "
        r"kg m\^2 that break the triangle inequality I1 \+ I2 >= I3 \(0\.84 < 2\)",
    ):
        load_robot(path)


def test_urdf_unreadable_mass(tmp_path, capfd):
    for bad in ("ten", "nan", "1_0"):
        path = _mutant(tmp_path, LINK1_MASS, f'<mass value="{bad}"/>')
        with pytest.raises(
            RobotModelError,
            match=rf"link 'link1' \(line 32\) has <mass value> = '{bad}', which is not 1 finite "
            r"decimal number\(s\) \(urdfdom would not read it\)",
        ):
            load_robot(path)
    path = _mutant(tmp_path, LINK1_MASS, "<mass/>")
    with pytest.raises(RobotModelError, match=r"an <inertial> without <mass value=\.\.\.>"):
        load_robot(path)
    # Pinocchio never saw these files: no C++ line reached the terminal ahead of ours.
    assert "urdfdom" not in capfd.readouterr().err


def test_urdf_mass_pinocchio_read_differently(tmp_path):
    from pd_ilc.model.urdf_checks import UrdfFacts, compare_masses

    model = load_robot("paper").model
    facts = UrdfFacts(masses={"link1": 12.0, "link2": 5.0, "base_link": 0.0, "tool": 0.0})
    with pytest.raises(
        RobotModelError,
        match=r"Pinocchio read 10 kg for the links \['link1'\] moved by joint 'joint1' of "
        r"paper, but their <mass> values add up to 12 kg: urdfdom could not read a value; "
        r"urdfdom said: Error: x",
    ):
        compare_masses(model, facts, "paper", "Error: x")


def test_urdf_c_stderr_kept_inside_our_message(tmp_path, capfd):
    from pd_ilc.model.robot import _build_quietly

    path = urdf(tmp_path, '<robot name="x"><link name="a"/><joint name="j" type="fixed"/></robot>')
    with pytest.raises(
        RobotModelError, match=r"Pinocchio cannot build a model from .*; urdfdom said: Error:"
    ):
        _build_quietly(path, str(path))
    assert "Error" not in capfd.readouterr().err


def test_urdf_zero_axis(tmp_path):
    path = _mutant(tmp_path, JOINT1_AXIS, '<axis xyz="0 0 0"/>')
    with pytest.raises(
        RobotModelError,
        match=r"joint 'joint1' \(line 24\) has the zero axis '0 0 0': a revolute joint needs a "
        r"direction to move along; give the joint axis as a non-zero direction",
    ):
        load_robot(path)


def test_urdf_origin_not_finite(tmp_path):
    for bad, attr in (('xyz="nan 0 0" rpy="0 0 0"', "xyz"), ('xyz="1 0 0" rpy="0 inf 0"', "rpy")):
        path = _mutant(tmp_path, JOINT2_ORIGIN, f"<origin {bad}/>")
        with pytest.raises(
            RobotModelError,
            match=rf"joint 'joint2' \(line 50\) has <origin {attr}> = '.*', which is not 3 "
            r"finite decimal number\(s\).*give the joint's placement \[m, rad\]",
        ):
            load_robot(path)


def test_urdf_mimic(tmp_path):
    mimic = '<mimic joint="joint1" multiplier="1" offset="0"/></joint>\n\n  <link name="link2">'
    path = _mutant(tmp_path, '</joint>\n\n  <link name="link2">', mimic)
    with pytest.raises(
        RobotModelError,
        match=r"joint 'joint2' of .* mimics joint 'joint1' \(<mimic>\), which pd-ilc does not "
        r"model: it would drive the two independently; lock it",
    ):
        load_robot(path)
    # Locked, a mimic joint is a fixed part of the arm: pd-ilc models that.
    assert load_robot(path, locked={"joint2": 0.0}).nv == 1


def test_urdf_limits_reversed(tmp_path):
    path = _mutant(tmp_path, JOINT1_LIMIT, 'lower="1.0" upper="-1.0"')
    with pytest.raises(
        RobotModelError,
        match=r"joint 'joint1' \(line 24\) has lower limit 1 > upper limit -1 \[rad or m\]: "
        r"no position is allowed; swap them",
    ):
        load_robot(path)  # at load, not blamed on the trajectory


def test_urdf_massless_leaf(tmp_path):
    # The paper's arm already ends in a massless leaf link (tool) on a fixed joint; add one
    # with an explicit zero <inertial> too: both are legitimate and the arm still runs.
    leaf = (
        '<joint name="cam_joint" type="fixed"><parent link="link1"/><child link="cam"/></joint>'
        '<link name="cam"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" '
        'iyz="0" izz="0"/></inertial></link></robot>'
    )
    robot = load_robot(_mutant(tmp_path, "</robot>", leaf))
    result = trial(robot)
    assert np.isfinite(result.q).all()
    np.testing.assert_allclose(result.q, trial(load_robot("paper")).q, atol=1e-9)


def test_robot_massless_joint(tmp_path):
    leaf = (
        '<joint name="spin" type="revolute"><parent link="link2"/><child link="tip"/>'
        '<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<link name="tip"/></robot>'
    )
    with pytest.raises(
        RobotModelError,
        match=r"joint 'spin' of .* moves no mass: .*the mass matrix is singular.*a massless "
        r"leaf link belongs on a fixed joint",
    ):
        load_robot(_mutant(tmp_path, "</robot>", leaf))


def test_robot_singular_mass_matrix(tmp_path):
    # A fuzz finding: joint2 on joint1's axis (no origin offset), link1 massless between them.
    text = re.sub(r"<inertial>.*?</inertial>", "", PAPER_URDF, count=1, flags=re.S)
    path = urdf(tmp_path, text.replace(JOINT2_ORIGIN, '<origin xyz="0 0 0" rpy="0 0 0"/>'))
    with pytest.raises(
        RobotModelError,
        match=r"the mass matrix of .* is singular at its neutral configuration \(smallest "
        r"eigenvalue .*\): joints \['joint1', 'joint2'\] can move together without moving any "
        r"inertia",
    ):
        load_robot(path)


def test_robot_model_invalid():
    import pinocchio as pin

    model = load_robot("paper").model.copy()
    inertia = model.inertias[2]
    model.inertias[2] = pin.Inertia(-1.0, inertia.lever, inertia.inertia)
    with pytest.raises(
        RobotModelError,
        match=r"the body of joint 'joint2' \(links \['link2', 'tool'\]\) of edited has mass -1 "
        r"kg; a mass must be a finite number >= 0",
    ):
        pd_ilc.RobotModel(model=model, name="edited", source="edited")


# -- the Python API (issue 16, class 6): PdIlcErrors, never raw built-in errors ------------
def test_api_plain_function_disturbance(robot):
    with pytest.raises(
        ConfigError,
        match=r"disturbance must be a Disturbance .*\(function\); wrap the function: "
        r"disturbance=CallableDisturbance\(f, nv=2\)",
    ):
        trial(robot, disturbance=lambda t: np.zeros((t.size, 2)))
    with pytest.raises(ConfigError, match=r"got 3 \(int\); give a PaperDisturbance"):
        trial(robot, disturbance=3)


def test_api_schedule_name():
    from pd_ilc.ilc.laws.schedules import SCHEDULES

    for name, schedule in SCHEDULES.items():
        assert SwitchedPDLaw(210.0, 210.0, schedule=name).schedule is schedule
    with pytest.raises(ConfigError, match=r"unknown schedule 'papr'; choose from \['paper'"):
        SwitchedPDLaw(210.0, 210.0, schedule="papr")


def test_api_load_robot_types():
    with pytest.raises(
        RobotModelError, match=r"load_robot needs a robot: a URDF path, .*got None \(NoneType\)"
    ):
        load_robot(None)  # type: ignore[arg-type]
    with pytest.raises(
        RobotModelError,
        match=r"locked must map joint names to the values they are locked at, e\.g\. "
        r"locked=\{'joint2': 0\.0\}, got \['joint2'\] \(list\)",
    ):
        load_robot("paper", locked=["joint2"])  # type: ignore[arg-type]
    with pytest.raises(RobotModelError, match=r"joints must be a list of joint names"):
        load_robot("paper", joints="joint1")


def test_api_initial_state_shape(robot):
    with pytest.raises(
        ShapeError, match=r"initial_state must be a pair \(q0, dq0\) of 2 joint coordinates"
    ):
        trial(robot, initial_state=np.zeros(4))
    with pytest.raises(ShapeError, match=r"initial_state must be a pair"):
        pd_ilc.run_ilc(
            robot,
            paper_trajectory(),
            SwitchedPDLaw(210.0, 210.0),
            n_trials=1,
            duration=0.02,
            initial_state=([0.0, 1.0],),
        )


def test_api_integrator_name(robot):
    from pd_ilc.sim.integrators import as_integrator

    assert as_integrator("rodas3") == Rodas3() and as_integrator("dopri5") == Dopri5()
    assert as_integrator("rodas4p2") == pd_ilc.Rodas4P2() == as_integrator(None)
    assert as_integrator("bdf") == pd_ilc.Bdf()
    by_name = trial(robot, t=time_grid(0.02, 1e-3), integrator="rodas3")
    by_object = trial(robot, t=time_grid(0.02, 1e-3), integrator=Rodas3())
    np.testing.assert_array_equal(by_name.q, by_object.q)
    with pytest.raises(
        ConfigError,
        match=r"integrator must be Rodas4P2\(\.\.\.\), Rodas3\(\.\.\.\), Dopri5\(\.\.\.\), "
        r"Bdf\(\.\.\.\) or one of their names \['rodas4p2', 'rodas3', 'dopri5', 'bdf'\], "
        r"got 'euler'",
    ):
        trial(robot, integrator="euler")


def test_api_law_none(robot):
    with pytest.raises(
        ConfigError, match=r"law must be a learning law, e\.g\. SwitchedPDLaw\(kp0=210\.0"
    ):
        pd_ilc.run_ilc(robot, paper_trajectory(), None, n_trials=1, duration=0.02)  # type: ignore[arg-type]


def test_api_bool_and_string_numbers(robot):
    law = SwitchedPDLaw(210.0, 210.0)
    with pytest.raises(ConfigError, match=r"n_trials must be a positive integer, got True"):
        pd_ilc.run_ilc(robot, paper_trajectory(), law, n_trials=True, duration=0.02)
    with pytest.raises(ConfigError, match=r"duration must be a number, got '1' \(str\)"):
        pd_ilc.run_ilc(robot, paper_trajectory(), law, n_trials=1, duration="1")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"rtol must be a number, got '1e-6' \(str\)"):
        Rodas3(rtol="1e-6")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"kp0 must be a number, a vector or a matrix"):
        SwitchedPDLaw(True, 210.0)
    with pytest.raises(ConfigError, match=r"disturbance amplitude must be finite, got True"):
        PaperDisturbance(amplitude=True)


def test_api_gains_at_construction():
    from pd_ilc.ilc.laws import PDFeedbackLaw, PTypeLaw, QFilteredPDLaw

    with pytest.raises(ConfigError, match=r"kp0 must be positive definite.*-1"):
        SwitchedPDLaw(-1.0, 210.0)  # no check(), no run_ilc: refused when built
    with pytest.raises(NonFiniteError, match=r"kd holds a non-finite value nan"):
        FixedPDLaw(210.0, np.nan)
    with pytest.raises(ConfigError, match=r"kp must be symmetric"):
        PDFeedbackLaw([[1.0, 2.0], [0.0, 1.0]], 1.0)
    with pytest.raises(ConfigError, match=r"learning_gain must be positive definite"):
        PTypeLaw(learning_gain=0.0)
    with pytest.raises(ConfigError, match=r"cutoff must be a positive frequency \[Hz\], got '5'"):
        QFilteredPDLaw(210.0, 210.0, cutoff="5")  # type: ignore[arg-type]


# -- validate at load, not in trial 0 (issue 16, class 4) -----------------------------------
#: A disturbance above the 1 kHz grid's Nyquist frequency: built fine, refused by a trial.
ABOVE_NYQUIST = RandomDisturbance(std=0.5, bandwidth=1e4, seed=0, nv=2)


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            experiment_call(
                ROBOT_TOML
                + "[disturbance]\nrandom = { std = 0.5, bandwidth = 1000.0, seed = 2 }\n"
            ),
            ConfigError,
            r"'disturbance\.random\.bandwidth': the random disturbance's bandwidth 1000 Hz "
            r"is not below the grid's Nyquist frequency 500 Hz \(dt = 0\.001 s\).*lower the "
            r"bandwidth below 500 Hz",
            id="file",
        ),
        pytest.param(
            lambda p, r: trial(r, disturbance=ABOVE_NYQUIST),  # before the integrator runs
            ConfigError,
            r"bandwidth 10000 Hz is not below .* Nyquist",
            id="api",
        ),
    ],
)
def test_load_random_above_nyquist(call, error, message, refused):
    refused(call, error, message)


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            experiment_call(ROBOT_TOML + "[[case]]\nkp0 = 1e12\nkd0 = 210.0\n"),
            ConfigError,
            r"line 4: 'case\.kp0': kp0 has a gain of 1e\+12, above the 1e\+07 \[N m/rad or "
            r"N m s/rad\] pd-ilc accepts",
            id="file",
        ),
        pytest.param(
            lambda p, r: FixedPDLaw(210.0, 1e12),
            ConfigError,
            r"kd has a gain of 1e\+12, above the 1e\+07",
            id="api",
        ),
    ],
)
def test_load_absurd_gains(call, error, message, refused):
    refused(call, error, message)


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            experiment_call(ROBOT_TOML + "[run]\ninitial_state = { q0 = [1e6, 0.0] }\n"),
            ConfigError,
            r"line 4: 'run\.initial_state\.q0': q0 = \[1000000\.0, 0\.0\] is out of range: "
            r"pd-ilc accepts \|q0\| <= 1000 \[rad or m\]",
            id="file",
        ),
        pytest.param(
            lambda p, r: trial(r, initial_state=([0.0, 0.0], [0.0, 1e5])),
            ConfigError,
            r"dq0 = \[0\.0, 100000\.0\] is out of range: .*<= 1000 \[rad/s",
            id="api",
        ),
    ],
)
def test_load_initial_state_range(call, error, message, refused):
    refused(call, error, message)


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            experiment_call(ROBOT_TOML + "[run]\nrtol = 1e-30\n"),
            ConfigError,
            r"line 4: 'run\.rtol': rtol = 1e-30 is below 8\.9e-16 \(4 machine epsilons of "
            r"float64\)",
            id="file",
        ),
        pytest.param(
            lambda p, r: Rodas3(rtol=1e-30),
            ConfigError,
            r"rtol = 1e-30 is below 8\.9e-16",
            id="api",
        ),
    ],
)
def test_load_rtol(call, error, message, refused):
    refused(call, error, message)


# -- messages (issue 16, class 7) -----------------------------------------------------------
def test_file_bom(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_bytes(b"\xef\xbb\xbf" + ROBOT_TOML.encode())
    with pytest.raises(
        ConfigError,
        match=r"exp\.toml starts with a UTF-8 byte-order mark \(BOM, bytes EF BB BF\), which "
        r"TOML does not allow; save it as UTF-8 without BOM",
    ):
        load_experiment(path)


def test_plant_urdf_no_temporary_folder(tmp_path, monkeypatch, refused):
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    good = ROBOT_TOML + "[plant]\nurdf = { masses = { link2 = 6.0 } }\n"
    exp = experiment(tmp_path, good)()
    assert exp.settings.plant.model.inertias[2].mass == pytest.approx(6.0)
    # viewers draw the original geometry
    assert exp.settings.plant.urdf_path == exp.robot.urdf_path
    bad = ROBOT_TOML + "[plant]\nurdf = { masses = { link2 = -6.0 } }\n"
    refused(experiment_call(bad), PdIlcError, r"link2")
    assert list(scratch.iterdir()) == []  # nothing left behind, loaded or refused


# -- a generated corpus of physically invalid robots: each names its link or joint ---------
def _urdf_corpus() -> list[tuple[str, str, str]]:
    """(id, URDF text, regex the RobotModelError must match)."""
    import xml.etree.ElementTree as ET

    out = []

    def variant(tag: str, name: str, child: str, attr: str, value: str) -> str:
        root = ET.fromstring(PAPER_URDF)
        owner = next(e for e in root.iter(tag) if e.get("name") == name)
        target = owner.find(child) if child else owner
        assert target is not None
        target.set(attr, value)
        return ET.tostring(root, encoding="unicode")

    bad_numbers = ["nan", "inf", "-inf", "ten", "1_0", "1e309", "", "1,5", "0x10"]
    for link in ("link1", "link2"):
        for value in ["-1", "-1e-9", *bad_numbers]:
            text = variant("link", link, "inertial/mass", "value", value)
            out.append((f"mass-{link}-{value}", text, rf"link '{link}' \(line \d+\) has "))
        for attr in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            for value in ["-5", "nan", "x", "1e309"]:
                text = variant("link", link, "inertial/inertia", attr, value)
                out.append((f"inertia-{link}-{attr}-{value}", text, rf"link '{link}' "))
        for attr in ("xyz", "rpy"):
            text = variant("link", link, "inertial/origin", attr, "0 nan 0")
            out.append((f"com-{link}-{attr}", text, rf"link '{link}' .*<inertial><origin"))
    for joint in ("joint1", "joint2"):
        for value in ["0 0 0", "nan 0 1", "1 0", "x y z", "1e308 1e308 0", "0 0 1e-200"]:
            text = variant("joint", joint, "axis", "xyz", value)
            out.append((f"axis-{joint}-{value}", text, rf"joint '{joint}' \(line \d+\) has "))
        for attr in ("xyz", "rpy"):
            for value in ["nan 0 0", "0 inf 0", "1e309 0 0", "0 0", "a b c"]:
                text = variant("joint", joint, "origin", attr, value)
                out.append((f"origin-{joint}-{attr}-{value}", text, rf"joint '{joint}' "))
        for attr, value in (("lower", "7"), ("upper", "-7"), ("effort", "-1"), ("velocity", "-1")):
            text = variant("joint", joint, "limit", attr, value)
            out.append((f"limit-{joint}-{attr}", text, rf"joint '{joint}' \(line \d+\) has "))
        for value in ("nan", "x"):
            text = variant("joint", joint, "limit", "lower", value)
            out.append((f"limit-{joint}-lower-{value}", text, rf"joint '{joint}' .*<limit lower>"))
        mimic = (
            '<mimic joint="joint1"/></joint>'
            if joint == "joint2"
            else '<mimic joint="joint2"/></joint>'
        )
        at = PAPER_URDF.index(f'<joint name="{joint}"')
        end = PAPER_URDF.index("</joint>", at)
        text = PAPER_URDF[:end] + mimic + PAPER_URDF[end + len("</joint>") :]
        out.append((f"mimic-{joint}", text, rf"joint '{joint}' of .* mimics joint"))
    return out


URDF_CORPUS = _urdf_corpus()


@pytest.mark.parametrize(
    ("text", "message"), [c[1:] for c in URDF_CORPUS], ids=[c[0] for c in URDF_CORPUS]
)
def test_corpus_invalid_robot(text, message, tmp_path, capfd):
    with pytest.raises(RobotModelError, match=message):
        load_robot(urdf(tmp_path, text))
    assert "urdf_parser" not in capfd.readouterr().err  # no C++ line ahead of ours


def _api_corpus() -> list[tuple[str, Callable, type[Exception], str]]:
    """(id, call(robot), error, regex): bad Python API calls, each a PdIlcError."""
    from pd_ilc.ilc.laws import DTypeLaw, PDFeedbackLaw, PTypeLaw, QFilteredPDLaw

    traj = paper_trajectory()
    law = SwitchedPDLaw(210.0, 210.0)

    def run(r, **kw):
        options = {"n_trials": 1, "duration": 0.02, **kw}
        return pd_ilc.run_ilc(r, traj, options.pop("law", law), **options)

    out: list[tuple[str, Callable, type[Exception], str]] = []
    for value in (True, "1", "x", None, [1.0], float("nan"), -1.0, 0.0, float("inf")):
        out.append(
            (f"duration-{value!r}", lambda r, v=value: run(r, duration=v), ConfigError, "duration")
        )
        out.append((f"dt-{value!r}", lambda r, v=value: run(r, dt=v), ConfigError, r"\bdt\b"))
    for value in (True, False, "3", 0, -1, 2.5, float("nan"), None):
        out.append(
            (f"n_trials-{value!r}", lambda r, v=value: run(r, n_trials=v), ConfigError, "n_trials")
        )
    for value in ("euler", 3, True, Rodas3):
        out.append(
            (
                f"integrator-{value!r}",
                lambda r, v=value: run(r, integrator=v),
                ConfigError,
                "integrator must be",
            )
        )
    for value in (None, "switched", 3, SwitchedPDLaw):
        out.append(
            (
                f"law-{value!r}",
                lambda r, v=value: run(r, law=v),
                ConfigError,
                "law must be a learning law",
            )
        )
    for value in (lambda t: t, 3, "paper", np.zeros(2)):
        out.append(
            (
                f"disturbance-{type(value).__name__}",
                lambda r, v=value: run(r, disturbance=v),
                ConfigError,
                "disturbance must be a Disturbance",
            )
        )
    states = (np.zeros(4), ([0.0, 0.0],), 0.0, ([1e4, 0.0], [0.0, 0.0]), ([0.0, 0.0], [0.0, 1e4]))
    for k, value in enumerate(states):
        out.append(
            (
                f"initial_state-{k}",
                lambda r, v=value: run(r, initial_state=v),
                ConfigError,
                r"initial_state must be a pair|out of range",
            )
        )
    for make, label in (
        (lambda v: SwitchedPDLaw(v, 210.0), "switched-kp0"),
        (lambda v: SwitchedPDLaw(210.0, v), "switched-kd0"),
        (lambda v: FixedPDLaw(v, 210.0), "fixed-kp"),
        (lambda v: PDFeedbackLaw(210.0, v), "feedback-kd"),
        (lambda v: PTypeLaw(learning_gain=v), "p-type-L"),
        (lambda v: DTypeLaw(learning_gain=v), "d-type-L"),
        (lambda v: QFilteredPDLaw(v, 210.0, cutoff=5.0), "q-filtered-kp"),
    ):
        for value in (True, "210", -1.0, float("nan"), 1e12, [[1.0, 2.0], [0.0, 1.0]], [[[1.0]]]):
            out.append(
                (
                    f"{label}-{value!r}",
                    lambda r, m=make, v=value: m(v),
                    ConfigError,
                    r"k[pd]0?|learning_gain",
                )
            )
    for value in ("papr", 3, True, ["a", "b"], {"a": 1}):
        out.append(
            (
                f"schedule-{value!r}",
                lambda r, v=value: SwitchedPDLaw(210.0, 210.0, schedule=v),
                ConfigError,
                r"schedule|beta\(0\)",
            )
        )
    for value in (None, 3, ["joint2"], b"paper"):
        out.append(
            (
                f"load_robot-{value!r}",
                lambda r, v=value: load_robot(v),
                RobotModelError,
                "load_robot needs a robot",
            )
        )
    for value in (["joint2"], "joint2", 0.0):
        out.append(
            (
                f"locked-{value!r}",
                lambda r, v=value: load_robot("paper", locked=v),
                RobotModelError,
                "locked must map joint names",
            )
        )
    for value in (1e-30, 1e-17, "1e-6", True, 0.0, -1.0):
        out.append((f"rtol-{value!r}", lambda r, v=value: Rodas3(rtol=v), ConfigError, "rtol"))
    return out


API_CORPUS = _api_corpus()


@pytest.mark.parametrize(ROW, [c[1:] for c in API_CORPUS], ids=[c[0] for c in API_CORPUS])
def test_corpus_api(call, error, message, refused):
    refused(lambda p, r: call(r), error, message)


# -- output paths (--out, --json, --plot, export-html's page): refused before anything runs ---
# (command words with OUT where the bad path goes, is a folder expected, the option's name)
_OUTPUTS = [
    (["run", "exp.toml", "--out", "OUT"], True, "--out"),
    (["paper", "--out", "OUT"], True, "--out"),
    (["compare", "paper", "--out", "OUT"], True, "--out"),
    (["sweep", "sweep.toml", "--out", "OUT"], True, "--out"),
    (["check", "paper", "--json", "OUT"], False, "--json"),
    (["check", "paper", "--plot", "OUT"], False, "--plot"),
    (["certify", "paper", "--json", "OUT"], False, "--json"),
    (["certify", "paper", "--plot", "OUT"], False, "--plot"),
    (["export-html", "results", "OUT"], False, "OUT"),
    (["play", "results", "--page", "OUT"], False, "--page"),
    (["play", "results", "--log", "OUT"], False, "--log"),
]
# bad kind -> (the path, given the working folder; the message)
_BAD_OUTPUTS: dict[str, tuple[Callable[[Path, bool], str], str]] = {
    "out-empty": (lambda cwd, folder: "", r"is empty \(''\); give a (folder|file) name"),
    "out-existing-file": (
        lambda cwd, folder: str(cwd / "taken.txt") if folder else str(cwd / "a_folder"),
        r"is an existing file, not a folder|is a folder, but a file is expected",
    ),
    "out-proc": (
        lambda cwd, folder: "/proc/self/pd-ilc-out" if folder else "/proc/pd-ilc.json",
        r"is under /proc, a kernel file system, not storage",
    ),
    "out-below-file": (
        lambda cwd, folder: str(cwd / "taken.txt" / "sub"),
        r"lies below .*taken\.txt', which is a file, not a folder",
    ),
}


def _tree(root: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(root.rglob("*"))
    }


def _refused_output(words, cwd: Path, capsys) -> str:
    from pd_ilc.cli.main import main

    (cwd / "taken.txt").write_text("a file\n")
    (cwd / "a_folder").mkdir(exist_ok=True)
    before = _tree(cwd)
    assert main(words) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err  # one line, no argparse usage text
    assert _tree(cwd) == before  # nothing written, not even into the working folder
    return err


@pytest.mark.parametrize("kind", sorted(_BAD_OUTPUTS))
@pytest.mark.parametrize("words", [w for w, _, _ in _OUTPUTS], ids=lambda w: "-".join(w[:2]))
def test_corpus_output_paths(words, kind, tmp_path, monkeypatch, capsys):
    """Every output option of every command, each kind of bad path (44 command lines)."""
    monkeypatch.chdir(tmp_path)
    folder, option = next((f, o) for w, f, o in _OUTPUTS if w == words)
    make, message = _BAD_OUTPUTS[kind]
    argv = [make(tmp_path, folder) if w == "OUT" else w for w in words]
    err = _refused_output(argv, tmp_path, capsys)
    assert re.match(rf"pd-ilc {words[0]}: error: {re.escape(option)} .*({message})", err), err


def test_out_empty(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "exp.toml").write_text(ROBOT_TOML + "[run]\ntrials = 1\nduration = 0.1\n")
    err = _refused_output(["run", "exp.toml", "--out", ""], tmp_path, capsys)
    assert err.startswith("pd-ilc run: error: --out is empty (''); give a folder name")


def test_out_existing_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    err = _refused_output(["paper", "--out", "taken.txt"], tmp_path, capsys)
    assert "--out 'taken.txt' is an existing file, not a folder" in err
    err = _refused_output(["check", "paper", "--json", "a_folder"], tmp_path, capsys)
    assert "--json 'a_folder' is a folder, but a file is expected" in err


def test_out_proc(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    err = _refused_output(["paper", "--out", "/proc/self/x"], tmp_path, capsys)
    assert "is under /proc, a kernel file system, not storage; choose a folder on disk" in err
    for path in ["/sys/x.json", "/dev/null"]:
        err = _refused_output(["check", "paper", "--json", path], tmp_path, capsys)
        assert "a kernel file system" in err


def test_out_below_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    err = _refused_output(["paper", "--out", "taken.txt/sub"], tmp_path, capsys)
    assert "lies below" in err and "which is a file, not a folder" in err


def test_out_read_only(tmp_path):
    """A folder this process cannot write in (as root: the command runs without capabilities)."""
    import os
    import shutil
    import subprocess
    import sys
    import tempfile

    base = Path(tempfile.mkdtemp(prefix="pd-ilc-ro-"))  # not under pytest's 0700 folders
    try:
        base.chmod(0o755)
        (base / "ro").mkdir(mode=0o555)
        (base / "ro").chmod(0o555)
        cmd = [sys.executable, "-m", "pd_ilc.cli", "paper", "--out", str(base / "ro" / "sub")]
        if os.geteuid() == 0:
            if shutil.which("setpriv") is None:
                pytest.fail(
                    "as root this test needs setpriv (Debian's util-linux) to drop write "
                    "permission"
                )
            # Root without capabilities (no CAP_DAC_OVERRIDE) obeys the folder's mode, and
            # stays uid 0 so it can still read an install under /root (another uid cannot).
            cmd = ["setpriv", "--bounding-set=-all", "--inh-caps=-all", "--", *cmd]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=base, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr
        assert re.fullmatch(
            r"pd-ilc paper: error: --out '.*/ro/sub': cannot write in '.*/ro' \(Permission "
            r"denied\); give this user write permission there or choose a folder where you can "
            r"write\n",
            proc.stderr,
        ), proc.stderr
        assert list((base / "ro").iterdir()) == []
    finally:
        shutil.rmtree(base)


def test_out_api(tmp_path):
    """The library refuses the same paths: ResultWriter.create, write_file, run_stored."""
    from pd_ilc.results import ResultWriter, write_file

    (tmp_path / "taken.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"the result folder is empty"):
        ResultWriter.create("", fingerprint={})
    with pytest.raises(ConfigError, match=r"the result folder '.*taken.txt' is an existing file"):
        ResultWriter.create(tmp_path / "taken.txt", fingerprint={})
    with pytest.raises(ConfigError, match=r"the output file '.*' is a folder"):
        write_file(tmp_path, lambda p: p.write_text("x"))
    with pytest.raises(ConfigError, match=r"is under /proc"):
        write_file("/proc/x.json", lambda p: p.write_text("x"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.txt"]


# -- result folders: reserved case names, a run refused in its first trial -----------------
@pytest.mark.parametrize("name", ["manifest", "summary", "Summary", "comparison", "SWEEP"])
def test_file_case_name_reserved(name, tmp_path):
    load = experiment(tmp_path, ROBOT_TOML + f'[[case]]\nname = "{name}"\n')
    with pytest.raises(
        ConfigError,
        match=rf"line 4: 'case\.name': case name '{name}' is reserved: the result folder "
        rf"writes its own {name.lower()}\.json, .* rename the case, e.g. name = \"{name}_case\"",
    ):
        load()
    from pd_ilc._files import check_case_name

    with pytest.raises(ConfigError, match="is reserved"):
        check_case_name(name)
    assert check_case_name(f"{name}_case") == f"{name}_case"


_DIVERGES = "[disturbance]\nrandom = { std = 1e7, bandwidth = 100.0, seed = 2 }\n"


def test_results_failed_first_trial(tmp_path, capsys):
    """A run refused in trial 0 leaves no folder; the corrected experiment then runs there."""
    from pd_ilc.cli.main import main
    from pd_ilc.results import ResultWriter

    path, out = tmp_path / "exp.toml", tmp_path / "out"
    run = ROBOT_TOML + "[run]\ntrials = 2\nduration = 0.1\n"
    path.write_text(run + _DIVERGES)
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 2
    assert "trial 0" in capsys.readouterr().err
    assert not out.exists()
    out.mkdir()  # a folder the user made: kept, but no manifest is left in it
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 2
    assert list(out.iterdir()) == []
    ResultWriter.create(out, fingerprint={"other": 1}, cases={"x": 2})  # killed in trial 0
    path.write_text(run)  # corrected
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    assert (out / "summary.json").is_file()


def _wait_for(predicate: Callable[[], bool], timeout: float = 60.0) -> None:
    import time

    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


def test_results_locked(tmp_path):
    """Two processes on one --out: the second is refused, naming the first one's pid."""
    import signal
    import subprocess
    import sys

    from pd_ilc.results import ResultFolder

    slow, quick, out = tmp_path / "slow.toml", tmp_path / "quick.toml", tmp_path / "out"
    slow.write_text(ROBOT_TOML + "[run]\ntrials = 2000\nduration = 1.0\n")
    quick.write_text(ROBOT_TOML + "[run]\ntrials = 2\nduration = 0.1\n")
    cli = [sys.executable, "-m", "pd_ilc.cli"]
    first = subprocess.Popen(
        [*cli, "run", str(slow), "--out", str(out), "--no-figures"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        _wait_for(lambda: (out / "trials").is_dir())  # running: its first trial is written
        for words in (
            ["run", str(quick), "--out", str(out)],
            ["run", str(slow), "--out", str(out), "--resume"],  # beside the running run
        ):
            second = subprocess.run([*cli, *words], capture_output=True, text=True, timeout=120)
            assert second.returncode == 2, second.stderr
            assert "Traceback" not in second.stderr
            assert re.search(
                rf"^pd-ilc run: error: .*out is in use: pd-ilc process {first.pid} is writing a "
                rf"result there .*kill {first.pid}\), or choose another output folder$",
                second.stderr,
                re.M,
            ), second.stderr
        assert first.poll() is None  # the first run was not disturbed
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    assert ResultFolder.open(out).kind == "run"  # the killed run's folder verifies
    # the kernel dropped the lock with its holder: the run can be resumed by another process
    from pd_ilc.results.lock import holder_pid, lock_folder

    assert holder_pid(out) is None
    lock_folder(out)()


def test_results_locked_in_process(tmp_path):
    """The lock is re-entrant within a process and released by finish (Python API)."""
    from pd_ilc.results import ResultWriter
    from pd_ilc.results.lock import holder_pid

    writer = ResultWriter.create(tmp_path / "f", kind="paper", fingerprint={})
    import os

    assert holder_pid(tmp_path / "f") == os.getpid()
    ResultWriter.open(tmp_path / "f").release()  # the same process is never refused
    writer.finish(None)
    assert holder_pid(tmp_path / "f") is None
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == ["manifest.json"]  # no file


@pytest.mark.slow
def test_sweep_workers_die_with_parent(tmp_path):
    """Killing a --backend processes sweep (SIGKILL or SIGTERM) leaves no worker behind."""
    import signal
    import subprocess
    import sys

    psutil = pytest.importorskip("psutil")
    path = tmp_path / "sweep.toml"
    path.write_text(
        'base = "paper"\n[run]\ntrials = 40\nduration = 1.0\n'
        "[parameters]\ngain_scale = [" + ", ".join(f"{1 + k / 10:g}" for k in range(40)) + "]\n"
    )
    cli = [sys.executable, "-m", "pd_ilc.cli"]
    options = ["--backend", "processes", "--workers", "2", "--chunk-size", "1"]
    for sig in (signal.SIGKILL, signal.SIGTERM):
        out = tmp_path / f"out-{sig.name}"
        parent = subprocess.Popen(
            [*cli, "sweep", str(path), "--out", str(out), *options],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            me = psutil.Process(parent.pid)

            def workers(me=me) -> list:
                return [
                    p for p in me.children(recursive=True) if "spawn_main" in " ".join(p.cmdline())
                ]

            points = out / "points"
            _wait_for(lambda p=points: len(workers()) == 2 and p.is_dir(), timeout=120)
            children = me.children(recursive=True)  # the workers and any helper process
        finally:
            parent.send_signal(sig)
            parent.wait()
        _, alive = psutil.wait_procs(children, timeout=20)
        alive = [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        assert alive == [], (sig.name, alive)


# -- bounded work: sweep points are counted before they are built --------------------------
def _sweep_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text('base = "paper"\n' + body)
    return path


def test_sweep_max_points(tmp_path, capsys):
    """A grid of 1e8 points (or one range of 1e8 values) is refused at once, not built."""
    import time

    from pd_ilc.cli.main import main
    from pd_ilc.config.sweep import MAX_POINTS, load_sweep

    assert MAX_POINTS == 100_000
    ranges = "\n".join(
        f"{name} = {{ start = 0.001, stop = 1.0, num = 100 }}"
        for name in ("gain_scale", "noise_q_std", "noise_dq_std", "initial_error")
    )
    grid = _sweep_file(tmp_path, "[parameters]\n" + ranges + "\n")
    start = time.perf_counter()
    with pytest.raises(
        ConfigError,
        match=r"the sweep has 100,000,000 points \(100 x 100 x 100 x 100 values\), more than "
        r"the 100,000 .* allow more with --max-points N \(pd-ilc sweep\), max_points = N in "
        r"the sweep file's \[run\] table",
    ):
        load_sweep(grid)
    one = _sweep_file(
        tmp_path, "[parameters]\ngain_scale = { start = 1, stop = 2, num = 100000000 }\n"
    )
    with pytest.raises(ConfigError, match=r"'parameters\.gain_scale\.num': 100,000,000 values"):
        load_sweep(one)
    draws = _sweep_file(
        tmp_path, "[random]\nsamples = 100000000\ngain_scale = { uniform = [1.0, 2.0] }\n"
    )
    with pytest.raises(ConfigError, match=r"100,000,000 points \(1 values x 100000000 samples"):
        load_sweep(draws)
    assert time.perf_counter() - start < 10  # counted, not built
    out = tmp_path / "out"
    assert main(["sweep", str(grid), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pd-ilc sweep: error: ") and len(err.strip().splitlines()) == 1
    assert "--max-points N" in err and not out.exists()


def test_sweep_max_points_raised(tmp_path, capsys):
    """The limit is the caller's: --max-points N, [run] max_points = N, max_points=N."""
    from pd_ilc.cli.main import main
    from pd_ilc.config.sweep import Sweep, load_sweep

    three = "[parameters]\ngain_scale = [1.0, 1.5, 2.0]\n"
    path = _sweep_file(tmp_path, "[run]\nmax_points = 2\n" + three)
    with pytest.raises(ConfigError, match=r"line 3: 'run\.max_points': the sweep has 3 points"):
        load_sweep(path)
    assert load_sweep(path, max_points=3).n_points == 3  # the caller's limit wins
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--max-points", "2"]) == 2
    assert "the sweep has 3 points (3 values), more than the 2" in capsys.readouterr().err
    sweep = load_sweep(_sweep_file(tmp_path, three))
    assert sweep.n_points == len(sweep.points()) == 3
    with pytest.raises(ConfigError, match=r"the sweep has 3 points"):  # the API too
        Sweep(name="s", bases=sweep.bases, grid=sweep.grid, max_points=2)
    for bad in (0, True, "3"):
        with pytest.raises(ConfigError, match=r"max_points must be a positive integer"):
            load_sweep(path, max_points=bad)


def test_file_run_too_large(tmp_path):
    """trials x samples x joints is bounded (each under its own limit, not their product)."""
    from pd_ilc.config.sweep import load_sweep

    load = experiment(tmp_path, ROBOT_TOML + "[run]\ntrials = 100000\nduration = 1.0\n")
    with pytest.raises(
        ConfigError,
        match=r"line 4: 'run\.trials': 100000 trials x 1001 samples x 2 joints = 2e\+08 values, "
        r"more than the 1e\+08 a run keeps in memory \(about 10 GB for its histories\); use "
        r"fewer trials",
    ):
        load()
    big = _sweep_file(tmp_path, "[run]\ntrials = 90000\n[parameters]\ngain_scale = [1.0]\n")
    with pytest.raises(ConfigError, match=r"'run\.trials': each point: 90000 trials x "):
        load_sweep(big)


# -- logs of trials on a real arm, and their commands (pd-ilc learn, IlcSession) -------------
SESSION_TOML = ROBOT_TOML + (
    '[trajectory]\ntype = "paper"\n'
    "[run]\ntrials = 3\nduration = 0.2\ndt = 0.002\ntorque_limit = [300.0, 100.0]\n"
    '[controller]\nhold = "continuous"\n'
)


def _session(tmp_path: Path, text: str = SESSION_TOML, **options):
    from pd_ilc.session import IlcSession

    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "exp.toml").write_text(text)
    return IlcSession.start(tmp_path / "exp.toml", tmp_path / "session", **options)


def _log_rows(session, *, rate=500.0, jitter=2e-4, tau=1.0, seed=0, duration=None):
    """A plausible log of the pending trial: (t, q, dq, tau) at ``rate`` with jitter."""
    rng = np.random.default_rng(seed)
    end = session.experiment.settings.duration if duration is None else duration
    n = round(end * rate) + 1
    t = np.clip(np.arange(n) / rate + rng.uniform(-jitter, jitter, n), 0.0, end)
    q, dq, _ = paper_trajectory().evaluate(t)
    return t, q + 1e-3, dq, np.full((n, 2), float(tau))


def _write_log(session, path: Path, rows=None, *, trial=None, command=None, edit=None) -> Path:
    from pd_ilc.session.recorded import log_csv

    pending = session.command
    t, q, dq, tau = _log_rows(session) if rows is None else rows
    text = log_csv(
        t,
        q,
        dq,
        tau,
        session.experiment.robot.joint_names,
        trial=pending.trial if trial is None else trial,
        command=pending.sha256 if command is None else command,
    )
    lines = text.splitlines()
    if edit is not None:
        lines = edit(lines)
    path.write_text("\n".join(lines) + "\n")
    return path


def _set_cell(row: int, column: int, value: str):
    """An edit: cell ``column`` of data row ``row`` (line 5 + row) set to ``value``."""

    def edit(lines):
        cells = lines[4 + row].split(",")
        cells[column] = value
        lines[4 + row] = ",".join(cells)
        return lines

    return edit


def _refused(session, log: Path, error: type[Exception], match: str) -> None:
    """The log is refused with ``match``, and the folder is left byte for byte as it was."""
    folder = session.folder
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    with pytest.raises(error, match=match):
        session.record_log(log)
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


@pytest.fixture
def session(tmp_path):
    with _session(tmp_path) as s:
        yield s


def test_log_nan(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", edit=_set_cell(4, 1, "nan"))
    _refused(
        session,
        log,
        ConfigError,
        r"log\.csv, line 9, column 'q_joint1': 'nan' is not a finite number \(a sensor "
        r"dropout\?\); repair or drop the row",
    )


def test_log_not_a_number(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", edit=_set_cell(4, 6, "abc"))
    _refused(session, log, ConfigError, r"line 9, column 'tau_joint2': 'abc' is not a number")


def test_log_row_length(session, tmp_path):
    def edit(lines):
        lines[8] = ",".join(lines[8].split(",")[:-1])
        return lines

    log = _write_log(session, tmp_path / "log.csv", edit=edit)
    _refused(
        session, log, ConfigError, r"line 9: 6 values, expected 7 \(as in the header, line 4\)"
    )


def test_log_gap(session, tmp_path):
    t, q, dq, tau = _log_rows(session, jitter=0.0)
    keep = np.r_[0:10, 15 : t.size]  # 5 rows lost: a 12 ms gap
    rows = (t[keep], q[keep], dq[keep], tau[keep])
    log = _write_log(session, tmp_path / "log.csv", rows)
    _refused(
        session,
        log,
        ConfigError,
        r"log\.csv, line 14 to .*log\.csv, line 15: a gap of 12 ms \(t = 0\.018 to 0\.03 s\), "
        r"longer than 3 grid steps \(6 ms\); samples were lost: run the trial again",
    )


def _drop_columns(prefix_or_name: str, rename: str | None = None):
    def edit(lines):
        header = [c.strip() for c in lines[3].split(",")]
        if rename is not None:
            lines[3] = ", ".join(rename if c == prefix_or_name else c for c in header)
            return lines
        keep = [m for m, c in enumerate(header) if not c.endswith(prefix_or_name)]
        return lines[:3] + [",".join(line.split(",")[m] for m in keep) for line in lines[3:]]

    return edit


def test_log_missing_joint(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", edit=_drop_columns("_joint2"))
    _refused(
        session,
        log,
        ConfigError,
        r"the header has no column \['q_joint2', 'dq_joint2', 'tau_joint2'\]; the robot's "
        r"joints are \['joint1', 'joint2'\] and a log has exactly the columns t, q_joint1",
    )


def test_log_extra_joint(session, tmp_path):
    def edit(lines):
        lines[3] += ", q_joint3"
        return lines[:4] + [line + ",0.0" for line in lines[4:]]

    log = _write_log(session, tmp_path / "log.csv", edit=edit)
    _refused(session, log, ConfigError, r"the header has unknown column \['q_joint3'\]")


def test_log_misnamed_joint(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", edit=_drop_columns("q_joint2", "q_elbow"))
    _refused(
        session,
        log,
        ConfigError,
        r"the header has no column \['q_joint2'\] and unknown column \['q_elbow'\]",
    )


def test_log_joint_order(tmp_path):
    """Columns are taken by name: a log in another column order stores the same trial."""
    stored = []
    for name, order in (("a", None), ("b", [0, 6, 3, 2, 5, 1, 4])):
        with _session(tmp_path / name) as s:

            def edit(lines, order=order):
                if order is None:
                    return lines
                head = [c.strip() for c in lines[3].split(",")]
                out = [*lines[:3], ", ".join(head[m] for m in order)]
                return out + [",".join(x.split(",")[m] for m in order) for x in lines[4:]]

            stored.append(s.record_log(_write_log(s, tmp_path / f"{name}.csv", edit=edit)))
    np.testing.assert_array_equal(stored[0].result.q, stored[1].result.q)
    np.testing.assert_array_equal(stored[0].result.torque, stored[1].result.torque)


def test_log_time_backwards(session, tmp_path):
    t, q, dq, tau = _log_rows(session)
    t = t.copy()
    t[5] = t[4] - 1e-4
    log = _write_log(session, tmp_path / "log.csv", (t, q, dq, tau))
    _refused(
        session,
        log,
        ConfigError,
        r"log\.csv, line 10: t = \S+ s goes back from t = \S+ s of .*log\.csv, line 9; the "
        r"time column must increase",
    )


def test_log_time_duplicate(session, tmp_path):
    t, q, dq, tau = _log_rows(session)
    dup = np.r_[0:6, 5 : t.size]
    log = _write_log(session, tmp_path / "log.csv", (t[dup], q[dup], dq[dup], tau[dup]))
    _refused(session, log, ConfigError, r"line 11: t = \S+ s repeats t = \S+ s .*drop duplicated")


def test_log_too_short(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", _log_rows(session, duration=0.15))
    _refused(
        session,
        log,
        ConfigError,
        r"covers t = \S+ to 0\.14\d* s, but the trial runs from 0 to 0\.2 s \(allowed: 0\.5 ms "
        r"short at each end\); log the whole trial",
    )


def test_log_rate_too_low(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", _log_rows(session, rate=250.0, jitter=0.0))
    _refused(
        session,
        log,
        ConfigError,
        r"is sampled at 250 Hz \(median step 4 ms\), below the grid's 500 Hz \(dt = 2 ms\); "
        r"log at 500 Hz or faster",
    )
    t, q, dq, tau = _log_rows(session)
    log = _write_log(session, tmp_path / "ms.csv", (t * 1e3, q, dq, tau))
    _refused(session, log, ConfigError, r"\(is t in milliseconds\? give it in seconds\)")


def test_log_degrees(session, tmp_path):
    t, q, dq, tau = _log_rows(session)
    log = _write_log(session, tmp_path / "log.csv", (t, np.degrees(q), dq, tau))
    _refused(
        session,
        log,
        ConfigError,
        r"column q_joint1 looks like degrees: it is up to \S+ from the command's qd, but "
        r"within \S+ of it once multiplied by pi/180; log angles in rad",
    )


def test_log_other_trial(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", trial=1)
    _refused(
        session,
        log,
        ConfigError,
        r"is a log of trial 1, but the session waits for trial 0; run trial 0's command",
    )


def test_log_other_command(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", command="0" * 64)
    _refused(
        session,
        log,
        ConfigError,
        r"ran command 0000000000000000\.\.\., not trial 0's command \w{16}\.\.\. \(another "
        r"session, or a command written again\)",
    )


def test_log_no_header_lines(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv", edit=lambda lines: lines[3:])
    _refused(
        session,
        log,
        ConfigError,
        r"has no '# trial = j' line; run trial 0's command .* copy both lines into the log's",
    )


def test_log_unreadable(session, tmp_path):
    _refused(
        session,
        tmp_path / "missing.csv",
        ConfigError,
        r"cannot read the log .*missing\.csv: No such file or directory",
    )


def test_log_as_other_tools_write_it(session, tmp_path):
    """A UTF-8 byte-order mark (spreadsheets) and CRLF line endings: read as the plain log."""
    from pd_ilc.session.recorded import read_log

    plain = _write_log(session, tmp_path / "plain.csv")
    text = plain.read_text()
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode("utf-8"))
    names = session.experiment.robot.joint_names
    a, b = read_log(plain, names), read_log(path, names)
    assert (a.trial, a.command, a.lines) == (b.trial, b.command, b.lines)
    for name in ("t", "q", "dq", "tau"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert session.record_log(path).index == 0


def test_log_long_line(session, tmp_path):
    log = _write_log(session, tmp_path / "log.csv")
    lines = log.read_text().splitlines()
    lines[7] = lines[7] + "," + "1.0," * 1_000_000  # megabytes on one line
    log.write_text("\n".join(lines) + "\n")
    _refused(
        session,
        log,
        ConfigError,
        r"log\.csv, line 8: a line of 4,000,\d{3} characters, longer than the 65,536 a log row "
        r"takes \(t and q, dq, tau of each joint\); is this a log\?",
    )


def test_log_binary(session, tmp_path):
    png = tmp_path / "log.csv"
    png.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)))
    _refused(
        session,
        png,
        ConfigError,
        r"log\.csv, line 1: byte 0x89 is not UTF-8 text; a log is a CSV text file \(is this a "
        r"binary file",
    )
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"# pd-ilc log\n# trial = 0\nt,q\x00\n")
    _refused(session, nul, ConfigError, r"nul\.csv, line 3: a NUL byte; .* a binary file")


def test_log_empty(session, tmp_path):
    for content in (b"", b"\n\r\n  \n"):
        empty = tmp_path / "empty.csv"
        empty.write_bytes(content)
        _refused(
            session,
            empty,
            ConfigError,
            rf"empty\.csv, line 1: the log is empty \({len(content)} bytes\); a log holds the "
            r"command's '# trial = j'",
        )


def test_log_arrays(session):
    t, q, dq, tau = _log_rows(session)
    bad = q.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ConfigError, match=r"sample 5, joint 1: q is nan; a log holds finite"):
        session.record(t, bad, dq, tau)
    with pytest.raises(ConfigError, match=r"q has shape \(101, 3\), expected \(101, 2\)"):
        session.record(t, np.zeros((t.size, 3)), dq, tau)
    t2 = t.copy()
    t2[7] = t2[6]
    with pytest.raises(ConfigError, match=r"sample 7: t = \S+ s repeats t = \S+ s of sample 6"):
        session.record(t2, q, dq, tau)
    with pytest.raises(ConfigError, match=r"looks like degrees"):
        session.record(t, np.degrees(q), dq, tau)
    assert session.next_trial == 0


def test_log_session_complete(session, tmp_path):
    for j in range(3):
        session.record_log(_write_log(session, tmp_path / f"log{j}.csv"))
    assert session.complete
    with pytest.raises(
        ConfigError, match=r"is complete \(3 trials recorded\); start a new one for more trials"
    ):
        session.record(*_log_rows(session))


def test_command_torque_limit(session, tmp_path):
    rows = _log_rows(session)
    tau = np.column_stack([np.full(rows[0].size, 10.0), np.full(rows[0].size, 150.0)])
    log = _write_log(session, tmp_path / "log.csv", (*rows[:3], tau))
    _refused(
        session,
        log,
        ConfigError,
        r"trial 1's feedforward on joint 'joint2' is 150 N m at t = 0 s, beyond its torque "
        r"limit 100 N m; nothing was written",
    )
    assert session.next_trial == 0


def test_command_torque_rate(session, tmp_path):
    t, q, dq, _ = _log_rows(session, jitter=0.0)
    # the default bound: -300 to 300 N m in 10 ms = 60000 N m/s; 150 N m in 2 ms is 75000
    np.testing.assert_allclose(session.settings.max_torque_rate, [60000.0, 20000.0])
    tau2 = np.column_stack([np.where(t > 0.1, 150.0, 0.0), np.zeros(t.size)])
    log = _write_log(session, tmp_path / "log.csv", (t, q, dq, tau2))
    _refused(
        session,
        log,
        ConfigError,
        r"trial 1's feedforward on joint 'joint1' changes at 75000 N m/s between t = 0\.1 and "
        r"0\.102 s, beyond the bound 60000 N m/s; nothing was written",
    )


def test_command_first_step(session, tmp_path):
    t, q, dq, _ = _log_rows(session, jitter=0.0)
    # replayed, 150 N m from t = 0 on: a step of 150 N m from zero in 2 ms, 75000 N m/s
    tau = np.column_stack([np.full(t.size, 150.0), np.zeros(t.size)])
    log = _write_log(session, tmp_path / "log.csv", (t, q, dq, tau))
    _refused(
        session,
        log,
        ConfigError,
        r"trial 1's feedforward on joint 'joint1' starts at 150 N m at t = 0 s, from zero "
        r"before the trial \(the robot adds none then\): 75000 N m/s over the first 0\.002 s, "
        r"beyond the bound 60000 N m/s; nothing was written",
    )


def test_session_rate_unreachable(tmp_path):
    # joint1 needs 5.87 N m at least over the 0.2 s: from zero, 29.06 N m/s reach it somewhere
    with pytest.raises(
        ConfigError,
        match=r"no command meets the rate bound on joint 'joint1': the feedforward starts from "
        r"zero \(nothing is added before the trial\), and at 20 N m/s it stays below the "
        r"torque the motion needs at every time of the trial .* it needs at least 29\.06 N m/s, "
        r"20 N m/s given \(a bound in N m/s\); nothing was written",
    ):
        _session(tmp_path, max_torque_rate=[20.0, 1000.0])
    assert not (tmp_path / "session").exists()


def test_command_clip(tmp_path):
    text = SESSION_TOML + "[session]\nclip = true\n"
    from pd_ilc.session import read_session_table

    (tmp_path / "t.toml").write_text(text)
    assert read_session_table(tmp_path / "t.toml") == {"clip": True}
    with _session(tmp_path, clip=True) as s:
        rows = _log_rows(s)
        tau = np.column_stack([np.full(rows[0].size, 10.0), np.full(rows[0].size, 150.0)])
        s.record(*rows[:3], tau)
        command = s.command
        assert np.abs(command.feedforward[:, 1]).max() == pytest.approx(100.0, abs=1e-9)
        # 150 N m from t = 0 on: on the limit, 100 N m, after a ramp from zero at 40 N m
        # per step (20000 N m/s): 40, 80, then 100 N m
        np.testing.assert_allclose(command.feedforward[:3, 1], [40.0, 80.0, 100.0], atol=1e-9)
        assert command.clipped.startswith("joint2 projected by up to 110 N m")
        assert "99 samples on the limit, 2 steps on the rate bound" in command.clipped
        assert command.projection["at_limit"] == [0, 99]
        csv_text = s.command_file("csv").read_text()
        assert f"# clipped = {json.dumps(command.clipped)}" in csv_text


def test_command_altered(session):
    from pd_ilc.session.commands import read_command

    path = session.command_file("csv")
    text = path.read_text().splitlines()
    cells = text[-1].split(",")
    cells[-1] = "1.0"
    text[-1] = ",".join(cells)
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ConfigError, match=r"does not match its checksum .*: it was altered; use"):
        read_command(path)


def test_session_no_torque_limit(tmp_path):
    text = PAPER_URDF.replace('effort="5000"', 'effort="0"')
    urdf(tmp_path, text)
    toml = '[robot]\nsource = "arm.urdf"\n[trajectory]\ntype = "paper"\n[run]\nduration = 0.2\n'
    with pytest.raises(
        ConfigError,
        match=r"a session on a real arm needs torque limits: joints \['joint1', 'joint2'\] .* "
        r"have no positive effort limit in the URDF",
    ):
        _session(tmp_path, toml)
    assert not (tmp_path / "session").exists()


def test_session_no_controller(tmp_path):
    with pytest.raises(
        ConfigError,
        match=r"has no \[controller\] table, and a real arm runs its PD as a sampled controller: "
        r'add the robot\'s, e\.g\. \[controller\] frequency = 1000\.0, hold = "zoh", delay = 1',
    ) as info:
        _session(tmp_path, SESSION_TOML.replace('[controller]\nhold = "continuous"\n', ""))
    assert info.value.name == "controller"
    assert not (tmp_path / "session").exists()


def _diverging_log(session, tmp_path: Path) -> Path:
    """A log that runs away from qd (2.2 rad at 0.2 s)."""
    t, q, dq, tau = _log_rows(session, jitter=0.0)
    q = q + 1e-4 * np.exp(50.0 * t)[:, None]
    return _write_log(session, tmp_path / "log.csv", (t, q, dq, tau))


def test_log_diverged(session, tmp_path):
    from pd_ilc.errors import DivergedTrialError, DivergenceError

    with pytest.raises(
        DivergedTrialError,
        match=r"trial 0 diverged on the arm: \|qd - q\| on joint 'joint1' passed max_error = "
        r"1\.257 at t = .* no command is written until the settings change: lower the gains",
    ) as info:
        session.record_log(_diverging_log(session, tmp_path))
    assert isinstance(info.value, DivergenceError) and info.value.cause == "control"
    assert (session.folder / "diverged" / "trial_0000_0.json").is_file()
    assert session.stopped["reason"] == "max_error"


def test_log_session_stopped(session, tmp_path):
    from pd_ilc.errors import DivergedTrialError

    log = _diverging_log(session, tmp_path)
    with pytest.raises(DivergedTrialError):
        session.record_log(log)
    for call in (lambda: session.record_log(log), session.command_file):
        with pytest.raises(
            ConfigError, match=r"is stopped: trial 0 diverged .* until the settings change"
        ):
            call()


def test_command_unstable_gains(tmp_path):
    from pd_ilc.errors import UnstableGainsError

    # The paper's arm, Kp0 = Kd0 = 210 at 500 Hz with a tick of delay: beta(1) = 2 fails.
    text = SESSION_TOML.replace('hold = "continuous"', "frequency = 500.0\ndelay = 1")
    with _session(tmp_path, text + "[[case]]\nkp0 = 210.0\nkd0 = 210.0\n") as session:
        t, q, dq, tau = _log_rows(session, jitter=0.0)
        before = {p: p.read_bytes() for p in session.folder.rglob("*") if p.is_file()}
        with pytest.raises(
            UnstableGainsError,
            match=r"trial 1's gains \(beta = 2\) fail the sampled loop's stability check "
            r"\(500 Hz, zoh, a delay of 1 tick\): .* the mode that grows moves joint\d 1, .*; the "
            r"largest stable beta for these base gains is 1\.6\d+ .* nothing was written: record "
            r"trial 0's log again with a cap from trial 1 on \(record_log\(LOG, beta_max=1\.6",
        ):
            session.record(t, q, dq, tau)
        assert {p: p.read_bytes() for p in session.folder.rglob("*") if p.is_file()} == before


def test_session_experiment_changed(tmp_path):
    from pd_ilc.session import IlcSession

    _session(tmp_path).close()
    (tmp_path / "exp.toml").write_text(SESSION_TOML.replace("trials = 3", "trials = 4"))
    with pytest.raises(
        ConfigError, match=r"holds a run of other inputs \(they differ in \[.*'experiment_sha256'"
    ):
        IlcSession.open(tmp_path / "session")


def test_session_locked(session):
    from pd_ilc.session import IlcSession

    with pytest.raises(ConfigError, match=r"is already open in this process; close\(\) it"):
        IlcSession.open(session.folder)


# -- engines: [plant] engine and pd_ilc.MujocoPlant ----------------------------------------


def test_mujoco_missing(refused, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "mujoco", None)
    refused(
        experiment_call(ENGINE_TOML + 'engine = "mujoco"\n'),
        ConfigError,
        r"'plant\.engine': the Python package 'mujoco', needed by the MuJoCo plant, is "
        r"not installed: pip install \"pd-ilc\[mujoco\]\"",
    )


def test_mujoco_edited_plant(robot):
    from pd_ilc.model.plant_changes import with_payload

    heavy = with_payload(robot, 2.0, "tool")
    with pytest.raises(
        RobotModelError, match=r"is not the robot's.*with_payload.*not in that file"
    ):
        _ = pd_ilc.MujocoPlant(heavy).compiled


@pytest.mark.parametrize(
    ROW,
    [
        pytest.param(
            lambda p, r: pd_ilc.MujocoPlant(r, integrator="rk4"),
            ConfigError,
            r"integrator must be one of MuJoCo's",
            id="integrator",
        ),
        pytest.param(
            lambda p, r: pd_ilc.MujocoPlant(r, substeps=0),
            ConfigError,
            r"substeps must be a positive integer",
            id="substeps",
        ),
        pytest.param(
            experiment_call(ENGINE_TOML + 'engine = "mujoco"\nmujoco = { substeps = 0 }\n'),
            ConfigError,
            r"'plant\.mujoco\.substeps': .*substeps must be",
            id="file",
        ),
    ],
)
def test_mujoco_settings(call, error, message, refused):
    refused(call, error, message)


def test_mujoco_grid(robot):
    with pytest.raises(ConfigError, match=r"uniform grid"):
        pd_ilc.MujocoPlant(robot).run(np.array([0.0, 1e-3, 3e-3]), [])


# -- what a run, a sweep and the viewer report ---------------------------------------------


def test_torque_limit_saturated(tmp_path, capsys):
    from pd_ilc.cli.main import main

    path = tmp_path / "sat.toml"
    limits = run_table(trials=2, duration=0.5, torque_limit=[5.0, 2000.0])
    path.write_text(
        ROBOT_TOML + SATURATING_MOVE + limits + case_table("switched"), encoding="utf-8"
    )
    assert main(["run", str(path), "--no-figures"]) == 0  # valid: it runs, and says so
    assert re.search(
        r"warning: switched: joint joint1 is at its torque limit \(5 N m\) for \d+% of trial "
        r"\d \(trials over 50%: 0, 1\); the arm cannot follow the trajectory with this limit",
        capsys.readouterr().err,
    )


def test_sweep_all_failed(tmp_path, capsys):
    from pd_ilc.cli.main import main

    path = tmp_path / "s.toml"
    path.write_text(
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.2\n[parameters]\ngain_scale = [-1.0]\n',
        encoding="utf-8",
    )
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--no-figures"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert re.search(r"pd-ilc sweep: error: all 1 points failed \(the first: ConfigError", err)


@pytest.mark.parametrize(
    ("module", "options"), [("pandas", []), ("distributed", ["--backend", "dask"])]
)
def test_sweep_extra_missing(tmp_path, capsys, monkeypatch, module, options):
    from pd_ilc.cli.main import main

    path = tmp_path / "s.toml"
    path.write_text(
        'base = "paper"\n[run]\ntrials = 2\nduration = 0.2\n[parameters]\ngain_scale = [1.0]\n',
        encoding="utf-8",
    )
    monkeypatch.setitem(sys.modules, module, None)
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--no-figures", *options]) == 2
    needed_by = "sweeps" if module == "pandas" else "the dask sweep backend"
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"pd-ilc sweep: error: the Python package {module!r}, needed by {needed_by}, is not "
        f'installed: pip install "pd-ilc[sweep]" (or pip install {module})'
    )
    assert not list(out.glob("points/*.json"))  # refused before any point ran


def test_export_html_no_case(tmp_path, capsys):
    from pd_ilc.cli.main import main

    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["export-html", str(out), str(tmp_path / "p.html"), "--case", "nope"]) == 2
    assert capsys.readouterr().err == (
        f"pd-ilc export-html: error: {out} has no case 'nope'; its cases: switched, fixed; "
        "choose one with --case\n"
    )


# -- write faults: a full disk, a file-size limit, a read-only folder (StorageError) -------
UR5 = ROOT / "examples" / "ur5.toml"
_SHORT_RUN = ROBOT_TOML + (
    '[trajectory]\ntype = "paper"\n[run]\ntrials = 3\nduration = 0.2\n'
    '[[case]]\nname = "switched"\nlaw = "switched"\n'
)


@pytest.fixture(scope="module")
def ur5_uninterrupted():
    from pd_ilc.runs import run_experiment

    return run_experiment(load_experiment(UR5)).histories


def _file_size_limit(limit: int) -> Callable[[], None]:
    """A subprocess's set-up: at most ``limit`` bytes per file, and EFBIG instead of SIGXFSZ."""
    import resource
    import signal

    def setup() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails; the process lives
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return setup


def _pd_ilc(*words: str, **options):
    import subprocess
    import sys

    command = [sys.executable, "-m", "pd_ilc.cli", *words]
    return subprocess.run(command, capture_output=True, text=True, timeout=600, **options)


def _assert_resumable(out: Path) -> None:
    """The folder a write fault stopped: its manifest verifies, no temporary is in sight."""
    from pd_ilc.results import ResultWriter

    ResultWriter.open(out).release()  # every listed file is verified
    assert not list(out.rglob(".*.tmp"))


def test_storage_file_size_limit(tmp_path, ur5_uninterrupted):
    """``ulimit -f``: the history exceeds it; the message names it; --resume completes."""
    from pd_ilc.results import load_results
    from tests.results.test_store import assert_histories_identical

    out = tmp_path / "out"
    words = ("run", str(UR5), "--out", str(out), "--no-figures")
    proc = _pd_ilc(*words, preexec_fn=_file_size_limit(4_000_000))
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert re.fullmatch(
        r"pd-ilc run: error: cannot write .*/out/ur5\.npz \(File too large\): the file would "
        r"exceed this process's file-size limit of 4\.0 MB \(4000000 bytes\); it needs "
        r"9\.\d MB \(\d+ bytes\); raise the limit \(ulimit -f unlimited\), then continue with "
        r"`pd-ilc run EXPERIMENT\.toml --out .*/out --resume` \(run_stored\(\.\.\., "
        r"resume=True\)\): the folder keeps every complete trial",
        proc.stderr.strip().splitlines()[-1],
    ), proc.stderr
    _assert_resumable(out)
    resumed = _pd_ilc(*words, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert_histories_identical(load_results(out)["ur5"], ur5_uninterrupted["ur5"])


# A three-trial run writes 13 files (manifest updates included): a full disk at each.
@pytest.mark.parametrize("whole", range(13))
def test_storage_disk_full(tmp_path, monkeypatch, capsys, whole):
    """ENOSPC at any write of a run: the error names the file; --resume completes it."""
    from pd_ilc.cli.main import main
    from pd_ilc.results import load_results
    from pd_ilc.runs import run_experiment
    from tests._faults import fill_disk_after
    from tests.results.test_store import assert_histories_identical

    path, out = tmp_path / "exp.toml", tmp_path / "out"
    path.write_text(_SHORT_RUN)
    with monkeypatch.context() as m:
        fill_disk_after(m, files=whole)
        assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert re.search(
        r"^pd-ilc run: error: cannot write .*/out/\S+ \(No space left on device\): the disk is "
        r"full; it needs [^;]*bytes\)?, .* free there; free space there, then continue with "
        r"`pd-ilc run EXPERIMENT.toml --out .*/out --resume`",
        err,
        re.M,
    ), err
    if (out / "manifest.json").exists():
        _assert_resumable(out)
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--resume"]) == 0
    uninterrupted = run_experiment(load_experiment(path)).histories["switched"]
    assert_histories_identical(load_results(out)["switched"], uninterrupted)


@pytest.fixture
def tmpfs(tmp_path):
    """A small tmpfs mounted in ``tmp_path`` (skipped where this process may not mount)."""
    import shutil
    import subprocess

    mount = tmp_path / "mnt"
    mount.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command: a full or read-only file system cannot be made here")
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({made.stderr.strip() or 'not permitted'})")

    def remount(options: str) -> None:
        subprocess.run(["mount", "-o", f"remount,{options}", str(mount)], check=True)

    try:
        yield mount, remount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def test_storage_read_only(tmpfs, ur5_uninterrupted):
    """A real full disk (2 MiB tmpfs), then read-only: --resume refused by name, then completes."""
    from pd_ilc.errors import StorageError
    from pd_ilc.results import load_results, read_trials, run_stored
    from tests.results.test_store import assert_histories_identical

    mount, remount = tmpfs
    out = mount / "out"
    words = ("run", str(UR5), "--out", str(out), "--no-figures")
    full = _pd_ilc(*words)
    assert full.returncode == 2, full.stderr
    assert "Traceback" not in full.stderr
    assert re.search(
        r"error: cannot write .*/out/trials/ur5/trial_0001\.npz \(No space left on device\): "
        r"the disk is full; it needs 1\.5 MB \(\d+ bytes\), .* free there; free space there, "
        r"then continue with `pd-ilc run",
        full.stderr,
    ), full.stderr
    assert [r.index for r in read_trials(out, "ur5")] == [0]
    remount("ro")
    refused = _pd_ilc(*words, "--resume")  # --out is probed before anything runs
    assert refused.returncode == 2, refused.stderr
    assert re.fullmatch(
        r"pd-ilc run: error: --out '.*/out': cannot write in '.*/out' \(Read-only file "
        r"system\); remount it read-write or choose a folder where you can write\n",
        refused.stderr,
    ), refused.stderr
    with pytest.raises(StorageError) as info:  # the library, at the write itself
        run_stored(load_experiment(UR5), out, resume=True)
    assert re.fullmatch(
        r"cannot write .*/out/trials/ur5/trial_0001\.npz \(Read-only file system\): its "
        r"file system is read-only; remount it read-write, then continue with `pd-ilc run "
        r"EXPERIMENT\.toml --out .*/out --resume` \(run_stored\(\.\.\., resume=True\)\): "
        r"the folder keeps every complete trial",
        str(info.value),
    ), str(info.value)
    assert [r.index for r in read_trials(out, "ur5")] == [0]
    remount("rw,size=64m")
    resumed = _pd_ilc(*words, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert_histories_identical(load_results(out)["ur5"], ur5_uninterrupted["ur5"])


def test_storage_every_writer(tmp_path, monkeypatch):
    """Sessions, sweeps, figures, pages and History.save: a full disk is a StorageError."""
    from pd_ilc.errors import StorageError
    from pd_ilc.results import finish_run, run_stored, run_sweep
    from pd_ilc.session import IlcSession
    from tests._faults import fill_disk_after

    # A session: the log is not stored; reopening the session, it is recorded again.
    session = _session(tmp_path / "s")
    log = _write_log(session, tmp_path / "log.csv")
    with monkeypatch.context() as m, pytest.raises(StorageError) as info:
        fill_disk_after(m, files=2)  # the trial and the manifest: the next command fails
        session.record_log(log)
    session.close()
    assert re.search(
        r"cannot write .*/session/commands/trial_0001\.npz \(No space left on device\).*; "
        r"free space there, then continue with `pd-ilc learn .*/session` \(IlcSession\.open\): "
        r"the session keeps every stored trial and writes the pending command",
        str(info.value),
    ), str(info.value)
    with IlcSession.open(tmp_path / "s" / "session") as again:
        assert again.next_trial == 1 and again.command.trial == 1  # the command written now
        again.record_log(_write_log(again, tmp_path / "log1.csv"))
        assert again.next_trial == 2

    # A sweep: the finished points are kept; --resume runs the rest.
    sweep = _sweep_file(
        tmp_path, "[run]\ntrials = 2\nduration = 0.1\n[parameters]\ngain_scale = [1.0, 1.5]\n"
    )
    out = tmp_path / "sweep"
    with monkeypatch.context() as m, pytest.raises(StorageError) as info:
        fill_disk_after(m, files=3)  # manifest, sweep.json, manifest; the first point fails
        run_sweep(sweep, out)
    assert re.search(
        r"cannot write .*/sweep/points/000000\.json .*; free space there, then continue with "
        r"`pd-ilc sweep SWEEP\.toml --out .*/sweep --resume`: the folder keeps every finished "
        r"point",
        str(info.value),
    ), str(info.value)
    table = run_sweep(sweep, out, resume=True)
    assert table["max_abs_error"].tolist() == run_sweep(sweep)["max_abs_error"].tolist()

    # Figures: named as they are called in the folder (not the hidden one they are made in).
    path = tmp_path / "exp.toml"
    path.write_text(_SHORT_RUN)
    store, result = run_stored(load_experiment(path), tmp_path / "run")
    from pd_ilc.plots import save_experiment_figures

    with monkeypatch.context() as m, pytest.raises(StorageError) as info:
        fill_disk_after(m)
        finish_run(store, result, figures=lambda d: save_experiment_figures(result, d))
    assert re.match(
        rf"cannot write {re.escape(str((tmp_path / 'run').resolve()))}/switched_\w+\.png "
        r"\(No space left on device\)",
        str(info.value),
    ), str(info.value)
    assert not list((tmp_path / "run").glob("*.png")) and not list(tmp_path.rglob(".files.*"))
    history = result.histories["switched"]

    # A learning page and a history saved by hand.
    from pd_ilc.viewer import export_html

    for write, target in (
        (lambda: export_html(history, tmp_path / "page.html"), tmp_path / "page.html"),
        (lambda: history.save(tmp_path / "h" / "switched"), tmp_path / "h" / "switched.npz"),
    ):
        with monkeypatch.context() as m, pytest.raises(StorageError) as info:
            fill_disk_after(m)
            write()
        assert str(info.value).startswith(f"cannot write {target} (No space left on device)")
        assert str(info.value).endswith("; free space there, then write it again")
        assert not target.exists()


# -- wrong types at the public entry points (tests/test_wrong_types.py drives them all) ----
def test_api_wrong_type(robot):
    """None, a string, a function where a robot, trajectory, law, plant or path goes."""
    from pd_ilc.errors import ArgumentTypeError
    from pd_ilc.ilc.loop import run_ilc

    law, trajectory = SwitchedPDLaw(210.0, 210.0), paper_trajectory()
    calls = [
        (
            lambda: run_ilc(None, trajectory, law),
            r"^robot must be a RobotModel, e\.g\. pd_ilc\.load_robot\('paper'\), got None "
            r"\(NoneType\)$",
        ),
        (
            lambda: run_ilc(robot, "paper", law),
            r"^trajectory must be a trajectory \(with \.nv and \.evaluate\(t\)\), e\.g\. "
            r"pd_ilc\.paper_trajectory\(\) .*, got 'paper' \(str\)$",
        ),
        (
            lambda: run_ilc(robot, paper_trajectory, law),
            r"^trajectory must be .*, got the function paper_trajectory$",
        ),
        (
            lambda: run_ilc(robot, trajectory, SwitchedPDLaw),
            r"^law must be a learning law, .*, got the class SwitchedPDLaw \(an instance is "
            r"needed: SwitchedPDLaw\(\.\.\.\)\)$",
        ),
        (
            lambda: run_ilc(robot, trajectory, law, plant="ur5"),
            r"^plant must be a RobotModel, a Plant or a function of the trial index",
        ),
        (
            lambda: pd_ilc.load_experiment(None),
            r"^path must be a path \(a str or a pathlib\.Path\), e\.g\. 'results/run1', got "
            r"None \(NoneType\)$",
        ),
        (
            lambda: pd_ilc.simulate_batch(robot, trajectory, [object()], t=T),
            r"^specs\[0\] must be a TrialSpec, got <object object at .*> \(object\)$",
        ),
    ]
    for call, message in calls:
        with pytest.raises(ArgumentTypeError, match=message) as info:
            call()
        assert isinstance(info.value, TypeError) and isinstance(info.value, ConfigError)


def test_api_unknown_metric(robot):
    from pd_ilc.errors import UnknownNameError

    history = pd_ilc.run_ilc(
        robot, paper_trajectory(), SwitchedPDLaw(210.0, 210.0), n_trials=1, duration=0.05
    )
    with pytest.raises(
        UnknownNameError,
        match=r"^unknown metric 'max_error' \(did you mean 'max_abs_error'\?\); choose from "
        r"\['max_abs_error', 'max_abs_velocity_error', 'rms_error'\]$",
    ) as info:
        history.metric("max_error")
    assert isinstance(info.value, KeyError) and info.value.choices[0] == "max_abs_error"


def test_api_history_folder(tmp_path):
    """``History.load(".")`` (or a result folder): the stem to give, and load_results."""
    from pd_ilc.ilc.history import History

    with pytest.raises(ConfigError, match=r"^History\.load\('\.'\): '\.' is a folder"):
        History.load(".")
    (tmp_path / "manifest.json").write_text("{}")
    with pytest.raises(
        ConfigError,
        match=r"give the stem, e\.g\. '.*/switched'; '.*' is a result folder: "
        r"read it with load_results\('.*'\)$",
    ):
        History.load(tmp_path)


def test_api_scale_not_a_number(robot, tmp_path, capsys):
    """A string where a factor goes: in scale_inertias, and in a file's [plant] scale."""
    from pd_ilc.cli.main import main
    from pd_ilc.errors import ArgumentTypeError
    from pd_ilc.model.plant_changes import scale_inertias

    with pytest.raises(
        ArgumentTypeError,
        match=r"^the scale of joint 'joint1''s body must be a number, got 'x' \(str\)$",
    ):
        scale_inertias(robot, "x")
    path = tmp_path / "exp.toml"
    path.write_text(_SHORT_RUN + '[plant]\nscale = { joint1 = "x" }\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert re.search(
        r"^pd-ilc run: error: .*exp\.toml, line 12: 'plant\.scale\.joint1': expected a number "
        r"\(a factor > 0\), got 'x'$",
        err,
        re.M,
    ), err


# -- plant changes scheduled for a trial the run never reaches ------------------------------
def test_schedule_after_last_trial(robot, tmp_path):
    from pd_ilc.config.sweep import load_sweep
    from pd_ilc.model.plant_changes import PayloadSchedule

    path = tmp_path / "exp.toml"
    path.write_text(
        _SHORT_RUN + '[plant]\nschedule = { frame = "tool", changes = [{ trial = 99, '
        "mass = 2.0 }] }\n"
    )
    with pytest.raises(
        ConfigError,
        match=r"exp\.toml, line 12: 'plant\.schedule\.changes': a change at trial 99, but the "
        r"run has 3 trials \(\[run\] trials = 3: 0 \.\. 2\), so it would never happen; "
        r"schedule it within 0 \.\. 2, or run more trials$",
    ):
        load_experiment(path)
    with pytest.raises(
        ConfigError,
        match=r"^the payload schedule changes the plant at trial 99, but the run has 6 trials "
        r"\(0 \.\. 5\)",
    ):
        pd_ilc.run_ilc(
            robot,
            paper_trajectory(),
            SwitchedPDLaw(210.0, 210.0),
            plant=PayloadSchedule(robot, "tool", {99: 2.0}),
        )
    sweep = _sweep_file(
        tmp_path,
        '[run]\ntrials = 4\n[payload]\nframe = "tool"\nfrom_trial = 4\n'
        "[parameters]\npayload_mass = [1.0]\n",
    )
    with pytest.raises(
        ConfigError,
        match=r"line 6: 'payload\.from_trial': trial 4, but each point of base 'base' runs 4 "
        r"trials \(0 \.\. 3\), so the payload would never be carried; use from_trial <= 3",
    ):
        load_sweep(sweep)


# -- pd-ilc run and pd-ilc learn under every fault above: an error line, no traceback ------
_FAULT_WRAPPER = """\
import errno, os, sys
import pytest
from tests._faults import fill_disk_after
fault = sys.argv[1]
patch = pytest.MonkeyPatch()
if fault.startswith("files:"):
    fill_disk_after(patch, files=int(fault[6:]))
elif fault == "savefig":
    import matplotlib.figure
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    patch.setattr(matplotlib.figure.Figure, "savefig", full)
from pd_ilc.cli.main import main
raise SystemExit(main(sys.argv[2:]))
"""


def _cli_faults() -> list[tuple[str, str, int, str]]:
    """(id, fault, exit status, the error's regex); the words are built in the test."""
    return [
        ("run-file-size-limit", "limit", 2, r"\(File too large\): the file would exceed"),
        ("run-disk-full", "files:3", 2, r"\(No space left on device\): the disk is full"),
        ("run-disk-full-figures", "savefig", 2, r"switched_\w+\.png \(No space left on device\)"),
        ("run-no-permission", "setpriv", 2, r"cannot write in .* \(Permission denied\)"),
        ("run-experiment-unreadable", "setpriv", 2, r"cannot read experiment file .*: Permission"),
        ("run-experiment-folder", "", 2, r"cannot read experiment file .*: Is a directory"),
        ("run-plant-scale-string", "", 2, r"'plant\.scale\.joint1': expected a number"),
        ("run-schedule-late", "", 2, r"a change at trial 99, but the run has 3 trials"),
        ("learn-start-disk-full", "files:0", 2, r"manifest\.json \(No space left on device\)"),
        ("learn-record-disk-full", "files:1", 2, r"\(No space left on device\).*pd-ilc learn "),
        ("learn-record-long-line", "", 2, r"a line of [\d,]+ characters, longer than"),
        ("learn-record-binary", "", 2, r"line 1: byte 0x89 is not UTF-8 text"),
        ("learn-record-empty", "", 2, r"line 1: the log is empty \(0 bytes\)"),
        ("learn-record-missing", "", 2, r"cannot read the log .*: No such file or directory"),
        # a folder is a ROS 2 bag (an empty one is not)
        ("learn-record-folder", "", 2, r"is not a readable rosbag2 bag \(.*\); give the bag's"),
        ("learn-record-bom-crlf", "", 0, r"^$"),
    ]


@pytest.mark.parametrize(
    ("fault", "status", "message"),
    [c[1:] for c in _cli_faults()],
    ids=[c[0] for c in _cli_faults()],
)
def test_cli_no_traceback(request, tmp_path_factory, fault, status, message):
    """Each fault, through the real command line: exit status 2 and one error line."""
    import shutil
    import tempfile

    if fault != "setpriv":
        cwd = tmp_path_factory.mktemp("cli")
        _cli_under_fault(request.node.callspec.id, cwd, fault, status, message)
        return
    # A folder outside pytest's 0700 ones: the process without capabilities must reach it.
    base = Path(tempfile.mkdtemp(prefix="pd-ilc-faults-"))
    try:
        base.chmod(0o755)
        _cli_under_fault(request.node.callspec.id, base, fault, status, message)
    finally:
        shutil.rmtree(base)


def _cli_under_fault(case: str, tmp_path: Path, fault: str, status: int, message: str) -> None:
    import os
    import shutil
    import subprocess
    import sys

    (tmp_path / "exp.toml").write_text(_SHORT_RUN)
    words: list[str] = ["run", str(tmp_path / "exp.toml"), "--out", str(tmp_path / "out")]
    if case == "run-no-permission":
        (tmp_path / "ro").mkdir(mode=0o555)
        words[3] = str(tmp_path / "ro" / "out")
    elif case == "run-experiment-unreadable":
        (tmp_path / "exp.toml").chmod(0)
    elif case == "run-experiment-folder":
        words[1] = str(tmp_path)
    elif case == "run-plant-scale-string":
        (tmp_path / "exp.toml").write_text(_SHORT_RUN + '[plant]\nscale = { joint1 = "x" }\n')
    elif case == "run-schedule-late":
        (tmp_path / "exp.toml").write_text(
            _SHORT_RUN + '[plant]\nschedule = { frame = "tool", changes = [{ trial = 99, '
            "mass = 1.0 }] }\n"
        )
    elif case.startswith("learn-"):
        (tmp_path / "exp.toml").write_text(SESSION_TOML)
        words = ["learn", str(tmp_path / "exp.toml"), "--out", str(tmp_path / "session")]
        if case.startswith("learn-record"):
            with _session(tmp_path) as session:
                log = _write_log(session, tmp_path / "log.csv")
            text = log.read_text()
            if case == "learn-record-long-line":
                log.write_text(text + "1.0," * 500_000 + "\n")
            elif case == "learn-record-binary":
                log.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
            elif case == "learn-record-empty":
                log.write_bytes(b"")
            elif case == "learn-record-missing":
                log.unlink()
            elif case == "learn-record-folder":
                log.unlink()
                log.mkdir()
            elif case == "learn-record-bom-crlf":
                log.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
            words = ["learn", str(tmp_path / "session"), "--record", str(log), "--no-figures"]
    command = [sys.executable, "-c", _FAULT_WRAPPER, fault, *words]
    options: dict = {}
    if fault == "limit":
        options["preexec_fn"] = _file_size_limit(10_000)  # below a trial file's 24 kB
    if fault == "setpriv" and os.geteuid() == 0:  # root without capabilities obeys modes
        if shutil.which("setpriv") is None:
            pytest.skip("as root this case needs setpriv to drop the override of modes")
        command = ["setpriv", "--bounding-set=-all", "--inh-caps=-all", "--", *command]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run(
        command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, **options
    )
    assert "Traceback" not in proc.stdout + proc.stderr, proc.stderr
    assert proc.returncode == status, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error:" in line]
    if status == 0:
        assert errors == [], proc.stderr
        return
    assert len(errors) == 1, proc.stderr
    assert re.match(r"^pd-ilc (run|learn): error: ", errors[0]), errors[0]
    assert re.search(message, errors[0]), errors[0]


# -- identification ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def recorded(robot):
    """One 1 s trial of the paper's arm (its PD, no feedforward)."""
    return simulate_trial(robot, paper_trajectory(), t=time_grid(1.0, 1e-3), kp=210.0, kd=210.0)


def test_identify_unknown_frame(robot, recorded, refused):
    from pd_ilc.ilc.identification import IdentificationSet, identify

    refused(
        lambda p, r: identify(r, recorded, IdentificationSet(payload="tool9")),
        RobotModelError,
        r"robot paper has no frame 'tool9'; its links \(body frames\) are .*'link2'.*its joints",
    )


def test_identify_rank_deficient(robot, recorded, refused):
    from pd_ilc.errors import IdentificationError
    from pd_ilc.ilc.identification import IdentificationSet, identify

    error = refused(
        lambda p, r: identify(r, recorded, IdentificationSet(links=("link1",))),
        IdentificationError,
        r"the trials cannot identify \['link1\.m', .*\]: they do not act on any joint torque",
    )
    assert "link1.Izz" in error.parameters and "link1.Iyy" not in error.parameters
    refused(
        lambda p, r: identify(r, recorded, IdentificationSet(payload="tool", links=("link2",))),
        IdentificationError,
        r"payload 'tool' and link 'link2' are on the same body .*\(rank-deficient\)",
    )


def test_identify_too_few_samples(robot, recorded, refused):
    from pd_ilc.errors import IdentificationError
    from pd_ilc.ilc.identification import identify

    def cut(n):
        fields = ("t", "q", "dq", "e", "de", "torque")
        return dataclasses.replace(recorded, **{f: getattr(recorded, f)[:n] for f in fields})

    refused(
        lambda p, r: identify(r, cut(40), IdentificationSet(friction=True)),
        IdentificationError,
        r"trial 0 has 40 samples; at 40 Hz the differentiator's window is 27 samples",
    )
    refused(
        lambda p, r: identify(r, cut(250), IdentificationSet(payload="tool", friction=True)),
        IdentificationError,
        r"too few samples: the trials give .* equations for 14 parameters",
    )


def test_identify_diverged_trial(robot, recorded, refused):
    from pd_ilc.errors import IdentificationError
    from pd_ilc.ilc.identification import identify

    q = np.array(recorded.q)
    q[500, 1] = np.nan
    refused(
        lambda p, r: identify(
            r, dataclasses.replace(recorded, q=q), IdentificationSet(friction=True)
        ),
        IdentificationError,
        r"trial 0 diverged: its q\[500, 1\] \(joint joint2\) is nan at t = 0\.5 s",
    )


def test_identify_negative_friction(robot, recorded, refused):
    from pd_ilc.errors import IdentificationError
    from pd_ilc.ilc.identification import identify
    from pd_ilc.model.friction import JointFriction

    friction = JointFriction(np.full(2, 0.8), np.full(2, 0.5))
    wrong = dataclasses.replace(
        recorded, torque=np.array(recorded.torque) + 2.0 * friction.torque(recorded.dq)
    )
    refused(
        lambda p, r: identify(r, wrong, IdentificationSet(friction=True)),
        IdentificationError,
        r"the fit gives negative friction, joint1\.viscous = -1\.6 \+- .*feed energy into",
    )


def test_identify_friction_values(refused):
    from pd_ilc.ilc.identification import IdentificationSet
    from pd_ilc.model.friction import JointFriction

    refused(
        lambda p, r: JointFriction([-0.1, 0.0], [0.0, 0.0]),
        ConfigError,
        r"friction viscous\[0\] = -0\.1 is negative; friction dissipates energy",
    )
    refused(
        lambda p, r: IdentificationSet(friction=True, velocity_scale=float("inf")),
        ConfigError,
        r"velocity_scale must be a finite positive number",
    )
