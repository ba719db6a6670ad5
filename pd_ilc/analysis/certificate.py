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

Reported per trial pair: the spectral radius of A_j (asymptotic convergence when < 1;
exact from the diagonal blocks for laws acting sample by sample, whose A_j is block lower
triangular; Lanczos for the norm-optimal and gradient laws, whose A_j is similar to a
symmetric matrix; ARPACK for the Q-filtered laws), its induced 2-norm (monotonic
convergence of ``||d||`` when < 1; Lanczos on ``A_j^T A_j`` through forward and adjoint
sweeps), a transient-growth warning when the radius is < 1 but the norm is not, the band
of frequencies where A_j's gain on sinusoids exceeds 1 (:mod:`.frequency_gain`) and, given
a recorded history, the predicted ``max |e_{j+1}|`` next to the observed one.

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

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._arguments import check_arguments
from .._validation import FloatArray
from ..errors import ConfigError, PdIlcError
from ..ilc.history import History
from ..ilc.laws import LearningLaw
from ..ilc.laws.base import previous_feedforward
from ..ilc.laws.model_based import ModelBasedLaw
from ..ilc.lifted import LiftedModel, lift_desired
from ..model.controller import JointController
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim.result import time_grid
from ._learning import _feedback, _Learning, active_samples, learning_operator
from .frequency_gain import DEFAULT_FREQUENCIES, FrequencyGain, default_frequencies, frequency_gain

if TYPE_CHECKING:
    from scipy.sparse.linalg import LinearOperator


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


def _radius_samplewise(model: LiftedModel, matrix: FloatArray) -> float:
    """Exact radius of the block lower-triangular A = I - L G (blocks k >= 1)."""
    blocks = np.eye(model.nv)[None] - matrix[None] @ model.gam1  # I - L_kk G_kk, k >= 1
    return float(np.abs(np.linalg.eigvals(blocks)).max())


def _embedding(rows: np.ndarray, n: int, nv: int) -> Callable[[np.ndarray], FloatArray]:
    """The map from a vector (rows.size nv,) to the (n, nv) signal it is on ``rows``, else 0."""

    def embed(x: np.ndarray) -> FloatArray:
        full = np.zeros((n, nv))
        full[rows] = np.asarray(x).reshape(rows.size, nv)
        return full

    return embed


def _operator(model: LiftedModel, learn: _Learning) -> tuple[LinearOperator, LinearOperator]:
    # scipy.sparse costs a quarter second to import: only when a certificate is asked for
    from scipy.sparse.linalg import LinearOperator

    """A = R - L G and A^T on the feedforward samples k = first .. N-1 (R = I or Q).

    Under a sampled controller only the samples that move the arm
    (:attr:`~pd_ilc.ilc.lifted.LiftedModel.reaching`) count, unless a Q filter mixes them.
    """
    n, nv = model.n_steps, model.nv
    rows = active_samples(model, learn)
    size = rows.size * nv
    retain = learn.retain or (lambda v: v)
    retain_adjoint = learn.retain_adjoint or (lambda v: v)

    embed = _embedding(rows, n, nv)

    def forward(x: np.ndarray) -> FloatArray:
        v = embed(x)
        return (retain(v) - learn.apply(model.apply(v)))[rows].ravel()

    def backward(x: np.ndarray) -> FloatArray:
        v = embed(x)
        return (retain_adjoint(v) - model.adjoint(learn.adjoint(v)))[rows].ravel()

    a = LinearOperator((size, size), matvec=forward, rmatvec=backward, dtype=np.float64)
    at = LinearOperator((size, size), matvec=backward, rmatvec=forward, dtype=np.float64)
    return a, at


#: Lanczos steps of the certificate (each costs a forward and an adjoint sweep per operator).
ITERATIONS = 20


def combination_norm(
    models: Sequence[LiftedModel],
    weights: Sequence[float],
    learn: _Learning,
    *,
    iterations: int = ITERATIONS,
    tol: float = 0.0,
) -> tuple[float, int]:
    """(induced 2-norm, sweeps) of ``sum_k w_k A_k`` for weights summing to zero.

    ``A_k = R - L G_k`` (one L, the plants ``models``) on the samples :func:`_operator`
    acts on: with ``sum_k w_k = 0`` the R terms cancel and the combination is
    ``-L sum_k w_k G_k`` (a second difference of A along a parameter, say). The norm is
    Lanczos' on its Gram operator, as in :func:`map_estimate`.
    """
    from scipy.sparse.linalg import LinearOperator

    model = models[0]
    n, nv = model.n_steps, model.nv
    rows = active_samples(model, learn)
    size = rows.size * nv

    embed = _embedding(rows, n, nv)

    def forward(x: np.ndarray) -> FloatArray:
        v = embed(x)
        motion = sum(w * g.apply(v) for w, g in zip(weights, models, strict=True))
        return -learn.apply(np.asarray(motion))[rows].ravel()

    def backward(x: np.ndarray) -> FloatArray:
        lv = learn.adjoint(embed(x))
        back = sum(w * g.adjoint(lv) for w, g in zip(weights, models, strict=True))
        return -np.asarray(back)[rows].ravel()

    op = LinearOperator((size, size), matvec=forward, rmatvec=backward, dtype=np.float64)
    gram, steps = _lanczos_run(lambda x: op.rmatvec(op.matvec(x)), size, iterations, tol)
    return float(np.sqrt(max(gram[-1], 0.0))), 2 * (1 + len(models)) * steps


def _lanczos(op: Callable[[FloatArray], FloatArray], size: int, steps: int) -> FloatArray:
    """Ritz values of a symmetric operator after ``steps`` Lanczos steps.

    With full re-orthogonalisation, from a fixed start; the extremes converge to the
    operator's extreme eigenvalues from inside, much faster than power iteration.
    """
    return _lanczos_run(op, size, steps)[0]


def _lanczos_run(
    op: Callable[[FloatArray], FloatArray], size: int, steps: int, tol: float = 0.0
) -> tuple[FloatArray, int]:
    """(Ritz values, steps run) of :func:`_lanczos`.

    Args:
        op: the symmetric operator.
        size: its order.
        steps: the most Lanczos steps.
        tol: stop once the top Ritz pair's residual ``|beta_i y_i|`` (a bound on the
            distance of its Ritz value to an eigenvalue) is <= ``tol`` times the value;
            0: run every step.
    """
    steps = min(steps, size)
    basis = np.zeros((steps, size))
    alpha = np.zeros(steps)
    beta = np.zeros(steps)
    x = np.random.default_rng(0).standard_normal(size)
    basis[0] = x / np.linalg.norm(x)
    m = steps
    for i in range(steps):
        w = op(basis[i])
        alpha[i] = basis[i] @ w
        w = w - basis[: i + 1].T @ (basis[: i + 1] @ w)
        w = w - basis[: i + 1].T @ (basis[: i + 1] @ w)
        if i + 1 == steps:
            break
        beta[i] = np.linalg.norm(w)
        if beta[i] <= 1e-14 * max(1.0, abs(alpha[i])):
            m = i + 1
            break
        if tol > 0.0 and i >= 1:
            ritz, vectors = _tridiagonal_eigh(alpha[: i + 1], beta[:i])
            if abs(beta[i] * vectors[-1, -1]) <= tol * abs(ritz[-1]):
                m = i + 1
                break
        basis[i + 1] = w / beta[i]
    ritz, _ = _tridiagonal_eigh(alpha[:m], beta[: m - 1])
    return ritz, m


def _tridiagonal_eigh(alpha: FloatArray, beta: FloatArray) -> tuple[FloatArray, FloatArray]:
    tri = np.diag(alpha) + np.diag(beta, 1) + np.diag(beta, -1)
    values, vectors = np.linalg.eigh(tri)
    return np.asarray(values, dtype=np.float64), np.asarray(vectors, dtype=np.float64)


def _radius_arnoldi(a: LinearOperator, iterations: int) -> tuple[float, int]:
    """(largest |eigenvalue|, sweeps) of a general A by ARPACK.

    Implicitly restarted Arnoldi with ``2 iterations`` (at least 20) Krylov vectors, from
    a fixed start; each product with A costs a forward sweep and the filter's two passes.
    """
    radius, count, _ = _arnoldi_run(a, iterations)
    return radius, count


def _arnoldi_run(
    a: LinearOperator, iterations: int, start: FloatArray | None = None
) -> tuple[float, int, FloatArray]:
    """(radius, sweeps, the eigenvector's real part) of :func:`_radius_arnoldi`.

    ``start``: the first vector (a neighbouring operator's top eigenvector), mixed with
    1 % of the fixed random one; default the random one alone.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    size = a.shape[0]
    count = [0]

    def matvec(x: np.ndarray) -> FloatArray:
        count[0] += 1
        return np.asarray(a.matvec(x), dtype=np.float64)

    op = LinearOperator(a.shape, matvec=matvec, dtype=np.float64)
    first = np.random.default_rng(0).standard_normal(size)
    if start is not None:
        first = start / np.linalg.norm(start) + 0.01 * first / np.linalg.norm(first)
    ncv = min(size - 1, max(2 * iterations, 20))
    try:
        values, vectors = eigs(op, k=1, which="LM", ncv=ncv, v0=first, tol=1e-12)
    except ArpackNoConvergence as exc:
        if not len(exc.eigenvalues):
            raise PdIlcError(
                f"ARPACK found no eigenvalue of A_j with {ncv} Krylov vectors; raise "
                f"iterations (now {iterations})"
            ) from exc
        values, vectors = exc.eigenvalues, exc.eigenvectors
    top = int(np.argmax(np.abs(values)))
    vector = np.asarray(vectors[:, top])
    # a complex pair's real and imaginary parts span its invariant plane
    guess = vector.real + vector.imag
    return float(np.abs(values[top])), 2 * count[0], np.asarray(guess, dtype=np.float64)


def map_norm_and_radius(
    model: LiftedModel, learn: _Learning, *, iterations: int = ITERATIONS, matched: bool = True
) -> tuple[float, float, int]:
    """(spectral radius, induced 2-norm, sweeps) of A = I - L G on samples 1 .. N-1.

    The norm is the square root of the largest Ritz value of ``A^T A`` after
    ``iterations`` Lanczos steps (a lower bound converging to it); the radius is exact
    (from the diagonal blocks) for a law acting sample by sample, else the extreme Ritz
    values of A made symmetric: gradient ILC's A is symmetric, norm-optimal's
    ``(G^T Q G + R)^-1 R`` is similar to the symmetric ``R^1/2 (G^T Q G + R)^-1 R^1/2``.
    With ``matched=False`` (L built from another model than ``model``'s plant, as in a
    robust certificate) A is similar to no symmetric matrix, and the radius is ARPACK's.
    """
    found = map_estimate(model, learn, iterations=iterations, matched=matched)
    return found.radius, found.norm, found.sweeps


@dataclass(frozen=True)
class MapEstimate:
    """A map's norm and radius (:func:`map_estimate`), with ARPACK's eigenvector.

    Attributes:
        radius: the spectral radius of A.
        norm: its induced 2-norm (a Lanczos lower bound).
        sweeps: forward plus adjoint sweeps spent.
        radius_vector: (size,) ARPACK's top eigenvector of A (real and imaginary parts
            added), or None where the radius came another way.
    """

    radius: float
    norm: float
    sweeps: int
    radius_vector: FloatArray | None = None


def map_estimate(
    model: LiftedModel,
    learn: _Learning,
    *,
    iterations: int = ITERATIONS,
    matched: bool = True,
    radius_start: FloatArray | None = None,
    tol: float = 0.0,
) -> MapEstimate:
    """:func:`map_norm_and_radius`, from given start vectors and with a stopping rule.

    Args:
        model: the plant's lifted model G.
        learn: the law's L.
        iterations: the most Lanczos steps (and half ARPACK's Krylov vectors).
        matched: L comes from ``model`` (see :func:`map_norm_and_radius`).
        radius_start: ARPACK's first vector (a neighbouring map's
            :attr:`MapEstimate.radius_vector`: close plants have close eigenvectors);
            default a fixed random one. The norm's Lanczos always starts from the fixed
            random vector: a neighbour's top singular vector gave lower norms there.
        tol: Lanczos stops once its top Ritz pair's residual is <= ``tol`` times the
            Ritz value (0: after ``iterations`` steps).

    Returns:
        The estimate.
    """
    a, at = _operator(model, learn)
    size = a.shape[0]
    gram, steps = _lanczos_run(lambda x: at.matvec(a.matvec(x)), size, iterations, tol)
    norm = float(np.sqrt(max(gram[-1], 0.0)))
    sweeps = 4 * steps
    vector = None
    if learn.radius is not None:
        radius = learn.radius
    elif learn.samplewise is not None:
        radius = _radius_samplewise(model, learn.samplewise)
    elif learn.retain is not None or not matched:
        radius, count, vector = _arnoldi_run(a, iterations, radius_start)
        sweeps += count
    else:
        sym = learn.symmetrizer
        scale = np.ones(size) if sym is None else np.tile(sym, size // model.nv)
        ritz = _lanczos(lambda x: scale * a.matvec(x / scale), size, iterations)
        radius = float(np.abs(ritz).max())
        sweeps += 2 * iterations
    return MapEstimate(radius, norm, sweeps, vector)


def map_frequency_gain(
    model: LiftedModel, learn: _Learning, count: int = DEFAULT_FREQUENCIES
) -> FrequencyGain:
    """A_j's gain on sinusoids per frequency (:func:`~.frequency_gain.frequency_gain`).

    Up to the Nyquist rate of the controller's ticks under a sampled controller, of the
    grid otherwise.
    """
    rows = active_samples(model, learn)
    retain = learn.retain or (lambda v: v)
    batched = learn.symmetrizer is not None  # norm-optimal: its Riccati step takes columns

    def apply_map(v: FloatArray) -> FloatArray:
        gv = model.apply(v)
        if batched:
            learned = learn.apply(gv)
        else:
            learned = np.stack([learn.apply(gv[:, :, c]) for c in range(v.shape[2])], axis=2)
        kept = np.stack([retain(v[:, :, c]) for c in range(v.shape[2])], axis=2)
        out = np.zeros_like(v)
        out[rows] = (kept - learned)[rows]
        return out

    controller = model.controller
    step = controller.period if controller is not None else float(model.t[1] - model.t[0])
    frequencies = default_frequencies(model.t, 0.5 / step, count)
    return frequency_gain(apply_map, model.t, rows, model.nv, frequencies)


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
