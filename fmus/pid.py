"""PID FMU adapter: :class:`components.pid.CascadedPid` behind FMI 2.0 co-simulation (the controller interface).

A substitute for the MPC FMU with the same variables (DESIGN.md section 5):

- inputs ``xhat[1..12]``, ``dhat[1..6]``, ``ref_pos[1..4]``, ``ref_vel[1..4]``, ``ref_acc[1..4]``
  (as the MPC FMU's);
- output ``omega[1..4]`` (rad/s); diagnostics ``solve_time`` (always 0 s), ``iterations`` (Integer,
  always 0), ``status`` (Integer: 0 normal, -1 before the end of initialisation; there is no solver to
  fail) and ``saturated`` (Boolean, a rotor command was clipped to ±omega_max).

Parameters: the vehicle parameters of the nominal model (every field of
:class:`components.params.VehicleParams` under its own name, with ``parameter_set``: the rule of the
UUVPlant FMU); the gains of :class:`components.pid.PidGains` per axis, ``kp_pos[1..3]``,
``kd_pos[1..3]``, ``ki_pos[1..3]`` (x, y, z), ``kp_att[1..3]``, ``kd_att[1..3]`` (phi, theta, psi),
and ``integral_limit`` (m·s), ``tilt_limit`` (rad); ``compensate`` (Boolean: subtract dhat from the
commanded accelerations); ``Ts`` (s), the step assumed for the first command (below).

Timing: that of the MPC FMU (see :mod:`fmus.mpc`). ``doStep(t, h)`` reads its inputs as the estimate
and the reference at t + h and outputs the command applied from t + h on, integrating the position
error over the step h given (every output depends directly on every input). After
exitInitializationMode the outputs are the first command (call 0, integral step ``Ts`` since the step
size is not known yet), computed from a fresh controller whenever the outputs are read after the
inputs changed, until the first ``doStep``; ``doStep`` number j is call j + 1, as in
:func:`components.closed_loop.simulate` when ``Ts`` equals the master step (else a warning at the first
step).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from . import _ports
from ._ports import INPUT, OUTPUT, PARAMETER

_params = _ports.component("params")
_pid = _ports.component("pid")
_errors = _ports.component("errors")

__all__ = ["PID"]

STATE_UNITS = ("m", "m", "m", "rad", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
DHAT_UNITS = ("m/s2",) * 3 + ("rad/s2",) * 3
DHAT_NAMES = ("u'", "v'", "w'", "p'", "q'", "r'")
# (unit, description) of every VehicleParams field (the same table as fmus/plant.py: each FMU bundles only its
# own adapter module, so the table cannot be imported from there)
VEHICLE_PORTS: dict[str, tuple[str, str]] = {
    "m": ("kg", "Mass"),
    "l": ("m", "Arm length from the centre of gravity to each rotor"),
    "g": ("m/s2", "Gravitational acceleration"),
    "Jxx": ("kg.m2", "Moment of inertia about x_b"),
    "Jyy": ("kg.m2", "Moment of inertia about y_b"),
    "Jzz": ("kg.m2", "Moment of inertia about z_b"),
    "Jrw": ("kg.m2", "Moment of inertia of one rotor about its axis"),
    "Kf": ("N.s2/rad2", "Thrust constant: rotor thrust = Kf Omega |Omega|"),
    "Km": ("N.m.s2/rad2", "Drag-moment constant: rotor reaction moment = Km Omega |Omega|"),
    "rho": ("kg/m3", "Water density"),
    "V": ("m3", "Displaced volume"),
    "x_b": ("m", "Centre of buoyancy along x_b, from the centre of gravity"),
    "y_b": ("m", "Centre of buoyancy along y_b, from the centre of gravity"),
    "z_b": ("m", "Centre of buoyancy along z_b, from the centre of gravity (positive: above)"),
    "omega_max": ("rad/s", "Rotor speed limit: commands within [-omega_max, omega_max]"),
}
# gain vectors: (name, unit, description)
GAIN_VECTORS = (
    ("kp_pos", "1", "Position proportional gain of axis {i} (x, y, z), (m/s2)/m, >= 0"),
    ("kd_pos", "1", "Velocity gain of axis {i} (x, y, z), (m/s2)/(m/s), >= 0"),
    ("ki_pos", "1", "Position integral gain of axis {i} (x, y, z), (m/s2)/(m.s), >= 0"),
    ("kp_att", "1", "Attitude proportional gain of axis {i} (phi, theta, psi), (rad/s2)/rad, >= 0"),
    ("kd_att", "1", "Attitude rate gain of axis {i} (phi, theta, psi), (rad/s2)/(rad/s), >= 0"),
)
NOT_STARTED = -1


class PID(_ports.PortSlave):
    """Cascaded PID of the UUV as an FMI 2.0 co-simulation slave (see the module docstring)."""

    description = "Cascaded PID of the UUV, controller interface (uuv-cosim DESIGN.md section 5)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        vehicle = _params.VehicleParams()
        fields = [f.name for f in dataclasses.fields(vehicle)]
        missing = set(fields) - set(VEHICLE_PORTS)
        if missing:
            raise ValueError(f"PID: no unit/description for VehicleParams fields {sorted(missing)}")
        gains = _pid.PidGains()
        # inputs, contiguous (the controller interface of the MPC FMU)
        xhat = self.add_vector("xhat", 12, INPUT, STATE_UNITS,
                               "Estimate of state {i} (x y z phi theta psi u v w p q r) at the end of the step")
        for i in range(6):
            self.add_real(f"dhat[{i + 1}]", INPUT, DHAT_UNITS[i], f"Lumped disturbance acceleration on {DHAT_NAMES[i]}")
        self.add_vector("ref_pos", 4, INPUT, ("m", "m", "m", "rad"), "Reference {i} of (x, y, z, psi) at the end of "
                        "the step")
        self.add_vector("ref_vel", 4, INPUT, ("m/s", "m/s", "m/s", "rad/s"),
                        "Time derivative of reference {i} of (x, y, z, psi)")
        acc = self.add_vector("ref_acc", 4, INPUT, ("m/s2", "m/s2", "m/s2", "rad/s2"),
                              "Second time derivative of reference {i} of (x, y, z, psi)")
        self._in = slice(xhat.start, acc.stop)
        inputs = [p.name for p in self.ports if p.causality == INPUT]
        # outputs
        self._omega = self.add_vector("omega", 4, OUTPUT, "rad/s",
                                      "Speed command of rotor {i}, applied from the end of the step on")
        self._solve_time = self.add_real("solve_time", OUTPUT, "s", "Solver time (always 0: no solver)")
        self.add_other("iterations", "Integer", OUTPUT, "Solver iterations (always 0: no solver) (no unit: Integer)", 0)
        self.add_other("status", "Integer", OUTPUT,
                       "0 normal; -1 not yet initialised (no unit: Integer)", NOT_STARTED)
        self.add_other("saturated", "Boolean", OUTPUT,
                       "A rotor command was clipped to +-omega_max (no unit: Boolean)", False)
        # parameters
        for name in fields:
            unit, text = VEHICLE_PORTS[name]
            self.add_real(name, PARAMETER, unit, f"Nominal model: {text} (overrides parameter_set when set)",
                          getattr(vehicle, name))
        self.add_other("parameter_set", "String", PARAMETER,
                       "Named vehicle parameter set of the nominal model, 'table1' or 'paper_literal'; "
                       "vehicle parameters set explicitly override it (no unit: String)", "table1")
        self._gains = {name: self.add_vector(name, 3, PARAMETER, unit, text, getattr(gains, name))
                       for name, unit, text in GAIN_VECTORS}
        self.add_real("integral_limit", PARAMETER, "1",
                      "Anti-windup bound on each |integral of the position error|, m.s, > 0", gains.integral_limit)
        self.add_real("tilt_limit", PARAMETER, "rad", "Largest commanded |phi|, |theta|, in (0, pi/2)",
                      gains.tilt_limit)
        self.add_other("compensate", "Boolean", PARAMETER,
                       "Subtract dhat from the commanded accelerations (no unit: Boolean)", False)
        self.add_real("Ts", PARAMETER, "s", "Step assumed by the first command (before the step size is known), > 0",
                      0.01)

        parameters = [p.name for p in self.ports if p.causality == PARAMETER]
        for p in [p for p in self.ports if p.causality == OUTPUT]:
            constant = p.name in ("solve_time", "iterations")
            self.depends(p.name, direct=() if constant else tuple(inputs),
                         initial=() if constant else (*inputs, *parameters))
        self.seal_ports()
        r = self.real_values
        r[self._omega] = vehicle.hover_omega
        self._x = r[self._in]
        self._views = (self._x[0:12], self._x[12:18], self._x[18:22], self._x[22:26], self._x[26:30])
        self._out_omega = r[self._omega]
        self._vr = {n: self.port[n].value_reference for n in ("status", "saturated")}
        self._snapshot: np.ndarray | None = None
        self._stepped = False
        self._Ts = 0.01
        self.params = None
        self.gains = None
        self.controller = None

    def initialize(self) -> None:
        names = [f.name for f in dataclasses.fields(_params.VehicleParams)]
        overrides = {n: float(self.value(n)) for n in names if self.port[n].value_reference in self.host_set}
        params = _params.vehicle_params(str(self.value("parameter_set")), **overrides)
        r = self.real_values
        for name, sl in self._gains.items():
            for i, v in enumerate(r[sl]):
                if not v >= 0.0:
                    raise _errors.ParameterError(f"PID: parameter '{name}[{i + 1}]' must be >= 0, got {float(v)!r}")
        Ts = float(self.value("Ts"))
        if not Ts > 0.0:
            raise _errors.ParameterError(f"PID: parameter 'Ts' must be > 0 (s), got {Ts!r}")
        try:
            gains = _pid.PidGains(**{name: tuple(r[sl]) for name, sl in self._gains.items()},
                                  integral_limit=float(self.value("integral_limit")),
                                  tilt_limit=float(self.value("tilt_limit")))
        except _errors.ParameterError as exc:
            raise _errors.ParameterError(str(exc).replace("PidGains:", "PID:", 1)) from exc
        self.params, self.gains, self._Ts = params, gains, Ts
        for n in names:
            r[self.port[n].slot] = getattr(params, n)
        self._initial_command()

    # ---------------------------------------------------------------- initial point
    def _initial_command(self) -> None:
        """Call 0 from the current inputs, from a fresh controller unless the inputs are those already used."""
        if self._snapshot is not None and np.array_equal(self._snapshot, self._x, equal_nan=True):
            return
        self.controller = _pid.CascadedPid(self.params, self.gains, compensate=bool(self.value("compensate")))
        self._snapshot = self._x.copy()
        self._write(self.controller.step(self._Ts, *self._views))

    def _refresh(self) -> None:
        if self.initialized and not self._stepped:
            self._initial_command()

    def get_real(self, vrs: list[int]) -> list[float]:
        self._refresh()
        return super().get_real(vrs)

    def get_integer(self, vrs: list[int]) -> list[int]:
        self._refresh()
        return super().get_integer(vrs)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        self._refresh()
        return super().get_boolean(vrs)

    # ---------------------------------------------------------------- step
    def _write(self, result: object) -> None:
        self._out_omega[:] = result.omega
        self._values[self._vr["status"]] = int(result.status)
        self._values[self._vr["saturated"]] = bool(result.saturated)

    def step(self, current_time: float, step_size: float) -> None:
        if not self._stepped:
            self._stepped = True
            if abs(step_size - self._Ts) > 1e-12 * max(1.0, self._Ts):
                self.log(f"PID: the first command integrated over Ts = {self._Ts!r} s, the steps are "
                         f"{step_size!r} s (set Ts to the step size to avoid this)", status=Fmi2Status.warning)
        self._write(self.controller.step(step_size, *self._views))
