"""The API reference, generated at build time: one page per public module of pd_ilc.

Each page documents the names of the module's ``__all__`` (or, without one, the public
classes and functions defined in it) that live there; a name that a module only
re-exports is listed with a link to the module that defines it, so that every object is
described once. Private modules (``_name``) get no page: a public name defined in one is
described by the deepest public module that exports it. Renaming or moving a module needs
no edit here: the pages are written from the package tree on every build.

The order of the layers is the import-linter contract's in ``pyproject.toml`` (its layers
are listed from the top, so the data flow is that list reversed).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

from sphinx.util.docutils import SphinxDirective

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parents[1] / "reference" / "api"


def _layer_contracts() -> list[dict[str, Any]]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return [c for c in config["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]


def _split(entry: str) -> list[str]:
    return [part.strip() for part in entry.split("|")]


def layer_groups() -> list[list[str]]:
    """The package's layers in data-flow order (bottom first), from the import contract.

    Each layer is a group of folders that import none of each other (``a | b`` in the
    contract). The contract of the package's own folders is the layers contract without
    ``containers``; the others order the modules inside one package (:func:`inner_layers`).
    """
    for contract in _layer_contracts():
        if not contract.get("containers"):
            return [_split(entry) for entry in reversed(contract["layers"])]
    raise RuntimeError("pyproject.toml declares no layers contract of the package's folders")


def layers() -> list[str]:
    """The folders of :func:`layer_groups`, one after the other (bottom first)."""
    return [name for group in layer_groups() for name in group]


def inner_layers() -> list[tuple[str, list[list[str]]]]:
    """The layers inside packages: (package, its layers from the bottom, each a group)."""
    found = []
    for contract in _layer_contracts():
        for container in contract.get("containers", []):
            groups = [_split(entry) for entry in reversed(contract["layers"])]
            found.append((container, groups))
    return found


def is_private(name: str) -> bool:
    """Whether a dotted module name has a private part (``pd_ilc.sim._kernel``)."""
    return any(part.startswith("_") for part in name.split(".")[1:])


def public_modules() -> list[str]:
    """Every public module of pd_ilc, in layer order, each package before its modules."""
    import pd_ilc

    found = ["pd_ilc"]
    for info in pkgutil.walk_packages(pd_ilc.__path__, "pd_ilc."):
        if not is_private(info.name):
            found.append(info.name)
    order = layers()

    def key(name: str) -> tuple[int, str]:
        top = ".".join(name.split(".")[:2])
        rank = order.index(top) if top in order else -1 if name == "pd_ilc" else len(order)
        return (rank, name)

    return sorted(found, key=key)


def _defined_names(module: ModuleType) -> set[str]:
    """Names a module assigns at its top level (its own data, as opposed to imports)."""
    try:
        source = inspect.getsource(module)
    except (OSError, TypeError):
        return set()
    names: set[str] = set()
    for node in ast.parse(source).body:
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        for target in targets:
            if isinstance(target, ast.Name):
                names.add(target.id)
    return names


def _is_code(obj: Any) -> bool:
    return inspect.isclass(obj) or inspect.isfunction(obj)


@dataclass
class ModulePage:
    """What one module's page shows."""

    name: str
    module: ModuleType
    members: list[str] = field(default_factory=list)  # described here
    elsewhere: list[tuple[str, str]] = field(default_factory=list)  # (name, home module)
    children: list[str] = field(default_factory=list)  # submodules, for a package


def exported(module: ModuleType) -> list[str]:
    """The names a module offers: its ``__all__``, else its own public classes/functions."""
    names = getattr(module, "__all__", None)
    if names is not None:
        return [n for n in names if n != "__version__"]
    return [
        n
        for n, obj in vars(module).items()
        if not n.startswith("_") and _is_code(obj) and obj.__module__ == module.__name__
    ]


def plan() -> dict[str, ModulePage]:
    """The pages to write, with every public name given one home."""
    pages = {name: ModulePage(name, importlib.import_module(name)) for name in public_modules()}
    defined = {name: _defined_names(page.module) for name, page in pages.items()}

    def home(owner: str, attr: str) -> str:
        obj = getattr(pages[owner].module, attr)
        candidates = [
            m
            for m, p in pages.items()
            if attr in exported(p.module) and getattr(p.module, attr, None) is obj
        ]
        if _is_code(obj):
            where = obj.__module__
            if where in pages:
                return where
        else:
            for m in candidates:
                if attr in defined[m]:
                    return m
        # defined in a private module (or not a class/function of ours): the deepest
        # public module that exports it, the package only when nothing closer does
        return max(candidates, key=lambda m: (m.count("."), m))

    for name, page in pages.items():
        for attr in exported(page.module):
            where = home(name, attr)
            if where == name:
                page.members.append(attr)
            else:
                page.elsewhere.append((attr, where))
        if name != "pd_ilc":  # the layers' map (the index page) lists the root's children
            prefix = name + "."
            page.children = [
                m for m in pages if m.startswith(prefix) and "." not in m[len(prefix) :]
            ]
    return pages


def _summary(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    first = doc.strip().split("\n\n")[0].replace("\n", " ")
    return first.replace("|", "\\|")


def render(page: ModulePage) -> str:
    """The reStructuredText of one module's page."""
    title = f"``{page.name}``"
    lines = [title, "=" * len(title), ""]
    lines += [f".. automodule:: {page.name}"]
    if page.members:
        lines += [f"   :members: {', '.join(page.members)}"]
    lines += [""]
    if page.children:
        lines += [".. rubric:: Modules", "", ".. toctree::", "   :maxdepth: 1", ""]
        lines += [f"   {child}" for child in page.children]
        lines += [""]
    if page.elsewhere:
        lines += [".. rubric:: Also importable from here", ""]
        lines += [".. list-table::", "   :header-rows: 0", "   :widths: 30 70", ""]
        for attr, where in page.elsewhere:
            obj = getattr(page.module, attr)
            role = "py:obj"
            lines += [
                f"   * - :{role}:`{attr} <{where}.{attr}>`",
                f"     - {_summary(obj) if _is_code(obj) else f'see :py:mod:`{where}`'}",
            ]
        lines += [""]
    return "\n".join(lines)


def render_index(pages: dict[str, ModulePage]) -> str:
    """The map of the layers: each layer's summary and modules, in data-flow order."""
    title = "The API, layer by layer"
    lines = [title, "=" * len(title), ""]
    lines += [
        "The folders of ``pd_ilc`` are layers, listed here in the order data flows through",
        "them: each imports only the layers above it in this table (an import-linter",
        "contract in ``pyproject.toml`` says so, and the tests check it). Most names are",
        "also importable from the layer's package, and the ones most used from ``pd_ilc``",
        "itself.",
        "",
        ".. list-table::",
        "   :header-rows: 1",
        "   :widths: 18 42 40",
        "",
        "   * - layer",
        "     - what it holds",
        "     - modules",
    ]
    layer_names = [m for m in layers() if m in pages]
    for layer in layer_names:
        page = pages[layer]
        summary = _summary(page.module) or "-"
        children = page.children
        mods = ", ".join(f":py:mod:`~{c}`" for c in children) or "-"
        lines += [f"   * - :py:mod:`{layer}`", f"     - {summary}", f"     - {mods}"]
    for group in layer_groups():
        shown = [m for m in group if m in pages]
        if len(shown) > 1:
            names = ", ".join(f":py:mod:`{m}`" for m in shown[:-1]) + f" and :py:mod:`{shown[-1]}`"
            lines += ["", f"{names} are one layer: none of them imports another."]
    for package, groups in inner_layers():
        steps = " -> ".join(
            " | ".join(f":py:mod:`~{package}.{m}`" for m in group) for group in groups
        )
        lines += [
            "",
            f"Inside :py:mod:`{package}` the modules are layered too, by a contract of their",
            f"own (each imports only those before it): {steps}.",
        ]
    lines += ["", ".. toctree::", "   :maxdepth: 1", "   :caption: Modules", ""]
    lines += ["   pd_ilc"] + [f"   {layer}" for layer in layer_names]
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def write_pages(out: Path = OUT) -> list[str]:
    """Write every page (only those whose text changed, so rebuilds stay incremental)."""
    out.mkdir(parents=True, exist_ok=True)
    pages = plan()
    wanted = {"index.rst"}
    _write(out / "index.rst", render_index(pages))
    for name, page in pages.items():
        path = out / f"{name}.rst"
        wanted.add(path.name)
        _write(path, render(page))
    for stale in out.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    return list(pages)


def error_table() -> str:
    """The error classes of :mod:`pd_ilc.errors` as a list-table: class, bases, summary."""
    from pd_ilc import errors

    classes = [
        obj
        for obj in vars(errors).values()
        if inspect.isclass(obj)
        and issubclass(obj, errors.PdIlcError)
        and obj.__module__ == errors.__name__
    ]
    lines = [
        ".. list-table::",
        "   :header-rows: 1",
        "   :widths: 25 30 45",
        "",
        "   * - class",
        "     - derives from",
        "     - raised for",
    ]
    for cls in classes:
        bases = ", ".join(
            f":py:class:`~{b.__module__}.{b.__qualname__}`"
            if b.__module__ == errors.__name__
            else f"``{b.__qualname__}``"
            for b in cls.__bases__
        )
        lines += [
            f"   * - :py:class:`~pd_ilc.errors.{cls.__qualname__}`",
            f"     - {bases}",
            f"     - {_summary(cls)}",
        ]
    return "\n".join(lines) + "\n"


class ErrorTable(SphinxDirective):
    """``.. pd-ilc-errors::``: the table of :func:`error_table`."""

    def run(self) -> list[Any]:
        """The table's nodes."""
        return self.parse_text_to_nodes(error_table())


def _on_builder_inited(app: Any) -> None:
    write_pages()


def setup(app: Any) -> dict[str, Any]:
    """Sphinx extension entry point."""
    app.connect("builder-inited", _on_builder_inited)
    app.add_directive("pd-ilc-errors", ErrorTable)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
