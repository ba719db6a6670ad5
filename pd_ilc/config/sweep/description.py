"""What a sweep file describes: its base experiments, its parameters, and its points."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..._files import atomic_write_text, canonical_json, storage_faults
from ...errors import ConfigError
from ..experiment import Experiment, load_experiment
from ..keys import Key

_NUMBER = (int, float)

#: The parameters a sweep varies (``[parameters]``, ``[random]``): the type of a value,
#: what it sets and its unit. Absent, a parameter is the base experiment's.
PARAMETERS: dict[str, Key] = {
    "gain_scale": Key(_NUMBER, "factor on the case's Kp0 and Kd0 (> 0)", default=1.0),
    "schedule": Key(
        (str, list),
        '"fixed" (beta = 1), "paper", "doubling", or a list beta(0), beta(1), ...',
        default_text="the case's",
    ),
    "case": Key(
        (str,), "a case of the base experiment (default: its first)", default_text="the first"
    ),
    "law": Key(
        (str,),
        "a law of the registry (pd_ilc.ilc.laws.LAWS) on the case's gains (default its own)",
        default_text="the case's",
    ),
    "payload_mass": Key(
        _NUMBER,
        "payload [kg] at [payload] frame, from [payload] from_trial on",
        "kg",
        default_text="none",
    ),
    "disturbance_amplitude": Key(
        _NUMBER, "factor on the base experiment's disturbance", default=1.0
    ),
    "noise_q_std": Key(_NUMBER, "measurement noise on q [rad]", "rad", default_text="the base's"),
    "noise_dq_std": Key(
        _NUMBER, "measurement noise on q' [rad/s]", "rad/s", default_text="the base's"
    ),
    "initial_error": Key(
        _NUMBER, "offset [rad] added to every joint's initial position", "rad", default=0.0
    ),
    "seed": Key(
        (int,), "seed of the random disturbance and of the noise", default_text="the base's"
    ),
    "robot": Key(
        (str,),
        "a key of the base table (which base experiment)",
        default_text="the only base",
    ),
}
#: The parameters whose values are numbers (a range may give them).
NUMERIC_PARAMETERS = {
    "gain_scale",
    "payload_mass",
    "disturbance_amplitude",
    "noise_q_std",
    "noise_dq_std",
    "initial_error",
}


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


#: The most points a sweep may have unless asked for more (``--max-points N``, ``[run]
#: max_points = N``, ``load_sweep(..., max_points=N)``): each point's result stays in memory
#: until the table is written (a few kB each), and the grid itself is built in memory.
MAX_POINTS = 100_000


def check_point_count(sizes: Sequence[int], samples: int, limit: int) -> int:
    """The number of points of a grid of ``sizes`` values x ``samples`` draws, at most ``limit``.

    Counted before any point is built.

    Raises:
        ConfigError: more points than ``limit``; the message says how to allow more.
    """
    count = math.prod(sizes) * max(samples, 1)
    if count > limit:
        factors = " x ".join(str(n) for n in sizes) or "1"
        draws = f" x {samples} samples" if samples else ""
        raise ConfigError(
            f"the sweep has {count:,} points ({factors} values{draws}), more than the "
            f"{limit:,} pd-ilc runs unless asked (each is a whole learning run; the grid is "
            "built in memory); use fewer values, or allow more with --max-points N (pd-ilc "
            "sweep), max_points = N in the sweep file's [run] table, or "
            "load_sweep(..., max_points=N)",
            name="max_points",
            value=count,
        )
    return count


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
        max_points: the most points allowed (:data:`MAX_POINTS` unless asked for more).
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
    max_points: int = MAX_POINTS

    def __post_init__(self) -> None:
        if not self.bases:
            raise ConfigError("a sweep needs a base experiment", name="base", value=None)
        check_point_count([len(values) for _, values in self.grid], self.samples, self.max_points)
        if not (np.isfinite(self.tolerance) and self.tolerance > 0):
            raise ConfigError(
                f"tolerance must be a positive error [rad], got {self.tolerance!r}",
                name="tolerance",
                value=self.tolerance,
            )

    @property
    def n_points(self) -> int:
        """How many points :meth:`points` makes (counted, not built)."""
        return math.prod(len(values) for _, values in self.grid) * max(self.samples, 1)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The varied parameters: grid first, then random, in file order."""
        return tuple(name for name, _ in self.grid) + tuple(r.name for r in self.random)

    def figure_axes(self) -> tuple[str | None, str | None, str | None]:
        """The figures' (x, y, by): ``[figure]``, else the first numeric parameters and the law.

        ``by`` defaults to ``schedule``, ``law``, ``case`` or ``robot`` when varied; x and y to the
        first varied numeric parameters (y None when there is only one, x None if none).
        """
        x, y, by = self.figure
        names = list(self.parameter_names)
        numeric = [n for n in names if n in NUMERIC_PARAMETERS and n not in (x, y)]
        if by is None:
            by = next(
                (n for n in ("schedule", "law", "case", "robot") if n in names and n != x), None
            )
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


# -- the base experiments, built once per process ------------------------------------------
#: Base experiments loaded in this process, by (path, sha256): built once per worker.
_MODELS: dict[tuple[str, str], Experiment] = {}


def base_experiment(base: BaseFile) -> Experiment:
    """The base experiment, from this process's cache (loaded on first use)."""
    key = (base.path, base.sha256)
    exp = _MODELS.get(key)
    if exp is None:
        path = Path(base.path)
        same = path.is_file() and hashlib.sha256(path.read_bytes()).hexdigest() == base.sha256
        if not same:  # a worker on another machine: use the text the sweep carried
            with storage_faults(tempfile.gettempdir()):
                folder = Path(tempfile.mkdtemp(prefix="pd-ilc-sweep-"))
            path = folder / Path(base.path).name
            atomic_write_text(path, base.text)
        exp = load_experiment(path)
        _MODELS[key] = exp
    return exp


def loaded_experiments() -> int:
    """How many base experiments this process has built (the worker cache's size)."""
    return len(_MODELS)


def _draw(rng: np.random.Generator, spec: RandomSpec) -> Any:
    a = spec.args
    if spec.kind == "uniform":
        return float(rng.uniform(a[0], a[1]))
    if spec.kind == "log_uniform":
        return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
    if spec.kind == "integers":
        return int(rng.integers(a[0], a[1]))
    return a[int(rng.integers(0, len(a)))]


__all__ = [
    "NUMERIC_PARAMETERS",
    "PARAMETERS",
    "BaseFile",
    "PayloadSpec",
    "Point",
    "RandomSpec",
    "Sweep",
    "base_experiment",
    "loaded_experiments",
]
