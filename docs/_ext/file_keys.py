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
from pathlib import Path
from typing import Any

from docutils import nodes
from file_keys_text import CONFIG, _cell, _title, render_table, tables
from sphinx.util.docutils import SphinxDirective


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
