"""The keys of experiment and sweep files, rendered from the declarations the readers check.

``.. pd-ilc-file-keys:: experiment`` (or ``sweep``) renders every table of
:data:`pd_ilc.config.layout.EXPERIMENT_TABLES` (``SWEEP_TABLES``), a section each, with one
row per key: its name, its TOML type, its unit, its default and what it sets. The readers
check files against the same :class:`~pd_ilc.config.keys.Key` records and take their
defaults from them, so the page lists what is read: a key added to a reader is on the page
at the next build, and a table a reader checks that is not listed fails a test
(``tests/config/test_layout.py``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

CONFIG = Path(__file__).resolve().parents[2] / "pd_ilc" / "config"

#: How the page names a TOML type.
TYPE_NAMES = {
    int: "integer",
    float: "number",
    str: "string",
    bool: "boolean",
    list: "array",
    dict: "table",
}


def type_text(types: tuple[type, ...]) -> str:
    """``(int, float, list)`` as ``number or array`` (a number covers an integer)."""
    shown = [t for t in types if not (t is int and float in types)]
    return " or ".join(TYPE_NAMES[t] for t in shown)


def toml_text(value: Any) -> str:
    """A Python value as a TOML file writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    return repr(value)


def _cell(text: str) -> str:
    """Plain text for a list-table cell: markup characters escaped, a dash for nothing."""
    return re.sub(r"([\\*`|_])", r"\\\1", text) if text else "\\-"


def default_text(key: Any) -> str:
    """The key's default as the page shows it: the value as TOML, or the words given."""
    if key.default_text:
        return _cell(key.default_text)
    return f"``{toml_text(key.default)}``"


def render_table(keys: Mapping[str, Any]) -> str:
    """The reStructuredText list-table of a table's keys (or a line saying it has none)."""
    if not keys:
        return "No keys."
    lines = [
        ".. list-table::",
        "   :header-rows: 1",
        "   :widths: 16 12 10 22 40",
        "   :class: pd-ilc-keys",
        "",
        "   * - key",
        "     - type",
        "     - unit",
        "     - default",
        "     - what it sets",
    ]
    for name, key in keys.items():
        lines += [
            f"   * - ``{name}``",
            f"     - {type_text(key.types)}",
            f"     - {_cell(key.unit)}",
            f"     - {default_text(key)}",
            f"     - {_cell(key.description)}",
        ]
    return "\n".join(lines) + "\n"


def tables(kind: str) -> tuple[Any, ...]:
    """The tables of a kind of file, ``"experiment"`` or ``"sweep"``."""
    from pd_ilc.config import layout

    found = {"experiment": layout.EXPERIMENT_TABLES, "sweep": layout.SWEEP_TABLES}
    if kind not in found:
        raise ValueError(f"pd-ilc-file-keys takes experiment or sweep, got {kind!r}")
    return found[kind]


def _title(kind: str, name: str) -> str:
    return name or ("Top level" if kind == "experiment" else "Top level of a sweep file")


class FileKeys(SphinxDirective):
    """``.. pd-ilc-file-keys:: experiment|sweep``: every table of the file, a section each."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        """The sections' nodes."""
        kind = self.arguments[0]
        # The page's text is the code's: read it again when a reader or this file changes.
        for path in [Path(__file__), *sorted(CONFIG.rglob("*.py"))]:
            self.env.note_dependency(str(path))
        out: list[nodes.Node] = []
        for table in tables(kind):
            title = _title(kind, table.name)
            slug = re.sub(r"[^a-z0-9]+", "-", f"{kind} {title}".lower()).strip("-")
            section = nodes.section(ids=[slug], names=[f"{kind} {title}"])
            section += nodes.title(text=title)
            summary = table.summary[0].upper() + table.summary[1:] + "."
            section += self.parse_text_to_nodes(_cell(summary))
            section += self.parse_text_to_nodes(render_table(table.keys))
            out.append(section)
        return out


def setup(app: Any) -> dict[str, Any]:
    """Sphinx extension entry point."""
    app.add_directive("pd-ilc-file-keys", FileKeys)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
