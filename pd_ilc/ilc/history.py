"""Trials and histories: what a learning run recorded, its metrics, and save/load.

A :class:`History` is the result of :func:`pd_ilc.ilc.loop.run_ilc`: one
:class:`TrialRecord` per trial plus provenance (robot, law, integrator, ...). It saves
losslessly as two files: ``<stem>.npz`` (arrays, loaded with ``allow_pickle=False``) and
``<stem>.json`` (metadata and the per-trial metrics, human-readable).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from .._arguments import check_argument, check_name, check_paths
from .._files import atomic_write, atomic_write_text, check_format, make_folder
from .._optional import optional_import
from .._validation import FloatArray, frozen
from ..errors import ConfigError, HistoryFormatError
from ..model.controller import JointController
from ..sim import TrialResult

FORMAT = "pd-ilc-history"
FORMAT_VERSION = 1
_SERIES = ("q", "dq", "e", "de", "torque")
_NOISE = ("q_noise", "dq_noise")
#: A trial whose largest error changes by less than this share, with limits active, stalled.
STALL = 0.01
#: The per-trial series :meth:`History.to_dataframe` lays out, in its ``quantity`` order.
QUANTITIES = (*_SERIES, "feedforward")


@dataclass(frozen=True)
class TrialMetrics:
    """Per-joint error metrics of one trial, each (nv,).

    Attributes:
        max_abs_error: max_t |e| [rad].
        max_abs_velocity_error: max_t |e'| [rad/s].
        rms_error: sqrt(mean_t e^2) [rad].
    """

    max_abs_error: FloatArray
    max_abs_velocity_error: FloatArray
    rms_error: FloatArray


@dataclass(frozen=True)
class TrialRecord:
    """One trial: its index, gains, the feedforward it replayed, and what it recorded.

    Attributes:
        index: trial number j (0 is the first).
        beta: the gain scale of this trial.
        kp: (nv, nv) feedback position gain used [N m/rad].
        kd: (nv, nv) feedback velocity gain used [N m s/rad].
        feedforward: (n_steps, nv) torque replayed in this trial [N m].
        result: the simulated trial (t, q, dq, e, de, torque).
        update: how the law computed this trial's feedforward, JSON-able, or None (laws
            that report it: constrained norm-optimal ILC's solver, iterations, active
            constraints per joint, whether perfect tracking is feasible within the limits).
    """

    index: int
    beta: float
    kp: FloatArray
    kd: FloatArray
    feedforward: FloatArray
    result: TrialResult
    update: dict[str, Any] | None = None
    metrics: TrialMetrics = field(init=False)

    def __post_init__(self) -> None:
        r = check_argument(self.result, "result")
        metrics = TrialMetrics(
            max_abs_error=frozen(np.abs(r.e).max(axis=0)),
            max_abs_velocity_error=frozen(np.abs(r.de).max(axis=0)),
            rms_error=frozen(np.sqrt(np.mean(r.e**2, axis=0))),
        )
        object.__setattr__(self, "metrics", metrics)

    def summary(self) -> dict[str, Any]:
        """The trial's entry in ``summary.json``."""
        m = self.metrics
        return {
            "trial": self.index,
            "beta": float(self.beta),
            "max_abs_error": m.max_abs_error.tolist(),
            "max_abs_velocity_error": m.max_abs_velocity_error.tolist(),
            "rms_error": m.rms_error.tolist(),
            **({} if self.update is None else {"update": self.update}),
        }


@dataclass(frozen=True)
class History:
    """A learning run: the trials in order and where they came from.

    Attributes:
        name: the case name (e.g. ``"switched"``).
        trials: the trial records, index 0 first.
        qd: (n_steps, nv) desired positions on the grid [rad].
        dqd: (n_steps, nv) desired velocities [rad/s].
        joint_names: names of the joints, in the order of the columns.
        metadata: JSON-able provenance (robot, law, integrator, dt, disturbance, version).
    """

    name: str
    trials: tuple[TrialRecord, ...]
    qd: FloatArray
    dqd: FloatArray
    joint_names: tuple[str, ...]
    metadata: dict[str, Any]

    @property
    def t(self) -> FloatArray:
        """(n_steps,) the shared time grid [s]."""
        return self.trials[0].result.t

    @property
    def n_trials(self) -> int:
        """Number of trials."""
        return len(self.trials)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return self.qd.shape[1]

    # -- results as data: stacked arrays (n_trials, n_steps, nv), read-only -----------
    def _stacked(self, name: str) -> FloatArray:
        if name == "feedforward":
            return frozen(np.stack([tr.feedforward for tr in self.trials]))
        return frozen(np.stack([getattr(tr.result, name) for tr in self.trials]))

    @cached_property
    def q(self) -> FloatArray:
        """(n_trials, n_steps, nv) joint coordinates of every trial [rad]."""
        return self._stacked("q")

    @cached_property
    def dq(self) -> FloatArray:
        """(n_trials, n_steps, nv) joint velocities [rad/s]."""
        return self._stacked("dq")

    @cached_property
    def e(self) -> FloatArray:
        """(n_trials, n_steps, nv) position errors qd - q [rad]."""
        return self._stacked("e")

    @cached_property
    def de(self) -> FloatArray:
        """(n_trials, n_steps, nv) velocity errors qd' - q' [rad/s]."""
        return self._stacked("de")

    @cached_property
    def torque(self) -> FloatArray:
        """(n_trials, n_steps, nv) applied torques [N m]."""
        return self._stacked("torque")

    @cached_property
    def feedforward(self) -> FloatArray:
        """(n_trials, n_steps, nv) feedforward torques replayed by each trial [N m]."""
        return self._stacked("feedforward")

    @cached_property
    def beta(self) -> FloatArray:
        """(n_trials,) the gain scale of each trial."""
        return frozen(np.array([tr.beta for tr in self.trials], dtype=np.float64))

    def to_dataframe(self, quantities: tuple[str, ...] = QUANTITIES) -> Any:
        """The trials as one tidy pandas DataFrame (long format, one value per row).

        Columns ``trial`` (int), ``t`` [s], ``joint`` (name), ``quantity`` (one of
        :data:`QUANTITIES`), ``value`` (in the quantity's unit). Rows run trial-major, then
        quantity, time and joint; :func:`arrays_from_dataframe` gives the stacked arrays back.

        Args:
            quantities: which series, a subset of :data:`QUANTITIES`.

        Raises:
            KeyError: an unknown quantity.
            MissingDependencyError: pandas is not installed (``pip install "pd-ilc[sweep]"``).
        """
        pd = optional_import("pandas", "History.to_dataframe()")
        unknown = [x for x in quantities if x not in QUANTITIES]
        if unknown:
            raise KeyError(f"unknown quantities {unknown}; choose from {list(QUANTITIES)}")
        n_trials, n_steps, nv = self.n_trials, self.t.size, self.nv
        values = np.stack([getattr(self, x) for x in quantities], axis=1)  # (j, quantity, k, i)
        shape = values.shape
        frame = pd.DataFrame(
            {
                "trial": np.repeat(np.arange(n_trials), shape[1] * n_steps * nv),
                "t": np.tile(np.repeat(self.t, nv), n_trials * shape[1]),
                "joint": pd.Categorical(
                    np.tile(np.array(self.joint_names), n_trials * shape[1] * n_steps),
                    categories=list(self.joint_names),
                ),
                "quantity": pd.Categorical(
                    np.tile(np.repeat(np.array(quantities), n_steps * nv), n_trials),
                    categories=list(quantities),
                ),
                "value": values.reshape(-1),
            }
        )
        return frame

    def metrics_frame(self) -> Any:
        """Per-trial, per-joint metrics as a pandas DataFrame.

        Columns ``trial``, ``beta``, ``joint`` and one per :class:`TrialMetrics` field
        (``max_abs_error`` [rad], ``max_abs_velocity_error`` [rad/s], ``rms_error`` [rad]);
        one row per trial and joint.

        Raises:
            MissingDependencyError: pandas is not installed (``pip install "pd-ilc[sweep]"``).
        """
        pd = optional_import("pandas", "History.metrics_frame()")
        nv = self.nv
        columns: dict[str, Any] = {
            "trial": np.repeat(np.arange(self.n_trials), nv),
            "beta": np.repeat(self.beta, nv),
            "joint": pd.Categorical(
                np.tile(np.array(self.joint_names), self.n_trials),
                categories=list(self.joint_names),
            ),
        }
        for name in TrialMetrics.__dataclass_fields__:
            columns[name] = self.metric(name).reshape(-1)
        return pd.DataFrame(columns)

    def metric(self, name: str) -> FloatArray:
        """A metric over trials, (n_trials, nv); name as in :class:`TrialMetrics`."""
        check_name(name, TrialMetrics.__dataclass_fields__, "name", what="metric")
        return np.stack([getattr(tr.metrics, name) for tr in self.trials])

    @cached_property
    def saturation(self) -> FloatArray | None:
        """(n_trials, nv) share of each trial's samples with the torque at its limit, or None.

        None when the run had no torque limit (``metadata["torque_limit"]``). A joint at
        its limit most of a trial cannot follow the trajectory: the run is valid, but its
        errors say more about the limit than about the law.
        """
        limit = self.metadata.get("torque_limit")
        if limit is None or not self.trials:
            return None
        bound = np.asarray(limit, dtype=np.float64) * (1.0 - 1e-9)  # clipped values sit on it
        return frozen(np.mean(np.abs(self.torque) >= bound, axis=1))

    def summary(self) -> dict[str, Any]:
        """The case's entry in ``summary.json``: ``{"trials": [...]}``.

        With a torque limit each trial also gives ``saturated_fraction``, (nv,): the share
        of its samples with the applied torque at the limit (:attr:`saturation`), and
        ``command_at_limit_fraction``, (nv,): the share with the feedforward at it. A trial
        whose law reports active constraints (``update``) and whose largest error changed
        by less than :data:`STALL` from the trial before says ``"stalled_at_limit":
        true``: the limits, not the law, hold its error.
        """
        trials = [tr.summary() for tr in self.trials]
        saturation = self.saturation
        if saturation is not None:
            bound = np.asarray(self.metadata["torque_limit"], dtype=np.float64) * (1.0 - 1e-9)
            for entry, row, tr in zip(trials, saturation, self.trials, strict=True):
                entry["saturated_fraction"] = row.tolist()
                at_limit = np.mean(np.abs(tr.feedforward) >= bound, axis=0)
                entry["command_at_limit_fraction"] = at_limit.tolist()
        for before, after, entry in zip(self.trials, self.trials[1:], trials[1:], strict=False):
            active = (after.update or {}).get("active_constraints")
            if active is not None:
                old = float(before.metrics.max_abs_error.max())
                new = float(after.metrics.max_abs_error.max())
                entry["stalled_at_limit"] = bool(sum(active) > 0 and abs(new - old) < STALL * old)
        return {"trials": trials}

    # -- persistence -----------------------------------------------------------------
    def save(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``<stem>.npz`` and ``<stem>.json`` (each atomically); return both paths.

        Raises:
            ConfigError: ``stem`` names a folder (``"."``, ``"results/"``), not a file stem.
            StorageError: a write fault (a full disk, ...); nothing is left half written.
        """
        stem = _history_stem(stem, "save")
        make_folder(stem.parent)
        arrays: dict[str, np.ndarray] = {"t": self.t, "qd": self.qd, "dqd": self.dqd}
        for s in _SERIES:
            arrays[s] = np.stack([getattr(tr.result, s) for tr in self.trials])
        arrays["feedforward"] = np.stack([tr.feedforward for tr in self.trials])
        arrays["kp"] = np.stack([tr.kp for tr in self.trials])
        arrays["kd"] = np.stack([tr.kd for tr in self.trials])
        arrays["beta"] = np.array([tr.beta for tr in self.trials])
        arrays["n_steps_taken"] = np.array([tr.result.n_steps_taken for tr in self.trials])
        arrays["max_error_ratio"] = np.array([tr.result.max_error_ratio for tr in self.trials])
        for s in _NOISE:
            if all(getattr(tr.result, s) is not None for tr in self.trials):
                arrays[s] = np.stack([getattr(tr.result, s) for tr in self.trials])
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "name": self.name,
            "joint_names": list(self.joint_names),
            "metadata": self.metadata,
            "summary": self.summary(),
        }
        npz_path = stem.with_suffix(".npz")
        json_path = stem.with_suffix(".json")
        atomic_write(npz_path, lambda f: np.savez(f, allow_pickle=False, **arrays), binary=True)
        atomic_write_text(json_path, json.dumps(meta, indent=2))
        return npz_path, json_path

    @classmethod
    def load(cls, stem: str | Path) -> History:
        """Read a history written by :meth:`save`.

        Raises:
            ConfigError: ``stem`` names a folder (``"."``, a result folder), not a history.
            HistoryFormatError: a file is missing, truncated, or not a pd-ilc history.
        """
        stem = _history_stem(stem, "load")
        if stem.suffix in (".npz", ".json"):
            stem = stem.with_suffix("")
        json_path, npz_path = stem.with_suffix(".json"), stem.with_suffix(".npz")
        try:
            meta = json.loads(json_path.read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise HistoryFormatError(f"history metadata {json_path} does not exist") from exc
        except json.JSONDecodeError as exc:
            raise HistoryFormatError(
                f"history metadata {json_path} is not valid JSON: {exc}"
            ) from exc
        check_format(meta, json_path, "history", FORMAT, FORMAT_VERSION)
        try:
            # Open the file ourselves: np.load leaks its handle when the archive is broken.
            with open(npz_path, "rb") as fh, np.load(fh, allow_pickle=False) as npz:
                arrays = {k: np.array(npz[k]) for k in npz.files}
        except FileNotFoundError as exc:
            raise HistoryFormatError(f"history arrays {npz_path} do not exist") from exc
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise HistoryFormatError(
                f"history arrays {npz_path} cannot be read (truncated?): {exc}"
            ) from exc
        needed = {
            "t",
            "qd",
            "dqd",
            "feedforward",
            "kp",
            "kd",
            "beta",
            "n_steps_taken",
            "max_error_ratio",
            *_SERIES,
        }
        missing = needed - set(arrays)
        if missing:
            raise HistoryFormatError(f"history arrays {npz_path} lack {sorted(missing)}")
        try:
            return cls._from_arrays(meta, arrays)
        except (AttributeError, IndexError, KeyError, TypeError, ValueError) as exc:
            raise HistoryFormatError(
                f"history {stem} is inconsistent ({type(exc).__name__}: {exc}): {npz_path} or "
                f"{json_path} was altered or mixed with another history; restore it or run "
                "the experiment again"
            ) from exc

    @classmethod
    def _from_arrays(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> History:
        """Build the history from its parsed metadata and arrays (any error: inconsistent)."""
        t = frozen(arrays["t"])
        # The sampled controller the trials ran under is the run's (its metadata's).
        entry = meta["metadata"].get("controller")
        controller = None
        if entry is not None and entry.get("hold") == "zoh":
            controller = JointController(**entry)
        trials = []
        for j in range(arrays["beta"].shape[0]):
            result = TrialResult(
                t=t,
                **{s: frozen(arrays[s][j].copy()) for s in _SERIES},
                n_steps_taken=int(arrays["n_steps_taken"][j]),
                max_error_ratio=float(arrays["max_error_ratio"][j]),
                **{s: frozen(arrays[s][j].copy()) for s in _NOISE if s in arrays},
                controller=controller,
            )
            trials.append(
                TrialRecord(
                    index=j,
                    beta=float(arrays["beta"][j]),
                    kp=frozen(arrays["kp"][j].copy()),
                    kd=frozen(arrays["kd"][j].copy()),
                    feedforward=frozen(arrays["feedforward"][j].copy()),
                    result=result,
                    update=meta.get("summary", {}).get("trials", [{}] * (j + 1))[j].get("update"),
                )
            )
        return cls(
            name=str(meta["name"]),
            trials=tuple(trials),
            qd=frozen(arrays["qd"]),
            dqd=frozen(arrays["dqd"]),
            joint_names=tuple(meta["joint_names"]),
            metadata=dict(meta["metadata"]),
        )


def arrays_from_dataframe(frame: Any) -> dict[str, FloatArray]:
    """The stacked arrays of a :meth:`History.to_dataframe` table (rows in any order).

    Returns:
        ``{"t": (n_steps,), quantity: (n_trials, n_steps, nv), ...}`` for every quantity in
        the table; joints in the order of the ``joint`` categories (else first seen).

    Raises:
        ValueError: the table is not complete (a trial, time or joint is missing a value).
    """
    pd = optional_import("pandas", "arrays_from_dataframe()")
    joints = (
        list(frame["joint"].cat.categories)
        if isinstance(frame["joint"].dtype, pd.CategoricalDtype)
        else list(pd.unique(frame["joint"]))
    )
    t = np.unique(frame["t"].to_numpy(dtype=np.float64))
    trials = np.unique(frame["trial"].to_numpy())
    out: dict[str, FloatArray] = {"t": frozen(t)}
    for quantity, rows in frame.groupby("quantity", observed=True, sort=False):
        table = rows.pivot_table(
            index=["trial", "t"], columns="joint", values="value", observed=True, sort=True
        )
        table = table.reindex(columns=joints)
        if table.shape != (trials.size * t.size, len(joints)) or table.isna().to_numpy().any():
            raise ValueError(
                f"the table's {quantity!r} rows do not cover every trial, time and joint; "
                "pass a complete History.to_dataframe() table"
            )
        out[str(quantity)] = frozen(table.to_numpy().reshape(trials.size, t.size, len(joints)))
    return out


def _history_stem(stem: str | Path, action: str) -> Path:
    """``stem`` as the path of a history's files without their suffix (not a folder)."""
    check_paths(stem=stem)
    path = Path(stem)
    named = path.name not in ("", ".", "..")
    if named and not (path.is_dir() and not path.with_suffix(".json").exists()):
        return path
    hint = (
        f"; {str(stem)!r} is a result folder: read it with load_results({str(stem)!r})"
        if (path / "manifest.json").is_file()
        else ""
    )
    raise ConfigError(
        f"History.{action}({str(stem)!r}): {str(stem)!r} is a folder, but a history is two "
        f"files <stem>.npz and <stem>.json; give the stem, e.g. {str(path / 'switched')!r}"
        f"{hint}",
        name="stem",
        value=str(stem),
    )
