"""Experiments described in TOML files: robot, trajectory, laws, disturbances, plant, run.

An experiment file is data (read with ``tomllib``, nothing is evaluated). Every key is
checked: an unknown key or a value of the wrong type is a :class:`~pd_ilc.errors.ConfigError`
whose message names the key and its line. File paths in it (a URDF, a CSV) are relative to
the TOML file's folder and must stay inside it. Each key is declared once, with its
unit and default, beside the code that reads it (:data:`pd_ilc.config.layout.EXPERIMENT_TABLES`
lists them all). The layout (every table but ``[robot]`` is optional)::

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
    amplitudes = [[0.4], ...]           # per type: see config.layout

    [run]
    trials = 6
    duration = 5.0                      # [s]
    dt = 0.001                          # [s]
    rtol = 1e-6                         # integrator tolerances
    atol = 1e-8
    method = "rodas4p2"                 # default (C++; rodas3 without it), "rodas3" (grid
                                        # steps, NumPy or C++), "dopri5" (explicit, C++)
    max_stride = 32                     # grid intervals one step may span (rodas3's
                                        # default 1; > 1 is C++ only)
    seed = 0                            # for random disturbances and noise
    limits = "error"                    # desired trajectory vs URDF limits: error|warn|ignore
    torque_limit = "urdf"               # or a vector [N m]; default none
    initial_state = { q0 = [...], dq0 = [...] }

    [[case]]                            # one learning run per case (default one switched)
    name = "switched"                   # the key in summary.json "cases"
    law = "switched"                    # a law of the registry (pd_ilc.ilc.laws.LAWS):
                                        # switched | fixed | pd-feedback | p-type | d-type
                                        # | q-filtered | q-switched
    schedule = "paper"                  # "paper" | "doubling" | [beta(0), beta(1), ...]
                                        # (switched and q-switched only)
    kp0 = 210.0                         # scalar, vector or matrix; omit both for the
    kd0 = 210.0                         # default gains (pd_ilc.ilc.gains.default_gains)
    q_cutoff = 10.0                     # [Hz] the Q filter (q-filtered, q-switched)
    # law = "norm-optimal" | "gradient" (the model-based laws of LAWS) learn from the lifted
    # model of [robot] along qd or the last trial, with fixed gains kp0, kd0 and:
    linearize = "trial"                 # or "desired"
    q_position = 1.0                    # error weights per joint [1/rad^2], scalar or list
    q_velocity = 1e-2                   # [s^2/rad^2]
    r = 1e-12                           # norm-optimal: feedforward-change weight [1/(N m)^2]
    gamma = "exact"                     # gradient: the line search, or a fixed step
    model_iterations = 1                # > 1: Newton steps on the model per trial
    constraints = "hard"                # norm-optimal with [run] torque_limit: "hard" (the
                                        # constrained optimum, the default) or "clip"
    max_torque_rate = 1000.0            # norm-optimal, hard: rate bound [N m/s]; default none
    position_limits = "urdf"            # norm-optimal: bounds on the predicted q, "urdf" or
                                        # { lower = [...], upper = [...] } [rad]; default none
    velocity_limits = "urdf"            # norm-optimal: |q'| bound, "urdf" or per joint [rad/s]

    [disturbance]
    paper = { amplitude = 1.0 }         # the paper's Ta (2-link)
    random = { std = 0.5, bandwidth = 5.0, seed = 0 }  # non-repeatable [N m], [Hz]

    [noise]                             # measurement noise [rad], [rad/s]
    q_std = 1e-4
    dq_std = 1e-3

    [plant]                             # what runs the trials, if not the nominal robot
    engine = "pd-ilc"                   # or "mujoco" (pd-ilc[mujoco]): the URDF in MuJoCo,
    mujoco = { substeps = 4, integrator = "RK4" }  # its steps per grid step; no edits below
    scale = 1.1                         # link masses/inertias (or { joint = factor })
    payload = { frame = "tool0", mass = 1.0, offset = [0, 0, 0] }
    schedule = { frame = "tool0", changes = [{ trial = 3, mass = 2.0 }] }
    urdf = { masses = { link = 2.0 }, mass_scale = { link = 1.2 } }

    [controller]                        # the arm's joint loop (none: the continuous PD)
    frequency = 1000.0                  # its rate [Hz]; the period a whole multiple of dt
    hold = "zoh"                        # the tick's torque held until the next, or "continuous"
    delay = 1                           # whole ticks between the reading and the torque

    [session]                           # on a real arm (pd-ilc learn), checked per command
    max_torque_rate = 30000.0           # |d tff/dt| bound [N m/s] (or one per joint)
    clip = false                        # project a command on the limits instead of refusing
    max_gap_steps = 3                   # longest gap in a log, in grid steps
    max_error = 0.5                     # [rad] a logged trial past it is diverged (or one
                                        # per joint; default a tenth of each joint's range)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._arguments import check_paths
from ..errors import ConfigError
from ..ilc.history import History
from ..model.controller import JointController
from ..model.disturbance import check_resolved
from ..model.limits import check_trajectory_limits, effort_torque_limit
from ..model.noise import GaussianNoise
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim import RUN_KEYS, Rodas3, RunSettings, time_grid
from ..sim.integrators import METHODS, default_integrator
from ..sim.prepare import check_initial_state
from ._tables import (
    build_disturbance,
    build_plant,
    build_robot,
    build_session,
    build_trajectory,
)
from .cases import Case, build_cases
from .keys import Key, lookup
from .run_spec import LawSpec, RunSpec
from .toml import ARRAY, NUMBER, TomlReader, read_toml_document, read_vector

_TOP_KEYS: dict[str, Key] = {
    "name": Key((str,), "the experiment's name", default_text="the file's name without .toml"),
    "description": Key((str,), "free text", default=""),
    "robot": Key((dict,), "the robot: [robot]", default_text="required"),
    "trajectory": Key((dict,), "the desired motion qd(t): [trajectory]", default_text="see type"),
    "run": Key(
        (dict,),
        "the trials, their grid and the integrator: [run]",
        default_text="its keys' defaults",
    ),
    "case": Key(
        (list,), "the learning runs, one [[case]] table each", default_text="one switched case"
    ),
    "disturbance": Key(
        (dict,), "the disturbance torque Ta(t): [disturbance]", default_text="none"
    ),
    "noise": Key((dict,), "measurement noise on q and q': [noise]", default_text="none"),
    "plant": Key(
        (dict,), "what runs the trials, if not the robot itself: [plant]", default_text="the robot"
    ),
    "session": Key((dict,), "a real arm's limits (pd-ilc learn): [session]", default_text="none"),
    "controller": Key(
        (dict,),
        "the joint controller the robot runs (sampled PD): [controller]",
        default_text="a continuous PD",
    ),
}
_RUN_KEYS: dict[str, Key] = {
    "trials": Key((int,), "trials per case, j = 0 .. trials - 1", default=RunSettings.n_trials),
    "duration": Key(NUMBER, "the length of a trial", "s", default=RunSettings.duration),
    "dt": Key(
        NUMBER,
        "the step of the output grid (duration is a whole multiple)",
        "s",
        default=RunSettings.dt,
    ),
    "rtol": Key(NUMBER, "the integrator's relative tolerance", default=1e-6),
    "atol": Key(NUMBER, "the integrator's absolute tolerance", "rad, rad/s", default=1e-8),
    "method": Key(
        (str,),
        "the integrator: " + ", ".join(f'"{method}"' for method in METHODS),
        default_text='"rodas4p2" (C++), "rodas3" without the kernel',
    ),
    "max_stride": Key(
        (int,), "the grid intervals one integrator step may span", default_text="32; 1 for rodas3"
    ),
    "seed": Key((int,), "the seed of random disturbances and noise", default=0),
    "limits": Key(
        (str,),
        'the desired motion beyond the URDF\'s limits: "error", "warn" or "ignore"',
        default="error",
    ),
    "torque_limit": Key(
        (str, list),
        'the saturation of the applied torque, one per joint, or "urdf" (its efforts)',
        "N m",
        default_text="none",
    ),
    "initial_state": Key(
        (dict,), "where every trial starts: { q0, dq0 }", default_text="on the trajectory"
    ),
}
#: ``[run] initial_state = { ... }``.
_INITIAL_STATE_KEYS: dict[str, Key] = {
    "q0": Key(ARRAY, "the initial position, one per joint", "rad or m", default_text="required"),
    "dq0": Key(ARRAY, "the initial velocity, one per joint", "rad/s or m/s", default_text="zeros"),
}
_NOISE_KEYS: dict[str, Key] = {
    "q_std": Key(NUMBER, "the standard deviation of the noise on q", "rad", default=0.0),
    "dq_std": Key(NUMBER, "the standard deviation of the noise on q'", "rad/s", default=0.0),
    "seed": Key(
        (int,),
        "its seed (each trial's noise is seeded with it and j)",
        default_text="[run] seed + 1",
    ),
}
#: ``[controller]``: the joint controller as the robot runs it (JointController).
# delay as a number: a fractional one is refused by JointController, with the fix.
_CONTROLLER_KEYS: dict[str, Key] = {
    "frequency": Key(
        NUMBER,
        "the rate of the joint controller's ticks",
        "Hz",
        default_text='required with hold = "zoh"',
    ),
    "hold": Key(
        (str,),
        '"zoh": the torque held between ticks; "continuous": a continuous PD',
        default="zoh",
    ),
    "delay": Key(
        NUMBER, "whole ticks between a reading and the torque acting on it", "ticks", default=0
    ),
}
# Sizes past which a file is a mistake, not an experiment (memory and time would run out).
_MAX_TRIALS = 100_000
_MAX_SAMPLES = 10_000_000
# trials x samples x joints: a History keeps about six (samples, joints) float64 series per
# trial (q, q', e, e', torque, feedforward: 48 bytes per value), so 1e8 is about 5 GB.
_MAX_VALUES = 100_000_000


def check_run_size(n_trials: int, n_samples: int, nv: int) -> None:
    """Refuse a run whose histories would not fit in memory (trials x samples x joints).

    Args:
        n_trials: trials of the run.
        n_samples: samples per trial (duration / dt + 1).
        nv: joints.

    Raises:
        ConfigError: more than 1e8 values (about 5 GB of histories).
    """
    values = n_trials * n_samples * nv
    if values > _MAX_VALUES:
        raise ConfigError(
            f"{n_trials} trials x {n_samples} samples x {nv} joints = {values:.3g} values, "
            f"more than the {_MAX_VALUES:.0e} a run keeps in memory (about "
            f"{48 * values / 1e9:.0f} GB for its histories); use fewer trials, a coarser dt "
            "or a shorter duration",
            name="trials",
            value=n_trials,
        )


@dataclass(frozen=True)
class Experiment:
    """An experiment, parsed and built (everything but the runs).

    Attributes:
        name: the experiment's name.
        robot: the nominal robot.
        trajectory: the desired motion.
        cases: the learning runs, in file order.
        settings: the ``[run]`` table and the trials' conditions (``[disturbance]``,
            ``[noise]``, ``[plant]``, the torque limit and initial state), shared by every
            case (:class:`~pd_ilc.sim.settings.RunSettings`).
        source: the TOML file.
        description: free text.
        session: the ``[session]`` table (a real arm's limits: ``max_torque_rate``
            [N m/s], ``clip``, ``max_gap_steps``, ``max_error`` [rad]), checked; used only by
            :class:`pd_ilc.session.IlcSession`.
    """

    name: str
    robot: RobotModel
    trajectory: Trajectory
    cases: tuple[Case, ...]
    settings: RunSettings = field(default_factory=RunSettings)
    source: str = ""
    description: str = ""
    session: dict[str, Any] = field(default_factory=dict)

    def replace(self, **changes: Any) -> Experiment:
        """A copy with some fields changed; settings' keys change its settings.

        ``experiment.replace(n_trials=3)`` is the experiment with three trials.
        """
        own = {k: v for k, v in changes.items() if k not in RUN_KEYS}
        keys = {k: v for k, v in changes.items() if k in RUN_KEYS}
        if keys:
            own["settings"] = self.settings.replace(**keys)
        return dataclasses.replace(self, **own)

    def runs(self) -> tuple[RunSpec, ...]:
        """One :class:`~pd_ilc.config.run_spec.RunSpec` per case, in order."""
        return tuple(self.run_of(case) for case in self.cases)

    def run_of(self, case: Case | str) -> RunSpec:
        """The run of one case (a :class:`Case` or its name).

        Raises:
            ConfigError: no case has that name (the message lists them).
        """
        if isinstance(case, str):
            names = [c.name for c in self.cases]
            if case not in names:
                raise ConfigError(
                    f"experiment {self.name!r} has no case {case!r}; its cases: {names}",
                    name="case",
                    value=case,
                )
            case = self.cases[names.index(case)]
        return RunSpec(
            robot=self.robot,
            trajectory=self.trajectory,
            law=case.law,
            name=case.name,
            settings=self.settings,
            law_spec=case.law_spec,
            initial_feedforward=case.initial_feedforward,
        )

    def base_law(self) -> LawSpec:
        """The base gains (and schedule) other laws are built with (compare, sweeps).

        Those of the first case with the ``switched`` law, else of the first case.

        Raises:
            ConfigError: no case was built from the registry (no base gains).
        """
        specs = [c.law_spec for c in self.cases if c.law_spec is not None]
        switched = [spec for spec in specs if spec.kind == "switched"]
        if not specs:
            raise ConfigError(
                f"experiment {self.name!r} has no case with base gains (kp0/kd0) to build "
                "other laws from; add a [[case]] with a law of the registry",
                name="case",
                value=self.name,
            )
        return switched[0] if switched else specs[0]


@dataclass(frozen=True)
class ExperimentResult:
    """The histories of an experiment's cases, keyed by case name (file order)."""

    experiment: Experiment
    histories: dict[str, History]

    def summary(self) -> dict[str, Any]:
        """``summary.json``: ``{"cases": {name: history.summary(), ...}}``."""
        return {"cases": {name: h.summary() for name, h in self.histories.items()}}


def _read_controller(reader: TomlReader, doc: dict[str, Any], dt: float) -> JointController | None:
    """The ``[controller]`` table (the arm's joint controller), checked against ``dt``."""
    if "controller" not in doc:
        return None
    table = dict(doc["controller"])
    reader.check(table, _CONTROLLER_KEYS, ("controller",))
    try:
        controller = JointController(
            frequency=table.get("frequency"),
            hold=lookup(table, _CONTROLLER_KEYS, "hold"),
            delay=lookup(table, _CONTROLLER_KEYS, "delay"),
        )
    except ConfigError as exc:
        key = exc.name if exc.name in _CONTROLLER_KEYS else "frequency"
        raise reader.error(("controller",), key, str(exc), exc.value) from exc
    if controller.sampled:
        try:
            controller.check_grid(dt)
        except ConfigError as exc:
            raise reader.error(("controller",), "frequency", str(exc), exc.value) from exc
    return controller


def load_experiment(path: str | Path) -> Experiment:
    """Read, check and build an experiment from a TOML file.

    Raises:
        ConfigError: the file is not valid TOML, a key is unknown or has the wrong type,
            a value is out of range, or a required table is missing (the message names
            the key and its line).
        RobotFileNotFoundError: the robot does not exist.
        RobotModelError: the robot cannot be driven (e.g. a floating base).
    """
    check_paths(path=path)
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
    robot = build_robot(reader, doc["robot"])
    run = dict(doc.get("run", {}))
    reader.check(run, _RUN_KEYS, ("run",))
    n_trials = int(lookup(run, _RUN_KEYS, "trials"))
    duration = float(lookup(run, _RUN_KEYS, "duration"))
    dt = float(lookup(run, _RUN_KEYS, "dt"))
    seed = int(lookup(run, _RUN_KEYS, "seed"))
    for key, value in (("trials", n_trials), ("duration", duration), ("dt", dt)):
        if not value > 0:
            raise reader.error(("run",), key, f"must be positive, got {value!r}", value)
        if not np.isfinite(value):
            unit = "" if key == "trials" else " [s]"
            raise reader.error(
                ("run",), key, f"must be a finite positive number{unit}, got {value!r}", value
            )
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
        check_run_size(n_trials, round(duration / dt) + 1, robot.nv)
    except ConfigError as exc:
        raise reader.error(("run",), "trials", str(exc), n_trials) from None
    try:
        t = time_grid(duration, dt)
        rtol = float(lookup(run, _RUN_KEYS, "rtol"))
        atol = float(lookup(run, _RUN_KEYS, "atol"))
        method = run.get("method")
        if method is not None and method not in METHODS:
            raise ConfigError(
                f"must be one of {', '.join(map(repr, METHODS))}, got {method!r}",
                name="method",
                value=method,
            )
        if method is None:
            integrator = default_integrator(rtol=rtol, atol=atol)
            if "max_stride" in run:
                integrator = dataclasses.replace(integrator, max_stride=int(run["max_stride"]))
        else:
            cls = METHODS[method]
            stride = int(run.get("max_stride", 1 if cls is Rodas3 else 32))
            integrator = cls(rtol=rtol, atol=atol, max_stride=stride)
    except ConfigError as exc:
        raise reader.error(("run",), exc.name or "dt", str(exc), exc.value) from exc
    trajectory = build_trajectory(reader, dict(doc.get("trajectory", {})), robot, duration)
    limits = str(lookup(run, _RUN_KEYS, "limits"))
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
            torque_limit = read_vector(reader, ("run",), "torque_limit", raw, robot.nv)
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
        reader.check(init, _INITIAL_STATE_KEYS, ("run", "initial_state"))
        initial_state = (
            read_vector(reader, ("run", "initial_state"), "q0", init.get("q0"), robot.nv),
            read_vector(
                reader,
                ("run", "initial_state"),
                "dq0",
                init.get("dq0", [0.0] * robot.nv),
                robot.nv,
            ),
        )
        try:
            check_initial_state(initial_state, robot.nv)
        except ConfigError as exc:
            key = exc.name if exc.name in ("q0", "dq0") else "q0"
            raise reader.error(("run", "initial_state"), key, str(exc), exc.value) from exc
    controller = _read_controller(reader, doc, dt)
    cases = build_cases(
        reader,
        doc.get("case", []),
        robot,
        trajectory,
        duration,
        name,
        n_trials=n_trials,
        torque_limit=torque_limit,
        controller=controller,
    )
    for case in cases:
        # Motion limits that qd or the start leaves: refused before anything runs.
        check_motion = getattr(case.law, "check_motion", None)
        if callable(check_motion):
            try:
                check_motion(t, initial_state)
            except ConfigError as exc:
                raise reader.error(
                    ("case",), exc.name or "position_limits", str(exc), exc.value
                ) from exc
    disturbance = build_disturbance(reader, dict(doc.get("disturbance", {})), robot, seed)
    if disturbance is not None:
        try:
            check_resolved(disturbance, dt)
        except ConfigError as exc:
            raise reader.error(
                ("disturbance", "random"), "bandwidth", str(exc), exc.value
            ) from exc
    noise = None
    if "noise" in doc:
        table = dict(doc["noise"])
        reader.check(table, _NOISE_KEYS, ("noise",))
        noise = GaussianNoise(
            q_std=float(lookup(table, _NOISE_KEYS, "q_std")),
            dq_std=float(lookup(table, _NOISE_KEYS, "dq_std")),
            seed=int(table.get("seed", seed + 1)),
        )
    plant = build_plant(reader, dict(doc.get("plant", {})), robot, n_trials)
    return Experiment(
        name=name,
        robot=robot,
        trajectory=trajectory,
        cases=cases,
        settings=RunSettings(
            n_trials=n_trials,
            duration=duration,
            dt=dt,
            integrator=integrator,
            disturbance=disturbance,
            measurement_noise=noise,
            plant=plant,
            torque_limit=torque_limit,
            initial_state=initial_state,
            controller=controller,
        ),
        source=str(file),
        description=str(doc.get("description", "")),
        session=build_session(reader, doc.get("session", {})),
    )


def read_session_table(path: str | Path) -> dict[str, Any]:
    """The ``[session]`` table of an experiment file, keys and types checked ({} if none).

    Raises:
        ConfigError: an unknown key or a value of the wrong type (its line named).
    """
    _, doc, reader = read_toml_document(path, "experiment")
    return build_session(reader, doc.get("session", {}))


def bundled_experiment(name: str) -> Path:
    """Path of an experiment shipped with pd-ilc (``"paper"``)."""
    from importlib import resources

    path = Path(
        str(resources.files("pd_ilc.config").joinpath("experiments").joinpath(f"{name}.toml"))
    )
    if not path.is_file():
        raise ConfigError(f"no bundled experiment named {name!r}", name="name", value=name)
    return path


__all__ = [
    "Case",
    "Experiment",
    "ExperimentResult",
    "bundled_experiment",
    "load_experiment",
    "read_session_table",
]
