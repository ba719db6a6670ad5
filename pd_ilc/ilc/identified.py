"""What identification found: :class:`Identification` and the estimates it holds.

:func:`pd_ilc.ilc.identification.identify` produces one; the learning laws and
``pd-ilc identify`` read it. It holds the identified inertial parameters (a payload on a
frame, the bodies of chosen links), the identified joint friction, their standard
deviations, and a fit report per trial; it builds the identified
:class:`~pd_ilc.model.robot.RobotModel` (:meth:`Identification.robot_model`) and is saved
and loaded as JSON (:meth:`Identification.save`, :meth:`Identification.load`).

Inertial parameters are Pinocchio's ten dynamic parameters, in its order
(:data:`INERTIAL_NAMES`): the mass m [kg], the first moment m c [kg m] and the rotational
inertia about the frame's origin (not the centre of mass) [kg m^2], in the frame's axes.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._files import atomic_write_text, check_format, make_folder, storage_faults
from .._validation import FloatArray, as_float_array, check_finite, check_shape, frozen
from ..errors import ConfigError, HistoryFormatError
from ..model.estimate_ranges import INERTIAL_NAMES
from ..model.friction import JointFriction
from ..model.plant_changes import with_friction, with_payload
from ..model.robot import RobotModel

#: Where an inertial estimate sits: a payload on a frame, or a link's body.
KINDS = ("payload", "link")

FORMAT = "pd-ilc-identification"
FORMAT_VERSION = 1


def _vector(value: ArrayLike, shape: tuple[int | None, ...], name: str) -> FloatArray:
    return frozen(check_finite(check_shape(as_float_array(value, name), shape, name), name))


@dataclass(frozen=True, eq=False)
class InertialEstimate:
    """The identified inertial parameters of one body: a payload, or a link.

    Attributes:
        kind: ``"payload"`` (a rigid body the URDF lacks, attached at ``name``) or
            ``"link"`` (the body of the joint that moves link ``name``, with every link
            fixed to it).
        name: the frame (payload) or the link.
        joint: the joint whose body it loads.
        parameters: (10,) the identified dynamic parameters (:data:`INERTIAL_NAMES`): a
            payload's own, in the frame's axes about its origin; a link body's whole, in
            its joint's frame.
        std: (10,) their standard deviations (same units).
        urdf: (10,) the URDF's values (zero for a payload): ``parameters - urdf`` is what
            the trials added.
    """

    kind: str
    name: str
    joint: str
    parameters: FloatArray
    std: FloatArray
    urdf: FloatArray

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(
                f"inertial estimate kind {self.kind!r} is none of {list(KINDS)}",
                name="kind",
                value=self.kind,
            )
        for field in ("parameters", "std", "urdf"):
            object.__setattr__(self, field, _vector(getattr(self, field), (10,), field))

    @property
    def inertia(self) -> pin.Inertia:
        """The identified body as a Pinocchio spatial inertia."""
        return pin.Inertia.FromDynamicParameters(np.array(self.parameters))

    @property
    def mass(self) -> float:
        """The mass [kg]."""
        return float(self.parameters[0])

    @property
    def com(self) -> FloatArray:
        """(3,) the centre of mass in the frame [m]."""
        return frozen(np.array(self.inertia.lever))

    @property
    def rotational_inertia(self) -> FloatArray:
        """(3, 3) the rotational inertia about the centre of mass, frame axes [kg m^2]."""
        return frozen(np.array(self.inertia.inertia))

    def describe(self) -> dict[str, Any]:
        """JSON-able: the parameters by name, their std devs, the URDF's values."""
        return {
            "kind": self.kind,
            "name": self.name,
            "joint": self.joint,
            "parameters": dict(zip(INERTIAL_NAMES, self.parameters.tolist(), strict=True)),
            "std": dict(zip(INERTIAL_NAMES, self.std.tolist(), strict=True)),
            "urdf": dict(zip(INERTIAL_NAMES, self.urdf.tolist(), strict=True)),
            "mass": self.mass,
            "com": self.com.tolist(),
        }

    @classmethod
    def from_description(cls, entry: Mapping[str, Any]) -> InertialEstimate:
        """The estimate :meth:`describe` wrote."""
        return cls(
            kind=str(entry["kind"]),
            name=str(entry["name"]),
            joint=str(entry["joint"]),
            parameters=np.array([entry["parameters"][k] for k in INERTIAL_NAMES], float),
            std=np.array([entry["std"][k] for k in INERTIAL_NAMES], float),
            urdf=np.array([entry["urdf"][k] for k in INERTIAL_NAMES], float),
        )


@dataclass(frozen=True, eq=False)
class FrictionEstimate:
    """The identified joint friction and its standard deviations.

    Attributes:
        friction: the :class:`~pd_ilc.model.friction.JointFriction` (viscous [N m s/rad],
            Coulomb [N m], with the regularisation velocity the fit used).
        viscous_std: (nv,) standard deviations of the viscous coefficients [N m s/rad].
        coulomb_std: (nv,) standard deviations of the Coulomb levels [N m].
    """

    friction: JointFriction
    viscous_std: FloatArray
    coulomb_std: FloatArray

    def __post_init__(self) -> None:
        nv = self.friction.nv
        for field in ("viscous_std", "coulomb_std"):
            object.__setattr__(self, field, _vector(getattr(self, field), (nv,), field))

    def describe(self) -> dict[str, Any]:
        """JSON-able: the friction and its std devs."""
        return {
            **self.friction.describe(),
            "viscous_std": self.viscous_std.tolist(),
            "coulomb_std": self.coulomb_std.tolist(),
        }

    @classmethod
    def from_description(cls, entry: Mapping[str, Any]) -> FrictionEstimate:
        """The estimate :meth:`describe` wrote."""
        return cls(
            friction=JointFriction(
                entry["viscous"], entry["coulomb"], float(entry["velocity_scale"])
            ),
            viscous_std=entry["viscous_std"],
            coulomb_std=entry["coulomb_std"],
        )


@dataclass(frozen=True, eq=False)
class TrialFit:
    """How the identified model fits one trial.

    Attributes:
        trial: the trial's index (its number in its run, or its position among those given).
        n_samples: the samples of the trial the fit used (after the filter's edges and the
            decimation to the bandwidth's Nyquist rate).
        residual_rms: (nv,) RMS of the torque residual tau - tau_model per joint [N m].
        condition_number: of the trial's regressor, its columns scaled to unit norm (the
            trial alone; large means some parameters are barely told apart).
        poorly_excited: the parameters this trial's motion cannot excite (in the
            directions of the scaled regressor whose singular value is below
            :data:`~pd_ilc.ilc.identification.WEAK_EXCITATION` of the largest).
    """

    trial: int
    n_samples: int
    residual_rms: FloatArray
    condition_number: float
    poorly_excited: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "residual_rms", _vector(self.residual_rms, (None,), "rms"))
        object.__setattr__(self, "poorly_excited", tuple(str(p) for p in self.poorly_excited))

    def describe(self) -> dict[str, Any]:
        """JSON-able."""
        return {
            "trial": self.trial,
            "n_samples": self.n_samples,
            "residual_rms": self.residual_rms.tolist(),
            "condition_number": self.condition_number,
            "poorly_excited": list(self.poorly_excited),
        }

    @classmethod
    def from_description(cls, entry: Mapping[str, Any]) -> TrialFit:
        """The fit :meth:`describe` wrote."""
        return cls(
            trial=int(entry["trial"]),
            n_samples=int(entry["n_samples"]),
            residual_rms=entry["residual_rms"],
            condition_number=float(entry["condition_number"]),
            poorly_excited=tuple(entry["poorly_excited"]),
        )


@dataclass(frozen=True, eq=False)
class Identification:
    """Parameters identified from recorded trials, with their uncertainty and fit.

    Attributes:
        robot: the nominal robot's name.
        joint_names: the joints, in the order of the friction arrays and the residuals.
        parameter_names: the identified parameters, in the order of ``estimate``
            (``"payload.m"``, ``"<link>.Izz"``, ``"<joint>.viscous"``, ...).
        estimate: (p,) the identified values (payload: its own; link: the whole body's;
            friction: the coefficients).
        covariance: (p, p) their covariance, from the residuals of the least-squares fit
            (:func:`~pd_ilc.ilc.identification.identify`).
        payload: the identified payload, or None.
        links: the identified link bodies.
        friction: the identified joint friction, or None.
        trials: the fit report of each trial.
        bandwidth: the -3 dB bandwidth of the zero-phase differentiator [Hz].
        window: its Savitzky-Golay window [samples].
        hold: how the recorded torque was read: ``"zoh"`` (row k acts over [t_k, t_k+1))
            or ``"continuous"`` (the torque at t_k).
        consistency: how the estimate was made physically consistent:
            ``"least squares"`` (the least-squares estimate already was) or
            ``"log-Cholesky"`` (a constrained fit; the std devs are then those of the
            unconstrained estimate).
    """

    robot: str
    joint_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    estimate: FloatArray
    covariance: FloatArray
    payload: InertialEstimate | None
    links: tuple[InertialEstimate, ...]
    friction: FrictionEstimate | None
    trials: tuple[TrialFit, ...]
    bandwidth: float
    window: int
    hold: str
    consistency: str

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.parameter_names)
        p = len(names)
        object.__setattr__(self, "parameter_names", names)
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        object.__setattr__(self, "estimate", _vector(self.estimate, (p,), "estimate"))
        object.__setattr__(self, "covariance", _vector(self.covariance, (p, p), "covariance"))
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "trials", tuple(self.trials))

    @property
    def std(self) -> FloatArray:
        """(p,) the standard deviations of ``estimate``."""
        return frozen(np.sqrt(np.clip(np.diag(self.covariance), 0.0, None)))

    @property
    def residual_rms(self) -> FloatArray:
        """(nv,) RMS torque residual per joint over every trial's samples [N m]."""
        counts = np.array([fit.n_samples for fit in self.trials], dtype=np.float64)
        squares = np.array([fit.residual_rms**2 for fit in self.trials])
        return frozen(np.sqrt(counts @ squares / counts.sum()))

    def robot_model(self, nominal: RobotModel) -> RobotModel:
        """The identified robot: ``nominal`` with the payload, link bodies and friction.

        The payload is attached with :func:`~pd_ilc.model.plant_changes.with_payload`;
        each identified link body replaces the URDF's; the identified friction replaces the
        model's (:func:`~pd_ilc.model.plant_changes.with_friction`).

        Args:
            nominal: the robot the trials were identified on (not modified).

        Raises:
            ConfigError: ``nominal`` has other joints than the identification.
        """
        if tuple(nominal.joint_names) != self.joint_names:
            raise ConfigError(
                f"the identification is of joints {list(self.joint_names)}, robot "
                f"{nominal.name} has {list(nominal.joint_names)}; give the robot it was "
                "identified on",
                name="nominal",
                value=nominal.name,
            )
        robot = nominal
        if self.links:
            model = robot.model.copy()
            for link in self.links:
                model.inertias[model.getJointId(link.joint)] = link.inertia
            robot = dataclasses.replace(robot, model=model, name=f"{robot.name}(identified)")
        if self.payload is not None:
            payload = self.payload
            robot = with_payload(
                robot,
                payload.mass,
                payload.name,
                offset=payload.com,
                inertia=_symmetric(payload.rotational_inertia),
            )
        if self.friction is not None:
            robot = with_friction(robot, self.friction.friction)
        return robot

    def summary(self) -> dict[str, Any]:
        """JSON-able, short: each parameter's estimate and std dev, the residual per joint."""
        return {
            "parameters": dict(zip(self.parameter_names, self.estimate.tolist(), strict=True)),
            "std": dict(zip(self.parameter_names, self.std.tolist(), strict=True)),
            "residual_rms": self.residual_rms.tolist(),
            "consistency": self.consistency,
        }

    def describe(self) -> dict[str, Any]:
        """JSON-able: every estimate, std dev and fit report."""
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "parameter_names": list(self.parameter_names),
            "estimate": self.estimate.tolist(),
            "std": self.std.tolist(),
            "covariance": self.covariance.tolist(),
            "payload": None if self.payload is None else self.payload.describe(),
            "links": [link.describe() for link in self.links],
            "friction": None if self.friction is None else self.friction.describe(),
            "trials": [fit.describe() for fit in self.trials],
            "residual_rms": self.residual_rms.tolist(),
            "bandwidth_hz": self.bandwidth,
            "window": self.window,
            "hold": self.hold,
            "consistency": self.consistency,
        }

    def save(self, path: str | Path) -> Path:
        """Write the identification as JSON (atomically) and return the path."""
        target = Path(path)
        with storage_faults(target):
            make_folder(target.parent)
        atomic_write_text(target, json.dumps(self.describe(), indent=2) + "\n")
        return target

    @classmethod
    def load(cls, path: str | Path) -> Identification:
        """Read an identification :meth:`save` wrote.

        Raises:
            HistoryFormatError: not such a file, or damaged.
        """
        source = Path(path)
        try:
            document = json.loads(source.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise HistoryFormatError(f"{source} does not exist") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise HistoryFormatError(f"{source} cannot be read as JSON: {exc}") from exc
        check_format(document, source, "identification", FORMAT, FORMAT_VERSION)
        try:
            return cls(
                robot=str(document["robot"]),
                joint_names=tuple(document["joint_names"]),
                parameter_names=tuple(document["parameter_names"]),
                estimate=document["estimate"],
                covariance=document["covariance"],
                payload=None
                if document["payload"] is None
                else InertialEstimate.from_description(document["payload"]),
                links=tuple(InertialEstimate.from_description(e) for e in document["links"]),
                friction=None
                if document["friction"] is None
                else FrictionEstimate.from_description(document["friction"]),
                trials=tuple(TrialFit.from_description(e) for e in document["trials"]),
                bandwidth=float(document["bandwidth_hz"]),
                window=int(document["window"]),
                hold=str(document["hold"]),
                consistency=str(document["consistency"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise HistoryFormatError(
                f"{source} lacks an entry or holds a wrong one ({exc}); write it again with "
                "Identification.save"
            ) from exc


def _symmetric(matrix: FloatArray) -> FloatArray:
    """``matrix`` symmetrised (rounding leaves the two triangles a few ulps apart)."""
    return 0.5 * (matrix + matrix.T)


def parameter_names(body: str, names: Sequence[str] = INERTIAL_NAMES) -> list[str]:
    """The names of a body's ten parameters: ``"<body>.m"``, ``"<body>.mcx"``, ..."""
    return [f"{body}.{name}" for name in names]


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "INERTIAL_NAMES",
    "FrictionEstimate",
    "Identification",
    "InertialEstimate",
    "TrialFit",
    "parameter_names",
]
