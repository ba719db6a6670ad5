"""Changes of a session's settings, from one trial's command on: :class:`SettingsChange`.

A session's settings (:class:`~pd_ilc.session.settings.SessionSettings`) change with the
log of a trial (``record(..., clip=..., beta_max=...)``: from the next command on) or after
a diverged trial (:meth:`~pd_ilc.session.IlcSession.change`: from that trial on). Each
change is a JSON file of the session folder, ``settings/from_trial_NNNN.json`` (changes from
the same trial share one file), listed and checksummed in its manifest.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..results.writer import ResultWriter
from .settings import SessionSettings

#: The folder of a session's setting changes (one JSON file per first trial).
CHANGES_FOLDER = "settings"


@dataclass(frozen=True)
class SettingsChange:
    """A change of a session's settings, from one trial's command on.

    Attributes:
        from_trial: the first trial whose command is checked with the change.
        changes: the settings changed (``clip``, ``max_torque_rate`` [N m/s] per joint,
            ``beta_max``, ``gain_scale``) and their new values.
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


def stored_changes(store: ResultWriter) -> list[SettingsChange]:
    """The changes a session folder holds, in the order of their first trial."""
    changes = []
    for rel in sorted(r for r in store.files if r.startswith(f"{CHANGES_FOLDER}/")):
        entry = json.loads((store.root / rel).read_text(encoding="utf-8"))
        changes.append(SettingsChange(int(entry["from_trial"]), dict(entry["changes"])))
    return changes


__all__ = ["CHANGES_FOLDER", "SettingsChange", "stored_changes"]
