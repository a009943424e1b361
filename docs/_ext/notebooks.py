"""Where the tutorials live and how they are executed: shared by the docs build (docs/conf.py) and the tests.

The tests execute each tutorial with nbclient and store the executed notebook in :data:`CACHE`, the
jupyter-cache that myst-nb reads in ``nb_execution_mode = "cache"``: the build then renders the
outputs the tests produced and executes only a notebook whose code changed since.
"""

from __future__ import annotations

from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
TUTORIALS = DOCS / "tutorials"
CACHE = DOCS / "_build" / ".jupyter_cache"
# A tutorial is meant to run in well under a minute at its small N; one cell that takes longer than this is
# a tutorial that grew, not a slow machine (the slowest, the atlas cell with its LocalCluster, takes 25-32 s on 2
# cores busy with other work).
CELL_TIMEOUT = 60


def tutorial_paths() -> list[Path]:
    """The tutorial notebooks (MyST markdown with a jupytext header), in name order."""
    return sorted(p for p in TUTORIALS.glob("*.md") if p.name != "index.md")
