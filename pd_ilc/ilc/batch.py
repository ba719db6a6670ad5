"""Old path of batched runs (pd-ilc 0.1's ``pd_ilc.batch``).

The learning loop is :mod:`pd_ilc.ilc.loop` (``Experiment`` is the deprecated name of
:class:`~pd_ilc.ilc.loop.LearningRun`); batches of trials are :mod:`pd_ilc.sim.batch`.
"""

from ..sim import TrialSpec, simulate_batch, stack_results
from .loop import LearningRun, run_ilc_batch

#: Deprecated name of :class:`~pd_ilc.ilc.loop.LearningRun` (goes in pd-ilc 0.3).
Experiment = LearningRun

__all__ = ["Experiment", "TrialSpec", "run_ilc_batch", "simulate_batch", "stack_results"]
