"""Docstrings read as the plain text they are written in.

pd-ilc's docstrings write absolute values and norms as ``|e|`` and ``|q - qd|``, which
reStructuredText would take for substitution references; this hook escapes every ``|``
outside inline literals before napoleon and docutils see the docstring.
"""

from __future__ import annotations

import re
from typing import Any

# inline literals (``x``) and interpreted text (`x`, :role:`x`) are left as written
_LITERAL = re.compile(r"(``.+?``|(?::[\w:.+-]+:)?`[^`]+`_{0,2})")


def escape_bars(line: str) -> str:
    r"""``line`` with each ``|`` outside literals escaped (``\\|``)."""
    parts = _LITERAL.split(line)
    return "".join(
        part if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", part) for i, part in enumerate(parts)
    )


def _process(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = [escape_bars(line) for line in lines]


def setup(app: Any) -> dict[str, Any]:
    """Sphinx extension entry point."""
    app.connect("autodoc-process-docstring", _process, priority=100)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
