"""Worker process of an isolated FMU: :func:`forked_main` (forked from the master) or :func:`main` (a new interpreter).

Started by :class:`orchestration.isolation.IsolatedSlave`, never by hand, with its end of a Unix
socket pair, the host channel (for :func:`main`: its descriptor ``FD`` on the command line), on
which the master sends the socket of each FMU the process is to host (:data:`ADOPT`; one FMU, or
the FMUs of a worker group: :class:`_Host`). Messages are framed by :class:`Channel` (a 4-byte
length, then the bytes). Each FMU is hosted with :class:`orchestration.slave.FMUSlave`
(:class:`_Worker`), which serves the parent's commands on its own socket, one reply per command:

- pickled tuples ``(name, *args)`` for the slow calls: ``load``, ``bind`` (the descriptors of the
  shared value buffer and of two pipes come with it, ``SCM_RIGHTS``: its reply and every later
  message travel on the pipes, :meth:`Channel.use_pipes`), ``initialize``,
  ``exit_initialization``, ``set_values``, ``get_values``, ``state``, ``close`` (replied with the state
  before it);
- the hot path, packed bytes ``op, dirty, t, h`` (:data:`HOT`): ``STEP`` is set the inputs (when
  ``dirty``), ``doStep(t, h)``, get the outputs, all in one round trip, replied with the step's
  result and the slave's time (:data:`STEP_REPLY`), or ``GET_FAILED`` when only the get failed
  (the master raises that error at its ``get``, where in-process hosting raises it); ``GET`` is
  set (when dirty) and get.

The value buffer is shared memory (a ``memfd``): a control block of :data:`CTL_BYTES`, then float64
``[inputs | outputs]``; the FMUSlave is bound to views of it, so its batched FMI calls read and
write the shared pages in place. Spin mode (asked by the master with :data:`SPIN_AFTER` on a step,
when the placement policy has moved the worker to a CPU of its own): the master writes a step's
``dirty, t, h`` into the control block and then its sequence number; the worker, which watches
that number for :data:`WORKER_SPIN` s after each command, steps and writes the reply (status, end
request, time, then the reply's number); a failure's description still travels on the channel.
Whichever side sleeps on the channel says so in the block and the other sends :data:`WAKE`; as
"I sleep" and "a command is there" can pass each other (x86 orders a store before a later load
only with a fence), a sleeper looks at the block again every :data:`ASLEEP_POLL` s. Other commands
in spin mode are announced in the block (``OP_SOCKET``) and sent on the channel. The first
:data:`PROBE_STEPS` steps' CPU time is measured by the worker (the policy's input).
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
import time
from typing import Any, NoReturn

HOT = struct.Struct("<BBdd")
"""Hot-path command: opcode, dirty flag (inputs changed since the last call), t (s), h (s)."""
OP_STEP, OP_GET = 1, 2
OK, ERROR, GET_FAILED = b"\x00", b"\x01", b"\x02"
STEP_REPLY = struct.Struct("<Bd")
"""After ``OK`` in the reply to STEP: the slave's ``step`` result (1: the FMU asked to end) and its time, s."""
SLOW = 0xFF
"""First byte of a pickled slow command (never a hot opcode)."""
WAKE = b"\x03"
"""A message that only wakes the other end (spin mode: it was asleep on the socket); read and dropped."""
ADOPT = b"\x04"
"""Host-channel message: host the component whose socket comes with it (``SCM_RIGHTS``); followed by
:data:`SOLO` for the only component of a process of its own (no worker group)."""
SOLO = b"\x01"

# The control block at the start of the shared buffer (uint64 / float64 slots; the values follow it).
# The master writes the first cache lines, the worker the ones from W_REPLY on (never the same line).
CTL_BYTES = 256
C_SEQ, C_OP, C_DIRTY, C_T, C_H, C_MASTER_ASLEEP, C_POLL = range(7)
W_REPLY, W_STATUS, W_END, W_TIME, W_ASLEEP, W_BUSY, W_STEPS = range(16, 23)
OP_SOCKET = 3
AHEAD_POLL = 30e-6
"""s: the interval at which a worker in poll mode (``C_POLL``: an FMU stepped a base step ahead, on a CPU of
its own) looks at its control block, sleeping in between: the master then makes no system call to start its
steps (waking a sleeping process on an idle virtual CPU costs the master about as much as a round trip)."""
SPIN_AFTER = 0x10
"""Flag of a hot opcode on the socket: after this step, the worker takes its commands from the control block."""
"""Control-block opcode: the command is the next message on the socket (a slow call, a get)."""
PROBE_STEPS = 100
"""Steps whose CPU time the worker measures (W_BUSY, s, over W_STEPS): the placement policy's input."""
WORKER_SPIN = 2e-3
"""s: how long a worker in spin mode watches the control block for the next command before it sleeps."""
ASLEEP_POLL = 1e-3
"""s: the longest sleep of a side in spin mode before it looks at the control block again (a wake-up
message lost to the race between "I sleep" and "a command is there" costs at most this)."""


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


_SLACK_SET = False


def _fine_timer_slack() -> None:
    """Sleeps of this process end within ~1 µs of their time (Linux's timer slack; 50 µs by default), once."""
    global _SLACK_SET
    if _SLACK_SET:
        return
    _SLACK_SET = True
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(29, 1000)  # PR_SET_TIMERSLACK, ns
    except (OSError, AttributeError):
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
        self._rfd = self._wfd = -1  # the pipes, once :meth:`use_pipes` switched to them
        self.put: Any = sock.sendall  # write bytes whole (the hot path's framed messages)
        self.take: Any = sock.recv    # read at most n bytes

    def use_pipes(self, rfd: int, wfd: int) -> None:
        """From now on read the messages from pipe ``rfd`` and write them to pipe ``wfd``: a round trip costs
        ~2 µs less than through the socket (Linux, same CPU), which still carried the descriptors. The
        pipes are closed with the channel."""
        import functools

        self._rfd, self._wfd = rfd, wfd
        self._anc = 0
        self._poller = None
        self.put = functools.partial(_write_all, wfd)
        self.take = functools.partial(os.read, rfd)

    def fileno(self) -> int:
        return self._rfd if self._rfd >= 0 else self.sock.fileno()

    def send(self, data: bytes, fds: list[int] | None = None) -> None:
        """Send one message (with descriptors ``fds``, if any: through the socket)."""
        if fds:
            import socket

            socket.send_fds(self.sock, [FRAME.pack(len(data)) + data], fds)
        else:
            self.put(FRAME.pack(len(data)) + data)

    def _read(self) -> bytes:
        if self._anc:
            data, anc, _, _ = self.sock.recvmsg(_CHUNK, self._anc)
            for level, kind, raw in anc:
                if (level, kind) == self._scm:
                    self.fds.extend(struct.unpack(f"{len(raw) // 4}i", raw[:len(raw) - len(raw) % 4]))
        else:
            data = self.take(_CHUNK)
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
            self._poller.register(self.fileno(), select.POLLIN)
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
        for fd in (*self.fds, self._rfd, self._wfd):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.fds = []
        self._rfd = self._wfd = -1
        self.sock.close()


def _write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` (a pipe: one write up to PIPE_BUF bytes, then as the reader takes them)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


class _Worker:
    """State of the worker: the slave and the shared buffer."""

    def __init__(self, conn: Channel) -> None:
        self.conn = conn
        self.slave: Any = None
        self.mm: mmap.mmap | None = None
        self.q: Any = None     # the control block as uint64 slots (memoryview), after bind
        self.d: Any = None     # ... and as float64 slots
        self.done = 0          # sequence number of the last command taken from the control block
        self.spin = False      # spin mode: commands come through the control block

    def load(self, name: str, fmu: str, interface: Any, options: dict[str, Any]) -> None:
        from .slave import FMUSlave

        self.slave = FMUSlave(name, fmu, interface, **options)

    def bind(self, reads: list, writes: list, check_finite: bool) -> None:
        import numpy as np

        if len(self.conn.fds) < 3:
            raise ValueError("bind: the shared value buffer and the pipes did not come with the command")
        fd, rfd, wfd = self.conn.fds[:3]
        del self.conn.fds[:3]
        self.conn.use_pipes(rfd, wfd)  # the reply to bind and every later message: through the pipes
        n_in, n_out = len(writes), len(reads)
        self.mm = mmap.mmap(fd, CTL_BYTES + 8 * (n_in + n_out))
        os.close(fd)
        ctl = memoryview(self.mm)[:CTL_BYTES]
        self.q, self.d = ctl.cast("Q"), ctl.cast("d")
        buf = np.frombuffer(self.mm, dtype=np.float64, count=n_in + n_out, offset=CTL_BYTES)
        self.slave.bind(reads, buf[n_in:], writes, buf[:n_in], check_finite)

    def serve(self) -> None:
        """Answer commands until ``close`` or the end of the connection."""
        while True:
            try:
                msg = self.next_command()
            except (EOFError, OSError):
                self.finish()
                return
            if msg is None:  # a step in the control block (spin mode)
                self.control_step()
            elif not self.handle(msg):
                return

    def next_command(self) -> bytes | None:
        """The next message on the socket, or None when the next command is a step in the control block.

        In spin mode (asked with :data:`SPIN_AFTER`) the worker watches the control block for
        :data:`WORKER_SPIN` s, then sleeps on the socket (flag ``W_ASLEEP``: the master then sends
        :data:`WAKE`), looking at the block again every :data:`ASLEEP_POLL` s.
        """
        q, conn = self.q, self.conn
        if not self.spin:
            msg = conn.recv()
            while msg == WAKE:
                msg = conn.recv()
            return msg
        while True:
            if q[C_SEQ] != self.done:
                self.done = q[C_SEQ]
                if q[C_OP] != OP_SOCKET:
                    return None
                msg = conn.recv()  # the command follows on the socket (sent after the sequence number)
                while msg == WAKE:
                    msg = conn.recv()
                return msg
            poll = self.d[C_POLL]
            if poll > 0.0:  # poll mode: nothing wakes this worker, it looks every `poll` s
                _fine_timer_slack()
                while q[C_SEQ] == self.done:
                    time.sleep(poll)
                continue
            clock = time.perf_counter
            until = clock() + WORKER_SPIN
            while q[C_SEQ] == self.done and clock() < until:
                pass
            if q[C_SEQ] != self.done:
                continue
            q[W_ASLEEP] = 1
            try:
                while q[C_SEQ] == self.done:
                    if conn.wait(ASLEEP_POLL):
                        msg = conn.recv()
                        if msg != WAKE:  # (never: in spin mode every command comes with a sequence number)
                            return msg
            finally:
                q[W_ASLEEP] = 0

    def handle(self, msg: bytes) -> bool:
        """Answer one message from the socket; False after ``close``."""
        conn = self.conn
        try:
            if msg[0] != SLOW:
                op, dirty, t, h = HOT.unpack(msg)
                if op & SPIN_AFTER:
                    op &= ~SPIN_AFTER
                    self.spin = self.q is not None
                slave = self.slave
                if dirty:
                    slave.set()
                if op != OP_STEP:
                    slave.get()
                    conn.send(OK)
                    return True
                end, failed = self.step_and_get(t, h)
                if failed is not None:
                    conn.send(GET_FAILED + STEP_REPLY.pack(bool(end), slave.time) + failed)
                else:
                    conn.put(STEP_FRAME.pack(STEP_FRAME.size - 4, OK, bool(end), slave.time))
                return True
            name, *args = pickle.loads(msg[1:])
            if name == "close":  # replied with the state before the close (one round trip for both)
                state = self.slow("state", [])
                self.finish()
                conn.send(OK + pickle.dumps(state))
                return False
            result = self.slow(name, args)
            conn.send(OK + pickle.dumps(result))
        except BaseException as exc:  # every failure goes back to the parent, described
            conn.send(ERROR + pickle.dumps(describe_exception(exc)))
        return True

    def step_and_get(self, t: float, h: float) -> tuple[bool, bytes | None]:
        """``doStep`` and the get of the outputs: (the end request, the pickled get error or None).

        The first :data:`PROBE_STEPS` steps' CPU time goes to ``W_BUSY`` (s) and ``W_STEPS``.
        """
        slave, q = self.slave, self.q
        probe = q is not None and q[W_STEPS] < PROBE_STEPS
        if probe:
            c0 = time.thread_time()
        end = slave.step(t, h)
        failed = None
        try:
            slave.get()
        except BaseException as exc:  # the step succeeded: the get's error belongs to get()
            failed = pickle.dumps(describe_exception(exc))
        if probe:
            self.d[W_BUSY] += time.thread_time() - c0
            q[W_STEPS] += 1
        return bool(end), failed

    def control_step(self) -> None:
        """The step in the control block (set when dirty, ``doStep``, get), replied in the block.

        A failure goes to the socket first (the master reads it there when ``W_STATUS`` says so),
        then the reply's sequence number; the master gets :data:`WAKE` if it sleeps.
        """
        q, d, conn = self.q, self.d, self.conn
        status, end = 0, False
        try:
            if q[C_DIRTY]:
                self.slave.set()
            end, failed = self.step_and_get(d[C_T], d[C_H])
            if failed is not None:
                conn.send(GET_FAILED + STEP_REPLY.pack(end, self.slave.time) + failed)
                status = 2
            else:
                d[W_TIME] = self.slave.time
        except BaseException as exc:
            conn.send(ERROR + pickle.dumps(describe_exception(exc)))
            status = 1
        q[W_END] = end
        q[W_STATUS] = status
        q[W_REPLY] = self.done
        if q[C_MASTER_ASLEEP]:
            conn.send(WAKE)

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


class _Host:
    """The worker process: the components it hosts (a :class:`_Worker` each, with its own socket and shared
    buffer) and the host channel on which the master sends the socket of each new one (:data:`ADOPT`, the
    descriptor with it). One component (:data:`SOLO`: served by its own loop), or several: a worker group
    (``worker = "NAME"``), whose FMUs step one after the other in this process while the master steps the
    others.

    Serves until the host channel is closed and every component is closed (or its socket ended).
    """

    def __init__(self, host: Channel) -> None:
        import select

        self.host: Channel | None = host
        self.members: dict[int, _Worker] = {}  # socket descriptor -> component
        self.solo: _Worker | None = None  # the only component of a process of its own (no group)
        self.poller = select.poll()
        self.poller.register(host.fileno(), select.POLLIN)
        self.changed = True  # a component came, went or changed its mode since the last look

    def serve(self) -> None:
        while self.host is not None or self.members:
            if self.solo is not None:  # the process's only component: its own loop, as fast as it gets
                self.solo.serve()
                return
            self.changed = False
            spinning = [m for m in self.members.values() if m.spin]
            if spinning and len(spinning) == len(self.members) and self._scan(spinning):
                continue
            for fd in self._ready(spinning):
                if self.host is not None and fd == self.host.fileno():
                    self._adopt()
                elif fd in self.members:
                    self._serve_one(self.members[fd])

    def _scan(self, spinning: list[_Worker]) -> bool:
        """Every component in spin mode: serve the commands of their control blocks in turn, until a component
        changes (True) or none came for :data:`WORKER_SPIN` s (False: then sleep)."""
        clock = time.perf_counter
        until = clock() + WORKER_SPIN
        while True:
            idle = True
            for m in spinning:
                if m.q[C_SEQ] != m.done:
                    self._serve_one(m)
                    idle = False
            if self.changed:
                return True
            if not idle:
                until = clock() + WORKER_SPIN
            elif clock() >= until:
                return False

    def _adopt(self) -> None:
        """The next message of the host channel: a component's socket, or the end (no more components)."""
        import select
        import socket

        host = self.host
        assert host is not None
        self.changed = True
        try:
            msg = host.recv()
        except (EOFError, OSError):
            self.poller.unregister(host.fileno())
            host.close()
            self.host = None
            return
        if msg[:1] == ADOPT and host.fds:
            fd = host.fds.pop(0)
            member = _Worker(Channel(socket.socket(fileno=fd), fds=True))
            if msg[1:] == SOLO and not self.members:
                self.solo = member
                return
            self.members[fd] = member
            self.poller.register(fd, select.POLLIN)

    def _drop(self, member: _Worker) -> None:
        fd = member.conn.fileno()
        self.members.pop(fd, None)
        with contextlib.suppress(KeyError, ValueError):
            self.poller.unregister(fd)
        member.conn.close()
        self.changed = True

    def _serve_one(self, member: _Worker) -> None:
        """Answer the commands of ``member`` there are: a step in its control block (spin mode), messages on
        its socket (wake-ups dropped)."""
        try:
            if member.spin and member.q[C_SEQ] != member.done:
                member.done = member.q[C_SEQ]
                if member.q[C_OP] != OP_SOCKET:
                    member.control_step()
                    return
                msg = member.conn.recv()  # the command announced in the block follows on the socket
                while msg == WAKE:  # after the wake-ups sent before it
                    msg = member.conn.recv()
                self._handle(member, msg)
                return
            while True:  # a message on the socket: a command (not in spin mode) or a wake-up
                msg = member.conn.recv()
                if msg != WAKE and not self._handle(member, msg):
                    return
                if not member.conn._rest:  # more read already (poll cannot tell): served now
                    return
        except (EOFError, OSError):
            member.finish()
            self._drop(member)

    def _handle(self, member: _Worker, msg: bytes) -> bool:
        """``member`` answers the command ``msg``; False when it is closed (dropped then)."""
        import select

        self.changed = True
        before = member.conn.fileno()
        if not member.handle(msg):
            self._drop(member)
            return False
        after = member.conn.fileno()
        if after != before:  # bind switched its channel to pipes: watch the new descriptor
            self.poller.unregister(before)
            self.poller.register(after, select.POLLIN)
            self.members[after] = self.members.pop(before)
        return True

    def _ready(self, spinning: list[_Worker]) -> list[int]:
        """Descriptors (host, components) with a command: blocks until there is one.

        Without a component in spin mode, a poll of the sockets. Otherwise (some components spin, or all
        of them had no command for :data:`WORKER_SPIN` s) the process sleeps on the sockets with each
        spinning block's ``W_ASLEEP`` set (the master then sends :data:`WAKE`), looking at the blocks
        every :data:`ASLEEP_POLL` s.
        """
        if self.host is not None and self.host._rest:
            return [self.host.fileno()]
        if not spinning:
            return [fd for fd, _ in self.poller.poll()]
        for m in spinning:
            m.q[W_ASLEEP] = 1
        try:
            while True:
                found = [m.conn.fileno() for m in spinning if m.q[C_SEQ] != m.done]
                found += [fd for fd, _ in self.poller.poll(0 if found else ASLEEP_POLL * 1000.0)]
                if found:
                    return list(dict.fromkeys(found))
        finally:
            for m in spinning:
                m.q[W_ASLEEP] = 0


def one_compute_thread() -> None:
    """One thread for the BLAS and OpenMP libraries this worker loads (those its FMU imports; environment).

    A worker is one of the run's processes sharing the CPUs, placed on one CPU: more threads there
    only compete. (The libraries the master had loaded before the fork keep its setting: limiting
    them here, with threadpoolctl, started their thread pools, whose threads then spin, and made
    the MPC's first steps slower.)
    """
    from .program import BLAS_THREAD_VARIABLES

    for name in BLAS_THREAD_VARIABLES:
        os.environ[name] = "1"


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
    one_compute_thread()
    import socket

    conn = Channel(socket.socket(fileno=int(args[0])), fds=True)
    status = 0
    try:
        _Host(conn).serve()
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
        one_compute_thread()
        tempfile.tempdir = None
        status = 0
        _Host(Channel(sock, fds=True)).serve()
    except BaseException:  # the parent sees the end of the connection and the status
        status = 4
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)


if __name__ == "__main__":
    main()
