"""Old path of the learning loop (pd-ilc 0.1's ``pd_ilc.engine``): see :mod:`pd_ilc.ilc.loop`."""

from .loop import PlantSchedule, ProgressCallback, describe, run_ilc

__all__ = ["PlantSchedule", "ProgressCallback", "describe", "run_ilc"]
