"""Speed end to end (issue 13) and the master's cost with native FMUs (issue 11).

Usage: python bench/bench_speed.py [--repeats R] [--sweep-runs N] [--no-write] [--quick | --timeline]

Everything in one sitting, each measurement taken R times round robin over the paths compared,
medians reported (min-max in brackets where it helps). Commands run as a user runs them: a fresh
process each (``python -m orchestration.cli`` through ``bench/_first_step.py``, which only adds the
time of the first step), with Python's default bytecode cache (``PYTHONDONTWRITEBYTECODE`` removed)
and after one warm-up command (as after the first run of any installation: the FMU cache filled with the
extracted FMUs, and the design cache of components/design_cache.py with the observer's and the MPC's ZOH and
DARE results; ``UUV_COSIM_DESIGN_CACHE=off`` in the environment measures a run that computes them).

Sections of docs/benchmarks.md written here:

- ``speed``: the table of issue 13's goals: ``uuv-cosim run scenarios/s1_setpoint.toml`` (default
  outputs, and ``--no-plots``), command to first step, S1 exported to SSP in libcosim (libcosimpy)
  and ecos (ecospy) against our command on the same Jacobi system, orchestrated / plain loop in one
  process, results writing, sweeps per minute on two workers; the plant, MPC and observer rows are
  read from the sections that bench_plant.py and bench_control.py wrote in the same ``make bench``.
- ``speed-native``: issue 11's measure: the OSP DP-ship demo (five native FMI 1.0 FMUs, so that only
  the master's cost differs) in uuv-cosim, libcosim and ecos.
(``speed-isolation``, issue 12's measure, is bench_isolation.py's.)
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from _report import DOC, machine, round_robin, write_section

ROOT = Path(__file__).resolve().parents[1]
S1 = ROOT / "scenarios" / "s1_setpoint.toml"
RUNNERS = ROOT / "tests" / "integration" / "interop_runners"
DP_SHIP = ROOT / "tests" / "data" / "foreign" / "dp-ship" / "SystemStructure.ssd"
PROBE = ROOT / "bench" / "_first_step.py"
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


# --------------------------------------------------------------------------- helpers

def med(xs: Sequence[float]) -> float:
    return float(statistics.median(xs))


def spread(xs: Sequence[float], unit: float = 1.0, fmt: str = ".2f") -> str:
    """``median (min-max)`` of samples, scaled by ``unit``."""
    return f"{med(xs) * unit:{fmt}} ({min(xs) * unit:{fmt}}-{max(xs) * unit:{fmt}})"


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd: Sequence[str], env: dict[str, str] | None = None, cwd: Path = ROOT) -> tuple[float, float, str, float]:
    """(wall s, first-step delay s or NaN, stderr, CPU s of the command: user + system) of a command; raises
    with its stderr on failure."""
    start_epoch = time.time()
    cpu0 = _children_cpu()
    start = time.perf_counter()
    proc = subprocess.run(list(cmd), cwd=cwd, env=env or ENV, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - start
    cpu = _children_cpu() - cpu0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    m = re.search(r"FIRST_STEP (\d+\.\d+)", proc.stderr)
    return wall, (float(m.group(1)) - start_epoch) if m else float("nan"), proc.stderr, cpu


def uuv(args: Sequence[str], out: Path) -> list[str]:
    """The ``uuv-cosim`` command (through the first-step probe) writing to ``out``."""
    return [sys.executable, str(PROBE), *args, "--out", str(out), "--overwrite", "--no-progress"]


def load_average() -> str:
    try:
        return f"{os.getloadavg()[0]:.1f}"
    except OSError:
        return "unknown"


# --------------------------------------------------------------------------- issue 13

def bench_cli(tmp: Path, repeats: int) -> dict[str, list[tuple[float, float, str]]]:
    """S1 from the command line: default outputs, --no-plots, --format csv,parquet."""
    paths = {
        "default": lambda: timed(uuv(["run", str(S1)], tmp / "cli-default")),
        "no-plots": lambda: timed(uuv(["run", str(S1), "--no-plots"], tmp / "cli-noplots")),
        "parquet": lambda: timed(uuv(["run", str(S1), "--no-plots", "--format", "csv,parquet"], tmp / "cli-pq")),
    }
    return round_robin(paths, repeats)


def s1_ssp(tmp: Path) -> tuple[Path, Path, str, dict[str, str], list[str]]:
    """S1 under Jacobi (the algorithm of libcosim and ecos) as TOML and SSP, the tools' environment, signals."""
    from orchestration import build_system, load_scenario
    from orchestration.preflight import preflight
    from orchestration.ssp import export_ssp

    sc = load_scenario(S1, algorithm="jacobi")
    sc.components["controller"].step_multiple = 1
    ssp = export_ssp(sc, tmp / "s1.ssp")
    system = build_system(sc, emit_warnings=False)
    names = [r.name for r in system.recorded]
    env = preflight(sc.components["controller"].fmu).host_environment(dict(ENV))
    return S1, ssp.path, ssp.parameter_set, env, names


def bench_tools(tmp: Path, repeats: int) -> dict[str, list[float]]:
    """Whole commands on S1 (Jacobi, every recorded signal written as CSV): ours, libcosim, ecos."""
    toml, ssp, pset, env, names = s1_ssp(tmp)
    h, stop = "0.01", "40.0"
    paths: dict[str, Callable[[], Any]] = {
        "uuv-cosim": lambda: timed(uuv(["run", str(toml), "--algorithm", "jacobi", "--no-plots"], tmp / "jac"))[0],
        "libcosimpy": lambda: timed([sys.executable, str(RUNNERS / "run_libcosim.py"), str(ssp), h, stop,
                                     str(tmp / "libcosim.csv"), *names], env=env)[0],
        "ecospy": lambda: timed([sys.executable, str(RUNNERS / "run_ecos.py"), str(ssp), h, stop, pset,
                                 str(tmp / "ecos.csv"), *names], env=env)[0],
    }
    for tool, module in (("libcosimpy", "libcosimpy"), ("ecospy", "ecospy")):
        if subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True).returncode:
            del paths[tool]
    return round_robin(paths, repeats)


def bench_inprocess(repeats: int) -> tuple[dict[str, list[tuple[float, float]]], Any]:
    """Orchestrated S1 (FMUs, nothing written) against components.closed_loop.simulate, one process.

    With one BLAS thread, as ``uuv-cosim`` runs (orchestration.program), unless the environment chose: the
    variables for the BLAS loaded from here on (scipy's), threadpoolctl for numpy's, loaded by this module."""
    from orchestration import program
    from orchestration.placement import one_blas_thread

    if program.one_blas_thread_by_default():
        one_blas_thread()
    from components.closed_loop import scenario, simulate
    from components.mpc import Mpc
    from components.observer import ExtendedStateObserver
    from components.params import vehicle_params
    from orchestration import load_scenario, run

    params = vehicle_params("table1")
    last: dict[str, Any] = {}

    def orchestrated() -> tuple[float, float]:
        c0, w0 = time.process_time(), time.perf_counter()
        result = run(load_scenario(S1))
        if not result.ok:
            raise RuntimeError(f"S1 failed: {result.fault}")
        last["result"] = result
        return time.perf_counter() - w0, time.process_time() - c0

    def plain() -> tuple[float, float]:
        c0, w0 = time.process_time(), time.perf_counter()
        s1 = scenario("s1", params)
        simulate(params, Mpc(params), ExtendedStateObserver(params, channels=4), s1.reference, s1.disturbance,
                 s1.duration, h=0.01, max_step=1e-3)
        return time.perf_counter() - w0, time.process_time() - c0

    return round_robin({"orchestrated": orchestrated, "plain": plain}, repeats), last["result"]


def fmi_floor(repeats: int = 7, number: int = 2000) -> dict[str, float]:
    """What the FMI boundary alone costs S1 per base step, in one process (the floor of orchestrated / plain).

    One S1 run through FMU slaves that count their FMI calls (a batched get or set of one type is one call,
    ``doStep`` one); at the end of the loop each slave's own batched get of its outputs, alone (the bound
    ctypes call into pythonfmu's C++ wrapper, which calls the FMU's Python ``get_real`` and returns), timed
    ``number`` times, best of ``repeats``. That call does next to nothing behind the boundary, so its time is
    the boundary's cost per call, which ``doStep`` and ``set`` pay too (the same path in the wrapper:
    ``PyGILState_Ensure``, argument lists built, ``PyObject_CallMethod``, ``clearLogBuffer``).

    Returns ``calls`` (FMI calls per base step), ``call_us`` (median over the FMUs of the best time of one
    such get, µs), ``floor_us`` (their product, µs per base step), ``steps`` (base steps of the run).
    """
    from orchestration import load_scenario, run
    from orchestration.slave import FMUSlave

    counts: dict[str, int] = {"calls": 0}
    costs: list[float] = []

    class Counting(FMUSlave):
        def get(self) -> None:
            counts["calls"] += 1 if self._get_direct is not None else len(self._get_plan)
            super().get()

        def set(self) -> None:
            counts["calls"] += 1 if self._set_direct is not None else len(self._set_plan)
            super().set()

        def step(self, t: float, h: float) -> bool:
            counts["calls"] += 1
            return super().step(t, h)

        def close(self) -> None:
            if self._get_direct is not None and self.time > 0.0:
                f, args = self._get_direct, self._get_args
                best = min(timeit.repeat(lambda: f(*args), number=number, repeat=repeats)) / number
                costs.append(best * 1e6)
            super().close()

    sc = load_scenario(S1)
    result = run(sc, slave_factory=lambda name, inst, fmu: Counting(name, fmu, inst.interface))
    if not result.ok or not costs:
        raise RuntimeError(f"S1 (counting FMI calls) failed: {result.fault}")
    steps = round((sc.simulation.stop - sc.simulation.start) / sc.simulation.step)
    calls = counts["calls"] / steps
    call_us = statistics.median(costs)
    return {"calls": calls, "call_us": call_us, "floor_us": calls * call_us, "steps": steps}


WRITE_PROBE = """
import sys, time, json, numpy as np
import orchestration  # what a run has imported before it writes its results
from orchestration import results_io
data = np.load(sys.argv[1]); names = json.loads(open(sys.argv[2]).read())
columns = {n: data[:, i + 1] for i, n in enumerate(names)}
w0 = time.perf_counter()
results_io.write_csv(sys.argv[3], data[:, 0], columns)  # imports pyarrow on its first call
print(json.dumps({"total": time.perf_counter() - w0}))
"""


def bench_write(result: Any, tmp: Path, repeats: int) -> dict[str, list[float]]:
    """A 40 s S1 result: the CSV through results_io (warm, and in a fresh process with its imports),
    numpy.savetxt as before, Parquet."""
    import json

    from orchestration import results_io

    names = list(result.signals)
    table = np.column_stack([result.time, *result.signals.values()])
    np.save(tmp / "s1.npy", table)
    (tmp / "names.json").write_text(json.dumps(names))
    header = ",".join(["time", *names])

    def fresh() -> float:
        out = subprocess.run([sys.executable, "-c", WRITE_PROBE, str(tmp / "s1.npy"), str(tmp / "names.json"),
                              str(tmp / "fresh.csv")], env=ENV, cwd=ROOT, capture_output=True, text=True, check=True)
        return float(json.loads(out.stdout)["total"])

    def clock(fn: Callable[[], Any]) -> Callable[[], float]:
        def run() -> float:
            t0 = time.perf_counter()
            fn()
            return time.perf_counter() - t0
        return run

    paths = {
        "csv": clock(lambda: results_io.write_csv(tmp / "w.csv", result.time, result.signals)),
        "csv-fresh": fresh,
        "parquet": clock(lambda: results_io.write_parquet(tmp / "w.parquet", result.time, result.signals,
                                                          result.units)),
        "savetxt": clock(lambda: np.savetxt(tmp / "s.csv", table, delimiter=",", header=header, comments="",
                                            fmt="%.17g")),
    }
    samples = round_robin(paths, repeats)
    samples["size"] = [(tmp / "w.csv").stat().st_size, (tmp / "w.parquet").stat().st_size]
    return samples


def bench_sweep(runs: int, workers: int = 2) -> tuple[float, int]:
    """Runs per minute of the model-mismatch sweep (S1, 40 s each) cut to ``runs`` runs, cluster start included."""
    from orchestration.sweep import load_sweep, run_sweep

    spec = load_sweep(ROOT / "scenarios" / "sweeps" / "model_mismatch.toml")
    spec.samples = max(1, runs // len(spec.variants))
    spec.metrics = ["max_position_error"]
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        frame = run_sweep(spec, out, workers=workers, progress=False)
        wall = time.perf_counter() - start
    if not (frame["status"] == "ok").all():
        raise RuntimeError(f"sweep runs failed: {frame['error'].tolist()}")
    return len(frame) / wall * 60.0, len(frame)


def _section(key: str) -> str:
    text = DOC.read_text() if DOC.exists() else ""
    m = re.search(rf"<!-- bench:{key} -->(.*?)<!-- /bench:{key} -->", text, re.S)
    return m.group(1) if m else ""


def component_rows() -> list[str]:
    """Plant, MPC, observer: the numbers bench_plant.py and bench_control.py wrote (same make bench)."""
    plant_text, control = _section("plant"), _section("control")
    fmu = re.search(r"\| FMI 2\.0: UUVPlant\.fmu[^|]*\| ([\d.]+) µs", plant_text)
    kernel = re.search(r"compiled kernel \(ctypes\) \| ([\d.]+) µs", plant_text)
    mpc = re.search(r"\| S1 step setpoint \| 30 \| \d+ \| ([\d.]+) / ([\d.]+) / ", control)
    obs = re.search(r"\| ESO4 bandwidth \| ([\d.]+) \| ([\d.]+) / ([\d.]+)", control)
    rows = []
    if fmu and kernel:
        rows.append(f"| plant, CPU per 10 ms step (Plant step section) | <= 50 µs | {kernel.group(1)} µs in "
                    f"process, {fmu.group(1)} µs through FMI | {_verdict(float(fmu.group(1)), 50.0)} |")
    else:
        rows.append("| plant | <= 50 µs | see the Plant step section | — |")
    if mpc:
        a, b = float(mpc.group(1)), float(mpc.group(2))
        rows.append(f"| MPC, CPU per solve at N = 30, S1 (median / p99; Control section) | <= 0.4 / 1 ms | "
                    f"{a:.2f} / {b:.2f} ms | {_verdict(max(a / 0.4, b), 1.0)} |")
    else:
        rows.append("| MPC | <= 0.4 / 1 ms | see the Control components section | — |")
    if obs:
        rows.append(f"| observer step, ESO4 (CPU per step over a block of steps; Control section) | <= 10 µs | "
                    f"{obs.group(1)} µs (per-step median {obs.group(2)} µs, timer reads included) | "
                    f"{_verdict(float(obs.group(1)), 10.0)} |")
    else:
        rows.append("| observer step | <= 10 µs | see the Control components section | — |")
    return rows


# --------------------------------------------------------------------------- issue 11: native FMUs

def bench_native(tmp: Path, repeats: int, stop: float) -> tuple[dict[str, list[float]], int]:
    """The DP-ship demo (five FMI 1.0 FMUs, native code) as shipped, Jacobi h = 0.04 s: whole commands."""
    out = tmp / "dp"
    timed(uuv(["run", str(DP_SHIP), "--stop", repr(stop), "--no-plots"], out))
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    names = [n for n in header if n != "time"]
    h = "0.04"
    paths: dict[str, Callable[[], Any]] = {
        "uuv-cosim": lambda: timed(uuv(["run", str(DP_SHIP), "--stop", repr(stop), "--no-plots"], out))[0],
        "libcosimpy": lambda: timed([sys.executable, str(RUNNERS / "run_libcosim.py"), str(DP_SHIP), h, repr(stop),
                                     str(tmp / "dp-libcosim.csv"), *names])[0],
        "ecospy": lambda: timed([sys.executable, str(RUNNERS / "run_ecos.py"), str(DP_SHIP.parent), h, repr(stop),
                                 "-", str(tmp / "dp-ecos.csv"), *names])[0],
    }
    usable = {}
    for name, fn in paths.items():
        try:
            fn()
            usable[name] = fn
        except RuntimeError as exc:
            print(f"{name} cannot run the DP-ship demo: {str(exc)[-300:]}", flush=True)
    return round_robin(usable, repeats), len(names)


# --------------------------------------------------------------------------- report

def _verdict(value: float, limit: float, smaller: bool = True) -> str:
    ok = value <= limit if smaller else value >= limit
    return "met" if ok else "**not met**"


def floor_row(floor: dict[str, float], plain_s: float) -> str:
    """The table row of :func:`fmi_floor` against the plain loop's median wall time ``plain_s`` (s)."""
    per_run = floor["floor_us"] * 1e-6 * floor["steps"]
    return (f"| the FMI boundary alone (pythonfmu): S1's FMI calls per base step x one call with nothing behind it "
            f"| — | {floor['calls']:.1f} x {floor['call_us']:.2f} µs = {floor['floor_us']:.0f} µs per base step, "
            f"{per_run:.2f} s per run: (plain + that) / plain = {(plain_s + per_run) / plain_s:.2f} | — |")


def speed_section(cli: dict, tools: dict, inproc: dict, write: dict, sweep: tuple[float, int], repeats: int,
                  load: str, floor: dict[str, float]) -> str:
    walls = {k: [s[0] for s in v] for k, v in cli.items()}
    cpus = {k: [s[3] for s in v] for k, v in cli.items()}
    first = [s[1] for s in cli["no-plots"] + cli["default"]]
    tool_walls = {k: list(v) for k, v in tools.items()}
    ours_jacobi = med(tool_walls["uuv-cosim"])
    o_wall, o_cpu = [s[0] for s in inproc["orchestrated"]], [s[1] for s in inproc["orchestrated"]]
    p_wall, p_cpu = [s[0] for s in inproc["plain"]], [s[1] for s in inproc["plain"]]
    ratio_wall, ratio_cpu = med(o_wall) / med(p_wall), med(o_cpu) / med(p_cpu)
    csv_fresh = med(write["csv-fresh"])
    rows = [
        "| goal | target | measured | verdict |",
        "|---|---|---|---|",
        f"| `uuv-cosim run scenarios/s1_setpoint.toml`, whole command, default outputs (CSV, metrics, manifest, "
        f"figure3.png, report.html) | <= 1.0 s (RTF >= 40) | {spread(walls['default'])} s, RTF "
        f"{40.0 / med(walls['default']):.0f} | {_verdict(med(walls['default']), 1.0)} |",
        f"| the same with `--no-plots` (signals.csv, metrics, manifest) | <= 1.0 s | {spread(walls['no-plots'])} s, "
        f"RTF {40.0 / med(walls['no-plots']):.0f} | {_verdict(med(walls['no-plots']), 1.0)} |",
        f"| the same with `--no-plots --format csv,parquet` | — | {spread(walls['parquet'])} s | — |",
        f"| command to first step | <= 0.4 s | {spread(first)} s | {_verdict(med(first), 0.4)} |",
    ]
    for tool in ("libcosimpy", "ecospy"):
        if tool in tool_walls:
            r = med(tool_walls[tool]) / ours_jacobi
            rows.append(f"| S1 exported to SSP, Jacobi, whole command: {tool} / uuv-cosim | >= 3 | "
                        f"{med(tool_walls[tool]):.2f} s / {ours_jacobi:.2f} s = {r:.2f} | {_verdict(r, 3.0, False)} |")
        else:
            rows.append(f"| S1 exported to SSP: {tool} / uuv-cosim | >= 3 | {tool} not installed | — |")
    rows += [
        f"| orchestrated / plain loop (`components.closed_loop.simulate`), one process, S1 | <= 1.10 | "
        f"{ratio_wall:.2f} wall ({med(o_wall):.2f} / {med(p_wall):.2f} s), {ratio_cpu:.2f} CPU | "
        f"{_verdict(ratio_wall, 1.10)} |",
        floor_row(floor, med(p_wall)),
        *component_rows(),
        f"| sweeps: S1 runs per minute on two workers ({sweep[1]} runs, cluster start included) | >= 60 | "
        f"{sweep[0]:.1f} | {_verdict(sweep[0], 60.0, False)} |",
        f"| results of a 40 s run written (signals.csv, {write['size'][0] / 1e6:.1f} MB, in a fresh process: "
        f"pyarrow's import included) | <= 0.1 s | {csv_fresh * 1e3:.0f} ms | {_verdict(csv_fresh, 0.1)} |",
    ]
    details = [
        "",
        f"Details (median (min-max) of {repeats}, s): default command {spread(walls['default'])}; "
        f"`--no-plots` {spread(walls['no-plots'])}; first step {spread(first)}; CPU of the whole command (user + "
        f"system): default {spread(cpus['default'])}, `--no-plots` {spread(cpus['no-plots'])}; "
        + "; ".join(f"{k} (S1 SSP, Jacobi) {spread(v)}" for k, v in tool_walls.items()) + ".",
        f"In one process: orchestrated S1 {spread(o_wall)} s wall, {spread(o_cpu)} s CPU; plain loop "
        f"{spread(p_wall)} s wall, {spread(p_cpu)} s CPU (instantiation to cleanup, nothing written). "
        "The boundary row (`fmi_floor`) counts S1's FMI calls per base step (a batched get or set of one type is "
        "one call, doStep one) and times each FMU's own get alone at the end of the run: a call with next to "
        "nothing behind pythonfmu's C++ wrapper, whose path doStep and set take too. An orchestrated run does the "
        "components' work plus these calls; the plain loop does the same work plus its own bookkeeping. With "
        "pythonfmu FMUs the ratio therefore stays above (work + boundary) / (work + bookkeeping) even if the "
        "master and the FMU adapters cost nothing.",
        f"Results of the 40 s S1 run: signals.csv through `orchestration.results_io` (pyarrow's writer) "
        f"{med(write['csv']) * 1e3:.0f} ms once pyarrow is imported, {csv_fresh * 1e3:.0f} ms in a fresh process "
        f"that has imported orchestration but not pyarrow (as a run); `numpy.savetxt` with 17 digits, as before, "
        f"{med(write['savetxt']) * 1e3:.0f} ms; "
        f"signals.parquet {med(write['parquet']) * 1e3:.0f} ms ({write['size'][1] / 1e6:.1f} MB).",
    ]
    head = [
        "## Speed (issue 13)",
        "",
        "`bench/bench_speed.py`, one sitting: each command run as a user runs it (a fresh process, Python's "
        "bytecode cache on, after one warm-up command: FMU and design caches filled), the paths compared taken "
        "round robin, medians of "
        f"{repeats}. The libcosim and ecos rows run the same system exported to SSP under Jacobi (their "
        "algorithm), and our command runs it under Jacobi too, every recorded signal written as CSV by all three.",
        f"Machine: {machine()}; load average {load} at the start (the machine is shared: a load above the "
        "core count inflates every wall time).",
        "",
    ]
    return "\n".join(head + rows + details)


def native_section(samples: dict, n_signals: int, stop: float, repeats: int) -> str:
    ours = med(samples["uuv-cosim"])
    rows = ["| tool | whole command, s (median (min-max)) | ratio to uuv-cosim |", "|---|---|---|"]
    for name, xs in samples.items():
        rows.append(f"| {name} | {spread(xs)} | {med(xs) / ours:.2f} |")
    missing = [t for t in ("libcosimpy", "ecospy") if t not in samples]
    steps = round(stop / 0.04)
    return "\n".join([
        "## Native FMUs: the master's own cost (issue 11)",
        "",
        f"`bench/bench_speed.py`: the OSP DP-ship demo as shipped (`tests/data/foreign/dp-ship`, five FMI 1.0 FMUs "
        f"with native binaries, 26 connections, Jacobi, h = 0.04 s), {stop:g} s simulated ({steps} steps), "
        f"{n_signals} signals recorded and written as CSV by every tool; whole commands, medians of {repeats}. "
        "The FMUs are the same native code in every tool, so the differences are the masters' (and their "
        "start-up).",
        f"Machine: {machine()}.",
        "",
        *rows,
        *([""] + [f"{t}: could not run this system (printed by the benchmark)." for t in missing] if missing else []),
    ])


TIMELINE_PROBE = r"""
import os, sys, time
def mark(label):
    os.write(2, f"TIMELINE {label} {time.time():.6f}\n".encode())
mark("interpreter")
from orchestration import program
program.one_blas_thread_by_default()  # before numpy loads, as the console script's entry does
from orchestration import cli, execution, observers, plot_worker, report
mark("imports")
def wrap(owner, name, label, before=None):
    fn = getattr(owner, name)
    def timed(*args, **kwargs):
        if before:
            mark(before)
        try:
            return fn(*args, **kwargs)
        finally:
            mark(label)
    setattr(owner, name, timed)
wrap(cli, "load_any", "scenario loaded")
wrap(cli, "build_system", "system built")
make_algorithm = execution.make_algorithm
def planned(*args, **kwargs):
    mark("FMUs instantiated")
    alg = make_algorithm(*args, **kwargs)
    wrap(alg, "initialize", "FMUs initialised")
    return alg
execution.make_algorithm = planned
wrap(execution.Execution, "_loop", "loop end", before="first step")
wrap(observers.Recorder, "write_csv", "CSV written")
wrap(execution.Execution, "_results", "metrics and manifest written")
wrap(report, "write_report", "report.html written")
wrap(plot_worker.PlotWorker, "wait", "figures received")
wrap(cli, "main", "command done")
exit_process = cli.exit_process
def leave(*args, **kwargs):
    mark("guard's exit" if cli.guard.guarding() else "run's exit")
    exit_process(*args, **kwargs)
cli.exit_process = leave
sys.argv = ["uuv-cosim", *sys.argv[1:]]
program.entry()
"""


def bench_timeline(tmp: Path, repeats: int) -> dict[str, list[dict[str, float]]]:
    """Where the whole command's wall time goes: s from the process's start to each phase (TIMELINE_PROBE, the
    last-seen mark of each label) and to its exit, for the default command and --no-plots, round robin."""
    def one(args: Sequence[str], out: Path) -> dict[str, float]:
        start = time.time()
        proc = subprocess.run([sys.executable, "-c", TIMELINE_PROBE, "run", str(S1), *args, "--out", str(out),
                               "--overwrite", "--no-progress"], cwd=ROOT, env=ENV, capture_output=True, text=True)
        end = time.time() - start
        if proc.returncode != 0:
            raise RuntimeError(f"timeline probe failed ({proc.returncode}): {proc.stderr[-2000:]}")
        marks = {}
        for line in proc.stderr.splitlines():
            if line.startswith("TIMELINE "):
                label, stamp = line[9:].rsplit(" ", 1)
                marks[label] = float(stamp) - start
        return {**marks, "exit": end}

    return round_robin({"default": lambda: one([], tmp / "tl-default"),
                        "no-plots": lambda: one(["--no-plots"], tmp / "tl-noplots")}, repeats)


def print_timeline(samples: dict[str, list[dict[str, float]]]) -> None:
    """Median s from the process's start to each phase (and the step from the phase before), per mode."""
    for mode, runs in samples.items():
        labels = sorted({k for r in runs for k in r}, key=lambda k: med([r[k] for r in runs if k in r]))
        print(f"{mode} (median of {len(runs)}):")
        previous = 0.0
        for label in labels:
            at = med([r[label] for r in runs if label in r])
            print(f"  {at:6.3f} s  (+{at - previous:5.3f})  {label}")
            previous = at


def quick(repeats: int, load: str) -> int:
    """The rows of the command-line and in-process measures, printed (a check between full runs)."""
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as d:
        cli = bench_cli(Path(d), repeats)
    inproc, _ = bench_inprocess(max(3, repeats // 2))
    print(f"load average {load} at the start, {load_average()} at the end; medians (min-max) of {repeats}")
    for k, v in cli.items():
        print(f"{k}: wall {spread([s[0] for s in v])} s, CPU {spread([s[3] for s in v])} s, "
              f"first step {spread([s[1] for s in v])} s")
    o, p = inproc["orchestrated"], inproc["plain"]
    for i, what in ((0, "wall"), (1, "CPU")):
        num, den = med([s[i] for s in o]), med([s[i] for s in p])
        print(f"in process, {what}: orchestrated {num:.3f} s / plain {den:.3f} s = {num / den:.2f}")
    print(floor_row(fmi_floor(), med([s[0] for s in p])))
    return 0


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sweep-runs", type=int, default=32)
    parser.add_argument("--native-stop", type=float, default=40.0, help="simulated time of the DP-ship demo, s")
    parser.add_argument("--no-write", action="store_true", help="print the sections, leave docs/benchmarks.md")
    parser.add_argument("--quick", action="store_true",
                        help="only the command-line and in-process S1 rows, printed (docs/benchmarks.md left as is)")
    parser.add_argument("--timeline", action="store_true",
                        help="only the timeline of S1's command (default and --no-plots), printed")
    args = parser.parse_args(argv)
    load = load_average()
    if args.quick:
        return quick(args.repeats, load)
    if args.timeline:
        with tempfile.TemporaryDirectory(prefix="bench-timeline-") as d:
            samples = bench_timeline(Path(d), args.repeats)
        print(f"load average {load} at the start, {load_average()} at the end")
        print_timeline(samples)
        return 0
    with tempfile.TemporaryDirectory(prefix="bench-speed-") as d:
        tmp = Path(d)
        cli = bench_cli(tmp, args.repeats)
        print("cli", {k: med([s[0] for s in v]) for k, v in cli.items()}, flush=True)
        tools = bench_tools(tmp, max(3, args.repeats // 2))
        print("tools", {k: med(v) for k, v in tools.items()}, flush=True)
        inproc, result = bench_inprocess(max(3, args.repeats // 2))
        floor = fmi_floor()
        write = bench_write(result, tmp, args.repeats)
        sweep = bench_sweep(args.sweep_runs)
        print("sweep", sweep, flush=True)
        native, n_signals = bench_native(tmp, max(3, args.repeats // 2), args.native_stop)
    sections = {
        "speed": speed_section(cli, tools, inproc, write, sweep, args.repeats, load, floor),
        "speed-native": native_section(native, n_signals, args.native_stop, max(3, args.repeats // 2)),
    }
    for key, body in sections.items():
        if not args.no_write:
            write_section(key, body)
        print(body, flush=True)
    return 0


if __name__ == "__main__":
    from orchestration.process_exit import exit_process

    exit_process(main(sys.argv[1:]))  # pythonfmu 0.7.0 can abort at interpreter teardown
