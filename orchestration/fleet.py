"""Fleets: N copies of a group of components generated from a template in one scenario.

A scenario with a ``[fleet]`` table is expanded before it is parsed::

    [fleet]
    count = 4
    template = ["plant", "disturbance", "observer", "controller", "reference"]

    [fleet.start_values]                 # one value per vehicle
    "reference.target[1]" = [1.0, 2.0, 3.0, 4.0]
    "disturbance.seed" = [11, 12, 13, 14]

Every template component ``c`` becomes ``c_1 ... c_N`` (same FMU, same start values, plus the
vehicle's own ones). A connection, recorded signal, metric, plot, event, ``seed_to`` entry or
variant entry that names a template component is repeated once per vehicle with the names
rewritten; one that names none is kept as it is (shared components, e.g. a common current).
Metrics and plots of vehicle i get the suffix ``_i``, and so does the ``worker`` group of a template
component (``worker = "vehicle"``: each vehicle's components share the process ``vehicle_i``). A
component of the file named like a generated one (``plant_1`` beside a template ``plant``) is
refused, never dropped.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping, Sequence
from typing import Any

from .errors import ScenarioError, suggest
from .names import split_known

__all__ = ["MAX_GENERATED", "expand_fleet"]

MAX_GENERATED = 10_000
"""Components a fleet may generate (count x template): ``count = 100000000`` took 1.9 GB and minutes before any
check (a typo's extra zeros); every generated component is an FMU instance, with its files and its memory."""

_FLEET_KEYS = ("count", "template", "start_values")


def _pattern(names: Sequence[str]) -> re.Pattern[str]:
    # a component name at the start of a 'comp.var' reference, bare or quoted ("DP Controller".x), not
    # inside another identifier or another quoted name; the longest first (Vessel.Thruster before Vessel)
    alternatives = "|".join(sorted((re.escape(n) for n in names), key=len, reverse=True))
    return re.compile(rf"""(?<![\w.'"])(?P<q>["']?)(?P<name>{alternatives})(?P=q)(?=\.)""")


def _mentions(text: Any, pat: re.Pattern[str]) -> bool:
    if isinstance(text, str):
        return bool(pat.search(text))
    if isinstance(text, Sequence):
        return any(_mentions(t, pat) for t in text)
    return False


def _rename(value: Any, pat: re.Pattern[str], i: int) -> Any:
    """Rewrite every template reference in strings (recursively in lists and tables) for vehicle i."""
    if isinstance(value, str):
        return pat.sub(lambda m: f"{m['q']}{m['name']}_{i}{m['q']}", value)
    if isinstance(value, list):
        return [_rename(v, pat, i) for v in value]
    if isinstance(value, dict):
        return {k: _rename(v, pat, i) for k, v in value.items()}
    return value


def _per_vehicle_list(items: list[Any], pat: re.Pattern[str], count: int, suffix_key: str | None = None) -> list[Any]:
    out: list[Any] = []
    for item in items:
        if not _mentions(list(item.values()) if isinstance(item, dict) else item, pat):
            out.append(item)
            continue
        for i in range(1, count + 1):
            new = _rename(copy.deepcopy(item), pat, i)
            if suffix_key and isinstance(new, dict) and suffix_key in new:
                stem, dot, ext = str(new[suffix_key]).rpartition(".")
                new[suffix_key] = f"{stem}_{i}.{ext}" if dot and suffix_key == "file" else f"{new[suffix_key]}_{i}"
            out.append(new)
    return out


def _split_table_by_component(table: Mapping[str, Any], template: Sequence[str], count: int) -> dict[str, Any]:
    """{comp: value} with template comps repeated as comp_1..comp_N."""
    out: dict[str, Any] = {}
    for comp, value in table.items():
        if comp in template:
            for i in range(1, count + 1):
                out[f"{comp}_{i}"] = copy.deepcopy(value)
        else:
            out[comp] = value
    return out


def _expand_components(components: Mapping[str, Any], template: Sequence[str], count: int, file: str
                       ) -> dict[str, Any]:
    """[components] with each template component ``c`` replaced by ``c_1 ... c_N``.

    A component of the file whose name is one the fleet generates (``plant_1`` beside a template
    ``plant``) is refused: one of the two would silently replace the other.
    """
    generated = {f"{name}_{i}": (name, i) for name in template for i in range(1, count + 1)}
    for name in components:
        if name not in template and name in generated:
            source, i = generated[name]
            raise ScenarioError(
                f"[components]: '{name}' is also the name [fleet] generates for vehicle {i} of template component "
                f"'{source}'; rename the component (or leave '{source}' out of the template)", file=file,
                component=name)
    out: dict[str, Any] = {}
    for name, table in components.items():
        if name not in template:
            out[name] = copy.deepcopy(table)
            continue
        for i in range(1, count + 1):
            out[f"{name}_{i}"] = new = copy.deepcopy(table)
            if isinstance(new, dict) and isinstance(new.get("worker"), str):
                new["worker"] = f"{new['worker']}_{i}"  # one worker process per vehicle
    return out


def expand_fleet(data: Mapping[str, Any], file: str = "<scenario>") -> dict[str, Any]:
    """Return the scenario table with its ``[fleet]`` expanded (a copy; ``data`` is unchanged)."""
    if "fleet" not in data:
        return dict(data)
    fleet = data["fleet"]
    if not isinstance(fleet, Mapping):
        raise ScenarioError("[fleet] must be a table", file=file, variable="fleet")
    for key in fleet:
        if key not in _FLEET_KEYS:
            raise ScenarioError(f"[fleet]: unknown key '{key}'", file=file, variable=key,
                                suggestions=suggest(key, _FLEET_KEYS))
    count = fleet.get("count")
    if not (isinstance(count, int) and not isinstance(count, bool) and count >= 1):
        raise ScenarioError(f"[fleet]: 'count' must be an integer >= 1, got {count!r}", file=file, variable="count")
    components = data.get("components", {})
    template = list(fleet.get("template", []))
    if not template:
        raise ScenarioError("[fleet]: 'template' must list the components of one vehicle", file=file,
                            variable="template")
    for comp in template:
        if comp not in components:
            raise ScenarioError(f"[fleet]: template component '{comp}' is not in [components]", file=file,
                                component=comp, suggestions=suggest(comp, components))
    if count * len(template) > MAX_GENERATED:
        raise ScenarioError(f"[fleet]: 'count' = {count} vehicles of {len(template)} components would make "
                            f"{count * len(template)} components; at most {MAX_GENERATED} (a count of at most "
                            f"{MAX_GENERATED // len(template)})", file=file, variable="count")
    pat = _pattern(template)
    out = {k: copy.deepcopy(v) for k, v in data.items() if k != "fleet"}

    new_components = _expand_components(components, template, count, file)
    for key, values in fleet.get("start_values", {}).items():
        comp, var = split_known(key, template) or ("", key)
        if comp not in template:
            raise ScenarioError(f"[fleet.start_values]: '{key}' must be 'template_component.variable'", file=file,
                                component=comp or None, variable=var, suggestions=suggest(comp or key, template))
        if not isinstance(values, list) or len(values) != count:
            raise ScenarioError(f"[fleet.start_values]: '{key}' needs a list of {count} values (one per vehicle)",
                                file=file, component=comp, variable=var)
        for i, value in enumerate(values, start=1):
            table = new_components[f"{comp}_{i}"]
            table.setdefault("start_values", {})[var] = value
    out["components"] = new_components

    out["connections"] = _per_vehicle_list(list(data.get("connections", [])), pat, count)
    if "recording" in data and "signals" in data["recording"]:
        out["recording"] = dict(data["recording"])
        out["recording"]["signals"] = _per_vehicle_list(list(data["recording"]["signals"]), pat, count)
    out["metrics"] = _per_vehicle_list(list(data.get("metrics", [])), pat, count, suffix_key="name")
    out["plots"] = _per_vehicle_list(list(data.get("plots", [])), pat, count, suffix_key="file")
    out["events"] = _per_vehicle_list(list(data.get("events", [])), pat, count)
    sim = dict(data.get("simulation", {}))
    if "seed_to" in sim:
        sim["seed_to"] = _per_vehicle_list(list(sim["seed_to"]), pat, count)
        out["simulation"] = sim
    variants = {}
    for vname, variant in data.get("variants", {}).items():
        v = copy.deepcopy(variant)
        for key in ("start_values", "replace"):
            if key in v:
                v[key] = _split_table_by_component(v[key], template, count)
        variants[vname] = v
    if variants:
        out["variants"] = variants
    return out
