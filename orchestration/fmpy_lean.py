"""fmpy without the eager imports of its package ``__init__``: the one workaround of the project for fmpy.

**The upstream cost** (fmpy 0.3.x, ``fmpy/__init__.py``, its last lines): the package imports
``fmpy.model_description``, ``fmpy.simulation`` and ``fmpy.util`` "to make the functions available in the fmpy
module" (``read_model_description``, ``simulate_fmu``, ``instantiate_fmu``, ``plot_result``, ``read_csv``,
``write_csv``). Any ``import fmpy.fmi2`` therefore pays for them: attrs classes, lxml, numpy's record
helpers, ~30 ms of a run's start on a 2-core VM (fmpy's import 41 ms, lean 9 ms, ``-X importtime``), though a
run whose FMU interfaces are kept (:func:`orchestration.fmu_cache.kept`) needs none of them: it loads FMUs
through ``fmpy.fmi1``/``fmi2``/``fmi3``, which import only the package's ctypes helpers.

:func:`install` makes the next import of fmpy execute the package's ``__init__`` without those last lines,
and gives the package a module ``__getattr__`` (PEP 562) that imports each of those names, and those three
submodules, at its first use: ``from fmpy import read_model_description`` or ``fmpy.util.fmu_info`` work as
before, an instant later.

Gated: only for an fmpy whose installed version is 0.3.x and whose ``__init__`` ends with exactly the lines
above (:data:`EAGER_TAIL`); with any other fmpy, or when fmpy is imported already, it does nothing and fmpy is
imported as it is. ``UUV_COSIM_FMPY_LEAN=0`` turns it off.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import os
import sys
from types import ModuleType
from typing import Any, cast

__all__ = ["EAGER_TAIL", "LAZY_NAMES", "install", "installed"]

EAGER_TAIL = (
    "\n# make the functions available in the fmpy module\n"
    "from .model_description import read_model_description\n"
    "from .simulation import simulate_fmu, instantiate_fmu\n"
    "from .util import plot_result, read_csv, write_csv\n"
)
"""The end of fmpy 0.3.x's ``__init__.py`` that :func:`install` leaves out."""

LAZY_NAMES = {
    "read_model_description": "model_description",
    "simulate_fmu": "simulation",
    "instantiate_fmu": "simulation",
    "plot_result": "util",
    "read_csv": "util",
    "write_csv": "util",
}
"""Each name :data:`EAGER_TAIL` imports -> the fmpy submodule it comes from (imported at the name's first use)."""

_SUBMODULES = frozenset(LAZY_NAMES.values())


def installed() -> bool:
    """Whether the fmpy package in ``sys.modules`` is the lean one of :func:`install`."""
    module = sys.modules.get("fmpy")
    return module is not None and getattr(module, "_uuv_cosim_lean", False)


def install() -> None:
    """Make the next ``import fmpy`` (of any of its submodules too) the lean one (see the module's docstring).

    Puts a finder first in ``sys.meta_path`` that answers for the package ``fmpy`` alone, once, and costs
    nothing until then. Does nothing when fmpy is imported already or ``UUV_COSIM_FMPY_LEAN`` is ``0``; for an
    fmpy other than 0.3.x with the known tail, the finder leaves the import to Python's own.
    """
    if "fmpy" in sys.modules or os.environ.get("UUV_COSIM_FMPY_LEAN") == "0":
        return
    if not any(isinstance(finder, _LeanFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, _LeanFinder())


class _LeanFinder:
    """A meta path finder (importlib.abc's protocol; not its class, whose import costs ~10 ms): finds the package
    ``fmpy`` through Python's path finder and loads it lean if its source is known."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if fullname != "fmpy":
            return None
        sys.meta_path.remove(self)        # once: a failed or foreign fmpy is Python's to import
        spec = importlib.machinery.PathFinder.find_spec(fullname)
        source = _known_source(spec)
        if spec is None or source is None:
            return spec
        return importlib.util.spec_from_file_location(fullname, spec.origin, loader=cast(Any, _LeanLoader(source)),
                                                      submodule_search_locations=spec.submodule_search_locations)


class _LeanLoader:
    """A loader (importlib.abc's protocol): executes fmpy's ``__init__`` without :data:`EAGER_TAIL`, and gives the
    package :func:`_lazy_attribute` as its module ``__getattr__``."""

    def __init__(self, source: str) -> None:
        self._source = source

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> None:
        return None                        # the default module

    def exec_module(self, module: ModuleType) -> None:
        code = compile(self._source[: -len(EAGER_TAIL)], module.__file__ or "fmpy/__init__.py", "exec")
        exec(code, module.__dict__)
        setattr(module, "__getattr__", _lazy_attribute)  # noqa: B010 (a module attribute, PEP 562)
        setattr(module, "_uuv_cosim_lean", True)  # noqa: B010


def _known_source(spec: importlib.machinery.ModuleSpec | None) -> str | None:
    """fmpy's ``__init__`` source if this workaround knows it (0.3.x ending with :data:`EAGER_TAIL`), else None."""
    from .dist_version import installed_version

    if spec is None or spec.origin is None or not spec.submodule_search_locations:
        return None
    if not (installed_version("fmpy") or "").startswith("0.3."):
        return None
    try:
        with open(spec.origin, encoding="utf-8") as f:
            source = f.read()
    except OSError:
        return None
    return source if source.endswith(EAGER_TAIL) else None


def _lazy_attribute(name: str) -> Any:
    """The lean package's module ``__getattr__``: a name of :data:`LAZY_NAMES` or one of their submodules."""
    if name in _SUBMODULES:
        return importlib.import_module(f"fmpy.{name}")
    submodule = LAZY_NAMES.get(name)
    if submodule is None:
        raise AttributeError(f"module 'fmpy' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"fmpy.{submodule}"), name)
    package: ModuleType = sys.modules["fmpy"]
    setattr(package, name, value)   # the next use finds it without this function
    return value
