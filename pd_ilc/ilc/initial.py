"""The feedforward of trial 0: zero (the paper's), the model's inverse dynamics, or given.

ILC learns the feedforward trial by trial from ``Tff^0``. The paper starts from zero, so
trial 0 is the PD alone and the learned signal must rise from 0 to the gravity torque
within the first samples of trial 1 (on a UR5, an edge of tens of kN m/s that a real arm's
rate bound refuses). Practitioners start from the model instead: ``Tff^0 = RNEA(qd, qd',
qd'')`` of the model (its friction included when it has some), so the PD and the learning
only correct what the model gets wrong.

:func:`initial_feedforward` resolves a kind (:data:`INITIAL_FEEDFORWARDS`) or an array to
the (n_steps, nv) samples of trial 0; the laws recover ``Tff^j`` from each trial's record,
so what trial 0 starts from carries through every later trial.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_finite, frozen
from ..errors import ConfigError, ShapeError
from ..model.robot import RobotModel
from ..model.trajectory import TrajectorySamples

#: The kinds of trial 0's feedforward: none (the paper's), or the model's inverse dynamics.
INITIAL_FEEDFORWARDS: tuple[str, ...] = ("zero", "inverse-dynamics")

InitialFeedforward = str | ArrayLike | None


def inverse_dynamics(robot: RobotModel, reference: TrajectorySamples) -> FloatArray:
    """RNEA of the model along the sampled desired motion [N m], (n_steps, nv).

    The torque that makes the model follow qd exactly with no feedback: the rigid-body
    dynamics (Pinocchio's RNEA) and, where the model has joint friction, the torque that
    overcomes it.
    """
    # RobotModel.inverse_dynamics includes the model's friction when it has some.
    torque = robot.inverse_dynamics_trajectory(reference.q, reference.dq, reference.ddq)
    return frozen(np.ascontiguousarray(torque, dtype=np.float64))


def initial_feedforward(
    value: InitialFeedforward, robot: RobotModel, reference: TrajectorySamples
) -> FloatArray | None:
    """Trial 0's feedforward samples from a kind or an array.

    Args:
        value: ``None`` or ``"zero"`` (none), ``"inverse-dynamics"`` (:func:`inverse_dynamics`
            of ``robot``), or the (n_steps, nv) samples [N m] themselves.
        robot: the model the inverse dynamics are taken from.
        reference: qd sampled on the trial's grid.

    Returns:
        (n_steps, nv) [N m], read-only; None for no feedforward.

    Raises:
        ConfigError: an unknown kind.
        ShapeError: an array that is not (n_steps, nv).
        NonFiniteError: an array with a NaN or an infinity.
    """
    if value is None or (isinstance(value, str) and value == "zero"):
        return None
    if isinstance(value, str):
        if value != "inverse-dynamics":
            raise ConfigError(
                f"initial_feedforward = {value!r} is not a kind; use one of "
                f"{', '.join(repr(k) for k in INITIAL_FEEDFORWARDS)} or an array of "
                "(n_steps, nv) torques [N m]",
                name="initial_feedforward",
                value=value,
            )
        return inverse_dynamics(robot, reference)
    array = as_float_array(value, "initial_feedforward")
    shape = (reference.t.size, robot.nv)
    if array.shape != shape:
        raise ShapeError(
            f"initial_feedforward must have shape {shape} (one torque [N m] per grid sample "
            f"and joint), got {array.shape}",
            name="initial_feedforward",
            value=array.shape,
        )
    return frozen(check_finite(array, "initial_feedforward"))


def describe_initial(value: InitialFeedforward) -> dict[str, Any]:
    """What a history records of trial 0's feedforward (nothing for none, as before)."""
    if value is None or (isinstance(value, str) and value == "zero"):
        return {}
    if isinstance(value, str):
        return {"initial_feedforward": value}
    array = np.ascontiguousarray(value, dtype=np.float64)
    digest = hashlib.sha256(array.tobytes()).hexdigest()
    return {"initial_feedforward": {"shape": list(array.shape), "sha256": digest}}


__all__ = ["INITIAL_FEEDFORWARDS", "describe_initial", "initial_feedforward", "inverse_dynamics"]
