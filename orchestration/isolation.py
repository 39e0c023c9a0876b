"""Out-of-process hosting of an FMU (fault containment) and the per-call watchdog.

:class:`IsolatedSlave` has the public interface of :class:`orchestration.slave.FMUSlave`
(``bind``, ``initialize``, ``exit_initialization``, ``set``, ``step``, ``get``, ``set_values``,
``get_values``, ``close``, ``name``, ``log``, ``time``, ``warnings``, ``status``) and runs the FMU in
a worker process with its own interpreter (:mod:`orchestration.isolation_worker`), which hosts
it with ``FMUSlave``. The FMI calls and their order are the in-process ones, so results are equal
bit for bit.

Transport: the values travel through shared memory (a ``memfd`` mapped by both processes,
float64 ``[inputs | outputs]``); commands and replies through a Unix socket, framed messages of
:class:`~orchestration.isolation_worker.Channel` (struct-packed bytes on the hot path, pickles only
for the slow calls). Per step one round trip: :meth:`~IsolatedSlave.set` only copies the inputs
into the shared buffer, :meth:`step` sends "set the inputs, ``doStep``, get the outputs" and awaits
the reply (the step's result, as the master needs it at once), :meth:`get` copies the outputs
out. A master may instead call :meth:`~IsolatedSlave.step_begin` on every due component and then
:meth:`~IsolatedSlave.step_end`, so that isolated FMUs step in parallel (Jacobi). The replies to
loading, instantiation/initialisation and its exit are awaited with the next call, so that the
workers of a run load and instantiate their FMUs in parallel (a fault there is raised by that
next call, named as the call that failed).

Worker groups (``worker = "NAME"``, ``--isolate PATTERN:NAME``): the FMUs of one group share a
worker process (:class:`_WorkerProcess`, started by the first of them; each FMU keeps its own
socket and shared buffer), where they step one after the other; the placement policy moves such a
process as a whole. A partition of a system (a fleet's vehicle 2 in one group, vehicle 1 in the
master) is what lets a parallel master use a second CPU.

Worker start: forked from the master (a few ms: the master's interpreter, modules and numpy are
already there; the child keeps only its socket, runs in a session of its own, never runs the
master's cleanups or finalizers and ends with ``os._exit``). A new interpreter (~0.15 s) is started
instead when the master runs more than one Python thread (a lock held by another thread could
never be released in the child), when ``python`` is given, or with ``UUV_COSIM_WORKER_START=exec``.

Placement (:mod:`orchestration.placement`): from a run's first step the master and every worker
run on one CPU, the master's (a round trip is then a local context switch instead of a cross-CPU
wake-up, which costs tens of µs in a virtual machine). Under a parallel master (Jacobi), after a
probe of ``PROBE_STEPS`` steps, a worker heavier than ``placement.HEAVY_STEP`` of CPU time per step
moves to another CPU if the machine is otherwise idle, and from then on takes its steps from a
control block at the start of the shared buffer, spinning on its sequence number
(``isolation_worker.WORKER_SPIN`` before it sleeps on the socket), while the master steps the other
FMUs and then spins on the reply (:data:`MASTER_SPIN`): no wake-up on the hot path. Under Gauss-Seidel the
same for a worker group's process with an FMU the master awaits (a round trip then costs ~1 µs), and the
workers of FMUs begun a base step ahead poll their control blocks on a CPU left free. The master's CPU
mask is restored when the last isolated slave closes; ``UUV_COSIM_PLACEMENT=off`` leaves the masks
to the scheduler, ``UUV_COSIM_PLACEMENT=one-cpu`` keeps every worker on the master's CPU (no spin mode).

Faults. A worker that ends (a signal, an exit status: a crash in native code, ``os._exit``) is an
:class:`IsolatedProcessError` naming the component, the FMI call, the simulation time and the
signal or exit status. With a time limit (``timeout``, s, per call) a call that does not return
in time is the same fault; the worker is killed (SIGKILL of its process group). The run then
ends like any fault: partial results kept, every other FMU closed. Exceptions raised in the
worker (``FMUCallError``, ``NonFiniteOutputError``, ...) are raised again in the master with
the same class, message and attributes.

Cleanup. Each worker gets a private temporary folder (``TMPDIR``, where fmpy extracts the FMU),
removed by :meth:`close` whatever happened to the worker; the worker dies with the master
(``PR_SET_PDEATHSIG``) and ignores SIGINT, and :func:`live_workers` lists the workers not yet
reaped (tests check that a run leaves none).

In-process hosting cannot contain a process exit or a hang: an FMU that ends its process takes
the master with it, and a call that never returns cannot be stopped from another thread. Isolate
such a component (``isolation = "process"`` in its scenario table, or ``--isolate NAME``).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time as _time
import weakref
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import errors as _errors
from . import placement
from .errors import FMUCallError, SimulationFault
from .isolation_worker import (
    ADOPT,
    AHEAD_POLL,
    ASLEEP_POLL,
    C_DIRTY,
    C_H,
    C_MASTER_ASLEEP,
    C_OP,
    C_POLL,
    C_SEQ,
    C_T,
    CTL_BYTES,
    FRAME,
    GET_FAILED,
    HOT,
    HOT_FRAME,
    OK,
    OP_GET,
    OP_SOCKET,
    OP_STEP,
    PROBE_STEPS,
    SLOW,
    SOLO,
    SPIN_AFTER,
    STEP_FRAME,
    STEP_REPLY,
    W_ASLEEP,
    W_END,
    W_REPLY,
    W_STATUS,
    W_TIME,
    WAKE,
    Channel,
)
from .placement import GROUP as _GROUP
from .placement import PLACEMENT_VARIABLE, environment_choice
from .process_exit import end_process_group
from .scenario import ISOLATION_MODES
from .signals import signal_name
from .system import FMUInterface, StartValue, Variable

__all__ = [
    "AUTO_GROUP",
    "ISOLATION_MODES",
    "PLACEMENT_VARIABLE",
    "WORKER_START_VARIABLE",
    "InProcessWatchdog",
    "IsolatedProcessError",
    "IsolatedSlave",
    "automatic_groups",
    "check_environment",
    "factory_for_system",
    "isolate_option",
    "isolated_components",
    "isolating_factory",
    "live_workers",
]
LOAD_TIMEOUT_MIN = 60.0
"""s: least time allowed for starting the worker and loading the FMU when a call limit is set."""
CLOSE_TIMEOUT = 10.0
"""s: time allowed for terminate/free at the end before the worker is killed."""
MASTER_SPIN = 2e-3
"""s: how long the master watches the control block for a spinning worker's reply before it sleeps."""
_STDERR_TAIL = 2000
_LIVE: weakref.WeakSet = weakref.WeakSet()
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[1])
_IN_WORKER = False  # set in a forked worker: the master's slaves it inherited are not its own


def live_workers() -> list[int]:
    """Process ids of worker processes started by this module and not yet reaped."""
    return sorted({s.pid for s in list(_LIVE) if s.pid is not None})


class IsolatedProcessError(FMUCallError):
    """The worker hosting an isolated FMU died, or a call exceeded its time limit (worker killed).

    Attributes
    ----------
    exit_status : int or None
        Exit status of the worker (None when killed by a signal or still unknown).
    signal : int or None
        Signal that ended the worker (SIGKILL after a time limit).
    timed_out : bool
        The call exceeded the time limit.
    stderr : str
        The last lines the worker wrote to its standard error.
    """

    def __init__(self, *, component: str, call: str, time: float | None, reason: str,
                 exit_status: int | None = None, signum: int | None = None, timed_out: bool = False,
                 stderr: str = "") -> None:
        self.exit_status = exit_status
        self.signal = signum
        self.timed_out = timed_out
        self.stderr = stderr
        super().__init__(component=component, call=call, time=time, status=None, log=(), reason=reason)
        msg = self.args[0].split("\nFMU log:")[0]
        if stderr.strip():
            msg += "\nworker standard error (last lines):\n  " + "\n  ".join(stderr.strip().splitlines()[-10:])
        self.args = (msg,)


def rebuild_exception(info: Mapping[str, Any], component: str, call: str) -> BaseException:
    """The exception described by :func:`orchestration.isolation_worker.describe_exception`.

    The project's own exceptions come back with their class, message and attributes; anything
    else becomes a :class:`SimulationFault` naming the component and the call.
    """
    cls = getattr(_errors, info.get("cls", ""), None) if info.get("module") == _errors.__name__ else None
    if isinstance(cls, type) and issubclass(cls, Exception):
        exc = cls.__new__(cls)
        Exception.__init__(exc, info["message"])
        for k, v in info.get("attrs", {}).items():
            setattr(exc, k, v)
        return exc
    what = "cannot load the FMU" if call == "load" else f"{call} failed in the isolated process"
    return SimulationFault(f"component '{component}': {what}: {info.get('cls')}: {info.get('message')}",
                           component=component)


def _memfd(size: int) -> int:
    """A descriptor of ``size`` bytes of shared memory (memfd on Linux, an unlinked file elsewhere)."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("uuv-cosim-values")
    else:  # pragma: no cover (POSIX without memfd)
        fh = tempfile.TemporaryFile()  # noqa: SIM115 (only its descriptor is kept)
        fd = os.dup(fh.fileno())
        fh.close()
    os.ftruncate(fd, size)
    return fd


def _file_safe(label: str, limit: int = 40) -> str:
    """A component or group name as part of a folder name: letters, digits, ``._-`` kept, others ``_``, at most
    ``limit`` characters (a component may be named ``a/b`` or be 5000 characters long)."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", label)[:limit] or "_"


WORKER_START_VARIABLE = "UUV_COSIM_WORKER_START"
"""Environment variable: ``exec`` starts every worker as a new interpreter (default: forked from the master)."""
WORKER_STARTS = ("fork", "exec")


def check_environment() -> None:
    """Refuse a value of :data:`WORKER_START_VARIABLE` or :data:`PLACEMENT_VARIABLE` that is not one of theirs
    (ScenarioError), before any FMU is loaded."""
    environment_choice(WORKER_START_VARIABLE, WORKER_STARTS)
    placement.mode()


def _fork_allowed() -> bool:
    """Workers are forked from the master when it can: POSIX, one Python thread (no lock held by another).
    The manifest's platform thread, if a run started one (a custom slave factory), is awaited first."""
    import threading

    from .observers import platform_prefetched

    platform_prefetched()

    return (hasattr(os, "fork") and threading.active_count() == 1
            and environment_choice(WORKER_START_VARIABLE, WORKER_STARTS) == "fork")


class _ForkedProcess:
    """A forked worker's process, with the part of :class:`subprocess.Popen`'s interface used here."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        """The exit code (negative: the signal) once the process has ended, else None.

        A process the worker's FMU started and left running (a tool's helper: in the worker's session and process
        group) is killed when the worker ends (:func:`orchestration.process_exit.end_process_group`)."""
        if self.returncode is None:
            try:
                if os.waitid(os.P_PID, self.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None:
                    return None
                end_process_group(self.pid)
                _, status = os.waitpid(self.pid, 0)
            except ChildProcessError:  # reaped by someone else: its status is lost
                self.returncode = 0
                return 0
            self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait ``timeout`` s at most for the end (subprocess.TimeoutExpired after)."""
        deadline = None if timeout is None else _time.monotonic() + timeout
        pause = 0.0005
        while self.poll() is None:
            if deadline is not None and _time.monotonic() > deadline:
                raise subprocess.TimeoutExpired("isolated FMU worker", timeout or 0.0)
            _time.sleep(pause)
            pause = min(2 * pause, 0.02)
        return self.returncode  # type: ignore[return-value]


def _start_worker(sock: Any, stderr: Any, tmp: str, python: str | None) -> Any:
    """Start the worker serving ``sock``: forked (ms) or, with ``python`` or when fork is unsafe, a new interpreter."""
    global _IN_WORKER
    if python is None and _fork_allowed():
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never returns into the master's code, whatever happens
            try:
                _IN_WORKER = True
                from .isolation_worker import forked_main

                forked_main(sock, stderr.fileno(), tmp)
            finally:
                os._exit(4)
        return _ForkedProcess(pid)
    env = dict(os.environ, TMPDIR=tmp,
               PYTHONPATH=os.pathsep.join(p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p))
    return subprocess.Popen(
        [python or sys.executable, "-c", "import sys; from orchestration.isolation_worker import main; "
         "main(sys.argv[1:])", str(sock.fileno())],
        pass_fds=(sock.fileno(),), env=env, stdin=subprocess.DEVNULL, stderr=stderr, start_new_session=True)


class _WorkerProcess:
    """A worker process and what it owns, shared by the components it hosts (one, or a worker group).

    Its private temporary folder (``TMPDIR`` of the worker: fmpy extracts the FMUs there), its standard
    error file, and the host channel on which each component's socket is sent (:meth:`adopt`). Ended
    by :meth:`release` of its last component: the host channel closed, the process awaited (killed
    when it lingers), the folder removed.
    """

    def __init__(self, label: str, python: str | None) -> None:
        import socket  # here, not before a run's first step: only isolated FMUs need it (issue 13)

        self.label = label
        self.solo = False  # the process hosts one component only (no group): told so with its adoption
        self.members = 0
        self.tmp = tempfile.mkdtemp(prefix=f"uuv-cosim-worker-{_file_safe(label)}-")
        self.err = tempfile.TemporaryFile(dir=self.tmp)  # noqa: SIM115 (open for the worker's life)
        parent, child = socket.socketpair()
        try:
            self.proc = _start_worker(child, self.err, self.tmp, python)
        except BaseException:
            parent.close()
            self.cleanup_files()
            raise
        finally:
            child.close()
        self.pid: int = self.proc.pid
        self.host = Channel(parent)

    @classmethod
    def acquire(cls, group: str | None, name: str, python: str | None) -> _WorkerProcess:
        """The process of worker group ``group`` (started by its first component), or a new one for ``name`` alone."""
        if group is None:
            alone = cls(name, python)
            alone.solo = True
            return alone
        shared = _GROUPS.get(group)
        if shared is None or shared.proc.poll() is not None:
            shared = _GROUPS[group] = cls(group, python)
        return shared

    def adopt(self) -> Channel:
        """A new component's channel: a socket pair, one end sent to the worker."""
        import socket

        parent, child = socket.socketpair()
        try:
            self.host.send(ADOPT + SOLO if self.solo else ADOPT, [child.fileno()])
        except OSError:  # a dead worker: the component's first call says so
            pass
        finally:
            child.close()
        self.members += 1
        return Channel(parent)

    def kill(self) -> None:
        """SIGKILL the worker's process group and reap it."""
        with contextlib.suppress(ProcessLookupError, PermissionError, OSError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        with contextlib.suppress(Exception):
            self.proc.wait(timeout=10)

    def stderr_tail(self) -> str:
        """The last :data:`_STDERR_TAIL` bytes the worker wrote to its standard error."""
        try:
            self.err.seek(0, os.SEEK_END)
            size = self.err.tell()
            self.err.seek(max(0, size - _STDERR_TAIL))
            return self.err.read().decode("utf-8", "replace")
        except (OSError, ValueError):
            return ""

    def release(self, failed: bool) -> bool:
        """A component is closed (``failed``: its close went wrong). The last one ends the process: True then."""
        self.members -= 1
        if failed:
            self.kill()
        if self.members > 0:
            return False
        if _GROUPS.get(self.label) is self:
            del _GROUPS[self.label]
        with contextlib.suppress(Exception):
            self.host.close()
        try:
            self.proc.wait(timeout=CLOSE_TIMEOUT)
        except BaseException:  # lingering, or interrupted: killed (close must not raise)
            self.kill()
        return True

    def cleanup_files(self) -> None:
        with contextlib.suppress(Exception):
            self.err.close()
        shutil.rmtree(self.tmp, ignore_errors=True)


_GROUPS: dict[str, _WorkerProcess] = {}
"""The processes of the worker groups in use in this master, by group name."""


class IsolatedSlave:
    """An FMU hosted in a worker process, with the interface of :class:`~orchestration.slave.FMUSlave`.

    Parameters
    ----------
    name : str
        Instance name (the scenario's component name).
    fmu : str or pathlib.Path
        FMU file.
    interface : FMUInterface
        Its interface.
    timeout : float, optional
        Time limit of each FMI call, s (wall clock, master side). None: no limit.
    logging_on : bool
        Ask the FMU to log (kept by the worker, quoted in fault messages).
    python : str, optional
        Interpreter of the worker (default: this one).
    worker : str, optional
        Worker group: the components of one group share one worker process (started by the first of
        them, with its ``python``), where their FMUs step one after the other. None: a process of its own.
    """

    def __init__(self, name: str, fmu: str | Path, interface: FMUInterface, *, timeout: float | None = None,
                 logging_on: bool = True, python: str | None = None, worker: str | None = None) -> None:
        if timeout is not None and not (timeout > 0 and np.isfinite(timeout)):
            raise ValueError(f"component '{name}': call time limit must be a positive number of s, got {timeout!r}")
        self.name = name
        self.interface = interface
        self.fmu_path = Path(fmu)
        self.timeout = timeout
        self.log: list[str] = []
        self.time = 0.0
        self.pid: int | None = None
        self._dead: SimulationFault | None = None  # an IsolatedProcessError, or a limit met by bind
        self._closed = False
        self._pending: tuple[str, float] | None = None
        self._closing = False   # the close command is sent (close_begin), its reply not read yet
        self._fresh = False                 # the outputs of the last step are in the shared buffer
        self._get_error: BaseException | None = None
        self._dirty = False
        self._mm: Any = None
        self._q: Any = None     # the control block (uint64 / float64 slots, isolation_worker.CTL_BYTES)
        self._d: Any = None
        self._spin = 0          # 0: commands on the socket; 1: spin mode asked with the step in flight; 2: on
        self._seq = 0           # sequence number of the last command put in the control block
        self._steps = 0
        self._spread = False    # the placement policy moved the worker to another CPU: spin mode from the next step
        self.ahead = False      # a Gauss-Seidel master begins its steps a base step ahead (no connected input)
        self._out = self._inp = self._shm_out = self._shm_in = np.empty(0)
        self._call3 = f"fmi{interface.fmi_version[0]}"
        self._step_call, self._get_call = f"{self._call3}DoStep", f"{self._call3}Get"  # named once, not per step
        self._last_state: dict[str, Any] = {"log": [], "warnings": 0, "status": 0}
        self.worker = worker
        self._closed = True  # until the process is there (nothing to close before)
        self._host = _WorkerProcess.acquire(worker, name, python)
        self._closed = False
        self._proc = self._host.proc
        self.pid = self._host.pid
        _LIVE.add(self)
        self._conn = self._host.adopt()
        self._deferred: tuple[str, float | None, float | None] | None = None  # a reply awaited with the next call
        try:
            load_limit = None if timeout is None else max(timeout, LOAD_TIMEOUT_MIN)
            self._slow("load", (name, str(fmu), interface, {"logging_on": logging_on}), "load", None, load_limit,
                       defer=True)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ transport

    def _stderr_tail(self) -> str:
        return self._host.stderr_tail()

    def _kill(self) -> None:
        self._host.kill()

    def _died(self, call: str, t: float | None, timed_out: float | None = None) -> IsolatedProcessError:
        """The fault of a worker that ended (or was killed after ``timed_out`` s) during ``call``."""
        if timed_out is not None:
            self._kill()
            err = IsolatedProcessError(
                component=self.name, call=call, time=t, timed_out=True, signum=signal.SIGKILL,
                reason=f"did not return within {timed_out:g} s (the call time limit; its process was killed)",
                stderr=self._stderr_tail())
        else:
            try:
                code = self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:  # the socket closed but the process lingers
                self._kill()
                code = self._proc.returncode
            if code is not None and code < 0:
                reason = f"crashed the process hosting the FMU (signal {-code}, {signal_name(-code)})"
                err = IsolatedProcessError(component=self.name, call=call, time=t, reason=reason, signum=-code,
                                           stderr=self._stderr_tail())
            else:
                reason = f"ended the process hosting the FMU (exit status {code})"
                err = IsolatedProcessError(component=self.name, call=call, time=t, reason=reason,
                                           exit_status=code, stderr=self._stderr_tail())
        self._dead = err
        self._pending = None
        _LIVE.discard(self)
        return err

    def _check_alive(self) -> None:
        if self._dead is not None:
            raise self._dead
        if self._closed:
            raise SimulationFault(f"component '{self.name}': the isolated FMU is closed", component=self.name)

    def _wait(self, call: str, t: float | None, limit: float | None) -> bytes:
        """The worker's reply to ``call`` (raises its exception, or the fault of its death or time-out)."""
        try:
            reply = self._recv(limit)
        except (EOFError, OSError) as exc:
            raise self._died(call, t) from exc
        if reply is None:
            raise self._died(call, t, timed_out=limit)
        if reply[:1] == OK:
            return reply[1:]
        if reply[:1] == GET_FAILED:
            n = 1 + STEP_REPLY.size
            self._get_error = self._rebuild(pickle.loads(reply[n:]), self._get_call)
            return reply[1:n]
        raise self._rebuild(pickle.loads(reply[1:]), call)

    def _recv(self, limit: float | None) -> bytes | None:
        """The next message but the wake-ups (:data:`WAKE`), None when none came within ``limit`` s."""
        conn = self._conn
        deadline = None if limit is None else _time.monotonic() + limit
        while True:
            if deadline is not None and not conn.wait(max(0.0, deadline - _time.monotonic())):
                return None
            reply = conn.recv()
            if reply != WAKE:
                return reply

    def _post(self, data: bytes, fds: list[int] | None = None) -> None:
        """Send a message; in spin mode after its announcement in the control block (the worker watches it)."""
        if self._spin == 2:
            self._command(OP_SOCKET)
        self._conn.send(data, fds)

    def _command(self, op: int) -> None:
        """Publish command ``op`` in the control block (its fields written before), waking the worker if it sleeps."""
        q = self._q
        q[C_OP] = op
        self._seq += 1
        q[C_SEQ] = self._seq  # after the fields (x86: stores are seen in order)
        if q[W_ASLEEP]:
            self._conn.send(WAKE)

    def _rebuild(self, info: Mapping[str, Any], call: str) -> BaseException:
        exc = rebuild_exception(info, self.name, call)
        log = getattr(exc, "log", None)
        if log:
            self.log = list(log)
        return exc

    def _send(self, data: bytes, call: str, t: float | None, fds: list[int] | None = None) -> None:
        if self._deferred is not None:
            self._await_deferred()
        try:
            self._post(data, fds)
        except (OSError, ValueError) as exc:
            raise self._died(call, t) from exc

    def _slow(self, name: str, args: tuple, call: str, t: float | None, limit: float | None = -1.0,
              defer: bool = False) -> Any:
        """A pickled command and its reply; ``defer``: the reply is awaited by the next call (None returned)."""
        self._check_alive()
        self._finish_pending()
        self._send(bytes([SLOW]) + pickle.dumps((name, *args)), call, t)
        limit = self.timeout if limit == -1.0 else limit
        if defer:
            self._deferred = (call, t, limit)
            return None
        reply = self._wait(call, t, limit)
        return pickle.loads(reply) if reply else None

    def _await_deferred(self) -> None:
        """The reply of a deferred command (load, initialisation): its fault is raised here, named as its call."""
        assert self._deferred is not None
        call, t, limit = self._deferred
        self._deferred = None
        try:
            self._wait(call, t, limit)
        except SimulationFault:
            raise
        except Exception as exc:  # as Execution words a factory that cannot load the FMU
            raise _errors.cannot_load(self.name, exc) from exc

    def _finish_pending(self) -> None:
        if self._pending is not None:
            self.step_end()

    # ------------------------------------------------------------------ the slave interface

    def bind(self, reads: Sequence[Variable], out: np.ndarray, writes: Sequence[Variable], inp: np.ndarray,
             check_finite: bool = True) -> None:
        """Resolve the variables read into ``out`` and written from ``inp`` (views, float64), as FMUSlave."""
        import mmap

        if out.dtype != np.float64 or inp.dtype != np.float64 or len(out) != len(reads) or len(inp) != len(writes):
            raise ValueError("bind: buffers must be float64 views matching the variable lists")
        self._check_alive()
        n_in, n_out = len(writes), len(reads)
        size = CTL_BYTES + 8 * (n_in + n_out)
        try:
            fd = _memfd(size)
        except OSError as exc:
            raise self._cannot_connect(exc) from exc
        try:
            self._mm = mmap.mmap(fd, size)
            ctl = memoryview(self._mm)[:CTL_BYTES]
            self._q, self._d = ctl.cast("Q"), ctl.cast("d")
            buf = np.frombuffer(self._mm, dtype=np.float64, count=n_in + n_out, offset=CTL_BYTES)
            self._shm_in, self._shm_out = buf[:n_in], buf[n_in:]
            self._out, self._inp = out, inp
            pipes = os.pipe(), os.pipe()  # (master -> worker), (worker -> master): the channel from now on
            try:
                self._send(bytes([SLOW]) + pickle.dumps(("bind", list(reads), list(writes), check_finite)), "bind",
                           None, [fd, pipes[0][0], pipes[1][1]])
            except BaseException:
                for end in (*pipes[0], *pipes[1]):
                    os.close(end)
                raise
            os.close(pipes[0][0])
            os.close(pipes[1][1])
            self._conn.use_pipes(pipes[1][0], pipes[0][1])
        except (OSError, ValueError) as exc:
            raise self._cannot_connect(exc) from exc
        finally:
            os.close(fd)
        self._wait("bind", None, self.timeout)
        _GROUP.join(self)

    def _cannot_connect(self, exc: BaseException) -> SimulationFault:
        """The fault of :meth:`bind` failing on the master's side: its shared buffer or pipes refused by a limit of
        the machine (too many open files, no memory), with the worker alive, is that limit, named so, and the
        worker is ended; anything else is the worker's end (:meth:`_died`). Before, an ``ulimit -n`` too small for
        the run's pipes was reported, after 10 s, as the FMU having crashed its process (the master's own SIGKILL).
        """
        limit = _errors.machine_limit(exc)
        if limit is None or self._proc.poll() is not None:
            return self._died("bind", None)
        self._kill()
        self._proc.wait(timeout=CLOSE_TIMEOUT)
        err = SimulationFault(f"component '{self.name}': cannot connect to the process hosting the FMU: {limit}",
                              component=self.name)
        self._dead, self._pending = err, None
        _LIVE.discard(self)
        return err

    def initialize(self, start_values: Sequence[StartValue], start: float, stop: float) -> None:
        """Instantiate, set up the experiment, apply start values, enter initialisation mode."""
        self.time = start
        self._slow("initialize", (list(start_values), start, stop), f"{self._call3}Instantiate/initialisation",
                   start, defer=True)

    def exit_initialization(self) -> None:
        """Leave initialisation mode."""
        self._slow("exit_initialization", (), f"{self._call3}ExitInitializationMode", self.time, defer=True)

    def set(self) -> None:
        """Write ``inp`` to the inputs: copied to the shared buffer, applied with the next call."""
        np.copyto(self._shm_in, self._inp)
        self._dirty = True

    def step(self, t: float, h: float) -> bool:
        """``doStep`` from ``t`` to ``t + h`` (s), with the pending inputs, and the get of the outputs.

        Returns True when the FMU asks to end the simulation (as :meth:`FMUSlave.step`). The
        outputs read with the step are copied into ``out`` by :meth:`get` (no second round trip).
        """
        if (self._pending is not None or self._deferred is not None or self._dead is not None or self._closed
                or self.timeout is not None or not _GROUP.placed or self._spin or self._spread
                or self._steps <= PROBE_STEPS):  # (the probe's count, and the move it may bring)
            self._begin(t, h)
            return self.step_end()
        # the usual step, inline: one packed command, one read of the 14-byte reply (~2 µs less than the general path)
        self.time = t
        conn = self._conn
        try:
            conn.put(HOT_FRAME.pack(HOT.size, OP_STEP, self._dirty, t, h))
            self._dirty = False
            reply = conn.take(STEP_FRAME.size)
        except OSError as exc:
            raise self._died(self._step_call, t) from exc
        end = self._step_reply(reply)
        if end is not None:
            return end
        self._pending = (self._step_call, t)
        return self.step_end()

    def _step_reply(self, reply: bytes) -> bool | None:
        """The end request in the usual 14-byte reply to a step (time and outputs taken), else None.

        Anything else (an error, a failed get, the end of the connection, a part of a message) is
        left to the general path, which reads it (:meth:`_wait`).
        """
        if len(reply) == STEP_FRAME.size:
            n, ok, end, time = STEP_FRAME.unpack(reply)
            if n == STEP_FRAME.size - 4 and ok == OK:
                self.time = time
                self._fresh = True
                return bool(end)
        self._conn._rest = reply
        return None

    @property
    def apart(self) -> bool:
        """The worker steps on another CPU than the master's (placement policy): begin its steps first."""
        return self._spin != 0

    def step_begin(self, t: float, h: float, parallel: bool = True, ahead: bool = False) -> None:
        """Send the step (set, ``doStep``, get) and return at once: a master steps several workers in parallel
        (``parallel``: for the placement policy, a Jacobi master), or lets one step while it awaits another
        (Gauss-Seidel: a component with no connected input; ``ahead``: begun a base step before its place,
        so the placement policy may move the worker to another CPU, where it steps meanwhile)."""
        if ahead:
            self.ahead = True
        if self._spin == 2 and self._pending is None and self._deferred is None and self._dead is None \
                and not self._closed:  # the usual step in spin mode, inline (as _begin and _command do it)
            q, d = self._q, self._d
            q[C_DIRTY] = self._dirty
            d[C_T] = t
            d[C_H] = h
            q[C_OP] = OP_STEP
            self._seq = seq = self._seq + 1
            q[C_SEQ] = seq  # after the fields (x86: stores are seen in order)
            if q[W_ASLEEP]:
                try:
                    self._conn.send(WAKE)
                except OSError as exc:
                    raise self._died(self._step_call, t) from exc
            self.time = t
            self._dirty = False
            self._pending = (self._step_call, t)
            return
        if parallel:
            _GROUP.parallel = True
        self._begin(t, h)

    def _begin(self, t: float, h: float) -> None:
        self._check_alive()
        self._finish_pending()
        if not _GROUP.placed:
            _GROUP.place()
        self.time = t
        if self._deferred is not None:
            self._await_deferred()
        try:
            if self._spin == 2:
                q, d = self._q, self._d
                q[C_DIRTY] = self._dirty
                d[C_T] = t
                d[C_H] = h
                self._command(OP_STEP)
            else:
                self._steps += 1
                if self._steps == PROBE_STEPS + 1:
                    _GROUP.probe()
                if self._spread:
                    self._spin = 1  # the worker spins after this step; the next ones go by the control block
                    if self.ahead:  # begun a base step ahead: the worker polls, sleeping, instead of spinning
                        self._d[C_POLL] = AHEAD_POLL
                op = OP_STEP | SPIN_AFTER if self._spin else OP_STEP
                self._conn.put(HOT_FRAME.pack(HOT.size, op, self._dirty, t, h))
        except (OSError, ValueError) as exc:
            raise self._died(self._step_call, t) from exc
        self._dirty = False
        self._pending = (self._step_call, t)

    def step_end(self) -> bool:
        """Await the step sent by :meth:`step_begin`; True when the FMU asks to end the simulation."""
        if self._pending is None:
            raise SimulationFault(f"component '{self.name}': step_end without step_begin", component=self.name)
        call, t = self._pending
        conn = self._conn
        if self._spin == 2:
            return self._control_reply(call, t)
        if self._spin == 1:
            self._spin = 2
        elif self.timeout is None and not conn._rest:  # the usual reply, read at once (as in step)
            try:
                reply = conn.take(STEP_FRAME.size)
            except OSError as exc:
                self._pending = None
                raise self._died(call, t) from exc
            end = self._step_reply(reply)
            if end is not None:
                self._pending = None
                return end
        self._pending = None
        end, self.time = STEP_REPLY.unpack(self._wait(call, t, self.timeout))
        self._fresh = True
        return bool(end)

    def _control_reply(self, call: str, t: float) -> bool:
        """The reply to the step in the control block: watched :data:`MASTER_SPIN` s, then slept for."""
        q = self._q
        if q[W_REPLY] != self._seq:
            clock = _time.perf_counter
            started = clock()
            until = started + MASTER_SPIN
            while q[W_REPLY] != self._seq and clock() < until:
                pass
            if q[W_REPLY] != self._seq:
                self._sleep_for_reply(call, t, started)
        self._pending = None
        if q[W_STATUS] == 0:
            self.time = self._d[W_TIME]
            self._fresh = True
            return bool(q[W_END])
        end, self.time = STEP_REPLY.unpack(self._wait(call, t, self.timeout))  # the failure, on the socket
        self._fresh = True
        return bool(end)

    def _sleep_for_reply(self, call: str, t: float, started: float) -> None:
        """Sleep on the socket (``C_MASTER_ASLEEP``: the worker sends WAKE) until the reply, the end, the limit."""
        q, conn, limit = self._q, self._conn, self.timeout
        q[C_MASTER_ASLEEP] = 1
        try:
            while q[W_REPLY] != self._seq:
                if limit is not None and _time.perf_counter() - started > limit:
                    raise self._died(call, t, timed_out=limit)
                if conn.wait(ASLEEP_POLL):
                    try:
                        msg = conn.recv()
                    except (EOFError, OSError) as exc:
                        raise self._died(call, t) from exc
                    if msg != WAKE:  # a failure, sent just before the reply's number: read after it
                        conn._rest = FRAME.pack(len(msg)) + msg + conn._rest
                        while q[W_REPLY] != self._seq and self._proc.poll() is None:
                            pass
        finally:
            q[C_MASTER_ASLEEP] = 0

    def get(self) -> None:
        """Read the bound variables into ``out`` (those read with the step, or one get round trip)."""
        if self._pending is not None:
            self.step_end()
        if self._fresh:
            self._fresh = False
            np.copyto(self._out, self._shm_out)
            err, self._get_error = self._get_error, None
            if err is not None:
                raise err
            return
        self._check_alive()
        self._send(HOT.pack(OP_GET, self._dirty, self.time, 0.0), self._get_call, self.time)
        self._dirty = False
        try:
            self._wait(self._get_call, self.time, self.timeout)
        finally:
            if self._dead is None:
                np.copyto(self._out, self._shm_out)

    def set_values(self, variables: Sequence[Variable], values: Sequence[Any]) -> None:
        """Set variables by value (slow path: events), after any pending input."""
        dirty, self._dirty = self._dirty, False
        self._slow("set_values", (dirty, list(variables), list(values)), f"{self._call3}Set", self.time)

    def get_values(self, variables: Sequence[Variable]) -> list[Any]:
        """Values of ``variables`` by value (slow path), after any pending input."""
        dirty, self._dirty = self._dirty, False
        return self._slow("get_values", (dirty, list(variables)), self._get_call, self.time)

    def _state(self) -> dict[str, Any]:
        """The worker's log, warning count and worst status (the last known ones once it is gone)."""
        if self._dead is None and not self._closed:
            with contextlib.suppress(SimulationFault):
                self._last_state = self._slow("state", (), "state", self.time)
        return self._last_state

    @property
    def warnings(self) -> int:
        """FMI warning statuses seen by the worker's FMUSlave."""
        return int(self._state().get("warnings", 0))

    @property
    def status(self) -> int:
        """Worst FMI status seen (as FMUSlave.status)."""
        return int(self._state().get("status", 0))

    def close_begin(self) -> None:
        """Ask the worker to close its FMU, without waiting: :meth:`close` then reads the reply, so that a master
        closing several isolated FMUs has their workers close at once. Never raises (close reports)."""
        if self._closed or self._closing or self._dead is not None:
            return
        with contextlib.suppress(Exception):
            if self._proc.poll() is None:
                self._close_request()

    def _close_request(self) -> None:
        """The reply awaited (a deferred one, a step in flight, dropped), then the close command sent."""
        if self._deferred is not None:
            self._deferred = None
            self._recv(CLOSE_TIMEOUT)
        if self._pending is not None:
            self._pending = None
            self._close_pending()
        self._post(bytes([SLOW]) + pickle.dumps(("close",)))
        self._closing = True

    def close(self) -> None:
        """Terminate and free the FMU, end the worker, remove its temporary folder; never raises."""
        if self._closed:
            return
        self._closed = True
        failed = self._dead is not None  # a dead worker: its process is reaped (and its group's other FMUs fail)
        try:
            if self._dead is None and (self._closing or self._proc.poll() is None):
                failed = True  # until the worker answers the close
                try:
                    if not self._closing:
                        self._close_request()
                    reply = self._recv(CLOSE_TIMEOUT)
                    if reply is not None and reply[:1] == OK and len(reply) > 1:
                        self._last_state = pickle.loads(reply[1:])
                        self.log = list(self._last_state.get("log", self.log))
                    failed = reply is None
                except (OSError, EOFError, ValueError, subprocess.TimeoutExpired):
                    pass
        except BaseException:  # close must not raise (KeyboardInterrupt included): kill and clean up
            failed = True
        finally:
            with contextlib.suppress(Exception):
                self._conn.close()
            _GROUP.leave(self)
            self._release_buffer()
            _LIVE.discard(self)
            if self._host.release(failed):  # the last component of the process: ended, its folder removed
                tail = self._stderr_tail() if self._dead is None else ""
                if tail.strip():
                    with contextlib.suppress(Exception):
                        sys.stderr.write(tail if tail.endswith("\n") else tail + "\n")
                self._host.cleanup_files()

    def _close_pending(self) -> None:
        """At close: the reply to the step in flight, dropped (the control block's, and its failure if any)."""
        if self._spin != 2:
            self._recv(CLOSE_TIMEOUT)
            return
        deadline = _time.monotonic() + CLOSE_TIMEOUT
        while self._q[W_REPLY] != self._seq:
            if _time.monotonic() > deadline or self._proc.poll() is not None:
                raise subprocess.TimeoutExpired("isolated FMU worker", CLOSE_TIMEOUT)
            _time.sleep(1e-4)
        if self._q[W_STATUS] != 0:
            self._recv(CLOSE_TIMEOUT)

    def _release_buffer(self) -> None:
        self._shm_in = self._shm_out = np.empty(0)
        for view in (self._q, self._d):
            if view is not None:
                view.release()
        self._q = self._d = None
        if self._mm is not None:
            with contextlib.suppress(BufferError, ValueError):
                self._mm.close()
            self._mm = None

    def __del__(self) -> None:
        if not getattr(self, "_closed", True) and not _IN_WORKER:  # never in a forked worker
            self.close()




def isolating_factory(isolate: Collection[str] | str, timeouts: Mapping[str, float | None] | None = None, *,
                      default_timeout: float | None = None, workers: Mapping[str, str | None] | None = None,
                      fallback: Callable[[str, Any, Path], Any] | None = None) -> Callable[[str, Any, Path], Any]:
    """A slave factory for :class:`orchestration.execution.Execution` that isolates some components.

    Parameters
    ----------
    isolate : collection of str, or ``"all"``
        Components hosted in worker processes.
    timeouts : mapping of str to float, optional
        Per-component call time limit, s (isolated components only).
    default_timeout : float, optional
        Call time limit of the isolated components without their own, s.
    workers : mapping of str to str, optional
        Worker group of each isolated component (those of one group share a worker process; absent or
        None: a process of its own).
    fallback : callable, optional
        Factory of the other components (default: :class:`~orchestration.slave.FMUSlave`).
    """
    timeouts, workers = dict(timeouts or {}), dict(workers or {})

    def factory(name: str, instance: Any, fmu: Path) -> Any:
        if isolate == "all" or name in isolate:
            return IsolatedSlave(name, fmu, instance.interface, timeout=timeouts.get(name, default_timeout),
                                 worker=workers.get(name))
        if fallback is not None:
            return fallback(name, instance, fmu)
        from .slave import FMUSlave

        return FMUSlave(name, fmu, instance.interface)

    return factory


def isolate_option(item: str, components: Collection[str], file: str | None = None) -> list[tuple[str, str | None]]:
    """The components named by one ``--isolate NAME[:WORKER]``, each with its worker group (None: a process of its
    own). NAME is a component, ``all`` or a pattern (``fnmatch``: ``*_2``); a component named with a colon is
    taken whole.

    Raises
    ------
    ScenarioError
        An unknown component or a pattern that matches none (with the nearest names), a bad worker name.
    """
    import fnmatch

    from .errors import ScenarioError, suggest
    from .scenario import WORKER_NAME, WORKER_NAME_RULE

    name, worker = item, None
    if item not in components and ":" in item:
        name, worker = item.rsplit(":", 1)
        if not WORKER_NAME.fullmatch(worker):
            raise ScenarioError(f"--isolate {item}: the worker group must be {WORKER_NAME_RULE}, got {worker!r}",
                                file=file, variable="--isolate")
    if not name:
        raise ScenarioError(f"--isolate {item!r}: expected NAME[:WORKER] (NAME a component, 'all', 'auto' or a "
                            "pattern such as '*_2')", file=file, variable="--isolate")
    if name == "all":
        targets = list(components)
    elif name in components:
        targets = [name]
    elif any(c in name for c in "*?["):
        targets = [c for c in components if fnmatch.fnmatchcase(c, name)]
        if not targets:
            raise ScenarioError(f"--isolate: the pattern '{name}' matches no component", file=file, component=name,
                                suggestions=suggest(name, [*components, "all"]))
    else:
        raise ScenarioError(f"--isolate: unknown component '{name}'", file=file, component=name,
                            suggestions=suggest(name, [*components, "all"]))
    return [(t, worker) for t in targets]


AUTO_GROUP = "auto"
"""Name stem of the worker groups of ``--isolate auto`` (``auto_1``, ``auto_2``, ...)."""


def automatic_groups(sc: Any, cpus: int | None = None) -> tuple[dict[str, str], str | None]:
    """``--isolate auto``: the worker group of each component to isolate, or why none is (one line).

    Under Jacobi the system's independent parts (:func:`~orchestration.placement.independent_parts`:
    the components that exchange no value, e.g. a fleet's vehicles) are spread over as many bins as the
    master may use CPUs (``cpus``, default its affinity mask; :func:`~orchestration.placement.partition`):
    the smallest bin (the first of equals) stays in the master's process, which also routes and records
    every value; each other one is the worker group ``auto_K``, which the placement policy moves to a
    CPU of its own. Nothing is isolated under Gauss-Seidel (it steps one
    component at a time: workers would only add round trips), on one CPU, or for a system of one part.
    """
    from itertools import pairwise

    from .names import split_known

    if cpus is None:
        cpus = placement.usable_cpus()
    if sc.simulation.algorithm != "jacobi":
        return {}, (f"--isolate auto: nothing isolated under {sc.simulation.algorithm} (it steps one component at "
                    "a time); use --algorithm jacobi to step the system's independent parts in parallel")
    names = list(sc.components)
    links: list[tuple[str, str]] = []
    for conn in sc.connections:
        ends = [split_known(text, names) for text in (*conn.src, *conn.dst)]
        comps = [e[0] for e in ends if e is not None]
        links += pairwise(comps)
    parts = placement.independent_parts(names, links)
    if cpus < 2 or len(parts) < 2:
        why = "one CPU to run on" if cpus < 2 else "the system is one connected part"
        return {}, f"--isolate auto: nothing isolated ({why}: no parts to step in parallel)"
    bins = placement.partition(parts, cpus)
    here = min(range(len(bins)), key=lambda k: len(bins[k]))  # the master also routes and records: the smallest
    others = [b for k, b in enumerate(bins) if k != here]
    return {c: f"{AUTO_GROUP}_{k}" for k, members in enumerate(others, 1) for c in members}, None


def isolated_components(system: Any) -> dict[str, float | None]:
    """Components of ``system`` whose scenario table says ``isolation = "process"``, with their call limit (s)."""
    sc = system.scenario
    default = getattr(sc.simulation, "call_timeout", None)
    out: dict[str, float | None] = {}
    for name in system.instances:
        spec = sc.components[name]
        if getattr(spec, "isolation", "none") == "process":
            own = getattr(spec, "call_timeout", None)
            out[name] = own if own is not None else default
    return out


def factory_for_system(system: Any, fallback: Callable[[str, Any, Path], Any] | None = None
                       ) -> Callable[[str, Any, Path], Any] | None:
    """The slave factory that isolates the components ``system`` asks to isolate (None when none)."""
    isolated = isolated_components(system)
    if not isolated:
        return None
    workers = {name: getattr(system.scenario.components[name], "worker", None) for name in isolated}
    return isolating_factory(set(isolated), isolated, workers=workers, fallback=fallback)


class InProcessWatchdog:
    """Warns when an FMU hosted in the master's process does not return from a call within ``limit`` s.

    A hung call in the master's process cannot be stopped from another thread; the watchdog can
    only say so, once, naming the component and the time, and tell the user to isolate it (then
    the same limit kills the worker and the run ends as a fault with partial results). It watches
    an :class:`~orchestration.execution.Execution`: its algorithm's current component and the
    slaves' times; a thread, started and stopped as a context manager.
    """

    def __init__(self, execution: Any, limit: float, *, stream: Any = None, poll: float = 0.2) -> None:
        import threading

        self.execution = execution
        self.limit = float(limit)
        self.stream = stream
        self.poll = poll
        self.warned: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="uuv-cosim-watchdog", daemon=True)

    def __enter__(self) -> InProcessWatchdog:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _signature(self) -> tuple:
        ex = self.execution
        alg = getattr(ex, "algorithm", None)
        slaves = dict(getattr(ex, "slaves", {}))
        return (getattr(alg, "current", None), len(slaves),
                tuple(getattr(s, "time", None) for s in slaves.values()))

    def _watch(self) -> None:
        last, since = self._signature(), _time.monotonic()
        while not self._stop.wait(self.poll):
            sig = self._signature()
            if sig != last:
                last, since = sig, _time.monotonic()
                continue
            current = sig[0]
            slave = dict(getattr(self.execution, "slaves", {})).get(current) if current else None
            if self.warned is None and slave is not None and not isinstance(slave, IsolatedSlave) \
                    and _time.monotonic() - since > self.limit:
                self.warned = current
                t = getattr(slave, "time", None)
                at = f" (from t={t:.9g} s)" if isinstance(t, float) else ""
                msg = (f"warning: component '{current}' has not returned from its FMI call for {self.limit:g} s{at}. "
                       "It is hosted in the master's process, where a hung call cannot be stopped: end the run "
                       "(Ctrl-C, or SIGKILL if the FMU ignores it) and run the component isolated "
                       f"(--isolate {current}, or isolation = \"process\" in its scenario table) with a call "
                       "time limit, which turns a hang into a fault with the results up to it.")
                with contextlib.suppress(Exception):
                    print(msg, file=self.stream or sys.stderr, flush=True)
                recorder = getattr(self.execution, "recorder", None)
                with contextlib.suppress(Exception):  # the rows up to the hung call on disk, whatever ends the run
                    if recorder is not None:
                        recorder.flush()
