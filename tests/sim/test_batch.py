"""simulate_batch's members (pd_ilc.sim.batch): one keyword set for a trial, wherever given.

(simulate_batch against simulate_trial, member by member, is tested in tests/ilc/test_batch.py
and tests/sim/test_stepper.py.)
"""

from __future__ import annotations

import dataclasses
import inspect

from pd_ilc.sim import TrialSpec, prepare_trial, simulate_trial


def _keywords(function) -> set[str]:
    return {
        name
        for name, p in inspect.signature(function).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }


def test_a_trial_takes_the_same_inputs_alone_prepared_and_in_a_batch():
    """TrialSpec's fields, prepare_trial's keywords and simulate_trial's (less the grid and
    the integrator settings, which a batch shares) stay in step."""
    fields = {f.name for f in dataclasses.fields(TrialSpec)}
    assert _keywords(prepare_trial) == fields
    assert _keywords(simulate_trial) - {"t", "integrator"} == fields
