"""Sphinx configuration of the granmix documentation: the docs pages and the API reference.

Built by ``make docs`` (warnings are errors). The API pages are generated from the
docstrings (numpy style, read by numpydoc) into ``docs/api/`` on every build; nothing is
executed but the imports of the modules.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import granmix

# The API pages are made anew on every build, so that a module removed or renamed
# leaves no page behind.
shutil.rmtree(Path(__file__).resolve().parent / "api", ignore_errors=True)

project = "granmix"
author = "the granmix authors"
copyright = "the granmix authors, GPL-3.0-or-later"
version = release = granmix.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# The accuracy study's tables (docs/accuracy/*.md, written by `granmix accuracy report`)
# are data shown by docs/accuracy.md, not pages.
exclude_patterns = ["_build", "accuracy/*.md", "accuracy/**/*.md"]

# API reference: one page per module, generated (docs/api/ is not kept in git).
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# Markdown pages (MyST): headings get anchors so pages can link to sections.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

html_theme = "alabaster"
html_title = f"granmix {release}"
html_static_path: list[str] = []
