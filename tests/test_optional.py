"""pd_ilc._optional: optional modules imported on first use, or refused naming the extra."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from pd_ilc._optional import EXTRAS, optional_import
from pd_ilc.errors import MissingDependencyError, PdIlcError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


@pytest.mark.parametrize("module", sorted(EXTRAS))
def test_a_missing_module_names_its_extra(module, monkeypatch):
    monkeypatch.setitem(sys.modules, module, None)  # what an uninstalled module imports as
    with pytest.raises(MissingDependencyError) as info:
        optional_import(module, "the frobnicator")
    extra = EXTRAS[module]
    assert str(info.value) == (
        f"the Python package {module!r}, needed by the frobnicator, is not installed: "
        f'pip install "pd-ilc[{extra}]" (or pip install {module})'
    )
    assert isinstance(info.value, ImportError) and isinstance(info.value, PdIlcError)
    assert info.value.name == module and info.value.extra == extra
    assert isinstance(info.value.__cause__, ImportError)


def test_an_installed_module_is_returned():
    import pandas

    assert optional_import("pandas", "tables") is pandas


def test_each_extra_installs_its_module():
    extras = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    for module, extra in EXTRAS.items():
        names = [re.split(r"[\[<>=!~ ;]", req, maxsplit=1)[0] for req in extras[extra]]
        # distributed comes as dask's extra (dask[distributed])
        assert module in names or any(f"[{module}]" in req for req in extras[extra]), module
