"""Export a scenario as the OSP system structure (``OspSystemStructure.xml``) that libcosim reads.

Format: namespace ``http://opensimulationplatform.com/MSMI/OSPSystemStructure``, version 0.1
(libcosim's ``data/xsd/OspSystemStructure.xsd``, which libcosim validates against)::

    <OspSystemStructure version="0.1">
      <StartTime/> <EndTime/> <BaseStepSize/> <Algorithm>fixedStep</Algorithm>
      <Simulators>
        <Simulator name="plant" source="UUVPlant.fmu" stepSize="0.01">
          <InitialValues><InitialValue variable="m"><Real value="1.12"/></InitialValue></InitialValues>
        </Simulator>
      </Simulators>
      <Connections>
        <VariableConnection><Variable simulator="a" name="y"/><Variable simulator="b" name="u"/></VariableConnection>
      </Connections>
    </OspSystemStructure>

A component stepping every ``m`` base steps gets ``stepSize = m h``. Start values (after the
variant, overrides and the seed) become initial values. FMU sources are written relative to the
XML file, or the FMUs are copied beside it (``copy_fmus=True``) to make a self-contained folder,
under the names they have in the ``.ssp`` of the same system (:func:`orchestration.ssp.fmu_file_names`).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from xml.etree import ElementTree as ET

from .errors import ScenarioError
from .interface import KIND_TYPE, value_text
from .scenario import Scenario
from .ssp import fmu_file_names
from .system import System, build_system

__all__ = ["OSP_NS", "export_osp", "osp_text"]

OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def _num(x: float) -> str:
    return repr(float(x))


def osp_text(system: System, sources: dict[str, str]) -> str:
    """``OspSystemStructure.xml`` text of a resolved system; ``sources`` maps component -> FMU URI."""
    ET.register_namespace("", OSP_NS)

    def el(parent: ET.Element | None, tag: str, text: str | None = None, **attrs: str) -> ET.Element:
        e = ET.Element(f"{{{OSP_NS}}}{tag}", attrs) if parent is None else \
            ET.SubElement(parent, f"{{{OSP_NS}}}{tag}", attrs)
        if text is not None:
            e.text = text
        return e

    root = el(None, "OspSystemStructure", version="0.1")
    el(root, "StartTime", _num(system.t0))
    el(root, "EndTime", _num(system.stop))
    el(root, "BaseStepSize", _num(system.h))
    el(root, "Algorithm", "fixedStep")
    sims = el(root, "Simulators")
    for n, inst in system.instances.items():
        s = el(sims, "Simulator", name=n, source=sources[n], stepSize=_num(inst.step_multiple * system.h))
        if inst.start_values:
            ivs = el(s, "InitialValues")
            for sv in inst.start_values:
                typ = KIND_TYPE.get(sv.variable.kind)
                if typ is None:
                    raise ScenarioError(f"start values of type {sv.variable.type} cannot be written to OSP",
                                        component=n, variable=sv.variable.name)
                el(el(ivs, "InitialValue", variable=sv.variable.name), typ, value=value_text(typ, sv.value))
    if system.connections:
        conns = el(root, "Connections")
        for c in system.connections:
            if c.transformed:
                raise ScenarioError(f"connection {c} has a factor or offset, which a VariableConnection cannot "
                                    "carry; export to SSP instead", component=c.dst.component,
                                    variable=c.dst.variable.name)
            vc = el(conns, "VariableConnection")
            el(vc, "Variable", simulator=c.src.component, name=c.src.variable.name)
            el(vc, "Variable", simulator=c.dst.component, name=c.dst.variable.name)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def export_osp(scenario: Scenario | System, dest: str | Path, *, copy_fmus: bool = False) -> Path:
    """Write ``OspSystemStructure.xml`` for a scenario (variant and overrides applied).

    Parameters
    ----------
    scenario : Scenario or System
    dest : str or pathlib.Path
        A folder (the file is ``dest/OspSystemStructure.xml``) or an ``.xml`` file path.
    copy_fmus : bool
        Copy the FMUs beside the XML file (sources are then bare file names).

    Returns
    -------
    pathlib.Path
        The XML file.
    """
    system = scenario if isinstance(scenario, System) else build_system(scenario, emit_warnings=False)
    dest = Path(dest)
    xml = dest if dest.suffix.lower() == ".xml" else dest / "OspSystemStructure.xml"
    xml.parent.mkdir(parents=True, exist_ok=True)
    if copy_fmus:
        sources = fmu_file_names(system)  # the names of the same FMUs in the .ssp's resources/
        for name, fmu in {name: system.fmus[n] for n, name in sources.items()}.items():  # each file once
            shutil.copy2(fmu, xml.parent / name)
    else:
        sources = {n: Path(os.path.relpath(path.resolve(), xml.parent.resolve())).as_posix()
                   for n, path in system.fmus.items()}
    xml.write_text(osp_text(system, sources))
    return xml
