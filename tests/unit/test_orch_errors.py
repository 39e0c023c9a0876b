"""FMUCallError: the FMU's own explanation heads the message (orchestration.errors.fmu_reason)."""

from __future__ import annotations

import pytest

from orchestration.errors import FMUCallError, fmu_reason

# what orchestration.slave captures from a pythonfmu FMU refusing a parameter at exitInitializationMode
PYTHONFMU_LOG = [
    "[OK] logAll UUVPlant: setting up",
    "[ERROR] logStatusError UUVPlant: initialisation failed: VehicleParams: parameter 'm' must be > 0, got 0.0",
    "[FATAL] Fatal py exception encountered: [exitInitializationMode] PyObject_CallMethod",
]


def test_the_fmu_message_is_the_first_line_and_the_call_the_second() -> None:
    err = FMUCallError(component="plant", call="fmi2ExitInitializationMode", time=0.0, status=4, log=PYTHONFMU_LOG)
    lines = str(err).splitlines()
    assert lines[0] == ("component 'plant': UUVPlant: initialisation failed: VehicleParams: parameter 'm' must be "
                        "> 0, got 0.0")
    assert lines[1] == "component 'plant': fmi2ExitInitializationMode returned status 4 (fatal) at t=0 s"
    assert lines[2] == "FMU log (most recent last):" and lines[3:] == [f"  {m}" for m in PYTHONFMU_LOG]
    assert err.fmu_message == lines[0].removeprefix("component 'plant': ")


@pytest.mark.parametrize(("log", "reason"), [
    # the first of the trailing failure messages; the master's own notes and a tool's generic follow-up skipped
    (["[ERROR] logStatusError A: first", "[OK] fine", "[ERROR] B: second", "[FATAL] generic",
      "[master] fmi2Terminate failed"], "B: second"),
    # a category that is not an FMI log category is part of the message
    (["[DISCARD] solver step rejected"], "solver step rejected"),
    (["[ERROR] logEvents x\ndetail on line two"], "x"),
    # no failure message at the end of the log: none
    (["[ERROR] old trouble", "[WARNING] logStatusWarning slow"], None),
    ([], None),
])
def test_fmu_reason_picks_the_explanation_of_the_failed_call(log: list[str], reason: str | None) -> None:
    assert fmu_reason(log) == reason


def test_without_an_fmu_explanation_the_call_stays_the_first_line() -> None:
    err = FMUCallError(component="c", call="fmi2DoStep(t=1, h=0.01)", time=1.0, status=2, log=["[OK] stepping"])
    assert str(err).splitlines()[0] == "component 'c': fmi2DoStep(t=1, h=0.01) returned status 2 (discard) at t=1 s"
    assert err.fmu_message is None
    # a master-side reason (a crashed worker, a time limit) keeps the first line even with an FMU error logged
    err = FMUCallError(component="c", call="fmi2DoStep", time=1.0, status=None, log=["[ERROR] dying"],
                       reason="crashed the process hosting the FMU (signal 11, SIGSEGV)")
    assert str(err).splitlines()[0] == ("component 'c': fmi2DoStep crashed the process hosting the FMU (signal 11, "
                                        "SIGSEGV) at t=1 s")


def test_control_characters_are_escaped_in_every_message() -> None:
    """A name or an FMU message with a newline or a terminal escape cannot split a message's line or drive the
    terminal: the escapes are Python's own (``ascii``), so the text stays readable and unambiguous."""
    from orchestration.errors import ScenarioError, SimulationFault, printable, terminal_safe

    hostile = "kind\x1b[2J\nx\u202e\x7f\x85"
    assert printable(hostile) == "kind\\x1b[2J\\nx\\u202e\\x7f\\x85"
    assert terminal_safe("a\tb\r\n" + hostile) == "a\tb\r\nkind\\x1b[2J\nx\\u202e\\x7f\\x85"
    assert printable("véhicule 水下 ok") == "véhicule 水下 ok"  # printable text is left alone
    err = ScenarioError("has no variable 'v\n'", file="s.toml", component="c\x1b", variable="v\n",
                        suggestions=["w\r"])
    assert str(err) == "s.toml, component 'c\\x1b', variable 'v\\n': has no variable 'v\\n'; did you mean 'w\\r'?"
    assert str(SimulationFault("line one \x1b[31m\nline two\x07")) == "line one \\x1b[31m\nline two\\x07"
    fault = FMUCallError(component="c", call="fmi2DoStep", time=1.0, status=3,
                         log=["[ERROR] logStatusError bad \x1b]0;title\x07 thing\nsecond line"])
    first, second, *rest = str(fault).split("\n")
    assert first == "component 'c': bad \\x1b]0;title\\x07 thing"  # the first line of the FMU's message
    assert second == "component 'c': fmi2DoStep returned status 3 (error) at t=1 s"
    assert rest == ["FMU log (most recent last):",
                    "  [ERROR] logStatusError bad \\x1b]0;title\\x07 thing\\nsecond line"]


def test_limits_of_the_machine_are_named_and_other_errors_are_not() -> None:
    import errno

    from orchestration.errors import ResultsWriteError, machine_limit

    assert machine_limit(MemoryError()) == "out of memory (the machine's, or ulimit -v): the command stopped"
    said = machine_limit(OSError(errno.EMFILE, "Too many open files", "/lib/x.py"))
    assert said == ("Too many open files (/lib/x.py): a limit of this machine or account was reached "
                    "(open files: ulimit -n)")
    assert "ulimit -u" in machine_limit(BlockingIOError(errno.EAGAIN, "Resource temporarily unavailable"))
    assert machine_limit(OSError(errno.ENOENT, "No such file or directory")) is None
    assert machine_limit(KeyError("x")) is None
    # a limit met writing the results is their write error; met elsewhere, the run's fault
    full = ResultsWriteError(OSError(errno.ENOSPC, "No space left on device", "/out/signals.csv"), "/out")
    assert full.writing and str(full) == "/out/signals.csv: cannot write the results: No space left on device"
    other = ResultsWriteError(OSError(errno.EMFILE, "Too many open files", "/lib/x.py"), "/out")
    assert not other.writing and str(other).startswith("the run stopped: Too many open files (/lib/x.py)")
