"""A plain sampled arm for the tests, written apart from pd-ilc's plant (not a test module).

One zero-order-hold PD loop as a real arm runs it, with none of pd-ilc's simulator: at
each tick (every ``ticks`` grid steps) the controller reads (q, q') (plus the noise sample
of that grid point), computes ``u = Kp (qd - q) + Kd (qd' - q') + tff`` (the tick's
samples), saturates it at the torque limit and puts it at the end of a delay line of
``delay`` ticks; the torque that leaves the line is held over the tick (before the first
reading has come through, tick 0's acts). Between ticks the arm is
``q'' = pin.aba(q, q', tau + tau_f(q') - tau_d(t))`` (the friction torque ``tau_f`` of a
:class:`pd_ilc.model.friction.JointFriction`, the disturbance ``tau_d``) stepped by the
classical RK4 with ``substeps`` steps per tick. A payload is the plant's: pass the robot
that carries it.

Three front ends: :func:`plain_zoh_loop` (the sampled simulator's tests), :func:`run_sampled_arm`
(runs a session's command) and :func:`sampled_trial` (the identification tests' plant).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import pd_ilc
from pd_ilc.model.friction import JointFriction
from pd_ilc.model.trajectory import sample
from pd_ilc.sim.result import TrialResult

SUBSTEPS = 16  # RK4 steps per tick
#: Past this |q - qd| [rad] the arm is stopped (a protective stop): the log ends there.
STOP_ERROR = 50.0


def plain_arm(
    plant: pd_ilc.RobotModel,
    t: np.ndarray,
    qd: np.ndarray,
    dqd: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    feedforward: np.ndarray,
    *,
    ticks: int = 1,
    substeps: int = SUBSTEPS,
    delay: int = 0,
    noise: tuple[np.ndarray, np.ndarray] | None = None,
    limit: np.ndarray | None = None,
    disturbance=None,
    friction: JointFriction | None = None,
    stop_error: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sampled loop of the module docstring on ``plant``, from ``(qd[0], dqd[0])``.

    Args:
        plant: the arm that moves (with its payload, if any).
        t: (n,) grid [s]; a tick every ``ticks`` grid steps.
        qd, dqd: (n, nv) the reference [rad], [rad/s].
        kp, kd: (nv, nv) gains.
        feedforward: (n, nv) the torque added at each tick [N m].
        ticks: grid steps per tick.
        substeps: RK4 steps per tick (a multiple of ``ticks``).
        delay: ticks between a reading and the torque it gives acting.
        noise: (q noise, q' noise), each (n, nv), added to what the controller reads.
        limit: (nv,) torque limit [N m], or None.
        disturbance: a pd-ilc disturbance (its ``evaluate``) subtracted from the torque.
        friction: the arm's joint friction, or None.
        stop_error: past this max |q - qd| [rad] at a tick the log ends there.

    Returns:
        (q, q', torque held from each grid point), each (m, nv) with m <= n: m < n only
        where ``stop_error`` stopped the arm.
    """
    assert substeps % ticks == 0, "the RK4 steps must fall on the grid"
    model, data = plant.model, plant.model.createData()
    nv, n = plant.nv, t.size
    per_step = substeps // ticks
    h = float(t[1] - t[0]) / per_step

    def acc(time: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if friction is not None:
            tau = tau + friction.torque(v)
        if disturbance is not None:
            tau = tau - disturbance.evaluate(np.array([time]))[0]
        return pin.aba(model, data, plant.configuration(q), v, tau)

    q, v = qd[0].copy(), dqd[0].copy()
    qs, vs, applied, line = np.empty((n, nv)), np.empty((n, nv)), np.empty((n, nv)), []
    for k in range(n):
        qs[k], vs[k] = q, v
        if k % ticks == 0:
            qm = q if noise is None else q + noise[0][k]
            vm = v if noise is None else v + noise[1][k]
            tau = kp @ (qd[k] - qm) + kd @ (dqd[k] - vm) + feedforward[k]
            if limit is not None:
                tau = np.clip(tau, -limit, limit)
            line.append(tau)
            held = line[max(len(line) - 1 - delay, 0)]
            if stop_error is not None and np.abs(q - qd[k]).max() > stop_error:
                applied[k] = held
                return qs[: k + 1], vs[: k + 1], applied[: k + 1]
        applied[k] = held
        if k == n - 1:
            break
        for i in range(per_step):
            time = t[k] + i * h
            k1v, k1a = v, acc(time, q, v, held)
            k2v = v + 0.5 * h * k1a
            k2a = acc(time + 0.5 * h, q + 0.5 * h * k1v, k2v, held)
            k3v = v + 0.5 * h * k2a
            k3a = acc(time + 0.5 * h, q + 0.5 * h * k2v, k3v, held)
            k4v = v + h * k3a
            k4a = acc(time + h, q + h * k3v, k4v, held)
            q = q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            v = v + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
    return qs, vs, applied


def plain_zoh_loop(
    robot, trajectory, grid, kp, kd, tff, *, ticks, delay, disturbance=None, noise=None, limit=None
):
    """The plain loop on ``robot`` tracking ``trajectory``: (q, q', held torque) per grid point."""
    ref = sample(trajectory, grid, nv=robot.nv)
    return plain_arm(
        robot, grid, ref.q, ref.dq, kp, kd, tff, ticks=ticks, delay=delay,
        disturbance=disturbance, noise=noise, limit=limit,
    )  # fmt: skip


def run_sampled_arm(command, robot, *, stop_error: float = STOP_ERROR, noise=None):
    """Run ``command`` (a zoh command) on ``robot``; its log (t, q, dq, tau) per tick.

    The log has a row per tick: the state read then and the torque held from then on.
    ``noise``: (q noise, q' noise), each (n, nv) on the command's grid: the encoders' error,
    in what the controller reads and in what the log records.
    """
    controller = command.controller
    assert controller is not None and controller.sampled, "the arm needs a zoh command"
    dt = float(command.t[1] - command.t[0])
    per_tick = round(controller.period / dt)
    assert abs(per_tick * dt - controller.period) < 1e-12, "ticks must fall on the grid"
    q, dq, tau = plain_arm(
        robot, command.t, command.qd, command.dqd, command.kp, command.kd,
        command.feedforward, ticks=per_tick, delay=controller.delay,
        limit=command.torque_limit, stop_error=stop_error, noise=noise,
    )  # fmt: skip
    if noise is not None:  # the logger records the readings
        q, dq = q + noise[0][: q.shape[0]], dq + noise[1][: q.shape[0]]
    rows = slice(0, q.shape[0], per_tick)
    return command.t[: q.shape[0]][rows], q[rows], dq[rows], tau[rows]


def sampled_trial(
    nominal: pd_ilc.RobotModel,
    plant: pd_ilc.RobotModel,
    friction: JointFriction,
    trajectory,
    t: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    *,
    substeps: int = 4,
) -> TrialResult:
    """One noise-free trial on ``plant``, a tick per grid step, no delay; as a TrialResult.

    The feedforward is ``nominal``'s inverse dynamics of the reference.

    Returns:
        The trial: the state at each tick, and the torque held from it (``torque[k]``
        acts over [t_k, t_k+1)).
    """
    ref = sample(trajectory, t, nv=nominal.nv)
    feedforward = nominal.inverse_dynamics_trajectory(ref.q, ref.dq, ref.ddq)
    q, dq, torque = plain_arm(
        plant, t, ref.q, ref.dq, kp, kd, feedforward, substeps=substeps, friction=friction
    )
    return TrialResult(
        t=np.array(t),
        q=q,
        dq=dq,
        e=ref.q - q,
        de=ref.dq - dq,
        torque=torque,
        n_steps_taken=(t.size - 1) * substeps,
        max_error_ratio=0.0,
    )
