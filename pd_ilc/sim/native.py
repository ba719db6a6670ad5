"""Whether the C++ kernel ``pd_ilc.sim._kernel`` imports, and may be used.

The extension is built at install time (``setup.py``) and is optional: without it
:func:`native_available` is False and ``Rodas3(backend="auto")`` runs the NumPy reference.
"""

from __future__ import annotations

import functools
import importlib
from types import ModuleType
from typing import Any

import pinocchio as pin


@functools.cache
def kernel_module() -> tuple[ModuleType | None, str]:
    """The C++ kernel module and, if it cannot be imported or used, why (else "")."""
    try:
        # After `import pinocchio` (above): the extension needs the libpinocchio_default the
        # Python package has loaded, by soname.
        # The extension is a leaf: imported by its name, not through the package object.
        _kernel = importlib.import_module(f"{__package__}._kernel")
    except ImportError as e:
        return None, str(e)
    reason = version_mismatch(_kernel, pin.__version__)
    return (None, reason) if reason else (_kernel, "")


def version_mismatch(module: Any, installed: str) -> str:
    """Why ``module`` must not be used with Pinocchio ``installed`` ("" if it may)."""
    built = getattr(module, "PINOCCHIO_VERSION", "unknown")
    if built == installed:
        return ""
    return (
        f"it was built against Pinocchio {built} but {installed} is installed; rebuild it: "
        "pip install --force-reinstall --no-deps --no-cache-dir pd-ilc (or your checkout)"
    )


def native_available() -> bool:
    """Whether the C++ kernel (``pd_ilc.sim._kernel``) was built and imports."""
    return kernel_module()[0] is not None


def unavailable_reason() -> str:
    """Why the C++ kernel cannot be used ("" if it can)."""
    return kernel_module()[1]
