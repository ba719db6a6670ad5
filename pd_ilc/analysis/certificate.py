"""A convergence certificate for any learning law whose update is linear in the error.

Such a law replays ``u_{j+1} = u_j + L_j e_j`` (e = (e, e') per sample): the PD-ILC laws
(``L_j = [Kp_j, Kd_j]`` per sample: the torque of trial j is replayed), P- and D-type ILC
(``[L, 0]``, ``[0, L]``), norm-optimal ILC (``L = (G^T Q G + R)^-1 G^T Q``) and gradient
ILC with a fixed step (``L = gamma G^T Q``). Linearised along qd (:mod:`pd_ilc.ilc.lifted`),
trial j's error is ``e_j = G_j d_j`` with ``d_j = u* - u_j`` the feedforward still missing
(u*, the torque of perfect tracking, does not depend on the feedback gains), hence

    d_{j+1} = A_j d_j,   A_j = I - L_j G_j                     (the certified map)
    e_{j+1} = T_j e_j,   T_j = I - G_{j+1} (K_{j+1} - K_j + L_j)  (the prediction)

to first order; ``K`` is the feedback [Kp, Kd] per sample. The Q-filtered laws replay
``u_{j+1} = Q [u_j + K_j e_j]`` with Q the zero-phase filter (linear, transposed exactly by
:meth:`~pd_ilc.ilc.laws.qfilter.QFilteredPDLaw.filter_transpose`), hence

    d_{j+1} = Q (I - K_j G_j) d_j + (I - Q) u*                  (A_j = Q (I - K_j G_j))
    e_{j+1} = T_j e_j + G_{j+1} (I - Q) u_j,  T_j = I - G_{j+1} (K_{j+1} - K_j + Q K_j)

affine also with fixed gains: the filter keeps part of u* (its high frequencies) from being
learned; the term ``G_{j+1} (I - Q) u_j`` is reported as ``filter_norm``. Where the gains switch
(``K_{j+1} != K_j``) the error map seen from e_j is affine, not linear, in e_j: the
part ``-G_{j+1} (K_{j+1} - K_j) e_j`` (the response of the new loop to the old
feedforward) is reported as ``switch_norm``. The map A_j acts on the feedforward samples
k = 1 .. N-1: the sample at t = 0 is left out, because no law corrects it (e_0 = 0 by the
initial state) and it acts on the error only through the first interval; under a Q filter,
which does correct it, A_j acts on all N samples.

Reported per trial pair: the spectral radius of A_j (asymptotic convergence when < 1; exact
from the diagonal blocks for laws acting sample by sample, whose A_j is block lower
triangular; Lanczos for the norm-optimal and gradient laws, whose A_j is similar to a
symmetric matrix; ARPACK for the Q-filtered laws), its induced 2-norm (monotonic
convergence of ``||d||`` when < 1; Lanczos on ``A_j^T A_j`` through forward and adjoint
sweeps; both in :mod:`.map_norm`), a transient-growth warning when the radius is < 1 but
the norm is not, the band of frequencies where A_j's gain on sinusoids exceeds 1
(:mod:`.frequency_gain`) and, given a recorded history, the predicted ``max |e_{j+1}|``
next to the observed one.

Under a sampled joint controller (``controller`` with ``hold = "zoh"``) every lifted model
is that of the sampled loop (:mod:`pd_ilc.ilc._lifted_sampled`), and A_j acts on the
feedforward samples that move the arm. A law that replays the recorded torque then
replays ``S (u_j + K_j e_j)``, with S the shift of the torque recorded where it acts,
``delay`` ticks after its reading (:mod:`._learning`): ``A_j = S (I - K_j G_j)``, under a
Q filter ``Q S (I - K_j G_j)``. G being strictly causal under a hold, the unfiltered map
is block triangular with the blocks of S on its diagonal: radius 1, whatever the delay (a
tick's replayed sample is updated from a reading its own torque has not reached). The
lifted map then does not converge asymptotically; the norm and the band where the gain
exceeds 1 say what the next trials do.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._arguments import check_arguments
from .._validation import FloatArray
from ..errors import ConfigError
from ..ilc.history import History
from ..ilc.laws import LearningLaw
from ..ilc.laws.base import previous_feedforward
from ..ilc.laws.model_based import ModelBasedLaw
from ..ilc.lifted import LiftedModel, lift_desired
from ..model.controller import JointController
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim.result import time_grid
from ._learning import _feedback, _Learning, learning_operator
from .frequency_gain import DEFAULT_FREQUENCIES, FrequencyGain
from .map_norm import ITERATIONS, map_frequency_gain, map_norm_and_radius

if TYPE_CHECKING:
    pass


@dataclass(frozen=True)
class PairCertificate:
    """The certificate of one trial pair j -> j+1.

    Attributes:
        trial: j.
        beta: the gain scale of trial j; beta_next of trial j+1.
        beta_next: the gain scale of trial j+1.
        spectral_radius: of A_j (< 1: the feedforward converges asymptotically).
        norm: induced 2-norm of A_j (< 1: it converges monotonically).
        monotonic: norm < 1.
        transient_growth: spectral_radius < 1 <= norm.
        products: forward plus adjoint sweeps spent on the norm (and radius).
        predicted: predicted max |e_{j+1}| [rad] from the recorded e_j, or None.
        observed: recorded max |e_{j+1}| [rad], or None.
        switch_norm: max |G_{j+1} (K_{j+1} - K_j) e_j| [rad], the part of the prediction
            due to the gain switch (0 with fixed gains), or None.
        filter_norm: max |G_{j+1} (I - Q) u_j| [rad], the part of the prediction due to a
            Q filter's affine term (what it keeps from being learned), or None (no filter).
        growth_band: [f_lo, f_hi] [Hz], the lowest and highest frequency where A_j's gain
            on sinusoids exceeds 1 (:mod:`.frequency_gain`), or None (nowhere).
        peak_frequency: the frequency of A_j's largest gain on sinusoids [Hz].
        peak_gain: that gain.
    """

    trial: int
    beta: float
    beta_next: float
    spectral_radius: float
    norm: float
    monotonic: bool
    transient_growth: bool
    products: int
    predicted: float | None = None
    observed: float | None = None
    switch_norm: float | None = None
    filter_norm: float | None = None
    growth_band: tuple[float, float] | None = None
    peak_frequency: float | None = None
    peak_gain: float | None = None


@dataclass(frozen=True)
class Certificate:
    """The certificate of a law over a run's trial pairs.

    Attributes:
        law: the law's name.
        n_steps: grid samples N of a trial.
        pairs: one :class:`PairCertificate` per pair j -> j+1.
        warnings: plain-language findings (transient growth, no asymptotic convergence).
    """

    law: str
    n_steps: int
    pairs: tuple[PairCertificate, ...]
    warnings: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        """JSON-able form."""
        return {
            "law": self.law,
            "n_steps": self.n_steps,
            "pairs": [vars(p) for p in self.pairs],
            "warnings": list(self.warnings),
        }


def predict_next_error(
    model_next: LiftedModel,
    learn: _Learning,
    gain_step: FloatArray,
    error: FloatArray,
    offset: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """T_j e_j and the switch part G_{j+1} (K_{j+1} - K_j) e_j, each (N, 2 nv).

    ``offset`` (N, nv): a feedforward change not linear in e_j (a Q filter's
    ``(Q - I) u_j``), added to the prediction.
    """
    switch = model_next.apply(error @ gain_step.T)
    change = learn.apply(error) if offset is None else learn.apply(error) + offset
    return error - switch - model_next.apply(change), switch


def certify(
    robot: RobotModel,
    trajectory: Trajectory,
    law: LearningLaw,
    *,
    n_trials: int,
    duration: float,
    dt: float,
    history: History | None = None,
    iterations: int = ITERATIONS,
    controller: JointController | None = None,
    frequencies: int = DEFAULT_FREQUENCIES,
) -> Certificate:
    """Certify ``law`` over trial pairs j -> j+1, j = 0 .. n_trials - 2, along qd.

    Args:
        robot: the model of the arm.
        trajectory: qd(t).
        law: a law whose update is linear in the error (see the module).
        n_trials: trials of the run (>= 2).
        duration: trial length [s].
        dt: grid step [s].
        history: a recorded run of ``law``: adds the predicted and observed next-trial
            errors.
        iterations: Lanczos steps per operator (see :func:`map_norm_and_radius`).
        controller: the arm's joint controller: with ``hold = "zoh"`` the certificate is
            of the sampled loop's lifted model (:func:`~pd_ilc.ilc.lifted.lift_desired`
            with it); None: the continuous PD.
        frequencies: frequencies of each map's gain on sinusoids (the growth band).

    Returns:
        The certificate.

    Raises:
        ConfigError: the law is not linear in the error, or n_trials < 2.
    """
    check_arguments(
        robot=robot, trajectory=trajectory, law=law, n_trials=n_trials, duration=duration, dt=dt
    )
    if n_trials < 2:
        raise ConfigError(
            f"a certificate needs at least 2 trials (one pair), got {n_trials}",
            name="n_trials",
            value=n_trials,
        )
    nv = robot.nv
    law.check(n_trials, nv)
    t = time_grid(duration, dt)
    models: dict[tuple[float, ...], LiftedModel] = {}

    def model_of(j: int) -> LiftedModel:
        g = law.gains(j, nv)
        key = tuple(np.concatenate([g.kp.ravel(), g.kd.ravel()]))
        if key not in models:
            models[key] = lift_desired(
                robot, trajectory, t, kp=g.kp, kd=g.kd, controller=controller
            )
        return models[key]

    spectra: dict[tuple[float, ...], FrequencyGain] = {}

    def spectrum_of(j: int, model: LiftedModel, learn: _Learning) -> FrequencyGain:
        g = law.gains(j, nv)
        key = tuple(np.concatenate([g.kp.ravel(), g.kd.ravel()]))
        if key not in spectra:
            spectra[key] = map_frequency_gain(model, learn, frequencies)
        return spectra[key]

    pairs: list[PairCertificate] = []
    warnings: list[str] = []
    for j in range(n_trials - 1):
        model_j, model_next = model_of(j), model_of(j + 1)
        learn = learning_operator(law, j, model_j, nv)
        radius, norm, products = map_norm_and_radius(model_j, learn, iterations=iterations)
        predicted = observed = switch_norm = filter_norm = None
        if history is not None and j + 1 < len(history.trials):
            rec, nxt = history.trials[j], history.trials[j + 1]
            err = np.concatenate([rec.result.e, rec.result.de], axis=1)
            step = _feedback(law, j + 1, nv) - _feedback(law, j, nv)
            offset = None
            if learn.retain is not None:  # (Q - I) u_j
                g = law.gains(j, nv)
                u_j = previous_feedforward(rec.result, g, t.size, nv)
                offset = learn.retain(u_j) - u_j
                filter_norm = float(np.abs(model_next.apply(offset)[:, :nv]).max())
            pred, switch = predict_next_error(model_next, learn, step, err, offset)
            predicted = float(np.abs(pred[:, :nv]).max())
            observed = float(np.abs(nxt.result.e).max())
            switch_norm = float(np.abs(switch[:, :nv]).max())
        spectrum = spectrum_of(j, model_j, learn)
        pair = PairCertificate(
            trial=j,
            beta=law.gains(j, nv).beta,
            beta_next=law.gains(j + 1, nv).beta,
            spectral_radius=radius,
            norm=norm,
            monotonic=norm < 1.0,
            transient_growth=radius < 1.0 <= norm,
            products=products,
            predicted=predicted,
            observed=observed,
            switch_norm=switch_norm,
            filter_norm=filter_norm,
            growth_band=spectrum.band,
            peak_frequency=spectrum.peak[0],
            peak_gain=spectrum.peak[1],
        )
        pairs.append(pair)
        if pair.transient_growth:
            warnings.append(
                f"trial {j} -> {j + 1}: spectral radius {radius:.4g} < 1 but norm {norm:.4g} "
                ">= 1: it converges asymptotically, with transient growth possible"
            )
        elif radius >= 1.0 and learn.radius == 1.0:
            warnings.append(
                f"trial {j} -> {j + 1}: spectral radius 1, the hold's (each tick's replayed "
                "sample is updated from a reading its own torque has not reached): no "
                "asymptotic convergence of the lifted model; its norm and its gain on "
                "sinusoids say what the next trials do"
            )
        elif radius >= 1.0:
            warnings.append(
                f"trial {j} -> {j + 1}: spectral radius {radius:.4g} >= 1: no asymptotic "
                "convergence of the lifted model"
            )
        if spectrum.band is not None:
            lo, hi = spectrum.band
            warnings.append(
                f"trial {j} -> {j + 1}: the map's gain on sinusoids exceeds 1 from {lo:.3g} "
                f"to {hi:.3g} Hz (peak {spectrum.peak[1]:.4g} at {spectrum.peak[0]:.3g} Hz): "
                f"the missing feedforward grows there; a Q filter with a cut-off below "
                f"{lo:.3g} Hz stops it"
            )
    warnings.extend(_limits_warning(law))
    return Certificate(
        law=law.name, n_steps=int(t.size), pairs=tuple(pairs), warnings=tuple(warnings)
    )


def _limits_warning(law: LearningLaw) -> list[str]:
    """What the certificate leaves out where the law keeps a torque limit."""
    if not isinstance(law, ModelBasedLaw) or law.torque_limit is None:
        return []
    how = getattr(law, "mode", None) or "clip"
    kept = "constrained QP" if how == "hard" else "clipped"
    return [
        f"the law keeps a torque limit ({how!r}): this certifies its linear update, valid "
        f"while no limit is active; a trial whose {kept} update has an active limit is not "
        "linear in the error and is not covered (its history records the active "
        "constraints per joint)"
    ]
