"""SIGTERM, SIGHUP and SIGXCPU handled like SIGINT, for every command (``run``, ``compare``, ``sweep``).

A batch scheduler, ``timeout`` or ``kill`` sends SIGTERM; a user at a terminal, SIGINT; a terminal
or ssh session that closes, SIGHUP (which killed a run on the spot, its manifest left "running"); a
soft CPU-time limit reached (``ulimit -t``, a scheduler's), SIGXCPU. The project treats them alike:
:func:`install` (called once by the command line) sets a SIGTERM, SIGHUP and SIGXCPU handler that
hands the signal to whatever handles SIGINT at that moment: the execution's handler (the run stops
at the end of the current step, writes its partial results and cleans up), or Python's default one
(``KeyboardInterrupt``, which every command turns into a clean stop). The signal received is
recorded, so that messages and the exit status name it: :func:`received`, :func:`exit_status` (130
for SIGINT, 143 for SIGTERM, 129 for SIGHUP, 152 for SIGXCPU: 128 + the signal number, the shell's
convention). :data:`FORWARDED_SIGINT` (the command line's guard delivers a Ctrl-C with it) is
handled as SIGINT.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["FORWARDED", "FORWARDED_SIGINT", "exit_status", "install", "received", "reset", "signal_name", "stands_for",
           "stopping_with"]

_RECEIVED: list[int] = []


FORWARDED_SIGINT = signal.SIGUSR1
"""How the command line's guard delivers a SIGINT to its run (:mod:`orchestration.guard`): a signal
no library takes over. OSQP installs its own SIGINT handler during a solve and swallows a Ctrl-C that
lands then (the run went on and ended "ok"); this one always reaches the handler in place."""
FORWARDED: dict[int, int] = {signal.SIGINT: FORWARDED_SIGINT, signal.SIGTERM: signal.SIGUSR2,
                             signal.SIGHUP: signal.SIGRTMIN + 1}
"""The signal the guard delivers each interrupt it receives as: none an FMU is likely to take over (an in-process
FMU that set SIGTERM to SIG_IGN swallowed a forwarded SIGTERM: the run went on, and was killed at the end of the
grace period as if hung). Each is recorded as the interrupt it stands for."""
_STANDS_FOR = {forwarded: original for original, forwarded in FORWARDED.items()}


_STOPPERS: list[Callable[[int, Any], None]] = []
"""The handlers of the runs under way (:func:`stopping_with`), latest last: an interrupt goes to the latest."""


@contextlib.contextmanager
def stopping_with(handler: Callable[[int, Any], None]) -> Iterator[None]:
    """Within: SIGTERM, SIGHUP, SIGXCPU and the guard's forwarded interrupts call ``handler`` (a run's: it sets a
    flag, the run stops at the end of its step) whatever handles SIGINT then. An in-process FMU that set SIGINT
    to SIG_IGN made them raise KeyboardInterrupt instead, which could land inside another in-process pythonfmu
    FMU's doStep and be reported as that FMU's fatal error."""
    _STOPPERS.append(handler)
    try:
        yield
    finally:
        _STOPPERS.remove(handler)


def _on_sigterm(signum: int, frame: Any) -> None:
    _RECEIVED.append(stands_for(signum))
    if _STOPPERS:
        _STOPPERS[-1](signal.SIGINT, frame)
        return
    handler = signal.getsignal(signal.SIGINT)
    # a SIGINT ignored (inherited: a command started in the background by a non-interactive shell) does not make
    # SIGTERM and the guard's forwarded SIGINT ignored: both stop the command, as a KeyboardInterrupt
    if callable(handler) and handler not in (signal.default_int_handler, _record_sigint):
        handler(signal.SIGINT, frame)
        return
    raise KeyboardInterrupt


def _record_sigint(signum: int, frame: Any) -> None:
    _RECEIVED.append(signum)
    signal.default_int_handler(signum, frame)


def install() -> None:
    """Route SIGTERM and SIGHUP to the current SIGINT handler and record SIGINT too (main thread only; idempotent).

    A SIGHUP inherited as ignored (``nohup``) stays ignored: the user asked the command to outlive its terminal."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, _on_sigterm)
    signal.signal(signal.SIGXCPU, _on_sigterm)  # the soft CPU-time limit reached (ulimit -t, a batch scheduler's)
    if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
        signal.signal(signal.SIGHUP, _on_sigterm)
    for forwarded in FORWARDED.values():
        signal.signal(forwarded, _on_sigterm)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _record_sigint)


def stands_for(signum: int) -> int:
    """The interrupt a signal the guard forwarded stands for (:data:`FORWARDED`); any other signal itself."""
    return _STANDS_FOR.get(signum, signum)


def note(signum: int) -> None:
    """Record ``signum`` as received (for handlers installed elsewhere, e.g. the execution's)."""
    _RECEIVED.append(signum)


def received() -> int | None:
    """The last SIGINT/SIGTERM/SIGHUP received since :func:`reset` (None: none)."""
    return _RECEIVED[-1] if _RECEIVED else None


def reset() -> None:
    """Forget the signals received (tests)."""
    _RECEIVED.clear()


def signal_name(signum: int | None = None) -> str:
    """``SIGINT``/``SIGTERM`` (default: of the last signal received; SIGINT when none)."""
    s = received() if signum is None else signum
    try:
        return signal.Signals(s if s is not None else signal.SIGINT).name
    except ValueError:
        return f"signal {s}"


def exit_status(signum: int | None = None) -> int:
    """128 + the signal number: 130 after SIGINT (also when none was recorded), 143 after SIGTERM."""
    s = received() if signum is None else signum
    return 128 + int(s if s is not None else signal.SIGINT)
