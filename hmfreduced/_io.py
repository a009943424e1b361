"""Atomic writes (files and folders) and JSON conversion: the one place where the package writes results.

Also the package's one progress bar (:func:`progress_bar`: ``tqdm.auto``, a widget in a notebook, a bar on a
terminal, nothing when stderr is a file or a pipe) and its netCDF writer (:func:`write_netcdf`, compressed).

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
import sys
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np

__all__ = ["atomic_write", "atomic_write_text", "atomic_dir", "json_default", "OutputError", "check_output_path", "write_or_keep",
           "available_memory", "require_memory", "format_bytes", "finite_tree", "netcdf_bytes", "write_netcdf",
           "NETCDF_GZIP_LEVEL", "progress_bar"]

#: gzip level of the numeric variables of every netCDF-4 file the package writes (with the shuffle filter). Measured
#: on a trajectory of 10001 samples x 100 oscillators (simulate --case fig3A --every 0.05): 16.3 MB uncompressed,
#: 12.9 MB at level 4 in 0.8 s, 12.8 MB at level 9 in 3.7 s, 15.3 MB at level 4 without shuffle. The float64 phases'
#: low mantissa bits are noise, so lossless compression gains ~20 % on trajectories (far more on sweeps and atlases).
NETCDF_GZIP_LEVEL = 4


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


def netcdf_bytes(ds) -> bytes:
    """An ``xarray.Dataset`` as netCDF-4 bytes (h5netcdf), every numeric array compressed (shuffle + gzip).

    Parameters
    ----------
    ds : xarray.Dataset

    Returns
    -------
    bytes
    """
    enc = {k: {"compression": "gzip", "compression_opts": NETCDF_GZIP_LEVEL, "shuffle": True}
           for k, v in ds.variables.items() if v.dtype.kind in "fiu" and v.ndim and v.size}
    return bytes(ds.to_netcdf(engine="h5netcdf", encoding=enc))


def write_netcdf(ds, path: str | os.PathLike) -> None:
    """Write ``ds`` to ``path`` as a compressed netCDF-4 file (:func:`netcdf_bytes`), atomically.

    Parameters
    ----------
    ds : xarray.Dataset
    path : path
    """
    data = netcdf_bytes(ds)
    atomic_write(path, lambda fh: fh.write(data))


class _NoBar:
    """What :func:`progress_bar` gives where no bar is shown: every call does nothing."""

    disable = True

    def update(self, n: float = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: float, *, desc: str, unit: str, **kwargs):
    """The package's progress bar: ``tqdm.auto`` on stderr.

    In a Jupyter notebook it is a widget (tqdm.notebook, which shows it although the kernel's stderr is no
    terminal); elsewhere a text bar when stderr is a terminal, and nothing when it is a file or a pipe (a log, a
    batch job), as tqdm decides with ``disable=None``. Where nothing is shown no tqdm is made at all: every tqdm
    makes a multiprocessing lock (a semaphore, reported as leaked when a command is interrupted) and a monitor
    thread. Callers decide whether progress is wanted at all (``RunOptions.progress``). A notebook kernel without
    ipywidgets shows no bar.

    Parameters
    ----------
    total : float
        The bar's total (``update(n)`` advances it).
    desc, unit : str
        Its label and unit.
    **kwargs
        Passed to ``tqdm`` (``bar_format``, ``leave``, ...).

    Returns
    -------
    tqdm.auto.tqdm or a bar that does nothing
        Either has ``update(n)``, ``close()`` and ``disable``.
    """
    from tqdm import TqdmWarning

    with warnings.catch_warnings():
        # in a kernel without ipywidgets tqdm.auto warns and falls back to the text bar, which is then not shown
        # (the kernel's stderr is no terminal): no bar, and no warning in the reader's notebook
        warnings.simplefilter("ignore", TqdmWarning)
        from tqdm.auto import tqdm  # tqdm.auto picks the notebook widget when imported in a kernel
    from tqdm.notebook import tqdm as notebook

    if not (issubclass(tqdm, notebook) or sys.stderr.isatty()):
        return _NoBar()
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=None, **kwargs)
