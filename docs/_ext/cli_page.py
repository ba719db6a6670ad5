"""The command-line reference, generated from ``pd_ilc.cli.main.build_parser()``.

``.. pd-ilc-cli::`` renders, for the top-level parser and each subcommand, its usage, its
description and a table of its arguments (names, metavar, default, choices, help), so the
page follows the parser without edits.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

CLI = Path(__file__).resolve().parents[2] / "pd_ilc" / "cli"


def _escape(text: str) -> str:
    """Help text as reStructuredText: `quoted` parts as literals, the rest taken literally."""
    parts = re.split(r"`([^`]+)`", " ".join(str(text).split()))
    return "".join(
        f"``{part}``" if i % 2 else re.sub(r"([|*`_\\\\])", r"\\\1", part)
        for i, part in enumerate(parts)
    )


def _subcommands(
    parser: argparse.ArgumentParser,
) -> list[tuple[str, str, argparse.ArgumentParser]]:
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                found.append((name, helps.get(name, ""), sub))
    return found


def _argument_rows(parser: argparse.ArgumentParser) -> list[tuple[str, str]]:
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            names = ", ".join(action.option_strings)
            if action.nargs != 0:
                names += f" {action.metavar or action.dest.upper()}"
        else:
            names = str(action.metavar or action.dest)
        text = _escape(action.help or "") if action.help != argparse.SUPPRESS else ""
        extra = []
        if action.choices is not None:
            extra.append("one of " + ", ".join(f"``{c}``" for c in action.choices))
        if (
            action.option_strings
            and action.nargs != 0
            and action.default not in (None, argparse.SUPPRESS)
            and "default" not in (action.help or "")
        ):
            extra.append(f"default ``{action.default}``")
        if action.required and action.option_strings:
            extra.append("required")
        if extra:
            text = (text + " (" if text else "(") + "; ".join(extra) + ")"
        rows.append((names, text))
    return rows


def render(parser: argparse.ArgumentParser, prog: str) -> str:
    """The reStructuredText of a parser's section body (usage, description, arguments)."""
    lines = ["::", ""]
    lines += ["   " + line for line in parser.format_usage().strip().splitlines()]
    lines += [""]
    if parser.description:
        lines += [_escape(parser.description), ""]
    rows = _argument_rows(parser)
    if rows:
        lines += [".. list-table::", "   :header-rows: 1", "   :widths: 35 65", ""]
        lines += ["   * - argument", "     - meaning"]
        for names, text in rows:
            lines += [f"   * - ``{names}``", f"     - {text or '-'}"]
        lines += [""]
    return "\n".join(lines)


class CliReference(SphinxDirective):
    """``.. pd-ilc-cli::``: every subcommand of ``pd-ilc``, a section each."""

    def run(self) -> list[nodes.Node]:
        """The sections' nodes."""
        from pd_ilc.cli.main import build_parser

        # The page's text is the parser's: read it again when a command changes.
        for path in sorted(CLI.glob("*.py")):
            self.env.note_dependency(str(path))

        parser = build_parser()
        out: list[nodes.Node] = list(self.parse_text_to_nodes(render(parser, "pd-ilc")))
        for name, summary, sub in _subcommands(parser):
            section = nodes.section(ids=[f"pd-ilc-{name}"], names=[f"pd-ilc {name}"])
            section += nodes.title(text=f"pd-ilc {name}")
            if summary:
                section += self.parse_text_to_nodes(
                    _escape(summary[0].upper() + summary[1:]) + "."
                )
            section += self.parse_text_to_nodes(render(sub, f"pd-ilc {name}"))
            out.append(section)
        return out


def setup(app: Any) -> dict[str, Any]:
    """Sphinx extension entry point."""
    app.add_directive("pd-ilc-cli", CliReference)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
