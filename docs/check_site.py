"""Open the built site in headless Chromium and check that its pages show their content.

Run after ``sphinx-build ... docs docs/_build/html`` (``.ci/run`` does)::

    python docs/check_site.py [docs/_build/html]

It loads the index, one tutorial, the keys of the files and an explanation from ``file://``
with the network cut (every request that is not for a file of the site is recorded and
aborted), and checks that each page shows its title and text, that the tutorial shows its
executed outputs and a figure drawn at build time, that the generated tables of keys are
there, that the formulas of the explanation are drawn, and that no page logs a
JavaScript error or asks for anything outside the site. Debian's Chromium, through
playwright, never a browser download (the flags are ``tests/_chromium.py``'s, shared with
the viewer tests). Exits 1 with what is missing.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

# One list of the flags, shared with the viewer tests (tests/_chromium.py, no pytest needed).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _chromium import CHROMIUM, CHROMIUM_ARGS


@dataclass(frozen=True)
class PageCheck:
    """A page of the site and what it must show."""

    path: str
    title: str
    texts: tuple[str, ...]
    images: int = 0  # at least this many images (figures) loaded
    formulas: int = 0  # at least this many formulas drawn


CHECKS = (
    PageCheck(
        "index.html",
        "pd-ilc",
        ("iterative learning control", "Getting started", "Tutorials", "Reference"),
        images=1,
    ),
    PageCheck(
        "tutorials/paper_case.html",
        "The paper's case",
        ("Table 1", "gain switching", "max |e| per trial", "switched"),
        images=2,
    ),
    PageCheck(
        "reference/file_keys.html",
        "Experiment and sweep files: every key",
        ("[run]", "torque_limit", "N m", "[[case]]", "Top level of a sweep file", "max_points"),
    ),
    PageCheck(
        "explanation/law.html",
        "The learning law and its conditions",
        ("The plant", "eq10", "proof"),
        formulas=5,
    ),
)


def check(site: Path) -> list[str]:
    """What is missing from the site's pages (empty when everything is there)."""
    from playwright.sync_api import sync_playwright

    problems: list[str] = []
    root = site.resolve()
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS
        )
        try:
            for item in CHECKS:
                problems += _check_page(browser, root, item)
        finally:
            browser.close()
    return problems


def _check_page(browser, root: Path, item: PageCheck) -> list[str]:
    path = root / item.path
    if not path.is_file():
        return [f"{item.path}: not built"]
    context = browser.new_context(viewport={"width": 1200, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    foreign: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    site_prefix = root.as_uri() + "/"

    def route(r):
        url = r.request.url
        if url.startswith(site_prefix) or url.startswith(("data:", "about:")):
            r.continue_()
        else:
            foreign.append(url)
            r.abort()

    page.route("**/*", route)
    problems = []
    try:
        page.goto(path.as_uri(), wait_until="load")
        heading = page.locator("h1").first.inner_text().replace("¶", "").strip()
        if heading != item.title:
            problems.append(f"{item.path}: title {heading!r}, expected {item.title!r}")
        body = page.locator("article").first.inner_text()
        problems += [f"{item.path}: no {t!r} on the page" for t in item.texts if t not in body]
        loaded = page.evaluate(
            "Array.from(document.querySelectorAll('article img'))"
            ".filter(i => i.complete && i.naturalWidth > 0).length"
        )
        if loaded < item.images:
            problems.append(f"{item.path}: {loaded} images shown, expected >= {item.images}")
        drawn = page.locator("article .mathtext svg, article .mathtext-block svg").count()
        if drawn < item.formulas:
            problems.append(f"{item.path}: {drawn} formulas drawn, expected >= {item.formulas}")
    finally:
        context.close()
    problems += [f"{item.path}: console error {e!r}" for e in errors]
    problems += [f"{item.path}: asked the network for {u}" for u in foreign]
    return problems


def main(argv: list[str] | None = None) -> int:
    """Check the site in ``argv[0]`` (default ``docs/_build/html``); print what is wrong."""
    args = sys.argv[1:] if argv is None else argv
    site = Path(args[0] if args else Path(__file__).resolve().parent / "_build" / "html")
    if not CHROMIUM.exists():
        print(f"check_site: Debian chromium is missing at {CHROMIUM}: apt-get install chromium")
        return 1
    problems = check(site)
    for problem in problems:
        print(f"check_site: {problem}")
    if problems:
        return 1
    print(f"check_site: {len(CHECKS)} pages of {site} show their content")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
