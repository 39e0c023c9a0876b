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

:func:`check_osp_destination` checks, writing nothing, that the XML file and the FMU copies can be
written; an existing one is refused unless ``overwrite`` (an FMU copy that is the FMU itself, the
folder being the FMUs' own, is neither refused nor copied).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from xml.etree import ElementTree as ET

from .errors import ScenarioError
from .interface import KIND_TYPE, value_text
from .scenario import Scenario
from .ssp import check_output_file, fmu_file_names
from .system import System, build_system

__all__ = ["OSP_NS", "XML_NAME", "check_osp_destination", "export_osp", "osp_text"]

OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
XML_NAME = "OspSystemStructure.xml"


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


def _xml_path(dest: str | Path) -> Path:
    dest = Path(dest)
    return dest if dest.suffix.lower() == ".xml" else dest / XML_NAME


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_osp_destination(dest: str | Path, scenario: Scenario | System | None = None, *, copy_fmus: bool = False,
                          overwrite: bool = False, option: str = "--osp") -> Path:
    """Check, writing nothing, that ``export_osp(scenario, dest, copy_fmus=...)`` can write its files: the
    XML file's absolute path.

    ``dest`` is a folder (the file is ``dest/OspSystemStructure.xml``) or an ``.xml`` file path; with
    ``copy_fmus``, the FMU copies of ``scenario`` beside it are checked too. Refused
    (:class:`~orchestration.errors.ScenarioError`, naming the file): a folder that is a file, a file that
    is a folder, a place that cannot be written, an existing file unless ``overwrite``.
    """
    folder = Path(dest).expanduser().absolute()
    if Path(dest).suffix.lower() != ".xml" and (folder.exists() or folder.is_symlink()) and not folder.is_dir():
        raise ScenarioError(f"{option} is an existing file; expected a folder (or an .xml file path)",
                            file=str(folder))
    xml = check_output_file(_xml_path(folder), overwrite=overwrite, what="OSP system structure", option=option)
    if copy_fmus and scenario is not None:
        fmus = scenario.fmus if isinstance(scenario, System) else {n: c.fmu for n, c in scenario.components.items()}
        for n, name in fmu_file_names(scenario).items():
            copy = xml.parent / name
            if not _same_file(fmus[n], copy):
                check_output_file(copy, overwrite=overwrite, what=f"FMU copy of component '{n}'", option=option)
    return xml


def export_osp(scenario: Scenario | System, dest: str | Path, *, copy_fmus: bool = False,
               overwrite: bool = True) -> Path:
    """Write ``OspSystemStructure.xml`` for a scenario (variant and overrides applied).

    Parameters
    ----------
    scenario : Scenario or System
    dest : str or pathlib.Path
        A folder (the file is ``dest/OspSystemStructure.xml``) or an ``.xml`` file path.
    copy_fmus : bool
        Copy the FMUs beside the XML file (sources are then bare file names).
    overwrite : bool
        Replace existing files (else they are refused, before the FMUs are read).

    Returns
    -------
    pathlib.Path
        The XML file.

    Raises
    ------
    ScenarioError
        A file cannot be written (:func:`check_osp_destination`), the scenario does not resolve, or a
        start value or connection cannot be written to OSP.
    """
    check_osp_destination(dest, scenario, copy_fmus=copy_fmus, overwrite=overwrite, option="OSP destination")
    system = scenario if isinstance(scenario, System) else build_system(scenario, emit_warnings=False)
    xml = _xml_path(dest)
    if copy_fmus:
        sources = fmu_file_names(system)  # the names of the same FMUs in the .ssp's resources/
    else:
        sources = {n: Path(os.path.relpath(path.resolve(), xml.parent.absolute().resolve())).as_posix()
                   for n, path in system.fmus.items()}
    text = osp_text(system, sources)  # refused before anything is written (a connection with a factor)
    try:
        xml.parent.mkdir(parents=True, exist_ok=True)
        if copy_fmus:
            for name, fmu in {name: system.fmus[n] for n, name in sources.items()}.items():  # each file once
                if not _same_file(fmu, xml.parent / name):
                    shutil.copy2(fmu, xml.parent / name)
        xml.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"OSP system structure cannot be written: {exc.strerror or exc}",
                            file=str(xml)) from exc
    return xml
