"""One trial of the plant: PD feedback plus a feedforward, integrated by Rodas4P2 or another.

The modules, in the order a trial flows through them:

- :mod:`~pd_ilc.sim.result`: :class:`TrialResult` and the time grid (the types below).
- :mod:`~pd_ilc.sim.settings`: :class:`TrialSettings` and :class:`RunSettings`, what a
  trial and a run take besides the law, declared once for every front door.
- :mod:`~pd_ilc.sim.integrators`: the settings :class:`Rodas4P2` (the default),
  :class:`Rodas3`, :class:`Dopri5` and the RODAS3 tableau, defined once.
- :mod:`~pd_ilc.sim.divergence`: what a failed trial is blamed on (the control past the
  sane range, the integrator, or the input), the same for every backend.
- :mod:`~pd_ilc.sim.forcing`: the time-only part of the closed loop.
- :mod:`~pd_ilc.sim.prepare`: one trial's inputs validated (:func:`prepare_trial`) into
  a :class:`PreparedTrial` (:mod:`~pd_ilc.sim.prepared`), what the backends step.
- :mod:`~pd_ilc.sim.native`, :mod:`~pd_ilc.sim.kernel`: the C++ kernel (the
  implementation) and its glue; :mod:`~pd_ilc.sim.stepper`: its batched NumPy reference
  (used by the tests and where the kernel did not build); :mod:`~pd_ilc.sim.sampled`:
  the arm's sampled controller (a zero-order hold and a delay line), on the NumPy side.
- :mod:`~pd_ilc.sim.backend`: :func:`run_prepared` (either backend);
  :mod:`~pd_ilc.sim.trial`: :func:`simulate_trial`; :mod:`~pd_ilc.sim.batch`:
  :func:`simulate_batch` of B members.
- :mod:`~pd_ilc.sim.plant`: what runs the trials of a learning run (:class:`Plant`):
  pd-ilc's simulator (:class:`SimulatedPlant`) or another engine.
- :mod:`~pd_ilc.sim.mujoco`: :class:`~pd_ilc.sim.mujoco.MujocoPlant`, the same prepared
  trials in MuJoCo (a second engine; ``pd-ilc[mujoco]``, imported when first used).
"""

from .backend import run_prepared
from .batch import TrialSpec, simulate_batch, stack_results
from .integrators import Bdf, Dopri5, Integrator, Rodas3, Rodas4P2
from .native import native_available
from .plant import Plant, PlantSchedule, SimulatedPlant, as_plant, plant_schedule, run_on_plants
from .prepare import prepare_trial
from .prepared import PreparedTrial
from .result import TrialResult, check_grid, time_grid
from .settings import RUN_KEYS, TRIAL_KEYS, RunSettings, TrialSettings
from .trial import simulate_trial

__all__ = [
    "RUN_KEYS",
    "TRIAL_KEYS",
    "Bdf",
    "Dopri5",
    "Integrator",
    "Plant",
    "PlantSchedule",
    "PreparedTrial",
    "Rodas3",
    "Rodas4P2",
    "RunSettings",
    "SimulatedPlant",
    "TrialResult",
    "TrialSettings",
    "TrialSpec",
    "as_plant",
    "check_grid",
    "native_available",
    "plant_schedule",
    "prepare_trial",
    "run_on_plants",
    "run_prepared",
    "simulate_batch",
    "simulate_trial",
    "stack_results",
    "time_grid",
]
