"""Atomic writes (files and folders) and JSON conversion: the one place where the package writes results.

Every result file is written by :func:`atomic_write` (a temporary file in the same folder, renamed into place) and
every result folder (a zarr store) by :func:`atomic_dir`, so an interruption or a full disk never leaves a partial
output. Also the guards a command runs *before* its work, so that bad input never costs a computation:
:func:`check_output_path` (the target can be written), :func:`require_memory` (an allocation fits), and
:func:`write_or_keep`, which keeps a result that could not be written where asked in a fallback file.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np

__all__ = ["atomic_write", "atomic_write_text", "atomic_dir", "json_default", "OutputError", "check_output_path", "write_or_keep",
           "available_memory", "require_memory", "format_bytes", "finite_tree"]


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` through ``write(fh)`` on a temporary file in the same folder, then rename it.

    An interruption never leaves a partial file at ``path``: either the old content or the new.

    Parameters
    ----------
    path : path
        The file (its folder is created if missing).
    write : callable
        ``write(fh)`` writes the content to the binary file object ``fh``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes 0600; results get the usual permissions
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """:func:`atomic_write` of a text (UTF-8).

    Parameters
    ----------
    path : path
    text : str
    """
    atomic_write(path, lambda fh: fh.write(text.encode()))


def atomic_dir(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Create the folder ``path`` through ``write(tmp)`` on a temporary sibling, then rename it into place.

    ``write`` receives a path that does not exist yet, in a temporary folder on the same file system, and must
    create it (a zarr store, say). An existing ``path`` (file or folder) is replaced only once the new one is
    complete; an interruption leaves the old one, or nothing, never a partial folder.

    Parameters
    ----------
    path : path
        The folder to create or replace.
    write : callable
        ``write(target)`` creates the folder ``target`` (a :class:`~pathlib.Path`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp"))
    try:
        target = tmp / path.name
        write(target)
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
        os.replace(target, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class OutputError(Exception):
    """A computed result could not be written where asked; the message says where it was kept instead."""


def check_output_path(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a Path if a file can be written there (checked by creating a probe file); else ValueError.

    Refused: a directory, an existing non-regular file (a device such as /dev/full: an atomic write would
    replace it), a parent that is a file, or a folder where no file can be created (read-only, no permission).

    Parameters
    ----------
    path : path
    what : str
        How the message names the output (a command-line flag such as ``"--out"``).

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path} is a directory; give a file name")
    if path.exists() and not path.is_file():
        raise ValueError(f"{what} {path} exists and is not a regular file")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{what} {path}: {parent} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".hmfreduced-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(f"{what} {path} cannot be written ({exc.strerror or exc})") from None
    return path


def _fallback_paths(path: Path):
    name = f"{path.stem}-{os.getpid()}{path.suffix}"
    yield Path(tempfile.gettempdir()) / f"hmfreduced-unsaved-{name}"
    yield Path.cwd() / f"hmfreduced-unsaved-{name}"


def write_or_keep(path: str | os.PathLike, write: Callable[[Path], None], what: str) -> Path:
    """``write(path)``; if that fails with OSError (disk full, removed folder), ``write`` to a fallback file.

    Parameters
    ----------
    path : path
    write : callable
        ``write(p)`` writes the result to the path ``p``.
    what : str
        How the message names the result ("state", "CSV table").

    Returns
    -------
    Path
        ``path``. When only a fallback could be written, raises :class:`OutputError` naming it (the result is
        kept); when none could, :class:`OutputError` says the result is lost and why.
    """
    path = Path(path)
    try:
        write(path)
        return path
    except OSError as exc:
        first = exc
    for alt in _fallback_paths(path):
        if alt.resolve() == path.resolve():
            continue
        try:
            write(alt)
        except OSError:
            continue
        raise OutputError(f"could not write {what} {path} ({_reason(first)}); it was kept in {alt}")
    raise OutputError(f"could not write {what} {path} ({_reason(first)}), nor a copy in "
                      f"{tempfile.gettempdir()} or the current folder: the {what} is lost")


def _reason(exc: OSError) -> str:
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "no space left on the device"
    return exc.strerror or str(exc)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation.

    Returns
    -------
    int or None
        MemAvailable of /proc/meminfo (else the available physical pages), or None if unknown.
    """
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def format_bytes(n: float) -> str:
    """A byte count in binary units.

    Parameters
    ----------
    n : float

    Returns
    -------
    str
        E.g. ``"1.5 GiB"``, ``"512 B"``.
    """
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def require_memory(nbytes: float, what: str) -> None:
    """ValueError (one line, with the estimate) if ``nbytes`` exceed the memory available now.

    Parameters
    ----------
    nbytes : float
    what : str
        What needs the memory (the message's subject).
    """
    avail = available_memory()
    if avail is not None and nbytes > avail:
        raise ValueError(f"{what} needs about {format_bytes(nbytes)} of memory, more than the "
                         f"{format_bytes(avail)} available")


def json_default(o):
    """``json.dumps(default=...)`` for numpy arrays and scalars.

    Parameters
    ----------
    o : object

    Returns
    -------
    list or scalar
        ``o.tolist()`` or ``o.item()``; TypeError for anything else (as json expects).
    """
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


def finite_tree(v):
    """A JSON-ready copy of nested dicts/lists/arrays with every non-finite float as None (JSON has no NaN).

    Parameters
    ----------
    v : object
        Nested dicts, lists, tuples, arrays, numbers; a complex number becomes [real, imag].

    Returns
    -------
    object
        Dicts with string keys, lists, floats (or None), ints, strings.

    Examples
    --------
    >>> finite_tree({"w": np.array([1.0, np.nan])})
    {'w': [1.0, None]}
    """
    if isinstance(v, dict):
        return {str(k): finite_tree(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [finite_tree(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, (complex, np.complexfloating)):
        return [finite_tree(float(v.real)), finite_tree(float(v.imag))]
    if isinstance(v, (float, np.floating)):
        return float(v) if np.isfinite(v) else None
    if isinstance(v, np.generic):
        return v.item()
    return v
