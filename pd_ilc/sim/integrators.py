"""Integrator settings (:class:`Rodas4P2`, the default; :class:`Rodas3`, :class:`Dopri5`).

The RODAS3 tableau (:data:`RODAS3`) is defined here once: the NumPy reference stepper reads
it, and the C++ kernel receives it with every run (it holds no copy). Dopri5 runs in the
kernel only, so its tableau lives there. What a failed trial is blamed on (the sane range,
the integrator, the input) is :mod:`pd_ilc.sim.divergence`'s.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np

from .._arguments import check_argument
from .._validation import positive_float, whole_number
from ..errors import ConfigError
from .native import native_available, unavailable_reason


@dataclass(frozen=True)
class Rodas3Tableau:
    """The RODAS3 coefficients (Sandu et al. 1997), in the form both steppers use.

    With ``a = 1/(h gamma)``:

        (a I - J) K_i = f(y_i) + sum_j C_ij / h K_j + h gamma_i f_t,
        y_3 = y0 + a31 K_1,  y_4 = y_3 + K_3,  y1 = y_4 + K_4,

    where stages 1 and 2 are at (t0, y0), stages 3 and 4 at t0 + h (the method is stiffly
    accurate: y1 is the last stage plus K_4), and K_4 is the embedded error estimate.

    Attributes:
        gamma: the diagonal of the method.
        a31: weight of K_1 in the state of stages 3 and 4.
        c21, c31, c32, c41, c42, c43: the C_ij.
        gamma1, gamma2: weights of h f_t (the explicit time dependence) in stages 1, 2.
    """

    gamma: float = 0.5
    a31: float = 2.0
    c21: float = 4.0
    c31: float = 1.0
    c32: float = -1.0
    c41: float = 1.0
    c42: float = -1.0
    c43: float = -8.0 / 3.0
    gamma1: float = 0.5
    gamma2: float = 1.5


#: The RODAS3 coefficients, for the NumPy stepper and (passed per run) the C++ kernel.
RODAS3 = Rodas3Tableau()

_BACKENDS = ("auto", "native", "python")

#: Smallest relative tolerance the integrators accept: 4 machine epsilons of float64.
MIN_RTOL = 4 * float(np.finfo(np.float64).eps)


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
        rtol = positive_float(self.rtol, "rtol")
        positive_float(self.atol, "atol")
        if rtol < MIN_RTOL:
            raise ConfigError(
                f"rtol = {self.rtol!r} is below {MIN_RTOL:.2g} (4 machine epsilons of float64): "
                "no step can be that accurate in double precision, so the integrator would "
                "halve its steps until it fails; use rtol >= 1e-12 for a reference run "
                "(1e-6 is the default)",
                name="rtol",
                value=self.rtol,
            )
        halvings = whole_number(self.max_halvings, "max_halvings", what="an integer in [0, 30]")
        if halvings > 30:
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
        stride = whole_number(
            self.max_stride, "max_stride", minimum=1, what="an integer in [1, 100000]"
        )
        if stride > 100_000:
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
                f"{what} needs the C++ extension pd_ilc.sim._kernel, which does not "
                f"import ({unavailable_reason()}); reinstall pd-ilc from source "
                "(pip install .) so that it is built, or use backend='python' with "
                "max_stride=1",
                name="backend",
                value=self.backend,
            )

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        raise NotImplementedError

    def resolved_backend(self) -> str:
        """``"native"`` or ``"python"``: what steps the trials (of any batch size)."""
        if self.max_stride > 1:
            return "native"  # checked in __post_init__
        if self.backend == "python":
            return "python"
        if native_available():
            return "native"
        _warn_fallback()
        return "python"

    def describe(self) -> dict[str, float | int | str]:
        """JSON-able description; ``backend`` says what ran (:meth:`resolved_backend`)."""
        return {
            "method": self.name,
            "rtol": self.rtol,
            "atol": self.atol,
            "max_halvings": self.max_halvings,
            "max_stride": self.max_stride,
            "backend": self.resolved_backend(),
        }


@dataclass(frozen=True)
class Rodas3(Integrator):
    """RODAS3 settings for :func:`~pd_ilc.sim.trial.simulate_trial` (the default).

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
class FreeSteps(Integrator):
    """The base of the methods whose steps are not tied to the grid (C++ kernel only).

    :class:`Rodas4P2` and :class:`Dopri5`: the step size comes from the error estimate, at
    most ``max_stride`` mean grid steps (32 by default), at least that over
    ``2**max_halvings``.
    """

    max_stride: int = 32

    def __post_init__(self) -> None:
        method = type(self).__name__
        if self.backend == "python":
            raise ConfigError(
                f"{method} runs in the C++ kernel only, but backend='python'; use "
                "backend='auto' or 'native', or Rodas3(backend='python')",
                name="backend",
                value=self.backend,
            )
        if not native_available():
            raise ConfigError(
                f"{method} needs the C++ extension pd_ilc.sim._kernel, which does not import "
                f"({unavailable_reason()}); reinstall pd-ilc from source (pip install .), "
                "or use Rodas3(backend='python')",
                name="backend",
                value=self.backend,
            )
        super().__post_init__()

    def resolved_backend(self) -> str:
        """Always ``"native"`` (checked at construction)."""
        return "native"


@dataclass(frozen=True)
class Dopri5(FreeSteps):
    """Explicit Dormand-Prince 5(4) settings for :func:`~pd_ilc.sim.trial.simulate_trial`.

    It runs in the C++ kernel only.

    For non-stiff closed loops (low gains), where an explicit method of order 5 reaches a
    given accuracy with fewer evaluations than RODAS3 (order 3). Steps are chosen from the
    embedded order-4 error estimate and are not tied to the grid: the forcing between grid
    points comes from cubic Hermite interpolation of the trajectory and disturbance terms
    (their rates are known on the grid) and linear interpolation of the feedforward, the
    grid states from cubic Hermite interpolation between step ends, and, as for RODAS3's
    long steps, the feedforward a step may not see is bounded and charged to the error
    estimate. At high gains (stiff loops) the steps shrink to stay stable: use
    :class:`Rodas4P2` there.

    Attributes:
        rtol: relative tolerance on the local error of each step.
        atol: absolute tolerance [rad, rad/s].
        max_halvings: the smallest step is the mean grid step over 2**max_halvings; a step
            that fails there is an integrator failure.
        backend: ``"auto"`` or ``"native"`` (there is no NumPy Dormand-Prince).
        max_stride: the largest step, in mean grid steps.
    """

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        return "dopri5"


@dataclass(frozen=True)
class Rodas4P2(FreeSteps):
    """Rodas4P2 settings (a Rosenbrock method of order 4, the default) in free steps.

    It runs in the C++ kernel only.

    Steinebach's Rodas4P2 (2020): the six-stage structure of Hairer and Wanner's RODAS4
    with coefficients that keep order 4 where a stiff loop tracks a slow solution (the
    Prothero-Robinson problem; a closed loop tracking qd is one); with RODAS4's own
    coefficients these arms took 1.4-1.7x more steps. Linearly implicit (one exact
    Jacobian and one LU per step), L-stable and stiffly accurate: stiff closed loops (high
    gains, light links) cost it no stability, and its order 4 reaches a tolerance in fewer
    steps than RODAS3. Steps are chosen from the embedded order-3 error estimate and are
    not tied to the grid, as :class:`Dopri5`'s: the forcing between grid points comes from
    cubic Hermite interpolation of the trajectory and disturbance terms and linear
    interpolation of the feedforward, the grid states from cubic Hermite interpolation
    between step ends. The feedforward (and measurement noise) has a kink at every grid
    point: a short step does not cross one whose kink matters at the tolerance, and what a
    long step does not see is bounded and charged to its error estimate (the feedforward's
    part through the closed loop's response over the step, which a stiff joint's loop
    damps; the smooth rest through the open-loop M^-1).

    Attributes:
        rtol: relative tolerance on the local error of each step.
        atol: absolute tolerance [rad, rad/s].
        max_halvings: the smallest step is the mean grid step over 2**max_halvings; a step
            that fails there is an integrator failure.
        backend: ``"auto"`` or ``"native"`` (there is no NumPy Rodas4P2).
        max_stride: the largest step, in mean grid steps.
    """

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        return "rodas4p2"


@dataclass(frozen=True)
class Bdf(FreeSteps):
    """BDF settings (backward differentiation, variable order 1-5) in free steps.

    It runs in the C++ kernel only.

    The quasi-constant step size BDF (NDF) of Shampine and Reichelt (1997), as SciPy's
    ``solve_ivp(method="BDF")``: a multistep method, so a step costs one ABA per Newton
    iteration (one to four) and the Jacobian of the closed loop (one ABA-derivatives call
    and an LU) is refreshed only when Newton's iterations stop converging, the LU when the
    step size or the order changes. Having no internal stages, it keeps its order on the
    stiff components of long chains, where the one-step :class:`Rodas4P2` takes ever
    shorter steps (see the benchmarks' chains of N joints). The error estimate is the order's
    (max norm over the state, as for every method here); the grid states come from the
    polynomial of the backward differences. What a step does not see of the replayed
    feedforward (its deviation from the secant over the step) is bounded through the
    closed loop and charged to the error estimate, so a one-sample spike still shortens
    the steps; but the kinks of a learned feedforward or of measurement noise (one at
    every grid point) cost it many steps and accuracy: for those trials, every ILC trial
    after the first, use :class:`Rodas4P2`.

    Attributes:
        rtol: relative tolerance on the local error of each step.
        atol: absolute tolerance [rad, rad/s].
        max_halvings: the smallest step is the mean grid step over 2**max_halvings; a step
            that fails there is an integrator failure. 30 by default: at the start a
            stiff loop's fast transient is resolved by steps of order 1 far below a grid
            step (its predictor extrapolates the transient; a one-step method damps it).
        backend: ``"auto"`` or ``"native"`` (there is no NumPy BDF).
        max_stride: the largest step, in mean grid steps.
    """

    max_halvings: int = 30

    @property
    def name(self) -> str:
        """Method name, for provenance."""
        return "bdf"


class NativeFallbackWarning(UserWarning):
    """The C++ kernel is not available: trials run on the (slower) NumPy integrator."""


@functools.cache
def _warn_fallback() -> None:
    """Say once per process that ``backend="auto"`` fell back to NumPy, why, and the cost."""
    warnings.warn(
        f"pd-ilc's C++ kernel is not available ({unavailable_reason()}); trials run on the "
        "NumPy integrator instead, with the same results but 10-20x slower. To build the "
        "kernel, reinstall with a C++ compiler: pip install --force-reinstall --no-deps "
        "--no-cache-dir pd-ilc (or your checkout)",
        NativeFallbackWarning,
        stacklevel=3,
    )


#: The methods by name (``Integrator.name``; experiment files' ``[run] method``).
METHODS: dict[str, type[Integrator]] = {
    "rodas4p2": Rodas4P2,
    "rodas3": Rodas3,
    "dopri5": Dopri5,
    "bdf": Bdf,
}


def default_integrator(rtol: float = 1e-6, atol: float = 1e-8) -> Integrator:
    """The default settings: :class:`Rodas4P2` in free steps, or :class:`Rodas3` without C++.

    Rodas4P2 lets its error estimate choose every step (and spans grid points where the
    motion allows); it needs the C++ kernel. Without the kernel the NumPy reference runs
    RODAS3 on the grid at the same tolerances, 10-20x slower (a warning says so once).

    Args:
        rtol: relative tolerance on the local error of each step.
        atol: absolute tolerance [rad, rad/s].
    """
    if native_available():
        return Rodas4P2(rtol=rtol, atol=atol)
    settings = Rodas3(rtol=rtol, atol=atol)
    settings.resolved_backend()  # warns once that the NumPy integrator runs
    return settings


def as_integrator(value: object) -> Integrator:
    """Integrator settings from settings, a method name (``"rodas3"``, ...) or None.

    A name gives that method's default settings; None gives :func:`default_integrator` ().

    Raises:
        ConfigError: anything else (the message lists what is accepted).
    """
    if value is None:
        return default_integrator()
    if isinstance(value, Integrator):
        return value
    if isinstance(value, str) and value.lower() in METHODS:
        return METHODS[value.lower()]()
    check_argument(value, "integrator")  # anything but a string: ArgumentTypeError
    raise ConfigError(
        "integrator must be Rodas4P2(...), Rodas3(...), Dopri5(...), Bdf(...) or one of their "
        f"names {list(METHODS)}, got {value!r} ({type(value).__name__}); e.g. "
        "integrator=Rodas4P2(rtol=1e-8)",
        name="integrator",
        value=value,
    )
