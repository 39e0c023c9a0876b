"""Cost of out-of-process hosting (orchestration.isolation): S1 isolated against in-process (issue 12's measure).

    .venv/bin/python bench/bench_isolation.py [--repeats N] [--no-write]

The whole command ``uuv-cosim run scenarios/s1_setpoint.toml --no-plots`` (40 s, 4000 steps, five
FMUs), every FMU in-process or each in a worker process of its own (``--isolate all``), under
Gauss-Seidel and Jacobi; the isolated runs also with the placement policy switched off
(``UUV_COSIM_PLACEMENT=off``: the scheduler spreads the processes over the CPUs); under Jacobi also
the MPC alone isolated (``--isolate controller``: the policy moves its worker to the other CPU, where
it steps while the master steps the four others; ``one CPU``: ``UUV_COSIM_PLACEMENT=one-cpu``, the
worker kept on the master's CPU). One warm-up
round, then ``--repeats`` rounds interleaved (a loaded machine slows all alike); medians
(min-max). Also the round trip of one isolated step + get of the Reference FMU (the cheapest)
against the same calls in-process, µs.

Also a fleet of two S1 vehicles under Jacobi, in-process against vehicle 2's five FMUs in one worker
group (``--isolate '*_2:vehicle_2'``) stepping on the other CPU in parallel with the master's vehicle 1.

Goals (issue 12): isolation at most 1.5x in-process; Jacobi with isolated FMUs faster than
in-process Jacobi. Prints the Markdown section; ``--write`` puts it in docs/benchmarks.md as
``bench:speed-isolation`` (written by `make bench`).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
S1 = ROOT / "scenarios" / "s1_setpoint.toml"
CASES: dict[str, tuple[str, str | None, str]] = {
    # name: (algorithm, components isolated (--isolate), placement); S1
    "gs in-process": ("gauss-seidel", None, "on"),
    "gs isolated": ("gauss-seidel", "all", "on"),
    "gs isolated, one CPU": ("gauss-seidel", "all", "one-cpu"),
    "gs isolated, placement off": ("gauss-seidel", "all", "off"),
    "gs isolated, one worker group": ("gauss-seidel", "all:w", "on"),
    "gs isolated, one worker group, one CPU": ("gauss-seidel", "all:w", "one-cpu"),
    "gs MPC isolated": ("gauss-seidel", "controller", "on"),
    "jacobi in-process": ("jacobi", None, "on"),
    "jacobi isolated": ("jacobi", "all", "on"),
    "jacobi isolated, placement off": ("jacobi", "all", "off"),
    "jacobi isolated, one worker group": ("jacobi", "all:w", "on"),
    "jacobi MPC isolated": ("jacobi", "controller", "on"),
    "jacobi MPC isolated, one CPU": ("jacobi", "controller", "one-cpu"),
    "jacobi MPC isolated, placement off": ("jacobi", "controller", "off"),
}
FLEET_CASES: dict[str, tuple[tuple[str, ...], str]] = {
    # name: (--isolate items, placement); two S1 vehicles (fleet_file) under Jacobi
    "fleet in-process": ((), "on"),
    "fleet vehicle 2 in one worker group": (("*_2:vehicle_2",), "on"),
    "fleet vehicle 2 in one worker group, one CPU": (("*_2:vehicle_2",), "one-cpu"),
    "fleet each vehicle in a worker group": (("*_1:vehicle_1", "*_2:vehicle_2"), "on"),
}


def fleet_file(folder: Path) -> Path:
    """Two vehicles of scenarios/fleet_setpoints.toml for 40 s (S1's length) under Jacobi, in ``folder``."""
    path = folder / "fleet2_jacobi.toml"
    path.write_text(f'extends = "{ROOT / "scenarios" / "fleet_setpoints.toml"}"\nname = "fleet2_jacobi"\n'
                    '[fleet]\ncount = 2\ntemplate = ["plant", "disturbance", "observer", "reference", "controller"]\n'
                    '[fleet.start_values]\n"reference.target[1:4]" = [[1.0, 2.0, -3.0, 0.0], [-1.0, 2.0, -2.0, 0.5]]\n'
                    '"disturbance.torque2_sine_phase" = [1.5707963267948966, 0.0]\n'
                    '[simulation]\nstop = 40.0\nalgorithm = "jacobi"\n')
    return path


def _command() -> list[str]:
    script = Path(sys.executable).parent / "uuv-cosim"
    fallback = [sys.executable, "-c", "from orchestration.program import entry; entry()"]
    return [str(script)] if script.exists() else fallback


def whole_command(out: Path, algorithm: str, isolate: str | Sequence[str] | None, placement: str,
                  scenario: Path = S1) -> float:
    """Wall time of one ``uuv-cosim run SCENARIO --no-plots`` (s), ``--isolate`` each of ``isolate`` (None: none)."""
    items = [isolate] if isinstance(isolate, str) else list(isolate or ())
    cmd = [*_command(), "run", str(scenario), "--no-plots", "--no-progress", "--out", str(out), "--overwrite",
           "--algorithm", algorithm, *[a for item in items for a in ("--isolate", item)]]
    env = dict(os.environ, UUV_COSIM_PLACEMENT=placement)
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return wall


def round_trip(steps: int = 3000) -> dict[str, float]:
    """µs per step + get of the Reference FMU: in-process, isolated (placed), isolated with placement off."""
    import numpy as np

    from orchestration.interface import load_interface
    from orchestration.isolation import PLACEMENT_VARIABLE, IsolatedSlave
    from orchestration.slave import FMUSlave

    fmu = ROOT / "fmus" / "build" / "Reference.fmu"
    itf = load_interface(fmu)
    outs = [itf.variables[n] for n in itf.names("output")]
    res = {}
    for key, cls, placement in (("in-process", FMUSlave, "on"), ("isolated", IsolatedSlave, "on"),
                                ("isolated, placement off", IsolatedSlave, "off")):
        os.environ[PLACEMENT_VARIABLE] = placement
        s = cls("reference", fmu, itf)
        out = np.zeros(len(outs))
        s.bind(outs, out, [], np.zeros(0))
        s.initialize([], 0.0, 1e9)
        s.exit_initialization()
        s.step(0.0, 0.01)
        s.get()
        t0 = time.perf_counter()
        for k in range(1, steps + 1):
            s.step(k * 0.01, 0.01)
            s.get()
        res[key] = (time.perf_counter() - t0) / steps * 1e6
        s.close()
    os.environ.pop(PLACEMENT_VARIABLE, None)
    return res


def measure(repeats: int = 3) -> dict[str, list[float]]:
    """Whole-command wall times (s) of every case of :data:`CASES`, ``repeats`` interleaved rounds after a warm-up."""
    samples: dict[str, list[float]] = {k: [] for k in (*CASES, *FLEET_CASES)}
    with tempfile.TemporaryDirectory(prefix="bench-isolation-") as d:
        fleet = fleet_file(Path(d))
        for rnd in range(repeats + 1):
            for key, case in CASES.items():
                wall = whole_command(Path(d) / key.replace(" ", "-").replace(",", ""), *case)
                if rnd:
                    samples[key].append(wall)
            for key, (isolate, placement) in FLEET_CASES.items():
                wall = whole_command(Path(d) / key.replace(" ", "-").replace(",", ""), "jacobi", isolate, placement,
                                     fleet)
                if rnd:
                    samples[key].append(wall)
    return samples


def _spread(xs: Sequence[float]) -> str:
    return f"{statistics.median(xs):.2f} ({min(xs):.2f}-{max(xs):.2f})"


def section(samples: dict[str, list[float]], rt: dict[str, float] | None, load: tuple[str, str]) -> str:
    """The Markdown section ``speed-isolation`` of docs/benchmarks.md."""
    from _report import machine

    med = {k: statistics.median(v) for k, v in samples.items()}
    rows = ["| system, algorithm | FMUs | whole command, s | ratio to in-process |", "|---|---|---|---|"]
    names = {"gs": "S1, Gauss-Seidel", "jacobi": "S1, Jacobi", "fleet": "two vehicles, Jacobi"}
    for key, xs in samples.items():
        alg, where = key.split(" ", 1)
        base = med[f"{alg} in-process"]
        rows.append(f"| {names[alg]} | {where} | {_spread(xs)} | {med[key] / base:.2f} |")
    n = len(next(iter(samples.values())))
    lines = [
        "## Isolated FMUs (issue 12)",
        "",
        "`bench/bench_isolation.py`: `uuv-cosim run scenarios/s1_setpoint.toml --no-plots` with every FMU in-process "
        f"or in a worker process of its own (`--isolate all`; `MPC isolated`: `--isolate controller`), medians "
        f"(min-max) of {n} interleaved rounds after a warm-up. Workers are forked from the master; from the first "
        "step the master and every worker run on the master's CPU (the placement policy of "
        "`orchestration.isolation`; `placement off`: `UUV_COSIM_PLACEMENT=off`, the scheduler spreads them; "
        "`one CPU`: `UUV_COSIM_PLACEMENT=one-cpu`, never apart). Under Gauss-Seidel the reference and the "
        "disturbance (no connected input) are begun a base step ahead, and after 100 steps the policy moves their "
        "workers to the other CPU, if the machine is otherwise idle, where they sleep between steps; `one CPU` "
        "keeps them on the master's (as before that change). Under "
        "Jacobi the master starts the step of every isolated FMU (`step_begin`) before awaiting any (`step_end`), "
        "and after 100 steps the policy moves the MPC's worker (the only FMU of S1 with more than 30 µs of CPU "
        "time per step) to the other CPU, if the machine is otherwise idle, where it spins on its shared memory "
        "for the next step while the master steps the others. `two vehicles`: the fleet of "
        "scenarios/fleet_setpoints.toml with two S1 vehicles for 40 s under Jacobi; `vehicle 2 in one worker "
        "group`: `--isolate '*_2:vehicle_2'`, its five FMUs in one worker process, which the policy moves to the "
        "other CPU while the master steps vehicle 1; `each vehicle in a worker group`: `--isolate '*_1:vehicle_1' "
        "--isolate '*_2:vehicle_2'`, the master steps no FMU itself. "
        "`isolated, one worker group`: `--isolate all:w`, every FMU out of the master's process, all five in one "
        "worker process, which under Gauss-Seidel the policy moves to the other CPU after 100 steps, where it "
        "spins on its FMUs' shared memory (`one CPU`: kept on the master's, on its pipes).",
        f"Machine: {machine()}; load average {load[0]} at the start, {load[1]} at the end.",
        "",
        *rows,
    ]
    if rt:
        lines += ["", "One step + get of the Reference FMU: " + ", ".join(f"{k} {v:.1f} µs" for k, v in rt.items())
                  + "."]
    return "\n".join(lines)


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.1f}"
    except OSError:
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-write", action="store_true", help="print the section, leave docs/benchmarks.md alone")
    args = p.parse_args(argv)
    load0 = _load()
    samples = measure(args.repeats)
    rt = round_trip()
    body = section(samples, rt, (load0, _load()))
    print(body, flush=True)
    if not args.no_write:
        from _report import write_section

        write_section("speed-isolation", body)
    return 0


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    from orchestration.process_exit import exit_process

    exit_process(status)
