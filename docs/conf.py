"""Sphinx configuration of the armfuzzy documentation (``python -m sphinx -W docs DIR``).

Sphinx with myst-parser (the pages are Markdown), numpydoc (the docstrings are numpy style)
and the PyData theme: the tools numpy, scipy and pandas document themselves with.
"""

from __future__ import annotations

import armfuzzy

project = "armfuzzy"
author = "armfuzzy developers"
copyright = "armfuzzy developers"
release = armfuzzy.__version__
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "undoc-members": False}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry types and units
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()

html_theme = "pydata_sphinx_theme"
html_title = f"armfuzzy {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
}
html_static_path: list[str] = []


def _escape_bars(app, what, name, obj, options, lines) -> None:
    """Docstrings write absolute values as |x| (readable in ``help()``); reStructuredText reads
    |x| as a substitution. Outside grid-table rows, each bar becomes U+2223 (∣), one character
    for one, so the columns of a simple table stay aligned."""
    for i, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("|", "+")):
            lines[i] = line.replace("|", "\u2223")


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _escape_bars)
