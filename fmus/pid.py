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

import numpy as np

from components import errors, params, pid

from . import _ports, _vehicle
from ._ports import INPUT, OUTPUT, PARAMETER, DefaultExperiment, Status

__all__ = ["PID"]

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
        vehicle = params.VehicleParams()
        gains = pid.PidGains()
        # the controller interface of the MPC FMU: inputs, contiguous, and omega[1..4]
        self._controller_in, self._omega = _vehicle.declare_controller_ports(self)
        inputs = [p.name for p in self.ports if p.causality == INPUT]
        self._solve_time = self.add_real("solve_time", OUTPUT, "s", "Solver time (always 0: no solver)")
        self.add_other("iterations", "Integer", OUTPUT, "Solver iterations (always 0: no solver) (no unit: Integer)", 0)
        self.add_other("status", "Integer", OUTPUT,
                       "0 normal; -1 not yet initialised (no unit: Integer)", NOT_STARTED)
        self.add_other("saturated", "Boolean", OUTPUT,
                       "A rotor command was clipped to +-omega_max (no unit: Boolean)", False)
        # parameters
        _vehicle.add_vehicle_parameters(self, role="Nominal model: ")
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
        self._x = r[self._controller_in]
        self._views = (self._x[0:12], self._x[12:18], self._x[18:22], self._x[22:26], self._x[26:30])
        self._out_omega = r[self._omega]
        self._status_vr, self._saturated_vr = (self.port[n].value_reference for n in ("status", "saturated"))
        self._snapshot: np.ndarray | None = None
        self._Ts = 0.01
        self.params = None
        self.gains = None
        self.controller = None

    def initialize(self) -> None:
        vehicle = _vehicle.vehicle_params_of(self)
        r = self.real_values
        for name, sl in self._gains.items():
            for i, v in enumerate(r[sl]):
                if not v >= 0.0:
                    raise errors.ParameterError(owner="PID", parameter=f"{name}[{i + 1}]",
                                                problem=f"must be >= 0, got {float(v)!r}")
        Ts = float(self.value("Ts"))
        if not Ts > 0.0:
            raise errors.ParameterError(owner="PID", parameter="Ts", problem=f"must be > 0 (s), got {Ts!r}")
        try:
            gains = pid.PidGains(**{name: tuple(r[sl]) for name, sl in self._gains.items()},
                                  integral_limit=float(self.value("integral_limit")),
                                  tilt_limit=float(self.value("tilt_limit")))
        except errors.ParameterError as exc:
            raise exc.renamed("PID") from exc
        self.params, self.gains, self._Ts = vehicle, gains, Ts
        self._snapshot = None

    def initial_outputs(self) -> None:
        """Call 0 from the current inputs, from a fresh controller unless the inputs are those already used."""
        if self._snapshot is not None and np.array_equal(self._snapshot, self._x, equal_nan=True):
            return
        self.controller = pid.CascadedPid(self.params, self.gains, compensate=bool(self.value("compensate")))
        self._snapshot = self._x.copy()
        self._write(self.controller.step(self._Ts, *self._views))

    # ---------------------------------------------------------------- step
    def _write(self, result: object) -> None:
        self._out_omega[...] = result.omega  # [...] =: numpy's fastest copy into a view
        values = self._values
        values[self._status_vr] = int(result.status)
        values[self._saturated_vr] = bool(result.saturated)

    def step(self, current_time: float, step_size: float) -> None:
        if not self.stepped and abs(step_size - self._Ts) > 1e-12 * max(1.0, self._Ts):
            self.log(f"PID: the first command integrated over Ts = {self._Ts!r} s, the steps are "
                     f"{step_size!r} s (set Ts to the step size to avoid this)", status=Status.warning)
        self._write(self.controller.step(step_size, *self._views))
