"""The NumPy reference of the RODAS3 step loop: B trials of one robot stepped together.

One batched step formula (:meth:`Stepper.step`) serves every batch size; a single trial is
a batch of one. Each operation acts per member (stacked NumPy arithmetic, one Pinocchio
ABA-derivatives call per member, Pinocchio's batched ABA computing each column on its
own), so a member's result does not depend on the others in its batch. The C++ kernel
(:mod:`pd_ilc.sim.kernel`) runs the same formulas; the two agree to rounding.

Steps end on the output grid; a grid interval whose error estimate exceeds the tolerance
is halved, recursively, for the members that need it only.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validation import FloatArray
from ..errors import DivergenceError
from ..model.robot import RobotModel
from . import divergence, integrators
from .divergence import control_error, integrator_error
from .forcing import Point
from .integrators import Rodas3
from .prepared import PreparedTrial, trial_result
from .result import TrialResult


def _mv(a: FloatArray, x: FloatArray) -> FloatArray:
    """Stacked matrix-vector products: (m, r, c) @ (m, c) -> (m, r)."""
    return np.matmul(a, x[:, :, None])[:, :, 0]


class _Members:
    """Per-member constants of a (sub-)batch: gains, saturation and the member indices."""

    def __init__(
        self,
        index: np.ndarray,
        k: FloatArray,
        limit: FloatArray | None,
    ) -> None:
        self.index = index
        self.k = k  # (m, nv, 2 nv) = [Kp | Kd]
        self.limit = limit  # (m, nv); +inf for members without a limit

    def take(self, rows: np.ndarray) -> _Members:
        return _Members(
            self.index[rows],
            self.k[rows],
            None if self.limit is None else self.limit[rows],
        )


class Stepper:
    """RODAS3 steps of B closed loops y = (q, q') of one robot, with interval halving.

    The linear systems ``(I/(h g) - J) K = R`` with ``J = [[0, I], [A_q, A_v]]`` reduce to
    the n x n Schur complement ``S = a^2 I - a A_v - A_q`` (``a = 1/(h g)``): with
    ``N = a I - A_v``, ``W^-1 = [[S^-1 N, S^-1], [a S^-1 N - I, a S^-1]]``, built once per
    step and applied to the four stages as one matrix-vector product each. ``A_q, A_v``
    are Pinocchio's analytic ABA derivatives minus ``M^-1 Kp``, ``M^-1 Kd`` (exact, one call
    per member); the stage accelerations come from one ``abaInParallel`` call per stage.
    """

    def __init__(
        self,
        robot: RobotModel,
        trials: list[PreparedTrial],
        settings: Rodas3,
        num_threads: int,
    ) -> None:
        self.robot = robot
        self.friction = robot.friction
        self.model = robot.model
        self.data = robot.model.createData()
        self.threads = max(1, int(num_threads))
        self.pool = pin.ModelPool(robot.model, self.threads)
        self.nv = n = robot.nv
        self.identity = robot.nq == robot.nv
        self.settings = settings
        self.tableau = integrators.RODAS3  # read when the run starts, as the kernel does
        b = len(trials)
        self.forcings = [tr.forcing for tr in trials]
        self.grid = trials[0].forcing.t
        kp = np.stack([tr.kp for tr in trials])
        kd = np.stack([tr.kd for tr in trials])
        limit = None
        if any(tr.limit is not None for tr in trials):
            limit = np.stack(
                [np.full(n, np.inf) if tr.limit is None else tr.limit for tr in trials]
            )
        self.all = _Members(np.arange(b), np.concatenate([kp, kd], axis=2), limit)
        # Grid samples stacked (n_steps, B, nv); dc0[k] is dc/dt at the start of interval k.
        fs = self.forcings
        self.c = np.stack([f.c for f in fs], axis=1)
        self.ta = np.stack([f.ta for f in fs], axis=1)
        self.dta = np.stack([f.dta for f in fs], axis=1)
        self.dc0 = np.stack([f.dc0 for f in fs], axis=1)
        self.steps = np.zeros(b, dtype=np.int64)
        self.max_ratio = np.zeros(b)
        self.alive = np.ones(b, dtype=bool)  # members still stepping
        self.failures: dict[int, DivergenceError] = {}  # member -> what ended it
        self._eye = np.eye(n)

    # -- dynamics ------------------------------------------------------------------------
    def _configs(self, theta: FloatArray) -> FloatArray:
        """Pinocchio configurations (nq, m) of joint coordinates theta (m, nv)."""
        if self.identity:
            return theta.T
        return np.asfortranarray(np.stack([self.robot.configuration(x) for x in theta], 1))

    def _rhs(self, y: FloatArray, c: FloatArray, ta: FloatArray, par: _Members) -> FloatArray:
        """f(y) = (q', ABA(q, q', sat(c - Kp q - Kd q') - Ta + tau_f(q'))), (m, 2 nv)."""
        n = self.nv
        tau = c - _mv(par.k, y)
        if par.limit is not None:
            tau = np.clip(tau, -par.limit, par.limit)
        out = np.empty_like(y)
        out[:, :n] = y[:, n:]
        acc = np.empty((y.shape[0], n))
        net = tau - ta
        if self.friction is not None:
            net += self.friction.torque(y[:, n:])
        pin.abaInParallel(
            self.threads, self.pool, self._configs(y[:, :n]), y[:, n:].T, net.T, acc.T
        )
        out[:, n:] = acc
        return out

    def _jacobian_parts(
        self, y0: FloatArray, arg: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """dABA/dq, dABA/dq', M^-1 (each (m, nv, nv)) and f(y0) (m, 2 nv).

        With friction, ``arg`` gets tau_f(q') and dABA/dq' its term -M^-1 diag(damping(q')).
        """
        n = self.nv
        m = y0.shape[0]
        damping = None
        if self.friction is not None:
            arg = arg + self.friction.torque(y0[:, n:])
            damping = self.friction.damping(y0[:, n:])
        dq = np.empty((m, n, n))
        dv = np.empty((m, n, n))
        minv = np.empty((m, n, n))
        f0 = np.empty((m, 2 * n))
        f0[:, :n] = y0[:, n:]
        cfg = self._configs(y0[:, :n])
        model, data = self.model, self.data
        for i in range(m):
            a_q, a_v, m_inv = pin.computeABADerivatives(model, data, cfg[:, i], y0[i, n:], arg[i])
            dq[i] = a_q
            dv[i] = a_v
            minv[i] = m_inv
            if damping is not None:
                # Pinocchio fills the upper triangle of M^-1 (before version 3): symmetrise.
                full = np.triu(m_inv) + np.triu(m_inv, 1).T
                minv[i] = full
                dv[i] -= full * damping[i]
            f0[i, n:] = data.ddq
        return dq, dv, minv, f0

    # -- one step --------------------------------------------------------------------
    def step(
        self,
        h: float,
        y0: FloatArray,
        p0: Point,
        c1: FloatArray,
        ta1: FloatArray,
        par: _Members,
    ) -> tuple[FloatArray, FloatArray]:
        """One RODAS3 step of size h for m members; returns (m, 2 nv) states and ratios."""
        n = self.nv
        tab = self.tableau
        alpha = 1.0 / (h * tab.gamma)
        u0 = p0.c - _mv(par.k, y0)
        k_eff, dc = par.k, p0.dc
        if par.limit is not None:
            # Saturated joints do not respond to the state: zero rows of dT/dy.
            free = (np.abs(u0) < par.limit).astype(np.float64)
            k_eff = free[:, :, None] * par.k
            dc = free * dc
            u0 = np.clip(u0, -par.limit, par.limit)
        a_q, a_v, minv, f0 = self._jacobian_parts(y0, u0 - p0.ta)
        mk = np.matmul(minv, k_eff)  # M^-1 [Kp | Kd]
        m = y0.shape[0]
        # N = a I - A_v and S = a N - A_q, with A_v = a_v - M^-1 Kd, A_q = a_q - M^-1 Kp.
        nmat = np.empty((m, n, 2 * n))
        np.subtract(alpha * self._eye, a_v, out=nmat[:, :, :n])
        nmat[:, :, :n] += mk[:, :, n:]
        nmat[:, :, n:] = self._eye
        s = alpha * nmat[:, :, :n] - a_q + mk[:, :, :n]
        top = np.linalg.solve(s, nmat)  # [S^-1 N | S^-1]
        w_inv = np.empty((m, 2 * n, 2 * n))
        w_inv[:, :n] = top
        np.multiply(top, alpha, out=w_inv[:, n:])
        w_inv[:, n:, :n] -= self._eye
        ft = _mv(minv, dc - p0.dta)
        r = f0.copy()
        r[:, n:] += (h * tab.gamma1) * ft
        k1 = _mv(w_inv, r)
        r = f0 + (tab.c21 / h) * k1
        r[:, n:] += (h * tab.gamma2) * ft
        k2 = _mv(w_inv, r)
        y3 = y0 + tab.a31 * k1
        k3 = _mv(w_inv, self._rhs(y3, c1, ta1, par) + (tab.c31 * k1 + tab.c32 * k2) / h)
        y4 = y3 + k3
        k4 = _mv(
            w_inv, self._rhs(y4, c1, ta1, par) + (tab.c41 * k1 + tab.c42 * k2 + tab.c43 * k3) / h
        )
        y1 = y4 + k4
        st = self.settings
        scale = st.atol + st.rtol * np.maximum(np.abs(y0), np.abs(y1))
        ratio = np.max(np.abs(k4) / scale, axis=1)
        self.steps[par.index] += 1
        return y1, ratio

    def grid_step(self, k: int, y: FloatArray) -> tuple[FloatArray, np.ndarray]:
        """One step over grid interval k for all members.

        Returns:
            The states (B, 2 nv) and the alive members whose error estimate exceeds the
            tolerance (to be halved).
        """
        p0 = Point(c=self.c[k], dc=self.dc0[k], ta=self.ta[k], dta=self.dta[k])
        h = float(self.grid[k + 1] - self.grid[k])
        y1, ratio = self.step(h, y, p0, self.c[k + 1], self.ta[k + 1], self.all)
        ok = ratio <= 1.0
        alive = self.alive
        np.maximum(self.max_ratio, np.where(ok & alive, ratio, 0.0), out=self.max_ratio)
        return y1, np.flatnonzero(~ok & alive)

    # -- halving -------------------------------------------------------------------------
    def halve(self, k: int, y0: FloatArray, members: np.ndarray) -> FloatArray:
        """Redo grid interval k for ``members`` in two halves (recursively)."""
        t0, t1 = float(self.grid[k]), float(self.grid[k + 1])
        p0 = Point(
            c=self.c[k, members],
            dc=self.dc0[k, members],
            ta=self.ta[k, members],
            dta=self.dta[k, members],
        )
        p1 = Point(c=self.c[k + 1, members], dc=p0.dc, ta=self.ta[k + 1, members], dta=p0.dta)
        return self._interval(k, t0, t1 - t0, y0, p0, p1, self.all.take(members), 0.0, 1.0, 1)

    def _midpoint(self, par: _Members, time: float, k: int, fraction: float) -> Point:
        points = [self.forcings[int(i)].at(time, k, fraction) for i in par.index]
        return Point(
            c=np.stack([p.c for p in points]),
            dc=np.stack([p.dc for p in points]),
            ta=np.stack([p.ta for p in points]),
            dta=np.stack([p.dta for p in points]),
        )

    def _interval(
        self,
        k: int,
        t0: float,
        h: float,
        y0: FloatArray,
        p0: Point,
        p1: Point,
        par: _Members,
        frac0: float,
        frac1: float,
        depth: int,
    ) -> FloatArray:
        """Advance ``par``'s members over [t0, t0 + h] as two steps of size h / 2.

        [t0, t0 + h] is the fraction frac0 .. frac1 of grid interval k. A member whose error
        estimate is too large on a half has that half halved again; past ``max_halvings``
        it fails.
        """
        st = self.settings
        if depth > st.max_halvings:
            for i in par.index:
                self.failures[int(i)] = integrator_error(st, t0, h)
                self.alive[i] = False
            return y0
        frac_mid = 0.5 * (frac0 + frac1)
        tm = t0 + 0.5 * h
        pm = self._midpoint(par, tm, k, frac_mid)
        y = y0
        for start, pa, pb, fa, fb in (
            (t0, p0, pm, frac0, frac_mid),
            (tm, pm, p1, frac_mid, frac1),
        ):
            y1, ratio = self.step(0.5 * h, y, pa, pb.c, pb.ta, par)
            ok = ratio <= 1.0
            idx = par.index
            self.max_ratio[idx[ok]] = np.maximum(self.max_ratio[idx[ok]], ratio[ok])
            bad = np.flatnonzero(~ok)
            if bad.size:
                y1[bad] = self._interval(
                    k,
                    start,
                    0.5 * h,
                    y[bad],
                    pa.take(bad),
                    pb.take(bad),
                    par.take(bad),
                    fa,
                    fb,
                    depth + 1,
                )
            y = y1
        return y


# How often (in grid steps) the loop checks the sane range; a member that left it is also
# caught before any halving, so the first violating grid time is always the one named.
_CHECK_EVERY = 32


def run_reference(
    robot: RobotModel,
    grid: FloatArray,
    trials: list[PreparedTrial],
    settings: Rodas3,
    num_threads: int = 1,
) -> list[TrialResult | DivergenceError]:
    """Step B prepared trials of one robot together with NumPy RODAS3.

    Args:
        robot: the plant.
        grid: (n_steps,) output grid [s], the one the trials were prepared on.
        trials: the B members.
        settings: the tolerances and the halving depth.
        num_threads: threads of Pinocchio's batched ABA (results do not depend on it).

    Returns:
        One result, or the error that ended it, per member; a member that diverges stops,
        the others go on.
    """
    nv = robot.nv
    n = grid.size
    b = len(trials)
    stepper = Stepper(robot, trials, settings, num_threads)
    sane_range = divergence.SANE_RANGE  # read when the run starts, as the kernel does
    states = np.empty((n, b, 2 * nv))
    states[0] = np.stack([tr.y0 for tr in trials])
    qd = np.stack([tr.forcing.qd for tr in trials], axis=1)  # (n, b, nv)
    failures, alive = stepper.failures, stepper.alive
    checked = 0  # states[: checked + 1] have passed the sane-range check

    def check(upto: int) -> None:
        nonlocal checked
        if upto <= checked:
            return
        block = states[checked + 1 : upto + 1]
        err = np.abs(qd[checked + 1 : upto + 1] - block[:, :, :nv])
        vel = np.abs(block[:, :, nv:])
        sane = (
            np.isfinite(block).all(axis=2)
            & (vel.max(axis=2) < sane_range.max_velocity)
            & (err.max(axis=2) < sane_range.max_error)
        )
        for m in np.flatnonzero(alive & ~sane.all(axis=0)):
            i = int(np.argmax(~sane[:, m]))
            k = checked + 1 + i
            failures[int(m)] = control_error(float(grid[k]), err[i, m], vel[i, m])
            alive[m] = False
        checked = upto

    y = states[0].copy()
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n - 1):
            y1, bad = stepper.grid_step(k, y)
            if bad.size:
                states[k + 1] = y1
                check(k)
                bad = bad[alive[bad]]
                if bad.size:
                    y1[bad] = stepper.halve(k, y[bad], bad)
            states[k + 1] = y1
            if not alive.all():
                dead = ~alive
                y1[dead] = states[0, dead]  # park finished members on a finite state
                states[k + 1, dead] = states[0, dead]
            y = y1
            if (k + 1) % _CHECK_EVERY == 0:
                check(k + 1)
        check(n - 1)

    out: list[TrialResult | DivergenceError] = []
    for m, tr in enumerate(trials):
        if m in failures:
            out.append(failures[m])
            continue
        out.append(
            trial_result(
                grid, tr, states[:, m], int(stepper.steps[m]), float(stepper.max_ratio[m])
            )
        )
    return out
