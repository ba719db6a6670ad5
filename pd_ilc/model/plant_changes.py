"""Plants that differ from the nominal model: payloads, scaled links, friction, edited URDFs.

The learning law only knows the nominal robot (its gains may be chosen from it); the
simulated plant may differ, which is the model error ILC is meant to absorb. Each function
here returns a new :class:`~pd_ilc.model.robot.RobotModel` (the nominal one is never modified)
with the same joints, for :func:`pd_ilc.ilc.engine.run_ilc`'s ``plant=``; a
:class:`PayloadSchedule` gives a different plant per trial (a load picked up between
trials). All dynamics of the edited models still come from Pinocchio.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._arguments import check_argument, check_arguments
from .._files import make_folder, storage_faults
from .._validation import as_float_array, check_finite, check_shape, real_number, whole_number
from ..errors import ConfigError, RobotFileNotFoundError, RobotModelError
from ..model.friction import JointFriction
from ..model.robot import RobotModel, load_robot


def _frame_id(robot: RobotModel, frame: str) -> int:
    check_argument(frame, "frame")
    if not robot.model.existFrame(frame):
        bodies = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]
        raise RobotModelError(
            f"robot {robot.name} has no frame {frame!r}; its body frames are {bodies} "
            "(any URDF link or joint name is a frame)",
            source=robot.source,
        )
    return int(robot.model.getFrameId(frame))


def _inertia_3x3(value: ArrayLike | None, name: str) -> np.ndarray:
    if value is None:
        return np.zeros((3, 3))
    array = check_finite(as_float_array(value, name), name)
    if array.ndim == 1:
        array = np.diag(check_shape(array, (3,), name))
    check_shape(array, (3, 3), name)
    if not np.allclose(array, array.T) or np.linalg.eigvalsh(array).min() < -1e-12:
        raise ConfigError(
            f"{name} must be a symmetric positive semi-definite 3x3 inertia [kg m^2], got "
            f"{array.tolist()}",
            name=name,
            value=array,
        )
    return array


def with_payload(
    robot: RobotModel,
    mass: float,
    frame: str,
    *,
    offset: ArrayLike = (0.0, 0.0, 0.0),
    inertia: ArrayLike | None = None,
) -> RobotModel:
    """The robot carrying a rigid payload attached at ``frame``.

    The payload's spatial inertia (mass, centre at ``offset`` in the frame, rotational
    inertia about its centre in the frame's axes) is added to the body of the frame's
    parent joint, as Pinocchio's ``appendBodyToJoint`` does.

    Args:
        robot: the nominal robot (not modified).
        mass: payload mass [kg], >= 0.
        frame: a frame of the model (a URDF link or joint name, e.g. ``"tool0"``).
        offset: (3,) centre of mass in the frame [m].
        inertia: (3,) principal or (3, 3) inertia about the centre [kg m^2]; default a
            point mass.

    Raises:
        RobotModelError: no such frame (the message lists the body frames).
        ConfigError: a negative or non-finite mass, a bad offset or inertia.
    """
    check_argument(robot, "robot")
    if not np.isfinite(real_number(mass, "payload mass")) or mass < 0:
        raise ConfigError(
            f"payload mass must be finite and >= 0 [kg], got {mass!r}", name="mass", value=mass
        )
    fid = _frame_id(robot, frame)
    lever = check_shape(check_finite(as_float_array(offset, "offset"), "offset"), (3,), "offset")
    payload = pin.Inertia(float(mass), lever, _inertia_3x3(inertia, "inertia"))
    model = robot.model.copy()
    placed = model.frames[fid]
    joint = int(placed.parentJoint)
    if joint == 0:
        raise RobotModelError(
            f"frame {frame!r} is fixed to the world (or to the base), so a payload there "
            "does not load any joint; attach it to a frame on a moving link",
            source=robot.source,
        )
    model.inertias[joint] = model.inertias[joint] + placed.placement.act(payload)
    return dataclasses.replace(robot, model=model, name=f"{robot.name}+{mass:g}kg@{frame}")


def with_friction(robot: RobotModel, friction: JointFriction | None) -> RobotModel:
    """The robot with other joint friction (its rigid bodies unchanged).

    A plant whose friction the law's model does not know (``with_friction(robot, f)`` as
    ``run_ilc``'s ``plant=``), or a model with identified friction.

    Args:
        robot: the nominal robot (not modified).
        friction: the new friction, one value per joint; None: none.

    Raises:
        ArgumentTypeError: ``friction`` is not a JointFriction or None.
        ConfigError: it does not have one value per joint.
    """
    check_argument(robot, "robot")
    check_argument(friction, "friction")
    return dataclasses.replace(robot, friction=friction)


def scale_inertias(
    robot: RobotModel, factor: float | Mapping[str, float], *, name: str | None = None
) -> RobotModel:
    """The robot with link masses and inertias scaled (the centres of mass unchanged).

    Args:
        robot: the nominal robot (not modified).
        factor: one factor for every moving body, or joint name -> factor for the body
            each joint moves (the link after it, with the links locked to it).
        name: name of the new model; default ``"<name>*scaled"``.

    Raises:
        ArgumentTypeError: a factor that is not a number (a string, None, ...).
        ConfigError: a factor is not finite and > 0.
        RobotModelError: an unknown joint name.
    """
    check_argument(robot, "robot")
    model = robot.model.copy()
    names = list(robot.joint_names)
    if isinstance(factor, Mapping):
        factors = dict(factor)
        unknown = sorted(set(factors) - set(names))
        if unknown:
            raise RobotModelError(
                f"robot {robot.name} has no joints {unknown}; its joints are {names}",
                source=robot.source,
            )
    else:
        factors = dict.fromkeys(names, factor)
    for joint_name, value in factors.items():
        real_number(value, f"the scale of joint {joint_name!r}'s body")
        if not np.isfinite(value) or value <= 0:
            raise ConfigError(
                f"the scale of joint {joint_name!r}'s body must be finite and > 0, got {value!r}",
                name=joint_name,
                value=value,
            )
        jid = model.getJointId(joint_name)
        body = model.inertias[jid]
        model.inertias[jid] = pin.Inertia(
            body.mass * float(value), body.lever.copy(), body.inertia * float(value)
        )
    return dataclasses.replace(robot, model=model, name=name or f"{robot.name}*scaled")


def edit_urdf(
    source: str | Path,
    destination: str | Path,
    *,
    masses: Mapping[str, float] | None = None,
    inertias: Mapping[str, ArrayLike] | None = None,
    mass_scale: Mapping[str, float] | None = None,
) -> Path:
    """Edit link inertials of a URDF with yourdfpy and write it back.

    ``package://`` and relative mesh paths are written as they were (yourdfpy's
    ``filename_handler_null``), so the new file stays portable; place it where those
    paths resolve (or pass the original's ``package_dirs`` to :func:`load_robot`).

    Args:
        source: the URDF to read.
        destination: the file to write (its folder is created).
        masses: link name -> new mass [kg].
        inertias: link name -> (3,) principal or (3, 3) inertia about the link's centre
            of mass in its inertial frame [kg m^2].
        mass_scale: link name -> factor on mass and inertia.

    Returns:
        The written path.

    Raises:
        RobotFileNotFoundError: no such source file.
        RobotModelError: an unknown link, or a link without an <inertial>.
        ConfigError: a non-positive mass or scale.
    """
    import yourdfpy

    src = Path(source)
    if not src.is_file():
        raise RobotFileNotFoundError(f"URDF file {src} does not exist", source=str(src))
    urdf = yourdfpy.URDF.load(
        str(src),
        build_scene_graph=False,
        load_meshes=False,
        filename_handler=yourdfpy.filename_handler_null,
    )
    edits: dict[str, dict[str, object]] = {}
    for key, table in (("mass", masses), ("inertia", inertias), ("scale", mass_scale)):
        for link, value in (table or {}).items():
            edits.setdefault(link, {})[key] = value
    for link, change in edits.items():
        if link not in urdf.link_map:
            raise RobotModelError(
                f"{src} has no link {link!r}; its links are {sorted(urdf.link_map)}",
                source=str(src),
            )
        inertial = urdf.link_map[link].inertial
        if inertial is None:
            raise RobotModelError(
                f"link {link!r} of {src} has no <inertial>; give it one in the URDF first",
                source=str(src),
            )
        if "mass" in change:
            mass = float(change["mass"])  # type: ignore[arg-type]
            if not np.isfinite(mass) or mass <= 0:
                raise ConfigError(
                    f"mass of link {link!r} must be > 0 [kg], got {mass!r}", name=link, value=mass
                )
            inertial.mass = mass
        if "inertia" in change:
            inertial.inertia = _inertia_3x3(change["inertia"], f"inertia of {link}")  # type: ignore[arg-type]
        if "scale" in change:
            scale = float(change["scale"])  # type: ignore[arg-type]
            if not np.isfinite(scale) or scale <= 0:
                raise ConfigError(
                    f"mass scale of link {link!r} must be > 0, got {scale!r}",
                    name=link,
                    value=scale,
                )
            inertial.mass = inertial.mass * scale
            inertial.inertia = np.asarray(inertial.inertia) * scale
    dst = Path(destination)
    make_folder(dst.parent)
    with storage_faults(dst):
        urdf.write_xml_file(str(dst))
    return dst


def load_edited_robot(robot: RobotModel, destination: str | Path, **edits: object) -> RobotModel:
    """:func:`edit_urdf` of the robot's own URDF, loaded with the same joints and gravity.

    Args:
        robot: a robot loaded from a URDF (``robot.urdf_path`` is set).
        destination: where to write the edited URDF.
        **edits: ``masses``, ``inertias``, ``mass_scale`` as in :func:`edit_urdf`.
    """
    if robot.urdf_path is None:
        raise RobotModelError(
            f"robot {robot.name} was not loaded from a URDF file; use with_payload or "
            "scale_inertias on its Pinocchio model instead",
            source=robot.source,
        )
    path = edit_urdf(robot.urdf_path, destination, **edits)  # type: ignore[arg-type]
    locked = dict(robot.locked_joints)
    edited = load_robot(
        path,
        gravity=float(-robot.model.gravity.linear[2]),
        joints=list(robot.joint_names) if locked else None,
        locked=locked or None,
        package_dirs=list(robot.package_dirs),
        friction=robot.friction,
    )
    return dataclasses.replace(edited, name=f"{robot.name}(edited)")


@dataclass(frozen=True)
class PayloadSchedule:
    """A payload that changes between trials: trial -> plant, for ``run_ilc(plant=...)``.

    ``changes`` maps the first trial of each phase to the payload mass [kg] carried from
    then on; before the first listed trial the plant is the nominal robot. Plants are
    built once per phase and reused.

    Args:
        robot: the nominal robot.
        frame: where the payload is attached (e.g. ``"tool0"``).
        changes: {trial: mass} [kg], e.g. ``{3: 2.0}``: nominal for trials 0-2, 2 kg on.
        offset: (3,) payload centre in the frame [m].
    """

    robot: RobotModel
    frame: str
    changes: Mapping[int, float]
    offset: Sequence[float] = (0.0, 0.0, 0.0)
    _plants: dict[int, RobotModel] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_arguments(robot=self.robot, frame=self.frame, changes=self.changes)
        items = []
        for trial, mass in dict(self.changes).items():
            first = whole_number(trial, "a payload schedule's trial", what="an integer >= 0")
            items.append((first, real_number(mass, f"the payload mass of trial {first}")))
        object.__setattr__(self, "changes", dict(sorted(items)))
        lever = check_finite(as_float_array(self.offset, "offset"), "offset")
        object.__setattr__(self, "offset", tuple(check_shape(lever, (3,), "offset").tolist()))
        _frame_id(self.robot, self.frame)
        plants = {
            trial: with_payload(self.robot, mass, self.frame, offset=self.offset)
            for trial, mass in self.changes.items()
        }
        object.__setattr__(self, "_plants", plants)

    def mass(self, trial: int) -> float:
        """Payload mass in ``trial`` [kg] (0 before the first change)."""
        current = 0.0
        for start, mass in self.changes.items():
            if trial >= start:
                current = mass
        return current

    def __call__(self, trial: int) -> RobotModel:
        """The plant of ``trial``."""
        chosen = self.robot
        for start, plant in self._plants.items():
            if trial >= start:
                chosen = plant
        return chosen

    def check_trials(self, n_trials: int) -> None:
        """Raise ConfigError if a change is scheduled for a trial a run of ``n_trials`` lacks.

        A change at trial 99 of a run of 6 would never happen: the run would be the nominal
        one and say nothing of the payload.
        """
        late = [trial for trial in self.changes if trial >= n_trials]
        if late:
            raise ConfigError(
                f"the payload schedule changes the plant at trial {late[0]}, but the run has "
                f"{n_trials} trials (0 .. {n_trials - 1}): that change would never happen; "
                f"schedule it within 0 .. {n_trials - 1}, or run more trials",
                name="changes",
                value=late[0],
            )

    def describe(self) -> dict[str, object]:
        """JSON-able description."""
        return {
            "type": "PayloadSchedule",
            "frame": self.frame,
            "changes": {str(k): v for k, v in self.changes.items()},
            "offset": list(self.offset),
        }
