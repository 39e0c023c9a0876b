"""Execution: owns the slaves, runs the master to the stop time, writes the results.

:class:`Execution` creates one slave per component, initialises them, steps the master
algorithm ``N`` times, records every communication point, applies scheduled events and
shows a progress bar on long runs. Whatever happens, the ``finally`` block terminates and
frees every instance. On a fault (an FMU call returned discard/error/fatal or raised, a
value read was NaN/Inf, SIGINT) the run stops, the rows recorded so far (every point up
to the start of the failed step) are kept and written, and the result has
``status = "fault"`` (or ``"interrupted"``) with the fault's message. When a component asks to
end the simulation (FMI 2.0 ``fmi2Terminated``, FMI 3.0 ``terminateSimulation``) the run ends
normally after that base step, its row recorded: ``status = "terminated"``, no fault, and
:attr:`RunResult.termination` (also in the manifest) names the component and the time.

Files written to ``out_dir`` (when given): ``signals.csv`` and ``signals.units.json``,
``metrics.json``, ``manifest.json`` and the configured ``*.png`` plots. ``manifest.json`` is
written at the start with status ``running`` and ``signals.csv`` grows during the run (flushed
once per wall-clock second; bounded memory for long runs), so a master killed with SIGKILL
leaves both, up to its last second; the end of the run completes them.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import threading
import time as _time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import guard, signals
from .algorithm import MasterAlgorithm, Termination, make_algorithm
from .checks import check_memory
from .errors import ResultsWriteError, ScenarioError, SimulationFault, SimulationInterrupted, cannot_load
from .isolation import factory_for_system
from .manipulators import EventSchedule
from .metrics import compute_metric, evaluate
from .observers import Recorder, build_manifest, make_recorder, prefetch_platform, write_json
from .scenario import Scenario
from .slave import FMUSlave, Slave
from .system import Instance, System, build_system

__all__ = ["Execution", "RunResult", "SlaveFactory", "run", "stderr_is_terminal"]

SlaveFactory = Callable[[str, Instance, Path], Slave]


ERROR_LABELS = ("[ERROR]", "[FATAL]")
"""How an FMU's log messages of status error and fatal start in a slave's ``log``."""


def logged_errors(slaves: Mapping[str, Slave]) -> dict[str, dict[str, Any]]:
    """Component -> ``{"count", "first", "last"}`` of the error and fatal messages its FMU logged, as far as the
    slave's ``log`` keeps them (its last 200 messages): an FMU may log an error and still return OK (the FMI
    1.0 Stair does when its counter passes its maximum), and the run then says so instead of nothing."""
    found = {}
    for name, slave in slaves.items():
        errors = [m for m in getattr(slave, "log", ()) if isinstance(m, str) and m.startswith(ERROR_LABELS)]
        if errors:
            found[name] = {"count": len(errors), "first": errors[0], "last": errors[-1]}
    return found


def default_slave_factory(name: str, instance: Instance, fmu: Path) -> Slave:
    """An :class:`~orchestration.slave.FMUSlave` for the component's FMU file."""
    return FMUSlave(name, fmu, instance.interface)


@dataclass
class RunResult:
    """Outcome of a run.

    Attributes
    ----------
    status : str
        ``"ok"``, ``"terminated"`` (a component asked to end the run early), ``"fault"`` or
        ``"interrupted"``.
    time : ndarray
        Recorded communication points, s.
    signals : dict of str to ndarray
        ``component.variable`` to its values at :attr:`time` (numbers: Real, integers, Boolean).
    text : dict of str to ndarray
        The String and Binary signals (object arrays of str / bytes), kept apart so that every
        consumer of :attr:`signals` (metrics, plots, reports) sees numbers only; ``result[name]``
        finds either.
    units : dict of str to str
    metrics : dict of str to float
        Computed on the recorded rows (NaN if the window holds none).
    fault : SimulationFault or None
    steps_done : int
        Base steps completed.
    n_steps : int
        Base steps planned.
    wall_time : float
        s, initialisation to cleanup.
    loop_time : float
        s spent in the stepping loop (steps, records, events), without loading and initialisation.
    out_dir : pathlib.Path or None
    files : list of pathlib.Path
        Files written.
    manifest : dict
    system : System
    termination : str or None
        Who asked to end the run and when (status ``"terminated"``).
    """

    status: str
    time: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    metrics: dict[str, float]
    fault: SimulationFault | None
    steps_done: int
    n_steps: int
    wall_time: float
    out_dir: Path | None
    loop_time: float = 0.0
    files: list[Path] = field(default_factory=list)
    manifest: dict[str, Any] = field(default_factory=dict)
    system: System | None = None
    termination: str | None = None
    text: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the run ended normally: at its stop time, or at a component's request to end."""
        return self.status in ("ok", "terminated")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name] if name in self.signals else self.text[name]


def stderr_is_terminal() -> bool:
    """Standard error is a terminal (a progress bar shown by default only there)."""
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced by an object without it, or closed
        return False


class Execution:
    """Owns the slaves of a system and runs them (libcosim's ``execution``).

    Parameters
    ----------
    system : System
    slave_factory : callable, optional
        ``(name, instance, fmu_path) -> Slave``; default creates :class:`FMUSlave` (tests pass fakes).
    progress : bool or None
        Show a tqdm progress bar: True always, False never, None when the run is predicted
        to take more than ``progress_after`` seconds.
    progress_after : float
        s of predicted wall time above which the bar appears (``progress=None``).
    pacer : RealTimePacer, optional
        Step observer pacing the loop to wall-clock time (:mod:`orchestration.realtime`); its
        lateness statistics go to the manifest's ``"real_time"``.
    record_memory : int
        Bytes of recorded rows kept in memory; a longer run with an output folder streams its rows
        to disk (:class:`~orchestration.observers.StreamingRecorder`, bounded memory).
    formats : sequence of str
        Result formats: ``signals.csv`` always; ``"parquet"`` adds ``signals.parquet``
        (:mod:`orchestration.results_io`).
    plots : bool
        Write the scenario's figures (after the signals and metrics; False skips matplotlib altogether).
    figures : PlotWorker, optional
        Where the figures are drawn: an :class:`orchestration.plot_worker.PlotWorker` (a process of its
        own, sent the figures before the signals are written; the caller waits for it) or None (here,
        after the signals and metrics).
    """

    def __init__(self, system: System, *, slave_factory: SlaveFactory | None = None, progress: bool | None = False,
                 progress_after: float = 3.0, pacer: Any | None = None, record_memory: int = 256 << 20,
                 formats: Sequence[str] = ("csv",), plots: bool = True, figures: Any | None = None) -> None:
        self.system = system
        self.formats = tuple(formats)
        self.plots = plots
        self.figures = figures
        self._announced = False  # the figures were announced to the plotting process (PlotWorker.prepare)
        self.pacer = pacer
        # components with isolation = "process" in their scenario table run in worker processes
        self.factory = slave_factory or factory_for_system(system, default_slave_factory) or default_slave_factory
        self.progress = progress
        self.progress_after = progress_after
        self.slaves: dict[str, Slave] = {}
        self.algorithm: MasterAlgorithm | None = None
        self._interrupted = False
        self._loop_start = 0.0
        self.loop_time = 0.0
        self.logged_errors: dict[str, dict[str, Any]] = {}
        self.termination: Termination | None = None
        self.record_memory = record_memory
        self.status = "ok"
        self.fault: SimulationFault | None = None
        self.steps_done = 0
        self.recorder: Recorder | None = None
        self._bar: Any = None

    def _on_sigint(self, signum: int, frame: Any) -> None:
        self._interrupted = True

    def _close_all(self) -> None:
        names = list(reversed(list(self.slaves)))
        for name in names:  # slaves in other processes are asked first: they close at once
            begin = getattr(self.slaves[name], "close_begin", None)
            if begin is not None:
                begin()
        for name in names:
            try:
                self.slaves[name].close()
            except Exception as exc:  # close() must not raise; keep cleaning up the others
                self.system.warnings.append(f"component '{name}': close failed: {exc}")
        self.logged_errors = logged_errors(self.slaves)

    def run(self, out_dir: str | Path | None = None) -> RunResult:
        """Run to the stop time (or the first fault) and write the results to ``out_dir``.

        With ``out_dir``, ``manifest.json`` is written at the start with status ``running`` and
        ``signals.csv`` grows as the run goes (flushed at least once per wall-clock second), so a
        killed master leaves its results up to its last second; both are completed at the end.
        """
        wall0 = _time.perf_counter()
        out = Path(out_dir) if out_dir is not None else None
        umask = os.umask(0o022)  # restored after the loop: an in-process FMU's os.umask(0o777) made the results
        os.umask(umask)          # written at the end (manifest, metrics, figures) unreadable (mode 0000)
        self.status, self.fault, self.steps_done, self.recorder = "ok", None, 0, None
        old_handler = None
        in_main = threading.current_thread() is threading.main_thread()
        self._bar = None
        self.termination = None
        try:
            if in_main:
                signals.reset()  # the interrupt message names the signal received during this run
                old_handler = signal.signal(signal.SIGINT, self._on_sigint)
            with signals.stopping_with(self._on_sigint):  # (whatever an in-process FMU makes of SIGINT)
                alg, events = self._start(out)
                self._loop(alg, events)
        except KeyboardInterrupt:  # (the execution's handler replaced: by an in-process FMU's SIG_IGN, say)
            self.status = "interrupted"
            t = self.algorithm.time(self.steps_done) if self.algorithm else None
            at = f" at t={t:.9g} s" if t is not None else ""
            self.fault = SimulationInterrupted(f"interrupted ({signals.signal_name()}){at}", time=t)
        except SimulationInterrupted as exc:
            self.status, self.fault = "interrupted", exc
        except SimulationFault as exc:
            self.status, self.fault = "fault", exc
        except OSError as exc:  # the results' streaming or the manifest (a full disk, a size limit, a removed folder)
            t = self.algorithm.time(self.steps_done) if self.algorithm else None
            self.fault = ResultsWriteError(exc, out, time=t)
            self.status = self.fault.status
        finally:
            os.umask(umask)
            self.loop_time = _time.perf_counter() - self._loop_start if self._loop_start else 0.0
            if self._bar is not None:
                self._bar.close()
            self._close_all()
            if in_main and old_handler is not None:
                signal.signal(signal.SIGINT, old_handler)
        wall = _time.perf_counter() - wall0
        try:
            return self._results(self.recorder, self.status, self.fault, self.steps_done, wall, out_dir)
        except OSError as exc:  # the results written at the end: the manifest says so, if it can be written
            self.fault = fault = ResultsWriteError(exc, out)
            self.status = fault.status
            return self._results(self.recorder, self.status, fault, self.steps_done, wall, out_dir, write=False)

    def _start(self, out: Path | None) -> tuple[MasterAlgorithm, EventSchedule]:
        """Load every slave, plan the master, start the recorder and the manifest, initialise, row 0."""
        system = self.system
        self._announced = False
        if out is None:  # every row is kept in memory: refuse a run that cannot fit, before loading anything
            check_memory(system.n_steps, len(system.recorded), file=system.scenario.file)
        elif all(spec.isolation == "none" for spec in system.scenario.components.values()):
            prefetch_platform()  # the manifest's, while the FMUs load (no worker process is forked in this run)
        for name, inst in system.instances.items():
            try:
                self.slaves[name] = self.factory(name, inst, system.scenario.components[name].fmu)
            except SimulationFault:
                raise
            except Exception as exc:
                raise cannot_load(name, exc) from exc
        alg = make_algorithm(system, self.slaves)
        self.algorithm = alg
        self.recorder = make_recorder(system.recorded, alg.record_index, alg.n_steps, alg.t0, alg.h, stop=alg.stop,
                                      dtypes=alg.record_dtypes, objects=alg.obj_out,
                                      csv_path=out / "signals.csv" if out is not None else None,
                                      memory_limit=self.record_memory)
        if out is not None:
            guard.register_manifest(out / "manifest.json")  # completed by the guard if it must kill a hung run
            write_json(out / "manifest.json", build_manifest(
                system, algorithm=alg.name, step=alg.h, status="running", wall_time=0.0, steps_done=0,
                n_steps=alg.n_steps, files=["signals.csv", "manifest.json"]))
        events = EventSchedule(system.events, alg.t0, alg.h)
        alg.initialize()
        if 0 in events.steps:
            events.apply(0, self.slaves)
        self.recorder.record(0, alg.out)
        if out is not None and self.figures is not None and self.plots and system.plots:
            # built by the plotting process during the loop: from the first step on, so that its imports and
            # drawing do not slow the run's start (a core shared with other work is not a free core)
            from .plots import figure_jobs

            units = {r.name: r.variable.unit or "" for r in system.recorded}  # the recorder's units
            self.figures.prepare(figure_jobs(system.plots, out, None, None, units))
            self._announced = True
        return alg, events

    def _loop(self, alg: MasterAlgorithm, events: EventSchedule) -> None:
        """Step to the stop time, a termination request or a fault; record every point."""
        n, recorder = alg.n_steps, self.recorder
        assert recorder is not None
        step, record, out, ev_steps, pacer = alg.step, recorder.record, alg.out, events.steps, self.pacer
        clock = _time.perf_counter
        t_check = self._loop_start = clock()
        next_flush, last, slow = t_check + 1.0, t_check, True
        # halfway, the plotting process hears when the run should end (it uses spare time to warm up its figures)
        half = n // 2 if self._announced else n + 1
        if pacer is not None:
            pacer.start(alg.h, n)
        for k in range(n):
            if k and k in ev_steps:
                events.apply(k, self.slaves)
            end = step(k)
            record(k + 1, out)
            self.steps_done = k + 1
            if end is not None:
                self.status, self.termination = "terminated", end
                return
            if pacer is not None:
                pacer.after_step(k)
            if self._interrupted:
                raise SimulationInterrupted(f"interrupted ({signals.signal_name()}) at t={alg.time(k + 1):.9g} s",
                                            time=alg.time(k + 1))
            if not k & 15 or slow:
                now = clock()
                # steps slower than 10 ms: read the clock at every step
                slow = now - last > 0.16
                last = now
                if now >= next_flush:
                    # the CSV on disk is at most one second behind
                    recorder.flush()
                    next_flush = now + 1.0
                if not k & 63:
                    self._progress(k, n, now - t_check)
                if k >= half and self.figures is not None:
                    half = n + 1
                    self.figures.tick((now - t_check) * (n - k - 1) / (k + 1))

    def _progress(self, k: int, n: int, elapsed: float) -> None:
        """Show (once the run is predicted to be long, and standard error is a terminal: never carriage returns
        into a log file or a CI log) and update the progress bar."""
        long = self.progress or (elapsed / max(k + 1, 1) * n > self.progress_after and stderr_is_terminal())
        if self._bar is None and self.progress is not False and k and long:
            from tqdm import tqdm
            self._bar = tqdm(total=n, unit="step", desc=self.system.scenario.name, leave=False)
        if self._bar is not None:
            self._bar.update(k + 1 - self._bar.n)

    def _results(self, recorder: Recorder | None, status: str, fault: SimulationFault | None, steps_done: int,
                 wall: float, out_dir: str | Path | None, write: bool = True) -> RunResult:
        """The run's result, its metrics and, with ``out_dir`` (and ``write``), its files written; without ``write``
        (a write failed) only the manifest is attempted, saying so."""
        system = self.system
        alg = self.algorithm
        if recorder is not None:
            t = recorder.time
            sig = recorder.signals()
            units = dict(recorder.units)
        else:
            t, sig, units = np.empty(0), {}, {}
        text = {n: v for n, v in sig.items() if v.dtype.kind == "O"}
        sig = {n: v for n, v in sig.items() if n not in text}
        metrics: dict[str, float] = {}
        for spec, parsed in system.metrics:
            vals = evaluate(parsed, sig, t) if t.size else np.empty(0)
            metrics[spec.name] = compute_metric(spec.kind, vals, t, spec.window)
        files: list[Path] = []
        out = Path(out_dir) if out_dir is not None else None
        n_steps = alg.n_steps if alg is not None else 0
        h = alg.h if alg is not None else system.scenario.simulation.step
        algorithm = alg.name if alg is not None else system.scenario.simulation.algorithm
        if out is not None and write:
            if not out.is_dir():  # created with the run's manifest: removed while it ran (never recreated here)
                raise FileNotFoundError(errno.ENOENT, "the output folder was removed during the run", str(out))
            jobs: list[Any] = []
            if t.size and self.plots and system.plots:
                from .plots import figure_jobs

                jobs = figure_jobs(system.plots, out, t, sig, units)
                if self.figures is not None:  # drawn in the plotting process while the rest is written
                    self.figures.submit(jobs)
            if recorder is not None:
                files += list(recorder.write_csv(out / "signals.csv"))
                if "parquet" in self.formats:
                    from .results_io import write_parquet
                    files.append(write_parquet(out / "signals.parquet", t, sig, units))
            files.append(write_json(out / "metrics.json", {
                "status": status, "complete": status == "ok",
                "metrics": {spec.name: {"value": metrics[spec.name], "kind": spec.kind, "expr": spec.expr,
                                        "window": list(spec.window) if spec.window else None}
                            for spec, _ in system.metrics}}))
            if jobs and self.figures is not None:
                files += [job.path for job in jobs]
            elif jobs:
                from .plots import render

                files += [render(job) for job in jobs]
        manifest = build_manifest(system, algorithm=algorithm, step=h, status=status, wall_time=wall,
                                  steps_done=steps_done, n_steps=n_steps, fault=str(fault) if fault else None,
                                  files=[str(f.name) for f in files] + (["manifest.json"] if out else []))
        manifest["loop_time_s"] = self.loop_time
        manifest["fmu_logged_errors"] = self.logged_errors
        end = self.termination
        manifest["termination"] = ({"component": end.component, "time": end.time, "message": str(end)}
                                   if end is not None else None)
        if self.pacer is not None:
            self.pacer.finish(manifest)
        if out is not None and write:
            files.append(write_json(out / "manifest.json", manifest))
        elif out is not None and out.is_dir():
            with contextlib.suppress(OSError):
                write_json(out / "manifest.json", manifest)
        return RunResult(status=status, time=t, signals=sig, units=units, metrics=metrics, fault=fault,
                         steps_done=steps_done, n_steps=n_steps, wall_time=wall, out_dir=out,
                         loop_time=self.loop_time, files=files, manifest=manifest, system=system,
                         termination=str(end) if end is not None else None, text=text)


def run(scenario: Scenario | System, out_dir: str | Path | None = None, *,
        interfaces: Mapping[str, Any] | None = None, slave_factory: SlaveFactory | None = None,
        progress: bool | None = False, raise_on_fault: bool = False, pacer: Any | None = None) -> RunResult:
    """Run a scenario (or an already built system).

    Parameters
    ----------
    scenario : Scenario or System
        From :func:`orchestration.load_scenario` (built and checked here) or :func:`build_system`.
    out_dir : str or pathlib.Path, optional
        Folder for the CSV, metrics, manifest and plots; nothing is written when omitted.
    interfaces : mapping, optional
        Component interfaces (default: read from the FMU files).
    slave_factory : callable, optional
        See :class:`Execution`.
    progress : bool or None
        See :class:`Execution`.
    raise_on_fault : bool
        Raise the fault (after cleanup and writing) instead of returning a failed result.
    pacer : RealTimePacer, optional
        See :class:`Execution`.

    Returns
    -------
    RunResult
    """
    if isinstance(scenario, System):
        system = scenario
    elif isinstance(scenario, Scenario):
        system = build_system(scenario, interfaces)
    else:
        raise ScenarioError(f"run() expects a Scenario or a System, got {type(scenario).__name__}")
    result = Execution(system, slave_factory=slave_factory, progress=progress, pacer=pacer).run(out_dir)
    if raise_on_fault and result.fault is not None:
        raise result.fault
    return result
