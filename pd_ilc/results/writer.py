"""The one writer of result folders: ``pd-ilc run``, ``paper``, ``compare`` and ``sweep``.

Every file is written atomically (a temporary file in the same folder, fsync, rename,
:func:`pd_ilc._files.atomic_write`), and the manifest (:mod:`pd_ilc.results.folder`) is
rewritten, atomically too, only *after* the file it lists is in place; a listed file that
is about to be replaced is first taken off the manifest. A writer killed at any instant
therefore leaves a folder whose manifest lists only whole files with their true checksums;
a file that was being written is a hidden temporary (``.<name>.*.tmp``), never a half file
under its own name, and :meth:`ResultWriter.remove_temporaries` deletes it on resume.
Figures and other files made by code above this layer go through
:meth:`ResultWriter.write_files`: made in a hidden temporary folder, then renamed in place.

A write that fails for want of room, of a file-size limit or of permission (a
:class:`~pd_ilc.errors.StorageError`, :func:`pd_ilc._files.storage_faults`) therefore
leaves a valid folder too, and its message gives the way on for the folder's kind
(:data:`WAY_ON`: ``--resume`` for a run or a sweep, ``pd-ilc learn DIR`` for a session).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from .._files import (
    atomic_write,
    atomic_write_text,
    check_case_name,
    check_output_path,
    fsync_folder,
    make_folder,
    package_version,
    relocated,
    sha256_file,
    storage_faults,
    way_on,
)
from .._validation import check_one_of
from ..errors import ConfigError, StorageError
from ..ilc.history import History, TrialRecord
from .folder import FORMAT, FORMAT_VERSION, KINDS, MANIFEST, ResultFolder, manifest_checksum
from .lock import FolderHold
from .trial_files import trial_arrays, trial_path

_W = TypeVar("_W", bound="ResultWriter")

#: ``produce(folder)`` writes files into ``folder`` and returns their paths (e.g. figures).
FileProducer = Callable[[Path], Iterable["str | Path"]]

#: What to do after a write fault (a full disk, a size limit), by the folder's kind.
WAY_ON = {
    "run": "continue with `pd-ilc run EXPERIMENT.toml --out {root} --resume` "
    "(run_stored(..., resume=True)): the folder keeps every complete trial",
    "sweep": "continue with `pd-ilc sweep SWEEP.toml --out {root} --resume`: the folder keeps "
    "every finished point",
    "paper": "run `pd-ilc paper --out {root}` again (it replaces the folder)",
    "compare": "run the comparison again with --out {root} (it replaces the folder)",
    "session": "continue with `pd-ilc learn {root}` (IlcSession.open): the session keeps "
    "every stored trial and writes the pending command; a log that was not stored is "
    "recorded again with --record",
}


class ResultWriter(ResultFolder):
    """A result folder being written, and its manifest: the only object that writes results.

    Build one with :meth:`create` (a new folder) or :meth:`open` (an existing folder, every
    listed file verified, to resume it). Both take the folder's OS lock
    (:mod:`pd_ilc.results.lock`), held until :meth:`finish` or :meth:`release` (or the
    process ends): another process that writes there is refused, with this one's pid.
    """

    _hold: FolderHold | None = None

    @classmethod
    def create(
        cls,
        root: str | Path,
        *,
        fingerprint: Mapping[str, Any],
        cases: Mapping[str, int] | None = None,
        kind: str = "run",
        replace: bool = False,
    ) -> ResultWriter:
        """Start a new folder in ``root`` (created if needed).

        Args:
            root: the result folder.
            fingerprint: JSON-able description of the inputs; :meth:`check_fingerprint`
                compares it on resume.
            cases: case name -> number of trials, in run order (none for a comparison or a
                sweep).
            kind: what writes the folder, one of :data:`~pd_ilc.results.folder.KINDS`.
            replace: start over in a folder that holds a previous result of the same kind
                (``pd-ilc paper --out DIR`` run twice), instead of refusing. A run folder that
                holds no file yet (its run failed or was killed in its first trial) is
                started over in without it.

        Raises:
            ConfigError: ``root`` already holds a result (resume it, or choose another
                folder) or, with ``replace``, a result of another kind; a bad kind; a case
                name that is not a plain file name.
        """
        check_one_of(kind, KINDS, "kind")
        folder = check_output_path(root, folder=True, what="the result folder")
        names = dict(cases or {})
        for name in names:
            check_case_name(name)
        make_folder(folder)
        hold = FolderHold(folder)  # refused while another process writes there
        try:
            cls._check_replaceable(folder, kind, replace)
        except BaseException:
            hold.release()
            raise
        manifest = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "kind": kind,
            "pd_ilc_version": package_version(),
            "fingerprint": dict(fingerprint),
            "complete": False,
            "cases": {
                name: {"n_trials": int(n), "trials_complete": 0, "complete": False}
                for name, n in names.items()
            },
            "files": {},
        }
        writer = cls(folder, manifest)
        writer._hold = hold
        try:
            writer._write_manifest()
        except BaseException:
            hold.release()
            raise
        return writer

    @classmethod
    def open(cls: type[_W], root: str | Path) -> _W:
        """Open an existing folder to write on (resume), every listed file verified.

        Raises:
            ConfigError: another process writes there (its pid named).
            HistoryFormatError: the manifest or a listed file is missing or altered.
        """
        folder = Path(root)
        hold = FolderHold(folder) if folder.is_dir() else None
        try:
            writer = super().open(folder)
        except BaseException:
            if hold is not None:
                hold.release()
            raise
        writer._hold = hold
        return writer

    def release(self) -> None:
        """Drop this writer's hold on the folder's lock (:meth:`finish` does it)."""
        if self._hold is not None:
            self._hold.release()
            self._hold = None

    @classmethod
    def _check_replaceable(cls, folder: Path, kind: str, replace: bool) -> None:
        """Raise ConfigError unless a new ``kind`` may start in ``folder``."""
        if not (folder / MANIFEST).exists():
            return
        previous = cls(folder, cls.read_manifest(folder))
        held = previous.kind
        # A run folder that holds no file (its run was refused or killed in its first
        # trial) holds no result: the corrected rerun starts over in it.
        empty = held == kind == "run" and not previous.complete and not previous.files
        if not replace and not empty:
            raise ConfigError(
                f"{folder} already holds a {held} ({folder / MANIFEST}); continue it with "
                "--resume (resume=True), or choose another output folder",
                name="out",
                value=str(folder),
            )
        if held != kind:
            raise ConfigError(
                f"{folder} holds a pd-ilc {held} result, and a {kind} replaces only a "
                f"{kind}; choose another output folder",
                name="out",
                value=str(folder),
            )

    # -- resuming --------------------------------------------------------------------------
    def check_kind(self, kind: str) -> None:
        """Raise ConfigError unless the folder was written by a ``kind`` (to resume it)."""
        if self.kind != kind:
            raise ConfigError(
                f"{self.root} holds a pd-ilc {self.kind} result, not a {kind}; choose another "
                "output folder",
                name="out",
                value=str(self.root),
            )

    def check_fingerprint(self, fingerprint: Mapping[str, Any]) -> None:
        """Raise ConfigError unless a resumed run has the recorded inputs."""
        recorded = self._manifest["fingerprint"]
        now = json.loads(json.dumps(dict(fingerprint)))
        if now != recorded:
            keys = sorted(k for k in {*recorded, *now} if recorded.get(k) != now.get(k))
            raise ConfigError(
                f"{self.root} holds a run of other inputs (they differ in {keys}); resume "
                "with the experiment that started it, or choose another output folder",
                name="resume",
                value=keys,
            )

    def remove_temporaries(self) -> list[Path]:
        """Delete the temporaries a killed writer left (``.<name>.*.tmp``); return them.

        They are never listed in the manifest: the rename that completes a file had not
        happened.
        """
        listed = set(self._manifest["files"])
        removed = []
        for path in sorted(self.root.rglob(".*.tmp"), reverse=True):
            rel = path.relative_to(self.root).as_posix()
            if rel in listed:
                continue
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
                removed.append(path)
            elif path.is_file():
                with self.writing(), storage_faults(path):
                    path.unlink(missing_ok=True)
                removed.append(path)
        return removed

    # -- writing ---------------------------------------------------------------------------
    def write_trial(self, name: str, record: TrialRecord) -> Path:
        """Write a just-completed trial of a running case, then list it in the manifest.

        Raises:
            ConfigError: the trial is not the next one of the case.
        """
        state = self.case(name)
        if record.index != state.trials_complete or state.complete:
            raise ConfigError(
                f"trial {record.index} of case {name!r} cannot be written: the folder holds "
                f"{state.trials_complete} trials of it (complete: {state.complete})",
                name="trial",
                value=record.index,
            )
        rel = trial_path(name, record.index)
        arrays = trial_arrays(record)
        path = self._write(rel, lambda f: np.savez(f, allow_pickle=False, **arrays), binary=True)
        self._add(rel)
        self._manifest["cases"][name]["trials_complete"] = record.index + 1
        self._write_manifest()
        return path

    def write_history(self, history: History) -> None:
        """Save a complete case's History and list it; its trial files are then removed."""
        name = check_case_name(history.name)
        state = self.case(name)
        self._unlist([f"{name}.npz", f"{name}.json"])
        with self.writing():
            npz, js = history.save(self.root / name)
        for path in (npz, js):
            self._add(path.name)
        trial_files = [trial_path(name, j) for j in range(state.trials_complete)]
        for rel in trial_files:
            self._manifest["files"].pop(rel, None)
        case = self._manifest["cases"][name]
        case["trials_complete"] = history.n_trials
        case["complete"] = True
        self._write_manifest()
        with self.writing(), storage_faults(self.root / "trials"):
            for rel in trial_files:
                (self.root / rel).unlink(missing_ok=True)
            for folder in (self.root / "trials" / name, self.root / "trials"):
                if folder.is_dir() and not any(folder.iterdir()):
                    folder.rmdir()

    def write_text(self, rel: str, text: str, *, listed: bool = True) -> Path:
        """Write a UTF-8 text file in the folder atomically and (by default) list it.

        Args:
            rel: the path relative to the folder.
            text: the content.
            listed: list it in the manifest; False for files that check themselves and
                come in numbers (a sweep's point files), so the manifest is not rewritten
                for each.
        """
        data = text.encode("utf-8")
        path = self._write(rel, lambda f: f.write(data), binary=True, needed=len(data))
        if listed:
            self._add(rel)
            self._write_manifest()
        return path

    def write_json(self, rel: str, obj: Any, *, listed: bool = True, indent: int = 2) -> Path:
        """Write a JSON file in the folder atomically and (by default) list it."""
        return self.write_text(rel, json.dumps(obj, indent=indent), listed=listed)

    def write_bytes(self, rel: str, data: bytes) -> Path:
        """Write a binary file in the folder atomically and list it."""
        path = self._write(rel, lambda f: f.write(data), binary=True, needed=len(data))
        self._add(rel)
        self._write_manifest()
        return path

    def write_files(self, produce: FileProducer) -> list[Path]:
        """Let ``produce`` write files (e.g. figures), then move them in place and list them.

        ``produce(folder)`` writes into a hidden temporary folder inside the result folder
        and returns the paths it wrote; each is then renamed to the same relative path in
        the result folder. A kill while ``produce`` runs leaves only the temporary folder.

        Returns:
            The final paths, in ``produce``'s order.

        Raises:
            ConfigError: ``produce`` returned a path outside its folder.
        """
        # Absolute, so that the paths produce() returns are the same from any working folder.
        with self.writing(), _staging(self.root.resolve()) as staging:
            try:
                with storage_faults(self.root):
                    made = [Path(p) for p in produce(staging)]
            except StorageError as exc:  # name the file as it is called in the folder
                raise relocated(exc, staging, self.root.resolve()) from exc.__cause__
            rels = []
            for path in made:
                full = (path if path.is_absolute() else staging / path).resolve()
                if not full.is_relative_to(staging.resolve()):
                    raise ConfigError(
                        f"{path} is outside the folder the files were to be written in "
                        f"({staging})",
                        name="path",
                        value=str(path),
                    )
                rels.append(full.relative_to(staging.resolve()).as_posix())
            self._unlist(rels)
            finals = [_move(staging / rel, self.root / rel) for rel in rels]
            for rel in rels:
                self._add(rel)
            self._write_manifest()
            return finals

    def record_files(self, paths: Iterable[str | Path]) -> None:
        """List files that another writer put in the folder (e.g. figures), with checksums.

        Prefer :meth:`write_files`, which also keeps a half-written file out of sight.

        Raises:
            ConfigError: a path is outside the folder.
        """
        root = self.root.resolve()
        for p in paths:
            path = Path(p).resolve()
            if not path.is_relative_to(root):
                raise ConfigError(
                    f"{p} is outside the result folder {self.root}",
                    name="path",
                    value=str(p),
                )
            self._add(path.relative_to(root).as_posix())
        self._write_manifest()

    def finish(self, summary: Mapping[str, Any] | None, *, name: str = "summary.json") -> Path:
        """Write the summary (``summary.json`` unless named) and mark the folder complete.

        Args:
            summary: JSON-able summary, or None: only mark the folder complete.
            name: the summary's file name.

        Returns:
            The summary's path (the manifest's when there is no summary).

        Raises:
            ConfigError: a case is not complete yet.
        """
        unfinished = [c.name for c in self.cases() if not c.complete]
        if unfinished:
            raise ConfigError(
                f"cases {unfinished} are not complete; finish them before the summary",
                name="cases",
                value=unfinished,
            )
        path = self.root / MANIFEST
        if summary is not None:
            path = self.write_json(name, dict(summary))
        self._manifest["complete"] = True
        self._write_manifest()
        self.release()
        return path

    # -- the manifest ------------------------------------------------------------------------
    def writing(self) -> contextlib.AbstractContextManager[None]:
        """A block whose write faults (StorageError) give this folder's way on (:data:`WAY_ON`)."""
        text = WAY_ON.get(self.kind, "write the folder {root} again")
        return way_on(text.format(root=self.root))

    def _write(
        self,
        rel: str,
        write: Callable[[Any], object],
        *,
        binary: bool,
        needed: int | None = None,
    ) -> Path:
        """Atomically write ``rel``; a listed file is first taken off the manifest."""
        path = self._resolve(rel)
        self._unlist([rel])
        with self.writing():
            make_folder(path.parent)
            atomic_write(path, write, binary=binary, needed=needed)
        return path

    def _unlist(self, rels: Iterable[str]) -> None:
        """Take files about to be replaced off the manifest (and the folder is not complete)."""
        listed = [rel for rel in rels if rel in self._manifest["files"]]
        if listed:
            for rel in listed:
                del self._manifest["files"][rel]
            self._manifest["complete"] = False
            self._write_manifest()

    def _add(self, rel: str) -> None:
        path = self._resolve(rel)
        self._manifest["files"][rel] = {"sha256": sha256_file(path), "bytes": path.stat().st_size}

    def _write_manifest(self) -> None:
        self._manifest.pop("manifest_sha256", None)
        self._manifest["manifest_sha256"] = manifest_checksum(self._manifest)
        text = json.dumps(self._manifest, indent=2)
        with self.writing():
            atomic_write_text(self.root / MANIFEST, text)


@contextlib.contextmanager
def _staging(folder: Path) -> Iterator[Path]:
    """A hidden temporary folder in ``folder`` (``.files.*.tmp``), removed afterwards."""
    make_folder(folder)
    with storage_faults(folder):
        staging = Path(tempfile.mkdtemp(dir=folder, prefix=".files.", suffix=".tmp"))
    try:
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _move(source: Path, target: Path) -> Path:
    """Make ``source`` durable, then rename it to ``target`` (atomic on one file system)."""
    with storage_faults(target, needed=source.stat().st_size):
        with open(source, "rb") as f:
            os.fsync(f.fileno())
        make_folder(target.parent)
        os.replace(source, target)
    fsync_folder(target.parent)
    return target


def write_file(path: str | Path, produce: Callable[[Path], object]) -> Path:
    """Write one file atomically through code that writes to a path (e.g. ``savefig``).

    ``produce(tmp)`` writes the file at ``tmp``, a path of the same name in a hidden
    temporary folder next to ``path``; it is then renamed to ``path``. A kill leaves only
    the temporary folder, never a half file at ``path``.

    Args:
        path: the file to write (its folder is created).
        produce: writes the file at the path it is given.

    Returns:
        ``path``.
    """
    target = check_output_path(path, folder=False, what="the output file")
    with _staging(target.parent) as staging:
        tmp = staging / target.name
        try:
            with storage_faults(target):
                produce(tmp)
        except StorageError as exc:
            raise relocated(exc, tmp, target) from exc.__cause__
        return _move(tmp, target)


def add_files(root: str | Path, produce: FileProducer) -> list[Path]:
    """Add files (e.g. a sweep's figures) to an existing result folder; return their paths.

    Args:
        root: the result folder (every listed file is verified first).
        produce: ``produce(folder)`` writes the files into ``folder``, returns their paths.

    Raises:
        HistoryFormatError: ``root`` is not a result folder, or a listed file is damaged.
    """
    return ResultWriter.open(root).write_files(produce)


__all__ = ["FileProducer", "ResultWriter", "add_files", "write_file"]
