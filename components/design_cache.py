"""Design results kept between runs, so that a run's start pays neither for scipy.linalg nor for the design.

The observer's and the MPC's set-up discretise the hover model (:func:`components.lti_design.zoh`, a
matrix exponential) and solve a Riccati equation (:func:`components.lti_design.dare`), both through
scipy.linalg, whose import costs about 30 ms on top of the scipy.sparse that OSQP needs anyway (issue 13:
command to first step). Their results depend on nothing but their inputs, so they are stored once in a
small file per input and read back (about 0.1 ms) by later runs: the arrays read are the bytes that the
computation returned, so a run with a warm cache has bit-identical results.

Key of an entry: SHA-256 of the format version, the operation, the code that computes it (the bytes of the
calling module's source file, e.g. ``lti_design.py`` as bundled in the FMU), numpy's version and scipy's
installation (path, size and modification time of its ``__init__.py``, found without importing it) and
every input's dtype, shape, memory layout and bytes. Any change of these is another entry; nothing is ever served stale.

Entries are written to a temporary file in the cache folder and renamed into place, so concurrent runs
never read half an entry (two writers of one key write the same bytes; the last rename wins); an entry
that cannot be read (truncated by a full disk, foreign) is recomputed and rewritten. Reading an entry sets its
modification time (its last use). When a process writes its first new entry, and no process has done so in the
last :data:`PRUNE_INTERVAL_S` (a stamp file, ``.pruned``), entries unused for :data:`MAX_AGE_DAYS` are removed, and
so are the least recently used beyond :data:`MAX_ENTRIES`: without that bound, runs with random physical parameters
(a sweep, the tests) had left 183761 entries (736 MB) here, listed in full by every new process's first write.
A folder that cannot be written turns the cache into a plain computation.

The folder is ``$UUV_COSIM_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/uuv-cosim/design``, else
``~/.cache/uuv-cosim/design`` (none when the home folder does not exist); ``UUV_COSIM_DESIGN_CACHE=off`` (or
``0``, ``no``, ``false``, empty) turns it off. A relative folder is one in the working folder (made absolute); a
relative ``$XDG_CACHE_HOME`` is ignored (the XDG base directory specification calls it invalid).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["CACHE_ENV", "MAX_AGE_DAYS", "MAX_ENTRIES", "PRUNE_INTERVAL_S", "cache_root", "memoised"]

CACHE_ENV = "UUV_COSIM_DESIGN_CACHE"
MAX_AGE_DAYS = 30
MAX_ENTRIES = 4096
"""Entries kept, the most recently used (an entry takes one 4 KiB block: 16 MB; listing them costs a pruning
~30 ms)."""
PRUNE_INTERVAL_S = 600.0
"""s between two prunings of one folder (by any process)."""
_STAMP = ".pruned"
_REMOVALS = 1000  # files removed by one pruning at most (~0.2 ms each): a folder far over its bound shrinks over
                  # several prunings, never stalling one run for long
_FORMAT = b"uuv-cosim design cache 1\n"
_SUFFIX = ".npy"
_TMP_MAX_AGE_S = 3600.0

Arrays = tuple[NDArray[np.float64], ...]


def cache_root() -> Path | None:
    """The cache folder, or None when the cache is off."""
    value = os.environ.get(CACHE_ENV)
    if value is not None and value.strip().lower() in ("", "0", "off", "no", "false"):
        return None
    if value:
        # absolute: an FMU that changes the working folder keeps it
        return Path(value).expanduser().absolute()
    if os.path.isabs(os.environ.get("XDG_CACHE_HOME", "")):   # a relative one is invalid (XDG): ignored
        return Path(os.environ["XDG_CACHE_HOME"]) / "uuv-cosim" / "design"
    home = Path(os.path.expanduser("~"))
    if not home.is_dir():  # HOME unset or missing: no cache (a home that does not exist is never created)
        return None
    return home / ".cache" / "uuv-cosim" / "design"


def _file_stamp(source: str) -> bytes:
    """SHA-256 of a source file's bytes (remembered per process while its size and mtime stay the same)."""
    st = os.stat(source)
    seen = (source, st.st_size, st.st_mtime_ns)
    digest = _STAMPS.get(seen)
    if digest is None:
        with open(source, "rb") as f:
            digest = _STAMPS[seen] = hashlib.sha256(f.read()).digest()
    return digest


_STAMPS: dict[tuple[str, int, int], bytes] = {}
_PRUNED: set[Path] = set()


@functools.cache
def _library_stamp() -> bytes:
    """numpy's version and scipy's installation (its ``__init__.py``: path, size, mtime), without importing scipy."""
    scipy = sys.modules.get("scipy")
    origin = getattr(scipy, "__file__", None)
    if origin is None:
        spec = importlib.util.find_spec("scipy")
        origin = spec.origin if spec is not None else None
    st = os.stat(origin) if origin else None
    scipy_id = f"{origin}|{st.st_size}|{st.st_mtime_ns}" if st is not None else "no scipy"
    return f"numpy {np.__version__}|scipy {scipy_id}".encode()


def _key(operation: str, source: str, inputs: Sequence[NDArray[np.float64] | float]) -> str:
    h = hashlib.sha256(_FORMAT)
    h.update(operation.encode() + b"\0" + _file_stamp(source) + _library_stamp())
    for x in inputs:
        # the memory layout too (strides): a library may round differently on a transposed operand
        a = np.asarray(x)
        h.update(f"\0{a.dtype.str}{a.shape}{a.strides}\0".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _read(path: Path, key: str) -> Arrays | None:
    """The arrays of an entry, or None when it is missing or unreadable.

    Layout: the format line, the full key, the number of arrays, then each array in ``.npy`` format."""
    try:
        with open(path, "rb") as f:
            if f.readline() != _FORMAT or f.readline() != key.encode() + b"\n":
                return None
            count = int(f.readline())
            out = tuple(np.lib.format.read_array(f, allow_pickle=False) for _ in range(count))
            if f.read(1):
                return None
    except (OSError, ValueError, EOFError):
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # last use, for the pruning of old entries
    return out


def _write(root: Path, path: Path, key: str, arrays: Arrays) -> None:
    """Store an entry through a temporary file and a rename (best effort: an unwritable folder is skipped)."""
    tmp = None
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=_SUFFIX, dir=root)
        with os.fdopen(fd, "wb") as f:
            f.write(_FORMAT + key.encode() + b"\n" + f"{len(arrays)}\n".encode())
            for a in arrays:
                np.lib.format.write_array(f, np.ascontiguousarray(a), allow_pickle=False)
        os.replace(tmp, path)
        tmp = None
    except OSError:
        return
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    _prune(root, keep=path)


def _due(root: Path) -> bool:
    """True (and the stamp renewed) once per process and folder, when no process pruned ``root`` in the last
    :data:`PRUNE_INTERVAL_S`: the workers of a sweep that designs at every run do not each list the folder."""
    if root in _PRUNED:
        return False
    _PRUNED.add(root)
    stamp = root / _STAMP
    try:
        if time.time() - stamp.stat().st_mtime < PRUNE_INTERVAL_S:
            return False
    except FileNotFoundError:
        pass
    except OSError:
        return False
    try:
        stamp.touch()
    except OSError:
        return False
    return True


def _is_entry_name(name: str) -> bool:
    """True for an entry's file name: 40 lowercase hex digits of its key, then ``.npy``."""
    stem = name[: -len(_SUFFIX)]
    return name.endswith(_SUFFIX) and len(stem) == 40 and all(c in "0123456789abcdef" for c in stem)


def _prune(root: Path, keep: Path) -> None:
    """When due (:func:`_due`): remove entries unused for MAX_AGE_DAYS, the least recently used beyond MAX_ENTRIES
    (``keep``, the one just written, counted first) and temporary files of killed writers (best effort; at most
    ``_REMOVALS`` files)."""
    if not _due(root):
        return
    now = time.time()
    entries, doomed = [], []
    with contextlib.suppress(OSError), os.scandir(root) as it:
        for e in it:
            tmp = e.name.startswith(".tmp-") and e.name.endswith(_SUFFIX)
            if e.path == str(keep) or not (tmp or _is_entry_name(e.name)):
                continue   # only the cache's own files are ever removed (a user's, should the folder hold any, not)
            with contextlib.suppress(OSError):
                used = e.stat(follow_symlinks=False).st_mtime
                if now - used > (_TMP_MAX_AGE_S if tmp else MAX_AGE_DAYS * 86400):
                    doomed.append(e.path)
                elif not tmp:
                    entries.append((used, e.path))
    entries.sort(reverse=True)
    doomed += [path for _, path in entries[MAX_ENTRIES - 1 :]]
    for path in doomed[:_REMOVALS]:
        with contextlib.suppress(OSError):
            os.unlink(path)


def memoised(operation: str, source: str, inputs: Sequence[NDArray[np.float64] | float],
             compute: Callable[[], Arrays]) -> Arrays:
    """``compute()`` (a tuple of arrays), or the arrays it returned for the same key on an earlier call or run.

    Parameters
    ----------
    operation : str
        Name of the computation (part of the key).
    source : str
        The file of the code that computes it (its bytes are part of the key): the caller's ``__file__``.
    inputs : sequence of arrays or floats
        Everything ``compute`` depends on besides ``source`` and the libraries (dtype, shape and bytes keyed).
    compute : callable
        Returns the tuple of arrays; called when no entry can be read.

    Returns
    -------
    tuple of ndarray
        New arrays on each call (the caller may modify them).
    """
    root = cache_root()
    if root is None:
        return compute()
    try:
        key = _key(operation, source, inputs)
    except OSError:   # the source file cannot be read: no key, no cache
        return compute()
    path = root / f"{key[:40]}{_SUFFIX}"
    cached = _read(path, key)
    if cached is not None:
        return cached
    result = compute()
    _write(root, path, key, result)
    return result
