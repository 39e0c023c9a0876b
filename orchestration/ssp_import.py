"""SSP 1.0 import: an ``.ssd`` file, a folder holding one, or an ``.ssp`` archive -> a Scenario.

The SSD is read into a scenario *table* (the same TOML document a scenario file is, see
:func:`~orchestration.scenario.scenario_table`) and given to
:func:`~orchestration.scenario.parse_scenario`, so that everything read from an SSP gets the
checks of a scenario file, and the orchestrator's load-time checks and run apply unchanged.
An ``.ssp`` archive is extracted to a temporary folder removed when the process ends
(:mod:`orchestration.process_exit`); a member with a ``..`` part, or a ``source`` that leaves the archive
(``..``, an absolute path), is refused, and messages name its files ``ARCHIVE!member``, never the folder.
The ``org.uuv-cosim`` annotation's JSON is checked for its structure (:func:`_check_annotation`) before
any of it is used; numbers of attributes are finite xs:doubles (:func:`~orchestration.ssp_structure.xml_number`).

Supported: components of FMI 1.0/2.0/3.0 co-simulation FMUs, their connectors (types and units
checked against the FMUs), connections between components, parameter bindings (inline
``ssv:ParameterSet`` or an ``.ssv`` file, with ``prefix``; Real, Integer, Boolean, String values)
at component and system level, the default experiment, the OSP step annotations (libcosim) and
the ``org.uuv-cosim`` annotation of :mod:`orchestration.ssp` (simulation settings, recording,
metrics, events, plots with panels, step multiples). Options given to :func:`import_ssp`
(``step``, ``algorithm``, ``stop``, ``set_values``, ...) apply on top. Everything else (nested
systems, signal dictionaries, connections to system connectors, transformations, parameter
mappings) is refused with an error naming the element, never silently dropped.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET

from .checks import unsafe_member
from .errors import ScenarioError, ScenarioWarning, suggest
from .interface import SSP_KIND, TEXT_VALUE, FMUInterface, load_interface, read_units
from .names import format_name
from .observers import SSP_EXTRACTION_PREFIX
from .process_exit import temporary_folder
from .scenario import Scenario, apply_overrides, parse_scenario, whole_steps
from .ssp import FMU_MIME, NS, OSP_ANNOTATION, SSD_NAME, UUV_ANNOTATION, q
from .ssp_structure import (
    Flat,
    Node,
    flatten,
    resolve_connections,
    shown,
    xml_child,
    xml_children,
    xml_local,
    xml_number,
    xml_value,
)

__all__ = ["import_ssp", "is_ssp_path", "ssp_table"]


def _is(el: ET.Element, prefix: str, name: str) -> bool:
    return el.tag == q(prefix, name)


def _float_attr(el: ET.Element, key: str, file: str, where: str, *, positive: bool = False) -> float | None:
    """The finite number of attribute ``key`` of ``el`` (> 0 when ``positive``; :func:`xml_number`), None if absent."""
    text = el.get(key)
    return None if text is None else xml_number(text, f"{where} {key}", file, variable=key, positive=positive)


def _resolve_source(uri: str, base: Path, file: str, comp: str | None, archive: Path | None = None) -> Path:
    """The file a ``source`` URI names, relative to ``base`` (the SSD's folder); in an ``.ssp`` (``archive``: its
    extraction folder) one of the archive's members (:func:`_archive_member`)."""
    parsed = urlparse(uri)
    if parsed.scheme in ("", "file") or (len(parsed.scheme) == 1 and uri[1:3] in (":\\", ":/")):
        path = Path(unquote(parsed.path)) if parsed.scheme == "file" else Path(uri)
        path = path if path.is_absolute() else (base / path)
        if archive is not None:
            return _archive_member(uri, path, archive, file, comp)
        if not path.is_file():
            raise ScenarioError(f"source '{uri}' not found ({path})", file=file, component=comp, variable="source")
        return path.resolve()
    raise ScenarioError(f"source '{uri}': only relative paths and file: URIs are supported", file=file,
                        component=comp, variable="source")


def _archive_member(uri: str, path: Path, archive: Path, file: str, comp: str | None) -> Path:
    """``path``, what the ``source`` ``uri`` of an SSD in an archive names, if it is a file of the archive: a
    source that leaves it (``..``, an absolute path, a ``file:`` URI) or names no member refused in one line,
    with the nearest members, never naming the temporary folder the archive is extracted to."""
    root = archive.resolve()
    target = path.resolve()
    if not target.is_relative_to(root):
        raise ScenarioError(f"source '{uri}' points outside the archive (a source in an .ssp names one of its "
                            "members, relative to the SSD)", file=file, component=comp, variable="source")
    if not target.is_file():
        members = [m.relative_to(root).as_posix() for m in root.rglob("*") if m.is_file()]
        alike = [m for m in members if PurePosixPath(m).suffix.lower() == PurePosixPath(uri).suffix.lower()]
        raise ScenarioError(f"source '{uri}' is not a file of the archive", file=file, component=comp,
                            variable="source", suggestions=suggest(uri, alike or members))
    return target


MAX_ARCHIVE_BYTES = 4 * 2**30
"""The largest uncompressed content of an ``.ssp`` archive that is extracted (a few FMUs hold tens of MB; an
archive of 3 MB that expands to 1 GiB of zeros is a zip bomb)."""


def _check_archive_size(path: Path) -> None:
    """Refuse an archive whose members expand beyond :data:`MAX_ARCHIVE_BYTES` or the free space of the temporary
    folder, before anything is extracted."""
    import shutil
    import tempfile

    try:
        with zipfile.ZipFile(path) as z:
            total = sum(info.file_size for info in z.infolist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise ScenarioError(f"not a readable SSP archive: {exc}", file=str(path)) from exc
    try:
        free = shutil.disk_usage(tempfile.gettempdir()).free
    except OSError:
        free = None
    limit = MAX_ARCHIVE_BYTES if free is None else min(MAX_ARCHIVE_BYTES, free)
    if total > limit:
        raise ScenarioError(f"the archive expands to {total / 2**20:.0f} MiB, more than the {limit / 2**20:.0f} MiB "
                            "it may take (the free space of the temporary folder, at most "
                            f"{MAX_ARCHIVE_BYTES // 2**30} GiB)", file=str(path))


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
    if path.suffix.lower() == ".ssp" and not zipfile.is_zipfile(path):
        raise ScenarioError("not an SSP archive: an .ssp file is a zip archive (this one is not, or is corrupt)",
                            file=str(path))
    if zipfile.is_zipfile(path):
        _check_archive_size(path)
        tmp = temporary_folder(SSP_EXTRACTION_PREFIX)
        with zipfile.ZipFile(path) as z:
            # a member with a '..' part is refused even when it stays inside: zipfile would extract it elsewhere
            if (member := unsafe_member(z.namelist())) is not None:
                raise ScenarioError(f"archive member '{member}' has a '..' part or is absolute (a zip-slip entry: "
                                    "nothing is extracted)", file=str(path))
            z.extractall(tmp)
        ssd = tmp / SSD_NAME
        if not ssd.is_file():
            raise ScenarioError(f"the archive has no {SSD_NAME} at its root", file=str(path))
        return ssd, tmp
    return path, path.parent


def _parse_value(p: ET.Element, file: str, where: str) -> tuple[str, Any]:
    """(SSP type, value) of an ``ssv:Parameter``."""
    for child in p:
        uri, typ = xml_local(child.tag)
        if uri != NS["ssv"] or typ in ("Annotations",):
            continue
        text = child.get("value")
        if text is None:
            raise ScenarioError(f"{where}: ssv:{typ} has no value", file=file, variable=p.get("name"))
        try:
            if typ in TEXT_VALUE:
                return typ, xml_value(typ, text)
        except ValueError as exc:
            raise ScenarioError(f"{where}: ssv:{typ} value \"{shown(text)}\" is not valid", file=file,
                                variable=p.get("name")) from exc
        raise ScenarioError(f"{where}: parameters of type ssv:{typ} are not supported (Real, Integer, Boolean, "
                            "String are)", file=file, variable=p.get("name"))
    raise ScenarioError(f"{where}: parameter has no type element (ssv:Real, ...)", file=file,
                        variable=p.get("name"))


def _label(path: Path, file: str, archive: Path | None) -> str:
    """How a message names ``path``: itself, or ``ARCHIVE!member`` for a file of an ``.ssp`` (``archive``: its
    extraction folder, a temporary folder; ``file``: ``ARCHIVE!SystemStructure.ssd``)."""
    root = archive.resolve() if archive is not None else None
    if root is None or not path.resolve().is_relative_to(root):
        return str(path)
    return f"{file.rsplit('!', 1)[0]}!{path.resolve().relative_to(root).as_posix()}"


def _read_ssv(source: str, base: Path, file: str, where: str, archive: Path | None) -> tuple[ET.Element, str]:
    """The ``ssv:ParameterSet`` of the ``.ssv`` file a binding's ``source`` names, and its name for messages."""
    # the component named once in the message (``where`` is "component 'X'" or the system's label)
    owner = where.removeprefix("component '").removesuffix("'") if where.startswith("component '") else None
    ssv = _resolve_source(source, base, file, owner, archive)
    src = _label(ssv, file, archive)
    try:
        ps = ET.parse(ssv).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(f"not valid XML: {exc}", file=src) from exc
    if not _is(ps, "ssv", "ParameterSet"):
        raise ScenarioError(f"the root element is {ps.tag}, expected ssv:ParameterSet", file=src)
    return ps, src


def _parameter_bindings(el: ET.Element, base: Path, file: str, where: str,
                        archive: Path | None = None) -> list[tuple[str, str, Any, str]]:
    """(name with prefix, SSP type, value, where) of every parameter bound on ``el`` (``.ssv`` files in
    ``archive``, the extraction folder of an ``.ssp``, when given)."""
    out: list[tuple[str, str, Any, str]] = []
    bindings = xml_child(el, "ssd", "ParameterBindings")
    if bindings is None:
        return out
    for i, b in enumerate(xml_children(bindings, "ssd", "ParameterBinding"), start=1):
        here = f"{where} ParameterBinding #{i}"
        if xml_child(b, "ssd", "ParameterMapping") is not None:
            raise ScenarioError(f"{here}: ssd:ParameterMapping is not supported", file=file)
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            raise ScenarioError(f"{here}: binding type '{btype}' is not supported", file=file)
        inline = xml_child(b, "ssd", "ParameterValues")
        if inline is not None:
            ps = xml_child(inline, "ssv", "ParameterSet")
            src = file
        elif source := b.get("source"):
            if b.get("sourceBase", "SSD") != "SSD":
                raise ScenarioError(f"{here}: sourceBase='{b.get('sourceBase')}' is not supported", file=file)
            ps, src = _read_ssv(source, base, file, where, archive)
        else:
            raise ScenarioError(f"{here}: needs a source attribute or ssd:ParameterValues", file=file)
        if ps is None:
            raise ScenarioError(f"{here}: ssd:ParameterValues holds no ssv:ParameterSet", file=file)
        params = xml_child(ps, "ssv", "Parameters")
        prefix = b.get("prefix", "")
        for p in xml_children(params, "ssv", "Parameter") if params is not None else []:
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
        uri, typ = xml_local(child.tag)
        if uri != NS["ssc"]:
            continue
        if typ in SSP_KIND and SSP_KIND[typ] != var.kind:
            raise ScenarioError(f"connector type ssc:{typ} does not match the FMU variable's type {var.type}",
                                file=file, component=comp, variable=name)
        unit = child.get("unit")
        if unit and var.unit and unit != var.unit:
            warnings.warn(f"{file}: component '{comp}': connector '{name}' is in {unit} but the FMU variable "
                          f"is in {var.unit} (no conversion is made)", ScenarioWarning, stacklevel=4)


def _osp_annotations(el: ET.Element | None) -> list[ET.Element]:
    """The ``com.opensimulationplatform`` annotations of an element."""
    anns = xml_child(el, "ssd", "Annotations") if el is not None else None
    return [a for a in (xml_children(anns, "ssc", "Annotation") if anns is not None else [])
            if a.get("type") == OSP_ANNOTATION]


def _osp_base_step(exp: ET.Element | None, file: str) -> float | None:
    """``osp:FixedStepAlgorithm baseStepSize`` of the default experiment, s."""
    for a in _osp_annotations(exp):
        alg = xml_child(a, "osp", "Algorithm")
        fixed = xml_child(alg, "osp", "FixedStepAlgorithm") if alg is not None else None
        if fixed is not None and fixed.get("baseStepSize") is not None:
            return _float_attr(fixed, "baseStepSize", file, "osp:FixedStepAlgorithm", positive=True)
    return None


def _osp_step_hint(comp: ET.Element, file: str) -> float | None:
    """``osp:StepSizeHint value`` of a component, s."""
    for a in _osp_annotations(comp):
        hint = xml_child(a, "osp", "StepSizeHint")
        if hint is not None and hint.get("value") is not None:
            return _float_attr(hint, "value", file, "osp:StepSizeHint", positive=True)
    return None


_NOT_JSON = f"annotation {UUV_ANNOTATION}: not valid JSON"
_JSON_KINDS: tuple[tuple[type | tuple[type, ...], str], ...] = (
    (bool, "a boolean"), ((int, float), "a number"), (str, "a string"), (list, "an array"),
    (dict, "a table (an object)"))
_SECTIONS: dict[int, dict[str, type]] = {
    2: {"name": str, "description": str, "simulation": dict, "components": dict, "recording": dict,
        "metrics": list, "plots": list, "events": list},
    1: {"name": str, "description": str, "simulation": dict, "step_multiple": dict, "direct_feedthrough": dict,
        "recording": list, "metrics": list, "plots": list, "events": list},
}
"""Format of the ``org.uuv-cosim`` annotation -> the sections it reads -> the JSON type of each (null: absent)."""
_ENTRIES = ("components", "metrics", "plots", "events")
"""Sections whose every entry (a value of the object, an item of the array) is an object."""
_COMPONENT_KEYS = ("step_multiple", "direct_feedthrough")
"""What the annotation gives a component (the SSD gives its FMU, start values and connections)."""
MAX_ANNOTATION_DEPTH = 32
"""The deepest nesting of the annotation's values (a plot's panel's signal is 5 deep)."""


def _json_kind(value: Any) -> str:
    """What a decoded JSON value is, in words: "a string", "an array", "null"; a number as itself."""
    kind = next((name for types, name in _JSON_KINDS if isinstance(value, types)), "null")
    return f"the number {shown(repr(value))}" if kind == "a number" else kind


def _wrong(path: str, expected: str, value: Any, file: str) -> ScenarioError:
    """An annotation's value at JSON ``path`` ('' for the whole) that is not what is ``expected``."""
    what = f"'{path}' must be" if path else "its JSON must be"
    return ScenarioError(f"annotation {UUV_ANNOTATION}: {what} {expected}, not {_json_kind(value)}", file=file)


def _decode(text: str, file: str) -> Any:
    """The annotation's JSON decoded; text that is not JSON, nested too deeply for Python's decoder, or with a
    number of more digits than Python reads refused in one line."""
    try:
        return json.loads(text)
    except RecursionError:
        raise ScenarioError(f"{_NOT_JSON}: arrays or objects nested too deeply", file=file) from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{_NOT_JSON}: {exc}", file=file) from None
    except ValueError:  # an integer longer than int() reads (sys.get_int_max_str_digits)
        raise ScenarioError(f"{_NOT_JSON}: a number has more than {sys.get_int_max_str_digits()} digits",
                            file=file) from None


def _uuv_extras(root: ET.Element, file: str) -> dict[str, Any]:
    """The ``org.uuv-cosim`` annotation's object, decoded and its structure checked (:func:`_check_annotation`)."""
    anns = xml_child(root, "ssd", "Annotations")
    for a in xml_children(anns, "ssc", "Annotation") if anns is not None else []:
        if a.get("type") == UUV_ANNOTATION:
            s = xml_child(a, "uuv", "Scenario")
            if s is not None and s.text:
                return _check_annotation(_decode(s.text, file), file)
    return {}


def _finite(value: Any, positive: bool = False) -> bool:
    """True for a JSON number (not a boolean) that is finite (and > 0 when ``positive``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value)) and (value > 0 or not positive)
    except OverflowError:  # an integer of hundreds of digits
        return False


def _check_sections(x: Mapping[str, Any], fmt: int, file: str) -> None:
    """Each section of the annotation of format ``fmt`` of its JSON type (:data:`_SECTIONS`), the entries of
    :data:`_ENTRIES` objects."""
    words = {t: w for t, w in _JSON_KINDS if isinstance(t, type)}
    for key, typ in _SECTIONS[fmt].items():
        value = x.get(key)
        if value is not None and not isinstance(value, typ):
            raise _wrong(key, words[typ], value, file)
        if value is None or key not in _ENTRIES:
            continue
        for path, entry in _entries(key, value):
            if not isinstance(entry, dict):
                raise _wrong(path, "a table (an object)", entry, file)


def _entries(path: str, value: Any) -> list[tuple[str, Any]]:
    """(JSON path, value) of each entry of an object (``path.key``) or an array (``path[i]``)."""
    if isinstance(value, dict):
        return [(f"{path}.{k}" if path else str(k), v) for k, v in value.items()]
    return [(f"{path}[{i}]", v) for i, v in enumerate(value)] if isinstance(value, list) else []


def _check_values(x: Any, file: str) -> None:
    """No value of the annotation nested deeper than :data:`MAX_ANNOTATION_DEPTH` nor an integer beyond 64 bits
    (what a scenario file, TOML, can hold; the checks of a scenario's values assume it)."""
    stack: list[tuple[str, Any, int]] = [("", x, 0)]
    while stack:
        path, value, depth = stack.pop()
        if depth > MAX_ANNOTATION_DEPTH:
            raise ScenarioError(f"annotation {UUV_ANNOTATION}: '{shown(path)}' is nested more than "
                                f"{MAX_ANNOTATION_DEPTH} levels deep", file=file)
        if isinstance(value, int) and not isinstance(value, bool) and not -2**63 <= value < 2**63:
            raise ScenarioError(f"annotation {UUV_ANNOTATION}: '{shown(path)}' is an integer beyond 64 bits, "
                                f"{shown(str(value))}", file=file)
        stack += [(p, v, depth + 1) for p, v in _entries(path, value)]


def _check_annotation(x: Any, file: str) -> dict[str, Any]:
    """``x``, the annotation's decoded JSON, if it is an object of format 1 or 2 whose sections have their
    types (:func:`_check_sections`), whose components give only :data:`_COMPONENT_KEYS`, and whose simulation
    start, stop and step are finite numbers (the step > 0). What the sections hold beyond that is checked as a
    scenario file's is (:func:`~orchestration.scenario.parse_scenario`)."""
    if not isinstance(x, dict):
        raise _wrong("", "a table (an object)", x, file)
    fmt = x.get("format", 1)
    if isinstance(fmt, bool) or not isinstance(fmt, int) or fmt not in _SECTIONS:
        raise ScenarioError(f"annotation {UUV_ANNOTATION}: format {shown(json.dumps(fmt))} is not supported (1 "
                            "and 2 are)", file=file, variable="format")
    _check_values(x, file)
    _check_sections(x, fmt, file)
    for n, extra in (x.get("components") or {}).items() if fmt == 2 else ():
        for k in extra:
            if k not in _COMPONENT_KEYS:
                raise ScenarioError(f"annotation {UUV_ANNOTATION}: 'components.{n}.{k}' is not read from the "
                                    f"annotation (only {' and '.join(_COMPONENT_KEYS)} are; the SSD gives the rest)",
                                    file=file, suggestions=suggest(k, _COMPONENT_KEYS))
    for key in ("start", "stop", "step"):
        value = (x.get("simulation") or {}).get(key)
        if value is not None and not _finite(value, positive=key == "step"):
            raise _wrong(f"simulation.{key}", "a finite number" + (" > 0" if key == "step" else "") + " (seconds)",
                         value, file)
    return x


def _extras(root: ET.Element, file: str) -> dict[str, Any]:
    """The ``org.uuv-cosim`` annotation as sections of a scenario table (format 1 converted)."""
    x = _uuv_extras(root, file)
    if not x:
        return {}
    if x.get("format", 1) == 1:
        comps: dict[str, dict[str, Any]] = {}
        for n, m in (x.get("step_multiple") or {}).items():
            comps.setdefault(n, {})["step_multiple"] = m
        for n, d in (x.get("direct_feedthrough") or {}).items():
            comps.setdefault(n, {})["direct_feedthrough"] = d
        x = {**x, "components": comps,
             "recording": {"signals": x["recording"]} if x.get("recording") is not None else None,
             "metrics": [{k: v for k, v in m.items() if v is not None and v != ""} for m in x.get("metrics") or []],
             "plots": [{k: v for k, v in p.items() if v != ""} for p in x.get("plots") or []]}
    return {k: v for k, v in x.items() if k in ("name", "description", "simulation", "components", "recording",
                                                 "metrics", "plots", "events") and v is not None}


def _merge_components(comps: dict[str, dict[str, Any]], extras: Mapping[str, Mapping[str, Any]], file: str) -> None:
    """The annotation's settings of each component (step multiple, direct feedthrough) added to its table; a
    component the SSD does not have refused, with the nearest names."""
    for n, extra in extras.items():
        if n not in comps:
            raise ScenarioError(f"annotation {UUV_ANNOTATION}: 'components.{n}' is not a component of the SSD",
                                file=file, suggestions=suggest(n, comps))
        comps[n].update(extra)


def _read_root(given: Path) -> tuple[ET.Element, Path, str, bytes, Path | None]:
    """(root element, SSD file, its name for messages, its bytes, the archive's extraction folder or None) of an
    ``.ssd``, a folder or an ``.ssp``."""
    ssd, base = _open(given)
    archive = base if given.is_file() and given != ssd else None
    file = str(given) if given == ssd else f"{given}!{ssd.relative_to(base)}" if given != base else str(ssd)
    raw = ssd.read_bytes()
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise ScenarioError(f"not valid XML: {exc}", file=file) from exc
    if not _is(root, "ssd", "SystemStructureDescription"):
        uri, name = xml_local(root.tag)
        raise ScenarioError(f"root element is '{name}' in namespace '{uri or 'none'}', expected "
                            f"SystemStructureDescription in {NS['ssd']}", file=file)
    version = root.get("version", "")
    if version != "1.0":
        raise ScenarioError(f"SSP version '{version}' is not supported (1.0 is)", file=file, variable="version")
    return root, ssd, file, raw, archive


def _components(flat: Flat, folder: Path, file: str, archive: Path | None) -> dict[str, tuple[ET.Element, Path]]:
    """Component (qualified) name -> (element, FMU file), in SSD order."""
    comps: dict[str, tuple[ET.Element, Path]] = {}
    for name, el in flat.components.items():
        ctype = el.get("type", FMU_MIME)
        if ctype != FMU_MIME:
            raise ScenarioError(f"component type '{ctype}' is not supported ({FMU_MIME} is)", file=file,
                                component=name)
        source = el.get("source")
        if not source:
            raise ScenarioError("component has no source", file=file, component=name, variable="source")
        comps[name] = (el, _resolve_source(source, folder, file, name, archive))
    if not comps:
        raise ScenarioError("the system has no components", file=file)
    return comps


def _split_qualified(pname: str, prefix: str, comps: Mapping[str, Any]) -> tuple[str, str] | None:
    """``(component, variable)`` of a parameter ``<component>.<variable>`` bound on system ``prefix``."""
    base = f"{prefix}." if prefix else ""
    known = [c for c in comps if c.startswith(base) and pname.startswith(c[len(base):] + ".")]
    if not known:
        return None
    comp = max(known, key=len)
    return comp, pname[len(comp) - len(base) + 1:]


def _bind(values: dict[str, Any], comp: str, itf: FMUInterface, name: str, typ: str, value: Any, file: str,
          where: str) -> None:
    """A bound parameter value, its SSP type checked against the FMU variable."""
    if name not in itf.variables:
        raise ScenarioError(f"{where}: parameter '{name}' is not a variable of the FMU ({itf.model_name})",
                            file=file, component=comp, variable=name,
                            suggestions=suggest(name, itf.names("parameter") + itf.names("input")))
    var = itf.variables[name]
    kind = SSP_KIND.get(typ)
    if var.kind == "real" and kind == "integer":
        value = float(value)  # an integer literal for a Real parameter
    elif kind != var.kind:
        raise ScenarioError(f"{where}: ssv:{typ} value for the {var.type} variable", file=file, component=comp,
                            variable=name)
    if var.kind == "real" and not math.isfinite(value):
        raise ScenarioError(f"{where}: value {value!r} is not finite", file=file, component=comp, variable=name)
    values[name] = value


def _interfaces(comps: Mapping[str, tuple[ET.Element, Path]], file: str,
                archive: Path | None = None) -> dict[str, FMUInterface]:
    """Each component's interface, its connectors checked against it."""
    interfaces: dict[str, FMUInterface] = {}
    for n, (el, fmu) in comps.items():
        try:
            interfaces[n] = load_interface(fmu)
        except ScenarioError as exc:
            raise ScenarioError(exc.detail + f" ({_label(fmu, file, archive)})", file=file, component=n,
                                variable="source") from exc
        for conn in xml_children(xml_child(el, "ssd", "Connectors"), "ssd", "Connector"):
            _check_connector(interfaces[n], conn, file, n)
    return interfaces


def _component_tables(flat: Flat, comps: Mapping[str, tuple[ET.Element, Path]],
                      interfaces: Mapping[str, FMUInterface], folder: Path, file: str,
                      archive: Path | None = None) -> dict[str, dict[str, Any]]:
    """``components`` of the table: FMU, description, bound start values (component, then system levels)."""
    values: dict[str, dict[str, Any]] = {n: {} for n in comps}
    for n, (el, _) in comps.items():
        for pname, typ, value, where in _parameter_bindings(el, folder, file, f"component '{n}'", archive):
            _bind(values[n], n, interfaces[n], pname, typ, value, file, where)
    for prefix, system_el in flat.systems.items():
        label = f"system '{prefix}'" if prefix else "system"
        for pname, typ, value, where in _parameter_bindings(system_el, folder, file, label, archive):
            parts = _split_qualified(pname, prefix, comps)
            if parts is None:
                raise ScenarioError(f"{where}: system-level parameter '{pname}' must be named "
                                    "'<component>.<variable>'", file=file, variable=pname,
                                    suggestions=suggest(pname.partition(".")[0], comps))
            _bind(values[parts[0]], parts[0], interfaces[parts[0]], parts[1], typ, value, file, where)
    out: dict[str, dict[str, Any]] = {}
    for n, (el, fmu) in comps.items():
        t: dict[str, Any] = {"fmu": str(fmu), "start_values": values[n]}
        if el.get("description"):
            t["description"] = el.get("description")
        out[n] = t
    return out


def _units(root: ET.Element, interfaces: Mapping[str, FMUInterface], file: str) -> dict[str, dict[str, float]]:
    """Unit name -> SI exponents, factor, offset: the SSD's ``ssd:Units``, then the FMUs' definitions."""
    units: dict[str, dict[str, float]] = {}
    for u in xml_children(xml_child(root, "ssd", "Units"), "ssc", "Unit"):
        base = xml_child(u, "ssc", "BaseUnit")
        where = f"ssc:Unit '{u.get('name', '')}' ssc:BaseUnit"
        units[u.get("name", "")] = {k: xml_number(v, f"{where} {k}", file, variable=k, positive=k == "factor")
                                    for k, v in (base.attrib if base is not None else {}).items()}
    for itf in interfaces.values():
        if itf.path is not None:
            for name, exps in read_units(itf.path).items():
                units.setdefault(name, exps)
    return units


def _connector_unit(el: ET.Element | None, name: str) -> str | None:
    for conn in xml_children(xml_child(el, "ssd", "Connectors"), "ssd", "Connector"):
        if conn.get("name") == name:
            typed = next((c for c in conn if xml_local(c.tag)[0] == NS["ssc"]), None)
            return typed.get("unit") if typed is not None else None
    return None


def _connection_tables(root: ET.Element, flat: Flat, interfaces: Mapping[str, FMUInterface], file: str
                       ) -> list[dict[str, Any]]:
    """``connections`` of the table: component to component, with the composed factor and offset."""
    def unit_of(node: Node) -> str | None:
        kind, name, connector = node
        if kind == "s":
            return _connector_unit(flat.systems.get(name), connector)
        var = interfaces[name].variables.get(connector)
        return _connector_unit(flat.components[name], connector) or (var.unit if var is not None else None)

    resolved, notes = resolve_connections(flat, unit_of, _units(root, interfaces, file), file)
    for note in notes:
        warnings.warn(note, ScenarioWarning, stacklevel=4)
    out = []
    for start, end, factor, offset, _ in resolved:
        t: dict[str, Any] = {"from": format_name(start[1], start[2]), "to": format_name(end[1], end[2])}
        if factor != 1.0:
            t["factor"] = factor
        if offset != 0.0:
            t["offset"] = offset
        out.append(t)
    return out


def _simulation_table(root: ET.Element, x_sim: Mapping[str, Any], step: float | None, stop: float | None,
                      file: str) -> dict[str, Any]:
    """Start and stop from the default experiment (else the annotation), the step from the annotations."""
    exp = xml_child(root, "ssd", "DefaultExperiment")
    x_start = _float_attr(exp, "startTime", file, "ssd:DefaultExperiment") if exp is not None else None
    x_stop = _float_attr(exp, "stopTime", file, "ssd:DefaultExperiment") if exp is not None else None
    stop_value = x_stop if x_stop is not None else x_sim.get("stop", stop)
    if stop_value is None:
        raise ScenarioError("no stop time: the SSD has no DefaultExperiment stopTime; give one (stop=... or "
                            "--stop)", file=file, variable="stopTime")
    osp_step = _osp_base_step(exp, file)  # read (and checked) also when the annotation's step comes first
    base_step = x_sim.get("step") or osp_step or step
    if base_step is None:
        raise ScenarioError("no communication step: SSP 1.0 has none; give one (step=... or --step) or an OSP "
                            "FixedStepAlgorithm baseStepSize annotation", file=file, variable="step")
    sim = {**x_sim, "algorithm": x_sim.get("algorithm", "jacobi"), "stop": stop_value, "step": base_step,
           "start": x_start if x_start is not None else x_sim.get("start", 0.0)}
    return {k: v for k, v in sim.items() if v is not None}


def _step_multiples(comps: Mapping[str, tuple[ET.Element, Path]], tables: dict[str, dict[str, Any]], h: float,
                    file: str) -> None:
    """``step_multiple`` from each component's ``osp:StepSizeHint`` (unless the annotation gave one)."""
    for n, (el, _) in comps.items():
        hint = _osp_step_hint(el, file)
        if hint is None or "step_multiple" in tables[n]:
            continue
        m = whole_steps(hint, h)
        if m is None:
            raise ScenarioError(f"osp:StepSizeHint {hint:g} s is not a whole multiple of the step {h:g} s",
                                file=file, component=n, variable="StepSizeHint")
        tables[n]["step_multiple"] = m


def ssp_table(path: str | Path, *, step: float | None = None, stop: float | None = None,
              recording: Sequence[str] | None = None) -> tuple[dict[str, Any], str, str]:
    """The scenario table of an SSP, the name of its SSD for messages, and the SSD's SHA-256.

    ``step`` and ``stop`` are only used where the SSP has none (and ``step`` for the step hints).
    """
    root, ssd, file, raw, archive = _read_root(Path(path).expanduser().resolve())
    system_el = xml_child(root, "ssd", "System")
    if system_el is None:
        raise ScenarioError("no ssd:System element", file=file)
    x = _extras(root, file)
    flat = flatten(system_el, file)
    elements = _components(flat, ssd.parent, file, archive)
    interfaces = _interfaces(elements, file, archive)
    comps = _component_tables(flat, elements, interfaces, ssd.parent, file, archive)
    _merge_components(comps, x.pop("components", None) or {}, file)
    sim = _simulation_table(root, x.pop("simulation", {}) or {}, step, stop, file)
    _step_multiples(elements, comps, float(step if step is not None else sim["step"]), file)
    table = {"name": root.get("name") or Path(path).stem, "description": root.get("description", ""), **x,
             "simulation": sim, "components": comps, "connections": _connection_tables(root, flat, interfaces, file)}
    if recording is not None:
        table["recording"] = {"signals": list(recording)}
    return table, file, hashlib.sha256(raw).hexdigest()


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
    delay_inputs: Sequence[str] | None = None,
    no_feedthrough: Sequence[str] | None = None,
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
    delay_inputs, no_feedthrough : sequence of str, optional
        Loop overrides, see :func:`~orchestration.scenario.apply_overrides`.

    Returns
    -------
    Scenario
        ``path`` is the file given, ``sha256`` that of the SSD; component FMU paths point into the
        folder (or the archive's extraction folder).

    Raises
    ------
    ScenarioError
        Unreadable or unsupported content, an unknown component or connector (with the nearest
        names), a type mismatch, a missing step or stop time, and every check of a scenario file.
    """
    given = Path(path).expanduser().resolve()
    table, file, sha = ssp_table(given, step=step, stop=stop, recording=recording)
    try:
        sc = parse_scenario(table, given)
    except ScenarioError as exc:
        raise ScenarioError(exc.detail, file=file, component=exc.component, variable=exc.variable,
                            suggestions=exc.suggestions) from exc
    sc.sha256 = sha
    return apply_overrides(sc, set_values=set_values, replace=replace, step=step, stop=stop, start=start,
                           algorithm=algorithm, seed=seed, delay_inputs=delay_inputs,
                           no_feedthrough=no_feedthrough)


def is_ssp_path(path: str | Path) -> bool:
    """True for an ``.ssp`` archive, an ``.ssd`` file or a folder holding ``SystemStructure.ssd``."""
    p = Path(path)
    return p.suffix.lower() in (".ssp", ".ssd") or (p.is_dir() and (p / SSD_NAME).is_file())
