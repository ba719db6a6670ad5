"""Running specs: the one runner, the experiment and paper front doors, comparisons, sweeps.

:func:`run_specs` is the only place that decides which runs share a batch of the learning
loop; everything else here describes what to run and hands it over.
"""

from .compare import Comparison, RunOutcome, compare, named_law
from .experiments import run_experiment, run_paper
from .runner import RunSpecOutcome, run_specs
from .scenarios import SCENARIO_NAMES, Scenario, standard_scenarios, with_last_link_payload
from .sweep import BACKENDS, SweepBackend, SweepProgress, run_points

__all__ = [
    "BACKENDS",
    "SCENARIO_NAMES",
    "Comparison",
    "RunOutcome",
    "RunSpecOutcome",
    "Scenario",
    "SweepBackend",
    "SweepProgress",
    "compare",
    "named_law",
    "run_experiment",
    "run_paper",
    "run_points",
    "run_specs",
    "standard_scenarios",
    "with_last_link_payload",
]
