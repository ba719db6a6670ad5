"""Experiments described in TOML files: robot, trajectory, laws, disturbances, plant, run.

An experiment file is data (read with ``tomllib``, nothing is evaluated). Every key is
checked: an unknown key or a value of the wrong type is a :class:`~pd_ilc.errors.ConfigError`
whose message names the key and its line. File paths in it (a URDF, a CSV) are relative to
the TOML file's folder and must stay inside it. The layout (every table but ``[robot]``
is optional)::

    name = "ur5-demo"                   # the experiment's name
    description = "free text"

    [robot]
    source = "ur5"                      # bundled name, example-robot-data name, or URDF path
    gravity = 9.81                      # [m/s^2]
    joints = ["joint1", ...]            # controlled joints (default: all not locked)
    locked = { finger = 0.0 }           # locked joints and their values [rad or m]
    fixed_base = false

    [trajectory]                        # type = "sum_of_sines" | "minimum_jerk" | "spline"
    type = "sum_of_sines"               #        | "csv" | "paper"
    amplitudes = [[0.4], ...]           # per type: see _TRAJECTORY_KEYS

    [run]
    trials = 6
    duration = 5.0                      # [s]
    dt = 0.001                          # [s]
    rtol = 1e-6                         # integrator tolerances
    atol = 1e-8
    method = "rodas3"                   # or "dopri5" (explicit, C++ only: low gains)
    max_stride = 1                      # grid intervals one step may span (> 1: C++ only;
                                        # dopri5's default 32)
    seed = 0                            # for random disturbances and noise
    limits = "error"                    # desired trajectory vs URDF limits: error|warn|ignore
    torque_limit = "urdf"               # or a vector [N m]; default none
    initial_state = { q0 = [...], dq0 = [...] }

    [[case]]                            # one learning run per case (default one switched)
    name = "switched"                   # the key in summary.json "cases"
    law = "switched"                    # "switched" | "fixed"
    schedule = "paper"                  # "paper" | "doubling" | [beta(0), beta(1), ...]
    kp0 = 210.0                         # scalar, vector or matrix; omit both for the
    kd0 = 210.0                         # default gains (pd_ilc.ilc.gains.default_gains)

    [disturbance]
    paper = { amplitude = 1.0 }         # the paper's Ta (2-link)
    random = { std = 0.5, bandwidth = 5.0, seed = 0 }  # non-repeatable [N m], [Hz]

    [noise]                             # measurement noise [rad], [rad/s]
    q_std = 1e-4
    dq_std = 1e-3

    [plant]                             # the simulated plant differs from the nominal robot
    scale = 1.1                         # link masses/inertias (or { joint = factor })
    payload = { frame = "tool0", mass = 1.0, offset = [0, 0, 0] }
    schedule = { frame = "tool0", changes = [{ trial = 3, mass = 2.0 }] }
    urdf = { masses = { link = 2.0 }, mass_scale = { link = 1.2 } }
"""

from __future__ import annotations

import re
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._files import check_case_name
from ..errors import ConfigError, RobotFileNotFoundError
from ..ilc.engine import ProgressCallback, run_ilc
from ..ilc.gains import resolve_gains
from ..ilc.history import History
from ..ilc.laws import FixedPDLaw, LearningLaw, SwitchedPDLaw, doubling_schedule, paper_schedule
from ..model.disturbance import (
    Disturbance,
    PaperDisturbance,
    RandomDisturbance,
    SumDisturbance,
)
from ..model.limits import check_trajectory_limits, effort_torque_limit
from ..model.noise import GaussianNoise
from ..model.robot import RobotModel, load_robot
from ..model.trajectory import (
    SplineTrajectory,
    SumOfSines,
    Trajectory,
    load_csv_trajectory,
    minimum_jerk,
    paper_trajectory,
)
from ..sim.simulate import Dopri5, Integrator, Rodas3, time_grid

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

_NUMBER = (int, float)
_LIST = (list,)
_TOP_KEYS = {
    "name": (str,),
    "description": (str,),
    "robot": (dict,),
    "trajectory": (dict,),
    "run": (dict,),
    "case": (list,),
    "disturbance": (dict,),
    "noise": (dict,),
    "plant": (dict,),
}
_ROBOT_KEYS = {
    "source": (str,),
    "gravity": _NUMBER,
    "joints": _LIST,
    "locked": (dict,),
    "fixed_base": (bool,),
}
_TRAJECTORY_KEYS: dict[str, dict[str, tuple[type, ...]]] = {
    "paper": {},
    "sum_of_sines": {
        "amplitudes": _LIST,
        "frequencies": _LIST,
        "phases": _LIST,
        "offsets": _LIST,
    },
    "minimum_jerk": {"start": _LIST, "end": _LIST, "motion_time": _NUMBER, "t_start": _NUMBER},
    "spline": {"times": _LIST, "waypoints": _LIST, "degree": (int,), "boundary": (str,)},
    "csv": {"path": (str,), "degree": (int,), "boundary": (str,)},
}
_RUN_KEYS = {
    "trials": (int,),
    "duration": _NUMBER,
    "dt": _NUMBER,
    "rtol": _NUMBER,
    "atol": _NUMBER,
    "method": (str,),
    "max_stride": (int,),
    "seed": (int,),
    "limits": (str,),
    "torque_limit": (str, list),
    "initial_state": (dict,),
}
_CASE_KEYS = {
    "name": (str,),
    "law": (str,),
    "schedule": (str, list),
    "kp0": (int, float, list),
    "kd0": (int, float, list),
}
_DISTURBANCE_KEYS = {"paper": (dict,), "random": (dict,)}
_NOISE_KEYS = {"q_std": _NUMBER, "dq_std": _NUMBER, "seed": (int,)}
_PLANT_KEYS = {
    "scale": (int, float, dict),
    "payload": (dict,),
    "schedule": (dict,),
    "urdf": (dict,),
}
# Sizes past which a file is a mistake, not an experiment (memory and time would run out).
_MAX_TRIALS = 100_000
_MAX_SAMPLES = 10_000_000
_SCHEDULES: dict[str, Callable[[int], float]] = {
    "paper": paper_schedule,
    "doubling": doubling_schedule,
}


class TomlReader:
    """Checks keys and types of a parsed TOML document, reporting lines of the source."""

    def __init__(self, text: str, path: Path) -> None:
        self.text = text
        self.lines = text.splitlines()
        self.path = path

    def line_of(self, where: tuple[str, ...], key: str) -> int | None:
        """Line (1-based) of ``key`` in table ``where`` (approximate for inline tables)."""
        table: tuple[str, ...] = ()
        header = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
        assign = re.compile(r"^\s*\"?([A-Za-z0-9_\-]+)\"?\s*=")
        fallback = None
        for number, line in enumerate(self.lines, start=1):
            match = header.match(line)
            if match:
                table = tuple(p.strip() for p in match.group(1).split("."))
                if table == (*where, key):
                    return number
                continue
            match = assign.match(line)
            if match and match.group(1) == key and table == where:
                return number
            if (
                match
                and where
                and table == where[:-1]
                and match.group(1) == where[-1]
                and re.search(rf"\b{re.escape(key)}\s*=", line)
            ):
                fallback = number  # a key inside an inline table
        return fallback

    def error(
        self, where: tuple[str, ...], key: str, message: str, value: Any = None
    ) -> ConfigError:
        """A ConfigError naming the file, the line of ``key`` and its dotted name."""
        line = self.line_of(where, key)
        dotted = ".".join((*where, key))
        at = f"line {line}" if line is not None else "(line unknown)"
        return ConfigError(f"{self.path}, {at}: {dotted!r}: {message}", name=dotted, value=value)

    def check(
        self,
        table: Mapping[str, Any],
        allowed: Mapping[str, tuple[type, ...]],
        where: tuple[str, ...],
    ) -> None:
        """Unknown keys and wrong types are errors naming the key and its line."""
        for key, value in table.items():
            if key not in allowed:
                raise self.error(
                    where,
                    key,
                    f"unknown key; allowed here: {sorted(allowed)}",
                    value,
                )
            types = allowed[key]
            ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
            if not ok:
                names = " or ".join(_type_name(t) for t in types)
                raise self.error(
                    where,
                    key,
                    f"expected {names}, got {_type_name(type(value))} {value!r}",
                    value,
                )

    def local_path(self, where: tuple[str, ...], key: str, text: str) -> Path:
        """A path in the file, relative to its folder, that must stay inside it."""
        base = self.path.parent.resolve()
        try:
            candidate = (base / text).resolve()
        except (OSError, ValueError) as exc:  # a NUL byte, a name the OS refuses
            raise self.error(
                where, key, f"{text!r} is not a valid file name: {exc}", text
            ) from exc
        if not candidate.is_relative_to(base):
            raise self.error(
                where,
                key,
                f"path {text!r} leaves the experiment's folder {base}; keep the files it "
                "uses beside it or below it",
                text,
            )
        return candidate


def _type_name(t: type) -> str:
    return {
        int: "an integer",
        float: "a number",
        str: "a string",
        bool: "a boolean",
        list: "an array",
        dict: "a table",
    }.get(t, t.__name__)


@dataclass(frozen=True)
class Case:
    """One learning run of an experiment: a named law."""

    name: str
    law: LearningLaw


@dataclass(frozen=True)
class Experiment:
    """An experiment, parsed and built (everything but the runs).

    Attributes:
        name: the experiment's name.
        robot: the nominal robot.
        trajectory: the desired motion.
        cases: the learning runs, in file order.
        n_trials: trials per case.
        duration: trial length [s].
        dt: output grid step [s].
        integrator: the integrator settings.
        disturbance: Ta, or None.
        measurement_noise: noise, or None.
        plant: the simulated plant (a robot or trial -> robot), or None (nominal).
        torque_limit: (nv,) saturation [N m], or None.
        initial_state: (q0, dq0) or None (on the trajectory).
        source: the TOML file.
        description: free text.
    """

    name: str
    robot: RobotModel
    trajectory: Trajectory
    cases: tuple[Case, ...]
    n_trials: int = 6
    duration: float = 5.0
    dt: float = 1e-3
    integrator: Integrator = field(default_factory=Rodas3)
    disturbance: Disturbance | None = None
    measurement_noise: GaussianNoise | None = None
    plant: Any = None
    torque_limit: Any = None
    initial_state: tuple[Any, Any] | None = None
    source: str = ""
    description: str = ""


@dataclass(frozen=True)
class ExperimentResult:
    """The histories of an experiment's cases, keyed by case name (file order)."""

    experiment: Experiment
    histories: dict[str, History]

    def summary(self) -> dict[str, Any]:
        """``summary.json``: ``{"cases": {name: history.summary(), ...}}``."""
        return {"cases": {name: h.summary() for name, h in self.histories.items()}}


def read_toml_document(path: str | Path, kind: str) -> tuple[Path, dict[str, Any], TomlReader]:
    """Read a UTF-8 TOML file; return its path, its document and a line-aware key checker.

    Args:
        path: the file.
        kind: what it is, for messages (``"experiment"``, ``"sweep"``).

    Raises:
        ConfigError: the file cannot be read, is not UTF-8, or is not valid TOML.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            f"cannot read {kind} file {file}: {exc.strerror}", name="path", value=str(file)
        ) from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{kind} file {file} is not UTF-8 text (byte {exc.start}); save it as UTF-8",
            name="path",
            value=str(file),
        ) from exc
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(
            f"{file} is not valid TOML: {exc}", name="path", value=str(file)
        ) from exc
    return file, doc, TomlReader(text, file)


def load_experiment(path: str | Path) -> Experiment:
    """Read, check and build an experiment from a TOML file.

    Raises:
        ConfigError: the file is not valid TOML, a key is unknown or has the wrong type,
            a value is out of range, or a required table is missing (the message names
            the key and its line).
        RobotFileNotFoundError: the robot does not exist.
        RobotModelError: the robot cannot be driven (e.g. a floating base).
    """
    file, doc, reader = read_toml_document(path, "experiment")
    reader.check(doc, _TOP_KEYS, ())
    name = str(doc.get("name", file.stem))
    if "robot" not in doc:
        raise ConfigError(
            f"{file}: missing [robot] table; every experiment needs one, e.g. "
            '[robot] source = "ur5" (a bundled name, an example-robot-data name or a URDF path)',
            name="robot",
            value=None,
        )
    robot = _build_robot(reader, doc["robot"])
    run = dict(doc.get("run", {}))
    reader.check(run, _RUN_KEYS, ("run",))
    n_trials = int(run.get("trials", 6))
    duration = float(run.get("duration", 5.0))
    dt = float(run.get("dt", 1e-3))
    seed = int(run.get("seed", 0))
    for key, value in (("trials", n_trials), ("duration", duration), ("dt", dt)):
        if not value > 0:
            raise reader.error(("run",), key, f"must be positive, got {value!r}", value)
    if seed < 0:
        raise reader.error(("run",), "seed", f"must be an integer >= 0, got {seed}", seed)
    if n_trials > _MAX_TRIALS:
        raise reader.error(("run",), "trials", f"must be at most {_MAX_TRIALS}, got {n_trials}")
    if duration / dt > _MAX_SAMPLES:
        raise reader.error(
            ("run",),
            "dt",
            f"duration / dt = {duration / dt:.3g} samples per trial, more than "
            f"{_MAX_SAMPLES:.0e}; use a coarser dt or a shorter duration",
            dt,
        )
    try:
        t = time_grid(duration, dt)
        method = str(run.get("method", "rodas3"))
        if method not in ("rodas3", "dopri5"):
            raise ConfigError(
                f"must be 'rodas3' or 'dopri5', got {method!r}", name="method", value=method
            )
        integrator = (Rodas3 if method == "rodas3" else Dopri5)(
            rtol=float(run.get("rtol", 1e-6)),
            atol=float(run.get("atol", 1e-8)),
            max_stride=int(run.get("max_stride", 1 if method == "rodas3" else 32)),
        )
    except ConfigError as exc:
        raise reader.error(("run",), exc.name or "dt", str(exc), exc.value) from exc
    trajectory = _build_trajectory(reader, dict(doc.get("trajectory", {})), robot, duration)
    limits = str(run.get("limits", "error"))
    if limits not in ("error", "warn", "ignore"):
        raise reader.error(("run",), "limits", f"must be error, warn or ignore, got {limits!r}")
    check_trajectory_limits(robot, trajectory, t, on_violation=limits)
    torque_limit = None
    if "torque_limit" in run:
        raw = run["torque_limit"]
        if raw == "urdf":
            torque_limit = effort_torque_limit(robot)
        elif isinstance(raw, str):
            raise reader.error(
                ("run",), "torque_limit", f'must be "urdf" or a vector, got {raw!r}'
            )
        else:
            torque_limit = _vector(reader, ("run",), "torque_limit", raw, robot.nv)
            if np.any(torque_limit <= 0):
                raise reader.error(
                    ("run",),
                    "torque_limit",
                    f"must be positive for every joint [N m], got {raw!r}",
                    raw,
                )
    initial_state = None
    if "initial_state" in run:
        init = dict(run["initial_state"])
        reader.check(init, {"q0": _LIST, "dq0": _LIST}, ("run", "initial_state"))
        initial_state = (
            _vector(reader, ("run", "initial_state"), "q0", init.get("q0"), robot.nv),
            _vector(
                reader,
                ("run", "initial_state"),
                "dq0",
                init.get("dq0", [0.0] * robot.nv),
                robot.nv,
            ),
        )
    cases = _build_cases(
        reader, doc.get("case", []), robot, trajectory, duration, name, n_trials=n_trials
    )
    disturbance = _build_disturbance(reader, dict(doc.get("disturbance", {})), robot, seed)
    noise = None
    if "noise" in doc:
        table = dict(doc["noise"])
        reader.check(table, _NOISE_KEYS, ("noise",))
        noise = GaussianNoise(
            q_std=float(table.get("q_std", 0.0)),
            dq_std=float(table.get("dq_std", 0.0)),
            seed=int(table.get("seed", seed + 1)),
        )
    plant = _build_plant(reader, dict(doc.get("plant", {})), robot)
    return Experiment(
        name=name,
        robot=robot,
        trajectory=trajectory,
        cases=cases,
        n_trials=n_trials,
        duration=duration,
        dt=dt,
        integrator=integrator,
        disturbance=disturbance,
        measurement_noise=noise,
        plant=plant,
        torque_limit=torque_limit,
        initial_state=initial_state,
        source=str(file),
        description=str(doc.get("description", "")),
    )


def run_experiment(
    experiment: Experiment | str | Path,
    *,
    progress: Callable[[str], ProgressCallback | None] | None = None,
) -> ExperimentResult:
    """Run every case of an experiment.

    Args:
        experiment: a built experiment, or the path of its TOML file.
        progress: optional factory case name -> per-trial callback (for the CLI).
    """
    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    histories: dict[str, History] = {}
    for case in exp.cases:
        histories[case.name] = run_ilc(
            exp.robot,
            exp.trajectory,
            case.law,
            n_trials=exp.n_trials,
            duration=exp.duration,
            dt=exp.dt,
            disturbance=exp.disturbance,
            initial_state=exp.initial_state,
            integrator=exp.integrator,
            name=case.name,
            progress=None if progress is None else progress(case.name),
            plant=exp.plant,
            measurement_noise=exp.measurement_noise,
            torque_limit=exp.torque_limit,
        )
    return ExperimentResult(experiment=exp, histories=histories)


def bundled_experiment(name: str) -> Path:
    """Path of an experiment shipped with pd-ilc (``"paper"``)."""
    from importlib import resources

    path = Path(
        str(resources.files("pd_ilc.spec").joinpath("experiments").joinpath(f"{name}.toml"))
    )
    if not path.is_file():
        raise ConfigError(f"no bundled experiment named {name!r}", name="name", value=name)
    return path


# -- builders -----------------------------------------------------------------------------
def _vector(reader: TomlReader, where: tuple[str, ...], key: str, raw: Any, n: int) -> np.ndarray:
    try:
        array = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise reader.error(
            where, key, f"expected an array of {n} numbers, got {raw!r}", raw
        ) from None
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise reader.error(
            where, key, f"expected {n} finite numbers (one per joint), got {raw!r}", raw
        )
    return array


def _build_robot(reader: TomlReader, raw: Any) -> RobotModel:
    table = dict(raw)
    reader.check(table, _ROBOT_KEYS, ("robot",))
    if "source" not in table:
        raise reader.error(
            ("robot",),
            "source",
            "missing: name the robot (bundled, example-robot-data) or its URDF",
        )
    source: str | Path = table["source"]
    text = str(source)
    if text.endswith(".urdf") or "/" in text:
        source = reader.local_path(("robot",), "source", text)
    joints = table.get("joints")
    if joints is not None and not all(isinstance(j, str) for j in joints):
        raise reader.error(
            ("robot",), "joints", f"expected an array of joint names, got {joints!r}"
        )
    locked = table.get("locked")
    try:
        return load_robot(
            source,
            gravity=table.get("gravity"),
            joints=joints,
            locked=locked,
            fixed_base=bool(table.get("fixed_base", False)),
        )
    except RobotFileNotFoundError as exc:
        line = reader.line_of(("robot",), "source")
        raise RobotFileNotFoundError(
            f"{reader.path}, line {line}: 'robot.source': {exc}", source=exc.source
        ) from exc


def _build_trajectory(
    reader: TomlReader, table: dict[str, Any], robot: RobotModel, duration: float
) -> Trajectory:
    where = ("trajectory",)
    kind = table.pop("type", "paper" if robot.nv == 2 else None)
    if kind is None:
        raise reader.error((), "trajectory", "missing [trajectory] table with a type")
    if not isinstance(kind, str) or kind not in _TRAJECTORY_KEYS:
        raise reader.error(
            where, "type", f"must be one of {sorted(_TRAJECTORY_KEYS)}, got {kind!r}"
        )
    reader.check(table, _TRAJECTORY_KEYS[kind], where)
    if kind == "minimum_jerk":
        begin = float(table.get("t_start", 0.0))
        end = begin + float(table.get("motion_time", duration))
        if begin > 0.0 or end < duration:
            key = "t_start" if begin > 0.0 else "motion_time"
            raise reader.error(
                where,
                key,
                f"the motion runs over [{begin:g}, {end:g}] s but the trial over "
                f"[0, {duration:g}] s; held still outside the motion, qd is not three times "
                "differentiable at its ends (the jerk jumps; the paper's assumption 1), so "
                "let the motion cover the trial (t_start = 0, motion_time = duration) or "
                "use a spline",
                table.get(key),
            )
    try:
        if kind == "paper":
            return paper_trajectory()
        if kind == "sum_of_sines":
            return SumOfSines(
                amplitudes=table.get("amplitudes", []),
                frequencies=table.get("frequencies", []),
                phases=table.get("phases"),
                offsets=table.get("offsets"),
            )
        if kind == "minimum_jerk":
            return minimum_jerk(
                table.get("start", []),
                table.get("end", []),
                float(table.get("motion_time", duration)),
                float(table.get("t_start", 0.0)),
            )
        if kind == "spline":
            return SplineTrajectory(
                times=table.get("times", []),
                waypoints=table.get("waypoints", []),
                degree=int(table.get("degree", 5)),
                boundary=str(table.get("boundary", "clamped")),
            )
        path = reader.local_path(where, "path", str(table.get("path", "")))
        return load_csv_trajectory(
            path,
            joint_names=robot.joint_names,
            degree=int(table.get("degree", 5)),
            boundary=str(table.get("boundary", "clamped")),
        )
    except ConfigError as exc:
        key = exc.name if exc.name in table else "type"
        raise reader.error(where, key, str(exc), exc.value) from exc


def _build_cases(
    reader: TomlReader,
    raw: list[Any],
    robot: RobotModel,
    trajectory: Trajectory,
    duration: float,
    default_name: str,
    n_trials: int = 1,
) -> tuple[Case, ...]:
    entries = list(raw) or [{}]
    cases: list[Case] = []
    for k, entry in enumerate(entries):
        where = ("case",)
        if not isinstance(entry, dict):
            raise reader.error((), "case", f"expected [[case]] tables, got {entry!r}")
        reader.check(entry, _CASE_KEYS, where)
        name = str(entry.get("name", default_name if len(entries) == 1 else f"case{k}"))
        if any(c.name == name for c in cases):
            raise reader.error(where, "name", f"two cases are named {name!r}; names are keys")
        try:
            check_case_name(name)
        except ConfigError as exc:
            raise reader.error(where, "name", str(exc), name) from exc
        kind = entry.get("law", "switched")
        try:
            gains = resolve_gains(robot, trajectory, duration, entry.get("kp0"), entry.get("kd0"))
        except ConfigError as exc:
            raise reader.error(where, exc.name or "kp0", str(exc), exc.value) from exc
        if kind == "switched":
            raw_schedule = entry.get("schedule", "paper")
            if isinstance(raw_schedule, str):
                if raw_schedule not in _SCHEDULES:
                    raise reader.error(
                        where,
                        "schedule",
                        f"must be one of {sorted(_SCHEDULES)} or an array, got {raw_schedule!r}",
                    )
                schedule: Any = _SCHEDULES[raw_schedule]
            else:
                if not all(
                    isinstance(b, (int, float)) and not isinstance(b, bool) for b in raw_schedule
                ):
                    raise reader.error(
                        where,
                        "schedule",
                        "expected an array of numbers beta(0), beta(1), ..., got "
                        f"{raw_schedule!r}",
                        raw_schedule,
                    )
                schedule = [float(b) for b in raw_schedule]
            law: LearningLaw = SwitchedPDLaw(
                kp0=_scalar_if_isotropic(gains.kp0),
                kd0=_scalar_if_isotropic(gains.kd0),
                schedule=schedule,
                name=name,
            )
        elif kind == "fixed":
            if "schedule" in entry:
                raise reader.error(where, "schedule", "the fixed law has no schedule (beta = 1)")
            law = FixedPDLaw(
                kp=_scalar_if_isotropic(gains.kp0), kd=_scalar_if_isotropic(gains.kd0), name=name
            )
        else:
            raise reader.error(where, "law", f'must be "switched" or "fixed", got {kind!r}')
        try:
            law.check(n_trials, robot.nv)
        except ConfigError as exc:
            raise reader.error(where, "schedule", str(exc), exc.value) from exc
        cases.append(Case(name=name, law=law))
    return tuple(cases)


def _scalar_if_isotropic(matrix: np.ndarray) -> Any:
    """A scalar gain when the matrix is c I (so the law describes itself as the paper's)."""
    diag = np.diag(matrix)
    if np.allclose(matrix, np.diag(diag), rtol=0, atol=0) and np.all(diag == diag[0]):
        return float(diag[0])
    return matrix


def _build_disturbance(
    reader: TomlReader, table: dict[str, Any], robot: RobotModel, seed: int
) -> Disturbance | None:
    reader.check(table, _DISTURBANCE_KEYS, ("disturbance",))
    parts: list[Disturbance] = []
    if "paper" in table:
        sub = dict(table["paper"])
        reader.check(sub, {"amplitude": _NUMBER}, ("disturbance", "paper"))
        try:
            parts.append(PaperDisturbance(amplitude=float(sub.get("amplitude", 1.0)), nv=robot.nv))
        except ConfigError as exc:
            raise reader.error(("disturbance",), "paper", str(exc), exc.value) from exc
    if "random" in table:
        sub = dict(table["random"])
        where = ("disturbance", "random")
        reader.check(sub, {"std": (int, float, list), "bandwidth": _NUMBER, "seed": (int,)}, where)
        std = sub.get("std", 0.0)
        try:
            parts.append(
                RandomDisturbance(
                    std=tuple(std) if isinstance(std, list) else float(std),
                    bandwidth=float(sub.get("bandwidth", 5.0)),
                    seed=int(sub.get("seed", seed)),
                    nv=robot.nv,
                )
            )
        except (ConfigError, ValueError) as exc:
            raise reader.error(where, "std", str(exc), std) from exc
    if not parts:
        return None
    return parts[0] if len(parts) == 1 else SumDisturbance(parts=tuple(parts))


def _build_plant(reader: TomlReader, table: dict[str, Any], robot: RobotModel) -> Any:
    from ..model.plant_changes import (
        PayloadSchedule,
        load_edited_robot,
        scale_inertias,
        with_payload,
    )

    reader.check(table, _PLANT_KEYS, ("plant",))
    if not table:
        return None
    plant = robot
    if "urdf" in table:
        sub = dict(table["urdf"])
        reader.check(sub, {"masses": (dict,), "mass_scale": (dict,)}, ("plant", "urdf"))
        folder = Path(tempfile.mkdtemp(prefix="pd-ilc-urdf-"))
        plant = load_edited_robot(plant, folder / "plant.urdf", **sub)
    if "scale" in table:
        plant = scale_inertias(plant, table["scale"])
    if "payload" in table:
        sub = dict(table["payload"])
        where = ("plant", "payload")
        reader.check(sub, {"frame": (str,), "mass": _NUMBER, "offset": _LIST}, where)
        if "frame" not in sub or "mass" not in sub:
            raise reader.error(("plant",), "payload", "needs frame and mass")
        plant = with_payload(
            plant, float(sub["mass"]), sub["frame"], offset=sub.get("offset", (0.0, 0.0, 0.0))
        )
    if "schedule" in table:
        sub = dict(table["schedule"])
        where = ("plant", "schedule")
        reader.check(sub, {"frame": (str,), "changes": _LIST, "offset": _LIST}, where)
        changes: dict[int, float] = {}
        for change in sub.get("changes", []):
            if (
                not isinstance(change, dict)
                or set(change) != {"trial", "mass"}
                or not isinstance(change["trial"], int)
                or isinstance(change["trial"], bool)
                or not isinstance(change["mass"], (int, float))
                or isinstance(change["mass"], bool)
            ):
                raise reader.error(
                    where, "changes", f"each change is {{ trial = j, mass = m }}, got {change!r}"
                )
            changes[int(change["trial"])] = float(change["mass"])
        if "frame" not in sub:
            raise reader.error(("plant",), "schedule", "needs a frame")
        return PayloadSchedule(
            plant, sub["frame"], changes, offset=tuple(sub.get("offset", (0.0, 0.0, 0.0)))
        )
    return plant
