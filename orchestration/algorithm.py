"""Fixed-step master algorithms on integer time: Jacobi and Gauss-Seidel, multi-rate.

Time is an integer count ``k`` of base steps ``h``: ``t_k = t0 + k h`` for ``k < N`` and
``t_N = stop`` (never ``t += h``), computed by one function (:meth:`MasterAlgorithm.time`).
Component ``i`` steps at the base steps ``k`` with ``k mod m_i = 0``, from ``t_k`` to
``t_{k'}``, ``k' = min(k + m_i, N)`` (the last step of a run is shortened to end at the stop
time), and the step size passed to ``doStep`` is ``t_{k'} - t_k``: each step starts exactly
where the previous one ended and the last one ends exactly at the stop time (``k h`` then
``+ h`` would end a few ulp past it). Between its steps a component is not called: its
outputs are *held* (the master keeps the last values read) and its inputs keep the values
last set (zero-order hold over its step).

Values move through two buffers of 8-byte slots owned by the algorithm: ``out`` (every value
read from an FMU: connected outputs and recorded variables, one contiguous slice per FMU) and
``inp`` (every connected input, one slice per FMU). A slot holds a float64, or the int64/uint64
bits of an FMI 3.0 64-bit integer (:func:`~orchestration.slave.value_dtype`), so ``take``
moves every value exactly; a connection between two encodings (an Int32 output into an Int64
input) is converted after the take. String and Binary values (FMI 3.0) travel by value in
:attr:`MasterAlgorithm.obj_out` (a list): one ``get_values`` after the node's get and one
``set_values`` with its connected inputs after its set, one FMI call per type. Index arrays are
computed once; per step and per FMU there is one ``take`` from ``out`` into its ``inp`` slice,
one batched set, one ``doStep`` and one batched get.

Semantics of one base step k (``t_k -> t_{k+1}``), for the components due at k:

Jacobi
    every due component first receives the values in ``out`` (all read at ``t_k``), then
    all step, then all are read. A connection therefore carries the value of the previous
    communication point: a chain ``source -> gain -> gain`` shows exactly one step of delay
    per link.
Gauss-Seidel
    components run one after the other in the order of :attr:`System.order` (a topological
    order of the direct-feedthrough graph); each receives ``out`` as it is *now*, so inputs
    fed by a component earlier in the order carry its value at ``t_{k+1}``, just read
    after its step. For a direct-feedthrough chain ``source -> gain -> gain`` the value of
    the last gain recorded at ``t_{k+1}`` is computed from the source's value at
    ``t_{k+1}``: zero delay. A component without direct feedthrough placed first (loop
    breaking) receives the previous values, which is the explicit zero-order hold its own
    step ``[t_k, t_{k+1}]`` needs.

A slow component (``m > 1``) read after its step at ``k`` has outputs for
``t_k + m h``; they are visible to the others from then on (at once for components after
it in the Gauss-Seidel order, from ``k + 1`` under Jacobi) and held until its next step.

Termination request: a slave's ``step`` returns True when its FMU asks to end the
simulation (FMI 2.0 ``fmi2Terminated`` after a discard, FMI 3.0 ``terminateSimulation``).
The base step is completed for every component (so the row at ``t_{k+1}`` is whole) and
:meth:`MasterAlgorithm.step` returns a :class:`Termination` naming the first component that
asked and its last successful time; otherwise it returns None.

Initialisation: with every FMU in initialisation mode the master reads all outputs, then
in Gauss-Seidel order sets each FMU's inputs and reads its outputs again (so inputs at
``t0`` are consistent through feedthrough chains); it then exits initialisation mode and
repeats the propagation, since outputs may change on exit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .checks import FLOAT32_MAX, integer_range
from .errors import SimulationFault
from .manipulators import EventSchedule
from .scenario import step_count
from .slave import Slave, value_dtype
from .system import System, Variable

__all__ = ["ALGORITHM_CLASSES", "GaussSeidel", "Jacobi", "MasterAlgorithm", "Termination", "make_algorithm",
           "step_count"]


_BY_VALUE = ("string", "binary")


def _nothing() -> None:
    return None


def _by_value(v: Variable) -> bool:
    """String and Binary values travel by value (Python str / bytes), not in the 8-byte buffers."""
    return v.kind in _BY_VALUE


@dataclass(frozen=True)
class Termination:
    """A component asked to end the simulation: a normal end of the run, before the stop time.

    Attributes
    ----------
    component : str
    time : float
        The component's last successful time, s (the end of the base step, unless it stopped
        inside it).
    """

    component: str
    time: float

    def __str__(self) -> str:
        return f"component '{self.component}' requested the end of the simulation at t={self.time:.9g} s"


class _Node:
    """Per-component plan: index arrays, buffer views and the slave's bound methods (taken once)."""

    __slots__ = ("ahead", "get", "has_inputs", "held", "inp", "m", "name", "obj_at", "obj_reads", "obj_src",
                 "obj_writes", "reads", "set", "slave", "src", "step", "step_begin", "step_end", "take", "writes")

    def __init__(self, name: str, slave: Slave, m: int) -> None:
        self.name = name
        self.slave = slave
        self.m = m
        self.reads: list[Variable] = []
        self.writes: list[Variable] = []
        # String and Binary values: moved by value (get_values / set_values), one call per type
        self.obj_reads: list[Variable] = []
        self.obj_writes: list[Variable] = []
        self.obj_src: list[int] = []
        self.obj_at = 0
        self.src = np.empty(0, dtype=np.intp)
        self.inp = np.empty(0)
        self.has_inputs = False
        self.get = slave.get
        self.set = slave.set
        self.step = slave.step
        # a slave in another process may start its step and be awaited later (Jacobi runs those in parallel)
        self.step_begin = getattr(slave, "step_begin", None)
        self.step_end = getattr(slave, "step_end", None)
        self.take: Callable[[], None] = _nothing
        self.ahead = -1  # Gauss-Seidel: the base step whose step_begin is in flight (-1: none)
        self.held: frozenset[int] = frozenset()  # the base steps before which an event sets one of its variables


class MasterAlgorithm:
    """Common part of the fixed-step masters: buffer layout, initialisation, schedule.

    Parameters
    ----------
    system : System
        The resolved scenario.
    slaves : mapping of str to Slave
        One slave per component, created but not yet initialised.
    step : float, optional
        Base communication step h, s (default: the scenario's).
    check_finite : bool, optional
        Ask slaves to refuse NaN/Inf reads (default: the scenario's ``check_finite``).

    Attributes
    ----------
    out : ndarray
        Every value read from the FMUs (float64 slots; 64-bit integers as their bits).
    record_index : ndarray of intp
        Position in :attr:`out` of each of ``system.recorded``.
    record_dtypes : list of numpy.dtype
        How each recorded value is held in its slot (float64, int64 or uint64).
    n_steps : int
        Number of base steps to the stop time.
    """

    name = "base"

    def __init__(self, system: System, slaves: Mapping[str, Slave], *, step: float | None = None,
                 check_finite: bool | None = None) -> None:
        self.system = system
        self.h = float(step if step is not None else system.h)
        self.t0 = system.t0
        self.stop = system.stop
        self.n_steps = system.n_steps if step is None else step_count(self.t0, self.stop, self.h, system.file)
        check = system.scenario.simulation.check_finite if check_finite is None else check_finite
        nodes = {n: _Node(n, slaves[n], inst.step_multiple) for n, inst in system.instances.items()}
        dtype = {(n, v.name): value_dtype(inst.interface.fmi_version, v.type)
                 for n, inst in system.instances.items() for v in inst.interface.variables.values()}
        self._collect(system, nodes, dtype)
        pos = self._layout(nodes, check)
        self._connect(system, nodes, pos, dtype)
        self.record_index = np.asarray([pos[(r.component, r.variable.name)] for r in system.recorded],
                                       dtype=np.intp)
        self.record_dtypes = [np.dtype(object) if _by_value(r.variable) else dtype[(r.component, r.variable.name)]
                              for r in system.recorded]
        self._dtype = dtype
        self.position = pos
        self.nodes = [nodes[n] for n in system.order]
        self.max_multiple = max(n.m for n in self.nodes)
        self.uniform = self.max_multiple == 1
        # slaves in other processes start their steps before any is awaited (Jacobi)
        self.parallel = any(n.step_begin is not None for n in self.nodes)
        self.current: str | None = None

    @staticmethod
    def _collect(system: System, nodes: dict[str, _Node], dtype: Mapping[tuple[str, str], np.dtype]) -> None:
        """Each node's reads (connected outputs, then recorded variables) and writes (connected inputs)."""
        seen: set[tuple[str, str]] = set()  # (a list search made 20000 recorded outputs take minutes to set up)
        for ref in [c.src for c in system.connections] + list(system.recorded):
            if (ref.component, ref.variable.name) in seen:
                continue
            seen.add((ref.component, ref.variable.name))
            node = nodes[ref.component]
            (node.obj_reads if _by_value(ref.variable) else node.reads).append(ref.variable)
        for c in system.connections:
            node = nodes[c.dst.component]
            (node.obj_writes if _by_value(c.dst.variable) else node.writes).append(c.dst.variable)
        for node in nodes.values():
            # Reals first (contiguous: read in place), 64-bit integers last (outside the finite check)
            def key(v: Variable, n: str = node.name) -> tuple[bool, bool]:
                return v.kind != "real", dtype[(n, v.name)] != np.float64

            node.reads.sort(key=key)
            node.writes.sort(key=key)

    def _layout(self, nodes: dict[str, _Node], check: bool) -> dict[tuple[str, str], int]:
        """The buffers, one slice per node, bound to each slave; positions of every read value."""
        self.out = np.zeros(sum(len(n.reads) for n in nodes.values()))
        self.inp = np.zeros(sum(len(n.writes) for n in nodes.values()))
        self.obj_out: list[Any] = [None] * sum(len(n.obj_reads) for n in nodes.values())
        pos: dict[tuple[str, str], int] = {}
        a = b = c = 0
        for node in nodes.values():
            for i, v in enumerate(node.reads):
                pos[(node.name, v.name)] = a + i
            for i, v in enumerate(node.obj_reads):
                pos[(node.name, v.name)] = c + i
            node.inp = self.inp[b:b + len(node.writes)]
            node.slave.bind(node.reads, self.out[a:a + len(node.reads)], node.writes, node.inp, check)
            node.obj_at = c
            a, b, c = a + len(node.reads), b + len(node.writes), c + len(node.obj_reads)
        return pos

    def _connect(self, system: System, nodes: dict[str, _Node], pos: Mapping[tuple[str, str], int],
                 dtype: Mapping[tuple[str, str], np.dtype]) -> None:
        """For each node, where its inputs come from: one take, conversions, values moved by value."""
        src = {(c.dst.component, c.dst.variable.name): (c.src.component, c.src.variable.name)
               for c in system.connections}
        for node in nodes.values():
            origin = [src[(node.name, v.name)] for v in node.writes]
            node.src = np.asarray([pos[o] for o in origin], dtype=np.intp)
            convert = [(j, pos[o], dtype[o], dtype[(node.name, v.name)]) for j, (v, o) in
                       enumerate(zip(node.writes, origin, strict=True)) if dtype[o] != dtype[(node.name, v.name)]]
            take = self._affine(node, self._gather(node, convert), system.connections)
            node.take = self._range_checked(take, *_narrowing(system, node.name, node.writes, origin, pos, dtype),
                                            node.inp)
            node.obj_src = [pos[src[(node.name, v.name)]] for v in node.obj_writes]
            node.has_inputs = bool(node.writes or node.obj_writes)
            if node.obj_reads or node.obj_writes:
                self._by_value_lane(node)

    def _by_value_lane(self, node: _Node) -> None:
        """Wrap the node's get/set to move its String and Binary values too (one call per type)."""
        get, set_, slave, obj = node.get, node.set, node.slave, self.obj_out
        reads, a = node.obj_reads, node.obj_at
        writes, src = node.obj_writes, node.obj_src
        if reads:
            def get_all() -> None:
                get()
                obj[a:a + len(reads)] = slave.get_values(reads)  # type: ignore[attr-defined]

            node.get = get_all
        if writes:
            def set_all() -> None:
                set_()
                slave.set_values(writes, [obj[i] for i in src])

            node.set = set_all

    @staticmethod
    def _affine(node: _Node, take: Callable[[], None], connections: Sequence[Any]) -> Callable[[], None]:
        """After ``take``, the inputs fed through a factor and offset (SSP linear transformation): ``f u + o``."""
        by_dst = {(c.dst.component, c.dst.variable.name): c for c in connections if c.transformed}
        rows = [(j, by_dst[(node.name, v.name)]) for j, v in enumerate(node.writes) if (node.name, v.name) in by_dst]
        if not rows:
            return take
        idx = np.asarray([j for j, _ in rows], dtype=np.intp)
        factor, offset = np.asarray([c.factor for _, c in rows]), np.asarray([c.offset for _, c in rows])
        inp = node.inp

        def take_affine() -> None:
            take()
            inp[idx] = inp[idx] * factor + offset

        return take_affine

    def _range_checked(self, take: Callable[[], None], integers: Sequence[_IntegerCheck],
                       singles: Sequence[_SingleCheck], inp: np.ndarray) -> Callable[[], None]:
        """``take``, checking that every value a narrowing connection moves fits its input's type: an integer
        (its exact source value) before the take, a Float32 (the value taken into ``inp``) after it."""
        if not integers and not singles:
            return take
        out = self.out

        def take_checked() -> None:
            for p, ds, lo, hi, c in integers:
                value = out.view(ds)[p].item()
                if not lo <= value <= hi:
                    raise ConnectionRangeError(
                        f"connection {c}: value {int(value)} is outside the range of the {c.dst.variable.type} "
                        f"input ({lo} to {hi}), which would not receive it intact")
            take()
            for j, c in singles:  # a factor and offset applied: beyond single precision?
                if abs(inp[j]) > FLOAT32_MAX:
                    raise ConnectionRangeError(
                        f"connection {c}: value {float(inp[j])!r} is beyond the largest Float32 "
                        f"({FLOAT32_MAX!r}): the {c.dst.variable.type} input would receive an infinity")

        return take_checked

    def _gather(self, node: _Node, convert: list[tuple[int, int, np.dtype, np.dtype]]):
        """``inp_i = out[src_i]`` for the node's inputs, one ``ndarray.take`` into its input view.

        ``convert`` lists the inputs whose source holds another encoding (input position, source
        position, source and input dtypes): their slots are rewritten after the take.
        """
        take, src, inp, out = self.out.take, node.src, node.inp, self.out

        def gather() -> None:
            take(src, None, inp, "clip")

        if not convert:
            return gather

        def gather_and_convert() -> None:
            take(src, None, inp, "clip")
            for j, p, ds, dd in convert:
                inp.view(dd)[j] = out.view(ds)[p]

        return gather_and_convert

    def time(self, k: int) -> float:
        """``t_k = t0 + k h`` for ``k < N``, ``t_N = stop``, s: the one definition of the time grid."""
        return self.t0 + k * self.h if k < self.n_steps else self.stop

    def _propagate(self) -> None:
        for node in self.nodes:
            self.current = node.name
            node.get()
        for node in self.nodes:
            if node.has_inputs:
                self.current = node.name
                node.take()
                node.set()
                node.get()

    def initialize(self) -> None:
        """Initialise every slave (those in other processes first, then in order); consistent inputs at ``t0``."""
        # slaves in other processes first: their calls return at once and run while the others initialise
        order = sorted(self.nodes, key=lambda n: n.step_begin is None)
        try:
            for node in order:
                self.current = node.name
                node.slave.initialize(self.system.instances[node.name].start_values, self.t0, self.stop)
            self._propagate()
            for node in order:
                self.current = node.name
                node.slave.exit_initialization()
            self._propagate()
        except SimulationFault:
            raise
        except Exception as exc:
            raise SimulationFault(f"component '{self.current}': initialisation failed: "
                                  f"{type(exc).__name__}: {exc}", component=self.current, time=self.t0) from exc
        self.current = None

    def _due(self, k: int) -> list[_Node]:
        return self.nodes if self.uniform else [n for n in self.nodes if k % n.m == 0]

    def _span(self, node: _Node, k: int, t: float) -> float:
        """Step size of a slow component due at ``k``: ``t_{k'} - t_k``, ``k' = min(k + m, N)``."""
        return self.time(k + node.m) - t

    def _terminated(self, node: _Node, first: Termination | None) -> Termination | None:
        return first or Termination(node.name, float(getattr(node.slave, "time", self.stop)))

    def step(self, k: int) -> Termination | None:
        """Advance every component due at base step ``k`` from ``t_k`` to its next point."""
        raise NotImplementedError

    def _wrap(self, exc: Exception, k: int) -> SimulationFault:
        return SimulationFault(f"component '{self.current}': {type(exc).__name__}: {exc} at t={self.time(k):.9g} s",
                               component=self.current, time=self.time(k))


class ConnectionRangeError(ValueError):
    """A value that a connection into a narrower type would not deliver intact: an Int32 output's 300 into an Int8
    input (wrapped), a Float64 beyond single precision into a Float32 (an infinity)."""


_IntegerCheck = tuple[int, np.dtype, int, int, Any]
"""An integer connection into a narrower type: its source's position in ``out`` and dtype there, the input
type's least and greatest values, the connection."""
_SingleCheck = tuple[int, Any]
"""A Float64 connection into a Float32 input: the input's position in its node's ``inp``, the connection."""


def _narrowing(system: System, name: str, writes: Sequence[Variable], origin: Sequence[tuple[str, str]],
               pos: Mapping[tuple[str, str], int], dtype: Mapping[tuple[str, str], np.dtype]
               ) -> tuple[list[_IntegerCheck], list[_SingleCheck]]:
    """The checks of component ``name``'s inputs fed from an integer type with values beyond the input type's,
    and of its Float32 inputs fed from a Float64."""
    by_dst = {(c.dst.component, c.dst.variable.name): c for c in system.connections}
    integers: list[_IntegerCheck] = []
    singles: list[_SingleCheck] = []
    for j, (v, o) in enumerate(zip(writes, origin, strict=True)):
        c = by_dst[(name, v.name)]
        if v.type == "Float32" and c.src.variable.type in ("Float64", "Real"):
            singles.append((j, c))
            continue
        src = integer_range(c.src.variable.type, system.instances[c.src.component].interface.fmi_version)
        dst = integer_range(v.type, system.instances[name].interface.fmi_version)
        if src is not None and dst is not None and not (dst[0] <= src[0] and src[1] <= dst[1]):
            integers.append((pos[o], dtype[o], dst[0], dst[1], c))
    return integers, singles


class GaussSeidel(MasterAlgorithm):
    """Sequential master: components step in the direct-feedthrough order, each seeing fresh values.

    A component in another process with no connected input (a reference, a disturbance generator) has
    nothing to wait for. Its first step begins with the first base step; each later one begins a step
    ahead, right after the master has read the outputs of the one before (:meth:`_begin_ahead`), and
    is awaited at its place in the order. Its process thus steps while the master steps the others:
    on the other CPU, where the placement policy moves such processes (``orchestration.placement``),
    the master no longer waits for it at all. Its calls and their order are the same, and so are the
    results. Where a scheduled set (an event) reaches it before a step, that step begins with its base
    step, after the set. A run that ends before its stop time (a fault, an end request, an interrupt) may leave
    such a component one step further than the last row recorded; the step is awaited and dropped
    when the component closes.
    """

    name = "gauss-seidel"

    def __init__(self, system: System, slaves: Mapping[str, Slave], **kwargs: Any) -> None:
        super().__init__(system, slaves, **kwargs)
        self.early = [n for n in self.nodes if n.step_begin is not None and not n.has_inputs]
        # the base steps before which a scheduled set reaches a component: its step is begun there, after the set
        held: dict[str, set[int]] = {}
        for k, events in EventSchedule(system.events, self.t0, self.h).by_step.items():
            for ev in events:
                held.setdefault(ev.ref.component, set()).add(k)
        for node in self.early:
            node.held = frozenset(held.get(node.name, ()))

    def step(self, k: int) -> Termination | None:
        """One base step ``t_k -> t_{k+1}`` (see the module docstring for the exact semantics)."""
        # t_k and t_{k+1} as time(k) defines them, inline (the hot path)
        t = self.t0 + k * self.h
        dt = (self.t0 + (k + 1) * self.h if k + 1 < self.n_steps else self.stop) - t
        end = None
        try:
            begun = self._begin_early(k, t, dt) if self.early else ()
            for node in self.nodes:
                m = node.m
                if m != 1 and k % m:
                    continue
                self.current = node.name
                if node.has_inputs:
                    node.take()
                    node.set()
                if begun and node in begun:
                    ended = node.step_end()  # type: ignore[misc]
                    node.ahead = -1
                    node.get()
                    if not ended:
                        self._begin_ahead(node, k + m)
                else:
                    ended = node.step(t, dt if m == 1 else self._span(node, k, t))
                    node.get()
                if ended:
                    end = self._terminated(node, end)
        except SimulationFault:
            raise
        except Exception as exc:
            raise self._wrap(exc, k) from exc
        return end

    def _begin_early(self, k: int, t: float, dt: float) -> list[_Node]:
        """The steps of :attr:`early` due at ``k``: begun a step ahead, or now (no input to wait for)."""
        begun = []
        for node in self.early:
            m = node.m
            if m != 1 and k % m:
                continue
            if node.ahead != k:
                self.current = node.name
                node.step_begin(t, dt if m == 1 else self._span(node, k, t), False)  # type: ignore[misc]
                node.ahead = k
            begun.append(node)
        return begun

    def _begin_ahead(self, node: _Node, k: int) -> None:
        """Begin ``node``'s step due at base step ``k`` (the outputs of its step before are read).

        Not past the stop time, nor before a scheduled set on ``node`` (that step begins after the set)."""
        if k < self.n_steps and k not in node.held:
            t = self.t0 + k * self.h
            node.step_begin(t, self._span(node, k, t), False, True)  # type: ignore[misc]
            node.ahead = k


class Jacobi(MasterAlgorithm):
    """Parallel master: every due component receives the values of the previous point, then all step."""

    name = "jacobi"

    def step(self, k: int) -> Termination | None:
        """One base step ``t_k -> t_{k+1}`` (see the module docstring for the exact semantics)."""
        # t_k and t_{k+1} as time(k) defines them, inline (the hot path)
        t = self.t0 + k * self.h
        dt = (self.t0 + (k + 1) * self.h if k + 1 < self.n_steps else self.stop) - t
        due = self._due(k)
        end = None
        try:
            for node in due:
                if node.has_inputs:
                    self.current = node.name
                    node.take()
                    node.set()
            if not self.parallel:
                for node in due:
                    self.current = node.name
                    if node.step(t, dt if node.m == 1 else self._span(node, k, t)):
                        end = self._terminated(node, end)
                for node in due:
                    self.current = node.name
                    node.get()
                return end
            ended: list[Any] = [None] * len(due)
            for first in (True, False):  # the slaves stepping on another CPU begin first: they run meanwhile
                for i, node in enumerate(due):
                    if (node.step_begin is not None and getattr(node.slave, "apart", False)) is first:
                        self.current = node.name
                        h = dt if node.m == 1 else self._span(node, k, t)
                        ended[i] = node.step(t, h) if node.step_begin is None else node.step_begin(t, h)
            for node, e in zip(due, ended, strict=True):
                self.current = node.name
                if node.step_end is not None:
                    e = node.step_end()
                if e:
                    end = self._terminated(node, end)
                node.get()
        except SimulationFault:
            raise
        except Exception as exc:
            raise self._wrap(exc, k) from exc
        return end


ALGORITHM_CLASSES: dict[str, type[MasterAlgorithm]] = {"gauss-seidel": GaussSeidel, "jacobi": Jacobi}


def make_algorithm(system: System, slaves: Mapping[str, Slave], *, algorithm: str | None = None,
                   step: float | None = None, check_finite: bool | None = None) -> MasterAlgorithm:
    """Create the master named ``algorithm`` (default: the scenario's) for ``system``."""
    name = algorithm or system.algorithm
    if name not in ALGORITHM_CLASSES:
        raise ValueError(f"unknown algorithm '{name}' (expected one of {', '.join(ALGORITHM_CLASSES)})")
    return ALGORITHM_CLASSES[name](system, slaves, step=step, check_finite=check_finite)
