"""The command line's guard: a small parent process that reports a run killed by an in-process FMU.

An FMU hosted in the master's process can end that process (``exit``/``os._exit`` in its code, a
crash in native code): nothing in the process survives to say what happened. :func:`run_guarded`
forks before any work; the child does the work, the parent waits for it. Every FMI call of an
in-process FMU first writes a breadcrumb (component, call, time) into memory shared with the
parent (:func:`traced`; a few hundred ns per call), so that when the child ends abnormally (a
signal, or an exit status that is none of the command's own: 0, 1, 2, 129, 130, 143) the parent prints
one line naming the component, the call and the time, and says to isolate the component. The
exit status is the child's (128 + the signal number for a signal).

The parent forwards SIGINT, SIGTERM and SIGHUP to the child as the signals of
:data:`orchestration.signals.FORWARDED` (which neither OSQP's solver nor an FMU ignoring SIGTERM swallows);
the child runs in a process group of its own (so that a Ctrl-C at the terminal reaches it once, through the
parent) and dies with the parent (``PR_SET_PDEATHSIG``). The child has :data:`GRACE_S`
(``UUV_COSIM_INTERRUPT_GRACE``) after the first such signal to stop, and the third kills it at once
(SIGKILL): the way out of an FMU hung in the master's process; the guard then says where the run was stuck
and completes its manifest (status ``interrupted``), and the exit status is the interrupt's (130, 143, 129).
``UUV_COSIM_GUARD=0`` in the environment (or a platform without ``fork``) runs the work in the process
itself.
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

from .process_exit import end_process_group
from .signals import FORWARDED, signal_name

__all__ = ["GRACE_VARIABLE", "GUARD_VARIABLE", "OWN_STATUSES", "check_environment", "guarding", "register_manifest",
           "run_guarded", "traced"]

OWN_STATUSES = frozenset({0, 1, 2, 129, 130, 143, 152})
"""Exit statuses the command itself uses (ok, fault, invalid, interrupted by SIGHUP / SIGINT / SIGTERM / SIGXCPU)."""
_CRUMB = struct.Struct("<Bd64s48s")
"""Breadcrumb: inside an FMU call (1) or not (0), time (s), component (UTF-8), call."""
_PATH_SIZE = 4096
"""Bytes after the breadcrumb for the run's manifest path (UTF-8, NUL-terminated): :func:`register_manifest`."""
GRACE_S = 20.0
"""s the work has, after the first interrupt (SIGINT, SIGTERM, SIGHUP), to stop before the guard kills it: a run
stops at its next step, an FMU hung in the master's process never returns."""
GRACE_VARIABLE = "UUV_COSIM_INTERRUPT_GRACE"
"""The environment variable that sets another grace period, s."""
_SHARED: mmap.mmap | None = None
_GUARDING = False


def guarding() -> bool:
    """True in the guard's own process once it has forked the work (a process that runs no FMU)."""
    return _GUARDING


def _write(inside: int, t: float, component: bytes, call: bytes) -> None:
    if _SHARED is not None:
        _CRUMB.pack_into(_SHARED, 0, inside, t, component, call)


def register_manifest(path: str | Path) -> None:
    """Tell the guard where the run's manifest is, so that it can complete it if it has to kill the work."""
    if _SHARED is not None:
        data = os.fsencode(Path(path).resolve())[:_PATH_SIZE - 1] + b"\0"
        _SHARED[_CRUMB.size:_CRUMB.size + len(data)] = data


def _registered_manifest(shared: mmap.mmap) -> Path | None:
    raw = bytes(shared[_CRUMB.size:_CRUMB.size + _PATH_SIZE]).split(b"\0", 1)[0]
    return Path(os.fsdecode(raw)) if raw else None


def _grace_value(text: str) -> float | None:
    """s of a :data:`GRACE_VARIABLE` value, or None when it is not a number > 0 and < 1e6."""
    try:
        value = float(text)
    except ValueError:
        return None
    return value if 0 < value < 1e6 else None


def _grace() -> float:
    """s of :data:`GRACE_VARIABLE` (checked by :func:`check_environment`), or :data:`GRACE_S`."""
    return _grace_value(os.environ.get(GRACE_VARIABLE, "")) or GRACE_S


GUARD_VARIABLE = "UUV_COSIM_GUARD"
"""``0``: no guard (the work runs in the command's process); unset, empty or ``1``: the guard."""


def check_environment() -> None:
    """Refuse a value of :data:`GRACE_VARIABLE` or :data:`GUARD_VARIABLE` that is not one of theirs (ScenarioError,
    naming the variable), before any work: ``inf`` made the guard's timer raise in its signal handler (a run
    that died silently at the first Ctrl-C), and ``abc`` or ``-1`` silently meant the default."""
    from .errors import ScenarioError

    grace = os.environ.get(GRACE_VARIABLE, "").strip()
    if grace and _grace_value(grace) is None:
        raise ScenarioError(f"environment variable set to {grace!r}; expected a number of seconds > 0 and < 1e6",
                            variable=GRACE_VARIABLE)
    guard = os.environ.get(GUARD_VARIABLE, "").strip()
    if guard not in ("", "0", "1"):
        raise ScenarioError(f"environment variable set to {guard!r}; expected 0 (no guard) or 1",
                            variable=GUARD_VARIABLE)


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


def _report_killed(why: str, signum: int, crumb: tuple, manifest: Path | None, at_signal: tuple | None) -> None:
    """The work killed by the guard after an interrupt: one line (where it was stuck, what to do) and its
    manifest, if it wrote one, completed (status ``interrupted``, the line as its fault). A work that went on
    stepping after the interrupt is said to have gone on, not to be hung (``at_signal``: the breadcrumb then)."""
    inside, t, component, call = crumb
    line = f"interrupted ({signal_name(signum)}), and the run did not stop ({why}): killed"
    if at_signal is not None and at_signal[1] != t:
        line += (f" while it went on stepping (from t={at_signal[1]:.9g} s to t={t:.9g} s): something in its process, "
                 "an in-process FMU, may have taken the interrupt over; the results streamed so far are on disk. "
                 "Isolate the FMUs (--isolate all) so that none can")
    elif inside:
        name = component.rstrip(b"\0").decode("utf-8", "replace")
        what = call.rstrip(b"\0").decode("utf-8", "replace")
        line += (f" inside {what} of component '{name}' at t={t:.9g} s, an FMU hung in the master's process; the "
                 f"results streamed so far are on disk. Run it isolated with a call limit (--isolate {name} "
                 "--timeout S) to contain a hang")
    print(f"error: {line}", file=sys.stderr, flush=True)
    _complete_manifest(manifest, "interrupted", line)


def _complete_manifest(manifest: Path | None, status: str, line: str) -> None:
    """The manifest of the work that ended abnormally, if it wrote one and left it ``running``: ``status``, ``line``
    as its fault (written atomically)."""
    if manifest is None:
        return
    import json

    from .observers import write_json

    with contextlib.suppress(OSError, ValueError):
        data = json.loads(manifest.read_text(encoding="utf-8"))
        if data.get("status") == "running":
            data.update(status=status, fault=line)
            write_json(manifest, data)  # (atomically)


def _cpu_limit_reached(code: int, cpu: float) -> str | None:
    """How the work was ended by its CPU-time limit (``ulimit -t``: SIGXCPU at the soft limit, SIGKILL at the hard
    one), with ``cpu`` s of CPU used; None when it was not (an FMU's crash, the out-of-memory killer, a user)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_CPU)
    limits = [x for x in (soft, hard) if x != resource.RLIM_INFINITY]
    if code not in (-signal.SIGKILL, -signal.SIGXCPU) or not limits or cpu < min(limits) - 0.5:
        return None
    return (f"the run's process was killed at its CPU-time limit (ulimit -t: {min(limits)} s; it had used "
            f"{cpu:.1f} s of CPU): the results streamed so far are on disk; raise the limit or shorten the run")


def _report(code: int, crumb: tuple, manifest: Path | None, cpu: float) -> None:
    """One line for the work that ended abnormally (a signal, an exit status none of its own), and its manifest
    completed (status ``crashed``, the line as its fault)."""
    inside, t, component, call = crumb
    how = f"was killed by signal {-code} ({signal_name(-code)})" if code < 0 else f"ended with exit status {code}"
    line = _cpu_limit_reached(code, cpu)
    if line is None and inside:
        name = component.rstrip(b"\0").decode("utf-8", "replace")
        what = call.rstrip(b"\0").decode("utf-8", "replace")
        line = (f"the run's process {how} inside {what} of component '{name}' at t={t:.9g} s: an FMU hosted in "
                "the master's process took the run down (on disk: the results streamed so far). Run the component "
                f"isolated (--isolate {name}, or isolation = \"process\" in its scenario table) to contain such a "
                "fault: it is then reported with the results up to it.")
    elif line is None:
        line = f"the run's process {how} (not inside an FMU call)"
    print(f"error: {line}", file=sys.stderr, flush=True)
    _complete_manifest(manifest, "crashed", line)


def _await_work(pid: int) -> tuple[int, float]:
    """The wait status and CPU time (s) of the work's process ``pid`` once it has ended, after what it left of its
    process group (what an in-process FMU started and left running: the work leads its group) is killed; signals
    meanwhile handled."""
    while True:
        try:
            os.waitid(os.P_PID, pid, os.WEXITED | os.WNOWAIT)  # ended, not yet reaped: its pid is still its own
            break
        except InterruptedError:
            continue
    end_process_group(pid)
    _, status, usage = os.wait4(pid, 0)
    return status, usage.ru_utime + usage.ru_stime


def run_guarded(work: Callable[[], int], finish: Callable[[int], Any]) -> int:
    """Run ``work`` in a child process and report how it ended; returns its exit status.

    ``finish(status)`` ends the child (the command's exit policy, e.g.
    :func:`orchestration.process_exit.exit_process`). Without ``fork`` or with
    ``UUV_COSIM_GUARD=0``, ``work`` runs here and its status is returned.
    """
    global _SHARED, _GUARDING
    if not hasattr(os, "fork") or os.environ.get(GUARD_VARIABLE, "").strip() == "0":
        return work()
    shared = mmap.mmap(-1, _CRUMB.size + _PATH_SIZE)  # anonymous and shared: the child's writes are seen here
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
    at_signal: list[tuple] = []  # where the work was at the first interrupt (the breadcrumb)
    killed: list[str] = []

    def kill(why: str) -> None:
        killed.append(why)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)

    def forward(signum: int, frame: Any) -> None:
        received.append(signum)
        if len(received) >= 3:  # the third interrupt kills the work at once
            kill("a third interrupt")
            return
        if len(received) == 1:  # the work has a grace period to stop (an FMU hung in its process never does)
            at_signal.append(_CRUMB.unpack_from(shared, 0))
            signal.setitimer(signal.ITIMER_REAL, _grace())
        # each as a signal no library takes over (OSQP takes SIGINT during a solve; an FMU may ignore SIGTERM)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, FORWARDED.get(signum, signum))

    # a SIGHUP inherited as ignored (nohup: the user asked the command to outlive its terminal) stays ignored
    hangup = () if signal.getsignal(signal.SIGHUP) is signal.SIG_IGN else (signal.SIGHUP,)
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGXCPU, *hangup):
        signal.signal(s, forward)
    def late(signum: int, frame: Any) -> None:
        kill(f"no stop within {_grace():g} s of {signal_name(received[0])}")

    signal.signal(signal.SIGALRM, late)
    st, cpu = _await_work(pid)
    signal.setitimer(signal.ITIMER_REAL, 0)
    code = os.waitstatus_to_exitcode(st)
    shutil.rmtree(tmp, ignore_errors=True)
    if killed and code == -signal.SIGKILL:
        _report_killed(killed[0], received[0], _CRUMB.unpack_from(shared, 0), _registered_manifest(shared),
                       at_signal[0] if at_signal else None)
        return 128 + received[0]  # interrupted, as the user asked: 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP)
    if code not in OWN_STATUSES:
        _report(code, _CRUMB.unpack_from(shared, 0), _registered_manifest(shared), cpu)
    return code if code >= 0 else 128 - code
