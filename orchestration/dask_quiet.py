"""The sweep's local Dask cluster closed without log noise: the project's one workaround for a defect of distributed.

**distributed <= 2026.11.0** (dask/distributed#7105, open): a ``LocalCluster`` closes its scheduler while its
workers still send heartbeats. A worker whose heartbeat meets the closed stream logs "Failed to communicate
with scheduler during heartbeat" at ERROR level, with two tracebacks, on the command's standard error. The sweep
meets it when it is interrupted while a run still hangs in a worker's thread (the worker outlives the scheduler
by the seconds its nanny needs to kill it): the CI run of stop 25 printed it after the sweep's own one-line
message, in ``test_an_interrupted_sweep_stops_cleanly_with_its_journal_intact`` (not seen in local runs).

While that version is installed, :func:`quiet_workers` has each worker of the sweep's own local cluster keep only
CRITICAL lines of distributed's, tornado's and asyncio's loggers (:class:`QuietWorkerLogs`). Nothing the sweep
reports passes through those logs: a run's failure, a lost worker and a time limit all reach it as the run's row.
A scheduler the user started (``--scheduler``) is left as it is. :func:`quiet_master` does the same for the
master's process while it closes the client and the cluster.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

from distributed import WorkerPlugin

__all__ = ["DEFECT", "QuietWorkerLogs", "quiet_master", "quiet_needed", "quiet_workers"]

DEFECT = ("distributed <= 2026.11.0 (dask/distributed#7105): a LocalCluster's workers log a heartbeat failure "
          "with tracebacks when the scheduler closes before them")
_FIXED_AFTER = (2026, 11, 0)
LOGGERS = ("distributed", "tornado", "asyncio")


def _distributed_version() -> tuple[int, ...] | None:
    from .dist_version import installed_version_tuple

    return installed_version_tuple("distributed")


def quiet_needed() -> bool:
    """True while the defective distributed (see :data:`DEFECT`) is installed."""
    version = _distributed_version()
    return version is not None and version <= _FIXED_AFTER


def _silence(names: tuple[str, ...] = LOGGERS) -> list[tuple[logging.Logger, int]]:
    """Set each named logger to CRITICAL; returns the loggers with their former levels."""
    loggers = [logging.getLogger(n) for n in names]
    before = [(lg, lg.level) for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    return before


class QuietWorkerLogs(WorkerPlugin):
    """Registered on the sweep's local cluster: each worker, as it joins, keeps only CRITICAL log lines."""

    name = "uuv-cosim-quiet-worker-logs"

    def setup(self, worker: Any) -> None:
        _silence()


def quiet_workers(client: Any) -> None:
    """Register :class:`QuietWorkerLogs` on ``client``'s workers (the sweep's own local cluster), while needed."""
    if quiet_needed():
        client.register_plugin(QuietWorkerLogs())


@contextlib.contextmanager
def quiet_master() -> Iterator[None]:
    """Within: the master's distributed, tornado and asyncio loggers keep only CRITICAL lines (closing a cluster
    that may be half started, or whose workers are being killed, logs errors that say nothing to the user)."""
    before = _silence()
    try:
        yield
    finally:
        for lg, level in before:
            lg.setLevel(level)
