"""SSP 1.0 (System Structure and Parameterization) export and import.

Export (:func:`export_ssp`) writes a scenario, after its variant and overrides, as an ``.ssp``
archive (a zip)::

    SystemStructure.ssd          components, connectors (type, unit), connections, parameter
                                 bindings, units, default experiment
    resources/<Model>.fmu        every FMU, once
    resources/<component>.ssv    the parameter values, when ``parameter_files=True``
                                 (else they are inline in the SSD)

Parameter sets are named ``parameter_set`` (default ``"default"``): libcosim applies the first
set of each component, ecos only the set named when the simulation is initialised. The step is
not part of SSP 1.0; it is written as the OSP annotation libcosim reads
(``osp:FixedStepAlgorithm baseStepSize`` on the default experiment, ``osp:StepSizeHint`` on a
component that steps every ``m`` base steps), and the orchestrator's own settings (algorithm,
seed, recording, metrics, events, plots) as an ``org.uuv-cosim`` annotation holding JSON,
which other tools ignore and :func:`import_ssp` restores. The namespace prefixes are the
conventional ``ssd``/``ssc``/``ssv`` because libcosim's and ecos's parsers match prefixed names
literally.

Import (:func:`import_ssp`) reads an ``.ssd`` file, a folder holding ``SystemStructure.ssd`` or
an ``.ssp`` archive (extracted to a temporary folder kept for the life of the process) and
returns a :class:`~orchestration.scenario.Scenario`, so the orchestrator's load-time checks and
run apply unchanged. Supported: components of FMI 1.0/2.0/3.0 co-simulation FMUs, their
connectors (types and units checked against the FMUs), connections between components,
parameter bindings (inline ``ssv:ParameterSet`` or an ``.ssv`` file, with ``prefix``;
Real, Integer, Boolean, String values) at component and system level, the default experiment.
The scenario options (``step``, ``algorithm``, ``stop``, ``start_values``, ...) given to
:func:`import_ssp` apply on top. Everything else (nested systems, signal dictionaries,
connections to system connectors, transformations, parameter mappings) is refused with an
error naming the element, never silently dropped.
"""

from __future__ import annotations

import atexit
import datetime as _dt
import hashlib
import json
import math
import shutil
import tempfile
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET

from .errors import ScenarioError, ScenarioWarning, suggest
from .scenario import (
    ComponentSpec,
    ConnectionSpec,
    EventSpec,
    MetricSpec,
    PlotSpec,
    Scenario,
    SimulationSpec,
    apply_overrides,
    normalize_algorithm,
)
from .system import FMUInterface, System, Variable, build_system, load_interface

__all__ = ["NS", "ExportedSSP", "add_cli", "cli_export", "export_ssp", "import_ssp", "is_ssp_path", "load_any",
           "read_units", "ssd_text"]

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "uuv": "https://github.com/uuv-cosim/ssp-annotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
UUV_ANNOTATION = "org.uuv-cosim"
SSD_NAME = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"

for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

# FMI type -> SSP connector / parameter type element
_SSP_TYPE = {
    "Real": "Real", "Float64": "Real", "Float32": "Real",
    "Integer": "Integer", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer", "UInt16": "Integer",
    "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
    "Enumeration": "Enumeration", "Boolean": "Boolean", "String": "String", "Binary": "Binary",
}
_KIND_OF_SSP = {"Real": "real", "Integer": "integer", "Enumeration": "integer", "Boolean": "boolean",
                "String": "string", "Binary": "binary"}
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_TMP_DIRS: list[Path] = []


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _num(x: float) -> str:
    """Shortest text that reads back as the same double."""
    return repr(float(x))


@atexit.register
def _cleanup() -> None:  # pragma: no cover - runs at interpreter exit
    for d in _TMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


# --------------------------------------------------------------------------- export

@dataclass(frozen=True)
class ExportedSSP:
    """What :func:`export_ssp` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The ``.ssp`` archive.
    ssd : str
        Text of ``SystemStructure.ssd``.
    fmus : dict of str to str
        Component name to the FMU's path inside the archive.
    parameter_set : str
        Name of every component's parameter set.
    step : float
        Base step written to the OSP annotation, s.
    """

    path: Path
    ssd: str
    fmus: dict[str, str]
    parameter_set: str
    step: float


def read_units(fmu: str | Path) -> dict[str, dict[str, float]]:
    """Unit definitions of an FMU: unit name -> SI base-unit exponents (and factor/offset if not 1/0)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu), validate=False)
    out: dict[str, dict[str, float]] = {}
    for u in md.unitDefinitions or []:
        base = u.baseUnit
        exps: dict[str, float] = {}
        if base is not None:
            for k in _BASE_UNITS:
                v = getattr(base, k, 0) or 0
                if v:
                    exps[k] = v
            if getattr(base, "factor", 1.0) not in (None, 1.0):
                exps["factor"] = base.factor
            if getattr(base, "offset", 0.0) not in (None, 0.0):
                exps["offset"] = base.offset
        out[u.name] = exps
    return out


def _type_element(parent: ET.Element, ns: str, var: Variable, *, value: Any = None, unit: bool = True) -> None:
    typ = _SSP_TYPE.get(var.type)
    if typ is None:
        raise ScenarioError(f"variables of type {var.type} cannot be written to SSP", variable=var.name)
    attrs: dict[str, str] = {}
    if value is not None:
        if typ == "Real":
            attrs["value"] = _num(value)
        elif typ in ("Integer", "Enumeration"):
            typ = "Integer"  # SSP enumerations are by name; FMI start values are the integers
            attrs["value"] = str(int(value))
        elif typ == "Boolean":
            attrs["value"] = "true" if value else "false"
        else:
            attrs["value"] = str(value)
    if unit and typ == "Real" and var.unit:
        attrs["unit"] = var.unit
    ET.SubElement(parent, _q(ns, typ), attrs)


def _parameter_set(name: str, values: Sequence[tuple[Variable, Any]]) -> ET.Element:
    ps = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(ps, _q("ssv", "Parameters"))
    for var, value in values:
        p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": var.name})
        _type_element(p, "ssv", var, value=value, unit=False)
    return ps


def _annotation(parent: ET.Element, kind: str) -> ET.Element:
    anns = parent.find(_q("ssd", "Annotations"))
    if anns is None:
        anns = ET.SubElement(parent, _q("ssd", "Annotations"))
    return ET.SubElement(anns, _q("ssc", "Annotation"), {"type": kind})


def _scenario_extras(sc: Scenario) -> dict[str, Any]:
    sim = sc.simulation
    return {
        "format": 1,
        "name": sc.name,
        "description": sc.description,
        "simulation": {"start": sim.start, "stop": sim.stop, "step": sim.step, "algorithm": sim.algorithm,
                       "seed": sim.seed, "seed_to": list(sim.seed_to), "check_finite": sim.check_finite},
        "step_multiple": {n: c.step_multiple for n, c in sc.components.items()},
        "direct_feedthrough": {n: c.direct_feedthrough for n, c in sc.components.items()
                               if c.direct_feedthrough is not None},
        "recording": sc.recording,
        "metrics": [{"name": m.name, "kind": m.kind, "expr": m.expr,
                     "window": list(m.window) if m.window else None, "description": m.description}
                    for m in sc.metrics],
        "plots": [{"file": p.file, "signals": p.signals, "title": p.title, "ylabel": p.ylabel} for p in sc.plots],
        "events": [{"time": e.time, "variable": e.variable, "value": e.value} for e in sc.events],
    }


def _archive_names(system: System) -> dict[str, str]:
    """Component -> ``resources/<file>.fmu``: one entry per distinct FMU file, names made unique."""
    by_file: dict[Path, str] = {}
    used: set[str] = set()
    out: dict[str, str] = {}
    for n in system.instances:
        fmu = system.scenario.components[n].fmu.resolve()
        if fmu not in by_file:
            stem, name, i = fmu.stem, fmu.name, 2
            while name in used:
                name, i = f"{stem}_{i}.fmu", i + 1
            used.add(name)
            by_file[fmu] = f"resources/{name}"
        out[n] = by_file[fmu]
    return out


def ssd_text(system: System, *, parameter_set: str = "default", parameter_files: bool = False,
             fmu_sources: Mapping[str, str] | None = None) -> tuple[str, dict[str, str]]:
    """The ``SystemStructure.ssd`` of a resolved system, and the ``.ssv`` files it refers to.

    Parameters
    ----------
    system : System
        From :func:`~orchestration.system.build_system` (start values resolved, seed applied).
    parameter_set : str
        Name of the parameter sets.
    parameter_files : bool
        Write each component's values to ``resources/<component>.ssv`` instead of inline.
    fmu_sources : mapping, optional
        Component -> ``source`` URI (default ``resources/<file>.fmu``).

    Returns
    -------
    (ssd, ssv_files)
        The SSD text and a mapping of archive path -> ``.ssv`` text.
    """
    sc = system.scenario
    sim = sc.simulation
    sources = dict(fmu_sources or _archive_names(system))
    root = ET.Element(_q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": sc.name, "generationTool": "uuv-cosim",
        "generationDateAndTime": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z"),
    })
    if sc.description:
        root.set("description", sc.description)
    system_el = ET.SubElement(root, _q("ssd", "System"), {"name": sc.name.replace(":", "_")})
    elements = ET.SubElement(system_el, _q("ssd", "Elements"))
    connected: dict[str, set[str]] = {n: set() for n in system.instances}
    for c in system.connections:
        connected[c.src.component].add(c.src.variable.name)
        connected[c.dst.component].add(c.dst.variable.name)
    units_used: dict[str, dict[str, float]] = {}
    ssv_files: dict[str, str] = {}
    for n, inst in system.instances.items():
        itf = inst.interface
        comp = ET.SubElement(elements, _q("ssd", "Component"), {"name": n, "type": FMU_MIME, "source": sources[n]})
        if sc.components[n].description:
            comp.set("description", sc.components[n].description)
        connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
        bound = {sv.variable.name for sv in inst.start_values}
        for v in itf.variables.values():
            kind = v.causality if v.causality in ("input", "output") else None
            if kind is None and v.name in bound:
                kind = "parameter" if v.causality == "parameter" else "input" if v.causality == "input" else None
            if kind is None or _SSP_TYPE.get(v.type) in (None, "Binary"):
                continue
            attrs = {"name": v.name, "kind": kind}
            if v.description:
                attrs["description"] = v.description
            conn = ET.SubElement(connectors, _q("ssd", "Connector"), attrs)
            _type_element(conn, "ssc", v)
            if v.unit and v.type in ("Real", "Float64", "Float32"):
                units_used.setdefault(v.unit, {})
        if not len(connectors):
            comp.remove(connectors)
        values = [(sv.variable, sv.value) for sv in inst.start_values]
        if values:
            bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ps = _parameter_set(parameter_set, values)
            if parameter_files:
                path = f"resources/{n}.ssv"
                ET.SubElement(bindings, _q("ssd", "ParameterBinding"),
                              {"type": "application/x-ssp-parameter-set", "source": path})
                ssv_files[path] = _xml(ps)
            else:
                binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
                ET.SubElement(binding, _q("ssd", "ParameterValues")).append(ps)
        if inst.step_multiple != 1:
            ann = _annotation(comp, OSP_ANNOTATION)
            ET.SubElement(ann, _q("osp", "StepSizeHint"), {"value": _num(inst.step_multiple * sim.step)})
    if system.connections:
        conns = ET.SubElement(system_el, _q("ssd", "Connections"))
        for c in system.connections:
            ET.SubElement(conns, _q("ssd", "Connection"), {
                "startElement": c.src.component, "startConnector": c.src.variable.name,
                "endElement": c.dst.component, "endConnector": c.dst.variable.name})
    # units: definitions from the FMUs' model descriptions
    if units_used:
        defs: dict[str, dict[str, float]] = {}
        for n in system.instances:
            for name, exps in read_units(sc.components[n].fmu).items():
                defs.setdefault(name, exps)
        units_el = ET.SubElement(root, _q("ssd", "Units"))
        for name in sorted(units_used):
            u = ET.SubElement(units_el, _q("ssc", "Unit"), {"name": name})
            ET.SubElement(u, _q("ssc", "BaseUnit"), {k: (str(int(v)) if k in _BASE_UNITS else _num(v))
                                                     for k, v in defs.get(name, {}).items()})
    exp = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                        {"startTime": _num(sim.start), "stopTime": _num(sim.stop)})
    alg = ET.SubElement(_annotation(exp, OSP_ANNOTATION), _q("osp", "Algorithm"))
    ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": _num(sim.step)})
    extras = ET.SubElement(_annotation(root, UUV_ANNOTATION), _q("uuv", "Scenario"))
    extras.text = json.dumps(_scenario_extras(sc), sort_keys=True)
    return _xml(root), ssv_files


def _xml(el: ET.Element) -> str:
    ET.indent(el, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(el, encoding="unicode") + "\n"


def export_ssp(scenario: Scenario | System, dest: str | Path, *, parameter_set: str = "default",
               parameter_files: bool = False) -> ExportedSSP:
    """Write a scenario (variant and overrides applied) as an SSP 1.0 archive.

    Parameters
    ----------
    scenario : Scenario or System
        The scenario (resolved here against its FMUs, with every load-time check) or a system.
    dest : str or pathlib.Path
        The ``.ssp`` file to write (its folder is created).
    parameter_set : str
        Name of the parameter sets (what ``ecos`` must be told to apply).
    parameter_files : bool
        Parameter values in ``resources/<component>.ssv`` files instead of inline.

    Returns
    -------
    ExportedSSP

    Raises
    ------
    ScenarioError
        The scenario does not resolve, or a start value has a type SSP cannot carry.
    """
    system = scenario if isinstance(scenario, System) else build_system(scenario, emit_warnings=False)
    dest = Path(dest)
    if dest.suffix.lower() != ".ssp":
        raise ScenarioError(f"the SSP archive must end in .ssp, got '{dest.name}'", file=str(dest))
    sources = _archive_names(system)
    ssd, ssv = ssd_text(system, parameter_set=parameter_set, parameter_files=parameter_files, fmu_sources=sources)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(".ssp.part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_NAME, ssd)
        for path, text in ssv.items():
            z.writestr(path, text)
        written: set[str] = set()
        for n, arc in sources.items():
            if arc not in written:
                z.write(system.scenario.components[n].fmu, arc)
                written.add(arc)
    tmp.replace(dest)
    return ExportedSSP(dest.resolve(), ssd, sources, parameter_set, system.scenario.simulation.step)


# --------------------------------------------------------------------------- import

def _local(tag: str) -> tuple[str, str]:
    if tag.startswith("{"):
        uri, _, name = tag[1:].partition("}")
        return uri, name
    return "", tag


def _is(el: ET.Element, prefix: str, name: str) -> bool:
    return el.tag == _q(prefix, name)


def _children(el: ET.Element, prefix: str, name: str) -> list[ET.Element]:
    return [c for c in el if _is(c, prefix, name)]


def _child(el: ET.Element, prefix: str, name: str) -> ET.Element | None:
    found = _children(el, prefix, name)
    return found[0] if found else None


def _float_attr(el: ET.Element, key: str, file: str, where: str) -> float | None:
    text = el.get(key)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError as exc:
        raise ScenarioError(f"{where}: {key}=\"{text}\" is not a number", file=file, variable=key) from exc


def _resolve_source(uri: str, base: Path, file: str, comp: str) -> Path:
    parsed = urlparse(uri)
    if parsed.scheme in ("", "file") or (len(parsed.scheme) == 1 and uri[1:3] in (":\\", ":/")):
        path = Path(unquote(parsed.path)) if parsed.scheme == "file" else Path(uri)
        path = path if path.is_absolute() else (base / path)
        if not path.is_file():
            raise ScenarioError(f"source '{uri}' not found ({path})", file=file, component=comp, variable="source")
        return path.resolve()
    raise ScenarioError(f"source '{uri}': only relative paths and file: URIs are supported", file=file,
                        component=comp, variable="source")


def _open(path: Path) -> tuple[Path, Path]:
    """(SSD file, base folder) of an ``.ssd``, a folder or an ``.ssp`` archive."""
    if path.is_dir():
        ssd = path / SSD_NAME
        if not ssd.is_file():
            have = [p.name for p in path.glob("*.ssd")]
            raise ScenarioError(f"the folder has no {SSD_NAME}" + (f" (it has {', '.join(have)})" if have else ""),
                                file=str(path))
        return ssd, path
    if not path.is_file():
        raise ScenarioError("SSP file not found", file=str(path))
    if zipfile.is_zipfile(path):
        tmp = Path(tempfile.mkdtemp(prefix="uuv-ssp-"))
        _TMP_DIRS.append(tmp)
        with zipfile.ZipFile(path) as z:
            for member in z.namelist():
                target = (tmp / member).resolve()
                if not target.is_relative_to(tmp.resolve()):
                    raise ScenarioError(f"archive member '{member}' points outside the archive", file=str(path))
            z.extractall(tmp)
        ssd = tmp / SSD_NAME
        if not ssd.is_file():
            raise ScenarioError(f"the archive has no {SSD_NAME} at its root", file=str(path))
        return ssd, tmp
    return path, path.parent


def _parse_value(p: ET.Element, file: str, where: str) -> tuple[str, Any]:
    """(SSP type, value) of an ``ssv:Parameter``."""
    for child in p:
        uri, typ = _local(child.tag)
        if uri != NS["ssv"] or typ in ("Annotations",):
            continue
        text = child.get("value")
        if text is None and typ in ("Real", "Integer", "Boolean", "String"):
            raise ScenarioError(f"{where}: ssv:{typ} has no value", file=file, variable=p.get("name"))
        try:
            if typ == "Real":
                return typ, float(text)
            if typ == "Integer":
                return typ, int(text)
            if typ == "Boolean":
                if text.strip() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                return typ, text.strip() in ("true", "1")
            if typ == "String":
                return typ, text
        except ValueError as exc:
            raise ScenarioError(f"{where}: ssv:{typ} value \"{text}\" is not valid", file=file,
                                variable=p.get("name")) from exc
        raise ScenarioError(f"{where}: parameters of type ssv:{typ} are not supported (Real, Integer, Boolean, "
                            "String are)", file=file, variable=p.get("name"))
    raise ScenarioError(f"{where}: parameter has no type element (ssv:Real, ...)", file=file,
                        variable=p.get("name"))


def _parameter_bindings(el: ET.Element, base: Path, file: str, where: str) -> list[tuple[str, str, Any, str]]:
    """(name with prefix, SSP type, value, where) of every parameter bound on ``el``."""
    out = []
    bindings = _child(el, "ssd", "ParameterBindings")
    if bindings is None:
        return out
    for i, b in enumerate(_children(bindings, "ssd", "ParameterBinding"), start=1):
        here = f"{where} ParameterBinding #{i}"
        if _child(b, "ssd", "ParameterMapping") is not None:
            raise ScenarioError(f"{here}: ssd:ParameterMapping is not supported", file=file)
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            raise ScenarioError(f"{here}: binding type '{btype}' is not supported", file=file)
        inline = _child(b, "ssd", "ParameterValues")
        if inline is not None:
            ps = _child(inline, "ssv", "ParameterSet")
            src = file
        elif b.get("source"):
            if b.get("sourceBase", "SSD") != "SSD":
                raise ScenarioError(f"{here}: sourceBase='{b.get('sourceBase')}' is not supported", file=file)
            ssv = _resolve_source(b.get("source"), base, file, where)
            try:
                ps = ET.parse(ssv).getroot()
            except ET.ParseError as exc:
                raise ScenarioError(f"not valid XML: {exc}", file=str(ssv)) from exc
            src = str(ssv)
            if not _is(ps, "ssv", "ParameterSet"):
                raise ScenarioError(f"the root element is {ps.tag}, expected ssv:ParameterSet", file=src)
        else:
            raise ScenarioError(f"{here}: needs a source attribute or ssd:ParameterValues", file=file)
        if ps is None:
            raise ScenarioError(f"{here}: ssd:ParameterValues holds no ssv:ParameterSet", file=file)
        params = _child(ps, "ssv", "Parameters")
        prefix = b.get("prefix", "")
        for p in _children(params, "ssv", "Parameter") if params is not None else []:
            name = p.get("name")
            if not name:
                raise ScenarioError(f"{here}: a parameter has no name", file=src)
            typ, value = _parse_value(p, src, here)
            out.append((prefix + name, typ, value, here))
    return out


def _check_connector(itf: FMUInterface, conn: ET.Element, file: str, comp: str) -> None:
    name = conn.get("name", "")
    if name not in itf.variables:
        raise ScenarioError(f"connector '{name}' is not a variable of the FMU ({itf.model_name})", file=file,
                            component=comp, variable=name, suggestions=suggest(name, itf.names()))
    var = itf.variables[name]
    kind = conn.get("kind", "")
    fmi_kind = var.causality
    expected = {"input": ("input",), "output": ("output",), "parameter": ("parameter", "input"),
                "calculatedParameter": ("calculatedParameter",), "inout": ("input", "output")}
    if kind in expected and fmi_kind not in expected[kind]:
        raise ScenarioError(f"connector kind '{kind}' does not match the FMU variable's causality '{fmi_kind}'",
                            file=file, component=comp, variable=name)
    for child in conn:
        uri, typ = _local(child.tag)
        if uri != NS["ssc"]:
            continue
        if typ in _KIND_OF_SSP and _KIND_OF_SSP[typ] != var.kind:
            raise ScenarioError(f"connector type ssc:{typ} does not match the FMU variable's type {var.type}",
                                file=file, component=comp, variable=name)
        unit = child.get("unit")
        if unit and var.unit and unit != var.unit:
            warnings.warn(f"{file}: component '{comp}': connector '{name}' is in {unit} but the FMU variable "
                          f"is in {var.unit} (no conversion is made)", ScenarioWarning, stacklevel=4)


def _uuv_extras(root: ET.Element) -> dict[str, Any]:
    anns = _child(root, "ssd", "Annotations")
    for a in _children(anns, "ssc", "Annotation") if anns is not None else []:
        if a.get("type") == UUV_ANNOTATION:
            s = _child(a, "uuv", "Scenario")
            if s is not None and s.text:
                return json.loads(s.text)
    return {}


def _osp_base_step(exp: ET.Element | None) -> float | None:
    if exp is None:
        return None
    anns = _child(exp, "ssd", "Annotations")
    for a in _children(anns, "ssc", "Annotation") if anns is not None else []:
        if a.get("type") == OSP_ANNOTATION:
            alg = _child(a, "osp", "Algorithm")
            fixed = _child(alg, "osp", "FixedStepAlgorithm") if alg is not None else None
            if fixed is not None and fixed.get("baseStepSize"):
                return float(fixed.get("baseStepSize"))
    return None


def _osp_step_hint(comp: ET.Element) -> float | None:
    anns = _child(comp, "ssd", "Annotations")
    for a in _children(anns, "ssc", "Annotation") if anns is not None else []:
        if a.get("type") == OSP_ANNOTATION:
            hint = _child(a, "osp", "StepSizeHint")
            if hint is not None and hint.get("value"):
                return float(hint.get("value"))
    return None


def import_ssp(
    path: str | Path,
    *,
    step: float | None = None,
    stop: float | None = None,
    start: float | None = None,
    algorithm: str | None = None,
    seed: int | None = None,
    set_values: Mapping[str, Any] | None = None,
    replace: Mapping[str, str | Path] | None = None,
    recording: Sequence[str] | None = None,
) -> Scenario:
    """Read an SSP 1.0 system (``.ssd``, folder or ``.ssp``) as an orchestrator scenario.

    Parameters
    ----------
    path : str or pathlib.Path
        ``SystemStructure.ssd`` (or any ``.ssd``), a folder holding one, or an ``.ssp`` archive.
    step : float, optional
        Base communication step, s. Default: the ``org.uuv-cosim`` annotation, else the OSP
        ``FixedStepAlgorithm baseStepSize``; SSP 1.0 itself has no step, so one of the three is required.
    stop, start : float, optional
        s; default: the SSD's ``DefaultExperiment`` (``stopTime`` is then required).
    algorithm : str, optional
        ``jacobi`` or ``gauss-seidel``; default: the annotation, else ``jacobi`` (what libcosim and ecos run).
    seed : int, optional
    set_values : mapping, optional
        ``component.variable`` -> start value, applied over the SSP's parameter bindings.
    replace : mapping, optional
        Component -> replacement FMU.
    recording : sequence of str, optional
        Signal patterns to record (default: the annotation, else every output).

    Returns
    -------
    Scenario
        ``path`` is the file given, ``sha256`` that of the SSD; component FMU paths point into the
        folder (or the archive's extraction folder).

    Raises
    ------
    ScenarioError
        Unreadable or unsupported content, an unknown component or connector (with the nearest
        names), a type mismatch, a missing step or stop time.
    """
    given = Path(path).expanduser().resolve()
    ssd, base = _open(given)
    file = str(given) if given == ssd else f"{given}!{ssd.relative_to(base)}" if given != base else str(ssd)
    raw = ssd.read_bytes()
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise ScenarioError(f"not valid XML: {exc}", file=file) from exc
    if not _is(root, "ssd", "SystemStructureDescription"):
        uri, name = _local(root.tag)
        raise ScenarioError(f"root element is '{name}' in namespace '{uri or 'none'}', expected "
                            f"SystemStructureDescription in {NS['ssd']}", file=file)
    version = root.get("version", "")
    if version != "1.0":
        raise ScenarioError(f"SSP version '{version}' is not supported (1.0 is)", file=file, variable="version")
    system_el = _child(root, "ssd", "System")
    if system_el is None:
        raise ScenarioError("no ssd:System element", file=file)
    extras = _uuv_extras(root)
    x_sim = extras.get("simulation", {})

    elements = _child(system_el, "ssd", "Elements")
    comps: dict[str, ComponentSpec] = {}
    comp_el: dict[str, ET.Element] = {}
    for el in list(elements) if elements is not None else []:
        _, tag = _local(el.tag)
        name = el.get("name", "")
        if tag != "Component":
            raise ScenarioError(f"ssd:{tag} elements are not supported (only components of FMUs)", file=file,
                                component=name or None)
        ctype = el.get("type", FMU_MIME)
        if ctype != FMU_MIME:
            raise ScenarioError(f"component type '{ctype}' is not supported ({FMU_MIME} is)", file=file,
                                component=name)
        if not name.isidentifier():
            raise ScenarioError("component names must be identifiers (letters, digits, _) to be used in "
                                "'component.variable' names", file=file, component=name)
        if name in comps:
            raise ScenarioError("component name used twice", file=file, component=name)
        source = el.get("source")
        if not source:
            raise ScenarioError("component has no source", file=file, component=name, variable="source")
        comps[name] = ComponentSpec(name=name, fmu=_resolve_source(source, ssd.parent, file, name),
                                    description=el.get("description", ""))
        comp_el[name] = el
    if not comps:
        raise ScenarioError("the system has no components", file=file)

    # interfaces: connectors checked against the FMUs
    interfaces: dict[str, FMUInterface] = {}
    for n, c in comps.items():
        try:
            interfaces[n] = load_interface(c.fmu)
        except ScenarioError as exc:
            raise ScenarioError(exc.detail + f" ({c.fmu})", file=file, component=n, variable="source") from exc
        conns_el = _child(comp_el[n], "ssd", "Connectors")
        for conn in _children(conns_el, "ssd", "Connector") if conns_el is not None else []:
            _check_connector(interfaces[n], conn, file, n)

    # parameter bindings: component level, then system level ("component.variable" names)
    for n, el in comp_el.items():
        for pname, typ, value, where in _parameter_bindings(el, ssd.parent, file, f"component '{n}'"):
            _bind(comps[n], interfaces[n], pname, typ, value, file, where)
    for pname, typ, value, where in _parameter_bindings(system_el, ssd.parent, file, "system"):
        comp, dot, var = pname.partition(".")
        if not dot or comp not in comps:
            raise ScenarioError(f"{where}: system-level parameter '{pname}' must be named "
                                "'<component>.<variable>'", file=file, variable=pname,
                                suggestions=suggest(comp, comps))
        _bind(comps[comp], interfaces[comp], var, typ, value, file, where)

    # connections
    connections: list[ConnectionSpec] = []
    conns = _child(system_el, "ssd", "Connections")
    for i, c in enumerate(_children(conns, "ssd", "Connection") if conns is not None else [], start=1):
        a, b = c.get("startElement"), c.get("endElement")
        if not a or not b:
            raise ScenarioError(f"connection #{i}: connections to the system's own connectors are not supported "
                                "(startElement and endElement are required)", file=file)
        for e in (a, b):
            if e not in comps:
                raise ScenarioError(f"connection #{i}: unknown element '{e}'", file=file, component=e,
                                    suggestions=suggest(e, comps))
        for child in c:
            _, tag = _local(child.tag)
            if tag not in ("ConnectionGeometry", "Annotations"):
                raise ScenarioError(f"connection #{i}: ssc:{tag} (transformations) is not supported", file=file,
                                    component=b)
        connections.append(ConnectionSpec([f"{a}.{c.get('startConnector')}"], [f"{b}.{c.get('endConnector')}"], i))

    # experiment and orchestrator options
    exp = _child(root, "ssd", "DefaultExperiment")
    sim = SimulationSpec()
    x_start = _float_attr(exp, "startTime", file, "ssd:DefaultExperiment") if exp is not None else None
    x_stop = _float_attr(exp, "stopTime", file, "ssd:DefaultExperiment") if exp is not None else None
    sim.start = x_start if x_start is not None else float(x_sim.get("start", 0.0))
    stop_value = x_stop if x_stop is not None else x_sim.get("stop")
    if stop is None and stop_value is None:
        raise ScenarioError("no stop time: the SSD has no DefaultExperiment stopTime; give one (stop=... or "
                            "--stop)", file=file, variable="stopTime")
    sim.stop = float(stop_value) if stop_value is not None else float(stop)
    base_step = x_sim.get("step") or _osp_base_step(exp)
    if step is None and base_step is None:
        raise ScenarioError("no communication step: SSP 1.0 has none; give one (step=... or --step) or an OSP "
                            "FixedStepAlgorithm baseStepSize annotation", file=file, variable="step")
    sim.step = float(base_step) if base_step is not None else float(step)
    sim.algorithm = normalize_algorithm(x_sim.get("algorithm", "jacobi"), file)
    sim.seed = x_sim.get("seed")
    sim.seed_to = list(x_sim.get("seed_to", []))
    sim.check_finite = bool(x_sim.get("check_finite", True))
    h = float(step) if step is not None else sim.step
    multiples = extras.get("step_multiple", {})
    for n, el in comp_el.items():
        if n in multiples:
            comps[n].step_multiple = int(multiples[n])
            continue
        hint = _osp_step_hint(el)
        if hint is not None:
            m = hint / h
            if abs(m - round(m)) > 1e-9 * max(1.0, m) or round(m) < 1:
                raise ScenarioError(f"osp:StepSizeHint {hint:g} s is not a whole multiple of the step {h:g} s",
                                    file=file, component=n, variable="StepSizeHint")
            comps[n].step_multiple = round(m)
    for n, dft in extras.get("direct_feedthrough", {}).items():
        if n in comps:
            comps[n].direct_feedthrough = dft

    sc = Scenario(
        path=given, name=str(extras.get("name") or root.get("name") or given.stem), simulation=sim,
        components=comps, connections=connections,
        recording=list(recording) if recording is not None else extras.get("recording"),
        metrics=[MetricSpec(m["name"], m["kind"], m["expr"], tuple(m["window"]) if m.get("window") else None,
                            m.get("description", "")) for m in extras.get("metrics", [])],
        plots=[PlotSpec(p["file"], list(p["signals"]), p.get("title", ""), p.get("ylabel", ""))
               for p in extras.get("plots", [])],
        events=[EventSpec(float(e["time"]), e["variable"], e["value"]) for e in extras.get("events", [])],
        description=str(extras.get("description") or root.get("description") or ""),
        sha256=hashlib.sha256(raw).hexdigest())
    return apply_overrides(sc, set_values=set_values, replace=replace, step=step, stop=stop, start=start,
                           algorithm=algorithm, seed=seed)


def _bind(comp: ComponentSpec, itf: FMUInterface, name: str, typ: str, value: Any, file: str, where: str) -> None:
    if name not in itf.variables:
        raise ScenarioError(f"{where}: parameter '{name}' is not a variable of the FMU ({itf.model_name})",
                            file=file, component=comp.name, variable=name,
                            suggestions=suggest(name, itf.names("parameter") + itf.names("input")))
    var = itf.variables[name]
    kind = _KIND_OF_SSP.get(typ)
    if var.kind == "real" and kind == "integer":
        value = float(value)  # an integer literal for a Real parameter
    elif kind != var.kind:
        raise ScenarioError(f"{where}: ssv:{typ} value for the {var.type} variable", file=file,
                            component=comp.name, variable=name)
    if var.kind == "real" and not math.isfinite(value):
        raise ScenarioError(f"{where}: value {value!r} is not finite", file=file, component=comp.name, variable=name)
    comp.start_values[name] = value


# --------------------------------------------------------------------------- command line

def is_ssp_path(path: str | Path) -> bool:
    """True for an ``.ssp`` archive, an ``.ssd`` file or a folder holding ``SystemStructure.ssd``."""
    p = Path(path)
    return p.suffix.lower() in (".ssp", ".ssd") or (p.is_dir() and (p / SSD_NAME).is_file())


def load_any(path: str | Path, variant: str | None = None, **overrides: Any) -> Scenario:
    """A scenario TOML file or an SSP (``.ssp``/``.ssd``/folder), with the overrides of ``load_scenario``.

    Raises
    ------
    ScenarioError
        As :func:`~orchestration.scenario.load_scenario` or :func:`import_ssp`; a variant given for an SSP.
    """
    from .scenario import load_scenario

    if not is_ssp_path(path):
        return load_scenario(path, variant, **overrides)
    if variant is not None:
        raise ScenarioError("an SSP has no variants; export the variant instead "
                            "(uuv-cosim export-ssp SCENARIO --variant NAME)", file=str(path), variable=variant)
    return import_ssp(path, **overrides)


def add_cli(subparsers: Any) -> None:
    """Add ``export-ssp`` to the ``uuv-cosim`` sub-command parsers (``argparse`` ``add_subparsers()`` result)."""
    e = subparsers.add_parser("export-ssp", help="export a scenario (with a variant) as an SSP 1.0 archive")
    e.add_argument("scenario", type=Path)
    e.add_argument("--variant", help="apply a [variants.NAME] table first")
    e.add_argument("--step", type=float, help="base communication step, s")
    e.add_argument("--stop", type=float, help="stop time, s")
    e.add_argument("--seed", type=int)
    e.add_argument("--set", action="append", default=[], metavar="COMP.VAR=VALUE", help="start value (repeatable)")
    e.add_argument("--out", type=Path, help="the .ssp file (default results/<scenario>[_<variant>].ssp)")
    e.add_argument("--ssv", action="store_true", help="parameter values in resources/<component>.ssv files")
    e.add_argument("--parameter-set", default="default", help="name of the parameter sets (default: default)")
    e.add_argument("--osp", type=Path, metavar="DIR",
                   help="also write DIR/OspSystemStructure.xml (libcosim) with the FMUs copied beside it")
    e.set_defaults(handler=cli_export)


def cli_export(args: Any) -> int:
    """Handler of ``uuv-cosim export-ssp``; prints what was written, returns the exit status (0)."""
    from .osp import export_osp
    from .scenario import load_scenario, parse_assignment

    set_values = dict(parse_assignment(s) for s in args.set)
    sc = load_scenario(args.scenario, variant=args.variant, set_values=set_values, step=args.step, stop=args.stop,
                       seed=args.seed)
    system = build_system(sc, emit_warnings=False)
    out = args.out or Path("results") / (args.scenario.stem + (f"_{args.variant}" if args.variant else "") + ".ssp")
    exported = export_ssp(system, out, parameter_set=args.parameter_set, parameter_files=args.ssv)
    print(f"{sc.name}: {len(system.instances)} components, {len(system.connections)} connections, step "
          f"{sc.simulation.step:g} s, {sc.simulation.start:g}..{sc.simulation.stop:g} s -> {exported.path}")
    print(f"  parameter set '{exported.parameter_set}' (ecos: --parameterSet {exported.parameter_set}); "
          "libcosim applies it by default")
    if args.osp is not None:
        print(f"  OSP system structure -> {export_osp(system, args.osp, copy_fmus=True)}")
    return 0
