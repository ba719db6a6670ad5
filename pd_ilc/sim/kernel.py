"""The glue to the C++ kernel: one prepared trial stepped by ``pd_ilc.sim._kernel``.

The kernel runs RODAS3 (the arithmetic of the NumPy reference, :mod:`pd_ilc.sim.stepper`)
and Dopri5. It receives the grid forcing, the gains, the settings and, with every run, the
method's constants from :mod:`pd_ilc.sim.integrators` (``RODAS3``, ``SANE_RANGE``, read
when the run starts), so the C++ code holds no copy of them. One kernel per robot model is
cached, keyed by the model's serialized content.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..errors import DivergenceError, PdIlcError
from ..model.robot import RobotModel
from . import integrators
from .integrators import Dopri5, Integrator, control_error, integrator_error
from .native import kernel_module
from .prepare import PreparedTrial, trial_result
from .result import TrialResult

_KERNELS: dict[str, Any] = {}  # sha1 of the serialized model -> pd_ilc.sim._kernel.Kernel
_MAX_KERNELS = 16


def _module() -> Any:
    module = kernel_module()[0]
    assert module is not None, "the C++ kernel is used only where native_available()"
    return module


def kernel(robot: RobotModel) -> Any:
    """The C++ kernel of the robot's model, cached by the model's serialized content."""
    text = robot.model.saveToString()
    key = hashlib.sha1(text.encode()).hexdigest()
    cached = _KERNELS.get(key)
    if cached is None:
        if len(_KERNELS) >= _MAX_KERNELS:
            _KERNELS.pop(next(iter(_KERNELS)))
        cached = _KERNELS[key] = _module().Kernel(text)
    return cached


def run_native(
    robot: RobotModel, grid: FloatArray, tr: PreparedTrial, settings: Integrator
) -> TrialResult | DivergenceError:
    """One prepared trial stepped by the C++ kernel.

    Args:
        robot: the plant.
        grid: (n_steps,) output grid [s].
        tr: the trial's inputs.
        settings: :class:`~pd_ilc.sim.integrators.Rodas3` or
            :class:`~pd_ilc.sim.integrators.Dopri5`.

    Returns:
        The recorded trial, or the :class:`~pd_ilc.errors.DivergenceError` that ended it.
    """
    module = _module()
    f = tr.forcing
    nv = robot.nv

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
        states, status, steps, max_ratio, index, t0, h = kernel(robot).run(
            grid,
            f.c,
            f.ta,
            f.dta,
            f.dc0,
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
            dataclasses.asdict(integrators.RODAS3),
            dataclasses.asdict(integrators.SANE_RANGE),
            midpoint,
            midpoints,
        )
    if status == module.STATUS_CONTROL:
        y = states[index]
        return control_error(float(grid[index]), np.abs(f.qd[index] - y[:nv]), np.abs(y[nv:]))
    if status == module.STATUS_INTEGRATOR:
        return integrator_error(settings, t0, h)
    return trial_result(grid, tr, states, int(steps), float(max_ratio))
