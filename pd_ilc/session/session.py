"""Learning on a real arm through files: :class:`IlcSession` (``pd-ilc learn``).

pd-ilc writes trial j's command (:mod:`pd_ilc.session.commands`); the user runs it on the
robot and logs it (:mod:`pd_ilc.session.recorded`); the session reads the log, stores trial j
like any trial of ``pd-ilc run`` and writes trial j+1's command::

    session = IlcSession.start("arm.toml", "session/")   # writes commands/trial_0000.*
    # ... run commands/trial_0000.csv on the robot, log it to log0.csv ...
    session.record_log("log0.csv")                       # stores trial 0, writes trial 1's
    session = IlcSession.open("session/")                # any time later, in any process

The folder is a result folder (``manifest.json`` of kind ``"session"``, checksums, atomic
files, the OS lock) in the run-folder layout, plus the commands::

    DIR/manifest.json, DIR/experiment.toml           the inputs (a copy of the experiment)
    DIR/commands/trial_NNNN.{npz,csv}                 each trial's command
    DIR/trials/<case>/trial_NNNN.npz                  each recorded trial
    DIR/<case>.{npz,json}, DIR/summary.json           once the last trial is recorded

so :func:`~pd_ilc.results.read_trials`, :func:`~pd_ilc.results.load_results` and
``pd-ilc export-html`` read it. Everything is in the folder: a process killed between two
rounds (or inside one) loses nothing, and :meth:`IlcSession.open` finishes a round that a
kill interrupted (the next command is a function of the stored trials). A bad log, or a next
command beyond the hardware limits, is refused before anything is written.

The session learns with the case's law (any law of the registry, the model-based ones too),
on the experiment's grid and trajectory; the experiment's ``[disturbance]``, ``[noise]``
and ``[plant]`` describe simulations and are not used. The hardware limits: the
experiment's ``[run] torque_limit`` (else the URDF's effort limits) and a ``[session]``
table (:func:`~pd_ilc.config.experiment.read_session_table`)::

    [session]
    max_torque_rate = 30000.0   # |d tff/dt| bound [N m/s], a number or one per joint;
                                # default each joint's full range (2 x limit) in 10 ms
    clip = false                # true: project a command on the limits (and record by
                                # how much) instead of refusing it
    max_gap_steps = 3.0         # longest gap in a log interpolated over [grid steps]
"""

from __future__ import annotations

import dataclasses
import json
import os
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_paths
from ..config.experiment import Experiment, load_experiment
from ..errors import ConfigError
from ..ilc.history import History, TrialRecord
from ..ilc.laws import TrialGains
from ..ilc.provenance import run_metadata
from ..ilc.step import TrialInputs, trial_inputs
from ..model.trajectory import sample
from ..results.folder import MANIFEST
from ..results.run_folder import experiment_fingerprint
from ..results.writer import ResultWriter
from ..sim import TrialResult, time_grid
from .commands import Command, check_feedforward, command_csv, command_npz
from .commands import read_command as read_command_file
from .recorded import TrialLog, log_from_arrays, read_log, recorded_trial
from .settings import SessionSettings, session_settings

KIND = "session"
# (st_dev, st_ino) of the session folders open in this process: the folder lock is
# re-entrant within a process, so a second IlcSession on one folder is refused here (its
# manifest in memory would go stale beside the first one's writes).
_OPEN: set[tuple[int, int]] = set()


def command_path(trial: int, suffix: str = "csv") -> str:
    """The folder-relative path of trial ``trial``'s command (``suffix`` csv or npz)."""
    return f"commands/trial_{trial:04d}.{suffix}"


class IlcSession:
    """A learning run on a real arm, one trial per :meth:`record`; its state is its folder.

    Build one with :meth:`start` (a new folder, command 0 written) or :meth:`open` (an
    existing folder). The session holds the folder's lock until :meth:`close` (or the end of
    a ``with`` block, or of the process).
    """

    def __init__(
        self, store: ResultWriter, experiment: Experiment, case: str, settings: SessionSettings
    ):
        st = os.stat(store.root)
        key = (st.st_dev, st.st_ino)
        if key in _OPEN:
            raise ConfigError(
                f"the session in {store.root} is already open in this process; close() it "
                "(or leave its with block) before opening it again",
                name="folder",
                value=str(store.root),
            )
        _OPEN.add(key)
        self._closed = weakref.finalize(self, _OPEN.discard, key)
        self._store = store
        self.experiment = experiment
        self.case = case
        self.initial_settings = settings
        self._changes = _stored_changes(store)
        self.run = experiment.run_of(case)
        self.t = time_grid(experiment.settings.duration, experiment.settings.dt)
        reference = sample(experiment.trajectory, self.t, nv=experiment.robot.nv)
        self.qd, self.dqd = reference.q, reference.dq
        self._records = list(store.trials(case))

    # -- building -----------------------------------------------------------------------
    @classmethod
    def start(
        cls,
        experiment: str | Path,
        folder: str | Path,
        *,
        case: str | None = None,
        max_torque_rate: ArrayLike | None = None,
        clip: bool | None = None,
        max_gap_steps: float | None = None,
    ) -> IlcSession:
        """Start a session in a new ``folder``: write trial 0's command.

        Args:
            experiment: the experiment file (TOML).
            folder: the session folder (must not hold a result yet).
            case: the experiment's case to learn with (default its first).
            max_torque_rate: bound on |d tff/dt| [N m/s] (default ``[session]``, else each
                joint's full range, 2 x its torque limit, in 10 ms).
            clip: project commands on the limits (default ``[session] clip``, else False).
            max_gap_steps: longest gap in a log [grid steps] (default 3).

        Raises:
            ConfigError: ``folder`` holds a result, the experiment or the case is bad,
                or command 0 is beyond the limits (nothing is written then).
        """
        check_paths(experiment=experiment, folder=folder)
        source = Path(experiment).resolve()
        exp = load_experiment(source)
        name = exp.cases[0].name if case is None else exp.run_of(case).name
        settings = session_settings(
            exp, max_torque_rate=max_torque_rate, clip=clip, max_gap_steps=max_gap_steps
        )
        root = Path(folder)
        if (root / MANIFEST).exists():
            raise ConfigError(
                f"{root} already holds a pd-ilc result ({root / MANIFEST}); continue a session "
                f"with `pd-ilc learn {root}` (IlcSession.open), or choose another folder",
                name="out",
                value=str(root),
            )
        exp.run_of(name).law.check(exp.settings.n_trials, exp.robot.nv)
        fingerprint = _fingerprint(exp, source, name, settings)
        # Command 0 is computed (and checked) before anything is written.
        draft = cls.__new__(cls)
        draft.experiment, draft.case = exp, name
        draft.initial_settings, draft._changes = settings, []
        draft.run = exp.run_of(name)
        draft.t = time_grid(exp.settings.duration, exp.settings.dt)
        reference = sample(exp.trajectory, draft.t, nv=exp.robot.nv)
        draft.qd, draft.dqd = reference.q, reference.dq
        first = draft._command(0, None)
        store = ResultWriter.create(
            root, fingerprint=fingerprint, cases={name: exp.settings.n_trials}, kind=KIND
        )
        session = None
        try:
            store.write_text("experiment.toml", source.read_text(encoding="utf-8"))
            session = cls(store, exp, name, settings)
            session._write_command(first)
        except BaseException:
            (store.release if session is None else session.close)()
            raise
        return session

    @classmethod
    def open(cls, folder: str | Path) -> IlcSession:
        """Open a session folder (every file verified) and finish an interrupted round.

        Raises:
            ConfigError: not a session folder, another process holds it, or the
                experiment file changed or is gone (its copy is in the folder).
            HistoryFormatError: a file of the folder is missing or altered.
        """
        check_paths(folder=folder)
        store = ResultWriter.open(folder)
        session = None
        try:
            store.check_kind(KIND)
            recorded = store.fingerprint
            info = recorded.get("session", {})
            source = Path(str(info.get("experiment", "")))
            if not source.is_file():
                raise ConfigError(
                    f"the experiment file {source} that started the session in {folder} is "
                    f"gone; restore it (a copy is {Path(folder) / 'experiment.toml'})",
                    name="experiment",
                    value=str(source),
                )
            exp = load_experiment(source)
            case = str(info["case"])
            settings = SessionSettings(
                torque_limit=np.asarray(info["torque_limit"], dtype=np.float64),
                max_torque_rate=np.asarray(info["max_torque_rate"], dtype=np.float64),
                clip=bool(info["clip"]),
                max_gap_steps=float(info["max_gap_steps"]),
            )
            store.check_fingerprint(_fingerprint(exp, source, case, settings))
            store.remove_temporaries()
            session = cls(store, exp, case, settings)
            session._repair()
        except BaseException:
            (store.release if session is None else session.close)()
            raise
        return session

    def close(self) -> None:
        """Release the folder's lock (the session can be opened again elsewhere)."""
        self._store.release()
        self._closed()

    def __enter__(self) -> IlcSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- state --------------------------------------------------------------------------
    @property
    def settings(self) -> SessionSettings:
        """The settings the next command is checked with (the changes up to it applied)."""
        return self.settings_for(self.next_trial + 1)

    def settings_for(self, trial: int) -> SessionSettings:
        """The settings trial ``trial``'s command was (or is) checked with.

        The session's initial settings, with each recorded change
        (:attr:`changes`) from its first trial on.
        """
        settings = self.initial_settings
        for change in self._changes:
            if change.from_trial <= trial:
                settings = change.apply(settings)
        return settings

    @property
    def changes(self) -> tuple[SettingsChange, ...]:
        """The recorded changes of the session's settings, in order."""
        return tuple(self._changes)

    @property
    def folder(self) -> Path:
        """The session folder."""
        return self._store.root

    @property
    def n_trials(self) -> int:
        """Trials the experiment asks for."""
        return int(self.experiment.settings.n_trials)

    @property
    def next_trial(self) -> int:
        """The trial whose log the session waits for (``n_trials`` when complete)."""
        return len(self._records)

    @property
    def complete(self) -> bool:
        """Every trial is recorded."""
        return self.next_trial >= self.n_trials

    @property
    def history(self) -> History:
        """The recorded trials so far, as a History (at least one must be recorded).

        Raises:
            ConfigError: no trial is recorded yet.
        """
        if not self._records:
            raise ConfigError(
                f"the session in {self.folder} has recorded no trial yet; record trial 0's "
                "log first",
                name="history",
                value=0,
            )
        return self._history()

    def command_file(self, suffix: str = "csv") -> Path:
        """The pending command's file (``suffix`` csv or npz).

        Raises:
            ConfigError: the session is complete (no command is pending).
        """
        if self.complete:
            raise ConfigError(
                f"the session in {self.folder} is complete ({self.n_trials} trials recorded); "
                "start a new one for more trials",
                name="trial",
                value=self.next_trial,
            )
        return self.folder / command_path(self.next_trial, suffix)

    @property
    def command(self) -> Command:
        """The pending command, read back from its file (checksum verified)."""
        return read_command_file(self.command_file("npz"))

    # -- recording ----------------------------------------------------------------------
    def record(
        self,
        t: ArrayLike,
        q: ArrayLike,
        dq: ArrayLike,
        tau: ArrayLike,
        *,
        clip: bool | None = None,
        max_torque_rate: ArrayLike | None = None,
    ) -> TrialRecord:
        """Store the pending trial from arrays, then write the next command.

        Args:
            t: (m,) time from the trial's start [s], increasing, at least the grid's rate.
            q: (m, nv) joint angles [rad], the robot's joint order.
            dq: (m, nv) joint speeds [rad/s].
            tau: (m, nv) the applied torque [N m].
            clip: change the session's ``clip`` from the next command on (recorded in the
                folder, checksummed, shown by ``pd-ilc learn DIR``); None: keep it.
            max_torque_rate: change the |d tff/dt| bound [N m/s] (a number or one per
                joint) from the next command on, likewise; None: keep it.

        Returns:
            The stored trial.

        Raises:
            ConfigError: a bad log (see :mod:`pd_ilc.session.recorded`), a bad setting, or
                a next command beyond the limits; nothing is written then.
        """
        log = log_from_arrays(t, q, dq, tau, self.experiment.robot.nv)
        return self._store_trial(log, clip=clip, max_torque_rate=max_torque_rate)

    def record_log(
        self,
        path: str | Path,
        *,
        clip: bool | None = None,
        max_torque_rate: ArrayLike | None = None,
    ) -> TrialRecord:
        """Store the pending trial from a log file, then write the next command.

        ``clip`` and ``max_torque_rate`` change the session's settings from the next command
        on, as in :meth:`record`.

        Raises:
            ConfigError: a bad log (the message names the line or column and the fix), a bad
                setting, or a next command beyond the limits; nothing is written then.
        """
        log = read_log(path, self.experiment.robot.joint_names)
        return self._store_trial(log, clip=clip, max_torque_rate=max_torque_rate)

    def _store_trial(
        self, log: TrialLog, *, clip: bool | None, max_torque_rate: ArrayLike | None
    ) -> TrialRecord:
        command = self.command  # raises when complete
        j = command.trial
        change = self._change(j + 1, clip=clip, max_torque_rate=max_torque_rate)
        inputs = TrialInputs(
            index=j,
            gains=TrialGains(beta=command.beta, kp=command.kp, kd=command.kd),
            feedforward=command.feedforward,
        )
        result = recorded_trial(
            log,
            grid=self.t,
            qd=self.qd,
            dqd=self.dqd,
            joint_names=self.experiment.robot.joint_names,
            trial=j,
            command=command.sha256,
            feedforward=command.feedforward,
            max_gap_steps=self.settings_for(j).max_gap_steps,
        )
        record = inputs.record(result)
        following = None
        if j + 1 < self.n_trials:
            settings = self.settings_for(j + 1) if change is None else change.apply(self.settings)
            following = self._command(j + 1, result, settings)
        if change is not None:  # before the trial: a repair writes the command with it
            self._store.write_json(change.path, change.describe())
            self._changes.append(change)
        self._store.write_trial(self.case, record)
        self._records.append(record)
        if following is not None:
            self._write_command(following)
        else:
            self._finish()
        return record

    # -- internals ----------------------------------------------------------------------
    def _change(
        self, from_trial: int, *, clip: bool | None, max_torque_rate: ArrayLike | None
    ) -> SettingsChange | None:
        """The change of settings asked for from ``from_trial`` on, checked; None if none."""
        changes: dict[str, Any] = {}
        current = self.settings
        if clip is not None and bool(clip) != current.clip:
            changes["clip"] = bool(clip)
        if max_torque_rate is not None:
            nv = self.experiment.robot.nv
            rate = np.broadcast_to(np.asarray(max_torque_rate, dtype=np.float64), (nv,))
            if not np.array_equal(rate, current.max_torque_rate):
                changes["max_torque_rate"] = rate.tolist()
        if not changes:
            return None
        if from_trial >= self.n_trials:
            raise ConfigError(
                f"the session's settings cannot change after its last trial: trial "
                f"{from_trial - 1} is the last of {self.n_trials}; record it without "
                f"{', '.join(changes)}",
                name=next(iter(changes)),
                value=from_trial,
            )
        change = SettingsChange(from_trial=from_trial, changes=changes)
        change.apply(current)  # checked (SessionSettings validates) before anything is written
        return change

    def _command(
        self, j: int, previous: TrialResult | None, settings: SessionSettings | None = None
    ) -> Command:
        """Trial j's command from the law and trial j-1, checked against the limits."""
        inputs = trial_inputs(self.run.law, j, previous, self.t.size, self.experiment.robot.nv)
        gains = inputs.gains
        s = self.settings_for(j) if settings is None else settings
        safe, clipped = check_feedforward(
            inputs.feedforward,
            self.t,
            self.experiment.robot.joint_names,
            torque_limit=s.torque_limit,
            max_torque_rate=s.max_torque_rate,
            clip=s.clip,
            trial=j,
        )
        start = self.experiment.settings.initial_state
        return Command(
            trial=j,
            t=self.t,
            qd=self.qd,
            dqd=self.dqd,
            kp=gains.kp,
            kd=gains.kd,
            feedforward=safe,
            q0=self.qd[0] if start is None else start[0],
            dq0=self.dqd[0] if start is None else start[1],
            joint_names=self.experiment.robot.joint_names,
            beta=gains.beta,
            torque_limit=s.torque_limit,
            max_torque_rate=s.max_torque_rate,
            clipped=clipped,
        )

    def _write_command(self, command: Command) -> None:
        self._store.write_bytes(command_path(command.trial, "npz"), command_npz(command))
        self._store.write_text(command_path(command.trial, "csv"), command_csv(command))

    def _repair(self) -> None:
        """Finish a round a kill interrupted: the next command, or the complete case."""
        if self._store.case(self.case).complete:
            return
        if self.complete:
            self._finish()
            return
        j = self.next_trial
        files = self._store.files
        if any(command_path(j, s) not in files for s in ("npz", "csv")):
            previous = self._records[-1].result if self._records else None
            self._write_command(self._command(j, previous))

    def _history(self) -> History:
        exp = self.experiment
        # The trials ran on the robot: no simulated disturbance, noise or plant.
        settings = exp.settings.shared.replace(
            torque_limit=self.initial_settings.torque_limit,
            initial_state=exp.settings.initial_state,
        )
        metadata = run_metadata(exp.robot, exp.trajectory, self.run.law, settings)
        metadata["plant"] = {"engine": "recorded", "session": str(self.folder)}
        metadata["integrator"] = "none: trials recorded on the robot"
        metadata["disturbance"] = "recorded"
        metadata["session"] = self.initial_settings.describe()
        if self._changes:
            metadata["session"]["changes"] = [c.describe() for c in self._changes]
        return History(
            name=self.case,
            trials=tuple(self._records),
            qd=self.qd,
            dqd=self.dqd,
            joint_names=exp.robot.joint_names,
            metadata=metadata,
        )

    def _finish(self) -> None:
        history = self._history()
        self._store.write_history(history)
        self._store.finish({"cases": {self.case: history.summary()}})


@dataclass(frozen=True)
class SettingsChange:
    """A change of a session's settings, from one trial's command on.

    Attributes:
        from_trial: the first trial whose command is checked with the change.
        changes: the settings changed (``clip``, ``max_torque_rate`` [N m/s] per joint) and
            their new values.
    """

    from_trial: int
    changes: Mapping[str, Any]

    @property
    def path(self) -> str:
        """Where the session folder keeps it (listed and checksummed in its manifest)."""
        return f"{CHANGES_FOLDER}/from_trial_{self.from_trial:04d}.json"

    def apply(self, settings: SessionSettings) -> SessionSettings:
        """``settings`` with this change (checked by :class:`SessionSettings`)."""
        return dataclasses.replace(settings, **self.changes)

    def describe(self) -> dict[str, Any]:
        """JSON-able: the trial and the changes."""
        return {"from_trial": self.from_trial, "changes": dict(self.changes)}


#: The folder of a session's setting changes (one JSON file per change).
CHANGES_FOLDER = "settings"


def _stored_changes(store: ResultWriter) -> list[SettingsChange]:
    """The changes a session folder holds, in the order of their first trial."""
    changes = []
    for rel in sorted(r for r in store.files if r.startswith(f"{CHANGES_FOLDER}/")):
        entry = json.loads((store.root / rel).read_text(encoding="utf-8"))
        changes.append(SettingsChange(int(entry["from_trial"]), dict(entry["changes"])))
    return changes


def _fingerprint(
    experiment: Experiment, source: Path, case: str, settings: SessionSettings
) -> dict[str, Any]:
    return {
        **experiment_fingerprint(experiment),
        "session": {"experiment": str(source), "case": case, **settings.describe()},
    }


__all__ = [
    "CHANGES_FOLDER",
    "KIND",
    "IlcSession",
    "SessionSettings",
    "SettingsChange",
    "command_path",
    "session_settings",
]
