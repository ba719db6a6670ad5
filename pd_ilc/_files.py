"""Files pd-ilc writes: atomic writes, checksums, canonical JSON, format stamps, case names.

Every result pd-ilc writes goes through :func:`atomic_write`, so a reader (or a crash) sees
either the old file or the whole new one, never a part.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ._version import __version__
from .errors import ConfigError, HistoryFormatError

#: Kernel file systems (not storage): an output path under one is refused.
_VIRTUAL_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))

# No dots: History.save takes "<case>.npz" from the stem, so "a.b" would become "a.npz".
_SAFE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_\-]{0,99}$")

#: Case names a result folder's own files take (``<case>.json`` would overwrite them):
#: name -> that file. Refused in any letter case (case-insensitive file systems).
RESERVED_CASE_NAMES = {
    "manifest": "manifest.json",
    "summary": "summary.json",
    "comparison": "comparison.json",
    "sweep": "sweep.json",
}


def atomic_write(path: Path, write: Callable[[IO[Any]], object], *, binary: bool) -> None:
    """Write ``path`` through a temporary file in its folder: fsync, then rename over it.

    Args:
        path: the file to write.
        write: ``write(f)`` writes the content to the open file object ``f``.
        binary: open the temporary file in binary mode (else UTF-8 text).
    """
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; results are ordinary files
        with os.fdopen(fd, "wb" if binary else "w", encoding=None if binary else "utf-8") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)


def atomic_write_text(path: Path, text: str) -> None:
    """:func:`atomic_write` of a UTF-8 text."""
    atomic_write(path, lambda f: f.write(text), binary=False)


def fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the platform allows opening folders)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - file systems without folder fsync
        pass
    finally:
        os.close(fd)


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes, as hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def canonical_json(obj: Any) -> bytes:
    """``obj`` as compact JSON with sorted keys: the bytes its checksums are taken of."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":")).encode("utf-8")


def sha256_json(obj: Any) -> str:
    """SHA-256 of :func:`canonical_json` of ``obj``, as hex."""
    return hashlib.sha256(canonical_json(obj)).hexdigest()


def check_format(document: Any, path: Path, what: str, format_name: str, version: int) -> None:
    """Raise unless ``document`` (a parsed JSON file) is stamped ``format_name``, ``version``.

    Args:
        document: the parsed JSON.
        path: its file, for the message.
        what: what such a file is, for the message (``"history"``, ``"result manifest"``).
        format_name: the expected ``"format"`` (e.g. ``"pd-ilc-history"``).
        version: the ``"format_version"`` this pd-ilc reads.

    Raises:
        HistoryFormatError: another format, or another version of it.
    """
    if not isinstance(document, dict) or document.get("format") != format_name:
        raise HistoryFormatError(f"{path} is not a pd-ilc {what} (no format {format_name!r})")
    if document.get("format_version") != version:
        raise HistoryFormatError(
            f"{path} has format version {document.get('format_version')!r}; this pd-ilc "
            f"reads version {version}"
        )


def check_case_name(name: str) -> str:
    """A case name, checked to be a plain file name (it names files in a result folder).

    Raises:
        ConfigError: the name is empty, longer than 100 characters, holds characters
            other than letters, digits, ``_`` and ``-`` (no path separator, no dot), or is
            one of :data:`RESERVED_CASE_NAMES`.
    """
    if not isinstance(name, str) or not _SAFE_NAME.match(name):
        raise ConfigError(
            f"case name {name!r} names files in the result folder, so it must be a plain file "
            "name: 1-100 letters, digits, '_' or '-' (no '/', no '.'); rename the case",
            name="case",
            value=name,
        )
    own = RESERVED_CASE_NAMES.get(name.lower())
    if own is not None:
        raise ConfigError(
            f"case name {name!r} is reserved: the result folder writes its own {own}, which "
            f"{name}.json would overwrite (reserved: {', '.join(RESERVED_CASE_NAMES)}, in any "
            f'letter case); rename the case, e.g. name = "{name}_case"',
            name="case",
            value=name,
        )
    return name


def check_output_path(path: str | os.PathLike[str], *, folder: bool, what: str) -> Path:
    """An output path, checked before anything is written to it.

    Refused: an empty path (``Path("")`` would be the current folder), a path under
    ``/proc``, ``/sys`` or ``/dev``, an existing file where a folder is expected (or a folder
    where a file is expected), a path below an existing file, and a place this process
    cannot write in (probed by creating and removing a hidden file in the nearest existing
    folder, so read-only mounts are found too).

    Args:
        path: the output path as given.
        folder: a folder is expected (``--out``), else a file (``--json``, ``--plot``).
        what: how the message names the path (``"--out"``, ``"the result folder"``).

    Returns:
        The path.

    Raises:
        ConfigError: the path is refused; the message names it and the fix.
    """
    kind = "folder" if folder else "file"
    text = os.fspath(path) if isinstance(path, os.PathLike) else path
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(
            f"{what} is empty ({text!r}); give a {kind} name, e.g. "
            f"{'results/run1' if folder else 'results/report.json'}",
            name=what,
            value=text,
        )
    target = Path(text)
    resolved = target.resolve()
    for root in _VIRTUAL_ROOTS:
        if resolved == root or root in resolved.parents:
            raise ConfigError(
                f"{what} {text!r} is under {root}, a kernel file system, not storage; "
                f"choose a {kind} on disk",
                name=what,
                value=text,
            )
    try:
        exists = target.exists()
    except OSError as exc:
        raise ConfigError(
            f"{what} {text!r} cannot be examined ({exc.strerror}); choose another {kind}",
            name=what,
            value=text,
        ) from None
    if exists and folder and not target.is_dir():
        raise ConfigError(
            f"{what} {text!r} is an existing file, not a folder; choose a folder (it is "
            "created if needed)",
            name=what,
            value=text,
        )
    if exists and not folder and target.is_dir():
        raise ConfigError(
            f"{what} {text!r} is a folder, but a file is expected; give a file name, e.g. "
            f"{str(target / 'name')!r} with its extension",
            name=what,
            value=text,
        )
    parent = resolved if exists and folder else resolved.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(
            f"{what} {text!r} lies below {str(parent)!r}, which is a file, not a folder; "
            f"choose another {kind}",
            name=what,
            value=text,
        )
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".pd-ilc-probe.", suffix=".tmp")
    except OSError as exc:
        raise ConfigError(
            f"{what} {text!r}: cannot write in {str(parent)!r} ({exc.strerror}); choose a "
            f"{kind} where you can write",
            name=what,
            value=text,
        ) from None
    os.close(fd)
    os.unlink(probe)
    return target


def package_version() -> str:
    """The pd-ilc version that wrote a result."""
    return __version__
