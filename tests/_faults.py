"""Write faults on demand: a disk that fills after some bytes, for the StorageError tests."""

from __future__ import annotations

import errno
import os
from typing import Any

import pytest

import pd_ilc._files as files_module


class _FillingFile:
    """A file whose writes fail with ENOSPC once ``budget`` bytes are written in all."""

    def __init__(self, file: Any, budget: list[int]) -> None:
        self._file = file
        self._budget = budget

    def write(self, data: Any) -> int:
        n = len(data.encode("utf-8")) if isinstance(data, str) else memoryview(data).nbytes
        if n > self._budget[0]:
            self._budget[0] = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._budget[0] -= n
        return int(self._file.write(data))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._file, name)

    def __enter__(self) -> _FillingFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self._file.close()


def fill_disk_after(monkeypatch: pytest.MonkeyPatch, budget: int = 0, *, files: int = 0) -> None:
    """pd-ilc's writes fail with ENOSPC: after ``files`` whole files, then ``budget`` bytes.

    The atomic writes (:func:`pd_ilc._files.atomic_write`, through ``os.fdopen``) and the
    figures' ``savefig`` (once the disk is full) see the fault.
    """
    left = [budget]
    whole = [files]
    real = os.fdopen

    def fdopen(fd: int, *args: Any, **kwargs: Any) -> Any:
        file = real(fd, *args, **kwargs)
        if whole[0] > 0:
            whole[0] -= 1
            return file
        return _FillingFile(file, left)

    monkeypatch.setattr(files_module.os, "fdopen", fdopen)
    import matplotlib.figure

    savefig = matplotlib.figure.Figure.savefig

    def full_savefig(self: Any, fname: Any, *args: Any, **kwargs: Any) -> Any:
        if whole[0] <= 0 and left[0] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return savefig(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full_savefig)
