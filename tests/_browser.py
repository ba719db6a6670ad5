"""Headless Debian Chromium for the viewer tests: one launch, file:// pages, no network."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _chromium import CHROMIUM, CHROMIUM_ARGS


def launch() -> Iterator[Any]:
    """The browser (a fixture body): Debian's Chromium through playwright, never a download."""
    if not CHROMIUM.exists():
        pytest.fail(
            "Debian chromium is missing at /usr/bin/chromium: apt-get install chromium "
            "(.ci/run does it)"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS
        )
        yield browser
        browser.close()


@contextlib.contextmanager
def file_page(browser, path: Path, viewport: dict[str, int]):
    """A file:// page: yields (page, console errors, foreign requests); the network is cut.

    Every request that is not for the file itself (or a data: URL) is recorded and aborted.
    """
    context = browser.new_context(viewport=viewport)
    page = context.new_page()
    errors: list[str] = []
    foreign: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    url = path.resolve().as_uri()

    def route(r):
        if r.request.url == url or r.request.url.startswith("data:"):
            r.continue_()
        else:
            foreign.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(url, wait_until="load")
    try:
        yield page, errors, foreign
    finally:
        context.close()


def screenshot(page) -> np.ndarray:
    """The page as an (height, width, 3) int16 RGB array (differences do not wrap)."""
    from PIL import Image

    png = page.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
