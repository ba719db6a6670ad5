"""The tables of experiment and sweep files and their keys (config.layout).

Every table a reader checks is a declared table of :class:`~pd_ilc.config.keys.Key` records
listed in ``layout.EXPERIMENT_TABLES`` or ``layout.SWEEP_TABLES`` (the reference page of the
keys is rendered from those), and the defaults declared there are the ones the code uses.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil

import pytest

import pd_ilc.config
from pd_ilc.config._tables import TRAJECTORY_KEYS, TRAJECTORY_TYPE, TRAJECTORY_TYPES
from pd_ilc.config.experiment import load_experiment
from pd_ilc.config.keys import FileTable, Key
from pd_ilc.config.layout import EXPERIMENT_TABLES, SWEEP_TABLES
from pd_ilc.config.sweep.description import NUMERIC_PARAMETERS, PARAMETERS
from pd_ilc.ilc.laws import LAWS
from pd_ilc.sim import RunSettings

TABLES = (*EXPERIMENT_TABLES, *SWEEP_TABLES)


def _config_modules():
    names = [pd_ilc.config.__name__]
    names += [m.name for m in pkgutil.walk_packages(pd_ilc.config.__path__, "pd_ilc.config.")]
    return [importlib.import_module(n) for n in names]


def _resolve(node: ast.expr, module, function: ast.AST) -> list[object]:
    """The table(s) an argument of ``reader.check`` names: a module's table or an alias."""
    if isinstance(node, ast.Subscript):  # TABLES[kind]: any table of a table of tables
        return list(_resolve(node.value, module, function)[0].values())  # type: ignore[attr-defined]
    if not isinstance(node, ast.Name):
        raise AssertionError(f"{module.__name__}: reader.check takes {ast.unparse(node)}")
    if hasattr(module, node.id):
        return [getattr(module, node.id)]
    aliases = [
        a.value
        for a in ast.walk(function)
        if isinstance(a, ast.Assign)
        and any(isinstance(t, ast.Name) and t.id == node.id for t in a.targets)
    ]
    assert aliases, f"{module.__name__}: {node.id} is neither a table nor assigned one"
    return [t for alias in aliases for t in _resolve(alias, module, function)]


def _checked_tables() -> list[tuple[str, object]]:
    found = []
    for module in _config_modules():
        tree = ast.parse(inspect.getsource(module))
        for function in ast.walk(tree):
            if not isinstance(function, ast.FunctionDef):
                continue
            for call in ast.walk(function):
                if (
                    isinstance(call, ast.Call)
                    and isinstance(call.func, ast.Attribute)
                    and call.func.attr == "check"
                    and isinstance(call.func.value, ast.Name)
                    and call.func.value.id == "reader"
                ):
                    where = f"{module.__name__}.{function.name}: {ast.unparse(call)}"
                    found += [(where, t) for t in _resolve(call.args[1], module, function)]
    return found


def test_every_table_a_reader_checks_is_a_declared_table_of_the_files():
    checked = _checked_tables()
    assert len(checked) >= 20
    declared = [t.keys for t in TABLES]
    strays = [where for where, keys in checked if not any(keys is d for d in declared)]
    assert not strays, (
        "tables checked but not in EXPERIMENT_TABLES or SWEEP_TABLES:\n" + "\n".join(strays)
    )
    assert all(isinstance(k, Key) for keys in declared for k in keys.values())


def test_the_file_tables_have_names_summaries_and_keys():
    assert all(isinstance(t, FileTable) and t.summary for t in TABLES)
    names = [t.name for t in EXPERIMENT_TABLES]
    assert len(set(names)) == len(names)
    assert {"", "[robot]", "[run]", "[[case]]", "[plant]", "[session]"} <= set(names)
    top = EXPERIMENT_TABLES[0].keys
    for key in ("robot", "trajectory", "run", "disturbance", "noise", "plant", "session"):
        assert f"[{key}]" in names and key in top
    assert all(t.keys for t in TABLES if t.name != '[trajectory] type = "paper"')
    kinds = [t.name.split('"')[1] for t in EXPERIMENT_TABLES if t.name.startswith("[trajectory] ")]
    assert kinds == list(TRAJECTORY_KEYS) == list(TRAJECTORY_TYPES)
    assert all(f'"{kind}"' in TRAJECTORY_TYPE.description for kind in kinds)


def test_the_run_defaults_are_the_run_settings_defaults(tmp_path):
    (run,) = [t.keys for t in EXPERIMENT_TABLES if t.name == "[run]"]
    settings = RunSettings()
    assert (run["trials"].default, run["duration"].default, run["dt"].default) == (
        settings.n_trials,
        settings.duration,
        settings.dt,
    )
    file = tmp_path / "bare.toml"
    file.write_text('[robot]\nsource = "paper"\n', encoding="utf-8")
    loaded = load_experiment(file).settings
    assert (loaded.n_trials, loaded.duration, loaded.dt) == (6, 5.0, 1e-3)
    assert (loaded.integrator.rtol, loaded.integrator.atol) == (
        run["rtol"].default,
        run["atol"].default,
    )


def test_defaults_declared_in_config_agree_with_the_layers_that_use_them():
    from pd_ilc.session.recorded import MAX_GAP_STEPS

    by_name = {t.name: t.keys for t in EXPERIMENT_TABLES}
    assert by_name["[session]"]["max_gap_steps"].default == MAX_GAP_STEPS
    mujoco = pytest.importorskip("pd_ilc.sim.mujoco.plant")
    signature = inspect.signature(mujoco.MujocoPlant).parameters
    keys = by_name["[plant] mujoco = { ... }"]
    assert {k: v.default for k, v in keys.items()} == {k: signature[k].default for k in keys}
    assert all(f'"{name}"' in keys["integrator"].description for name in mujoco.INTEGRATORS)


def test_the_model_options_default_to_the_same_value_in_every_model_based_law():
    case = {t.name: t.keys for t in EXPERIMENT_TABLES}["[[case]]"]
    model_based = [info for info in LAWS.values() if info.model_based]
    assert len(model_based) == 2
    for info in model_based:
        signature = inspect.signature(info.law_class).parameters
        for option in info.options:
            if option in case:
                assert case[option].default == signature[option].default, (info.kind, option)


def test_the_sweep_parameters_are_typed_as_their_values():
    assert set(NUMERIC_PARAMETERS) < set(PARAMETERS)
    for name, key in PARAMETERS.items():
        assert (float in key.types) == (name in NUMERIC_PARAMETERS), name
