"""The structure of an SSD: nested systems flattened, connections resolved to component connectors.

An ``ssd:System`` may hold components and other systems. Flattened, a component keeps its name
in the top-level system and gets its qualified name, ``Outer.Inner.Thruster``, in a nested one.
A connection may end at a nested system's connector, or at the connector of the system it is
written in (no ``startElement`` / ``endElement``); every chain

    component output -> system connector -> ... -> system connector -> component input

becomes one connection between the two component connectors. Along the chain each hop applies,
in this order:

1. a unit conversion, when the connectors at both ends of the hop have units (on their type
   element, else the FMU variable's) that differ, both are defined (``ssd:Units`` of the SSD or
   the FMUs' unit definitions) with the same SI base-unit exponents, and the connection does not
   say ``suppressUnitConversion="true"``: ``v_end = (f_start v + o_start - o_end) / f_end`` with
   each unit's ``factor`` f and ``offset`` o (SI value = f v + o);
2. its ``ssc:LinearTransformation``: ``v -> factor v + offset`` (SSP: "in addition to any unit
   conversion").

The hops compose into one affine map ``v_in = factor v_out + offset`` per resulting connection.
Units of different dimensions are refused; a chain that leads nowhere (a connector of the
top-level system, which has no outer system) is reported in a warning. Boolean, integer and
enumeration mapping transformations, signal dictionaries and parameter mappings are refused with
an error naming the element.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any
from xml.etree import ElementTree as ET

from .errors import ScenarioError, suggest
from .interface import TEXT_VALUE
from .ssp import NS

__all__ = ["Flat", "Hop", "Node", "compose", "flatten", "resolve_connections", "shown", "unit_conversion",
           "xml_child", "xml_children", "xml_local", "xml_number", "xml_value"]

Node = tuple[str, str, str]
"""``("c", component, connector)`` or ``("s", system path, connector)``; the top-level system's path is ``""``."""

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def xml_local(tag: str) -> tuple[str, str]:
    """(namespace, local name) of an element tag."""
    if tag.startswith("{"):
        uri, _, name = tag[1:].partition("}")
        return uri, name
    return "", tag


def xml_children(el: ET.Element | None, prefix: str, name: str) -> list[ET.Element]:
    """Children of ``el`` named ``prefix:name`` (none when ``el`` is None)."""
    tag = f"{{{NS[prefix]}}}{name}"
    return [c for c in el if c.tag == tag] if el is not None else []


def xml_child(el: ET.Element | None, prefix: str, name: str) -> ET.Element | None:
    """The first child of ``el`` named ``prefix:name``, or None."""
    found = xml_children(el, prefix, name)
    return found[0] if found else None


def shown(text: str, limit: int = 40) -> str:
    """``text`` for a message: itself, or its start and its length when longer than ``limit`` (a number of
    5000 digits)."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def xml_value(typ: str, text: str) -> Any:
    """The value of an SSP/OSP value element ``typ`` (``Real``, ``Integer``, ``Boolean``, ``String``) from its
    ``value`` text (:data:`~orchestration.interface.TEXT_VALUE`), without the digit separators Python reads and
    XML Schema does not (``1_000``), an Integer within the 64 bits of the widest FMI integer. Raises ``KeyError``
    for another type, ``ValueError`` for text it cannot read."""
    value = TEXT_VALUE[typ](text)
    if (typ in ("Real", "Integer") and "_" in text) or (typ == "Integer" and not -2**63 <= value < 2**64):
        raise ValueError(text)
    return value


def xml_number(text: str | None, label: str, file: str, *, component: str | None = None,
               variable: str | None = None, positive: bool = False) -> float:
    """The finite number (xs:double; > 0 when ``positive``) an XML attribute or element holds, ``label`` naming it
    in the message: text that is no number (empty, ``x``, ``1_0``), NaN, an infinity (also ``1e999``, or an
    integer of thousands of digits), or not > 0 refused in one line (:class:`~orchestration.errors.ScenarioError`)."""
    raw = "" if text is None else text.strip()
    try:
        value = xml_value("Real", raw)
    except ValueError:
        problem = "is not a number"
    else:
        if not math.isfinite(value):
            problem = "is not a finite number"
        elif positive and value <= 0:
            problem = "must be a number > 0"
        else:
            return value
    raise ScenarioError(f'{label} "{shown(raw)}" {problem}', file=file, component=component, variable=variable)


@dataclass(frozen=True)
class Hop:
    """One ``ssd:Connection`` between two nodes, with its transformation."""

    start: Node
    end: Node
    factor: float = 1.0
    offset: float = 0.0
    suppress_units: bool = False
    where: str = ""


@dataclass
class Flat:
    """A system flattened: components and systems by qualified name, and every connection as a hop."""

    components: dict[str, ET.Element] = field(default_factory=dict)
    systems: dict[str, ET.Element] = field(default_factory=dict)
    hops: list[Hop] = field(default_factory=list)


def _qualify(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _node(flat: Flat, prefix: str, element: str | None, connector: str, file: str, where: str) -> Node:
    if not element:
        return ("s", prefix, connector)
    q = _qualify(prefix, element)
    if q in flat.components:
        return ("c", q, connector)
    if q in flat.systems:
        return ("s", q, connector)
    here = [n.rpartition(".")[2] for n in (*flat.components, *flat.systems)
            if n.rpartition(".")[0] == prefix and n]
    raise ScenarioError(f"{where}: unknown element '{element}'", file=file, component=element,
                        suggestions=suggest(element, here))


def _transform(c: ET.Element, file: str, where: str, target: str) -> tuple[float, float]:
    factor, offset = 1.0, 0.0
    for child in c:
        uri, tag = xml_local(child.tag)
        if tag in ("ConnectionGeometry", "Annotations"):
            continue
        if tag != "LinearTransformation" or uri != NS["ssc"]:
            raise ScenarioError(f"{where}: ssc:{tag} is not supported (ssc:LinearTransformation is)", file=file,
                                component=target)
        factor, offset = (xml_number(child.get(key, default), f"{where}: ssc:LinearTransformation {key}", file,
                                     component=target) for key, default in (("factor", "1"), ("offset", "0")))
    return factor, offset


_REQUIRED = ("startConnector", "endConnector")
"""The attributes SSP 1.0 requires of an ``ssd:Connection`` (without ``startElement`` / ``endElement`` it starts
or ends at a connector of the system it is written in)."""


def _check_connection(c: ET.Element, file: str, where: str) -> None:
    """A connection with every attribute SSP 1.0 requires (:data:`_REQUIRED`), else refused naming what it has."""
    missing = [a for a in _REQUIRED if not c.get(a)]
    if missing:
        has = ", ".join(f'{k}="{shown(v)}"' for k, v in c.attrib.items()) or "no attributes"
        raise ScenarioError(f"{where} ({has}): no {' and no '.join(missing)} (SSP 1.0 requires "
                            f"{' and '.join(_REQUIRED)})", file=file)


def _connections(flat: Flat, system_el: ET.Element, prefix: str, file: str) -> None:
    """Each ``ssd:Connection`` of ``system_el`` (the system ``prefix``) as a hop of ``flat``."""
    where_system = f"system '{prefix}'" if prefix else "the system"
    for i, c in enumerate(xml_children(xml_child(system_el, "ssd", "Connections"), "ssd", "Connection"), start=1):
        where = f"{where_system}, connection #{i}"
        _check_connection(c, file, where)
        start = _node(flat, prefix, c.get("startElement"), c.get("startConnector", ""), file, where)
        end = _node(flat, prefix, c.get("endElement"), c.get("endConnector", ""), file, where)
        factor, offset = _transform(c, file, where, end[1])
        suppress = c.get("suppressUnitConversion", "false").strip() in ("true", "1")
        flat.hops.append(Hop(start, end, factor, offset, suppress, where))


def flatten(system_el: ET.Element, file: str, flat: Flat | None = None, prefix: str = "") -> Flat:
    """Every component, nested system and connection of ``system_el``, by qualified name.

    Raises
    ------
    ScenarioError
        An element that is neither a component nor a system (named), a name used twice, a connection
        without ``startConnector`` or ``endConnector``, an unknown element in a connection (with
        suggestions), an unsupported transformation, a factor or offset that is not a finite number.
    """
    flat = flat if flat is not None else Flat(systems={"": system_el})
    for el in list(xml_child(system_el, "ssd", "Elements") or []):
        _, tag = xml_local(el.tag)
        name = el.get("name", "")
        q = _qualify(prefix, name)
        if tag not in ("Component", "System"):
            raise ScenarioError(f"ssd:{tag} elements are not supported (components of FMUs and systems are)",
                                file=file, component=q or None)
        if not name or q in flat.components or q in flat.systems:
            raise ScenarioError("element name empty or used twice", file=file, component=q or None)
        if tag == "Component":
            flat.components[q] = el
        else:
            flat.systems[q] = el
            flatten(el, file, flat, q)
    _connections(flat, system_el, prefix, file)
    return flat


def compose(first: tuple[float, float], then: tuple[float, float]) -> tuple[float, float]:
    """The affine map ``then(first(v))`` as (factor, offset)."""
    return then[0] * first[0], then[0] * first[1] + then[1]


def unit_conversion(start: str | None, end: str | None, units: Mapping[str, Mapping[str, float]], file: str,
                    where: str) -> tuple[float, float]:
    """(factor, offset) that converts a value in unit ``start`` to unit ``end`` (identity when unknown)."""
    if not start or not end or start == end or start not in units or end not in units:
        return 1.0, 0.0
    a, b = units[start], units[end]
    if any(float(a.get(k, 0)) != float(b.get(k, 0)) for k in _BASE):
        raise ScenarioError(f"{where}: unit '{start}' cannot be converted to '{end}' (different SI dimensions)",
                            file=file, variable=end)
    fa, oa = float(a.get("factor", 1.0)), float(a.get("offset", 0.0))
    fb, ob = float(b.get("factor", 1.0)), float(b.get("offset", 0.0))
    return fa / fb, (oa - ob) / fb


def resolve_connections(flat: Flat, unit_of: Callable[[Node], str | None], units: Mapping[str, Mapping[str, float]],
                        file: str) -> tuple[list[tuple[Node, Node, float, float, str]], list[str]]:
    """Component-to-component connections (start, end, factor, offset, where) and warnings.

    Chains through system connectors are followed from every component connector that starts a hop.
    """
    out_hops: dict[Node, list[Hop]] = {}
    for h in flat.hops:
        out_hops.setdefault(h.start, []).append(h)
    result: list[tuple[Node, Node, float, float, str]] = []
    dead: list[str] = []

    def hop(origin: Node, h: Hop, affine: tuple[float, float], seen: tuple[Node, ...]) -> None:
        if h.end in seen:
            raise ScenarioError(f"{h.where}: connections through system connectors make a cycle", file=file)
        step = affine if h.suppress_units else compose(affine, unit_conversion(
            unit_of(h.start), unit_of(h.end), units, file, h.where))
        step = compose(step, (h.factor, h.offset))
        if h.end[0] == "c":
            result.append((origin, h.end, step[0], step[1], h.where))
            return
        nexts = out_hops.get(h.end, [])
        if not nexts:
            dead.append(f"{origin[1]}.{origin[2]} -> {h.end[1] or 'the system'}:{h.end[2]} ({h.where})")
        for n in nexts:
            hop(origin, n, step, (*seen, h.end))

    for h in flat.hops:  # in SSD order, so that the connections keep the order they are written in
        if h.start[0] == "c":
            hop(h.start, h, (1.0, 0.0), (h.start,))
    unused = [f"{h.start[1] or 'the system'}:{h.start[2]} -> {h.end[1]}.{h.end[2]} ({h.where})"
              for h in flat.hops if h.start[0] == "s" and h.start[1] == ""]
    warnings = []
    if dead:
        warnings.append(f"{file}: connections that lead to a system connector and no further (dropped): "
                        + "; ".join(dead))
    if unused:
        warnings.append(f"{file}: connections from the top-level system's own connectors carry nothing (no outer "
                        "system; the inputs keep their start values): " + "; ".join(unused))
    return result, warnings
