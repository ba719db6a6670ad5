"""Crash-safe result folders: each trial on disk as soon as it completes, resumable.

A result folder written by :func:`run_stored` (``pd-ilc run EXPERIMENT.toml --out DIR``)
holds::

    DIR/manifest.json                 what is complete, and a SHA-256 checksum per file
    DIR/trials/<case>/trial_0000.npz  one file per completed trial of a running case
    DIR/<case>.npz, DIR/<case>.json   the case's History (History.save) once it is complete
    DIR/summary.json                  once every case is complete

Every file is written atomically (a temporary file in the same folder, fsync, rename), and
the manifest is rewritten (atomically too) only *after* the file it lists is in place. A
run killed at any instant therefore leaves a folder whose manifest lists only whole files;
a trial that was being computed, or written, is simply not listed. :func:`run_stored` with
``resume=True`` reads the complete trials back (checksums verified) and continues with the
next one, fed by the last one's torque. The engine is deterministic given that torque and
every random part is seeded per trial (``SeedSequence([seed, j])``), so the resumed history
equals an uninterrupted one bit for bit.

Loading (:func:`load_results`, :func:`read_trials`) verifies sizes and checksums first: a
truncated, missing or tampered file is a :class:`~pd_ilc.errors.HistoryFormatError` naming
the file. Arrays are read with ``allow_pickle=False``; case names are checked to be plain
file names, so nothing is written outside the folder.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_write, canonical_json, check_case_name, package_version, sha256_file
from .._validation import frozen
from ..errors import ConfigError, HistoryFormatError
from ..ilc.engine import ProgressCallback, run_ilc
from ..ilc.history import History, TrialRecord
from ..sim.simulate import TrialResult

MANIFEST = "manifest.json"
FORMAT = "pd-ilc-results"
FORMAT_VERSION = 1
_TRIAL_SERIES = ("t", "q", "dq", "e", "de", "torque", "feedforward", "kp", "kd")
_TRIAL_OPTIONAL = ("q_noise", "dq_noise")


def _trial_path(case: str, index: int) -> str:
    return f"trials/{case}/trial_{index:04d}.npz"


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


class ResultStore:
    """A result folder and its manifest (the only object that writes into the folder).

    Build one with :meth:`create` (a new run) or :meth:`open` (an existing folder, every
    listed file verified).
    """

    def __init__(self, root: Path, manifest: dict[str, Any]) -> None:
        self.root = root
        self._manifest = manifest

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def create(
        cls, root: str | Path, *, fingerprint: Mapping[str, Any], cases: Mapping[str, int]
    ) -> ResultStore:
        """Start a new run in ``root`` (created if needed).

        Args:
            root: the result folder.
            fingerprint: JSON-able description of the run's inputs; :meth:`check_fingerprint`
                compares it on resume.
            cases: case name -> number of trials, in run order.

        Raises:
            ConfigError: ``root`` already holds a run (resume it or choose another folder),
                or a case name is not a plain file name.
        """
        folder = Path(root)
        if (folder / MANIFEST).exists():
            raise ConfigError(
                f"{folder} already holds a run ({folder / MANIFEST}); continue it with "
                "--resume (resume=True), or choose another output folder",
                name="out",
                value=str(folder),
            )
        for name in cases:
            check_case_name(name)
        folder.mkdir(parents=True, exist_ok=True)
        manifest = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "pd_ilc_version": package_version(),
            "fingerprint": dict(fingerprint),
            "complete": False,
            "cases": {
                name: {"n_trials": int(n), "trials_complete": 0, "complete": False}
                for name, n in cases.items()
            },
            "files": {},
        }
        store = cls(folder, manifest)
        store._write_manifest()
        return store

    @classmethod
    def open(cls, root: str | Path) -> ResultStore:
        """Open an existing result folder and verify every file its manifest lists.

        Raises:
            HistoryFormatError: the manifest is missing, not valid, or altered, or a listed
                file is missing, truncated or altered (the message names the file).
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
        store = cls(folder, manifest)
        store.verify()
        return store

    # -- reading ---------------------------------------------------------------------------
    @property
    def fingerprint(self) -> dict[str, Any]:
        """The run's inputs as recorded when it started."""
        return dict(self._manifest["fingerprint"])

    @property
    def complete(self) -> bool:
        """Every case is complete and the summary is written."""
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
            rel = _trial_path(name, j)
            entry = self._manifest["files"].get(rel)
            if entry is None:
                raise HistoryFormatError(
                    f"{self.root / MANIFEST} says trial {j} of {name!r} is complete but does "
                    f"not list {rel}; the manifest was altered: run the experiment again"
                )
            out.append(_read_trial(self._verify_file(rel, entry), j))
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

    # -- writing ---------------------------------------------------------------------------
    def remove_temporaries(self) -> list[Path]:
        """Delete the temporary files a killed writer left (``.<name>.*.tmp``); return them.

        They are never listed in the manifest: the rename that completes a file had not
        happened.
        """
        listed = set(self._manifest["files"])
        removed = []
        for path in self.root.rglob(".*.tmp"):
            rel = path.relative_to(self.root).as_posix()
            if path.is_file() and rel not in listed:
                path.unlink()
                removed.append(path)
        return removed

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
        rel = _trial_path(name, record.index)
        path = self.root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = _trial_arrays(record)
        atomic_write(path, lambda f: np.savez(f, allow_pickle=False, **arrays), binary=True)
        self._add(rel)
        self._manifest["cases"][name]["trials_complete"] = record.index + 1
        self._write_manifest()
        return path

    def write_history(self, history: History) -> None:
        """Save a complete case's History and list it; its trial files are then removed."""
        name = check_case_name(history.name)
        state = self.case(name)
        npz, js = history.save(self.root / name)
        for path in (npz, js):
            self._add(path.name)
        trial_files = [_trial_path(name, j) for j in range(state.trials_complete)]
        for rel in trial_files:
            self._manifest["files"].pop(rel, None)
        case = self._manifest["cases"][name]
        case["trials_complete"] = history.n_trials
        case["complete"] = True
        self._write_manifest()
        for rel in trial_files:
            (self.root / rel).unlink(missing_ok=True)
        for folder in (self.root / "trials" / name, self.root / "trials"):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()

    def write_json(self, rel: str, obj: Any) -> Path:
        """Write a JSON file in the folder atomically and list it."""
        path = self._resolve(rel)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda f: f.write(json.dumps(obj, indent=2)), binary=False)
        self._add(rel)
        self._write_manifest()
        return path

    def record_files(self, paths: Iterable[str | Path]) -> None:
        """List files that another writer put in the folder (e.g. figures), with checksums.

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

    def finish(self, summary: Mapping[str, Any]) -> Path:
        """Write ``summary.json`` and mark the run complete.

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
        path = self.write_json("summary.json", dict(summary))
        self._manifest["complete"] = True
        self._write_manifest()
        return path

    def _add(self, rel: str) -> None:
        path = self._resolve(rel)
        self._manifest["files"][rel] = {"sha256": sha256_file(path), "bytes": path.stat().st_size}

    def _write_manifest(self) -> None:
        body = {k: v for k, v in self._manifest.items() if k != "manifest_sha256"}
        self._manifest["manifest_sha256"] = hashlib.sha256(canonical_json(body)).hexdigest()
        text = json.dumps(self._manifest, indent=2)
        atomic_write(self.root / MANIFEST, lambda f: f.write(text), binary=False)


def _check_manifest(manifest: Any, path: Path) -> None:
    """Raise HistoryFormatError unless ``manifest`` is a well-formed, unaltered manifest."""
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise HistoryFormatError(f"{path} is not a pd-ilc result manifest (no format {FORMAT!r})")
    if manifest.get("format_version") != FORMAT_VERSION:
        raise HistoryFormatError(
            f"{path} has format version {manifest.get('format_version')!r}; this pd-ilc reads "
            f"version {FORMAT_VERSION}"
        )
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    if manifest.get("manifest_sha256") != hashlib.sha256(canonical_json(body)).hexdigest():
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


def _trial_arrays(record: TrialRecord) -> dict[str, np.ndarray]:
    r = record.result
    arrays: dict[str, np.ndarray] = {
        "t": r.t,
        "q": r.q,
        "dq": r.dq,
        "e": r.e,
        "de": r.de,
        "torque": r.torque,
        "feedforward": record.feedforward,
        "kp": record.kp,
        "kd": record.kd,
        "index": np.array(record.index),
        "beta": np.array(record.beta, dtype=np.float64),
        "n_steps_taken": np.array(r.n_steps_taken),
        "max_error_ratio": np.array(r.max_error_ratio, dtype=np.float64),
    }
    for name in _TRIAL_OPTIONAL:
        value = getattr(r, name)
        if value is not None:
            arrays[name] = value
    return arrays


def _read_trial(path: Path, index: int) -> TrialRecord:
    """Read one trial file (already checksum-verified) into a TrialRecord."""
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as npz:
            arrays = {k: np.array(npz[k]) for k in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise HistoryFormatError(f"trial file {path} cannot be read: {exc}") from exc
    missing = {*_TRIAL_SERIES, "index", "beta", "n_steps_taken", "max_error_ratio"} - set(arrays)
    if missing:
        raise HistoryFormatError(f"trial file {path} lacks {sorted(missing)}")
    if int(arrays["index"]) != index:
        raise HistoryFormatError(
            f"trial file {path} holds trial {int(arrays['index'])}, expected {index}"
        )
    result = TrialResult(
        t=frozen(arrays["t"]),
        q=frozen(arrays["q"]),
        dq=frozen(arrays["dq"]),
        e=frozen(arrays["e"]),
        de=frozen(arrays["de"]),
        torque=frozen(arrays["torque"]),
        n_steps_taken=int(arrays["n_steps_taken"]),
        max_error_ratio=float(arrays["max_error_ratio"]),
        **{k: frozen(arrays[k]) for k in _TRIAL_OPTIONAL if k in arrays},
    )
    return TrialRecord(
        index=index,
        beta=float(arrays["beta"]),
        kp=frozen(arrays["kp"]),
        kd=frozen(arrays["kd"]),
        feedforward=frozen(arrays["feedforward"]),
        result=result,
    )


# -- running experiments into a folder ------------------------------------------------------
def experiment_fingerprint(experiment: Any) -> dict[str, Any]:
    """What a resumed run must share with the one that started: the inputs, by checksum.

    Args:
        experiment: a :class:`~pd_ilc.spec.experiment.Experiment`.
    """
    source = Path(experiment.source) if experiment.source else None
    digest = sha256_file(source) if source is not None and source.is_file() else None
    urdf = Path(experiment.robot.urdf_path) if experiment.robot.urdf_path else None
    return {
        "name": experiment.name,
        "experiment_sha256": digest,
        "urdf_sha256": sha256_file(urdf) if urdf is not None and urdf.is_file() else None,
        "pd_ilc_version": package_version(),
        "robot": experiment.robot.name,
        "nv": experiment.robot.nv,
        "n_trials": experiment.n_trials,
        "duration": experiment.duration,
        "dt": experiment.dt,
        "integrator": experiment.integrator.describe(),
        "cases": {c.name: c.law.describe() for c in experiment.cases},
    }


StoredProgress = Callable[[str], ProgressCallback | None]


def run_stored(
    experiment: Any,
    out: str | Path,
    *,
    resume: bool = False,
    progress: StoredProgress | None = None,
) -> tuple[ResultStore, Any]:
    """Run an experiment into a crash-safe result folder, or resume a killed run there.

    Each case's trials are written as they complete; a complete case is saved as its
    History (``<case>.npz`` / ``<case>.json``). The summary is left to the caller
    (:meth:`ResultStore.finish`), which may first add figures (:meth:`ResultStore.record_files`).

    Args:
        experiment: a :class:`~pd_ilc.spec.experiment.Experiment`.
        out: the result folder.
        resume: continue the run in ``out`` from its last complete trial (a fresh run if
            ``out`` holds none yet); without it, ``out`` must not hold a run.
        progress: optional factory case name -> per-trial callback (trials run now only).

    Returns:
        The store and the :class:`~pd_ilc.spec.experiment.ExperimentResult`.

    Raises:
        ConfigError: ``out`` holds a run and ``resume`` is False, or the run there has other
            inputs, or a case name is not a plain file name.
        HistoryFormatError: a file in ``out`` is damaged (named).
        DivergenceError: a trial diverged (the trials before it are on disk).
    """
    from ..spec.experiment import ExperimentResult

    folder = Path(out)
    fingerprint = experiment_fingerprint(experiment)
    cases = {check_case_name(c.name): experiment.n_trials for c in experiment.cases}
    if resume and (folder / MANIFEST).exists():
        store = ResultStore.open(folder)
        store.check_fingerprint(fingerprint)
        store.remove_temporaries()
    else:
        store = ResultStore.create(folder, fingerprint=fingerprint, cases=cases)
    histories: dict[str, History] = {}
    for case in experiment.cases:
        if store.case(case.name).complete:
            histories[case.name] = store.history(case.name)
            continue
        done = store.trials(case.name)
        histories[case.name] = store_case(store, experiment, case, done, progress)
    return store, ExperimentResult(experiment=experiment, histories=histories)


def store_case(
    store: ResultStore,
    experiment: Any,
    case: Any,
    done: Sequence[TrialRecord],
    progress: StoredProgress | None,
) -> History:
    """Run one case from ``done`` on, writing each trial, then save its History."""
    name = case.name
    shown = None if progress is None else progress(name)

    def on_trial(j: int, n: int, record: TrialRecord) -> None:
        store.write_trial(name, record)
        if shown is not None:
            shown(j, n, record)

    history = run_ilc(
        experiment.robot,
        experiment.trajectory,
        case.law,
        n_trials=experiment.n_trials,
        duration=experiment.duration,
        dt=experiment.dt,
        disturbance=experiment.disturbance,
        initial_state=experiment.initial_state,
        integrator=experiment.integrator,
        name=name,
        progress=on_trial,
        plant=experiment.plant,
        measurement_noise=experiment.measurement_noise,
        torque_limit=experiment.torque_limit,
        resume_from=tuple(done),
    )
    store.write_history(history)
    return history


def load_results(root: str | Path) -> dict[str, History]:
    """The histories of a complete result folder, every file verified.

    Raises:
        HistoryFormatError: the folder is not a result folder, a file is missing,
            truncated or altered (named), or the run is incomplete (resume it first).
    """
    store = ResultStore.open(root)
    return {c.name: store.history(c.name) for c in store.cases()}


def read_trials(root: str | Path, case: str) -> tuple[TrialRecord, ...]:
    """The complete trials of one case of a result folder, complete or not (verified)."""
    return ResultStore.open(root).trials(case)
