"""Worker process of an isolated FMU: :func:`forked_main` (forked from the master) or :func:`main` (a new interpreter).

Started by :class:`orchestration.isolation.IsolatedSlave`, never by hand, with its end of a Unix
socket pair (for :func:`main`: its descriptor ``FD`` on the command line). Messages are framed by
:class:`Channel` (a 4-byte length, then the bytes). The worker hosts one FMU with
:class:`orchestration.slave.FMUSlave` and serves the parent's commands, one reply per command:

- pickled tuples ``(name, *args)`` for the slow calls: ``load``, ``bind`` (the file descriptor
  of the shared value buffer comes with it, ``SCM_RIGHTS``), ``initialize``,
  ``exit_initialization``, ``set_values``, ``get_values``, ``state``, ``close``;
- the hot path, packed bytes ``op, dirty, t, h`` (:data:`HOT`): ``STEP`` is set the inputs (when
  ``dirty``), ``doStep(t, h)``, get the outputs, all in one round trip, replied with the step's
  result and the slave's time (:data:`STEP_REPLY`), or ``GET_FAILED`` when only the get failed
  (the master raises that error at its ``get``, where in-process hosting raises it); ``GET`` is
  set (when dirty) and get.

The value buffer is shared memory (a ``memfd``): float64 ``[inputs | outputs]``; the FMUSlave is
bound to views of it, so its batched FMI calls read and write the shared pages in place.
Replies: ``b"\\x00"`` (done) or ``b"\\x01"`` + a pickled description of the exception, which the
parent turns back into the same exception (:func:`describe_exception`).

The worker ignores SIGINT (the parent decides what an interrupt means), dies with its parent
(``PR_SET_PDEATHSIG``) and, after closing its FMU, ends: a forked worker with ``os._exit`` (never
the master's cleanups), a new interpreter with the exit policy of the command line
(:func:`orchestration.process_exit.exit_process`: pythonfmu 0.7's interpreter teardown can abort
after failed FMU calls).
"""

from __future__ import annotations

import contextlib
import mmap
import os
import pickle
import signal
import struct
import sys
from typing import Any, NoReturn

HOT = struct.Struct("<BBdd")
"""Hot-path command: opcode, dirty flag (inputs changed since the last call), t (s), h (s)."""
OP_STEP, OP_GET = 1, 2
OK, ERROR, GET_FAILED = b"\x00", b"\x01", b"\x02"
STEP_REPLY = struct.Struct("<Bd")
"""After ``OK`` in the reply to STEP: the slave's ``step`` result (1: the FMU asked to end) and its time, s."""
SLOW = 0xFF
"""First byte of a pickled slow command (never a hot opcode)."""


def describe_exception(exc: BaseException) -> dict[str, Any]:
    """A picklable description of ``exc``: class, message and the attributes of the project's faults."""
    attrs = {k: getattr(exc, k) for k in ("component", "time", "call", "status", "log", "variables", "file",
                                          "variable", "suggestions", "detail") if hasattr(exc, k)}
    return {"module": type(exc).__module__, "cls": type(exc).__qualname__, "message": str(exc),
            "attrs": attrs}


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent ends (no orphan worker is left hanging)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before prctl
            os._exit(3)
    except (OSError, AttributeError):  # not Linux: the EOF on the socket still ends the worker
        pass


FRAME = struct.Struct("<i")
"""Length prefix of every message on the socket (bytes that follow)."""
HOT_FRAME = struct.Struct("<iBBdd")
"""A hot-path command with its length prefix (:data:`FRAME` + :data:`HOT`), packed in one call."""
STEP_FRAME = struct.Struct("<icBd")
"""The reply to a step that went well, with its length prefix (:data:`FRAME` + ``OK`` + :data:`STEP_REPLY`)."""
_CHUNK = 1 << 16


class Channel:
    """Framed messages over a Unix stream socket: one ``sendall`` per message, one read for a small one.

    The protocol is strictly one command, one reply, so a read never holds more than one message
    (the rest of a large one is read after). With ``fds``, descriptors sent with a message
    (``SCM_RIGHTS``) are collected in :attr:`fds` (the worker's end: the shared value buffer).
    """

    def __init__(self, sock: Any, fds: bool = False) -> None:
        import socket

        self.sock = sock
        self.fds: list[int] = []
        self._rest = b""
        self._anc = socket.CMSG_SPACE(4 * struct.calcsize("i")) if fds else 0
        self._scm = (socket.SOL_SOCKET, socket.SCM_RIGHTS)
        self._poller: Any = None

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, data: bytes, fds: list[int] | None = None) -> None:
        """Send one message (with descriptors ``fds``, if any)."""
        if fds:
            import socket

            socket.send_fds(self.sock, [FRAME.pack(len(data)) + data], fds)
        else:
            self.sock.sendall(FRAME.pack(len(data)) + data)

    def _read(self) -> bytes:
        if self._anc:
            data, anc, _, _ = self.sock.recvmsg(_CHUNK, self._anc)
            for level, kind, raw in anc:
                if (level, kind) == self._scm:
                    self.fds.extend(struct.unpack(f"{len(raw) // 4}i", raw[:len(raw) - len(raw) % 4]))
        else:
            data = self.sock.recv(_CHUNK)
        if not data:
            raise EOFError("the other end closed the connection")
        return data

    def wait(self, timeout: float | None) -> bool:
        """Whether a message (or the end) is there within ``timeout`` s (None: wait for ever)."""
        if self._rest or timeout is None:
            return True
        if self._poller is None:
            import select

            self._poller = select.poll()
            self._poller.register(self.sock.fileno(), select.POLLIN)
        return bool(self._poller.poll(timeout * 1000.0))

    def recv(self) -> bytes:
        """The next message (blocks); EOFError when the other end is gone."""
        if self._rest:
            data, self._rest = self._rest, b""
        else:
            data = self._read()
            if len(data) >= 4 and FRAME.unpack_from(data)[0] + 4 == len(data):  # the usual case: all of it
                return data[4:]
        while True:
            if len(data) >= 4:
                n = FRAME.unpack_from(data)[0] + 4
                if len(data) >= n:
                    if len(data) > n:
                        self._rest = data[n:]
                    return data[4:n]
            data += self._read()

    def close(self) -> None:
        for fd in self.fds:
            with contextlib.suppress(OSError):
                os.close(fd)
        self.fds = []
        self.sock.close()


class _Worker:
    """State of the worker: the slave and the shared buffer."""

    def __init__(self, conn: Channel) -> None:
        self.conn = conn
        self.slave: Any = None
        self.mm: mmap.mmap | None = None

    def load(self, name: str, fmu: str, interface: Any, options: dict[str, Any]) -> None:
        from .slave import FMUSlave

        self.slave = FMUSlave(name, fmu, interface, **options)

    def bind(self, reads: list, writes: list, check_finite: bool) -> None:
        import numpy as np

        if not self.conn.fds:
            raise ValueError("bind: the shared value buffer did not come with the command")
        fd = self.conn.fds.pop()
        n_in, n_out = len(writes), len(reads)
        self.mm = mmap.mmap(fd, max(8, 8 * (n_in + n_out)))
        os.close(fd)
        buf = np.frombuffer(self.mm, dtype=np.float64, count=n_in + n_out)
        self.slave.bind(reads, buf[n_in:], writes, buf[:n_in], check_finite)

    def serve(self) -> None:
        """Answer commands until ``close`` or the end of the connection."""
        conn = self.conn
        recv, send, sendall = conn.recv, conn.send, conn.sock.sendall
        unpack = HOT.unpack
        while True:
            try:
                msg = recv()
            except (EOFError, OSError):
                self.finish()
                return
            try:
                if msg[0] != SLOW:
                    op, dirty, t, h = unpack(msg)
                    slave = self.slave
                    if dirty:
                        slave.set()
                    if op != OP_STEP:
                        slave.get()
                        send(OK)
                        continue
                    end = slave.step(t, h)
                    done = STEP_REPLY.pack(bool(end), slave.time)
                    try:
                        slave.get()
                    except BaseException as exc:  # the step succeeded: the get's error belongs to get()
                        send(GET_FAILED + done + pickle.dumps(describe_exception(exc)))
                        continue
                    sendall(STEP_FRAME.pack(STEP_FRAME.size - 4, OK, bool(end), slave.time))
                    continue
                name, *args = pickle.loads(msg[1:])
                if name == "close":
                    self.finish()
                    send(OK)
                    return
                result = self.slow(name, args)
                send(OK + pickle.dumps(result))
            except BaseException as exc:  # every failure goes back to the parent, described
                send(ERROR + pickle.dumps(describe_exception(exc)))

    def slow(self, name: str, args: list) -> Any:
        s = self.slave
        if name == "load":
            return self.load(*args)
        if name == "bind":
            return self.bind(*args)
        if name == "initialize":
            return s.initialize(*args)
        if name == "exit_initialization":
            return s.exit_initialization()
        if name == "set_values":
            dirty, variables, values = args
            if dirty:
                s.set()
            return s.set_values(variables, values)
        if name == "get_values":
            dirty, variables = args
            if dirty:
                s.set()
            return s.get_values(variables)
        if name == "state":
            if s is None:
                return {"log": [], "warnings": 0, "status": 0}
            return {"log": list(s.log), "warnings": getattr(s, "warnings", 0), "status": getattr(s, "status", 0)}
        raise ValueError(f"unknown command {name!r}")

    def finish(self) -> None:
        if self.slave is not None:
            self.slave.close()
            self.slave = None


def _reset_signals() -> None:
    """The worker's signal handling: SIGINT ignored (the parent decides), the rest as in a fresh process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in ("SIGTERM", "SIGHUP", "SIGUSR1", "SIGUSR2", "SIGQUIT", "SIGPIPE"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
    with contextlib.suppress(ValueError, AttributeError):
        signal.set_wakeup_fd(-1)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_SETMASK, set())


def main(argv: list[str] | None = None) -> None:
    """Serve the parent on the socket whose descriptor is ``argv[0]``; ends the process."""
    args = sys.argv[1:] if argv is None else argv
    _reset_signals()
    _die_with_parent()
    import socket

    conn = Channel(socket.socket(fileno=int(args[0])), fds=True)
    status = 0
    try:
        _Worker(conn).serve()
    except BaseException:  # the parent sees the end of the connection and the status
        status = 4
    from .process_exit import exit_process

    exit_process(status)  # the exit policy of the command line (pythonfmu 0.7 teardown defect)


def forked_main(sock: Any, stderr_fd: int, tmp: str) -> NoReturn:
    """Entry of a worker forked from the master (:func:`os.fork`, no new interpreter to start): never returns.

    The child has a copy of the master's memory: it keeps only its socket ``sock`` and standard
    output, sends its standard error to ``stderr_fd``, extracts FMUs under ``tmp``, runs in a
    session of its own, never runs the master's cleanups or finalizers (it ends with
    :func:`os._exit`, which also avoids the pythonfmu 0.7 teardown defect) and never collects the
    master's objects (:func:`gc.freeze`).
    """
    status = 4
    try:
        import gc
        import tempfile

        gc.freeze()
        os.setsid()
        _reset_signals()
        _die_with_parent()
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(stderr_fd, 2)
        keep = sock.fileno()
        os.closerange(3, keep)
        os.closerange(keep + 1, 1 << 20)
        os.environ["TMPDIR"] = tmp
        tempfile.tempdir = None
        status = 0
        _Worker(Channel(sock, fds=True)).serve()
    except BaseException:  # the parent sees the end of the connection and the status
        status = 4
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)


if __name__ == "__main__":
    main()
