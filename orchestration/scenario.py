"""Scenario files (TOML) to plain dataclasses, with variants and command-line overrides.

This module only reads and checks the *file*: keys, types, and the references between its
own sections. It opens no FMU; resolving names against FMU interfaces is done by
:mod:`orchestration.system`. Paths are resolved relative to the scenario file.

Format (all tables optional except ``[simulation]`` and ``[components.*]``)::

    name = "s1"                      # optional, defaults to the file's stem
    description = "..."

    [simulation]
    start = 0.0                      # s
    stop = 40.0                      # s; (stop - start) must be a whole number of steps
    step = 0.01                      # base communication step h, s
    algorithm = "gauss-seidel"       # or "jacobi"
    seed = 1                         # recorded in the manifest
    seed_to = ["disturbance.seed"]   # parameters that receive the seed (unless set explicitly)
    check_finite = true              # stop the run on NaN/Inf outputs

    [components.plant]
    fmu = "../fmus/build/UUVPlant.fmu"      # relative to this file
    step_multiple = 1                        # integer: the component steps every k base steps
    start_values = { m = 1.12, "x0[3]" = 0.0, "omega0[1:4]" = [1, 2, 3, 4] }
    direct_feedthrough = false               # optional: assert no output depends on an input

    [[connections]]
    from = "controller.omega[1:4]"           # or a list of names: ["plant.x", "plant.y"]
    to = "plant.omega[1:4]"

    [recording]
    signals = ["plant.x", "plant.*", "observer.dhat[1:6]"]   # default: every output

    [[metrics]]
    name = "rms_pos_last10"
    kind = "rms"                             # rms | max | min | mean | final | integral
    expr = "hypot(plant.x - reference.pos[1], plant.y - reference.pos[2])"
    window = [30.0, 40.0]                    # s, optional (default: the whole run)

    [[plots]]
    file = "position.png"
    signals = ["plant.x", "plant.y"]
    title = "Position"                       # optional
    ylabel = "m"                             # optional

    [[events]]                               # scheduled changes (manipulators)
    time = 5.0
    variable = "plant.current[1]"            # an unconnected input or a tunable parameter
    value = 0.1

    [variants.baseline]
    description = "..."
    simulation = { stop = 20.0 }
    start_values = { observer = { extended = false } }
    replace = { controller = "pid.fmu" }     # or { controller = { fmu = "pid.fmu", start_values = {...} } }

A replaced component keeps its name, connections and step multiple; its start values are
dropped (they belong to the old FMU) and replaced by those given with the replacement.
Every key is checked: an unknown key is an error that suggests the nearest valid one.
"""

from __future__ import annotations

import copy
import hashlib
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError, suggest

__all__ = [
    "ALGORITHMS",
    "ComponentSpec",
    "ConnectionSpec",
    "EventSpec",
    "MetricSpec",
    "PanelSpec",
    "PlotSpec",
    "Scenario",
    "SimulationSpec",
    "load_scenario",
    "normalize_algorithm",
    "parse_assignment",
    "parse_scenario",
]

ALGORITHMS = ("gauss-seidel", "jacobi")
METRIC_KINDS = ("rms", "max", "min", "mean", "final", "integral")

_TOP_KEYS = ("name", "description", "simulation", "components", "connections", "recording",
             "metrics", "plots", "events", "variants", "fleet")
_SIM_KEYS = ("start", "stop", "step", "algorithm", "seed", "seed_to", "check_finite")
_COMP_KEYS = ("fmu", "step_multiple", "start_values", "direct_feedthrough", "description")
_CONN_KEYS = ("from", "to")
_REC_KEYS = ("signals",)
_METRIC_KEYS = ("name", "kind", "expr", "window", "description")
_PLOT_KEYS = ("file", "signals", "title", "ylabel", "panels")
_PANEL_KEYS = ("signals", "ylabel", "title", "labels")
_EVENT_KEYS = ("time", "variable", "value")
_VARIANT_KEYS = ("description", "simulation", "start_values", "replace")
_REPLACE_KEYS = ("fmu", "start_values")


@dataclass
class SimulationSpec:
    """Experiment settings.

    Attributes
    ----------
    start, stop : float
        Start and stop time, s.
    step : float
        Base communication step h, s.
    algorithm : str
        ``"gauss-seidel"`` or ``"jacobi"``.
    seed : int or None
        Seed recorded in the manifest and written to the ``seed_to`` parameters.
    seed_to : list of str
        ``component.variable`` names that receive the seed.
    check_finite : bool
        Stop the run when an FMU returns NaN/Inf for a value the master reads.
    """

    start: float = 0.0
    stop: float = 1.0
    step: float = 0.01
    algorithm: str = "gauss-seidel"
    seed: int | None = None
    seed_to: list[str] = field(default_factory=list)
    check_finite: bool = True


@dataclass
class ComponentSpec:
    """One FMU instance of the scenario.

    Attributes
    ----------
    name : str
        Instance name, unique in the scenario.
    fmu : pathlib.Path
        Absolute path of the FMU file.
    step_multiple : int
        The component steps every ``step_multiple`` base steps, with step ``step_multiple * h``.
    start_values : dict
        Variable name (possibly ``x[1:3]`` or a vector base name) to value (or list of values).
    direct_feedthrough : bool or None
        ``False`` asserts that no output depends directly on an input (overrides the model
        description); None uses the model description.
    replaced_from : pathlib.Path or None
        The FMU this component replaced (substitution), if any.
    """

    name: str
    fmu: Path
    step_multiple: int = 1
    start_values: dict[str, Any] = field(default_factory=dict)
    direct_feedthrough: bool | None = None
    description: str = ""
    replaced_from: Path | None = None


@dataclass
class ConnectionSpec:
    """A connection as written: lists of ``component.variable`` expressions.

    ``index`` is the position of the ``[[connections]]`` entry (1-based), used in messages.
    """

    src: list[str]
    dst: list[str]
    index: int

    def text(self) -> str:
        """The connection as ``from -> to`` text."""
        return f"{', '.join(self.src)} -> {', '.join(self.dst)}"


@dataclass
class MetricSpec:
    """A scalar metric of an expression of recorded signals over a time window."""

    name: str
    kind: str
    expr: str
    window: tuple[float, float] | None = None
    description: str = ""


@dataclass
class PanelSpec:
    """One axis of a plot: signals (names, patterns or expressions of signals) against time."""

    signals: list[str]
    ylabel: str = ""
    title: str = ""
    labels: list[str] = field(default_factory=list)


@dataclass
class PlotSpec:
    """A PNG plot of recorded signals against time: one axis, or a column of ``panels``.

    An entry of ``signals`` is a signal name (``plant.x``), a pattern (``plant.omega_applied[1:4]``,
    ``disturbance.*``) or an expression of signals as in metrics (``disturbance.force[3] / 1.12``).
    """

    file: str
    signals: list[str]
    title: str = ""
    ylabel: str = ""
    panels: list[PanelSpec] = field(default_factory=list)


@dataclass
class EventSpec:
    """A scheduled change: at ``time`` set ``variable`` (``component.name``) to ``value``."""

    time: float
    variable: str
    value: Any


@dataclass
class Scenario:
    """A loaded scenario (variant and overrides applied).

    Attributes
    ----------
    path : pathlib.Path or None
        Scenario file (None when built in memory).
    name : str
        Scenario name (``name`` key or the file's stem), plus ``:variant`` if one is applied.
    simulation : SimulationSpec
    components : dict of str to ComponentSpec
        In file order.
    connections : list of ConnectionSpec
    recording : list of str or None
        Signal patterns; None records every output.
    metrics, plots, events : lists
    variant : str or None
        Applied variant.
    variants : dict
        All variants of the file (raw tables).
    overrides : dict
        Command-line / API overrides applied after the variant (for the manifest).
    sha256 : str or None
        SHA-256 of the scenario file.
    """

    path: Path | None
    name: str
    simulation: SimulationSpec
    components: dict[str, ComponentSpec]
    connections: list[ConnectionSpec] = field(default_factory=list)
    recording: list[str] | None = None
    metrics: list[MetricSpec] = field(default_factory=list)
    plots: list[PlotSpec] = field(default_factory=list)
    events: list[EventSpec] = field(default_factory=list)
    description: str = ""
    variant: str | None = None
    variants: dict[str, dict] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    sha256: str | None = None

    @property
    def file(self) -> str:
        """The scenario file as text for messages."""
        return str(self.path) if self.path is not None else "<scenario>"


# --------------------------------------------------------------------------- helpers

def _check_keys(table: Mapping[str, Any], allowed: Sequence[str], where: str, file: str,
                component: str | None = None) -> None:
    """Raise ScenarioError for the first key of ``table`` not in ``allowed``."""
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"unknown key '{key}' in {where} (valid keys: {', '.join(allowed)})",
                file=file, component=component, variable=key, suggestions=suggest(key, allowed))


def _table(value: Any, where: str, file: str, component: str | None = None) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} must be a table, got {type(value).__name__}",
                            file=file, component=component)
    return value


def _number(value: Any, where: str, file: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where} must be a number, got {value!r}", file=file)
    return float(value)


def _str_list(value: Any, where: str, file: str) -> list[str]:
    if isinstance(value, str):
        return [value]
    if isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        return list(value)
    raise ScenarioError(f"{where} must be a string or a non-empty list of strings, got {value!r}", file=file)


def normalize_algorithm(name: str, file: str = "<scenario>") -> str:
    """Canonical algorithm name (``gauss-seidel`` or ``jacobi``); accepts ``gs``, ``gauss_seidel``."""
    if not isinstance(name, str):
        raise ScenarioError(f"algorithm must be a string, got {name!r}", file=file, variable="algorithm")
    key = name.strip().lower().replace("_", "-").replace(" ", "-")
    key = {"gs": "gauss-seidel", "gaussseidel": "gauss-seidel", "seidel": "gauss-seidel"}.get(key, key)
    if key not in ALGORITHMS:
        raise ScenarioError(f"unknown master algorithm '{name}' (expected one of {', '.join(ALGORITHMS)})",
                            file=file, variable="algorithm", suggestions=suggest(key, ALGORITHMS))
    return key


def _step_multiple(value: Any, file: str, component: str) -> int:
    # a step multiple is a positive integer; 2.0 or "2" are refused so that a rate is never guessed
    if isinstance(value, bool) or not isinstance(value, int):
        hint = ""
        if isinstance(value, float) and value > 0:
            lo, hi = max(1, int(value // 1)), int(value // 1) + 1
            hint = f" (nearest integers: {lo}, {hi})" if value != int(value) else f" (write {int(value)})"
        raise ScenarioError(f"step_multiple must be a positive integer, got {value!r}{hint}",
                            file=file, component=component, variable="step_multiple")
    if value < 1:
        raise ScenarioError(f"step_multiple must be >= 1, got {value}",
                            file=file, component=component, variable="step_multiple")
    return value


def _resolve_path(text: Any, base: Path, file: str, component: str) -> Path:
    if not isinstance(text, str) or not text:
        raise ScenarioError("fmu must be a non-empty path string", file=file, component=component,
                            variable="fmu")
    p = Path(text).expanduser()
    return (p if p.is_absolute() else (base / p)).resolve()


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a ``component.variable=value`` override (value as a TOML literal, else a string).

    Examples
    --------
    >>> parse_assignment("plant.m=1.5")
    ('plant.m', 1.5)
    >>> parse_assignment("observer.extended=false")
    ('observer.extended', False)
    """
    if "=" not in text:
        raise ScenarioError(f"expected component.variable=value, got '{text}'", variable=text)
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if "." not in key:
        raise ScenarioError(f"expected component.variable=value, got '{text}'", variable=key)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


# --------------------------------------------------------------------------- parsing

def _parse_component(name: str, table: Any, base: Path, file: str) -> ComponentSpec:
    t = _table(table, f"[components.{name}]", file, name)
    _check_keys(t, _COMP_KEYS, f"[components.{name}]", file, name)
    if "fmu" not in t:
        raise ScenarioError("missing key 'fmu' (path of the FMU file)", file=file, component=name,
                            variable="fmu")
    sv = _table(t.get("start_values", {}), "start_values", file, name)
    dft = t.get("direct_feedthrough")
    if dft is not None and dft is not False:
        raise ScenarioError("direct_feedthrough may only be set to false (to assert that no output "
                            "depends directly on an input)", file=file, component=name,
                            variable="direct_feedthrough")
    return ComponentSpec(
        name=name,
        fmu=_resolve_path(t["fmu"], base, file, name),
        step_multiple=_step_multiple(t.get("step_multiple", 1), file, name),
        start_values=dict(sv),
        direct_feedthrough=dft,
        description=str(t.get("description", "")),
    )


def _parse_simulation(table: Any, file: str, sim: SimulationSpec | None = None) -> SimulationSpec:
    t = _table(table, "[simulation]", file)
    _check_keys(t, _SIM_KEYS, "[simulation]", file)
    sim = copy.deepcopy(sim) if sim is not None else SimulationSpec()
    if "start" in t:
        sim.start = _number(t["start"], "simulation.start", file)
    if "stop" in t:
        sim.stop = _number(t["stop"], "simulation.stop", file)
    if "step" in t:
        sim.step = _number(t["step"], "simulation.step", file)
    if "algorithm" in t:
        sim.algorithm = normalize_algorithm(t["algorithm"], file)
    if "seed" in t:
        if isinstance(t["seed"], bool) or not isinstance(t["seed"], int):
            raise ScenarioError(f"simulation.seed must be an integer, got {t['seed']!r}", file=file,
                                variable="seed")
        sim.seed = t["seed"]
    if "seed_to" in t:
        sim.seed_to = _str_list(t["seed_to"], "simulation.seed_to", file)
    if "check_finite" in t:
        if not isinstance(t["check_finite"], bool):
            raise ScenarioError("simulation.check_finite must be true or false", file=file,
                                variable="check_finite")
        sim.check_finite = t["check_finite"]
    return sim


def _check_simulation(sim: SimulationSpec, file: str) -> None:
    if not sim.step > 0:
        raise ScenarioError(f"simulation.step must be > 0, got {sim.step}", file=file, variable="step")
    if not sim.stop > sim.start:
        raise ScenarioError(f"simulation.stop ({sim.stop}) must be greater than start ({sim.start})",
                            file=file, variable="stop")
    n = (sim.stop - sim.start) / sim.step
    # (stop - start) = N h with integer N, up to rounding of the decimal inputs
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ScenarioError(
            f"(stop - start) = {sim.stop - sim.start:g} s is not a whole number of steps of {sim.step:g} s "
            f"({n:.6g} steps)", file=file, variable="stop")


def _parse_metric(i: int, t: Any, file: str) -> MetricSpec:
    t = _table(t, f"[[metrics]] #{i}", file)
    _check_keys(t, _METRIC_KEYS, f"[[metrics]] #{i}", file)
    for key in ("name", "kind", "expr"):
        if key not in t or not isinstance(t[key], str) or not t[key]:
            raise ScenarioError(f"[[metrics]] #{i} needs a string '{key}'", file=file, variable=key)
    kind = t["kind"].lower()
    if kind not in METRIC_KINDS:
        raise ScenarioError(f"unknown metric kind '{t['kind']}' (expected one of {', '.join(METRIC_KINDS)})",
                            file=file, variable=t["name"], suggestions=suggest(kind, METRIC_KINDS))
    window = None
    if "window" in t:
        w = t["window"]
        if (not isinstance(w, list) or len(w) != 2
                or any(isinstance(v, bool) or not isinstance(v, int | float) for v in w) or not w[1] >= w[0]):
            raise ScenarioError(f"metric window must be [t_start, t_end] with t_end >= t_start, got {w!r}",
                                file=file, variable=t["name"])
        window = (float(w[0]), float(w[1]))
    return MetricSpec(t["name"], kind, t["expr"], window, str(t.get("description", "")))


def _parse_plot(i: int, t: Any, file: str) -> PlotSpec:
    t = _table(t, f"[[plots]] #{i}", file)
    _check_keys(t, _PLOT_KEYS, f"[[plots]] #{i}", file)
    if not isinstance(t.get("file"), str) or not t["file"].lower().endswith(".png"):
        raise ScenarioError(f"[[plots]] #{i} needs file = \"name.png\"", file=file, variable="file")
    panels = []
    for j, pt in enumerate(t.get("panels", []), start=1):
        where = f"[[plots]] #{i} panel {j}"
        pt = _table(pt, where, file)
        _check_keys(pt, _PANEL_KEYS, where, file)
        signals = _str_list(pt.get("signals"), f"{where} signals", file)
        labels = _str_list(pt["labels"], f"{where} labels", file) if "labels" in pt else []
        if labels and len(labels) != len(signals):
            raise ScenarioError(f"{where}: 'labels' needs one label per signal ({len(signals)})", file=file,
                                variable="labels")
        panels.append(PanelSpec(signals, str(pt.get("ylabel", "")), str(pt.get("title", "")), labels))
    if panels and "signals" in t:
        raise ScenarioError(f"[[plots]] #{i}: give 'signals' or 'panels', not both", file=file, variable="panels")
    signals = [s for p in panels for s in p.signals] if panels else _str_list(t.get("signals"),
                                                                             f"[[plots]] #{i} signals", file)
    return PlotSpec(t["file"], signals, str(t.get("title", "")), str(t.get("ylabel", "")), panels)


def _parse_event(i: int, t: Any, file: str) -> EventSpec:
    t = _table(t, f"[[events]] #{i}", file)
    _check_keys(t, _EVENT_KEYS, f"[[events]] #{i}", file)
    for key in _EVENT_KEYS:
        if key not in t:
            raise ScenarioError(f"[[events]] #{i} needs '{key}'", file=file, variable=key)
    if not isinstance(t["variable"], str) or "." not in t["variable"]:
        raise ScenarioError(f"[[events]] #{i}: variable must be 'component.variable'", file=file,
                            variable=str(t["variable"]))
    return EventSpec(_number(t["time"], f"[[events]] #{i} time", file), t["variable"], t["value"])


def parse_scenario(data: Mapping[str, Any], path: Path | None = None) -> Scenario:
    """Build a :class:`Scenario` from an already parsed TOML mapping (no variant applied).

    Parameters
    ----------
    data : mapping
        The TOML document.
    path : pathlib.Path, optional
        File it came from; relative FMU paths are resolved against its folder (else the cwd).
    """
    file = str(path) if path is not None else "<scenario>"
    base = path.parent if path is not None else Path.cwd()
    _check_keys(data, _TOP_KEYS, "the top level", file)
    if "fleet" in data:
        from .fleet import expand_fleet

        data = expand_fleet(data, file)
    if "simulation" not in data:
        raise ScenarioError("missing [simulation] table", file=file, variable="simulation")
    sim = _parse_simulation(data["simulation"], file)
    comps_t = _table(data.get("components", {}), "[components]", file)
    if not comps_t:
        raise ScenarioError("no [components.NAME] tables", file=file, variable="components")
    components = {n: _parse_component(n, t, base, file) for n, t in comps_t.items()}
    for n in components:
        if not n.isidentifier():
            raise ScenarioError("component names must be identifiers (letters, digits, _)", file=file,
                                component=n)
    conns = []
    raw_conns = data.get("connections", [])
    if not isinstance(raw_conns, list):
        raise ScenarioError("connections must be an array of tables [[connections]]", file=file)
    for i, c in enumerate(raw_conns, start=1):
        c = _table(c, f"[[connections]] #{i}", file)
        _check_keys(c, _CONN_KEYS, f"[[connections]] #{i}", file)
        for key in _CONN_KEYS:
            if key not in c:
                raise ScenarioError(f"[[connections]] #{i} needs '{key}'", file=file, variable=key)
        conns.append(ConnectionSpec(_str_list(c["from"], f"[[connections]] #{i} from", file),
                                    _str_list(c["to"], f"[[connections]] #{i} to", file), i))
    recording = None
    if "recording" in data:
        r = _table(data["recording"], "[recording]", file)
        _check_keys(r, _REC_KEYS, "[recording]", file)
        if "signals" in r:
            recording = _str_list(r["signals"], "recording.signals", file)
    metrics = [_parse_metric(i, t, file) for i, t in enumerate(data.get("metrics", []), start=1)]
    names = [m.name for m in metrics]
    for n in names:
        if names.count(n) > 1:
            raise ScenarioError(f"metric name '{n}' is used twice", file=file, variable=n)
    plots = [_parse_plot(i, t, file) for i, t in enumerate(data.get("plots", []), start=1)]
    events = [_parse_event(i, t, file) for i, t in enumerate(data.get("events", []), start=1)]
    variants = _table(data.get("variants", {}), "[variants]", file)
    for vname, v in variants.items():
        v = _table(v, f"[variants.{vname}]", file)
        _check_keys(v, _VARIANT_KEYS, f"[variants.{vname}]", file)
    name = data.get("name", path.stem if path is not None else "scenario")
    return Scenario(path=path, name=str(name), simulation=sim, components=components, connections=conns,
                    recording=recording, metrics=metrics, plots=plots, events=events,
                    description=str(data.get("description", "")), variants=dict(variants))


# --------------------------------------------------------------------------- variants and overrides

def _set_start(sc: Scenario, comp: str, var: str, value: Any, where: str) -> None:
    if comp not in sc.components:
        raise ScenarioError(f"{where}: unknown component '{comp}'", file=sc.file, component=comp,
                            variable=var, suggestions=suggest(comp, sc.components))
    sc.components[comp].start_values[var] = value


def _replace(sc: Scenario, comp: str, spec: Any, base: Path, where: str) -> None:
    if comp not in sc.components:
        raise ScenarioError(f"{where}: cannot replace unknown component '{comp}'", file=sc.file,
                            component=comp, suggestions=suggest(comp, sc.components))
    start: dict[str, Any] = {}
    if isinstance(spec, dict):
        _check_keys(spec, _REPLACE_KEYS, where, sc.file, comp)
        if "fmu" not in spec:
            raise ScenarioError(f"{where}: replacement needs 'fmu'", file=sc.file, component=comp)
        start = dict(_table(spec.get("start_values", {}), "start_values", sc.file, comp))
        spec = spec["fmu"]
    old = sc.components[comp]
    new_path = _resolve_path(spec, base, sc.file, comp)
    if not new_path.is_file():
        raise ScenarioError(f"{where}: replacement FMU not found: {new_path}", file=sc.file, component=comp,
                            variable="fmu")
    sc.components[comp] = ComponentSpec(name=comp, fmu=new_path, step_multiple=old.step_multiple,
                                        start_values=start, direct_feedthrough=None,
                                        description=old.description, replaced_from=old.fmu)


def apply_variant(sc: Scenario, variant: str) -> Scenario:
    """Return a copy of ``sc`` with the named variant applied."""
    if variant not in sc.variants:
        raise ScenarioError(f"unknown variant '{variant}' (defined: {', '.join(sc.variants) or 'none'})",
                            file=sc.file, variable=variant, suggestions=suggest(variant, sc.variants))
    out = copy.deepcopy(sc)
    v = sc.variants[variant]
    base = sc.path.parent if sc.path is not None else Path.cwd()
    where = f"[variants.{variant}]"
    if "simulation" in v:
        out.simulation = _parse_simulation(v["simulation"], sc.file, out.simulation)
    for comp, spec in _table(v.get("replace", {}), f"{where}.replace", sc.file).items():
        _replace(out, comp, spec, base, f"{where}.replace")
    for comp, values in _table(v.get("start_values", {}), f"{where}.start_values", sc.file).items():
        for var, value in _table(values, f"{where}.start_values.{comp}", sc.file, comp).items():
            _set_start(out, comp, var, value, f"{where}.start_values")
    out.variant = variant
    out.name = f"{sc.name}:{variant}"
    return out


def apply_overrides(
    sc: Scenario,
    *,
    set_values: Mapping[str, Any] | None = None,
    replace: Mapping[str, str | Path] | None = None,
    step: float | None = None,
    stop: float | None = None,
    start: float | None = None,
    algorithm: str | None = None,
    seed: int | None = None,
) -> Scenario:
    """Return a copy of ``sc`` with command-line style overrides applied.

    Parameters
    ----------
    set_values : mapping, optional
        ``"component.variable"`` to start value.
    replace : mapping, optional
        Component name to replacement FMU path (relative to the current directory).
    step, stop, start : float, optional
        Base communication step and stop/start time, s.
    algorithm : str, optional
        ``"gauss-seidel"`` or ``"jacobi"``.
    seed : int, optional
        Seed (manifest and ``seed_to`` parameters).
    """
    out = copy.deepcopy(sc)
    record: dict[str, Any] = {}
    for comp, path in (replace or {}).items():
        _replace(out, comp, str(path), Path.cwd(), "--replace")
        record.setdefault("replace", {})[comp] = str(Path(path).resolve())
    for key, value in (set_values or {}).items():
        comp, _, var = key.partition(".")
        if not var:
            raise ScenarioError(f"--set expects component.variable=value, got '{key}'", file=sc.file,
                                variable=key)
        _set_start(out, comp, var, value, "--set")
        record.setdefault("set", {})[key] = value
    sim = out.simulation
    if step is not None:
        sim.step = float(step)
        record["step"] = sim.step
    if stop is not None:
        sim.stop = float(stop)
        record["stop"] = sim.stop
    if start is not None:
        sim.start = float(start)
        record["start"] = sim.start
    if algorithm is not None:
        sim.algorithm = normalize_algorithm(algorithm, sc.file)
        record["algorithm"] = sim.algorithm
    if seed is not None:
        sim.seed = int(seed)
        record["seed"] = sim.seed
    _check_simulation(sim, sc.file)
    out.overrides = {**sc.overrides, **record}
    return out


def load_scenario(
    path: str | Path,
    variant: str | None = None,
    *,
    set_values: Mapping[str, Any] | None = None,
    replace: Mapping[str, str | Path] | None = None,
    step: float | None = None,
    stop: float | None = None,
    algorithm: str | None = None,
    seed: int | None = None,
) -> Scenario:
    """Read a scenario TOML file, apply a variant and overrides, check its keys and times.

    Parameters
    ----------
    path : str or pathlib.Path
        Scenario file.
    variant : str, optional
        Name of a ``[variants.NAME]`` table to apply.
    set_values, replace, step, stop, algorithm, seed
        Overrides applied after the variant; see :func:`apply_overrides`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unreadable file, TOML syntax error, unknown key, bad value, unknown variant or component.
    """
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise ScenarioError("scenario file not found", file=str(p))
    raw = p.read_bytes()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"not valid TOML: {exc}", file=str(p)) from exc
    sc = parse_scenario(data, p)
    sc.sha256 = hashlib.sha256(raw).hexdigest()
    if variant is not None:
        sc = apply_variant(sc, variant)
    return apply_overrides(sc, set_values=set_values, replace=replace, step=step, stop=stop,
                           algorithm=algorithm, seed=seed)
