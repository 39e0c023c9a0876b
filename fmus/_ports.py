"""Shared plumbing of the uuv-cosim FMUs: ports, units, model structure, error reporting.

Generic: nothing here knows the vehicle (that is :mod:`fmus._vehicle`) or imports ``components``, and
nothing here depends on the FMI version: :class:`PortSlave` derives from a thin per-tool base,
:class:`fmus._fmi2.ToolBase` (pythonfmu, FMI 2.0, the default) or :class:`fmus._fmi3.ToolBase`
(pythonfmu3, FMI 3.0), chosen once when this module is imported: the entry module of an FMI 3.0 FMU sets
``FMI_VERSION = "3.0"`` on its private ``fmus`` package before importing the adapter. The same adapters
thus build both versions, with the same ports (names, units, descriptions, value references).

Every FMU adapter derives from :class:`PortSlave` and declares its variables ("ports") with
:meth:`PortSlave.add_real`, :meth:`PortSlave.add_vector`, :meth:`PortSlave.add_other` and
:meth:`PortSlave.add_dataclass_parameters` (a parameter per field of a dataclass, with the unit and
description of the field's metadata). The base class then

- keeps every Real in one float array (inputs contiguous, so a step reads them as a view),
  with batched ``get_real``/``set_real`` that do no name look-ups;
- completes the tool's model description with ``UnitDefinitions``, a ``unit`` on every Real and a
  ModelStructure of outputs and initial unknowns with explicit ``dependencies`` (the tool base);
- checks every Real parameter for finiteness before the adapter's :meth:`PortSlave.initialize`,
  and every input before the adapter's :meth:`PortSlave.step` (per step at the cost of one ``sum`` of the
  values set_real writes: a doStep whose inputs are known finite skips the per-input check);
- produces the outputs before the first step through one hook, :meth:`PortSlave.initial_outputs`
  (when it is called: its docstring).

Failure statuses with pythonfmu 0.7.0 (its C wrapper, read and tested): a Python exception raised from
any slave method is reported to the host as **fmi2Fatal** (with a generic "Fatal py exception" text),
``do_step`` returning False as **fmi2Discard**, and the return value of ``exit_initialization_mode`` is
ignored. fmi2Error itself cannot be returned. So a failure is first logged through the FMI logger with
status fmi2Error and a message naming the variable and its value, then

- ``exit_initialization_mode`` (bad parameter) raises, so the call fails (fmi2Fatal);
- ``do_step`` (non-finite input) returns False (fmi2Discard), the state is not advanced.

pythonfmu3 0.3.4's wrapper behaves alike (fmi3Fatal for an exception, fmi3Discard for False). Raising
from a slave method inside either wrapper needs a reference-count compensation:
:mod:`fmus._pythonfmu_fixes` (the one place for the tools' defects).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import struct
import sys
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, NoReturn
from xml.etree.ElementTree import Element, SubElement

import numpy as np

_isfinite = math.isfinite

if getattr(sys.modules[__package__], "FMI_VERSION", "2.0") == "3.0":
    from ._fmi3 import FMI_VERSION, ToolBase
else:
    from ._fmi2 import FMI_VERSION, ToolBase

__all__ = [
    "FMI_VERSION",
    "INPUT",
    "OUTPUT",
    "PARAMETER",
    "UNITS",
    "DefaultExperiment",
    "Port",
    "PortSlave",
    "SlaveCallError",
    "Status",
]

INPUT = "input"
OUTPUT = "output"
PARAMETER = "parameter"
"""Causalities of a port (the tool base maps them onto its enumeration)."""


_TYPES: dict[str, type] = {"Integer": int, "Boolean": bool, "String": str}
"""The Python type each non-Real value is held as in :attr:`PortSlave._values`."""


class Status(IntEnum):
    """Status of a log message; the values of fmi2Status and fmi3Status alike."""

    ok = 0
    warning = 1
    discard = 2
    error = 3
    fatal = 4


@dataclass(frozen=True)
class DefaultExperiment:
    """The model description's DefaultExperiment (the attributes both tools read), s."""

    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    tolerance: float | None = None

# SI base-unit exponents of every unit an FMU may use (FMI 2.0 UnitDefinitions/BaseUnit).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "kg": {"kg": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
    "m3": {"m": 3},
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "N.s2/m2": {"kg": 1, "m": -1},
    "N.m.s2": {"kg": 1, "m": 2},
}


class SlaveCallError(RuntimeError):
    """A call from the host failed; the reason was logged to the host with status fmi2Error."""


@dataclass
class Port:
    """One FMI scalar variable of an adapter."""

    name: str
    kind: str
    """'Real', 'Integer', 'Boolean' or 'String'."""
    causality: str
    """'input', 'output' or 'parameter'."""
    unit: str | None
    """FMI unit of a Real (a key of UNITS); None for other types, which FMI 2.0 gives no unit."""
    description: str
    value_reference: int
    slot: int = -1
    """Position of a Real in :attr:`PortSlave.real_values`."""
    output_deps: tuple[str, ...] = ()
    """Inputs an output depends on directly (within one communication point)."""
    initial_deps: tuple[str, ...] = ()
    """Inputs and exact-initial variables the value after initialisation depends on."""
    minimum: float | None = None
    maximum: float | None = None
    """Declared bounds of a Real (the model description's inclusive ``min`` and ``max``); None: unbounded."""


class PortSlave(ToolBase):
    """Slave with declared ports, units and model structure (base of every uuv-cosim FMU, either FMI version).

    Subclasses declare their ports in ``__init__`` (inputs first and contiguous), call
    :meth:`seal_ports`, and implement :meth:`initialize` (called by exitInitializationMode, after the
    parameters were checked finite: builds the component objects), :meth:`initial_outputs` (the
    outputs before the first step) and :meth:`step` (called by doStep, after the inputs were checked
    finite; it must not write the inputs, which the next doStep then takes as still checked). They raise an
    exception on bad values; the base class reports it to the host.
    """

    preview_in_initialization: bool = False
    """Show the initial point in initialisation mode too: read before exitInitializationMode, the
    outputs are computed by :meth:`initialize` and :meth:`initial_outputs` from the values set so far,
    so that hosts that propagate values in initialisation mode (libcosim, ecos) see the initial point,
    not the start values. For adapters whose initialisation is cheap. A preview that fails leaves the
    outputs as they are and logs nothing: exitInitializationMode reports the error."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.ports: list[Port] = []
        self.port: dict[str, Port] = {}
        self._real_start: list[float] = []
        self._real_slot: dict[int, int] = {}
        self._values: dict[int, Any] = {}
        """Value reference -> value of each Integer, Boolean and String port, held as int, bool or str (converted
        where written: :meth:`add_other`, the setters, the adapters' own outputs), so that a get converts nothing."""
        self._parameter_vrs: frozenset[int] = frozenset()
        self.real_values = np.zeros(0)
        self.host_set: set[int] = set()
        """Value references the host set before the end of initialisation."""
        self.start_time = 0.0
        self.start_time_given = False
        """Whether the host's start time reached setup_experiment (see fmus._fmi3 for when it does not)."""
        self.time = 0.0
        """The start time, then the end of the last step (s)."""
        self.initialized = False
        self.stepped = False
        """Whether doStep has reached :meth:`step` once (false during the first call of step)."""
        self.failure: str | None = None
        self._fresh = True
        """Not stepped and no failure: a read may have to produce the initial point first (see _before_first_step)."""
        self._steady = False
        """doStep's fast path is open: initialised without failure, stepped once, and every input known finite
        (checked by the last checked step, and no value written since whose sum was not finite: set_real sums
        the values it writes, so the doStep of an unchanged or finite input list skips the per-input check)."""
        self._in = slice(0, 0)
        self._inputs = self.real_values
        self._input_view = memoryview(self._inputs)
        self._feedthrough = False
        self._plans: dict[tuple[int, ...], tuple[slice | np.ndarray, frozenset[int]]] = {}
        """Value references of a batched get/set -> (index into :attr:`real_values`, fixed parameters among them)."""
        self._get_memo: tuple[list[int] | None, Any] = (None, None)
        self._set_memo: tuple[list[int] | None, Any] = (None, None)
        """The last list of value references of get_real / set_real (a host repeats the same list every step)
        and its reader / writer (:meth:`_reader`, :meth:`_writer`): one list comparison instead of a look-up.
        set_real's only once initialised, for lists without fixed parameters (the others take the checked
        path every time)."""
        self._kind_memo: dict[str, list[int]] = {}
        """Per type (Integer, Boolean, String): the last list of value references found of that type."""
        self._pick_memo: dict[str, tuple[list[int] | None, Any]] = dict.fromkeys(("Integer", "Boolean", "String"),
                                                                                 (None, None))
        """Per type: the last list of value references read and its picker (:meth:`_get_other`)."""

    # ---------------------------------------------------------------- declaration
    def _declare(self, name: str, kind: str, causality: str, unit: str | None, description: str) -> Port:
        if not description:
            raise ValueError(f"{type(self).__name__}: variable '{name}' needs a description")
        if kind == "Real" and unit not in UNITS:
            raise ValueError(f"{type(self).__name__}: variable '{name}' has unit {unit!r}, not one of UNITS")
        if name in self.port:
            raise ValueError(f"{type(self).__name__}: variable '{name}' declared twice")
        port = Port(name, kind, causality, unit, description, value_reference=len(self.ports))
        self.ports.append(port)
        self.port[name] = port
        return port

    def add_real(self, name: str, causality: str, unit: str, description: str, start: float = 0.0, *,
                 minimum: float | None = None, maximum: float | None = None) -> int:
        """Declare a Real port (``minimum``/``maximum``: its declared inclusive bounds); returns its position in
        :attr:`real_values`."""
        port = self._declare(name, "Real", causality, unit, description)
        port.minimum, port.maximum = minimum, maximum
        port.slot = len(self._real_start)
        self._real_start.append(float(start))
        slot = port.slot
        self._register(port, lambda: self.real_values[slot], lambda v: self._set_slot(slot, v))
        self._real_slot[port.value_reference] = slot
        return slot

    def _set_slot(self, slot: int, value: float) -> None:
        """Write one Real by position (the tool's own variable setters): doStep then checks every input."""
        self.real_values[slot] = value
        self._steady = False

    def add_vector(
        self,
        name: str,
        n: int,
        causality: str,
        units: str | tuple[str, ...],
        description: str,
        start: float | tuple[float, ...] = 0.0,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> slice:
        """Declare ``name[1..n]`` (FMI structured names); ``description`` may use ``{i}`` (1-based).

        ``minimum``/``maximum`` bound every element. Returns the slice of :attr:`real_values` holding the vector.
        """
        units = (units,) * n if isinstance(units, str) else tuple(units)
        starts = (float(start),) * n if isinstance(start, int | float) else tuple(start)
        first = len(self._real_start)
        for i in range(n):
            self.add_real(f"{name}[{i + 1}]", causality, units[i], description.format(i=i + 1), starts[i],
                          minimum=minimum, maximum=maximum)
        return slice(first, first + n)

    def add_other(self, name: str, kind: str, causality: str, description: str, start: Any) -> None:
        """Declare an Integer, Boolean or String port (no unit in FMI 2.0)."""
        port = self._declare(name, kind, causality, None, description)
        vr, convert = port.value_reference, _TYPES[kind]
        self._values[vr] = convert(start)
        self._register(port, lambda: self._values[vr], lambda v: self._values.__setitem__(vr, convert(v)))

    def add_dataclass_parameters(
        self, cls: type, defaults: Any, names: list[str] | None = None, prefix: str = "", role: str = "",
        note: str = "",
    ) -> dict[str, slice | int]:
        """Declare a Real parameter (a vector for a tuple field) per field of the dataclass ``cls``.

        Unit, description and least value come from the field's metadata (``unit``: one per element for a
        tuple, ``description``, optional ``min``: declared as the inclusive FMI ``min``, also for a strict
        bound, which the component then enforces itself); start values from the instance ``defaults``.
        ``names`` selects fields (default: every field with metadata), ``prefix`` prefixes the variable names,
        ``role`` the descriptions, ``note`` is appended to them.
        Returns field name -> slot (scalar) or slice (vector) in :attr:`real_values`.
        """
        every = dataclasses.fields(cls)
        chosen = [f for f in every if f.name in names] if names is not None else [f for f in every if f.metadata]
        missing = [f.name for f in chosen if "unit" not in f.metadata or "description" not in f.metadata]
        if missing or (names is not None and len(chosen) != len(names)):
            raise ValueError(f"{type(self).__name__}: {cls.__name__} fields {missing or names} lack unit/description")
        slots: dict[str, slice | int] = {}
        for f in chosen:
            unit, text, value = f.metadata["unit"], role + f.metadata["description"] + note, getattr(defaults, f.name)
            low = f.metadata.get("min")
            if isinstance(value, tuple):
                text = f"{text}: element {{i}}"
                slots[f.name] = self.add_vector(prefix + f.name, len(value), PARAMETER, unit, text, value, minimum=low)
            else:
                slots[f.name] = self.add_real(prefix + f.name, PARAMETER, unit, text, value, minimum=low)
        return slots

    def value(self, name: str) -> Any:
        """Current value of a port by name (initialisation-time use only: a dictionary look-up)."""
        port = self.port[name]
        return float(self.real_values[port.slot]) if port.kind == "Real" else self._values[port.value_reference]

    def depends(self, output: str, *, direct: tuple[str, ...] = (), initial: tuple[str, ...] = ()) -> None:
        """Record the ModelStructure dependencies of an output (names of other ports)."""
        for name in (*direct, *initial):
            if name not in self.port:
                raise ValueError(f"{type(self).__name__}: dependency '{name}' of '{output}' is not a port")
        self.port[output].output_deps = tuple(direct)
        self.port[output].initial_deps = tuple(initial)

    def seal_ports(self) -> None:
        """End of declarations: allocate the Real array and locate the contiguous input block."""
        self.real_values = np.array(self._real_start, dtype=float)
        inputs = [p.slot for p in self.ports if p.causality == INPUT and p.kind == "Real"]
        if inputs and inputs != list(range(inputs[0], inputs[0] + len(inputs))):
            raise ValueError(f"{type(self).__name__}: Real inputs must be declared contiguously")
        self._in = slice(inputs[0], inputs[-1] + 1) if inputs else slice(0, 0)
        self._inputs = self.real_values[self._in]
        self._input_view = memoryview(self._inputs)  # summed by doStep's check: no list built
        self._parameter_vrs = frozenset(p.value_reference for p in self.ports if p.causality == PARAMETER)
        self._feedthrough = any(p.output_deps for p in self.ports if p.causality == OUTPUT)
        self._after_seal()

    # ---------------------------------------------------------------- model description (used by the tool base)
    def unit_definitions(self, extra: tuple[str, ...] = ()) -> Element:
        """``UnitDefinitions`` of every unit a Real port uses, and ``extra`` (the same in FMI 2.0 and 3.0)."""
        unit_definitions = Element("UnitDefinitions")
        for name in sorted({p.unit for p in self.ports if p.kind == "Real"} | set(extra)):
            unit = SubElement(unit_definitions, "Unit", name=name)
            if UNITS[name]:
                SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
        return unit_definitions

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The tool base's model description plus the declared ``min`` and ``max`` of each bounded Real.

        FMI 2.0 puts them on the ``Real`` element of a ``ScalarVariable``, FMI 3.0 on the ``Float64``
        variable itself; written with 17 significant digits (exact for a double).
        """
        root = super().to_xml(model_options)
        bounded = {p.name: p for p in self.ports if p.minimum is not None or p.maximum is not None}
        for element in root.find("ModelVariables") if bounded else ():
            port = bounded.get(element.get("name"))
            if port is None:
                continue
            target = element.find("Real") if FMI_VERSION.startswith("2") else element
            for key, bound in (("min", port.minimum), ("max", port.maximum)):
                if bound is not None:
                    target.set(key, f"{bound:.17g}")
        return root

    def dependency_vrs(self, names: tuple[str, ...]) -> list[int]:
        """Sorted value references of the ports ``names``."""
        return sorted({self.port[n].value_reference for n in names})

    # ---------------------------------------------------------------- FMI calls
    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None, tolerance: float | None = None):
        self.start_time = self.time = float(start_time)
        self.start_time_given = True

    def exit_initialization_mode(self) -> None:
        self._steady = False  # doStep checks everything again
        try:
            for port in self.ports:
                if port.kind == "Real" and port.causality == PARAMETER:
                    value = float(self.real_values[port.slot])
                    if not math.isfinite(value):
                        raise ValueError(f"parameter '{port.name}' must be finite, got {value!r}")
            self.initialize()
            self.initial_outputs()
        except Exception as exc:
            self.failure = f"{type(self).__name__}: initialisation failed: {exc}"
            self._fresh = False
            self.log(self.failure, status=Status.error)
            self._raise_to_host(self.failure, exc)
        self.initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._steady:
            # initialised, no failure, stepped once, and every input known finite (see _steady): the checks of
            # _checked_step would all pass, so only the step itself is left
            try:
                self.step(current_time, step_size)
            except Exception as exc:
                return self._step_failed(current_time, exc)
            self.time = current_time + step_size
            return True
        return self._checked_step(current_time, step_size)

    def _step_failed(self, current_time: float, exc: Exception) -> bool:
        """Report an exception of :meth:`step` to the host (fmi2Error in the log; doStep returns False: discard)."""
        self.log(f"{type(self).__name__}: step at t = {current_time!r} s failed: {exc}", status=Status.error)
        return False

    def _checked_step(self, current_time: float, step_size: float) -> bool:
        """doStep with every check: state, inputs finite (else refused, state kept), first step."""
        if self.failure is not None or not self.initialized:
            reason = self.failure or "not initialised"
            self.log(f"{type(self).__name__}: cannot step, {reason}", status=Status.error)
            return False
        # a sum of the inputs is finite if every input is (and non-finite if one is, or on overflow)
        if not _isfinite(sum(self._input_view)) and (bad := self._non_finite_input()) is not None:
            value = float(self.real_values[bad.slot])
            self.log(
                f"{type(self).__name__}: input {bad.name} = {value!r} at t = {current_time!r} s "
                "is not finite; step refused, state kept",
                status=Status.error,
            )
            return False
        if not self.stepped:
            self._first_step(current_time)
        try:
            self.step(current_time, step_size)
        except Exception as exc:
            return self._step_failed(current_time, exc)
        finally:
            # the inputs were found finite and step() does not write them: the next doStep may skip the checks
            self.stepped = self._steady = True
            self._fresh = False
        self.time = current_time + step_size
        return True

    def initialize(self) -> None:
        """Build the component objects from the parameters (exitInitializationMode, or a preview)."""
        raise NotImplementedError

    def initial_outputs(self) -> None:
        """The one hook for the outputs before the first step: set them from the component objects and inputs.

        Called by the base class (never by the adapter)

        - at exitInitializationMode, right after :meth:`initialize`;
        - then, until the first doStep, whenever the host reads a variable, if some output has a direct
          feedthrough (``depends(direct=...)``): such outputs follow the inputs the host sets, as
          ``ModelStructure/Outputs`` declares; FMUs without feedthrough keep the point of exit;
        - in initialisation mode, whenever the host reads a variable, after a silent :meth:`initialize`,
          if :attr:`preview_in_initialization` is set.

        The default does nothing: the outputs keep their start values until the first step.
        """

    def step(self, current_time: float, step_size: float) -> None:
        """Advance from current_time to current_time + step_size (s) with the inputs held."""
        raise NotImplementedError

    def _non_finite_input(self) -> Port | None:
        return next((p for p in self.ports if p.kind == "Real" and p.causality == INPUT
                     and not math.isfinite(self.real_values[p.slot])), None)

    def _plan(self, vrs: list[int], call: str) -> tuple[slice | np.ndarray, frozenset[int]]:
        """Index of ``vrs`` into :attr:`real_values` (a slice when their slots are consecutive) and the
        fixed parameters among them, computed once per list of value references (a host reads and writes
        the same lists every step)."""
        try:
            slots = [self._real_slot[vr] for vr in vrs]
        except KeyError as exc:
            self._raise_to_host(f"{type(self).__name__}: {call}: value reference {exc} is not a Real variable", exc)
        if slots and slots == list(range(slots[0], slots[0] + len(slots))):
            index: slice | np.ndarray = slice(slots[0], slots[0] + len(slots))
        else:
            index = np.array(slots, dtype=np.intp)
        if len(self._plans) >= 256:
            self._plans.clear()  # a host with ever new lists: bounded memory
        plan = self._plans[tuple(vrs)] = (index, self._parameter_vrs.intersection(vrs))
        return plan

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        memo = self._set_memo
        if vrs == memo[0] and len(values) == len(vrs):
            # the host's list of the last call again (it sets the same inputs every step): no look-up
            memo[1](*values)
            # a sum of floats is finite only if every term is (an overflow makes doStep check for nothing)
            if not _isfinite(sum(values)):
                self._steady = False
            return
        self._steady = False  # a list written for the first time (or with fixed parameters): doStep checks all
        plan = self._plans.get(tuple(vrs)) or self._plan(vrs, "setReal")
        if len(values) != len(vrs):
            raise ValueError(f"setReal: {len(vrs)} value references, {len(values)} values")
        if not self.initialized:
            self.host_set.update(vrs)
        elif not plan[1]:
            self.real_values[plan[0]] = values
            self._set_memo = (list(vrs), self._writer(plan[0], len(vrs)))  # initialised, no fixed parameter
            return
        slot, real = self._real_slot, self.real_values
        if self.initialized:
            fixed = plan[1]
            if fixed:
                names = sorted(self.ports[vr].name for vr in fixed)
                self.log(f"{type(self).__name__}: parameters {names} are fixed after initialisation; "
                         "new values ignored", status=Status.warning)
                pairs = [(vr, v) for vr, v in zip(vrs, values, strict=True) if vr not in fixed]
                vrs, values = [p[0] for p in pairs], [p[1] for p in pairs]
        for vr, v in zip(vrs, values, strict=True):
            real[slot[vr]] = v

    def _before_first_step(self) -> None:
        """The initial point on a read before the first doStep (see :meth:`initial_outputs`)."""
        if self.initialized:
            if self._feedthrough:
                try:
                    self.initial_outputs()
                except Exception as exc:
                    self._raise_to_host(f"{type(self).__name__}: initial outputs failed: {exc}", exc)
        elif self.preview_in_initialization:
            own = self.__dict__.get("log")
            self.log = lambda *args, **kwargs: None  # warnings belong to exitInitializationMode, said once
            try:
                self.initialize()
                self.initial_outputs()
            except Exception:
                pass  # reported by exitInitializationMode
            finally:
                if own is None:
                    del self.log
                else:
                    self.log = own

    def get_real(self, vrs: list[int]) -> list[float]:
        memo = self._get_memo
        if vrs == memo[0]:
            return memo[1]()  # remembered only when not fresh: no initial point to produce first
        if self._fresh:
            self._before_first_step()
        plan = self._plans.get(tuple(vrs)) or self._plan(vrs, "getReal")
        if not self._fresh:
            self._get_memo = (list(vrs), self._reader(plan[0]))
        return self.real_values[plan[0]].tolist()

    def _reader(self, index: slice | np.ndarray) -> Any:
        """``() -> list of float``: the Reals at ``index`` (a slice: a view taken once, ~0.4 µs less per call, read
        through a memoryview, whose tolist is ~50 ns faster than numpy's for the same doubles)."""
        if isinstance(index, slice):
            return memoryview(self.real_values[index]).tolist
        real = self.real_values
        return lambda: real[index].tolist()

    def _writer(self, index: slice | np.ndarray, n: int) -> Any:
        """``(*values) -> None``: write ``n`` Reals at ``index``; a slice through a compiled ``struct`` of n
        native doubles (the same IEEE bits as numpy's assignment, in half the time for a list of floats), bound
        by ``functools.partial`` (no Python frame per call)."""
        real = self.real_values
        if isinstance(index, slice):
            # into a byte view of the array: its buffer is cheaper to take per call than the array's own
            return functools.partial(struct.Struct(f"{n}d").pack_into, memoryview(real).cast("B"), 8 * int(index.start))
        return lambda *values: real.__setitem__(index, list(values))

    def _check_kind(self, kind: str, vrs: list[int]) -> None:
        if vrs == self._kind_memo.get(kind):
            return  # the list checked last time (a host reads the same list every step)
        for vr in vrs:
            if vr >= len(self.ports) or self.ports[vr].kind != kind:
                self._raise_to_host(f"{type(self).__name__}: value reference {vr} is not a {kind} variable", None)
        self._kind_memo[kind] = list(vrs)

    def _get_other(self, kind: str, vrs: list[int]) -> list[Any]:
        """A get of Integer, Boolean or String values without the remembered picker: checks (the initial point
        first if fresh), then, once not fresh, remembers the list and its picker (``(values) -> tuple`` of the
        values of ``vrs`` in :attr:`_values`) as the last list of that type (a host reads the same every step)."""
        if self._fresh:
            self._before_first_step()
        self._check_kind(kind, vrs)
        keys = tuple(vrs)
        # (an itemgetter of one key returns the value, not a tuple; of none, it cannot be made)
        pick: Any = operator.itemgetter(*keys) if len(keys) > 1 else lambda values: tuple(map(values.__getitem__, keys))
        if not self._fresh:
            self._pick_memo[kind] = (list(vrs), pick)
        return list(pick(self._values))

    # the remembered list: one frame per call, no comprehension (a function call of its own before Python 3.12)
    # and no conversion (see _values): the host reads the controller's Integer outputs at every step
    def get_integer(self, vrs: list[int]) -> list[int]:
        memo = self._pick_memo["Integer"]
        return list(memo[1](self._values)) if vrs == memo[0] else self._get_other("Integer", vrs)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        memo = self._pick_memo["Boolean"]
        return list(memo[1](self._values)) if vrs == memo[0] else self._get_other("Boolean", vrs)

    def get_string(self, vrs: list[int]) -> list[str]:
        memo = self._pick_memo["String"]
        return list(memo[1](self._values)) if vrs == memo[0] else self._get_other("String", vrs)

    def _set_other(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        self._check_kind(kind, vrs)
        if not self.initialized:
            self.host_set.update(vrs)
        for vr, v in zip(vrs, values, strict=True):
            self._values[vr] = v

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set_other("Integer", vrs, [int(v) for v in values])

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set_other("Boolean", vrs, [bool(v) for v in values])

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set_other("String", vrs, [str(v) for v in values])

    def _raise_to_host(self, message: str, cause: BaseException | None) -> NoReturn:
        """Log ``message`` at fmi2Error and raise, so that the current FMI call fails without harm.

        Inside pythonfmu's C wrapper, first compensate its exception path
        (:func:`fmus._pythonfmu_fixes.before_raising`); elsewhere just raise.
        """
        if self.failure != message:
            self.log(message, status=Status.error)
        self._before_raising()
        raise SlaveCallError(message) from cause
