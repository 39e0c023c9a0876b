"""Where the master and its isolated FMUs' worker processes run: the CPU placement policy (issue 12).

A round trip to a worker on the master's CPU is a local context switch (~3 µs on the benchmark
machine); to a worker on another CPU of a virtual machine it costs tens of µs. So from a run's
first step the master's stepping thread and every worker share one CPU of the master's affinity
mask (:class:`_Group`); under a parallel master (Jacobi) the heavy workers move to the other CPUs
and spin; under Gauss-Seidel the worker groups with an FMU the master awaits move to the other CPUs and
spin (a round trip of ~1 µs instead of ~9 µs), and the workers of the FMUs stepped a base step ahead (no
connected input) move to one other CPU left free and poll their shared memory, sleeping between looks.
``UUV_COSIM_PLACEMENT=off`` leaves every mask to the scheduler, ``one-cpu`` never moves a worker apart.
docs/fault_containment.md, "Where the workers run", has the measurements.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Collection, Iterable, Sequence
from typing import TYPE_CHECKING, Any

from .isolation_worker import W_BUSY, W_STEPS

if TYPE_CHECKING:
    from .isolation import IsolatedSlave

__all__ = ["GROUP", "HEAVY_STEP", "OTHER_BUSY_MAX", "PLACEMENT_MODES", "PLACEMENT_VARIABLE", "environment_choice",
           "independent_parts", "mode", "partition", "usable_cpus"]

HEAVY_STEP = 30e-6
"""s: CPU time per step (mean of the first PROBE_STEPS) above which, under a parallel master, a worker
steps on another CPU than the master's, spinning (:class:`_Group`)."""
PLACEMENT_VARIABLE = "UUV_COSIM_PLACEMENT"
"""Environment variable: ``off`` leaves the CPUs of the master and its workers to the scheduler; ``one-cpu`` keeps
every worker on the master's CPU even under a parallel master (no probe, no spin mode) (:class:`_Group`)."""
PLACEMENT_MODES = ("on", "off", "one-cpu")


def environment_choice(variable: str, choices: Sequence[str]) -> str:
    """The value of the environment variable ``variable`` (unset or empty: ``choices[0]``), one of ``choices``.

    Raises
    ------
    ScenarioError
        Any other value (a typo would otherwise silently mean the default).
    """
    from .errors import ScenarioError, suggest

    value = os.environ.get(variable, "").strip().lower() or choices[0]
    if value not in choices:
        raise ScenarioError(f"environment variable set to {os.environ[variable]!r}; expected one of "
                            f"{', '.join(choices)}", variable=variable, suggestions=suggest(value, choices))
    return value


def mode() -> str:
    """The placement mode of :data:`PLACEMENT_VARIABLE`: ``on`` (the default), ``off`` or ``one-cpu``."""
    return environment_choice(PLACEMENT_VARIABLE, PLACEMENT_MODES)


def usable_cpus() -> int:
    """How many CPUs this process may run on (its affinity mask; elsewhere the machine's count)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def independent_parts(components: Sequence[str], links: Iterable[tuple[str, str]]) -> list[list[str]]:
    """The parts of a system that exchange no value (the connected components of its connection graph, the
    links ``(from component, to component)`` taken both ways), each in scenario order, ordered by their first
    component: a fleet's vehicles (and a shared component with all it connects)."""
    root = {c: c for c in components}

    def find(c: str) -> str:
        while root[c] != c:
            root[c] = root[root[c]]
            c = root[c]
        return c

    for a, b in links:
        if a in root and b in root:
            root[find(a)] = find(b)
    parts: dict[str, list[str]] = {}
    for c in components:
        parts.setdefault(find(c), []).append(c)
    return list(parts.values())


def partition(parts: Sequence[Sequence[str]], bins: int) -> list[list[str]]:
    """``parts`` spread over at most ``bins`` bins of about equal numbers of components (the largest part first,
    into the emptiest bin; ties: the earlier bin), each bin's components in scenario order of their parts."""
    if bins < 1:
        raise ValueError("partition: bins must be >= 1")
    out: list[list[Sequence[str]]] = [[] for _ in range(min(bins, len(parts)))]
    size = [0] * len(out)
    for part in sorted(parts, key=len, reverse=True):  # sorted is stable: scenario order among equals
        k = size.index(min(size))
        out[k].append(part)
        size[k] += len(part)
    order = {id(p): i for i, p in enumerate(parts)}
    return [[c for p in sorted(b, key=lambda p: order[id(p)]) for c in p] for b in out]


def _current_cpu() -> int | None:
    """The CPU this thread last ran on (Linux: field 39 of /proc/thread-self/stat), None when unknown."""
    try:
        with open("/proc/thread-self/stat", "rb") as fh:
            stat = fh.read()
        return int(stat[stat.rindex(b")") + 2:].split()[36])
    except (OSError, ValueError, IndexError):
        return None


OTHER_BUSY_MAX = 0.25
"""Busy fraction (other work) above which a CPU is not given a spinning worker (:meth:`_Group.probe`)."""


def _cpu_times() -> dict[int, tuple[int, int]]:
    """Per CPU: (busy, total) clock ticks since boot (``/proc/stat``; idle and iowait are not busy); {} unknown."""
    out = {}
    try:
        with open("/proc/stat") as fh:
            for line in fh:
                if line.startswith("cpu") and line[3:4].isdigit():
                    name, *ticks = line.split()
                    t = [int(x) for x in ticks[:8]]
                    out[int(name[3:])] = (sum(t) - t[3] - t[4], sum(t))
    except (OSError, ValueError, IndexError):
        return {}
    return out


def _process_ticks(pids: Sequence[int | str | None]) -> int:
    """Sum of the CPU time (user + system, every thread) of processes ``pids``, clock ticks (those gone: 0)."""
    total = 0
    for pid in pids:
        with contextlib.suppress(OSError, ValueError, IndexError):
            with open(f"/proc/{pid}/stat", "rb") as fh:
                stat = fh.read()
            fields = stat[stat.rindex(b")") + 2:].split()
            total += int(fields[11]) + int(fields[12])
    return total


def _others_load(before: dict[int, tuple[int, int]], after: dict[int, tuple[int, int]], ours_before: int,
                 ours_after: int, cpus: Collection[int]) -> float:
    """CPUs' worth of work other than the run's own on ``cpus`` between two :func:`_cpu_times` (1.0: unknown)."""
    spans = [after[c][1] - before[c][1] for c in cpus if c in after and c in before]
    if not spans or min(spans) <= 0:
        return 1.0
    busy = sum(after[c][0] - before[c][0] for c in cpus if c in after and c in before)
    return max(0.0, busy - (ours_after - ours_before)) * len(spans) / sum(spans)


def _mean_step(slave: IsolatedSlave) -> float:
    """Mean CPU time of the worker's first steps (s; 0 when unknown), measured by the worker."""
    q, d = slave._q, slave._d
    return d[W_BUSY] / q[W_STEPS] if q is not None and q[W_STEPS] else 0.0


def _by_process(members: Sequence[IsolatedSlave]) -> dict[int, list[IsolatedSlave]]:
    """The members by the pid of their worker process (a worker group's FMUs share one)."""
    by_pid: dict[int, list[IsolatedSlave]] = {}
    for m in members:
        if m.pid is not None:
            by_pid.setdefault(m.pid, []).append(m)
    return by_pid


def _processes_by_load(members: Sequence[IsolatedSlave]) -> list[tuple[int, list[IsolatedSlave], float]]:
    """The worker processes, heaviest first: (pid, members, mean CPU time per step, s: the sum over the FMUs a
    process hosts, as a worker group steps them one after the other)."""
    by_pid = _by_process(members)
    load = {pid: sum(_mean_step(m) for m in ms) for pid, ms in by_pid.items()}
    return [(pid, by_pid[pid], load[pid]) for pid in sorted(by_pid, key=load.__getitem__, reverse=True)]


def _heavy_processes(members: Sequence[IsolatedSlave]) -> list[tuple[int, list[IsolatedSlave]]]:
    """The worker processes whose steps took more than :data:`HEAVY_STEP` of CPU time on average, heaviest first:
    (pid, members)."""
    return [(pid, ms) for pid, ms, load in _processes_by_load(members) if load > HEAVY_STEP]


def _awaited_groups(members: Sequence[IsolatedSlave]) -> list[tuple[int, list[IsolatedSlave]]]:
    """The worker groups' processes (two FMUs or more) with an FMU a Gauss-Seidel master awaits in its place (not
    begun ahead), heaviest first: (pid, members). Several round trips per step each: spinning on a CPU of their
    own, a round trip costs ~1 µs instead of ~9 µs (a local context switch of a virtual machine) and the FMUs' work
    leaves the master's caches alone."""
    return [(pid, ms) for pid, ms, _ in _processes_by_load(members) if len(ms) > 1 and not all(m.ahead for m in ms)]


def _ahead_processes(members: Sequence[IsolatedSlave]) -> list[tuple[int, list[IsolatedSlave]]]:
    """The worker processes every FMU of which a Gauss-Seidel master steps a base step ahead (no connected input):
    (pid, members). They can step on another CPU without the master ever waiting for them there."""
    return [(pid, ms) for pid, ms in _by_process(members).items() if all(m.ahead for m in ms)]


def one_blas_thread() -> Any:
    """Limit the BLAS libraries loaded in this process to one thread (threadpoolctl): the limiter, or None.

    The master placed on one CPU gains nothing from the BLAS threads of its in-process FMUs, which
    spin on the other CPUs between calls (OpenBLAS: every step, so for the whole run); nor does the
    command's process, whose numpy loaded its OpenBLAS before ``uuv-cosim`` could set
    ``OPENBLAS_NUM_THREADS`` (``orchestration.cli.entry``). Call it where the libraries' thread pools
    already run (the process that imported them): in a forked child, limiting them started their pools.
    """
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(1, user_api="blas")
    except Exception:  # threadpoolctl missing, or a library it cannot drive: left alone
        return None


def _set_affinity(pid: int | None, cpus: set[int]) -> bool:
    """Pin process ``pid`` (its first thread: those it starts later inherit the mask) to ``cpus``; False: gone."""
    if pid is None:
        return False
    try:
        os.sched_setaffinity(pid, cpus)
    except OSError:  # a worker that just died: its fault comes with the next call
        return False
    return True


class _Group:
    """The isolated slaves of this (master) process, and the CPUs their processes run on: the placement policy.

    From the first step of the run on (its initialisation uses every CPU: the workers instantiate
    their FMUs in parallel), the master and every worker run on one CPU, the one the master ran
    on last (of those in its affinity mask). A round trip to a worker on the same CPU is a local
    context switch (~3 µs here); to one on another CPU of a virtual machine it costs tens of µs
    (the wake-up of an idle virtual CPU), more than any FMU of S1 but the MPC does in a step.
    Under a parallel master (Jacobi) :meth:`probe` then moves the heavy workers to the other
    CPUs, where they spin instead of sleeping (docs/fault_containment.md, "Where the workers run");
    under Gauss-Seidel, the worker groups the master awaits (spinning), and the workers of the FMUs
    begun a base step ahead (polling).

    Nothing is done with one CPU in the mask, or with ``UUV_COSIM_PLACEMENT=off``. The master's
    mask is restored when the last isolated slave closes (sweeps and tests reuse the process);
    a worker that starts while the group is placed joins its CPU.
    """

    def __init__(self) -> None:
        self.members: list[IsolatedSlave] = []
        self.placed = False
        self.saved: set[int] | None = None
        self.cpus: set[int] | None = None
        self.master = 0  # the thread placed (0: the caller), whose mask is restored at the end
        self.parallel = False  # the master steps several slaves at once (step_begin/step_end: Jacobi)
        self.probed = False
        self.blas: Any = None  # the master's BLAS thread limits to restore (threadpoolctl), while placed
        self.stat: dict[int, tuple[int, int]] = {}  # per CPU (busy, total) clock ticks at the placement
        self.ticks = 0  # CPU time of the run's own processes at the placement, clock ticks
        self.spread_out: list[IsolatedSlave] = []  # the members moved to another CPU (spinning)

    def join(self, slave: IsolatedSlave) -> None:
        """``slave`` is bound (its worker loaded): a member until it closes."""
        self.members.append(slave)
        if self.cpus is not None:
            self._pin(slave.pid)

    def place(self) -> None:
        """At the first step of the run: the master and every member on the master's current CPU."""
        self.placed = True
        if mode() == "off" or not hasattr(os, "sched_setaffinity"):
            return
        mask = os.sched_getaffinity(0)
        if len(mask) < 2:
            return
        import threading

        here = _current_cpu()
        self.saved, self.cpus = set(mask), {here if here in mask else min(mask)}
        self.stat, self.ticks = _cpu_times(), self._ticks()
        self.master = threading.get_native_id()  # affinity is per thread: the one stepping the run
        self._pin(self.master)
        for m in self.members:
            self._pin(m.pid)

    def probe(self) -> None:
        """Once per run, when a member has made PROBE_STEPS steps: which workers go to another CPU and spin.

        Under a parallel master, when the group is placed and the machine was otherwise idle during
        the probe (the CPUs' busy time from ``/proc/stat`` less the run's own processes' less than
        :data:`OTHER_BUSY_MAX` of a CPU): the worker processes whose steps took more than :data:`HEAVY_STEP`
        of CPU time on average (summed over the FMUs of a worker group), heaviest first, one per CPU of the
        master's mask but its own. Under Gauss-Seidel, the same idle check: the worker groups' processes with
        an FMU the master awaits in its place (:func:`_awaited_groups`), heaviest first, one per other CPU,
        spinning (every FMU of S1 in one group: the stepping loop 0.82 s against 0.95 s on the master's CPU,
        medians on a 2-vCPU VM); then, if a CPU is left, the worker processes whose FMUs all step a base step ahead (no
        connected input: :class:`~orchestration.algorithm.GaussSeidel`) go to it, where a process of its own
        polls its control block, sleeping between looks (no spinning: nothing waits for it there, and a
        spinning CPU beside the master's slows it); a worker group's process sleeps on its pipes. A single
        FMU's process the master awaits stays on its CPU: one round trip per step made cheaper did not pay
        for the CPU the ahead workers lose (docs/fault_containment.md). The
        master's BLAS libraries are then held to one thread (their spinning threads would take the
        CPU of the spinning worker).
        """
        if self.probed or self.saved is None or self.cpus is None or mode() == "one-cpu":
            return
        ahead = _ahead_processes(self.members)
        spinning = _heavy_processes(self.members) if self.parallel else _awaited_groups(self.members)
        if not spinning and (self.parallel or not ahead):
            return
        self.probed = True
        others = sorted(self.saved - self.cpus)
        if not others or _others_load(self.stat, _cpu_times(), self.ticks, self._ticks(), self.saved) > OTHER_BUSY_MAX:
            return
        for cpu, (pid, members) in zip(others, spinning, strict=False):
            if _set_affinity(pid, {cpu}):
                for m in members:
                    m._spread = True
                self.spread_out.extend(members)
        free = others[len(spinning):]
        if not self.parallel and free:  # Gauss-Seidel: the workers stepping a base step ahead, on one other CPU
            for pid, members in ahead:
                if _set_affinity(pid, {free[0]}):
                    for m in members:
                        m._spread = m._host.solo  # a process of its own polls its control block (isolation_worker)
                    self.spread_out.extend(members)
        if self.spread_out:
            self.blas = one_blas_thread()

    def _ticks(self) -> int:
        """CPU time of the master and the members' workers so far, clock ticks."""
        return _process_ticks(["self", *dict.fromkeys(m.pid for m in self.members)])

    def _pin(self, pid: int | None) -> None:
        if pid is not None and self.cpus is not None:
            _set_affinity(pid, self.cpus)

    def leave(self, slave: IsolatedSlave) -> None:
        """``slave`` is closed; the last one out restores the master's CPU mask."""
        if slave in self.members:
            self.members.remove(slave)
        if not self.members:
            if self.saved is not None:
                with contextlib.suppress(OSError):
                    os.sched_setaffinity(self.master, self.saved)
            if self.blas is not None:
                with contextlib.suppress(Exception):
                    self.blas.restore_original_limits()
            self.saved, self.cpus, self.placed, self.master = None, None, False, 0
            self.parallel, self.probed, self.spread_out, self.stat, self.blas = False, False, [], {}, None


GROUP = _Group()
"""The placement of this process's isolated slaves (one master per process)."""
