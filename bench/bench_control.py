"""Benchmark of the control components: MPC solve time (N = 30, 60) and observer step cost.

The MPC is timed on the QP sequences of the closed-loop scenarios S1 (setpoint step from rest, the
hardest transient: rotors and tilt limit saturated for the first seconds), S1 with a 10 s minimum-jerk
approach, and S2 (helix), run with :mod:`components.closed_loop` (ESO4 + MPC mode 'model', table1).
Reported per solve: OSQP run time (update + solve), wall time of the whole ``Mpc.solve`` call
(targets, vectors, solve), and iterations, as median, p99 and max. The real-time budget is the MPC
step, 50 ms.

Usage::

    .venv/bin/python bench/bench_control.py [--quick] [--repeats R] [--no-write]

Prints a markdown section and writes it into docs/benchmarks.md (section ``control``, via
bench/_report.py). Each run is repeated R times (default 3): the table gives the median over the
runs of each per-run statistic, and the largest maximum seen. Iterations are deterministic.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from _report import machine, write_section

from components.closed_loop import scenario, simulate
from components.mpc import Mpc
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
from components.reference import Setpoint

PARAMS = vehicle_params("table1")


class _TimedMpc:
    """Wraps Mpc.step to record the wall time and diagnostics of each new solve."""

    def __init__(self, mpc: Mpc) -> None:
        self.mpc = mpc
        self.wall: list[float] = []
        self.osqp: list[float] = []
        self.iters: list[int] = []
        self.cpu: list[float] = []
        self._last = None

    def step(self, h, xhat, dhat, ref_pos, ref_vel, ref_acc, t=None):
        c0 = time.thread_time()
        out = self.mpc.step(h, xhat, dhat, ref_pos, ref_vel, ref_acc, t=t)
        cpu = time.thread_time() - c0
        if out is not self._last:
            self.cpu.append(cpu)
            self.wall.append(out.wall_time)
            self.osqp.append(out.solve_time)
            self.iters.append(out.iterations)
            self._last = out
        return out


def _stats(runs: list[list[float]], scale: float = 1e3) -> str:
    """median over runs of (median, p99) per run, and the largest max of all runs (ms)."""
    med = np.median([np.median(r) for r in runs]) * scale
    p99 = np.median([np.percentile(r, 99) for r in runs]) * scale
    worst = max(max(r) for r in runs) * scale
    return f"{med:.2f} / {p99:.2f} / {worst:.2f}"


def bench_mpc(quick: bool, repeats: int) -> list[str]:
    rows = ["| case | N | solves | CPU ms (median / p99 / max) | OSQP time ms (median / p99 / max) "
            "| wall ms (median / p99 / max) | iterations (median / p99 / max) | position RMS m | run s |",
            "|---|---|---|---|---|---|---|---|---|"]
    s1 = scenario("s1", PARAMS)
    s2 = scenario("s2", PARAMS)
    smooth = Setpoint(target=[1, 2, -3, 0], start=[0, 0, 0, 0], duration=10.0)
    tuned = dict(Q=(100.0, 100.0, 100.0, 2.0, 2.0, 2.0, 20.0, 20.0, 20.0, 0.2, 0.2, 0.2), operating_point="steady",
                 estimated_channels=6)
    eso6 = dict(channels=6, bandwidth_position=10.0, bandwidth_attitude=20.0)
    cases = [
        ("S1 step setpoint", "s1", s1.reference, 20.0 if quick else s1.duration, {}, {}),
        ("S1 smooth approach 10 s", "s1", smooth, 20.0 if quick else s1.duration, {}, {}),
        ("S2 helix", "s2", s2.reference, 20.0 if quick else s2.duration, {}, {}),
        ("S2 helix, tuned (scenarios/s2_helix_tuned.toml)", "s2", s2.reference, 20.0 if quick else s2.duration,
         tuned, eso6),
    ]
    setups: list[float] = []
    for name, dist_name, ref, duration, mpc_kw, obs_kw in cases:
        for N in (30, 60):
            osqp_runs, wall_runs, cpu_runs, sims = [], [], [], []
            for _ in range(repeats):
                mpc = Mpc(PARAMS, horizon=N, **mpc_kw)
                # set-up (DARE, OSQP factorisation) outside the timed loop: once per (Ts, yaw)
                t0 = time.perf_counter()
                mpc.structure(0.05, 0.0)
                setups.append(time.perf_counter() - t0)
                timed = _TimedMpc(mpc)
                obs = ExtendedStateObserver(PARAMS, **(obs_kw or dict(channels=4)))
                dist = scenario(dist_name, PARAMS).disturbance
                t0 = time.perf_counter()
                res = simulate(PARAMS, timed, obs, ref, dist, duration)
                sims.append(time.perf_counter() - t0)
                osqp_runs.append(timed.osqp)
                wall_runs.append(timed.wall)
                cpu_runs.append(timed.cpu)
            it = np.asarray(timed.iters, dtype=float)
            rows.append(
                f"| {name} | {N} | {len(it)} | {_stats(cpu_runs)} | {_stats(osqp_runs)} | {_stats(wall_runs)} | "
                f"{np.median(it):.0f} / {np.percentile(it, 99):.0f} / {it.max():.0f} | {res.rms():.4f} | "
                f"{np.median(sims):.1f} |"
            )
    rows += ["", f"QP set-up (model, DARE, OSQP setup), once per (Ts, yaw): median {np.median(setups) * 1e3:.1f} ms."]
    return rows


def bench_observer(n: int) -> list[str]:
    """Observer step cost: CPU per step over a block of ``n`` steps (two clock reads per block), and per step
    (two reads of each clock around every step: ``time.thread_time`` is a system call, ~0.8 µs here, part of
    which falls inside each timed step, so the per-step CPU median overstates the step by about 1 µs)."""
    rows = ["| observer | step CPU µs, mean of a block | step CPU µs (median / p99) | step wall µs (median / p99) "
            "| gain computation ms (cache miss) |", "|---|---|---|---|---|"]
    rng = np.random.default_rng(0)
    ys = rng.normal(scale=0.01, size=(n, 6))
    # yaw at the linearisation point: no gain recomputation inside the timed steps
    ys[:, 5] = 0.0
    omega = np.full(4, PARAMS.hover_omega)
    for label, kw in (("ESO4 bandwidth", dict(channels=4)), ("ESO6 bandwidth", dict(channels=6)),
                      ("ESO6 Kalman", dict(channels=6, method="kalman")),
                      ("baseline (no disturbance states)", dict(extended=False))):
        obs = ExtendedStateObserver(PARAMS, **kw)
        t0 = time.perf_counter()
        obs.gains(0.01, 0.0)
        t_gain = time.perf_counter() - t0
        obs.step(ys[0], omega, 0.01)
        blocks = []
        for _ in range(3):
            c0 = time.thread_time()
            for k in range(n):
                obs.step(ys[k], omega, 0.01)
            blocks.append((time.thread_time() - c0) / n)
        times = np.empty(n)
        cpu = np.empty(n)
        for k in range(n):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            obs.step(ys[k], omega, 0.01)
            times[k] = time.perf_counter() - t0
            cpu[k] = time.thread_time() - c0
        rows.append(f"| {label} | {np.median(blocks) * 1e6:.1f} | "
                    f"{np.median(cpu) * 1e6:.1f} / {np.percentile(cpu, 99) * 1e6:.1f} | "
                    f"{np.median(times) * 1e6:.1f} / {np.percentile(times, 99) * 1e6:.1f} | {t_gain * 1e3:.1f} |")
    return rows


_STARTUP = """
import sys, time
t0 = time.perf_counter()
from components.mpc import Mpc
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
t1 = time.perf_counter()
p = vehicle_params("table1")
ExtendedStateObserver(p, channels=4).gains(0.01, 0.0)
Mpc(p).structure(0.05, 0.0)
t2 = time.perf_counter()
heavy = [m for m in ("control", "matplotlib", "scipy.signal", "scipy.stats") if m in sys.modules]
print(t1 - t0, t2 - t1, ",".join(heavy) or "none")
"""


def bench_startup(repeats: int) -> list[str]:
    """Import of the observer and MPC modules, and their set-up (gains, DARE, QP), in fresh interpreters."""
    import subprocess
    import sys

    rows = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True, text=True, check=True).stdout
        imp, build, heavy = out.split()
        rows.append((float(imp), float(build), heavy))
    imp = np.median([r[0] for r in rows]) * 1e3
    build = np.median([r[1] for r in rows]) * 1e3
    return ["| import components.mpc + observer, ms | set-up ESO4 gains + MPC QP, ms | heavy modules imported |",
            "|---|---|---|", f"| {imp:.0f} | {build:.0f} | {rows[-1][2]} |"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 s runs instead of the full scenarios")
    parser.add_argument("--repeats", type=int, default=3, help="runs per case (default 3)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/benchmarks.md alone")
    args = parser.parse_args()
    lines = [
        "## Control components: MPC solve time, observer step",
        "",
        "`bench/bench_control.py`: the MPC timed on the QP sequences of closed-loop runs of the components",
        "(no FMI; plant 1 ms RK4, observer 10 ms, MPC Ts = 50 ms holding its command): S1 (setpoint step from",
        "rest: rotors and the tilt limit saturated for the first seconds, the worst case), S1 with a 10 s",
        "minimum-jerk approach, S2 (helix), and S2 with the tuned controller of scenarios/s2_helix_tuned.toml (ESO6",
        "10/20 rad/s, MPC at its operating point: one QP set-up, cached, per quantised operating point, counted in",
        "CPU and wall). Parameter set table1, ESO4 + MPC mode 'model' unless tuned, OSQP",
        "eps_abs = eps_rel = 1e-3 on the scaled QP, rho = 0.3, termination checked every 4 iterations, shifted",
        "warm start, no time limit; the compiled solver is called directly (no per-solve wrapper copies).",
        "CPU is the thread CPU time of the whole `Mpc.solve` call (immune to pre-emption by other processes);",
        "OSQP time is OSQP's run time (update + solve) and wall the wall time of the call. Budget: 50 ms.",
        f"Median over {args.repeats} runs of each per-run statistic; max is the largest of all runs.",
        f"Machine: {machine()}; load average at start {os.getloadavg()[0]:.2f} (wall and OSQP maxima of",
        "solves of at most 50 iterations above a few ms are pre-emption by other processes, not the solver).",
        "",
        "Start-up in a fresh interpreter (median of the runs): importing the MPC and observer modules, then",
        "designing an ESO4 (ZOH, Ackermann) and the MPC's QP (ZOH, DARE, OSQP set-up). The design runs on",
        "scipy/numpy (`components/lti_design.py`); python-control is only the tests' oracle.",
        "",
        *bench_startup(args.repeats),
        "",
        *bench_mpc(args.quick, args.repeats),
        "",
        "Observer: one predict + correct at a 10 ms step: CPU per step over blocks of 20000 steps (median of 3",
        "blocks; the clock read twice per block), CPU and wall of each step timed alone (median and p99 of 20000:",
        "`time.thread_time` is a system call, ~0.8 µs on a VM, part of which falls inside each timed step, so",
        "that median overstates the step by about 1 µs), and the gain computation on a cache miss (new step size",
        "or linearisation yaw).",
        "",
        *bench_observer(2000 if args.quick else 20000),
    ]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section("control", body)


if __name__ == "__main__":
    main()
