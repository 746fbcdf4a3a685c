"""Sphinx configuration of vnsim's documentation site.

Built by one command from the repository root (warnings are errors, tutorials executed)::

    python -m sphinx -W -b html docs docs/_build/html

The stack is Sphinx + MyST-NB (docs/index.md says why).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "_ext"))

project = "vnsim"
author = "the vnsim authors"
copyright = "vnsim authors; MIT licence"
try:
    from importlib.metadata import version as _version

    release = _version("vnsim")
except Exception:  # a bare source tree
    release = "0+unknown"
version = release

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "vnsim_docs",
]

# --- sources -------------------------------------------------------------------------------------
exclude_patterns = ["_build", "**/.ipynb_checkpoints", "jupyter_execute", "_ext"]
# .rst first: autosummary writes the API pages it generates in the first suffix (reST templates)
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist", "html_image", "attrs_inline"]
myst_heading_anchors = 4          # links to a page's heading by its slug, as on GitHub
myst_dmath_double_inline = True

# --- notebooks: every tutorial is executed when the site is built --------------------------------
nb_execution_mode = os.environ.get("VNSIM_DOCS_EXECUTE", "cache")
nb_execution_cache_path = str(HERE / "_build" / ".jupyter_cache")
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
nb_render_markdown_format = "myst"  # Markdown outputs (the tables rendered from JSON) with MyST: GFM tables

# --- API reference: numpydoc docstrings read by napoleon -----------------------------------------
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"        # the numpydoc sections say the types
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False

# --- output --------------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"vnsim {release}"
html_static_path = []
html_extra_path = []

# Docstrings that break -W, in files this site does not own: each suppressed narrowly (listed in
# docs/api.md's notes).
nitpick_ignore: list[tuple[str, str]] = []
suppress_warnings: list[str] = []
