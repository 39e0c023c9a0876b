"""What the master needs from an FMU's ``modelDescription.xml``: variables, types, dependencies.

An :class:`FMUInterface` holds the variables (value reference, type, causality, unit) and, for
each output, the inputs it depends on directly (FMI ``ModelStructure/Outputs``). When an FMU
declares no dependencies for an output, the output is assumed to depend on every input (the
FMI default), and :attr:`FMUInterface.declares_dependencies` is False.

:data:`FMI_TYPES` is the one table of FMI type names (1.0, 2.0 and 3.0): the kind of value
the master moves for each, and the SSP element that carries it. Every other mapping of types
(SSP import and export, OSP export) is derived from it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import fmi1_capabilities
from .errors import ScenarioError, not_an_fmu_file
from .names import element_of

__all__ = [
    "FMI_TYPES",
    "KIND_TYPE",
    "SSP_KIND",
    "TEXT_VALUE",
    "FMUInterface",
    "Variable",
    "archive_platforms",
    "binary_name",
    "interface_from_model_description",
    "kept_interface",
    "load_interface",
    "missing_binary",
    "model_defects",
    "platform_folder",
    "read_model_description",
    "read_units",
    "value_text",
]

# FMI type name -> (kind of value the master moves, SSP connector / parameter element or None)
FMI_TYPES: dict[str, tuple[str, str | None]] = {
    "Real": ("real", "Real"), "Float64": ("real", "Real"), "Float32": ("real", "Real"),
    "Integer": ("integer", "Integer"), "Enumeration": ("integer", "Enumeration"),
    "Int8": ("integer", "Integer"), "UInt8": ("integer", "Integer"), "Int16": ("integer", "Integer"),
    "UInt16": ("integer", "Integer"), "Int32": ("integer", "Integer"), "UInt32": ("integer", "Integer"),
    "Int64": ("integer", "Integer"), "UInt64": ("integer", "Integer"),
    "Boolean": ("boolean", "Boolean"), "String": ("string", "String"), "Binary": ("binary", "Binary"),
    "Clock": ("clock", None),
}
SSP_KIND: dict[str, str] = {ssp: kind for kind, ssp in FMI_TYPES.values() if ssp is not None}
"""SSP type element (``Real``, ``Integer``, ``Enumeration``, ...) -> kind."""
KIND_TYPE: dict[str, str] = {FMI_TYPES[t][0]: t for t in ("Real", "Integer", "Boolean", "String")}
"""Kind -> the FMI 1.0/2.0 type name (also the OSP and SSP element name of that kind)."""



def _xs_boolean(text: str) -> bool:
    if text.strip() not in ("true", "false", "1", "0"):
        raise ValueError(text)
    return text.strip() in ("true", "1")


TEXT_VALUE: dict[str, Any] = {"Real": float, "Integer": int, "Boolean": _xs_boolean, "String": str}
"""SSP/OSP value element (``Real``, ``Integer``, ``Boolean``, ``String``) -> parser of its ``value`` text
(xs:double, xs:int, xs:boolean, xs:string); each raises ValueError on text it cannot read."""



def value_text(typ: str, value: Any) -> str:
    """The ``value`` text of an SSP/OSP value element ``typ`` (the inverse of :data:`TEXT_VALUE`):
    the shortest text of the same double for ``Real``, ``true``/``false`` for ``Boolean``."""
    if typ == "Real":
        return repr(float(value))
    if typ == "Integer":
        return str(int(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_EXT = {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}
_ARCH = {"amd64": "x86_64", "x86_64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64", "i386": "x86",
         "i686": "x86", "x86": "x86"}


def platform_folder(fmi_version: str, system: str | None = None, machine: str | None = None) -> str:
    """The ``binaries/<folder>`` of this (or the given) platform in an FMU of ``fmi_version``.

    FMI 1.0 and 2.0 name it ``linux64``, ``win64``, ``darwin64`` (``32`` for 32-bit); FMI 3.0 names
    it ``<architecture>-<os>``: ``x86_64-linux``, ``aarch64-darwin``, ``x86_64-windows``.
    """
    import platform

    os_name = (system or platform.system()).lower()
    arch = _ARCH.get((machine or platform.machine()).lower(), (machine or platform.machine()).lower())
    if str(fmi_version).startswith("3"):
        return f"{arch}-{os_name}"
    bits = "32" if arch == "x86" else "64"
    return {"windows": "win", "darwin": "darwin"}.get(os_name, os_name) + bits


def binary_name(fmi_version: str, model_identifier: str, system: str | None = None,
                machine: str | None = None) -> str:
    """The shared library of a co-simulation FMU for this platform, as a path inside the archive."""
    import platform

    ext = _EXT.get((system or platform.system()).lower(), ".so")
    return f"binaries/{platform_folder(fmi_version, system, machine)}/{model_identifier}{ext}"


def archive_platforms(names: list[str]) -> list[str]:
    """The ``binaries/<folder>`` names present among an FMU archive's member ``names``, sorted."""
    return sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                   and n.split("/")[1]})


def missing_binary(names: list[str], fmi_version: str, model_identifier: str) -> str | None:
    """Why an archive with member ``names`` has no binary for this platform, or None when it has one."""
    wanted = binary_name(fmi_version, model_identifier)
    if wanted in names:
        return None
    return (f"no binary for this platform, {wanted} (platforms in the FMU: "
            f"{', '.join(archive_platforms(names)) or 'none'})")


@dataclass(frozen=True)
class Variable:
    """One FMU variable, as the master sees it.

    Attributes
    ----------
    name : str
        FMI name (structured, e.g. ``xhat[3]``).
    value_reference : int
    type : str
        FMI type name (a key of :data:`FMI_TYPES`).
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
        """``real``, ``integer``, ``boolean``, ``string``, ``binary``, ``clock`` or ``other``."""
        return FMI_TYPES.get(self.type, ("other", None))[0]

    @property
    def ssp_type(self) -> str | None:
        """The SSP element that carries the variable (``Real``, ``Integer``, ...), or None."""
        return FMI_TYPES.get(self.type, ("other", None))[1]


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
    assumed_outputs : frozenset of str
        Outputs whose dependencies were assumed (the FMI default: every input), not declared.
    cosimulation : bool
        The FMU has a co-simulation interface (False only from ``load_interface(cosimulation=False)``).
    duplicate_names : tuple of str
        Names the model description declares more than once (the last declaration of each is kept).
    defects : tuple of str
        What the model description declares that the FMI standard refuses (:func:`model_defects`): a name declared
        twice for a variable the master can connect, set or record, an empty name, a valueReference shared where
        the standard allows no sharing. ``load_interface`` refuses such an FMU unless ``cosimulation=False``.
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
    assumed_outputs: frozenset[str] = frozenset()
    cosimulation: bool = True
    duplicate_names: tuple[str, ...] = ()
    defects: tuple[str, ...] = ()

    def assumes(self, output: str) -> bool:
        """True when the dependencies of ``output`` are assumed rather than declared."""
        if self.assumed_outputs:
            return output in self.assumed_outputs
        return not self.declares_dependencies

    def names(self, causality: str | None = None) -> list[str]:
        """Variable names, optionally of one causality, in model-description order."""
        return [n for n, v in self.variables.items() if causality is None or v.causality == causality]

    def vector_names(self) -> list[str]:
        """``base[a:b]`` forms of every vector (for suggestions)."""
        groups: dict[str, list[int]] = {}
        for n in self.variables:
            e = element_of(n)
            if e is not None:
                groups.setdefault(e[0], []).append(e[1])
        return [f"{b}[{min(ix)}:{max(ix)}]" for b, ix in groups.items()]


def _dependencies(md: Any, variables: dict[str, Variable]) -> tuple[dict[str, frozenset[str]], frozenset[str]]:
    """Output -> inputs it depends on, and the outputs whose dependencies were assumed (not declared)."""
    inputs = [n for n, v in variables.items() if v.causality == "input"]
    deps: dict[str, frozenset[str]] = {}
    assumed: set[str] = set()
    listed = {u.variable.name: u for u in (md.outputs or [])}
    for n, v in variables.items():
        if v.causality != "output":
            continue
        u = listed.get(n)
        if u is None or u.dependencies is None:
            # no declaration: the FMI default is a dependency on every input
            deps[n] = frozenset(inputs)
            assumed.add(n)
        else:
            deps[n] = frozenset(d.name for d in u.dependencies if d.causality == "input")
    return deps, frozenset(assumed)


_UNSEEN = ("local", "internal")
"""Causalities of variables the master neither connects nor sets: names declared twice among them only are warned
about (OSP's FMI 1.0 DPController declares three such internals twice), not refused."""
_BASE_TYPE = {"Enumeration": "Integer"}
"""FMI 1.0/2.0 type -> the base type whose functions access it (an Enumeration is read with fmi2GetInteger):
variables of one base type that share a valueReference are aliases."""


def model_defects(md: Any) -> list[str]:
    """What fmpy's model description ``md`` declares that the FMI standard refuses, one sentence each (empty when
    nothing): an empty variable name; a name declared more than once (unless every declaration is a local
    variable: only a warning, see :attr:`FMUInterface.duplicate_names`); in FMI 3.0 a valueReference declared by
    two variables (it must be unique); in FMI 1.0 and 2.0 an alias set (variables of one base type sharing a
    valueReference) with more than one input or parameter (an alias set holds at most one independent value)."""
    out: list[str] = []
    fmi3 = str(md.fmiVersion).startswith("3")
    by_name: dict[str, list[Any]] = {}
    by_reference: dict[tuple[str, int], list[Any]] = {}
    for v in md.modelVariables:
        if not str(v.name or "").strip():
            out.append(f"a {v.causality or 'local'} {v.type} variable (valueReference {v.valueReference}) has an "
                       "empty name: every variable needs a unique, non-empty name")
        by_name.setdefault(v.name, []).append(v)
        if fmi3 and getattr(v, "alias", None) is not None:
            continue  # an <Alias> of a variable (fmpy lists it as a variable of the same valueReference)
        base = "any" if fmi3 else _BASE_TYPE.get(v.type, v.type)
        by_reference.setdefault((base, int(v.valueReference)), []).append(v)
    for name, decls in by_name.items():
        if len(decls) > 1 and str(name or "").strip() and any(d.causality not in _UNSEEN for d in decls):
            what = ", ".join(f"{d.causality or 'local'} valueReference {d.valueReference}" for d in decls)
            out.append(f"the variable name '{name}' is declared more than once ({what}): variable names must be "
                       "unique")
    for (base, ref), decls in by_reference.items():
        names = " and ".join(f"'{d.name}'" for d in decls)
        if fmi3 and len(decls) > 1:
            out.append(f"valueReference {ref} is declared by {names}: in FMI 3.0 every variable has a valueReference "
                       "of its own (an alias is an <Alias> element)")
        elif not fmi3 and sum(d.causality in ("input", "parameter") for d in decls) > 1:
            out.append(f"valueReference {ref} of type {base} is shared by {names}: variables of one type that share "
                       "a valueReference are aliases, and at most one variable of an alias set may be an input or a "
                       "parameter")
    return out


def interface_from_model_description(md: Any, path: Path | None = None, *, cosimulation: bool = True
                                     ) -> FMUInterface:
    """Build an :class:`FMUInterface` from an ``fmpy.model_description.ModelDescription``.

    ``cosimulation=False`` accepts an FMU without co-simulation interface too (to describe it, not
    to run it).

    Raises
    ------
    ScenarioError
        The FMU has no co-simulation interface, or its model description declares what the FMI standard refuses
        (:func:`model_defects`; both when ``cosimulation`` is True).
    """
    file = str(path) if path is not None else "<fmu>"
    defects = model_defects(md)
    if defects and cosimulation:
        raise ScenarioError(f"invalid modelDescription.xml: {defects[0]}", file=file)
    if md.coSimulation is None and cosimulation:
        kinds = [k for k, i in (("Model Exchange", md.modelExchange),
                                ("Scheduled Execution", getattr(md, "scheduledExecution", None))) if i is not None]
        raise ScenarioError(f"the FMU has no CoSimulation interface: it implements {' and '.join(kinds) or 'none'} "
                            "only, and the master runs co-simulation FMUs", file=file)
    variables: dict[str, Variable] = {}
    duplicates: list[str] = []
    for v in md.modelVariables:
        if v.name in variables and v.name not in duplicates:
            duplicates.append(v.name)
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        variables[v.name] = Variable(
            name=v.name, value_reference=int(v.valueReference), type=v.type,
            causality=v.causality or "local", variability=v.variability or "continuous",
            initial=v.initial, unit=unit or None, start=v.start, description=v.description or "")
    deps, assumed = _dependencies(md, variables)
    cs = md.coSimulation or md.modelExchange or getattr(md, "scheduledExecution", None)
    return FMUInterface(
        path=path, fmi_version=str(md.fmiVersion), guid=str(md.guid), model_name=str(md.modelName),
        model_identifier=str(cs.modelIdentifier if cs is not None else md.modelName), variables=variables,
        dependencies=deps,
        declares_dependencies=not assumed, assumed_outputs=assumed,
        can_handle_variable_step=fmi1_capabilities.can_handle_variable_step(md, path),
        generation_tool=str(md.generationTool or ""), cosimulation=md.coSimulation is not None,
        duplicate_names=tuple(duplicates), defects=tuple(defects))


_CACHE: dict[tuple[str, int, int, bool], FMUInterface] = {}


_MD_CACHE: dict[tuple[str, int, int], Any] = {}


def read_model_description(path: str | Path) -> Any:
    """fmpy's model description of the FMU at ``path``, read once per process (cached by path, size and
    modification time: the interface, the unit definitions and the declared bounds all read it).

    Raises
    ------
    ScenarioError
        The file is not an FMU whose model description fmpy can read.
    """
    p = Path(path).resolve()
    st = os.stat(p)
    key = (str(p), st.st_size, st.st_mtime_ns)
    if key not in _MD_CACHE:
        _MD_CACHE[key] = _read_model_description(p)
    return _MD_CACHE[key]


def _read_model_description(p: Path) -> Any:
    """fmpy's model description of FMU ``p``, kept on disk per FMU content (:func:`fmu_cache.model_description`)."""
    from fmpy import read_model_description as fmpy_read

    from . import fmu_cache

    try:
        return fmu_cache.model_description(p, lambda f: fmpy_read(f, validate=False))
    except Exception as exc:  # fmpy raises plain Exception for bad archives, IndexError, ValueError, KeyError...
        # what is wrong in the archive's or the XML's own terms, worded as `validate` words it (never fmpy's
        # "list index out of range" or "invalid literal for int()")
        from .checks import check_fmu_archive, model_description_problem

        check_fmu_archive(p)  # raises for a file that is not an FMU
        problem = model_description_problem(p)
        why = f"invalid modelDescription.xml: {problem}" if problem else (
            f"cannot read the model description ({type(exc).__name__}: {exc})")
        raise ScenarioError(why, file=str(p)) from exc


def load_interface(path: str | Path, *, cosimulation: bool = True) -> FMUInterface:
    """An FMU's interface, read from its model description once per process (cached by path, size and
    modification time) and kept between runs per FMU content (:func:`kept_interface`).

    ``cosimulation=False`` also reads an FMU without co-simulation interface (``inspect``).

    Raises
    ------
    ScenarioError
        Missing file or unreadable model description.
    """
    p = Path(path).resolve()
    if not p.is_file():
        raise ScenarioError(not_an_fmu_file(p), file=str(p))
    st = os.stat(p)
    key = (str(p), st.st_size, st.st_mtime_ns, cosimulation)
    if key not in _CACHE:
        _CACHE[key] = kept_interface(p, cosimulation=cosimulation)
    return _CACHE[key]


def kept_interface(path: Path, *, cosimulation: bool = True) -> FMUInterface:
    """The interface of the FMU file ``path`` (:func:`interface_from_model_description`), or its copy kept by
    :func:`orchestration.fmu_cache.kept` from an earlier run of the same FMU content, this module's code and
    fmpy: loading the copy (~0.2 ms) spares reading fmpy's description and importing fmpy before the FMUs load
    (issue 13). ``path`` is the interface's :attr:`FMUInterface.path` whichever file the copy was made from.
    """
    from . import fmu_cache

    def compute() -> FMUInterface:
        return interface_from_model_description(read_model_description(path), path, cosimulation=cosimulation)

    name = "interface-" + fmu_cache.code_key([__file__, fmi1_capabilities.__file__], "cs" if cosimulation else "any")
    itf = fmu_cache.kept(path, name, compute, lambda copy: isinstance(copy, FMUInterface))
    itf.path = path
    return itf


def read_units(fmu: str | Path) -> dict[str, dict[str, float]]:
    """Unit definitions of an FMU: unit name -> SI base-unit exponents (and factor/offset if not 1/0)."""
    md = read_model_description(fmu)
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
