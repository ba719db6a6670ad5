"""An identification's confidence box: every identified parameter within +-K sigma.

:func:`confidence_box` turns an :class:`~pd_ilc.ilc.identified.Identification` into the
:class:`~pd_ilc.model.parameter_set.ParameterSet` a robust certificate
(:func:`~pd_ilc.analysis.robust.certify_robust`) searches: one range per identified
parameter with a nonzero standard deviation, ``estimate - K std .. estimate + K std``
(:mod:`pd_ilc.model.estimate_ranges`). The plant at a point of the box is the identified
robot (:meth:`~pd_ilc.ilc.identified.Identification.robot_model`) with those parameters
moved.

Every plant of the box must be physical, so the box is refused (never clipped) where it
is not, with the largest K at which it would be:

- a mass (a payload's, a link body's) that reaches 0 at -K sigma;
- a joint's friction coefficient that goes negative at -K sigma;
- a body whose pseudo-inertia (:class:`pinocchio.PseudoInertia`, the 4 x 4 second moments
  of its mass: positive definite if and only if the ten parameters are those of a real
  body) is not positive definite at a vertex of the box. The pseudo-inertia is linear in
  the parameters, so the box is consistent exactly when every vertex is: 2^k vertices for
  the k varied parameters of the body.

A log-Cholesky fit (``Identification.consistency``) leaves its estimate on the edge of the
consistent set, where no box around it stays consistent; then leave that body's inertial
parameters out of the box (``vary``), or identify from trials that excite them more.
"""

from __future__ import annotations

import fnmatch
import itertools
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .._validation import FloatArray
from ..errors import ConfigError
from ..ilc.identified import Identification, InertialEstimate
from ..model.estimate_ranges import INERTIAL_NAMES, FrictionRange, InertialParameterRange
from ..model.parameter_set import ParameterRange, ParameterSet


def confidence_box(
    identification: Identification, sigma: float, *, vary: Sequence[str] | None = None
) -> ParameterSet:
    """The box of +-``sigma`` standard deviations about the identification's estimates.

    Args:
        identification: what :func:`~pd_ilc.ilc.identification.identify` found.
        sigma: the half-width K in standard deviations (> 0, finite).
        vary: the parameters the box ranges over, by the identification's names or
            shell-style patterns (``"payload.m"``, ``"*.viscous"``); default every
            parameter with a nonzero standard deviation. The others stay at their
            estimates.

    Returns:
        One range per varied parameter, in the identification's order.

    Raises:
        ConfigError: a bad ``sigma``, a pattern that names no parameter, no parameter with
            a nonzero standard deviation, or a box that leaves the physical values (the
            parameter, its value at the box's end and the largest sigma that would do).
    """
    if not isinstance(identification, Identification):
        raise ConfigError(
            "identification must be an Identification (Identification.load(path)), got "
            f"{type(identification).__name__}",
            name="identification",
            value=type(identification).__name__,
        )
    k = _sigma(sigma)
    names = identification.parameter_names
    chosen = _chosen(identification, vary)
    ranges: list[ParameterRange] = []
    for body in _bodies(identification):
        prefix = "payload" if body.kind == "payload" else body.name
        indices = [i for i, n in enumerate(INERTIAL_NAMES) if f"{prefix}.{n}" in chosen]
        _check_body(prefix, body, indices, k)
        frame = body.name if body.kind == "payload" else body.joint
        for i in indices:
            ranges.append(
                InertialParameterRange(
                    body=prefix,
                    frame=frame,
                    parameter=INERTIAL_NAMES[i],
                    body_estimate=tuple(body.parameters.tolist()),
                    low=float(body.parameters[i] - k * body.std[i]),
                    high=float(body.parameters[i] + k * body.std[i]),
                )
            )
    friction = identification.friction
    if friction is not None:
        for coefficient in ("viscous", "coulomb"):
            values = getattr(friction.friction, coefficient)
            stds = getattr(friction, f"{coefficient}_std")
            for joint, value, std in zip(identification.joint_names, values, stds, strict=True):
                name = f"{joint}.{coefficient}"
                if name not in chosen:
                    continue
                low = float(value - k * std)
                if low < 0.0:
                    raise ConfigError(
                        f"{name} = {value:.4g} - {k:g} x {std:.3g} = {low:.4g} at -{k:g} sigma: "
                        f"a friction coefficient must be >= 0; lower sigma (--sigma) to at "
                        f"most {value / std:.4g}, or leave {name} out of the box (vary, --vary)",
                        name=name,
                        value=low,
                    )
                ranges.append(
                    FrictionRange(
                        joint=joint,
                        coefficient=coefficient,
                        estimate=float(value),
                        low=low,
                        high=float(value + k * std),
                    )
                )
    order = {n: i for i, n in enumerate(names)}
    ranges.sort(key=lambda r: order.get(r.target, len(order)))
    return ParameterSet(tuple(ranges))


def _sigma(sigma: float) -> float:
    number = isinstance(sigma, int | float | np.integer | np.floating)
    k = float(sigma) if number and not isinstance(sigma, bool) else float("nan")
    if not np.isfinite(k) or k <= 0.0:
        raise ConfigError(
            f"sigma (the box's half-width in standard deviations) must be a finite number "
            f"> 0, e.g. 2, got {sigma!r}",
            name="sigma",
            value=sigma,
        )
    return k


def _bodies(identification: Identification) -> list[InertialEstimate]:
    payload = [] if identification.payload is None else [identification.payload]
    return [*payload, *identification.links]


def _chosen(identification: Identification, vary: Sequence[str] | None) -> set[str]:
    names = identification.parameter_names
    std = dict(zip(names, identification.std.tolist(), strict=True))
    uncertain = [n for n in names if std[n] > 0.0]
    if vary is None:
        chosen = set(uncertain)
    else:
        if isinstance(vary, str):
            vary = [vary]
        chosen = set()
        for pattern in vary:
            matched = fnmatch.filter(names, str(pattern))
            if not matched:
                raise ConfigError(
                    f"{pattern!r} names no identified parameter; the identification's are "
                    f"{list(names)}",
                    name="vary",
                    value=pattern,
                )
            chosen.update(n for n in matched if std[n] > 0.0)
    if not chosen:
        raise ConfigError(
            "no chosen identified parameter has a nonzero standard deviation, so the box "
            "would be one plant; certify the identified robot itself, or vary other "
            "parameters",
            name="vary",
            value=None if vary is None else list(vary),
        )
    return chosen


def _pseudo(parameters: FloatArray) -> FloatArray:
    matrix = pin.PseudoInertia.FromDynamicParameters(np.asarray(parameters, float)).toMatrix()
    return np.asarray(0.5 * (matrix + matrix.T))


def largest_consistent_sigma(
    parameters: FloatArray, std: FloatArray, indices: Sequence[int]
) -> tuple[float, tuple[int, ...]]:
    """The largest K at which a body's box keeps a positive definite pseudo-inertia.

    The pseudo-inertia J is linear in the parameters: at the vertex ``s`` (one sign per
    varied parameter) it is J0 + K D_s, positive definite for K below
    1 / lambda_max(-J0^-1/2 D_s J0^-1/2) (no bound where that eigenvalue is <= 0).

    Args:
        parameters: (10,) the body's estimate (its J0 positive definite).
        std: (10,) their standard deviations.
        indices: the varied parameters.

    Returns:
        The largest K (``inf``: every K), and the signs of the vertex that limits it.
    """
    j0 = _pseudo(parameters)
    factor = np.linalg.cholesky(j0)
    inverse = np.linalg.inv(factor)
    limit, limiting = np.inf, tuple(1 for _ in indices)
    for signs in itertools.product((-1, 1), repeat=len(indices)):
        step = np.zeros(10)
        step[list(indices)] = np.array(signs, float) * std[list(indices)]
        lam = float(np.linalg.eigvalsh(-inverse @ _pseudo(step) @ inverse.T).max())
        if lam > 0.0 and 1.0 / lam < limit:
            limit, limiting = 1.0 / lam, tuple(signs)
    return limit, limiting


def _check_body(prefix: str, body: InertialEstimate, indices: list[int], k: float) -> None:
    if not indices:
        return
    mass, std_mass = float(body.parameters[0]), float(body.std[0])
    if 0 in indices and mass - k * std_mass <= 0.0:
        raise ConfigError(
            f"{prefix}.m = {mass:.4g} - {k:g} x {std_mass:.3g} = {mass - k * std_mass:.4g} kg "
            f"at -{k:g} sigma: a mass must be > 0; lower sigma (--sigma) to below "
            f"{mass / std_mass:.4g}, or leave {prefix}.m out of the box (vary, --vary)",
            name=f"{prefix}.m",
            value=mass - k * std_mass,
        )
    eigenvalues = np.linalg.eigvalsh(_pseudo(body.parameters))
    if eigenvalues.min() <= 0.0:
        raise ConfigError(
            f"the identified {prefix} is not a physical body (its pseudo-inertia's smallest "
            f"eigenvalue is {eigenvalues.min():.3g}); identify it again",
            name=prefix,
            value=float(eigenvalues.min()),
        )
    limit, signs = largest_consistent_sigma(body.parameters, body.std, indices)
    if limit <= k:
        # the mass and first moment alone often stay consistent where the rotational
        # inertia (the least excited) does not
        moments = [i for i in indices if i < 4]
        alone = ""
        if len(moments) < len(indices) and moments:
            bound, _ = largest_consistent_sigma(body.parameters, body.std, moments)
            if bound > k:
                alone = f"; its mass and first moment alone stay consistent: '{prefix}.m*'"
        vertex = ", ".join(
            f"{prefix}.{INERTIAL_NAMES[i]} {'+' if s > 0 else '-'}{k:g} sigma"
            for i, s in zip(indices, signs, strict=True)
        )
        raise ConfigError(
            f"the {prefix}'s inertial parameters at {k:g} sigma are no physical body at the "
            f"box's vertex ({vertex}): its pseudo-inertia is not positive definite there; "
            f"lower sigma (--sigma) to below {limit:.3g}, leave {prefix}'s inertial "
            f"parameters out of the box or vary fewer of them (vary, --vary{alone}), or "
            "identify from trials that excite them more",
            name=prefix,
            value=k,
        )


__all__ = ["confidence_box", "largest_consistent_sigma"]
