"""Stepping prepared trials on either backend: :func:`run_prepared`.

The C++ kernel (:mod:`pd_ilc.sim.kernel`) or the batched NumPy reference of RODAS3
(:mod:`pd_ilc.sim.stepper`), chosen by the integrator settings
(``Rodas3(backend=...)``); :mod:`pd_ilc.sim.trial` documents the methods. Trials under
the arm's sampled controller go to the kernel's sampled loop
(:func:`~pd_ilc.sim.kernel.run_native_sampled`) or its NumPy reference
(:mod:`pd_ilc.sim.sampled`), chosen the same way.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .._validation import FloatArray
from ..errors import DivergenceError
from ..model.robot import RobotModel
from .divergence import input_error
from .integrators import Integrator, Rodas3, as_integrator
from .kernel import run_native, run_native_sampled
from .prepared import PreparedTrial
from .result import TrialResult
from .sampled import run_sampled
from .stepper import run_reference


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
    together (:func:`~pd_ilc.sim.stepper.run_reference`). A member with the arm's sampled
    controller (``hold = "zoh"``) is stepped alone, by
    :func:`~pd_ilc.sim.kernel.run_native_sampled` on the native backend, by
    :func:`~pd_ilc.sim.sampled.run_sampled` on the NumPy one. A member that diverges
    stops, the others go on.

    Args:
        robot: the plant.
        grid: (n_steps,) output grid [s], the one the trials were prepared on.
        trials: the B members (:func:`~pd_ilc.sim.prepare.prepare_trial`).
        integrator: settings; default
            :func:`~pd_ilc.sim.integrators.default_integrator` () (Rodas4P2 in C++).
        num_threads: kernel threads, or threads of Pinocchio's batched ABA.

    Returns:
        One :class:`~pd_ilc.sim.result.TrialResult`, or the
        :class:`~pd_ilc.errors.DivergenceError` that ended it, per member, in order.
    """
    settings = as_integrator(integrator)
    # The members under the arm's sampled controller, each alone; the continuous members as
    # below, together.
    outcome: dict[int, TrialResult | DivergenceError] = {}
    held = [i for i, tr in enumerate(trials) if tr.controller is not None]
    if held:
        native = settings.resolved_backend() == "native"
        step = run_native_sampled if native else run_sampled
        outcome.update((i, step(robot, grid, trials[i], settings)) for i in held)
    rest = [i for i in range(len(trials)) if i not in outcome]
    if rest:
        stepped = _run_continuous(robot, grid, [trials[i] for i in rest], settings, num_threads)
        outcome.update(zip(rest, stepped, strict=True))
    return [_blamed(outcome[i], tr, grid, robot) for i, tr in enumerate(trials)]


def _run_continuous(
    robot: RobotModel,
    grid: FloatArray,
    trials: list[PreparedTrial],
    settings: Integrator,
    num_threads: int,
) -> list[TrialResult | DivergenceError]:
    """The members under the continuous PD, through the chosen backend."""
    if settings.resolved_backend() == "native":
        # Each member alone through the kernel (which releases the GIL while it steps).
        threads = min(max(1, int(num_threads)), len(trials))
        if threads == 1:
            return [run_native(robot, grid, tr, settings) for tr in trials]
        with ThreadPoolExecutor(max_workers=threads) as pool:
            return list(pool.map(lambda tr: run_native(robot, grid, tr, settings), trials))
    assert isinstance(settings, Rodas3)  # the NumPy reference is RODAS3 (Dopri5 is native)
    return run_reference(robot, grid, trials, settings, num_threads)


def _blamed(
    outcome: TrialResult | DivergenceError, tr: PreparedTrial, grid: FloatArray, robot: RobotModel
) -> TrialResult | DivergenceError:
    """Which of control, integrator or input failed: an implausible disturbance is the input's."""
    if not isinstance(outcome, DivergenceError):
        return outcome
    effort = np.asarray(robot.model.effortLimit, dtype=np.float64)
    return input_error(outcome, tr.forcing.ta, grid, effort, robot.joint_names)


__all__ = ["run_prepared"]
