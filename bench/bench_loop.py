"""Orchestrated S1 against the plain loop of the same components, one process (issue 13's 1.10 goal).

Usage: ``.venv/bin/python bench/bench_loop.py [--repeats 5] [--per-fmu | --master-cost | --profile] [--fmus DIR]``

- default: after one warm-up of each, ``repeats`` rounds taken round robin of (a) the orchestrated S1
  (``run(load_scenario(scenarios/s1_setpoint.toml))``: the five FMUs through fmpy and the master,
  Gauss-Seidel, instantiation to cleanup, nothing written) and (b) ``components.closed_loop.simulate``
  with the same components; prints the medians (min-max), wall and CPU, and the ratio. Measured as
  ``bench/bench_speed.py``'s in-process row does (one BLAS thread), so the numbers compare.
- ``--per-fmu``: one instrumented orchestrated run (each slave's set / step / get timed with
  ``perf_counter``) and one instrumented plain loop (each component call timed): µs per base step.
- ``--master-cost``: the master's Gauss-Seidel steps against a flat loop making the same FMI calls with the
  same prepared arguments (and no checks): the master's own cost per base step.
- ``--profile``: cProfile of one orchestrated run, the top functions by own time.
- ``--fmus DIR``: take the FMUs from DIR (e.g. a private ``python -m fmus.build --out DIR``), not fmus/build/.

Numbers are indicative (a shared machine); no test times anything.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
S1 = ROOT / "scenarios" / "s1_setpoint.toml"
sys.path.insert(0, str(ROOT))

from orchestration.program import one_blas_thread_by_default  # noqa: E402 (before numpy, as uuv-cosim does)

one_blas_thread_by_default()
sys.path.insert(0, str(ROOT / "bench"))

from _report import round_robin  # noqa: E402

FMU_DIR: Path | None = None
"""--fmus: the folder of the FMUs S1 uses (default: the scenario's, fmus/build/)."""


def s1() -> Any:
    """scenarios/s1_setpoint.toml, its FMUs taken from FMU_DIR when given."""
    from orchestration import load_scenario

    scenario = load_scenario(S1)
    if FMU_DIR is not None:
        for component in scenario.components.values():
            component.fmu = FMU_DIR / Path(component.fmu).name
    return scenario


def orchestrated() -> tuple[float, float, Any]:
    """The orchestrated S1, nothing written: wall and CPU time (s) and the result."""
    from orchestration import run

    c0, w0 = time.process_time(), time.perf_counter()
    result = run(s1())
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    if not result.ok:
        raise RuntimeError(f"S1 failed: {result.fault}")
    return wall, cpu, result


def plain() -> tuple[float, float, Any]:
    """``components.closed_loop.simulate`` on S1 with the components of the scenario (ESO4 + MPC)."""
    from components.closed_loop import scenario, simulate
    from components.mpc import Mpc
    from components.observer import ExtendedStateObserver
    from components.params import vehicle_params

    c0, w0 = time.process_time(), time.perf_counter()
    params = vehicle_params("table1")
    s1 = scenario("s1", params)
    result = simulate(params, Mpc(params), ExtendedStateObserver(params, channels=4), s1.reference, s1.disturbance,
                      s1.duration, h=0.01, max_step=1e-3)
    return time.perf_counter() - w0, time.process_time() - c0, result


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.3f} ({min(values):.3f}-{max(values):.3f})"


def ratio(repeats: int) -> None:
    """Medians of ``repeats`` round-robin rounds, orchestrated / plain."""
    samples = round_robin({"orchestrated": orchestrated, "plain": plain}, repeats)
    o, p = samples["orchestrated"], samples["plain"]
    loop = [s[2].loop_time for s in o]
    print(f"load average {os.getloadavg()[0]:.2f}, medians (min-max) of {repeats}, s")
    for what, i in (("wall", 0), ("CPU", 1)):
        num, den = statistics.median(s[i] for s in o), statistics.median(s[i] for s in p)
        print(f"{what}: orchestrated {spread([s[i] for s in o])} / plain {spread([s[i] for s in p])} "
              f"= {num / den:.3f}")
    print(f"orchestrated stepping loop alone (loop_time): {spread(loop)}")


class _Timer:
    """Accumulated seconds per (component, phase)."""

    def __init__(self) -> None:
        self.total: dict[tuple[str, str], float] = {}

    def wrap(self, name: str, phase: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        key = (name, phase)
        self.total[key] = 0.0
        clock, total = time.perf_counter, self.total

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                total[key] += clock() - t0

        return timed

    def table(self, steps: int, title: str) -> None:
        print(f"\n{title}: µs per base step ({steps} steps)")
        names = sorted({k[0] for k in self.total})
        phases = sorted({k[1] for k in self.total})
        print("| component | " + " | ".join(phases) + " | sum |")
        print("|---" * (len(phases) + 2) + "|")
        grand = 0.0
        for n in names:
            row = [self.total.get((n, p), 0.0) / steps * 1e6 for p in phases]
            grand += sum(row)
            print(f"| {n} | " + " | ".join(f"{v:.1f}" for v in row) + f" | {sum(row):.1f} |")
        print(f"| all | | | | {grand:.1f} |" if len(phases) == 3 else f"| all | {grand:.1f} |")


def per_fmu() -> None:
    """Time each slave's set, step and get in one orchestrated run, and each component call in the plain loop."""
    from orchestration import algorithm, run

    timer = _Timer()
    original = algorithm.MasterAlgorithm.__init__

    def instrumented(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        for node in self.nodes:
            node.set = timer.wrap(node.name, "set", node.set)
            node.step = timer.wrap(node.name, "step", node.step)
            node.get = timer.wrap(node.name, "get", node.get)

    algorithm.MasterAlgorithm.__init__ = instrumented  # type: ignore[method-assign]
    try:
        run(s1())  # warm-up
        for v in timer.total:
            timer.total[v] = 0.0
        w0 = time.perf_counter()
        result = run(s1())
        wall = time.perf_counter() - w0
    finally:
        algorithm.MasterAlgorithm.__init__ = original  # type: ignore[method-assign]
    timer.table(result.steps_done, f"orchestrated (wall {wall:.3f} s, loop {result.loop_time:.3f} s)")
    plain_components()


def plain_components() -> None:
    """The plain loop with each component call timed (the same calls simulate makes)."""
    from components import closed_loop
    from components.integrators import PlantSimulator
    from components.mpc import Mpc
    from components.observer import ExtendedStateObserver
    from components.params import vehicle_params

    params = vehicle_params("table1")
    timer = _Timer()
    s1 = closed_loop.scenario("s1", params)
    closed_loop.simulate(params, Mpc(params), ExtendedStateObserver(params, channels=4), s1.reference,
                         s1.disturbance, s1.duration, h=0.01, max_step=1e-3)  # warm-up
    mpc, eso = Mpc(params), ExtendedStateObserver(params, channels=4)
    mpc.step = timer.wrap("controller", "step", mpc.step)  # type: ignore[method-assign]
    eso.step = timer.wrap("observer", "step", eso.step)  # type: ignore[method-assign]
    for name, obj in (("reference", s1.reference), ("disturbance", s1.disturbance)):
        object.__setattr__(obj, "evaluate", timer.wrap(name, "step", obj.evaluate))  # frozen dataclasses
    step = PlantSimulator.step
    PlantSimulator.step = timer.wrap("plant", "step", step)  # type: ignore[method-assign]
    try:
        w0 = time.perf_counter()
        res = closed_loop.simulate(params, mpc, eso, s1.reference, s1.disturbance, s1.duration, h=0.01, max_step=1e-3)
        wall = time.perf_counter() - w0
    finally:
        PlantSimulator.step = step  # type: ignore[method-assign]
    timer.table(len(res.t) - 1, f"plain loop (wall {wall:.3f} s)")


def _initialised() -> tuple[Any, dict[str, Any]]:
    """S1's master (Gauss-Seidel) and slaves, initialised, ready for step 0."""
    from orchestration import build_system
    from orchestration.algorithm import make_algorithm
    from orchestration.execution import default_slave_factory

    scenario = s1()
    system = build_system(scenario)
    slaves = {n: default_slave_factory(n, inst, scenario.components[n].fmu) for n, inst in system.instances.items()}
    alg = make_algorithm(system, slaves)
    alg.initialize()
    return alg, slaves


def master_cost(steps: int = 4000, repeats: int = 3) -> None:
    """The master's own cost: its Gauss-Seidel steps against the same FMI calls made from a flat loop.

    The flat loop makes, per base step and in the same order, the master's calls and nothing else: the
    input ``take``, the bound set / doStep / get C functions with their prepared arguments (no status or
    finiteness check, no bookkeeping). CPU time per base step over the first ``steps`` steps, each path
    from a fresh instantiation, alternated ``repeats`` times.
    """
    samples: dict[str, list[float]] = {"master (GaussSeidel.step)": [], "flat loop of the same FMI calls": []}
    for _ in range(repeats):
        alg, slaves = _initialised()
        c0 = time.process_time()
        for k in range(steps):
            alg.step(k)
        samples["master (GaussSeidel.step)"].append((time.process_time() - c0) / steps * 1e6)
        for slave in slaves.values():
            slave.close()
        alg, slaves = _initialised()
        plan = [(node.take if node.has_inputs else None, [(g.f, g.args) for g in node.slave._writes],
                 node.slave._do_step, node.slave._step_c, node.slave._step_args,
                 [(g.f, g.args) for g in node.slave._reads]) for node in alg.nodes]
        h = alg.h
        c0 = time.process_time()
        for k in range(steps):
            t = k * h
            for take, sets, do_step, c, tail, gets in plan:
                if take is not None:
                    take()
                    for f, a in sets:
                        f(*a)
                do_step(c, t, h, *tail)
                for f, a in gets:
                    f(*a)
        samples["flat loop of the same FMI calls"].append((time.process_time() - c0) / steps * 1e6)
        for slave in slaves.values():
            slave.close()
    for name, values in samples.items():
        each = ", ".join(f"{v:.1f}" for v in values)
        print(f"{name}: {statistics.median(values):.1f} µs per base step (CPU; {each})")


def profile() -> None:
    """cProfile of one orchestrated run (after a warm-up), top 40 by own time."""
    import cProfile
    import pstats

    orchestrated()
    prof = cProfile.Profile()
    prof.enable()
    orchestrated()
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(int(os.environ.get("TOP", "40")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--per-fmu", action="store_true", help="time each FMU's set/step/get and each component")
    parser.add_argument("--profile", action="store_true", help="cProfile of one orchestrated run")
    parser.add_argument("--master-cost", action="store_true",
                        help="the master's steps against a flat loop of the same FMI calls")
    parser.add_argument("--fmus", type=Path, help="folder of the FMUs (e.g. a private `python -m fmus.build --out`)")
    args = parser.parse_args()
    global FMU_DIR
    FMU_DIR = args.fmus
    if args.profile:
        profile()
    elif args.master_cost:
        master_cost()
    elif args.per_fmu:
        per_fmu()
    else:
        ratio(args.repeats)
    sys.stdout.flush()
    os._exit(0)  # pythonfmu's interpreter teardown can abort (PREAMBLE known facts)


if __name__ == "__main__":
    main()
