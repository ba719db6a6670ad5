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

from ..._validation import FloatArray, as_float_array, as_gain_matrix, frozen
from ...errors import ConfigError
from ...model.controller import JointController
from ...sim import TrialResult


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
    """T^{j-1}: the whole torque the previous trial applied (zeros before the first)."""
    if previous is None:
        return np.zeros((n_steps, nv))
    if previous.torque.shape != (n_steps, nv):
        raise ConfigError(
            f"the previous trial's torque has shape {previous.torque.shape}, expected "
            f"{(n_steps, nv)}; all trials must share one time grid",
            name="feedforward",
            value=previous.torque.shape,
        )
    return np.array(previous.torque)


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
    controller: JointController | None = None,
) -> FloatArray:
    """Tff^{j-1} recovered from the record: T^{j-1} - Kp e_m^{j-1} - Kd e_m'^{j-1}.

    Exact (to rounding) for fixed gains; when the torque saturated it is the feedforward
    the actuator effectively delivered (the learned signal cannot wind up).

    Under a sampled controller (``hold = "zoh"``, period m grid steps, ``delay`` d ticks)
    tick i's reading is recorded where it acts, at row (i + d) m, so tick i's feedforward
    is that torque minus the feedback of the error read at row i m. The samples between
    ticks (never read) hold their tick's value; the last d ticks, whose torque acts after
    the trial and is not recorded, keep the last recovered tick's.

    Args:
        previous: the record of trial j-1.
        gains: the feedback gains trial j-1 ran with.
        n_steps: samples of the time grid.
        nv: joints.
        controller: the arm's joint controller, or None (the continuous PD).

    Returns:
        (n_steps, nv) [N m].
    """
    torque = replay_previous_torque(previous, n_steps, nv)
    e, de = measured_errors(previous)
    if controller is None or not controller.sampled:
        return torque - e @ gains.kp.T - de @ gains.kd.T
    t = np.asarray(previous.t, dtype=np.float64)
    m = controller.check_grid(float(t[1] - t[0]))
    shift = controller.delay * m
    ticks = np.arange(0, n_steps, m)
    acting = np.minimum(ticks + shift, n_steps - 1)
    known = ticks + shift <= n_steps - 1
    tff = torque[acting] - e[ticks] @ gains.kp.T - de[ticks] @ gains.kd.T
    tff[~known] = tff[known][-1] if known.any() else 0.0
    return np.repeat(tff, m, axis=0)[:n_steps]
