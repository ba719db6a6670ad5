"""session: learning on a real arm through files (``pd-ilc learn``).

A real arm is not a plant of the learning loop: its trials happen outside the process,
between two commands. The workflow, in the order a round flows through it:

- :mod:`~pd_ilc.session.commands`: trial j's command (desired motion, gains,
  feedforward), checked against the hardware limits, as NPZ and CSV files with a checksum
  (and, with ``pd-ilc[ros]``, :func:`command_bag`: a JointTrajectory bag for ros2_control).
- :mod:`~pd_ilc.session.recorded`: the robot's log of the trial (a CSV file or arrays)
  read onto the experiment's grid as a :class:`~pd_ilc.sim.TrialResult`.
- :mod:`~pd_ilc.session.alignment`: a ROS 2 bag's joint states (absolute time) as the
  trial's log: which trial it is and when it started (``pd-ilc[ros]``).
- :mod:`~pd_ilc.session.diverged`: a log that shows the arm diverging (its error past
  ``[session] max_error``, or cut short by a protective stop), kept as a result.
- :mod:`~pd_ilc.session.settings`: the hardware limits and log tolerances of the
  experiment's ``[session]`` table.
- :mod:`~pd_ilc.session.session`: :class:`IlcSession`, the session folder (a result folder
  of kind ``"session"``) that stores each recorded trial and writes the next command.
"""

from ..config.experiment import read_session_table
from ._command_ros import command_bag, read_command
from .alignment import Alignment, BagOptions, bag_log, read_bag
from .commands import Command
from .recorded import TrialLog, log_csv, read_log, recorded_trial, resample_log
from .session import IlcSession, command_path
from .settings import SessionSettings, session_settings

__all__ = [
    "Alignment",
    "BagOptions",
    "Command",
    "IlcSession",
    "SessionSettings",
    "TrialLog",
    "bag_log",
    "command_bag",
    "command_path",
    "log_csv",
    "read_bag",
    "read_command",
    "read_log",
    "read_session_table",
    "recorded_trial",
    "resample_log",
    "session_settings",
]
