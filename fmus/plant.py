"""UUVPlant FMU adapter: :class:`components.integrators.PlantSimulator` behind FMI 2.0 co-simulation.

Interface (DESIGN.md section 5), structured names 1-based:

- inputs ``omega[1..4]`` rotor speed commands (rad/s), ``force[1..3]`` external force (N, inertial
  frame), ``torque[1..3]`` external moment (N·m, body frame);
- outputs ``x y z phi theta psi u v w p q r`` (state order of DESIGN.md section 1) and the diagnostic
  ``omega_applied[1..4]``, the saturated rotor speeds the plant actually applied (rad/s);
- parameters: every field of :class:`components.params.VehicleParams` under its own name,
  ``parameter_set``, ``hydro``, ``added_mass[1..6]``, ``linear_damping[1..6]``,
  ``quadratic_damping[1..6]``, ``current[1..3]``, ``x0[1..12]`` and ``max_step``.

Parameter-set rule: ``parameter_set`` ('table1' or 'paper_literal') chooses the base values of the
vehicle parameters; every vehicle parameter the host sets before the end of initialisation overrides
the set's value, those it does not set take the set's value. The start values in the model
description are table1's (they differ from paper_literal only in Km). After initialisation the vehicle
parameters read back the values in use, so the host can record them.

Timing: ``doStep(t, h)`` integrates from t to t + h with the inputs held (zero-order hold), in
ceil(h / max_step) equal RK4 sub-steps; the outputs are the state at t + h and the rotor speeds
applied during the step. After initialisation the outputs are ``x0`` and the saturated inputs. The
outputs have no direct feedthrough from the inputs.
"""

from __future__ import annotations

from components import integrators, params, plant

from . import _ports, _vehicle
from ._ports import INPUT, OUTPUT, PARAMETER, DefaultExperiment

__all__ = ["UUVPlant"]

HYDRO_VECTORS = ["added_mass", "linear_damping", "quadratic_damping", "current"]
"""The :class:`components.params.HydroParams` fields that are parameters under their own names."""

STATE_DESCRIPTIONS = (
    "Position x, inertial frame",
    "Position y, inertial frame",
    "Position z, inertial frame (z up: depth 3 m is z = -3)",
    "Roll angle phi (ZXY Euler angles)",
    "Pitch angle theta (ZXY Euler angles)",
    "Yaw angle psi (ZXY Euler angles)",
    "Velocity u = dx/dt, inertial frame",
    "Velocity v = dy/dt, inertial frame",
    "Velocity w = dz/dt, inertial frame",
    "Body angular rate p about x_b",
    "Body angular rate q about y_b",
    "Body angular rate r about z_b",
)


class UUVPlant(_ports.PortSlave):
    """The 6-DOF UUV plant as an FMI 2.0 co-simulation slave (see the module docstring)."""

    preview_in_initialization = True

    description = "Quadrotor-like UUV plant (uuv-cosim DESIGN.md sections 1-3, 5)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        hydro = params.HydroParams()

        # inputs, contiguous: u = [omega1..4, Fx Fy Fz, Mx My Mz] as in components.plant.pack_input
        self._omega = self.add_vector("omega", 4, INPUT, "rad/s", "Commanded speed of rotor {i} (saturated inside)")
        self._force = self.add_vector("force", 3, INPUT, "N", "External force component {i}, inertial frame")
        self._torque = self.add_vector("torque", 3, INPUT, "N.m", "External moment component {i}, body frame")
        # outputs, contiguous: state (12) then applied rotor speeds (4)
        state_slots = [
            self.add_real(name, OUTPUT, unit, f"{text} (state at the end of the last step)")
            for name, unit, text in zip(_vehicle.STATE_NAMES, _vehicle.STATE_UNITS, STATE_DESCRIPTIONS, strict=True)
        ]
        self._omega_applied = self.add_vector(
            "omega_applied", 4, OUTPUT, "rad/s", "Speed of rotor {i} applied in the last step (after saturation)"
        )
        self._out = slice(state_slots[0], self._omega_applied.stop)
        # parameters
        _vehicle.add_vehicle_parameters(self)
        self.add_other("hydro", "Boolean", PARAMETER,
                       "Hydrodynamics on: added mass, damping, current (no unit: Boolean)", hydro.enabled)
        # added_mass[1..6], linear_damping[1..6], quadratic_damping[1..6], current[1..3]: HydroParams' fields
        self._hydro = self.add_dataclass_parameters(params.HydroParams, hydro, names=HYDRO_VECTORS)
        self._x0 = self.add_vector("x0", 12, PARAMETER, _vehicle.STATE_UNITS,
                                   "Initial state {i} in the order x y z phi theta psi u v w p q r", 0.0)
        self.add_real("max_step", PARAMETER, "s", "Largest internal RK4 step", 1e-3)

        for i, name in enumerate(_vehicle.STATE_NAMES):
            self.depends(name, initial=(f"x0[{i + 1}]",))
        for i in range(4):
            self.depends(f"omega_applied[{i + 1}]", initial=(f"omega[{i + 1}]", "omega_max"))
        self.seal_ports()
        r = self.real_values
        # views, taken once: no allocation or look-up per step
        self._u_omega, self._u_force, self._u_torque = r[self._omega], r[self._force], r[self._torque]
        self._y = r[self._out]
        self._y_x, self._y_omega = self._y[0:12], self._y[12:16]  # views, taken once
        self._sim = None
        self.params = None
        self.hydro = None

    def initialize(self) -> None:
        vehicle = _vehicle.vehicle_params_of(self)
        r = self.real_values
        hydro = params.HydroParams(enabled=bool(self.value("hydro")),
                                   **{name: tuple(r[sl]) for name, sl in self._hydro.items()})
        max_step = float(self.value("max_step"))
        self._sim = integrators.PlantSimulator(vehicle, hydro, x0=r[self._x0].copy(), max_step=max_step)
        self._sim.t = self.start_time
        self.params, self.hydro = vehicle, hydro

    def initial_outputs(self) -> None:
        # x0 and the saturated rotor commands present at exitInitializationMode (no direct feedthrough)
        self._y[0:12] = self._sim.x
        self._y[12:16] = plant.saturate_omega(self._u_omega, self.params)

    def step(self, current_time: float, step_size: float) -> None:
        sim = self._sim
        sim.t = current_time
        self._y_x[...] = sim.step(step_size, self._u_omega, self._u_force, self._u_torque)  # the new state
        self._y_omega[...] = sim.omega_applied
