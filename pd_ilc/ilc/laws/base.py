"""What every learning law is: the :class:`LearningLaw` protocol and its gains.

The learning loop asks a law, before trial j, for the feedback gains of that trial
(:meth:`LearningLaw.gains`) and for the feedforward torque to replay
(:meth:`LearningLaw.feedforward`, from the previous trial's record), so a new law plugs in
without touching the loop or the simulator. The helpers below are shared by the law
families (:mod:`.pd`, :mod:`.offline`, :mod:`.qfilter`, :mod:`.model_based`); the gain
schedules are :mod:`.schedules`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import FloatArray, IndexArray, as_float_array, as_gain_matrix, frozen
from ...errors import ConfigError
from ...model.controller import JointController
from ...sim import TrialResult
from ...sim.sampled import grid_step


@dataclass(frozen=True)
class TrialGains:
    """Feedback gains of one trial.

    Attributes:
        kp: (nv, nv) [N m/rad].
        kd: (nv, nv) [N m s/rad].
        beta: the scale applied to the base gains (1 for laws without a schedule).
    """

    kp: FloatArray
    kd: FloatArray
    beta: float


@runtime_checkable
class LearningLaw(Protocol):
    """What the learning loop needs of a learning law."""

    @property
    def name(self) -> str:
        """Label of the law in results."""
        ...

    def check(self, n_trials: int, nv: int) -> None:
        """Raise :class:`~pd_ilc.errors.ConfigError` if the law cannot run these trials."""
        ...

    def gains(self, trial: int, nv: int) -> TrialGains:
        """Feedback gains inside trial ``trial``."""
        ...

    def feedforward(
        self, trial: int, previous: TrialResult | None, n_steps: int, nv: int
    ) -> FloatArray:
        """Feedforward (n_steps, nv) [N m] of trial ``trial`` from the previous trial."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-able description, for provenance in saved results."""
        ...


# -- gains --------------------------------------------------------------------------------

#: Largest gain eigenvalue a law accepts [N m/rad, N m s/rad, or N/m, N s/m]. The stiffest
#: joint drives (harmonic drives, direct-drive motors) are about 1e5-1e6 N m/rad: a control
#: gain far above the joint's own stiffness is a typo (a missing decimal point or unit).
MAX_GAIN = 1e7


def check_gain(value: ArrayLike, name: str, *, semidefinite: bool = False) -> None:
    """Check a gain when a law is built, before the robot (nv) is known.

    A scalar, an (n,) diagonal or an (n, n) matrix: numbers, finite, symmetric, positive
    definite (semi-definite with ``semidefinite``) and no larger than :data:`MAX_GAIN`.
    The shape against the robot is checked by the law's ``check(n_trials, nv)``.

    Raises:
        ConfigError (NonFiniteError, ShapeError): naming the gain, the value and the fix.
    """
    if isinstance(value, (bool, np.bool_, str, bytes)) or (
        isinstance(value, np.ndarray) and value.dtype.kind not in "iuf"
    ):
        raise ConfigError(
            f"{name} must be a number, a vector or a matrix of numbers [N m/rad or N m s/rad], "
            f"got {value!r} ({type(value).__name__})",
            name=name,
            value=value,
        )
    array = as_float_array(value, name)
    n = 1 if array.ndim == 0 else int(array.shape[0])
    matrix = as_gain_matrix(array, max(n, 1), name, semidefinite=semidefinite)
    largest = float(np.linalg.eigvalsh(matrix).max())
    if largest > MAX_GAIN:
        raise ConfigError(
            f"{name} has a gain of {largest:g}, above the {MAX_GAIN:g} [N m/rad or N m s/rad] "
            "pd-ilc accepts (the stiffest joint drives are about 1e6 N m/rad); check its unit "
            "and decimal point, e.g. 210.0 for the paper's arm",
            name=name,
            value=value,
        )


def trial_gains(
    kp: ArrayLike,
    kd: ArrayLike,
    nv: int,
    beta: float = 1.0,
    *,
    names: tuple[str, str] = ("kp", "kd"),
    semidefinite: bool = False,
) -> TrialGains:
    """The gains beta Kp and beta Kd, as checked (nv, nv) read-only matrices.

    Args:
        kp: position gain: scalar, (nv,) or (nv, nv) [N m/rad].
        kd: velocity gain, same forms [N m s/rad].
        nv: joints of the run.
        beta: the scale of this trial (1 for a law without a schedule).
        names: the gains' names in error messages (``("kp0", "kd0")`` for base gains).
        semidefinite: accept zero gains (no feedback).

    Raises:
        ConfigError (ShapeError): a gain of the wrong shape, not symmetric, or not
            positive definite (semi-definite with ``semidefinite``).
    """
    kp_matrix = as_gain_matrix(kp, nv, names[0], semidefinite=semidefinite)
    kd_matrix = as_gain_matrix(kd, nv, names[1], semidefinite=semidefinite)
    return TrialGains(kp=frozen(kp_matrix * beta), kd=frozen(kd_matrix * beta), beta=beta)


def listed(value: ArrayLike) -> Any:
    """A gain or weight as JSON-able floats (a number, or nested lists), for ``describe``."""
    return np.asarray(value, dtype=float).tolist()


# -- what the laws read from the previous trial --------------------------------------------


def replay_previous_torque(previous: TrialResult | None, n_steps: int, nv: int) -> FloatArray:
    """T^{j-1}: the whole torque the previous trial applied (zeros before the first).

    Under a sampled controller (``previous.controller``) the torque is returned where it was
    read, so that replayed as the next trial's feedforward it acts when it acted: the
    torque read at tick i acts from grid point (i + d) m (period m grid steps, ``delay`` d
    ticks), so row k of the result is ``T[(i + d) m]`` for the tick i of k (k // m), held
    between ticks (a zero-order hold applies tick samples only). The last d ticks, whose
    torque acts after the trial, hold the last one recorded.
    """
    if previous is None:
        return np.zeros((n_steps, nv))
    if previous.torque.shape != (n_steps, nv):
        raise ConfigError(
            f"the previous trial's torque has shape {previous.torque.shape}, expected "
            f"{(n_steps, nv)}; all trials must share one time grid",
            name="feedforward",
            value=previous.torque.shape,
        )
    torque = np.array(previous.torque)
    rows = tick_rows(previous.controller, previous.t, n_steps)
    return torque if rows is None else torque[rows[1]]


def tick_rows(
    controller: JointController | None, t: ArrayLike, n_steps: int
) -> tuple[IndexArray, IndexArray] | None:
    """Where each sample's tick was read, and where its torque acted (sampled loops).

    Args:
        controller: the trial's sampled controller, or None (the continuous PD).
        t: (n_steps,) the trial's uniform grid [s].
        n_steps: samples of the grid.

    Returns:
        None for the continuous PD; else (read, acted), each (n_steps,) grid indices: the
        tick i of sample k (i = k // m, period m grid steps) is read at ``i m`` and its
        torque acts at ``(i + d) m`` (``delay`` d ticks); ticks whose torque acts after
        the trial take the last tick that acted within it.
    """
    if controller is None:
        return None
    m = controller.check_grid(grid_step(np.asarray(t, dtype=np.float64)))
    shift = controller.delay * m
    last = (n_steps - 1 - shift) // m  # the last tick whose torque acts within the trial
    tick = np.minimum(np.arange(n_steps) // m, max(last, 0))
    if last < 0:  # no reading acted within the trial: nothing to shift
        return np.arange(n_steps), np.arange(n_steps)
    return tick * m, tick * m + shift


def measured_errors(previous: TrialResult) -> tuple[FloatArray, FloatArray]:
    """(e_m, e_m') of a recorded trial: the errors the controller saw, each (n_steps, nv)."""
    e = getattr(previous, "e_measured", previous.e)
    de = getattr(previous, "de_measured", previous.de)
    return np.asarray(e, dtype=np.float64), np.asarray(de, dtype=np.float64)


def previous_feedforward(
    previous: TrialResult,
    gains: TrialGains,
    n_steps: int,
    nv: int,
) -> FloatArray:
    """Tff^{j-1} recovered from the record: T^{j-1} - Kp e_m^{j-1} - Kd e_m'^{j-1}.

    Exact (to rounding) for fixed gains; when the torque saturated it is the feedforward
    the actuator effectively delivered (the learned signal cannot wind up).

    Under a sampled controller (``previous.controller``, period m grid steps, ``delay`` d
    ticks) the torque read at tick i (grid point i m) acts from grid point (i + d) m, so
    the feedforward of tick i is ``T[(i + d) m] - Kp e_m[i m] - Kd e_m'[i m]``, and the
    samples between ticks (which a zero-order hold never applies) hold their tick's value.
    The last d ticks' torques act after the trial's end: their feedforward, which no
    sample of the trial responds to, holds the last one recovered.

    Args:
        previous: the record of trial j-1.
        gains: the feedback gains trial j-1 ran with.
        n_steps: samples of the time grid.
        nv: joints.

    Returns:
        (n_steps, nv) [N m].
    """
    torque = replay_previous_torque(previous, n_steps, nv)
    e, de = measured_errors(previous)
    rows = tick_rows(previous.controller, previous.t, n_steps)
    if rows is not None:  # the errors the replayed torques were read from
        e, de = e[rows[0]], de[rows[0]]
    return torque - e @ gains.kp.T - de @ gains.kd.T
