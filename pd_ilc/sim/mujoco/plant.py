"""Prepared trials stepped in MuJoCo under pd-ilc's closed loop (:class:`MujocoPlant`).

The closed loop is pd-ilc's (:class:`~pd_ilc.sim.prepared.PreparedTrial`), in one of two
forms:

- **The continuous PD** (no controller): the applied torque
  ``tau = clip(c(t) - Kp q - Kd q', -limit, limit)``, ``c = Kp qd + Kd qd' + g`` with ``g``
  (feedforward and measurement noise) linearly interpolated on the grid, and the dynamics
  see ``tau - Ta(t)``. It is applied in MuJoCo's control callback, which MuJoCo calls at
  every stage of its integrator (RK4: at t, t + h/2, t + h/2, t + h with that stage's
  state), so RK4 integrates the continuous closed loop, not a zero-order hold. ``c`` and
  ``Ta`` are precomputed on the half steps.
- **The arm's sampled controller** (``hold = "zoh"``): the semantics of
  :mod:`pd_ilc.sim.sampled`. At each tick (grid index k = i m) the PD reads the state with
  that grid point's noise, ``tau_i = sat(c_k - Kp q_k - Kd q'_k)``; ``tau_i`` acts
  ``delay`` ticks later (tick 0's torque until the first reading has come through the
  delay line) and is written once per tick to ``data.ctrl`` of the motor actuators (gear 1,
  ``ctrlrange`` the trial's torque limit), which hold it over the tick. No Python runs
  between ticks; a disturbance, which varies within a tick, is the one input still applied
  at every stage (``qfrc_applied = -Ta(t)`` from the control callback), so a trial with one
  runs slower. The recorded torque row k is the torque acting over [t_k, t_k+1).

MuJoCo's integrators step with a fixed step ``h = dt / substeps``; there is no error
estimate (``max_error_ratio`` is 0.0).

The callback is global to the process (``mujoco.set_mjcb_control``): a plant runs its trials
one after the other and is not thread-safe; ``run`` restores the previous callback.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..._arguments import check_argument
from ..._validation import FloatArray, positive_int, shown
from ...errors import ArgumentTypeError, ConfigError, DivergenceError
from ...model.disturbance import NoDisturbance
from ...model.robot import RobotModel
from .. import divergence
from ..prepared import PreparedTrial, trial_result
from ..result import TrialResult, check_grid
from .model import CompiledRobot, compile_robot, import_mujoco
from .urdf import mujoco_urdf

#: MuJoCo's integrators by the names :class:`MujocoPlant` accepts.
INTEGRATORS = {
    "RK4": "mjINT_RK4",
    "Euler": "mjINT_EULER",
    "implicitfast": "mjINT_IMPLICITFAST",
    "implicit": "mjINT_IMPLICIT",
}
#: MuJoCo steps per grid interval by default (RK4; see :class:`MujocoPlant`).
DEFAULT_SUBSTEPS = 4
#: Largest relative spread of a grid's steps accepted as uniform.
UNIFORM_RTOL = 1e-6
# Grid intervals whose half-step inputs are precomputed at once (bounds the memory).
_BLOCK = 256
_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC", "mjWARN_INERTIA")


class _Control:
    """The trial's PD law plus feedforward as MuJoCo's control callback (at every stage).

    ``callback`` is a closure over ``data``'s arrays (per stage: two copies, a product, a
    clip); ``load`` hands it the inputs of the next block of half steps. With ``held`` (a
    sampled controller, whose torque is in ``data.ctrl``) it applies the disturbance only;
    ``callback`` is None when there is none.
    """

    def __init__(
        self,
        tr: PreparedTrial,
        compiled: CompiledRobot,
        data: Any,
        t0: float,
        half: float,
        held: bool = False,
    ) -> None:
        nv, limit = tr.kp.shape[0], tr.limit
        gains = np.hstack([tr.kp, tr.kd])  # tau = c - [Kp Kd] (q, q')
        y = np.empty(2 * nv)
        qpos, qvel, force = data.qpos, data.qvel, data.qfrc_applied
        whole = slice(None)  # views, cheaper than index arrays, when the orders agree
        sel = whole if compiled.identity else compiled.qpos
        dsel = whole if compiled.identity else compiled.dof
        high = np.full(nv, np.inf) if limit is None else limit
        low = -high
        inv_half = 1.0 / half
        dot, sub, minimum, maximum = np.dot, np.subtract, np.minimum, np.maximum
        base = 0
        c = ta = u = np.zeros((1, nv))
        tau = np.empty(nv)

        def load(first: int, c_new: FloatArray, ta_new: FloatArray) -> None:
            nonlocal base, c, ta, u
            base, c, ta, u = first, c_new, ta_new, c_new - ta_new

        def free(model: Any, d: Any) -> None:  # identity map, no torque limit
            i = int((d.time - t0) * inv_half + 0.5) - base
            y[:nv] = qpos
            y[nv:] = qvel
            sub(u[i], dot(gains, y), out=force)

        def general(model: Any, d: Any) -> None:
            i = int((d.time - t0) * inv_half + 0.5) - base
            y[:nv] = qpos[sel]
            y[nv:] = qvel[dsel]
            sub(c[i], dot(gains, y), out=tau)
            minimum(maximum(tau, low, out=tau), high, out=tau)
            force[dsel] = tau - ta[i]

        def disturbance(model: Any, d: Any) -> None:
            i = int((d.time - t0) * inv_half + 0.5) - base
            force[dsel] = -ta[i]

        self.load = load
        self.callback: Callable[[Any, Any], None] | None
        if held:
            quiet = isinstance(tr.forcing.disturbance, NoDisturbance)
            self.callback = None if quiet else disturbance
        else:
            self.callback = free if compiled.identity and limit is None else general


class _Ticks:
    """The arm's sampled controller: ``data.ctrl`` written at each tick.

    The semantics of :func:`~pd_ilc.sim.sampled.run_sampled`: at tick i (grid point
    k = i m, m the period in grid steps) the PD reads ``y`` = (q, q') there, the noise and
    the feedforward being in ``c[k]``; the reading ``delay`` ticks old (tick 0's before the
    delay line has filled) is written to ``data.ctrl``, which MuJoCo holds until the next
    write. :meth:`applied` row k is the torque acting over [t_k, t_k+1).
    """

    def __init__(self, tr: PreparedTrial, data: Any, dt: float) -> None:
        controller = tr.controller
        assert controller is not None
        self.m, self.delay = controller.check_grid(dt), controller.delay
        nv, n = tr.kp.shape[0], tr.forcing.c.shape[0]
        self.c = tr.forcing.c
        self.gains = np.hstack([tr.kp, tr.kd])  # tau = c - [Kp Kd] (q, q')
        self.bounds = None if tr.limit is None else (-tr.limit, tr.limit)
        self.ctrl = data.ctrl
        self.readings = np.empty(((n - 1) // self.m + 1, nv))  # the delay line, every tick

    def __call__(self, k: int, y: FloatArray) -> None:
        """Read at grid point ``k`` (a tick) and write the torque that acts from it on."""
        i = k // self.m
        tau = self.readings[i]
        np.subtract(self.c[k], self.gains @ y, out=tau)
        if self.bounds is not None:
            low, high = self.bounds
            np.minimum(np.maximum(tau, low, out=tau), high, out=tau)
        self.ctrl[:] = self.readings[max(i - self.delay, 0)]

    def applied(self, n: int) -> FloatArray:
        """(n, nv) the torque acting over [t_k, t_k+1) at each of ``n`` grid points."""
        tick = np.arange(n) // self.m
        return self.readings[np.maximum(tick - self.delay, 0)]


@dataclass(frozen=True)
class MujocoPlant:
    """The robot's URDF in MuJoCo, stepped by MuJoCo's integrator: a second engine.

    Satisfies :class:`pd_ilc.sim.plant.Plant`. With RK4 the difference to the exact trial
    falls as ``h**4`` (``h = dt / substeps``). Measured with the default 4 substeps of a
    1 ms grid against RODAS3 at rtol 1e-9 to 1e-11: max |e| agrees to 1e-9 relative and q
    to 5e-8 of max |e| on the paper arm at gains 210 and 2100 and on the UR5 at its default
    gains; one substep (h = 1 ms) is unstable on the paper arm at 2100. ``"Euler"``,
    ``"implicitfast"`` and ``"implicit"`` are first order here: MuJoCo's implicit
    integrators treat only actuator and damping forces implicitly, and the PD law enters as
    an applied force.

    Under a sampled controller (``hold = "zoh"``) the loop is open between ticks and RK4
    integrates a smooth, non-stiff segment: against pd-ilc's sampled plant (Dormand-Prince
    at rtol 1e-12) q agrees to 1e-10 of max |e| on the paper arm and 3e-11 on the UR5 at
    one substep of 1 ms, 16x closer per halving, and to the engines' round-off (about
    5e-13) at the default four. One substep, about 4x faster than four, is then enough for
    most uses.

    Not thread-safe: the control and warning callbacks are global.

    Attributes:
        robot: the robot; its URDF file (``robot.urdf_path``) is what MuJoCo compiles.
        substeps: MuJoCo steps per grid interval (timestep ``dt / substeps``).
        integrator: MuJoCo's integrator, one of :data:`INTEGRATORS`.
    """

    robot: RobotModel
    substeps: int = DEFAULT_SUBSTEPS
    integrator: str = "RK4"

    def __post_init__(self) -> None:
        check_argument(self.robot, "robot")
        object.__setattr__(self, "substeps", positive_int(self.substeps, "substeps"))
        if not isinstance(self.integrator, str):
            raise ArgumentTypeError(
                f"integrator must be one of MuJoCo's {list(INTEGRATORS)}, got "
                f"{shown(self.integrator)}",
                name="integrator",
                value=self.integrator,
                expected=f"one of {list(INTEGRATORS)}",
            )
        if self.integrator not in INTEGRATORS:
            raise ConfigError(
                f"integrator must be one of MuJoCo's {list(INTEGRATORS)}, got {self.integrator!r}",
                name="integrator",
                value=self.integrator,
            )
        if self.robot.urdf_path is None:
            mujoco_urdf(self.robot)  # raises, naming the fix

    @cached_property
    def compiled(self) -> CompiledRobot:
        """The compiled and checked model (built on first use, once per plant)."""
        return compile_robot(self.robot)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("compiled", None)  # rebuilt where it is unpickled
        return state

    def run(
        self,
        grid: FloatArray,
        trials: Sequence[PreparedTrial],
        settings: object = None,
        threads: int = 1,
    ) -> list[TrialResult | DivergenceError]:
        """Run the trials one after the other in MuJoCo.

        Args:
            grid: (n_steps,) uniform output grid [s].
            trials: the trials' prepared inputs (on ``grid``).
            settings: ignored (pd-ilc's integrator settings; MuJoCo steps with its own).
            threads: ignored (the control callback is global to the process).

        Returns:
            One outcome per trial: the recorded trial (``max_error_ratio`` 0.0: MuJoCo has
            no error estimate), or the :class:`~pd_ilc.errors.DivergenceError` that stopped
            it; the others go on.

        Raises:
            ConfigError: the grid is not uniform, or a trial's sampled controller has a
                period that is not a whole multiple of its step.
            MissingDependencyError: mujoco is not installed.
            RobotModelError: the URDF does not compile or does not match the robot.
        """
        mujoco = import_mujoco()
        grid = check_grid(grid)
        steps = np.diff(grid)
        dt = float(steps.mean())
        if float(np.abs(steps - dt).max()) > UNIFORM_RTOL * dt:
            raise ConfigError(
                f"the MuJoCo plant steps a uniform grid (dt / substeps per step), but the grid's "
                f"steps range from {steps.min():.6g} to {steps.max():.6g} s; use a uniform "
                "grid (time_grid(duration, dt))",
                name="grid",
                value=grid,
            )
        for tr in trials:
            if tr.controller is not None:
                tr.controller.check_grid(dt)  # refused before any trial runs
        compiled = self.compiled
        compiled.model.opt.timestep = dt / self.substeps
        compiled.model.opt.integrator = int(
            getattr(mujoco.mjtIntegrator, INTEGRATORS[self.integrator])
        )
        data = mujoco.MjData(compiled.model)
        said: list[str] = []  # MuJoCo's warnings, kept for the divergence they explain
        previous = mujoco.get_mjcb_control(), mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(said.append)
        try:
            with np.errstate(all="ignore"):  # a run-away trial is reported, not warned about
                return [self._run_one(mujoco, data, grid, dt, tr, said) for tr in trials]
        finally:
            mujoco.set_mjcb_control(previous[0])
            mujoco.set_mju_user_warning(previous[1])

    def _run_one(
        self,
        mujoco: Any,
        data: Any,
        grid: FloatArray,
        dt: float,
        tr: PreparedTrial,
        said: list[str],
    ) -> TrialResult | DivergenceError:
        compiled, s = self.compiled, self.substeps
        model = compiled.model
        nv, n = self.robot.nv, grid.size
        mujoco.mj_resetData(model, data)
        said.clear()
        data.time = float(grid[0])
        data.qpos[compiled.qpos] = tr.y0[:nv]
        data.qvel[compiled.dof] = tr.y0[nv:]
        half = dt / (2 * s)
        held = tr.controller is not None
        if held:  # the motors saturate as the controller does (the reading is clipped too)
            model.actuator_ctrllimited[:] = tr.limit is not None
            if tr.limit is not None:
                model.actuator_ctrlrange[:] = np.column_stack([-tr.limit, tr.limit])
        control = _Control(tr, compiled, data, float(grid[0]), half, held=held)
        mujoco.set_mjcb_control(control.callback)
        states = np.empty((n, 2 * nv))
        states[0] = tr.y0
        tick = _Ticks(tr, data, dt) if held else None
        every = tick.m if tick is not None else 0
        qpos, qvel = data.qpos, data.qvel
        qsel, dsel = compiled.qpos, compiled.dof
        identity, join = compiled.identity, np.concatenate
        sane = divergence.SANE_RANGE
        warnings = [(w, int(getattr(mujoco.mjtWarning, w))) for w in _WARNINGS]
        step = mujoco.mj_step
        for k0 in range(0, n - 1, _BLOCK):
            k1 = min(k0 + _BLOCK, n - 1)
            if control.callback is not None:
                j = np.arange(2 * s * k0, 2 * s * k1 + 1)
                c, ta = tr.forcing.exogenous(grid[0] + j * half)
                control.load(2 * s * k0, c, ta)
            for k in range(k0, k1):
                if every and k % every == 0:
                    tick(k, states[k])  # type: ignore[misc]
                step(model, data, s)
                if identity:
                    join((qpos, qvel), out=states[k + 1])
                else:
                    states[k + 1, :nv] = qpos[qsel]
                    states[k + 1, nv:] = qvel[dsel]
            block = states[k0 + 1 : k1 + 1]
            err = np.abs(tr.forcing.qd[k0 + 1 : k1 + 1] - block[:, :nv]).max(axis=1)
            vel = np.abs(block[:, nv:]).max(axis=1)
            ok = (err < sane.max_error) & (vel < sane.max_velocity)
            warned = [name for name, w in warnings if data.warning[w].number > 0]
            if not ok.all() or warned:
                i = int(np.argmin(ok)) if not ok.all() else k1 - k0 - 1
                why = f"{', '.join(warned)}: {said[0]}" if said else ", ".join(warned)
                return self._divergence(float(grid[k0 + 1 + i]), err[i], vel[i], why, dt)
        if tick is None:
            return trial_result(grid, tr, states, (n - 1) * s, 0.0)
        if (n - 1) % every == 0:
            tick(n - 1, states[n - 1])  # the torque that would act from the last point on
        return trial_result(grid, tr, states, (n - 1) * s, 0.0, applied=tick.applied(n))

    def _divergence(
        self, time: float, err: float, vel: float, warned: str, dt: float
    ) -> DivergenceError:
        h = dt / self.substeps
        said = f"; MuJoCo warned {warned}" if warned else ""
        return DivergenceError(
            f"the closed loop diverged in MuJoCo at t = {time:.4g} s (|e| max {err:.3g}, "
            f"|q'| max {vel:.3g}{said}) with {self.integrator} steps of {h:.3g} s: lower the "
            "gains or the schedule, check the feedforward and disturbance, or, if pd-ilc's "
            "simulator runs the same trial, take more substeps (a fixed-step explicit "
            "integrator is unstable on a stiff loop)",
            cause="control",
            time=time,
        )

    def describe(self) -> dict[str, Any]:
        """``{"engine": "mujoco", "mujoco_version", "integrator", "substeps", "robot", ...}``."""
        return {
            "engine": "mujoco",
            "mujoco_version": str(import_mujoco().__version__),
            "integrator": self.integrator,
            "substeps": self.substeps,
            "robot": self.robot.name,
            "source": self.robot.source,
        }


__all__ = ["DEFAULT_SUBSTEPS", "INTEGRATORS", "UNIFORM_RTOL", "MujocoPlant"]
