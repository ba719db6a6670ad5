"""Every public function and class of ``pd_ilc.__all__``, given values of the wrong type.

In each positional or required argument (the others valid): None, a string, a function,
an object, NaN, a dict (and, drawn by hypothesis, more of the kind: bytes, complex numbers,
lists and tuples of them). Only a :class:`~pd_ilc.errors.PdIlcError` may come out, never
the ``AttributeError`` or ``TypeError`` of the first use of the value deep inside.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pd_ilc
from pd_ilc.errors import PdIlcError

#: The wrong values every argument gets.
WRONG: dict[str, Any] = {
    "None": None,
    "a string": "a string",
    "a function": lambda *args, **kwargs: None,
    "an object": object(),
    "nan": math.nan,
    "a dict": {"a": 1},
}
#: Names of pd_ilc.__all__ that are no callables to drive: constants, protocols, errors.
NOT_DRIVEN = {"ALL_LAWS", "LAWS", "__version__", "Disturbance", "LearningLaw", "Plant"}
NOT_DRIVEN |= {"Trajectory", "IlcSession"}  # IlcSession: built by start/open (driven below)

EXPERIMENT = """\
name = "small"
[robot]
source = "paper"
[trajectory]
type = "paper"
[run]
trials = 2
duration = 0.05
dt = 0.001
[[case]]
name = "switched"
law = "switched"
"""
SWEEP = 'base = "small.toml"\n[parameters]\ngain_scale = [1.0]\n'


def _fields(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}


@pytest.fixture(scope="module")
def entries(tmp_path_factory) -> dict[str, tuple[Callable[..., Any], dict[str, Any]]]:
    """Each entry point: the callable and valid arguments, in a folder of their own."""
    from pd_ilc.analysis.linearize import linearize
    from pd_ilc.config.paper import paper_case
    from pd_ilc.ilc.lifted import lift
    from pd_ilc.model.plant_changes import PayloadSchedule, scale_inertias, with_payload
    from pd_ilc.session import IlcSession

    folder = tmp_path_factory.mktemp("api")
    (folder / "small.toml").write_text(EXPERIMENT)
    (folder / "sweep.toml").write_text(SWEEP)
    (folder / "session.toml").write_text(
        EXPERIMENT.replace(
            "dt = 0.001",
            'dt = 0.001\ntorque_limit = [300.0, 100.0]\n[controller]\nhold = "continuous"',
        )
    )
    robot = pd_ilc.load_robot("paper")
    trajectory = pd_ilc.paper_trajectory()
    law = pd_ilc.SwitchedPDLaw(210.0, 210.0)
    experiment = pd_ilc.load_experiment(folder / "small.toml")
    run = {"n_trials": 2, "duration": 0.05}
    history = pd_ilc.run_ilc(robot, trajectory, law, **run)
    history.save(folder / "saved" / "switched")
    record = history.trials[0]
    t = pd_ilc.time_grid(0.05, 1e-3)
    lin = linearize(robot, trajectory, t)
    qd, dqd, ddq = trajectory.evaluate(t)
    lifted = lift(robot, t, qd, dqd, ddq, kp=210.0, kd=210.0)
    comparison = pd_ilc.compare(experiment, ["switched"], n_trials=2)
    certificate = pd_ilc.certify(robot, trajectory, law, n_trials=2, duration=0.05, dt=1e-3)
    box = pd_ilc.ParameterSet((pd_ilc.PayloadRange(frame="tool", low=0.0, high=1.0),))
    robust = pd_ilc.certify_robust(
        robot, trajectory, law, box, n_trials=2, duration=0.05, dt=1e-3, grid=2, refine=0
    )
    report = pd_ilc.check_conditions(robot, trajectory, kp0=210.0, kd0=210.0, duration=0.05)
    session = IlcSession.start(folder / "session.toml", folder / "session")
    session.close()
    zeros = lambda time: np.zeros((np.size(time), 2))  # noqa: E731
    spec = pd_ilc.RunSpec(robot, trajectory, law, settings=pd_ilc.RunSettings(**run))
    small_case = dataclasses.replace(paper_case(), experiment=experiment)
    out = {
        "AnalyticTrajectory": (zeros, zeros, zeros, 2),
        "Bdf": (),
        "CallableDisturbance": (zeros, 2),
        "Certificate": _fields(certificate),
        "Comparison": _fields(comparison),
        "ConditionReport": _fields(report),
        "ConfigError": None,
        "DTypeLaw": {"learning_gain": 1.0},
        "Dopri5": (),
        "PDFeedbackLaw": {"kp": 210.0, "kd": 210.0},
        "FixedPDLaw": {"kp": 210.0, "kd": 210.0},
        "GradientLaw": {"robot": robot, "trajectory": trajectory, "kp": 210.0, "kd": 210.0},
        "History": _fields(history),
        "Integrator": (),
        "LearningOutcome": {"history": history},
        "LearningRun": {"law": law},
        "LiftedModel": _fields(lifted),
        "Linearization": _fields(lin),
        "MujocoPlant": {"robot": robot},
        "NoDisturbance": {"nv": 2},
        "NormOptimalLaw": {"robot": robot, "trajectory": trajectory, "kp": 210.0, "kd": 210.0},
        "PTypeLaw": {"learning_gain": 1.0},
        "PaperDisturbance": (),
        "QFilteredPDLaw": {"kp": 210.0, "kd": 210.0, "cutoff": 5.0},
        "QSwitchedPDLaw": {"kp": 210.0, "kd": 210.0, "cutoff": 5.0},
        "RobotModel": _fields(robot),
        "Rodas3": (),
        "Rodas4P2": (),
        "RunSpec": {
            "robot": robot,
            "trajectory": trajectory,
            "law": law,
            "settings": pd_ilc.RunSettings(**run),
        },
        "RunSettings": {"n_trials": 2, "duration": 0.05},
        "TrialSettings": {},
        "Scenario": {"name": "s", "description": "d"},
        "SimulatedPlant": {"robot": robot},
        "SplineTrajectory": {"times": [0.0, 1.0], "waypoints": [[0.0, 0.0], [1.0, 1.0]]},
        "SumOfSines": {"amplitudes": [[0.1], [0.1]], "frequencies": [[1.0], [1.0]]},
        "SwitchedPDLaw": {"kp0": 210.0, "kd0": 210.0},
        "TrialGains": {"kp": record.kp, "kd": record.kd, "beta": record.beta},
        "TrialMetrics": _fields(record.metrics),
        "TrialRecord": _fields(record),
        "TrialResult": _fields(record.result),
        "TrialSpec": {"kp": 210.0, "kd": 210.0},
        "certify": {"robot": robot, "trajectory": trajectory, "law": law, **run, "dt": 1e-3},
        "certify_robust": {
            "robot": robot,
            "trajectory": trajectory,
            "law": law,
            "parameters": box,
            **run,
            "dt": 1e-3,
        },
        "MassScaleRange": {"link": "link2", "low": 0.5, "high": 1.0},
        "ParameterSet": {"ranges": box.ranges},
        "PayloadRange": {"frame": "tool", "low": 0.0, "high": 1.0},
        "RobustCertificate": _fields(robust),
        "check_conditions": {
            "robot": robot,
            "trajectory": trajectory,
            "kp0": 210.0,
            "kd0": 210.0,
            "duration": 0.05,
        },
        "compare": {"case": experiment, "laws": ["switched"], "n_trials": 2},
        "doubling_schedule": {"trial": 1},
        "evaluate_conditions": {"lin": lin, "kd0": 210.0, "k": 1.0},
        "learn": {
            "robot": robot,
            "trajectory": trajectory,
            "runs": [pd_ilc.LearningRun(law)],
            **run,
        },
        "load_experiment": {"path": folder / "small.toml"},
        "load_results": {"root": folder / "saved"},
        "load_robot": {"source": "paper"},
        "load_sweep": {"path": folder / "sweep.toml"},
        "make_law": {"kind": "switched", "kp0": 210.0, "kd0": 210.0},
        "minimum_jerk": {"start": [0.0, 0.0], "end": [1.0, 1.0], "duration": 1.0},
        "paper_schedule": {"trial": 1},
        "paper_trajectory": (),
        "resolve_experiment": {"source": folder / "small.toml"},
        "run_experiment": {"experiment": experiment},
        "run_ilc": {"robot": robot, "trajectory": trajectory, "law": law, **run},
        "run_ilc_batch": {"robot": robot, "trajectory": trajectory, "laws": [law], **run},
        "run_paper": {"case": small_case},
        "run_specs": {"specs": [spec]},
        "run_stored": {"experiment": experiment, "out": folder / "stored"},
        "sample": {"trajectory": trajectory, "t": t},
        "simulate_batch": {
            "robot": robot,
            "trajectory": trajectory,
            "specs": [pd_ilc.TrialSpec(210.0, 210.0)],
            "t": t,
        },
        "simulate_trial": {
            "robot": robot,
            "trajectory": trajectory,
            "t": t,
            "kp": 210.0,
            "kd": 210.0,
        },
        "standard_scenarios": {"experiment": experiment},
        "time_grid": {"duration": 0.05, "dt": 1e-3},
        # methods and model changes the top level does not name
        "History.load": (pd_ilc.History.load, {"stem": folder / "saved" / "switched"}),
        "History.save": (history.save, {"stem": folder / "resaved" / "switched"}),
        "History.metric": (history.metric, {"name": "max_abs_error"}),
        "IlcSession.start": (
            IlcSession.start,
            {"experiment": folder / "session.toml", "folder": folder / "session2"},
        ),
        "IlcSession.open": (IlcSession.open, {"folder": folder / "session"}),
        "scale_inertias": (scale_inertias, {"robot": robot, "factor": 1.5}),
        "with_payload": (with_payload, {"robot": robot, "mass": 1.0, "frame": "tool"}),
        "PayloadSchedule": (
            PayloadSchedule,
            {"robot": robot, "frame": "tool", "changes": {1: 1.0}},
        ),
    }
    driven: dict[str, tuple[Callable[..., Any], dict[str, Any]]] = {}
    for name, base in out.items():
        if base is None:
            continue
        if isinstance(base, tuple) and base and callable(base[0]) and isinstance(base[-1], dict):
            driven[name] = base  # a method or function outside __all__, with its arguments
            continue
        function = getattr(pd_ilc, name)
        if isinstance(base, tuple):  # positional: name them after the signature
            names = list(inspect.signature(function).parameters)
            base = dict(zip(names, base, strict=False))
        driven[name] = (function, base)
    return driven


def _arguments(function: Callable[..., Any]) -> list[str]:
    """The positional and the required parameters of ``function``."""
    out = []
    for p in inspect.signature(function).parameters.values():
        positional = p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
        required = p.kind == p.KEYWORD_ONLY and p.default is p.empty
        if positional or required:
            out.append(p.name)
    return out


def _call(function: Callable[..., Any], kwargs: dict[str, Any]) -> BaseException | None:
    """``function(**kwargs)``; the exception that is not a PdIlcError, if one came out."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # LimitWarning, the NumPy integrator's notice
            result = function(**kwargs)
        if hasattr(result, "close"):
            result.close()  # an IlcSession that a wrong value did not stop
    except PdIlcError:
        return None
    except Exception as exc:  # what the test looks for
        return exc
    return None


DRIVEN = sorted(
    [n for n in pd_ilc.__all__ if n not in NOT_DRIVEN and not n.endswith("Error")]
    + ["History.load", "History.save", "History.metric", "IlcSession.start", "IlcSession.open"]
    + ["scale_inertias", "with_payload", "PayloadSchedule"]
)


def test_every_public_name_is_driven(entries):
    public = {
        n
        for n in pd_ilc.__all__
        if callable(getattr(pd_ilc, n)) and n not in NOT_DRIVEN and not n.endswith("Error")
    }
    assert public <= set(entries), f"public names without arguments here: {public - set(entries)}"
    assert set(DRIVEN) == set(entries)


@pytest.mark.parametrize("name", DRIVEN)
def test_each_wrong_type_in_each_argument(name, entries, tmp_path, monkeypatch):
    """Exhaustive: every argument x every value of WRONG (but an argument's own default)."""
    monkeypatch.chdir(tmp_path)  # a string where a path goes writes there
    function, base = entries[name]
    raw = []
    parameters = inspect.signature(function).parameters
    for argument in _arguments(function):
        default = parameters[argument].default
        for label, value in WRONG.items():
            if value is None and default is None:
                continue  # None is what the argument takes when it is left out
            error = _call(function, {**base, argument: value})
            if error is not None:
                raw.append(f"{argument}={label}: {type(error).__name__}: {error}"[:200])
    assert raw == [], f"{name} let built-in errors out:\n" + "\n".join(raw)


def _wrong_values() -> st.SearchStrategy[Any]:
    """Values of no type an argument of pd-ilc takes (numbers only as NaN or complex)."""
    atoms = st.one_of(
        st.none(),
        st.text(max_size=12),
        st.binary(max_size=8),
        st.just(math.nan),
        st.complex_numbers(allow_nan=False, min_magnitude=1.0, max_magnitude=10.0),
        st.builds(object),
        st.just(print),
        st.dictionaries(st.text(max_size=4), st.none(), max_size=2),
        st.sets(st.integers(0, 3), max_size=2),
    )
    return st.one_of(atoms, st.lists(atoms, min_size=1, max_size=3), st.tuples(atoms, atoms))


@pytest.mark.parametrize("name", DRIVEN)
@settings(
    max_examples=12,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_generated_wrong_values(name, entries, tmp_path, monkeypatch, data):
    monkeypatch.chdir(tmp_path)
    function, base = entries[name]
    arguments = _arguments(function)
    if not arguments:
        return
    argument = data.draw(st.sampled_from(arguments), label="argument")
    value = data.draw(_wrong_values(), label="value")
    error = _call(function, {**base, argument: value})
    assert error is None, f"{name}({argument}={value!r}): {type(error).__name__}: {error}"


def test_a_history_folder_is_not_a_history(tmp_path, entries):
    """``History.load(".")``: named as a folder, with the stem to give."""
    from pd_ilc.errors import ConfigError

    with pytest.raises(
        ConfigError,
        match=r"^History\.load\('\.'\): '\.' is a folder, but a history is two files "
        r"<stem>\.npz and <stem>\.json; give the stem, e.g\. 'switched'$",
    ):
        pd_ilc.History.load(".")
    saved = Path(entries["load_results"][1]["root"])
    assert pd_ilc.History.load(saved / "switched").n_trials == 2
