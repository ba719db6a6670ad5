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
    DIR/settings/from_trial_NNNN.json                 each change of the settings
    DIR/diverged/trial_NNNN_K.{json,npz}              a diverged trial: why, its log
    DIR/diverged/trial_NNNN_K_command.npz             and the command it ran
    DIR/logs/trial_NNNN.json                          a bag's topic, stamps and alignment
    DIR/<case>.{npz,json}, DIR/summary.json           once the last trial is recorded

so :func:`~pd_ilc.results.read_trials`, :func:`~pd_ilc.results.load_results` and
``pd-ilc export-html`` read it. Everything is in the folder: a process killed between two
rounds (or inside one) loses nothing, and :meth:`IlcSession.open` finishes a round that a
kill interrupted (the next command is a function of the stored trials). A bad log, or a next
command beyond the hardware limits, is refused before anything is written; so is a rate
bound under which no feedforward from zero (the robot adds none before the trial) reaches
what the motion needs on some joint (:func:`~pd_ilc.ilc.feasible.check_rate_reaches`). Each
stored trial reports its command's share on the limits, what projecting it moved and whether
exact tracking fits the limits (its record's ``update``).

A session needs the arm's joint controller (the experiment's ``[controller]``: a real arm
is never continuous; folders started before sessions asked for it stay readable, as
continuous). Each command states it, and on a sampled arm its gains must pass the sampled
loop's frozen-time stability check (:func:`~pd_ilc.analysis.sampled_stability.check_trial_gains`):
a command that fails it is refused, naming the trial, beta, the mode that grows and the
largest stable beta, and nothing is written. A log that shows the arm diverging
(:mod:`pd_ilc.session.diverged`) is stored as a diverged trial and raises
:class:`~pd_ilc.errors.DivergedTrialError` with what to change; the session then writes no
command until its settings change (:meth:`IlcSession.change`: ``beta_max``,
``gain_scale``, ``clip``, ``max_torque_rate``), and the same trial is run again.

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
    max_error = 0.5             # |qd - q| bound [rad] past which a log is a diverged trial,
                                # a number or one per joint; default a tenth of each
                                # joint's range (of one turn for a joint without limits)
"""

from __future__ import annotations

import json
import os
import weakref
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._arguments import check_paths
from .._validation import FloatArray
from ..analysis.sampled_stability import (
    SampledLoop,
    sampled_loop,
)
from ..config.experiment import Experiment, load_experiment
from ..errors import ArgumentTypeError, ConfigError, DivergedTrialError
from ..ilc.history import History, TrialRecord
from ..ilc.initial import initial_feedforward
from ..ilc.laws import TrialGains
from ..ilc.provenance import run_metadata
from ..ilc.step import TrialInputs, trial_inputs
from ..model.controller import JointController
from ..model.trajectory import sample
from ..results.folder import MANIFEST
from ..results.run_folder import experiment_fingerprint
from ..results.writer import ResultWriter
from ..sim import TrialResult, time_grid
from .alignment import BagOptions, bag_log
from .changes import CHANGES_FOLDER, SettingsChange, stored_changes
from .commands import (
    Command,
    command_csv,
    command_npz,
)
from .commands import read_command as read_command_file
from .diverged import (
    DIVERGED_FOLDER,
    default_max_error,
    divergence_advice,
    store_diverged,
    stored_diverged,
)
from .next_command import (
    CommandGrid,
    check_command_rate,
    command_for,
    session_gains,
    trial_report,
)
from .next_command import tracking_infeasible as infeasible_tracking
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
        self._bind(experiment, case, settings, stored_changes(store), stored_diverged(store))
        self._records = list(store.trials(case))

    def _bind(
        self,
        experiment: Experiment,
        case: str,
        settings: SessionSettings,
        changes: list[SettingsChange],
        diverged: list[dict[str, Any]],
    ) -> None:
        """What the commands are computed from: the experiment's run of ``case``."""
        self.experiment = experiment
        self.case = case
        self.initial_settings = settings
        self._changes = changes
        self._diverged = diverged
        self._loop: SampledLoop | None = None
        self.run = experiment.run_of(case)
        self.t = time_grid(experiment.settings.duration, experiment.settings.dt)
        reference = sample(experiment.trajectory, self.t, nv=experiment.robot.nv)
        self.qd, self.dqd = reference.q, reference.dq
        # What exact tracking needs on the experiment's robot (its URDF: a payload it lacks
        # is not in it): what the rate bound and the reports are checked against.
        self._need = experiment.robot.inverse_dynamics_trajectory(
            reference.q, reference.dq, reference.ddq
        )
        self._initial = initial_feedforward(
            self.run.initial_feedforward, experiment.robot, reference
        )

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
        _check_controller(exp)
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
        draft._bind(exp, name, settings, [], [])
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
            bound = info.get("max_error")  # absent in a folder started before it existed
            settings = SessionSettings(
                torque_limit=np.asarray(info["torque_limit"], dtype=np.float64),
                max_torque_rate=np.asarray(info["max_torque_rate"], dtype=np.float64),
                clip=bool(info["clip"]),
                max_gap_steps=float(info["max_gap_steps"]),
                max_error=None if bound is None else np.asarray(bound, dtype=np.float64),
                beta_max=info.get("beta_max"),
                gain_scale=float(info.get("gain_scale", 1.0)),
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
            ConfigError: the session is complete (no command is pending), or stopped by a
                diverged trial (:attr:`stopped`: change its settings first).
        """
        self._refuse_when_stopped()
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
        beta_max: float | None = None,
        gain_scale: float | None = None,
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
            beta_max: cap the gain scale beta the robot runs from the next command on
                (the law's gains times min(beta, beta_max) / beta), likewise.
            gain_scale: scale the gains the robot runs from the next command on, likewise.

        Returns:
            The stored trial.

        Raises:
            ConfigError: a bad log (see :mod:`pd_ilc.session.recorded`), a bad setting, or
                a next command beyond the limits; nothing is written then.
            UnstableGainsError: the next command's sampled loop fails the stability check
                (nothing written: record the log again with ``beta_max`` or
                ``gain_scale``).
            DivergedTrialError: the log shows the arm diverging: the trial is stored as
                diverged (:attr:`diverged`) and the session writes no command until the
                settings change (:meth:`change`).
        """
        log = log_from_arrays(t, q, dq, tau, self.experiment.robot.nv)
        return self._store_trial(
            log,
            clip=clip,
            max_torque_rate=max_torque_rate,
            beta_max=beta_max,
            gain_scale=gain_scale,
        )

    def record_log(
        self,
        path: str | Path,
        *,
        clip: bool | None = None,
        max_torque_rate: ArrayLike | None = None,
        bag: BagOptions | None = None,
        beta_max: float | None = None,
        gain_scale: float | None = None,
    ) -> TrialRecord:
        """Store the pending trial from a log file or a ROS 2 bag, then write the next command.

        ``clip``, ``max_torque_rate``, ``beta_max`` and ``gain_scale`` change the session's
        settings from the next command on, as in :meth:`record`. A folder ``path`` is a
        rosbag2 bag (MCAP or SQLite, read with ``pd-ilc[ros]``; :mod:`pd_ilc.session.alignment`):
        its joint states, the trial it names and its start (given, from the runner's start
        message, or fitted) are read as ``bag`` says (default :class:`BagOptions`), and stored
        beside the trial (:meth:`log_source`).

        Raises:
            ConfigError: a bad log (the message names the line, column, topic or stamp and
                the fix), a bad setting, or a next command beyond the limits; nothing is
                written then.
            UnstableGainsError: the next command fails the stability check (as in
                :meth:`record`).
            DivergedTrialError: the log shows the arm diverging (as in :meth:`record`).
        """
        check_paths(path=path)
        if bag is not None and not isinstance(bag, BagOptions):
            raise ArgumentTypeError(
                f"bag must be a pd_ilc.session.BagOptions or None, got {type(bag).__name__}",
                name="bag",
                value=bag,
                expected="a BagOptions",
            )
        changes: dict[str, Any] = {
            "clip": clip,
            "max_torque_rate": max_torque_rate,
            "beta_max": beta_max,
            "gain_scale": gain_scale,
        }
        names = self.experiment.robot.joint_names
        if bag is None and not Path(path).is_dir():
            log = read_log(path, names)
            return self._store_trial(log, **changes)
        command = self.command  # raises when complete
        options = BagOptions() if bag is None else bag
        log, alignment, states = bag_log(path, names, command, options)
        source = {
            "format": "rosbag2",
            "bag": str(Path(path).resolve()),
            "topic": options.topic,
            "stamp": options.stamp,
            "effort_topic": options.effort_topic,
            "velocity": options.velocity,
            "messages": int(states.stamps.size),
            "dropped_stamps": states.dropped,
            "alignment": alignment.describe(),
        }
        return self._store_trial(log, **changes, source=source)

    def change(
        self,
        *,
        clip: bool | None = None,
        max_torque_rate: ArrayLike | None = None,
        beta_max: float | None = None,
        gain_scale: float | None = None,
    ) -> Command:
        """Change the settings of a session stopped by a diverged trial; write its command.

        The pending trial is run again with the new settings: its command is computed,
        checked (the limits, the sampled loop's stability) and written over the one that
        diverged (kept in the folder beside the diverged log).

        Args:
            clip: as in :meth:`record`.
            max_torque_rate: as in :meth:`record` [N m/s].
            beta_max: cap the gain scale beta the robot runs (a number > 0).
            gain_scale: scale the gains the robot runs (a number > 0).

        Returns:
            The new command of the pending trial.

        Raises:
            ConfigError: the session is not stopped (a change then goes with the log of
                the pending trial: :meth:`record`), nothing changes, or a bad setting or a
                command beyond the limits (nothing is written then).
            UnstableGainsError: the new command fails the stability check.
        """
        j = self.next_trial
        if self.stopped is None:
            raise ConfigError(
                f"the session in {self.folder} is not stopped (trial {j}'s command is pending); "
                "give a change of settings with the pending trial's log "
                "(record_log(..., beta_max=...)), from the next command on",
                name="change",
                value=j,
            )
        change = self._change(
            j, clip=clip, max_torque_rate=max_torque_rate, beta_max=beta_max, gain_scale=gain_scale
        )
        if change is None:
            raise ConfigError(
                f"trial {j} diverged and nothing was changed; change beta_max, gain_scale, "
                "clip or max_torque_rate (the session's advice: "
                f"{self.stopped['advice']})",
                name="change",
                value=j,
            )
        merged = self._merged(change)
        previous = self._records[-1].result if self._records else None
        before = [c for c in self._changes if c.from_trial != j]
        settings = self.initial_settings
        for c in [*before, merged]:
            if c.from_trial <= j:
                settings = c.apply(settings)
        command = self._command(j, previous, settings)
        self._store.write_json(merged.path, merged.describe())
        self._changes = sorted([*before, merged], key=lambda c: c.from_trial)
        self._write_command(command)
        return command

    def _merged(self, change: SettingsChange) -> SettingsChange:
        """``change`` joined with a change recorded before from the same trial (one file)."""
        for old in self._changes:
            if old.from_trial == change.from_trial:
                return SettingsChange(change.from_trial, {**old.changes, **change.changes})
        return change

    @property
    def diverged(self) -> tuple[dict[str, Any], ...]:
        """The trials stored as diverged, in order: their facts, settings and advice."""
        return tuple(self._diverged)

    @property
    def stopped(self) -> dict[str, Any] | None:
        """The divergence that stops the session, or None.

        The last diverged trial stops the session while it is the pending trial and its
        settings are still those it diverged with (:meth:`change` them).
        """
        if not self._diverged or self.complete:
            return None
        last = self._diverged[-1]
        j = self.next_trial
        if last["trial"] != j or self.settings_for(j).describe() != last["settings"]:
            return None
        return last

    def _refuse_when_stopped(self) -> None:
        stopped = self.stopped
        if stopped is not None:
            raise ConfigError(
                f"the session in {self.folder} is stopped: {stopped['message']}; no command is "
                f"written until the settings change: {stopped['advice']}",
                name="change",
                value=self.next_trial,
            )

    def log_source(self, trial: int) -> dict[str, Any] | None:
        """What trial ``trial``'s bag was read as (topic, stamps, alignment), or None (CSV)."""
        rel = log_source_path(trial)
        if rel not in self._store.files:
            return None
        data: dict[str, Any] = json.loads((self.folder / rel).read_text(encoding="utf-8"))
        return data

    def _store_trial(
        self,
        log: TrialLog,
        *,
        clip: bool | None,
        max_torque_rate: ArrayLike | None,
        beta_max: float | None = None,
        gain_scale: float | None = None,
        source: dict[str, Any] | None = None,
    ) -> TrialRecord:
        self._refuse_when_stopped()
        command = self.command  # raises when complete
        j = command.trial
        change = self._change(
            j + 1,
            clip=clip,
            max_torque_rate=max_torque_rate,
            beta_max=beta_max,
            gain_scale=gain_scale,
        )
        settings_j = self.settings_for(j)
        inputs = TrialInputs(
            index=j,
            gains=TrialGains(beta=command.beta, kp=command.kp, kd=command.kd),
            feedforward=command.feedforward,
            update=self._update(command, settings_j),
        )
        try:
            result = recorded_trial(
                log,
                grid=self.t,
                qd=self.qd,
                dqd=self.dqd,
                joint_names=self.experiment.robot.joint_names,
                trial=j,
                command=command.sha256,
                feedforward=command.feedforward,
                max_gap_steps=settings_j.max_gap_steps,
                max_error=self._max_error(settings_j),
                controller=self.experiment.settings.controller,
            )
        except DivergedTrialError as exc:
            raise self._store_diverged(log, command, exc) from None
        record = inputs.record(result)
        following = None
        if j + 1 < self.n_trials:
            settings = self.settings_for(j + 1) if change is None else change.apply(self.settings)
            following = self._command(j + 1, result, settings)
        if change is not None:  # before the trial: a repair writes the command with it
            merged = self._merged(change)
            self._store.write_json(merged.path, merged.describe())
            self._changes = sorted(
                [c for c in self._changes if c.from_trial != merged.from_trial] + [merged],
                key=lambda c: c.from_trial,
            )
        if source is not None:  # before the trial: what the trial was read from
            self._store.write_json(log_source_path(j), source)
        self._store.write_trial(self.case, record)
        self._records.append(record)
        if following is not None:
            self._write_command(following)
        else:
            self._finish()
        return record

    def _update(self, command: Command, settings: SessionSettings) -> dict[str, Any] | None:
        """The trial's report (:func:`~.next_command.trial_report`)."""
        return trial_report(command, self.tracking_infeasible(settings))

    def tracking_infeasible(self, settings: SessionSettings | None = None) -> str:
        """Why the feedforward of exact tracking breaks the limits, or "" (it meets them).

        ``settings``: default the next command's (:func:`~.next_command.tracking_infeasible`).
        """
        s = self.settings if settings is None else settings
        return infeasible_tracking(self._need, self.t, s, self.experiment.robot.joint_names)

    def _max_error(self, settings: SessionSettings) -> FloatArray:
        """The bound on |qd - q| of a log (the default in a folder that stated none)."""
        if settings.max_error is not None:
            return settings.max_error
        return default_max_error(self.experiment.robot)

    def _store_diverged(
        self, log: TrialLog, command: Command, exc: DivergedTrialError
    ) -> DivergedTrialError:
        """Keep a diverged trial (its log, its command, why) and say what to change."""
        j = command.trial
        entry, error = store_diverged(
            self._store,
            log,
            command,
            exc,
            settings=self.settings_for(j).describe(),
            advice=divergence_advice(command, self._sampled_loop(), self.folder),
            attempt=sum(1 for d in self._diverged if d["trial"] == j),
        )
        self._diverged.append(entry)
        return error

    # -- internals ----------------------------------------------------------------------
    def _change(
        self,
        from_trial: int,
        *,
        clip: bool | None,
        max_torque_rate: ArrayLike | None,
        beta_max: float | None = None,
        gain_scale: float | None = None,
    ) -> SettingsChange | None:
        """The change of settings asked for from ``from_trial`` on, checked; None if none."""
        changes: dict[str, Any] = {}
        current = self.settings_for(from_trial)
        if clip is not None and bool(clip) != current.clip:
            changes["clip"] = bool(clip)
        if max_torque_rate is not None:
            nv = self.experiment.robot.nv
            rate = np.broadcast_to(np.asarray(max_torque_rate, dtype=np.float64), (nv,))
            if not np.array_equal(rate, current.max_torque_rate):
                changes["max_torque_rate"] = rate.tolist()
        if beta_max is not None and beta_max != current.beta_max:
            changes["beta_max"] = beta_max
        if gain_scale is not None and gain_scale != current.gain_scale:
            changes["gain_scale"] = gain_scale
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

    @property
    def controller(self) -> JointController | None:
        """The arm's joint controller (the experiment's ``[controller]``; None: continuous)."""
        return self.experiment.settings.controller

    def _sampled_loop(self) -> SampledLoop | None:
        """The arm's sampled open loop along qd (None without a sampled controller)."""
        controller = self.controller
        if controller is None or not controller.sampled:
            return None
        if self._loop is None:
            exp = self.experiment
            self._loop = sampled_loop(exp.robot, exp.trajectory, controller, exp.settings.duration)
        return self._loop

    def _command(
        self, j: int, previous: TrialResult | None, settings: SessionSettings | None = None
    ) -> Command:
        """Trial j's command from the law and trial j-1, checked (:mod:`.next_command`)."""
        s = self.settings_for(j) if settings is None else settings
        names = self.experiment.robot.joint_names
        check_command_rate(self._need, self.t, s, names)
        nv = self.experiment.robot.nv
        inputs = trial_inputs(self.run.law, j, previous, self.t.size, nv, initial=self._initial)
        return command_for(
            j,
            inputs.feedforward,
            session_gains(inputs.gains, s),
            s,
            grid=CommandGrid(
                t=self.t, qd=self.qd, dqd=self.dqd, joint_names=tuple(names),
                initial_state=self.experiment.settings.initial_state,
                controller=self.controller,
            ),
            loop=self._sampled_loop(),
            folder=self.folder if j > 0 else None,  # trial 0: before the folder
        )  # fmt: skip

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
        stale = False  # a change after a divergence, killed before its command was written
        written = all(command_path(j, s) in files for s in ("npz", "csv"))
        last = self._diverged[-1] if self._diverged else None
        if written and last is not None and last["trial"] == j and self.stopped is None:
            on_disk = read_command_file(self.folder / command_path(j, "npz"))
            stale = on_disk.sha256 == last["command"]
        if stale or any(command_path(j, s) not in files for s in ("npz", "csv")):
            previous = self._records[-1].result if self._records else None
            self._write_command(self._command(j, previous))

    def _history(self) -> History:
        exp = self.experiment
        # The trials ran on the robot: no simulated disturbance, noise or plant.
        settings = exp.settings.shared.replace(
            torque_limit=self.initial_settings.torque_limit,
            initial_state=exp.settings.initial_state,
        )
        metadata = run_metadata(
            exp.robot, exp.trajectory, self.run.law, settings, initial=self.run.initial_feedforward
        )
        metadata["plant"] = {"engine": "recorded", "session": str(self.folder)}
        metadata["integrator"] = "none: trials recorded on the robot"
        metadata["disturbance"] = "recorded"
        metadata["session"] = self.initial_settings.describe()
        if self._changes:
            metadata["session"]["changes"] = [c.describe() for c in self._changes]
        if self._diverged:  # the trials run again after a divergence, and why
            keys = ("trial", "attempt", "reason", "time", "joint", "error", "bound", "beta")
            metadata["session"]["diverged"] = [{k: d[k] for k in keys} for d in self._diverged]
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


#: The folder of what each bag-recorded trial was read as (one JSON file per trial).
LOGS_FOLDER = "logs"


def log_source_path(trial: int) -> str:
    """The folder-relative path of what trial ``trial``'s bag was read as."""
    return f"{LOGS_FOLDER}/trial_{trial:04d}.json"


def _check_controller(experiment: Experiment) -> None:
    """A session needs the arm's joint controller: a real arm is never continuous."""
    if experiment.settings.controller is None:
        raise ConfigError(
            f"{experiment.source or 'the experiment'} has no [controller] table, and a real "
            "arm runs its PD as a sampled controller: add the robot's, e.g. [controller] "
            'frequency = 1000.0, hold = "zoh", delay = 1 (its rate [Hz], the torque held '
            "between ticks, the ticks between a reading and its torque); the commands are "
            "checked for it (the stability of the sampled loop) and state it. Only an arm "
            'treated as continuous on purpose takes [controller] hold = "continuous"',
            name="controller",
            value=None,
        )


def _fingerprint(
    experiment: Experiment, source: Path, case: str, settings: SessionSettings
) -> dict[str, Any]:
    return {
        **experiment_fingerprint(experiment),
        "session": {"experiment": str(source), "case": case, **settings.describe()},
    }


__all__ = [
    "CHANGES_FOLDER",
    "DIVERGED_FOLDER",
    "KIND",
    "LOGS_FOLDER",
    "IlcSession",
    "SessionSettings",
    "SettingsChange",
    "command_path",
    "log_source_path",
    "session_settings",
]
