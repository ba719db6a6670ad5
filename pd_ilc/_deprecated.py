"""Old module paths of pd-ilc 0.1 (``pd_ilc.simulate``, ``pd_ilc.robot``, ...), kept one release.

pd-ilc 0.2 moved every module into its layer (``pd_ilc.model.robot``, ``pd_ilc.sim``, ...).
Importing an old path still works, gives the new module and warns once with its new name.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

#: old module (below ``pd_ilc.``) -> the modules that now hold its names (the first is the
#: module it became; names that moved a layer up come from the others)
MOVED_MODULES: dict[str, tuple[str, ...]] = {
    "robot": ("pd_ilc.model.robot",),
    "trajectory": (
        "pd_ilc.model.trajectory",
        "pd_ilc.model.splines",
        "pd_ilc.model.csv_trajectory",
    ),
    "disturbance": ("pd_ilc.model.disturbance",),
    "noise": ("pd_ilc.model.noise",),
    "limits": ("pd_ilc.model.limits",),
    "model_error": ("pd_ilc.model.plant_changes",),
    "simulate": ("pd_ilc.sim",),
    "batch": ("pd_ilc.ilc.loop", "pd_ilc.sim.batch"),
    "laws": ("pd_ilc.ilc.laws",),
    "gains": ("pd_ilc.ilc.gains",),
    "history": ("pd_ilc.ilc.history",),
    "engine": ("pd_ilc.ilc.loop",),
    "linearize": ("pd_ilc.analysis.linearize",),
    "conditions": ("pd_ilc.analysis.conditions",),
    "experiment": ("pd_ilc.spec.experiment", "pd_ilc.runs.experiments"),
    "paper": ("pd_ilc.spec.paper", "pd_ilc.runs.experiments"),
    "compare": ("pd_ilc.runs.compare", "pd_ilc.spec.paper"),
    "sweep": (
        "pd_ilc.runs.sweep",
        "pd_ilc.spec.sweep",
        "pd_ilc.results.sweep_folder",
        "pd_ilc.results.tables",
    ),
    "store": (
        "pd_ilc.results.run_folder",
        "pd_ilc.results.folder",
        "pd_ilc.results.writer",
    ),
    "experiment_plots": ("pd_ilc.plots",),
}

#: Names that were renamed inside a moved module: old module -> old name -> (module, name).
RENAMED: dict[str, dict[str, tuple[str, str]]] = {
    "batch": {"Experiment": ("pd_ilc.ilc.loop", "LearningRun")},
    "store": {"ResultStore": ("pd_ilc.results.writer", "ResultWriter")},
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, new: tuple[str, ...]) -> None:
        self._new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        warnings.warn(
            f"{spec.name} moved to {' and '.join(self._new)} in pd-ilc 0.2; the old path "
            "goes in 0.3",
            DeprecationWarning,
            stacklevel=2,
        )
        modules = [importlib.import_module(name) for name in self._new]
        renamed = RENAMED.get(spec.name.partition(".")[2], {})
        if len(modules) == 1 and not renamed:
            return modules[0]
        # Names from several layers: one module that holds them all (the first one wins).
        alias = ModuleType(spec.name, modules[0].__doc__)
        for module in reversed(modules):
            alias.__dict__.update(
                {k: v for k, v in vars(module).items() if not k.startswith("__")}
            )
        for old, (home, new) in renamed.items():
            setattr(alias, old, getattr(importlib.import_module(home), new))
        return alias

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the new modules are already imported."""


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        prefix, _, name = fullname.partition(".")
        if prefix != "pd_ilc" or name not in MOVED_MODULES:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(MOVED_MODULES[name]))


def install() -> None:
    """Let ``import pd_ilc.<old module>`` find its new module (idempotent)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
