"""The norm-optimal step on a fixed model, factored once: :func:`factor_norm_optimal`.

:func:`~.norm_optimal.norm_optimal_step` runs the whole Riccati recursion, O(N nv^3), on
every call. Its matrices (the value function's ``P_k``, the feedback gains ``K_k`` and
``(H^T P_k+1 H)^-1``) depend on the model and the weights only, not on the error: for a
model that stays (the law's own model, as a certificate applies it to many vectors) they
are computed once, and each step is then two linear sweeps, O(N (3 nv)^2):

    s_k = lin_k + C_k s_k+1,                 C_k = F_k^T - F_k^T P H (H^T P H)^-1 H^T
    o_k = (H^T P H)^-1 H^T s_k+1              (the offsets; P = P_k+1, H = H_k)
    z_k+1 = (F_k - H_k K_k) z_k - H_k o_k,   z_0 = (0, du_0),  du_0 = -P_0,uu^-1 s_0,u

with ``z_k = (x_k, du_k)``, ``F_k = [[Phi_k, Gam0_k], [0, 0]]``, ``H_k = [Gam1_k; I]``.
Both sweeps have the form of the lifted model's own (:meth:`~pd_ilc.ilc.lifted.LiftedModel.adjoint`
and :meth:`~pd_ilc.ilc.lifted.LiftedModel.apply` on a state of 3 nv, one step longer),
so the C++ kernel runs them when the model is native. Equal to the recursion up to
rounding (the same arithmetic, in another order).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..._validation import FloatArray
from ...errors import ShapeError
from ...sim.native import kernel_module
from ..lifted import LiftedModel
from .norm_optimal import _lq_terms, _padded


@dataclass(frozen=True)
class NormOptimalFactor:
    """The Riccati recursion of one model and weights, ready for any error.

    Attributes:
        backward: (phi, gam0) of the sweep that gives s_0's du part and the offsets o_k,
            (N, m, m) and (N, m, nv), m = nz + nv.
        forward: (phi, gam0) of the sweep that gives z_k, same shapes.
        start: (nv, nv) ``-P_0,uu^-1``: du_0 from s_0's du part.
        q_diag: (2 nv,) the weights of (e, e').
        native: whether the C++ kernel runs the sweeps.
        n_state: nz, the model's state size.
    """

    backward: tuple[FloatArray, FloatArray]
    forward: tuple[FloatArray, FloatArray]
    start: FloatArray
    q_diag: FloatArray
    native: bool
    n_state: int

    def solve(self, error: ArrayLike, rhs: ArrayLike | None = None) -> FloatArray:
        """``(G^T Q G + R)^-1 (G^T Q e + rhs)``, as :func:`~.norm_optimal.norm_optimal_step`.

        Args:
            error: (n_steps, 2 nv) [rad, rad/s], or (n_steps, 2 nv, c).
            rhs: (n_steps, nv), or (n_steps, nv, c); default none.

        Returns:
            (n_steps, nv) [N m] (or (n_steps, nv, c)).
        """
        phi_b, gam0_b = self.backward
        n, nv = phi_b.shape[0], phi_b.shape[2] - self.n_state
        e = np.asarray(error, dtype=np.float64)
        single = e.ndim == 2
        if e.shape[:2] != (n, 2 * nv) or e.ndim not in (2, 3):
            raise ShapeError(
                f"error must have shape ({n}, {2 * nv}) ((e, e') per sample), or ({n}, "
                f"{2 * nv}, c), got {e.shape}",
                name="error",
                value=e.shape,
            )
        if single:
            e = e[:, :, None]
        extra = None if rhs is None else np.asarray(rhs, dtype=np.float64).reshape(n, nv, -1)
        cols = e.shape[2]
        m = self.n_state + nv
        weights = np.zeros((n + 1, m, cols))  # one step longer: row 0 stays zero
        for c in range(cols):
            lin, _ = _lq_terms(e[:, :, c], self.q_diag, np.ones(nv), _col(extra, c))
            if self.n_state > 2 * nv:
                lin, _ = _padded(lin, np.ones(3 * nv), self.n_state, nv)
            weights[1:, :, c] = lin
        offsets = self._adjoint(phi_b, gam0_b, weights)  # (n + 1, nv, c)
        offsets[0] = self.start @ offsets[0]
        phi_f, gam0_f = self.forward
        z = self._apply(phi_f, gam0_f, offsets)  # (n + 1, m, c): z_k at row k + 1
        du = np.ascontiguousarray(z[1:, self.n_state :])
        return du[:, :, 0] if single else du

    def _adjoint(self, phi: FloatArray, gam0: FloatArray, w: FloatArray) -> FloatArray:
        if self.native:
            return _kernel().lifted_adjoint(phi, gam0, np.zeros_like(gam0), w)
        out = np.zeros((w.shape[0], gam0.shape[2], w.shape[2]))
        lam = w[-1]
        for k in range(w.shape[0] - 1, 0, -1):
            out[k - 1] = gam0[k - 1].T @ lam
            if k > 1:
                lam = w[k - 1] + phi[k - 1].T @ lam
        return out

    def _apply(self, phi: FloatArray, gam0: FloatArray, u: FloatArray) -> FloatArray:
        if self.native:
            return _kernel().lifted_apply(phi, gam0, np.zeros_like(gam0), u)
        out = np.zeros((u.shape[0], phi.shape[1], u.shape[2]))
        x = np.zeros((phi.shape[1], u.shape[2]))
        for k in range(u.shape[0] - 1):
            x = phi[k] @ x + gam0[k] @ u[k]
            out[k + 1] = x
        return out


def _kernel() -> Any:
    # the factor is native only where the model runs native, hence where the kernel loads
    return kernel_module()[0]


def _col(arr: FloatArray | None, c: int) -> FloatArray | None:
    return None if arr is None else arr[:, :, c]


def factor_norm_optimal(
    model: LiftedModel, q_diag: ArrayLike, r_diag: ArrayLike
) -> NormOptimalFactor:
    """Run the Riccati recursion of ``model`` once (NumPy, O(N nv^3)); see the module.

    Args:
        model: the lifted model G the law learns from.
        q_diag: (2 nv,) weights of (e, e') per sample [1/rad^2, s^2/rad^2], >= 0.
        r_diag: (nv,) weights of the feedforward change [1/(N m)^2], > 0.

    Returns:
        The factor; its :meth:`~NormOptimalFactor.solve` is the norm-optimal step.
    """
    n, nv, s = model.n_steps, model.nv, model.n_state
    m = s + nv
    qd = np.asarray(q_diag, dtype=np.float64)
    weights = np.concatenate([qd, np.broadcast_to(np.asarray(r_diag, dtype=np.float64), (nv,))])
    if s > 2 * nv:
        _, weights = _padded(np.zeros((1, 3 * nv)), weights, s, nv)
    w = np.diag(weights)
    phi_b = np.zeros((n, m, m))
    gam0_b = np.zeros((n, m, nv))
    phi_f = np.zeros((n, m, m))
    gam0_f = np.zeros((n, m, nv))
    select = np.zeros((m, nv))
    select[s:] = np.eye(nv)
    gam0_b[0] = select  # row 0 of the backward sweep: s_0's du part
    gam0_f[0] = select  # row 0 of the forward sweep: z_0 = (0, du_0)
    f = np.zeros((m, m))
    h = select.copy()
    p = w.copy()
    for k in range(n - 2, -1, -1):
        f[:s, :s] = model.phi[k]
        f[:s, s:] = model.gam0[k]
        h[:s] = model.gam1[k]
        ph = p @ h
        inv = np.linalg.inv(h.T @ ph)
        fph = f.T @ ph
        gain = inv @ fph.T  # K_k
        offset = inv @ h.T  # o_k = offset s_k+1
        phi_b[k + 1] = (f.T - fph @ offset).T  # the kernel's adjoint steps by phi^T
        gam0_b[k + 1] = offset.T
        phi_f[k + 1] = f - h @ gain
        gam0_f[k + 1] = -h
        p = w + f.T @ p @ f - fph @ gain
        p = 0.5 * (p + p.T)
    start = -np.linalg.inv(p[s:, s:])
    arrays = [np.ascontiguousarray(a) for a in (phi_b, gam0_b, phi_f, gam0_f)]
    for a in arrays:
        a.setflags(write=False)
    start.setflags(write=False)
    return NormOptimalFactor(
        backward=(arrays[0], arrays[1]),
        forward=(arrays[2], arrays[3]),
        start=start,
        q_diag=qd.copy(),
        native=model.runs_native,
        n_state=s,
    )
