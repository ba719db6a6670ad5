"""Every table of experiment and sweep files and its keys, in file order.

:data:`EXPERIMENT_TABLES` and :data:`SWEEP_TABLES` list the tables the readers check, each
with the :class:`~pd_ilc.config.keys.Key` records its reader declares beside the code that
reads it (:mod:`pd_ilc.config.experiment`, :mod:`pd_ilc.config.cases`, the builders of the
other tables, :mod:`pd_ilc.config.sweep.reader`). The documentation's reference of the
files' keys is rendered from these, and a test keeps every table a reader checks in them.
"""

from __future__ import annotations

from . import experiment
from ._tables import (
    DISTURBANCE_KEYS,
    FRICTION_KEYS,
    MUJOCO_KEYS,
    PAPER_DISTURBANCE_KEYS,
    PAYLOAD_KEYS,
    PAYLOAD_SCHEDULE_KEYS,
    PLANT_KEYS,
    RANDOM_DISTURBANCE_KEYS,
    ROBOT_KEYS,
    SESSION_KEYS,
    TRAJECTORY_KEYS,
    TRAJECTORY_TYPE,
    TRAJECTORY_TYPES,
    URDF_EDIT_KEYS,
)
from .cases import CASE_KEYS, IDENTIFY_KEYS, POSITION_LIMIT_KEYS
from .keys import FileTable
from .sweep import reader
from .sweep.description import PARAMETERS

#: Every table of an experiment file and its keys, in the order of the file's layout
#: (:mod:`pd_ilc.config.experiment`): what :func:`~pd_ilc.config.experiment.load_experiment`
#: reads.
EXPERIMENT_TABLES: tuple[FileTable, ...] = (
    FileTable("", "the file's top level: its name and its tables", experiment._TOP_KEYS),
    FileTable("[robot]", "the nominal robot", ROBOT_KEYS),
    FileTable(
        "[robot] friction = { ... }",
        "viscous and smoothed Coulomb friction of each joint (also [plant] friction)",
        FRICTION_KEYS,
    ),
    FileTable("[trajectory]", "the desired motion qd(t), of a type", {"type": TRAJECTORY_TYPE}),
    *(
        FileTable(f'[trajectory] type = "{kind}"', TRAJECTORY_TYPES[kind], keys)
        for kind, keys in TRAJECTORY_KEYS.items()
    ),
    FileTable(
        "[run]",
        "the trials, their grid, the integrator and the trials' conditions",
        experiment._RUN_KEYS,
    ),
    FileTable(
        "[run] initial_state = { ... }", "where every trial starts", experiment._INITIAL_STATE_KEYS
    ),
    FileTable("[[case]]", "one learning run: a law of pd_ilc.LAWS and its gains", CASE_KEYS),
    FileTable(
        "[[case]] identify = { ... }",
        "what a model-based law identifies from the trials to learn on",
        IDENTIFY_KEYS,
    ),
    FileTable(
        "[[case]] position_limits = { ... }",
        "the bounds a norm-optimal law keeps on the predicted joint positions",
        POSITION_LIMIT_KEYS,
    ),
    FileTable(
        "[disturbance]", "the disturbance torque Ta(t), the sum of those given", DISTURBANCE_KEYS
    ),
    FileTable("[disturbance] paper = { ... }", "the paper's Ta", PAPER_DISTURBANCE_KEYS),
    FileTable(
        "[disturbance] random = { ... }",
        "a random torque, new in every trial",
        RANDOM_DISTURBANCE_KEYS,
    ),
    FileTable(
        "[noise]", "Gaussian noise on the q and q' the controller sees", experiment._NOISE_KEYS
    ),
    FileTable(
        "[controller]",
        "the joint controller as the robot runs it: its rate, hold and delay",
        experiment._CONTROLLER_KEYS,
    ),
    FileTable(
        "[plant]", "what runs the trials, if not pd-ilc's simulator on the robot", PLANT_KEYS
    ),
    FileTable("[plant] mujoco = { ... }", 'the URDF in MuJoCo (engine = "mujoco")', MUJOCO_KEYS),
    FileTable("[plant] payload = { ... }", "a point mass in every trial", PAYLOAD_KEYS),
    FileTable(
        "[plant] schedule = { ... }",
        "a point mass that changes with the trial",
        PAYLOAD_SCHEDULE_KEYS,
    ),
    FileTable("[plant] urdf = { ... }", "edits of the URDF's links", URDF_EDIT_KEYS),
    FileTable("[session]", "a real arm's limits, checked for every command", SESSION_KEYS),
)

#: Every table of a sweep file and its keys, in the order of its layout
#: (:mod:`pd_ilc.config.sweep`): what :func:`~pd_ilc.config.sweep.load_sweep` reads.
SWEEP_TABLES: tuple[FileTable, ...] = (
    FileTable("", "the file's top level: its base experiments and its tables", reader._TOP_KEYS),
    FileTable("[run]", "overrides of the base experiments' [run]", reader._RUN_KEYS),
    FileTable("[payload]", "where the parameter payload_mass is carried", reader._PAYLOAD_KEYS),
    FileTable(
        "[parameters]",
        "the grid: each a value, a list of values or a range { start, stop, num, log }",
        PARAMETERS,
    ),
    FileTable("[parameters] NAME = { ... }", "a range of a numeric parameter", reader._GRID_KEYS),
    FileTable(
        "[random]",
        "the samples, and NAME = { kind = [...] } for each parameter drawn",
        reader._RANDOM_KEYS,
    ),
    FileTable(
        "[random] NAME = { ... }", "how a parameter is drawn: one of", reader._RANDOM_SPEC_KEYS
    ),
    FileTable("[figure]", "what pd-ilc sweep plots", reader._FIGURE_KEYS),
)

__all__ = ["EXPERIMENT_TABLES", "SWEEP_TABLES"]
