"""The learning page's own style and script (plain CSS, JavaScript and SVG; no library).

They are package data, ``assets/page.css`` and ``assets/page.js`` beside this module, read
once per process. The script reads the page's JSON (``#pd-ilc-data``, written by
:mod:`.page`): it replays the meshcat commands into ``MeshCat.Viewer``, builds the ghost
from the arm's geometry objects (shared, not copied), then moves the nodes on each
animation frame from the sampled poses, draws the two error plots and keeps
``window.pdIlc`` up to date.
"""

from __future__ import annotations

import functools
from importlib import resources


@functools.cache
def page_asset(name: str) -> str:
    """The text of ``assets/<name>``: ``"page.css"`` (the page's ``<style>``) or ``"page.js"``."""
    return resources.files(__package__).joinpath("assets").joinpath(name).read_text("utf-8")


__all__ = ["page_asset"]
