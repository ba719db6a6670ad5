"""The robot's URDF rewritten as MuJoCo compiles it (:func:`mujoco_urdf`).

MuJoCo compiles the same rigid bodies pd-ilc's simulator steps: every ``<visual>`` and
``<collision>`` element is removed (MuJoCo cannot read Collada meshes, and contacts play no
part), so is ``<dynamics>`` (Pinocchio's ABA ignores damping and friction; the robot's own
joint friction, if it has one, is added to the compiled model by
:mod:`pd_ilc.sim.mujoco.model`), ``<mimic>`` too.
A joint the robot locks becomes a fixed joint at its locked value (its origin turned or
moved along its axis). A ``<mujoco><compiler>`` element keeps every body (no static bodies
fused) and discards what is left of the visuals.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..._validation import FloatArray
from ...errors import RobotModelError
from ...model.robot import RobotModel
from ...model.urdf_sources import read_urdf_xml


def mujoco_urdf(robot: RobotModel) -> str:
    """The robot's URDF as MuJoCo compiles it (the module docstring says what changes).

    Raises:
        RobotModelError: the robot has no URDF file, or locks a joint that is not
            revolute, continuous or prismatic.
    """
    if robot.urdf_path is None:
        raise RobotModelError(
            f"robot {robot.name!r} has no URDF file (urdf_path is None); the MuJoCo plant "
            "compiles the URDF file, so load the robot with load_robot(path)",
            source=robot.source,
        )
    root, _ = read_urdf_xml(Path(robot.urdf_path))
    for parent in root.iter():
        for child in list(parent):
            if child.tag in ("visual", "collision", "dynamics", "mimic"):
                parent.remove(child)
    joints = {j.get("name"): j for j in root.iter("joint") if j.get("type") is not None}
    for name, values in robot.locked_joints:
        if name not in joints:
            raise RobotModelError(
                f"robot {robot.name!r} locks joint {name!r}, which its URDF {robot.urdf_path} "
                "no longer has; load the robot again from the file",
                source=robot.source,
            )
        _fix_joint(joints[name], values, robot.source)
    for old in root.findall("mujoco"):
        root.remove(old)
    compiler = ET.SubElement(ET.SubElement(root, "mujoco"), "compiler")
    compiler.set("discardvisual", "true")
    compiler.set("fusestatic", "false")
    return ET.tostring(root, encoding="unicode")


def _floats(text: str | None, default: tuple[float, float, float]) -> FloatArray:
    return np.array([float(x) for x in text.split()] if text else default, dtype=np.float64)


def _fix_joint(joint: ET.Element, values: tuple[float, ...], source: str) -> None:
    """Make a locked joint fixed at ``values``: its origin turned/moved along its axis."""
    kind = joint.get("type")
    if kind not in ("revolute", "continuous", "prismatic") or len(values) != 1:
        raise RobotModelError(
            f"locked joint {joint.get('name')!r} of {source} is of type {kind!r}: the MuJoCo "
            "plant fixes locked revolute, continuous and prismatic joints only; make it "
            "'fixed' in the URDF at the pose it is locked at",
            source=source,
        )
    axis_el = joint.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0))
    axis = axis / np.linalg.norm(axis)
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
    rotation = np.asarray(pin.rpy.rpyToMatrix(_floats(origin.get("rpy"), (0.0, 0.0, 0.0))))
    if kind == "prismatic":
        xyz = xyz + rotation @ (axis * values[0])
    else:
        rotation = rotation @ np.asarray(pin.exp3(axis * values[0]))
    rpy = np.asarray(pin.rpy.matrixToRpy(rotation))
    origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
    origin.set("rpy", " ".join(repr(float(x)) for x in rpy))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "calibration", "safety_controller"):
        for child in joint.findall(tag):
            joint.remove(child)


__all__ = ["mujoco_urdf"]
