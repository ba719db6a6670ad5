"""The glue to the C++ kernel: one prepared trial stepped by ``pd_ilc.sim._kernel``.

The kernel runs RODAS3 (the arithmetic of the NumPy reference, :mod:`pd_ilc.sim.stepper`)
and Rodas4P2, Dopri5 and BDF (whose coefficients it holds). Its sources, in
``pd_ilc/_native/``: the trial's skeleton that the methods share (``trial.cpp``), a file
per method family (``rosenbrock.cpp``; ``dopri5.cpp``, with Rodas4P2 on the free-step
driver ``free_steps.cpp``; ``bdf.cpp``), the arm's sampled joint loop (``sampled.cpp``,
:func:`run_native_sampled`) and the bindings (``bindings.cpp``). It receives
the grid forcing, the gains, the settings and, with every run, the method's constants
(``RODAS3`` from :mod:`pd_ilc.sim.integrators`, ``SANE_RANGE`` from
:mod:`pd_ilc.sim.divergence`, read when the run starts), so the C++ code holds no copy of
them. The model goes over as arrays (:func:`model_arrays`; the kernel rebuilds it with
``Model::addJoint``) with the robot's joint friction (:func:`friction_arrays`, which the
kernel adds to the torque of every ABA and to the Jacobians), and one kernel per model is
cached, keyed by those arrays.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import FloatArray, frozen
from ..errors import ConfigError, DivergenceError, PdIlcError
from ..model.disturbance import NoDisturbance
from ..model.robot import SUPPORTED_JOINTS, RobotModel
from . import divergence, integrators
from .divergence import control_error, integrator_error
from .integrators import Bdf, Dopri5, Integrator, Rodas4P2
from .native import kernel_module
from .prepared import PreparedTrial, trial_result
from .result import TrialResult
from .sampled import grid_step

_KERNELS: dict[str, Any] = {}  # sha1 of the model's arrays -> pd_ilc.sim._kernel.Kernel
_MAX_KERNELS = 16

#: The joint types the kernel rebuilds (the ones RobotModel accepts), by Pinocchio's short
#: name; the codes (their order in SUPPORTED_JOINTS) are the C++ side's ``JointCode``.
JOINT_CODES = {name: code for code, name in enumerate(SUPPORTED_JOINTS)}


def _axis(model: Any, joint: Any, kind: str) -> np.ndarray:
    """The unit axis of an unaligned joint, as stored (its motion subspace S = (v, w))."""
    specific = joint.extract()
    if hasattr(specific, "axis"):
        return np.array(specific.axis, dtype=np.float64)
    # The unbounded kind does not expose its axis in Python: S holds it, copied as stored.
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    motion = np.array(data.S, dtype=np.float64).reshape(6)
    return motion[:3] if kind.startswith("JointModelPrismatic") else motion[3:]


def model_arrays(model: Any) -> dict[str, np.ndarray]:
    """What the kernel rebuilds a Pinocchio model from (everything its algorithms read).

    Per joint j = 1 .. njoints - 1 (row j - 1): ``types`` (code), ``parents``, ``axes``
    (3, for the unaligned joints), ``placements`` (rotation row-major, translation: 12),
    ``inertias`` (mass [kg], lever [m] (3), rotational inertia at the centre of mass
    [kg m^2] row-major (9): 13); ``gravity`` (linear, angular: 6) and ``armature`` (nv,).
    """
    n = model.njoints - 1
    out = {
        "types": np.empty(n, dtype=np.int64),
        "parents": np.empty(n, dtype=np.int64),
        "axes": np.zeros((n, 3)),
        "placements": np.empty((n, 12)),
        "inertias": np.empty((n, 13)),
    }
    for j in range(1, model.njoints):
        joint = model.joints[j]
        kind = joint.shortname()
        out["types"][j - 1] = JOINT_CODES[kind]
        if kind.endswith("Unaligned"):
            out["axes"][j - 1] = _axis(model, joint, kind)
        out["parents"][j - 1] = model.parents[j]
        placement = model.jointPlacements[j]
        out["placements"][j - 1, :9] = placement.rotation.ravel()
        out["placements"][j - 1, 9:] = placement.translation
        body = model.inertias[j]
        out["inertias"][j - 1, 0] = body.mass
        out["inertias"][j - 1, 1:4] = body.lever
        out["inertias"][j - 1, 4:] = body.inertia.ravel()
    out["gravity"] = np.array(model.gravity.vector, dtype=np.float64)
    out["armature"] = np.array(model.armature, dtype=np.float64)
    return out


def _module() -> Any:
    module = kernel_module()[0]
    assert module is not None, "the C++ kernel is used only where native_available()"
    return module


def friction_arrays(robot: RobotModel) -> dict[str, Any]:
    """The robot's joint friction as the kernel takes it.

    ``viscous`` [N m s/rad] and ``coulomb`` [N m], (nv,) each (empty without friction),
    and ``velocity_scale`` [rad/s].
    """
    friction = robot.friction
    if friction is None:
        return {"viscous": np.empty(0), "coulomb": np.empty(0), "velocity_scale": 1.0}
    return {
        "viscous": np.array(friction.viscous),
        "coulomb": np.array(friction.coulomb),
        "velocity_scale": np.array(friction.velocity_scale),
    }


def kernel(robot: RobotModel) -> Any:
    """The C++ kernel of the robot's model and friction, cached by their arrays."""
    arrays = {**model_arrays(robot.model), **friction_arrays(robot)}
    digest = hashlib.sha1()
    for name in sorted(arrays):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(arrays[name]).tobytes())
    key = digest.hexdigest()
    cached = _KERNELS.get(key)
    if cached is None:
        if len(_KERNELS) >= _MAX_KERNELS:
            _KERNELS.pop(next(iter(_KERNELS)))
        arrays["velocity_scale"] = float(arrays["velocity_scale"])
        cached = _KERNELS[key] = _module().Kernel(**arrays)
    return cached


def _method(module: Any, settings: Integrator) -> int:
    """The kernel's code for the method of ``settings``."""
    if isinstance(settings, Dopri5):
        return int(module.METHOD_DOPRI5)
    if isinstance(settings, Rodas4P2):
        return int(module.METHOD_RODAS4P2)
    if isinstance(settings, Bdf):
        return int(module.METHOD_BDF)
    return int(module.METHOD_RODAS3)


def run_native(
    robot: RobotModel, grid: FloatArray, tr: PreparedTrial, settings: Integrator
) -> TrialResult | DivergenceError:
    """One prepared trial stepped by the C++ kernel.

    Args:
        robot: the plant.
        grid: (n_steps,) output grid [s].
        tr: the trial's inputs.
        settings: :class:`~pd_ilc.sim.integrators.Rodas3`,
            :class:`~pd_ilc.sim.integrators.Rodas4P2`, :class:`~pd_ilc.sim.integrators.Dopri5`
            or :class:`~pd_ilc.sim.integrators.Bdf`.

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
            _method(module, settings),
            dataclasses.asdict(integrators.RODAS3),
            dataclasses.asdict(divergence.SANE_RANGE),
            midpoint,
            midpoints,
        )
    if status == module.STATUS_CONTROL:
        y = states[index]
        return control_error(float(grid[index]), np.abs(f.qd[index] - y[:nv]), np.abs(y[nv:]))
    if status == module.STATUS_INTEGRATOR:
        return integrator_error(settings, t0, h)
    return trial_result(grid, tr, states, int(steps), float(max_ratio))


def run_native_sampled(
    robot: RobotModel, grid: FloatArray, tr: PreparedTrial, settings: Integrator
) -> TrialResult | DivergenceError:
    """One prepared trial under its sampled controller, stepped by the C++ kernel.

    The semantics of :func:`~pd_ilc.sim.sampled.run_sampled` (the NumPy reference): the PD
    read at each tick with that grid point's measurement noise, saturated, acting ``delay``
    ticks later and held over the tick (tick 0's torque until the first reading comes
    through); each grid interval integrated by Dormand-Prince 5(4) with the settings'
    ``rtol`` and ``atol`` (whatever method they name). The disturbance is evaluated here at
    the method's four stage nodes inside each grid interval: a step over the whole interval
    sees it exactly, a shorter one through the polynomial of degree 5 through those values
    and the interval's ends.

    Args:
        robot: the plant.
        grid: (n_steps,) uniform output grid [s], the one the trial was prepared on.
        tr: the trial, with a ``hold = "zoh"`` controller.
        settings: the integrator settings (``rtol``, ``atol``, ``max_halvings``).

    Returns:
        The recorded trial (its torque row k: the torque acting over [t_k, t_k+1)), or the
        :class:`~pd_ilc.errors.DivergenceError` that ended it.
    """
    controller = tr.controller
    if controller is None or not controller.sampled:
        raise ConfigError(
            "run_native_sampled steps trials with a hold = 'zoh' controller only",
            name="controller",
            value=controller,
        )
    m = controller.check_grid(grid_step(grid))
    module = _module()
    f = tr.forcing
    nv = robot.nv
    ta_nodes: FloatArray = np.empty(0)
    if not isinstance(f.disturbance, NoDisturbance):
        # Ta at the kernel's stage nodes inside each grid interval, formed as it forms them.
        fractions = np.asarray(module.SAMPLED_TA_NODES)
        times = grid[:-1, None] + fractions[None, :] * np.diff(grid)[:, None]
        ta_nodes = f.exogenous(times.ravel())[1].reshape(grid.size - 1, fractions.size, nv)
    with np.errstate(over="ignore", invalid="ignore"):
        states, torque, status, steps, max_ratio, index, t0, h = kernel(robot).run_sampled(
            grid,
            f.c,
            f.ta,
            ta_nodes,
            f.qd,
            np.concatenate([tr.kp, tr.kd], axis=1),
            np.empty(0) if tr.limit is None else tr.limit,
            tr.y0,
            float(settings.rtol),
            float(settings.atol),
            int(settings.max_halvings),
            m,
            controller.delay,
            dataclasses.asdict(divergence.SANE_RANGE),
        )
    if status == module.STATUS_CONTROL:
        y = states[index]
        return control_error(float(grid[index]), np.abs(f.qd[index] - y[:nv]), np.abs(y[nv:]))
    if status == module.STATUS_INTEGRATOR:
        return integrator_error(settings, t0, h)
    q = np.ascontiguousarray(states[:, :nv])
    dq = np.ascontiguousarray(states[:, nv:])
    return TrialResult(
        t=frozen(grid.copy()),
        q=frozen(q),
        dq=frozen(dq),
        e=frozen(f.qd - q),
        de=frozen(f.dqd - dq),
        torque=frozen(torque),
        n_steps_taken=int(steps),
        max_error_ratio=float(max_ratio),
        q_noise=None if tr.q_noise is None else frozen(tr.q_noise),
        dq_noise=None if tr.dq_noise is None else frozen(tr.dq_noise),
        controller=tr.controller if tr.controller is not None and tr.controller.sampled else None,
    )
