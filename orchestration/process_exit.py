"""How a process that ran FMUs ends: registered cleanups run, output is flushed, then the exit.

The one workaround of the project for a defect of **pythonfmu <= 0.7.0** at process exit: its C++
wrapper (``PySlaveInstance``) releases one reference too many on the exception path of a failed
slave call, so that after failed calls of pythonfmu FMUs the interpreter's finalisation can abort
the process (``corrupted double-linked list``, ``free(): invalid pointer``; seen in 25-65 % of such
test processes) once all the work is done and written, which turns the exit status into a signal.
While that version is installed, :func:`exit_process` leaves with ``os._exit`` after running the
cleanups registered here (the extraction folders of SSP archives, for one) and flushing stdout and
stderr; with a later pythonfmu, or ``UUV_COSIM_TEARDOWN=1`` in the environment, it exits normally.

Used by the ``uuv-cosim`` command (:func:`orchestration.cli.entry`), the test session
(``tests/conftest.py``) and the scripts that run libcosim and ecos in their own processes.
Cleanups also run at a normal interpreter exit (``atexit``), for users of the Python API.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

__all__ = ["DEFECT", "end_process_group", "exit_process", "hard_exit_needed", "register_cleanup", "run_cleanups",
           "temporary_folder"]

DEFECT = ("pythonfmu <= 0.7.0: PySlaveInstance releases one reference too many when a slave call raises; "
          "the interpreter's finalisation can then abort the process")
_FIXED_AFTER = (0, 7, 0)
_CLEANUPS: list[Callable[[], object]] = []


def register_cleanup(fn: Callable[[], object]) -> Callable[[], object]:
    """Run ``fn`` when the process ends (by :func:`exit_process` or normally); returns ``fn``."""
    _CLEANUPS.append(fn)
    return fn


def run_cleanups() -> None:
    """Run the registered cleanups once each, last registered first; a failing one does not stop the rest."""
    while _CLEANUPS:
        fn = _CLEANUPS.pop()
        try:
            fn()
        except Exception as exc:  # a cleanup never hides the exit status
            print(f"warning: cleanup {getattr(fn, '__name__', fn)!s} failed: {exc}", file=sys.stderr)


atexit.register(run_cleanups)


def temporary_folder(prefix: str) -> Path:
    """A new folder under the temporary directory, removed when the process ends."""
    path = Path(tempfile.mkdtemp(prefix=prefix))
    register_cleanup(lambda: shutil.rmtree(path, ignore_errors=True))
    return path


def end_process_group(leader: int) -> None:
    """SIGKILL what is left of the process group of ``leader``, a child that has ended but is not yet reaped (its pid
    cannot be anyone else's yet): the processes an FMU started and left running (a tool's helper, which would
    also hold the command's output pipe open), a run's or a worker's. Nothing happens when none is left."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(leader, signal.SIGKILL)


def _pythonfmu_version() -> tuple[int, ...] | None:
    from .dist_version import installed_version_tuple

    return installed_version_tuple("pythonfmu")


def hard_exit_needed() -> bool:
    """True while the defective pythonfmu is installed (and ``UUV_COSIM_TEARDOWN`` is not ``1``)."""
    if os.environ.get("UUV_COSIM_TEARDOWN") == "1":
        return False
    version = _pythonfmu_version()
    return version is not None and version <= _FIXED_AFTER


def exit_process(status: int, *, hosted_fmus: bool = True) -> NoReturn:
    """Run the cleanups, flush stdout and stderr, and end the process with ``status``.

    With the defective pythonfmu (see :data:`DEFECT`) the interpreter's finalisation is skipped.
    ``hosted_fmus=False`` says that the process never ran an FMU (the command line's guard, which only
    waited for its child): it leaves with ``os._exit`` too, without the finalisation it does not need and
    without importing ``importlib.metadata`` to read pythonfmu's version (~30 ms of every command; issue 13).
    """
    run_cleanups()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError, AttributeError):  # a closed or broken stream, or None
            stream.flush()
    if not hosted_fmus or hard_exit_needed():
        os._exit(status)
    sys.exit(status)
