"""Up-front checks of a run: each failure is one clear line (a ScenarioError, exit status 2).

Called before any FMU is loaded, so that a bad input never costs a run or ends in a traceback:

- :func:`check_times`: start, stop and step finite numbers (an infinite stop or a NaN step in a
  file or on the command line);
- :func:`check_integer_value`: an Integer start value (a seed, a count) inside the range of its
  FMI type (int32 for FMI 1.0/2.0 ``Integer`` and ``Enumeration``; the FMI 3.0 ``Int8`` ...
  ``UInt64``), where the FMU would otherwise wrap it silently while the manifest records the
  original;
- :func:`check_declared_range`: a Real or Integer start value inside the ``min`` and ``max`` the
  FMU's model description declares for the variable (:func:`declared_bounds`; FMI bounds are
  inclusive), so that a negative mass is named up front instead of failing at
  ``fmi2ExitInitializationMode``. A strict physical bound (m > 0) can only be declared as
  ``min = 0``: the value 0 itself still reaches the FMU, whose own message then heads the error
  (:class:`~orchestration.errors.FMUCallError`);
- :func:`check_memory`: the memory a preallocated recorder needs for the whole run, against the
  memory available (``--stop 1e6`` would ask for tens of GiB, then fail with a MemoryError), for
  runs kept in memory only; :func:`check_disk`: the disk a run streamed into its output folder
  needs (the command line's runs);
- :func:`check_fmu_archive`: an ``.fmu`` file is a zip archive with a readable
  ``modelDescription.xml`` (``validate`` on a corrupt FMU); :func:`model_description_problem`: the element
  and attribute of a model description fmpy cannot read (a valueReference that is no number, a dependency on a
  variable that does not exist), in the model description's terms;
- :func:`archive_problem`: why an FMU cannot run here (no binary for this platform, a binary that is not a
  shared library for it, what the FMI standard refuses in its model description);
- :func:`metric_window_warnings`: metrics whose window lies beyond the run (``run S1 --stop 2``):
  not an error; the metric is NaN, as for a run that faults early, with a warning.
"""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Iterable
from pathlib import Path, PurePosixPath
from typing import Any

from .errors import ScenarioError, not_an_fmu_file

__all__ = [
    "INTEGER_RANGES",
    "archive_problem",
    "available_memory",
    "binary_problem",
    "check_declared_range",
    "check_disk",
    "check_fmu_archive",
    "check_integer_value",
    "check_memory",
    "check_start_value",
    "check_times",
    "declared_bounds",
    "integer_range",
    "is_positive_number",
    "metric_window_warnings",
    "model_description_problem",
    "recorder_bytes",
    "unsafe_member",
]

INTEGER_RANGES: dict[str, tuple[int, int]] = {
    "Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**31, 2**31 - 1),
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1),
    "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
}
"""FMI integer type -> (least, greatest) value: C int (int32) for FMI 1.0/2.0 Integer and Enumeration."""

FLOAT32_MAX = 3.4028234663852886e38
"""The largest finite single-precision value: the bounds of a Float32 variable that declares none."""
MEMORY_FRACTION = 0.8
"""Share of the available memory a run's recorder may take."""


_C_TYPES = {bounds: name.lower() for name, bounds in INTEGER_RANGES.items() if name.startswith(("Int", "UInt"))}
"""(least, greatest) -> the C type of that range (``int32``, ``uint8``, ...), for messages."""


def integer_range(fmi_type: str, fmi_version: str) -> tuple[int, int] | None:
    """The (least, greatest) value of the FMI integer type ``fmi_type`` in FMI ``fmi_version`` (an FMI 3.0
    Enumeration is an Int64), or None for a type that is not an integer."""
    if fmi_type == "Enumeration" and str(fmi_version).startswith("3"):
        return INTEGER_RANGES["Int64"]
    return INTEGER_RANGES.get(fmi_type)


def is_positive_number(value: Any) -> bool:
    """True for a finite real number > 0 (a bool is not a number here): times, steps and timeouts."""
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value) and value > 0


def check_times(start: Any, stop: Any, step: Any, file: str = "<scenario>") -> None:
    """Refuse start, stop or step times that are not finite real numbers (s).

    Raises
    ------
    ScenarioError
        Naming the key and its value.
    """
    for key, value in (("start", start), ("stop", stop), ("step", step)):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"simulation.{key} must be a number of seconds, got {value!r}", file=file,
                                variable=key)
        if not math.isfinite(value):
            raise ScenarioError(f"simulation.{key} must be a finite number of seconds, got {value!r}", file=file,
                                variable=key)


def check_integer_value(variable: Any, value: int, *, file: str = "<scenario>", component: str | None = None,
                        fmi_version: str | None = None, what: str = "start value") -> int:
    """Refuse an integer start value outside the range of the variable's FMI type; returns ``value``.

    ``variable`` has ``name`` and ``type`` (an :class:`~orchestration.interface.Variable`). An
    FMI 3.0 ``Enumeration`` is an Int64.
    """
    bounds = integer_range(variable.type, str(fmi_version or ""))
    if bounds is not None and not bounds[0] <= value <= bounds[1]:
        c_type = _C_TYPES[bounds]
        raise ScenarioError(f"{what} {value} is outside the range of the {variable.type} variable "
                            f"({c_type}: {bounds[0]} to {bounds[1]}); the FMU would not receive it intact",
                            file=file, component=component, variable=variable.name)
    return value


Bound = tuple[float | int | None, float | int | None]
"""(min, max) of a variable; None where the FMU declares none."""
_BOUNDS_CACHE: dict[tuple[str, int, int], dict[str, Bound]] = {}


def declared_bounds(interface: Any) -> dict[str, Bound]:
    """Variable name -> (min, max) declared in the FMU's model description, for every bounded variable.

    A variable's own ``min``/``max`` win over those of its declared type (FMI 2.0 ``SimpleType``,
    FMI 3.0 ``TypeDefinitions``). Read with fmpy from ``interface.path`` (cached by path, size and
    modification time); an interface without a file (unit tests' fakes) has none. The interface's
    variables may also carry ``min``/``max`` attributes themselves: they are used when present.
    """
    own = {n: (getattr(v, "min", None), getattr(v, "max", None)) for n, v in interface.variables.items()
           if getattr(v, "min", None) is not None or getattr(v, "max", None) is not None}
    path = getattr(interface, "path", None)
    if own or path is None or not Path(path).is_file():
        return own
    st = os.stat(path)
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _BOUNDS_CACHE:
        _BOUNDS_CACHE[key] = _kept_bounds(Path(path))
    return _BOUNDS_CACHE[key]


def _kept_bounds(path: Path) -> dict[str, Bound]:
    """:func:`_read_bounds`, or its copy kept from an earlier run of the same FMU content and this module's code
    (:func:`orchestration.fmu_cache.kept`; spares reading fmpy's description, issue 13)."""
    from . import fmu_cache, interface

    def accept(copy: Any) -> bool:
        return isinstance(copy, dict) and all(isinstance(k, str) and isinstance(b, tuple) and len(b) == 2
                                              for k, b in copy.items())

    name = "bounds-" + fmu_cache.code_key([__file__, interface.__file__])   # FMI_TYPES is interface's
    try:
        return fmu_cache.kept(path, name, lambda: _read_bounds(path), accept)
    except (ScenarioError, OSError):  # load_interface has reported a bad file already; nothing is kept
        return {}


def _read_bounds(path: Path) -> dict[str, Bound]:
    """Variable name -> (min, max) from fmpy's description of the FMU file ``path`` (raises as
    :func:`~orchestration.interface.read_model_description`)."""
    from .interface import FMI_TYPES, read_model_description

    md = read_model_description(path)
    out: dict[str, Bound] = {}
    for v in md.modelVariables:
        kind = {"integer": int, "real": float}.get(FMI_TYPES.get(v.type, ("other", None))[0])
        if kind is None:
            continue
        declared = v.declaredType
        low, high = (_number(getattr(v, key, None) or getattr(declared, key, None), kind) for key in ("min", "max"))
        values = [_number(getattr(item, "value", None), int) for item in getattr(declared, "items", None) or ()]
        items = [x for x in values if x is not None]
        if v.type == "Enumeration" and items and len(items) == len(values):
            # an enumeration's min and max default to its items' smallest and largest value (FMI 2.0 2.2.3)
            low = min(items) if low is None else low
            high = max(items) if high is None else high
        if v.type == "Float32":  # a larger double would reach the FMU as an infinity
            low = -FLOAT32_MAX if low is None else low
            high = FLOAT32_MAX if high is None else high
        if (low, high) != (None, None):
            out[v.name] = (low, high)
    return out


def _number(text: Any, kind: type) -> float | int | None:
    """An attribute's text as a float (Real) or int (Integer); None when absent or unreadable."""
    if text is None or text == "":
        return None
    try:
        return int(text) if kind is int else float(text)
    except (TypeError, ValueError):
        try:
            return float(text)
        except (TypeError, ValueError):
            return None


def _num(x: float | int) -> str:
    """A number as short as it can be written and read back exactly."""
    short = f"{x:g}"
    return short if isinstance(x, int) or float(short) == x else repr(float(x))


def check_declared_range(variable: Any, value: Any, bounds: dict[str, Bound], *, file: str = "<scenario>",
                         component: str | None = None, what: str = "start value") -> Any:
    """Refuse a start value outside the variable's declared ``[min, max]`` (inclusive); returns ``value``.

    Parameters
    ----------
    variable : Variable
        Has ``name`` and ``unit`` (an :class:`~orchestration.interface.Variable`).
    value : float or int
        The start value, already converted to the variable's kind (Booleans and Strings pass).
    bounds : dict
        :func:`declared_bounds` of the component's FMU.

    Raises
    ------
    ScenarioError
        One line naming the file, component, variable, value and the allowed range with its unit.
    """
    low, high = bounds.get(variable.name, (None, None))
    if isinstance(value, bool) or not isinstance(value, int | float) or (low is None and high is None):
        return value
    if (low is None or value >= low) and (high is None or value <= high):
        return value
    lo = "(-inf" if low is None else f"[{_num(low)}"
    hi = "+inf)" if high is None else f"{_num(high)}]"
    unit = f" {variable.unit}" if getattr(variable, "unit", None) not in (None, "", "1") else ""
    raise ScenarioError(f"{what} {_num(value)} is outside the range the FMU declares for it: {lo}, {hi}{unit}",
                        file=file, component=component, variable=variable.name)


def check_start_value(variable: Any, value: Any, bounds: dict[str, Bound], *, fmi_version: str | None,
                      file: str = "<scenario>", component: str | None = None, what: str = "start value") -> Any:
    """Both start-value checks, in order: the FMI integer range (:func:`check_integer_value`, for an
    integer variable given an int) and the declared ``[min, max]`` (:func:`check_declared_range`); ``what``
    names the value in the message (an event's value: ``"event value"``)."""
    if variable.kind == "integer" and isinstance(value, int) and not isinstance(value, bool):
        check_integer_value(variable, value, file=file, component=component, fmi_version=fmi_version, what=what)
    return check_declared_range(variable, value, bounds, file=file, component=component, what=what)


def recorder_bytes(n_steps: int, n_signals: int) -> int:
    """Bytes of a preallocated recorder: (N + 1) rows of float64 per recorded signal, plus the times."""
    return 8 * (n_steps + 1) * (n_signals + 1)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``; None when unknown)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def check_memory(n_steps: int, n_signals: int, *, file: str = "<scenario>", available: int | None = None,
                 fraction: float = MEMORY_FRACTION) -> int:
    """Refuse a run whose recorder would not fit in memory; returns the bytes it needs.

    Parameters
    ----------
    n_steps, n_signals : int
        Base steps of the run and recorded signals.
    available : int, optional
        Bytes available (default: :func:`available_memory`); no check when unknown.
    fraction : float
        Share of ``available`` the recorder may take.
    """
    need = recorder_bytes(n_steps, n_signals)
    have = available_memory() if available is None else available
    if have is not None and need > fraction * have:
        raise ScenarioError(
            f"the run would need {_gib(need)} of memory to record {n_signals} signals at {n_steps + 1:.3g} points, "
            f"and {_gib(have)} is available; shorten the run (--stop), take a longer step (--step) or record "
            "fewer signals", file=file, variable="stop")
    return need


CSV_BYTES_PER_VALUE = 25
"""Bytes of one value in signals.csv at most (``%.17g`` and a comma)."""


def check_disk(n_steps: int, n_signals: int, folder: str | Path, *, free: int | None = None,
               fraction: float = 0.9) -> int:
    """Refuse a run whose results would not fit on the disk of ``folder``; returns the bytes they need.

    A run into a folder streams its rows to disk (bounded memory, see
    :class:`orchestration.observers.StreamingRecorder`): the CSV (:data:`CSV_BYTES_PER_VALUE` per
    value, time included) plus, for runs beyond the in-memory recorder, a raw float64 spill file.
    """
    import shutil

    values = (n_steps + 1) * (n_signals + 1)
    need = values * (CSV_BYTES_PER_VALUE + 8)
    have = shutil.disk_usage(folder).free if free is None else free
    if need > fraction * have:
        raise ScenarioError(
            f"the run would write up to {_gib(need)} of results ({n_signals} signals at {n_steps + 1:.3g} points) "
            f"and {_gib(have)} is free there; shorten the run (--stop), take a longer step (--step) or record "
            "fewer signals", file=str(folder), variable="stop")
    return need


def unsafe_member(names: Iterable[str]) -> str | None:
    """The first archive member name that is absolute or climbs out with ``..`` (a zip slip), or None."""
    for name in names:
        parts = PurePosixPath(name.replace("\\", "/")).parts
        if name.startswith(("/", "\\")) or (parts and parts[0].endswith(":")) or ".." in parts:
            return name
    return None


def archive_problem(fmu: str | Path, fmi_version: str, model_identifier: str) -> str | None:
    """Why the FMU file cannot be loaded on this machine: an archive member outside the archive (:func:`unsafe_member`)
    or no binary for this platform (:func:`orchestration.interface.missing_binary`); None when neither, or when the
    archive cannot be read here (loading it then says why)."""
    from .interface import binary_name, load_interface, missing_binary

    try:
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            if (outside := unsafe_member(names)) is not None:
                return f"its archive member '{outside}' points outside the archive (fmpy refuses to extract it)"
            if (missing := missing_binary(names, fmi_version, model_identifier)) is not None:
                return missing
            wanted = binary_name(fmi_version, model_identifier)
            with z.open(wanted) as f:
                head = f.read(64)
    except (OSError, zipfile.BadZipFile, EOFError, RuntimeError):
        return None
    if (bad := binary_problem(head)) is not None:
        return f"{wanted} cannot be loaded: {bad}"
    try:
        defects = load_interface(fmu, cosimulation=False).defects
    except ScenarioError:
        return None  # loading it says why
    return f"invalid modelDescription.xml: {defects[0]}" if defects else None


_ELF_MACHINES = {"x86_64": 62, "aarch64": 183, "x86": 3}
"""platform.machine() as :data:`orchestration.interface` names it -> ELF ``e_machine``."""


def binary_problem(head: bytes, system: str | None = None, machine: str | None = None) -> str | None:
    """Why a library whose first bytes are ``head`` (64 or more) is not a shared library this (or the given)
    platform can load, without loading it: not an ELF file (Linux), another word size, byte order or machine,
    not a shared object; a Mach-O (macOS) or PE (Windows) file is only checked for its signature. None when it
    may be loaded."""
    import platform

    from .interface import _ARCH

    os_name = (system or platform.system()).lower()
    if os_name == "windows":
        return None if head[:2] == b"MZ" else "not a shared library (no PE/DLL signature)"
    if os_name == "darwin":
        magics = (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe", b"\xbe\xba\xfe\xca")
        return None if head[:4] in magics else "not a shared library (no Mach-O signature)"
    if len(head) < 20 or head[:4] != b"\x7fELF":
        return (f"not a shared library (not an ELF file: {len(head)} bytes" + (" in all)" if len(head) < 64 else
                                                                               " without the ELF signature)"))
    arch = _ARCH.get((machine or platform.machine()).lower(), (machine or platform.machine()).lower())
    bits = 32 if arch == "x86" else 64
    if head[4] != (1 if bits == 32 else 2):
        return f"not a shared library for this machine (an ELF file of {32 if head[4] == 1 else 64} bits)"
    if head[5] != 1:
        return "not a shared library for this machine (a big-endian ELF file)"
    e_type, e_machine = int.from_bytes(head[16:18], "little"), int.from_bytes(head[18:20], "little")
    if e_type != 3:
        kind = {1: "a relocatable object", 2: "an executable", 4: "a core dump"}.get(e_type, f"ELF type {e_type}")
        return f"not a shared library ({kind})"
    wanted = _ELF_MACHINES.get(arch)
    if wanted is not None and e_machine != wanted:
        return f"not a shared library for this machine (an ELF file for machine {e_machine}, {arch} is {wanted})"
    return None


def check_fmu_archive(path: str | Path) -> None:
    """Refuse a file that is not an FMU: not a zip archive, no ``modelDescription.xml``, unreadable XML. ``validate``
    calls it first; :func:`orchestration.interface.read_model_description` calls it when fmpy cannot read the
    file, so that ``inspect`` and ``run`` word these the same.

    Raises
    ------
    ScenarioError
        One line naming the file and what is wrong with it.
    """
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(not_an_fmu_file(p), file=str(p))
    if not zipfile.is_zipfile(p):
        raise ScenarioError("not an FMU: the file is not a zip archive (corrupt or truncated?)", file=str(p))
    try:
        with zipfile.ZipFile(p) as z:
            bad = z.testzip()
            if bad is not None:
                raise ScenarioError(f"corrupt FMU: archive member '{bad}' fails its checksum", file=str(p))
            if "modelDescription.xml" not in z.namelist():
                raise ScenarioError("not an FMU: the archive has no modelDescription.xml", file=str(p))
            if (outside := unsafe_member(z.namelist())) is not None:
                raise ScenarioError(f"corrupt FMU: archive member '{outside}' points outside the archive (fmpy "
                                    "refuses to extract it)", file=str(p))
            xml = z.read("modelDescription.xml")
    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError) as exc:
        raise ScenarioError(f"corrupt FMU archive: {exc}", file=str(p)) from exc
    from xml.etree import ElementTree

    try:
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as exc:
        raise ScenarioError(f"cannot read the model description: modelDescription.xml is not valid XML ({exc})",
                            file=str(p)) from exc
    if root.tag != "fmiModelDescription":
        raise ScenarioError(f"not an FMU: modelDescription.xml has root <{root.tag}>, expected "
                            "<fmiModelDescription>", file=str(p))


def metric_window_warnings(metrics: Iterable[Any], start: float, stop: float) -> list[str]:
    """Warnings for the metrics whose window lies outside ``[start, stop]`` (their value will be NaN)."""
    out = []
    for m in metrics:
        w = getattr(m, "window", None)
        if w is not None and (w[1] < start or w[0] > stop):
            out.append(f"metric '{m.name}': window [{w[0]:g}, {w[1]:g}] s lies outside the run "
                       f"[{start:g}, {stop:g}] s; its value is NaN")
    return out


_UINT32 = 2**32 - 1
_FMI2_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
_FMI2_STRUCTURE = ("Outputs", "Derivatives", "InitialUnknowns", "DiscreteStates")
_FMI3_STRUCTURE = ("Output", "ContinuousStateDerivative", "ClockedState", "InitialUnknown", "EventIndicator")
_DEPENDENCY_KINDS = {"dependent", "constant", "fixed", "tunable", "discrete"}


def _unsigned(text: str | None) -> int | None:
    """An unsigned 32-bit integer written in decimal, or None."""
    if text is None or not text.strip().isdigit() or not text.strip().isascii():
        return None
    value = int(text)
    return value if value <= _UINT32 else None


def _numbers(text: str, kind: str) -> bool:
    """``text`` is one number (or, FMI 3.0 arrays, several separated by spaces) of ``kind`` (``real``,
    ``integer``, ``boolean``)."""
    words = text.split()
    if not words:
        return False
    for w in words:
        try:
            if kind == "real":
                float(w)
            elif kind == "integer":
                int(w)
            elif w not in ("true", "false", "1", "0"):
                return False
        except ValueError:
            return False
    return True


def model_description_problem(path: str | Path) -> str | None:
    """What makes the model description of the FMU file ``path`` unreadable, in its own terms (the element, the
    attribute, what was expected); None when nothing here explains it (or the archive cannot be read: see
    :func:`check_fmu_archive`).

    Checked: the root element and its ``fmiVersion``; every variable's ``name`` and ``valueReference`` (an unsigned
    32-bit integer) and the number attributes (``start``, ``min``, ``max``, ``nominal``) of its type; the
    ``ModelStructure`` entries: FMI 1.0/2.0 ``<Unknown index dependencies>`` (variables numbered from 1 in
    ``ModelVariables``), FMI 3.0 ``valueReference`` and ``dependencies`` (value references that exist).
    """
    from xml.etree import ElementTree

    try:
        with zipfile.ZipFile(path) as z:
            root = ElementTree.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, EOFError, RuntimeError, ElementTree.ParseError):
        return None
    version = root.get("fmiVersion")
    if version is None:
        return "<fmiModelDescription> has no fmiVersion attribute (expected 1.0, 2.0 or 3.0)"
    if not version.strip().startswith(("1.", "2.", "3.")):
        return f"<fmiModelDescription fmiVersion=\"{version}\">: expected 1.0, 2.0 or 3.0"
    fmi3 = version.strip().startswith("3.")
    holder = root.find("ModelVariables")
    elements = [] if holder is None else list(holder)
    variables = elements if fmi3 else [e for e in elements if e.tag == "ScalarVariable"]
    references: set[int] = set()
    problem = _variables_problem(variables, fmi3, references)
    structure = root.find("ModelStructure")
    if problem is not None or structure is None:
        return problem
    return _fmi3_structure_problem(structure, references) if fmi3 else _fmi2_structure_problem(structure,
                                                                                                len(variables))


def _variables_problem(variables: list[Any], fmi3: bool, references: set[int]) -> str | None:
    """The first defect of the ``<ModelVariables>`` elements (name, valueReference, number attributes); collects
    the value references into ``references``."""
    from .interface import FMI_TYPES

    for n, v in enumerate(variables, start=1):
        name = v.get("name")
        label = f"variable '{name}'" if name else f"variable {n} of <ModelVariables>"
        if name is None:
            return f"<{v.tag}> {n} of <ModelVariables> has no name attribute"
        ref = _unsigned(v.get("valueReference"))
        if ref is None:
            text = v.get("valueReference")
            return (f"{label} (<{v.tag}>) has no valueReference attribute" if text is None else
                    f"valueReference=\"{text}\" of {label} (<{v.tag}>) is not an unsigned integer (0 to {_UINT32})")
        references.add(ref)
        typed = [v] if fmi3 else [c for c in v if c.tag in _FMI2_TYPES]
        for t in typed:
            kind = FMI_TYPES.get(t.tag, ("other", None))[0]
            for attr in ("start", "min", "max", "nominal"):
                text = t.get(attr)
                if text is not None and kind in ("real", "integer", "boolean") and not _numbers(text, kind):
                    return (f"{attr}=\"{text}\" of {label} (<{t.tag}>) is not "
                            + {"real": "a number", "integer": "an integer", "boolean": "true or false"}[kind])
    return None


def _fmi3_structure_problem(structure: Any, references: set[int]) -> str | None:
    """The first FMI 3.0 ``<ModelStructure>`` entry naming a value reference that is no variable's."""
    for e in structure:
        if e.tag not in _FMI3_STRUCTURE:
            continue
        ref = _unsigned(e.get("valueReference"))
        if ref is None or ref not in references:
            text = e.get("valueReference")
            return (f"<{e.tag}> has no valueReference attribute" if text is None else
                    f"<{e.tag} valueReference=\"{text}\">: " + ("not an unsigned integer" if ref is None else
                                                                 "no variable has this valueReference"))
        for dep in (e.get("dependencies") or "").split():
            d = _unsigned(dep)
            if d is None or d not in references:
                return (f"<{e.tag} valueReference=\"{ref}\">: dependencies=\"{e.get('dependencies')}\" names "
                        f"\"{dep}\", " + ("not an unsigned integer" if d is None else
                                          "and no variable has this valueReference"))
    return None


def _fmi2_structure_problem(structure: Any, count: int) -> str | None:
    """The first FMI 1.0/2.0 ``<Unknown>`` entry whose index, dependencies or dependency kinds are not those of the
    ``count`` variables (numbered from 1)."""
    for group in structure:
        if group.tag not in _FMI2_STRUCTURE:
            continue
        for e in group:
            if e.tag != "Unknown":
                continue
            text = e.get("index")
            index = _unsigned(text)
            if index is None or not 1 <= index <= count:
                return (f"<{group.tag}>: <Unknown> has no index attribute" if text is None else
                        f"<{group.tag}>: <Unknown index=\"{text}\">: expected the number of a variable, 1 to {count} "
                        "(the ScalarVariables of <ModelVariables> are numbered from 1)")
            deps = (e.get("dependencies") or "").split()
            for dep in deps:
                d = _unsigned(dep)
                if d is None or not 1 <= d <= count:
                    return (f"<Unknown index=\"{index}\">: dependencies=\"{dep}\" refers to variable {dep}, and the "
                            f"model description declares {count} (the ScalarVariables of <ModelVariables> are "
                            "numbered from 1)")
            kinds = (e.get("dependenciesKind") or "").split()
            if e.get("dependenciesKind") is not None and len(kinds) != len(deps):
                return (f"<Unknown index=\"{index}\">: dependenciesKind lists {len(kinds)} kinds for "
                        f"{len(deps)} dependencies")
            if (bad := next((k for k in kinds if k not in _DEPENDENCY_KINDS), None)) is not None:
                return (f"<Unknown index=\"{index}\">: dependenciesKind \"{bad}\" is not one of "
                        f"{', '.join(sorted(_DEPENDENCY_KINDS))}")
    return None
