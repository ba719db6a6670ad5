"""Reading a result folder: its manifest, every listed file verified before use.

Every folder pd-ilc writes (``pd-ilc run``, ``paper``, ``compare`` and ``sweep`` with
``--out``) holds ``manifest.json``: the folder's kind, the inputs' fingerprint, the state of
each case, and the size and SHA-256 of every complete file. A run folder looks like::

    DIR/manifest.json                 what is complete, and a SHA-256 checksum per file
    DIR/trials/<case>/trial_0000.npz  one file per completed trial of a running case
    DIR/<case>.npz, DIR/<case>.json   the case's History (History.save) once it is complete
    DIR/summary.json                  once every case is complete

:class:`ResultFolder` reads a folder (:mod:`pd_ilc.results.writer` writes one). Loading
(:func:`load_results`, :func:`read_trials`) verifies sizes and checksums first: a truncated,
missing or tampered file is a :class:`~pd_ilc.errors.HistoryFormatError` naming the file.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from .._arguments import check_paths
from .._files import check_format, sha256_file, sha256_json
from ..errors import HistoryFormatError
from ..ilc.history import History, TrialRecord
from .trial_files import read_trial, trial_path

MANIFEST = "manifest.json"
FORMAT = "pd-ilc-results"
FORMAT_VERSION = 1
#: What wrote a folder (the manifest's ``kind``; folders of pd-ilc 0.1 are runs; a
#: ``"session"`` is :class:`pd_ilc.session.IlcSession`'s, trials recorded on a robot).
KINDS = ("run", "paper", "compare", "sweep", "session")

_F = TypeVar("_F", bound="ResultFolder")


@dataclass(frozen=True)
class CaseState:
    """What a result folder holds of one case.

    Attributes:
        name: the case name.
        n_trials: trials the run asks for.
        trials_complete: trials 0 .. trials_complete-1 are on disk.
        complete: the case's History is saved (``<case>.npz`` / ``<case>.json``).
    """

    name: str
    n_trials: int
    trials_complete: int
    complete: bool


class ResultFolder:
    """A result folder and its manifest, read only. Open one with :meth:`open`."""

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self._manifest = manifest

    @classmethod
    def read_manifest(cls, root: str | Path) -> dict[str, Any]:
        """The manifest of ``root``, checked for form and its own checksum (files not read).

        Raises:
            HistoryFormatError: the manifest is missing, not valid, or altered.
        """
        folder = Path(root)
        path = folder / MANIFEST
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            raise HistoryFormatError(
                f"{path} does not exist: {folder} is not a pd-ilc result folder (or the run "
                "was killed before its first write); run it again"
            ) from None
        except OSError as exc:
            raise HistoryFormatError(f"cannot read {path}: {exc.strerror}") from exc
        try:
            manifest = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise HistoryFormatError(
                f"{path} is not valid JSON ({exc}); the folder was altered: run it again"
            ) from exc
        _check_manifest(manifest, path)
        return dict(manifest)

    @classmethod
    def open(cls: type[_F], root: str | Path) -> _F:
        """Open an existing result folder and verify every file its manifest lists.

        Raises:
            HistoryFormatError: the manifest is missing, not valid, or altered, or a listed
                file is missing, truncated or altered (the message names the file).
        """
        folder = cls(Path(root), cls.read_manifest(root))
        folder.verify()
        return folder

    # -- what the manifest says --------------------------------------------------------------
    @property
    def kind(self) -> str:
        """What wrote the folder: ``"run"``, ``"paper"``, ``"compare"`` or ``"sweep"``."""
        return str(self._manifest.get("kind", "run"))

    @property
    def fingerprint(self) -> dict[str, Any]:
        """The inputs as recorded when the folder was started."""
        return dict(self._manifest["fingerprint"])

    @property
    def complete(self) -> bool:
        """Every case is complete and the folder was finished (its summary written)."""
        return bool(self._manifest["complete"])

    @property
    def files(self) -> dict[str, dict[str, Any]]:
        """Relative path -> ``{"sha256", "bytes"}`` of every complete file."""
        return {k: dict(v) for k, v in self._manifest["files"].items()}

    def cases(self) -> list[CaseState]:
        """The state of every case, in run order."""
        return [
            CaseState(
                name=name,
                n_trials=int(c["n_trials"]),
                trials_complete=int(c["trials_complete"]),
                complete=bool(c["complete"]),
            )
            for name, c in self._manifest["cases"].items()
        ]

    def case(self, name: str) -> CaseState:
        """The state of one case.

        Raises:
            HistoryFormatError: the folder has no such case.
        """
        for state in self.cases():
            if state.name == name:
                return state
        raise HistoryFormatError(
            f"{self.root / MANIFEST} has no case {name!r}; its cases are "
            f"{list(self._manifest['cases'])}"
        )

    # -- checking and reading files ------------------------------------------------------------
    def verify(self) -> None:
        """Check the size and SHA-256 of every listed file.

        Raises:
            HistoryFormatError: a file is missing, truncated or altered (named).
        """
        for rel, entry in self._manifest["files"].items():
            self._verify_file(rel, entry)

    def _verify_file(self, rel: str, entry: Mapping[str, Any]) -> Path:
        path = self._resolve(rel)
        try:
            size = path.stat().st_size
        except FileNotFoundError:
            raise HistoryFormatError(
                f"{path} is listed in {self.root / MANIFEST} but missing; the folder was "
                "altered: restore the file or run the experiment again"
            ) from None
        if size != entry["bytes"]:
            raise HistoryFormatError(
                f"{path} has {size} bytes but {entry['bytes']} were written (truncated or "
                "altered); restore the file or run the experiment again"
            )
        digest = sha256_file(path)
        if digest != entry["sha256"]:
            raise HistoryFormatError(
                f"{path} does not match its SHA-256 in {self.root / MANIFEST} (altered "
                f"after it was written: {digest[:12]}... != {entry['sha256'][:12]}...); "
                "restore the file or run the experiment again"
            )
        return path

    def _resolve(self, rel: str) -> Path:
        root = self.root.resolve()
        path = (root / rel).resolve()
        if not path.is_relative_to(root):
            raise HistoryFormatError(
                f"{self.root / MANIFEST} lists {rel!r}, a path outside the folder; the "
                "manifest was altered"
            )
        return path

    def trials(self, name: str) -> tuple[TrialRecord, ...]:
        """The complete trials of a running case, read back (checksums verified).

        For a complete case, the trials of its saved History.
        """
        state = self.case(name)
        if state.complete:
            return self.history(name).trials
        out = []
        for j in range(state.trials_complete):
            rel = trial_path(name, j)
            entry = self._manifest["files"].get(rel)
            if entry is None:
                raise HistoryFormatError(
                    f"{self.root / MANIFEST} says trial {j} of {name!r} is complete but does "
                    f"not list {rel}; the manifest was altered: run the experiment again"
                )
            out.append(read_trial(self._verify_file(rel, entry), j))
        return tuple(out)

    def history(self, name: str) -> History:
        """The saved History of a complete case (checksums verified).

        Raises:
            HistoryFormatError: the case is not complete, or its files are damaged.
        """
        state = self.case(name)
        if not state.complete:
            raise HistoryFormatError(
                f"case {name!r} in {self.root} is incomplete ({state.trials_complete} of "
                f"{state.n_trials} trials); finish it with `pd-ilc run EXPERIMENT.toml --out "
                f"{self.root} --resume`"
            )
        for suffix in (".npz", ".json"):
            rel = f"{name}{suffix}"
            entry = self._manifest["files"].get(rel)
            if entry is None:
                raise HistoryFormatError(
                    f"{self.root / MANIFEST} says case {name!r} is complete but does not "
                    f"list {rel}; the manifest was altered"
                )
            self._verify_file(rel, entry)
        return History.load(self.root / name)


def manifest_checksum(manifest: Mapping[str, Any]) -> str:
    """The ``manifest_sha256`` of a manifest: SHA-256 of its canonical JSON without it."""
    return sha256_json({k: v for k, v in manifest.items() if k != "manifest_sha256"})


def _check_manifest(manifest: Any, path: Path) -> None:
    """Raise HistoryFormatError unless ``manifest`` is a well-formed, unaltered manifest."""
    check_format(manifest, path, "result manifest", FORMAT, FORMAT_VERSION)
    if manifest.get("manifest_sha256") != manifest_checksum(manifest):
        raise HistoryFormatError(
            f"{path} does not match its own checksum (manifest_sha256): it was edited or "
            "damaged; run the experiment again"
        )
    try:
        cases = manifest["cases"]
        files = manifest["files"]
        ok = (
            isinstance(manifest["fingerprint"], dict)
            and isinstance(manifest["complete"], bool)
            and manifest.get("kind", "run") in KINDS
            and isinstance(cases, dict)
            and isinstance(files, dict)
            and all(
                isinstance(c["n_trials"], int)
                and isinstance(c["trials_complete"], int)
                and isinstance(c["complete"], bool)
                for c in cases.values()
            )
            and all(
                isinstance(e["sha256"], str) and isinstance(e["bytes"], int)
                for e in files.values()
            )
        )
    except (KeyError, TypeError):
        ok = False
    if not ok:
        raise HistoryFormatError(f"{path} lacks required entries or has entries of wrong types")


def load_results(root: str | Path) -> dict[str, History]:
    """The histories of a complete result folder, every file verified.

    Raises:
        HistoryFormatError: the folder is not a result folder, a file is missing,
            truncated or altered (named), or the run is incomplete (resume it first).
    """
    check_paths(root=root)
    folder = ResultFolder.open(root)
    return {c.name: folder.history(c.name) for c in folder.cases()}


def read_trials(root: str | Path, case: str) -> tuple[TrialRecord, ...]:
    """The complete trials of one case of a result folder, complete or not (verified)."""
    return ResultFolder.open(root).trials(case)


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "KINDS",
    "MANIFEST",
    "CaseState",
    "ResultFolder",
    "load_results",
    "read_trials",
]
