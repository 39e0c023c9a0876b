"""Shared pythonfmu plumbing of the uuv-cosim FMUs: ports, units, model structure, error reporting.

Every FMU adapter derives from :class:`PortSlave` and declares its variables ("ports") with
:meth:`PortSlave.add_real`, :meth:`PortSlave.add_vector` and friends. The base class then

- keeps every Real in one float array (inputs contiguous, so a step reads them as a view),
  with batched ``get_real``/``set_real`` that do no name look-ups;
- extends pythonfmu 0.7's model description with ``UnitDefinitions``, a ``unit`` on every Real,
  ``ModelStructure/Outputs`` with explicit ``dependencies`` and ``ModelStructure/InitialUnknowns``;
- checks every Real parameter for finiteness before the adapter's :meth:`PortSlave.initialize`,
  and every input before the adapter's :meth:`PortSlave.step`.

Failure statuses with pythonfmu 0.7.0 (its C wrapper, read and tested): a Python exception raised from
any slave method is reported to the host as **fmi2Fatal** (with a generic "Fatal py exception" text),
``do_step`` returning False as **fmi2Discard**, and the return value of ``exit_initialization_mode`` is
ignored. fmi2Error itself cannot be returned. So a failure is first logged through the FMI logger with
status fmi2Error and a message naming the variable and its value, then

- ``exit_initialization_mode`` (bad parameter) raises, so the call fails (fmi2Fatal);
- ``do_step`` (non-finite input) returns False (fmi2Discard), the state is not advanced.

Two reference-count bugs of that wrapper would crash the host within a few calls; both are
compensated exactly, on the Python side:

- its exception path releases its references to the class, the instance and the log queue once more
  than it owns (once on the exception, again in ``fmi2FreeInstance``): :meth:`PortSlave._raise_to_host`
  adds back one reference to each before raising;
- ``fmi2Instantiate`` (findClass) re-executes the entry module and then releases one reference to the
  module's globals it never took: the generated entry module (``fmus.build.ENTRY_TEMPLATE``) adds one
  each time it is re-executed that way.

``tests/integration/test_fmu_validation.py`` runs 40 instances, half of them failing, in one process
(unmitigated, it segfaults within the first few).
"""

from __future__ import annotations

import ctypes
import dataclasses
import importlib
import math
import sys
from dataclasses import dataclass
from types import ModuleType
from typing import Any, NoReturn
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = [
    "DHAT_NAMES",
    "DHAT_UNITS",
    "INPUT",
    "OUTPUT",
    "PARAMETER",
    "STATE_UNITS",
    "UNITS",
    "VEHICLE_PORTS",
    "Port",
    "PortSlave",
    "SlaveCallError",
    "add_vehicle_parameters",
    "component",
    "components",
    "declare_controller_ports",
    "vehicle_params_of",
]

INPUT = Fmi2Causality.input
OUTPUT = Fmi2Causality.output
PARAMETER = Fmi2Causality.parameter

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


def components() -> ModuleType:
    """The ``components`` package this adapter must use.

    Inside a built FMU, the FMU's entry module loads the bundled copy under a private alias and
    stores it as ``BUNDLED_COMPONENTS`` on this (aliased) ``fmus`` package; imported from the source
    tree there is no such attribute and the normally installed ``components`` is used.
    """
    package = sys.modules[__name__.rpartition(".")[0]]
    bundled = getattr(package, "BUNDLED_COMPONENTS", None)
    return bundled if bundled is not None else importlib.import_module("components")


def component(name: str) -> ModuleType:
    """Submodule ``name`` of :func:`components` (e.g. ``component("integrators")``)."""
    return importlib.import_module(f"{components().__name__}.{name}")


@dataclass
class Port:
    """One FMI scalar variable of an adapter."""

    name: str
    kind: str
    """'Real', 'Integer', 'Boolean' or 'String'."""
    causality: Fmi2Causality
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


_KINDS = {"Integer": Integer, "Boolean": Boolean, "String": String}


class PortSlave(Fmi2Slave):
    """pythonfmu slave with declared ports, units and model structure (base of every uuv-cosim FMU).

    Subclasses declare their ports in ``__init__`` (inputs first and contiguous), call
    :meth:`seal_ports`, and implement :meth:`initialize` (called by exitInitializationMode, after the
    parameters were checked finite) and :meth:`step` (called by doStep, after the inputs were checked
    finite). Both raise an exception on bad values; the base class reports it to the host.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # Only the pythonfmu C wrapper passes a logger; direct instantiation (unit tests, the builder) does not.
        self._hosted = "logger" in kwargs
        self.ports: list[Port] = []
        self.port: dict[str, Port] = {}
        self._real_start: list[float] = []
        self._real_slot: dict[int, int] = {}
        self._values: dict[int, Any] = {}
        self._parameter_vrs: frozenset[int] = frozenset()
        self.real_values = np.zeros(0)
        self.host_set: set[int] = set()
        """Value references the host set before the end of initialisation."""
        self.start_time = 0.0
        self.initialized = False
        self.failure: str | None = None
        self._in = slice(0, 0)
        self._inputs = self.real_values

    # ---------------------------------------------------------------- declaration
    def _declare(self, name: str, kind: str, causality: Fmi2Causality, unit: str | None, description: str) -> Port:
        if not description:
            raise ValueError(f"{type(self).__name__}: variable '{name}' needs a description")
        if kind == "Real" and unit not in UNITS:
            raise ValueError(f"{type(self).__name__}: variable '{name}' has unit {unit!r}, not one of UNITS")
        if name in self.port:
            raise ValueError(f"{type(self).__name__}: variable '{name}' declared twice")
        port = Port(name, kind, causality, unit, description, value_reference=len(self.vars))
        self.ports.append(port)
        self.port[name] = port
        return port

    def add_real(self, name: str, causality: Fmi2Causality, unit: str, description: str, start: float = 0.0) -> int:
        """Declare a Real port; returns its position in :attr:`real_values`."""
        port = self._declare(name, "Real", causality, unit, description)
        port.slot = len(self._real_start)
        self._real_start.append(float(start))
        slot = port.slot
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.continuous
        self.register_variable(
            Real(
                name,
                causality=causality,
                variability=variability,
                description=description,
                getter=lambda: self.real_values[slot],
                setter=lambda v: self.real_values.__setitem__(slot, v),
            ),
            nested=False,
        )
        self._real_slot[port.value_reference] = slot
        return slot

    def add_vector(
        self,
        name: str,
        n: int,
        causality: Fmi2Causality,
        units: str | tuple[str, ...],
        description: str,
        start: float | tuple[float, ...] = 0.0,
    ) -> slice:
        """Declare ``name[1..n]`` (FMI structured names); ``description`` may use ``{i}`` (1-based).

        Returns the slice of :attr:`real_values` holding the vector.
        """
        units = (units,) * n if isinstance(units, str) else tuple(units)
        starts = (float(start),) * n if isinstance(start, int | float) else tuple(start)
        first = len(self._real_start)
        for i in range(n):
            self.add_real(f"{name}[{i + 1}]", causality, units[i], description.format(i=i + 1), starts[i])
        return slice(first, first + n)

    def add_other(self, name: str, kind: str, causality: Fmi2Causality, description: str, start: Any) -> None:
        """Declare an Integer, Boolean or String port (no unit in FMI 2.0)."""
        port = self._declare(name, kind, causality, None, description)
        vr = port.value_reference
        self._values[vr] = start
        variability = Fmi2Variability.fixed if causality == PARAMETER else Fmi2Variability.discrete
        self.register_variable(
            _KINDS[kind](
                name,
                causality=causality,
                variability=variability,
                description=description,
                getter=lambda: self._values[vr],
                setter=lambda v: self._values.__setitem__(vr, v),
            ),
            nested=False,
        )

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
        self._parameter_vrs = frozenset(p.value_reference for p in self.ports if p.causality == PARAMETER)

    # ---------------------------------------------------------------- model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description plus units, UnitDefinitions and a complete ModelStructure."""
        root = super().to_xml(model_options or {})
        for port, element in zip(self.ports, root.find("ModelVariables"), strict=True):
            if port.kind == "Real":
                element.find("Real").set("unit", port.unit)
        unit_definitions = Element("UnitDefinitions")
        for name in sorted({p.unit for p in self.ports if p.kind == "Real"}):
            unit = SubElement(unit_definitions, "Unit", name=name)
            if UNITS[name]:
                SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, unit_definitions)

        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = [p for p in self.ports if p.causality == OUTPUT]
        if outputs:
            # index = 1-based position in ModelVariables = value reference + 1 (declaration order)
            for tag, deps in (("Outputs", "output_deps"), ("InitialUnknowns", "initial_deps")):
                node = SubElement(structure, tag)
                for p in outputs:
                    index = str(p.value_reference + 1)
                    SubElement(node, "Unknown", index=index, dependencies=self._indices(getattr(p, deps)))
        return root

    def _indices(self, names: tuple[str, ...]) -> str:
        return " ".join(str(i) for i in sorted({self.port[n].value_reference + 1 for n in names}))

    # ---------------------------------------------------------------- FMI calls
    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None, tolerance: float | None = None):
        self.start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        try:
            for port in self.ports:
                if port.kind == "Real" and port.causality == PARAMETER:
                    value = float(self.real_values[port.slot])
                    if not math.isfinite(value):
                        raise ValueError(f"parameter '{port.name}' must be finite, got {value!r}")
            self.initialize()
        except Exception as exc:
            self.failure = f"{type(self).__name__}: initialisation failed: {exc}"
            self.log(self.failure, status=Fmi2Status.error)
            self._raise_to_host(self.failure, exc)
        self.initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failure is not None or not self.initialized:
            reason = self.failure or "not initialised"
            self.log(f"{type(self).__name__}: cannot step, {reason}", status=Fmi2Status.error)
            return False
        # one sum is non-finite iff some input is
        if not math.isfinite(self._inputs.sum()):
            bad = next(p for p in self.ports if p.kind == "Real" and p.causality == INPUT
                       and not math.isfinite(self.real_values[p.slot]))
            value = float(self.real_values[bad.slot])
            self.log(
                f"{type(self).__name__}: input {bad.name} = {value!r} at t = {current_time!r} s "
                "is not finite; step refused, state kept",
                status=Fmi2Status.error,
            )
            return False
        try:
            self.step(current_time, step_size)
        except Exception as exc:
            self.log(f"{type(self).__name__}: step at t = {current_time!r} s failed: {exc}", status=Fmi2Status.error)
            return False
        return True

    def initialize(self) -> None:
        """Build the component objects from the parameters and set the outputs at the start time."""
        raise NotImplementedError

    def step(self, current_time: float, step_size: float) -> None:
        """Advance from current_time to current_time + step_size (s) with the inputs held."""
        raise NotImplementedError

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        slot, real = self._real_slot, self.real_values
        if self.initialized:
            fixed = self._parameter_vrs.intersection(vrs)
            if fixed:
                names = sorted(self.ports[vr].name for vr in fixed)
                self.log(f"{type(self).__name__}: parameters {names} are fixed after initialisation; "
                         "new values ignored", status=Fmi2Status.warning)
                pairs = [(vr, v) for vr, v in zip(vrs, values, strict=True) if vr not in fixed]
                vrs, values = [p[0] for p in pairs], [p[1] for p in pairs]
        else:
            self.host_set.update(vrs)
        try:
            for vr, v in zip(vrs, values, strict=True):
                real[slot[vr]] = v
        except KeyError as exc:
            self._raise_to_host(f"{type(self).__name__}: setReal: value reference {exc} is not a Real variable", exc)

    preview_in_initialization: bool = False
    """Adapters whose outputs depend only on parameters (and the start time) set this: read before the
    end of initialisation, the outputs are then computed from the parameters set so far (as
    ``initialize`` would), so that hosts that propagate values in initialisation mode (libcosim, ecos)
    see the initial point, not zeros. A preview that fails leaves the outputs as they are and logs
    nothing: exitInitializationMode reports the error."""

    def _preview(self) -> None:
        own = self.__dict__.get("log")
        self.log = lambda *args, **kwargs: None  # warnings belong to exitInitializationMode, said once
        try:
            self.initialize()
        except Exception:
            pass  # reported by exitInitializationMode
        finally:
            if own is None:
                del self.log
            else:
                self.log = own

    def get_real(self, vrs: list[int]) -> list[float]:
        if not self.initialized and self.preview_in_initialization and self.failure is None:
            self._preview()
        slot, real = self._real_slot, self.real_values
        try:
            return [real[slot[vr]] for vr in vrs]
        except KeyError as exc:
            self._raise_to_host(f"{type(self).__name__}: getReal: value reference {exc} is not a Real variable", exc)

    def _other(self, kind: str, vrs: list[int]) -> None:
        for vr in vrs:
            if vr >= len(self.ports) or self.ports[vr].kind != kind:
                self._raise_to_host(f"{type(self).__name__}: value reference {vr} is not a {kind} variable", None)

    def get_integer(self, vrs: list[int]) -> list[int]:
        self._other("Integer", vrs)
        return [int(self._values[vr]) for vr in vrs]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        self._other("Boolean", vrs)
        return [bool(self._values[vr]) for vr in vrs]

    def get_string(self, vrs: list[int]) -> list[str]:
        self._other("String", vrs)
        return [str(self._values[vr]) for vr in vrs]

    def _set_other(self, kind: str, vrs: list[int], values: list[Any]) -> None:
        self._other(kind, vrs)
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

        Inside the pythonfmu 0.7 C wrapper, first add one reference to the objects its exception path
        releases once too often (see the module docstring); elsewhere just raise.
        """
        if self.failure != message:
            self.log(message, status=Fmi2Status.error)
        if self._hosted:
            for obj in (type(self), self, self.log_queue):
                ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
        raise SlaveCallError(message) from cause


# ---------------------------------------------------------------- shared by the vehicle adapters
STATE_UNITS = ("m", "m", "m", "rad", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
"""Units of the state ``x y z phi theta psi u v w p q r`` (DESIGN.md section 1)."""
DHAT_UNITS = ("m/s2",) * 3 + ("rad/s2",) * 3
DHAT_NAMES = ("u'", "v'", "w'", "p'", "q'", "r'")
"""Channels of the lumped disturbance ``dhat[1..6]``."""
VEHICLE_PORTS: dict[str, tuple[str, str]] = {
    "m": ("kg", "Mass"),
    "l": ("m", "Arm length from the centre of gravity to each rotor"),
    "g": ("m/s2", "Gravitational acceleration"),
    "Jxx": ("kg.m2", "Moment of inertia about x_b"),
    "Jyy": ("kg.m2", "Moment of inertia about y_b"),
    "Jzz": ("kg.m2", "Moment of inertia about z_b"),
    "Jrw": ("kg.m2", "Moment of inertia of one rotor about its axis"),
    "Kf": ("N.s2/rad2", "Thrust constant: rotor thrust = Kf Omega |Omega|"),
    "Km": ("N.m.s2/rad2", "Drag-moment constant: rotor reaction moment = Km Omega |Omega|"),
    "rho": ("kg/m3", "Water density"),
    "V": ("m3", "Displaced volume"),
    "x_b": ("m", "Centre of buoyancy along x_b, from the centre of gravity"),
    "y_b": ("m", "Centre of buoyancy along y_b, from the centre of gravity"),
    "z_b": ("m", "Centre of buoyancy along z_b, from the centre of gravity (positive: above)"),
    "omega_max": ("rad/s", "Rotor speed limit: rotor speeds within [-omega_max, omega_max]"),
}
"""(unit, description) of every :class:`components.params.VehicleParams` field."""


def add_vehicle_parameters(slave: PortSlave, role: str = "") -> None:
    """Declare every VehicleParams field as a Real parameter and the String ``parameter_set``.

    The parameter-set rule (the same in every FMU): ``parameter_set`` gives the base values, and each
    vehicle parameter the host sets before the end of initialisation overrides it
    (:func:`vehicle_params_of`). ``role`` prefixes the descriptions (e.g. "Nominal model: ").
    """
    params = component("params")
    vehicle = params.VehicleParams()
    fields = [f.name for f in dataclasses.fields(vehicle)]
    missing = set(fields) - set(VEHICLE_PORTS)
    if missing:
        raise ValueError(f"{type(slave).__name__}: no unit/description for VehicleParams fields {sorted(missing)}")
    for name in fields:
        unit, text = VEHICLE_PORTS[name]
        slave.add_real(name, PARAMETER, unit, f"{role}{text} (overrides parameter_set when set)",
                       getattr(vehicle, name))
    slave.add_other("parameter_set", "String", PARAMETER,
                    f"{role}named vehicle parameter set, 'table1' or 'paper_literal' (Km = 8.6e-2); vehicle "
                    "parameters set explicitly override it (no unit: String)", "table1")


def vehicle_params_of(slave: PortSlave) -> Any:
    """The VehicleParams of the parameter-set rule from the slave's current parameter values.

    The values used are written back, so that the parameters read back what the model uses.
    """
    params = component("params")
    names = [f.name for f in dataclasses.fields(params.VehicleParams)]
    overrides = {n: float(slave.value(n)) for n in names if slave.port[n].value_reference in slave.host_set}
    vehicle = params.vehicle_params(str(slave.value("parameter_set")), **overrides)
    for n in names:
        slave.real_values[slave.port[n].slot] = getattr(vehicle, n)
    return vehicle


def declare_controller_ports(slave: PortSlave) -> tuple[slice, slice]:
    """The inputs of DESIGN.md section 5's controller interface and ``omega[1..4]``; (inputs, omega) slices."""
    xhat = slave.add_vector("xhat", 12, INPUT, STATE_UNITS,
                            "Estimate of state {i} (x y z phi theta psi u v w p q r) at the end of the step")
    for i in range(6):
        slave.add_real(f"dhat[{i + 1}]", INPUT, DHAT_UNITS[i], f"Lumped disturbance acceleration on {DHAT_NAMES[i]}")
    slave.add_vector("ref_pos", 4, INPUT, ("m", "m", "m", "rad"),
                     "Reference {i} of (x, y, z, psi) at the end of the step")
    slave.add_vector("ref_vel", 4, INPUT, ("m/s", "m/s", "m/s", "rad/s"),
                     "Time derivative of reference {i} of (x, y, z, psi)")
    acc = slave.add_vector("ref_acc", 4, INPUT, ("m/s2", "m/s2", "m/s2", "rad/s2"),
                           "Second time derivative of reference {i} of (x, y, z, psi)")
    omega = slave.add_vector("omega", 4, OUTPUT, "rad/s",
                             "Speed command of rotor {i}, applied from the end of the step on")
    return slice(xhat.start, acc.stop), omega
