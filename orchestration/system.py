"""A scenario resolved against its FMUs' interfaces: the :class:`System` the master runs.

:func:`build_system` resolves a :class:`~orchestration.scenario.Scenario` once, before any FMU
is instantiated, in named phases:

1. :func:`_interfaces`: read each component's model description (:mod:`.interface`);
2. :func:`_instances`: start values (with the seed), step multiples, declared dependencies;
3. :func:`_connections`: names resolved (:mod:`.names`), causality, type and unit checked,
   no input fed twice; unconnected inputs warned about;
4. :mod:`.graph`: algebraic loops (none under Jacobi; under Gauss-Seidel refused when declared,
   broken at one connection by a documented rule when assumed), the Gauss-Seidel order and the
   delayed connections;
5. :func:`_recording`: recorded signals, with what plots and metrics need;
6. :func:`_events`: scheduled changes checked against the variables.

It refuses (``ScenarioError``) unknown components or variables (with the nearest valid
names), causality and type mismatches, an input fed by two outputs, an algebraic loop of direct
feedthrough that the FMUs declare (under Gauss-Seidel), a bad start value. It warns
(``ScenarioWarning``, also kept in ``System.warnings``) about unit mismatches, unconnected
inputs and each loop broken at a connection.

A :class:`System` owns the time grid (:attr:`System.t0`, :attr:`System.h`,
:attr:`System.n_steps`, :attr:`System.stop`) and each component's FMU (:attr:`System.fmus`), so
that the run side needs nothing from the scenario it came from.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .checks import archive_problem, check_start_value, declared_bounds, metric_window_warnings
from .errors import ScenarioError, ScenarioWarning, printable, suggest
from .graph import LoopBreak, break_loops, gauss_seidel_order, loop_warnings
from .interface import FMUInterface, Variable, load_interface
from .metrics import ParsedExpression, parse_expression
from .names import Ref, compress_names, is_expression, resolve_names, resolve_pattern, split_name
from .scenario import MetricSpec, PanelSpec, PlotSpec, Scenario, step_count

__all__ = [
    "Connection",
    "FMUInterface",
    "Instance",
    "PlotItem",
    "Ref",
    "ScheduledSet",
    "StartValue",
    "System",
    "Variable",
    "build_system",
    "check_binaries",
    "compress_names",
    "resolve_names",
    "value_fits",
]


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
    """A scalar connection ``src -> dst`` (an output feeding an input): ``dst = factor src + offset``."""

    src: Ref
    dst: Ref
    spec_index: int
    factor: float = 1.0
    offset: float = 0.0

    @property
    def transformed(self) -> bool:
        """True when the input is not the output's value itself (a factor or an offset)."""
        return self.factor != 1.0 or self.offset != 0.0

    def __str__(self) -> str:
        if not self.transformed:
            return f"{self.src.name} -> {self.dst.name}"
        return f"{self.src.name} -> {self.dst.name} (x {self.factor:g} + {self.offset:g})"


@dataclass(frozen=True)
class ScheduledSet:
    """A resolved event: at ``time`` set ``ref`` to ``value``."""

    time: float
    ref: Ref
    value: Any


PlotItem = tuple[str, str | None, ParsedExpression | None]
"""(legend label, recorded signal name or None, parsed expression or None) of one line of a plot."""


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
        Each panel a list of :data:`PlotItem`.
    warnings : list of str
    loop_breaks : list of LoopBreak
        Connections delayed to break algebraic loops through assumed feedthrough (Gauss-Seidel).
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
    loop_breaks: list[LoopBreak] = field(default_factory=list)

    @property
    def name(self) -> str:
        """The scenario's name (with ``:variant``)."""
        return self.scenario.name

    @property
    def file(self) -> str:
        """The scenario file, as text for messages."""
        return self.scenario.file

    @property
    def t0(self) -> float:
        """Start time, s."""
        return float(self.scenario.simulation.start)

    @property
    def stop(self) -> float:
        """Stop time, s (``t0 + n_steps h``)."""
        return float(self.scenario.simulation.stop)

    @property
    def h(self) -> float:
        """Base communication step, s."""
        return float(self.scenario.simulation.step)

    @property
    def n_steps(self) -> int:
        """Number of base steps from ``t0`` to ``stop``."""
        sim = self.scenario.simulation
        return step_count(sim.start, sim.stop, sim.step, self.file)

    @property
    def algorithm(self) -> str:
        """``gauss-seidel`` or ``jacobi``."""
        return self.scenario.simulation.algorithm

    @property
    def check_finite(self) -> bool:
        """Stop the run on a NaN or infinite value read from an FMU."""
        return self.scenario.simulation.check_finite

    @property
    def fmus(self) -> dict[str, Path]:
        """Component name -> its FMU file."""
        return {n: self.scenario.components[n].fmu for n in self.instances}

    def fmu(self, component: str) -> Path:
        """The FMU file of one component."""
        return self.scenario.components[component].fmu

    def signal_names(self) -> list[str]:
        """``component.variable`` of every recorded signal."""
        return [r.name for r in self.recorded]


# --------------------------------------------------------------------------- start values

_VALUE_FITS: dict[str, Callable[[Any], bool]] = {
    "real": lambda x: not isinstance(x, bool) and isinstance(x, int | float),
    "integer": lambda x: not isinstance(x, bool) and isinstance(x, int),
    "boolean": lambda x: isinstance(x, bool),
    "string": lambda x: isinstance(x, str),
}
"""Variable kind -> whether a scenario value is of it (a bool is no number, a float no integer)."""


def value_fits(kind: str, value: Any) -> bool:
    """Whether ``value`` (from a scenario, a sweep, an event) may be given to a variable of ``kind`` (``real``,
    ``integer``, ``boolean``, ``string``; any other kind takes no value): the rule of :func:`build_system`."""
    fits = _VALUE_FITS.get(kind)
    return fits is not None and fits(value)


def _convert_value(v: Variable, value: Any, file: str, comp: str, what: str = "start value") -> Any:
    """``value`` as the kind of ``v`` (a float for a Real, ...), or ScenarioError; ``what`` the value is, for the
    message (an event's value was called a start value)."""
    if v.kind not in _VALUE_FITS:
        raise ScenarioError(f"variables of type {v.type} cannot be given start values", file=file,
                            component=comp, variable=v.name)
    if not value_fits(v.kind, value):
        raise ScenarioError(f"{what} {value!r} does not fit the {v.type} variable", file=file, component=comp,
                            variable=v.name)
    if v.kind == "string" and "\x00" in value:  # FMI's strings end at their first NUL: the rest was lost silently
        raise ScenarioError(f"{what} '{printable(value)}' of the String variable holds a NUL character (\\u0000), "
                            "where an FMU's string ends", file=file, component=comp, variable=v.name)
    if v.kind != "real":
        return value
    try:
        real = float(value)
    except OverflowError:  # an int beyond the doubles
        real = math.inf
    if not math.isfinite(real):
        raise ScenarioError(f"value {value!r} of the {v.type} variable is not a finite number (a Real the FMU is "
                            "given before or during the run must be finite)", file=file, component=comp,
                            variable=v.name)
    return real


def _check_settable(v: Variable, itf: FMUInterface, file: str, comp: str) -> None:
    """Refuse a start value on a variable that cannot take one: FMI 2.0/3.0 parameters, inputs and exact or
    approx initial values can; FMI 1.0, which has no ``initial``, sets every variable that declares a start
    value before ``fmiInitializeSlave`` (its outputs and states with ``start``, e.g. Dahlquist's ``x``)."""
    settable = v.causality in ("parameter", "input") or v.initial in ("exact", "approx")
    fmi1 = itf.fmi_version == "1.0"
    if fmi1:
        settable = settable or v.start is not None
    if v.variability == "constant" or v.causality == "independent" or not settable:
        what = (f"initial {v.initial}); settable are parameters, inputs and exact/approx initial values" if not fmi1
                else "no start value declared); settable in FMI 1.0 are inputs and variables that declare a start")
        raise ScenarioError(
            f"cannot set a start value on {_article(v.causality)} {v.causality} variable (variability "
            f"{v.variability}, {what}",
            file=file, component=comp, variable=v.name, suggestions=suggest(v.name, itf.names("parameter")))


def _resolve_start_values(comp: str, values: Mapping[str, Any], interfaces: Mapping[str, FMUInterface],
                          file: str, set_by: Mapping[tuple[str, str], str] | None = None) -> list[StartValue]:
    """The component's start values resolved and checked; ``set_by`` names what set a value after the file (``--set``,
    a variant), for its messages."""
    out: dict[str, StartValue] = {}
    bounds = declared_bounds(interfaces[comp]) if values else {}
    for name, value in values.items():
        where = (set_by or {}).get((comp, name), "start_values")
        refs = resolve_names(f"{comp}.{name}", interfaces, file=file, where=where)
        if isinstance(value, list):
            if len(value) != len(refs):
                raise ScenarioError(f"start value for '{name}' has {len(value)} elements, the FMU variable has "
                                    f"{len(refs)}", file=file, component=comp, variable=name)
            vals = value
        else:
            vals = [value] * len(refs)
        for r, val in zip(refs, vals, strict=True):
            _check_settable(r.variable, interfaces[comp], file, comp)
            value = _convert_value(r.variable, val, file, comp)
            check_start_value(r.variable, value, bounds, fmi_version=interfaces[comp].fmi_version, file=file,
                              component=comp)
            out[r.variable.name] = StartValue(r.variable, value)
    return list(out.values())


# --------------------------------------------------------------------------- phases

def _interfaces(scenario: Scenario, given: Mapping[str, FMUInterface] | None) -> dict[str, FMUInterface]:
    """Phase 1: each component's interface, read from its FMU unless given (unit tests pass fakes)."""
    file = scenario.file
    if given is not None:
        missing = [n for n in scenario.components if n not in given]
        if missing:
            raise ScenarioError(f"no interface given for {', '.join(missing)}", file=file, component=missing[0])
        return dict(given)
    out: dict[str, FMUInterface] = {}
    for n, c in scenario.components.items():
        try:
            out[n] = load_interface(c.fmu)
        except ScenarioError as exc:
            raise ScenarioError(exc.detail + f" ({c.fmu})", file=file, component=n, variable="fmu") from exc
    return out


def check_binaries(system: System) -> None:
    """Refuse a system with an FMU that has no binary for this machine, before any FMU is loaded (``run``; the
    other load-time checks do not need the binaries: ``validate`` and ``export-ssp`` describe such systems)."""
    for n, inst in system.instances.items():
        fmu = system.scenario.components[n].fmu
        if (problem := archive_problem(fmu, inst.interface.fmi_version, inst.interface.model_identifier)) is not None:
            raise ScenarioError(f"the FMU cannot run on this machine: {problem} ({fmu})", file=system.scenario.file,
                                component=n, variable="fmu")


def _instances(scenario: Scenario, interfaces: Mapping[str, FMUInterface], n_steps: int) -> dict[str, Instance]:
    """Phase 2: start values (the seed bound to ``seed_to`` unless given), step multiples, dependencies."""
    file, sim = scenario.file, scenario.simulation
    start_values = {n: dict(c.start_values) for n, c in scenario.components.items()}
    if sim.seed is not None:
        for target in sim.seed_to:
            comp, var = split_name(target, interfaces, file, "simulation.seed_to")
            start_values[comp].setdefault(var, sim.seed)
    instances: dict[str, Instance] = {}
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
        instances[n] = Instance(n, itf, c.step_multiple, _resolve_start_values(n, start_values[n], interfaces, file,
                                                                            scenario.set_by),
                                deps, i)
    return instances


def _article(word: str) -> str:
    return "an" if word[:1] in tuple("aeiou") else "a"


def _check_pair(src: Ref, dst: Ref, file: str, where: str, warn: list[str], transformed: bool = False) -> None:
    s, d = src.variable, dst.variable
    if s.causality != "output":
        raise ScenarioError(f"{where}: the source of a connection must be an output, '{src.name}' is "
                            f"{_article(s.causality)} {s.causality}", file=file, component=src.component,
                            variable=s.name)
    if d.causality != "input":
        raise ScenarioError(f"{where}: the target of a connection must be an input, '{dst.name}' is "
                            f"{_article(d.causality)} {d.causality}", file=file, component=dst.component,
                            variable=d.name)
    if "clock" in (s.kind, d.kind):
        raise ScenarioError(f"{where}: FMI 3.0 clocks cannot be connected: they need Event Mode or Scheduled "
                            "Execution, which the master does not use", file=file, component=src.component,
                            variable=s.name)
    if s.kind not in ("real", "integer", "boolean", "string", "binary"):
        raise ScenarioError(f"{where}: variables of type {s.type} cannot be connected", file=file,
                            component=src.component, variable=s.name)
    if s.kind != d.kind:
        raise ScenarioError(f"{where}: type mismatch, '{src.name}' is {s.type} but '{dst.name}' is {d.type}",
                            file=file, component=dst.component, variable=d.name)
    if transformed and s.kind != "real":
        raise ScenarioError(f"{where}: a factor or offset applies to Real variables only, '{src.name}' is "
                            f"{s.type}", file=file, component=dst.component, variable=d.name)
    if s.unit and d.unit and s.unit != d.unit and not transformed:
        warn.append(f"{file}: {where}: unit mismatch, '{src.name}' is in {s.unit} but '{dst.name}' "
                    f"expects {d.unit}")


def _connections(scenario: Scenario, interfaces: Mapping[str, FMUInterface], warn: list[str]) -> list[Connection]:
    """Phase 3: every ``[[connections]]`` entry as scalar connections, checked pair by pair."""
    file = scenario.file
    conns: list[Connection] = []
    fed_by: dict[tuple[str, str], Connection] = {}
    for spec in scenario.connections:
        where = f"[[connections]] #{spec.index} ({spec.text()})"
        srcs = [r for t in spec.src for r in resolve_names(t, interfaces, file=file, where=where, causality="output")]
        dsts = [r for t in spec.dst for r in resolve_names(t, interfaces, file=file, where=where, causality="input")]
        if len(srcs) != len(dsts):
            raise ScenarioError(f"{where}: 'from' has {len(srcs)} variables but 'to' has {len(dsts)}", file=file,
                                component=dsts[0].component if dsts else None)
        transformed = spec.factor != 1.0 or spec.offset != 0.0
        for s, d in zip(srcs, dsts, strict=True):
            _check_pair(s, d, file, where, warn, transformed)
            key = (d.component, d.variable.name)
            if key in fed_by:
                raise ScenarioError(f"{where}: input '{d.name}' is fed by two outputs, '{fed_by[key].src.name}' "
                                    f"(connection #{fed_by[key].spec_index}) and '{s.name}'", file=file,
                                    component=d.component, variable=d.variable.name)
            fed_by[key] = Connection(s, d, spec.index, spec.factor, spec.offset)
            conns.append(fed_by[key])
    return conns


def _chosen_delays(scenario: Scenario, interfaces: Mapping[str, FMUInterface], conns: list[Connection]
                   ) -> list[Connection]:
    """Connections the scenario delays: ``delay = true`` entries and those into ``simulation.delay_inputs``."""
    by_spec = {spec.index: spec.delay for spec in scenario.connections}
    inputs: set[tuple[str, str]] = set()
    for text in scenario.simulation.delay_inputs:
        for r in resolve_names(text, interfaces, file=scenario.file, where="simulation.delay_inputs",
                               causality="input"):
            if not any(c.dst == r for c in conns):
                raise ScenarioError(f"simulation.delay_inputs: '{r.name}' is not the target of a connection",
                                    file=scenario.file, component=r.component, variable=r.variable.name)
            inputs.add((r.component, r.variable.name))
    return [c for c in conns if by_spec.get(c.spec_index) or (c.dst.component, c.dst.variable.name) in inputs]


def _warn_unconnected(instances: Mapping[str, Instance], conns: list[Connection], file: str,
                      warn: list[str]) -> None:
    fed = {(c.dst.component, c.dst.variable.name) for c in conns}
    for n, inst in instances.items():
        given = {sv.variable.name for sv in inst.start_values}
        free = [v for v in inst.interface.names("input") if (n, v) not in fed and v not in given]
        if free:
            warn.append(f"{file}: component '{n}': inputs left unconnected (held at their start values): "
                        f"{', '.join(compress_names(free))}")


@dataclass
class _Dropped:
    """What a substitute component lacks: recorded signals, plot lines and metrics left out, for one warning."""

    substitutes: frozenset[str]
    items: list[str] = field(default_factory=list)

    def lacks(self, exc: ScenarioError, what: str) -> bool:
        """True (and noted) when ``exc`` is a name that a substitute does not have."""
        if exc.component in self.substitutes:
            self.items.append(f"{what} ({exc.component} has no '{exc.variable}')")
            return True
        return False

    def warning(self, file: str) -> list[str]:
        if not self.items:
            return []
        return [f"{file}: left out because the substitute of {', '.join(sorted(self.substitutes))} lacks what they "
                f"name (its connections are checked as usual): " + "; ".join(self.items)]


NUMERIC_KINDS = ("real", "integer", "boolean")
"""Kinds of value a metric or a figure can take (String and Binary variables are recorded, not plotted)."""


def _numeric(refs: Sequence[Ref], file: str, where: str) -> None:
    """Refuse a metric or plot naming a String or Binary variable (it would fail after the run)."""
    for r in refs:
        if r.variable.kind not in NUMERIC_KINDS:
            raise ScenarioError(f"{where}: '{r.name}' is a {r.variable.type} variable; metrics and figures take "
                                "numbers (Real, Integer and Boolean variables)", file=file, component=r.component,
                                variable=r.variable.name)


def _plot_line(text: str, label: str | None, interfaces: Mapping[str, FMUInterface], file: str,
               where: str) -> tuple[list[PlotItem], list[Ref]]:
    """The lines of one plot entry (a name, a pattern or an expression of signals) and the signals they need.

    A pattern's String and Binary variables are left out; a name or an expression naming one is refused."""
    if is_expression(text):
        parsed = parse_expression(text, where=where, file=file)
        refs = [r for name in parsed.signals.values() for r in resolve_names(name, interfaces, file=file,
                                                                               where=where)]
        _numeric(refs, file, where)
        return [(label or text, None, parsed)], refs
    found = resolve_pattern(text, interfaces, file, where)
    numeric = [r for r in found if r.variable.kind in NUMERIC_KINDS]
    if not numeric or not any(ch in text for ch in "*?["):
        _numeric(found, file, where)
    found = numeric
    if label and len(found) != 1:
        raise ScenarioError(f"{where}: label '{label}' given for '{text}', which is {len(found)} signals",
                            file=file, variable=text)
    return [(label or r.name, r.name, None) for r in found], found


def _plot_items(panel: PanelSpec, interfaces: Mapping[str, FMUInterface], file: str, where: str,
                dropped: _Dropped | None = None) -> tuple[list[PlotItem], list[Ref]]:
    """Lines of one plot panel and the signals they need: names, patterns, or expressions of signals."""
    items: list[PlotItem] = []
    refs: list[Ref] = []
    for i, text in enumerate(panel.signals):
        try:
            lines, needed = _plot_line(text, panel.labels[i] if panel.labels else None, interfaces, file, where)
        except ScenarioError as exc:
            if dropped is not None and dropped.lacks(exc, f"{where} line '{text}'"):
                continue
            raise
        items += lines
        refs += needed
    return items, refs


def _metric(m: MetricSpec, scenario: Scenario, interfaces: Mapping[str, FMUInterface]
            ) -> tuple[ParsedExpression, list[Ref]]:
    """A metric's checked expression and the signals it needs."""
    file = scenario.file
    where = f"metric '{m.name}'"
    parsed = parse_expression(m.expr, where=where, file=file)
    refs: list[Ref] = []
    for name in parsed.signals.values():
        found = resolve_names(name, interfaces, file=file, where=where)
        if len(found) != 1:
            raise ScenarioError(f"{where}: '{name}' is a vector of {len(found)} elements; name one element, "
                                f"e.g. '{found[0].name}'", file=file, component=found[0].component,
                                variable=split_name(name, interfaces, file, where)[1])
        refs += found
    _numeric(refs, file, where)
    return parsed, refs


def _plots(scenario: Scenario, interfaces: Mapping[str, FMUInterface], dropped: _Dropped
           ) -> tuple[list[tuple[PlotSpec, list[list[PlotItem]]]], list[Ref]]:
    """Each plot's panels of lines (panels and plots left empty by a substitute are left out)."""
    plots, refs = [], []
    for pl in scenario.plots:
        specs = pl.panels or [PanelSpec(pl.signals, pl.ylabel, pl.title)]
        kept: list[tuple[PanelSpec, list[PlotItem]]] = []
        for panel in specs:
            items, needed = _plot_items(panel, interfaces, scenario.file, f"plot '{pl.file}'", dropped)
            refs += needed
            if items:
                kept.append((panel, items))
        if kept:
            spec = replace(pl, panels=[p for p, _ in kept]) if pl.panels and len(kept) < len(specs) else pl
            plots.append((spec, [items for _, items in kept]))
    return plots, refs


def _recording(scenario: Scenario, instances: Mapping[str, Instance], interfaces: Mapping[str, FMUInterface],
               dropped: _Dropped) -> tuple[list[Ref], list[tuple[MetricSpec, ParsedExpression]],
                                           list[tuple[PlotSpec, list[list[PlotItem]]]]]:
    """Phase 5: recorded signals (patterns, then what plots and metrics need), plots and metrics.

    A pattern, plot line or metric naming what a substitute component lacks is left out (``dropped``).
    """
    file = scenario.file
    recorded: list[Ref] = []
    if scenario.recording is None:
        recorded = [Ref(n, inst.interface.variables[o]) for n, inst in instances.items()
                    for o in inst.interface.names("output")]
    for pat in scenario.recording or ():
        try:
            recorded += resolve_pattern(pat, interfaces, file, "recording.signals")
        except ScenarioError as exc:
            if not dropped.lacks(exc, f"recording.signals '{pat}'"):
                raise
    plots, refs = _plots(scenario, interfaces, dropped)
    recorded += refs
    metrics = []
    for m in scenario.metrics:
        try:
            parsed, refs = _metric(m, scenario, interfaces)
        except ScenarioError as exc:
            if dropped.lacks(exc, f"metric '{m.name}'"):
                continue
            raise
        recorded += refs
        metrics.append((m, parsed))
    seen: set[str] = set()
    unique = []
    for r in recorded:
        if r.name not in seen and r.variable.kind in ("real", "integer", "boolean", "string", "binary"):
            seen.add(r.name)
            unique.append(r)
    return unique, metrics, plots


def _events(scenario: Scenario, interfaces: Mapping[str, FMUInterface], conns: list[Connection]
            ) -> list[ScheduledSet]:
    """Phase 6: each event on an unconnected input or a tunable parameter, within the run."""
    file, sim = scenario.file, scenario.simulation
    fed = {(c.dst.component, c.dst.variable.name) for c in conns}
    events = []
    for ev in scenario.events:
        for r in resolve_names(ev.variable, interfaces, file=file, where="[[events]]"):
            v = r.variable
            if (r.component, v.name) in fed:
                raise ScenarioError(f"[[events]]: input '{r.name}' is connected; the connection would overwrite "
                                    f"the event's value", file=file, component=r.component, variable=v.name)
            if not (v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")):
                raise ScenarioError(f"[[events]]: only inputs and tunable parameters can change during a run, "
                                    f"'{r.name}' is a {v.variability} {v.causality}", file=file,
                                    component=r.component, variable=v.name)
            if not sim.start <= ev.time <= sim.stop:
                raise ScenarioError(f"[[events]]: time {ev.time} is outside [{sim.start}, {sim.stop}]", file=file,
                                    component=r.component, variable=v.name)
            value = _convert_value(v, ev.value, file, r.component, what=f"[[events]] value at t = {ev.time:g} s:")
            itf = interfaces[r.component]
            # the checks of a start value: the FMI type's range (no wrapped integer) and the declared bounds
            check_start_value(v, value, declared_bounds(itf), fmi_version=itf.fmi_version, file=file,
                              component=r.component, what=f"[[events]] value at t = {ev.time:g} s:")
            events.append(ScheduledSet(ev.time, r, value))
    return events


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
    sim = scenario.simulation
    n_steps = step_count(sim.start, sim.stop, sim.step, scenario.file)
    itfs = _interfaces(scenario, interfaces)
    warn: list[str] = []
    instances = _instances(scenario, itfs, n_steps)
    conns = _connections(scenario, itfs, warn)
    _warn_unconnected(instances, conns, scenario.file, warn)
    warn += [f"{scenario.file}: component '{n}': its FMU declares {', '.join(itf.duplicate_names)} more than once; "
             "the last declaration of each is used" for n, itf in itfs.items() if itf.duplicate_names]
    chosen = _chosen_delays(scenario, itfs, conns)
    breaks = break_loops(conns, instances, sim.algorithm, chosen, scenario.file)
    warn += loop_warnings(breaks, scenario.file)
    order, delayed = gauss_seidel_order(list(instances), conns, instances, [*chosen, *(b.connection for b in breaks)])
    dropped = _Dropped(frozenset(n for n, c in scenario.components.items() if c.replaced_from is not None))
    recorded, metrics, plots = _recording(scenario, instances, itfs, dropped)
    warn += dropped.warning(scenario.file)
    # a window beyond the run (S1's last 10 s, run to 2 s) gives NaN, as for a run that faults early
    warn += [f"{scenario.file}: {w}" for w in metric_window_warnings(scenario.metrics, sim.start, sim.stop)]
    events = _events(scenario, itfs, conns)
    system = System(scenario, instances, conns, order, delayed, recorded, events, metrics, plots, warn, breaks)
    if emit_warnings:
        for w in warn:
            warnings.warn(w, ScenarioWarning, stacklevel=2)
    return system
