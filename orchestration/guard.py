"""The command line's guard: a small parent process that reports a run killed by an in-process FMU.

An FMU hosted in the master's process can end that process (``exit``/``os._exit`` in its code, a
crash in native code): nothing in the process survives to say what happened. :func:`run_guarded`
forks before any work; the child does the work, the parent waits for it. Every FMI call of an
in-process FMU first writes a breadcrumb (component, call, time) into memory shared with the
parent (:func:`traced`; a few hundred ns per call), so that when the child ends abnormally (a
signal, or an exit status that is none of the command's own: 0, 1, 2, 130, 143) the parent prints
one line naming the component, the call and the time, and says to isolate the component. The
exit status is the child's (128 + the signal number for a signal).

The parent forwards SIGINT (as :data:`orchestration.signals.FORWARDED_SIGINT`, which OSQP's solver
cannot swallow), SIGTERM and SIGHUP to the child, which runs in a process group of its
own (so that a Ctrl-C at the terminal reaches it once, through the parent) and dies with the
parent (``PR_SET_PDEATHSIG``); the third such signal kills the child (SIGKILL): the way out of an
FMU hung in the master's process. ``UUV_COSIM_GUARD=0`` in
the environment (or a platform without ``fork``) runs the work in the process itself.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import shutil
import signal
import struct
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .signals import FORWARDED_SIGINT, signal_name

__all__ = ["OWN_STATUSES", "guarding", "run_guarded", "traced"]

OWN_STATUSES = frozenset({0, 1, 2, 130, 143})
"""Exit statuses the command itself uses (ok, fault, invalid, interrupted by SIGINT / SIGTERM)."""
_CRUMB = struct.Struct("<Bd64s48s")
"""Breadcrumb: inside an FMU call (1) or not (0), time (s), component (UTF-8), call."""
_SHARED: mmap.mmap | None = None
_GUARDING = False


def guarding() -> bool:
    """True in the guard's own process once it has forked the work (a process that runs no FMU)."""
    return _GUARDING


def _write(inside: int, t: float, component: bytes, call: bytes) -> None:
    if _SHARED is not None:
        _CRUMB.pack_into(_SHARED, 0, inside, t, component, call)


def _leave() -> None:
    """Out of the FMU call: only the crumb's first byte changes (the rest is read only when inside)."""
    if _SHARED is not None:
        _SHARED[0] = 0


class _Traced:
    """An in-process slave whose calls leave a breadcrumb for the guard (values and order unchanged)."""

    def __init__(self, slave: Any) -> None:
        self._slave = slave
        self._name = str(slave.name).encode()[:64]
        v = str(getattr(getattr(slave, "interface", None), "fmi_version", "2"))[:1]
        self._calls = {k: f"fmi{v}{c}".encode()[:48] for k, c in (
            ("set", "Set"), ("get", "Get"), ("step", "DoStep"), ("init", "Instantiate/initialisation"),
            ("exit", "ExitInitializationMode"), ("values", "Set (event)"), ("close", "Terminate/FreeInstance"))}
        # the stepping loop's three calls, looked up once
        self._set, self._get, self._step = self._calls["set"], self._calls["get"], self._calls["step"]

    def __getattr__(self, name: str) -> Any:
        if name in ("step_begin", "step_end"):  # in-process: one synchronous step
            raise AttributeError(name)
        return getattr(self._slave, name)

    def _enter(self, call: str, t: float | None = None) -> None:
        _write(1, self._slave.time if t is None else t, self._name, self._calls[call])

    def bind(self, *args: Any, **kw: Any) -> None:
        self._slave.bind(*args, **kw)

    def set(self) -> None:
        slave = self._slave
        _write(1, slave.time, self._name, self._set)
        slave.set()
        _leave()

    def get(self) -> None:
        slave = self._slave
        _write(1, slave.time, self._name, self._get)
        slave.get()
        _leave()

    def step(self, t: float, h: float) -> Any:
        _write(1, t, self._name, self._step)
        end = self._slave.step(t, h)
        _leave()
        return end

    def initialize(self, *args: Any) -> None:
        self._enter("init", args[1] if len(args) > 1 else None)
        self._slave.initialize(*args)
        _leave()

    def exit_initialization(self) -> None:
        self._enter("exit")
        self._slave.exit_initialization()
        _leave()

    def set_values(self, *args: Any) -> None:
        self._enter("values")
        self._slave.set_values(*args)
        _leave()

    def close(self) -> None:
        self._enter("close")
        self._slave.close()
        _leave()


def traced(factory: Callable[[str, Any, Path], Any]) -> Callable[[str, Any, Path], Any]:
    """``factory`` whose in-process slaves leave breadcrumbs for the guard (no-op when not guarded)."""
    from .isolation import IsolatedSlave

    def make(name: str, instance: Any, fmu: Path) -> Any:
        slave = factory(name, instance, fmu)
        if _SHARED is None or isinstance(slave, IsolatedSlave):
            return slave
        return _Traced(slave)

    return make


def _report(code: int, crumb: tuple) -> None:
    inside, t, component, call = crumb
    how = f"was killed by signal {-code} ({signal_name(-code)})" if code < 0 else f"ended with exit status {code}"
    if inside:
        name = component.rstrip(b"\0").decode("utf-8", "replace")
        what = call.rstrip(b"\0").decode("utf-8", "replace")
        print(f"error: the run's process {how} inside {what} of component '{name}' at t={t:.9g} s: an FMU "
              "hosted in the master's process took the run down (on disk: the results streamed so far, the "
              f"manifest still 'running'). Run the component isolated (--isolate {name}, or isolation = "
              "\"process\" in its scenario table) to contain such a fault: it is then reported with the results "
              "up to it.", file=sys.stderr, flush=True)
    else:
        print(f"error: the run's process {how} (not inside an FMU call)", file=sys.stderr, flush=True)


def run_guarded(work: Callable[[], int], finish: Callable[[int], Any]) -> int:
    """Run ``work`` in a child process and report how it ended; returns its exit status.

    ``finish(status)`` ends the child (the command's exit policy, e.g.
    :func:`orchestration.process_exit.exit_process`). Without ``fork`` or with
    ``UUV_COSIM_GUARD=0``, ``work`` runs here and its status is returned.
    """
    global _SHARED, _GUARDING
    if not hasattr(os, "fork") or os.environ.get("UUV_COSIM_GUARD") == "0":
        return work()
    shared = mmap.mmap(-1, _CRUMB.size)  # anonymous and shared: the child's writes are seen here
    # the child's temporary files (FMU extractions) go to a folder of its own, removed however it ends
    tmp = tempfile.mkdtemp(prefix="uuv-cosim-run-")
    for stream in (sys.stdout, sys.stderr):  # None when the command started with that descriptor closed
        if stream is not None:
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
    pid = os.fork()
    if pid == 0:  # the child: the work, in a process group of its own, dying with the guard
        with contextlib.suppress(OSError):
            os.setpgid(0, 0)
        from .isolation_worker import _die_with_parent

        _die_with_parent()
        os.environ["TMPDIR"] = tmp
        tempfile.tempdir = None
        from .signals import install

        install()  # a forwarded interrupt is a KeyboardInterrupt from the first instruction on
        _SHARED = shared
        status = 2
        try:
            status = work()
        finally:
            finish(status)

    _GUARDING = True
    received: list[int] = []

    def forward(signum: int, frame: Any) -> None:
        received.append(signum)
        # the third interrupt kills the work (an FMU hung in its process never sees the first two)
        # a SIGINT goes as FORWARDED_SIGINT, which no library swallows (OSQP takes SIGINT during a solve)
        sent = FORWARDED_SIGINT if signum == signal.SIGINT else signum
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL if len(received) >= 3 else sent)

    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, forward)
    while True:
        try:
            _, st = os.waitpid(pid, 0)
            break
        except InterruptedError:
            continue
    code = os.waitstatus_to_exitcode(st)
    shutil.rmtree(tmp, ignore_errors=True)
    if code not in OWN_STATUSES:
        _report(code, _CRUMB.unpack_from(shared, 0))
    return code if code >= 0 else 128 - code
