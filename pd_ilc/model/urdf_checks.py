"""Physical checks of a robot description: on the URDF's XML, then on the Pinocchio model.

urdfdom (the parser inside Pinocchio) answers some invalid descriptions by printing a C++
line and carrying on (a mass it cannot read becomes 0 kg), and accepts others silently (a
negative mass, a zero joint axis, lower > upper limits, ``<mimic>`` joints it ignores).
:func:`check_urdf_physics` reads the values from the XML itself, before Pinocchio sees the
file, and names the link or joint, its line, the value and the fix;
:func:`check_model_physics` checks the same on a built :class:`pinocchio.Model` (an edited
or hand-built model too); :func:`compare_masses` catches any value urdfdom read differently
from the XML; :func:`captured_c_stderr` keeps urdfdom's own lines off the terminal, so they
can be put inside our message.

What is valid (the ranges the messages state):

- a mass is a finite number >= 0 [kg] (0: a massless link, e.g. a tool frame);
- an inertia about the centre of mass is symmetric positive semi-definite and its principal
  moments satisfy the triangle inequality I1 + I2 >= I3 (every rigid body does: I1 + I2 -
  I3 = 2 * integral of the squared distance along the third axis), both to within
  ``INERTIA_RTOL`` of the largest moment (rounding of printed values);
- a joint axis is a finite, non-zero 3-vector; origins are finite;
- a revolute or prismatic joint's limits satisfy lower <= upper.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError

__all__ = [
    "INERTIA_RTOL",
    "UrdfFacts",
    "captured_c_stderr",
    "check_inertia",
    "check_model_physics",
    "check_urdf_physics",
    "compare_masses",
]

#: Relative tolerance of the inertia checks, of the largest principal moment.
INERTIA_RTOL = 1e-6

# A decimal number as urdfdom reads it (no nan/inf, no Python-only forms like 1_0).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_DRIVEN = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class UrdfFacts:
    """What the URDF's XML says, for the checks after Pinocchio built the model.

    Attributes:
        masses: link name -> its ``<mass value>`` [kg] (links without ``<inertial>``: 0).
        mimic: joint name -> the joint it mimics (``<mimic joint=...>``).
    """

    masses: Mapping[str, float] = field(default_factory=dict)
    mimic: Mapping[str, str] = field(default_factory=dict)


def _where(path: Path, kind: str, name: str | None, text: str) -> str:
    """``URDF path: link 'name' (line L)``, for messages."""
    found = (
        re.search(rf"<{kind}\s[^>]*name\s*=\s*[\"']{re.escape(name)}[\"']", text) if name else None
    )
    line = f" (line {text.count(chr(10), 0, found.start()) + 1})" if found else ""
    return f"URDF {path}: {kind} {name!r}{line}"


def _numbers(raw: str | None, count: int, what: str, where: str, fix: str) -> np.ndarray:
    """``count`` finite decimal numbers from an attribute (None: zeros)."""
    if raw is None:
        return np.zeros(count)
    parts = raw.split()
    if len(parts) != count or not all(_NUMBER.fullmatch(p) for p in parts):
        raise RobotModelError(
            f"{where} has {what} = {raw!r}, which is not {count} finite decimal number(s) "
            f"(urdfdom would not read it); {fix}",
            source=where,
        )
    values = np.array([float(p) for p in parts])
    if not np.isfinite(values).all():  # 1e999
        raise RobotModelError(
            f"{where} has {what} = {raw!r}, which overflows to infinity; {fix}", source=where
        )
    return values


def check_inertia(mass: float, inertia: np.ndarray, where: str, fix: str) -> None:
    """Raise RobotModelError unless ``mass`` and the 3x3 ``inertia`` are physical.

    Args:
        mass: [kg].
        inertia: (3, 3) rotational inertia about the centre of mass [kg m^2].
        where: who holds it, for the message.
        fix: what to change, for the message.
    """
    if not np.isfinite(mass) or mass < 0.0:
        raise RobotModelError(
            f"{where} has mass {mass:g} kg; a mass must be a finite number >= 0 [kg] (0 for "
            f"a massless link); {fix}",
            source=where,
        )
    if not np.isfinite(inertia).all():
        raise RobotModelError(
            f"{where} has a non-finite inertia {inertia.tolist()}; {fix}", source=where
        )
    moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    tol = INERTIA_RTOL * max(float(np.abs(moments).max()), 0.0) + 1e-15
    pretty = ", ".join(f"{m:.6g}" for m in moments)
    if moments[0] < -tol:
        raise RobotModelError(
            f"{where} has an inertia that is not positive semi-definite: its principal "
            f"moments are [{pretty}] kg m^2 (each must be >= 0); {fix}",
            source=where,
        )
    if moments[0] + moments[1] < moments[2] - tol:
        raise RobotModelError(
            f"{where} has principal moments of inertia [{pretty}] kg m^2 that break the "
            f"triangle inequality I1 + I2 >= I3 ({moments[0] + moments[1]:.6g} < "
            f"{moments[2]:.6g}), which every rigid body satisfies; {fix}",
            source=where,
        )


def _check_link(link: ET.Element, path: Path, text: str) -> float:
    """The link's mass [kg] after checking its <inertial>; 0 without one."""
    where = _where(path, "link", link.get("name"), text)
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0
    fix = "correct the link's <inertial> in the URDF (from its CAD model or a datasheet)"
    origin = inertial.find("origin")
    if origin is not None:
        for attr in ("xyz", "rpy"):
            _numbers(origin.get(attr), 3, f"<inertial><origin {attr}>", where, fix)
    mass_element = inertial.find("mass")
    raw = None if mass_element is None else mass_element.get("value")
    if raw is None:
        raise RobotModelError(
            f"{where} has an <inertial> without <mass value=...>; urdfdom would make it 0 kg; "
            'give its mass [kg] (<mass value="0"/> for a massless link)',
            source=where,
        )
    mass = float(_numbers(raw, 1, "<mass value>", where, fix)[0])
    element = inertial.find("inertia")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    if element is None:
        raise RobotModelError(
            f"{where} has an <inertial> without <inertia>; give ixx, ixy, ixz, iyy, iyz, izz "
            "[kg m^2] (all 0 for a point mass)",
            source=where,
        )
    values = {}
    for key in names:
        if element.get(key) is None:
            raise RobotModelError(
                f"{where} has an <inertia> without {key}; urdfdom would make the whole link "
                f"0 kg; give all of {list(names)} [kg m^2]",
                source=where,
            )
        values[key] = float(_numbers(element.get(key), 1, f"<inertia {key}>", where, fix)[0])
    v = values
    matrix = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    check_inertia(mass, matrix, where, fix)
    return mass


def _check_joint(joint: ET.Element, path: Path, text: str) -> str | None:
    """Check a joint's origin, axis and limits; return the joint it mimics, if any."""
    kind = joint.get("type")
    where = _where(path, "joint", joint.get("name"), text)
    origin = joint.find("origin")
    if origin is not None:
        for attr in ("xyz", "rpy"):
            _numbers(
                origin.get(attr), 3, f"<origin {attr}>", where,
                "give the joint's placement [m, rad] as three finite numbers",
            )  # fmt: skip
    if kind not in _DRIVEN:
        return None
    axis_element = joint.find("axis")
    if axis_element is not None:
        fix = 'give the joint axis as a non-zero direction, e.g. <axis xyz="0 0 1"/>'
        axis = _numbers(axis_element.get("xyz"), 3, "<axis xyz>", where, fix)
        with np.errstate(all="ignore"):  # the length as urdfdom computes it, to normalise
            length = float(np.sqrt(np.sum(axis * axis)))
        if not length > 0.0:
            raise RobotModelError(
                f"{where} has the zero axis {axis_element.get('xyz')!r}: a {kind} joint needs "
                f"a direction to move along; {fix}",
                source=where,
            )
        if not np.isfinite(length):
            raise RobotModelError(
                f"{where} has the axis {axis_element.get('xyz')!r}, whose length overflows; {fix}",
                source=where,
            )
    limit = joint.find("limit")
    if limit is not None:
        fix = "correct the joint's <limit> (lower <= upper [rad or m], effort and velocity >= 0)"
        got = {
            key: float(_numbers(limit.get(key), 1, f"<limit {key}>", where, fix)[0])
            for key in ("lower", "upper", "effort", "velocity")
            if limit.get(key) is not None
        }
        if kind != "continuous" and got.get("lower", 0.0) > got.get("upper", 0.0):
            raise RobotModelError(
                f"{where} has lower limit {got.get('lower', 0.0):g} > upper limit "
                f"{got.get('upper', 0.0):g} [rad or m]: no position is allowed; swap them, or "
                "make it a continuous joint if it has no limits",
                source=where,
            )
        for key in ("effort", "velocity"):
            if got.get(key, 0.0) < 0.0:
                raise RobotModelError(
                    f"{where} has a negative {key} limit {got[key]:g}; {fix}", source=where
                )
    mimic = joint.find("mimic")
    if mimic is None:
        return None
    return str(mimic.get("joint", ""))


def check_urdf_physics(root: ET.Element, text: str, path: Path) -> UrdfFacts:
    """Check the masses, inertias, origins, axes and limits a URDF's XML gives.

    Args:
        root: the parsed ``<robot>`` element.
        text: the file's text (for line numbers).
        path: the file (for messages).

    Returns:
        The links' masses and the ``<mimic>`` joints, for :func:`compare_masses` and
        load_robot's mimic check.

    Raises:
        RobotModelError: naming the link or joint, its line, the value and the fix.
    """
    masses = {str(link.get("name")): _check_link(link, path, text) for link in root.iter("link")}
    mimic: dict[str, str] = {}
    for joint in root.iter("joint"):
        mimicked = _check_joint(joint, path, text)
        if mimicked is not None:
            mimic[str(joint.get("name"))] = mimicked
    return UrdfFacts(masses=masses, mimic=mimic)


def compare_masses(model: pin.Model, facts: UrdfFacts, source: str, said: str) -> None:
    """Raise RobotModelError if Pinocchio read other masses than the URDF's XML holds.

    Pinocchio merges the links joined by fixed joints into the body of their joint; the XML
    masses of each body's links must add up to the body's mass.

    Args:
        model: the model Pinocchio built from the URDF (before any joint is locked).
        facts: what :func:`check_urdf_physics` read from the XML.
        source: the robot's path or name, for the message.
        said: what urdfdom printed while parsing (put into the message).
    """
    expected = np.zeros(model.njoints)
    links: dict[int, list[str]] = {}
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.name in facts.masses:
            expected[frame.parentJoint] += facts.masses[frame.name]
            links.setdefault(int(frame.parentJoint), []).append(str(frame.name))
    for joint_id in range(model.njoints):
        got = float(model.inertias[joint_id].mass)
        want = float(expected[joint_id])
        if joint_id == 0 or abs(got - want) <= 1e-9 * max(abs(want), 1.0):
            continue
        told = f"; urdfdom said: {said}" if said else ""
        raise RobotModelError(
            f"Pinocchio read {got:g} kg for the links {links.get(joint_id, [])} moved by "
            f"joint {model.names[joint_id]!r} of {source}, but their <mass> values add up to "
            f"{want:g} kg: urdfdom could not read a value{told}; correct it in the URDF",
            source=source,
        )


def check_model_physics(model: pin.Model, source: str) -> None:
    """Check a Pinocchio model's bodies, placements, axes and limits (see the module doc).

    Raises:
        RobotModelError: naming the joint (and its links), the value and the fix.
    """
    for joint_id in range(1, model.njoints):
        name = str(model.names[joint_id])
        bodies = [
            str(f.name)
            for f in model.frames
            if f.type == pin.FrameType.BODY and f.parentJoint == joint_id
        ]
        body = model.inertias[joint_id]
        check_inertia(
            float(body.mass),
            np.array(body.inertia),
            f"the body of joint {name!r} (links {bodies}) of {source}",
            "correct the links' <inertial> (or the payload / scaling applied to them)",
        )
        placement = model.jointPlacements[joint_id]
        if not (
            np.isfinite(placement.translation).all() and np.isfinite(placement.rotation).all()
        ):
            raise RobotModelError(
                f"joint {name!r} of {source} has a non-finite placement; give finite origins",
                source=source,
            )
        joint = model.joints[joint_id]
        if joint.nq == joint.nv:
            for k in range(joint.idx_q, joint.idx_q + joint.nq):
                lower = float(model.lowerPositionLimit[k])
                upper = float(model.upperPositionLimit[k])
                if lower > upper:
                    raise RobotModelError(
                        f"joint {name!r} of {source} has lower limit {lower:g} > upper limit "
                        f"{upper:g} [rad or m]: no position is allowed; swap them",
                        source=source,
                    )
    _check_moves_mass(model, source)


def _check_moves_mass(model: pin.Model, source: str) -> None:
    """Every degree of freedom moves some inertia (else the mass matrix is singular)."""
    data = model.createData()
    mass = np.array(pin.crba(model, data, pin.neutral(model)))
    mass = np.triu(mass) + np.triu(mass, 1).T  # some Pinocchio versions fill one triangle
    if not np.isfinite(mass).all():
        raise RobotModelError(
            f"the mass matrix of {source} at its neutral configuration is not finite: a mass, "
            "an inertia or an origin is too large to compute with (check for values like "
            "1e300); give them in kg, kg m^2 and m",
            source=source,
        )
    diagonal = np.diag(mass)
    scale = max(float(np.abs(diagonal).max()), 1e-300)
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        for k in range(joint.idx_v, joint.idx_v + joint.nv):
            if not diagonal[k] > 1e-12 * scale:
                raise RobotModelError(
                    f"joint {str(model.names[joint_id])!r} of {source} moves no mass: the links "
                    "after it have no inertia about its axis, so the mass matrix is singular "
                    "and its acceleration undefined; give those links a mass and inertia, or "
                    "make the joint fixed (a massless leaf link belongs on a fixed joint)",
                    source=source,
                )
    moments, vectors = np.linalg.eigh(mass)
    if not moments[0] > 1e-12 * max(float(moments[-1]), 1e-300):
        weights = np.zeros(model.njoints)
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            weights[joint_id] = np.abs(vectors[joint.idx_v : joint.idx_v + joint.nv, 0]).max()
        names = [str(model.names[k]) for k in range(1, model.njoints) if weights[k] > 1e-3]
        raise RobotModelError(
            f"the mass matrix of {source} is singular at its neutral configuration (smallest "
            f"eigenvalue {moments[0]:.3g}, largest {moments[-1]:.3g}): joints {names} can move "
            "together without moving any inertia (e.g. two joints on one axis with a massless "
            "link between them); give the links between them mass and inertia, or make one of "
            "the joints fixed",
            source=source,
        )


@contextlib.contextmanager
def captured_c_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 while the block runs.

    Yields:
        A list that holds, after the block, the captured text (one string, stripped).
    """
    out: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (a detached process): nothing to keep off the terminal
        yield out
        return
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode("utf-8", errors="replace")
            out.append(" ".join(line.strip() for line in text.splitlines() if line.strip()))
