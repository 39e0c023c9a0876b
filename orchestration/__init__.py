"""Co-simulation orchestrator on fmpy: scenarios, master algorithms, results, CLI.

Knows FMI (through fmpy) and nothing of the project's ``components``. Roles follow
libcosim: :mod:`.slave` (one FMU), :mod:`.algorithm` (Jacobi / Gauss-Seidel, multi-rate),
:mod:`.execution` (owns and runs), :mod:`.observers` (recorder, manifest),
:mod:`.manipulators` (scheduled changes). The load side, by role: :mod:`.scenario` (TOML <->
Scenario), :mod:`.interface` (model descriptions), :mod:`.names` (``component.variable``),
:mod:`.graph` (loops, order), :mod:`.system` (a Scenario resolved into a System);
:mod:`.ssp`, :mod:`.ssp_import` and :mod:`.osp` (interop); :mod:`.plots` (every figure),
:mod:`.cli` (every sub-command) and :mod:`.process_exit` (how a process that ran FMUs ends).

Python API::

    from orchestration import load_scenario, run
    sc = load_scenario("scenarios/s1_setpoint.toml", variant="baseline", set_values={"plant.m": 1.2})
    result = run(sc, out_dir="results/s1")
    result.status, result.time, result.signals["plant.x"], result.metrics
"""

from typing import TYPE_CHECKING, Any

from . import fmpy_lean
from .errors import (
                     FMUCallError,
                     NonFiniteOutputError,
                     ScenarioError,
                     ScenarioWarning,
                     SimulationFault,
                     SimulationInterrupted,
)

# before anything imports fmpy (no module of this package does at its import): fmpy's package without its eager
# imports, which a run does not need (fmpy_lean's docstring)
fmpy_lean.install()

# The rest of the API is imported when first used (PEP 562), so that importing the package loads neither numpy
# nor fmpy: the ``uuv-cosim`` program (:mod:`.program`) chooses the BLAS threads before numpy loads its OpenBLAS.
_LAZY = {
    "Execution": "execution", "RunResult": "execution", "run": "execution",
    "FMUInterface": "interface", "load_interface": "interface",
    "Scenario": "scenario", "apply_overrides": "scenario", "apply_variant": "scenario", "load_scenario": "scenario",
    "parse_scenario": "scenario",
    "System": "system", "build_system": "system",
}

if TYPE_CHECKING:
    from .execution import Execution, RunResult, run
    from .interface import FMUInterface, load_interface
    from .scenario import Scenario, apply_overrides, apply_variant, load_scenario, parse_scenario
    from .system import System, build_system


def __getattr__(name: str) -> Any:
    """A name of the API (:data:`_LAZY`), or a submodule (``orchestration.execution`` after ``import orchestration``,
    as when the package imported them itself), imported at its first use."""
    import importlib
    import importlib.util

    module = _LAZY.get(name)
    if module is None:
        if name.startswith("_") or importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module 'orchestration' has no attribute {name!r}")
        return importlib.import_module(f".{name}", __name__)
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "Execution",
    "FMUCallError",
    "FMUInterface",
    "NonFiniteOutputError",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "ScenarioWarning",
    "SimulationFault",
    "SimulationInterrupted",
    "System",
    "apply_overrides",
    "apply_variant",
    "build_system",
    "load_interface",
    "load_scenario",
    "parse_scenario",
    "run",
]
