"""The sparse QP solver of the feasible commands and the constrained updates (private).

``min 1/2 w'Hw + g'w  subject to  A w = b,  l <= C w <= u`` by Clarabel (an interior-point
method on a sparse LDL^T factorisation; ``clarabel``, the ``qp`` extra), then polished: on
the active set (the rows held on a bound) the problem is an equality-constrained one,
whose KKT system is solved exactly (SuperLU, two steps of iterative refinement on a
slightly regularised factorisation); the polished solution is kept where it meets every
bound and its multipliers push outwards (as OSQP's "polish"), else Clarabel's stands.

An interior-point method cannot start from a previous solution; the warm start is an
active set instead: the previous problem's rows on their bounds, whose KKT system is
solved first and kept when it is optimal (then no interior-point iteration runs).

Measured on the constrained norm-optimal QP of the paper arm at N = 200 (1594 inequality
rows, R = 1e-6): Clarabel 0.04 s (15 iterations), ProxQP (sparse) 2.6 s (552
iterations), OSQP not converged to 1e-9 in 50 000 iterations (4.3 s); see
``benchmarks/bench_constrained.py`` for the UR5.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._optional import optional_import
from .._validation import FloatArray

if TYPE_CHECKING:
    import scipy.sparse as sparse


#: Regularisation of the polishing factorisation (removed by iterative refinement).
_DELTA = 1e-11

#: Clarabel's tolerances (gap and feasibility) before the polish.
TOLERANCE = 1e-10

#: A row within this of its bound (the rows are scaled to O(1)) may be active.
ACTIVE_SLACK = 1e-6

#: How far (relative to the largest bound) a polished solution may pass a bound.
FEASIBLE = 1e-12

#: Active-set corrections the polish tries before it keeps the solver's solution.
ACTIVE_SET_STEPS = 20


@dataclass(frozen=True)
class ActiveSet:
    """The inequality rows a solution holds on a bound, and which bound.

    Attributes:
        rows: (m,) the row indices.
        upper: (m,) True on the upper bound, False on the lower.
    """

    rows: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class QpSolution:
    """A solution of :func:`solve_qp`.

    Attributes:
        x: (dim,) the primal solution.
        y: (n_eq,) the equality multipliers.
        z: (n_in,) the inequality multipliers (> 0 on an upper bound, < 0 on a lower one).
        status: Clarabel's status (``"Solved"``, ...), or ``"WARM_ACTIVE_SET"`` when the
            warm active set gave the optimum.
        iterations: Clarabel's iterations (0 on the warm active set).
        polished: the solution is exact on its active set (KKT solved, optimality checked).
        seconds: wall time of the solve and the polish [s].
    """

    x: FloatArray
    y: FloatArray
    z: FloatArray
    status: str
    iterations: int
    polished: bool
    seconds: float

    @property
    def solved(self) -> bool:
        """The solution is optimal (polished, or the solver reached its tolerance)."""
        return self.polished or self.status == "Solved"

    @property
    def infeasible(self) -> bool:
        """The solver found the constraints infeasible."""
        return "Infeasible" in self.status

    @property
    def active(self) -> ActiveSet:
        """The rows held on a bound (a non-zero multiplier), to warm-start the next QP."""
        rows = np.flatnonzero(self.z != 0.0) if self.polished else np.zeros(0, int)
        return ActiveSet(rows=rows, upper=self.z[rows] > 0)


def solve_qp(
    h: sparse.spmatrix,
    g: FloatArray,
    a: sparse.spmatrix | None,
    b: FloatArray | None,
    c: sparse.spmatrix,
    lower: FloatArray,
    upper: FloatArray,
    *,
    needed_by: str,
    warm: ActiveSet | None = None,
) -> QpSolution:
    """Solve the QP (exactly on a warm active set where that is optimal, else by Clarabel).

    Args:
        h: (dim, dim) the Hessian, positive semi-definite.
        g: (dim,) the linear term.
        a: (n_eq, dim) the equality rows, or None.
        b: (n_eq,) their values, or None.
        c: (n_in, dim) the inequality rows.
        lower: (n_in,) their lower bounds.
        upper: (n_in,) their upper bounds.
        needed_by: what solves it (for the install hint).
        warm: the active set of a previous problem of the same shape: its KKT system is
            solved first, and kept if the result is feasible and optimal (no interior
            point iteration then).

    Raises:
        MissingDependencyError: ``clarabel`` is not installed (``pip install
            "pd-ilc[qp]"``).
    """
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse

    start = time.perf_counter()
    h, c = sparse.csc_matrix(h), sparse.csr_matrix(c)
    eq = sparse.csr_matrix((0, h.shape[0])) if a is None else sparse.csr_matrix(a)
    beq = np.zeros(0) if b is None else np.asarray(b, dtype=np.float64)
    if warm is not None and warm.rows.size and int(warm.rows.max()) < c.shape[0]:
        hot = _on_active_set(h, g, eq, beq, c, lower, upper, warm.rows, warm.upper, steps=3)
        if hot is not None:
            return QpSolution(*hot, "WARM_ACTIVE_SET", 0, True, time.perf_counter() - start)
    clarabel = optional_import("clarabel", needed_by)
    n_eq, n_in = eq.shape[0], c.shape[0]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = TOLERANCE
    settings.tol_ktratio = 1e-10
    settings.max_iter = 200
    cones = [clarabel.NonnegativeConeT(2 * n_in)]
    if n_eq:
        cones.insert(0, clarabel.ZeroConeT(n_eq))
    solver = clarabel.DefaultSolver(
        sparse.triu(h, format="csc"),
        np.asarray(g, dtype=np.float64),
        sparse.vstack([eq, c, -c], format="csc"),
        np.concatenate([beq, upper, -np.asarray(lower)]),
        cones,
        settings,
    )
    sol = solver.solve()
    x = np.array(sol.x)
    duals = np.array(sol.z)
    y = duals[:n_eq]
    z = duals[n_eq : n_eq + n_in] - duals[n_eq + n_in :]
    status = str(sol.status)
    polished = False
    if status in ("Solved", "AlmostSolved"):
        better = _polish(h, g, eq, beq, c, lower, upper, x, z)
        if better is not None:
            x, y, z = better
            polished = True
    return QpSolution(
        x=x,
        y=y,
        z=z,
        status=status,
        iterations=int(sol.iterations),
        polished=polished,
        seconds=time.perf_counter() - start,
    )


def _polish(
    h: sparse.csc_matrix,
    g: FloatArray,
    eq: sparse.csr_matrix,
    beq: FloatArray,
    c: sparse.csr_matrix,
    lower: FloatArray,
    upper: FloatArray,
    x: FloatArray,
    z: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The exact optimum on the active set of an interior-point solution, or None.

    The rows within :data:`ACTIVE_SLACK` of a bound are held first (and corrected a few
    times, :func:`_on_active_set`). Where that fails: every multiplier of an interior
    point is non-zero (z s = mu for each row); the rows
    are ranked by z / s (large on the active rows, small off them), and the number held
    is found by bisection: too few leave a row violated, too many give a multiplier that
    pulls inwards.
    """
    slack = np.maximum(np.minimum(upper - c @ x, c @ x - lower), 1e-300)
    # First guess: the rows within the solver's tolerance of a bound, corrected.
    near = np.flatnonzero(slack < ACTIVE_SLACK)
    first = _on_active_set(h, g, eq, beq, c, lower, upper, near, z[near] > 0, steps=4)
    if first is not None:
        return first
    zmax = float(np.abs(z).max(initial=0.0))
    if zmax == 0.0:
        return None
    ratio = np.abs(z) / zmax / slack
    order = np.argsort(-ratio)
    lo = int(np.sum(ratio > 1e6))  # held for sure
    hi = int(np.sum(ratio > 1e-6))  # released for sure beyond
    tol = FEASIBLE * max(1.0, float(np.abs(upper).max()), float(np.abs(lower).max()))
    while lo <= hi:
        count = (lo + hi) // 2
        index = order[:count]
        side = z[index] > 0
        solved = _kkt(h, g, eq, beq, c, lower, upper, index, side)
        if solved is None:
            return None
        xp, yp, mult = solved
        values = c @ xp
        if np.any(values > upper + tol) or np.any(values < lower - tol):
            lo = count + 1
            continue
        wrong = np.where(side, -mult, mult) > 1e-9 * float(np.abs(mult).max(initial=0.0))
        if np.any(wrong):
            hi = count - 1
            continue
        zp = np.zeros(c.shape[0])
        zp[index] = mult
        return xp, yp, zp
    return None


def _on_active_set(
    h: sparse.csc_matrix,
    g: FloatArray,
    eq: sparse.csr_matrix,
    beq: FloatArray,
    c: sparse.csr_matrix,
    lower: FloatArray,
    upper: FloatArray,
    rows: np.ndarray,
    on_upper: np.ndarray,
    steps: int = ACTIVE_SET_STEPS,
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """The exact solution from the guess ``rows`` held on their bounds, or None.

    The KKT system of the held rows is solved; rows it violates are added (on the bound
    they pass), held rows whose multiplier pulls inwards are released, up to
    ``steps`` times (a primal-dual active-set iteration from a close
    guess). Kept when the result meets every bound and every multiplier pushes outwards
    (positive on an upper bound, negative on a lower one): then it is the optimum.
    """
    held = dict(zip(rows.tolist(), np.asarray(on_upper, dtype=bool).tolist(), strict=True))
    tol = FEASIBLE * max(1.0, float(np.abs(upper).max()), float(np.abs(lower).max()))
    for _ in range(steps):
        index = np.array(sorted(held), dtype=int)
        side = np.array([held[i] for i in index], dtype=bool)
        solved = _kkt(h, g, eq, beq, c, lower, upper, index, side)
        if solved is None:
            return None
        x, y, mult = solved
        values = c @ x
        above = np.flatnonzero(values > upper + tol)
        below = np.flatnonzero(values < lower - tol)
        scale = float(np.abs(mult).max(initial=0.0))
        wrong = index[np.where(side, -mult, mult) > 1e-9 * scale]
        if not (above.size or below.size or wrong.size):
            z = np.zeros(c.shape[0])
            z[index] = mult
            return x, y, z
        for i in wrong.tolist():
            del held[i]
        held.update(dict.fromkeys(above.tolist(), True))
        held.update(dict.fromkeys(below.tolist(), False))
    return None


def _kkt(
    h: sparse.csc_matrix,
    g: FloatArray,
    eq: sparse.csr_matrix,
    beq: FloatArray,
    c: sparse.csr_matrix,
    lower: FloatArray,
    upper: FloatArray,
    index: np.ndarray,
    on_upper: np.ndarray,
) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """(x, equality multipliers, held rows' multipliers) with ``index`` on its bounds."""
    import scipy.sparse as sparse  # here: ``import pd_ilc`` loads no SciPy sparse
    from scipy.sparse.linalg import splu

    dim = h.shape[0]
    side = np.where(on_upper, upper[index], lower[index])
    cons = sparse.vstack([eq, c[index]], format="csr")
    m = cons.shape[0]
    exact = sparse.bmat([[h, cons.T], [cons, None]], format="csc")
    reg = sparse.diags(np.concatenate([np.full(dim, _DELTA), np.full(m, -_DELTA)]))
    rhs = np.concatenate([-np.asarray(g), beq, side])
    try:
        lu = splu(sparse.csc_matrix(exact + reg))
    except RuntimeError:  # a singular active set
        return None
    sol = lu.solve(rhs)
    for _ in range(2):
        sol = sol + lu.solve(rhs - exact @ sol)
    if not np.all(np.isfinite(sol)):
        return None
    n_eq = eq.shape[0]
    return sol[:dim], sol[dim : dim + n_eq], sol[dim + n_eq :]
