"""A stand-in for a real arm that speaks to pd-ilc only through files.

It reads a trial's command (``commands/trial_NNNN.npz`` or ``.csv`` of a ``pd-ilc learn``
session), runs it on a simulated arm (its own PD on the command's qd, qd' plus the
feedforward, acting on its noisy sensor readings), and writes the trial's log as a real
robot's logger would: rows at ``--rate`` Hz (default 500) with timestamp jitter (default
+-0.2 ms), joint angles and speeds with sensor noise, and the applied torque::

    pd-ilc learn examples/some.toml --out session/
    python examples/external_robot.py session/commands/trial_0000.npz --robot paper \
        --out log0.csv
    pd-ilc learn session/ --record log0.csv        # writes commands/trial_0001.*

The simulated arm is pd-ilc's plant (:func:`pd_ilc.sim.run_prepared`: Pinocchio's ABA
stepped by RODAS3) on the robot named by ``--robot``; it knows nothing of the experiment.
Between the command's grid times the desired motion is the cubic Hermite curve through its
(qd, qd') samples and the feedforward is linear, as the command file says it is replayed.
The arm is stepped on the union of the command's grid and the log's times, so the logged
states are the integrated ones (no interpolation on the robot's side).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pd_ilc.ilc.recorded import log_csv
from pd_ilc.model.robot import RobotModel, load_robot
from pd_ilc.results.commands import Command, read_command
from pd_ilc.sim import Rodas3, prepare_trial, run_prepared

RATE = 500.0  # [Hz] the logger's rate
JITTER = 2e-4  # [s] timestamp jitter, uniform in +-JITTER
Q_STD = 1e-6  # [rad] encoder noise (about a 22-bit encoder)
DQ_STD = 1e-4  # [rad/s] speed noise


class HermiteMotion:
    """qd(t) between the command's samples: cubic Hermite through (qd, qd'), a Trajectory."""

    def __init__(self, t: np.ndarray, qd: np.ndarray, dqd: np.ndarray) -> None:
        from scipy.interpolate import CubicHermiteSpline

        self.nv = int(qd.shape[1])
        self._spline = CubicHermiteSpline(t, qd, dqd, axis=0, extrapolate=True)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """qd, qd', qd'' at ``t`` (m,): each (m, nv) [rad, rad/s, rad/s^2]."""
        tt = np.asarray(t, dtype=np.float64)
        return self._spline(tt), self._spline(tt, 1), self._spline(tt, 2)


def log_times(duration: float, rate: float, jitter: float, rng: np.random.Generator) -> np.ndarray:
    """The logger's timestamps: k / rate plus uniform jitter, inside [0, duration]."""
    n = int(np.floor(duration * rate + 1e-9)) + 1
    t = np.arange(n) / rate + rng.uniform(-jitter, jitter, n)
    t[0] = max(t[0], 0.0)
    return np.unique(np.clip(t, 0.0, duration))


def run_command(
    command: Command,
    robot: RobotModel,
    *,
    rate: float = RATE,
    jitter: float = JITTER,
    q_std: float = Q_STD,
    dq_std: float = DQ_STD,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run one command on the simulated arm; return its log (t, q, dq, tau).

    The arm's PD acts on its sensor readings (true state plus the noise), which are also
    what the log records; tau is the torque applied (saturated at the command's limit).

    Returns:
        t (m,) [s], q (m, nv) [rad], dq (m, nv) [rad/s], tau (m, nv) [N m].
    """
    if tuple(robot.joint_names) != command.joint_names:
        raise SystemExit(
            f"the command is for joints {list(command.joint_names)}, the robot has "
            f"{list(robot.joint_names)}"
        )
    rng = np.random.default_rng([seed, command.trial])
    duration = float(command.t[-1])
    t_log = log_times(duration, rate, jitter, rng)
    grid = np.union1d(command.t, t_log)
    feedforward = np.column_stack(
        [np.interp(grid, command.t, command.feedforward[:, i]) for i in range(command.nv)]
    )
    noise = (
        rng.normal(0.0, q_std, (grid.size, command.nv)),
        rng.normal(0.0, dq_std, (grid.size, command.nv)),
    )
    trial = prepare_trial(
        robot,
        HermiteMotion(command.t, command.qd, command.dqd),
        grid,
        kp=command.kp,
        kd=command.kd,
        feedforward=feedforward,
        initial_state=(command.q0, command.dq0),
        torque_limit=command.torque_limit,
        measurement_noise=noise,
    )
    (result,) = run_prepared(robot, grid, [trial], Rodas3(rtol=1e-8, atol=1e-10), 1)
    if not hasattr(result, "q"):
        raise SystemExit(f"the simulated arm diverged: {result}")
    rows = np.searchsorted(grid, t_log)
    q = result.q[rows] + noise[0][rows]
    dq = result.dq[rows] + noise[1][rows]
    return t_log, q, dq, np.array(result.torque[rows])


def write_log(path: str | Path, command: Command, t, q, dq, tau) -> Path:
    """Write the log with the command's trial and checksum in its header."""
    out = Path(path)
    text = log_csv(t, q, dq, tau, command.joint_names, trial=command.trial, command=command.sha256)
    out.write_text(text, encoding="utf-8")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Read a command, run it, write its log; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", type=Path, help="the command file (.npz or .csv)")
    parser.add_argument("--robot", required=True, help="the arm (bundled name or URDF path)")
    parser.add_argument("--out", type=Path, required=True, help="the log file to write (.csv)")
    parser.add_argument("--rate", type=float, default=RATE, help="log rate [Hz] (default 500)")
    parser.add_argument("--jitter", type=float, default=JITTER, help="timestamp jitter [s]")
    parser.add_argument("--q-std", type=float, default=Q_STD, help="angle noise [rad]")
    parser.add_argument("--dq-std", type=float, default=DQ_STD, help="speed noise [rad/s]")
    parser.add_argument("--seed", type=int, default=0, help="noise and jitter seed")
    args = parser.parse_args(argv)
    command = read_command(args.command)
    robot = load_robot(args.robot)
    t, q, dq, tau = run_command(
        command,
        robot,
        rate=args.rate,
        jitter=args.jitter,
        q_std=args.q_std,
        dq_std=args.dq_std,
        seed=args.seed,
    )
    write_log(args.out, command, t, q, dq, tau)
    print(f"trial {command.trial}: {t.size} rows at {args.rate:g} Hz -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
