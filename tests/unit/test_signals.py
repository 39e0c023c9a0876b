"""SIGTERM handled like SIGINT (orchestration.signals), in a child process so that the test session is untouched."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import os, signal, sys, time
    from orchestration import signals
    signals.install()
    mode = sys.argv[1]
    flagged = []
    if mode == "handler":
        signal.signal(signal.SIGINT, lambda s, f: flagged.append(int(s)))
    try:
        print("ready", flush=True)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not flagged:
            time.sleep(0.01)
        print("flagged", flagged, signals.signal_name(), signals.exit_status(), flush=True)
    except KeyboardInterrupt:
        print("KeyboardInterrupt", signals.signal_name(), signals.exit_status(), flush=True)
""")


def _send(mode: str, signum: int) -> str:
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, mode], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signum)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0
    return out.strip()


@pytest.mark.parametrize(("signum", "name", "status"),
                         [(signal.SIGINT, "SIGINT", 130), (signal.SIGTERM, "SIGTERM", 143),
                          (signal.SIGHUP, "SIGHUP", 129), (signal.SIGXCPU, "SIGXCPU", 152)])
def test_sigterm_and_sigint_raise_keyboard_interrupt_by_default_and_are_named(signum: int, name: str,
                                                                             status: int) -> None:
    assert _send("default", signum) == f"KeyboardInterrupt {name} {status}"


def test_sigterm_reaches_the_sigint_handler_in_place() -> None:
    # the execution's handler only sets a flag: SIGTERM must do the same, and be recorded as SIGTERM
    assert _send("handler", signal.SIGTERM) == f"flagged [{int(signal.SIGINT)}] SIGTERM 143"


def test_the_guards_forwarded_sigint_gets_through_a_handler_that_swallows_sigint() -> None:
    """OSQP takes SIGINT over in C during a solve, behind Python's back (a Ctrl-C then is lost); the guard
    forwards a Ctrl-C as FORWARDED_SIGINT, which reaches Python's SIGINT handler and is recorded as SIGINT."""
    script = SCRIPT.replace('if mode == "handler":', 'if mode == "swallow":\n'
                            '    import ctypes\n'
                            '    ctypes.CDLL(None).signal(signal.SIGINT, 1)  # C-level SIG_IGN\n'
                            'if mode == "handler":')
    proc = subprocess.Popen([sys.executable, "-c", script, "swallow"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGINT)  # swallowed, as by OSQP
    proc.send_signal(signal.SIGUSR1)  # FORWARDED_SIGINT
    out, _ = proc.communicate(timeout=30)
    assert out.strip() == "KeyboardInterrupt SIGINT 130"


def test_a_given_signal_number_is_named_by_the_standard_library_or_by_its_number() -> None:
    """The rule every crash message uses (isolation, guard, sweep): ``signal.Signals`` name, else 'signal N'."""
    from orchestration.signals import signal_name

    assert signal_name(int(signal.SIGSEGV)) == signal.Signals.SIGSEGV.name == "SIGSEGV"
    assert signal_name(int(signal.SIGKILL)) == "SIGKILL"
    unknown = max(int(s) for s in signal.Signals) + 1
    assert signal_name(unknown) == f"signal {unknown}"


@pytest.mark.parametrize(("signum", "name"), [(signal.SIGTERM, "SIGTERM"), (signal.SIGUSR1, "SIGINT")])
def test_a_sigint_inherited_ignored_does_not_make_sigterm_or_the_forwarded_sigint_ignored(signum: int,
                                                                                         name: str) -> None:
    """A non-interactive shell starts a background command with SIGINT ignored; SIGTERM (and the guard's
    forwarded SIGINT, SIGUSR1) must still stop it."""
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, "default"], stdout=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signum)
    out, _ = proc.communicate(timeout=30)
    assert out.strip() == f"KeyboardInterrupt {name} {130 if name == 'SIGINT' else 143}"


def test_a_hangup_ignored_by_nohup_stays_ignored() -> None:
    """``nohup uuv-cosim run ...``: the user asked the command to outlive its terminal; a SIGHUP changes nothing."""
    script = SCRIPT.replace("signals.install()", "signal.signal(signal.SIGHUP, signal.SIG_IGN)\nsignals.install()")
    proc = subprocess.Popen([sys.executable, "-c", script, "default"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGHUP)
    proc.send_signal(signal.SIGTERM)  # and the next signal still stops it, named as itself
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert out.strip() == "KeyboardInterrupt SIGTERM 143"


def test_a_run_under_way_gets_the_interrupt_whatever_handles_sigint() -> None:
    """An in-process FMU set SIGINT to SIG_IGN: SIGTERM then raised KeyboardInterrupt wherever the main thread was,
    inside another pythonfmu FMU's doStep once (reported as that FMU's fatal error). Within stopping_with the run's
    own handler gets it, and nothing is raised."""
    script = SCRIPT.replace('if mode == "handler":', 'if mode == "stopper":\n'
                            '    signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                            '    within = signals.stopping_with(lambda s, f: flagged.append(int(s)))\n'
                            '    within.__enter__()\n'
                            'if mode == "handler":')
    proc = subprocess.Popen([sys.executable, "-c", script, "stopper"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert out.strip() == f"flagged [{int(signal.SIGINT)}] SIGTERM 143"
