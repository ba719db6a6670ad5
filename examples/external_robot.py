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

The simulated arm is pd-ilc's plant (:class:`pd_ilc.sim.plant.SimulatedPlant`: Pinocchio's
ABA stepped by RODAS3) or, with ``--engine mujoco``, the same URDF in MuJoCo
(:class:`pd_ilc.sim.mujoco.MujocoPlant`, RK4), on the robot named by ``--robot``; it knows
nothing of the experiment. Between the command's grid times the desired motion is the
cubic Hermite curve through its (qd, qd') samples and the feedforward is linear, as the
command file says it is replayed.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pd_ilc.model.robot import RobotModel, load_robot
from pd_ilc.session.commands import Command, read_command
from pd_ilc.session.recorded import log_csv, resample_log
from pd_ilc.sim import Rodas3, TrialResult, TrialSettings, prepare_trial
from pd_ilc.sim.plant import SimulatedPlant

RATE = 500.0  # [Hz] the logger's rate
JITTER = 2e-4  # [s] timestamp jitter, uniform in +-JITTER
Q_STD = 1e-6  # [rad] encoder noise (about a 22-bit encoder)
DQ_STD = 1e-4  # [rad/s] speed noise
REFINE = 4  # the arm is stepped on the command's grid refined this many times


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
    engine: str = "pd-ilc",
    rate: float = RATE,
    jitter: float = JITTER,
    q_std: float = Q_STD,
    dq_std: float = DQ_STD,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run one command on the simulated arm; return its log (t, q, dq, tau).

    The arm is stepped on the command's grid refined :data:`REFINE` times (uniform, as
    MuJoCo needs); its PD acts on its sensor readings (true state plus noise, drawn on that
    grid and linear between), which are also what the log records. The states at the log's
    times are the cubic Hermite curve through the refined grid's (q, q') (error O(h^4),
    h = dt / 4), and tau is the PD law there plus the feedforward, saturated at the
    command's torque limit: the torque the drive applied at that instant.

    Args:
        command: the trial's command.
        robot: the arm.
        engine: ``"pd-ilc"`` (pd-ilc's plant) or ``"mujoco"`` (the same URDF in MuJoCo).
        rate: log rate [Hz].
        jitter: timestamp jitter, uniform in +-jitter [s].
        q_std: angle noise [rad].
        dq_std: speed noise [rad/s].
        seed: noise and jitter seed (with the trial index).

    Returns:
        t (m,) [s], q (m, nv) [rad], dq (m, nv) [rad/s], tau (m, nv) [N m].
    """
    if tuple(robot.joint_names) != command.joint_names:
        raise SystemExit(
            f"the command is for joints {list(command.joint_names)}, the robot has "
            f"{list(robot.joint_names)}"
        )
    if command.controller is not None and command.controller.sampled:
        raise SystemExit(
            f"the command is for a sampled arm ({command.controller.frequency:g} Hz, "
            'hold = "zoh"); this stand-in arm is simulated continuous: give the experiment '
            '[controller] hold = "continuous" to try a session with it'
        )
    rng = np.random.default_rng([seed, command.trial])
    grid = np.linspace(command.t[0], command.t[-1], (command.t.size - 1) * REFINE + 1)
    t_log = log_times(float(command.t[-1]), rate, jitter, rng)

    def on(times: np.ndarray, values: np.ndarray, where: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(where, times, v) for v in values.T])

    feedforward = on(command.t, command.feedforward, grid)
    noise = (
        rng.normal(0.0, q_std, (grid.size, command.nv)),
        rng.normal(0.0, dq_std, (grid.size, command.nv)),
    )
    motion = HermiteMotion(command.t, command.qd, command.dqd)
    trial = prepare_trial(
        robot,
        motion,
        grid,
        kp=command.kp,
        kd=command.kd,
        feedforward=feedforward,
        settings=TrialSettings(
            initial_state=(command.q0, command.dq0),
            torque_limit=command.torque_limit,
            measurement_noise=noise,
        ),
    )
    (result,) = plant(robot, engine).run(grid, [trial], Rodas3(rtol=1e-8, atol=1e-10), 1)
    if not isinstance(result, TrialResult):
        raise SystemExit(f"the simulated arm diverged: {result}")
    q, dq, _ = resample_log(grid, result.q, result.dq, result.torque, t_log)
    q_seen, dq_seen = q + on(grid, noise[0], t_log), dq + on(grid, noise[1], t_log)
    qd, dqd, _ = motion.evaluate(t_log)
    tau = (qd - q_seen) @ command.kp.T + (dqd - dq_seen) @ command.kd.T
    tau += on(command.t, command.feedforward, t_log)
    if command.torque_limit is not None:
        tau = np.clip(tau, -command.torque_limit, command.torque_limit)
    return t_log, q_seen, dq_seen, tau


def plant(robot: RobotModel, engine: str) -> Any:
    """The simulated arm: pd-ilc's plant, or MuJoCo's (``pip install pd-ilc[mujoco]``)."""
    if engine == "pd-ilc":
        return SimulatedPlant(robot)
    if engine == "mujoco":
        from pd_ilc.sim.mujoco import MujocoPlant

        return MujocoPlant(robot)
    raise SystemExit(f"--engine must be pd-ilc or mujoco, got {engine!r}")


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
    parser.add_argument(
        "--engine",
        choices=("pd-ilc", "mujoco"),
        default="pd-ilc",
        help="the simulated arm: pd-ilc's plant (default) or MuJoCo (pd-ilc[mujoco])",
    )
    args = parser.parse_args(argv)
    command = read_command(args.command)
    robot = load_robot(args.robot)
    t, q, dq, tau = run_command(
        command,
        robot,
        engine=args.engine,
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
