"""Joint friction the URDF may not state: viscous and (smoothed) Coulomb, per joint.

The friction torque on joint i opposes its velocity:

    tau_f,i(q') = -(b_i q'_i + c_i tanh(q'_i / v_s))

with ``b`` the viscous coefficients [N m s/rad], ``c`` the Coulomb levels [N m] and ``v_s``
the regularisation velocity [rad/s] that smooths the sign function (below ``v_s`` the
Coulomb part is nearly viscous, with slope ``c / v_s``; above ``3 v_s`` it is within 1 % of
``c``). The smoothing keeps the dynamics differentiable, so the lifted model and the
integrators' Jacobians see it; a real arm's stiction is sharper, which is what ``v_s``
approximates.

:class:`JointFriction` is the value: the experiment files set it, the plants apply it and
identification (:mod:`pd_ilc.ilc.identification`) estimates it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_float_array, check_finite, frozen, positive_float
from ..errors import ConfigError, ShapeError

#: Default regularisation velocity of the Coulomb part [rad/s].
VELOCITY_SCALE = 0.01


@dataclass(frozen=True, eq=False)
class JointFriction:
    """Viscous and smoothed Coulomb friction of each joint.

    Attributes:
        viscous: (nv,) viscous coefficients b [N m s/rad], >= 0.
        coulomb: (nv,) Coulomb levels c [N m], >= 0.
        velocity_scale: the regularisation velocity v_s of the Coulomb part [rad/s], > 0.
    """

    viscous: FloatArray
    coulomb: FloatArray
    velocity_scale: float = VELOCITY_SCALE

    def __post_init__(self) -> None:
        arrays = []
        for value, name in ((self.viscous, "viscous"), (self.coulomb, "coulomb")):
            array = check_finite(np.atleast_1d(as_float_array(value, name)), name)
            if array.ndim != 1:
                raise ShapeError(
                    f"friction {name} must be one value per joint, got shape {array.shape}",
                    name=name,
                    value=array.shape,
                )
            if np.any(array < 0.0):
                joint = int(np.argmax(array < 0.0))
                raise ConfigError(
                    f"friction {name}[{joint}] = {array[joint]:g} is negative; friction "
                    "dissipates energy, so give values >= 0",
                    name=name,
                    value=float(array[joint]),
                )
            arrays.append(frozen(array))
        if arrays[0].shape != arrays[1].shape:
            raise ShapeError(
                f"friction viscous has {arrays[0].size} joints but coulomb has "
                f"{arrays[1].size}; give one value of each per joint",
                name="coulomb",
                value=arrays[1].shape,
            )
        object.__setattr__(self, "viscous", arrays[0])
        object.__setattr__(self, "coulomb", arrays[1])
        object.__setattr__(
            self, "velocity_scale", positive_float(self.velocity_scale, "velocity_scale")
        )

    @classmethod
    def zero(cls, nv: int) -> JointFriction:
        """No friction on ``nv`` joints."""
        return cls(np.zeros(nv), np.zeros(nv))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.viscous.size)

    @property
    def is_zero(self) -> bool:
        """Whether every coefficient is zero (the dynamics are the URDF's)."""
        return not (np.any(self.viscous) or np.any(self.coulomb))

    def torque(self, dq: ArrayLike) -> FloatArray:
        """The friction torque tau_f(q') [N m], shape of ``dq`` ((nv,) or (n, nv))."""
        v = np.asarray(dq, dtype=np.float64)
        result: FloatArray = -(self.viscous * v + self.coulomb * np.tanh(v / self.velocity_scale))
        return result

    def damping(self, dq: ArrayLike) -> FloatArray:
        """-d tau_f / d q' per joint [N m s/rad], shape of ``dq`` (the Jacobian is diagonal)."""
        # 1 - tanh^2 rather than 1 / cosh^2, which overflows for fast joints.
        tanh = np.tanh(np.asarray(dq, dtype=np.float64) / self.velocity_scale)
        result: FloatArray = self.viscous + self.coulomb / self.velocity_scale * (1.0 - tanh**2)
        return result

    def describe(self) -> dict[str, object]:
        """JSON-able description."""
        return {
            "viscous": self.viscous.tolist(),
            "coulomb": self.coulomb.tolist(),
            "velocity_scale": float(self.velocity_scale),
        }
