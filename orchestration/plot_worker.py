"""A run's figures drawn in a process of their own, off the run's critical path (issue 13).

``uuv-cosim run`` (without ``--no-plots``) forks a :class:`PlotWorker` before it loads any FMU.
While the FMUs are loaded and stepped on one core, the worker imports matplotlib (~0.27 s) and
draws a small warm-up figure (fonts, text layout, the PNG encoder) on the other. When the run ends,
:meth:`PlotWorker.submit` sends it the figures as :class:`~orchestration.plots.FigureJob` values
(the arrays they draw, pickled through a pipe: ~1 MB for S1) and the worker draws them with
:func:`orchestration.plots.render`, the same code as in the run's process, while the command writes
its CSV, metrics, manifest and ``report.html``; :meth:`PlotWorker.wait` then collects the outcome.

The worker is a fork of the command: it dies with it (``PR_SET_PDEATHSIG``), ignores SIGINT and
the guard's forwarded SIGINT (the run decides what to write on an interrupt), leaves with
``os._exit`` (never the command's cleanups nor the interpreter's teardown) and is always reaped by
:meth:`PlotWorker.close`, so that an interrupted or failed command leaves no process. A figure
that cannot be drawn is one line (file, exception) returned by :meth:`PlotWorker.wait`; so is a
worker that died. Without ``fork`` :func:`start` returns None and the run draws its figures itself.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

__all__ = ["PlotWorker", "start", "started"]

_CHUNK = 1 << 20


def _read_all(fd: int) -> bytes:
    """Every byte of ``fd`` up to its end of file."""
    parts = []
    while True:
        try:
            block = os.read(fd, _CHUNK)
        except InterruptedError:
            continue
        if not block:
            return b"".join(parts)
        parts.append(block)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            view = view[os.write(fd, view):]
        except InterruptedError:
            continue


def _warm_up() -> None:
    """Import matplotlib and draw a small figure (fonts, text layout, the PNG encoder loaded)."""
    import io

    import numpy as np

    from . import metrics, plots  # noqa: F401  (imported now, used by the jobs)

    fig = plots._figure(2, 1.5)
    axes = fig.subplots(2, 1, sharex=True, squeeze=False)
    for ax in axes[:, 0]:
        ax.plot(np.arange(3.0), np.arange(3.0), label="warm-up [m]", lw=1.2)
        ax.set_ylabel("m")
        ax.set_title("warm-up", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="x-small", ncol=2)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("warm-up")
    fig.savefig(io.BytesIO(), format="png", pil_kwargs=plots._PNG)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _serve(jobs_fd: int, reply_fd: int) -> None:
    """The worker: warm up, read the jobs, draw them, reply ``("ok", files)`` or ``("error", line)``."""
    from .signals import FORWARDED_SIGINT

    for s in (signal.SIGINT, FORWARDED_SIGINT):
        signal.signal(s, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from .isolation_worker import _die_with_parent

    _die_with_parent()
    early: str | None = None
    try:
        _warm_up()
    except Exception as exc:  # reported with the first figure (e.g. matplotlib missing)
        early = f"cannot import or use matplotlib: {_one_line(exc)}"
    data = _read_all(jobs_fd)
    if not data:  # the command needs no figure (or ended)
        return
    jobs = pickle.loads(data)
    done: list[str] = []
    reply: tuple[str, Any] = ("ok", done)
    for job in jobs:
        if early is not None:
            reply = ("error", f"{job.path}: {early}")
            break
        try:
            from .plots import render

            done.append(str(render(job)))
        except Exception as exc:
            reply = ("error", f"{job.path}: cannot draw the figure: {_one_line(exc)}")
            break
    _write_all(reply_fd, pickle.dumps((*reply, done)))


class PlotWorker:
    """The plotting process of one command (see the module's docstring)."""

    def __init__(self, pid: int, jobs_fd: int, reply_fd: int) -> None:
        self.pid = pid
        self._jobs_fd: int | None = jobs_fd
        self._reply_fd: int | None = reply_fd
        self.submitted: list[Path] = []
        self._status: int | None = None

    def submit(self, jobs: Sequence[Any]) -> list[Path]:
        """Send the figures to draw (:class:`~orchestration.plots.FigureJob`); returns their files.

        Returns at once with the worker drawing; :meth:`wait` says whether every file was written.
        """
        self.submitted = [Path(job.path) for job in jobs]
        fd, self._jobs_fd = self._jobs_fd, None
        if fd is None:
            raise RuntimeError("PlotWorker.submit: figures already submitted or worker closed")
        try:
            with contextlib.suppress(BrokenPipeError):  # a dead worker: wait() says so
                _write_all(fd, pickle.dumps(list(jobs), protocol=pickle.HIGHEST_PROTOCOL))
        finally:
            os.close(fd)
        return list(self.submitted)

    def wait(self) -> tuple[list[Path], str | None]:
        """Wait for the submitted figures: (files written, None) or (files written, one-line error)."""
        fd, self._reply_fd = self._reply_fd, None
        if fd is None:
            return [], "the plotting process was already closed"
        try:
            data = _read_all(fd)
        finally:
            os.close(fd)
        status = self._reap()
        if not data:
            how = f"was killed by signal {-status}" if status < 0 else f"ended with exit status {status}"
            return [], f"the plotting process {how} before writing {', '.join(map(str, self.submitted))}"
        outcome, detail, done = pickle.loads(data)
        return [Path(p) for p in done], (None if outcome == "ok" else detail)

    def _reap(self) -> int:
        if self._status is None:
            while True:
                try:
                    _, st = os.waitpid(self.pid, 0)
                    break
                except InterruptedError:
                    continue
                except ChildProcessError:
                    st = 0
                    break
            self._status = os.waitstatus_to_exitcode(st)
        return self._status

    def close(self) -> None:
        """End the worker (killed if still drawing) and reap it; idempotent."""
        for name in ("_jobs_fd", "_reply_fd"):
            fd = getattr(self, name)
            if fd is not None:
                setattr(self, name, None)
                os.close(fd)
        if self._status is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            self._reap()


def start() -> PlotWorker | None:
    """Fork the plotting process (None where ``fork`` is missing: the run draws its figures itself)."""
    if not hasattr(os, "fork"):
        return None
    jobs_r, jobs_w = os.pipe()
    reply_r, reply_w = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the worker: never returns into the command
        status = 0
        try:
            os.close(jobs_w)
            os.close(reply_r)
            _serve(jobs_r, reply_w)
        except BaseException:
            status = 4
        finally:
            os._exit(status)
    os.close(jobs_r)
    os.close(reply_w)
    return PlotWorker(pid, jobs_w, reply_r)


@contextlib.contextmanager
def started(enabled: bool = True) -> Iterator[PlotWorker | None]:
    """A :class:`PlotWorker` (or None when not ``enabled`` or without ``fork``), closed and reaped on exit."""
    worker = start() if enabled else None
    try:
        yield worker
    finally:
        if worker is not None:
            worker.close()
