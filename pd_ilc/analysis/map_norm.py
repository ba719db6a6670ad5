"""The numbers of a trial-to-trial map A = R - L G given by its sweeps: norm, radius, gain.

A map of :mod:`.certificate` is never formed: it is applied through the lifted model's
forward and adjoint sweeps (:class:`~pd_ilc.ilc.lifted.LiftedModel`) and the law's L
(:mod:`._learning`). Here:

- its induced 2-norm, by Lanczos on ``A^T A`` (a lower bound converging to it; stopped early
  once the top Ritz pair has converged, where asked), and that of a combination
  ``sum_k w_k A_k`` of maps with one L (:func:`combination_norm`: a second difference along
  a parameter, for the robust certificate's bound);
- its spectral radius: exact from the diagonal blocks for a law acting sample by sample
  (A block lower triangular), from the structure where it gives it (the hold's radius 1),
  by Lanczos on the symmetrised map for norm-optimal ILC, else by ARPACK
  (:func:`map_estimate`, :func:`map_norm_and_radius`);
- its gain on sinusoids per frequency (:func:`map_frequency_gain`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._validation import FloatArray
from ..errors import PdIlcError
from ..ilc.lifted import LiftedModel
from ._learning import _Learning, active_samples
from .frequency_gain import DEFAULT_FREQUENCIES, FrequencyGain, default_frequencies, frequency_gain

if TYPE_CHECKING:
    from scipy.sparse.linalg import LinearOperator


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
    """A = R - L G and A^T on the feedforward samples k = first .. N-1 (R = I or Q).

    Under a sampled controller only the samples that move the arm
    (:attr:`~pd_ilc.ilc.lifted.LiftedModel.reaching`) count, unless a Q filter mixes them.
    """
    # scipy.sparse costs a quarter second to import: only when a certificate is asked for
    from scipy.sparse.linalg import LinearOperator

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
