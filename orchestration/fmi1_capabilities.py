"""An FMI 1.0 FMU's co-simulation capabilities, read from its XML: the one workaround of the project for that
fmpy defect.

**The upstream defect** (fmpy 0.3.x, ``fmpy/model_description.py``, ``read_model_description``): for an FMI 1.0
FMU it makes a ``CoSimulation()`` from ``<Implementation>`` and copies nothing of its
``<CoSimulation_StandAlone|CoSimulation_Tool>/<Capabilities>``, so ``canHandleVariableCommunicationStepSize``
keeps its default, False, whatever the FMU declares (the Modelica Reference-FMUs' FMI 1.0 builds declare
"true"). The master then refused runs whose last macro step is shortened (a ``step_multiple`` that does not
divide the run) with FMI 1.0 FMUs that can take them.

:func:`can_handle_variable_step` reads the attribute from the FMU's ``modelDescription.xml`` for an FMI 1.0 FMU
when the installed fmpy is a 0.3.x release (:data:`DEFECTIVE_FMPY`); otherwise, and when the XML cannot be
read, fmpy's value stands.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["DEFECTIVE_FMPY", "can_handle_variable_step"]

DEFECTIVE_FMPY = ("0.3.",)
"""Version prefixes of fmpy whose ``read_model_description`` drops FMI 1.0 ``Capabilities``."""

_TRUE = {"true", "1"}


def _fmpy_defective() -> bool:
    from .dist_version import installed_version

    version = installed_version("fmpy") or ""
    return version.startswith(DEFECTIVE_FMPY)


def _capabilities(fmu: Path) -> Any:
    """The ``Implementation/*/Capabilities`` element of the FMI 1.0 FMU file ``fmu`` (an ElementTree element), or
    None. (zipfile and ElementTree are imported here: a run whose interfaces are kept never needs them.)"""
    import zipfile
    from xml.etree import ElementTree

    try:
        with zipfile.ZipFile(fmu) as archive:
            root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError):
        return None
    for kind in ("CoSimulation_StandAlone", "CoSimulation_Tool"):
        element = root.find(f"Implementation/{kind}/Capabilities")
        if element is not None:
            return element
    return None


def can_handle_variable_step(md: Any, fmu: Path | None) -> bool:
    """Whether the FMU (fmpy's model description ``md`` of the FMU file ``fmu``) may change its communication
    step: the XML's attribute for FMI 1.0 under a defective fmpy (absent: False, FMI 1.0's default), else
    fmpy's ``canHandleVariableCommunicationStepSize`` (True when the FMU has no co-simulation interface)."""
    cs = md.coSimulation or md.modelExchange or getattr(md, "scheduledExecution", None)
    declared = bool(getattr(cs, "canHandleVariableCommunicationStepSize", True))
    if str(md.fmiVersion) != "1.0" or md.coSimulation is None or fmu is None or not _fmpy_defective():
        return declared
    capabilities = _capabilities(fmu)
    if capabilities is None:
        return declared
    return capabilities.get("canHandleVariableCommunicationStepSize", "false").strip() in _TRUE
