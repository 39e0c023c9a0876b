"""libcosim's ``OspSystemStructure.xml`` -> a scenario table -> the same ``parse_scenario``.

The format (namespace ``http://opensimulationplatform.com/MSMI/OSPSystemStructure``, version
0.1, libcosim's ``OspSystemStructure.xsd``)::

    <OspSystemStructure version="0.1">
      <StartTime>0</StartTime> <EndTime>10</EndTime>      (optional; EndTime is ours and libcosim's)
      <BaseStepSize>0.04</BaseStepSize> <Algorithm>fixedStep</Algorithm>
      <Simulators>
        <Simulator name="Ship" source="OSOM.fmu" stepSize="0.08">     (stepSize: a multiple of the base step)
          <InitialValues><InitialValue variable="m"><Real value="1"/></InitialValue></InitialValues>
        </Simulator>
      </Simulators>
      <Connections>
        <VariableConnection><Variable simulator="a" name="y"/><Variable simulator="b" name="u"/></VariableConnection>
        <VariableGroupConnection><VariableGroup simulator="a" name="position"/>
                                 <VariableGroup simulator="b" name="vesselPosition"/></VariableGroupConnection>
      </Connections>
    </OspSystemStructure>

Variable groups come from ``<FMU stem>_OspModelDescription.xml`` beside each FMU (as libcosim
finds them): a group's variables, nested groups included, in document order, are connected
pairwise, each pair from its output to its input. What this module cannot reproduce is refused
with an error naming the element: ``Functions`` and the signal connections to them, an
``Algorithm`` other than ``fixedStep`` (libcosim's ``ecco`` is adaptive), a step size that is not
a whole multiple of the base step.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from .errors import ScenarioError, suggest
from .interface import FMUInterface, load_interface
from .names import format_name
from .scenario import Scenario, apply_overrides, parse_scenario, whole_steps
from .ssp_structure import shown, xml_number, xml_value

__all__ = ["OSP_MD_NS", "OSP_NS", "import_osp", "is_osp_path", "osp_table"]

OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
OSP_MD_NS = "http://opensimulationplatform.com/MSMI/OSPModelDescription"


def _tag(el: ET.Element) -> str:
    return el.tag.partition("}")[2] if el.tag.startswith("{") else el.tag


def _child(el: ET.Element, name: str) -> ET.Element | None:
    return next((c for c in el if _tag(c) == name), None)


def _number(el: ET.Element | None, file: str, what: str, *, positive: bool = False) -> float | None:
    """The finite number (> 0 when ``positive``) of an element's text (:func:`xml_number`); None when the element
    is absent or empty."""
    if el is None or el.text is None or not el.text.strip():
        return None
    return xml_number(el.text, what, file, variable=what, positive=positive)


def is_osp_path(path: str | Path) -> bool:
    """True for an ``.xml`` file whose root element is ``OspSystemStructure`` (or a folder holding one)."""
    p = Path(path)
    if p.is_dir():
        p = p / "OspSystemStructure.xml"
    if p.suffix.lower() != ".xml" or not p.is_file():
        return False
    try:
        for _, el in ET.iterparse(p, events=("start",)):
            return _tag(el) == "OspSystemStructure"
    except ET.ParseError:
        return False
    return False


def _initial_value(iv: ET.Element, file: str, comp: str) -> tuple[str, Any]:
    name = iv.get("variable", "")
    typed = next(iter(iv), None)
    if not name or typed is None or typed.get("value") is None:
        raise ScenarioError("InitialValue needs a variable and one typed value (<Real value=.../>)", file=file,
                            component=comp, variable=name or None)
    kind, text = _tag(typed), typed.get("value", "")
    try:
        return name, xml_value(kind, text)
    except KeyError as exc:
        raise ScenarioError(f"InitialValue of type {kind} is not supported (Real, Integer, Boolean, String are)",
                            file=file, component=comp, variable=name) from exc
    except ValueError as exc:
        raise ScenarioError(f"InitialValue {kind} value '{shown(text)}' is not valid", file=file, component=comp,
                            variable=name) from exc


def _step_multiple(text: str, base_step: float, file: str, comp: str) -> int:
    """The step multiple of a simulator's ``stepSize`` attribute: a finite number > 0 (:func:`xml_number`) and a
    whole multiple of the base step."""
    size = xml_number(text, "Simulator stepSize", file, component=comp, variable="stepSize", positive=True)
    m = whole_steps(size, base_step)
    if m is None:
        raise ScenarioError(f"stepSize {size:g} s is not a whole multiple of the base step {base_step:g} s",
                            file=file, component=comp, variable="stepSize")
    return m


def _simulators(root: ET.Element, folder: Path, base_step: float, file: str) -> dict[str, dict[str, Any]]:
    sims = _child(root, "Simulators")
    comps: dict[str, dict[str, Any]] = {}
    for el in list(sims) if sims is not None else []:
        name, source = el.get("name", ""), el.get("source", "")
        if _tag(el) != "Simulator" or not name or not source:
            raise ScenarioError(f"<{_tag(el)}> in Simulators: expected <Simulator name=... source=...>", file=file,
                                component=name or None)
        if name in comps:
            raise ScenarioError("simulator name used twice", file=file, component=name)
        fmu = (folder / source).resolve()
        if not fmu.is_file():
            raise ScenarioError(f"source '{source}' not found ({fmu})", file=file, component=name, variable="source")
        table: dict[str, Any] = {"fmu": str(fmu)}
        if el.get("stepSize") is not None:
            table["step_multiple"] = _step_multiple(el.get("stepSize", ""), base_step, file, name)
        ivs = _child(el, "InitialValues")
        if ivs is not None:
            table["start_values"] = dict(_initial_value(iv, file, name) for iv in ivs)
        comps[name] = table
    if not comps:
        raise ScenarioError("the system has no simulators", file=file)
    return comps


def _groups(fmu: Path) -> dict[str, list[str]]:
    """Variable group -> its variables (nested groups flattened, in document order), from the OSP model description."""
    md = fmu.with_name(f"{fmu.stem}_OspModelDescription.xml")
    if not md.is_file():
        return {}
    try:
        root = ET.parse(md).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(f"not valid XML: {exc}", file=str(md)) from exc
    out: dict[str, list[str]] = {}

    def walk(el: ET.Element) -> list[str]:
        names: list[str] = []
        for c in el:
            if _tag(c) == "Variable":
                names.append(c.get("ref", ""))
            else:
                names += walk(c)
        if el.get("name") and _tag(el) not in ("Variable",):
            out.setdefault(el.get("name", ""), names)
        return names

    groups = _child(root, "VariableGroups")
    for g in list(groups) if groups is not None else []:
        walk(g)
    return out


def _pair(a: tuple[str, str], b: tuple[str, str], itfs: Mapping[str, FMUInterface], file: str, where: str
          ) -> dict[str, Any]:
    """One connection between two variables, from the output to the input."""
    ca = itfs[a[0]].variables.get(a[1])
    cb = itfs[b[0]].variables.get(b[1])
    for (comp, var), found in ((a, ca), (b, cb)):
        if found is None:
            raise ScenarioError(f"{where}: '{var}' is not a variable of the FMU", file=file, component=comp,
                                variable=var, suggestions=suggest(var, itfs[comp].names()))
    if ca is not None and cb is not None and ca.causality == "input" and cb.causality == "output":
        a, b = b, a
    return {"from": format_name(*a), "to": format_name(*b)}


def _group_pairs(c: ET.Element, comps: Mapping[str, Any], itfs: Mapping[str, FMUInterface], file: str,
                 where: str) -> list[dict[str, Any]]:
    ends = [(g.get("simulator", ""), g.get("name", "")) for g in c if _tag(g) == "VariableGroup"]
    if len(ends) != 2:
        raise ScenarioError(f"{where}: a VariableGroupConnection needs two VariableGroup elements", file=file)
    members = []
    for sim, name in ends:
        groups = _groups(Path(comps[sim]["fmu"]))
        if name not in groups:
            raise ScenarioError(f"{where}: simulator '{sim}' has no variable group '{name}' (its "
                                f"{Path(comps[sim]['fmu']).stem}_OspModelDescription.xml)", file=file, component=sim,
                                variable=name, suggestions=suggest(name, groups))
        members.append(groups[name])
    if len(members[0]) != len(members[1]):
        raise ScenarioError(f"{where}: group '{ends[0][1]}' has {len(members[0])} variables, '{ends[1][1]}' has "
                            f"{len(members[1])}", file=file, component=ends[1][0])
    return [_pair((ends[0][0], x), (ends[1][0], y), itfs, file, where)
            for x, y in zip(members[0], members[1], strict=True)]


def _connections(root: ET.Element, comps: Mapping[str, Any], file: str) -> list[dict[str, Any]]:
    conns_el = _child(root, "Connections")
    itfs = {n: load_interface(t["fmu"]) for n, t in comps.items()}
    out: list[dict[str, Any]] = []
    for i, c in enumerate(list(conns_el) if conns_el is not None else [], start=1):
        where, tag = f"connection #{i}", _tag(c)
        ends = [el for el in c if _tag(el) in ("Variable", "VariableGroup")]
        for e in ends:
            if e.get("simulator") not in comps:
                raise ScenarioError(f"{where}: unknown simulator '{e.get('simulator')}'", file=file,
                                    component=e.get("simulator"), suggestions=suggest(e.get("simulator", ""), comps))
        if tag == "VariableConnection":
            if len(ends) != 2:
                raise ScenarioError(f"{where}: a VariableConnection needs two Variable elements", file=file)
            a, b = ((e.get("simulator", ""), e.get("name", "")) for e in ends)
            out.append(_pair(a, b, itfs, file, where))
        elif tag == "VariableGroupConnection":
            out += _group_pairs(c, comps, itfs, file, where)
        else:
            raise ScenarioError(f"{where}: <{tag}> is not supported (VariableConnection and VariableGroupConnection "
                                "are; signals need the Functions libcosim has)", file=file)
    return out


def osp_table(path: str | Path, *, step: float | None = None, stop: float | None = None
              ) -> tuple[dict[str, Any], str, str]:
    """The scenario table of an ``OspSystemStructure.xml``, its name for messages, and its SHA-256."""
    p = Path(path).expanduser().resolve()
    p = p / "OspSystemStructure.xml" if p.is_dir() else p
    file = str(p)
    if not p.is_file():
        raise ScenarioError("OSP system structure file not found", file=file)
    raw = p.read_bytes()
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise ScenarioError(f"not valid XML: {exc}", file=file) from exc
    for el in root:
        if _tag(el) not in ("StartTime", "EndTime", "BaseStepSize", "Algorithm", "Simulators", "Connections"):
            raise ScenarioError(f"<{_tag(el)}> is not supported (StartTime, EndTime, BaseStepSize, Algorithm, "
                                "Simulators, Connections are)", file=file, variable=_tag(el))
    algorithm_el = _child(root, "Algorithm")
    algorithm = (algorithm_el.text or "").strip() if algorithm_el is not None else "fixedStep"
    if algorithm != "fixedStep":
        raise ScenarioError(f"<Algorithm>{algorithm}</Algorithm> is not supported (fixedStep is)", file=file,
                            variable="Algorithm")
    base = _number(_child(root, "BaseStepSize"), file, "BaseStepSize", positive=True)
    base = base if base is not None else step
    if base is None:
        raise ScenarioError("no BaseStepSize; give one (--step)", file=file, variable="BaseStepSize")
    end = _number(_child(root, "EndTime"), file, "EndTime")
    end = end if end is not None else stop
    if end is None:
        raise ScenarioError("no EndTime; give a stop time (--stop)", file=file, variable="EndTime")
    comps = _simulators(root, p.parent, float(step or base), file)
    sim = {"start": _number(_child(root, "StartTime"), file, "StartTime") or 0.0, "stop": end, "step": base,
           "algorithm": "jacobi"}
    table = {"name": p.parent.name if p.stem == "OspSystemStructure" else p.stem, "simulation": sim,
             "components": comps, "connections": _connections(root, comps, file)}
    return table, file, hashlib.sha256(raw).hexdigest()


def import_osp(path: str | Path, *, step: float | None = None, stop: float | None = None,
               recording: Sequence[str] | None = None, **overrides: Any) -> Scenario:
    """An ``OspSystemStructure.xml`` (or a folder holding one) as a scenario, overrides applied on top.

    Parameters
    ----------
    path : str or pathlib.Path
    step, stop : float, optional
        Base step and stop time, s (required when the file has none; else they override it).
    recording : sequence of str, optional
        Signal patterns to record (default: every output).
    **overrides
        As :func:`~orchestration.scenario.apply_overrides` (``set_values``, ``algorithm``, ...).

    Raises
    ------
    ScenarioError
        Unsupported elements (named), unknown simulators, variables or groups (with suggestions),
        and every check of a scenario file.
    """
    table, file, sha = osp_table(path, step=step, stop=stop)
    if recording is not None:
        table["recording"] = {"signals": list(recording)}
    try:
        sc = parse_scenario(table, Path(file))
    except ScenarioError as exc:
        raise ScenarioError(exc.detail, file=file, component=exc.component, variable=exc.variable,
                            suggestions=exc.suggestions) from exc
    sc.sha256 = sha
    return apply_overrides(sc, step=step, stop=stop, **overrides)
