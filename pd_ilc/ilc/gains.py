"""Base gains Kp0, Kd0 for an arbitrary arm: user-given, or a default that scales with it.

The paper's law needs positive-definite diagonal Kp0, Kd0 with Kp0 = K Kd0 (K > 0), and
its first sufficient condition (eq. 10) reads l_min(Kd0 + 2 C1 - 2 K D) > 0: Kd0 must
dominate 2 K times the joint-space inertia D = M(qd) along the motion. Gains that work on
the 2-link arm (210) are far off for a UR5 wrist (inertia ~0.01 kg m^2) or a heavy
shoulder, so :func:`default_gains` sets them per joint from the inertia:

    d_i   = max_t M_ii(qd(t))                                    [kg m^2 or kg]
    rho   = max_t lambda_max(diag(d)^-1/2 M(qd(t)) diag(d)^-1/2)  (>= 1, coupling)
    Kd0_i = bandwidth * rho * d_i                                 [N m s/rad]
    Kp0_i = K * Kd0_i                                             [N m/rad]

``bandwidth`` [1/s] is the velocity-loop bandwidth each joint gets (Kd0_i / d_i), the
same for every joint whatever its size; ``rho`` (1 for decoupled joints, ~2 for a UR5 or
a Panda, ~12 for a 30-link chain) makes the *matrix* inequality hold:
Kd0 >= bandwidth * M(qd(t)) for all t, so Kd0 - 2 K D is positive definite whenever
bandwidth > 2 K. The defaults bandwidth = 50 /s, K = 5 /s keep a factor 5 there and learn
the arms in the tests (UR5, Panda, a 30-joint chain) out of the box; the paper's 2-link
case (Kp0 = Kd0 = 210) corresponds to a bandwidth of ~14 on its shoulder and K = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, as_gain_matrix, frozen, positive_float
from ..errors import ConfigError
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample

#: Defaults of :func:`default_gains`.
DEFAULT_BANDWIDTH = 50.0  # [1/s]
DEFAULT_RATIO = 5.0  # K = Kp0 / Kd0 [1/s]


@dataclass(frozen=True)
class BaseGains:
    """Kp0 and Kd0, validated (symmetric positive definite), read-only.

    Attributes:
        kp0: (nv, nv) position gain [N m/rad].
        kd0: (nv, nv) velocity gain [N m s/rad].
        how: how they were chosen (``"user"`` or a description of the default), for
            provenance.
    """

    kp0: FloatArray
    kd0: FloatArray
    how: str = "user"

    def __post_init__(self) -> None:
        kp0 = np.asarray(self.kp0, dtype=np.float64)
        nv = kp0.shape[0] if kp0.ndim else 1
        object.__setattr__(self, "kp0", as_gain_matrix(self.kp0, nv, "kp0"))
        object.__setattr__(self, "kd0", as_gain_matrix(self.kd0, nv, "kd0"))

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.kp0.shape[0])

    def describe(self) -> dict[str, object]:
        """JSON-able description."""
        return {"kp0": self.kp0.tolist(), "kd0": self.kd0.tolist(), "how": self.how}


def user_gains(kp0: ArrayLike, kd0: ArrayLike, nv: int) -> BaseGains:
    """Kp0, Kd0 from scalars, (nv,) vectors or (nv, nv) matrices.

    Raises:
        ShapeError: a vector or matrix does not have nv joints.
        ConfigError: a gain is not symmetric positive definite.
    """
    return BaseGains(
        kp0=as_gain_matrix(kp0, nv, "kp0"), kd0=as_gain_matrix(kd0, nv, "kd0"), how="user"
    )


def inertia_scale(
    robot: RobotModel, trajectory: Trajectory, duration: float, *, n_samples: int = 101
) -> FloatArray:
    """d_i = max over the motion of the diagonal inertia M_ii(qd(t)), (nv,) [kg m^2 or kg].

    Args:
        robot: the nominal robot.
        trajectory: the desired motion.
        duration: its length [s]; M is evaluated at ``n_samples`` equally spaced times.
        n_samples: number of sample times.
    """
    positive_float(duration, "duration")
    if int(n_samples) != n_samples or n_samples < 2:
        raise ConfigError(
            f"n_samples must be an integer >= 2, got {n_samples!r}",
            name="n_samples",
            value=n_samples,
        )
    return _inertia_samples(robot, trajectory, duration, int(n_samples))[0]


def _inertia_samples(
    robot: RobotModel, trajectory: Trajectory, duration: float, n_samples: int
) -> tuple[FloatArray, float]:
    """(d, rho): the diagonal scale and the coupling factor of the module docstring."""
    t = np.linspace(0.0, float(duration), n_samples)
    qd = sample(trajectory, t, nv=robot.nv).q
    masses = [robot.mass_matrix(q) for q in qd]
    d = np.asarray(np.max([np.diag(m) for m in masses], axis=0), dtype=np.float64)
    s = 1.0 / np.sqrt(d)
    rho = max(float(np.linalg.eigvalsh(s[:, None] * m * s[None]).max()) for m in masses)
    return d, max(rho, 1.0)


def default_gains(
    robot: RobotModel,
    trajectory: Trajectory,
    duration: float,
    *,
    bandwidth: float = DEFAULT_BANDWIDTH,
    ratio: float = DEFAULT_RATIO,
) -> BaseGains:
    """The documented default Kp0, Kd0 for ``robot`` on ``trajectory`` (module docstring).

    Args:
        robot: the nominal robot.
        trajectory: the desired motion.
        duration: trial length [s].
        bandwidth: Kd0_i / d_i [1/s].
        ratio: K = Kp0 / Kd0 [1/s] (the paper's K; Kp0 = K Kd0).

    Returns:
        Diagonal gains.
    """
    positive_float(bandwidth, "bandwidth")
    positive_float(ratio, "ratio")
    positive_float(duration, "duration")
    d, rho = _inertia_samples(robot, trajectory, duration, 101)
    kd0 = bandwidth * rho * d
    return BaseGains(
        kp0=frozen(np.diag(ratio * kd0)),
        kd0=frozen(np.diag(kd0)),
        how=(
            f"default: Kd0 = {bandwidth:g}/s * rho * max_t diag M(qd) with rho = {rho:.4g}, "
            f"Kp0 = {ratio:g}/s * Kd0"
        ),
    )


def resolve_gains(
    robot: RobotModel,
    trajectory: Trajectory,
    duration: float,
    kp0: ArrayLike | None = None,
    kd0: ArrayLike | None = None,
) -> BaseGains:
    """User gains when both are given, the default when neither is.

    Raises:
        ConfigError: only one of kp0, kd0 is given.
    """
    if (kp0 is None) != (kd0 is None):
        raise ConfigError(
            "give both kp0 and kd0, or neither (for the default that scales with the arm)",
            name="kp0" if kp0 is None else "kd0",
            value=None,
        )
    if kp0 is None or kd0 is None:
        return default_gains(robot, trajectory, duration)
    return user_gains(kp0, kd0, robot.nv)


__all__ = [
    "DEFAULT_BANDWIDTH",
    "DEFAULT_RATIO",
    "BaseGains",
    "default_gains",
    "inertia_scale",
    "resolve_gains",
    "user_gains",
]
