"""Entry point of ``hmfreduced derive``: regenerate (or check) the SymPy-generated code and report.

The derivations live in ``derivations/`` at the repository root, next to ``hmfreduced/``; they are not
part of the installed package. :func:`run` imports them from there, so it works from a source checkout
or an editable install, and explains what to do otherwise.

The same can be done without the package: ``python3 -m derivations.generate [--check]`` from the
repository root.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

__all__ = ["run", "find_derivations", "DerivationsNotFound"]


class DerivationsNotFound(RuntimeError):
    """The ``derivations/`` folder is not next to the ``hmfreduced`` package (e.g. a non-editable install)."""


def find_derivations() -> Path:
    """The repository root holding ``derivations/generate.py``; raises :class:`DerivationsNotFound`."""
    root = Path(__file__).resolve().parent.parent
    if not (root / "derivations" / "generate.py").is_file():
        raise DerivationsNotFound(
            f"the SymPy derivations were not found at {root / 'derivations'}: they are part of the source "
            "repository, not of the installed package. Run this from a checkout (pip install -e .) or run "
            "`python3 -m derivations.generate` in the repository root.")
    return root


def _generate_module(root: Path):
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    mod = importlib.import_module("derivations.generate")
    if Path(mod.__file__).resolve().parent.parent != root:
        raise DerivationsNotFound(f"a different 'derivations' package is importable ({mod.__file__}); "
                                  f"expected the one in {root}")
    return mod


def run(outdir: str | Path | None = None, check: bool = False) -> int:
    """Regenerate ``hmfreduced/_generated/`` and ``derivations/REPORT.md``; return an exit code.

    Parameters
    ----------
    outdir : path, optional
        Root of the tree to write (or, with ``check``, to compare against); default: the repository.
    check : bool
        If true, regenerate into a temporary folder and compare: 0 if the files are current, 1 (after
        printing a unified diff on stdout) if they differ. Nothing is written.

    Returns 2, with a message on stderr, when the derivations are not available.
    """
    try:
        root = find_derivations()
        gen = _generate_module(root)
    except DerivationsNotFound as e:
        print(f"hmfreduced derive: {e}", file=sys.stderr)
        return 2
    argv = ["--check"] if check else []
    if outdir is not None:
        argv += ["--outdir", str(outdir)]
    return int(gen.main(argv))
