"""Sphinx configuration of balancectl's documentation (``make docs``; warnings are errors)."""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

import balancectl  # noqa: E402

project = "balancectl"
author = "the balancectl developers"
copyright = "2026, the balancectl developers"  # noqa: A001
release = version = balancectl.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "balancectl_docs",  # docs/_ext: the generated reference pages
]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "_generated/*.md", "Thumbs.db", ".DS_Store"]
html_theme = "furo"
html_title = f"balancectl {release}"
autodoc_member_order = "bysource"
autodoc_typehints = "description"
nitpicky = False
