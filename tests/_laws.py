"""Learning laws the tests use to provoke what real laws should not do (not a test module)."""

from __future__ import annotations

from typing import Any

import numpy as np

from pd_ilc.ilc.laws import TrialGains


class BlowupLaw:
    """A law whose second trial replays an absurd torque (to force a divergence)."""

    name = "blowup"

    def check(self, n_trials: int, nv: int) -> None:
        pass

    def gains(self, trial: int, nv: int) -> TrialGains:
        return TrialGains(kp=np.eye(nv) * 100.0, kd=np.eye(nv) * 20.0, beta=1.0)

    def feedforward(self, trial: int, previous: Any, n_steps: int, nv: int) -> np.ndarray:
        return np.full((n_steps, nv), 0.0 if trial == 0 else 1e7)

    def describe(self) -> dict[str, Any]:
        return {"law": "blowup"}
