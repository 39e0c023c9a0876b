"""One FMU instance behind the interface the master algorithm uses (libcosim's "slave").

:class:`FMUSlave` runs an FMI 1.0, 2.0 or 3.0 co-simulation FMU. fmpy extracts the FMU, loads
its shared library and declares the C signatures; every FMI call is then made here, through
the C function itself, so that:

- what differs between the FMI versions is written once, in one call table per version
  (:data:`CALL_TABLES`: function names, argument shapes of the lifecycle calls and of
  ``doStep``, the element type and function of every variable type);
- every status is checked in one place (:meth:`FMUSlave._check`, as FMPy's ``_call``): OK and
  warning pass (warnings are counted in :attr:`FMUSlave.warnings`; the message is in the log),
  discard, error, fatal and pending raise :class:`~orchestration.errors.FMUCallError` naming the
  component, the time, the FMI call and quoting the FMU's log; an exception raised by a call
  (a Python FMU holding the GIL) is reported the same way;
- per step there is one batched ``get`` and one ``set`` call per FMU and value type, from and
  into the master's numpy buffers, resolved once by :meth:`FMUSlave.bind` (a contiguous
  Float64/Real group is read and written in place), with no name look-up in the loop.

Public interface (the :class:`Slave` protocol; an out-of-process proxy mirrors it)
---------------------------------------------------------------------------------
``FMUSlave(name, fmu, interface, *, logging_on=True, log_size=200, hold_gil=None)``
    Extracts the FMU and loads its library (raises ``FMUCallError`` for an unsupported version).
``name`` (str), ``log`` (deque of str, the FMU's last messages, ``"[LABEL] category text"``),
``time`` (float, s: the last communication point reached), ``warnings`` (int), ``status`` (int,
the worst FMI status seen).
``bind(reads, out, writes, inp, check_finite=True)``
    Before or after :meth:`initialize`: the variables read into ``out`` and written from ``inp``
    (float64 contiguous views); Real, Integer/Int*, Enumeration and Boolean variables, each slot
    holding its value as ``value_dtype(version, type)`` says (the bits of an int64/uint64 for FMI
    3.0's 64-bit integers, else a float64).
``initialize(start_values, start, stop)``
    Instantiate, set the experiment and the start values, enter initialisation mode (FMI 1.0:
    ``fmiInitializeSlave``).
``exit_initialization()``
    Leave initialisation mode (FMI 1.0: nothing to do).
``get()`` / ``set()``
    Read the bound variables into ``out`` / write ``inp`` to the bound inputs.
``step(t, h) -> bool``
    ``doStep`` from ``t`` to ``t + h``, s; True when the FMU asks to end the simulation (FMI 2.0
    ``fmi2Terminated`` after a discard, FMI 3.0 ``terminateSimulation``), ``time`` then being its
    last successful time.
``set_values(variables, values)`` / ``get_values(variables) -> list``
    By value, any type (String, FMI 3 Binary as bytes); slow path for start values, events, tests.
``close()``
    Terminate (unless an error or fatal status was seen, or initialisation mode was not left),
    free the instance, unload the library, remove the extracted files. Never raises.

The module keeps a registry of instances that are instantiated and not yet freed
(:func:`live_instances`), so tests and callers can check that a run left none behind.
"""

from __future__ import annotations

import ctypes
import math
import os
import weakref
from collections import deque
from collections.abc import Callable, Sequence
from ctypes import POINTER, byref, c_bool, c_char, c_char_p, c_double, c_size_t, c_uint, c_void_p
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from . import fmu_cache
from .errors import FMUCallError, NonFiniteOutputError
from .interface import FMUInterface, Variable
from .system import StartValue

__all__ = ["CALL_TABLES", "FMUSlave", "Slave", "live_instances", "value_dtype"]

_LIVE: weakref.WeakSet = weakref.WeakSet()
_isfinite = math.isfinite
_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


def live_instances() -> list[str]:
    """Names of FMU instances created by this module and not freed yet."""
    return sorted(s.name for s in list(_LIVE))


class Slave(Protocol):
    """What the master algorithm needs from one model instance.

    The master owns two 8-byte buffers (float64 arrays); :meth:`bind` hands the slave a view for
    the values it reads (``out``) and for the values it receives (``inp``). Each slot holds its
    value as :func:`value_dtype` says: a float64 (Real, Float32, Boolean, integers up to 32 bits,
    exact), or the int64/uint64 bits of an FMI 3.0 Int64, UInt64 or Enumeration (exact, never
    converted to float64).
    """

    name: str

    @property
    def log(self) -> Sequence[str]:
        """The model's last log messages (most recent last)."""

    def bind(self, reads: Sequence[Variable], out: np.ndarray, writes: Sequence[Variable], inp: np.ndarray,
             check_finite: bool = True) -> None:
        """Resolve the variables read into ``out`` and written from ``inp`` (views, float64)."""

    def initialize(self, start_values: Sequence[StartValue], start: float, stop: float) -> None:
        """Instantiate, set up the experiment, set start values and enter initialisation mode."""

    def exit_initialization(self) -> None:
        """Leave initialisation mode (ready to step)."""

    def get(self) -> None:
        """Read the bound variables into ``out``."""

    def set(self) -> None:
        """Write ``inp`` to the bound input variables."""

    def step(self, t: float, h: float) -> bool | None:
        """Advance from ``t`` to ``t + h`` (s); True when the model asks to end the simulation."""

    def set_values(self, variables: Sequence[Variable], values: Sequence[Any]) -> None:
        """Set variables by value (slow path, used by scheduled events)."""

    def close(self) -> None:
        """Terminate and free; never raises."""


# --------------------------------------------------------------------------- logging

# Log messages reach Python through fmpy's native proxy (it formats the variadic arguments of FMI
# 1.0/2.0). The proxy keeps ONE Python logger in a C global, so every instance shares one callbacks
# struct per FMI version and its logger dispatches on the instance name (a component name).
_LOGGERS: dict[str, weakref.WeakSet] = {}
_SHARED: dict[str, Any] = {}


def _dispatch(instance_name: Any, status: int, category: Any, message: Any) -> None:
    name = instance_name.decode("utf-8", "replace") if isinstance(instance_name, bytes) else str(instance_name)
    for slave in list(_LOGGERS.get(name, ())):
        slave._on_log(status, category, message)


def _shared_callbacks(version: str) -> Any:
    """The callbacks struct of FMI ``version`` (1 or 2), with the proxy pointed at :func:`_dispatch`."""
    from fmpy import calloc, free

    if version not in _SHARED:
        if version == "1":
            from fmpy import fmi1 as m
            cb = m.fmi1CallbackFunctions()
            raw = m.fmi1CallbackLoggerTYPE(lambda c, inst, st, cat, msg: _dispatch(inst, st, cat, msg))
            cb.allocateMemory = m.fmi1CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = m.fmi1CallbackFreeMemoryTYPE(free)
            cb.stepFinished = None
        else:
            from fmpy import fmi2 as m
            cb = m.fmi2CallbackFunctions()
            raw = m.fmi2CallbackLoggerTYPE(lambda c, inst, st, cat, msg: _dispatch(inst, st, cat, msg))
            cb.allocateMemory = m.fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = m.fmi2CallbackFreeMemoryTYPE(free)
        _SHARED[version] = (cb, raw)
    cb, raw = _SHARED[version]
    # addLoggerProxy stores cb.logger in its global and puts the proxy in cb.logger; restoring our
    # Python logger first makes the call safe to repeat (other code may have re-pointed the global)
    cb.logger = raw
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(cb))
    except Exception:  # no proxy for this platform: messages arrive unformatted, still dispatched
        pass
    return cb


# --------------------------------------------------------------------------- call tables

@dataclass(frozen=True)
class CallTable:
    """Everything that differs between FMI versions, for one version.

    Function names are the keys of fmpy's ``_functions`` (``fmi1DoStep`` for the C symbol
    ``<modelIdentifier>_fmiDoStep``). The ``*_args`` functions build the C arguments from the
    instance pointer ``c`` and the slave; a name of None means the version has no such call.
    """

    version: str
    slave_class: str
    instantiate: str
    instantiate_args: Callable[[FMUSlave], tuple]
    setup: str | None                           # before the start values
    setup_args: Callable[[Any, float, float], tuple]
    enter_init: str                             # after the start values
    enter_init_args: Callable[[Any, float, float], tuple]
    exit_init: str | None
    do_step: str
    do_step_tail: Callable[[FMUSlave], tuple]   # arguments after (c, t, h)
    end_requested: Callable[[FMUSlave, int], float | None]  # after doStep: last successful time if ending
    terminate: str
    free: str
    types: dict[str, tuple[Any, str]]           # FMI type -> (ctypes element, Get/Set suffix)
    sized: bool = False                         # FMI 3 get/set also pass the number of values

    def function(self, prefix: str, fmi_type: str) -> str:
        """Name of the ``Get``/``Set`` function of ``fmi_type``."""
        return f"fmi{self.version}{prefix}{self.types[fmi_type][1]}"


def _resource_uri(s: FMUSlave) -> bytes:
    return Path(s.unzipdir, "resources").as_uri().encode()


_V12_TYPES = {"Real": (c_double, "Real"), "Integer": (ctypes.c_int, "Integer"),
              "Enumeration": (ctypes.c_int, "Integer"), "String": (c_char_p, "String")}

CALL_TABLES: dict[str, CallTable] = {
    "1": CallTable(
        version="1", slave_class="FMU1Slave",
        instantiate="fmi1InstantiateSlave",
        instantiate_args=lambda s: (s.name.encode(), s.interface.guid.encode(), Path(s.unzipdir).as_uri().encode(),
                                    b"application/x-fmu-sharedlibrary", 0.0, False, False, s._callbacks(),
                                    s.logging_on),
        setup=None, setup_args=lambda c, t0, t1: (),
        enter_init="fmi1InitializeSlave", enter_init_args=lambda c, t0, t1: (c, t0, True, t1),
        exit_init=None,
        do_step="fmi1DoStep", do_step_tail=lambda s: (True,), end_requested=lambda s, st: None,
        terminate="fmi1TerminateSlave", free="fmi1FreeSlaveInstance",
        types={**_V12_TYPES, "Boolean": (c_char, "Boolean")}),
    "2": CallTable(
        version="2", slave_class="FMU2Slave",
        instantiate="fmi2Instantiate",
        instantiate_args=lambda s: (s.name.encode(), 1, s.interface.guid.encode(), _resource_uri(s),
                                    byref(s._callbacks()), False, s.logging_on),  # 1: fmi2CoSimulation
        setup="fmi2SetupExperiment", setup_args=lambda c, t0, t1: (c, False, 0.0, t0, True, t1),
        enter_init="fmi2EnterInitializationMode", enter_init_args=lambda c, t0, t1: (c,),
        exit_init="fmi2ExitInitializationMode",
        do_step="fmi2DoStep", do_step_tail=lambda s: (True,), end_requested=lambda s, st: s._fmi2_terminated(st),
        terminate="fmi2Terminate", free="fmi2FreeInstance",
        types={**_V12_TYPES, "Boolean": (ctypes.c_int, "Boolean")}),
    "3": CallTable(
        version="3", slave_class="FMU3Slave",
        instantiate="fmi3InstantiateCoSimulation",
        instantiate_args=lambda s: (s.name.encode(), s.interface.guid.encode(),
                                    (os.path.join(s.unzipdir, "resources") + os.path.sep).encode(), False,
                                    s.logging_on, False, False, None, 0, None, *s._callbacks3()),
        setup=None, setup_args=lambda c, t0, t1: (),
        enter_init="fmi3EnterInitializationMode", enter_init_args=lambda c, t0, t1: (c, False, 0.0, t0, True, t1),
        exit_init="fmi3ExitInitializationMode",
        do_step="fmi3DoStep", do_step_tail=lambda s: (True, *s._step_flags_refs),
        end_requested=lambda s, st: s._step_flags[3].value if s._step_flags[1] and st <= 2 else None,
        terminate="fmi3Terminate", free="fmi3FreeInstance",
        types={"Float64": (c_double, "Float64"), "Float32": (ctypes.c_float, "Float32"),
               "Int8": (ctypes.c_int8, "Int8"), "UInt8": (ctypes.c_uint8, "UInt8"),
               "Int16": (ctypes.c_int16, "Int16"), "UInt16": (ctypes.c_uint16, "UInt16"),
               "Int32": (ctypes.c_int32, "Int32"), "UInt32": (ctypes.c_uint32, "UInt32"),
               "Int64": (ctypes.c_int64, "Int64"), "UInt64": (ctypes.c_uint64, "UInt64"),
               "Enumeration": (ctypes.c_int64, "Int64"),  # FMI 3 enumerations are Int64
               "Boolean": (c_bool, "Boolean"), "String": (c_char_p, "String"),
               "Binary": (POINTER(ctypes.c_uint8), "Binary")},
        sized=True),
}
"""The call table of each FMI version (``"1"``, ``"2"``, ``"3"``)."""


_INT64_DTYPES = {ctypes.c_int64: np.dtype(np.int64), ctypes.c_uint64: np.dtype(np.uint64)}
_FLOAT64 = np.dtype(np.float64)


def value_dtype(fmi_version: str, fmi_type: str) -> np.dtype:
    """How a value of ``fmi_type`` is held in the master's 8-byte buffer slots.

    FMI 3.0 Int64, UInt64 and Enumeration: the bits of an int64 / uint64 (read a slot with
    ``buffer.view(dtype)``), so that values beyond 2**53 cross connections and reach the results
    exactly; everything else: a float64 (exact for Float32, Boolean and integers up to 32 bits).
    """
    table = CALL_TABLES.get(fmi_version[:1])
    entry = table.types.get(fmi_type) if table is not None else None
    return _INT64_DTYPES.get(entry[0], _FLOAT64) if entry is not None else _FLOAT64


def _discard_is_a_failed_step(interface: FMUInterface) -> bool:
    """True for FMUs whose ``fmi2Terminated`` does not mean a request to end the simulation.

    The one workaround of a dependency in this module. PythonFMU 0.7 (its cppfmu layer) turns a
    Python ``do_step`` that returns False, the only way a Python slave reports a failed step, into
    ``fmi2Discard`` and then answers ``fmi2GetBooleanStatus(fmi2Terminated)`` with ``fmi2True``
    (measured on 0.7.0 by ``tests/integration/test_orchestrator_fmus.py``). For those FMUs a
    discarded step is a failure, as their own error message says, not a termination request.
    Gated on the generation tool and version ``PythonFMU 0.7.x`` (``generationTool``).
    """
    tool = interface.generation_tool.split()
    return len(tool) == 2 and tool[0] == "PythonFMU" and tool[1].startswith("0.7.")


def _c_function(f: Any, restype: Any, hold_gil: bool) -> Any:
    """The C function ``f`` with result ``restype`` and ``f``'s argument types.

    fmpy declares some FMI 1.0 functions (``fmiDoStep``, ``fmiInitializeSlave``) as returning a
    string, which would hide their status; this prototype reads it. With ``hold_gil`` the call
    keeps Python's GIL (``PYFUNCTYPE``) instead of releasing it (``CFUNCTYPE``).
    """
    proto = (ctypes.PYFUNCTYPE if hold_gil else ctypes.CFUNCTYPE)(restype, *f.argtypes)
    return proto(ctypes.cast(f, c_void_p).value or 0)


_CFUNC = ctypes._CFuncPtr  # type: ignore[attr-defined]


def _bare(f: Any, hold_gil: bool) -> Any:
    """The C function ``f`` (status result) without argument types, for the per-step calls.

    ctypes converts every argument through its ``argtypes`` entry at each call (``from_param``,
    ~0.1 us each); called with arguments that are already ctypes objects (:func:`_typed`) or
    Python floats (passed as C doubles), a prototype without ``argtypes`` skips that work.
    """
    if not isinstance(f, _CFUNC):
        return f  # a Python stand-in (tests wrap the C functions): called as it is
    proto = (ctypes.PYFUNCTYPE if hold_gil else ctypes.CFUNCTYPE)(ctypes.c_int)
    return proto(ctypes.cast(f, c_void_p).value or 0)


def _typed(f: Any, args: Sequence[Any], first: int = 0) -> tuple:
    """``args`` (of positions ``first``, ``first + 1``, ... of ``f``) as ctypes objects of ``f``'s argument
    types, for :func:`_bare`: values that are not ctypes objects yet are converted once, here."""
    if not isinstance(f, _CFUNC):
        return tuple(args)
    ctype_base = (ctypes._SimpleCData, ctypes._Pointer, ctypes.Array)
    out = []
    for i, a in enumerate(args, first):
        if isinstance(a, ctype_base) or type(a).__name__ == "CArgObject":  # CArgObject: byref(...)
            out.append(a)
        else:
            out.append(f.argtypes[i](a))
    return tuple(out)


# --------------------------------------------------------------------------- batched values

class _Group:
    """Variables of one FMI type moved by one batched call, and where they sit in a buffer."""

    __slots__ = ("args", "array", "boolean", "buf", "call", "checked", "direct", "f", "n", "pos", "view", "vr")
    array: Any

    def __init__(self, ctype: Any, vrs: list[int], pos: list[int], call: str, f: Any, buf: np.ndarray) -> None:
        self.n = len(vrs)
        # the buffer as this type's values are held in it (int64/uint64 bits for 64-bit integers)
        self.buf = buf.view(_INT64_DTYPES.get(ctype, _FLOAT64))
        self.vr = (c_uint * self.n)(*vrs)
        self.pos = np.asarray(pos, dtype=np.intp)
        self.call = call
        self.checked = self.f = f  # f: the prototype with argument types; bind_instance makes the bare one
        self.boolean = ctype in (c_char, c_bool)
        self.direct = ctype is c_double and bool(np.all(np.diff(self.pos) == 1))
        if self.direct:
            # the FMI call reads/writes the master's buffer in place
            self.array = ctypes.cast(buf.ctypes.data + 8 * int(self.pos[0]), POINTER(c_double))
            self.view = None
        else:
            self.array = (ctype * self.n)()
            dtype = np.uint8 if ctype is c_char else np.dtype(ctype)
            self.view = np.frombuffer(self.array, dtype=dtype)
        self.args: tuple = ()

    def where(self) -> slice | np.ndarray:
        """The group's slots in the buffer: a slice when consecutive (a faster numpy copy), else the index array."""
        p = self.pos
        return slice(int(p[0]), int(p[-1]) + 1) if len(p) and bool(np.all(np.diff(p) == 1)) else p

    def bind_instance(self, c: Any, sized: bool, hold_gil: bool) -> None:
        """The call and its arguments once the instance pointer ``c`` is known (typed once, see :func:`_bare`)."""
        args = (c, self.vr, self.n, self.array, self.n) if sized else (c, self.vr, self.n, self.array)
        self.f = _bare(self.checked, hold_gil)
        self.args = _typed(self.checked, args)


class FMUSlave:
    """An FMI 1.0/2.0/3.0 co-simulation FMU instance with batched, checked calls.

    See the module docstring for the public interface.

    Parameters
    ----------
    name : str
        Instance name (the scenario's component name).
    fmu : str or pathlib.Path
        FMU file.
    interface : FMUInterface
        Its interface (from :func:`orchestration.interface.load_interface`).
    logging_on : bool
        Ask the FMU to log (``loggingOn``); messages are kept in :attr:`log`.
    log_size : int
        Number of log messages kept.
    hold_gil : bool, optional
        Call the FMU without releasing Python's GIL (saves a release and re-acquire per call).
        Default: True for FMUs generated by PythonFMU (they run Python in this interpreter and
        take the GIL anyway), False otherwise (a native FMU may compute long or call the logger
        from its own threads).
    """

    name: str
    interface: FMUInterface
    unzipdir: str
    logging_on: bool
    _step_flags: tuple[c_bool, c_bool, c_bool, c_double]
    _step_flags_refs: tuple[Any, ...]

    def __init__(self, name: str, fmu: str | Path, interface: FMUInterface, *, logging_on: bool = True,
                 log_size: int = 200, hold_gil: bool | None = None) -> None:
        self.name = name
        self.interface = interface
        self.fmu_path = Path(fmu)
        self.log: deque[str] = deque(maxlen=log_size)
        self.logging_on = logging_on
        self.hold_gil = interface.generation_tool.startswith("PythonFMU") if hold_gil is None else hold_gil
        self.time = 0.0
        self.warnings = 0
        self.status = 0             # worst status seen (3 error, 4 fatal: no terminate)
        self._c: Any = None
        self._initialized = False
        self._closed = True         # until the library is loaded
        self._fmu: Any = None
        self._fns: dict[str, Any] = {}
        self._reads: tuple[_Group, ...] = ()
        self._writes: tuple[_Group, ...] = ()
        self._out = np.empty(0)
        self._out_list: Callable[[], list] | None = None
        self._out_view: memoryview | None = None
        self._read_names: list[str] = []
        self._step_flags = (c_bool(), c_bool(), c_bool(), c_double())
        self._step_flags_refs = tuple(byref(x) for x in self._step_flags)
        self._step_args: tuple = ()
        self._step_c: Any = None
        self._get_plan: tuple = ()
        self._get_direct: Any = None
        self._get_args: tuple = ()
        self._set_plan: tuple = ()
        self._set_direct: Any = None
        self._set_args: tuple = ()
        table = CALL_TABLES.get(interface.fmi_version[:1])
        if table is None:
            raise FMUCallError(component=name, call="load", time=None, status=None,
                               reason=f"FMI version {interface.fmi_version} is not supported")
        self.api = table
        self._v3 = table.version == "3"    # doStep reports terminateSimulation in a flag
        from fmpy import fmi1, fmi2, fmi3

        self.unzipdir = fmu_cache.extract(self.fmu_path, interface.generation_tool)  # PythonFMU: cached, compiled
        try:
            cls = getattr({"1": fmi1, "2": fmi2, "3": fmi3}[table.version], table.slave_class)
            self._fmu = cls(guid=interface.guid, unzipDirectory=self.unzipdir,
                            modelIdentifier=interface.model_identifier, instanceName=name)
            self._do_step = self._fn(table.do_step)
        except Exception:
            fmu_cache.release(self.unzipdir)
            raise
        self._closed = False

    # ------------------------------------------------------------------ the one status check

    def _fn(self, name: str, restype: Any = ctypes.c_int) -> Any:
        """The FMU's C function ``name`` (a key of fmpy's table), resolved once."""
        f = self._fns.get(name)
        if f is None:
            raw = self._fmu._functions.get(name)
            if raw is None:
                raise FMUCallError(component=self.name, call=name, time=None, status=None,
                                   reason="is not exported by the FMU")
            f = self._fns[name] = _c_function(raw, restype, self.hold_gil)
        return f

    def _check(self, status: int, call: str, time: float | None = None) -> None:
        """The status check of every FMI call: OK and warning pass, anything else raises FMUCallError."""
        if status == 1:
            self.warnings += 1
            return
        if status != 0:
            raise self._fail(call, status=status, time=time)

    def _call(self, name: str, *args: Any) -> None:
        """Call the FMI function ``name`` (status result) and check its status."""
        try:
            st = self._fn(name)(*args)
        except FMUCallError:
            raise
        except Exception as exc:
            raise self._fail(name, exc) from exc
        if st:
            self._check(st, name)

    def _fail(self, call: str, exc: BaseException | None = None, status: int | None = None,
              time: float | None = None) -> FMUCallError:
        self.status = max(self.status, 3 if status is None else int(status))
        reason = None if exc is None else f"raised {type(exc).__name__}: {exc}"
        return FMUCallError(component=self.name, call=call, time=self.time if time is None else time,
                            status=status, log=list(self.log), reason=reason)

    # ------------------------------------------------------------------ logging

    def _on_log(self, status: int, category: Any, message: Any) -> None:
        def txt(b: Any) -> str:
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b or "")

        label = _LABELS[status] if 0 <= status < len(_LABELS) else str(status)
        cat = txt(category)
        self.log.append(f"[{label}]{' ' + cat if cat else ''} {txt(message)}")

    def _callbacks(self) -> Any:
        """FMI 1.0/2.0: the shared callbacks struct, dispatching this instance's messages to it."""
        cb = _shared_callbacks(self.api.version)
        _LOGGERS.setdefault(self.name, weakref.WeakSet()).add(self)
        return cb

    def _callbacks3(self) -> tuple[Any, Any]:
        """FMI 3.0: this instance's logMessage callback (kept alive with it) and no intermediateUpdate."""
        from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

        self._log3 = fmi3LogMessageCallback(lambda env, st, cat, msg: self._on_log(st, cat, msg))
        return self._log3, fmi3IntermediateUpdateCallback()

    # ------------------------------------------------------------------ lifecycle

    def initialize(self, start_values: Sequence[StartValue], start: float, stop: float) -> None:
        """Instantiate, set up the experiment, apply start values, enter initialisation mode.

        For FMI 1.0 (no initialisation mode) this calls ``fmiInitializeSlave`` after the
        start values.
        """
        api = self.api
        self.time = start
        try:
            c = self._fn(api.instantiate, c_void_p)(*api.instantiate_args(self))
        except Exception as exc:
            raise self._fail(api.instantiate, exc) from exc
        if not c:
            raise self._fail(api.instantiate, RuntimeError("instantiation returned NULL"))
        self._c = c
        _LIVE.add(self)
        self._bind_instance()
        if api.setup:
            self._call(api.setup, *api.setup_args(c, start, stop))
        self.set_values([sv.variable for sv in start_values], [sv.value for sv in start_values])
        self._call(api.enter_init, *api.enter_init_args(c, start, stop))

    def exit_initialization(self) -> None:
        """Leave initialisation mode (nothing to do for FMI 1.0)."""
        if self.api.exit_init:
            self._call(self.api.exit_init, self._c)
        self._initialized = True

    def close(self) -> None:
        """Terminate (unless the FMU reported error or fatal) and free the instance; never raises."""
        if self._closed:
            return
        self._closed = True
        api = self.api
        if self._c:
            if self._initialized and self.status < 3:
                try:
                    self._call(api.terminate, self._c)
                except Exception as exc:
                    self.log.append(f"[master] {api.terminate} failed: {exc}")
            try:
                self._fn(api.free, None)(self._c)
            except Exception as exc:
                self.log.append(f"[master] {api.free} failed: {exc}")
            self._c = None
        if self._fmu is not None:
            try:
                self._fmu.freeLibrary()
            except Exception as exc:
                self.log.append(f"[master] freeLibrary failed: {exc}")
        _LIVE.discard(self)
        if self.name in _LOGGERS:
            _LOGGERS[self.name].discard(self)
        fmu_cache.release(self.unzipdir)

    def __del__(self) -> None:
        # last resort; normal runs close explicitly in Execution's finally block
        if not getattr(self, "_closed", True):
            self.close()

    # ------------------------------------------------------------------ the stepping loop

    def bind(self, reads: Sequence[Variable], out: np.ndarray, writes: Sequence[Variable], inp: np.ndarray,
             check_finite: bool = True) -> None:
        """Resolve, once, the value references read into ``out`` and written from ``inp``.

        Parameters
        ----------
        reads, writes : sequence of Variable
            Variables read after each step / written before each step (numeric or Boolean).
        out, inp : ndarray of float64, 1-D, contiguous
            Views into the master's buffers (same lengths as ``reads`` / ``writes``).
        check_finite : bool
            Raise NonFiniteOutputError when a read value is NaN or Inf.
        """
        if out.dtype != np.float64 or inp.dtype != np.float64 or len(out) != len(reads) or len(inp) != len(writes):
            raise ValueError("bind: buffers must be float64 views matching the variable lists")
        if not (out.flags.c_contiguous and inp.flags.c_contiguous):
            raise ValueError("bind: buffers must be contiguous")
        self._out = out
        self._inp = inp
        self._read_names = [v.name for v in reads]
        # the finite check covers the float64 slots (the 64-bit integers, put last by the master, hold bits)
        floats = [i for i, v in enumerate(reads) if value_dtype(self.api.version, v.type) == _FLOAT64]
        self._floats = np.asarray(floats, dtype=np.intp)
        self._out_view = None
        if not check_finite or not floats:
            self._out_list = None
        elif floats == list(range(len(floats))):
            self._out_list = None
            self._out_view = out[:len(floats)].data  # a memoryview, summed in place: no list built
        else:
            self._out_list = lambda: out.take(self._floats).tolist()
        self._reads = self._groups(reads, "Get", out)
        self._writes = self._groups(writes, "Set", inp)
        if self._c:
            self._bind_instance()

    def _groups(self, variables: Sequence[Variable], prefix: str, buf: np.ndarray) -> tuple[_Group, ...]:
        by_type: dict[str, tuple[list[int], list[int]]] = {}
        for i, var in enumerate(variables):
            if var.kind not in ("real", "integer", "boolean") or var.type not in self.api.types:
                raise FMUCallError(component=self.name, call="bind", time=None, status=None,
                                   reason=f"cannot move variable '{var.name}' of type {var.type}")
            vrs, pos = by_type.setdefault(var.type, ([], []))
            vrs.append(var.value_reference)
            pos.append(i)
        groups = []
        for typ, (vrs, pos) in by_type.items():
            call = self.api.function(prefix, typ)
            groups.append(_Group(self.api.types[typ][0], vrs, pos, call, self._fn(call), buf))
        return tuple(groups)

    def _bind_instance(self) -> None:
        for g in self._reads + self._writes:
            g.bind_instance(self._c, self.api.sized, self.hold_gil)
        # what get() and set() iterate over, as plain tuples (no attribute look-up per step)
        self._get_plan = tuple((g.f, g.args, g.view, g.buf, g.where(), g) for g in self._reads)
        one = len(self._reads) == 1 and self._reads[0].direct
        self._get_direct, self._get_args = (self._reads[0].f, self._reads[0].args) if one else (None, ())
        self._set_plan = tuple((g.f, g.args, g.view, g.buf, g.where(), g.boolean, g) for g in self._writes)
        one = len(self._writes) == 1 and self._writes[0].direct
        self._set_direct, self._set_args = (self._writes[0].f, self._writes[0].args) if one else (None, ())
        self._step_args = _typed(self._do_step, self.api.do_step_tail(self), 3)
        self._step_c = _typed(self._do_step, (self._c,))[0]

    def get(self) -> None:
        """Read every bound variable into ``out`` (one call per type)."""
        try:
            if self._get_direct is not None:
                # the common case, one contiguous Float64/Real group read in place
                st = self._get_direct(*self._get_args)
                if st:
                    self._check(st, self._reads[0].call)
            else:
                self._get_groups()
        except FMUCallError:
            raise
        except Exception as exc:
            raise self._fail(self._reads[0].call, exc) from exc
        # a sum of floats is finite unless a term is NaN/Inf (an overflow is re-checked exactly)
        view = self._out_view
        if view is not None:
            if not _isfinite(sum(view)):
                self._non_finite()
        elif self._out_list is not None and not _isfinite(sum(self._out_list())):
            self._non_finite()

    def _get_groups(self) -> None:
        """Every group: one batched call each, copied into the buffer unless read in place."""
        for f, args, view, buf, pos, g in self._get_plan:
            st = f(*args)
            if st:
                self._check(st, g.call)
            if view is not None:
                buf[pos] = view

    def _non_finite(self) -> None:
        bad = [self._read_names[i] for i in self._floats[~np.isfinite(self._out[self._floats])]]
        if bad:
            raise NonFiniteOutputError(component=self.name, call=f"fmi{self.api.version}Get", time=self.time,
                                       variables=bad, log=list(self.log))

    def set(self) -> None:
        """Write ``inp`` to every bound input (one call per type)."""
        try:
            if self._set_direct is not None:
                # the common case, one contiguous Float64/Real group written from the buffer in place
                st = self._set_direct(*self._set_args)
                if st:
                    self._check(st, self._writes[0].call)
                return
            for f, args, view, buf, pos, boolean, g in self._set_plan:
                if view is not None:
                    view[:] = buf[pos] != 0 if boolean else buf[pos]
                st = f(*args)
                if st:
                    self._check(st, g.call)
        except FMUCallError:
            raise
        except Exception as exc:
            raise self._fail(self._writes[0].call, exc) from exc

    def step(self, t: float, h: float) -> bool:
        """``doStep`` from ``t`` to ``t + h`` (s).

        Returns True when the FMU asks to end the simulation (FMI 2.0: ``fmi2Discard`` and then
        ``fmi2GetBooleanStatus(fmi2Terminated)``; FMI 3.0: ``terminateSimulation``); :attr:`time`
        is then its last successful time. Raises FMUCallError on any other discard, error, fatal
        or pending.
        """
        try:
            st = self._do_step(self._step_c, t, h, *self._step_args)
        except Exception as exc:
            raise self._fail(self.api.do_step, exc, time=t) from exc
        if st or (self._v3 and self._step_flags[1]):
            end = self.api.end_requested(self, st) if st <= 2 else None
            if end is not None:
                self.time = end
                self.log.append(f"[master] {self.api.do_step}: the FMU requested the end of the simulation "
                                f"at t={end:.9g} s")
                return True
            self._check(st, f"{self.api.do_step}(t={t:.9g}, h={h:.9g})", t)
        self.time = t + h
        return False

    def _fmi2_terminated(self, status: int) -> float | None:
        """After an ``fmi2Discard`` from doStep: the last successful time if the slave terminated, else None."""
        if status != 2 or _discard_is_a_failed_step(self.interface):
            return None
        flag, last = ctypes.c_int(), c_double(math.nan)
        try:
            st = self._fn("fmi2GetBooleanStatus")(self._c, 3, byref(flag))  # 3: fmi2Terminated
            if st > 1 or not flag.value:
                return None
            st = self._fn("fmi2GetRealStatus")(self._c, 2, byref(last))   # 2: fmi2LastSuccessfulTime
        except Exception:
            return None
        return last.value if st <= 1 and math.isfinite(last.value) else self.time

    # ------------------------------------------------------------------ by value (slow path)

    def _by_type(self, variables: Sequence[Variable]) -> dict[str, list[int]]:
        groups: dict[str, list[int]] = {}
        for i, var in enumerate(variables):
            if var.type not in self.api.types:
                raise FMUCallError(component=self.name, call="set/get", time=None, status=None,
                                   reason=f"cannot move variable '{var.name}' of type {var.type}")
            groups.setdefault(var.type, []).append(i)
        return groups

    def set_values(self, variables: Sequence[Variable], values: Sequence[Any]) -> None:
        """Set variables by value, one call per type (start values, events, tests)."""
        if len(variables) != len(values):
            raise ValueError("set_values: one value per variable")
        for typ, idx in self._by_type(variables).items():
            ctype = self.api.types[typ][0]
            n = len(idx)
            vr = (c_uint * n)(*[variables[i].value_reference for i in idx])
            vals = [values[i] for i in idx]
            call = self.api.function("Set", typ)
            if typ == "Binary":
                data = [bytes(v) for v in vals]
                bufs = [ctypes.create_string_buffer(d, max(len(d), 1)) for d in data]
                ptrs = (ctype * n)(*[ctypes.cast(b, ctype) for b in bufs])
                self._call(call, self._c, vr, n, (c_size_t * n)(*map(len, data)), ptrs, n)
                continue
            arr: Any
            if ctype is c_char_p:
                arr = (ctype * n)(*[str(v).encode() for v in vals])
            elif ctype is c_char:
                arr = (ctype * n)(*[b"\x01" if v else b"\x00" for v in vals])
            else:
                arr = (ctype * n)(*[bool(v) if ctype is c_bool else v for v in vals])
            self._call(call, self._c, vr, n, arr, *((n,) if self.api.sized else ()))

    def get_values(self, variables: Sequence[Variable]) -> list[Any]:
        """Values of ``variables`` (floats, ints, bools, str, FMI 3 Binary as bytes), one call per type."""
        result: list[Any] = [None] * len(variables)
        for typ, idx in self._by_type(variables).items():
            ctype = self.api.types[typ][0]
            n = len(idx)
            vr = (c_uint * n)(*[variables[i].value_reference for i in idx])
            arr = (ctype * n)()
            call = self.api.function("Get", typ)
            if typ == "Binary":
                sizes = (c_size_t * n)()
                self._call(call, self._c, vr, n, sizes, arr, n)
                vals: list[Any] = [ctypes.string_at(p, s) if s else b"" for p, s in zip(arr, sizes, strict=True)]
            else:
                self._call(call, self._c, vr, n, arr, *((n,) if self.api.sized else ()))
                if ctype is c_char_p:
                    vals = [(v or b"").decode("utf-8", "replace") for v in arr]
                elif ctype is c_char:
                    vals = [v != b"\x00" for v in arr]
                else:
                    vals = list(arr)
            for i, v in zip(idx, vals, strict=True):
                result[i] = v
        return result
