"""Entry point of ``hmfreduced derive``: regenerate (or check) the SymPy-generated code and report.

The derivations live in ``derivations/`` at the repository root, next to ``hmfreduced/``; they are not
part of the installed package. :func:`run` imports them from there, so it works from a source checkout
or an editable install, and explains what to do otherwise.

The same can be done without the package: ``python3 -m derivations.generate [--check]`` from the
repository root.

A fresh regeneration takes about half a minute, so a successful check or regeneration leaves a
*stamp* beside the generated files (``hmfreduced/_generated/stamp.json``): hashes of
``derivations/*.py``, of the generated files, and the SymPy version. :func:`is_current` answers from
the stamp alone; the main job uses it to skip the check when nothing it depends on changed. The test
suite always runs the full regenerate-and-diff check.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import json
import sys
from pathlib import Path

from ._io import atomic_write_text

__all__ = ["run", "find_derivations", "DerivationsNotFound", "stamp", "is_current", "STAMP"]

# relative to the repository root
STAMP = Path("hmfreduced") / "_generated" / "stamp.json"
_GENERATED = (Path("hmfreduced") / "_generated", Path("derivations") / "REPORT.md")


class DerivationsNotFound(RuntimeError):
    """The ``derivations/`` folder is not next to the ``hmfreduced`` package (e.g. a non-editable install)."""


def find_derivations() -> Path:
    """The repository root holding ``derivations/generate.py``.

    Returns
    -------
    Path
        Raises :class:`DerivationsNotFound` when the package is not in a source checkout.
    """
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


def _digest(files, root: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def stamp(root: Path | None = None) -> dict:
    """What the generated files depend on and what they are.

    Parameters
    ----------
    root : path, optional
        The repository root (default: :func:`find_derivations`).

    Returns
    -------
    dict
        Hashes of ``derivations/*.py`` and of the generated files (``hmfreduced/_generated/*.py``,
        ``derivations/REPORT.md``), and the SymPy version.
    """
    root = find_derivations() if root is None else Path(root)
    gen = []
    for rel in _GENERATED:
        p = root / rel
        gen += sorted(p.glob("*.py")) if p.is_dir() else ([p] if p.exists() else [])
    return {"derivations": _digest((root / "derivations").rglob("*.py"), root), "generated": _digest(gen, root),
            "sympy": importlib.metadata.version("sympy")}


def is_current(root: Path | None = None) -> bool:
    """Whether the generated files are current without regenerating them.

    Parameters
    ----------
    root : path, optional

    Returns
    -------
    bool
        True if the stamp left by the last successful check or regeneration matches :func:`stamp` now.
    """
    root = find_derivations() if root is None else Path(root)
    try:
        saved = json.loads((root / STAMP).read_text())
    except (OSError, ValueError):
        return False
    return saved == stamp(root)


def _write_stamp(root: Path) -> None:
    atomic_write_text(root / STAMP, json.dumps(stamp(root), indent=1, sort_keys=True) + "\n")


def run(outdir: str | Path | None = None, check: bool = False) -> int:
    """Regenerate ``hmfreduced/_generated/`` and ``derivations/REPORT.md``; return an exit code.

    Parameters
    ----------
    outdir : path, optional
        Root of the tree to write (or, with ``check``, to compare against); default: the repository.
    check : bool
        If true, regenerate into a temporary folder and compare: 0 if the files are current, 1 (after
        printing a unified diff on stdout) if they differ. Nothing is written.

    Returns
    -------
    int
        0 done (or current), 1 (check) the files differ, 2 (a message on stderr) the derivations are not available.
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
    rc = int(gen.main(argv))
    if rc == 0 and (outdir is None or Path(outdir).resolve() == root):
        _write_stamp(root)
    return rc
