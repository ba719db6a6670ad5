"""Sweep files: many runs from one base experiment, and the points they expand to.

A sweep file (TOML, read like an experiment file: every key checked, errors name the key and
its line; every key with its unit and default: :data:`pd_ilc.config.layout.SWEEP_TABLES`)
names a base experiment and the parameters to vary::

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
switched law, or the schedule of the ``law`` varied), ``law`` (a law of the registry
:data:`pd_ilc.ilc.laws.LAWS`, built on the case's gains; default the case's), ``case`` (a
case of the base experiment; default its first), ``payload_mass``
[kg], ``disturbance_amplitude`` (factor on the base experiment's disturbance: the paper's
``a`` for the paper's Ta, the std of a random one), ``noise_q_std`` [rad] and
``noise_dq_std`` [rad/s] (measurement noise), ``initial_error`` [rad] (added to every
joint's q0), ``seed`` (of the random disturbance and noise) and ``robot`` (a key of the
``base`` table). The loader checks names and types; the values' ranges are checked when a
point runs, so a bad value (a negative mass) is a failed row, not a failed sweep.

:func:`load_sweep` reads and checks a file into a :class:`Sweep` (plain data, sent to
workers as is); :meth:`Sweep.points` expands it; :func:`~pd_ilc.config.sweep.points.point_run`
turns a point into the :class:`~pd_ilc.config.run_spec.RunSpec` it runs.
"""

from .description import (
    MAX_POINTS,
    NUMERIC_PARAMETERS,
    PARAMETERS,
    BaseFile,
    PayloadSpec,
    Point,
    RandomSpec,
    Sweep,
    base_experiment,
    loaded_experiments,
)
from .points import point_run
from .reader import load_sweep

__all__ = [
    "MAX_POINTS",
    "NUMERIC_PARAMETERS",
    "PARAMETERS",
    "BaseFile",
    "PayloadSpec",
    "Point",
    "RandomSpec",
    "Sweep",
    "base_experiment",
    "load_sweep",
    "loaded_experiments",
    "point_run",
]
