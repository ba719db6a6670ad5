"""Whether the C++ kernel imports and may be used (pd_ilc.sim.native), and the backend choice."""

from __future__ import annotations

import re

import pytest

import pd_ilc
from pd_ilc.errors import ConfigError
from pd_ilc.sim import integrators, native
from pd_ilc.sim.integrators import NativeFallbackWarning


def test_the_native_backend_is_built():
    """CI proves the extension was compiled and imports (this fails if it was not)."""
    module, reason = native.kernel_module()
    assert module is not None, f"pd_ilc.sim._kernel does not import: {reason}"
    assert pd_ilc.Rodas3().resolved_backend() == "native"
    assert pd_ilc.Rodas3().describe()["backend"] == "native"
    assert pd_ilc.Rodas3(backend="python").describe()["backend"] == "python"
    assert pd_ilc.Rodas3().describe()["backend"] == "native"


def test_backend_choice_is_checked(monkeypatch):
    with pytest.raises(ConfigError, match=r"backend must be one of auto, native, python"):
        pd_ilc.Rodas3(backend="fortran")
    monkeypatch.setattr(native, "kernel_module", lambda: (None, "no such module"))
    with pytest.raises(ConfigError, match=r"needs the C\+\+ extension .*no such module"):
        pd_ilc.Rodas3(backend="native")
    integrators._warn_fallback.cache_clear()
    with pytest.warns(NativeFallbackWarning) as caught:
        assert pd_ilc.Rodas3().resolved_backend() == "python"
        assert pd_ilc.Rodas3().resolved_backend() == "python"  # said once, not per trial
    assert len(caught) == 1
    assert re.fullmatch(
        r"pd-ilc's C\+\+ kernel is not available \(no such module\); trials run on the NumPy "
        r"integrator instead, with the same results but 10-20x slower\. To build the kernel, "
        r"reinstall with a C\+\+ compiler: .*",
        str(caught[0].message),
    )
    integrators._warn_fallback.cache_clear()  # later tests see the real kernel again


def test_a_kernel_built_for_another_pinocchio_is_refused():
    """The kernel shares Pinocchio's libraries with the Python package: versions must match."""
    import types

    assert native.version_mismatch(types.SimpleNamespace(PINOCCHIO_VERSION="4.1.0"), "4.1.0") == ""
    reason = native.version_mismatch(types.SimpleNamespace(PINOCCHIO_VERSION="3.0.0"), "4.1.0")
    assert "built against Pinocchio 3.0.0 but 4.1.0 is installed" in reason
    assert "built against Pinocchio unknown" in native.version_mismatch(object(), "4.1.0")
