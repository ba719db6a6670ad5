"""One trial of the plant: PD feedback plus a feedforward, integrated by RODAS3 or Dopri5.

The C++ kernel is the implementation; the NumPy stepper is its batched reference (used by
the tests and where the kernel did not build).
"""

from .batch import TrialSpec, check_threads, simulate_batch, stack_results
from .simulate import (
    Dopri5,
    Integrator,
    PreparedTrial,
    Rodas3,
    TrialResult,
    check_grid,
    native_available,
    prepare_trial,
    run_prepared,
    simulate_trial,
    time_grid,
)

__all__ = [
    "Dopri5",
    "Integrator",
    "PreparedTrial",
    "Rodas3",
    "TrialResult",
    "TrialSpec",
    "check_grid",
    "check_threads",
    "native_available",
    "prepare_trial",
    "run_prepared",
    "simulate_batch",
    "simulate_trial",
    "stack_results",
    "time_grid",
]
