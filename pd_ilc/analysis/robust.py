"""A robust certificate: the worst trial-to-trial map of a law over a set of plants.

The law keeps its model (the nominal robot, the one a model-based law learns from); the
plant ranges over a box of parameters (:class:`~pd_ilc.model.parameter_set.ParameterSet`:
payloads, scaled links). At a point theta of the box the missing feedforward obeys, to
first order along qd,

    d_{j+1} = A_j(theta) d_j,   A_j(theta) = R - L_j G_j(theta)

with ``L_j`` built from the law's model as :func:`~.certificate.learning_operator` builds
it (the PD-type laws' L does not depend on a model at all; norm-optimal and gradient ILC's
does) and ``G_j(theta)`` the lifted model of the plant at theta (:mod:`pd_ilc.ilc.lifted`,
through its forward and adjoint sweeps only). Its induced 2-norm and spectral radius come
from :func:`~.map_norm.map_norm_and_radius`, the radius by ARPACK wherever L and G come
from different models (A is then similar to no symmetric matrix), starting from the
eigenvector found at the nearest point already evaluated. A norm-optimal law's L is
factored once (its Riccati recursion depends on the law's model only,
:mod:`pd_ilc.ilc.laws.norm_optimal_factor`), so each product with A costs a few sweeps.

**The worst case over the box** is searched in one of two ways (``search``), then
``refine`` rounds halve the spacing next to the point of the largest norm, along each
parameter, for the trial pair that attained it:

- ``"grid"``: ``grid`` evenly spaced values per parameter (ends included, every trial pair
  with its own gains): ``grid ** n`` points for n parameters;
- ``"axes"``: for boxes of many parameters (an identification's confidence box), a search
  that grows linearly with n: the box's nominal point (a range's middle where its nominal
  value lies outside it), each parameter alone at either end of its range (2 n + 1
  points), then the vertex every parameter's worse end points to; refinement then moves
  the worst point's parameters halfway back to the centre where nothing lies between. It
  finds the worst vertex where the norm grows monotonically along each parameter and the
  parameters' effects add, which nothing checks: the result says so.

By default nothing bounds the norm between the points evaluated: the result is labelled
``"grid only"`` (or ``"axes and worst vertex only"``) with its resolution, the spacing
left on each side of the worst point. With ``curvature=True`` (the grid search, at least 3
values along every parameter) the norm over every grid cell is bounded by the cell's
largest vertex norm plus ``sum_i h_i^2 / 8 kappa_i``, with ``kappa_i`` the curvature of A
along parameter i estimated from second differences on the grid (:mod:`.robust_bound`):
an estimate, not a proof (a second difference averages the second derivative), labelled
``"curvature estimate"``.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._arguments import check_arguments
from .._files import atomic_write_text, storage_faults
from .._validation import check_one_of, whole_number
from ..errors import ConfigError
from ..ilc.laws import LearningLaw
from ..ilc.laws.model_based import ModelBasedLaw
from ..ilc.lifted import LiftedModel, lift_desired
from ..model.controller import JointController
from ..model.parameter_set import ParameterSet
from ..model.robot import RobotModel
from ..model.trajectory import Trajectory
from ..sim.result import time_grid
from ._learning import learning_operator
from .map_norm import ITERATIONS, MapEstimate, map_estimate
from .robust_bound import CURVATURE, CurvatureBound, curvature_bound

#: What bounds the norm between grid points by default: nothing (see ``curvature``).
GRID_ONLY = "grid only"
#: What bounds it after the axis search: nothing either, and only axes and one vertex seen.
AXES_ONLY = "axes and worst vertex only"
#: The searches of the box: a tensor grid, or the axes and the worst vertex.
SEARCHES = ("grid", "axes")
#: The most points a grid search evaluates (each one a lifted model and a norm: seconds).
MAX_GRID_POINTS = 10_000

#: Lanczos stops once its top Ritz pair's residual is below this fraction of the value
#: (the norm is then within it of a singular value; see :func:`~.map_norm.map_estimate`).
TOLERANCE = 1e-10


@dataclass(frozen=True)
class RobustPoint:
    """The map at one point of the parameter box.

    Attributes:
        values: one value per parameter (in the set's order and units).
        norm: the largest induced 2-norm of A_j(theta) over the trial pairs evaluated here.
        spectral_radius: the largest spectral radius over them.
        trial: the pair j -> j+1 of that norm.
        refined: whether a refinement round added the point (then only the worst pair
            was evaluated at it).
        products: forward plus adjoint sweeps spent here.
    """

    values: tuple[float, ...]
    norm: float
    spectral_radius: float
    trial: int
    refined: bool
    products: int

    def to_dict(self) -> dict[str, object]:
        """JSON-able form."""
        return {
            "values": list(self.values),
            "norm": self.norm,
            "spectral_radius": self.spectral_radius,
            "trial": self.trial,
            "refined": self.refined,
            "products": self.products,
        }


@dataclass(frozen=True)
class RobustCertificate:
    """The worst case of a law's trial-to-trial map over a box of plants.

    Attributes:
        law: the law's name.
        n_steps: grid samples N of a trial.
        parameters: the box.
        points: every point evaluated, the grid's (or the axes') first, in order.
        grid: values per parameter of the first grid (the axis search: 3, the range's
            ends and its nominal value).
        refinements: refinement rounds run.
        pairs: the trial pairs evaluated on the first grid (one per distinct gains).
        bound: what bounds the norm between the points: :data:`GRID_ONLY` or
            :data:`AXES_ONLY` (nothing), or :data:`~.robust_bound.CURVATURE` (an estimate
            from the curvature, in :attr:`between`).
        between: the bound between grid points, or None (grid only).
        warnings: plain-language findings.
        search: how the box was searched (:data:`SEARCHES`).
    """

    law: str
    n_steps: int
    parameters: ParameterSet
    points: tuple[RobustPoint, ...]
    grid: tuple[int, ...]
    refinements: int
    pairs: tuple[int, ...]
    bound: str = GRID_ONLY
    between: CurvatureBound | None = None
    warnings: tuple[str, ...] = ()
    search: str = "grid"

    def __post_init__(self) -> None:
        if not self.points:
            raise ConfigError("a robust certificate needs at least one point", name="points")
        check_one_of(self.search, SEARCHES, "search")

    @property
    def worst(self) -> RobustPoint:
        """The point of the largest norm (the worst case found)."""
        return max(self.points, key=lambda p: p.norm)

    @property
    def norm(self) -> float:
        """The worst-case induced 2-norm over the points."""
        return self.worst.norm

    @property
    def worst_radius(self) -> RobustPoint:
        """The point of the largest spectral radius."""
        return max(self.points, key=lambda p: p.spectral_radius)

    @property
    def spectral_radius(self) -> float:
        """The worst-case spectral radius over the points."""
        return self.worst_radius.spectral_radius

    @property
    def monotonic(self) -> bool:
        """Every plant of the grid contracts ``||d||`` in every trial (norm < 1)."""
        return self.norm < 1.0

    @property
    def convergent(self) -> bool:
        """Every plant of the grid converges asymptotically (radius < 1)."""
        return self.spectral_radius < 1.0

    @property
    def verdict(self) -> str:
        """``"monotonic"``, ``"asymptotic"`` (radius < 1 <= norm) or ``"not convergent"``."""
        if self.monotonic:
            return "monotonic"
        return "asymptotic" if self.convergent else "not convergent"

    @property
    def resolution(self) -> tuple[float, ...]:
        """Per parameter, the largest gap to an evaluated neighbour of the worst point.

        Along each parameter through the worst point (the others held): how far the search
        leaves unexplored on either side of it, in the parameter's unit (up to the range's
        end where no point on that side was evaluated: after the axis search, a vertex's
        resolution is its ranges' widths).
        """
        worst = self.worst.values
        out = []
        for i, item in enumerate(self.parameters.ranges):
            line = sorted(
                {
                    p.values[i]
                    for p in self.points
                    if all(p.values[k] == worst[k] for k in range(len(worst)) if k != i)
                }
            )
            at = line.index(worst[i])
            below = line[at - 1] if at > 0 else item.low
            above = line[at + 1] if at + 1 < len(line) else item.high
            out.append(max(worst[i] - below, above - worst[i], 0.0))
        return tuple(out)

    def to_dict(self) -> dict[str, object]:
        """JSON-able form."""
        names = self.parameters.names
        return {
            "law": self.law,
            "n_steps": self.n_steps,
            "parameters": self.parameters.describe(),
            "search": self.search,
            "grid": list(self.grid),
            "refinements": self.refinements,
            "pairs": list(self.pairs),
            "bound": self.bound,
            "bound_norm": None if self.between is None else self.between.norm,
            "curvature": None
            if self.between is None
            else dict(zip(names, self.between.curvature, strict=True)),
            "bound_cell": None
            if self.between is None
            else {
                "low": dict(zip(names, self.between.cell, strict=True)),
                "widths": dict(zip(names, self.between.widths, strict=True)),
            },
            "resolution": dict(zip(names, self.resolution, strict=True)),
            "norm": self.norm,
            "worst": dict(zip(names, self.worst.values, strict=True)),
            "worst_trial": self.worst.trial,
            "spectral_radius": self.spectral_radius,
            "worst_radius": dict(zip(names, self.worst_radius.values, strict=True)),
            "verdict": self.verdict,
            "monotonic": self.monotonic,
            "convergent": self.convergent,
            "points": [p.to_dict() for p in self.points],
            "warnings": list(self.warnings),
        }

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as a JSON file (atomically); return its path."""
        target = Path(path)
        with storage_faults(target):
            atomic_write_text(target, json.dumps(self.to_dict(), indent=2) + "\n")
        return target


def _gain_key(law: LearningLaw, trial: int, nv: int) -> tuple[float, ...]:
    g = law.gains(trial, nv)
    return tuple(np.concatenate([g.kp.ravel(), g.kd.ravel()]))


def _refined(
    points: dict[tuple[float, ...], RobustPoint],
    worst: RobustPoint,
    nominal: tuple[float, ...] | None = None,
) -> list[tuple[float, ...]]:
    """Midpoints between the worst point and its evaluated neighbours along each parameter.

    With ``nominal`` (the axis search), a side with no evaluated neighbour takes the
    nominal value as one when it lies on that side (a vertex: halfway back to the centre).
    """
    new: list[tuple[float, ...]] = []
    w = worst.values
    for i in range(len(w)):
        line = sorted({v[i] for v in points if all(v[k] == w[k] for k in range(len(w)) if k != i)})
        if nominal is not None and nominal[i] not in line:
            lower = [v for v in line if v < w[i]]
            upper = [v for v in line if v > w[i]]
            if (not lower and nominal[i] < w[i]) or (not upper and nominal[i] > w[i]):
                line = sorted([*line, nominal[i]])
        at = line.index(w[i])
        for side in (at - 1, at + 1):
            if 0 <= side < len(line):
                mid = 0.5 * (line[side] + w[i])
                if mid not in line:
                    point = (*w[:i], mid, *w[i + 1 :])
                    if point not in points and point not in new:
                        new.append(point)
    return new


def certify_robust(
    robot: RobotModel,
    trajectory: Trajectory,
    law: LearningLaw,
    parameters: ParameterSet,
    *,
    n_trials: int,
    duration: float,
    dt: float,
    grid: int | tuple[int, ...] = 5,
    refine: int = 2,
    iterations: int = ITERATIONS,
    progress: Callable[[RobustPoint], None] | None = None,
    controller: JointController | None = None,
    search: str = "grid",
    curvature: bool = False,
) -> RobustCertificate:
    """The worst case of ``law``'s map A_j(theta) = R - L_j G_j(theta) over a box of plants.

    Args:
        robot: the nominal robot (what the law's model is, unless the law carries its own).
        trajectory: qd(t).
        law: a law whose update is linear in the error (:mod:`.certificate`).
        parameters: the box of plant parameters (each plant is ``parameters.plant(robot,
            theta)``).
        n_trials: trials of the run (>= 2); the pairs j -> j+1 with distinct gains are
            evaluated.
        duration: trial length [s].
        dt: grid step [s].
        grid: values per parameter (>= 2, ends included): one number, or one per parameter
            (the grid search only).
        refine: rounds that halve the spacing next to the worst point (>= 0).
        iterations: Lanczos steps per operator (:func:`~.map_norm.map_norm_and_radius`).
        progress: called with each point once evaluated.
        controller: the arm's joint controller: with ``hold = "zoh"`` every G (the
            plant's and the law's model's) is the sampled loop's lifted model; None: the
            continuous PD.
        search: ``"grid"`` (the tensor grid, ``grid ** n`` points) or ``"axes"`` (the
            nominal point, each parameter alone at its range's ends, then the vertex of
            every parameter's worse end: 2 n + 2 points), see the module docstring.
        curvature: also bound the norm between the grid points, from the curvature of A
            estimated by second differences (:mod:`.robust_bound`; the grid search only,
            with >= 3 values per parameter, else the result stays grid only). It costs a
            lift per point and a Lanczos run per second difference, about as much again
            as the grid.

    Returns:
        The robust certificate: no bound between the points evaluated, or with
        :attr:`RobustCertificate.between`.

    Raises:
        ConfigError: the law is not linear in the error, n_trials < 2, a bad grid, a bad
            refine count, an unknown search, a curvature that is not a bool, or a
            curvature bound asked of the axis search.
        RobotModelError: a range names a frame or link the robot lacks.
    """
    check_arguments(
        robot=robot, trajectory=trajectory, law=law, n_trials=n_trials, duration=duration, dt=dt
    )
    if not isinstance(parameters, ParameterSet):
        raise ConfigError(
            f"parameters must be a ParameterSet (e.g. ParameterSet((PayloadRange(frame="
            f"'tool0', low=0.0, high=3.0),))), got {type(parameters).__name__}",
            name="parameters",
            value=type(parameters).__name__,
        )
    if n_trials < 2:
        raise ConfigError(
            f"a certificate needs at least 2 trials (one pair), got {n_trials}",
            name="n_trials",
            value=n_trials,
        )
    rounds = whole_number(refine, "refine", what="a number of refinement rounds >= 0")
    if not isinstance(curvature, bool):
        raise ConfigError(
            f"curvature must be True (bound the norm between grid points) or False (grid "
            f"only), got {curvature!r}",
            name="curvature",
            value=curvature,
        )
    if curvature and search != "grid":
        raise ConfigError(
            "the curvature bound between points needs the grid search (second differences "
            f"along every parameter), not search={search!r}; give search='grid' (--search "
            "grid) or drop curvature (--curvature)",
            name="curvature",
            value=search,
        )
    check_one_of(search, SEARCHES, "search")
    counts = parameters.counts(grid) if search == "grid" else (3,) * parameters.size
    total = int(np.prod(counts, dtype=float)) if search == "grid" else 2 * parameters.size + 2
    if total > MAX_GRID_POINTS:
        raise ConfigError(
            f"a grid of {' x '.join(map(str, counts))} values over {parameters.size} parameters "
            f"is {float(total):.3g} points (at most {MAX_GRID_POINTS}); search the box along "
            f"its axes (search='axes', --search axes: {2 * parameters.size + 2} points), or "
            "grid fewer parameters or values",
            name="grid",
            value=list(counts),
        )
    parameters.check(robot)
    nv = robot.nv
    law.check(n_trials, nv)
    t = time_grid(duration, dt)
    # The law's L comes from its own model; the PD-type laws' L needs none.
    model_based = isinstance(law, ModelBasedLaw)
    model_robot = law.robot if isinstance(law, ModelBasedLaw) else robot
    pairs: dict[tuple[float, ...], int] = {}
    for j in range(n_trials - 1):
        pairs.setdefault(_gain_key(law, j, nv), j)
    learns: dict[tuple[float, ...], Any] = {}

    def lifted(plant: RobotModel, j: int) -> LiftedModel:
        # The one place a plant becomes its G: the certificate reads it only through
        # LiftedModel.apply / adjoint (and the diagonal blocks of a sample-by-sample law).
        g = law.gains(j, nv)
        return lift_desired(plant, trajectory, t, kp=g.kp, kd=g.kd, controller=controller)

    def learning(key: tuple[float, ...], plant_model: LiftedModel) -> Any:
        # The PD-type laws' L takes only the grid from a model: the plant's serves.
        if key not in learns:
            j = pairs[key]
            own = lifted(model_robot, j) if model_based else plant_model
            learns[key] = learning_operator(law, j, own, nv)
        return learns[key]

    # Per trial pair, the estimate of each evaluated point: ARPACK starts from the
    # eigenvector of the nearest evaluated neighbour (close plants, close eigenvectors).
    found: dict[tuple[float, ...], dict[tuple[float, ...], MapEstimate]] = {}
    widths = np.array([max(item.high - item.low, 1e-300) for item in parameters.ranges])

    def nearest(key: tuple[float, ...], values: tuple[float, ...]) -> MapEstimate | None:
        done = found.get(key)
        if not done:
            return None
        here = np.asarray(values) / widths
        at = min(done, key=lambda v: float(np.sum((np.asarray(v) / widths - here) ** 2)))
        return done[at]

    def evaluate(
        values: tuple[float, ...], keys: list[tuple[float, ...]], refined: bool
    ) -> RobustPoint:
        plant = parameters.plant(robot, values)
        best: tuple[float, float, int] | None = None
        radius_max, products = 0.0, 0
        for key in keys:
            j = pairs[key]
            model = lifted(plant, j)
            near = nearest(key, values)
            estimate = map_estimate(
                model,
                learning(key, model),
                iterations=iterations,
                matched=False,
                radius_start=None if near is None else near.radius_vector,
                tol=TOLERANCE,
            )
            found.setdefault(key, {})[values] = estimate
            norm, radius = estimate.norm, estimate.radius
            products += estimate.sweeps
            radius_max = max(radius_max, radius)
            if best is None or norm > best[0]:
                best = (norm, radius, j)
        assert best is not None
        point = RobustPoint(
            values=values,
            norm=best[0],
            spectral_radius=radius_max,
            trial=best[2],
            refined=refined,
            products=products,
        )
        if progress is not None:
            progress(point)
        return point

    evaluated: dict[tuple[float, ...], RobustPoint] = {}
    first = parameters.grid(counts) if search == "grid" else _axes(parameters)
    for values in first:
        evaluated[values] = evaluate(values, list(pairs), refined=False)
    nominal = None
    if search == "axes":
        nominal = _centre(parameters)
        vertex = _worse_vertex(parameters, evaluated)
        if vertex not in evaluated:
            evaluated[vertex] = evaluate(vertex, list(pairs), refined=False)
    done = 0
    for _ in range(rounds):
        worst = max(evaluated.values(), key=lambda p: p.norm)
        key = _gain_key(law, worst.trial, nv)
        new = _refined(evaluated, worst, nominal)
        if not new:
            break
        for values in new:
            evaluated[values] = evaluate(values, [key], refined=True)
        done += 1
    bound = None
    if curvature:
        recent: dict[tuple[tuple[float, ...], tuple[float, ...]], LiftedModel] = {}

        def model_of(values: tuple[float, ...], key: tuple[float, ...]) -> LiftedModel:
            # the triples along a line share points: keep the last few plants' models
            if (values, key) not in recent:
                if len(recent) >= 4:
                    del recent[next(iter(recent))]
                recent[values, key] = lifted(parameters.plant(robot, values), pairs[key])
            return recent[values, key]

        bound = curvature_bound(
            list(evaluated.values()), parameters.grid(counts), list(pairs),
            [item.high - item.low for item in parameters.ranges], model_of, learning,
            iterations=iterations, tol=TOLERANCE,
        )  # fmt: skip
    cert = RobustCertificate(
        law=law.name,
        n_steps=int(t.size),
        parameters=parameters,
        points=tuple(evaluated.values()),
        grid=counts,
        refinements=done,
        pairs=tuple(pairs.values()),
        bound=CURVATURE if bound is not None else (GRID_ONLY if search == "grid" else AXES_ONLY),
        between=bound,
        search=search,
    )
    return _with_warnings(cert)


def _centre(parameters: ParameterSet) -> tuple[float, ...]:
    """Each range's nominal value, or its middle where the nominal lies outside it."""
    return tuple(
        r.nominal if r.low <= r.nominal <= r.high else 0.5 * (r.low + r.high)
        for r in parameters.ranges
    )


def _axes(parameters: ParameterSet) -> list[tuple[float, ...]]:
    """The centre (:func:`_centre`), then each parameter alone at its low and its high end."""
    centre = _centre(parameters)
    points = [centre]
    for i, item in enumerate(parameters.ranges):
        for end in (item.low, item.high):
            point = _along(centre, i, end)
            if point not in points:
                points.append(point)
    return points


def _along(centre: tuple[float, ...], i: int, value: float) -> tuple[float, ...]:
    """``centre`` with parameter ``i`` at ``value``."""
    return (*centre[:i], value, *centre[i + 1 :])


def _worse_vertex(
    parameters: ParameterSet, evaluated: dict[tuple[float, ...], RobustPoint]
) -> tuple[float, ...]:
    """The vertex at each parameter's end of the larger norm (the high end on a tie)."""
    centre = _centre(parameters)
    vertex = []
    for i, item in enumerate(parameters.ranges):
        low, high = (evaluated[_along(centre, i, end)] for end in (item.low, item.high))
        vertex.append(item.low if low.norm > high.norm else item.high)
    return tuple(vertex)


def _with_warnings(cert: RobustCertificate) -> RobustCertificate:
    warnings = []
    low = [p for p in cert.points if p.norm < p.spectral_radius * (1.0 - 1e-9)]
    if low:
        warnings.append(
            f"at {len(low)} of {len(cert.points)} points the norm's Lanczos estimate is below "
            "the spectral radius (which no norm is): it has not converged; raise iterations"
        )
    worst, names, units = cert.worst, cert.parameters.names, cert.parameters.units
    at = ", ".join(
        f"{n} = {v:g} [{u}]" for n, v, u in zip(names, worst.values, units, strict=True)
    )
    if cert.verdict == "asymptotic":
        warnings.append(
            f"the norm reaches {cert.norm:.4g} >= 1 (at {at}, pair {worst.trial} -> "
            f"{worst.trial + 1}) while every radius is < 1: convergence, but with transient "
            "growth possible for those plants"
        )
    elif cert.verdict == "not convergent":
        r = cert.worst_radius
        at_r = ", ".join(f"{n} = {v:g}" for n, v in zip(names, r.values, strict=True))
        warnings.append(
            f"the spectral radius reaches {r.spectral_radius:.4g} >= 1 (at {at_r}): the law "
            "does not converge for every plant of the range"
        )
    edges = [
        f"{item.name} = {v:g} [{item.unit}]"
        for item, v in zip(cert.parameters.ranges, worst.values, strict=True)
        if v == item.high or (v == item.low and v != item.minimum)  # 0 kg: nothing beyond
    ]
    if edges:
        warnings.append(
            f"the largest norm is at the range's edge ({', '.join(edges)}): beyond the range "
            "it may be larger still"
        )
    return dataclasses.replace(cert, warnings=tuple(warnings))
