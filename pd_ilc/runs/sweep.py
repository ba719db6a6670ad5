"""Parameter sweeps: many experiments from one base experiment, in-process or on Dask.

A sweep file (TOML, read like an experiment file: every key checked, errors name the key and
its line) names a base experiment and the parameters to vary::

    name = "paper_robustness"
    description = "free text"
    base = "paper"                       # a bundled experiment, or a TOML path (relative to
                                         # this file, inside its folder), or a table of them
                                         # { paper = "paper", ur5 = "ur5_base.toml" } for
                                         # the parameter "robot"
    tolerance = 0.01                     # [rad] max |e| that counts as reached (default 0.01)

    [run]                                # overrides of the base experiment's [run]
    trials = 6
    duration = 5.0                       # [s]

    [payload]                            # where payload_mass goes
    frame = "tool"                       # a frame of the robot
    from_trial = 3                       # carried from this trial on (0: in every trial)
    offset = [0.0, 0.0, 0.0]             # [m] in the frame

    [parameters]                         # the grid: the Cartesian product of these
    payload_mass = [0.0, 1.0, 2.5, 5.0]                 # a list of values
    disturbance_amplitude = { start = 0.0, stop = 3.0, num = 4 }   # linspace (log = true:
    schedule = ["fixed", "paper"]                                  # geomspace)

    [random]                             # random samples, crossed with the grid
    samples = 8
    seed = 0
    gain_scale = { log_uniform = [0.5, 2.0] }   # uniform, log_uniform, integers, choice

    [figure]                             # what `pd-ilc sweep` plots (defaults: the first
    x = "payload_mass"                   # two numeric parameters, and schedule or case)
    y = "disturbance_amplitude"
    by = "schedule"

Parameters (:data:`PARAMETERS`): ``gain_scale`` (factor on the case's Kp0 and Kd0),
``schedule`` (``"fixed"``: beta = 1; ``"paper"``, ``"doubling"`` or a list of beta(j): the
switched law), ``case`` (a case of the base experiment; default its first), ``payload_mass``
[kg], ``disturbance_amplitude`` (factor on the base experiment's disturbance: the paper's
``a`` for the paper's Ta, the std of a random one), ``noise_q_std`` [rad] and
``noise_dq_std`` [rad/s] (measurement noise), ``initial_error`` [rad] (added to every
joint's q0), ``seed`` (of the random disturbance and noise) and ``robot`` (a key of the
``base`` table). The loader checks names and types; the values' ranges are checked when a
point runs, so a bad value (a negative mass) is a failed row, not a failed sweep.

:class:`SweepBackend` runs points and yields their results (JSON-able dicts, one per point)
without writing anything; :func:`pd_ilc.results.run_sweep` stores them in a result folder
and returns the table. Backends: ``"batched"`` (in this process; compatible points are
stepped together by :func:`pd_ilc.ilc.batch.run_ilc_batch`), ``"processes"`` (a local
process pool) and ``"dask"`` (a ``distributed.Client``, or the address of a running
scheduler). Every backend runs its chunks of points with the same function,
:func:`run_points`, whose arithmetic per point does not depend on the other points of its
batch, so the metrics are the same bit for bit on every backend. Workers build each base
experiment (robot model, trajectory) once and keep it in a module-level cache.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import socket
import sys
import tempfile
import time
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._files import canonical_json
from ..errors import ConfigError
from ..ilc.history import History, TrialRecord
from ..ilc.laws import (
    FixedPDLaw,
    LearningLaw,
    SwitchedPDLaw,
    doubling_schedule,
    paper_schedule,
)
from ..model.disturbance import Disturbance, PaperDisturbance, RandomDisturbance, SumDisturbance
from ..model.noise import GaussianNoise
from ..model.robot import RobotModel
from ..model.trajectory import sample
from ..sim import Rodas3
from ..spec.experiment import (
    Experiment,
    TomlReader,
    bundled_experiment,
    load_experiment,
    read_toml_document,
)

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - Python 3.10
    pass

#: The parameters a sweep may vary, with what each one sets.
PARAMETERS: dict[str, str] = {
    "gain_scale": "factor on the case's Kp0 and Kd0 (> 0)",
    "schedule": '"fixed" (beta = 1), "paper", "doubling", or a list beta(0), beta(1), ...',
    "case": "a case of the base experiment (default: its first)",
    "payload_mass": "payload [kg] at [payload] frame, from [payload] from_trial on",
    "disturbance_amplitude": "factor on the base experiment's disturbance",
    "noise_q_std": "measurement noise on q [rad]",
    "noise_dq_std": "measurement noise on q' [rad/s]",
    "initial_error": "offset [rad] added to every joint's initial position",
    "seed": "seed of the random disturbance and of the noise",
    "robot": "a key of the base table (which base experiment)",
}
_NUMERIC = {
    "gain_scale",
    "payload_mass",
    "disturbance_amplitude",
    "noise_q_std",
    "noise_dq_std",
    "initial_error",
}
_VALUE_TYPES: dict[str, tuple[type, ...]] = {
    **{name: (int, float) for name in _NUMERIC},
    "schedule": (str, list),
    "case": (str,),
    "seed": (int,),
    "robot": (str,),
}
_TOP_KEYS: dict[str, tuple[type, ...]] = {
    "name": (str,),
    "description": (str,),
    "base": (str, dict),
    "tolerance": (int, float),
    "run": (dict,),
    "payload": (dict,),
    "parameters": (dict,),
    "random": (dict,),
    "figure": (dict,),
}
_RUN_KEYS: dict[str, tuple[type, ...]] = {"trials": (int,), "duration": (int, float)}
_PAYLOAD_KEYS: dict[str, tuple[type, ...]] = {
    "frame": (str,),
    "from_trial": (int,),
    "offset": (list,),
}
_GRID_KEYS: dict[str, tuple[type, ...]] = {
    "start": (int, float),
    "stop": (int, float),
    "num": (int,),
    "log": (bool,),
}
_RANDOM_KINDS = ("uniform", "log_uniform", "integers", "choice")
_FIGURE_KEYS: dict[str, tuple[type, ...]] = {"x": (str,), "y": (str,), "by": (str,)}
_SCHEDULES: dict[str, Callable[[int], float]] = {
    "paper": paper_schedule,
    "doubling": doubling_schedule,
}
BACKENDS = ("batched", "processes", "dask")
POINT_FORMAT = "pd-ilc-sweep-point"
SWEEP_FORMAT = "pd-ilc-sweep"
FORMAT_VERSION = 1
_INSTALL_HINT = 'install the sweep extra: python -m pip install "pd-ilc[sweep]"'


def _require(module: str) -> Any:
    """Import an optional dependency of sweeps, or raise ConfigError with the install hint."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ConfigError(
            f"sweeps need the Python package {module!r}, which is not installed; {_INSTALL_HINT}",
            name="module",
            value=module,
        ) from exc


# -- the description ----------------------------------------------------------------------
@dataclass(frozen=True)
class BaseFile:
    """A base experiment of a sweep, carried with its text (workers may lack the file).

    Attributes:
        key: its name in the sweep (the ``robot`` parameter's value).
        path: the TOML file (absolute).
        sha256: SHA-256 of its text.
        text: the file's text.
    """

    key: str
    path: str
    sha256: str
    text: str = field(repr=False)


@dataclass(frozen=True)
class PayloadSpec:
    """Where ``payload_mass`` is attached and from which trial on.

    Attributes:
        frame: a frame of the robot (a URDF link or joint name).
        from_trial: the first trial that carries it (0: every trial).
        offset: (3,) centre of mass in the frame [m].
    """

    frame: str
    from_trial: int = 0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RandomSpec:
    """A randomly sampled parameter: ``kind`` in uniform, log_uniform, integers, choice."""

    name: str
    kind: str
    args: tuple[Any, ...]


@dataclass(frozen=True)
class Point:
    """One experiment of a sweep.

    Attributes:
        index: its number, in expansion order (grid order, then samples).
        params: parameter name -> value, in the sweep's order.
    """

    index: int
    params: Mapping[str, Any]


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep description (plain data: it travels to workers as is).

    Attributes:
        name: the sweep's name.
        bases: the base experiments (one, or one per ``robot`` value).
        grid: (name, values) of the grid parameters, crossed in order (the last varies
            fastest).
        random: the sampled parameters.
        samples: random samples per grid point (0 without random parameters).
        random_seed: seed of the samples.
        tolerance: max |e| [rad] that counts as reached (``trials_to_tolerance``).
        trials: overrides the base's number of trials, or None.
        duration: overrides the base's trial length [s], or None.
        payload: where ``payload_mass`` goes, or None.
        figure: (x, y, by) parameter names for the figures (None where not chosen).
        source: the sweep file.
        text: the sweep file's text.
        description: free text.
    """

    name: str
    bases: tuple[BaseFile, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    random: tuple[RandomSpec, ...] = ()
    samples: int = 0
    random_seed: int = 0
    tolerance: float = 0.01
    trials: int | None = None
    duration: float | None = None
    payload: PayloadSpec | None = None
    figure: tuple[str | None, str | None, str | None] = (None, None, None)
    source: str = ""
    text: str = field(default="", repr=False)
    description: str = ""

    def __post_init__(self) -> None:
        if not self.bases:
            raise ConfigError("a sweep needs a base experiment", name="base", value=None)
        if not (np.isfinite(self.tolerance) and self.tolerance > 0):
            raise ConfigError(
                f"tolerance must be a positive error [rad], got {self.tolerance!r}",
                name="tolerance",
                value=self.tolerance,
            )

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The varied parameters: grid first, then random, in file order."""
        return tuple(name for name, _ in self.grid) + tuple(r.name for r in self.random)

    def figure_axes(self) -> tuple[str | None, str | None, str | None]:
        """The figures' (x, y, by): ``[figure]``, else the first numeric parameters and the law.

        ``by`` defaults to ``schedule``, ``case`` or ``robot`` when varied; x and y to the
        first varied numeric parameters (y None when there is only one, x None if none).
        """
        x, y, by = self.figure
        names = list(self.parameter_names)
        numeric = [n for n in names if n in _NUMERIC and n not in (x, y)]
        if by is None:
            by = next((n for n in ("schedule", "case", "robot") if n in names and n != x), None)
        if x is None and numeric:
            x = numeric.pop(0)
        if y is None and numeric and x is not None:
            y = numeric.pop(0)
        return x, y, by

    def points(self) -> tuple[Point, ...]:
        """Every point: the grid's Cartesian product, each with ``samples`` random draws.

        The draws come from ``numpy.random.default_rng(random_seed)``, sample by sample and
        parameter by parameter in file order, so a sweep always expands the same way.
        """
        combos: list[dict[str, Any]] = [{}]
        for name, values in self.grid:
            combos = [{**c, name: v} for c in combos for v in values]
        if self.random:
            rng = np.random.default_rng(self.random_seed)
            draws = [{r.name: _draw(rng, r) for r in self.random} for _ in range(self.samples)]
            combos = [{**c, **d} for c in combos for d in draws]
        return tuple(Point(index=i, params=dict(c)) for i, c in enumerate(combos))

    def fingerprint(self) -> str:
        """SHA-256 over what determines the results (bases, settings, every point)."""
        body = {
            "bases": [[b.key, b.sha256] for b in self.bases],
            "tolerance": self.tolerance,
            "trials": self.trials,
            "duration": self.duration,
            "payload": None if self.payload is None else dataclasses.asdict(self.payload),
            "points": [dict(p.params) for p in self.points()],
        }
        return hashlib.sha256(canonical_json(body)).hexdigest()


def _draw(rng: np.random.Generator, spec: RandomSpec) -> Any:
    a = spec.args
    if spec.kind == "uniform":
        return float(rng.uniform(a[0], a[1]))
    if spec.kind == "log_uniform":
        return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
    if spec.kind == "integers":
        return int(rng.integers(a[0], a[1]))
    return a[int(rng.integers(0, len(a)))]


def _normalise(name: str, value: Any) -> Any:
    """A parameter value as the table holds it (numbers float, seeds int, lists as lists)."""
    if name in _NUMERIC:
        return float(value)
    if name == "schedule" and isinstance(value, list):
        return [float(b) for b in value]
    return value


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file, and load its base experiments once to check them.

    Raises:
        ConfigError: not valid TOML, an unknown key or parameter, a value of the wrong type,
            an empty list, or a parameter the base cannot take (the message names the key
            and its line).
        RobotFileNotFoundError, RobotModelError: a base experiment's robot cannot be loaded.
    """
    file, doc, reader = read_toml_document(path, "sweep")
    text = reader.text
    reader.check(doc, _TOP_KEYS, ())
    if "base" not in doc:
        raise ConfigError(
            f"{file}: missing 'base': name the base experiment, e.g. base = \"paper\" (bundled) "
            'or base = "my_experiment.toml" (beside the sweep file)',
            name="base",
            value=None,
        )
    bases = _read_bases(reader, doc["base"])
    run = dict(doc.get("run", {}))
    reader.check(run, _RUN_KEYS, ("run",))
    for key in run:
        if not run[key] > 0:
            raise reader.error(("run",), key, f"must be positive, got {run[key]!r}", run[key])
    payload = None
    if "payload" in doc:
        table = dict(doc["payload"])
        reader.check(table, _PAYLOAD_KEYS, ("payload",))
        if "frame" not in table:
            raise reader.error((), "payload", 'needs a frame, e.g. frame = "tool0"')
        offset = table.get("offset", [0.0, 0.0, 0.0])
        if len(offset) != 3 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in offset
        ):
            raise reader.error(("payload",), "offset", f"expected 3 numbers [m], got {offset!r}")
        from_trial = int(table.get("from_trial", 0))
        if from_trial < 0:
            raise reader.error(("payload",), "from_trial", f"must be >= 0, got {from_trial}")
        payload = PayloadSpec(
            frame=table["frame"],
            from_trial=from_trial,
            offset=(float(offset[0]), float(offset[1]), float(offset[2])),
        )
    grid = _read_grid(reader, dict(doc.get("parameters", {})))
    randoms, samples, seed = _read_random(reader, dict(doc.get("random", {})))
    names = [n for n, _ in grid] + [r.name for r in randoms]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise reader.error(
            ("random",), duplicated[0], "is varied both in [parameters] and in [random]"
        )
    tolerance = float(doc.get("tolerance", 0.01))
    if not tolerance > 0:
        raise reader.error((), "tolerance", f"must be a positive error [rad], got {tolerance!r}")
    figure_table = dict(doc.get("figure", {}))
    reader.check(figure_table, _FIGURE_KEYS, ("figure",))
    for key, value in figure_table.items():
        if value not in names:
            raise reader.error(
                ("figure",), key, f"{value!r} is not a varied parameter; varied: {names}"
            )
    sweep = Sweep(
        name=str(doc.get("name", file.stem)),
        bases=bases,
        grid=grid,
        random=randoms,
        samples=samples,
        random_seed=seed,
        tolerance=tolerance,
        trials=run.get("trials"),
        duration=None if "duration" not in run else float(run["duration"]),
        payload=payload,
        figure=(figure_table.get("x"), figure_table.get("y"), figure_table.get("by")),
        source=str(file),
        text=text,
        description=str(doc.get("description", "")),
    )
    _check_against_bases(reader, sweep)
    return sweep


def _read_bases(reader: TomlReader, raw: Any) -> tuple[BaseFile, ...]:
    entries = {"base": raw} if isinstance(raw, str) else dict(raw)
    if not entries:
        raise reader.error((), "base", "the base table is empty; name at least one experiment")
    bases = []
    for key, value in entries.items():
        where: tuple[str, ...] = () if isinstance(raw, str) else ("base",)
        if not isinstance(value, str):
            raise reader.error(
                where, key, f"expected a file name or a bundled name, got {value!r}"
            )
        if value.endswith(".toml") or "/" in value:
            path = reader.local_path(where, key, value)
        else:
            try:
                path = bundled_experiment(value)
            except ConfigError as exc:
                raise reader.error(
                    where, key, f"{exc}; or give a .toml file beside the sweep file", value
                ) from exc
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise reader.error(where, key, f"cannot read {path}: {exc.strerror}", value) from exc
        digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
        bases.append(BaseFile(key=key, path=str(path), sha256=digest, text=text))
    return tuple(bases)


def _check_value(reader: TomlReader, where: tuple[str, ...], name: str, value: Any) -> None:
    types = _VALUE_TYPES[name]
    ok = isinstance(value, types) and not isinstance(value, bool)
    if ok and isinstance(value, list):
        ok = bool(value) and all(
            isinstance(b, (int, float)) and not isinstance(b, bool) for b in value
        )
    if not ok:
        kinds = {"gain_scale": "numbers", "seed": "integers", "case": "names", "robot": "names"}
        expected = kinds.get(
            name, "strings or lists of numbers" if name == "schedule" else "numbers"
        )
        raise reader.error(where, name, f"expected {expected}, got {value!r}", value)


def _read_grid(
    reader: TomlReader, table: dict[str, Any]
) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    grid = []
    for name, spec in table.items():
        if name not in PARAMETERS:
            raise reader.error(
                ("parameters",), name, f"unknown parameter; known: {sorted(PARAMETERS)}", spec
            )
        if isinstance(spec, dict):
            where = ("parameters", name)
            reader.check(spec, _GRID_KEYS, where)
            missing = sorted({"start", "stop", "num"} - set(spec))
            if missing or name not in _NUMERIC:
                why = f"needs {missing}" if missing else "a range is for numeric parameters"
                raise reader.error(("parameters",), name, f"{why}; or give a list of values")
            if spec["num"] < 1:
                raise reader.error(where, "num", f"must be >= 1, got {spec['num']}")
            if spec.get("log", False):
                if not (spec["start"] > 0 and spec["stop"] > 0):
                    raise reader.error(where, "start", "a log range needs start, stop > 0")
                array = np.geomspace(spec["start"], spec["stop"], spec["num"])
            else:
                array = np.linspace(spec["start"], spec["stop"], spec["num"])
            values: list[Any] = [float(v) for v in array]
        elif isinstance(spec, list):
            if not spec:
                raise reader.error(("parameters",), name, "the list of values is empty")
            values = list(spec)
        else:
            values = [spec]
        for value in values:
            _check_value(reader, ("parameters",), name, value)
        grid.append((name, tuple(_normalise(name, v) for v in values)))
    return tuple(grid)


def _read_random(
    reader: TomlReader, table: dict[str, Any]
) -> tuple[tuple[RandomSpec, ...], int, int]:
    samples = table.pop("samples", None)
    seed = table.pop("seed", 0)
    for key, value in (("samples", samples), ("seed", seed)):
        if value is not None and (not isinstance(value, int) or isinstance(value, bool)):
            raise reader.error(("random",), key, f"expected an integer, got {value!r}", value)
    specs = []
    for name, spec in table.items():
        if name not in PARAMETERS:
            raise reader.error(
                ("random",),
                name,
                f"unknown key; allowed here: samples, seed, {sorted(PARAMETERS)}",
                spec,
            )
        where = ("random", name)
        if not isinstance(spec, dict) or len(spec) != 1:
            raise reader.error(
                ("random",), name, f"expected one of {{ {' | '.join(_RANDOM_KINDS)} = [...] }}"
            )
        ((kind, args),) = spec.items()
        reader.check(spec, dict.fromkeys(_RANDOM_KINDS, (list,)), where)
        if kind == "choice":
            if not args:
                raise reader.error(where, kind, "the list of choices is empty")
            for value in args:
                _check_value(reader, where, name, value)
            args = [_normalise(name, v) for v in args]
        else:
            numbers = len(args) == 2 and all(
                isinstance(a, (int, float)) and not isinstance(a, bool) for a in args
            )
            if not numbers or not args[0] < args[1]:
                raise reader.error(
                    where, kind, f"expected [low, high] with low < high, got {args}"
                )
            if kind == "integers" and name != "seed":
                raise reader.error(where, kind, "integers are for the seed; use uniform")
            if kind != "integers" and name not in _NUMERIC:
                raise reader.error(where, kind, f"{name} is not numeric; use choice = [...]")
            if kind == "log_uniform" and args[0] <= 0:
                raise reader.error(where, kind, f"a log-uniform range needs low > 0, got {args}")
        specs.append(RandomSpec(name=name, kind=kind, args=tuple(args)))
    if specs and (samples is None or samples < 1):
        raise reader.error(
            ("random",), "samples", "random parameters need samples = N (N >= 1)", samples
        )
    if not specs and samples:
        raise reader.error(("random",), "samples", "no random parameter to sample", samples)
    return tuple(specs), int(samples or 0), int(seed)


def _check_against_bases(reader: TomlReader, sweep: Sweep) -> None:
    """What only the base experiments can tell: robot keys, case names, a disturbance."""
    varied = dict(sweep.grid)
    for spec in sweep.random:
        varied[spec.name] = spec.args if spec.kind == "choice" else ()
    keys = [b.key for b in sweep.bases]
    where = ("parameters",) if "robot" in dict(sweep.grid) else ("random",)
    if len(keys) > 1 and "robot" not in varied:
        raise reader.error((), "base", f"a table of bases {keys} needs the parameter robot")
    for value in varied.get("robot", ()):
        if value not in keys:
            raise reader.error(where, "robot", f"{value!r} is not a key of base; keys: {keys}")
    if "payload_mass" in varied and sweep.payload is None:
        raise reader.error(
            ("parameters",), "payload_mass", 'needs a [payload] table with frame = "..."'
        )
    for base in sweep.bases:
        exp = _base_experiment(base)
        cases = [c.name for c in exp.cases]
        for value in varied.get("case", ()):
            if value not in cases:
                raise reader.error(
                    ("parameters",), "case", f"base {base.key!r} has no case {value!r}: {cases}"
                )
        if "disturbance_amplitude" in varied and exp.disturbance is None:
            raise reader.error(
                ("parameters",),
                "disturbance_amplitude",
                f"base experiment {base.path} has no [disturbance] to scale; add one there",
            )


# -- running points (the same code on every backend) -----------------------------------------
#: Base experiments loaded in this process, by (path, sha256): built once per worker.
_MODELS: dict[tuple[str, str], Experiment] = {}
#: Plants with a payload, by (base, mass, frame, offset).
_PLANTS: dict[tuple[Any, ...], Any] = {}


def _base_experiment(base: BaseFile) -> Experiment:
    """The base experiment, from this process's cache (loaded on first use)."""
    key = (base.path, base.sha256)
    exp = _MODELS.get(key)
    if exp is None:
        path = Path(base.path)
        same = path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == base.sha256
        if not same:  # a worker on another machine: use the text the sweep carried
            folder = Path(tempfile.mkdtemp(prefix="pd-ilc-sweep-"))
            path = folder / Path(base.path).name
            path.write_text(base.text, encoding="utf-8")
        exp = load_experiment(path)
        _MODELS[key] = exp
    return exp


def loaded_experiments() -> int:
    """How many base experiments this process has built (the worker cache's size)."""
    return len(_MODELS)


def _init_worker(sweep: Sweep) -> None:
    """Process-pool initializer: build the base experiments once per worker."""
    for base in sweep.bases:
        _base_experiment(base)


@dataclass(frozen=True)
class _Prepared:
    """A point turned into run_ilc's arguments."""

    point: Point
    case: str
    law_kind: str
    law: LearningLaw
    robot: Any
    trajectory: Any
    plant: Any
    n_trials: int
    duration: float
    dt: float
    integrator: Any
    disturbance: Disturbance | None
    noise: GaussianNoise | None
    initial_state: tuple[Any, Any] | None
    torque_limit: Any
    batch_key: tuple[Any, ...] | None  # None: runs alone (a plant that changes)


def _scaled(disturbance: Disturbance, factor: float) -> Disturbance:
    if isinstance(disturbance, PaperDisturbance):
        return dataclasses.replace(disturbance, amplitude=disturbance.amplitude * factor)
    if isinstance(disturbance, RandomDisturbance):
        std = tuple(s * factor for s in np.broadcast_to(disturbance.std, (disturbance.nv,)))
        return dataclasses.replace(disturbance, std=std)
    if isinstance(disturbance, SumDisturbance):
        return SumDisturbance(tuple(_scaled(p, factor) for p in disturbance.parts))
    raise ConfigError(
        f"cannot scale a disturbance of type {type(disturbance).__name__}; "
        "disturbance_amplitude scales the experiment file's paper and random disturbances",
        name="disturbance_amplitude",
        value=factor,
    )


def _reseeded(disturbance: Disturbance, seed: int) -> Disturbance:
    if isinstance(disturbance, RandomDisturbance):
        return dataclasses.replace(disturbance, seed=seed)
    if isinstance(disturbance, SumDisturbance):
        return SumDisturbance(tuple(_reseeded(p, seed) for p in disturbance.parts))
    return disturbance


def _positive(name: str, value: float, *, strict: bool) -> float:
    ok = np.isfinite(value) and (value > 0 if strict else value >= 0)
    if not ok:
        raise ConfigError(
            f"parameter {name} = {value!r} must be finite and {'>' if strict else '>='} 0; "
            f"fix it in the sweep file ({PARAMETERS[name]})",
            name=name,
            value=value,
        )
    return float(value)


def _prepare(sweep: Sweep, point: Point) -> _Prepared:
    """Build a point's law, plant, disturbance, noise and start (ConfigError if invalid)."""
    p = dict(point.params)
    base = sweep.bases[0]
    if "robot" in p:
        base = next(b for b in sweep.bases if b.key == p["robot"])
    exp = _base_experiment(base)
    names = [c.name for c in exp.cases]
    case_name = p.get("case", names[0])
    if case_name not in names:
        raise ConfigError(f"case {case_name!r} is not in {names}", name="case", value=case_name)
    law0 = exp.cases[names.index(case_name)].law
    if isinstance(law0, SwitchedPDLaw):
        kp0, kd0, own_schedule = law0.kp0, law0.kd0, law0.schedule
    elif isinstance(law0, FixedPDLaw):
        kp0, kd0, own_schedule = law0.kp, law0.kd, None
    else:  # pragma: no cover - experiment files make only these two
        raise ConfigError(f"cannot sweep a {type(law0).__name__}", name="case", value=case_name)
    scale = _positive("gain_scale", p.get("gain_scale", 1.0), strict=True)
    kp = np.asarray(kp0, dtype=float) * scale
    kd = np.asarray(kd0, dtype=float) * scale
    schedule = p.get("schedule", "fixed" if own_schedule is None else own_schedule)
    law: LearningLaw
    if isinstance(schedule, str) and schedule == "fixed":
        law, kind = FixedPDLaw(kp=kp, kd=kd, name=case_name), "fixed"
    else:
        if isinstance(schedule, str):
            if schedule not in _SCHEDULES:
                raise ConfigError(
                    f"schedule {schedule!r} is not one of fixed, {', '.join(_SCHEDULES)} or "
                    "a list of numbers",
                    name="schedule",
                    value=schedule,
                )
            schedule = _SCHEDULES[schedule]
        law, kind = SwitchedPDLaw(kp0=kp, kd0=kd, schedule=schedule, name=case_name), "switched"
    n_trials = sweep.trials if sweep.trials is not None else exp.n_trials
    duration = sweep.duration if sweep.duration is not None else exp.duration
    law.check(n_trials, exp.robot.nv)

    disturbance = exp.disturbance
    if disturbance is not None and "seed" in p:
        disturbance = _reseeded(disturbance, int(p["seed"]))
    if "disturbance_amplitude" in p and disturbance is not None:
        factor = float(p["disturbance_amplitude"])
        if not np.isfinite(factor):
            raise ConfigError(
                f"disturbance_amplitude = {factor!r} must be finite",
                name="disturbance_amplitude",
                value=factor,
            )
        disturbance = _scaled(disturbance, factor)

    noise = exp.measurement_noise
    if "noise_q_std" in p or "noise_dq_std" in p or (noise is not None and "seed" in p):
        q_std = p.get("noise_q_std", 0.0 if noise is None else noise.q_std)
        dq_std = p.get("noise_dq_std", 0.0 if noise is None else noise.dq_std)
        seed = int(p["seed"]) + 1 if "seed" in p else (0 if noise is None else noise.seed)
        noise = GaussianNoise(
            q_std=_positive("noise_q_std", q_std, strict=False),
            dq_std=_positive("noise_dq_std", dq_std, strict=False),
            seed=seed,
        )

    initial_state = exp.initial_state
    if "initial_error" in p:
        offset = float(p["initial_error"])
        if not np.isfinite(offset):
            raise ConfigError(
                f"initial_error = {offset!r} must be finite [rad]",
                name="initial_error",
                value=offset,
            )
        if initial_state is None:
            start = sample(exp.trajectory, np.array([0.0]), nv=exp.robot.nv)
            q0, dq0 = start.q[0], start.dq[0]
        else:
            q0, dq0 = (np.asarray(x, dtype=float) for x in initial_state)
        initial_state = (q0 + offset, np.array(dq0, dtype=float))

    robot, plant = exp.robot, exp.plant
    constant = plant is None or isinstance(plant, RobotModel)
    shared: tuple[Any, ...] = (base.path, base.sha256, n_trials, duration)
    batch_key: tuple[Any, ...] | None = shared
    mass = _positive("payload_mass", float(p.get("payload_mass", 0.0)), strict=False)
    if mass > 0.0:
        if not constant:
            raise ConfigError(
                f"base experiment {base.path} already changes its plant between trials "
                "([plant] schedule); payload_mass needs a base without one",
                name="payload_mass",
                value=mass,
            )
        assert sweep.payload is not None  # load_sweep checked it
        spec = sweep.payload
        nominal = plant if plant is not None else robot
        if spec.from_trial == 0:
            plant = _payload_plant(base, nominal, mass, spec)
            batch_key = (*shared, "payload", mass)
        else:
            from ..model.plant_changes import PayloadSchedule

            plant = PayloadSchedule(nominal, spec.frame, {spec.from_trial: mass}, spec.offset)
            batch_key = None  # one robot per batch: a plant that changes runs alone
    elif not constant:
        batch_key = None
    elif plant is not None:
        batch_key = (*shared, "base-plant")
    return _Prepared(
        point=point,
        case=case_name,
        law_kind=kind,
        law=law,
        robot=robot,
        trajectory=exp.trajectory,
        plant=plant,
        n_trials=n_trials,
        duration=duration,
        dt=exp.dt,
        # Points run batched or alone; for the same bits either way (tables that do not
        # depend on chunking or backend), "auto" means the NumPy stepper here, unless long
        # steps (max_stride > 1) or Dopri5 ask for the C++ kernel (whose results do not
        # depend on batching either).
        integrator=dataclasses.replace(exp.integrator, backend="python")
        if isinstance(exp.integrator, Rodas3)
        and exp.integrator.backend == "auto"
        and exp.integrator.max_stride == 1
        else exp.integrator,
        disturbance=disturbance,
        noise=noise,
        initial_state=initial_state,
        torque_limit=exp.torque_limit,
        batch_key=batch_key,
    )


def _payload_plant(base: BaseFile, nominal: Any, mass: float, spec: PayloadSpec) -> Any:
    from ..model.plant_changes import with_payload

    key = (base.path, base.sha256, mass, spec.frame, spec.offset)
    plant = _PLANTS.get(key)
    if plant is None:
        plant = with_payload(nominal, mass, spec.frame, offset=spec.offset)
        _PLANTS[key] = plant
    return plant


def _host() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _trial_entry(record: TrialRecord) -> dict[str, Any]:
    m = record.metrics
    return {
        "trial": int(record.index),
        "beta": float(record.beta),
        "max_abs_error": [float(x) for x in m.max_abs_error],
        "max_abs_velocity_error": [float(x) for x in m.max_abs_velocity_error],
        "rms_error": [float(x) for x in m.rms_error],
    }


def _result(
    point: Point,
    *,
    case: str | None,
    law: str | None,
    n_trials: int | None,
    trials: Sequence[dict[str, Any]],
    error: BaseException | None,
    wall_time: float,
) -> dict[str, Any]:
    """A point's outcome as JSON-able data (what a point file holds)."""
    failed_trial = None
    if error is not None and n_trials is not None:
        failed_trial = getattr(error, "trial", None)
        if failed_trial is None:
            failed_trial = len(trials)
    return {
        "format": POINT_FORMAT,
        "point": point.index,
        "params": dict(point.params),
        "case": case,
        "law": law,
        "n_trials": n_trials,
        "trials": list(trials),
        "status": "ok" if error is None else "failed",
        "error": "" if error is None else f"{type(error).__name__}: {error}",
        "failed_trial": failed_trial,
        "wall_time": float(wall_time),
        "host": _host(),
    }


def _run_alone(prep: _Prepared) -> tuple[list[dict[str, Any]], BaseException | None]:
    """One point through run_ilc; the trials done before an error are kept."""
    from ..ilc.engine import run_ilc

    done: list[dict[str, Any]] = []

    def keep(j: int, n: int, record: TrialRecord) -> None:
        done.append(_trial_entry(record))

    try:
        run_ilc(
            prep.robot,
            prep.trajectory,
            prep.law,
            n_trials=prep.n_trials,
            duration=prep.duration,
            dt=prep.dt,
            disturbance=prep.disturbance,
            initial_state=prep.initial_state,
            integrator=prep.integrator,
            progress=keep,
            plant=prep.plant,
            measurement_noise=prep.noise,
            torque_limit=prep.torque_limit,
        )
    except Exception as exc:  # a failing point is a row, not a failed sweep
        return done, exc
    return done, None


def _run_batch(group: Sequence[_Prepared]) -> list[History]:
    from ..ilc.batch import Experiment as BatchMember
    from ..ilc.batch import run_ilc_batch

    first = group[0]
    robot = first.plant if first.plant is not None else first.robot
    return run_ilc_batch(
        robot,
        first.trajectory,
        [
            BatchMember(
                law=prep.law,
                disturbance=prep.disturbance,
                initial_state=prep.initial_state,
                measurement_noise=prep.noise,
                torque_limit=prep.torque_limit,
            )
            for prep in group
        ],
        n_trials=first.n_trials,
        duration=first.duration,
        dt=first.dt,
        integrator=first.integrator,
    )


def run_points(sweep: Sweep, points: Sequence[Point]) -> list[dict[str, Any]]:
    """Run a chunk of points; one JSON-able result per point, in order (every backend's task).

    Points that share a robot, a plant and a grid are stepped together
    (:func:`pd_ilc.ilc.batch.run_ilc_batch`); a point whose plant changes between trials runs
    alone (:func:`pd_ilc.ilc.engine.run_ilc`). Both give each point the arithmetic it gets
    alone, so the results do not depend on how the points were chunked. A batch in which a
    point fails is run again point by point, so only the failing point is a failed result.
    Errors (``Exception``) are caught per point; KeyboardInterrupt is not.
    """
    results: dict[int, dict[str, Any]] = {}
    groups: dict[Any, list[_Prepared]] = {}
    for point in points:
        start = time.perf_counter()
        try:
            prep = _prepare(sweep, point)
        except Exception as exc:  # a bad parameter is a failed row
            results[point.index] = _result(
                point,
                case=point.params.get("case"),
                law=None,
                n_trials=None,
                trials=[],
                error=exc,
                wall_time=time.perf_counter() - start,
            )
            continue
        key = prep.batch_key if prep.batch_key is not None else ("alone", point.index)
        groups.setdefault(key, []).append(prep)
    for key, group in groups.items():
        start = time.perf_counter()
        histories = None
        if key[0] != "alone" and len(group) > 1:
            try:
                histories = _run_batch(group)
            except Exception:  # rerun one by one: only the failing point fails
                histories = None
        share = (time.perf_counter() - start) / len(group)
        for i, prep in enumerate(group):
            if histories is not None:
                trials = [_trial_entry(r) for r in histories[i].trials]
                error, wall = None, share
            else:
                begin = time.perf_counter()
                trials, error = _run_alone(prep)
                wall = share + time.perf_counter() - begin
            results[prep.point.index] = _result(
                prep.point,
                case=prep.case,
                law=prep.law_kind,
                n_trials=prep.n_trials,
                trials=trials,
                error=error,
                wall_time=wall,
            )
    return [results[p.index] for p in points]


# -- progress and backends -----------------------------------------------------------------
@dataclass(frozen=True)
class SweepProgress:
    """Where a sweep stands, after each finished chunk.

    Attributes:
        done: points finished in this run.
        total: points this run has to do (the missing ones when resuming).
        failed: finished points that failed.
        reused: points already on disk (resume), not run again.
        elapsed: time since the run started [s].
        eta: estimated time left [s], None before the first point.
    """

    done: int
    total: int
    failed: int
    reused: int
    elapsed: float
    eta: float | None

    def __str__(self) -> str:
        eta = "?" if self.eta is None else f"{self.eta:.0f} s"
        extra = f", {self.reused} from disk" if self.reused else ""
        return (
            f"{self.done}/{self.total} points ({self.failed} failed{extra}), "
            f"{self.elapsed:.0f} s elapsed, ~{eta} left"
        )


SweepProgressCallback = Callable[[SweepProgress], None]


def _chunks(points: Sequence[Point], size: int) -> list[list[Point]]:
    return [list(points[i : i + size]) for i in range(0, len(points), size)]


def _batched(
    sweep: Sweep, chunks: list[list[Point]]
) -> Generator[list[dict[str, Any]], None, None]:
    for chunk in chunks:
        yield run_points(sweep, chunk)


def _processes(
    sweep: Sweep, chunks: list[list[Point]], workers: int
) -> Generator[list[dict[str, Any]], None, None]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("spawn")  # no fork of a threaded parent
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_init_worker, initargs=(sweep,)
    ) as pool:
        futures = [pool.submit(run_points, sweep, chunk) for chunk in chunks]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def _dask(
    sweep: Sweep, chunks: list[list[Point]], client: Any, scheduler: str | None
) -> Generator[list[dict[str, Any]], None, None]:
    distributed = _require("distributed")
    own = client is None
    if own:
        if not scheduler:
            raise ConfigError(
                "the dask backend needs a scheduler: pass client=distributed.Client(...) or "
                "scheduler='tcp://HOST:8786' (CLI: --scheduler); start one with `dask "
                "scheduler` and `dask worker tcp://HOST:8786`, or use --backend processes",
                name="scheduler",
                value=scheduler,
            )
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except OSError as exc:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {scheduler}: {exc}; check the address "
                "(tcp://HOST:PORT) and that `dask scheduler` runs there",
                name="scheduler",
                value=scheduler,
            ) from exc
    try:
        futures = [
            client.submit(run_points, sweep, chunk, pure=False, retries=2) for chunk in chunks
        ]
        try:
            for future in distributed.as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        if own:
            client.close()


def _dask_workers(client: Any) -> int:
    return max(1, len(client.scheduler_info().get("workers", {})))


@dataclass(frozen=True)
class SweepBackend:
    """Where a sweep's points run, and in chunks of how many (validated when built).

    Attributes:
        name: ``"batched"`` (this process), ``"processes"`` (a local pool of ``workers``
            processes) or ``"dask"`` (``client``, or a new client of ``scheduler``).
        client: a ``distributed.Client`` for the dask backend (not closed here).
        scheduler: address ``tcp://HOST:PORT`` of a Dask scheduler (when no client).
        workers: processes of the processes backend; default the CPU count.
        chunk_size: points per task; default 8 in-process, else about four tasks per
            worker (at most 8 points each).

    Raises:
        ConfigError: an unknown backend, or workers / chunk_size not a positive integer.
    """

    name: str = "batched"
    client: Any = None
    scheduler: str | None = None
    workers: int | None = None
    chunk_size: int | None = None

    def __post_init__(self) -> None:
        if self.name not in BACKENDS:
            raise ConfigError(
                f"backend must be one of {list(BACKENDS)}, got {self.name!r}",
                name="backend",
                value=self.name,
            )
        workers = self.workers
        if workers is not None and (int(workers) != workers or workers < 1):
            raise ConfigError(
                f"workers must be a positive integer, got {workers!r}",
                name="workers",
                value=workers,
            )
        size = self.chunk_size
        if size is not None and (int(size) != size or size < 1):
            raise ConfigError(
                f"chunk_size must be a positive integer, got {size!r}",
                name="chunk_size",
                value=size,
            )

    def stream(
        self, sweep: Sweep, points: Sequence[Point]
    ) -> Generator[list[dict[str, Any]], None, None]:
        """Run ``points`` and yield each finished chunk's point results (:func:`run_points`).

        Chunks arrive in the order they finish (not the points' order). Nothing is written:
        :func:`pd_ilc.results.run_sweep` stores them. Close the generator to stop the pool
        or cancel the Dask tasks.
        """
        n_workers = self.workers or os.cpu_count() or 1
        if self.name == "dask" and self.client is not None:
            n_workers = _dask_workers(self.client)
        size = self.chunk_size
        if size is None:
            size = (
                8 if self.name == "batched" else max(1, min(8, -(-len(points) // (4 * n_workers))))
            )
        chunks = _chunks(points, size)
        if self.name == "batched":
            return _batched(sweep, chunks)
        if self.name == "processes":
            return _processes(sweep, chunks, n_workers)
        return _dask(sweep, chunks, self.client, self.scheduler)


__all__ = [
    "BACKENDS",
    "PARAMETERS",
    "BaseFile",
    "PayloadSpec",
    "Point",
    "RandomSpec",
    "Sweep",
    "SweepBackend",
    "SweepProgress",
    "SweepProgressCallback",
    "load_sweep",
    "loaded_experiments",
    "run_points",
]
