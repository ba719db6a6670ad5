"""Files pd-ilc writes: atomic writes, write faults, checksums, JSON, format stamps, case names.

Every result pd-ilc writes goes through :func:`atomic_write`, so a reader (or a crash) sees
either the old file or the whole new one, never a part. Every write (results, sessions,
sweeps, figures, pages) runs inside :func:`storage_faults`, which turns the faults of the
place it writes to (a full disk, a file-size limit, a quota, a read-only or forbidden
folder) into a :class:`~pd_ilc.errors.StorageError` that names the file, the bytes it
needed where known, and the way on (:func:`way_on`: ``--resume`` for a result folder,
reopening a session).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from pathlib import Path
from typing import IO, Any

from ._version import __version__
from .errors import ConfigError, HistoryFormatError, StorageError

#: The write faults reported as StorageError: errno -> (what happened, what to do first).
STORAGE_FAULTS: dict[int, tuple[str, str]] = {
    errno.ENOSPC: ("the disk is full", "free space there"),
    errno.EDQUOT: ("the disk quota is used up", "free space or raise the quota"),
    errno.EFBIG: (
        "the file would exceed this process's file-size limit",
        "raise the limit (ulimit -f unlimited)",
    ),
    errno.EROFS: ("its file system is read-only", "remount it read-write"),
    errno.EACCES: ("this user may not write there", "give this user write permission there"),
    errno.EPERM: ("this user may not write there", "give this user write permission there"),
}

# What to do once a write fault is fixed, set by the writer of a result folder or session.
_WAY_ON: ContextVar[str | None] = ContextVar("pd_ilc_way_on", default=None)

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


@contextlib.contextmanager
def way_on(text: str | None) -> Iterator[None]:
    """Within the block, a :class:`StorageError` says ``text`` is the way on (``--resume``)."""
    token = _WAY_ON.set(text)
    try:
        yield
    finally:
        _WAY_ON.reset(token)


@contextlib.contextmanager
def storage_faults(path: str | os.PathLike[str], *, needed: int | None = None) -> Iterator[None]:
    """Turn the write faults of :data:`STORAGE_FAULTS` raised in the block into StorageError.

    Args:
        path: the file (or folder) the block writes.
        needed: the bytes the file needs, where known.

    Raises:
        StorageError: the block raised an OSError of :data:`STORAGE_FAULTS`; the message
            names the file, the bytes it needed (and those free there, for a full disk),
            what to do, and the way on (:func:`way_on`, else "write it again").
    """
    try:
        yield
    except StorageError:
        raise
    except OSError as exc:
        if exc.errno not in STORAGE_FAULTS:
            raise
        raise storage_error(exc, Path(os.fspath(path)), needed) from exc


def storage_error(exc: OSError, path: Path, needed: int | None = None) -> StorageError:
    """The StorageError of a write fault ``exc`` (an errno of :data:`STORAGE_FAULTS`)."""
    code = int(exc.errno or 0)
    what, fix = STORAGE_FAULTS[code]
    target = path  # the file meant, not the temporary one the fault may name
    amount = ""
    room = code in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)  # the size matters to these
    if needed is not None and room:
        amount = f"; it needs {_size(needed)}"
    if code == errno.EFBIG:
        limit = _file_size_limit()
        if limit is not None:
            what += f" of {_size(limit)}"
    if code in (errno.ENOSPC, errno.EDQUOT):
        free = _free_bytes(target)
        if free is not None:
            amount += f"{', ' if amount else '; '}{_size(free)} free there"
    way = _WAY_ON.get() or "write it again"
    reason = exc.strerror or os.strerror(code)
    message = f"cannot write {target} ({reason}): {what}{amount}; {fix}, then {way}"
    return StorageError(message, errno=code, path=str(target), needed=needed, way_on=way)


def relocated(error: StorageError, written: Path, meant: Path) -> StorageError:
    """``error`` naming ``meant`` where it names ``written`` (a temporary file or folder)."""
    old, new = str(written), str(meant)
    path = None if error.path is None else error.path.replace(old, new)
    return StorageError(
        str(error).replace(old, new),
        errno=error.errno,
        path=path,
        needed=error.needed,
        way_on=error.way_on,
    )


def _size(n: int) -> str:
    """``n`` bytes for a message: "1234 bytes", "9.2 MB (9168832 bytes)"."""
    if n < 10_000:
        return f"{n} bytes"
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit} ({n} bytes)"
    return f"{n} bytes"  # pragma: no cover - n >= 10000 has a unit


def _file_size_limit() -> int | None:
    """This process's file-size limit (RLIMIT_FSIZE) [bytes], or None (none, or unknown)."""
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    return None if soft == resource.RLIM_INFINITY else int(soft)


def _free_bytes(path: Path) -> int | None:
    """Bytes free for this user on the file system of ``path`` (None: not known)."""
    folder = path if path.is_dir() else path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        return int(shutil.disk_usage(folder).free)
    except OSError:
        return None


def make_folder(folder: str | os.PathLike[str]) -> Path:
    """Create ``folder`` and its parents if needed (write faults: :class:`StorageError`)."""
    path = Path(os.fspath(folder))
    with storage_faults(path):
        path.mkdir(parents=True, exist_ok=True)
    return path


def atomic_write(
    path: Path,
    write: Callable[[IO[Any]], object],
    *,
    binary: bool,
    needed: int | None = None,
) -> None:
    """Write ``path`` through a temporary file in its folder: fsync, then rename over it.

    A write fault (:data:`STORAGE_FAULTS`) removes the temporary file and raises
    :class:`StorageError`; ``path`` is then as it was.

    Args:
        path: the file to write.
        write: ``write(f)`` writes the content to the open file object ``f``.
        binary: open the temporary file in binary mode (else UTF-8 text).
        needed: the bytes the content takes, where known (for the message of a fault).

    Raises:
        StorageError: a write fault; the message names ``path``, the bytes the content
            needs (measured by writing it again to a sink that keeps nothing, where not
            given) and the way on.
    """
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            os.fchmod(fd, 0o644)  # mkstemp makes 0600; results are ordinary files
            mode, encoding = ("wb", None) if binary else ("w", "utf-8")
            with os.fdopen(fd, mode, encoding=encoding) as f:
                write(f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        fsync_folder(path.parent)
    except OSError as exc:
        if isinstance(exc, StorageError) or exc.errno not in STORAGE_FAULTS:
            raise
        size = needed if needed is not None else _measure(write, binary=binary)
        raise storage_error(exc, path, size) from exc


class _Sink(io.RawIOBase):
    """A seekable binary file that keeps nothing, only how large it would be [bytes]."""

    def __init__(self) -> None:
        self.position = 0
        self.size = 0

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        n = memoryview(data).nbytes
        self.position += n
        self.size = max(self.size, self.position)
        return n

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        base = {io.SEEK_SET: 0, io.SEEK_CUR: self.position, io.SEEK_END: self.size}[whence]
        self.position = base + offset
        return self.position

    def tell(self) -> int:
        return self.position


def _measure(write: Callable[[IO[Any]], object], *, binary: bool) -> int | None:
    """The bytes ``write`` writes (into a :class:`_Sink`), or None if it cannot be measured."""
    sink = _Sink()
    try:
        raw = io.BufferedWriter(sink)
        f: IO[Any] = raw if binary else io.TextIOWrapper(raw, encoding="utf-8")
        write(f)
        f.flush()
    except Exception:
        return None
    return sink.size


def atomic_write_text(path: Path, text: str) -> None:
    """:func:`atomic_write` of a UTF-8 text."""
    data = text.encode("utf-8")
    atomic_write(path, lambda f: f.write(data), binary=True, needed=len(data))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """:func:`atomic_write` of bytes."""
    atomic_write(path, lambda f: f.write(data), binary=True, needed=len(data))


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
        fix = STORAGE_FAULTS[exc.errno][1] + " or " if exc.errno in STORAGE_FAULTS else ""
        raise ConfigError(
            f"{what} {text!r}: cannot write in {str(parent)!r} ({exc.strerror}); {fix}choose "
            f"a {kind} where you can write",
            name=what,
            value=text,
        ) from None
    os.close(fd)
    os.unlink(probe)
    return target


def package_version() -> str:
    """The pd-ilc version that wrote a result."""
    return __version__
