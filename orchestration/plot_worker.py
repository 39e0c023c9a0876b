"""A run's figures drawn in a process of their own, off the run's critical path (issue 13).

``uuv-cosim run`` (without ``--no-plots``) forks a :class:`PlotWorker` before it loads any FMU
(a small process then). With a core of its own (:func:`core_free`) the worker imports matplotlib
(~0.3 s) at once, while the run loads its FMUs on the other core (measured on a VM's two vCPUs: the
first step ~10 ms later, the figure ~60 ms sooner after the loop, because the stand-in drawing below
then fits in S1's 0.5 s loop; issue 13). At the run's first step :meth:`PlotWorker.prepare` announces
the figures and the worker builds them (:class:`~orchestration.plots.PanelsFigure`: axes, titles,
legends, empty lines). Halfway through the loop :meth:`PlotWorker.tick` says when the run should end;
with time left it draws each figure once with stand-in data (fonts, text layouts and the PNG encoder
loaded; not on a busy machine, where matplotlib's import took 1.5 times its CPU: that drawing is then
no longer free, :func:`contended`; :func:`worth_a_stand_in`). While the other cores are busy
(:func:`core_free`, at the fork, the first step and halfway) it imports nothing: it then imports and
draws when the data arrive, as the run would have. When the run ends,
:meth:`PlotWorker.submit` sends the figures as :class:`~orchestration.plots.FigureJob` values (the
arrays they draw, pickled through a pipe: ~0.6 MB for S1); the worker fills the prepared figures
with them and saves them (any other figure is drawn with :func:`orchestration.plots.render`), the
same code and the same PNG bytes as in the run's process, while the command writes its CSV,
metrics, manifest and ``report.html``; :meth:`PlotWorker.wait` then collects the outcome.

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
import struct
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["ForkedHelper", "PlotWorker", "contended", "core_free", "fork_server", "helper", "start", "started",
           "worth_a_stand_in"]

_CHUNK = 1 << 20
H = TypeVar("H", bound="ForkedHelper")
_LENGTH = struct.Struct("<Q")
_PIPE_SIZE = 1 << 20
WAIT_LIMIT = 120.0
STAND_IN_S = 0.15
"""s of the run predicted to remain for the worker to draw its figures with stand-in data: it costs ~0.2 s of CPU
and saves ~0.06 s of drawing after the run, so it breaks even when it ends ~0.05 s after the run's loop."""
"""s :meth:`PlotWorker.wait` waits for the figures before it kills the worker."""


def _read_all(fd: int) -> bytes:
    """Every byte of ``fd`` up to its end of file."""
    parts: list[bytes] = []
    while True:
        try:
            block = os.read(fd, _CHUNK)
        except InterruptedError:
            continue
        if not block:
            return b"".join(parts)
        parts.append(block)


def _read_exact(fd: int, n: int) -> bytes | None:
    """``n`` bytes of ``fd``, or None at its end of file."""
    parts, left = [], n
    while left:
        try:
            block = os.read(fd, min(left, _CHUNK))
        except InterruptedError:
            continue
        if not block:
            return None
        parts.append(block)
        left -= len(block)
    return b"".join(parts)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            view = view[os.write(fd, view):]
        except InterruptedError:
            continue


def _send(fd: int, message: Any) -> None:
    """One message: its length (8 bytes, little-endian), then its pickle."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    _write_all(fd, _LENGTH.pack(len(data)) + data)


def _receive(fd: int) -> Any | None:
    """The next message of :func:`_send`, or None at the end of file."""
    head = _read_exact(fd, _LENGTH.size)
    data = _read_exact(fd, _LENGTH.unpack(head)[0]) if head is not None else None
    return pickle.loads(data) if data is not None else None


def _warm_up() -> None:
    """Import matplotlib's figure and Agg canvas, and the project's plotting code."""
    from matplotlib import figure  # noqa: F401
    from matplotlib.backends import backend_agg  # noqa: F401

    from . import metrics, plots  # noqa: F401  (imported now, used by the jobs)


def _waiting(fd: int | None) -> bool:
    """True when ``fd`` has data to read now (the run's figures arrived)."""
    if fd is None:
        return False
    import select

    return bool(select.select([fd], [], [], 0)[0])


def contended(wall: float, cpu: float) -> bool:
    """True when a piece of the worker's work took ``wall`` s of wall time for ``cpu`` s of CPU with
    ``wall > 1.5 cpu + 20 ms``: the worker shares its core (a busy machine), its extra work is no longer free."""
    return wall > 1.5 * cpu + 0.02


def _prepare(jobs: Sequence[Any]) -> dict[str, tuple[Any, Any]]:
    """The announced panel figures, built (axes, titles, legends, empty lines, major ticks): path -> (units,
    PanelsFigure).

    A figure that cannot be built is left out (drawn from scratch when its data arrive)."""
    from .plots import PanelsFigure

    prepared = {}
    for job in jobs:
        if job.kind != "panels":
            continue
        with contextlib.suppress(Exception):  # drawn from scratch later, its error reported then
            figure = PanelsFigure(**job.options)
            figure.make_ticks()
            prepared[str(job.path)] = (job.options.get("units"), figure)
    return prepared


def _stand_in(prepared: dict[str, tuple[Any, Any]], jobs_fd: int | None = None) -> None:
    """Draw each prepared figure once with stand-in data (fonts, text layouts and the PNG encoder loaded for
    the real drawing), until the run's figures are waiting on ``jobs_fd``. A figure whose stand-in drawing
    fails is dropped (drawn from scratch later)."""
    import io
    import warnings

    import numpy as np

    from .plots import _PNG

    t = np.linspace(0.0, 1.0, 3)
    for path, (_, figure) in list(prepared.items()):
        if _waiting(jobs_fd):
            return
        names = {name for _, name, _ in figure.lines if name is not None}
        names |= {s for _, name, expr in figure.lines if name is None for s in expr.signals.values()}
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                figure.fill(t, dict.fromkeys(names, t))
                figure.fig.savefig(io.BytesIO(), format="png", pil_kwargs=_PNG)
        except Exception:
            del prepared[path]


def worth_a_stand_in(end: float, now: float, busy: bool) -> bool:
    """Whether to draw the prepared figures with stand-in data now (~0.2 s of CPU, saving ~0.06 s after the run):
    only on a core of its own (not ``busy``) and when the run is predicted to end (``end``, monotonic s) at least
    :data:`STAND_IN_S` after ``now``, so that it never delays the real figures."""
    return not busy and end - now >= STAND_IN_S


def _draw(job: Any, prepared: dict[str, tuple[Any, Any]]) -> str:
    """Draw a job: in its prepared figure when the units of its labels are the ones prepared, else afresh."""
    from .plots import render

    units, figure = prepared.pop(str(job.path), (None, None))
    if figure is None or units != job.options.get("units"):
        return str(render(job))
    figure.fill(job.time, job.signals)
    return str(figure.save(job.path))


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def core_free(samples: int = 5, interval: float = 0.005) -> bool:
    """True when the run's process and this worker can have a core each: in most of ``samples`` readings of
    ``/proc/loadavg`` ``interval`` s apart, the tasks running (those two included) do not outnumber the CPUs
    this process may use (a passing task does not count). Elsewhere True."""
    from .placement import usable_cpus

    cpus = usable_cpus()
    free = 0
    for k in range(samples):
        if k:
            time.sleep(interval)
        try:
            with open("/proc/loadavg") as f:
                running = int(f.read().split()[3].split("/")[0])
        except (OSError, ValueError, IndexError):
            return True
        free += running <= cpus
    return 2 * free > samples


class _State:
    """The worker's state between messages."""

    def __init__(self) -> None:
        self.imported = False
        self.warm = False
        self.busy = False
        self.early: str | None = None  # why matplotlib cannot be used (reported with the first figure)
        self.announced: list[Any] = []
        self.prepared: dict[str, tuple[Any, Any]] = {}

    def import_matplotlib(self) -> None:
        """Import matplotlib (once); ``busy`` if that took 1.5x its CPU, ``early`` if it failed."""
        if self.imported:
            return
        self.imported = True
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            _warm_up()
        except Exception as exc:
            self.early = f"cannot import or use matplotlib: {_one_line(exc)}"
            return
        self.busy = contended(time.perf_counter() - wall, time.process_time() - cpu)

    def warm_up(self) -> None:
        """Import matplotlib (once) and build the announced figures."""
        if self.warm:
            return
        self.warm = True
        self.import_matplotlib()
        if self.early is None:
            self.prepared = _prepare(self.announced)


def as_helper() -> None:
    """Set up a forked helper process (this plotting process, the row writer of :mod:`.results_io`): SIGINT and
    the guard's forwarded interrupts ignored (the run decides what an interrupt means), SIGTERM ends it, and it
    dies with its parent."""
    from .isolation_worker import _die_with_parent
    from .signals import FORWARDED

    for s in (signal.SIGINT, *FORWARDED.values()):
        signal.signal(s, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent()


def _serve(jobs_fd: int, reply_fd: int) -> None:
    """The worker: import, prepare the announced figures, draw the submitted ones, reply
    ``("ok", None, files)`` or ``("error", line, files written)``.

    It imports matplotlib at once when it has a core of its own (:func:`core_free`), else at the run's first
    step (the "prepare" message, which also builds the figures) or halfway through the loop if a core is free
    then; otherwise when the data arrive, as the run's own drawing would."""
    as_helper()
    state = _State()
    if core_free():  # while the run loads its FMUs: then the stand-in drawing fits in the loop (issue 13)
        state.import_matplotlib()
    while (message := _receive(jobs_fd)) is not None:
        kind, jobs = message
        if kind == "prepare":
            state.announced = list(jobs)
            if core_free():
                state.warm_up()
            continue
        if kind == "tick":  # halfway through the loop: jobs is the run's predicted end (time.monotonic(), s)
            if not state.warm and core_free():
                state.warm_up()
            if state.prepared and worth_a_stand_in(jobs, time.monotonic(), state.busy):
                _stand_in(state.prepared, jobs_fd)
            continue
        state.warm_up()
        done: list[str] = []
        reply: tuple[str, str | None] = ("ok", None)
        for job in jobs:
            if state.early is not None:
                reply = ("error", f"{job.path}: {state.early}")
                break
            try:
                done.append(_draw(job, state.prepared))
            except Exception as exc:
                reply = ("error", f"{job.path}: cannot draw the figure: {_one_line(exc)}")
                break
        _write_all(reply_fd, pickle.dumps((*reply, done)))
        return


class ForkedHelper:
    """A helper process forked by :func:`fork_server`: its pid and the command's ends of its two pipes, closed,
    the process killed (if still working) and reaped by :meth:`close` (idempotent). The plotting process
    (:class:`PlotWorker`) and the row writer (:class:`orchestration.results_io.RowWriter`) are such helpers."""

    def __init__(self, pid: int, jobs_fd: int, reply_fd: int) -> None:
        self.pid = pid
        self._jobs_fd: int | None = jobs_fd
        self._reply_fd: int | None = reply_fd
        self._status: int | None = None

    def _reap(self) -> int:
        """Wait for the process's end: its exit status (negative: the signal that killed it)."""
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
        """End the helper (killed if still working) and reap it; idempotent."""
        for name in ("_jobs_fd", "_reply_fd"):
            fd = getattr(self, name)
            if fd is not None:
                setattr(self, name, None)
                os.close(fd)
        if self._status is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            self._reap()


class PlotWorker(ForkedHelper):
    """The plotting process of one command (see the module's docstring)."""

    def __init__(self, pid: int, jobs_fd: int, reply_fd: int) -> None:
        super().__init__(pid, jobs_fd, reply_fd)
        self.submitted: list[Path] = []

    def prepare(self, jobs: Sequence[Any]) -> None:
        """Announce the run's figures at its first step (:func:`orchestration.plots.figure_jobs` without data):
        the worker imports matplotlib and builds them while the run goes on."""
        if self._jobs_fd is None:
            raise RuntimeError("PlotWorker.prepare: figures already submitted or worker closed")
        with contextlib.suppress(BrokenPipeError):  # a dead worker: wait() says so
            _send(self._jobs_fd, ("prepare", list(jobs)))

    def tick(self, remaining: float) -> None:
        """Say that the run is predicted to end in ``remaining`` s (sent halfway through its loop): the worker
        draws its prepared figures with stand-in data if there is time for it (:func:`worth_a_stand_in`)."""
        if self._jobs_fd is not None:
            with contextlib.suppress(BrokenPipeError):
                _send(self._jobs_fd, ("tick", time.monotonic() + remaining))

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
                _send(fd, ("draw", list(jobs)))
        finally:
            os.close(fd)
        return list(self.submitted)

    def wait(self, timeout: float = WAIT_LIMIT) -> tuple[list[Path], str | None]:
        """Wait for the submitted figures: (files written, None) or (files written, one-line error).

        A worker that has not answered after ``timeout`` s (a figure takes well under one) is killed and
        reported: a plotting process stuck after the fork of a host with threads never hangs the command.
        """
        import select

        fd, self._reply_fd = self._reply_fd, None
        if fd is None:
            return [], "the plotting process was already closed"
        try:
            if not select.select([fd], [], [], timeout)[0]:
                self.close()
                return [], (f"the plotting process did not finish {', '.join(map(str, self.submitted))} within "
                            f"{timeout:g} s and was killed")
            data = _read_all(fd)
        finally:
            os.close(fd)
        status = self._reap()
        if not data:
            how = f"was killed by signal {-status}" if status < 0 else f"ended with exit status {status}"
            return [], f"the plotting process {how} before writing {', '.join(map(str, self.submitted))}"
        outcome, detail, done = pickle.loads(data)
        return [Path(p) for p in done], (None if outcome == "ok" else detail)


def _enlarge(fd: int) -> None:
    """Give the pipe of the jobs room for a figure's arrays (S1: ~0.6 MB), so that :meth:`PlotWorker.submit`
    returns at once even while the worker is still preparing (Linux ``F_SETPIPE_SZ``; up to the system's
    ``pipe-max-size``, 1 MiB by default; elsewhere the write waits for the worker to read)."""
    import fcntl

    setpipe = getattr(fcntl, "F_SETPIPE_SZ", None)
    for size in (_PIPE_SIZE, _PIPE_SIZE // 4):
        try:
            if setpipe is not None:
                fcntl.fcntl(fd, setpipe, size)
            return
        except OSError:  # above pipe-max-size, or the user's pipe quota: try smaller, else keep the default
            continue


def fork_server(serve: Callable[[int, int], None]) -> tuple[int, int, int] | None:
    """Fork a helper process of the command that runs ``serve(jobs_fd, reply_fd)`` and leaves with ``os._exit``
    (status 4 when ``serve`` raised): (its pid, the jobs pipe's write end, the reply pipe's read end), or None
    where ``fork`` is missing. The jobs pipe is enlarged (:func:`_enlarge`); the plotting process and the row
    writer of :mod:`orchestration.results_io` are such helpers."""
    if not hasattr(os, "fork"):
        return None
    jobs_r, jobs_w = os.pipe()
    reply_r, reply_w = os.pipe()
    _enlarge(jobs_w)
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the helper: never returns into the command
        status = 0
        try:
            os.close(jobs_w)
            os.close(reply_r)
            serve(jobs_r, reply_w)
        except BaseException:
            status = 4
        finally:
            os._exit(status)
    os.close(jobs_r)
    os.close(reply_w)
    return pid, jobs_w, reply_r


def start() -> PlotWorker | None:
    """Fork the plotting process (None where ``fork`` is missing: the run draws its figures itself)."""
    forked = fork_server(_serve)
    return None if forked is None else PlotWorker(*forked)


@contextlib.contextmanager
def helper(start_helper: Callable[[], H | None], enabled: bool = True) -> Iterator[H | None]:
    """``start_helper()``'s :class:`ForkedHelper` (None when not ``enabled``, or without ``fork``), closed and
    reaped on exit."""
    worker = start_helper() if enabled else None
    try:
        yield worker
    finally:
        if worker is not None:
            worker.close()


def started(enabled: bool = True) -> contextlib.AbstractContextManager[PlotWorker | None]:
    """A :class:`PlotWorker` (or None when not ``enabled`` or without ``fork``), closed and reaped on exit."""
    return helper(start, enabled)
