"""Old import paths of names that moved a layer up (they run, so they live in pd_ilc.runs).

spec/ must not import runs/ (the layer contract); a module's ``__getattr__`` resolves such a
name only when it is asked for, so ``from pd_ilc.spec.paper import run_paper`` keeps working.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any


def moved_up(module: str, name: str, moved: Mapping[str, str]) -> Any:
    """``name`` of ``module`` from the module ``moved[name]`` it now lives in.

    Raises:
        AttributeError: ``name`` did not move (the module has no such attribute).
    """
    if name in moved:
        return getattr(importlib.import_module(moved[name]), name)
    raise AttributeError(f"module {module!r} has no attribute {name!r}")
