"""Simulations of a sampled arm whose gains fail the stability check: a warning, once per run.

A session refuses a command whose sampled loop fails the frozen-time check
(:func:`pd_ilc.analysis.sampled_stability.check_trial_gains`): a real arm would run away. A
simulation of the same loop is legitimate research (how fast does it grow, does the
learning recover), so :func:`warn_unstable_runs` lets it run and warns once per run, at its
first trial that fails, with the facts the session's refusal names (the trial, beta, the
mode that grows, the largest stable beta). Runs without a ``hold = "zoh"`` controller are
not checked.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

from ..analysis.sampled_stability import (
    SampledLoop,
    UnstableGainsWarning,
    check_trial_gains,
    sampled_loop,
)
from ..config.run_spec import RunSpec
from ..errors import UnstableGainsError


def first_unstable_trial(spec: RunSpec, loop: SampledLoop) -> UnstableGainsError | None:
    """The check's refusal of the run's first trial whose gains fail it, or None."""
    nv = spec.robot.nv
    for j in range(spec.settings.n_trials):
        gains = spec.law.gains(j, nv)
        try:
            check_trial_gains(
                loop,
                gains.kp,
                gains.kd,
                trial=j,
                beta=gains.beta,
                joint_names=spec.robot.joint_names,
            )
        except UnstableGainsError as exc:
            return exc
    return None


def warn_unstable_runs(specs: Sequence[RunSpec]) -> None:
    """Warn (:class:`UnstableGainsWarning`) once per sampled run whose gains fail the check.

    One :func:`~pd_ilc.analysis.sampled_stability.sampled_loop` per arm, motion, controller
    and duration serves every run on it (a comparison's laws, a sweep's points).
    """
    loops: dict[tuple[int, int, object, float], SampledLoop] = {}
    for spec in specs:
        controller = spec.settings.controller
        if controller is None or not controller.sampled:
            continue
        key = (id(spec.robot), id(spec.trajectory), controller, spec.settings.duration)
        if key not in loops:
            loops[key] = sampled_loop(
                spec.robot, spec.trajectory, controller, spec.settings.duration
            )
        failed = first_unstable_trial(spec, loops[key])
        if failed is not None:
            warnings.warn(
                f"run {spec.name!r}: {failed}. The simulation runs it all the same (a "
                "session would refuse the command)",
                UnstableGainsWarning,
                stacklevel=3,
            )


__all__ = ["first_unstable_trial", "warn_unstable_runs"]
