"""FMU interfaces, name resolution, connection checks and the Gauss-Seidel order.

An :class:`FMUInterface` is what the master needs from a ``modelDescription.xml``: the
variables (value reference, type, causality, unit) and, for each output, the inputs it
depends on directly (FMI ``ModelStructure/Outputs``). When an FMU declares no
dependencies for an output, the output is assumed to depend on every input (the FMI
default), unless the scenario says ``direct_feedthrough = false`` for that component.

:func:`build_system` resolves a :class:`~orchestration.scenario.Scenario` against the
interfaces, once, before any FMU is instantiated, and refuses (``ScenarioError``):
unknown components or variables (with the nearest valid names), causality and type
mismatches, an input fed by two outputs, an algebraic loop of direct feedthrough, a bad
start value. It warns (``ScenarioWarning``, also kept in ``System.warnings``) about unit
mismatches and unconnected inputs.

Name syntax (``component.variable``)
------------------------------------
- ``plant.x`` or ``plant.omega[2]``: one variable (FMI structured names, 1-based).
- ``plant.omega[1:4]``: the elements ``omega[1]`` .. ``omega[4]`` (both ends included).
- ``plant.omega``: when no scalar ``omega`` exists, every element ``omega[i]`` in index order.
- In recordings, ``plant.*`` (or any glob) matches the component's *outputs* by name.

Gauss-Seidel order
------------------
A connection ``A.y -> B.u`` is *hard* when some output of B depends on ``u`` (B must step
after A for zero delay) and *soft* otherwise. The order is a topological sort of the
component graph (ties: scenario order); cycles of soft edges are broken at the component
with the fewest hard, then soft, incoming edges. A cycle at variable level
(``output -> input -> output`` through feedthrough) is an algebraic loop and an error.
Connections whose source steps after their target are listed in ``System.delayed``: they
carry the value of the previous step under Gauss-Seidel too.
"""

from __future__ import annotations

import fnmatch
import os
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError, ScenarioWarning, suggest
from .metrics import ParsedExpression, parse_expression
from .scenario import MetricSpec, PanelSpec, PlotSpec, Scenario, _check_simulation

__all__ = [
    "Connection",
    "FMUInterface",
    "Instance",
    "Ref",
    "StartValue",
    "System",
    "Variable",
    "build_system",
    "compress_names",
    "interface_from_model_description",
    "load_interface",
    "resolve_names",
]

# FMI type names -> value kind moved by the master
_KIND = {
    "Real": "real", "Float64": "real", "Float32": "real",
    "Integer": "integer", "Enumeration": "integer", "Int8": "integer", "UInt8": "integer",
    "Int16": "integer", "UInt16": "integer", "Int32": "integer", "UInt32": "integer",
    "Int64": "integer", "UInt64": "integer",
    "Boolean": "boolean", "String": "string", "Binary": "binary", "Clock": "clock",
}

_RANGE = re.compile(r"^(?P<base>.+)\[(?P<a>\d+):(?P<b>\d+)\]$")
_ELEM = re.compile(r"^(?P<base>.+)\[(?P<i>\d+)\]$")


@dataclass(frozen=True)
class Variable:
    """One FMU variable, as the master sees it.

    Attributes
    ----------
    name : str
        FMI name (structured, e.g. ``xhat[3]``).
    value_reference : int
    type : str
        FMI type name (``Real``, ``Integer``, ``Boolean``, ``String``, ``Enumeration``, FMI 3 names).
    causality, variability : str
        FMI attributes (``input``, ``output``, ``parameter``, ...; ``fixed``, ``tunable``, ...).
    initial : str or None
    unit : str or None
        Unit of the variable or of its declared type.
    start : object or None
    description : str
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    initial: str | None = None
    unit: str | None = None
    start: Any = None
    description: str = ""

    @property
    def kind(self) -> str:
        """``real``, ``integer``, ``boolean`` or ``string`` (what the master moves)."""
        return _KIND.get(self.type, "other")


@dataclass
class FMUInterface:
    """The part of a model description the master uses.

    Attributes
    ----------
    path : pathlib.Path or None
    fmi_version : str
        ``1.0``, ``2.0`` or ``3.0``.
    guid : str
        GUID (FMI 1/2) or instantiation token (FMI 3).
    model_name, model_identifier : str
    variables : dict of str to Variable
        In model-description order.
    dependencies : dict of str to frozenset of str
        For each output, the inputs it depends on directly.
    declares_dependencies : bool
        True when every output declares its dependencies (else some were assumed).
    can_handle_variable_step : bool
    generation_tool : str
    """

    path: Path | None
    fmi_version: str
    guid: str
    model_name: str
    model_identifier: str
    variables: dict[str, Variable]
    dependencies: dict[str, frozenset[str]]
    declares_dependencies: bool = True
    can_handle_variable_step: bool = True
    generation_tool: str = ""

    def names(self, causality: str | None = None) -> list[str]:
        """Variable names, optionally of one causality, in model-description order."""
        return [n for n, v in self.variables.items() if causality is None or v.causality == causality]

    def vector_names(self) -> list[str]:
        """``base[a:b]`` forms of every vector (for suggestions)."""
        groups: dict[str, list[int]] = {}
        for n in self.variables:
            m = _ELEM.match(n)
            if m:
                groups.setdefault(m["base"], []).append(int(m["i"]))
        return [f"{b}[{min(ix)}:{max(ix)}]" for b, ix in groups.items()]

    def feedthrough_inputs(self) -> frozenset[str]:
        """Inputs on which at least one output depends directly."""
        out: set[str] = set()
        for deps in self.dependencies.values():
            out |= deps
        return frozenset(out)


def interface_from_model_description(md: Any, path: Path | None = None) -> FMUInterface:
    """Build an :class:`FMUInterface` from an ``fmpy.model_description.ModelDescription``.

    Raises
    ------
    ScenarioError
        The FMU has no co-simulation interface.
    """
    file = str(path) if path is not None else "<fmu>"
    if md.coSimulation is None:
        raise ScenarioError("the FMU has no CoSimulation interface (model exchange only)", file=file)
    variables: dict[str, Variable] = {}
    for v in md.modelVariables:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        variables[v.name] = Variable(
            name=v.name, value_reference=int(v.valueReference), type=v.type,
            causality=v.causality or "local", variability=v.variability or "continuous",
            initial=v.initial, unit=unit or None, start=v.start, description=v.description or "")
    inputs = [n for n, v in variables.items() if v.causality == "input"]
    deps: dict[str, frozenset[str]] = {}
    declared = True
    listed = {u.variable.name: u for u in (md.outputs or [])}
    for n, v in variables.items():
        if v.causality != "output":
            continue
        u = listed.get(n)
        if u is None or u.dependencies is None:
            # no declaration: the FMI default is a dependency on every input
            deps[n] = frozenset(inputs)
            declared = False
        else:
            deps[n] = frozenset(d.name for d in u.dependencies if d.causality == "input")
    cs = md.coSimulation
    return FMUInterface(
        path=path, fmi_version=str(md.fmiVersion), guid=str(md.guid), model_name=str(md.modelName),
        model_identifier=str(cs.modelIdentifier), variables=variables, dependencies=deps,
        declares_dependencies=declared,
        can_handle_variable_step=bool(getattr(cs, "canHandleVariableCommunicationStepSize", True)),
        generation_tool=str(md.generationTool or ""))


_CACHE: dict[tuple[str, int, int], FMUInterface] = {}


def load_interface(path: str | Path) -> FMUInterface:
    """Read an FMU's model description (cached by path, size and modification time).

    Raises
    ------
    ScenarioError
        Missing file or unreadable model description.
    """
    from fmpy import read_model_description

    p = Path(path).resolve()
    if not p.is_file():
        raise ScenarioError("FMU file not found", file=str(p))
    st = os.stat(p)
    key = (str(p), st.st_size, st.st_mtime_ns)
    if key not in _CACHE:
        try:
            md = read_model_description(str(p), validate=False)
        except Exception as exc:  # fmpy raises plain Exception for bad archives
            raise ScenarioError(f"cannot read the model description: {exc}", file=str(p)) from exc
        _CACHE[key] = interface_from_model_description(md, p)
    return _CACHE[key]


# --------------------------------------------------------------------------- resolved system

@dataclass(frozen=True)
class Ref:
    """A resolved ``component.variable``."""

    component: str
    variable: Variable

    @property
    def name(self) -> str:
        """``component.variable``."""
        return f"{self.component}.{self.variable.name}"


@dataclass(frozen=True)
class StartValue:
    """A start value resolved to a variable, with its value converted to the variable's kind."""

    variable: Variable
    value: Any


@dataclass
class Instance:
    """A component of the system: its interface and how it is run.

    Attributes
    ----------
    name : str
    interface : FMUInterface
    step_multiple : int
    start_values : list of StartValue
    dependencies : dict of str to frozenset of str
        Output to inputs it depends on (after the scenario's ``direct_feedthrough`` override).
    index : int
        Position in the scenario.
    """

    name: str
    interface: FMUInterface
    step_multiple: int
    start_values: list[StartValue]
    dependencies: dict[str, frozenset[str]]
    index: int


@dataclass(frozen=True)
class Connection:
    """A scalar connection ``src -> dst`` (an output feeding an input)."""

    src: Ref
    dst: Ref
    spec_index: int

    def __str__(self) -> str:
        return f"{self.src.name} -> {self.dst.name}"


@dataclass(frozen=True)
class ScheduledSet:
    """A resolved event: at ``time`` set ``ref`` to ``value``."""

    time: float
    ref: Ref
    value: Any


@dataclass
class System:
    """A scenario resolved against its FMU interfaces (no FMU instantiated).

    Attributes
    ----------
    scenario : Scenario
    instances : dict of str to Instance
    connections : list of Connection
        Scalar connections, in scenario order.
    order : list of str
        Gauss-Seidel order of the components.
    delayed : list of Connection
        Connections that carry the previous step's value even under Gauss-Seidel.
    recorded : list of Ref
        Recorded signals, in recording order.
    events : list of ScheduledSet
    metrics : list of (MetricSpec, ParsedExpression)
        Metrics with their checked expressions (their signals are recorded).
    plots : list of (PlotSpec, list of panels)
        Each panel a list of (label, signal name or None, parsed expression or None).
        Plots with the signal names their patterns matched.
    warnings : list of str
    """

    scenario: Scenario
    instances: dict[str, Instance]
    connections: list[Connection]
    order: list[str]
    delayed: list[Connection]
    recorded: list[Ref]
    events: list[ScheduledSet] = field(default_factory=list)
    metrics: list[tuple[MetricSpec, ParsedExpression]] = field(default_factory=list)
    plots: list[tuple[PlotSpec, list[list[PlotItem]]]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def signal_names(self) -> list[str]:
        """``component.variable`` of every recorded signal."""
        return [r.name for r in self.recorded]


def compress_names(names: Sequence[str]) -> list[str]:
    """Compress consecutive vector elements: ``x[1], x[2], x[3], y`` -> ``x[1:3], y``."""
    out: list[str] = []
    i = 0
    while i < len(names):
        m = _ELEM.match(names[i])
        if not m:
            out.append(names[i])
            i += 1
            continue
        base, a = m["base"], int(m["i"])
        j = i + 1
        while j < len(names):
            mj = _ELEM.match(names[j])
            if not mj or mj["base"] != base or int(mj["i"]) != a + (j - i):
                break
            j += 1
        out.append(f"{base}[{a}:{a + j - i - 1}]" if j - i > 1 else names[i])
        i = j
    return out


def _split(text: str, interfaces: Mapping[str, FMUInterface], file: str, where: str) -> tuple[str, str]:
    comp, dot, var = text.strip().partition(".")
    if not dot or not comp or not var:
        raise ScenarioError(f"{where}: expected 'component.variable', got '{text}'", file=file, variable=text)
    if comp not in interfaces:
        raise ScenarioError(f"{where}: unknown component '{comp}' in '{text}'", file=file, component=comp,
                            variable=var, suggestions=suggest(comp, interfaces))
    return comp, var


def _candidates(itf: FMUInterface, causality: str | None = None) -> list[str]:
    """Names to suggest: variables (of one causality first) and ``base[a:b]`` vector forms."""
    first = itf.names(causality) if causality else []
    return first + [n for n in itf.names() if n not in first] + itf.vector_names()


def resolve_names(text: str, interfaces: Mapping[str, FMUInterface], *, file: str = "<scenario>",
                  where: str = "name", causality: str | None = None) -> list[Ref]:
    """Resolve ``component.variable`` (with ranges or a vector base name) to variables.

    Parameters
    ----------
    text : str
        ``comp.var``, ``comp.var[i]``, ``comp.var[a:b]`` or ``comp.vector``.
    interfaces : mapping of str to FMUInterface
    file, where : str
        For messages.
    causality : str, optional
        Only used to rank suggestions.

    Raises
    ------
    ScenarioError
        Unknown component or variable, or a bad range.
    """
    comp, var = _split(text, interfaces, file, where)
    itf = interfaces[comp]
    if var in itf.variables:
        return [Ref(comp, itf.variables[var])]
    m = _RANGE.match(var)
    if m:
        a, b = int(m["a"]), int(m["b"])
        if b < a:
            raise ScenarioError(f"{where}: empty range [{a}:{b}] in '{text}'", file=file, component=comp,
                                variable=var)
        names = [f"{m['base']}[{i}]" for i in range(a, b + 1)]
        missing = [n for n in names if n not in itf.variables]
        if missing:
            have = [g for g in itf.vector_names() if g.startswith(m["base"] + "[")]
            raise ScenarioError(
                f"{where}: '{text}' names {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}, "
                f"which the FMU does not have" + (f" (it has {', '.join(have)})" if have else ""),
                file=file, component=comp, variable=var,
                suggestions=have or suggest(m["base"], _candidates(itf, causality)))
        return [Ref(comp, itf.variables[n]) for n in names]
    elems = []
    for n, v in itf.variables.items():
        me = _ELEM.match(n)
        if me and me["base"] == var:
            elems.append((int(me["i"]), v))
    if elems:
        return [Ref(comp, v) for _, v in sorted(elems, key=lambda e: e[0])]
    pool = _candidates(itf, causality)
    raise ScenarioError(f"{where}: component '{comp}' ({itf.model_name}) has no variable '{var}'", file=file,
                        component=comp, variable=var, suggestions=suggest(var, pool))


PlotItem = tuple[str, str | None, ParsedExpression | None]
"""(legend label, recorded signal name or None, parsed expression or None) of one line of a plot."""


def _is_expression(text: str) -> bool:
    """An operator, a call or a space outside index brackets; a '*' right after '.' is a pattern."""
    bare = re.sub(r"\[[^\]]*\]", "", text)
    return bool(re.search(r"[\s+\-/()%]|(?<!\.)\*", bare))


def _plot_items(panel: PanelSpec, interfaces: Mapping[str, FMUInterface], file: str,
                where: str) -> tuple[list[PlotItem], list[Ref]]:
    """Lines of one plot panel and the signals they need: names, patterns, or expressions of signals."""
    items: list[PlotItem] = []
    refs: list[Ref] = []
    for i, text in enumerate(panel.signals):
        label = panel.labels[i] if panel.labels else None
        if _is_expression(text):
            parsed = parse_expression(text, where=where, file=file)
            for name in parsed.signals.values():
                refs += resolve_names(name, interfaces, file=file, where=where)
            items.append((label or text, None, parsed))
            continue
        found = _resolve_pattern(text, interfaces, file, where)
        refs += found
        if label and len(found) != 1:
            raise ScenarioError(f"{where}: label '{label}' given for '{text}', which is {len(found)} signals",
                                file=file, variable=text)
        items += [(label or r.name, r.name, None) for r in found]
    return items, refs


def _resolve_pattern(text: str, interfaces: Mapping[str, FMUInterface], file: str, where: str) -> list[Ref]:
    comp, var = _split(text, interfaces, file, where)
    if not any(ch in var for ch in "*?") and not (var.startswith("[") and "]" in var):
        return resolve_names(text, interfaces, file=file, where=where)
    itf = interfaces[comp]
    refs = [Ref(comp, v) for n, v in itf.variables.items()
            if v.causality == "output" and fnmatch.fnmatchcase(n, var)]
    if not refs:
        raise ScenarioError(f"{where}: pattern '{text}' matches no output of '{comp}'", file=file,
                            component=comp, variable=var, suggestions=suggest(var, itf.names("output")))
    return refs


def _convert_start(v: Variable, value: Any, file: str, comp: str) -> Any:
    kind = v.kind
    bad = ScenarioError(f"start value {value!r} does not fit the {v.type} variable", file=file, component=comp,
                        variable=v.name)
    if kind == "real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        return float(value)
    if kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return int(value)
    if kind == "boolean":
        if not isinstance(value, bool):
            raise bad
        return value
    if kind == "string":
        if not isinstance(value, str):
            raise bad
        return value
    raise ScenarioError(f"variables of type {v.type} cannot be given start values", file=file,
                        component=comp, variable=v.name)


def _resolve_start_values(comp: str, values: Mapping[str, Any], interfaces: Mapping[str, FMUInterface],
                          file: str) -> list[StartValue]:
    out: dict[str, StartValue] = {}
    for name, value in values.items():
        refs = resolve_names(f"{comp}.{name}", interfaces, file=file, where="start_values")
        if len(refs) == 1 and not isinstance(value, list):
            vals = [value]
        elif isinstance(value, list):
            if len(value) != len(refs):
                raise ScenarioError(f"start value for '{name}' has {len(value)} elements, the FMU variable has "
                                    f"{len(refs)}", file=file, component=comp, variable=name)
            vals = value
        else:
            vals = [value] * len(refs)
        for r, val in zip(refs, vals, strict=True):
            v = r.variable
            settable = v.causality in ("parameter", "input") or v.initial in ("exact", "approx")
            if v.variability == "constant" or v.causality == "independent" or not settable:
                raise ScenarioError(
                    f"cannot set a start value on a {v.causality} variable (variability {v.variability}, "
                    f"initial {v.initial}); settable are parameters, inputs and exact/approx initial values",
                    file=file, component=comp, variable=v.name,
                    suggestions=suggest(v.name, interfaces[comp].names("parameter")))
            out[v.name] = StartValue(v, _convert_start(v, val, file, comp))
    return list(out.values())


def _check_pair(src: Ref, dst: Ref, file: str, where: str, warn: list[str]) -> None:
    s, d = src.variable, dst.variable
    if s.causality != "output":
        raise ScenarioError(f"{where}: the source of a connection must be an output, '{src.name}' is "
                            f"{'an' if s.causality[0] in 'aeiou' else 'a'} {s.causality}", file=file,
                            component=src.component, variable=s.name)
    if d.causality != "input":
        raise ScenarioError(f"{where}: the target of a connection must be an input, '{dst.name}' is "
                            f"{'an' if d.causality[0] in 'aeiou' else 'a'} {d.causality}", file=file,
                            component=dst.component, variable=d.name)
    if s.kind not in ("real", "integer", "boolean"):
        raise ScenarioError(f"{where}: variables of type {s.type} cannot be connected", file=file,
                            component=src.component, variable=s.name)
    if s.kind != d.kind:
        raise ScenarioError(f"{where}: type mismatch, '{src.name}' is {s.type} but '{dst.name}' is {d.type}",
                            file=file, component=dst.component, variable=d.name)
    if s.unit and d.unit and s.unit != d.unit:
        warn.append(f"{file}: {where}: unit mismatch, '{src.name}' is in {s.unit} but '{dst.name}' "
                    f"expects {d.unit}")


def _find_cycle(graph: Mapping[Any, Iterable[Any]]) -> list[Any] | None:
    """One directed cycle of ``graph`` (list of nodes, first repeated at the end), or None."""
    color: dict[Any, int] = {}
    stack: list[Any] = []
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


def _order(names: list[str], conns: list[Connection], instances: Mapping[str, Instance]
           ) -> tuple[list[str], list[Connection]]:
    hard: dict[str, set[str]] = {n: set() for n in names}   # target -> sources
    soft: dict[str, set[str]] = {n: set() for n in names}
    for c in conns:
        a, b = c.src.component, c.dst.component
        if a == b:
            continue
        ft = any(c.dst.variable.name in deps for deps in instances[b].dependencies.values())
        (hard if ft else soft)[b].add(a)
    order: list[str] = []
    remaining = list(names)
    while remaining:
        ready = [n for n in remaining if not (hard[n] | soft[n]) & set(remaining)]
        if ready:
            pick = ready[0]
        else:
            rem = set(remaining)
            pick = min(remaining, key=lambda n: (len(hard[n] & rem), len(soft[n] & rem), names.index(n)))
        order.append(pick)
        remaining.remove(pick)
    pos = {n: i for i, n in enumerate(order)}
    delayed = [c for c in conns if pos[c.src.component] >= pos[c.dst.component]]
    return order, delayed


def build_system(scenario: Scenario, interfaces: Mapping[str, FMUInterface] | None = None, *,
                 emit_warnings: bool = True) -> System:
    """Resolve and check a scenario against its FMUs' interfaces.

    Parameters
    ----------
    scenario : Scenario
    interfaces : mapping of str to FMUInterface, optional
        Interface of each component; read from the FMU files when omitted (unit tests pass fakes).
    emit_warnings : bool
        Also issue each warning with :func:`warnings.warn` (category ``ScenarioWarning``).

    Returns
    -------
    System

    Raises
    ------
    ScenarioError
        See the module docstring for the list of checks.
    """
    file = scenario.file
    _check_simulation(scenario.simulation, file)
    if interfaces is None:
        interfaces = {}
        for n, c in scenario.components.items():
            try:
                interfaces[n] = load_interface(c.fmu)
            except ScenarioError as exc:
                raise ScenarioError(exc.detail + f" ({c.fmu})", file=file, component=n, variable="fmu") from exc
    else:
        missing = [n for n in scenario.components if n not in interfaces]
        if missing:
            raise ScenarioError(f"no interface given for {', '.join(missing)}", file=file, component=missing[0])
    warn: list[str] = []
    sim = scenario.simulation

    # start values (with the seed bound to its parameters unless given explicitly)
    start_values = {n: dict(c.start_values) for n, c in scenario.components.items()}
    if sim.seed is not None:
        for target in sim.seed_to:
            comp, var = _split(target, interfaces, file, "simulation.seed_to")
            start_values[comp].setdefault(var, sim.seed)
    instances: dict[str, Instance] = {}
    n_steps = round((sim.stop - sim.start) / sim.step)
    for i, (n, c) in enumerate(scenario.components.items()):
        itf = interfaces[n]
        if n_steps % c.step_multiple and not itf.can_handle_variable_step:
            # the master shortens the last macro step to end at the stop time
            raise ScenarioError(
                f"the run has {n_steps} base steps, not a multiple of step_multiple = {c.step_multiple}, and the FMU "
                f"cannot change its communication step (canHandleVariableCommunicationStepSize=false); choose a "
                f"stop time that is a multiple of {c.step_multiple * sim.step:g} s", file=file, component=n,
                variable="step_multiple")
        deps = dict(itf.dependencies)
        if c.direct_feedthrough is False:
            deps = {o: frozenset() for o in deps}
        instances[n] = Instance(n, itf, c.step_multiple, _resolve_start_values(n, start_values[n], interfaces,
                                                                                file), deps, i)

    # connections
    conns: list[Connection] = []
    fed_by: dict[tuple[str, str], Connection] = {}
    for spec in scenario.connections:
        where = f"[[connections]] #{spec.index} ({spec.text()})"
        srcs = [r for t in spec.src for r in resolve_names(t, interfaces, file=file, where=where,
                                                            causality="output")]
        dsts = [r for t in spec.dst for r in resolve_names(t, interfaces, file=file, where=where,
                                                            causality="input")]
        if len(srcs) != len(dsts):
            raise ScenarioError(f"{where}: 'from' has {len(srcs)} variables but 'to' has {len(dsts)}", file=file,
                                component=dsts[0].component if dsts else None)
        for s, d in zip(srcs, dsts, strict=True):
            _check_pair(s, d, file, where, warn)
            key = (d.component, d.variable.name)
            if key in fed_by:
                raise ScenarioError(f"{where}: input '{d.name}' is fed by two outputs, '{fed_by[key].src.name}' "
                                    f"(connection #{fed_by[key].spec_index}) and '{s.name}'", file=file,
                                    component=d.component, variable=d.variable.name)
            conn = Connection(s, d, spec.index)
            fed_by[key] = conn
            conns.append(conn)

    # unconnected inputs without a start value
    for n, inst in instances.items():
        given = {sv.variable.name for sv in inst.start_values}
        free = [v for v in inst.interface.names("input") if (n, v) not in fed_by and v not in given]
        if free:
            warn.append(f"{file}: component '{n}': inputs left unconnected (held at their start values): "
                        f"{', '.join(compress_names(free))}")

    # algebraic loops: output -> input (connection) -> output (direct feedthrough)
    graph: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for c in conns:
        graph.setdefault((c.src.component, c.src.variable.name), []).append((c.dst.component, c.dst.variable.name))
    for n, inst in instances.items():
        for out, deps in inst.dependencies.items():
            for u in deps:
                graph.setdefault((n, u), []).append((n, out))
    cycle = _find_cycle(graph)
    if cycle is not None:
        path = " -> ".join(f"{c}.{v}" for c, v in cycle)
        comps = sorted({c for c, _ in cycle})
        raise ScenarioError(
            f"algebraic loop of direct feedthrough with no delay: {path}. Break it with a component whose "
            f"outputs do not depend directly on its inputs (declare dependencies=\"\" in its model description, "
            f"or direct_feedthrough = false in the scenario if that is true)", file=file, component=comps[0],
            variable=cycle[0][1])

    order, delayed = _order(list(instances), conns, instances)

    # recording: patterns, then the signals metrics and plots need are added by the caller
    if scenario.recording is None:
        recorded = [Ref(n, inst.interface.variables[o]) for n, inst in instances.items()
                    for o in inst.interface.names("output")]
    else:
        recorded = []
        for pat in scenario.recording:
            recorded += _resolve_pattern(pat, interfaces, file, "recording.signals")
    plots = []
    for pl in scenario.plots:
        panels = []
        for panel in pl.panels or [PanelSpec(pl.signals, pl.ylabel, pl.title)]:
            items, refs = _plot_items(panel, interfaces, file, f"plot '{pl.file}'")
            recorded += refs
            panels.append(items)
        plots.append((pl, panels))
    metrics = []
    for m in scenario.metrics:
        where = f"metric '{m.name}'"
        parsed = parse_expression(m.expr, where=where, file=file)
        for name in parsed.signals.values():
            refs = resolve_names(name, interfaces, file=file, where=where)
            if len(refs) != 1:
                raise ScenarioError(f"{where}: '{name}' is a vector of {len(refs)} elements; name one element, "
                                    f"e.g. '{refs[0].name}'", file=file, component=refs[0].component,
                                    variable=name.partition(".")[2])
            recorded += refs
        if m.window is not None and (m.window[1] < sim.start or m.window[0] > sim.stop):
            raise ScenarioError(f"{where}: window {list(m.window)} lies outside the run [{sim.start}, {sim.stop}]",
                                file=file, variable=m.name)
        metrics.append((m, parsed))
    seen: set[str] = set()
    unique = []
    for r in recorded:
        if r.name not in seen and r.variable.kind in ("real", "integer", "boolean"):
            seen.add(r.name)
            unique.append(r)

    # events (manipulators)
    events = []
    for ev in scenario.events:
        refs = resolve_names(ev.variable, interfaces, file=file, where="[[events]]")
        for r in refs:
            v = r.variable
            if (r.component, v.name) in fed_by:
                raise ScenarioError(f"[[events]]: input '{r.name}' is connected; the connection would overwrite "
                                    f"the event's value", file=file, component=r.component, variable=v.name)
            if not (v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")):
                raise ScenarioError(f"[[events]]: only inputs and tunable parameters can change during a run, "
                                    f"'{r.name}' is a {v.variability} {v.causality}", file=file,
                                    component=r.component, variable=v.name)
            if not sim.start <= ev.time <= sim.stop:
                raise ScenarioError(f"[[events]]: time {ev.time} is outside [{sim.start}, {sim.stop}]", file=file,
                                    component=r.component, variable=v.name)
            events.append(ScheduledSet(ev.time, r, _convert_start(v, ev.value, file, r.component)))

    system = System(scenario, instances, conns, order, delayed, unique, events, metrics, plots, warn)
    if emit_warnings:
        for w in warn:
            warnings.warn(w, ScenarioWarning, stacklevel=2)
    return system
