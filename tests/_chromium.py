"""Where Debian's Chromium is and the flags it runs headless with here (one list).

The viewer tests (``tests/_browser.py``) and the check of the built docs
(``docs/check_site.py``) launch it with these; nothing here imports pytest, so the docs
check runs without it. As root, without a GPU and with a closed network: no sandbox,
SwiftShader for WebGL, and no background connections (they would be refused, many at a
time).
"""

from __future__ import annotations

from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
