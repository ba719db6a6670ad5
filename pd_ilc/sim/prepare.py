"""One trial's inputs, validated and sampled on the grid: :func:`prepare_trial`.

It gives the :class:`~pd_ilc.sim.prepared.PreparedTrial` that both backends step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import (
    FloatArray,
    as_float_array,
    as_gain_matrix,
    check_finite,
    check_shape,
)
from ..errors import ConfigError, ShapeError
from ..model.disturbance import NoDisturbance, check_disturbance, check_resolved, for_trial
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, TrajectorySamples
from .forcing import Forcing
from .prepared import PreparedTrial
from .sampled import grid_step
from .settings import TrialSettings


def prepare_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    grid: FloatArray,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    feedforward: ArrayLike | None = None,
    settings: TrialSettings | None = None,
    trial: int | None = None,
    reference: TrajectorySamples | None = None,
) -> PreparedTrial:
    """Validate the inputs of one trial (``simulate_trial`` documents them).

    Args:
        robot: the plant's model (its nv and limits).
        trajectory: the desired motion.
        grid: (n_steps,) output grid [s], checked (:func:`~pd_ilc.sim.result.check_grid`).
        kp: position gain [N m/rad], scalar, (nv,) or (nv, nv).
        kd: velocity gain [N m s/rad], likewise.
        feedforward: (n_steps, nv) [N m]; default zeros.
        settings: the trial's conditions; default none of them.
        trial: the index of this trial in a learning run: a disturbance with its own
            realisation per trial acts with trial ``trial``'s, and the measurement noise is
            trial ``trial``'s sample; None (a trial on its own): the disturbance as given,
            the noise of trial 0.
        reference: ``trajectory`` already sampled on ``grid``
            (:func:`~pd_ilc.model.trajectory.sample`), for callers that run many trials of
            one motion (the learning loop samples it once per run); sampled here when None.
    """
    conditions = TrialSettings() if settings is None else settings
    nv = robot.nv
    Kp = as_gain_matrix(kp, nv, "kp", semidefinite=True)
    Kd = as_gain_matrix(kd, nv, "kd", semidefinite=True)
    n = grid.size
    tff = _grid_input(feedforward, n, nv, "feedforward")
    tff = np.zeros((n, nv)) if tff is None else tff
    q_noise = dq_noise = None
    if conditions.measurement_noise is not None:
        noise = conditions.measurement_noise
        samples = noise.sample(0 if trial is None else trial, grid, nv)
        q_noise = _grid_input(samples[0], n, nv, "q_noise")
        dq_noise = _grid_input(samples[1], n, nv, "dq_noise")
    limit = None
    if conditions.torque_limit is not None:
        limit = check_finite(
            check_shape(
                as_float_array(conditions.torque_limit, "torque_limit"), (nv,), "torque_limit"
            ),
            "torque_limit",
        )
        if np.any(limit <= 0):
            raise ConfigError(
                f"torque_limit must be positive for every joint, got {limit.tolist()}",
                name="torque_limit",
                value=limit,
            )
    disturbance = conditions.disturbance
    if disturbance is not None and trial is not None:
        disturbance = for_trial(disturbance, trial)
    dist = check_disturbance(disturbance if disturbance is not None else NoDisturbance(nv), nv)
    if n > 1:
        check_resolved(dist, float(np.max(np.diff(grid))))
    grid_torque = tff.copy()
    if q_noise is not None and dq_noise is not None:
        grid_torque -= q_noise @ Kp.T + dq_noise @ Kd.T
    forcing = Forcing(trajectory, dist, grid, grid_torque, Kp, Kd, reference)
    if conditions.initial_state is None:
        q0, v0 = forcing.qd[0].copy(), forcing.dqd[0].copy()
    else:
        q0, v0 = check_initial_state(conditions.initial_state, nv)
    controller = conditions.controller
    if controller is not None and not controller.sampled:
        controller = None  # hold = "continuous" is the continuous PD
    if controller is not None:
        controller.check_grid(grid_step(grid))  # refused before any trial runs
    return PreparedTrial(
        forcing=forcing,
        kp=Kp,
        kd=Kd,
        limit=limit,
        y0=np.concatenate([q0, v0]),
        q_noise=q_noise,
        dq_noise=dq_noise,
        controller=controller,
    )


#: Largest initial joint coordinate [rad or m] and joint speed [rad/s or m/s] accepted:
#: 1e3 rad is 160 turns and 1e3 rad/s about 10^4 rpm, beyond any arm's joint.
MAX_INITIAL_POSITION = 1e3
MAX_INITIAL_SPEED = 1e3


def check_initial_state(initial_state: object, nv: int) -> tuple[FloatArray, FloatArray]:
    """(q0, dq0) checked: a pair of (nv,) finite vectors within the ranges above.

    Raises:
        ConfigError (ShapeError, NonFiniteError): naming the value, the range and the fix.
    """
    if not isinstance(initial_state, (tuple, list)) or len(initial_state) != 2:
        raise ShapeError(
            f"initial_state must be a pair (q0, dq0) of {nv} joint coordinates [rad or m] and "
            f"{nv} speeds [rad/s or m/s], got {initial_state!r:.80}; e.g. "
            f"initial_state=({[0.0] * nv}, {[0.0] * nv})",
            name="initial_state",
            value=initial_state,
        )
    out = []
    for value, name, bound, unit, note in (
        (initial_state[0], "q0", MAX_INITIAL_POSITION, "rad or m", "1e3 rad is 160 turns"),
        (initial_state[1], "dq0", MAX_INITIAL_SPEED, "rad/s or m/s", "1e3 rad/s is 10^4 rpm"),
    ):
        array = check_finite(check_shape(as_float_array(value, name), (nv,), name), name)
        if np.abs(array).max() > bound:
            raise ConfigError(
                f"{name} = {array.tolist()} is out of range: pd-ilc accepts |{name}| <= "
                f"{bound:g} [{unit}] ({note}); give it in {unit.split()[0]}, "
                "within the joints' range of motion",
                name=name,
                value=array,
            )
        out.append(array)
    return out[0], out[1]


# How often (in grid steps) the batch loop checks the sane range; a member that left it is


def _grid_input(value: ArrayLike | None, n: int, nv: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    return check_finite(check_shape(as_float_array(value, name), (n, nv), name), name)
