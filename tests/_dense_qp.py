"""The constrained norm-optimal step as a dense QP in du alone (cvxpy), for the tests."""

from __future__ import annotations

import cvxpy as cp
import numpy as np


def dense_constrained_step(
    model, e, q, r, torque, command, limit, rate, *, motion=None, position=None, velocity=None
):
    """The same linearised problem as a dense QP in du alone (cvxpy, Clarabel), polished.

    ``limit`` None: no torque or command bounds; ``position`` = (lower, upper) bounds
    ``motion[:, :nv] + Gq du``, ``velocity`` bounds ``|motion[:, nv:] + Gv du|``, from the
    second sample on (the first one's change is zero).

    The interior point's du is accurate only to about sqrt(gap / R) along the directions
    the objective barely sees (1e-5 N m at R = 1e-6): the solution is polished on the rows
    whose multipliers it finds non-zero (their KKT system solved exactly, in du alone), and
    kept polished where that meets every bound and does not raise the objective.
    """
    n, nv = model.n_steps, model.nv
    g = model.dense()  # rows (k, [q, q']), columns (k, joint)
    rows = np.arange(n)[:, None] * 2 * nv + np.arange(nv)
    gq, gv = g[rows.ravel()], g[(rows + nv).ravel()]  # (n nv, n nv) each
    kp = np.kron(np.eye(n), model.kp)
    kd = np.kron(np.eye(n), model.kd)
    # Every bound as lo <= M du + s0 <= hi, symmetric ones (|M du + s0| <= hi) by cp.abs.
    blocks = []
    if limit is not None:
        to_tau = np.eye(n * nv) - kp @ gq - kd @ gv  # d tau = (I - Kp Gq - Kd Gv) du
        lim = np.tile(limit, n)
        for m, s0 in ((to_tau, torque.ravel()), (np.eye(n * nv), command.ravel())):
            blocks.append((m, s0, -lim, lim))
            if rate is not None:
                step = (np.diff(model.t)[:, None] * rate).ravel()
                diff = np.kron(np.diff(np.eye(n), axis=0), np.eye(nv))
                blocks.append((diff @ m, diff @ s0, -step, step))
    later = slice(nv, None)  # samples 1 .. n-1
    if velocity is not None:
        bound = np.tile(velocity, n - 1)
        blocks.append((gv[later], motion[:, nv:].ravel()[later], -bound, bound))
    sided = []
    if position is not None:
        low, high = (np.tile(b, n - 1) for b in position)
        sided.append((gq[later], motion[:, :nv].ravel()[later], low, high))
    w = np.tile(q, n)
    rr = np.tile(r, n)
    x = cp.Variable(n * nv)
    cost = cp.sum_squares(cp.multiply(np.sqrt(w), e.ravel() - g @ x)) + cp.sum_squares(
        cp.multiply(np.sqrt(rr), x)
    )
    cons = [cp.abs(s0 + m @ x) <= hi for m, s0, _, hi in blocks]
    for m, s0, lo, hi in sided:
        cons += [s0 + m @ x <= hi, s0 + m @ x >= lo]
    problem = cp.Problem(cp.Minimize(cost), cons)
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13)
    assert problem.status == "optimal"
    du = x.value
    # The rows with a non-zero multiplier, each on the bound its value is nearest.
    mats, levels, duals = [], [], []
    for (m, s0, _, hi), con in zip(blocks, cons, strict=False):
        mats.append(m)
        levels.append(np.where(s0 + m @ du >= 0, hi, -hi) - s0)
        duals.append(np.asarray(con.dual_value))
    for k, (m, s0, lo, hi) in enumerate(sided):
        upper, lower = cons[len(blocks) + 2 * k], cons[len(blocks) + 2 * k + 1]
        mats += [m, m]
        levels += [hi - s0, lo - s0]
        duals += [np.asarray(upper.dual_value), np.asarray(lower.dual_value)]
    mat, level, dual = (np.concatenate(v) for v in (mats, levels, duals))
    lo_all = np.concatenate([-b[3] - b[1] for b in blocks] + [b[2] - b[1] for b in sided])
    hi_all = np.concatenate([b[3] - b[1] for b in blocks] + [b[3] - b[1] for b in sided])
    big_m = np.concatenate([b[0] for b in blocks] + [b[0] for b in sided])

    def value(v):
        res = e.ravel() - g @ v
        return float(np.sum(w * res**2) + np.sum(rr * v**2))

    # Polish: min J on the rows with a non-zero multiplier held on their bound.
    on = np.flatnonzero(dual > 1e-9 * max(float(dual.max(initial=0.0)), 1e-300))
    held, side = mat[on], level[on]
    hess = 2.0 * (g.T @ (w[:, None] * g) + np.diag(rr))
    kkt = np.block([[hess, held.T], [held, np.zeros((held.shape[0], held.shape[0]))]])
    rhs = np.concatenate([2.0 * g.T @ (w * e.ravel()), side])
    polished = np.linalg.lstsq(kkt, rhs, rcond=None)[0][: n * nv]
    slack = 1e-9 * max(1.0, float(np.abs(hi_all).max()))
    values = big_m @ polished
    within = np.all(values <= hi_all + slack) and np.all(values >= lo_all - slack)
    if within and value(polished) <= value(du) * (1 + 1e-12):
        du = polished
    return du.reshape(n, nv), value(du)
