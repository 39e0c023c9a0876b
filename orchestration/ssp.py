"""SSP 1.0 (System Structure and Parameterization) export of a scenario.

:func:`export_ssp` writes a scenario, after its variant and overrides, as an ``.ssp`` archive
(a zip)::

    SystemStructure.ssd          components, connectors (type, unit), connections, parameter
                                 bindings, enumerations, units, default experiment
    resources/<Model>.fmu        every FMU, once
    resources/<component>.ssv    the parameter values, when ``parameter_files=True``
                                 (else they are inline in the SSD)

Member names derived from a name (a component's, an FMU file's) are plain file names of ``resources/``
(:func:`safe_file_name`: ``../evil`` -> ``_evil.ssv``), unique regardless of case.

Every input and output gets a connector, and every parameter with a start value, except those of
type Enumeration that no connection uses (an SSD need not list every variable, and libcosim cannot
read Enumeration connectors at all). A connected Enumeration variable's connector is
``<ssc:Enumeration name="T"/>``, ``T`` an entry of the SSD's ``ssd:Enumerations`` written from the
FMU's type definition (its name and items; one entry per distinct definition, a name taken by a
different definition suffixed ``_2``, ``_3``, ...). Start values of Enumeration variables are written
as ``ssv:Integer`` (the FMI value, where SSP's ``ssv:Enumeration`` would need the item's name).

Parameter sets are named ``parameter_set`` (default ``"default"``): libcosim applies the first
set of each component, ecos only the set named when the simulation is initialised. The step is
not part of SSP 1.0; it is written as the OSP annotation libcosim reads
(``osp:FixedStepAlgorithm baseStepSize`` on the default experiment, ``osp:StepSizeHint`` on a
component that steps every ``m`` base steps), and the orchestrator's own settings as an
``org.uuv-cosim`` annotation holding JSON: the sections of the scenario's own table
(:func:`~orchestration.scenario.scenario_table`: simulation, recording, metrics, events, plots
with their panels, each component's step multiple and ``direct_feedthrough``), which other tools
ignore and :mod:`orchestration.ssp_import` reads back through the same
:func:`~orchestration.scenario.parse_scenario`. The namespace prefixes are the conventional
``ssd``/``ssc``/``ssv`` because libcosim's and ecos's parsers match prefixed names literally.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import tempfile
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from .errors import ScenarioError
from .interface import Variable, read_model_description, read_units, value_text
from .scenario import Scenario, scenario_table
from .system import Instance, System, build_system

__all__ = ["FMU_MIME", "NS", "OSP_ANNOTATION", "SSD_NAME", "UUV_ANNOTATION", "ExportedSSP", "check_output_file",
           "check_ssp_destination", "export_ssp", "fmu_file_names", "safe_file_name", "scenario_annotation",
           "ssd_text"]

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
ANNOTATION_FORMAT = 2
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


def q(prefix: str, tag: str) -> str:
    """``{namespace}tag`` of a prefixed SSP element name."""
    return f"{{{NS[prefix]}}}{tag}"


def _num(x: float) -> str:
    """Shortest text that reads back as the same double."""
    return repr(float(x))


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


_UNSAFE = re.compile('[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069/\\\\:*?"<>|%#]')
"""Characters no exported file name holds: path separators, controls, what Windows or a URI reserves."""
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"{d}{i}" for d in ("COM", "LPT") for i in range(1, 10))}
MAX_MEMBER_BYTES = 120
"""The longest file name (UTF-8 bytes, before its suffix and a ``_N``) an export derives from a name."""


def safe_file_name(name: str, suffix: str = "") -> str:
    """A file name made of ``name`` (a component's, an FMU's stem) that is one plain file in any folder of an
    archive and on any file system: path separators, control characters and what Windows or a URI reserves
    (``: * ? " < > | % #``) as ``_``, leading and trailing dots and blanks removed (``../evil`` -> ``_evil``),
    a Windows device name prefixed with ``_``, cut to :data:`MAX_MEMBER_BYTES`; then ``suffix``.
    A name that needs none of this is kept as it is (``DP Controller``)."""
    safe = _UNSAFE.sub("_", name).strip(" .")
    safe = safe.encode()[:MAX_MEMBER_BYTES].decode(errors="ignore").rstrip(" .") or "_"
    if safe.partition(".")[0].upper() in _RESERVED:
        safe = "_" + safe
    return safe + suffix


def _unique_file(stem: str, suffix: str, taken: Callable[[str], bool]) -> str:
    """``<stem><suffix>`` (:func:`safe_file_name`), or the first of ``<stem>_2<suffix>``, ``<stem>_3<suffix>``, ...
    not ``taken`` (``taken`` sees the name in lower case: two names that differ only in case are one file on
    Windows and macOS)."""
    base = safe_file_name(stem)
    out, i = base + suffix, 2
    while taken(out.casefold()):
        out, i = f"{base}_{i}{suffix}", i + 1
    return out


def _unique(name: str, taken: Callable[[str], bool]) -> str:
    """``name``, or the first of ``<stem>_2<suffix>``, ``<stem>_3<suffix>``, ... not ``taken`` (suffix ``.fmu``)."""
    stem, suffix = (name[:-4], name[-4:]) if name.lower().endswith(".fmu") else (name, "")
    out, i = name, 2
    while taken(out):
        out, i = f"{stem}_{i}{suffix}", i + 1
    return out


class _Enumerations:
    """The ``ssc:Enumeration`` definitions the connectors refer to, collected while they are written.

    One entry per distinct definition (name and items); the FMU's type name is kept unless another
    FMU's different type of the same name took it first, then it is suffixed (:func:`_unique`).
    """

    def __init__(self) -> None:
        self.items: dict[str, tuple[tuple[str, int], ...]] = {}
        """SSD enumeration name -> ``(item name, value)`` in the FMU's order."""

    def name_of(self, fmu: Path, var: Variable, component: str) -> str:
        """The SSD name of the enumeration type of ``var`` (a variable of ``fmu``), its definition kept."""
        sv = next((v for v in read_model_description(fmu).modelVariables if v.name == var.name), None)
        declared = getattr(sv, "declaredType", None)
        if declared is None or not declared.items:
            raise ScenarioError(f"the Enumeration variable has no enumeration type with items in {fmu.name}",
                                component=component, variable=var.name)
        # FMI 1.0 items have no value attribute: fmpy numbers them 1, 2, ... as FMI 1.0 does
        items = tuple((str(i.name), int(i.value)) for i in declared.items)
        name = _unique(str(declared.name), lambda n: n in self.items and self.items[n] != items)
        self.items[name] = items
        return name

    def write(self, root: ET.Element) -> None:
        """``ssd:Enumerations`` (nothing when no connector uses one), to be placed after ``ssd:System``."""
        if not self.items:
            return
        enums = ET.SubElement(root, q("ssd", "Enumerations"))
        for name, items in self.items.items():
            e = ET.SubElement(enums, q("ssc", "Enumeration"), {"name": name})
            for item, value in items:
                ET.SubElement(e, q("ssc", "Item"), {"name": item, "value": str(value)})


def _type_element(parent: ET.Element, ns: str, var: Variable, *, value: Any = None, unit: bool = True,
                  enumeration: str | None = None) -> None:
    """The typed child (``ssc:Real``, ``ssv:Integer``, ...) of a connector or parameter.

    ``enumeration`` is the SSD name of an Enumeration connector's type; a value of an Enumeration
    variable is written as ``Integer`` (SSP's enumeration values are item names, FMI's the integers).
    """
    typ = var.ssp_type
    if typ is None:
        raise ScenarioError(f"variables of type {var.type} cannot be written to SSP", variable=var.name)
    attrs: dict[str, str] = {}
    if value is not None:
        if typ == "Enumeration":
            typ = "Integer"
        attrs["value"] = value_text(typ, value)
    elif typ == "Enumeration":
        if enumeration is None:
            raise ScenarioError("an Enumeration connector needs its enumeration's name", variable=var.name)
        attrs["name"] = enumeration
    if unit and typ == "Real" and var.unit:
        attrs["unit"] = var.unit
    ET.SubElement(parent, q(ns, typ), attrs)


def _parameter_set(name: str, values: Sequence[tuple[Variable, Any]]) -> ET.Element:
    ps = ET.Element(q("ssv", "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(ps, q("ssv", "Parameters"))
    for var, value in values:
        p = ET.SubElement(params, q("ssv", "Parameter"), {"name": var.name})
        _type_element(p, "ssv", var, value=value, unit=False)
    return ps


def _annotation(parent: ET.Element, kind: str) -> ET.Element:
    anns = parent.find(q("ssd", "Annotations"))
    if anns is None:
        anns = ET.SubElement(parent, q("ssd", "Annotations"))
    return ET.SubElement(anns, q("ssc", "Annotation"), {"type": kind})


def scenario_annotation(sc: Scenario, system: System | None = None) -> dict[str, Any]:
    """What the ``org.uuv-cosim`` annotation holds: the scenario's table without what the SSD carries.

    Components keep only ``step_multiple`` and ``direct_feedthrough`` (their FMUs, start values
    and connections are SSD elements). The inputs of connections with ``delay = true`` (of
    ``system``) are added to ``simulation.delay_inputs``, since SSP connections carry no delay.
    """
    table = scenario_table(sc, variants=False)
    if system is not None:
        delayed = {spec.index for spec in sc.connections if spec.delay}
        inputs = [c.dst.text for c in system.connections if c.spec_index in delayed]
        if inputs:
            sim = table["simulation"]
            sim["delay_inputs"] = [*sim.get("delay_inputs", []), *inputs]
    comps = {}
    for n, c in table.pop("components").items():
        kept = {k: c[k] for k in ("step_multiple", "direct_feedthrough") if k in c}
        if kept:
            comps[n] = kept
    table.pop("connections", None)
    return {"format": ANNOTATION_FORMAT, **table, "components": comps}


def fmu_file_names(system: System | Scenario) -> dict[str, str]:
    """Component -> file name of its FMU in an export: one name per distinct FMU file (resolved path),
    the file's own name unless an earlier distinct file took it, then ``<stem>_2.fmu``, ``<stem>_3.fmu``, ...

    The names of the ``.ssp``'s ``resources/`` and of the copies beside ``OspSystemStructure.xml``
    (:func:`orchestration.osp.export_osp`), so that the two exports of one system name the FMUs alike.
    A scenario gives the names of its system (known before any FMU is loaded).
    """
    fmus = system.fmus if isinstance(system, System) else {n: c.fmu for n, c in system.components.items()}
    by_file: dict[Path, str] = {}
    out: dict[str, str] = {}
    for n, path in fmus.items():
        fmu = path.resolve()
        if fmu not in by_file:
            used = {name.casefold() for name in by_file.values()}
            fmu_suffix = fmu.name.lower().endswith(".fmu") and len(fmu.name) > 4
            stem, suffix = (fmu.name[:-4], fmu.name[-4:]) if fmu_suffix else (fmu.name, "")
            by_file[fmu] = _unique_file(stem, suffix, used.__contains__)
        out[n] = by_file[fmu]
    return out


def _archive_names(system: System) -> dict[str, str]:
    """Component -> ``resources/<file>.fmu`` (:func:`fmu_file_names`)."""
    return {n: f"resources/{name}" for n, name in fmu_file_names(system).items()}


def _connectors(comp: ET.Element, n: str, system: System, units_used: set[str], connected: set[tuple[str, str]],
                enums: _Enumerations) -> None:
    """Inputs, outputs and the parameters with a start value, with their types and units.

    Enumeration variables only when a connection uses them (``connected``: ``(component, variable)``).
    """
    inst = system.instances[n]
    connectors = ET.SubElement(comp, q("ssd", "Connectors"))
    bound = {sv.variable.name for sv in inst.start_values}
    for v in inst.interface.variables.values():
        kind = v.causality if v.causality in ("input", "output") else None
        if kind is None and v.name in bound and v.causality == "parameter":
            kind = "parameter"
        if kind is None or v.ssp_type in (None, "Binary"):
            continue
        enumeration = None
        if v.ssp_type == "Enumeration":
            if (n, v.name) not in connected:
                continue
            enumeration = enums.name_of(system.fmus[n], v, n)
        attrs = {"name": v.name, "kind": kind}
        if v.description:
            attrs["description"] = v.description
        _type_element(ET.SubElement(connectors, q("ssd", "Connector"), attrs), "ssc", v, enumeration=enumeration)
        if v.unit and v.kind == "real":
            units_used.add(v.unit)
    if not len(connectors):
        comp.remove(connectors)


def _bindings(comp: ET.Element, n: str, inst: Instance, parameter_set: str, parameter_files: bool,
              ssv_files: dict[str, str]) -> None:
    values = [(sv.variable, sv.value) for sv in inst.start_values]
    if not values:
        return
    bindings = ET.SubElement(comp, q("ssd", "ParameterBindings"))
    ps = _parameter_set(parameter_set, values)
    if parameter_files:  # one plain file of resources/ per component, whatever its name ("../x", "a/b")
        used = {p.casefold() for p in ssv_files}
        path = "resources/" + _unique_file(n, ".ssv", lambda name: f"resources/{name}" in used)
        ET.SubElement(bindings, q("ssd", "ParameterBinding"), {"type": "application/x-ssp-parameter-set",
                                                               "source": path})
        ssv_files[path] = _xml(ps)
    else:
        ET.SubElement(ET.SubElement(bindings, q("ssd", "ParameterBinding")), q("ssd", "ParameterValues")).append(ps)


def _units(root: ET.Element, system: System, units_used: set[str]) -> None:
    """``ssd:Units``: the definitions of the units used, from the FMUs' model descriptions."""
    if not units_used:
        return
    defs: dict[str, dict[str, float]] = {}
    for fmu in system.fmus.values():
        for name, exps in read_units(fmu).items():
            defs.setdefault(name, exps)
    units_el = ET.SubElement(root, q("ssd", "Units"))
    for name in sorted(units_used):
        u = ET.SubElement(units_el, q("ssc", "Unit"), {"name": name})
        ET.SubElement(u, q("ssc", "BaseUnit"), {k: (str(int(v)) if k in _BASE_UNITS else _num(v))
                                                for k, v in defs.get(name, {}).items()})


def _elements(system_el: ET.Element, system: System, sources: Mapping[str, str], parameter_set: str,
              parameter_files: bool, enums: _Enumerations) -> tuple[set[str], dict[str, str]]:
    """``ssd:Elements`` and ``ssd:Connections``; the units used and the ``.ssv`` files written.

    The enumerations the connectors use are added to ``enums``.
    """
    elements = ET.SubElement(system_el, q("ssd", "Elements"))
    units_used: set[str] = set()
    ssv_files: dict[str, str] = {}
    connected = {(r.component, r.variable.name) for c in system.connections for r in (c.src, c.dst)}
    for n, inst in system.instances.items():
        comp = ET.SubElement(elements, q("ssd", "Component"), {"name": n, "type": FMU_MIME, "source": sources[n]})
        if system.scenario.components[n].description:
            comp.set("description", system.scenario.components[n].description)
        _connectors(comp, n, system, units_used, connected, enums)
        _bindings(comp, n, inst, parameter_set, parameter_files, ssv_files)
        if inst.step_multiple != 1:
            ann = _annotation(comp, OSP_ANNOTATION)
            ET.SubElement(ann, q("osp", "StepSizeHint"), {"value": _num(inst.step_multiple * system.h)})
    if system.connections:
        conns = ET.SubElement(system_el, q("ssd", "Connections"))
        for c in system.connections:
            el = ET.SubElement(conns, q("ssd", "Connection"), {
                "startElement": c.src.component, "startConnector": c.src.variable.name,
                "endElement": c.dst.component, "endConnector": c.dst.variable.name})
            if c.transformed:  # the factor and offset replace any unit conversion, as in the scenario
                el.set("suppressUnitConversion", "true")
                ET.SubElement(el, q("ssc", "LinearTransformation"), {"factor": _num(c.factor),
                                                                     "offset": _num(c.offset)})
    return units_used, ssv_files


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
        Write each component's values to ``resources/<component>.ssv`` (:func:`safe_file_name`) instead of inline.
    fmu_sources : mapping, optional
        Component -> ``source`` URI (default ``resources/<file>.fmu``).

    Returns
    -------
    (ssd, ssv_files)
        The SSD text and a mapping of archive path -> ``.ssv`` text.
    """
    sc = system.scenario
    sources = dict(fmu_sources or _archive_names(system))
    root = ET.Element(q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": sc.name, "generationTool": "uuv-cosim",
        "generationDateAndTime": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z"),
    })
    if sc.description:
        root.set("description", sc.description)
    system_el = ET.SubElement(root, q("ssd", "System"), {"name": sc.name.replace(":", "_")})
    enums = _Enumerations()
    units_used, ssv_files = _elements(system_el, system, sources, parameter_set, parameter_files, enums)
    enums.write(root)
    _units(root, system, units_used)
    exp = ET.SubElement(root, q("ssd", "DefaultExperiment"), {"startTime": _num(system.t0),
                                                              "stopTime": _num(system.stop)})
    alg = ET.SubElement(_annotation(exp, OSP_ANNOTATION), q("osp", "Algorithm"))
    ET.SubElement(alg, q("osp", "FixedStepAlgorithm"), {"baseStepSize": _num(system.h)})
    extras = ET.SubElement(_annotation(root, UUV_ANNOTATION), q("uuv", "Scenario"))
    extras.text = json.dumps(scenario_annotation(sc, system), sort_keys=True)
    return _xml(root), ssv_files


def _xml(el: ET.Element) -> str:
    ET.indent(el, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(el, encoding="unicode") + "\n"


def _existing_ancestor(path: Path) -> Path:
    """The nearest existing ancestor of ``path`` (itself excluded)."""
    return next(p for p in path.parents if p.exists() or p.is_symlink())


def check_output_file(path: str | Path, *, overwrite: bool = False, what: str = "output file",
                      option: str = "--out") -> Path:
    """Check, writing nothing, that the file ``path`` can be written: the absolute path.

    Refused (:class:`~orchestration.errors.ScenarioError`, naming the file): ``path`` is a folder; a
    parent is a file; the folder it goes in cannot be created or written (tried with a temporary file,
    removed at once); the file exists and not ``overwrite``.
    """
    p = Path(path).expanduser().absolute()
    if p.is_dir():
        raise ScenarioError(f"{what} is an existing folder; expected a file path ({option})", file=str(p))
    ancestor = _existing_ancestor(p)
    if not ancestor.is_dir():
        raise ScenarioError(f"{what} cannot be created: {ancestor} is a file, not a folder ({option})",
                            file=str(p))
    if (p.exists() or p.is_symlink()) and not overwrite:
        raise ScenarioError(f"{what} already exists; pass --overwrite to replace it, or choose another {option}",
                            file=str(p))
    try:
        fd, probe = tempfile.mkstemp(dir=ancestor, prefix=".uuv-cosim-probe-")
    except OSError as exc:
        raise ScenarioError(f"{what} cannot be written in {ancestor}: {exc.strerror or exc} ({option})",
                            file=str(p)) from exc
    os.close(fd)
    os.unlink(probe)
    return p


def check_ssp_destination(dest: str | Path, *, overwrite: bool = False) -> Path:
    """Check, writing nothing, that the SSP archive ``dest`` can be written (:func:`check_output_file`; it
    must end in ``.ssp``): the absolute path."""
    dest = Path(dest)
    if dest.suffix.lower() != ".ssp":
        raise ScenarioError(f"the SSP archive must end in .ssp, got '{dest.name}'", file=str(dest))
    return check_output_file(dest, overwrite=overwrite, what="SSP archive")


def export_ssp(scenario: Scenario | System, dest: str | Path, *, parameter_set: str = "default",
               parameter_files: bool = False, overwrite: bool = True) -> ExportedSSP:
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
    overwrite : bool
        Replace an existing ``dest`` (else it is refused, before the FMUs are read).

    Returns
    -------
    ExportedSSP

    Raises
    ------
    ScenarioError
        ``dest`` cannot be written (:func:`check_ssp_destination`), the scenario does not resolve, or a
        start value has a type SSP cannot carry.
    """
    check_ssp_destination(dest, overwrite=overwrite)
    system = scenario if isinstance(scenario, System) else build_system(scenario, emit_warnings=False)
    dest = Path(dest)
    sources = _archive_names(system)
    ssd, ssv = ssd_text(system, parameter_set=parameter_set, parameter_files=parameter_files, fmu_sources=sources)
    tmp = dest.with_suffix(".ssp.part")
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_NAME, ssd)
            for path, text in ssv.items():
                z.writestr(path, text)
            for arc in sorted(set(sources.values())):
                z.write(system.fmu(next(n for n, a in sources.items() if a == arc)), arc)
        tmp.replace(dest)
    except OSError as exc:
        raise ScenarioError(f"SSP archive cannot be written: {exc.strerror or exc}", file=str(dest)) from exc
    finally:
        tmp.unlink(missing_ok=True)
    return ExportedSSP(dest.resolve(), ssd, sources, parameter_set, system.h)
