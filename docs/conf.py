"""Sphinx configuration of the hmfreduced documentation (``make docs``: ``docs/_build/html``).

The site is built with warnings as errors by the test command (Makefile ``test``), so a docstring that
does not render, a broken cross-reference between pages or a tutorial that fails to run stops CI.
Tutorials are MyST notebooks kept as text (``docs/tutorials/*.md``, jupytext's MyST format); the test
suite executes them (``tests/test_tutorials.py``) into the same jupyter-cache this build reads, so a
notebook the tests ran is not executed twice.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))          # the package of this checkout, also without an installation

import sphinx.ext.autosummary  # noqa: E402
from notebooks import CACHE, CELL_TIMEOUT  # noqa: E402

import hmfreduced  # noqa: E402

project = "hmfreduced"
author = "the hmfreduced developers"
copyright = "the hmfreduced developers (MIT licence)"
release = hmfreduced.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
    "sphinxarg.ext",
    "paper_equations",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "_templates", "_ext", "atlas/*.nc", "**.ipynb_checkpoints"]
templates_path = ["_templates"]

# --- API reference: one page per public module (autosummary; docs/api/index.rst lists them by layer)
autosummary_generate = True
autosummary_imported_members = False
autosummary_ignore_module_all = False    # a module page lists what its __all__ exports
autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"                 # the numpydoc sections say the types; signatures stay readable
numpydoc_show_class_members = False         # members are documented by autodoc, once
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# The summary tables end a docstring's first sentence at its first period: "The named force terms of Eqs." The
# docstrings cite "Eqs. (4)/(5)", "Sect. III", "Fig. 3"; autosummary's own list of abbreviations (no option sets
# it) gets these too. Cosmetic: if a Sphinx release renames the list, summaries are cut again, nothing fails.
_CITATION_ABBREVIATIONS = ("Eq.", "Eqs.", "Sect.", "Fig.", "Figs.")
if hasattr(sphinx.ext.autosummary, "WELL_KNOWN_ABBREVIATIONS"):
    sphinx.ext.autosummary.WELL_KNOWN_ABBREVIATIONS += _CITATION_ABBREVIATIONS

# A module constant whose repr is longer than this is shown without its value (the CASES table, the record's
# SCALARS: a screenful each); the docstring says what it holds.
MAX_VALUE_REPR = 160


def _long_values() -> list[str]:
    """Full names of the ``__all__`` data to show without a value: a long repr, or one naming this machine's files."""
    names = []
    for path in sorted((DOCS.parent / "hmfreduced").rglob("*.py")):
        parts = list(path.relative_to(DOCS.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if any(p.startswith("_") for p in parts[1:]):
            continue
        module = importlib.import_module(".".join(parts))
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name, None)
            if not callable(obj) and not inspect.ismodule(obj):
                text = repr(obj)
                if len(text) > MAX_VALUE_REPR or "<module" in text or isinstance(obj, os.PathLike):
                    names.append(f"{module.__name__}.{name}")
    return names


autosummary_context = {"long_values": _long_values()}

# --- MyST and the notebooks
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
nb_execution_mode = "cache"
nb_execution_cache_path = str(CACHE)
nb_execution_timeout = CELL_TIMEOUT
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_execution_in_temp = True
nb_merge_streams = True

# The docstrings write ASCII equations with primes (theta_1''): no typographic quotes.
smartquotes = False
# Literal blocks of docstrings are those equations, not code: no syntax colouring (code fences name their language).
highlight_language = "text"

# --- HTML
html_theme = "pydata_sphinx_theme"
html_title = f"hmfreduced {release}"
html_theme_options = {"navigation_depth": 3, "show_toc_level": 2}
html_static_path: list[str] = []


def _drop_type_docstrings(app, what, name, obj, options, lines):
    """A constant without a doc comment has no docstring of its own: autodoc would show its type's (tuple's, float's)."""
    if what in ("data", "attribute") and lines:
        own = "\n".join(lines).strip()
        inherited = type(obj).__doc__
        if isinstance(inherited, str) and own == inspect.cleandoc(inherited):
            lines.clear()


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _equation_blocks(app, what, name, obj, options, lines):
    """The package's docstrings set equations as an indented block after a paragraph ending in a colon, one
    equation a line (hmfreduced.model.reduced); reStructuredText would join the lines of such a block quote into
    one. The colon is doubled, so that the block is shown as written, line by line."""
    for i in range(len(lines) - 2):
        line = lines[i].rstrip()
        if (line.endswith(":") and not line.endswith("::") and not lines[i + 1].strip() and lines[i + 2].strip()
                and _indent(lines[i + 2]) > _indent(line)):
            lines[i] = line + ":"


def setup(app):
    # before numpydoc (priority 500) rewrites the lines
    app.connect("autodoc-process-docstring", _drop_type_docstrings, priority=100)
    app.connect("autodoc-process-docstring", _equation_blocks, priority=100)
