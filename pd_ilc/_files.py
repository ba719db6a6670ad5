"""Files pd-ilc writes: atomic writes, checksums, canonical JSON, safe case names.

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
from .errors import ConfigError

# No dots: History.save takes "<case>.npz" from the stem, so "a.b" would become "a.npz".
_SAFE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_\-]{0,99}$")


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


def check_case_name(name: str) -> str:
    """A case name, checked to be a plain file name (it names files in a result folder).

    Raises:
        ConfigError: the name is empty, longer than 100 characters, or holds characters
            other than letters, digits, ``_`` and ``-`` (no path separator, no dot).
    """
    if not isinstance(name, str) or not _SAFE_NAME.match(name):
        raise ConfigError(
            f"case name {name!r} names files in the result folder, so it must be a plain file "
            "name: 1-100 letters, digits, '_' or '-' (no '/', no '.'); rename the case",
            name="case",
            value=name,
        )
    return name


def package_version() -> str:
    """The pd-ilc version that wrote a result."""
    return __version__
