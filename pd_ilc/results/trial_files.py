"""One trial as a file: ``trials/<case>/trial_NNNN.npz`` of a running case.

A trial file holds the series of the trial's :class:`~pd_ilc.sim.simulate.TrialResult`
(``t``, ``q``, ``dq``, ``e``, ``de``, ``torque`` and, with measurement noise, ``q_noise``,
``dq_noise``; under a sampled controller, ``controller``, its JSON), the trial's ``kp``,
``kd`` and ``feedforward``, and its scalars (``index``, ``beta``, ``n_steps_taken``,
``max_error_ratio``) and, where the law (or the session) reports how it computed the
trial's feedforward, ``update``, its JSON. Arrays are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._validation import frozen
from ..errors import ConfigError, HistoryFormatError
from ..ilc.history import TrialRecord
from ..model.controller import JointController
from ..sim import TrialResult

_TRIAL_SERIES = ("t", "q", "dq", "e", "de", "torque", "feedforward", "kp", "kd")
_TRIAL_OPTIONAL = ("q_noise", "dq_noise")


def trial_path(case: str, index: int) -> str:
    """The folder-relative path of trial ``index`` of ``case``."""
    return f"trials/{case}/trial_{index:04d}.npz"


def trial_arrays(record: TrialRecord) -> dict[str, np.ndarray]:
    """The arrays of one trial file: the trial's series, gains, feedforward and scalars."""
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
    if r.controller is not None:  # a unicode scalar: read back without pickle
        arrays["controller"] = np.array(json.dumps(r.controller.describe()))
    if record.update is not None:  # likewise
        arrays["update"] = np.array(json.dumps(record.update))
    return arrays


def read_trial(path: Path, index: int) -> TrialRecord:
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
        controller=_controller(arrays, path),
    )
    return TrialRecord(
        index=index,
        beta=float(arrays["beta"]),
        kp=frozen(arrays["kp"]),
        kd=frozen(arrays["kd"]),
        feedforward=frozen(arrays["feedforward"]),
        result=result,
        update=_update(arrays, path),
    )


def _update(arrays: dict[str, np.ndarray], path: Path) -> dict[str, Any] | None:
    """How the trial's feedforward was computed (JSON), or None (not reported)."""
    if "update" not in arrays:
        return None
    try:
        update: dict[str, Any] = json.loads(str(arrays["update"]))
    except ValueError as exc:
        raise HistoryFormatError(f"trial file {path} has a bad update: {exc}") from exc
    return update


def _controller(arrays: dict[str, np.ndarray], path: Path) -> JointController | None:
    """The sampled controller a trial file records, or None (the continuous PD)."""
    if "controller" not in arrays:
        return None
    try:
        return JointController(**json.loads(str(arrays["controller"])))
    except (ValueError, TypeError, ConfigError) as exc:
        raise HistoryFormatError(f"trial file {path} has a bad controller: {exc}") from exc


__all__ = ["read_trial", "trial_arrays", "trial_path"]
