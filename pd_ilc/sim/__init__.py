"""One trial of the plant: PD feedback plus a feedforward, integrated by RODAS3 or Dopri5.

The C++ kernel is the implementation; the NumPy stepper is its batched reference (used by
the tests and where the kernel did not build).
"""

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
    "check_grid",
    "native_available",
    "prepare_trial",
    "run_prepared",
    "simulate_trial",
    "time_grid",
]
