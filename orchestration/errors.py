"""Exceptions and warnings of the orchestrator.

A small family built on the standard ones (like python-control's ``exception.py``):

- :class:`ScenarioError` (``ValueError``): a scenario, a connection or an FMU interface
  is invalid. Raised at load time, before any FMU is instantiated. Names the file, the
  component and the variable, and suggests the nearest valid names.
- :class:`ScenarioWarning` (``UserWarning``): a suspicious but runnable scenario (unit
  mismatch, unconnected inputs).
- :class:`SimulationFault` (``RuntimeError``): the run stopped before its stop time
  (an FMU call failed, an output was not finite, the run was interrupted).
- :class:`FMUCallError` (``SimulationFault``): an FMI call returned error, discard or
  fatal, or raised. Names the component, the time, the FMI function and quotes the
  FMU's own log; the FMU's own explanation, when it logged one, is the first line
  (``component 'plant': ... parameter 'm' must be > 0, got 0.0``), the call and its
  status the second (``component 'plant': fmi2ExitInitializationMode returned status 4
  ...``, the first line when the FMU logged no explanation).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

__all__ = [
    "FMUCallError",
    "NonFiniteOutputError",
    "ResultsWriteError",
    "ScenarioError",
    "ScenarioWarning",
    "SimulationFault",
    "SimulationInterrupted",
    "fmu_reason",
    "machine_limit",
    "printable",
    "suggest",
    "terminal_safe",
]


def suggest(name: str, candidates: Iterable[str], n: int = 3) -> list[str]:
    """Nearest valid names to ``name`` among ``candidates`` (difflib ratio >= 0.5).

    Parameters
    ----------
    name : str
        The name that was not found.
    candidates : iterable of str
        Valid names.
    n : int
        Maximum number of suggestions.

    Returns
    -------
    list of str
        Up to ``n`` suggestions, best first (possibly empty).
    """
    pool = sorted(set(candidates))
    close = difflib.get_close_matches(name, pool, n=n, cutoff=0.5)
    if not close:
        # a case-insensitive prefix match catches "X" -> "x[1]" and similar
        low = name.lower().split("[")[0]
        close = [c for c in pool if low and (c.lower().startswith(low) or low.startswith(c.lower()))][:n]
    return close


_INVISIBLE = {*range(0x20), 0x7F, *range(0x80, 0xA0), 0xAD, *range(0x200B, 0x2010), 0x2028, 0x2029,
              *range(0x202A, 0x202F), *range(0x2060, 0x2065), *range(0x2066, 0x206A), 0xFEFF}
"""Controls, bidirectional overrides, and the characters that show nothing (soft hyphen, zero-width spaces and
joiners, word joiner, line and paragraph separators, byte-order mark)."""
_ESCAPES = {c: ascii(chr(c))[1:-1] for c in _INVISIBLE}  # '\\n', '\\x1b', '\\u202e'


def printable(text: str) -> str:
    """``text`` with control characters written as escapes (``\\n``, ``\\x1b``; also the bidirectional overrides):
    a name or an FMU's message with a newline or a terminal escape sequence in it (from a scenario, an SSP, a
    modelDescription.xml, an FMU's log) can neither split a message's line nor drive the user's terminal."""
    return text.translate(_ESCAPES) if any(ord(c) in _INVISIBLE for c in text) else text


def hidden_characters(text: str) -> str | None:
    """The characters of ``text`` that :func:`printable` escapes (controls, bidirectional overrides, zero-width
    spaces, a byte-order mark, line and paragraph separators), named (``U+200B ZERO WIDTH SPACE``); None when
    it has none. A name holding one looks like another name (``a\u200b`` beside ``a``) or splits a printed line."""
    import unicodedata

    found = dict.fromkeys(c for c in text if ord(c) in _INVISIBLE)
    if not found:
        return None
    return ", ".join(f"U+{ord(c):04X} {unicodedata.name(c, 'control character')}" for c in found)


_LAYOUT = (0x09, 0x0A, 0x0D)  # tab, newline, carriage return: the layout of text written to a terminal
_TERMINAL_ESCAPES = {c: e for c, e in _ESCAPES.items() if c not in _LAYOUT}


def terminal_safe(text: str) -> str:
    """``text`` with every control character but tab, newline and carriage return escaped (as :func:`printable`):
    what the command line writes (:class:`orchestration.cli`'s standard streams), so that no FMU's names,
    descriptions or messages drive the user's terminal (colours, cursor moves, a cleared screen, a title)."""
    return text.translate(_TERMINAL_ESCAPES) if any(ord(c) in _TERMINAL_ESCAPES for c in text) else text


class ScenarioError(ValueError):
    """Invalid scenario, connection or FMU interface, detected before the run.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    file : str, optional
        Scenario (or FMU) file the error refers to.
    component : str, optional
        Component name.
    variable : str, optional
        Variable (or key) name.
    suggestions : sequence of str, optional
        Nearest valid names; appended to the message as "did you mean ...?".
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        component: str | None = None,
        variable: str | None = None,
        suggestions: Sequence[str] = (),
    ) -> None:
        self.file = file
        self.component = component
        self.variable = variable
        self.suggestions = list(suggestions)
        self.detail = message
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.file:
            where.append(f"{self.file}")
        if self.component:
            where.append(f"component '{self.component}'")
        if self.variable:
            where.append(f"variable '{self.variable}'")
        text = (": ".join([", ".join(where), self.detail])) if where else self.detail
        if self.suggestions:
            text += "; did you mean " + " or ".join(f"'{s}'" for s in self.suggestions) + "?"
        return printable(text)  # one line, whatever the names in it hold


class ScenarioWarning(UserWarning):
    """A runnable but suspicious scenario (unit mismatch, unconnected inputs)."""


class SimulationFault(RuntimeError):  # noqa: N818 (the name of the role, as in the design)
    """The run stopped before its stop time.

    Attributes
    ----------
    component : str or None
        Component at fault (None when not attributable, e.g. an interrupt).
    time : float or None
        Simulation time of the failed call, s (the start of the failed step).
    """

    def __init__(self, message: str, *, component: str | None = None, time: float | None = None) -> None:
        self.component = component
        self.time = time
        # the message's own lines kept (an FMU's log follows the first), every other control character escaped
        super().__init__("\n".join(printable(line) for line in message.split("\n")))


class FMUCallError(SimulationFault):
    """An FMI call failed (status error/discard/fatal, or an exception).

    Attributes
    ----------
    call : str
        FMI function name, e.g. ``fmi2DoStep``.
    status : int or None
        FMI status returned (2 discard, 3 error, 4 fatal), None if it raised.
    log : list of str
        The FMU's own log messages (most recent last), captured by the logger callback.
    """

    def __init__(
        self,
        *,
        component: str,
        call: str,
        time: float | None,
        status: int | None,
        log: Sequence[str] = (),
        reason: str | None = None,
    ) -> None:
        self.call = call
        self.status = status
        self.log = list(log)
        labels = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
        what = reason or (f"returned status {status} ({labels.get(status, 'illegal')})"
                          if status is not None else "failed")
        when = f" at t={time:.9g} s" if time is not None else ""
        own = fmu_reason(self.log) if reason is None and status is not None else None
        self.fmu_message = own
        """The FMU's own explanation (:func:`fmu_reason`), or None."""
        msg = printable(f"component '{component}': {call} {what}{when}")
        if own is not None:
            # the FMU's words first ("parameter 'm' must be > 0"), then the call that failed, as without them
            msg = printable(f"component '{component}': {own}") + f"\n{msg}"
        if self.log:  # one line per message, each escaped (an FMU's message may hold newlines or escapes)
            msg += "\nFMU log (most recent last):\n  " + "\n  ".join(printable(m) for m in self.log[-10:])
        else:
            msg += "\nFMU log: (no messages)"
        super().__init__(msg, component=component, time=time)


_FAILURE_LABELS = ("[DISCARD]", "[ERROR]", "[FATAL]")
_CATEGORY = re.compile(r"log[A-Z]\w*$")


def fmu_reason(log: Sequence[str]) -> str | None:
    """The FMU's own explanation of the call that just failed, from its captured log; None if it gave none.

    The log lines are ``[LABEL] category message`` (:mod:`orchestration.slave`). The reason is the
    first message of the last run of discard, error and fatal messages (the master's own
    ``[master]`` lines skipped): a tool's generic follow-up, such as pythonfmu's "Fatal py
    exception encountered", comes after the model's message. Its first line, without the label and
    without an FMI log category (``logStatusError``, ``logAll``: a word starting with ``log``).
    """
    first = None
    for line in reversed(log):
        if line.startswith("[master]"):
            continue
        if not line.startswith(_FAILURE_LABELS):
            break
        first = line
    if first is None:
        return None
    text = first.split("]", 1)[1].strip()
    head, _, rest = text.partition(" ")
    if rest and _CATEGORY.match(head):
        text = rest.strip()
    return text.splitlines()[0] if text else None


class NonFiniteOutputError(SimulationFault):
    """An FMU returned NaN or Inf for a value the master reads."""

    def __init__(self, *, component: str, call: str, time: float, variables: Sequence[str],
                 log: Sequence[str] = ()) -> None:
        self.call = call
        self.variables = list(variables)
        self.log = list(log)
        msg = (f"component '{component}': non-finite value (NaN/Inf) of {', '.join(self.variables)} "
               f"read by {call} after the step ending at t={time:.9g} s")
        if self.log:
            msg += "\nFMU log (most recent last):\n  " + "\n  ".join(self.log[-10:])
        super().__init__(msg, component=component, time=time)


class SimulationInterrupted(SimulationFault):
    """The run was interrupted (SIGINT / KeyboardInterrupt)."""


class ResultsWriteError(SimulationFault):
    """The run's results could not be written (a full disk, a file-size limit, the output folder removed during the
    run): status ``write_error``; what was written before stays on disk, and the manifest says so if it can."""

    def __init__(self, exc: OSError | str, folder: str | Path | None = None, *, time: float | None = None) -> None:
        limit = machine_limit(exc) if isinstance(exc, OSError) else None
        ours = (isinstance(exc, OSError) and exc.filename is not None and folder is not None
                and Path(str(exc.filename)).is_relative_to(folder))
        self.writing = limit is None or ours  # the results' own write failed (not a limit reached elsewhere)
        if not self.writing:
            text = f"the run stopped: {limit}"  # not a write of the results (a library's file, a process)
        elif isinstance(exc, OSError):
            what = exc.strerror or type(exc).__name__
            where = f"{exc.filename}: " if exc.filename else (f"{folder}: " if folder else "")
            text = f"{where}cannot write the results: {what}"
        else:
            text = exc
        super().__init__(text, time=time)

    @property
    def status(self) -> str:
        """The run's status: ``write_error`` when the results' own write failed, ``fault`` for a limit of the machine
        reached elsewhere (:attr:`writing`)."""
        return "write_error" if self.writing else "fault"


_LIMITS = {"EMFILE": "open files: ulimit -n", "ENFILE": "open files of the whole system",
           "EAGAIN": "processes: ulimit -u", "ENOMEM": "memory: ulimit -v, or the machine's",
           "ENOSPC": "disk space", "EDQUOT": "disk quota", "EFBIG": "file size: ulimit -f"}
"""errno name -> the limit of the machine or account it means."""


def machine_limit(exc: BaseException) -> str | None:
    """The one line for an exception that is a limit of this machine or account reached (too many open files or
    processes, no memory, a full disk), not a defect of the command; None for any other."""
    import errno as errnos

    if isinstance(exc, MemoryError):
        return "out of memory (the machine's, or ulimit -v): the command stopped"
    if isinstance(exc, ImportError) and "cannot allocate memory" in str(exc).lower():  # a library's mapping refused
        return f"out of memory (the machine's, or ulimit -v) while loading a library: {' '.join(str(exc).split())}"
    if isinstance(exc, OSError) and exc.errno is not None:
        name = errnos.errorcode.get(exc.errno, "")
        if name in _LIMITS:
            where = f" ({exc.filename})" if exc.filename else ""
            return f"{exc.strerror or name}{where}: a limit of this machine or account was reached ({_LIMITS[name]})"
    return None


def cannot_load(component: str, exc: BaseException) -> SimulationFault:
    """The fault of a component whose FMU cannot be loaded (in-process, or its isolated process started): a limit
    of the machine named as such (:func:`machine_limit`: too many open files, no memory), else the exception."""
    why = machine_limit(exc) or f"{type(exc).__name__}: {exc}"
    return SimulationFault(f"component '{component}': cannot load the FMU: {why}", component=component)


NAME_MAX, PATH_MAX = 255, 4095
"""bytes: the longest file name and path Linux takes (ENAMETOOLONG beyond: it was an internal error)."""
_SYMLINK_LOOP = "Symlink loop from "  # pathlib's RuntimeError for a loop met by Path.resolve (Python 3.11, 3.12)


_LOOP = "a loop of symbolic links (a link that leads, through others, back to itself)"


def _shortened(path: str, limit: int = 100) -> str:
    return path if len(path) <= limit else f"{path[:60]}...{path[-30:]}"


def unusable_path(exc: BaseException) -> str | None:
    """The one line for an exception raised by a path the user gave that cannot even be looked up: a name or a
    path too long for the system (``ENAMETOOLONG``), a loop of symbolic links (``ELOOP``, or pathlib's
    ``RuntimeError: Symlink loop from ...``); None for any other. Each was an internal error wherever a path of a
    scenario, a sweep, an FMU or a ``--replace`` was first looked at."""
    import errno as errnos
    import os

    if isinstance(exc, RuntimeError) and str(exc).startswith(_SYMLINK_LOOP):
        return f"{_shortened(str(exc)[len(_SYMLINK_LOOP):].strip(chr(39)))}: {_LOOP}"
    if not isinstance(exc, OSError) or exc.filename is None:
        return None
    name = os.fsdecode(exc.filename)
    if exc.errno == errnos.ELOOP:
        return f"{_shortened(name)}: {_LOOP}"
    if exc.errno == errnos.ENAMETOOLONG:
        longest = max((len(os.fsencode(part)) for part in Path(name).parts), default=0)
        return (f"{_shortened(name)}: file name too long ({len(os.fsencode(name))} bytes with a name of {longest}; "
                f"at most {NAME_MAX} bytes a name, {PATH_MAX} in all)")
    return None


def not_a_regular_file(path: Path, kind: str, *, a_kind: str, folder: str, device: str = "") -> str:
    """Why ``path``, which is not a regular file, cannot be read as a ``kind`` file (``a_kind``: with its article):
    "``kind`` file not found" only when nothing is there; a folder (``folder``: what a folder is taken for, or how
    an FMU looks) or a device, a pipe, standard input (``device``: what to do instead) named so."""
    if path.is_symlink() and not path.exists():
        return f"is a symbolic link that leads nowhere (a loop, or a missing target), not {a_kind} file"
    if path.is_dir():
        return f"is a folder, not {a_kind} file ({folder})"
    if path.exists():
        return f"is not a regular file (a pipe, a device, standard input): give the {kind} file itself{device}"
    return f"{kind} file not found"


def not_an_fmu_file(path: Path) -> str:
    """Why ``path``, which is not a regular file, cannot be read as an FMU (it was "FMU file not found" even when
    it was there: a folder, a device)."""
    return not_a_regular_file(path, "FMU", a_kind="an FMU", folder="an FMU is a zip archive, usually named *.fmu")
