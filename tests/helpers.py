"""Plain helpers the test modules share (no fixtures: those are in conftest.py).

- :func:`write_scenarios`: copies of the shipped ``scenarios/*.toml`` with their ``../fmus/build/``
  FMU paths pointed at a build folder (conftest's ``scenario_folder`` is the session's copy).
- :func:`run_cli` / :func:`start_cli`: ``uuv-cosim ARGS`` in its own process, as a user runs it,
  optionally with a private ``TMPDIR`` (to check that nothing is left in it); :func:`error_lines`
  picks its ``error:`` lines; :func:`processes_with` finds processes still holding that ``TMPDIR``.
- :func:`read_csv` / :func:`read_signals`: a results CSV (``signals.csv``: a header of names, quoted where
  needed, then rows of numbers) as its names and rows, or as name -> column.
- The port names of DESIGN.md sections 1 and 5 (``STATE`` in its order, ``MEASUREMENT``, ``OMEGA``,
  ``XHAT``, ``DHAT``, ``REF``, ``CONTROLLER_INPUTS``, ``DISTURBANCE``), stated once for the tests.
- :func:`set_ports`: set an FMU adapter's ports by name, through its FMI setters (unit tests of ``fmus/``).
- :func:`gain_description_fmu`: a zip holding only the model description of a one-input, one-output FMU (tests
  of what the master reads from a description, and of what it keeps of it).
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

STATE = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
MEASUREMENT = STATE[0:6]
OMEGA = [f"omega[{i}]" for i in range(1, 5)]
XHAT = [f"xhat[{i}]" for i in range(1, 13)]
DHAT = [f"dhat[{i}]" for i in range(1, 7)]
REF = [f"{g}[{i}]" for g in ("pos", "vel", "acc") for i in range(1, 5)]
CONTROLLER_INPUTS = XHAT + DHAT + [f"ref_{n}" for n in REF]
DISTURBANCE = ["force[1]", "force[2]", "force[3]", "torque[1]", "torque[2]", "torque[3]"]


def write_scenarios(folder: Path, build_dir: Path, pattern: str = "*.toml") -> Path:
    """Copy ``scenarios/<pattern>`` into ``folder`` (made if needed), FMUs taken from ``build_dir``; return ``folder``.

    Copy every file a scenario ``extends`` too (the default pattern copies them all).
    """
    folder.mkdir(parents=True, exist_ok=True)
    sources = sorted(SCENARIOS.glob(pattern))
    if not sources:
        raise FileNotFoundError(f"no scenario file {SCENARIOS / pattern}")
    for src in sources:
        (folder / src.name).write_text(src.read_text().replace('"../fmus/build/', f'"{build_dir}/'))
    return folder


class CliResult(NamedTuple):
    """What a finished ``uuv-cosim`` process left: its exit status and its output (text)."""

    returncode: int
    stdout: str
    stderr: str


def _command(args: list[str]) -> list[str]:
    return [sys.executable, "-m", "orchestration.cli", *args]


def _env(tmpdir: Path | None, extra: Mapping[str, str] | None) -> dict[str, str]:
    env = dict(os.environ, **(extra or {}))
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    return env


def run_cli(args: list[str], tmpdir: Path | None = None, *, cwd: Path | None = None,
            env: Mapping[str, str] | None = None, timeout: float = 300, **popen: Any) -> CliResult:
    """``uuv-cosim ARGS`` to its end (killed after ``timeout`` s): ``TMPDIR=tmpdir`` when given, ``env`` added.

    The process is a session of its own (as a shell's job: ``os.killpg(pid, ...)`` reaches all it started,
    and nothing sent to the test's process group reaches it); ``popen`` overrides (``start_new_session=False``).
    """
    done = subprocess.run(_command(args), cwd=cwd, env=_env(tmpdir, env), capture_output=True, text=True,
                          timeout=timeout, check=False, **{"start_new_session": True, **popen})
    return CliResult(done.returncode, done.stdout, done.stderr)


def start_cli(args: list[str], tmpdir: Path | None = None, *, cwd: Path | None = None,
              env: Mapping[str, str] | None = None, **popen: Any) -> subprocess.Popen[str]:
    """``uuv-cosim ARGS`` started (not waited for), stdout and stderr piped, as :func:`run_cli` runs it."""
    return subprocess.Popen(_command(args), cwd=cwd, env=_env(tmpdir, env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **{"start_new_session": True, **popen})


def error_lines(err: str) -> list[str]:
    """The lines of a command's stderr that start with ``error:``."""
    return [line for line in err.splitlines() if line.startswith("error:")]


def processes_with(marker: str) -> list[int]:
    """Pids of live processes (zombies excepted) other than this one whose environment holds ``marker``."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                env = Path(f"/proc/{entry}/environ").read_bytes()
                state = Path(f"/proc/{entry}/status").read_text()
            except OSError:
                continue
            if marker.encode() in env and "zombie" not in state.lower():
                pids.append(int(entry))
    return pids


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """The names of a results CSV's header (read as CSV: quoted names kept whole) and its rows, 2-D."""
    with open(path, newline="") as f:
        names = next(csv.reader(f))
    return names, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def read_signals(path: Path) -> dict[str, np.ndarray]:
    """A results CSV as name -> column."""
    names, rows = read_csv(path)
    return {name: rows[:, j] for j, name in enumerate(names)}


def set_ports(slave: Any, **values: float | str | bool | int) -> None:
    """Set the ports of an ``fmus._ports.PortSlave`` by name the way the host does (through the FMI setters)."""
    for name, value in values.items():
        port = slave.port[name]
        setter = {"Real": slave.set_real, "Integer": slave.set_integer,
                  "Boolean": slave.set_boolean, "String": slave.set_string}[port.kind]
        setter([port.value_reference], [value])


def differing_signals(a: Any, b: Any) -> list[str]:
    """The signals two runs (RunResult) recorded differently, bit for bit; the MPC's ``solve_time``, its own
    wall-clock measurement, left out. The two must have recorded the same signals."""
    assert set(a.signals) == set(b.signals)
    return [n for n in a.signals if n != "controller.solve_time" and not np.array_equal(a[n], b[n], equal_nan=True)]


def assert_same_fault(a: Any, b: Any, component: str, t: float, steps: int, *, signals: bool = True) -> None:
    """Two runs (RunResult) ended by the same fault: status, class and message (naming ``component`` at ``t`` s),
    ``steps`` steps done, and (``signals``) every signal up to it."""
    assert a.status == b.status == "fault", (a.fault, b.fault)
    assert type(a.fault) is type(b.fault) and str(a.fault) == str(b.fault)
    assert str(a.fault).startswith(f"component '{component}': ") and f"t={t:g} s" in str(a.fault), str(a.fault)
    assert a.steps_done == b.steps_done == steps
    if signals:
        assert differing_signals(a, b) == []


def _released_together(barrier: Any, out: Any, target: Any, args: tuple) -> None:
    barrier.wait()
    out.put(target(*args))


def in_racing_processes(target: Any, *args: Any, n: int = 4, timeout: float = 60) -> list[Any]:
    """``target(*args)``'s results from ``n`` forked processes released at once (a barrier): concurrent writers of
    a cache. Each process must end with status 0."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    barrier, out = ctx.Barrier(n), ctx.Queue()
    procs = [ctx.Process(target=_released_together, args=(barrier, out, target, args)) for _ in range(n)]
    for p in procs:
        p.start()
    results = [out.get(timeout=timeout) for _ in procs]
    for p in procs:
        p.join(timeout=timeout)
        assert p.exitcode == 0
    return results


_GAIN_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{guid}" generationTool="test">
  <CoSimulation modelIdentifier="Gain"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed">
      <Real start="1" min="{low}" max="10"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="{output}" valueReference="2" causality="output" variability="continuous">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3" dependencies="2"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def gain_description_fmu(path: Path, *, guid: str = "{00000000-0000-0000-0000-000000000001}", output: str = "y",
                         low: str = "0") -> Path:
    """Write at ``path`` a zip with only the model description of a gain: parameter ``k`` in [``low``, 10],
    input ``u``, output ``output`` depending on ``u``; returns ``path`` (no binary: it cannot be instantiated)."""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", _GAIN_XML.format(guid=guid, output=output, low=low))
    return path


def write_file(folder: Path, text: str, name: str = "s.toml") -> Path:
    """``text`` written to ``folder / name`` (a scenario, a sweep file); returns the file."""
    path = folder / name
    path.write_text(text)
    return path


def refused_in_one_line(args: list[str], tmp_path: Path) -> str:
    """The one ``error:`` line of ``uuv-cosim ARGS``, which must exit 2 without a traceback or an internal error
    and leave its private temporary folder (``tmp_path / "tmp"``) empty."""
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    done = run_cli(args, tmp)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr, done.stderr
    (line,) = error_lines(done.stderr)
    assert list(tmp.iterdir()) == []
    return line
