"""Optional dependencies, imported where they are used, with the extra that installs them.

``import pd_ilc`` loads none of them. :func:`optional_import` imports one on first use, or
raises :class:`~pd_ilc.errors.MissingDependencyError` naming the extra to install
(:data:`EXTRAS`, as ``[project.optional-dependencies]`` in ``pyproject.toml`` lists them).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingDependencyError

#: The optional modules pd-ilc imports, by the extra of ``pyproject.toml`` that installs each.
EXTRAS = {
    "mujoco": "mujoco",
    "pandas": "sweep",
    "distributed": "sweep",
    "rosbags": "ros",
    "clarabel": "qp",
}


def optional_import(module: str, needed_by: str) -> ModuleType:
    """The optional module ``module``, imported (once; then from ``sys.modules``).

    Args:
        module: one of :data:`EXTRAS`.
        needed_by: what needs it, for the message (``"sweeps"``, ``"the MuJoCo plant"``).

    Raises:
        MissingDependencyError: it is not installed (the message gives the install command).
    """
    extra = EXTRAS[module]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"the Python package {module!r}, needed by {needed_by}, is not installed: "
            f'pip install "pd-ilc[{extra}]" (or pip install {module})',
            name=module,
            extra=extra,
        ) from exc


__all__ = ["EXTRAS", "optional_import"]
