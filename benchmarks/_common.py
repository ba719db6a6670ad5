"""Shared pieces of the benchmarks: robots, the plain RK4 baseline, median timing, reports."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from _report import write_report

import pd_ilc

__all__ = [
    "gains_for",
    "median_time",
    "rk4_trial",
    "robot_named",
    "smooth_trajectory",
    "write_report",
]


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` runs [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def robot_named(name: str) -> pd_ilc.RobotModel:
    """The paper arm, UR5, Panda (arm only, fingers locked) or an n-joint chain ("chain30")."""
    if name == "paper":
        return pd_ilc.load_robot("paper")
    if name.startswith("chain"):
        n = int(name[5:])
        model = pin.buildSampleModelManipulator() if n == 6 else _chain(n)
        return pd_ilc.RobotModel(model=model, name=name, source=f"chain of {n} links")
    import example_robot_data

    model = example_robot_data.load(name).model
    if name == "panda":
        fingers = [model.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
        model = pin.buildReducedModel(model, fingers, pin.neutral(model))
    return pd_ilc.RobotModel(model=model, name=name, source=name)


def _chain(n: int) -> pin.Model:
    """A planar-ish chain of n revolute links (0.2 m, 1 kg), axes alternating y/z."""
    model = pin.Model()
    parent = 0
    for i in range(n):
        joint = pin.JointModelRY() if i % 2 == 0 else pin.JointModelRZ()
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.2 if i else 0.0]))
        parent = model.addJoint(parent, joint, placement, f"j{i}")
        inertia = pin.Inertia.FromBox(1.0, 0.04, 0.04, 0.2)
        inertia.lever = np.array([0.0, 0.0, 0.1])
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    return model


def smooth_trajectory(robot: pd_ilc.RobotModel) -> pd_ilc.SumOfSines:
    """A smooth motion about the neutral pose: 0.3 rad at 1-2 rad/s per joint."""
    n = robot.nv
    return pd_ilc.SumOfSines(
        amplitudes=np.full((n, 1), 0.3),
        frequencies=np.linspace(1.0, 2.0, n)[:, None],
        phases=np.linspace(0.0, np.pi, n)[:, None],
    )


def gains_for(robot: pd_ilc.RobotModel) -> np.ndarray:
    """Inertia-scaled diagonal PD gains, ~ 210 for the paper arm's scale."""
    m = robot.mass_matrix(np.zeros(robot.nv))
    return 100.0 * np.maximum(np.diag(m), 0.05)


def rk4_trial(robot, trajectory, gain, dt: float, duration: float, disturbance=None) -> np.ndarray:
    """The plain Python RK4 loop over pin.aba (the issue's baseline): PD + no feedforward.

    The desired motion is precomputed on the half-step grid (the baseline is not charged
    for evaluating the trajectory), so the loop is what a careful user writes by hand.
    """
    model, data = robot.model, robot.model.createData()
    n_steps = round(duration / dt)
    tt = np.arange(2 * n_steps + 1) * (dt / 2)
    qd, dqd, _ = trajectory.evaluate(tt)
    ta = np.zeros_like(qd) if disturbance is None else disturbance.evaluate(tt)
    c = gain * qd + gain * dqd - ta  # exogenous part of the torque
    nv = robot.nv
    q = qd[0].copy()
    v = dqd[0].copy()
    out = np.empty((n_steps + 1, 2 * nv))
    out[0, :nv], out[0, nv:] = q, v
    h = dt
    aba = pin.aba
    for k in range(n_steps):
        c0, cm, c1 = c[2 * k], c[2 * k + 1], c[2 * k + 2]
        a1 = aba(model, data, q, v, c0 - gain * q - gain * v)
        q2 = q + 0.5 * h * v
        v2 = v + 0.5 * h * a1
        a2 = aba(model, data, q2, v2, cm - gain * q2 - gain * v2)
        q3 = q + 0.5 * h * v2
        v3 = v + 0.5 * h * a2
        a3 = aba(model, data, q3, v3, cm - gain * q3 - gain * v3)
        q4 = q + h * v3
        v4 = v + h * a3
        a4 = aba(model, data, q4, v4, c1 - gain * q4 - gain * v4)
        q = q + (h / 6) * (v + 2 * v2 + 2 * v3 + v4)
        v = v + (h / 6) * (a1 + 2 * a2 + 2 * a3 + a4)
        out[k + 1, :nv], out[k + 1, nv:] = q, v
    return out
