"""A plain sampled arm for session tests: a command run as a robot's joint controller runs it.

Written from the command alone, with none of pd-ilc's plant: at each tick i (every
1 / frequency s, on the command's grid) the controller reads (q, q'), computes
``u_i = Kp (qd_i - q) + Kd (qd'_i - q') + tff_i`` (the tick's samples), saturates it at the
command's torque limit and puts it at the end of a delay line of ``delay`` ticks; the
torque that leaves the line is held over the tick (before the first reading has come
through, tick 0's acts). Between ticks the arm is ``q'' = pin.aba(q, q', tau)`` stepped by
the classical RK4 at tick / 16. The log has a row per tick: the state read then and the
torque held from then on.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

SUBSTEPS = 16  # RK4 steps per tick
#: Past this |q - qd| [rad] the arm is stopped (a protective stop): the log ends there.
STOP_ERROR = 50.0


def run_sampled_arm(command, robot, *, stop_error: float = STOP_ERROR):
    """Run ``command`` (a zoh command) on ``robot``; its log (t, q, dq, tau) per tick."""
    controller = command.controller
    assert controller is not None and controller.sampled, "the arm needs a zoh command"
    model, data = robot.model, robot.model.createData()
    h, delay = controller.period, controller.delay
    dt = float(command.t[1] - command.t[0])
    per_tick = round(h / dt)
    assert abs(per_tick * dt - h) < 1e-12, "ticks must fall on the command's grid"
    limit = np.inf if command.torque_limit is None else command.torque_limit
    q, v = command.q0.copy(), command.dq0.copy()
    line: list[np.ndarray] = []
    rows_t, rows_q, rows_v, rows_tau = [], [], [], []

    def accel(q_, v_, tau_):
        return pin.aba(model, data, robot.configuration(q_), v_, tau_)

    for k in range(0, command.t.size, per_tick):
        u = command.kp @ (command.qd[k] - q) + command.kd @ (command.dqd[k] - v)
        u = np.clip(u + command.feedforward[k], -limit, limit)
        line.append(u)
        tau = line[0] if len(line) <= delay else line.pop(0)
        rows_t.append(command.t[k])
        rows_q.append(q.copy())
        rows_v.append(v.copy())
        rows_tau.append(tau.copy())
        if np.abs(q - command.qd[k]).max() > stop_error or k + per_tick >= command.t.size:
            break
        step = h / SUBSTEPS
        for _ in range(SUBSTEPS):
            a1 = accel(q, v, tau)
            a2 = accel(q + 0.5 * step * v, v + 0.5 * step * a1, tau)
            a3 = accel(q + 0.5 * step * (v + 0.5 * step * a1), v + 0.5 * step * a2, tau)
            a4 = accel(q + step * (v + 0.5 * step * a2), v + step * a3, tau)
            q = q + step * (v + step / 6.0 * (a1 + a2 + a3))
            v = v + step / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    return (np.array(rows_t), np.array(rows_q), np.array(rows_v), np.array(rows_tau))
