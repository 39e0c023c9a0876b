"""``uuv-cosim`` as the console script runs it (:func:`orchestration.program.entry`), printing the wall-clock time
of the master's first step.

Usage: python bench/_first_step.py run SCENARIO [OPTIONS]   (the arguments of ``uuv-cosim``)

Before the command runs, :meth:`orchestration.execution.Execution._loop` (entered once, right before
the first step) is wrapped to print ``FIRST_STEP <time.time()>`` on stderr; bench_speed.py subtracts
the time at which it started the process. Nothing else changes.
"""

from __future__ import annotations

import sys
import time

from orchestration import program

program.one_blas_thread_by_default()  # before numpy loads, as the console script's entry does

from orchestration import execution  # noqa: E402

_loop = getattr(execution.Execution, "_loop", None)
if _loop is None:
    sys.exit("bench/_first_step.py: Execution._loop is gone; update the first-step probe")


def _timed_loop(self, *args, **kwargs):  # type: ignore[no-untyped-def]
    sys.stderr.write(f"FIRST_STEP {time.time():.6f}\n")
    sys.stderr.flush()
    return _loop(self, *args, **kwargs)


execution.Execution._loop = _timed_loop  # type: ignore[method-assign]

sys.argv = ["uuv-cosim", *sys.argv[1:]]
program.entry()
