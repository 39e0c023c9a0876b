"""Extracted PythonFMU FMUs kept between runs (issue 13: what loading and unloading an FMU costs).

fmpy extracts an FMU into a new temporary folder for each instance and the master removes it at
the end. For a PythonFMU FMU (35 files: the Python sources of the model and of pythonfmu, two
shared libraries) that costs, per FMU and run, the extraction (3-15 ms), compiling every Python
module it imports (no ``.pyc`` survives a temporary folder: 10-30 ms) and removing the folder
(35-45 ms on this machine's ext4 with online discard): about 0.2 s of a 1 s run of S1.

Here such an FMU is extracted once, its Python sources compiled to ``__pycache__`` at that
moment, into ``CACHE/<sha256 of the FMU file>/<slot>/``; later runs load it from there and
nothing is removed at the end. Concurrent instances of one FMU in a process get slots of their
own (0, 1, ...), so that each loads its own copy of the shared library, as with fmpy's temporary
folders; processes share a slot (the files are only read). An entry is written under a temporary
name and renamed into place, complete with a marker file, so a concurrent or killed run never
sees half an FMU; a folder without the marker is never used (the FMU is then extracted to a
temporary folder as before). Every use of an entry sets its folder's modification time; when a process writes its
first new entry, entries unused for :data:`MAX_AGE_DAYS` are removed, and so are the least recently used beyond
:data:`MAX_ENTRIES` that no process has used for an hour. The cache stays bounded (an extracted FMU of the project
takes about 1.5 MB): without the bound, two weeks of test runs had left 5426 entries (2.1 GB) here, and scanning
them took 1.8 s of the first run after each change of an FMU.

Only FMUs whose ``generationTool`` starts with ``PythonFMU`` are cached: they read their
resources and never write them. Any other FMU (a C FMU may keep state in its folder, and costs
little to extract) keeps fmpy's temporary folder.

What is parsed from any FMU's model description is kept there too (:func:`kept`): fmpy's parsed description
(:func:`model_description`; parsing the XML costs 3-4 ms per FMU, loading its pickled copy ~0.5 ms with fmpy's
attrs classes), and the master's own reading of it, the interface and the declared bounds (callers in
:mod:`.interface` and :mod:`.checks`; ~0.2 ms per FMU, without importing fmpy: ~10 ms of S1's start). Each
is stored as ``CACHE/<sha256 of the FMU file>/<name>-<key>.pickle``, the key naming what produced it (fmpy's
and Python's versions, the digest of the module that computed it), so a changed FMU (another SHA-256), another
fmpy or changed code never gets a stale copy; it is written through a temporary file and a rename, so a
concurrent or killed run never sees half of one, and read back only when it unpickles to what its caller
expects (anything else is computed and written again).

The cache is ``$UUV_COSIM_FMU_CACHE``, else ``$XDG_CACHE_HOME/uuv-cosim/fmus``, else
``~/.cache/uuv-cosim/fmus`` (none when the home folder does not exist); ``UUV_COSIM_FMU_CACHE=off`` (or a
folder that cannot be written) turns it off. A relative folder is one in the working folder (made absolute:
fmpy makes a file URI of an FMU's folder); a relative ``$XDG_CACHE_HOME`` is ignored (the XDG base directory
specification calls it invalid).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["CACHE_ENV", "MARKER", "MAX_AGE_DAYS", "cache_root", "code_key", "extract", "kept", "model_description",
           "release"]

CACHE_ENV = "UUV_COSIM_FMU_CACHE"
MARKER = ".uuv-cosim-extracted"
MAX_AGE_DAYS = 14
MAX_ENTRIES = 256
"""Entries kept beyond those used in the last hour (an FMU file's extraction or the descriptions read from it)."""
_TMP_MAX_AGE_S = 3600.0
_IN_USE_S = 3600.0  # an entry used this recently may be loading in another process: never removed for the count
_REMOVALS = 64      # entries removed by one pruning at most (~3 ms each): a cache far over its bound shrinks
                    # over several prunings, never stalling one command for long

_lock = threading.Lock()
_in_use: dict[str, set[int]] = {}     # entry folder -> slots held by this process
_held: dict[str, tuple[str, int]] = {}  # unzip folder handed out -> (entry folder, slot)
_pruned: set[Path] = set()              # caches this process has pruned


def cache_root() -> Path | None:
    """The cache folder, or None when the cache is off."""
    value = os.environ.get(CACHE_ENV)
    if value is not None and value.strip().lower() in ("", "0", "off", "no", "false"):
        return None
    if value:
        # absolute: fmpy makes a file URI of an FMU's folder
        return Path(value).expanduser().absolute()
    if os.path.isabs(os.environ.get("XDG_CACHE_HOME", "")):   # a relative one is invalid (XDG): ignored
        return Path(os.environ["XDG_CACHE_HOME"]) / "uuv-cosim" / "fmus"
    home = Path(os.path.expanduser("~"))
    if not home.is_dir():  # HOME unset or missing: no cache (a home that does not exist is never created)
        return None
    return home / ".cache" / "uuv-cosim" / "fmus"


def _is_entry_name(name: str) -> bool:
    """True for the name of an entry (32 lowercase hex digits of an FMU's SHA-256): nothing else in the folder is
    ever removed (a user's folder, should ``UUV_COSIM_FMU_CACHE`` name one that holds other things)."""
    return len(name) == 32 and all(c in "0123456789abcdef" for c in name)


def _entries(root: Path) -> list[tuple[float, str]]:
    """(last use, folder) of every entry of ``root``, the most recently used first (a symbolic link is none)."""
    found = []
    with contextlib.suppress(OSError), os.scandir(root) as it:
        for e in it:
            with contextlib.suppress(OSError):
                if _is_entry_name(e.name) and e.is_dir(follow_symlinks=False):
                    found.append((e.stat(follow_symlinks=False).st_mtime, e.path))
    return sorted(found, reverse=True)


def _prune(root: Path, keep: Path) -> None:
    """Once per process and cache: remove the entries unused for MAX_AGE_DAYS, the least recently used beyond
    MAX_ENTRIES (``keep``, the one just written, counted first) unused for an hour, and the temporary folders and
    files of killed writers (best effort)."""
    if root in _pruned:
        return
    _pruned.add(root)
    now = time.time()
    others = [(used, path) for used, path in _entries(root) if path != str(keep)]
    removals = _REMOVALS
    for rank, (used, path) in enumerate(others, start=2):
        idle = now - used
        if removals and (idle > MAX_AGE_DAYS * 86400 or (rank > MAX_ENTRIES and idle > _IN_USE_S)):
            shutil.rmtree(path, ignore_errors=True)
            removals -= 1
        else:
            _remove_abandoned(Path(path), now)
    _remove_abandoned(keep, now)


def _remove_abandoned(entry: Path, now: float) -> None:
    """The temporary folders and files (``.tmp-*``) in ``entry`` older than an hour: left by killed writers."""
    with contextlib.suppress(OSError), os.scandir(entry) as it:
        for e in it:
            if not e.name.startswith(".tmp-"):
                continue
            with contextlib.suppress(OSError):
                if now - e.stat(follow_symlinks=False).st_mtime > _TMP_MAX_AGE_S:
                    if e.is_dir(follow_symlinks=False):
                        shutil.rmtree(e.path, ignore_errors=True)
                    else:   # a model description's
                        os.unlink(e.path)


def _used(entry: Path) -> None:
    """Mark ``entry`` as used now (its folder's modification time: the pruning's last use)."""
    with contextlib.suppress(OSError):
        os.utime(entry)


def _populate(fmu: Path, entry: Path, slot_dir: Path) -> None:
    """Extract ``fmu`` into ``slot_dir`` (compiled, with its marker) through a temporary folder and a rename."""
    import compileall

    from fmpy import extract as fmpy_extract

    entry.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=entry))
    try:
        fmpy_extract(str(fmu), unzipdir=str(tmp))
        compileall.compile_dir(str(tmp), quiet=2, workers=1)   # writes __pycache__ whatever PYTHONDONTWRITEBYTECODE
        (tmp / MARKER).write_text(f"{fmu}\n")
        try:
            os.rename(tmp, slot_dir)
        except OSError:   # another process put the same slot in place first: use theirs
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _prune(entry.parent, keep=entry)


def extract(fmu: str | Path, generation_tool: str = "") -> str:
    """The folder to load ``fmu`` from: a cached extraction (PythonFMU FMUs, cache on) or fmpy's
    temporary one. Give it back with :func:`release` when the instance is freed."""
    from fmpy import extract as fmpy_extract

    from .observers import file_sha256

    fmu = Path(fmu)
    root = cache_root()
    if root is None or not generation_tool.startswith("PythonFMU"):
        return str(fmpy_extract(str(fmu)))
    try:
        entry = root / file_sha256(fmu)[:32]
        with _lock:
            used = _in_use.setdefault(str(entry), set())
            slot = next(i for i in range(len(used) + 1) if i not in used)
            used.add(slot)
        slot_dir = entry / str(slot)
        try:
            if not (slot_dir / MARKER).is_file():
                if slot_dir.exists():     # damaged or foreign: never used, never removed here
                    raise OSError(f"{slot_dir} exists without its marker")
                _populate(fmu, entry, slot_dir)
            if not (slot_dir / MARKER).is_file():
                raise OSError(f"{slot_dir} has no marker")
            _used(entry)
        except BaseException:
            with _lock:
                used.discard(slot)
            raise
    except OSError:
        return str(fmpy_extract(str(fmu)))  # cache not writable or damaged: a temporary folder as before
    with _lock:
        _held[str(slot_dir)] = (str(entry), slot)
    return str(slot_dir)


def release(unzipdir: str | Path) -> None:
    """Give back a folder from :func:`extract`: a cached one is kept for later runs, a temporary one removed."""
    key = str(unzipdir)
    with _lock:
        held = _held.pop(key, None)
        if held is not None:
            _in_use.get(held[0], set()).discard(held[1])
            return
    shutil.rmtree(key, ignore_errors=True)


def code_key(sources: Sequence[str | Path], *parts: str) -> str:
    """A key naming what computes a kept copy: the digests of the computing modules' files ``sources`` (each read
    once per process while its size and mtime stay the same), fmpy's installed version, Python's, and ``parts``."""
    from .dist_version import installed_version

    digests = [_source_digest(source) for source in sources]
    text = "-".join((*parts, f"fmpy{installed_version('fmpy')}", f"py{sys.version_info[0]}.{sys.version_info[1]}",
                     *digests))
    return text.replace(os.sep, "_")


def _source_digest(source: str | Path) -> str:
    """The first 16 hex digits of the SHA-256 of the file ``source``, remembered while its size and mtime stay."""
    st = os.stat(source)
    seen = (str(source), st.st_size, st.st_mtime_ns)
    digest = _SOURCE_DIGESTS.get(seen)
    if digest is None:
        import hashlib

        with open(source, "rb") as f:
            digest = _SOURCE_DIGESTS[seen] = hashlib.sha256(f.read()).hexdigest()[:16]
    return digest


_SOURCE_DIGESTS: dict[tuple[str, int, int], str] = {}


def kept(fmu: str | Path, name: str, compute: Callable[[], Any], accept: Callable[[Any], bool]) -> Any:
    """``compute()`` (something read from the FMU file ``fmu``), or its copy kept from an earlier run.

    ``name`` names the copy among the entry's files (with :func:`code_key`: what computed it, so that no other
    code reads it). The copy is written when the cache is on and writable; a copy that cannot be read, or for
    which ``accept(copy)`` is false, is replaced by a new ``compute()``. Errors of ``compute`` propagate
    unchanged, and nothing is kept then.
    """
    from .observers import file_sha256

    root = cache_root()
    try:
        path = root / file_sha256(fmu)[:32] / f"{name}.pickle" if root is not None else None
    except OSError:
        path = None
    if path is not None:
        with contextlib.suppress(Exception):   # missing, truncated, foreign: compute it again
            with open(path, "rb") as f:
                copy = pickle.load(f)
            if accept(copy):
                _used(path.parent)
                return copy
    value = compute()
    if path is not None and root is not None:
        _store(path, value)
        _prune(root, keep=path.parent)
    return value


def model_description(fmu: str | Path, read: Callable[[str], Any]) -> Any:
    """``read(fmu)`` (fmpy's model description of the FMU file), or its copy kept from an earlier run.

    The copy is written when the cache is on and writable; a copy that cannot be read, or that is not
    an ``fmpy.model_description.ModelDescription``, is replaced by a new ``read``. Errors of ``read``
    propagate unchanged.
    """
    import fmpy
    from fmpy.model_description import ModelDescription

    fmu = Path(fmu)
    version = f"fmpy{fmpy.__version__}-py{sys.version_info[0]}.{sys.version_info[1]}".replace(os.sep, "_")
    return kept(fmu, f"model-description-{version}", lambda: read(str(fmu)),
                lambda md: isinstance(md, ModelDescription))


def _store(path: Path, md: Any) -> None:
    """Pickle ``md`` to ``path`` through a temporary file and a rename (best effort)."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".pickle", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            pickle.dump(md, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
        tmp = None
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        return
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
