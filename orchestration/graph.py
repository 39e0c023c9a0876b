"""Algebraic loops and the Gauss-Seidel order of a system's components.

Loops depend on the master algorithm:

- **Jacobi**: every connection carries the previous step's value, so no loop exists, ever.
- **Gauss-Seidel**: a cycle at variable level (``output -> input`` through a connection,
  ``input -> output`` through direct feedthrough) is an algebraic loop. When every
  feedthrough on the cycle is *declared* by the FMUs' model descriptions, it is an error
  naming the cycle. When some is only *assumed* (FMI 1.0 cannot declare dependencies; many
  FMI 2.0 exporters list outputs without ``dependencies``, and the FMI default is then a
  dependency on every input), the cycle is broken at one connection, by this rule: **the
  connection into the first component, in scenario order, whose feedthrough on the cycle is
  assumed** (between two such connections into the same component, the first in scenario
  order). That connection carries the previous step's value; a warning names it and the
  cycle (the warnings are in the run's manifest), and the rule repeats until no cycle is left.

Overrides, without editing the FMUs or an SSD: ``direct_feedthrough = false`` on a component
(no output depends on an input), ``delay = true`` on a ``[[connections]]`` entry or
``simulation.delay_inputs`` (``--delay-input`` on the command line) for connections into given
inputs: those connections are delayed and never part of a loop.

Order: a connection ``A.y -> B.u`` is *hard* when some output of B depends on ``u`` (B must
step after A for zero delay) and *soft* otherwise. The order is a topological sort of the
component graph (ties: scenario order); cycles of soft edges are broken at the component
with the fewest hard, then soft, incoming edges. Connections whose source steps after their
target are *delayed*: they carry the value of the previous step under Gauss-Seidel too.
"""

from __future__ import annotations

import itertools
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

from .errors import ScenarioError

if TYPE_CHECKING:
    from .system import Connection, Instance

__all__ = ["LoopBreak", "break_loops", "find_cycle", "gauss_seidel_order", "loop_warnings", "variable_graph"]

N = TypeVar("N", bound=Hashable)


def find_cycle(graph: Mapping[N, Iterable[N]]) -> list[N] | None:
    """One directed cycle of ``graph`` (list of nodes, first repeated at the end), or None."""
    color: dict[N, int] = {}
    for root in graph:
        if color.get(root):
            continue
        it_stack = [(root, iter(graph.get(root, ())))]
        color[root] = 1
        stack = [root]
        while it_stack:
            node, it = it_stack[-1]
            nxt = next(it, None)
            if nxt is None:
                color[node] = 2
                it_stack.pop()
                stack.pop()
                continue
            c = color.get(nxt, 0)
            if c == 1:
                return [*stack[stack.index(nxt):], nxt]
            if c == 0:
                color[nxt] = 1
                stack.append(nxt)
                it_stack.append((nxt, iter(graph.get(nxt, ()))))
    return None


def variable_graph(conns: Sequence[Connection], instances: Mapping[str, Instance]
                   ) -> dict[tuple[str, str], list[tuple[str, str]]]:
    """Edges ``output -> input`` (connections) and ``input -> output`` (direct feedthrough)."""
    graph: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for c in conns:
        graph.setdefault((c.src.component, c.src.variable.name), []).append((c.dst.component, c.dst.variable.name))
    for n, inst in instances.items():
        for out, deps in inst.dependencies.items():
            for u in deps:
                graph.setdefault((n, u), []).append((n, out))
    return graph


@dataclass(frozen=True)
class LoopBreak:
    """Where an algebraic loop through assumed feedthrough was broken under Gauss-Seidel."""

    connection: Connection
    cycle: str
    component: str



def loop_warnings(breaks: Sequence[LoopBreak], file: str) -> list[str]:
    """One warning per component at which loops were broken, naming the delayed connections and a cycle."""
    by_component: dict[str, list[LoopBreak]] = {}
    for b in breaks:
        by_component.setdefault(b.component, []).append(b)
    out = []
    for comp, items in by_component.items():
        conns = ", ".join(str(b.connection) for b in items)
        out.append(f"{file}: {len(items)} algebraic loop(s) under Gauss-Seidel through output dependencies that "
                   f"component '{comp}' does not declare (assumed: every input), e.g. {items[0].cycle}; delayed by "
                   f"one step: {conns} (rule: the connection into the first component, in scenario order, whose "
                   f"feedthrough is assumed). Declare the dependencies, or choose with direct_feedthrough = false, "
                   f"delay = true on a connection, or --delay-input")
    return out


def _path(cycle: Sequence[tuple[str, str]]) -> str:
    return " -> ".join(f"{c}.{v}" for c, v in cycle)


def _cycle_connections(cycle: Sequence[tuple[str, str]], by_pair: Mapping[tuple, Connection],
                       instances: Mapping[str, Instance]) -> list[tuple[Connection, bool]]:
    """The cycle's connections, each with whether the feedthrough after it is assumed."""
    out = []
    steps = list(itertools.pairwise(cycle))
    for i, (a, b) in enumerate(steps):
        conn = by_pair.get((a, b))
        if conn is None:
            continue
        after = steps[(i + 1) % len(steps)]  # b.input -> b.output: the feedthrough edge after the connection
        out.append((conn, instances[b[0]].interface.assumes(after[1][1])))
    return out


def _declared_loop(cycle: Sequence[tuple[str, str]], file: str) -> ScenarioError:
    return ScenarioError(
        f"algebraic loop of direct feedthrough declared by the FMUs, with no delay under Gauss-Seidel: "
        f"{_path(cycle)}. Run it with algorithm = \"jacobi\", or break it: delay = true on one of its connections "
        f"(or --delay-input), or direct_feedthrough = false on a component whose outputs do not depend "
        f"directly on its inputs", file=file, component=cycle[1][0], variable=cycle[1][1])


def break_loops(conns: Sequence[Connection], instances: Mapping[str, Instance], algorithm: str,
                delayed: Iterable[Connection], file: str) -> list[LoopBreak]:
    """The connections delayed to break algebraic loops (see the module docstring for the rule).

    Parameters
    ----------
    conns : sequence of Connection
    instances : mapping of str to Instance
        With their dependencies (after the ``direct_feedthrough`` override).
    algorithm : str
        ``jacobi`` (never a loop) or ``gauss-seidel``.
    delayed : iterable of Connection
        Connections delayed by the scenario (``delay = true``, ``delay_inputs``): not part of any loop.
    file : str
        For messages.

    Raises
    ------
    ScenarioError
        A loop whose feedthrough is declared by every FMU on it (Gauss-Seidel only).
    """
    if algorithm == "jacobi":
        return []
    removed = set(delayed)
    breaks: list[LoopBreak] = []
    while True:
        live = [c for c in conns if c not in removed]
        cycle = find_cycle(variable_graph(live, instances))
        if cycle is None:
            return breaks
        by_pair = {((c.src.component, c.src.variable.name), (c.dst.component, c.dst.variable.name)): c
                   for c in live}
        candidates = [c for c, assumed in _cycle_connections(cycle, by_pair, instances) if assumed]
        if not candidates:
            raise _declared_loop(cycle, file)
        pick = min(candidates, key=lambda c: (instances[c.dst.component].index, c.spec_index, conns.index(c)))
        removed.add(pick)
        breaks.append(LoopBreak(pick, _path(cycle), pick.dst.component))


def _ordered(names: list[str], hard: Mapping[str, set[str]], soft: Mapping[str, set[str]]) -> list[str]:
    """``names`` in stepping order: each time the first (in ``names``' order) whose sources have all stepped; when
    none has (a loop), the one with the fewest sources left (hard ones first), then the first. O(n log n + edges)
    but for loops (it was O(n^3): a fleet of 1000 vehicles took 5 s to order, 10000 did not finish)."""
    import heapq

    index = {n: i for i, n in enumerate(names)}
    waiting = {n: len(hard[n] | soft[n]) for n in names}
    targets: dict[str, list[str]] = {n: [] for n in names}
    for n in names:
        for src in hard[n] | soft[n]:
            targets[src].append(n)
    ready = [(index[n], n) for n in names if not waiting[n]]
    heapq.heapify(ready)
    remaining, order = set(names), []
    while remaining:
        while ready and ready[0][1] not in remaining:  # picked earlier, as a loop's way out
            heapq.heappop(ready)
        if ready:
            pick = heapq.heappop(ready)[1]
        else:
            pick = min(remaining, key=lambda n: (len(hard[n] & remaining), len(soft[n] & remaining), index[n]))
        order.append(pick)
        remaining.discard(pick)
        for n in targets[pick]:
            waiting[n] -= 1
            if not waiting[n] and n in remaining:
                heapq.heappush(ready, (index[n], n))
    return order


def gauss_seidel_order(names: list[str], conns: Sequence[Connection], instances: Mapping[str, Instance],
                       delayed: Iterable[Connection] = ()) -> tuple[list[str], list[Connection]]:
    """The stepping order of the components and the connections it delays by one step.

    A ``delayed`` connection (chosen by the scenario or :func:`break_loops`) asks for its source to step
    after its target (a soft edge the other way round); it is delayed when the order allows it.
    """
    hard: dict[str, set[str]] = {n: set() for n in names}   # target -> sources
    soft: dict[str, set[str]] = {n: set() for n in names}
    skip = set(delayed)
    for c in conns:
        a, b = c.src.component, c.dst.component
        if a == b:
            continue
        if c in skip:  # delayed: the source steps after the target where the rest of the graph allows
            soft[a].add(b)
            continue
        ft = any(c.dst.variable.name in deps for deps in instances[b].dependencies.values())
        (hard if ft else soft)[b].add(a)
    order = _ordered(names, hard, soft)
    pos = {n: i for i, n in enumerate(order)}
    late = [c for c in conns if pos[c.src.component] >= pos[c.dst.component]]
    return order, late
