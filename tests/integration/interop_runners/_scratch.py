"""A runner's own temporary folder, removed when the runner ends.

libcosim and ecos unpack every FMU (and ecos the SSP) under the system's temporary directory and leave the
copies there (``/tmp/libcosim_<uuid>``, ``/tmp/ecos_<model>_<uuid>``, ``/tmp/ecos_ssp_<uuid>``): a test
session or ``make bench`` left hundreds of them. Both ask the C++ standard library (or Boost) for the
temporary directory, which reads ``TMPDIR``; :func:`scratch` points it at a fresh folder for the runner's
process and removes that folder (and everything the library put in it) on the way out, also when the
runner ends through :func:`orchestration.process_exit.exit_process`, which skips Python's cleanups.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator


@contextlib.contextmanager
def scratch() -> Iterator[str]:
    """``TMPDIR`` set to a new folder for the ``with`` block; the folder removed at its end."""
    path = tempfile.mkdtemp(prefix="interop-runner-")
    os.environ["TMPDIR"] = path
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


def exit_clean(path: str, status: int) -> None:
    """Remove ``path`` (the runner's :func:`scratch` folder), then end the process with ``status`` by the
    project's exit policy (the pythonfmu FMUs loaded here can abort the interpreter's teardown)."""
    from orchestration.process_exit import exit_process

    shutil.rmtree(path, ignore_errors=True)
    exit_process(status)
