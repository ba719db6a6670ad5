"""Where a robot's URDF comes from: bundled names, URDF paths, example-robot-data names.

:func:`resolve_source` turns what :func:`~pd_ilc.model.robot.load_robot` takes into a URDF
file and the folders that resolve its ``package://`` mesh paths
(:func:`resolve_package_path`); :func:`check_urdf_xml` reads the file as XML first, so a
syntax error reports its line before Pinocchio sees it.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import RobotFileNotFoundError, RobotModelError

__all__ = [
    "BUNDLED_ROBOTS",
    "RobotSource",
    "bundled_urdf_path",
    "check_urdf_xml",
    "read_urdf_xml",
    "resolve_package_path",
    "resolve_source",
]

#: Bundled robots: name -> URDF file in ``urdf/``.
BUNDLED_ROBOTS: dict[str, str] = {
    "paper": "paper_two_link.urdf",
    "paper-textbook": "paper_two_link_textbook.urdf",
}


def bundled_urdf_path(name: str) -> Path:
    """Path of a bundled URDF by robot name (``"paper"``, ``"paper-textbook"``).

    Raises:
        RobotFileNotFoundError: the name is not bundled (the message lists the names).
    """
    if name not in BUNDLED_ROBOTS:
        raise RobotFileNotFoundError(
            f"no bundled robot named {name!r}; bundled robots are {sorted(BUNDLED_ROBOTS)}",
            source=name,
        )
    return Path(str(resources.files("pd_ilc.urdf").joinpath(BUNDLED_ROBOTS[name])))


def check_urdf_xml(path: Path) -> str:
    """Parse the URDF as XML first, so a syntax error reports its line; return its name.

    Raises:
        RobotModelError: unreadable, not well-formed, not a <robot>, no <link>, or a joint
            type URDF does not have (the message gives the line).
    """
    root, _ = read_urdf_xml(path)
    return str(root.get("name", path.stem))


def read_urdf_xml(path: Path) -> tuple[ET.Element, str]:
    """The URDF's ``<robot>`` element and text, checked as :func:`check_urdf_xml` does.

    Raises:
        RobotModelError: as :func:`check_urdf_xml`.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotModelError(
            f"cannot read URDF {path}: {exc.strerror}", source=str(path)
        ) from exc
    except UnicodeDecodeError as exc:
        raise RobotModelError(
            f"URDF {path} is not UTF-8 text (byte {exc.start}); save it as UTF-8",
            source=str(path),
        ) from exc
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        line, column = exc.position
        raise RobotModelError(
            f"URDF {path} is not well-formed XML at line {line}, column {column}: {exc.msg}",
            source=str(path),
        ) from exc
    if root.tag != "robot":
        raise RobotModelError(
            f"URDF {path} has root element <{root.tag}>, expected <robot>", source=str(path)
        )
    if root.find("link") is None:
        raise RobotModelError(
            f"URDF {path} has no <link> element; a robot needs at least its base link",
            source=str(path),
        )
    for joint in root.findall("joint"):
        kind = joint.get("type")
        if kind not in _URDF_JOINT_TYPES:
            name = joint.get("name")
            found = _line_of(text, f'name="{name}"') if name else None
            at = f" (line {found})" if found else ""
            raise RobotModelError(
                f"URDF {path}: joint {name!r}{at} has type {kind!r}, which is not a URDF joint "
                f"type; use one of {sorted(_URDF_JOINT_TYPES)}",
                source=str(path),
            )
    return root, text


_URDF_JOINT_TYPES = frozenset(
    {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
)


def _line_of(text: str, needle: str) -> int | None:
    """1-based line of the first occurrence of ``needle`` in ``text``, if any."""
    at = text.find(needle)
    return None if at < 0 else text.count("\n", 0, at) + 1


def _package_name_dirs(urdf: Path) -> tuple[str, ...]:
    """Folders that resolve the ``package://NAME/...`` paths of a URDF's meshes.

    For each package NAME the URDF uses, the nearest ancestor folder A of the URDF that
    contains ``A/NAME`` (or that is itself named NAME: then its parent) is taken, then the
    folders of ``ROS_PACKAGE_PATH``.
    """
    try:
        text = urdf.read_text(encoding="utf-8")
    except OSError:
        return ()
    names = sorted({uri.split("/", 1)[0] for uri in _PACKAGE_URI.findall(text) if "/" in uri})
    dirs: list[str] = []
    ancestors = list(urdf.resolve().parents)
    for name in names:
        for folder in ancestors:
            if _is_kind(folder / name, "dir"):
                found = folder
            elif folder.name == name:
                found = folder.parent
            else:
                continue
            if str(found) not in dirs:
                dirs.append(str(found))
            break
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry and entry not in dirs:
            dirs.append(entry)
    return tuple(dirs)


def resolve_package_path(filename: str, package_dirs: Sequence[str]) -> Path:
    """The file a URDF ``filename`` (``package://NAME/rest``, ``file://``, relative) names.

    Args:
        filename: a mesh filename as written in the URDF.
        package_dirs: folders that hold the packages (:attr:`RobotModel.package_dirs`).

    Raises:
        RobotFileNotFoundError: no package folder holds the file (the message lists them).
    """
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    if not filename.startswith("package://"):
        return Path(filename)
    rest = filename[len("package://") :]
    for folder in package_dirs:
        candidate = Path(folder) / rest
        if _is_kind(candidate, "any"):
            return candidate
    raise RobotFileNotFoundError(
        f"cannot resolve {filename!r}: no folder of {list(package_dirs)} holds {rest!r}; "
        "pass package_dirs=[folder that contains the package] to load_robot",
        source=filename,
    )


def _is_kind(path: Path, kind: str) -> bool:
    """``path`` is a file / a folder / exists; False for names the OS refuses (too long)."""
    try:
        if kind == "file":
            return path.is_file()
        return path.is_dir() if kind == "dir" else path.exists()
    except (OSError, ValueError):  # ENAMETOOLONG, a NUL byte, ...
        return False


_PACKAGE_URI = re.compile(r"package://([^\"'<>\s]+)")


@dataclass(frozen=True)
class RobotSource:
    """Where a robot comes from, resolved.

    Attributes:
        path: the URDF file.
        name: the robot's name (a bundled or example-robot-data name), or "" for a path.
        package_dirs: folders that resolve its ``package://`` paths.
        free_flyer: its loader adds a floating base (example-robot-data).
    """

    path: Path
    name: str
    package_dirs: tuple[str, ...]
    free_flyer: bool = False


def _example_robot_data_source(name: str, text: str) -> RobotSource | None:
    """The URDF of an example-robot-data robot, or None if the name is not one."""
    try:
        import example_robot_data
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency
        return None
    if name not in ROBOTS:
        return None
    loader = ROBOTS[name]
    if not getattr(loader, "urdf_filename", ""):
        raise RobotModelError(
            f"example-robot-data robot {name!r} has no URDF (it is described in SDF); "
            "pd-ilc loads URDF robots only",
            source=text,
        )
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_path = os.path.normpath(loader.model_path or example_robot_data.getModelPath(relative))
    path = Path(model_path) / relative
    # example-robot-data's own loader resolves package:// against model_path/../..
    package_dirs = (os.path.normpath(os.path.join(model_path, "..", "..")), model_path)
    return RobotSource(
        path=path, name=name, package_dirs=package_dirs, free_flyer=bool(loader.free_flyer)
    )


def resolve_source(source: str | Path) -> RobotSource:
    """The URDF file of a bundled name, a path or an example-robot-data name.

    Raises:
        RobotFileNotFoundError: none of the three (the message lists what is accepted).
        RobotModelError: the example-robot-data robot has no URDF.
    """
    text = str(source)
    if isinstance(source, str) and source in BUNDLED_ROBOTS:
        path = bundled_urdf_path(source)
        return RobotSource(path=path, name=source, package_dirs=(str(path.parent),))
    path = Path(source)
    if _is_kind(path, "file"):
        return RobotSource(path=path, name="", package_dirs=_package_name_dirs(path))
    if isinstance(source, str) and os.sep not in source and not source.endswith(".urdf"):
        found = _example_robot_data_source(source, text)
        if found is not None:
            return found
    raise RobotFileNotFoundError(
        f"URDF file {path} does not exist; give a path to a .urdf file, one of the bundled "
        f"names {sorted(BUNDLED_ROBOTS)}, or an example-robot-data name such as 'ur5', "
        "'panda', 'kinova', 'z1', 'xarm7' (example_robot_data.robots_loader.ROBOTS)",
        source=text,
    )
