"""The thin FMI 3.0 layer of :class:`fmus._ports.PortSlave`: pythonfmu3 (``Fmi3Slave``).

The same ports as FMI 2.0 (names, units, descriptions, causalities, value references), mapped onto
FMI 3.0 types: Real -> Float64, Integer -> Int32, Boolean, String. What else differs:

- pythonfmu3 calls ``get_float64``/``set_float64`` and ``get_int32``/``set_int32``: they are the
  tool-neutral ``get_real``/``set_real`` and ``get_integer``/``set_integer``;
- FMI 3.0 wants one variable of causality ``independent``: ``time`` (s, the base's ``time``: the start
  time, then the end of the last step), declared after the ports (value reference = number of ports);
- ModelStructure names unknowns and their dependencies by value reference (FMI 2.0: by index);
- pythonfmu3's base sets ``description`` and ``default_experiment`` per instance (to None): the class
  attributes of the adapter are put back;
- the logger's status enumeration; pythonfmu3's defects (:mod:`fmus._pythonfmu_fixes`): the double
  release on exceptions of pythonfmu 0.7's C wrapper, wrong co-simulation capability flags, and the
  start time it never passes to the model (the outputs before the first step are those of t = 0; the
  first doStep, which gives the time, warns when it differs).

``do_step`` keeps returning a bool: pythonfmu3 maps False to fmi3Discard.
"""

from __future__ import annotations

from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import Boolean, Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Int32, String

from . import _pythonfmu_fixes

__all__ = ["FMI_VERSION", "ToolBase"]

FMI_VERSION = "3.0"
_VARIABLES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}


class ToolBase(Fmi3Slave):
    """pythonfmu3's ``Fmi3Slave`` under the tool-neutral port base."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._hosted = "logger" in kwargs
        for name in ("description", "default_experiment"):
            setattr(self, name, getattr(type(self), name, None))

    def _register(self, port: Any, getter: Any, setter: Any) -> None:
        """Register ``port`` (a :class:`fmus._ports.Port`) as a pythonfmu3 variable of value reference port.vr."""
        if port.causality == "parameter":
            variability = Fmi3Variability.fixed
        else:
            variability = Fmi3Variability.continuous if port.kind == "Real" else Fmi3Variability.discrete
        extra = {"unit": port.unit} if port.kind == "Real" else {}
        variable = _VARIABLES[port.kind](port.name, causality=Fmi3Causality[port.causality],
                                         variability=variability, description=port.description,
                                         getter=getter, setter=setter, **extra)
        self.register_variable(variable, nested=False)

    def _after_seal(self) -> None:
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, unit="s",
                                       description="Simulation time: the start time, then the end of the last step",
                                       getter=lambda: self.time, setter=None), nested=False)

    def _first_step(self, current_time: float) -> None:
        # pythonfmu3 drops fmi3EnterInitializationMode's startTime (fmus._pythonfmu_fixes.start_time_lost)
        if not self.start_time_given and _pythonfmu_fixes.start_time_lost() and current_time != self.start_time:
            self.log(f"{type(self).__name__}: the first step starts at t = {current_time!r} s, but pythonfmu3 "
                     f"{_pythonfmu_fixes.tool_version('pythonfmu3')} does not pass the start time to the model: the "
                     f"outputs before this step were computed for t = {self.start_time!r} s", status=1)
            self.start_time = self.time = current_time

    def log(self, msg: str, status: int = 0, category: str | None = None, debug: bool = False) -> None:
        super().log(msg, Fmi3Status(int(status)), category, debug)

    def _before_raising(self) -> None:
        if self._hosted:
            _pythonfmu_fixes.before_raising(self, "pythonfmu3")

    # ---------------------------------------------------------------- FMI 3.0 call names
    def get_float64(self, vrs: list[int]) -> list[float]:
        memo = self._get_memo  # the base's remembered list (never holds time, which is no Real port)
        if vrs == memo[0]:
            return memo[1]()
        time_vr = len(self.ports)
        if time_vr in vrs:
            return [self.time if vr == time_vr else self.get_real([vr])[0] for vr in vrs]
        return self.get_real(vrs)

    def set_float64(self, vrs: list[int], values: list[float]) -> None:
        self.set_real(vrs, values)

    def get_int32(self, vrs: list[int]) -> list[int]:
        return self.get_integer(vrs)

    def set_int32(self, vrs: list[int], values: list[int]) -> None:
        self.set_integer(vrs, values)

    # ---------------------------------------------------------------- model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu3's model description with our UnitDefinitions and a ModelStructure with dependencies."""
        root = super().to_xml(model_options or {})
        _pythonfmu_fixes.cosimulation_options(root, model_options or {})
        old = root.find("UnitDefinitions")
        if old is not None:
            root.remove(old)
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, self.unit_definitions(extra=("s",)))  # "s": the unit of time
        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = [p for p in self.ports if p.causality == "output"]
        for tag, deps in (("Output", "output_deps"), ("InitialUnknown", "initial_deps")):
            for p in outputs:
                vrs = " ".join(str(vr) for vr in self.dependency_vrs(getattr(p, deps)))
                SubElement(structure, tag, valueReference=str(p.value_reference), dependencies=vrs)
        return root
