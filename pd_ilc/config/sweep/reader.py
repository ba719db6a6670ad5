"""Reading a sweep file: every key and value type checked, errors naming the key and line."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from ..._arguments import check_paths
from ...errors import ConfigError
from ...ilc.laws import LAWS
from ..experiment import bundled_experiment, check_run_size
from ..keys import Key, lookup
from ..toml import TomlReader, is_number, read_toml_document
from .description import (
    MAX_POINTS,
    NUMERIC_PARAMETERS,
    PARAMETERS,
    BaseFile,
    PayloadSpec,
    RandomSpec,
    Sweep,
    base_experiment,
    check_point_count,
)

_TOP_KEYS: dict[str, Key] = {
    "name": Key((str,), "the sweep's name", default_text="the file's name without .toml"),
    "description": Key((str,), "free text", default=""),
    "base": Key(
        (str, dict),
        "the base experiment: a bundled name, a .toml beside this file, or a table of them "
        "for the parameter robot",
        default_text="required",
    ),
    "tolerance": Key(
        (int, float),
        "the max |e| that counts as reached (trials_to_tolerance)",
        "rad",
        default=0.01,
    ),
    "run": Key((dict,), "overrides of the base experiment's [run]", default_text="none"),
    "payload": Key((dict,), "where payload_mass goes: [payload]", default_text="none"),
    "parameters": Key(
        (dict,), "the grid, the Cartesian product of these values", default_text="none"
    ),
    "random": Key((dict,), "random samples, crossed with the grid", default_text="none"),
    "figure": Key((dict,), "what pd-ilc sweep plots", default_text="see [figure]"),
}
_RUN_KEYS: dict[str, Key] = {
    "trials": Key((int,), "trials per point", default_text="the base's"),
    "duration": Key((int, float), "the length of a trial", "s", default_text="the base's"),
    "max_points": Key((int,), "the most points the sweep may have", default=MAX_POINTS),
}
_PAYLOAD_KEYS: dict[str, Key] = {
    "frame": Key(
        (str,), "the frame that carries it (a link or joint name)", default_text="required"
    ),
    "from_trial": Key((int,), "the first trial that carries it (0: every trial)", default=0),
    "offset": Key((list,), "its centre of mass in the frame", "m", default=(0.0, 0.0, 0.0)),
}
_GRID_KEYS: dict[str, Key] = {
    "start": Key((int, float), "the first value", default_text="required"),
    "stop": Key((int, float), "the last value", default_text="required"),
    "num": Key((int,), "the number of values", default_text="required"),
    "log": Key((bool,), "spaced evenly on a log scale (geomspace), not linearly", default=False),
}
_RANDOM_KEYS: dict[str, Key] = {
    "samples": Key(
        (int,), "random samples per grid point", default_text="required with a parameter"
    ),
    "seed": Key((int,), "the seed of the samples", default=0),
}
#: ``[random] NAME = { kind = [...] }``: how a parameter is drawn (one kind per parameter).
_RANDOM_SPEC_KEYS: dict[str, Key] = {
    "uniform": Key(
        (list,), "[low, high]: uniform between them (numeric parameters)", default_text="-"
    ),
    "log_uniform": Key(
        (list,), "[low, high], low > 0: uniform in log (numeric parameters)", default_text="-"
    ),
    "integers": Key(
        (list,), "[low, high]: an integer in low .. high - 1 (seed only)", default_text="-"
    ),
    "choice": Key((list,), "[value, ...]: one of the values", default_text="-"),
}
_RANDOM_KINDS = tuple(_RANDOM_SPEC_KEYS)
_FIGURE_KEYS: dict[str, Key] = {
    "x": Key((str,), "the parameter on the x axis", default_text="the first numeric parameter"),
    "y": Key((str,), "the parameter on the y axis", default_text="the second numeric parameter"),
    "by": Key((str,), "the parameter of the panels", default_text="schedule or case, if varied"),
}


def _normalise(name: str, value: Any) -> Any:
    """A parameter value as the table holds it (numbers float, seeds int, lists as lists)."""
    if name in NUMERIC_PARAMETERS:
        return float(value)
    if name == "schedule" and isinstance(value, list):
        return [float(b) for b in value]
    return value


def load_sweep(path: str | Path, *, max_points: int | None = None) -> Sweep:
    """Read and check a sweep file, and load its base experiments once to check them.

    The points are counted before any is built: more than ``max_points`` (else the file's
    ``[run] max_points``, else :data:`~pd_ilc.config.sweep.description.MAX_POINTS`) is
    refused.

    Raises:
        ConfigError: not valid TOML, an unknown key or parameter, a value of the wrong type,
            an empty list, or a parameter the base cannot take (the message names the key
            and its line).
        RobotFileNotFoundError, RobotModelError: a base experiment's robot cannot be loaded.
    """
    check_paths(path=path)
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
        offset = lookup(table, _PAYLOAD_KEYS, "offset")
        if len(offset) != 3 or not all(is_number(x) for x in offset):
            raise reader.error(("payload",), "offset", f"expected 3 numbers [m], got {offset!r}")
        from_trial = int(lookup(table, _PAYLOAD_KEYS, "from_trial"))
        if from_trial < 0:
            raise reader.error(("payload",), "from_trial", f"must be >= 0, got {from_trial}")
        payload = PayloadSpec(
            frame=table["frame"],
            from_trial=from_trial,
            offset=(float(offset[0]), float(offset[1]), float(offset[2])),
        )
    if max_points is not None and (
        not isinstance(max_points, int) or isinstance(max_points, bool) or max_points < 1
    ):
        raise ConfigError(
            f"max_points must be a positive integer, got {max_points!r}",
            name="max_points",
            value=max_points,
        )
    limit = int(max_points or lookup(run, _RUN_KEYS, "max_points"))
    grid = _read_grid(reader, dict(doc.get("parameters", {})), limit)
    randoms, samples, seed = _read_random(reader, dict(doc.get("random", {})))
    try:
        check_point_count([len(values) for _, values in grid], samples, limit)
    except ConfigError as exc:
        where = ("run",) if "max_points" in run and max_points is None else ()
        raise reader.error(where, "max_points" if where else "parameters", str(exc)) from None
    names = [n for n, _ in grid] + [r.name for r in randoms]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise reader.error(
            ("random",), duplicated[0], "is varied both in [parameters] and in [random]"
        )
    tolerance = float(lookup(doc, _TOP_KEYS, "tolerance"))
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
        max_points=limit,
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
    types = PARAMETERS[name].types
    ok = isinstance(value, types) and not isinstance(value, bool)
    if ok and isinstance(value, list):
        ok = bool(value) and all(is_number(b) for b in value)
    if not ok:
        kinds = {
            "gain_scale": "numbers",
            "seed": "integers",
            "case": "names",
            "law": "names",
            "robot": "names",
        }
        expected = kinds.get(
            name, "strings or lists of numbers" if name == "schedule" else "numbers"
        )
        raise reader.error(where, name, f"expected {expected}, got {value!r}", value)
    if name == "law" and value not in LAWS:
        raise reader.error(where, name, f"must be one of {list(LAWS)}, got {value!r}", value)


def _read_grid(
    reader: TomlReader, table: dict[str, Any], limit: int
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
            if missing or name not in NUMERIC_PARAMETERS:
                why = f"needs {missing}" if missing else "a range is for numeric parameters"
                raise reader.error(("parameters",), name, f"{why}; or give a list of values")
            if spec["num"] < 1:
                raise reader.error(where, "num", f"must be >= 1, got {spec['num']}")
            if spec["num"] > limit:  # before the range is built
                raise reader.error(
                    where,
                    "num",
                    f"{spec['num']:,} values are more than the {limit:,} points a sweep may "
                    "have unless asked; allow more with --max-points N (pd-ilc sweep) or "
                    "max_points = N in [run]",
                )
            if lookup(spec, _GRID_KEYS, "log"):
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
    seed = table.pop("seed", _RANDOM_KEYS["seed"].default)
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
        reader.check(spec, _RANDOM_SPEC_KEYS, where)
        if kind == "choice":
            if not args:
                raise reader.error(where, kind, "the list of choices is empty")
            for value in args:
                _check_value(reader, where, name, value)
            args = [_normalise(name, v) for v in args]
        else:
            numbers = len(args) == 2 and all(is_number(a) for a in args)
            if not numbers or not args[0] < args[1]:
                raise reader.error(
                    where, kind, f"expected [low, high] with low < high, got {args}"
                )
            if kind == "integers" and name != "seed":
                raise reader.error(where, kind, "integers are for the seed; use uniform")
            if kind != "integers" and name not in NUMERIC_PARAMETERS:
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
        exp = base_experiment(base)
        n_trials = sweep.trials if sweep.trials is not None else exp.settings.n_trials
        duration = sweep.duration if sweep.duration is not None else exp.settings.duration
        if sweep.payload is not None and sweep.payload.from_trial >= n_trials:
            raise reader.error(
                ("payload",),
                "from_trial",
                f"trial {sweep.payload.from_trial}, but each point of base {base.key!r} runs "
                f"{n_trials} trials (0 .. {n_trials - 1}), so the payload would never be "
                f"carried; use from_trial <= {n_trials - 1}, or run more trials",
                sweep.payload.from_trial,
            )
        try:  # each point is one run: the same bound as an experiment file's
            check_run_size(n_trials, round(duration / exp.settings.dt) + 1, exp.robot.nv)
        except ConfigError as exc:
            key = "trials" if sweep.trials is not None else "duration"  # the base passed
            raise reader.error(("run",), key, f"each point: {exc}", n_trials) from None
        cases = [c.name for c in exp.cases]
        for value in varied.get("case", ()):
            if value not in cases:
                raise reader.error(
                    ("parameters",), "case", f"base {base.key!r} has no case {value!r}: {cases}"
                )
        if "disturbance_amplitude" in varied and exp.settings.disturbance is None:
            raise reader.error(
                ("parameters",),
                "disturbance_amplitude",
                f"base experiment {base.path} has no [disturbance] to scale; add one there",
            )


__all__ = ["load_sweep"]
