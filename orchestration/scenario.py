"""Scenario files (TOML) to plain dataclasses, with variants and command-line overrides.

This module only reads and checks the *file*: keys, types, and the references between its
own sections. It opens no FMU; resolving names against FMU interfaces is done by
:mod:`orchestration.system`. Paths are resolved relative to the scenario file.

Format (all tables optional except ``[simulation]`` and ``[components.*]``)::

    extends = "s1_setpoint.toml"     # optional: start from another scenario file (see below)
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
    delay_inputs = ["plant.u"]       # Gauss-Seidel: connections into these inputs carry the previous step

    [components.plant]
    fmu = "../fmus/build/UUVPlant.fmu"      # relative to this file
    step_multiple = 1                        # integer: the component steps every k base steps
    start_values = { m = 1.12, "x0[3]" = 0.0, "omega0[1:4]" = [1, 2, 3, 4] }
    direct_feedthrough = false               # optional: assert no output depends on an input

    [[connections]]
    from = "controller.omega[1:4]"           # or a list of names: ["plant.x", "plant.y"]
    to = "plant.omega[1:4]"
    delay = true                             # optional: previous step's value under Gauss-Seidel too
    factor = 1.0                             # optional (Real): the input receives factor * output + offset
    offset = 0.0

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

``extends = "base.toml"`` (relative to the file) reads the base file first (itself possibly
extending another) and merges this file into it: tables are merged key by key at every depth
(so ``[components.plant] start_values = { hydro = true }`` adds one start value); a
``[[metrics]]`` entry with the name of an inherited metric, a ``[[plots]]`` entry with the
file of an inherited plot, or a ``[[connections]]`` entry with the ``to`` of an inherited
connection (the same text: it feeds the same inputs), replaces it in place; other entries are
appended, and so are ``[[events]]``; any other value replaces the inherited one. Variants
are not inherited: they describe the comparisons of one file. Relative FMU paths stay
relative to the file that wrote them. ``extends = { file = "base.toml", sections = ["simulation",
"components", "connections"] }`` takes only the listed sections from the base.

:func:`scenario_table` is the inverse of :func:`parse_scenario`: the table (TOML document) of a
scenario, which :func:`scenario_toml` writes as TOML text.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

from .checks import check_times, is_positive_number
from .errors import (
    ScenarioError,
    hidden_characters,
    not_a_regular_file,
    not_an_fmu_file,
    printable,
    suggest,
    unusable_path,
)
from .names import split_name, split_text
from .outdir import check_file_name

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
    "load_any",
    "load_scenario",
    "normalize_algorithm",
    "parse_assignment",
    "parse_scenario",
    "read_scenario_table",
    "scenario_table",
    "scenario_toml",
    "step_count",
    "whole_steps",
]

ALGORITHMS = ("gauss-seidel", "jacobi")
METRIC_KINDS = ("rms", "max", "min", "mean", "final", "integral")

_TOP_KEYS = ("extends", "name", "description", "simulation", "components", "connections", "recording",
             "metrics", "plots", "events", "variants", "fleet")
_SIM_KEYS = ("start", "stop", "step", "algorithm", "seed", "seed_to", "check_finite", "call_timeout",
             "delay_inputs")
_COMP_KEYS = ("fmu", "step_multiple", "start_values", "direct_feedthrough", "description", "isolation",
              "call_timeout", "worker")
ISOLATION_MODES = ("none", "process")
"""A component's ``isolation``: hosted in the master's process, or in a worker process (its own, or its
``worker`` group's)."""
WORKER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
"""A worker group's name (it names the group's temporary folder)."""
WORKER_NAME_RULE = "a name of letters, digits, '_', '.' or '-'"
""":data:`WORKER_NAME` in words, for error messages."""
_CONN_KEYS = ("from", "to", "delay", "factor", "offset")
_CONN_REQUIRED = ("from", "to")
_REC_KEYS = ("signals",)
_METRIC_KEYS = ("name", "kind", "expr", "window", "description")
_PLOT_KEYS = ("file", "signals", "title", "ylabel", "panels", "labels")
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
    delay_inputs : list of str
        ``component.input`` names (ranges allowed): the connections into them carry the previous
        step's value under Gauss-Seidel, and are never part of an algebraic loop.
    call_timeout : float or None
        Time limit of each FMI call of the isolated components without their own, s (None: none).
    """

    start: float = 0.0
    stop: float = 1.0
    step: float = 0.01
    algorithm: str = "gauss-seidel"
    seed: int | None = None
    seed_to: list[str] = field(default_factory=list)
    check_finite: bool = True
    delay_inputs: list[str] = field(default_factory=list)
    call_timeout: float | None = None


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
    isolation : str
        ``"none"`` (in the master's process) or ``"process"`` (a worker process, see
        :mod:`orchestration.isolation`).
    call_timeout : float or None
        Time limit of each of its FMI calls when isolated, s (None: the simulation's).
    worker : str or None
        Worker group (``isolation = "process"``): the components of one group share a worker process,
        where their FMUs step one after the other (under Jacobi, in parallel with the master's). None:
        a process of its own.
    """

    name: str
    fmu: Path
    step_multiple: int = 1
    start_values: dict[str, Any] = field(default_factory=dict)
    direct_feedthrough: bool | None = None
    description: str = ""
    replaced_from: Path | None = None
    isolation: str = "none"
    call_timeout: float | None = None
    worker: str | None = None


@dataclass
class ConnectionSpec:
    """A connection as written: lists of ``component.variable`` expressions.

    ``index`` is the position of the ``[[connections]]`` entry (1-based), used in messages;
    ``delay`` makes it carry the previous step's value under Gauss-Seidel too; each input receives
    ``factor * output + offset`` (a linear transformation, Real variables only).
    """

    src: list[str]
    dst: list[str]
    index: int
    delay: bool = False
    factor: float = 1.0
    offset: float = 0.0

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
    set_by : dict
        (component, variable key) -> what set that start value after the file (``--set``,
        ``[variants.v].start_values``), named in its messages.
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
    set_by: dict[tuple[str, str], str] = field(default_factory=dict)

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
        raise ScenarioError(f"{where} must be a number, got {value!r}"[:300], file=file)
    try:
        return float(value)
    except OverflowError as exc:  # an integer of hundreds of digits (an internal error before)
        raise ScenarioError(f"{where} must be a number a float can hold (|x| < 1.8e308), got an integer of "
                            f"{len(str(abs(value)))} digits", file=file) from exc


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
    try:
        return (p if p.is_absolute() else (base / p)).resolve()
    except (OSError, RuntimeError) as exc:  # a name too long, a loop of symbolic links
        _refuse_unusable(exc, None, file, component)
        raise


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
        value = loads_toml(f"v = {raw}")["v"]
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
        isolation=_isolation(t.get("isolation", "process" if "worker" in t else "none"), file, name),
        call_timeout=_call_timeout(t.get("call_timeout"), f"components.{name}.call_timeout", file, name),
        worker=_worker(t, file, name),
    )


def _worker(t: Mapping[str, Any], file: str, component: str) -> str | None:
    """A component's worker group (``worker``; it implies ``isolation = "process"``), or None."""
    if "worker" not in t:
        return None
    value = t["worker"]
    if not isinstance(value, str) or not WORKER_NAME.fullmatch(value):
        raise ScenarioError(f"worker must be {WORKER_NAME_RULE} (a worker group), got {value!r}", file=file,
                            component=component, variable="worker")
    if t.get("isolation", "process") != "process":
        raise ScenarioError(f"worker = {value!r} hosts the component in a worker process: it needs isolation = "
                            f"'process' (or no isolation key), got {t['isolation']!r}", file=file,
                            component=component, variable="isolation", suggestions=["process"])
    return value


def _isolation(value: Any, file: str, component: str) -> str:
    if value not in ISOLATION_MODES:
        raise ScenarioError(f"isolation must be one of {', '.join(map(repr, ISOLATION_MODES))}, got {value!r}",
                            file=file, component=component, variable="isolation",
                            suggestions=suggest(str(value), ISOLATION_MODES))
    return str(value)


def _call_timeout(value: Any, where: str, file: str, component: str | None = None) -> float | None:
    if value is None:
        return None
    if not is_positive_number(value):
        raise ScenarioError(f"{where} must be a positive number of seconds, got {value!r}", file=file,
                            component=component, variable="call_timeout")
    return float(value)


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
    if "delay_inputs" in t:
        sim.delay_inputs = _str_list(t["delay_inputs"], "simulation.delay_inputs", file) if t["delay_inputs"] else []
    if "call_timeout" in t:
        sim.call_timeout = _call_timeout(t["call_timeout"], "simulation.call_timeout", file)
    return sim


def whole_steps(span: float, step: float) -> int | None:
    """``span / step`` when it is a whole number of at least 1 (up to 1e-9 relative, the rounding of
    decimal inputs), else None: the one "whole number of steps" rule (time grid, step hints)."""
    n = span / step
    if not math.isfinite(n):  # a step of 5e-324 s: more steps than doubles can count
        return None
    return round(n) if abs(n - round(n)) <= 1e-9 * max(1.0, n) and round(n) >= 1 else None


def step_count(start: float, stop: float, step: float, file: str = "<scenario>") -> int:
    """Number of base steps ``N`` with ``start + N step = stop``: the one check of the time grid.

    ``(stop - start) / step`` must be a whole number (up to 1e-9 relative, the rounding of
    decimal inputs) of at least 1.

    Raises
    ------
    ScenarioError
        (also a ``ValueError``) a step that is not positive, a stop time not after the start
        time, or a span that is not a whole number of steps.
    """
    check_times(start, stop, step, file)
    if not step > 0:
        raise ScenarioError(f"simulation.step must be > 0, got {step}", file=file, variable="step")
    if not stop > start:
        raise ScenarioError(f"simulation.stop ({stop}) must be greater than start ({start})",
                            file=file, variable="stop")
    n = whole_steps(stop - start, step)
    if n is None:
        raise ScenarioError(
            f"(stop - start) = {stop - start:g} s is not a whole number of steps of {step:g} s "
            f"({(stop - start) / step:.6g} steps)", file=file, variable="stop")
    return n


def _check_simulation(sim: SimulationSpec, file: str) -> None:
    step_count(sim.start, sim.stop, sim.step, file)


def _parse_metric(i: int, t: Any, file: str) -> MetricSpec:
    t = _table(t, f"[[metrics]] #{i}", file)
    _check_keys(t, _METRIC_KEYS, f"[[metrics]] #{i}", file)
    for key in ("name", "kind", "expr"):
        if key not in t or not isinstance(t[key], str) or not t[key]:
            raise ScenarioError(f"[[metrics]] #{i} needs a string '{key}'", file=file, variable=key)
    if (hidden := hidden_characters(t["name"])) is not None:
        raise ScenarioError(f"[[metrics]] #{i}: the name '{printable(t['name'])}' holds invisible or control "
                            f"characters ({hidden})", file=file, variable="name")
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
    return MetricSpec(t["name"], kind, t["expr"], window, _text(t, "description", f"metric '{t['name']}'", file))


def _text(table: Mapping[str, Any], key: str, where: str, file: str, default: str = "") -> str:
    """A text entry (a name, a description, a title): a string, or refused in one line (``name = 5`` is not a
    name, ``title = { a = 1 }`` not a title)."""
    value = table.get(key, default)
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: {key} must be a string, got {type(value).__name__} {value!r}"[:200], file=file,
                            variable=key)
    return value


def _check_distinct_files(plots: list[PlotSpec], file: str) -> None:
    """Refuse two ``[[plots]]`` writing one file (the second would overwrite the first); names compared as the
    output folder's file system would: ``a.png`` and ``./a.png`` are one file."""
    seen: dict[str, int] = {}
    for i, pl in enumerate(plots, start=1):
        key = PurePath(pl.file).as_posix()
        if key in seen:
            raise ScenarioError(f"[[plots]] #{i} writes '{pl.file}', as [[plots]] #{seen[key]} does; give each figure "
                                "a file of its own", file=file, variable="file")
        seen[key] = i


MAX_PLOTS, MAX_PANELS = 1000, 40
"""Figures of a scenario, panels of a figure: 300 panels took 36 s and 490 MB to draw (2000 did not end), after
the run; a figure of 40 panels is already unreadable."""


def _drawable(text: str, where: str, key: str, file: str) -> str:
    """``text`` (a title, a label), refused here when matplotlib could not draw it (bad mathtext): it was found
    only after the run, when the figure was drawn."""
    if "$" in text:
        from .plots import mathtext_error

        why = mathtext_error(text)
        if why is not None:
            raise ScenarioError(f"{where}: {key} {text!r} is not valid mathtext ({why}); write a literal dollar as "
                                "\\$", file=file, variable=key)
    return text


def _parse_panel(pt: Any, where: str, file: str) -> PanelSpec:
    pt = _table(pt, where, file)
    _check_keys(pt, _PANEL_KEYS, where, file)
    signals = _str_list(pt.get("signals"), f"{where} signals", file)
    labels = _str_list(pt["labels"], f"{where} labels", file) if "labels" in pt else []
    if labels and len(labels) != len(signals):
        raise ScenarioError(f"{where}: 'labels' needs one label per signal ({len(signals)})", file=file,
                            variable="labels")
    return PanelSpec(signals, _drawable(_text(pt, "ylabel", where, file), where, "ylabel", file),
                     _drawable(_text(pt, "title", where, file), where, "title", file),
                     [_drawable(label, where, "labels", file) for label in labels])


def _parse_plot(i: int, t: Any, file: str) -> PlotSpec:
    where = f"[[plots]] #{i}"
    t = _table(t, where, file)
    _check_keys(t, _PLOT_KEYS, where, file)
    if not isinstance(t.get("file"), str) or not t["file"].lower().endswith(".png"):
        raise ScenarioError(f"[[plots]] #{i} needs file = \"name.png\"", file=file, variable="file")
    check_file_name(t["file"], what="plot file", file=file)  # written inside the output folder only
    if not PurePath(t["file"]).name[:-4].strip(" ."):
        raise ScenarioError(f"{where}: file name {t['file']!r} has no name before its suffix", file=file,
                            variable="file")
    raw_panels = t.get("panels", [])
    if isinstance(raw_panels, list) and len(raw_panels) > MAX_PANELS:
        raise ScenarioError(f"{where}: {len(raw_panels)} panels; a figure has at most {MAX_PANELS} (give it several "
                            "figures)", file=file, variable="panels")
    panels = [_parse_panel(pt, f"{where} panel {j}", file) for j, pt in enumerate(raw_panels, start=1)]
    if panels and ("signals" in t or "labels" in t):
        raise ScenarioError(f"{where}: give 'signals' (and 'labels') or 'panels', not both", file=file,
                            variable="panels")
    title, ylabel = (_drawable(_text(t, key, where, file), where, key, file) for key in ("title", "ylabel"))
    if not panels and "labels" in t:  # one axis with named lines: a figure of one panel, titled as a figure
        panels = [_parse_panel({k: t[k] for k in ("signals", "labels") if k in t} | {"ylabel": ylabel},
                               where, file)]
        ylabel = ""
    signals = [s for p in panels for s in p.signals] if panels else _str_list(t.get("signals"),
                                                                             f"{where} signals", file)
    return PlotSpec(t["file"], signals, title, ylabel, panels)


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


def _check_component_name(name: str, file: str) -> None:
    """Any name SSP allows; written in quotes in ``component.variable`` when not an identifier."""
    if not name.strip() or name != name.strip():
        raise ScenarioError("a component name must not be empty or start or end with a space", file=file,
                            component=repr(name))
    if (hidden := hidden_characters(name)) is not None:
        raise ScenarioError(f"a component name must not hold invisible or control characters ({hidden}): it is "
                            "printed in results' headers and in messages", file=file, component=printable(name))
    if '"' in name and "'" in name:
        raise ScenarioError("a component name cannot hold both quote characters (it could not be quoted in "
                            "'component.variable' names)", file=file, component=name)


def _finite(value: Any, where: str, file: str) -> float:
    x = _number(value, where, file)
    if not math.isfinite(x):
        raise ScenarioError(f"{where} must be finite, got {value!r}", file=file)
    return x


def _parse_connections(raw: Any, file: str) -> list[ConnectionSpec]:
    if not isinstance(raw, list):
        raise ScenarioError("connections must be an array of tables [[connections]]", file=file)
    conns = []
    for i, c in enumerate(raw, start=1):
        c = _table(c, f"[[connections]] #{i}", file)
        _check_keys(c, _CONN_KEYS, f"[[connections]] #{i}", file)
        for key in _CONN_REQUIRED:
            if key not in c:
                raise ScenarioError(f"[[connections]] #{i} needs '{key}'", file=file, variable=key)
        if not isinstance(c.get("delay", False), bool):
            raise ScenarioError(f"[[connections]] #{i}: delay must be true or false", file=file, variable="delay")
        conns.append(ConnectionSpec(_str_list(c["from"], f"[[connections]] #{i} from", file),
                                    _str_list(c["to"], f"[[connections]] #{i} to", file), i,
                                    bool(c.get("delay", False)),
                                    _finite(c.get("factor", 1.0), f"[[connections]] #{i} factor", file),
                                    _finite(c.get("offset", 0.0), f"[[connections]] #{i} offset", file)))
    return conns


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
    if "extends" in data:
        data, _ = _resolve_extends(dict(data), base, file, (path,) if path is not None else ())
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
        _check_component_name(n, file)
    conns = _parse_connections(data.get("connections", []), file)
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
    if isinstance(data.get("plots"), list) and len(data["plots"]) > MAX_PLOTS:
        raise ScenarioError(f"{len(data['plots'])} [[plots]]; a scenario draws at most {MAX_PLOTS} figures",
                            file=file, variable="plots")
    plots = [_parse_plot(i, t, file) for i, t in enumerate(data.get("plots", []), start=1)]
    _check_distinct_files(plots, file)
    events = [_parse_event(i, t, file) for i, t in enumerate(data.get("events", []), start=1)]
    variants = _table(data.get("variants", {}), "[variants]", file)
    for vname, v in variants.items():
        v = _table(v, f"[variants.{vname}]", file)
        _check_keys(v, _VARIANT_KEYS, f"[variants.{vname}]", file)
    name = _text(data, "name", "the scenario", file, path.stem if path is not None else "scenario")
    return Scenario(path=path, name=name, simulation=sim, components=components, connections=conns,
                    recording=recording, metrics=metrics, plots=plots, events=events,
                    description=_text(data, "description", "the scenario", file), variants=dict(variants))


# --------------------------------------------------------------------------- variants and overrides

def _set_start(sc: Scenario, comp: str, var: str, value: Any, where: str) -> None:
    if comp not in sc.components:
        raise ScenarioError(f"{where}: unknown component '{comp}'", file=sc.file, component=comp,
                            variable=var, suggestions=suggest(comp, sc.components))
    sc.components[comp].start_values[var] = value
    sc.set_by[(comp, var)] = where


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
    new_path, there = _looked_up(_resolve_path(spec, base, sc.file, comp), where, sc.file, comp)
    if not there:
        why = (f"replacement FMU not found: {new_path}" if not (new_path.exists() or new_path.is_symlink())
               else f"replacement FMU {new_path}: {not_an_fmu_file(new_path)}")
        raise ScenarioError(f"{where}: {why}", file=sc.file, component=comp, variable="fmu")
    sc.components[comp] = ComponentSpec(name=comp, fmu=new_path, step_multiple=old.step_multiple,
                                        start_values=start, direct_feedthrough=None,
                                        description=old.description, replaced_from=old.fmu,
                                        isolation=old.isolation, call_timeout=old.call_timeout,
                                        worker=old.worker)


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


def _loop_overrides(sc: Scenario, delay_inputs: Sequence[str] | None, no_feedthrough: Sequence[str] | None
                    ) -> dict[str, Any]:
    record: dict[str, Any] = {}
    if delay_inputs:
        for name in delay_inputs:
            if split_text(name) is None:
                raise ScenarioError(f"--delay-input expects component.input, got '{name}'", file=sc.file,
                                    variable=name)
        sc.simulation.delay_inputs = [*sc.simulation.delay_inputs, *delay_inputs]
        record["delay_inputs"] = list(delay_inputs)
    for comp in no_feedthrough or ():
        if comp not in sc.components:
            raise ScenarioError(f"--no-feedthrough: unknown component '{comp}'", file=sc.file, component=comp,
                                suggestions=suggest(comp, sc.components))
        sc.components[comp].direct_feedthrough = False
        record.setdefault("no_feedthrough", []).append(comp)
    return record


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
    delay_inputs: Sequence[str] | None = None,
    no_feedthrough: Sequence[str] | None = None,
    in_place: bool = False,
) -> Scenario:
    """``sc`` with command-line style overrides applied, on a copy unless ``in_place``.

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
    delay_inputs : sequence of str, optional
        ``component.input`` names added to ``simulation.delay_inputs`` (``--delay-input``).
    no_feedthrough : sequence of str, optional
        Components whose outputs depend on no input directly (``direct_feedthrough = false``).
    in_place : bool, optional
        Apply them to ``sc`` itself and return it (a scenario no one else holds, such as
        :func:`load_scenario`'s own: a deep copy of the whole scenario costs ~2 ms of a run's start; issue 13).
    """
    out = sc if in_place else copy.deepcopy(sc)
    record: dict[str, Any] = {}
    for comp, path in (replace or {}).items():
        _replace(out, comp, str(path), Path.cwd(), "--replace")
        record.setdefault("replace", {})[comp] = str(Path(path).resolve())
    record.update(_loop_overrides(out, delay_inputs, no_feedthrough))
    for key, value in (set_values or {}).items():
        if split_text(key) is None:
            raise ScenarioError(f"--set expects component.variable=value, got '{key}'", file=out.file,
                                variable=key)
        comp, var = split_name(key, out.components, out.file, "--set")  # the longest component name, or quoted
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
        sim.algorithm = normalize_algorithm(algorithm, out.file)
        record["algorithm"] = sim.algorithm
    if seed is not None:
        sim.seed = int(seed)
        record["seed"] = sim.seed
    _check_simulation(sim, out.file)
    out.overrides = {**out.overrides, **record}
    return out


def _merge_keyed(base: list, extra: list, key: str) -> list:
    """Entries of ``extra`` replace those of ``base`` with the same ``key`` value, others are appended."""
    out = list(base)
    for entry in extra:
        k = entry.get(key) if isinstance(entry, dict) else None
        same = [i for i, b in enumerate(out) if k is not None and isinstance(b, dict) and b.get(key) == k]
        if same:
            out[same[0]] = entry
        else:
            out.append(entry)
    return out


_KEYED = {"metrics": "name", "plots": "file", "connections": "to"}
_APPENDED = ("events",)


def _merge_tables(base: dict, extra: Mapping[str, Any], depth: int = 0) -> dict:
    """``extra`` merged into a copy of ``base`` by the ``extends`` rules (module docstring)."""
    out = copy.deepcopy(base)
    for key, value in extra.items():
        if depth == 0 and key in _KEYED and isinstance(value, list):
            out[key] = _merge_keyed(out.get(key, []), value, _KEYED[key])
        elif depth == 0 and key in _APPENDED and isinstance(value, list):
            out[key] = list(out.get(key, [])) + list(value)
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge_tables(out[key], value, depth + 1)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _absolute_fmus(data: dict, base: Path) -> dict:
    """The base file's relative ``fmu`` paths made absolute (they are relative to the base file)."""
    for comp in (data.get("components") or {}).values():
        if isinstance(comp, dict) and isinstance(comp.get("fmu"), str) and not Path(comp["fmu"]).is_absolute():
            comp["fmu"] = str((base / Path(comp["fmu"]).expanduser()).resolve())
    return data


def _refuse_unusable(exc: OSError | RuntimeError, where: str | None, file: str, component: str | None) -> None:
    """Raise the :class:`ScenarioError` for a path that cannot be looked up (a name too long, a loop of symbolic
    links: :func:`~orchestration.errors.unusable_path`), naming ``where`` it was given; return for any other."""
    line = unusable_path(exc)
    if line is not None:
        raise ScenarioError(f"{where}: {line}" if where else line, file=file, component=component,
                            variable="fmu" if component else where) from exc


def _looked_up(path: Path, where: str, file: str, component: str | None = None) -> tuple[Path, bool]:
    """``path`` resolved, and whether it is a regular file; a path that cannot be looked up a
    :class:`ScenarioError` naming ``where`` in ``file`` (:func:`_refuse_unusable`)."""
    try:
        resolved = path.resolve()
        return resolved, resolved.is_file()
    except (OSError, RuntimeError) as exc:
        _refuse_unusable(exc, where, file, component)
        raise


def _not_a_file(p: Path) -> str:
    """Why ``p``, which is not a regular file, cannot be read as a scenario (it was "not found" even when there)."""
    return not_a_regular_file(p, "scenario", a_kind="a scenario",
                              folder="a folder is run as an SSP when it holds SystemStructure.ssd, or an "
                                     "OspSystemStructure.xml",
                              device=", or write it to a file first (relative FMU paths are resolved from its folder)")


def loads_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads``, with a document nested too deeply for Python's recursive parser (arrays or inline tables
    within each other, thousands deep: ``RecursionError``, an internal error before) as a ``TOMLDecodeError``."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise tomllib.TOMLDecodeError("arrays or inline tables nested too deeply") from None
    _check_integers(data)
    return data


_TOML_INT = (-(2**63), 2**64 - 1)
"""The integers a scenario may hold: those of FMI's integer types, Int64 to UInt64 (TOML itself asks for 64-bit
signed integers; ``tomllib`` reads any size)."""


def _check_integers(data: dict[str, Any]) -> None:
    """Refuse an integer beyond TOML's 64-bit range, which ``tomllib`` reads as a Python int of any size (a
    400-digit time was ``OverflowError`` where it became a float: an internal error), naming its key."""
    todo: list[tuple[str, Any]] = [("", data)]
    while todo:
        where, value = todo.pop()
        if isinstance(value, dict):
            todo.extend((f"{where}.{k}" if where else str(k), v) for k, v in value.items())
        elif isinstance(value, list):
            todo.extend((f"{where}[{i}]", v) for i, v in enumerate(value))
        elif isinstance(value, int) and not isinstance(value, bool) and not _TOML_INT[0] <= value <= _TOML_INT[1]:
            raise tomllib.TOMLDecodeError(f"the integer of {len(str(abs(value)))} digits at '{where[:200]}' is beyond "
                                          "the range of 64-bit integers (-2^63 to 2^64-1); write a float (1e30) for a "
                                          "large number")


def _read_toml(p: Path) -> tuple[dict, bytes]:
    if not p.is_file():
        raise ScenarioError(_not_a_file(p), file=str(p))
    raw = p.read_bytes()
    if raw[:4] == b"PK\x03\x04":  # a zip archive: an FMU (or an SSP without its suffix) given as a scenario
        what = "an FMU" if p.suffix.lower() == ".fmu" else "a zip archive"
        raise ScenarioError(f"{what} is not a scenario: give a scenario file (TOML) or an SSP (.ssp, .ssd, a folder); "
                            "'uuv-cosim inspect' or 'validate' describe an FMU", file=str(p))
    try:
        # a UTF-8 byte order mark (some Windows editors write one) is not TOML's, and not the user's meaning
        return loads_toml(raw.decode("utf-8").removeprefix("\ufeff")), raw
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"not valid TOML: {exc}", file=str(p)) from exc


_EXTENDS_KEYS = ("file", "sections")


_NOT_INHERITED = ("extends", "name", "variants")
"""Top-level keys of a scenario that ``extends`` never takes from its base file."""


def _extends_spec(parent: Any, file: str) -> tuple[str, list[str] | None]:
    """(base file, the sections to take from it or None for all) of an ``extends`` value."""
    if isinstance(parent, dict):
        _check_keys(parent, _EXTENDS_KEYS, "extends", file)
        sections = parent.get("sections")
        if sections is not None:
            sections = _str_list(sections, "extends.sections", file)
            inheritable = [k for k in _TOP_KEYS if k not in _NOT_INHERITED]
            for sec in sections:
                if sec not in inheritable:
                    raise ScenarioError(f"extends.sections: '{sec}' is not a section a scenario can inherit",
                                        file=file, variable=sec, suggestions=suggest(sec, inheritable))
        parent = parent.get("file")
    else:
        sections = None
    if not isinstance(parent, str) or not parent:
        raise ScenarioError(f"extends must be the path of a scenario file (or {{ file = ..., sections = [...] }}), "
                            f"got {parent!r}", file=file, variable="extends")
    return parent, sections


def _resolve_extends(data: dict, folder: Path, file: str, seen: tuple[Path, ...]) -> tuple[dict, str | None]:
    """``data`` merged into the file it ``extends`` (relative to ``folder``), and that file's SHA-256."""
    raw = data.pop("extends", None)
    if raw is None:
        return data, None
    parent, sections = _extends_spec(raw, file)
    base_path, there = _looked_up(folder / Path(parent).expanduser(), "extends", file)
    if not there:
        why = (f"scenario file '{parent}' not found" if not (base_path.exists() or base_path.is_symlink())
               else f"'{parent}' {_not_a_file(base_path)}")
        raise ScenarioError(f"extends: {why} ({base_path})", file=file, variable="extends")
    base, base_sha = read_scenario_table(base_path, seen)
    base.pop("variants", None)
    base.pop("name", None)
    if sections is not None:
        base = {k: v for k, v in base.items() if k in sections}
    return _merge_tables(_absolute_fmus(base, base_path.parent), data), base_sha


MAX_EXTENDS_DEPTH = 100
"""Files an ``extends`` chain may hold (a scenario, the file it extends, that one's, ...)."""


def read_scenario_table(path: str | Path, _seen: tuple[Path, ...] = ()) -> tuple[dict, str]:
    """The TOML document of a scenario file with its ``extends`` chain merged, and its SHA-256.

    The SHA-256 is that of the file's bytes, followed by the digest of the file it extends (if
    any), so that a change to a base file changes the digest of the scenarios that extend it.

    Raises
    ------
    ScenarioError
        Unreadable file, TOML syntax error, a missing base file, a cycle of ``extends``, a chain of more than
        :data:`MAX_EXTENDS_DEPTH` files.
    """
    p = Path(path).expanduser().resolve()
    if p in _seen:
        raise ScenarioError(f"'extends' makes a cycle: {' -> '.join(x.name for x in (*_seen, p))}", file=str(p),
                            variable="extends")
    if len(_seen) >= MAX_EXTENDS_DEPTH:  # (each level is a frame of this recursion: thousands were an internal error)
        raise ScenarioError(f"'extends' chains more than {MAX_EXTENDS_DEPTH} files, from {_seen[0]}", file=str(p),
                            variable="extends")
    data, raw = _read_toml(p)
    digest = hashlib.sha256(raw)
    data, base_sha = _resolve_extends(data, p.parent, str(p), (*_seen, p))
    if base_sha is not None:
        digest.update(base_sha.encode())
    return data, digest.hexdigest()


def _component_table(c: ComponentSpec) -> dict[str, Any]:
    t: dict[str, Any] = {"fmu": str(c.fmu)}
    if c.step_multiple != 1:
        t["step_multiple"] = c.step_multiple
    if c.start_values:
        t["start_values"] = copy.deepcopy(c.start_values)
    if c.direct_feedthrough is not None:
        t["direct_feedthrough"] = c.direct_feedthrough
    if c.description:
        t["description"] = c.description
    return t


def _plot_table(p: PlotSpec) -> dict[str, Any]:
    t: dict[str, Any] = {"file": p.file}
    if p.panels:
        t["panels"] = [{k: v for k, v in (("signals", list(q.signals)), ("ylabel", q.ylabel), ("title", q.title),
                                          ("labels", list(q.labels))) if v} for q in p.panels]
    else:
        t["signals"] = list(p.signals)
    t.update({k: v for k, v in (("title", p.title), ("ylabel", p.ylabel)) if v})
    return t


def _simulation_table(sim: SimulationSpec) -> dict[str, Any]:
    t: dict[str, Any] = {"start": sim.start, "stop": sim.stop, "step": sim.step, "algorithm": sim.algorithm,
                         "check_finite": sim.check_finite}
    if sim.seed is not None:
        t["seed"] = sim.seed
    if sim.seed_to:
        t["seed_to"] = list(sim.seed_to)
    if sim.delay_inputs:
        t["delay_inputs"] = list(sim.delay_inputs)
    return t


def scenario_table(sc: Scenario, *, variants: bool = True) -> dict[str, Any]:
    """The TOML document of a scenario: :func:`parse_scenario` of it gives back an equal scenario.

    FMU paths are absolute. The variant and overrides already applied stay applied (the table is
    the scenario as it is); ``variants`` adds the file's variant tables.
    """
    t: dict[str, Any] = {"name": sc.name}
    if sc.description:
        t["description"] = sc.description
    t["simulation"] = _simulation_table(sc.simulation)
    t["components"] = {n: _component_table(c) for n, c in sc.components.items()}
    t["connections"] = [{"from": list(c.src), "to": list(c.dst), **({"delay": True} if c.delay else {}),
                         **({"factor": c.factor} if c.factor != 1.0 else {}),
                         **({"offset": c.offset} if c.offset != 0.0 else {})} for c in sc.connections]
    if sc.recording is not None:
        t["recording"] = {"signals": list(sc.recording)}
    t["metrics"] = [{k: v for k, v in (("name", m.name), ("kind", m.kind), ("expr", m.expr),
                                       ("window", list(m.window) if m.window else None),
                                       ("description", m.description)) if v is not None and v != ""}
                    for m in sc.metrics]
    t["plots"] = [_plot_table(p) for p in sc.plots]
    t["events"] = [{"time": e.time, "variable": e.variable, "value": copy.deepcopy(e.value)} for e in sc.events]
    if variants and sc.variants:
        t["variants"] = copy.deepcopy(sc.variants)
    return {k: v for k, v in t.items() if v != []}


def scenario_toml(sc: Scenario, *, variants: bool = True) -> str:
    """:func:`scenario_table` as TOML text."""
    import tomli_w

    return tomli_w.dumps(scenario_table(sc, variants=variants))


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
    delay_inputs: Sequence[str] | None = None,
    no_feedthrough: Sequence[str] | None = None,
) -> Scenario:
    """Read a scenario TOML file, apply a variant and overrides, check its keys and times.

    Parameters
    ----------
    path : str or pathlib.Path
        Scenario file (possibly ``extends`` another).
    variant : str, optional
        Name of a ``[variants.NAME]`` table to apply.
    set_values, replace, step, stop, algorithm, seed, delay_inputs, no_feedthrough
        Overrides applied after the variant; see :func:`apply_overrides`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Unreadable file, TOML syntax error, unknown key, bad value, unknown variant or component.
    """
    given = Path(path).expanduser()
    if not given.is_file():  # named as given (/dev/stdin, not /proc/.../fd/pipe:[...])
        raise ScenarioError(_not_a_file(given), file=str(given))
    p = given.resolve()
    data, sha = read_scenario_table(p)
    sc = parse_scenario(data, p)
    sc.sha256 = sha
    if variant is not None:
        sc = apply_variant(sc, variant)
    return apply_overrides(sc, set_values=set_values, replace=replace, step=step, stop=stop, algorithm=algorithm,
                           seed=seed, delay_inputs=delay_inputs, no_feedthrough=no_feedthrough, in_place=True)


def load_any(path: str | Path, variant: str | None = None, **overrides: Any) -> Scenario:
    """A scenario TOML file, an SSP (``.ssp``/``.ssd``/folder) or an ``OspSystemStructure.xml``.

    ``overrides`` are those of :func:`load_scenario`. The SSP and OSP readers are imported only for
    such a file (a ``.toml`` run does not pay for them; issue 13).

    Raises
    ------
    ScenarioError
        As :func:`load_scenario`, :func:`~orchestration.ssp_import.import_ssp` or
        :func:`~orchestration.osp_import.import_osp`; a variant given for an SSP or OSP file.
    """
    if Path(path).suffix.lower() == ".toml" and not Path(path).is_dir():
        return load_scenario(path, variant, **overrides)
    from .osp_import import import_osp, is_osp_path
    from .ssp_import import import_ssp, is_ssp_path

    foreign = "an SSP" if is_ssp_path(path) else "an OSP system structure" if is_osp_path(path) else None
    if foreign is None:
        return load_scenario(path, variant, **overrides)
    if variant is not None:
        raise ScenarioError(f"{foreign} has no variants; export the variant instead "
                            "(uuv-cosim export-ssp SCENARIO --variant NAME)", file=str(path), variable=variant)
    return import_ssp(path, **overrides) if is_ssp_path(path) else import_osp(path, **overrides)
