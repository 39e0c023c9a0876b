"""The thin FMI 2.0 layer of :class:`fmus._ports.PortSlave`: pythonfmu (``Fmi2Slave``).

What differs between the tools and nothing else: how a port becomes a pythonfmu variable, the model
description's units and ModelStructure (FMI 2.0 names unknowns by their 1-based index in
ModelVariables), the status enumeration of the logger, and the compensation before raising inside
pythonfmu's C wrapper (:mod:`fmus._pythonfmu_fixes`). The FMI 2.0 call names (``get_real``,
``get_integer``, ...) are those of the tool-neutral base itself.
"""

from __future__ import annotations

from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from . import _pythonfmu_fixes

__all__ = ["FMI_VERSION", "ToolBase"]

FMI_VERSION = "2.0"
_VARIABLES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


class ToolBase(Fmi2Slave):
    """pythonfmu's ``Fmi2Slave`` under the tool-neutral port base."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # only the pythonfmu C wrapper passes a logger; direct instantiation (unit tests, the builder) does not
        self._hosted = "logger" in kwargs

    def _register(self, port: Any, getter: Any, setter: Any) -> None:
        """Register ``port`` (a :class:`fmus._ports.Port`) as a pythonfmu variable of value reference port.vr.

        Not when hosted (instantiated by pythonfmu's C wrapper, at run time): the variables only serve
        ``to_xml`` (the build) and pythonfmu's own get/set and FMU-state methods; the port base replaces
        the get/set ones and the FMUs declare ``canGetAndSetFMUstate = false``. Building them cost ~20 µs
        per port at every instantiation (4.5 ms for the MPC's 199 ports; issue 13).
        """
        if self._hosted:
            return
        if port.causality == "parameter":
            variability = Fmi2Variability.fixed
        else:
            variability = Fmi2Variability.continuous if port.kind == "Real" else Fmi2Variability.discrete
        variable = _VARIABLES[port.kind](port.name, causality=Fmi2Causality[port.causality],
                                         variability=variability, description=port.description,
                                         getter=getter, setter=setter)
        self.register_variable(variable, nested=False)

    def _after_seal(self) -> None:
        """Nothing to add after the ports (FMI 2.0 has no independent variable)."""

    def _first_step(self, current_time: float) -> None:
        """Nothing to check at the first doStep (fmi2SetupExperiment gave the start time)."""

    def log(self, msg: str, status: int = 0, category: str | None = None, debug: Any = None) -> None:
        super().log(msg, Fmi2Status(int(status)), category)

    def _before_raising(self) -> None:
        if self._hosted:
            _pythonfmu_fixes.before_raising(self, "pythonfmu")

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description plus units, UnitDefinitions and a complete ModelStructure."""
        root = super().to_xml(model_options or {})
        for port, element in zip(self.ports, root.find("ModelVariables"), strict=True):
            if port.kind == "Real":
                element.find("Real").set("unit", port.unit)
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, self.unit_definitions())

        root.remove(root.find("ModelStructure"))
        structure = SubElement(root, "ModelStructure")
        outputs = [p for p in self.ports if p.causality == "output"]
        if outputs:
            # index = 1-based position in ModelVariables = value reference + 1 (declaration order)
            for tag, deps in (("Outputs", "output_deps"), ("InitialUnknowns", "initial_deps")):
                node = SubElement(structure, tag)
                for p in outputs:
                    indices = " ".join(str(vr + 1) for vr in self.dependency_vrs(getattr(p, deps)))
                    SubElement(node, "Unknown", index=str(p.value_reference + 1), dependencies=indices)
        return root
