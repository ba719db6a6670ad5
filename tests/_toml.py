"""Experiment files the tests write: one copy of the TOML tables they share.

The text is built here, not parsed and re-serialised, so a test that names a line number
(``line 4: 'run.duration'``) reads the same lines it wrote: ``experiment_text`` joins the tables
as they are, with a blank line between them when ``spaced``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

#: The paper's two-link arm, bundled with pd-ilc.
ROBOT = '[robot]\nsource = "paper"\n'
#: A joint controller treated as continuous on purpose: a session needs a [controller],
#: and the stand-in arm of examples/external_robot.py is simulated continuous.
CONTINUOUS = '[controller]\nhold = "continuous"\n'


def toml_value(value: object) -> str:
    """A Python value as TOML: numbers, strings, arrays and inline tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def table(header: str, /, **values: object) -> str:
    """``[header]`` and one ``key = value`` line per keyword, in order."""
    return f"[{header}]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in values.items())


def run_table(**values: object) -> str:
    """The ``[run]`` table (trials, duration [s], dt [s], ...)."""
    return table("run", **values)


def case_table(
    name: str,
    law: str | None = None,
    kp0: float | None = 210.0,
    kd0: float | None = 210.0,
    **options: object,
) -> str:
    """One ``[[case]]``: its name, law (omitted: the default) and gains; None omits a gain."""
    values: dict[str, object] = {"name": name}
    if law is not None:
        values["law"] = law
    values.update({k: v for k, v in (("kp0", kp0), ("kd0", kd0)) if v is not None})
    values.update(options)
    return "[" + table("case", **values).replace("]\n", "]]\n", 1)


#: The paper's reference motion.
PAPER_TRAJECTORY = table("trajectory", type="paper")
#: A short minimum-jerk move of both joints [rad].
MINIMUM_JERK = table("trajectory", type="minimum_jerk", start=[0.0, 0.5], end=[0.5, 0.0])
#: A wide minimum-jerk move [rad] in 0.5 s, fast enough to hold a low torque limit.
SATURATING_MOVE = table(
    "trajectory", type="minimum_jerk", start=[0.0, 0.5], end=[1.5, -1.0], motion_time=0.5
)


def experiment_text(name: str, *tables: str, spaced: bool = False) -> str:
    """An experiment file: ``name = "..."`` then the tables, blank lines between if spaced."""
    if spaced:
        return f'name = "{name}"\n\n' + "\n".join(tables)
    return f'name = "{name}"\n' + "".join(tables)
