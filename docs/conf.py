"""Sphinx configuration of pd-ilc's documentation (``sphinx-build -W -b html docs OUT``).

Everything is built offline: no intersphinx, no link checks, math drawn by matplotlib,
the tutorials executed by myst-nb (with a cache under ``docs/_build``). The API reference,
the CLI reference, the keys of experiment and sweep files and the benchmark tables are
generated from the code and the JSON files on every build (``docs/_ext``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
# The checkout's pd_ilc, here and in the kernels that execute the tutorials, even when
# another copy is installed: the pages describe the code they are built from.
sys.path.insert(0, str(HERE.parent))
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(HERE.parent), *filter(None, [os.environ.get("PYTHONPATH")])]
)

os.environ.setdefault("PD_ILC_PROGRESS", "none")  # no progress lines in executed cells

import pd_ilc  # noqa: E402

project = "pd-ilc"
author = "pd-ilc contributors"
copyright = "pd-ilc contributors"
release = pd_ilc.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "myst_nb",
    "api_pages",
    "cli_page",
    "docstring_text",
    "file_keys",
    "mathtext_svg",
    "notebook_pages",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "**.ipynb_checkpoints"]
nitpicky = False
# Docstrings name attributes and modules by their short names (:attr:`nv`, :mod:`.sweep`);
# where several objects share a name Sphinx links the first it finds and says so.
suppress_warnings = ["ref.python"]

# -- autodoc / napoleon: the Google docstrings --------------------------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_class_signature = "separated"
autodoc_default_options = {"show-inheritance": True}
autodoc_preserve_defaults = True
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_attr_annotations = True
# "Attributes:" sections as fields of their class: the attributes that are also properties
# or dataclass fields with their own docstring are then described once.
napoleon_use_ivar = True

# -- MyST and myst-nb ---------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "cache"
nb_execution_cache_path = str(HERE / "_build" / ".jupyter_cache")
nb_execution_timeout = 120  # [s] per cell; the whole of each page is held to 30 s below
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
nb_render_markdown_format = "myst"  # Markdown outputs (the benchmark tables) as MyST
nb_output_stderr = "remove-warn"
pd_ilc_max_page_runtime = 30.0  # [s] per executed page (notebook_pages)

# -- HTML -----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"pd-ilc {release}"
html_static_path = ["_static"]
html_css_files = ["pd_ilc.css"]
html_math_renderer = "mathtext_svg"
html_show_sourcelink = False
html_theme_options = {"navigation_with_keys": True}
smartquotes = False  # "--out" stays two hyphens, quotes stay straight
