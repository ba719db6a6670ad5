"""What a failed trial is blamed on: the control, the integrator, or the input.

A trial fails in one of two ways, and both backends (the C++ kernel and the NumPy stepper;
the MuJoCo plant too) report it the same way, as a :class:`~pd_ilc.errors.DivergenceError`:

- the closed loop left the sane range (:data:`SANE_RANGE`, checked on the grid) while the
  integrator met its tolerance: the control ran away (:func:`control_error`);
- the integrator could not meet its tolerance at its smallest step: the numerical method
  failed, not the control (:func:`integrator_error`).

Either is then blamed on the input when the disturbance was implausible before the failure,
far above the joints' effort limits (:func:`input_error`). :data:`SANE_RANGE` is defined
here once: the NumPy stepper reads it, and the C++ kernel receives it with every run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import FloatArray
from ..errors import DivergenceError
from .integrators import Integrator


@dataclass(frozen=True)
class SaneRange:
    """Past these bounds the closed loop has run away (no arm moves like that).

    Attributes:
        max_velocity: bound on |q'| [rad/s or m/s].
        max_error: bound on |qd - q| [rad or m].
    """

    max_velocity: float = 1e4
    max_error: float = 1e3


#: The sane range, checked on the grid by both backends (read when a run starts).
SANE_RANGE = SaneRange()


def control_error(time: float, err: FloatArray, vel: FloatArray) -> DivergenceError:
    """The closed loop left the sane range at ``time`` (errors |e|, |q'| there (nv,))."""
    return DivergenceError(
        f"the closed loop diverged at t = {time:.4g} s "
        f"(|e| max {err.max():.3g}, |q'| max {vel.max():.3g}) while the "
        "integrator met its tolerance: the control ran away; lower the gains or the "
        "schedule, or check the feedforward and disturbance",
        cause="control",
        time=time,
    )


def integrator_error(settings: Integrator, t0: float, h: float) -> DivergenceError:
    """The integrator could not meet its tolerance on [t0, t0 + h] at the deepest halving."""
    return DivergenceError(
        f"the integrator cannot meet rtol = {settings.rtol:g}, atol = {settings.atol:g} at "
        f"t = {t0:.4g} s even with steps of {h:.3g} s: the integrator failed, "
        "not the control; loosen the tolerance, raise max_halvings, or use a finer "
        "output grid dt",
        cause="integrator",
        time=float(t0),
    )


#: A disturbance above this many times a joint's URDF effort limit is beyond what any
#: motor or environment of that arm applies: a trial that fails under it blames the input.
INPUT_FACTOR = 10.0


def input_error(
    failure: DivergenceError,
    ta: FloatArray,
    t: FloatArray,
    effort: FloatArray,
    joint_names: tuple[str, ...],
) -> DivergenceError:
    """``failure`` blamed on the input when the disturbance was implausible before it.

    Args:
        failure: what the integrator or the sane-range check reported.
        ta: (n_steps, nv) the disturbance on the grid [N m].
        t: (n_steps,) the grid [s].
        effort: (nv,) the URDF effort limits [N m] (0 or inf: unknown, not checked).
        joint_names: (nv,) the joints' names, for the message.

    Returns:
        ``failure`` itself, or a DivergenceError with cause ``"input"`` naming the
        disturbance's size, its time and the joint's effort limit.
    """
    known = np.isfinite(effort) & (effort > 0)
    # Up to the end of the grid interval it failed in (the inputs it was stepping through).
    upto = np.arange(t.size) <= np.searchsorted(t, failure.time)
    if not known.any() or not upto.any():
        return failure
    ratio = np.abs(ta[upto][:, known]) / effort[known]
    if not ratio.max() > INPUT_FACTOR:
        return failure
    k, m = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    joint = int(np.flatnonzero(known)[m])
    what = {
        "integrator": "the integrator could not meet its tolerance",
        "control": "the closed loop left the sane range",
    }.get(failure.cause, failure.cause)
    error = DivergenceError(
        f"the disturbance reaches |Ta| = {abs(ta[k, joint]):.3g} N m on joint "
        f"{joint_names[joint]!r} at t = {t[k]:.4g} s, {ratio[k, m]:.3g} times its effort limit "
        f"({effort[joint]:g} N m), and the trial failed at t = {failure.time:.4g} s ({what}): "
        "the input is to blame, not the integrator or the control; check the "
        "disturbance's amplitude and units",
        cause="input",
        time=failure.time,
        trial=failure.trial,
    )
    error.__cause__ = failure
    return error


__all__ = [
    "INPUT_FACTOR",
    "SANE_RANGE",
    "SaneRange",
    "control_error",
    "input_error",
    "integrator_error",
]
