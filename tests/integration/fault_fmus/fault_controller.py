"""Test FMU: a controller (the Controller ports of DESIGN.md section 5) that misbehaves on purpose.

It commands the hover rotor speed ``omega[1..4] = hover`` (rad/s) whatever its inputs, until the
first step whose end time exceeds ``fail_time`` (s); that step then fails as ``fault`` says:

- ``"none"``: never fails;
- ``"discard"``: ``do_step`` returns False (pythonfmu 0.7 reports fmi2Discard);
- ``"raise"``: ``do_step`` raises a Python exception (pythonfmu reports fmi2Fatal);
- ``"nan"``: the step completes with ``omega[1]`` = NaN;
- ``"exit"``: the hosting process ends at once, ``os._exit(exit_status)`` (a crash in native code);
- ``"signal"``: the hosting process kills itself with SIGSEGV;
- ``"hang"``: ``do_step`` never returns.

Each failure is logged through the FMI logger first. For ``"raise"`` the references that
pythonfmu 0.7's exception path over-releases are added back, as ``fmus/_ports.py`` does, so the
host process is not corrupted by the test itself.
"""

import ctypes
import os
import signal
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

INPUTS = [("xhat", 12, "estimated state"), ("dhat", 6, "estimated lumped disturbance"),
          ("ref_pos", 4, "reference position and yaw"), ("ref_vel", 4, "reference velocity"),
          ("ref_acc", 4, "reference acceleration")]
FAULTS = ("none", "discard", "raise", "nan", "exit", "signal", "hang", "spawn", "close_streams", "chdir", "umask",
          "ignore_signals")


class FaultController(Fmi2Slave):
    """Hover command that fails at ``fail_time`` in the way ``fault`` names."""

    description = "Controller that misbehaves at fail_time (fault-containment tests)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._hosted = "logger" in kwargs
        self.fault = "none"
        self.fail_time = 1.0
        self.exit_status = 3
        self.hover = 4.5825
        self.solve_time = 0.0
        self.iterations = 0
        self.status = 0
        self.register_variable(String("fault", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                      description="none, discard, raise, nan, exit, signal, hang, spawn "
                                                  "(a helper process left running, the FMU going on), close_streams "
                                                  "(descriptors 1 and 2 closed), chdir (to /), umask (0o777) or "
                                                  "ignore_signals (SIGINT and SIGTERM), going on"))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="failure time, s"))
        self.register_variable(Integer("exit_status", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed, description="status of fault = exit"))
        self.register_variable(Real("hover", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description="rotor speed commanded, rad/s"))
        for base, n, text in INPUTS:
            for i in range(1, n + 1):
                setattr(self, f"_{base}_{i}", 0.0)
                self.register_variable(Real(f"{base}[{i}]", causality=Fmi2Causality.input, description=text,
                                            getter=self._getter(f"_{base}_{i}"), setter=self._setter(f"_{base}_{i}")))
        self._omega = [self.hover] * 4
        for i in range(4):
            self.register_variable(Real(f"omega[{i + 1}]", causality=Fmi2Causality.output,
                                        description="commanded rotor speed, rad/s",
                                        getter=lambda i=i: self._omega[i]))
        self.register_variable(Real("solve_time", causality=Fmi2Causality.output, description="s"))
        self.register_variable(Integer("iterations", causality=Fmi2Causality.output, description="iterations"))
        self.register_variable(Integer("status", causality=Fmi2Causality.output, description="0 ok"))

    def _getter(self, attr):
        return lambda: getattr(self, attr)

    def _setter(self, attr):
        return lambda v: setattr(self, attr, v)

    def exit_initialization_mode(self):
        if self.fault not in FAULTS:
            self.log(f"fault_controller: unknown fault {self.fault!r}", Fmi2Status.error)
        self._omega = [self.hover] * 4
        return True

    def do_step(self, current_time, step_size):
        if self.fault == "none" or current_time + step_size <= self.fail_time + 1e-12:
            self._omega = [self.hover] * 4
            return True
        if self.fault in ("close_streams", "chdir", "umask", "ignore_signals"):  # the process's state, changed once
            if not getattr(self, "_done", False):
                self._done = True
                if self.fault == "chdir":
                    os.chdir("/")
                elif self.fault == "umask":
                    os.umask(0o777)
                elif self.fault == "ignore_signals":
                    signal.signal(signal.SIGINT, signal.SIG_IGN)
                    signal.signal(signal.SIGTERM, signal.SIG_IGN)
                else:
                    os.close(1)
                    os.close(2)
            return True
        if self.fault == "spawn":  # as an FMU wrapping a tool starts its helper process, and never ends it
            if not getattr(self, "_helper", None):
                import subprocess

                self._helper = subprocess.Popen(["sleep", "300"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                                stderr=subprocess.DEVNULL)
            return True
        self.log(f"fault_controller: injected fault '{self.fault}' in the step from t={current_time:g} s",
                 Fmi2Status.error)
        if self.fault == "discard":
            return False
        if self.fault == "raise":
            if self._hosted:
                for obj in (type(self), self, self.log_queue):
                    ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))
            raise RuntimeError("fault_controller: injected exception")
        if self.fault == "nan":
            self._omega = [float("nan"), self.hover, self.hover, self.hover]
            return True
        if self.fault == "exit":
            os._exit(self.exit_status)
        if self.fault == "signal":
            os.kill(os.getpid(), signal.SIGSEGV)
        while True:  # hang
            time.sleep(0.05)

    def to_xml(self, model_options=None):
        """Outputs depend on no input."""
        root = super().to_xml(model_options or {})
        for unknown in root.iter("Unknown"):
            unknown.set("dependencies", "")
        return root
