"""The constrained norm-optimal step as a dense QP in du alone (cvxpy), for the tests."""

from __future__ import annotations

import cvxpy as cp
import numpy as np


def dense_constrained_step(model, e, q, r, torque, command, limit, rate):
    """The same linearised problem as a dense QP in du alone (cvxpy, Clarabel)."""
    n, nv = model.n_steps, model.nv
    g = model.dense()  # rows (k, [q, q']), columns (k, joint)
    rows = np.arange(n)[:, None] * 2 * nv + np.arange(nv)
    gq, gv = g[rows.ravel()], g[(rows + nv).ravel()]  # (n nv, n nv) each
    kp = np.kron(np.eye(n), model.kp)
    kd = np.kron(np.eye(n), model.kd)
    to_tau = np.eye(n * nv) - kp @ gq - kd @ gv  # d tau = (I - Kp Gq - Kd Gv) du
    x = cp.Variable(n * nv)
    tau = torque.ravel() + to_tau @ x
    u = command.ravel() + x
    lim = np.tile(limit, n)
    step = (np.diff(model.t)[:, None] * rate).ravel()
    diff = np.kron(np.diff(np.eye(n), axis=0), np.eye(nv))
    w = np.sqrt(np.tile(q, n))
    cost = cp.sum_squares(cp.multiply(w, e.ravel() - g @ x)) + cp.sum_squares(
        cp.multiply(np.sqrt(np.tile(r, n)), x)
    )
    cons = [cp.abs(tau) <= lim, cp.abs(u) <= lim]
    cons += [cp.abs(diff @ tau) <= step, cp.abs(diff @ u) <= step]
    problem = cp.Problem(cp.Minimize(cost), cons)
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-14, tol_gap_rel=1e-14, tol_feas=1e-13)
    assert problem.status == "optimal"
    return x.value.reshape(n, nv), problem.value
