r"""Math without a network: each formula drawn by matplotlib's mathtext as inline SVG.

Sphinx's default math renderer loads MathJax from a CDN when the page is viewed, so pages
opened offline (or in the CI's browser check, which cuts the network) would show raw TeX.
mathtext knows a subset of TeX (sub/superscripts, fractions, Greek, norms, accents; no
matrices or environments): formulas in these pages keep to it, one line per equation.
A block with several lines (``\\`` or newlines) is drawn line by line.
"""

from __future__ import annotations

import functools
import hashlib
import io
import re
from typing import Any

from docutils import nodes
from sphinx.util import logging

LOG = logging.getLogger(__name__)

FONT_SIZE = 12.0  # [pt]


@functools.cache
def svg(tex: str, fontsize: float = FONT_SIZE) -> str:
    """The SVG markup of one formula (mathtext, glyphs as paths: no font needed)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import mathtext
    from matplotlib.font_manager import FontProperties

    with matplotlib.rc_context({"svg.fonttype": "path", "mathtext.fontset": "cm"}):
        buf = io.BytesIO()
        mathtext.math_to_image(
            f"${tex}$", buf, prop=FontProperties(size=fontsize), format="svg", color="black"
        )
    text = buf.getvalue().decode("utf-8")
    text = text[text.index("<svg") :]  # drop the XML prolog and doctype
    text = re.sub(r"<metadata>.*?</metadata>", "", text, flags=re.S)
    # a unique prefix for the glyph ids, so that two formulas on a page do not clash
    key = "m" + hashlib.sha1(f"{tex}@{fontsize}".encode()).hexdigest()[:10]
    text = re.sub(r'id="([^"]+)"', lambda m: f'id="{key}-{m.group(1)}"', text)
    text = re.sub(r'href="#([^"]+)"', lambda m: f'href="#{key}-{m.group(1)}"', text)
    return text


def _lines(tex: str) -> list[str]:
    parts = re.split(r"\\\\|\n", tex)
    return [p.strip() for p in parts if p.strip()]


def _drawn(tex: str, node: nodes.Node, fontsize: float = FONT_SIZE) -> str:
    """The formula's SVG, or (with a warning naming it) its TeX when mathtext cannot read it."""
    try:
        return svg(tex, fontsize)
    except ValueError as exc:
        LOG.warning(
            "mathtext cannot draw %r (%s); keep to its subset of TeX",
            tex,
            str(exc).strip().splitlines()[-1],
            location=node,
        )
        return f"<code>{_escape(tex)}</code>"


def _inline(self: Any, node: nodes.Node) -> None:
    tex = " ".join(node.astext().split())  # a formula may be wrapped over lines
    self.body.append(
        f'<span class="math mathtext" role="math" aria-label="{_escape(tex)}">'
        f"{_drawn(tex, node)}</span>"
    )
    raise nodes.SkipNode


def _block(self: Any, node: nodes.Node) -> None:
    tex = node.astext()
    self.body.append(f'<div class="math mathtext-block" aria-label="{_escape(tex)}">')
    if node.get("number"):
        self.body.append(f'<span class="eqno">({node["number"]})</span>')
    for line in _lines(tex):
        self.body.append(f'<p class="mathtext-line">{_drawn(line, node, FONT_SIZE * 1.15)}</p>')
    self.body.append("</div>")
    raise nodes.SkipNode


def _escape(tex: str) -> str:
    return tex.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")


def setup(app: Any) -> dict[str, Any]:
    """Register the renderer; ``html_math_renderer = "mathtext_svg"`` selects it."""
    app.add_html_math_renderer("mathtext_svg", (_inline, None), (_block, None))
    return {"parallel_read_safe": True, "parallel_write_safe": True}
