"""The notebooks of ``notebooks/`` as pages, and a time limit on every executed page.

The notebooks stay where the tests execute them (``tests/test_notebooks.py``); each build
copies them into ``docs/notebooks/`` (generated, ignored by git), rewriting a copy only
when its notebook changed so that myst-nb's cache and Sphinx's incremental build keep it.

Every page myst-nb executes (the notebooks and the tutorials) must run in at most
``pd_ilc_max_page_runtime`` seconds: a slower page is a warning, which ``-W`` turns into a
failed build. myst-nb's cache keeps the time of the run that filled it.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from sphinx.util import logging

LOG = logging.getLogger(__name__)
ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "notebooks"
TARGET = Path(__file__).resolve().parents[1] / "notebooks"


def copy_notebooks(source: Path = SOURCE, target: Path = TARGET) -> list[Path]:
    """Copy every ``*.ipynb`` of ``source`` into ``target``; remove copies of deleted ones."""
    target.mkdir(parents=True, exist_ok=True)
    copies = []
    for notebook in sorted(source.glob("*.ipynb")):
        copy = target / notebook.name
        if not copy.exists() or copy.read_bytes() != notebook.read_bytes():
            shutil.copyfile(notebook, copy)
        copies.append(copy)
    for stale in target.glob("*.ipynb"):
        if not (source / stale.name).exists():
            stale.unlink()
    return copies


def _on_builder_inited(app: Any) -> None:
    copy_notebooks()


def _check_runtimes(app: Any, env: Any) -> None:
    from myst_nb.sphinx_ import NbMetadataCollector

    limit = float(app.config.pd_ilc_max_page_runtime)
    for docname in sorted(env.found_docs):
        data = NbMetadataCollector.get_exec_data(env, docname)
        if not data or data.get("runtime") is None:
            continue
        runtime = float(data["runtime"])
        LOG.info("executed %s in %.1f s", docname, runtime)
        if runtime > limit:
            LOG.warning(
                "%s took %.1f s to execute, over the %.0f s a page may take: shorten its "
                "horizon or its number of trials",
                docname,
                runtime,
                limit,
                location=docname,
            )


def setup(app: Any) -> dict[str, Any]:
    """Sphinx extension entry point."""
    app.add_config_value("pd_ilc_max_page_runtime", 30.0, "env")
    app.connect("builder-inited", _on_builder_inited)
    app.connect("env-check-consistency", _check_runtimes)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
