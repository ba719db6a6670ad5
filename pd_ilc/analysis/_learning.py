"""The update of a linear law, L_j, as the certificate uses it: :func:`learning_operator`.

A law replays ``u_{j+1} = R u_j + L_j e_j``; :class:`_Learning` holds L_j and its transpose
(R = I, or a Q filter, or under a sampled controller the shift of the replayed torque)
for :mod:`.certificate`, and :func:`active_samples` the feedforward samples the map
``A_j = R - L_j G_j`` acts on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import FloatArray, IndexArray, as_gain_matrix
from ..errors import ConfigError
from ..ilc.laws import (
    DTypeLaw,
    FixedPDLaw,
    GradientLaw,
    LearningLaw,
    NormOptimalLaw,
    PTypeLaw,
    QFilteredPDLaw,
    SwitchedPDLaw,
)
from ..ilc.laws.base import tick_rows
from ..ilc.laws.norm_optimal_factor import NormOptimalFactor, factor_norm_optimal
from ..ilc.lifted import LiftedModel

_LINEAR_LAWS = (
    "switched, fixed, q-filtered, q-switched, p-type, d-type, norm-optimal, gradient (fixed gamma)"
)


@dataclass(frozen=True)
class _Learning:
    """L_j: the law's update u_{j+1} - u_j from e_j, with its transpose.

    With ``retain`` (a Q filter) the update is ``u_{j+1} = R u_j + L e_j`` and the map
    ``A = R - L G``, on all samples; without it R = I and A acts on samples 1 .. N-1.
    """

    apply: Callable[[FloatArray], FloatArray]  # (N, 2 nv) -> (N, nv)
    adjoint: Callable[[FloatArray], FloatArray]  # (N, nv) -> (N, 2 nv)
    samplewise: FloatArray | None  # (nv, 2 nv) per sample, when L acts sample by sample
    symmetrizer: FloatArray | None = None  # (nv,) D with D A D^-1 symmetric, per sample
    retain: Callable[[FloatArray], FloatArray] | None = None  # R: (N, nv) -> (N, nv)
    retain_adjoint: Callable[[FloatArray], FloatArray] | None = None  # R^T
    filtered: bool = False  # R holds a Q filter, which also corrects sample 0
    radius: float | None = None  # the exact spectral radius, when the structure gives it

    @property
    def first(self) -> int:
        """The first feedforward sample the map acts on."""
        return 0 if self.filtered else 1


def _samplewise(matrix: FloatArray) -> _Learning:
    return _Learning(apply=lambda e: e @ matrix.T, adjoint=lambda v: v @ matrix, samplewise=matrix)


def _feedback(law: LearningLaw, trial: int, nv: int) -> FloatArray:
    g = law.gains(trial, nv)
    return np.concatenate([g.kp, g.kd], axis=1)


def _replay_shift(model: LiftedModel) -> IndexArray | None:
    """(N,) the row of trial j's errors and feedforward that sample k of trial j+1 replays.

    Under a sampled controller a law that replays the recorded torque replays each tick's
    torque where it was read (:func:`pd_ilc.ilc.laws.base.replay_previous_torque`): sample
    k of trial j+1 is ``u_j + K e_j`` at the row its tick was read, held between ticks and
    over the last ``delay`` ticks: ``S (u_j + K e_j)``, S this hold. None for the
    continuous PD, or a sampled loop without delay on a grid of its ticks (S = I).
    """
    controller = model.controller
    if controller is None:
        return None
    m = controller.check_grid(float(model.t[1] - model.t[0]))
    if m == 1 and controller.delay == 0:
        return None
    rows = tick_rows(controller, model.t, model.n_steps)
    return None if rows is None else np.asarray(rows[0], dtype=np.intp)


def _shift_transpose(source: IndexArray) -> Callable[[FloatArray], FloatArray]:
    """S^T of the replay shift ``(S v)[k] = v[source[k]]``."""

    def transpose(v: FloatArray) -> FloatArray:
        out = np.zeros_like(v)
        np.add.at(out, source, v)
        return out

    return transpose


def _shifted(source: IndexArray, matrix: FloatArray) -> _Learning:
    """A torque-replaying law under a sampled loop: R = S, L = S K (see _replay_shift).

    G is strictly causal under a hold (a tick's torque moves the arm from the next grid
    point on, ``delay`` ticks later), so on the samples after t = 0 A = S (I - K G) is
    block lower triangular with the blocks of S on its diagonal: 1 on each tick's sample
    read within the trial, 0 elsewhere (radius 1, whatever the delay); its norm and its
    gain on sinusoids say how it behaves over a few trials.
    """
    shift_t = _shift_transpose(source)

    return _Learning(
        apply=lambda e: (e @ matrix.T)[source],
        adjoint=lambda v: shift_t(v) @ matrix,
        samplewise=None,
        retain=lambda u: u[source],
        retain_adjoint=shift_t,
        radius=1.0,
    )


def learning_operator(law: LearningLaw, trial: int, model: LiftedModel, nv: int) -> _Learning:
    """L_j of a law linear in the error (``model``: the G the law itself learns from).

    Raises:
        ConfigError: the law's update is not linear in the error (the message lists the
            laws that are).
    """
    source = _replay_shift(model)
    if isinstance(law, SwitchedPDLaw | FixedPDLaw):
        gain = _feedback(law, trial, nv)
        if source is None:
            return _samplewise(gain)
        return _shifted(source, gain)
    if isinstance(law, QFilteredPDLaw):
        gain, dt = _feedback(law, trial, nv), float(model.t[1] - model.t[0])
        if source is None:
            return _Learning(
                apply=lambda e: law.filter(e @ gain.T, dt),
                adjoint=lambda v: law.filter_transpose(v, dt) @ gain,
                samplewise=None,
                retain=lambda u: law.filter(u, dt),
                retain_adjoint=lambda u: law.filter_transpose(u, dt),
                filtered=True,
            )
        back = _shift_transpose(source)  # Q S (u_j + K e_j): the filter of the shifted replay
        return _Learning(
            apply=lambda e: law.filter((e @ gain.T)[source], dt),
            adjoint=lambda v: back(law.filter_transpose(v, dt)) @ gain,
            samplewise=None,
            retain=lambda u: law.filter(u[source], dt),
            retain_adjoint=lambda u: back(law.filter_transpose(u, dt)),
            filtered=True,
        )
    if isinstance(law, PTypeLaw | DTypeLaw):
        gain = as_gain_matrix(law.learning_gain, nv, "learning_gain")
        zero = np.zeros((nv, nv))
        blocks = [gain, zero] if isinstance(law, PTypeLaw) else [zero, gain]
        return _samplewise(np.concatenate(blocks, axis=1))
    if isinstance(law, NormOptimalLaw):
        q, r = law.q_diag(nv), np.broadcast_to(np.asarray(law.r, dtype=float), (nv,))
        zeros = np.zeros((model.n_steps, 2 * nv))
        # the model stays: its Riccati recursion is run once, on the first product, and
        # each product is then two linear sweeps (ilc.laws.norm_optimal_factor)
        factor: list[NormOptimalFactor] = []

        def step(e: FloatArray, rhs: FloatArray | None = None) -> FloatArray:
            if not factor:
                factor.append(factor_norm_optimal(model, q, r))
            return factor[0].solve(e, rhs)

        return _Learning(
            apply=step,
            # L^T v = Q G (G^T Q G + R)^-1 v
            adjoint=lambda v: q * model.apply(step(zeros, v)),
            samplewise=None,
            symmetrizer=np.sqrt(r),
        )
    if isinstance(law, GradientLaw) and not isinstance(law.gamma, str):
        q, gamma = law.q_diag(nv), float(law.gamma)
        return _Learning(
            apply=lambda e: gamma * model.adjoint(q * e),
            adjoint=lambda v: gamma * q * model.apply(v),
            samplewise=None,
        )
    name = getattr(law, "name", type(law).__name__)
    hint = (
        "; give it a fixed gamma (its exact line search depends on the error nonlinearly)"
        if isinstance(law, GradientLaw)
        else ""
    )
    raise ConfigError(
        f"law {name!r} ({type(law).__name__}) does not update its feedforward linearly in "
        f"the error (u_j+1 = u_j + L e_j), so it has no certificate{hint}; certified laws: "
        f"{_LINEAR_LAWS}",
        name="law",
        value=name,
    )


def active_samples(model: LiftedModel, learn: _Learning) -> IndexArray:
    """The feedforward samples A_j acts on: from ``learn.first``, those that move the arm.

    Every sample for the continuous PD (from the first); under a sampled controller the
    tick samples whose torque acts within the trial, or every sample under a Q filter
    (which mixes them).
    """
    mask = np.ones(model.n_steps, dtype=bool) if learn.filtered else model.reaching.copy()
    mask[: learn.first] = False
    return np.flatnonzero(mask)
