"""An OS lock on a result folder, held by its writer for the whole run.

A second ``pd-ilc run``/``paper``/``compare``/``sweep`` on the same ``--out`` (or a
``--resume`` beside a running run) is refused, with the holder's pid. The lock is
``flock(LOCK_EX | LOCK_NB)`` on the folder itself (opened read-only), so it adds no file to
the folder and the kernel drops it when the holder exits, even when it is killed. The holder's
pid is read from ``/proc/locks`` (Linux). Within one process the lock is re-entrant: a
process never refuses itself. Where ``fcntl`` does not exist (Windows) nothing is locked.
"""

from __future__ import annotations

import os
import re
import weakref
from collections.abc import Callable
from pathlib import Path

from ..errors import ConfigError

try:  # pragma: no cover - the import fails on Windows only
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

# (st_dev, st_ino) of a folder this process holds -> [its open fd, how many holders]
_HELD: dict[tuple[int, int], list[int]] = {}


def holder_pid(folder: Path) -> int | None:
    """The pid of the process that holds the lock on ``folder`` (None: not known)."""
    try:
        st = os.stat(folder)
        text = Path("/proc/locks").read_text(encoding="ascii", errors="replace")
    except OSError:
        return None
    device = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in text.splitlines():
        m = re.match(r"\d+:\s+FLOCK\s+\S+\s+WRITE\s+(\d+)\s+(\S+)\s", line)
        if m and m.group(2) == device:
            return int(m.group(1))
    return None


def lock_folder(folder: str | Path) -> Callable[[], None]:
    """Lock an existing result folder for this process; return the function that unlocks it.

    Args:
        folder: the result folder (it must exist).

    Returns:
        ``release()``: drops this hold (idempotent); the lock goes with the last hold.

    Raises:
        ConfigError: another process holds the folder; the message names its pid.
    """
    root = Path(folder)
    if fcntl is None:  # pragma: no cover - Windows
        return lambda: None
    fd = os.open(root, os.O_RDONLY)
    st = os.fstat(fd)
    key = (st.st_dev, st.st_ino)
    entry = _HELD.get(key)
    if entry is not None:
        os.close(fd)
        entry[1] += 1
    else:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            pid = holder_pid(root)
            who = "another process" if pid is None else f"pd-ilc process {pid}"
            raise ConfigError(
                f"{root} is in use: {who} is writing a result there (it holds the folder's "
                "lock); wait until it has finished (or stop it"
                f"{'' if pid is None else f': kill {pid}'}), or choose another output folder",
                name="out",
                value=str(root),
            ) from None
        entry = _HELD[key] = [fd, 1]
    held = entry
    done = False

    def release() -> None:
        nonlocal done
        if done:
            return
        done = True
        held[1] -= 1
        if held[1] == 0 and _HELD.get(key) is held:
            del _HELD[key]
            os.close(held[0])  # closing the descriptor drops the flock

    return release


class FolderHold:
    """A hold on a folder's lock that is released explicitly or when it is collected."""

    def __init__(self, folder: Path) -> None:
        self._release = lock_folder(folder)
        self._finalizer = weakref.finalize(self, self._release)

    def release(self) -> None:
        """Drop the hold now (idempotent)."""
        self._finalizer()


__all__ = ["FolderHold", "holder_pid", "lock_folder"]
