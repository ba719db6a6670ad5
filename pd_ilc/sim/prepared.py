"""What a backend steps, and what it records: :class:`PreparedTrial`, :func:`trial_result`.

:func:`~pd_ilc.sim.prepare.prepare_trial` builds a :class:`PreparedTrial`; both backends
step it and record what they stepped with :func:`trial_result`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import FloatArray, frozen
from ..model.controller import JointController
from .forcing import Forcing
from .result import TrialResult


@dataclass(frozen=True)
class PreparedTrial:
    """One trial's inputs, validated and sampled on the grid (internal to pd-ilc).

    Attributes:
        forcing: the time-only part of the closed loop.
        kp: (nv, nv) [N m/rad].
        kd: (nv, nv) [N m s/rad].
        limit: (nv,) torque saturation [N m], or None.
        y0: (2 nv,) initial state (q0, q0') [rad, rad/s].
        q_noise: (n_steps, nv) [rad] or None.
        dq_noise: (n_steps, nv) [rad/s] or None.
        controller: the arm's sampled controller (``hold = "zoh"``), stepped by
            :func:`~pd_ilc.sim.kernel.run_native_sampled` (or its NumPy reference
            :func:`~pd_ilc.sim.sampled.run_sampled`); None: the continuous PD.
    """

    forcing: Forcing
    kp: FloatArray
    kd: FloatArray
    limit: FloatArray | None
    y0: FloatArray
    q_noise: FloatArray | None
    dq_noise: FloatArray | None
    controller: JointController | None = None


def trial_result(
    grid: FloatArray,
    tr: PreparedTrial,
    states: FloatArray,
    steps: int,
    max_ratio: float,
    applied: FloatArray | None = None,
) -> TrialResult:
    """The recorded trial from its states (n_steps, 2 nv) on the grid.

    ``applied``: (n_steps, nv) the torque that acted [N m], where it is not the continuous
    PD's at the grid points (a sampled controller's held torque); None: computed here.
    """
    nv = tr.kp.shape[0]
    f = tr.forcing
    q = np.ascontiguousarray(states[:, :nv])
    dq = np.ascontiguousarray(states[:, nv:])
    if applied is None:
        torque = f.c - q @ tr.kp.T - dq @ tr.kd.T
        if tr.limit is not None:
            torque = np.clip(torque, -tr.limit, tr.limit)
    else:
        torque = applied
    return TrialResult(
        t=frozen(grid.copy()),
        q=frozen(q),
        dq=frozen(dq),
        e=frozen(f.qd - q),
        de=frozen(f.dqd - dq),
        torque=frozen(torque),
        n_steps_taken=steps,
        max_error_ratio=max_ratio,
        q_noise=None if tr.q_noise is None else frozen(tr.q_noise),
        dq_noise=None if tr.dq_noise is None else frozen(tr.dq_noise),
        controller=tr.controller if tr.controller is not None and tr.controller.sampled else None,
    )


__all__ = ["PreparedTrial", "trial_result"]
