"""Output folders of runs and sweeps: checked, claimed and locked before any FMU is loaded.

:func:`claim` (a context manager) is called with the folder a run will write to, before anything
is loaded:

- a path that is a file, a path under a file, or a folder that cannot be created or written is
  refused at once (:class:`OutputFolderError`, a :class:`~orchestration.errors.ScenarioError`:
  one line, exit status 2);
- the folder is locked (``flock`` on ``.uuv-cosim.lock`` in it) for the whole run: a second run
  into the same folder is refused while the first holds it; the lock dies with its process;
- a run never mixes with earlier files: a folder that already holds files is refused, unless
  ``overwrite``, which removes only what the project wrote there (the files listed in the earlier
  run's ``manifest.json`` and the files every run writes, :data:`RUN_FILES`), never anything else.
  A sweep (``resume=True``) keeps its folder: its journal is how it resumes.

:func:`check_file_name` checks, at load time, that a file name from a scenario (a plot) stays in
the output folder: relative, without ``..``; :meth:`OutputFolder.file` checks it again against the
real folder (symbolic links included).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePath

from .errors import NAME_MAX, PATH_MAX, ScenarioError, hidden_characters, printable

__all__ = ["LOCK_NAME", "RUN_FILES", "OutputFolder", "OutputFolderError", "check_file_name", "claim"]

LOCK_NAME = ".uuv-cosim.lock"
RUN_FILES = ("manifest.json", "metrics.json", "report.html", "signals.csv", "signals.units.json")
"""Files every run writes (removed by ``overwrite`` even when no manifest lists them)."""


class OutputFolderError(ScenarioError):
    """The output folder cannot be used (a file, not writable, in use, holds earlier results)."""




def check_file_name(name: str, *, what: str = "file", file: str | None = None) -> str:
    """Check that ``name`` (from a scenario) is a relative path that stays in the output folder.

    Raises
    ------
    ScenarioError
        ``name`` is empty, absolute, or has a ``..`` component.
    """
    p = PurePath(name)
    if not name or "\x00" in name or p.is_absolute() or name.startswith(("/", "\\", "~")) or ".." in p.parts \
            or ".." in PurePath(name.replace("\\", "/")).parts:
        raise ScenarioError(f"{what} name {name!r} must be a relative path inside the output folder "
                            "(no absolute path, no '..', no '~')", file=file, variable=what)
    if (hidden := hidden_characters(name)) is not None:
        raise ScenarioError(f"{what} name '{printable(name)}' holds invisible or control characters ({hidden})",
                            file=file, variable=what)
    if (longest := max((len(part.encode("utf-8", "surrogateescape")) for part in p.parts), default=0)) > NAME_MAX:
        raise ScenarioError(f"{what} name {name[:40]!r}... has a part of {longest} bytes; file systems take at most "
                            f"{NAME_MAX}", file=file, variable=what)
    return name


def _first_file_ancestor(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` (itself excluded) that is not a folder."""
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            return None if parent.is_dir() else parent
    return None


def _earlier_files(folder: Path) -> tuple[list[Path], list[Path]]:
    """(files the project wrote in ``folder`` earlier, other entries) of an existing folder."""
    ours: set[Path] = set()
    manifest = folder / "manifest.json"
    if manifest.is_file():
        try:
            listed = json.loads(manifest.read_text(encoding="utf-8")).get("files", [])
        except (OSError, ValueError, AttributeError):
            listed = []
        for name in listed if isinstance(listed, list) else []:
            if isinstance(name, str):
                with contextlib.suppress(ScenarioError):
                    check_file_name(name)
                    ours.add(folder / name)
    ours |= {folder / n for n in RUN_FILES}
    present = [p for p in ours if p.is_file() or p.is_symlink()]
    top = {p.relative_to(folder).parts[0] for p in present}
    others = [p for p in folder.iterdir() if p.name != LOCK_NAME and p.name not in top]
    return sorted(present), sorted(others)


@dataclass
class OutputFolder:
    """A claimed (checked, created, locked) output folder.

    Attributes
    ----------
    path : pathlib.Path
        The folder (absolute).
    removed : list of pathlib.Path
        Files of an earlier run removed by ``overwrite``.
    kept : list of pathlib.Path
        Entries not written by the project, left in place.
    """

    path: Path
    removed: list[Path] = field(default_factory=list)
    kept: list[Path] = field(default_factory=list)
    created: list[Path] = field(default_factory=list)
    """Folders this claim created (deepest first), removed again if a refused run leaves them empty."""
    _fd: int | None = None

    def file(self, name: str, what: str = "file") -> Path:
        """The path of ``name`` in the folder, refused if it would resolve outside it."""
        check_file_name(name, what=what)
        target = (self.path / name).resolve()
        if not target.is_relative_to(self.path.resolve()):
            raise ScenarioError(f"{what} name {name!r} resolves outside the output folder {self.path}",
                                variable=what)
        return self.path / name

    def release(self, *, failed: bool = False) -> None:
        """Remove the lock file and release the lock (idempotent).

        With ``failed`` (the run was refused or raised), the folders the claim created are removed
        again when nothing was written into them.
        """
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path / LOCK_NAME)
        with contextlib.suppress(OSError):
            os.close(self._fd)
        self._fd = None
        if failed:
            for folder in self.created:
                try:
                    folder.rmdir()  # only an empty folder
                except OSError:
                    break


def _lock(folder: Path) -> int:
    """Take the folder's lock (non-blocking); the descriptor holding it."""
    import fcntl

    lock = folder / LOCK_NAME
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = ""
            with contextlib.suppress(OSError, ValueError):
                holder = os.pread(fd, 32, 0).decode().strip()
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise OutputFolderError(
                    f"output folder is in use by another run{f' (process {holder})' if holder else ''}; "
                    "wait for it or choose another --out", file=str(folder)) from exc
            raise
        # the holder before us may have removed the file between our open and our lock: retry on the new one
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)




def _prepare(path: Path) -> tuple[Path, list[Path]]:
    """Check that ``path`` can be an output folder, create it; the absolute folder and the folders created."""
    folder = path.expanduser().absolute()
    longest = max((len(os.fsencode(part)) for part in folder.parts), default=0)
    if longest > NAME_MAX or len(os.fsencode(str(folder))) > PATH_MAX:
        raise OutputFolderError(f"output folder name too long: {len(os.fsencode(str(folder)))} bytes with a name of "
                                f"{longest} (at most {NAME_MAX} bytes a name, {PATH_MAX} in all)",
                                file=f"{str(folder)[:80]}...")
    try:
        return _create(folder)
    except OSError as exc:  # what the checks above cannot foresee (a symbolic link loop, an I/O error)
        raise OutputFolderError(f"output folder cannot be used: {exc.strerror or exc}", file=str(folder)) from exc


_NOWHERE = "a symbolic link that leads nowhere (a loop, or a missing target)"


def _create(folder: Path) -> tuple[Path, list[Path]]:
    if folder.is_symlink() and not folder.exists():
        raise OutputFolderError(f"output folder is {_NOWHERE}", file=str(folder))
    if folder.exists() and not folder.is_dir():
        what = "an existing file" if folder.is_file() else "not a folder (a device, a pipe or a socket)"
        raise OutputFolderError(f"output folder is {what}; choose a folder", file=str(folder))
    blocker = _first_file_ancestor(folder)
    if blocker is not None:
        what = _NOWHERE if blocker.is_symlink() and not blocker.exists() else "a file"
        raise OutputFolderError(f"output folder cannot be created: {blocker} is {what}", file=str(folder))
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputFolderError(f"output folder cannot be created: {exc.strerror or exc}", file=str(folder)) from exc
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputFolderError("output folder is not writable", file=str(folder))
    return folder, missing


def open_folder(path: str | Path, *, overwrite: bool = False, resume: bool = False) -> OutputFolder:
    """Check, create and lock ``path``; clear an earlier run's files with ``overwrite``.

    Parameters
    ----------
    path : str or pathlib.Path
        The output folder.
    overwrite : bool
        Remove the files of an earlier run (only what the project wrote) instead of refusing.
    resume : bool
        Keep whatever the folder holds (sweeps: the journal resumes them).

    Raises
    ------
    OutputFolderError
        See the module docstring.
    """
    folder, created = _prepare(Path(path))
    try:
        fd = _lock(folder)
    except PermissionError as exc:
        raise OutputFolderError("output folder is not writable", file=str(folder)) from exc
    out = OutputFolder(folder, created=created, _fd=fd)
    try:
        if not resume:
            ours, others = _earlier_files(folder)
            if (ours or others) and not overwrite:
                names = ", ".join(p.name for p in (ours + others)[:4]) + (", ..." if len(ours + others) > 4 else "")
                raise OutputFolderError(f"output folder already holds files ({names}); pass --overwrite to "
                                        "replace an earlier run's results, or choose another --out",
                                        file=str(folder))
            for p in ours:
                p.unlink()
                out.removed.append(p)
            out.kept = others
    except BaseException:
        out.release(failed=True)
        raise
    return out


@contextlib.contextmanager
def claim(path: str | Path, *, overwrite: bool = False, resume: bool = False) -> Iterator[OutputFolder]:
    """:func:`open_folder` as a context manager: the lock is released on every exit path.

    When the body raises before writing anything, the folders the claim created are removed again
    (an invalid scenario leaves no empty output folder behind).
    """
    out = open_folder(path, overwrite=overwrite, resume=resume)
    try:
        yield out
    except BaseException:
        out.release(failed=True)
        raise
    out.release()
