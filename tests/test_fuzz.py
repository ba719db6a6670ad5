"""Fuzzing the front doors: generated and mutated experiment files and URDFs.

Thousands of inputs, derived from valid seeds by structural mutations (a key deleted, added,
or given a value of another type or out of range: NaN, inf, negative, huge, a path, a
nested array, ...) and by textual ones (a line deleted, duplicated or cut, characters
flipped or inserted), are thrown at :func:`pd_ilc.config.experiment.load_experiment`,
``pd-ilc run`` (for the files that load and are cheap to run) and
:func:`pd_ilc.load_robot`. The only allowed failure is a :class:`~pd_ilc.errors.PdIlcError`;
anything else (a bare NumPy, Pinocchio or TOML-parser exception) fails the test with the
input that caused it.

The number of inputs is ``PD_ILC_FUZZ_CASES`` (default 3000, the CI count, well under a
minute); ``PD_ILC_FUZZ_SEED`` changes the generated inputs. The test prints the counts it
tried (run with ``-s``, or read the ``fuzz:`` line in the pytest report).
"""

from __future__ import annotations

import io
import json
import math
import os
import random
import re
import sys
import xml.etree.ElementTree as ET
from collections import Counter
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any

import pytest

from pd_ilc.config.experiment import load_experiment
from pd_ilc.errors import PdIlcError
from pd_ilc.model.robot import bundled_urdf_path, load_robot

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

N_CASES = int(os.environ.get("PD_ILC_FUZZ_CASES", "3000"))
SEED = int(os.environ.get("PD_ILC_FUZZ_SEED", "20260101"))
# Of the files that load, how many at most go through `pd-ilc run` (each a short run).
N_RUNS = max(2, N_CASES // 300)
# Of those, how many write a result folder (figures are the slow part).
N_RUNS_OUT = 2

SEED_EXPERIMENTS = [
    """\
name = "fuzz-paper"
description = "a valid seed"
[robot]
source = "paper"
gravity = 9.81
[trajectory]
type = "paper"
[run]
trials = 2
duration = 0.02
dt = 0.001
rtol = 1e-6
atol = 1e-8
seed = 1
limits = "error"
torque_limit = [500.0, 500.0]
initial_state = { q0 = [0.0, 1.0], dq0 = [3.0, 0.0] }
[[case]]
name = "switched"
law = "switched"
schedule = "paper"
kp0 = 210.0
kd0 = 210.0
[[case]]
name = "fixed"
law = "fixed"
kp0 = [210.0, 210.0]
kd0 = [[210.0, 0.0], [0.0, 210.0]]
[disturbance]
paper = { amplitude = 1.0 }
random = { std = 0.5, bandwidth = 5.0, seed = 2 }
[noise]
q_std = 1e-4
dq_std = 1e-3
""",
    """\
name = "fuzz-splines"
[robot]
source = "arm.urdf"
locked = { }
[trajectory]
type = "spline"
times = [0.0, 0.01, 0.02]
waypoints = [[0.0, 0.0], [0.1, -0.1], [0.0, 0.0]]
degree = 5
boundary = "clamped"
[run]
trials = 2
duration = 0.02
dt = 0.002
[[case]]
schedule = [1.0, 2.0]
[plant]
scale = 1.1
payload = { frame = "tool", mass = 0.5, offset = [0.0, 0.0, 0.1] }
""",
    """\
name = "fuzz-jerk"
[robot]
source = "paper-textbook"
joints = ["joint1", "joint2"]
[trajectory]
type = "minimum_jerk"
start = [0.0, 0.5]
end = [0.3, 0.2]
motion_time = 0.02
[run]
trials = 1
duration = 0.02
torque_limit = "urdf"
[[case]]
law = "fixed"
[plant]
schedule = { frame = "tool", changes = [{ trial = 1, mass = 2.0 }] }
""",
    """\
name = "fuzz-csv"
[robot]
source = "paper"
[trajectory]
type = "csv"
path = "traj.csv"
[run]
trials = 1
duration = 0.02
dt = 0.001
""",
]
CSV = "t, joint1, joint2\n0.0, 0.0, 0.0\n0.01, 0.1, 0.05\n0.02, 0.0, 0.0\n"

KEYS = [
    "name", "description", "robot", "trajectory", "run", "case", "disturbance", "noise",
    "plant", "source", "gravity", "joints", "locked", "fixed_base", "type", "amplitudes",
    "frequencies", "phases", "offsets", "start", "end", "motion_time", "t_start", "times",
    "waypoints", "degree", "boundary", "path", "trials", "duration", "dt", "rtol", "atol",
    "seed", "limits", "torque_limit", "initial_state", "q0", "dq0", "law", "schedule", "kp0",
    "kd0", "paper", "random", "std", "bandwidth", "amplitude", "q_std", "dq_std", "scale",
    "payload", "frame", "mass", "offset", "changes", "trial", "urdf", "masses", "mass_scale",
    "bogus", "Trials", "",
]  # fmt: skip
STRINGS = [
    "", "paper", "ur5", "so100", "panda", "../arm.urdf", "/etc/passwd", "arm.urdf",
    "traj.csv", "nope.urdf", "switched", "fixed", "doubling", "csv", "spline", "paper",
    "sum_of_sines", "minimum_jerk", "urdf", "warn", "ignore", "error", "natural", "joint1",
    "tool", "link2", "a/b", "..", "é", "\x00", "x" * 300, "__import__('os')", "a\x00/b.urdf",
    "a\x00.csv", "x" * 300 + ".urdf", "sub/" * 50 + "a.urdf", "~/arm.urdf",
]  # fmt: skip
NUMBERS = [
    0, 1, 2, -1, 3, 7, 100, 10**6, 2**63 - 1, -(2**63), 0.0, -0.0, 0.5, -0.5, 1e-9, 1e-300,
    1e300, 5e-324, math.nan, math.inf, -math.inf, 210.0, 0.001, 0.02,
]  # fmt: skip


def random_value(rng: random.Random, depth: int = 0) -> Any:
    kind = rng.randrange(8 if depth < 2 else 5)
    if kind == 0:
        return rng.choice(NUMBERS)
    if kind == 1:
        return rng.choice(STRINGS)
    if kind == 2:
        return rng.random() < 0.5
    if kind == 3:
        return rng.uniform(-1e3, 1e3)
    if kind == 4:
        return rng.randint(-5, 10)
    if kind == 5:
        return [random_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    if kind == 6:
        n = rng.choice([1, 2, 3])
        return [[rng.choice(NUMBERS) for _ in range(n)] for _ in range(rng.choice([1, 2, 3]))]
    return {rng.choice(KEYS) or "k": random_value(rng, depth + 1) for _ in range(rng.randrange(3))}


def mutate_document(doc: Any, rng: random.Random) -> Any:
    """One structural mutation somewhere in a parsed TOML document (in place)."""
    # Walk to a random table (dicts) or array (lists).
    node = doc
    for _ in range(rng.randrange(4)):
        children = (
            [v for v in node.values() if isinstance(v, (dict, list))]
            if isinstance(node, dict)
            else [v for v in node if isinstance(v, (dict, list))]
        )
        if not children:
            break
        node = rng.choice(children)
    if isinstance(node, list):
        if node and rng.random() < 0.5:
            node[rng.randrange(len(node))] = random_value(rng)
        elif node and rng.random() < 0.5:
            del node[rng.randrange(len(node))]
        else:
            node.append(random_value(rng))
        return doc
    action = rng.randrange(4)
    if action == 0 and node:
        del node[rng.choice(list(node))]
    elif action == 1 and node:
        node[rng.choice(list(node))] = random_value(rng)
    elif action == 2:
        node[rng.choice(KEYS) or "k"] = random_value(rng)
    elif node:  # swap two values
        a, b = rng.choice(list(node)), rng.choice(list(node))
        node[a], node[b] = node[b], node[a]
    return doc


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)  # pragma: no cover - the generators make only the types above


def dump_toml(doc: dict[str, Any]) -> str:
    """A small TOML writer for generated documents (tables, arrays of tables, inline rest)."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append((f"[{_key(k)}]", v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables += [(f"[[{_key(k)}]]", x) for x in v]
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for header, table in tables:
        lines.append(header)
        lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in table.items()]
    return "\n".join(lines) + "\n"


def mutate_text(text: str, rng: random.Random) -> str:
    """One textual mutation: lines deleted, duplicated or cut, characters changed."""
    lines = text.splitlines(keepends=True)
    action = rng.randrange(6)
    if action == 0 and lines:
        del lines[rng.randrange(len(lines))]
    elif action == 1 and lines:
        k = rng.randrange(len(lines))
        lines.insert(k, lines[k])
    elif action == 2:
        return text[: rng.randrange(len(text) + 1)]
    elif action == 3 and text:
        k = rng.randrange(len(text))
        return text[:k] + rng.choice("[]{}=\"',.#\n\\0-+e ") + text[k + 1 :]
    elif action == 4 and text:
        k = rng.randrange(len(text))
        return (
            text[:k] + rng.choice(['"', "[[", "]]", "= =", "\n[run]\n", "nan", "\x00"]) + text[k:]
        )
    else:
        numbers = list(re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", text))
        if numbers:
            m = rng.choice(numbers)
            new = _value(rng.choice(NUMBERS))
            return text[: m.start()] + new + text[m.end() :]
    return "".join(lines)


def generate_experiment(rng: random.Random) -> str:
    seed = rng.choice(SEED_EXPERIMENTS)
    if rng.random() < 0.7:
        doc = tomllib.loads(seed)
        for _ in range(rng.choice([1, 1, 1, 2, 3])):
            doc = mutate_document(doc, rng)
        try:
            text = dump_toml(doc)
        except TypeError:  # pragma: no cover
            text = seed
        if rng.random() < 0.1:
            text = mutate_text(text, rng)
        return text
    text = seed
    for _ in range(rng.choice([1, 1, 2, 3])):
        text = mutate_text(text, rng)
    return text


# -- URDFs -------------------------------------------------------------------------------
URDF_VALUES = [
    "", "0", "1", "-1", "nan", "inf", "-inf", "1e309", "x", "0 0", "0 0 0 0", "1 0 0",
    "0 0 1", "revolute", "continuous", "prismatic", "fixed", "floating", "planar", "banana",
    "base_link", "link1", "link2", "tool", "joint1", "package://nopkg/x.stl", "../x.stl",
]  # fmt: skip


# Physical mutations: (tag, attributes, values) of masses, inertias, axes, origins, limits
# and joint types, valid and invalid, close to the edge (tiny, huge, signs, spellings).
PHYSICS = [
    ("mass", ("value",), ["-1", "-1e-9", "0", "1e-300", "nan", "ten", "1_0", "1e309", " 5 ",
                          "+2", ".5", "5."]),
    ("inertia", ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"),
     ["-0.83", "0", "10", "1e9", "nan", "x", "-1e-12", "0.42", "1e-300"]),
    ("axis", ("xyz",), ["0 0 0", "0 0 1", "1 1 0", "nan 0 0", "1e-300 0 0", "1e-160 0 0",
                        "0 0 -1", "1 0", "1e308 1e308 0"]),
    ("origin", ("xyz", "rpy"), ["nan 0 0", "0 inf 0", "1e309 0 0", "0 0 0", "1 2 3", "0 0",
                                "1e300 0 0", "3.1416 0 0"]),
    ("limit", ("lower", "upper", "effort", "velocity"),
     ["1", "-1", "0", "-5", "nan", "inf", "1e309", "7"]),
    ("joint", ("type",), ["revolute", "continuous", "prismatic", "fixed", "floating",
                          "planar", "banana"]),
]  # fmt: skip


def mutate_physics(root: ET.Element, rng: random.Random) -> None:
    """One physical mutation (see PHYSICS), or a <mimic> added to a joint, in place."""
    if rng.random() < 0.1:
        joints = root.findall("joint")
        if joints:
            mimic = ET.SubElement(rng.choice(joints), "mimic")
            mimic.set("joint", rng.choice(["joint1", "joint2", "nope"]))
        return
    tag, attributes, values = rng.choice(PHYSICS)
    elements = list(root.iter(tag))
    if elements:
        rng.choice(elements).set(rng.choice(attributes), rng.choice(values))


def check_loaded_robot(robot: Any) -> str | None:
    """What is wrong with a robot that loaded (None: its dynamics are physical)."""
    import numpy as np
    import pinocchio as pin

    model = robot.model
    for k in range(1, model.njoints):
        body = model.inertias[k]
        moments = np.linalg.eigvalsh(np.array(body.inertia))
        if not (body.mass >= 0 and np.isfinite(moments).all() and moments[0] >= -1e-9):
            return f"body {k} has mass {body.mass} and moments {moments}"
    mass = np.array(pin.crba(model, model.createData(), pin.neutral(model)))
    mass = np.triu(mass) + np.triu(mass, 1).T
    if not np.isfinite(mass).all() or np.linalg.eigvalsh(mass).min() <= 0:
        return f"the mass matrix at the neutral configuration is {mass.tolist()}"
    return None


def mutate_urdf(text: str, rng: random.Random) -> str:
    if rng.random() < 0.3:
        return mutate_text(text, rng)
    root = ET.fromstring(text)
    if rng.random() < 0.5:
        for _ in range(rng.choice([1, 1, 2])):
            mutate_physics(root, rng)
        return ET.tostring(root, encoding="unicode")
    elements = list(root.iter())
    for _ in range(rng.choice([1, 1, 2, 3])):
        element = rng.choice(elements)
        action = rng.randrange(4)
        if action == 0 and element.attrib:
            element.set(rng.choice(list(element.attrib)), rng.choice(URDF_VALUES))
        elif action == 1 and element.attrib:
            del element.attrib[rng.choice(list(element.attrib))]
        elif action == 2:
            for parent in root.iter():
                if element in list(parent):
                    parent.remove(element)
                    break
        else:
            for parent in root.iter():
                if element in list(parent):
                    parent.append(ET.fromstring(ET.tostring(element)))
                    break
        elements = list(root.iter())
    return ET.tostring(root, encoding="unicode")


# -- the test -----------------------------------------------------------------------------
def _run_cli(path: Path, out: Path | None) -> int:
    from pd_ilc.cli.main import main

    argv = ["run", str(path)] + ([] if out is None else ["--out", str(out)])
    with redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
        return main(argv)


@pytest.mark.fuzz
@pytest.mark.slow
def test_fuzz_front_doors(tmp_path, record_property, capsys):
    rng = random.Random(SEED)
    folder = tmp_path / "fuzz"
    folder.mkdir()
    (folder / "arm.urdf").write_text(bundled_urdf_path("paper").read_text(), encoding="utf-8")
    (folder / "traj.csv").write_text(CSV, encoding="utf-8")
    urdf_seeds = [bundled_urdf_path(n).read_text() for n in ("paper", "paper-textbook")]
    tried: Counter[str] = Counter()
    outcomes: Counter[str] = Counter()
    n_experiments = N_CASES * 2 // 3
    for k in range(N_CASES):
        if k < n_experiments:
            door = "experiment"
            text = generate_experiment(rng)
            path = folder / "exp.toml"
            path.write_text(text, encoding="utf-8", errors="surrogatepass")
            front = load_experiment
        else:
            door = "urdf"
            text = mutate_urdf(rng.choice(urdf_seeds), rng)
            path = folder / "mutant.urdf"
            path.write_text(text, encoding="utf-8", errors="surrogatepass")
            front = load_robot
        tried[door] += 1
        try:
            loaded = front(path)
        except PdIlcError as exc:
            outcomes[f"{door}: {type(exc).__name__}"] += 1
            continue
        except Exception as exc:  # the finding: print the input that broke a front door
            pytest.fail(
                f"{door} input {k} raised a bare {type(exc).__module__}.{type(exc).__name__}: "
                f"{exc}\n--- input ---\n{text}"
            )
        outcomes[f"{door}: loaded"] += 1
        wrong = check_loaded_robot(loaded) if door == "urdf" else None
        if wrong is not None:  # a physically invalid robot that loaded: the finding
            pytest.fail(f"urdf input {k} loaded, but {wrong}\n--- input ---\n{text}")
        cheap = (
            door == "experiment"
            and loaded.settings.n_trials * loaded.settings.n_samples * len(loaded.cases) <= 200
        )
        if cheap and tried["run"] < N_RUNS:
            tried["run"] += 1
            try:
                out = tmp_path / f"out{k}" if tried["run"] <= N_RUNS_OUT else None
                status = _run_cli(path, out)
            except Exception as exc:
                pytest.fail(
                    f"`pd-ilc run` of input {k} raised a bare {type(exc).__module__}."
                    f"{type(exc).__name__}: {exc}\n--- input ---\n{text}"
                )
            outcomes[f"run: exit {status}"] += 1
    total = tried["experiment"] + tried["urdf"]
    report = (
        f"fuzz: tried {total} inputs ({tried['experiment']} experiment files, {tried['urdf']} "
        f"URDFs; {tried['run']} runs of `pd-ilc run`), 0 failures other than PdIlcError; "
        f"seed {SEED}; outcomes {dict(sorted(outcomes.items()))}"
    )
    record_property("fuzz_inputs_tried", total)
    with capsys.disabled():
        print("\n" + report)
    assert total == N_CASES
    # The mutations reach past the parser: some inputs load, some are refused by checks.
    assert outcomes["experiment: loaded"] > 0 and outcomes["urdf: loaded"] > 0
    assert outcomes["experiment: ConfigError"] > 0 and outcomes["urdf: RobotModelError"] > 0
