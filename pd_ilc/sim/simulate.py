"""Plant simulation of one trial: the robot under PD feedback plus a replayed feedforward.

Inside trial j the applied torque is

    T(t) = Kp e(t) + Kd e'(t) + Tff(t),     e = qd - q,

with ``Tff`` the feedforward (the previous trial's torque T^{j-1} in the paper's law), and
the plant is ``q'' = ABA(q, q', T - Ta)`` (the disturbance enters on the left of eq. 1).
``Tff`` is known on the output grid and replayed by linear interpolation in time.

The integrator is RODAS3 (Sandu et al. 1997; Hairer & Wanner, *Solving ODEs II*): a
linearly-implicit Rosenbrock method, order 3, L-stable and stiffly accurate, with an
embedded order-2 error estimate. Its Jacobian is exact, from Pinocchio's analytic ABA
derivatives plus the PD gains, so high gains (stiff closed loops) cost no stability: where
classical RK4 at 1 ms blows up from Kp = Kd = 1260 on, RODAS3 does not. By default steps
are aligned with the output grid (RODAS3 evaluates only at the ends of a step, where the
feedforward is sampled, and the linearly interpolated feedforward is smooth inside each
step); a grid interval whose error estimate exceeds the tolerance is halved, recursively.
With ``Rodas3(max_stride=m)``, m > 1, a step may also span up to m grid intervals, chosen
from the error estimate, with the grid points inside it interpolated (cubic Hermite) and the
feedforward it does not see bounded and charged to the error estimate.

Two implementations of the grid-aligned step loop exist: the NumPy one here (it also steps
batches together, see :mod:`pd_ilc.ilc.batch`) and a C++ one (the private extension
``pd_ilc._rodas3`` on Pinocchio's C++ API, built at install time; it alone does
``max_stride > 1``). ``Rodas3(backend=...)`` chooses; both agree to rounding (far below the
tolerance), and ``describe()`` says which ran. The kernel also runs :class:`Dopri5`, an
explicit Dormand-Prince 5(4) for non-stiff loops (low gains), where order 5 beats RODAS3's
order 3 at tight tolerances.
"""

from __future__ import annotations

import functools
import hashlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dgesv as _dgesv

from .._validation import (
    FloatArray,
    as_float_array,
    as_gain_matrix,
    check_finite,
    check_shape,
    frozen,
    positive_float,
)
from ..errors import ConfigError, DivergenceError, PdIlcError, ShapeError
from ..model.disturbance import Disturbance, NoDisturbance
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory, sample

# RODAS3 in the form  (I/(h g) - J) K_i = f(t + a_i h, y + sum A_ij K_j) + sum C_ij/h K_j
#                                         + h gamma_i f_t,   y1 = y + sum M_i K_i.
_GAMMA = 0.5
_C21, _C31, _C32, _C41, _C42, _C43 = 4.0, 1.0, -1.0, 1.0, -1.0, -8.0 / 3.0
_GAMMA1, _GAMMA2 = 0.5, 1.5
# Sane bounds: past these the closed loop has run away (no arm moves like that).
_MAX_VELOCITY = 1e4  # [rad/s or m/s]
_MAX_ERROR = 1e3  # [rad or m]
_BACKENDS = ("auto", "native", "python")


@functools.cache
def _native_import() -> tuple[ModuleType | None, str]:
    """The C++ kernel module and, if it cannot be imported, why."""
    try:
        # After `import pinocchio` (above): the extension needs the libpinocchio_default and
        # libboost_serialization the Python package has loaded, by soname.
        from .. import _rodas3  # type: ignore[attr-defined]
    except ImportError as e:
        return None, str(e)
    reason = _native_mismatch(_rodas3, pin.__version__)
    return (None, reason) if reason else (_rodas3, "")


def _native_mismatch(module: Any, installed: str) -> str:
    """Why ``module`` must not be used with Pinocchio ``installed`` ("" if it may)."""
    built = getattr(module, "PINOCCHIO_VERSION", "unknown")
    if built == installed:
        return ""
    return (
        f"it was built against Pinocchio {built} but {installed} is installed; rebuild it: "
        "pip install --force-reinstall --no-deps --no-cache-dir pd-ilc (or your checkout)"
    )


def native_available() -> bool:
    """Whether the C++ single-trial kernel (``pd_ilc._rodas3``) was built and imports."""
    return _native_import()[0] is not None


@dataclass(frozen=True)
class Integrator:
    """Integrator settings: the base of :class:`Rodas3` (the default) and :class:`Dopri5`.

    The fields are documented with each.
    """

    rtol: float = 1e-6
    atol: float = 1e-8
    max_halvings: int = 12
    backend: str = "auto"
    max_stride: int = 1

    def __post_init__(self) -> None:
        positive_float(self.rtol, "rtol")
        positive_float(self.atol, "atol")
        if int(self.max_halvings) != self.max_halvings or not 0 <= self.max_halvings <= 30:
            raise ConfigError(
                f"max_halvings must be an integer in [0, 30], got {self.max_halvings!r}",
                name="max_halvings",
                value=self.max_halvings,
            )
        if self.backend not in _BACKENDS:
            raise ConfigError(
                f"backend must be one of {', '.join(_BACKENDS)}, got {self.backend!r}",
                name="backend",
                value=self.backend,
            )
        if (
            isinstance(self.max_stride, bool)
            or int(self.max_stride) != self.max_stride
            or not 1 <= self.max_stride <= 100_000
        ):
            raise ConfigError(
                f"max_stride must be an integer in [1, 100000], got {self.max_stride!r}",
                name="max_stride",
                value=self.max_stride,
            )
        if self.max_stride > 1 and self.backend == "python":
            raise ConfigError(
                f"max_stride = {self.max_stride} needs the C++ kernel, but backend='python' "
                "(the NumPy stepper ends every step on the grid); use backend='auto' or "
                "'native', or max_stride=1",
                name="max_stride",
                value=self.max_stride,
            )
        if (self.backend == "native" or self.max_stride > 1) and not native_available():
            what = "backend='native'" if self.backend == "native" else "max_stride > 1"
            raise ConfigError(
                f"{what} needs the C++ extension pd_ilc._rodas3, which does not "
                f"import ({_native_import()[1]}); reinstall pd-ilc from source "
                "(pip install .) so that it is built, or use backend='python' with "
                "max_stride=1",
                name="backend",
                value=self.backend,
            )

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        raise NotImplementedError

    def resolved_backend(self, batch_size: int = 1) -> str:
        """``"native"`` or ``"python"``: what steps a batch of ``batch_size`` trials."""
        del batch_size  # the same choice for every batch size
        if self.max_stride > 1:
            return "native"  # checked in __post_init__
        if self.backend == "python":
            return "python"
        return "native" if native_available() else "python"

    def describe(self, batch_size: int = 1) -> dict[str, float | int | str]:
        """JSON-able description; ``backend`` says what ran (:meth:`resolved_backend`)."""
        return {
            "method": self.name,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_halvings": self.max_halvings,
            "max_stride": self.max_stride,
            "backend": self.resolved_backend(batch_size),
        }


@dataclass(frozen=True)
class Rodas3(Integrator):
    """RODAS3 settings for :func:`simulate_trial` (the default integrator).

    Attributes:
        rtol: relative tolerance on the local error of each grid interval.
        atol: absolute tolerance [rad, rad/s] on the same.
        max_halvings: how many times one grid interval may be halved (2**max_halvings
            sub-steps at most) before the trial is declared an integrator failure.
        backend: who steps the trials: ``"native"`` (the C++ kernel, one trial after
            another or on ``num_threads`` threads for a batch), ``"python"`` (NumPy; a
            batch is stepped together, one batched ABA call per stage), or ``"auto"``
            (native when the extension imports, else python).
        max_stride: how many grid intervals one step may span (1: every step ends on the
            next grid point, as the NumPy stepper does). Above 1 the C++ kernel chooses each
            step from the error estimate, interpolates the grid points inside a step (cubic
            Hermite) and adds to the estimate a bound of the feedforward it does not see
            there, so a rough feedforward keeps the steps on the grid. Fewer steps at a loose
            tolerance: the fast setting for long smooth trials (e.g. ``rtol=1e-4,
            atol=1e-6, max_stride=16``). Needs the C++ kernel.
    """

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        return "rodas3"


@dataclass(frozen=True)
class Dopri5(Integrator):
    """Explicit Dormand-Prince 5(4) settings for :func:`simulate_trial` (C++ kernel only).

    For non-stiff closed loops (low gains), where an explicit method of order 5 reaches a
    given accuracy with fewer evaluations than RODAS3 (order 3). Steps are chosen from the
    embedded order-4 error estimate and are not tied to the grid: the forcing between grid
    points comes from cubic Hermite interpolation of the trajectory and disturbance terms
    (their rates are known on the grid) and linear interpolation of the feedforward, the
    grid states from cubic Hermite interpolation between step ends, and, as for RODAS3's
    long steps, the feedforward a step may not see is bounded and charged to the error
    estimate. At high gains (stiff loops) the steps shrink to stay stable: use
    :class:`Rodas3` there.

    Attributes:
        rtol: relative tolerance on the local error of each step.
        atol: absolute tolerance [rad, rad/s].
        max_halvings: the smallest step is the mean grid step over 2**max_halvings; a step
            that fails there is an integrator failure.
        backend: ``"auto"`` or ``"native"`` (there is no NumPy Dormand-Prince).
        max_stride: the largest step, in mean grid steps.
    """

    max_stride: int = 32

    def __post_init__(self) -> None:
        if self.backend == "python":
            raise ConfigError(
                "Dopri5 runs in the C++ kernel only, but backend='python'; use "
                "backend='auto' or 'native', or Rodas3(backend='python')",
                name="backend",
                value=self.backend,
            )
        super().__post_init__()
        if not native_available():
            raise ConfigError(
                "Dopri5 needs the C++ extension pd_ilc._rodas3, which does not import "
                f"({_native_import()[1]}); reinstall pd-ilc from source (pip install .), "
                "or use Rodas3(backend='python')",
                name="backend",
                value=self.backend,
            )

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        return "dopri5"

    def resolved_backend(self, batch_size: int = 1) -> str:
        """Always ``"native"`` (checked at construction)."""
        del batch_size
        return "native"


@dataclass(frozen=True)
class TrialResult:
    """What one trial recorded on the output grid (all arrays read-only, time-major).

    Attributes:
        t: (n_steps,) [s].
        q: (n_steps, nv) joint coordinates [rad].
        dq: (n_steps, nv) velocities [rad/s].
        e: (n_steps, nv) true position error qd - q [rad].
        de: (n_steps, nv) true velocity error qd' - q' [rad/s].
        torque: (n_steps, nv) applied torque [N m] (before the disturbance):
            T = sat(Kp e_m + Kd e_m' + Tff), with e_m the *measured* error, to be replayed
            by the next trial.
        n_steps_taken: integrator steps, counting sub-steps of halved intervals.
        max_error_ratio: largest accepted local error estimate over its tolerance (<= 1).
        q_noise: (n_steps, nv) measurement noise on q the controller saw [rad], or None.
        dq_noise: (n_steps, nv) measurement noise on q' [rad/s], or None.
    """

    t: FloatArray
    q: FloatArray
    dq: FloatArray
    e: FloatArray
    de: FloatArray
    torque: FloatArray
    n_steps_taken: int
    max_error_ratio: float
    q_noise: FloatArray | None = None
    dq_noise: FloatArray | None = None

    @property
    def e_measured(self) -> FloatArray:
        """(n_steps, nv) the position error as measured: qd - (q + noise) [rad]."""
        return self.e if self.q_noise is None else self.e - self.q_noise

    @property
    def de_measured(self) -> FloatArray:
        """(n_steps, nv) the velocity error as measured [rad/s]."""
        return self.de if self.dq_noise is None else self.de - self.dq_noise


def time_grid(duration: float, dt: float) -> FloatArray:
    """Output grid 0, dt, ..., duration [s]; ``duration`` must be a multiple of ``dt``."""
    duration = positive_float(duration, "duration")
    dt = positive_float(dt, "dt")
    n = round(duration / dt)
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise ConfigError(
            f"duration {duration} s is not a whole multiple of dt = {dt} s; "
            "choose dt that divides the duration",
            name="dt",
            value=dt,
        )
    return np.linspace(0.0, duration, n + 1)


class _Forcing:
    """Everything in the closed loop that depends on time only, with lazy refinement.

    The commanded torque is ``c(t) - Kp q - Kd q'`` with the exogenous part
    ``c = Kp qd + Kd qd' + g`` and ``g = Tff - Kp n_q - Kd n_q'`` known on the grid
    (feedforward and measurement noise, replayed by linear interpolation).
    """

    def __init__(
        self,
        trajectory: Trajectory,
        disturbance: Disturbance,
        t: FloatArray,
        grid_torque: FloatArray,
        kp: FloatArray,
        kd: FloatArray,
    ) -> None:
        self.trajectory = trajectory
        self.disturbance = disturbance
        self.nv = kp.shape[0]
        self.t = t
        self.g = grid_torque
        self.kp, self.kd = kp, kd
        ref = sample(trajectory, t, nv=self.nv)
        self.qd, self.dqd = ref.q, ref.dq
        self.c = ref.q @ kp.T + ref.dq @ kd.T + grid_torque
        # dc/dt without the slope of g (that one is constant per interval, added per step).
        self.dc_smooth = ref.dq @ kp.T + ref.ddq @ kd.T
        self.ta = self._disturbance(t)
        self.dta = self._disturbance_rate(t)

    def _disturbance(self, t: FloatArray) -> FloatArray:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # checked below
            value = np.asarray(self.disturbance.evaluate(t), dtype=np.float64)
        check_shape(value, (t.size, self.nv), "disturbance(t)")
        check_finite(value, "disturbance(t)")
        return value

    def _disturbance_rate(self, t: FloatArray) -> FloatArray:
        if isinstance(self.disturbance, NoDisturbance):
            return np.zeros((t.size, self.nv))
        eps = 1e-6
        return (self._disturbance(t + eps) - self._disturbance(t - eps)) / (2 * eps)

    def slope(self, k: int) -> FloatArray:
        """D g/dt on grid interval k (g is linear there)."""
        return (self.g[k + 1] - self.g[k]) / (self.t[k + 1] - self.t[k])

    def at(self, time: float, k: int, fraction: float) -> _Point:
        """The forcing at ``time`` = t_k + fraction (t_k+1 - t_k) (for halved intervals)."""
        tt = np.array([time])
        ref = sample(self.trajectory, tt, nv=self.nv)
        g = (1.0 - fraction) * self.g[k] + fraction * self.g[k + 1]
        return _Point(
            c=self.kp @ ref.q[0] + self.kd @ ref.dq[0] + g,
            dc=self.kp @ ref.dq[0] + self.kd @ ref.ddq[0] + self.slope(k),
            ta=self._disturbance(tt)[0],
            dta=self._disturbance_rate(tt)[0],
        )

    def midpoints(self, depth: int, start: int = 0, stop: int | None = None) -> _Point:
        """The forcing at the midpoints of all sub-intervals of one halving depth.

        At depth d every grid interval k is split into m = 2**(d-1) sub-intervals; entry
        [k - start, j] is :meth:`at` at the midpoint of sub-interval j of grid interval k,
        with the times and fractions formed as the halving recursion forms them, for the
        grid intervals start <= k < stop (default all). Each field is (stop - start, m, nv).
        """
        stop = self.t.size - 1 if stop is None else stop
        t = self.t[start : stop + 1]
        n = t.size - 1
        h = t[1:] - t[:-1]
        begin = t[:-1, None]
        frac0 = np.zeros((n, 1))
        for _ in range(depth - 1):  # split every sub-interval in two, in order
            begin = np.stack([begin, begin + 0.5 * h[:, None]], axis=2).reshape(n, -1)
            frac1 = frac0 + 1.0 / frac0.shape[1]
            frac0 = np.stack([frac0, 0.5 * (frac0 + frac1)], axis=2).reshape(n, -1)
            h = 0.5 * h
        m = begin.shape[1]
        tm = (begin + 0.5 * h[:, None]).ravel()
        frac = (frac0 + 0.5 / m).ravel()[:, None]
        k = np.repeat(np.arange(start, stop), m)
        ref = sample(self.trajectory, tm, nv=self.nv)
        g = (1.0 - frac) * self.g[k] + frac * self.g[k + 1]
        slope = (self.g[k + 1] - self.g[k]) / (self.t[k + 1] - self.t[k])[:, None]
        shape = (n, m, self.nv)
        return _Point(
            c=(ref.q @ self.kp.T + ref.dq @ self.kd.T + g).reshape(shape),
            dc=(ref.dq @ self.kp.T + ref.ddq @ self.kd.T + slope).reshape(shape),
            ta=self._disturbance(tm).reshape(shape),
            dta=self._disturbance_rate(tm).reshape(shape),
        )

    def grid_point(self, k: int, interval: int) -> _Point:
        """The forcing at grid point k, with the slope of g on grid interval ``interval``."""
        return _Point(
            c=self.c[k],
            dc=self.dc_smooth[k] + self.slope(interval),
            ta=self.ta[k],
            dta=self.dta[k],
        )


@dataclass(frozen=True)
class _Point:
    """The exogenous inputs at one time: c, dc/dt [N m, N m/s]; Ta, dTa/dt."""

    c: FloatArray
    dc: FloatArray
    ta: FloatArray
    dta: FloatArray


def _grid_input(value: ArrayLike | None, n: int, nv: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    return check_finite(check_shape(as_float_array(value, name), (n, nv), name), name)


def simulate_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    *,
    t: FloatArray,
    kp: ArrayLike,
    kd: ArrayLike,
    feedforward: ArrayLike | None = None,
    disturbance: Disturbance | None = None,
    initial_state: tuple[ArrayLike, ArrayLike] | None = None,
    integrator: Integrator | None = None,
    torque_limit: ArrayLike | None = None,
    measurement_noise: tuple[ArrayLike, ArrayLike] | None = None,
) -> TrialResult:
    """Simulate one trial of the PD-feedback + feedforward closed loop.

    Args:
        robot: the plant (its Pinocchio model gives the dynamics).
        trajectory: the desired motion qd(t).
        t: (n_steps,) output grid [s], increasing, starting anywhere.
        kp: (nv, nv) position gain [N m/rad] (scalars and vectors are accepted too);
            symmetric positive semi-definite (zero switches the feedback off).
        kd: (nv, nv) velocity gain [N m s/rad], likewise.
        feedforward: (n_steps, nv) torque Tff on the grid [N m]; default zeros.
        disturbance: Ta(t); default none.
        initial_state: (q0, dq0), each (nv,); default on the trajectory (qd(0), qd'(0)).
        integrator: settings; default :class:`Rodas3` ().
        torque_limit: (nv,) symmetric saturation of the applied torque [N m], e.g. the
            URDF's ``robot.effort_limit``; default none.
        measurement_noise: (q_noise, dq_noise), each (n_steps, nv) [rad, rad/s], added to
            what the controller measures (linearly interpolated between samples); the
            recorded errors ``e``, ``de`` stay the true ones.

    Returns:
        The recorded trial.

    Raises:
        ShapeError, NonFiniteError, ConfigError: bad input (the message names it).
        DivergenceError: the state left the sane range (``cause="control"``) or the
            integrator could not meet its tolerance (``cause="integrator"``).
    """
    grid = check_grid(t)
    prepared = prepare_trial(
        robot,
        trajectory,
        grid,
        kp=kp,
        kd=kd,
        feedforward=feedforward,
        disturbance=disturbance,
        initial_state=initial_state,
        torque_limit=torque_limit,
        measurement_noise=measurement_noise,
    )
    outcome = run_prepared(robot, grid, [prepared], integrator)[0]
    if isinstance(outcome, DivergenceError):
        raise outcome
    return outcome


# -- the machinery shared by single and batched trials (pd_ilc.ilc.batch uses it) ----------


def check_grid(t: ArrayLike) -> FloatArray:
    """The output grid as a checked float array (increasing, at least two times)."""
    grid = check_finite(check_shape(as_float_array(t, "t"), (None,), "t"), "t")
    if grid.size < 2 or np.any(np.diff(grid) <= 0):
        raise ConfigError(
            "t must be an increasing grid of at least two times", name="t", value=grid
        )
    return grid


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
    """

    forcing: _Forcing
    kp: FloatArray
    kd: FloatArray
    limit: FloatArray | None
    y0: FloatArray
    q_noise: FloatArray | None
    dq_noise: FloatArray | None


def prepare_trial(
    robot: RobotModel,
    trajectory: Trajectory,
    grid: FloatArray,
    *,
    kp: ArrayLike,
    kd: ArrayLike,
    feedforward: ArrayLike | None = None,
    disturbance: Disturbance | None = None,
    initial_state: tuple[ArrayLike, ArrayLike] | None = None,
    torque_limit: ArrayLike | None = None,
    measurement_noise: tuple[ArrayLike, ArrayLike] | None = None,
) -> PreparedTrial:
    """Validate the inputs of one trial (as :func:`simulate_trial` documents them)."""
    nv = robot.nv
    Kp = as_gain_matrix(kp, nv, "kp", semidefinite=True)
    Kd = as_gain_matrix(kd, nv, "kd", semidefinite=True)
    n = grid.size
    tff = _grid_input(feedforward, n, nv, "feedforward")
    tff = np.zeros((n, nv)) if tff is None else tff
    q_noise = dq_noise = None
    if measurement_noise is not None:
        q_noise = _grid_input(measurement_noise[0], n, nv, "q_noise")
        dq_noise = _grid_input(measurement_noise[1], n, nv, "dq_noise")
    limit = None
    if torque_limit is not None:
        limit = check_finite(
            check_shape(as_float_array(torque_limit, "torque_limit"), (nv,), "torque_limit"),
            "torque_limit",
        )
        if np.any(limit <= 0):
            raise ConfigError(
                f"torque_limit must be positive for every joint, got {limit.tolist()}",
                name="torque_limit",
                value=limit,
            )
    dist = disturbance if disturbance is not None else NoDisturbance(nv)
    if dist.nv != nv:
        raise ShapeError(
            f"the disturbance has {dist.nv} joints but the robot has {nv}",
            name="disturbance",
            value=dist.nv,
        )
    grid_torque = tff.copy()
    if q_noise is not None and dq_noise is not None:
        grid_torque -= q_noise @ Kp.T + dq_noise @ Kd.T
    forcing = _Forcing(trajectory, dist, grid, grid_torque, Kp, Kd)
    if initial_state is None:
        q0, v0 = forcing.qd[0].copy(), forcing.dqd[0].copy()
    else:
        q0 = check_finite(check_shape(as_float_array(initial_state[0], "q0"), (nv,), "q0"), "q0")
        v0 = check_finite(
            check_shape(as_float_array(initial_state[1], "dq0"), (nv,), "dq0"), "dq0"
        )
    return PreparedTrial(
        forcing=forcing,
        kp=Kp,
        kd=Kd,
        limit=limit,
        y0=np.concatenate([q0, v0]),
        q_noise=q_noise,
        dq_noise=dq_noise,
    )


# How often (in grid steps) the batch loop checks the sane range; a member that left it is
# also caught before any halving, so the first violating grid time is always the one named.
_CHECK_EVERY = 32


def run_prepared(
    robot: RobotModel,
    grid: FloatArray,
    trials: list[PreparedTrial],
    integrator: Integrator | None = None,
    num_threads: int = 1,
) -> list[TrialResult | DivergenceError]:
    """Step B prepared trials of one robot; one result or error per trial.

    Every member is stepped with exactly the arithmetic it gets alone, so a batch
    reproduces the one-by-one results: on the native backend each member runs alone through
    the C++ kernel (``num_threads`` at a time); on the NumPy one all members are stepped
    together (each operation acts per member, Pinocchio's batched ABA computes each column
    on its own). A member that diverges stops, the others go on.
    """
    settings = integrator if integrator is not None else Rodas3()
    if settings.resolved_backend(len(trials)) == "native":
        # Each member alone through the kernel (which releases the GIL while it steps).
        threads = min(max(1, int(num_threads)), len(trials))
        if threads == 1:
            return [_run_native(robot, grid, tr, settings) for tr in trials]
        with ThreadPoolExecutor(max_workers=threads) as pool:
            return list(pool.map(lambda tr: _run_native(robot, grid, tr, settings), trials))
    nv = robot.nv
    n = grid.size
    b = len(trials)
    assert isinstance(settings, Rodas3)  # the NumPy stepper is RODAS3 (Dopri5 is native)
    stepper = _Stepper(robot, trials, settings, num_threads)
    states = np.empty((n, b, 2 * nv))
    states[0] = np.stack([tr.y0 for tr in trials])
    qd = np.stack([tr.forcing.qd for tr in trials], axis=1)  # (n, b, nv)
    failures: dict[int, DivergenceError] = {}
    alive = np.ones(b, dtype=bool)
    checked = 0  # states[: checked + 1] have passed the sane-range check

    def check(upto: int) -> None:
        nonlocal checked
        if upto <= checked:
            return
        block = states[checked + 1 : upto + 1]
        err = np.abs(qd[checked + 1 : upto + 1] - block[:, :, :nv])
        vel = np.abs(block[:, :, nv:])
        sane = (
            np.isfinite(block).all(axis=2)
            & (vel.max(axis=2) < _MAX_VELOCITY)
            & (err.max(axis=2) < _MAX_ERROR)
        )
        for m in np.flatnonzero(alive & ~sane.all(axis=0)):
            i = int(np.argmax(~sane[:, m]))
            k = checked + 1 + i
            failures[int(m)] = _control_error(float(grid[k]), err[i, m], vel[i, m])
            alive[m] = False
        checked = upto

    y = states[0].copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n - 1):
            y1, bad = stepper.grid_step(k, y, alive)
            if bad.size:
                states[k + 1] = y1
                check(k)
                bad = bad[alive[bad]]
                if bad.size:
                    y1[bad] = stepper.halve(k, y[bad], bad, failures, alive)
            states[k + 1] = y1
            if not alive.all():
                dead = ~alive
                y1[dead] = states[0, dead]  # park finished members on a finite state
                states[k + 1, dead] = states[0, dead]
            y = y1
            if (k + 1) % _CHECK_EVERY == 0:
                check(k + 1)
        check(n - 1)

    out: list[TrialResult | DivergenceError] = []
    for m, tr in enumerate(trials):
        if m in failures:
            out.append(failures[m])
            continue
        out.append(
            _trial_result(
                grid, tr, states[:, m], int(stepper.steps[m]), float(stepper.max_ratio[m])
            )
        )
    return out


def _control_error(time: float, err: FloatArray, vel: FloatArray) -> DivergenceError:
    """The closed loop left the sane range at ``time`` (errors |e|, |q'| there (nv,))."""
    return DivergenceError(
        f"the closed loop diverged at t = {time:.4g} s "
        f"(|e| max {err.max():.3g}, |q'| max {vel.max():.3g}) while the "
        "integrator met its tolerance: the control ran away; lower the gains or the "
        "schedule, or check the feedforward and disturbance",
        cause="control",
        time=time,
    )


def _integrator_error(settings: Integrator, t0: float, h: float) -> DivergenceError:
    """The integrator could not meet its tolerance on [t0, t0 + h] at the deepest halving."""
    return DivergenceError(
        f"the integrator cannot meet rtol = {settings.rtol:g}, atol = {settings.atol:g} at "
        f"t = {t0:.4g} s even with steps of {h:.3g} s: the integrator failed, "
        "not the control; loosen the tolerance, raise max_halvings, or use a finer "
        "output grid dt",
        cause="integrator",
        time=float(t0),
    )


def _trial_result(
    grid: FloatArray, tr: PreparedTrial, states: FloatArray, steps: int, max_ratio: float
) -> TrialResult:
    """The recorded trial from its states (n_steps, 2 nv) on the grid."""
    nv = tr.kp.shape[0]
    f = tr.forcing
    q = np.ascontiguousarray(states[:, :nv])
    dq = np.ascontiguousarray(states[:, nv:])
    torque = f.c - q @ tr.kp.T - dq @ tr.kd.T
    if tr.limit is not None:
        torque = np.clip(torque, -tr.limit, tr.limit)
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
    )


# -- the C++ single-trial kernel -------------------------------------------------------

_KERNELS: dict[str, Any] = {}  # sha1 of the serialized model -> pd_ilc._rodas3.Kernel
_MAX_KERNELS = 16


def _kernel(robot: RobotModel) -> Any:
    """The C++ kernel of the robot's model, cached by the model's serialized content."""
    module = _native_import()[0]
    assert module is not None
    text = robot.model.saveToString()
    key = hashlib.sha1(text.encode()).hexdigest()
    kernel = _KERNELS.get(key)
    if kernel is None:
        if len(_KERNELS) >= _MAX_KERNELS:
            _KERNELS.pop(next(iter(_KERNELS)))
        kernel = _KERNELS[key] = module.Kernel(text)
    return kernel


def _run_native(
    robot: RobotModel, grid: FloatArray, tr: PreparedTrial, settings: Integrator
) -> TrialResult | DivergenceError:
    """One prepared trial stepped by the C++ kernel (the arithmetic of :class:`_Stepper`)."""
    module = _native_import()[0]
    assert module is not None
    f = tr.forcing
    nv = robot.nv
    dc0 = f.dc_smooth[:-1] + np.diff(f.g, axis=0) / np.diff(f.t)[:, None]

    def midpoint(time: float, k: int, fraction: float) -> tuple[FloatArray, ...]:
        p = f.at(time, k, fraction)
        return p.c, p.dc, p.ta, p.dta

    def midpoints(depth: int, start: int, stop: int) -> tuple[FloatArray, ...] | None:
        # Asked at the first halving to this depth in a block of grid intervals. If the
        # forcing cannot be evaluated at every such midpoint (non-finite somewhere), fall back
        # to asking point by point, as the NumPy path does, so that only the midpoints
        # actually visited can raise.
        try:
            p = f.midpoints(depth, start, stop)
        except PdIlcError:
            return None
        return p.c, p.dc, p.ta, p.dta

    with np.errstate(over="ignore", invalid="ignore"):
        states, status, steps, max_ratio, index, t0, h = _kernel(robot).run(
            grid,
            f.c,
            f.ta,
            f.dta,
            dc0,
            f.dc_smooth,
            f.g,
            f.qd,
            np.concatenate([tr.kp, tr.kd], axis=1),
            np.empty(0) if tr.limit is None else tr.limit,
            tr.y0,
            float(settings.rtol),
            float(settings.atol),
            int(settings.max_halvings),
            int(settings.max_stride),
            module.METHOD_DOPRI5 if isinstance(settings, Dopri5) else module.METHOD_RODAS3,
            midpoint,
            midpoints,
        )
    if status == module.STATUS_CONTROL:
        y = states[index]
        return _control_error(float(grid[index]), np.abs(f.qd[index] - y[:nv]), np.abs(y[nv:]))
    if status == module.STATUS_INTEGRATOR:
        return _integrator_error(settings, t0, h)
    return _trial_result(grid, tr, states, int(steps), float(max_ratio))


def _mv(a: FloatArray, x: FloatArray) -> FloatArray:
    """Stacked matrix-vector products: (m, r, c) @ (m, c) -> (m, r)."""
    return np.matmul(a, x[:, :, None])[:, :, 0]


class _Members:
    """Per-member constants of a (sub-)batch: gains, saturation and the member indices."""

    def __init__(
        self,
        index: np.ndarray,
        k: FloatArray,
        kp: FloatArray,
        kd: FloatArray,
        limit: FloatArray | None,
    ) -> None:
        self.index = index
        self.k = k  # (m, nv, 2 nv) = [Kp | Kd]
        self.kp, self.kd = kp, kd
        self.limit = limit  # (m, nv); +inf for members without a limit

    def take(self, rows: np.ndarray) -> _Members:
        return _Members(
            self.index[rows],
            self.k[rows],
            self.kp[rows],
            self.kd[rows],
            None if self.limit is None else self.limit[rows],
        )


class _Stepper:
    """RODAS3 steps of B closed loops y = (q, q') of one robot, with interval halving.

    The linear systems ``(I/(h g) - J) K = R`` with ``J = [[0, I], [A_q, A_v]]`` reduce to
    the n x n Schur complement ``S = a^2 I - a A_v - A_q`` (``a = 1/(h g)``): with
    ``N = a I - A_v``, ``W^-1 = [[S^-1 N, S^-1], [a S^-1 N - I, a S^-1]]``, built once per
    step and applied to the four stages as one matrix-vector product each. ``A_q, A_v``
    are Pinocchio's analytic ABA derivatives minus ``M^-1 Kp``, ``M^-1 Kd`` (exact, one call
    per member); the stage accelerations come from one ``abaInParallel`` call per stage.
    """

    def __init__(
        self,
        robot: RobotModel,
        trials: list[PreparedTrial],
        settings: Rodas3,
        num_threads: int,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.threads = max(1, int(num_threads))
        self.pool = pin.ModelPool(robot.model, self.threads)
        self.nv = n = robot.nv
        self.identity = robot.nq == robot.nv
        self.settings = settings
        b = len(trials)
        self.forcings = [tr.forcing for tr in trials]
        self.grid = trials[0].forcing.t
        kp = np.stack([tr.kp for tr in trials])
        kd = np.stack([tr.kd for tr in trials])
        limit = None
        if any(tr.limit is not None for tr in trials):
            limit = np.stack(
                [np.full(n, np.inf) if tr.limit is None else tr.limit for tr in trials]
            )
        self.all = _Members(np.arange(b), np.concatenate([kp, kd], axis=2), kp, kd, limit)
        # Grid samples stacked (n_steps, B, nv); dc0[k] is dc/dt at the start of interval k.
        fs = self.forcings
        self.c = np.stack([f.c for f in fs], axis=1)
        self.ta = np.stack([f.ta for f in fs], axis=1)
        self.dta = np.stack([f.dta for f in fs], axis=1)
        self.dc0 = np.stack(
            [f.dc_smooth[:-1] + np.diff(f.g, axis=0) / np.diff(f.t)[:, None] for f in fs],
            axis=1,
        )
        self.steps = np.zeros(b, dtype=np.int64)
        self.max_ratio = np.zeros(b)
        self._eye = np.eye(n)
        self._nmat = np.empty((n, 2 * n))
        self._nmat[:, n:] = self._eye
        self._winv = np.empty((2 * n, 2 * n))
        self._acc = np.empty((n, 1), order="F")

    # -- dynamics ------------------------------------------------------------------------
    def _configs(self, theta: FloatArray) -> FloatArray:
        """Pinocchio configurations (nq, m) of joint coordinates theta (m, nv)."""
        if self.identity:
            return theta.T
        return np.asfortranarray(np.stack([self.robot.configuration(x) for x in theta], 1))

    def _rhs(self, y: FloatArray, c: FloatArray, ta: FloatArray, par: _Members) -> FloatArray:
        """f(y) = (q', ABA(q, q', sat(c - Kp q - Kd q') - Ta)), (m, 2 nv)."""
        n = self.nv
        tau = c - _mv(par.k, y)
        if par.limit is not None:
            tau = np.clip(tau, -par.limit, par.limit)
        out = np.empty_like(y)
        out[:, :n] = y[:, n:]
        acc = np.empty((y.shape[0], n))
        pin.abaInParallel(
            self.threads, self.pool, self._configs(y[:, :n]), y[:, n:].T, (tau - ta).T, acc.T
        )
        out[:, n:] = acc
        return out

    def _jacobian_parts(
        self, y0: FloatArray, arg: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """dABA/dq, dABA/dq', M^-1 (each (m, nv, nv)) and f(y0) (m, 2 nv)."""
        n = self.nv
        m = y0.shape[0]
        dq = np.empty((m, n, n))
        dv = np.empty((m, n, n))
        minv = np.empty((m, n, n))
        f0 = np.empty((m, 2 * n))
        f0[:, :n] = y0[:, n:]
        cfg = self._configs(y0[:, :n])
        model, data = self.model, self.data
        for i in range(m):
            a_q, a_v, m_inv = pin.computeABADerivatives(model, data, cfg[:, i], y0[i, n:], arg[i])
            dq[i] = a_q
            dv[i] = a_v
            minv[i] = m_inv
            f0[i, n:] = data.ddq
        return dq, dv, minv, f0

    # -- one step --------------------------------------------------------------------
    def step(
        self,
        h: float,
        y0: FloatArray,
        p0: _Point,
        c1: FloatArray,
        ta1: FloatArray,
        par: _Members,
    ) -> tuple[FloatArray, FloatArray]:
        """One RODAS3 step of size h for m members; returns (m, 2 nv) states and ratios."""
        if y0.shape[0] == 1:
            return self._step_one(h, y0, p0, c1, ta1, par)
        n = self.nv
        alpha = 1.0 / (h * _GAMMA)
        u0 = p0.c - _mv(par.k, y0)
        k_eff, dc = par.k, p0.dc
        if par.limit is not None:
            # Saturated joints do not respond to the state: zero rows of dT/dy.
            free = (np.abs(u0) < par.limit).astype(np.float64)
            k_eff = free[:, :, None] * par.k
            dc = free * dc
            u0 = np.clip(u0, -par.limit, par.limit)
        a_q, a_v, minv, f0 = self._jacobian_parts(y0, u0 - p0.ta)
        mk = np.matmul(minv, k_eff)  # M^-1 [Kp | Kd]
        m = y0.shape[0]
        # N = a I - A_v and S = a N - A_q, with A_v = a_v - M^-1 Kd, A_q = a_q - M^-1 Kp.
        nmat = np.empty((m, n, 2 * n))
        np.subtract(alpha * self._eye, a_v, out=nmat[:, :, :n])
        nmat[:, :, :n] += mk[:, :, n:]
        nmat[:, :, n:] = self._eye
        s = alpha * nmat[:, :, :n] - a_q + mk[:, :, :n]
        top = np.linalg.solve(s, nmat)  # [S^-1 N | S^-1]
        w_inv = np.empty((m, 2 * n, 2 * n))
        w_inv[:, :n] = top
        np.multiply(top, alpha, out=w_inv[:, n:])
        w_inv[:, n:, :n] -= self._eye
        ft = _mv(minv, dc - p0.dta)
        r = f0.copy()
        r[:, n:] += (h * _GAMMA1) * ft
        k1 = _mv(w_inv, r)
        r = f0 + (_C21 / h) * k1
        r[:, n:] += (h * _GAMMA2) * ft
        k2 = _mv(w_inv, r)
        y3 = y0 + 2.0 * k1
        k3 = _mv(w_inv, self._rhs(y3, c1, ta1, par) + (_C31 * k1 + _C32 * k2) / h)
        y4 = y3 + k3
        k4 = _mv(w_inv, self._rhs(y4, c1, ta1, par) + (_C41 * k1 + _C42 * k2 + _C43 * k3) / h)
        y1 = y4 + k4
        st = self.settings
        scale = st.atol + st.rtol * np.maximum(np.abs(y0), np.abs(y1))
        ratio = np.max(np.abs(k4) / scale, axis=1)
        self.steps[par.index] += 1
        return y1, ratio

    def _step_one(
        self,
        h: float,
        y0s: FloatArray,
        p0: _Point,
        c1s: FloatArray,
        ta1s: FloatArray,
        par: _Members,
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`step` for one member with 2-D arrays: the same formulas, fewer NumPy calls."""
        n = self.nv
        y0, c1, ta1 = y0s[0], c1s[0], ta1s[0]
        k, k_eff, dc = par.k[0], par.k[0], p0.dc[0]
        limit = None if par.limit is None else par.limit[0]
        alpha = 1.0 / (h * _GAMMA)
        u0 = p0.c[0] - k @ y0
        if limit is not None:
            free = (np.abs(u0) < limit).astype(np.float64)
            k_eff = free[:, None] * k
            dc = free * dc
            u0 = np.clip(u0, -limit, limit)
        model, data = self.model, self.data
        a_q, a_v, minv = pin.computeABADerivatives(
            model, data, self._config(y0[:n]), y0[n:], u0 - p0.ta[0]
        )
        f0 = np.concatenate((y0[n:], data.ddq))
        mk = minv @ k_eff
        nmat = self._nmat
        np.subtract(alpha * self._eye, a_v, out=nmat[:, :n])
        nmat[:, :n] += mk[:, n:]
        s = alpha * nmat[:, :n] - a_q + mk[:, :n]
        top = _dgesv(s, nmat)[2]  # [S^-1 N | S^-1] (LAPACK gesv, as np.linalg.solve)
        w_inv = self._winv
        w_inv[:n] = top
        np.multiply(top, alpha, out=w_inv[n:])
        w_inv[n:, :n] -= self._eye
        ft = minv @ (dc - p0.dta[0])
        r = f0.copy()
        r[n:] += (h * _GAMMA1) * ft
        k1 = w_inv @ r
        r = f0 + (_C21 / h) * k1
        r[n:] += (h * _GAMMA2) * ft
        k2 = w_inv @ r
        y3 = y0 + 2.0 * k1
        k3 = w_inv @ (self._rhs_one(y3, c1, ta1, k, limit) + (_C31 * k1 + _C32 * k2) / h)
        y4 = y3 + k3
        k4 = w_inv @ (
            self._rhs_one(y4, c1, ta1, k, limit) + (_C41 * k1 + _C42 * k2 + _C43 * k3) / h
        )
        y1 = y4 + k4
        st = self.settings
        scale = st.atol + st.rtol * np.maximum(np.abs(y0), np.abs(y1))
        self.steps[par.index] += 1
        return y1[None], np.max(np.abs(k4) / scale, keepdims=True)

    def _config(self, theta: FloatArray) -> FloatArray:
        return theta if self.identity else self.robot.configuration(theta)

    def _rhs_one(
        self, y: FloatArray, c: FloatArray, ta: FloatArray, k: FloatArray, limit: FloatArray | None
    ) -> FloatArray:
        n = self.nv
        tau = c - k @ y
        if limit is not None:
            tau = np.clip(tau, -limit, limit)
        acc = self._acc
        pin.abaInParallel(
            self.threads,
            self.pool,
            self._config(y[:n])[:, None],
            y[n:, None],
            (tau - ta)[:, None],
            acc,
        )
        return np.concatenate((y[n:], acc[:, 0]))

    def grid_step(self, k: int, y: FloatArray, alive: np.ndarray) -> tuple[FloatArray, np.ndarray]:
        """One step over grid interval k for all members.

        Returns:
            The states (B, 2 nv) and the alive members whose error estimate exceeds the
            tolerance (to be halved).
        """
        p0 = _Point(c=self.c[k], dc=self.dc0[k], ta=self.ta[k], dta=self.dta[k])
        h = float(self.grid[k + 1] - self.grid[k])
        y1, ratio = self.step(h, y, p0, self.c[k + 1], self.ta[k + 1], self.all)
        ok = ratio <= 1.0
        np.maximum(self.max_ratio, np.where(ok & alive, ratio, 0.0), out=self.max_ratio)
        return y1, np.flatnonzero(~ok & alive)

    # -- halving -------------------------------------------------------------------------
    def halve(
        self,
        k: int,
        y0: FloatArray,
        members: np.ndarray,
        failures: dict[int, DivergenceError],
        alive: np.ndarray,
    ) -> FloatArray:
        """Redo grid interval k for ``members`` in two halves (recursively)."""
        t0, t1 = float(self.grid[k]), float(self.grid[k + 1])
        par = self.all.take(members)
        p0 = _Point(
            c=self.c[k, members],
            dc=self.dc0[k, members],
            ta=self.ta[k, members],
            dta=self.dta[k, members],
        )
        p1 = _Point(c=self.c[k + 1, members], dc=p0.dc, ta=self.ta[k + 1, members], dta=p0.dta)
        return self._interval(k, t0, t1 - t0, y0, p0, p1, par, 0.0, 1.0, 1, failures, alive)

    def _midpoint(self, par: _Members, time: float, k: int, fraction: float) -> _Point:
        points = [self.forcings[int(i)].at(time, k, fraction) for i in par.index]
        return _Point(
            c=np.stack([p.c for p in points]),
            dc=np.stack([p.dc for p in points]),
            ta=np.stack([p.ta for p in points]),
            dta=np.stack([p.dta for p in points]),
        )

    def _interval(
        self,
        k: int,
        t0: float,
        h: float,
        y0: FloatArray,
        p0: _Point,
        p1: _Point,
        par: _Members,
        frac0: float,
        frac1: float,
        depth: int,
        failures: dict[int, DivergenceError],
        alive: np.ndarray,
    ) -> FloatArray:
        """Advance ``par``'s members over [t0, t0 + h] as two halves of size h / 2."""
        st = self.settings
        if depth > st.max_halvings:
            for i in par.index:
                failures[int(i)] = _integrator_error(st, t0, h)
                alive[i] = False
            return y0
        frac_mid = 0.5 * (frac0 + frac1)
        tm = t0 + 0.5 * h
        pm = self._midpoint(par, tm, k, frac_mid)
        y_mid = self._sub(k, t0, 0.5 * h, y0, p0, pm, par, frac0, frac_mid, depth, failures, alive)
        return self._sub(
            k, tm, 0.5 * h, y_mid, pm, p1, par, frac_mid, frac1, depth, failures, alive
        )

    def _sub(
        self,
        k: int,
        t0: float,
        h: float,
        y0: FloatArray,
        p0: _Point,
        p1: _Point,
        par: _Members,
        frac0: float,
        frac1: float,
        depth: int,
        failures: dict[int, DivergenceError],
        alive: np.ndarray,
    ) -> FloatArray:
        """One sub-step of size h; members whose error is too large are halved again."""
        y1, ratio = self.step(h, y0, p0, p1.c, p1.ta, par)
        ok = ratio <= 1.0
        idx = par.index
        self.max_ratio[idx[ok]] = np.maximum(self.max_ratio[idx[ok]], ratio[ok])
        bad = np.flatnonzero(~ok)
        if bad.size:
            sub = par.take(bad)
            pick = lambda p: _Point(c=p.c[bad], dc=p.dc[bad], ta=p.ta[bad], dta=p.dta[bad])  # noqa: E731
            y1[bad] = self._interval(
                k,
                t0,
                h,
                y0[bad],
                pick(p0),
                pick(p1),
                sub,
                frac0,
                frac1,
                depth + 1,
                failures,
                alive,
            )
        return y1
