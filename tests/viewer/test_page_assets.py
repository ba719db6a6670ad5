"""The page's style and script are package data, embedded in every page as they are."""

from __future__ import annotations

from pathlib import Path

import pytest

import pd_ilc.viewer
from pd_ilc.viewer import learning_page
from pd_ilc.viewer._page_assets import page_asset

ASSETS = Path(pd_ilc.viewer.__file__).parent / "assets"


def test_the_page_embeds_the_files_verbatim(paper_history):
    text, _ = learning_page(paper_history)
    for name, element in (("page.css", "style"), ("page.js", "script")):
        content = (ASSETS / name).read_text(encoding="utf-8")
        assert content.strip() and page_asset(name) == content
        assert text.count(f"<{element}>\n{content}</{element}>") == 1, name
    assert "window.pdIlc = state;" in page_asset("page.js")


def test_an_unknown_asset_is_not_found():
    with pytest.raises(FileNotFoundError, match=r"page\.html"):
        page_asset("page.html")
