"""Default gains that know the arm's controller: :func:`sampled_default_gains`.

The inertia-based defaults of :func:`pd_ilc.ilc.gains.default_gains` know the arm and the
motion, not the controller's rate and delay. On a sampled arm they may fail the sampled
loop's frozen-time check (:mod:`pd_ilc.analysis.sampled_stability`) already at beta = 1
(the UR5 example at 500 Hz with a tick of delay); this module lowers them until they pass.
The ilc layer cannot do it itself (the check is analysis, above it): the config layer,
which resolves an experiment's gains, calls this where a ``[controller]`` is given.
"""

from __future__ import annotations

import warnings

from .._validation import frozen
from ..errors import UnstableGainsError
from ..ilc.gains import BaseGains, default_gains
from ..model.controller import JointController
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from .sampled_stability import DEFAULT_MIN_DECAY, sampled_loop, stable_beta

#: Lowered default gains pass the check up to this beta (the paper schedule's beta(1)), so
#: that a switching law capped at its stable beta still switches.
DEFAULT_GAINS_HEADROOM = 2.0


class LoweredGainsWarning(UserWarning):
    """The default gains were lowered to pass the sampled loop's check (the message says how)."""


def sampled_default_gains(
    robot: RobotModel,
    trajectory: Trajectory,
    duration: float,
    controller: JointController | None,
    *,
    min_decay: float = DEFAULT_MIN_DECAY,
) -> BaseGains:
    """:func:`~pd_ilc.ilc.gains.default_gains` that keep the controller's sampled loop stable.

    Without a sampled controller, or when the inertia-based defaults pass the check at
    beta = 1, they are returned as they are (bit for bit). Otherwise Kp0 and Kd0 are both
    scaled down (their ratio K kept) to the largest scale whose gains pass the check up to
    beta = :data:`DEFAULT_GAINS_HEADROOM`; the gains' ``how`` says by how much and why, and
    a :class:`LoweredGainsWarning` says so.

    Args:
        robot: the nominal robot.
        trajectory: qd(t).
        duration: the trial's length [s].
        controller: the arm's joint controller, or None.
        min_decay: the slowest decay [1/s] a mode may have.

    Raises:
        UnstableGainsError: no scale of the default gains down to 1e-4 passes (the
            controller's rate, delay or the arm are the problem, not the gains).
    """
    gains = default_gains(robot, trajectory, duration)
    if controller is None or not controller.sampled:
        return gains
    loop = sampled_loop(robot, trajectory, controller, duration)
    base = loop.check(gains.kp0, gains.kd0, min_decay=min_decay)
    if base.stable:
        return gains
    try:
        stable_beta(loop, gains.kp0, gains.kd0, min_decay=min_decay)
    except UnstableGainsError as exc:
        if exc.scale <= 0:
            raise
        scale = exc.scale / DEFAULT_GAINS_HEADROOM
    c = loop.controller
    lowered = BaseGains(
        kp0=frozen(scale * gains.kp0),
        kd0=frozen(scale * gains.kd0),
        how=(
            f"{gains.how}, then times {scale:.4g}: at beta = 1 the sampled loop "
            f"({c.frequency:g} Hz, a delay of {c.delay} tick{'' if c.delay == 1 else 's'}) "
            f"reached a spectral radius of {base.max_radius:.6g}, above the bound "
            f"{base.bound:.6g}; lowered so that it passes up to beta = "
            f"{DEFAULT_GAINS_HEADROOM:g}"
        ),
    )
    warnings.warn(
        f"the default gains were lowered for the sampled arm: {lowered.how} (give kp0 and "
        "kd0 to choose them yourself)",
        LoweredGainsWarning,
        stacklevel=2,
    )
    return lowered


__all__ = ["DEFAULT_GAINS_HEADROOM", "LoweredGainsWarning", "sampled_default_gains"]
