"""One FMU instance behind the interface the master algorithm uses (libcosim's "slave").

:class:`FMUSlave` wraps fmpy's ``FMU1Slave`` / ``FMU2Slave`` / ``FMU3Slave``:

- the FMU is extracted to its own temporary folder and instantiated with a logger
  callback that keeps the instance's last log messages (``FMUSlave.log``) so that an error
  can quote them;
- start values are set by type (Real, Integer, Boolean, String; FMI 3 typed variants);
- :meth:`~FMUSlave.bind` resolves, once, the value references the master reads and writes
  into ctypes arrays, and points the FMI calls straight at the master's numpy buffers, so
  that per step there is one ``get`` and one ``set`` call per FMU and value type
  (``fmi2GetReal``/``fmi2SetReal``; Integer and Boolean only when connected or recorded),
  with no name look-up and no Python list;
- every status above ``warning`` (discard, error, fatal, pending), every exception and,
  when enabled, every NaN/Inf read raises :class:`~orchestration.errors.FMUCallError` /
  :class:`~orchestration.errors.NonFiniteOutputError` naming the component, the time, the
  FMI call and the log;
- :meth:`~FMUSlave.close` always terminates (unless the FMU reported error/fatal) and frees
  the instance and removes the extracted files; it never raises.

The module keeps a registry of instances that are instantiated and not yet freed
(:func:`live_instances`), so tests and callers can check that a run left none behind.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import weakref
from collections import deque
from collections.abc import Sequence
from ctypes import POINTER, byref, c_double
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .errors import FMUCallError, NonFiniteOutputError
from .system import FMUInterface, StartValue, Variable

__all__ = ["FMUSlave", "Slave", "live_instances"]

_LIVE: weakref.WeakSet = weakref.WeakSet()
_isfinite = math.isfinite
_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


# Log messages reach Python through fmpy's native proxy (it formats the variadic arguments). The
# proxy keeps ONE Python logger in a C global, so every instance shares one callbacks struct per
# FMI version and its logger dispatches on the instance name (a component name).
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
            from fmpy.fmi1 import (
                fmi1CallbackAllocateMemoryTYPE,
                fmi1CallbackFreeMemoryTYPE,
                fmi1CallbackFunctions,
                fmi1CallbackLoggerTYPE,
            )
            cb = fmi1CallbackFunctions()
            raw = fmi1CallbackLoggerTYPE(lambda c, inst, st, cat, msg: _dispatch(inst, st, cat, msg))
            cb.allocateMemory = fmi1CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi1CallbackFreeMemoryTYPE(free)
            cb.stepFinished = None
        else:
            from fmpy.fmi2 import (
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
            )
            cb = fmi2CallbackFunctions()
            raw = fmi2CallbackLoggerTYPE(lambda c, inst, st, cat, msg: _dispatch(inst, st, cat, msg))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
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


def _noop() -> None:
    return None


def _status_function(f: Any, hold_gil: bool) -> Any:
    """The C function ``f`` with an ``int`` (FMI status) result and ``f``'s argument types.

    fmpy declares some FMI 1.0 functions (``fmiDoStep``, ``fmiInitializeSlave``) as returning a
    string, which would hide their status; this prototype reads it. With ``hold_gil`` the call
    keeps Python's GIL (``PYFUNCTYPE``) instead of releasing it (``CFUNCTYPE``).
    """
    proto = (ctypes.PYFUNCTYPE if hold_gil else ctypes.CFUNCTYPE)(ctypes.c_int, *f.argtypes)
    return proto(ctypes.cast(f, ctypes.c_void_p).value)


def _fast_get(fget: Any, c: Any, vr: Any, n: int, ptr: Any, fail: Any, name: str, out_list: Any,
              general: Any) -> Any:
    """A get with everything bound (one direct Real group); see FMUSlave._get_general."""
    def get() -> None:
        st = fget(c, vr, n, ptr)
        if st > 1:
            raise fail(name, status=st)
        # a sum of floats is finite unless a term is NaN/Inf (an overflow is re-checked exactly)
        if out_list is not None and not _isfinite(sum(out_list())):
            general()
    return get


def _fast_set(fset: Any, c: Any, vr: Any, n: int, ptr: Any, fail: Any, name: str) -> Any:
    """A set with everything bound (one direct Real group); see FMUSlave._set_general."""
    def set_() -> None:
        st = fset(c, vr, n, ptr)
        if st > 1:
            raise fail(name, status=st)
    return set_


def live_instances() -> list[str]:
    """Names of FMU instances created by this module and not freed yet."""
    return sorted(s.name for s in list(_LIVE))


class Slave(Protocol):
    """What the master algorithm needs from one model instance.

    The master owns two float64 buffers; :meth:`bind` hands the slave a view for the values
    it reads (``out``) and for the values it receives (``inp``). Integer and Boolean values
    travel in the same float64 buffers (exact for integers up to 2**53).
    """

    name: str
    log: Sequence[str]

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

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` (s)."""

    def set_values(self, variables: Sequence[Variable], values: Sequence[Any]) -> None:
        """Set variables by value (slow path, used by scheduled events)."""

    def close(self) -> None:
        """Terminate and free; never raises."""


# ctypes element type per (FMI version, type name); the FMI 1.0 Boolean is a char
_CTYPE = {
    ("1", "Real"): ctypes.c_double, ("1", "Integer"): ctypes.c_int, ("1", "Enumeration"): ctypes.c_int,
    ("1", "Boolean"): ctypes.c_char,
    ("2", "Real"): ctypes.c_double, ("2", "Integer"): ctypes.c_int, ("2", "Enumeration"): ctypes.c_int,
    ("2", "Boolean"): ctypes.c_int,
    ("3", "Float64"): ctypes.c_double, ("3", "Float32"): ctypes.c_float, ("3", "Int8"): ctypes.c_int8,
    ("3", "UInt8"): ctypes.c_uint8, ("3", "Int16"): ctypes.c_int16, ("3", "UInt16"): ctypes.c_uint16,
    ("3", "Int32"): ctypes.c_int32, ("3", "UInt32"): ctypes.c_uint32, ("3", "Int64"): ctypes.c_int64,
    ("3", "UInt64"): ctypes.c_uint64, ("3", "Boolean"): ctypes.c_bool, ("3", "Enumeration"): ctypes.c_int64,
}
# FMI function suffix per type name
_FUNC = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
         "String": "String"}


class _Group:
    """Variables of one FMI type moved by one batched call."""

    __slots__ = ("array", "ctype", "direct", "fget", "fset", "n", "pos", "ptr_in", "ptr_out", "vr")

    def __init__(self, ctype: type, vrs: list[int], pos: list[int]) -> None:
        self.ctype = ctype
        self.n = len(vrs)
        self.vr = (ctypes.c_uint * self.n)(*vrs)
        self.pos = np.asarray(pos, dtype=np.intp)
        self.array = (ctype * self.n)()
        self.direct = False
        self.ptr_out = self.ptr_in = None
        self.fget = self.fset = None


class FMUSlave:
    """An FMI 1.0/2.0/3.0 co-simulation FMU instance (fmpy) with batched, checked calls.

    Parameters
    ----------
    name : str
        Instance name (the scenario's component name).
    fmu : str or pathlib.Path
        FMU file.
    interface : FMUInterface
        Its interface (from :func:`orchestration.system.load_interface`).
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

    def __init__(self, name: str, fmu: str | Path, interface: FMUInterface, *, logging_on: bool = True,
                 log_size: int = 200, hold_gil: bool | None = None) -> None:
        from fmpy import extract

        self.name = name
        self.interface = interface
        self.fmu_path = Path(fmu)
        self.log: deque[str] = deque(maxlen=log_size)
        self.logging_on = logging_on
        self.hold_gil = interface.generation_tool.startswith("PythonFMU") if hold_gil is None else hold_gil
        self.time = 0.0
        self._version = interface.fmi_version[0]
        self._status = 0            # worst status seen (3 error, 4 fatal: no terminate)
        self._instantiated = False
        self._initialized = False
        self._closed = False
        self._fmu: Any = None
        self._unzipdir = extract(str(self.fmu_path))
        try:
            self._fmu = self._make_fmu()
        except Exception:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            raise
        self._bound = False
        self._reads: list[_Group] = []
        self._writes: list[_Group] = []
        self._out = np.empty(0)
        self._inp = np.empty(0)
        self._check_finite = True
        self._read_names: list[str] = []
        f = self._fmu._functions
        self._c = None
        self._do_step_raw = _status_function(f[f"fmi{self._version}DoStep"], self.hold_gil)
        if self._version == "3":
            self._ev = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), c_double())
            self._ev_refs = tuple(byref(x) for x in self._ev)

    # ------------------------------------------------------------------ construction

    def _make_fmu(self) -> Any:
        from fmpy.fmi1 import FMU1Slave
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        cls = {"1": FMU1Slave, "2": FMU2Slave, "3": FMU3Slave}.get(self._version)
        if cls is None:
            raise FMUCallError(component=self.name, call="load", time=None, status=None,
                               reason=f"FMI version {self.interface.fmi_version} is not supported")
        return cls(guid=self.interface.guid, unzipDirectory=self._unzipdir,
                   modelIdentifier=self.interface.model_identifier, instanceName=self.name)

    def _on_log(self, status: int, category: Any, message: Any) -> None:
        def txt(b: Any) -> str:
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b or "")

        label = _LABELS[status] if 0 <= status < len(_LABELS) else str(status)
        cat = txt(category)
        self.log.append(f"[{label}]{' ' + cat if cat else ''} {txt(message)}")

    def _callbacks(self) -> Any:
        cb = _shared_callbacks(self._version)
        _LOGGERS.setdefault(self.name, weakref.WeakSet()).add(self)
        return cb

    def _fail(self, call: str, exc: BaseException | None = None, status: int | None = None,
              time: float | None = None) -> FMUCallError:
        if status is None and exc is not None:
            status = getattr(exc, "status", None)
        if status is not None:
            self._status = max(self._status, int(status))
        else:
            self._status = max(self._status, 3)
        reason = None if exc is None or status is not None else f"raised {type(exc).__name__}: {exc}"
        return FMUCallError(component=self.name, call=call, time=self.time if time is None else time,
                            status=status, log=list(self.log), reason=reason)

    # ------------------------------------------------------------------ lifecycle

    def initialize(self, start_values: Sequence[StartValue], start: float, stop: float) -> None:
        """Instantiate, set up the experiment, apply start values, enter initialisation mode.

        For FMI 1.0 (no initialisation mode) this calls ``fmiInitializeSlave`` after the
        start values.
        """
        fmu = self._fmu
        v = self._version
        self.time = start
        call = f"fmi{v}Instantiate" if v != "1" else "fmiInstantiateSlave"
        try:
            if v == "1":
                self._cb = self._callbacks()
                fmu.instantiate(functions=self._cb, loggingOn=self.logging_on)
                if not fmu.component:
                    raise RuntimeError("instantiation returned NULL")
            elif v == "2":
                self._cb = self._callbacks()
                fmu.instantiate(callbacks=self._cb, loggingOn=self.logging_on)
            else:
                self._log3 = lambda env, st, cat, msg: self._on_log(st, cat, msg)
                fmu.instantiate(loggingOn=self.logging_on, logMessage=self._log3)
            self._instantiated = True
            _LIVE.add(self)
            self._c = fmu.component
            if self._bound:
                self._install_fast_paths()
            if v == "2":
                call = "fmi2SetupExperiment"
                fmu.setupExperiment(startTime=start, stopTime=stop)
            call = f"fmi{v}Set (start values)"
            self.set_values([sv.variable for sv in start_values], [sv.value for sv in start_values])
            if v == "1":
                call = "fmi1InitializeSlave"
                init = _status_function(fmu._functions["fmi1InitializeSlave"], self.hold_gil)
                st = init(self._c, start, 1, stop)
                if st > 1:
                    raise self._fail(call, status=st, time=start)
            elif v == "2":
                call = "fmi2EnterInitializationMode"
                fmu.enterInitializationMode()
            else:
                call = "fmi3EnterInitializationMode"
                fmu.enterInitializationMode(startTime=start, stopTime=stop)
        except FMUCallError:
            raise
        except Exception as exc:
            raise self._fail(call, exc) from exc

    def exit_initialization(self) -> None:
        """Leave initialisation mode (no-op for FMI 1.0)."""
        if self._version == "1":
            self._initialized = True
            return
        call = f"fmi{self._version}ExitInitializationMode"
        try:
            self._fmu.exitInitializationMode()
        except Exception as exc:
            raise self._fail(call, exc) from exc
        self._initialized = True

    def close(self) -> None:
        """Terminate (unless the FMU reported error or fatal) and free the instance; never raises."""
        if self._closed:
            return
        self._closed = True
        fmu = self._fmu
        if self._instantiated:
            if self._initialized and self._status < 3:
                try:
                    fmu.terminate()
                except Exception as exc:
                    self.log.append(f"[master] terminate failed: {exc}")
            try:
                fmu.freeInstance()
            except Exception as exc:
                self.log.append(f"[master] freeInstance failed: {exc}")
        elif fmu is not None:
            try:
                fmu.freeLibrary()
            except Exception as exc:
                self.log.append(f"[master] freeLibrary failed: {exc}")
        self._instantiated = False
        _LIVE.discard(self)
        if self.name in _LOGGERS:
            _LOGGERS[self.name].discard(self)
        shutil.rmtree(self._unzipdir, ignore_errors=True)

    def __del__(self) -> None:
        # last resort; normal runs close explicitly in Execution's finally block
        if not getattr(self, "_closed", True):
            self.close()

    # ------------------------------------------------------------------ batched values

    def _groups(self, variables: Sequence[Variable], prefix: str) -> list[_Group]:
        by_type: dict[str, tuple[list[int], list[int]]] = {}
        for i, var in enumerate(variables):
            if var.kind not in ("real", "integer", "boolean"):
                raise FMUCallError(component=self.name, call="bind", time=None, status=None,
                                   reason=f"cannot move variable '{var.name}' of type {var.type}")
            vrs, pos = by_type.setdefault(var.type, ([], []))
            vrs.append(var.value_reference)
            pos.append(i)
        f = self._fmu._functions
        groups = []
        for typ, (vrs, pos) in by_type.items():
            ctype = _CTYPE[(self._version, typ)]
            g = _Group(ctype, vrs, pos)
            suffix = _FUNC.get(typ, typ) if self._version != "3" else typ
            name = f"fmi{self._version}{prefix}{suffix}"
            if name not in f:
                raise FMUCallError(component=self.name, call=name, time=None, status=None,
                                   reason="is not exported by the FMU")
            if prefix == "Get":
                g.fget = _status_function(f[name], self.hold_gil)
            else:
                g.fset = _status_function(f[name], self.hold_gil)
            groups.append(g)
        return groups

    def bind(self, reads: Sequence[Variable], out: np.ndarray, writes: Sequence[Variable], inp: np.ndarray,
             check_finite: bool = True) -> None:
        """Resolve, once, the value references read into ``out`` and written from ``inp``.

        Parameters
        ----------
        reads, writes : sequence of Variable
            Variables read after each step / written before each step.
        out, inp : ndarray of float64, 1-D, contiguous
            Views into the master's buffers (same lengths as ``reads`` / ``writes``).
        check_finite : bool
            Raise NonFiniteOutputError when a read value is NaN or Inf.
        """
        if out.dtype != np.float64 or inp.dtype != np.float64 or len(out) != len(reads) or len(inp) != len(writes):
            raise ValueError("bind: buffers must be float64 views matching the variable lists")
        if not (out.flags.c_contiguous and inp.flags.c_contiguous):
            raise ValueError("bind: buffers must be contiguous")
        self._out, self._inp = out, inp
        self._check_finite = check_finite and len(out) > 0
        self._read_names = [v.name for v in reads]
        self._reads = self._groups(reads, "Get")
        self._writes = self._groups(writes, "Set")
        for g, buf in [(g, out) for g in self._reads] + [(g, inp) for g in self._writes]:
            contiguous = g.n > 0 and np.array_equal(g.pos, np.arange(g.pos[0], g.pos[0] + g.n))
            if g.ctype is c_double and contiguous:
                # the FMI call reads/writes the master's buffer in place
                g.direct = True
                ptr = ctypes.cast(buf.ctypes.data + 8 * int(g.pos[0]), POINTER(c_double))
                g.ptr_out = g.ptr_in = ptr
            else:
                g.ptr_out = g.ptr_in = g.array
        self._get_plan = tuple((g.fget, g.vr, g.n, g.ptr_out, g.direct, g) for g in self._reads)
        self._set_plan = tuple((g.fset, g.vr, g.n, g.ptr_in, g.direct, g) for g in self._writes)
        self._fname_get = [f"fmi{self._version}Get{_FUNC.get(g_t, g_t)}" for g_t in
                           [self._type_of(g, reads) for g in self._reads]]
        self._fname_set = [f"fmi{self._version}Set{_FUNC.get(g_t, g_t)}" for g_t in
                           [self._type_of(g, writes) for g in self._writes]]
        self._bound = True
        if self._c:
            self._install_fast_paths()

    def _install_fast_paths(self) -> None:
        """Per-instance closures for the common case: FMI 1/2, one direct Real group per direction.

        They do exactly what :meth:`_get_general` / :meth:`_set_general` / :meth:`step` do, with
        the function pointers, value-reference arrays and buffer pointers bound once.
        """
        if self._version == "3" or not self._c:
            return
        c = self._c
        fail = self._fail
        do_step = self._do_step_raw
        call = f"fmi{self._version}DoStep"

        def step(t: float, h: float) -> None:
            st = do_step(c, t, h, 1)
            if st > 1:
                raise fail(f"{call}(t={t:.9g}, h={h:.9g})", status=st, time=t)
            self.time = t + h

        self.step = step  # type: ignore[method-assign]
        if len(self._reads) == 1 and self._reads[0].direct:
            g = self._reads[0]
            self.get = _fast_get(g.fget, c, g.vr, g.n, g.ptr_out, fail, self._fname_get[0],
                                 self._out.tolist if self._check_finite else None, self._get_general)
        elif not self._reads:
            self.get = _noop  # type: ignore[method-assign]
        if len(self._writes) == 1 and self._writes[0].direct:
            g = self._writes[0]
            self.set = _fast_set(g.fset, c, g.vr, g.n, g.ptr_in, fail, self._fname_set[0])
        elif not self._writes:
            self.set = _noop  # type: ignore[method-assign]

    @staticmethod
    def _type_of(g: _Group, variables: Sequence[Variable]) -> str:
        return variables[int(g.pos[0])].type

    def get(self) -> None:
        """Read every bound variable into ``out`` (one call per type)."""
        self._get_general()

    def _get_general(self) -> None:
        c = self._c
        v3 = self._version == "3"
        for i, (fget, vr, n, ptr, direct, g) in enumerate(self._get_plan):
            st = fget(c, vr, n, ptr, n) if v3 else fget(c, vr, n, ptr)
            if st > 1:
                raise self._fail(self._fname_get[i], status=st)
            if not direct:
                self._out[g.pos] = np.ctypeslib.as_array(g.array) if g.ctype is not ctypes.c_char else \
                    np.frombuffer(bytes(g.array), dtype=np.uint8)
        # a sum of floats is finite unless a term is NaN/Inf (or it overflows: checked exactly below)
        if self._check_finite and not _isfinite(sum(self._out.tolist())):
            bad = [self._read_names[i] for i in np.flatnonzero(~np.isfinite(self._out))]
            if bad:
                raise NonFiniteOutputError(component=self.name, call=f"fmi{self._version}Get",
                                           time=self.time, variables=bad, log=list(self.log))

    def set(self) -> None:
        """Write ``inp`` to every bound input (one call per type)."""
        self._set_general()

    def _set_general(self) -> None:
        c = self._c
        v3 = self._version == "3"
        for i, (fset, vr, n, ptr, direct, g) in enumerate(self._set_plan):
            if not direct:
                vals = self._inp[g.pos]
                if g.ctype is ctypes.c_char:
                    g.array[:] = bytes(bytearray(int(x != 0) for x in vals))
                elif g.ctype is ctypes.c_bool:
                    g.array[:] = [bool(x) for x in vals]
                else:
                    np.ctypeslib.as_array(g.array)[:] = vals
            st = fset(c, vr, n, ptr, n) if v3 else fset(c, vr, n, ptr)
            if st > 1:
                raise self._fail(self._fname_set[i], status=st)

    def step(self, t: float, h: float) -> None:
        """``doStep`` from ``t`` to ``t + h`` (s); raises FMUCallError on discard/error/fatal/pending."""
        self.time = t
        try:
            if self._version == "3":
                st = self._do_step_raw(self._c, t, h, True, *self._ev_refs)
            else:
                st = self._do_step_raw(self._c, t, h, 1)
        except Exception as exc:
            raise self._fail(f"fmi{self._version}DoStep", exc, time=t) from exc
        if st > 1:
            raise self._fail(f"fmi{self._version}DoStep(t={t:.9g}, h={h:.9g})", status=st, time=t)
        if self._version == "3" and self._ev[1].value:
            raise self._fail("fmi3DoStep", time=t, status=None,
                             exc=RuntimeError("the FMU requested terminateSimulation"))
        self.time = t + h

    def set_values(self, variables: Sequence[Variable], values: Sequence[Any]) -> None:
        """Set variables by value, grouped by type (slow path: start values and events)."""
        fmu = self._fmu
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for var, val in zip(variables, values, strict=True):
            vrs, vals = groups.setdefault(var.type, ([], []))
            vrs.append(var.value_reference)
            vals.append(val)
        for typ, (vrs, vals) in groups.items():
            meth = "set" + typ if self._version == "3" else "set" + _FUNC.get(typ, typ)
            try:
                getattr(fmu, meth)(vrs, vals)
            except Exception as exc:
                raise self._fail(f"fmi{self._version}{meth[0].upper()}{meth[1:]}", exc) from exc
