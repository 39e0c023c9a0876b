"""The ``uuv-cosim`` program's entry point: what must happen before the project loads numpy, then the command line.

numpy loads its OpenBLAS when it is first imported, and OpenBLAS starts its thread pool then, one thread per
CPU, with ``OPENBLAS_NUM_THREADS`` read at that moment. The pool's threads spin for a while after they start
and after each threaded call, on the other CPU: S1's run, its workers and its plotting process share two CPUs
with them, and gain nothing from threaded BLAS calls on 12-vectors (issue 13). So the program sets one thread
(unless the user chose, through any of :data:`BLAS_THREAD_VARIABLES`) before it imports anything that imports
numpy: this module imports only the standard library, and ``import orchestration`` loads neither numpy nor fmpy
(its API is imported when first used). Measured on 2026-12-25 (2 vCPUs, 7 interleaved runs each, S1
``--no-plots``): numpy's pool thread took ~0.06 s of CPU per command in-process, and with every FMU isolated
the command took 1.01 s with it and 0.90 s without.

``python -m orchestration.cli`` and :func:`orchestration.cli.entry` called directly (tests) come after numpy:
:func:`orchestration.cli.entry` then holds the loaded BLAS to one thread through threadpoolctl, which stops
its threads' work but not the spin they began at numpy's import.
"""

from __future__ import annotations

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""The environment variables by which a user chooses the BLAS and OpenMP libraries' threads."""


def blas_threads_chosen() -> bool:
    """True when the user set any of :data:`BLAS_THREAD_VARIABLES` (their choice is then left alone)."""
    return any(var in os.environ for var in BLAS_THREAD_VARIABLES)


def one_blas_thread_by_default() -> bool:
    """Set :data:`BLAS_THREAD_VARIABLES` to 1 unless the user chose; True when they were set here.

    Reaches every BLAS and OpenMP library loaded from then on in this process and in the processes it starts."""
    if blas_threads_chosen():
        return False
    for var in BLAS_THREAD_VARIABLES:
        os.environ[var] = "1"
    return True


def entry() -> None:
    """The ``uuv-cosim`` program (``[project.scripts]``): one BLAS thread by default, then
    :func:`orchestration.cli.entry`."""
    one_blas_thread_by_default()
    from .cli import entry as command_line

    command_line()
