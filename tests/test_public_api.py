"""The public API: what pd_ilc and each layer export, and keyword sets that must stay in step
across layers (python-control's kwargs_test idea)."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import pd_ilc

LAYERS = (
    "model",
    "sim",
    "ilc",
    "analysis",
    "config",
    "runs",
    "results",
    "session",
    "plots",
    "viewer",
    "cli",
)


@pytest.mark.parametrize("module", ["pd_ilc", *(f"pd_ilc.{layer}" for layer in LAYERS)])
def test_every_exported_name_exists_once(module):
    mod = importlib.import_module(module)
    names = getattr(mod, "__all__", [])
    assert names, f"{module} declares no __all__"
    assert len(names) == len(set(names)), f"{module}.__all__ repeats a name"
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{module}.__all__ names what it does not have: {missing}"


def test_top_level_names_are_the_layers_own_objects():
    """pd_ilc re-exports; it defines nothing of its own (but its version)."""
    for name in pd_ilc.__all__:
        obj = getattr(pd_ilc, name)
        home = getattr(obj, "__module__", None)
        if name == "__version__" or home is None:
            continue
        assert home.startswith("pd_ilc.") and home != "pd_ilc", (name, home)


def test_the_package_docstring_names_every_layer():
    for layer in LAYERS:
        assert f":mod:`pd_ilc.{layer}`" in pd_ilc.__doc__


def test_importing_pd_ilc_loads_no_plotting_viewer_or_table_library():
    """Fast from the first command: the heavy libraries load where they are used."""
    heavy = (
        "matplotlib",
        "meshcat",
        "pandas",
        "dask",
        "scipy.signal",
        "scipy.sparse",
        "mujoco",
    )
    code = f"import sys, pd_ilc; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _imported_names(path: Path, module: str) -> list[str]:
    """The full names ``module`` (the file ``path``) imports from pd_ilc."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            origin = ".".join([*base, node.module or ""]) if node.level else node.module or ""
            names += [f"{origin.rstrip('.')}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
    return [n for n in names if n.startswith("pd_ilc.")]


def test_no_layer_imports_another_layers_private_names():
    """What a layer gives the layers above it is public; its ``_`` names are its own.

    (``pd_ilc._arguments``, ``_files``, ``_optional``, ``_validation`` and ``_version`` are
    the bottom's internals, there for every layer.)
    """
    root = Path(pd_ilc.__file__).parent
    found = set()
    for path in sorted(root.rglob("*.py")):
        module = ".".join(("pd_ilc", *path.relative_to(root).with_suffix("").parts))
        module = module.removesuffix(".__init__")
        for name in _imported_names(path, module):
            parts = name.split(".")
            private = any(p.startswith("_") and not p.startswith("__") for p in parts[2:])
            if private and parts[1] != module.split(".")[1] and not parts[1].startswith("_"):
                found.add((module, name))
    assert found == set()


def test_unknown_top_level_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="has no attribute 'no_such_thing'"):
        pd_ilc.no_such_thing  # noqa: B018


def _parameters(function) -> set[str]:
    return set(inspect.signature(function).parameters)


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def test_a_run_spec_holds_what_run_ilc_takes():
    """RunSpec is run_ilc's arguments as data: the same names, less the per-call hooks
    (progress, resume_from) and plus where it came from (law_spec, label)."""
    assert _fields(pd_ilc.RunSpec) == (
        _parameters(pd_ilc.run_ilc) - {"progress", "resume_from", "keys"}
    ) | {"law_spec", "label"}


def test_an_experiment_holds_the_settings_its_runs_share():
    from pd_ilc.config import Experiment

    per_run = {"law", "name", "law_spec", "label", "initial_feedforward"}
    # session: a real arm's limits, read by IlcSession only (a simulated run has none).
    about_the_file = {"name", "cases", "source", "description", "session"}
    assert _fields(Experiment) - about_the_file == _fields(pd_ilc.RunSpec) - per_run


def test_a_learning_run_member_holds_the_per_run_settings_of_run_spec():
    """What RunSpec.member hands to the loop: the per-run settings the loop lets differ
    inside one batch, plus the per-call hooks."""
    shared = {"robot", "trajectory", "n_trials", "duration", "dt", "integrator"}
    about = {"law_spec", "label"}
    assert _fields(pd_ilc.LearningRun) - {"resume_from", "progress"} == (
        _fields(pd_ilc.RunSpec) - shared - about
    )


def test_no_import_cycle_even_through_imports_inside_functions():
    """The modules of pd_ilc import each other without a cycle: every import counts, those
    inside functions and under TYPE_CHECKING too (grimp, import-linter's graph)."""
    import grimp

    graph = grimp.build_graph("pd_ilc")
    cycles = [
        (module, other)
        for module in sorted(graph.modules)
        for other in graph.find_modules_directly_imported_by(module)
        if other.startswith("pd_ilc") and graph.chain_exists(other, module)
    ]
    assert cycles == []
