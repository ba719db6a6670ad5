"""Physically consistent identified bodies: the pseudo-inertia test and the constrained fit.

A body's ten inertial parameters are physically consistent when its pseudo-inertia (the
4 x 4 matrix of its mass distribution's second moments) is positive definite: positive
mass, positive definite rotational inertia and the triangle inequalities at once.
:func:`consistent` keeps a least-squares estimate that is, and otherwise fits again over
the consistent set, each body in Pinocchio's log-Cholesky parameters and friction bounded
at 0 (private: :mod:`pd_ilc.ilc.identification` says why).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validation import FloatArray
from ..errors import IdentificationError

#: The thinnest body a consistent fit may return: the extent of its mass along each
#: principal axis (the diagonal of its pseudo-inertia's Cholesky factor) [m].
MIN_EXTENT = 1e-4
#: An estimate of friction below -this many standard deviations is refused, not clipped.
NEGATIVE_FRICTION_SIGMAS = 3.0


def pseudo_inertia_eigenvalues(parameters: ArrayLike) -> FloatArray:
    """(4,) eigenvalues of a body's pseudo-inertia (all > 0: physically consistent)."""
    matrix = pin.PseudoInertia.FromDynamicParameters(np.asarray(parameters, float)).toMatrix()
    return np.linalg.eigvalsh(0.5 * (matrix + matrix.T))


def _log_cholesky(parameters: FloatArray) -> FloatArray:
    """Log-Cholesky parameters of the nearest body with a positive definite pseudo-inertia."""
    matrix = pin.PseudoInertia.FromDynamicParameters(np.asarray(parameters, float)).toMatrix()
    values, vectors = np.linalg.eigh(0.5 * (matrix + matrix.T))
    floor = 1e-6 * max(float(np.abs(values).max()), 1e-12)
    matrix = (vectors * np.maximum(values, floor)) @ vectors.T
    flip = np.eye(4)[::-1]
    upper = flip @ np.linalg.cholesky(flip @ matrix @ flip) @ flip  # J = U U^T
    scale = upper[3, 3]
    u = upper / scale
    return np.array(
        [
            np.log(scale),
            np.log(u[0, 0]),
            np.log(u[1, 1]),
            np.log(u[2, 2]),
            u[0, 1],
            u[1, 2],
            u[0, 2],
            u[0, 3],
            u[1, 3],
            u[2, 3],
        ]
    )


def consistent(
    estimate: FloatArray,
    covariance: FloatArray,
    factor: FloatArray,
    urdfs: Sequence[FloatArray],
    friction: bool,
    names: Sequence[str],
) -> tuple[FloatArray, str]:
    """The estimate itself if physically consistent, else the constrained fit's.

    Args:
        estimate: (p,) the least-squares estimate: ten parameters per body (what it adds to
            its URDF part), then the friction coefficients.
        covariance: (p, p) its covariance.
        factor: (p, p) R with |R (x - estimate)|^2 how much worse x fits.
        urdfs: (10,) the URDF's part of each body (zero for a payload).
        friction: whether the friction coefficients follow the bodies.
        names: the parameters' names, for messages.

    Returns:
        The consistent estimate and how it was made (``"least squares"``,
        ``"log-Cholesky"``).

    Raises:
        IdentificationError: friction below -:data:`NEGATIVE_FRICTION_SIGMAS` sigma.
    """
    std = np.sqrt(np.diag(covariance))
    n_bodies = len(urdfs)
    if friction:
        coefficients = estimate[10 * n_bodies :]
        sigmas = std[10 * n_bodies :]
        negative = coefficients < -NEGATIVE_FRICTION_SIGMAS * sigmas
        if negative.any():
            bad = [
                f"{names[10 * n_bodies + i]} = {coefficients[i]:.4g} +- {sigmas[i]:.2g}"
                for i in np.nonzero(negative)[0]
            ]
            raise IdentificationError(
                f"the fit gives negative friction, {', '.join(bad)}: friction would feed "
                "energy into the arm, so the model does not fit these trials (a torque "
                "recorded with the wrong sign, another hold than the controller's, or a "
                "payload or link missing from the set)",
                parameters=tuple(names[10 * n_bodies + i] for i in np.nonzero(negative)[0]),
            )
    totals = [urdf + estimate[10 * i : 10 * (i + 1)] for i, urdf in enumerate(urdfs)]
    inside = all(pseudo_inertia_eigenvalues(total).min() > 0 for total in totals)
    if inside and (not friction or np.all(estimate[10 * n_bodies :] >= 0)):
        return estimate, "least squares"
    from scipy.optimize import least_squares

    # The residual's square is |R (x - estimate)|^2 + const, R^T R = A^T A. For fixed
    # inertial parameters the best friction is linear in them, so the fit over the bodies
    # alone goes through the Schur complement of the friction block (10 parameters a body,
    # not the whole set); friction follows. Only if it then came out negative is the whole
    # set fitted with friction bounded at 0.
    n_inertial = 10 * n_bodies
    hessian = factor.T @ factor
    if friction:
        coupling = np.linalg.solve(
            hessian[n_inertial:, n_inertial:], hessian[n_inertial:, :n_inertial]
        )
        reduced = hessian[:n_inertial, :n_inertial] - hessian[:n_inertial, n_inertial:] @ coupling
    else:
        coupling = np.zeros((0, n_inertial))
        reduced = hessian
    reduced_factor = np.linalg.cholesky(0.5 * (reduced + reduced.T)).T

    lowest = np.tile(np.r_[-50.0, np.full(3, np.log(MIN_EXTENT)), np.full(6, -50.0)], n_bodies)

    def bodies_of(theta: FloatArray) -> FloatArray:
        # Clipped: a trial step must not overflow exp (e^50 is beyond any body's scale),
        # and no body is thinner than MIN_EXTENT (strictly consistent, not on the edge).
        theta = np.clip(theta, lowest, 50.0)
        return np.concatenate(
            [
                np.array(
                    pin.LogCholeskyParameters(theta[10 * i : 10 * (i + 1)]).toDynamicParameters()
                )
                - urdf
                for i, urdf in enumerate(urdfs)
            ]
        )

    def jacobian(theta: FloatArray) -> FloatArray:
        theta = np.clip(theta, lowest, 50.0)
        inner = np.zeros((n_inertial, n_inertial))
        for i in range(n_bodies):
            part = slice(10 * i, 10 * (i + 1))
            inner[part, part] = pin.LogCholeskyParameters(theta[part]).calculateJacobian()
        return reduced_factor @ inner

    target = estimate[:n_inertial]
    solution = least_squares(
        lambda theta: reduced_factor @ (bodies_of(theta) - target),
        np.concatenate([_log_cholesky(total) for total in totals]),
        jac=jacobian,
        method="lm",
        # A body on the boundary (a point mass: a singular pseudo-inertia) is reached only
        # as log-Cholesky parameters run to -inf: stop when the cost changes by 1e-4 of
        # itself, far below one unit of chi-square.
        ftol=1e-4,
    )
    inertial = bodies_of(solution.x)
    solution.x = np.clip(solution.x, lowest, 50.0)
    rest = estimate[n_inertial:] - coupling @ (inertial - target)
    if not friction or np.all(rest >= 0):
        return np.concatenate([inertial, rest]), "log-Cholesky"
    return _bounded(estimate, factor, urdfs, solution.x, np.maximum(rest, 0.0)), "log-Cholesky"


def _bounded(
    estimate: FloatArray,
    factor: FloatArray,
    urdfs: Sequence[FloatArray],
    theta: FloatArray,
    friction: FloatArray,
) -> FloatArray:
    """The consistent fit of the whole set with friction bounded at 0 (from a start)."""
    from scipy.optimize import least_squares

    n_inertial = 10 * len(urdfs)

    def unpack(x: FloatArray) -> FloatArray:
        parts = [
            np.array(pin.LogCholeskyParameters(x[10 * i : 10 * (i + 1)]).toDynamicParameters())
            - urdf
            for i, urdf in enumerate(urdfs)
        ]
        return np.concatenate([*parts, x[n_inertial:]])

    def jacobian(x: FloatArray) -> FloatArray:
        inner = np.eye(x.size)
        for i in range(len(urdfs)):
            part = slice(10 * i, 10 * (i + 1))
            inner[part, part] = pin.LogCholeskyParameters(x[part]).calculateJacobian()
        return factor @ inner

    # Bounds on the log-Cholesky parameters keep the trust region's trial steps from
    # overflowing exp (e^-50 is far below any body's scale), and every body at least
    # MIN_EXTENT thick.
    lower = np.full(estimate.size, -50.0)
    for i in range(len(urdfs)):
        lower[10 * i + 1 : 10 * i + 4] = np.log(MIN_EXTENT)
    upper = np.full(estimate.size, 50.0)
    lower[n_inertial:], upper[n_inertial:] = 0.0, np.inf
    start = np.clip(np.concatenate([theta, friction]), lower, upper)
    solution = least_squares(
        lambda x: factor @ (unpack(x) - estimate),
        start,
        jac=jacobian,
        bounds=(lower, upper),
        x_scale="jac",
        ftol=1e-4,
    )
    result: FloatArray = unpack(solution.x)
    return result


__all__ = ["MIN_EXTENT", "NEGATIVE_FRICTION_SIGMAS", "consistent", "pseudo_inertia_eigenvalues"]
