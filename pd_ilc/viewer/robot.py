"""What the viewer draws: a robot's kinematics and visual geometry, as meshcat objects.

Meshes: Collada (``.dae``) files are loaded with meshcat's own ``DaeMeshGeometry`` (one
geometry per file, placed by Pinocchio), which draws the example-robot-data arms right;
Pinocchio's default Collada loading places the UR5's links apart. STL and OBJ files use
meshcat's ``from_file`` loaders.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import FloatArray
from ..errors import ConfigError, RobotModelError
from ..ilc.history import History
from ..model.robot import RobotModel, load_robot
from ._meshcat import import_meshcat

_MESH_LOADERS = {".dae": "DaeMeshGeometry", ".stl": "StlMeshGeometry", ".obj": "ObjMeshGeometry"}
# three.js cylinders run along y; URDF/coal cylinders along z: rotate +90 deg about x.
_Y_TO_Z = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


@dataclass(frozen=True, eq=False)
class VisualRobot:
    """A robot's kinematics and visual geometry, as the viewer draws it.

    Attributes:
        robot: the controlled robot (its joint coordinates are what histories record).
        visual_model: Pinocchio visual geometry of the whole URDF (``robot.full_model``
            when joints are locked, else ``robot.model``).
        ee_frame: the frame whose path is drawn; default the last body frame.
    """

    robot: RobotModel
    visual_model: pin.GeometryModel
    ee_frame: str = ""
    model: pin.Model = field(init=False, repr=False)
    data: pin.Data = field(init=False, repr=False)
    visual_data: pin.GeometryData = field(init=False, repr=False)

    def __post_init__(self) -> None:
        model = self.robot.full_model if self.robot.full_model is not None else self.robot.model
        object.__setattr__(self, "model", model)
        if not self.ee_frame:
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            object.__setattr__(self, "ee_frame", bodies[-1] if bodies else model.frames[-1].name)
        if not model.existFrame(self.ee_frame):
            names = [f.name for f in model.frames]
            raise ConfigError(
                f"end-effector frame {self.ee_frame!r} is not in robot {self.source}; "
                f"frames are {names}",
                name="ee_frame",
                value=self.ee_frame,
            )
        object.__setattr__(self, "data", model.createData())
        object.__setattr__(self, "visual_data", pin.GeometryData(self.visual_model))

    @property
    def source(self) -> str:
        """Where the robot came from."""
        return self.robot.source

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the controlled joints, in the order of the joint coordinates."""
        return self.robot.joint_names

    def configuration(self, theta: FloatArray) -> FloatArray:
        """Configuration (nq of the whole URDF,) of joint coordinates theta (nv,)."""
        return self.robot.full_configuration(np.asarray(theta, dtype=np.float64))

    def placements(self, theta: FloatArray) -> tuple[list[FloatArray], FloatArray]:
        """World poses of the visual geometries, and the end-effector position.

        Args:
            theta: (nv,) joint coordinates [rad or m].

        Returns:
            One (4, 4) homogeneous pose per visual geometry object (without mesh scale),
            and the (3,) end-effector position [m].
        """
        q = self.configuration(theta)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)
        poses = [np.array(m.homogeneous) for m in self.visual_data.oMg]
        ee = np.array(self.data.oMf[self.model.getFrameId(self.ee_frame)].translation)
        return poses, ee

    def end_effector_path(self, theta: FloatArray) -> FloatArray:
        """End-effector positions along a motion.

        Args:
            theta: (n_steps, nv) joint coordinates.

        Returns:
            (n_steps, 3) positions [m].
        """
        frame_id = self.model.getFrameId(self.ee_frame)
        out = np.empty((len(theta), 3))
        for k, row in enumerate(np.asarray(theta, dtype=np.float64)):
            pin.framesForwardKinematics(self.model, self.data, self.configuration(row))
            out[k] = self.data.oMf[frame_id].translation
        return out


def load_visual_robot(
    source: str | Path | RobotModel,
    *,
    joints: Sequence[str] | None = None,
    locked: Mapping[str, float | Sequence[float]] | None = None,
    ee_frame: str = "",
) -> VisualRobot:
    """Load a robot's kinematics and visual geometry for the viewer.

    Args:
        source: a :class:`~pd_ilc.model.robot.RobotModel`, or what
            :func:`~pd_ilc.model.robot.load_robot` takes: a bundled name (``"paper"``), a URDF
            path (``package://`` meshes are looked up above it) or an example-robot-data
            name (``"ur5"``, ``"panda"``). A RobotModel built by hand from a Pinocchio model
            (no ``urdf_path``) is drawn from the URDF its ``source`` names.
        joints: the controlled joints (the others are drawn locked); default all.
        locked: joint coordinates [rad or m] the uncontrolled joints are drawn at (as
            :func:`~pd_ilc.model.robot.load_robot` takes them); default 0.
        ee_frame: the frame whose path is drawn; default the last body frame.

    Raises:
        RobotFileNotFoundError: the source is neither a file nor a known robot name.
        RobotModelError: Pinocchio cannot read the file's geometry.
    """
    robot = (
        source
        if isinstance(source, RobotModel)
        else load_robot(source, joints=joints, locked=locked)
    )
    urdf, dirs = robot.urdf_path, robot.package_dirs
    if urdf is None:
        try:
            described = load_robot(robot.source)
        except RobotModelError as exc:
            raise RobotModelError(
                f"robot {robot.name!r} has no URDF to draw (urdf_path is None and its source "
                f"{robot.source!r} names none); load it with pd_ilc.load_robot(...)",
                source=robot.source,
            ) from exc
        urdf, dirs = described.urdf_path, described.package_dirs
    model = robot.full_model if robot.full_model is not None else robot.model
    try:
        visual = pin.buildGeomFromUrdf(
            model, str(urdf), pin.GeometryType.VISUAL, package_dirs=list(dirs)
        )
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(
            f"Pinocchio cannot build the visual model of {urdf}: {exc}", source=robot.source
        ) from exc
    return VisualRobot(robot=robot, visual_model=visual, ee_frame=ee_frame)


def robot_for_history(history: History, *, ee_frame: str = "") -> VisualRobot:
    """The robot a history was recorded on, from its metadata, ready to draw.

    Locked joints are drawn at the values ``metadata["robot"]["locked"]`` records
    (``{name: value}``), else at 0.

    Raises:
        ConfigError: the history does not record its robot.
    """
    recorded = history.metadata.get("robot", {})
    locked = recorded.get("locked") if isinstance(recorded, dict) else None
    return load_visual_robot(
        history_robot_source(history),
        joints=list(history.joint_names),
        locked=dict(locked) if isinstance(locked, dict) else None,
        ee_frame=ee_frame,
    )


def history_robot_source(history: History) -> str:
    """The robot source recorded in a history's metadata.

    Raises:
        ConfigError: the history does not record its robot.
    """
    try:
        return str(history.metadata["robot"]["source"])
    except (KeyError, TypeError) as exc:
        raise ConfigError(
            f"history {history.name!r} does not record its robot (metadata['robot']"
            "['source']); pass robot=load_visual_robot(...) explicitly",
            name="history",
            value=history.name,
        ) from exc


def meshcat_geometry(gobj: pin.GeometryObject) -> tuple[Any, FloatArray] | None:
    """The meshcat geometry of a Pinocchio geometry object, and its intrinsic (4, 4) transform."""
    mg = import_meshcat().geometry

    scale = np.diag([*np.asarray(gobj.meshScale, dtype=float), 1.0])
    geom = gobj.geometry
    kind = type(geom).__name__
    path = Path(gobj.meshPath) if gobj.meshPath else None
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(geom.halfSide))), scale
    if kind == "Sphere":
        return mg.Sphere(float(geom.radius)), scale
    if kind in ("Cylinder", "Capsule"):
        length = 2.0 * float(geom.halfLength) + (2.0 * geom.radius if kind == "Capsule" else 0.0)
        return mg.Cylinder(length, float(geom.radius)), scale @ _Y_TO_Z
    if path is not None and path.suffix.lower() in _MESH_LOADERS and path.is_file():
        loader = getattr(mg, _MESH_LOADERS[path.suffix.lower()])
        return loader.from_file(str(path)), scale
    return None


def compact_geometry(gobj: pin.GeometryObject) -> tuple[Any, FloatArray] | None:
    """Like :func:`meshcat_geometry`, but a mesh as binary triangles (float32, uint32).

    The triangles are the ones Pinocchio (coal) already loaded, in the mesh file's frame,
    so the page carries about a quarter of the Collada text's bytes; shapes and meshes
    coal did not load fall back to :func:`meshcat_geometry`.
    """
    mg = import_meshcat().geometry

    geom = gobj.geometry
    if hasattr(geom, "tri_indices") and getattr(geom, "num_tris", 0) > 0:
        vertices = np.asarray(geom.vertices(), dtype=np.float64)
        faces = np.array(
            [[tri[0], tri[1], tri[2]] for tri in map(geom.tri_indices, range(geom.num_tris))],
            dtype=np.uint32,
        )
        scale = np.diag([*np.asarray(gobj.meshScale, dtype=float), 1.0])
        return mg.TriangularMeshGeometry(vertices, faces), scale
    return meshcat_geometry(gobj)


def geometry_corners(gobj: pin.GeometryObject) -> FloatArray:
    """(8, 3) corners [m] of a box around the geometry, in its frame (mesh scale applied).

    A geometry whose size is unknown gives its origin only, (1, 3).
    """
    geom = gobj.geometry
    kind = type(geom).__name__
    if hasattr(geom, "vertices") and getattr(geom, "num_vertices", 0) > 0:
        vertices = np.asarray(geom.vertices()) * np.asarray(gobj.meshScale, dtype=float)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    elif kind in ("Box", "Sphere", "Cylinder", "Capsule"):
        if kind == "Box":
            hi = np.asarray(geom.halfSide, dtype=float)
        elif kind == "Sphere":
            hi = np.full(3, float(geom.radius))
        else:
            r, h = float(geom.radius), float(geom.halfLength)
            hi = np.array([r, r, h + (r if kind == "Capsule" else 0.0)])
        lo = -hi
    else:
        return np.zeros((1, 3))
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
