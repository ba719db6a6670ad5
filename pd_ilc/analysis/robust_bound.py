"""A bound on a robust certificate's norm between its grid points, from the curvature.

On a cell of the parameter grid (a box with vertices theta_v, widths h_i) the multilinear
interpolant of A(theta) = R - L G(theta) is a convex combination of the vertex maps, so its
norm is at most ``max_v ||A(theta_v)||``; the interpolant misses A by at most
``sum_i h_i^2 / 8 sup ||d^2 A / d theta_i^2||`` (linear interpolation along each parameter
in turn, each a convex combination). Hence

    sup_cell ||A(theta)|| <= max_v ||A(theta_v)|| + sum_i h_i^2 / 8 kappa_i,

with ``kappa_i`` the curvature of A along parameter i. It is estimated on the grid, from
the second differences along i of three evaluated points a < m < b with m midway
(``delta = (b - a) / 2``):

    kappa_i ~ max ||A(a) - 2 A(m) + A(b)|| / delta^2,
    A(a) - 2 A(m) + A(b) = -L (G(a) - 2 G(m) + G(b))

(R cancels, a Q filter's factor stays inside L), each norm by Lanczos on that operator
(:func:`~.certificate.combination_norm`). A second difference is an average of the second
derivative, not its supremum: ``kappa_i`` is an estimate of the curvature, not a proof,
and the result is labelled :data:`CURVATURE`. Along a parameter with fewer than 3 values
there is no second difference, and the certificate stays ``"grid only"``.

The cells are those of the largest tensor grid whose every vertex was evaluated for every
trial pair: every evaluated point for a law with one pair (a refinement's points then
split the cells next to the worst point, in one parameter), the first grid otherwise.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import FloatArray
from ..ilc.lifted import LiftedModel
from .map_norm import combination_norm

#: The label of a bound from the estimated curvature (see the module).
CURVATURE = "curvature estimate"


@dataclass(frozen=True)
class CurvatureBound:
    """The bound between grid points (see the module).

    Attributes:
        norm: ``max over cells of (max_v ||A(theta_v)|| + sum_i h_i^2 / 8 kappa_i)``.
        curvature: kappa_i per parameter (the largest over the trial pairs) [1/unit^2].
        cell: the vertices' lowest values of the cell attaining the bound.
        widths: that cell's widths h_i [unit].
        sweeps: forward plus adjoint sweeps spent on the second differences.
    """

    norm: float
    curvature: tuple[float, ...]
    cell: tuple[float, ...]
    widths: tuple[float, ...]
    sweeps: int


def _tensor_grid(points: Sequence[tuple[float, ...]]) -> list[list[float]] | None:
    """The values per axis, when ``points`` fill their tensor grid (else None)."""
    dims = len(points[0])
    axes = [sorted({p[i] for p in points}) for i in range(dims)]
    have = set(points)
    if any(combo not in have for combo in itertools.product(*axes)):
        return None
    return axes


def _triples(
    points: Sequence[tuple[float, ...]], axis: int, span: float
) -> list[tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]]:
    """Consecutive evaluated (a, m, b) along ``axis``, the others held, with m midway."""
    lines: dict[tuple[float, ...], list[tuple[float, ...]]] = {}
    for p in points:
        lines.setdefault(p[:axis] + p[axis + 1 :], []).append(p)
    out = []
    for line in lines.values():
        line.sort(key=lambda p: p[axis])
        for a, m, b in zip(line, line[1:], line[2:], strict=False):
            if abs(m[axis] - 0.5 * (a[axis] + b[axis])) <= 1e-12 * span:
                out.append((a, m, b))
    return out


def curvature_bound(
    points: Sequence[Any],
    first_grid: Sequence[tuple[float, ...]],
    keys: Sequence[tuple[float, ...]],
    spans: Sequence[float],
    model_of: Callable[[tuple[float, ...], tuple[float, ...]], LiftedModel],
    learning_of: Callable[[tuple[float, ...], LiftedModel], Any],
    *,
    iterations: int,
    tol: float,
) -> CurvatureBound | None:
    """The bound of the module over the evaluated points, or None (an axis has < 3 values).

    Args:
        points: the evaluated :class:`~.robust.RobustPoint` s.
        first_grid: the values of the first grid's points (every pair evaluated there).
        keys: the trial pairs (their gain keys).
        spans: each parameter's range width [unit].
        model_of: the plant's lifted model at values, for a pair.
        learning_of: the pair's L.
        iterations: the most Lanczos steps per second difference.
        tol: Lanczos' stopping rule (:func:`~.map_norm.map_estimate`).
    """
    norms = {p.values: p.norm for p in points}
    # the points every pair was evaluated at: all of them for one pair
    chosen = list(norms) if len(keys) == 1 else [v for v in first_grid if v in norms]
    axes = _tensor_grid(chosen)
    if axes is None:
        chosen = [v for v in first_grid if v in norms]
        axes = _tensor_grid(chosen)
    if axes is None:
        return None
    if any(len(values) < 3 for values in axes):
        return None
    dims = len(axes)
    kappa = np.zeros(dims)
    sweeps = 0
    for key in keys:
        for i in range(dims):
            for a, m, b in _triples(chosen, i, spans[i]):
                models = [model_of(v, key) for v in (a, m, b)]
                norm, spent = combination_norm(
                    models, (1.0, -2.0, 1.0), learning_of(key, models[1]),
                    iterations=iterations, tol=tol,
                )  # fmt: skip
                sweeps += spent
                delta = 0.5 * (b[i] - a[i])
                kappa[i] = max(kappa[i], norm / delta**2)
    table: FloatArray = np.array([norms[combo] for combo in itertools.product(*axes)])
    table = table.reshape([len(values) for values in axes])
    extra = np.zeros(table.shape)
    for i, values in enumerate(axes):
        table = np.maximum(np.take(table, range(table.shape[i] - 1), axis=i),
                           np.take(table, range(1, table.shape[i]), axis=i))  # fmt: skip
        widths = np.diff(values)
        shape = [1] * dims
        shape[i] = widths.size
        extra = np.take(extra, range(extra.shape[i] - 1), axis=i) + (
            widths.reshape(shape) ** 2 / 8.0 * kappa[i]
        )
    total = table + extra
    at = np.unravel_index(int(np.argmax(total)), total.shape)
    return CurvatureBound(
        norm=float(total[at]),
        curvature=tuple(float(k) for k in kappa),
        cell=tuple(float(axes[i][at[i]]) for i in range(dims)),
        widths=tuple(float(axes[i][at[i] + 1] - axes[i][at[i]]) for i in range(dims)),
        sweeps=sweeps,
    )
