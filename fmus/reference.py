"""Reference FMU adapter: the trajectories of :mod:`components.reference` behind FMI 2.0 co-simulation.

Interface (DESIGN.md section 5): no inputs; outputs ``pos[1..4]`` (x, y, z in m, inertial, z up; psi in
rad), ``vel[1..4]`` (m/s, rad/s) and ``acc[1..4]`` (m/s², rad/s²).

Parameters: ``kind`` (String) selects the trajectory; each kind reads only its own parameters:

- ``setpoint``: ``target[1..4]``; optional smooth approach (minimum-jerk blend, zero velocity and
  acceleration at both ends) from ``approach_start[1..4]`` starting at ``start_time`` over
  ``approach_duration`` s (0, the default: the target at all times, a step);
- ``straight_line``: from ``line_start[1..4]`` to ``line_end[1..4]`` at ``line_speed`` m/s along the
  3-D segment, departing at ``start_time``, then held (yaw moves linearly over the same interval);
- ``waypoints``: a clamped cubic spline (zero velocity at both ends, held before and after) through
  the first ``waypoint_count`` (Integer, 2..16) of the fixed-size arrays ``waypoint_time[1..16]`` (s,
  strictly increasing) and ``waypoint_x[1..16]``, ``waypoint_y[1..16]``, ``waypoint_z[1..16]``,
  ``waypoint_psi[1..16]``;
- ``helix``: (r sin ωt, r (1 - cos ωt), c t, 0) + ``helix_offset[1..4]`` with r = ``helix_radius``
  (m), ω = 2π / ``helix_period`` (s) and c = ``helix_vertical_speed`` (m/s, z up: negative descends);
  t is the absolute time, so ``helix_offset`` is the point at t = 0 (the circle's centre is
  offset + (0, r, ·)) and its psi the constant yaw. Defaults are scenario S2's (r = 1 m, 40 s,
  -0.05 m/s).

An unknown ``kind`` fails with the nearest valid name; a parameter of another kind that the host set
is reported with a warning (it has no effect), never silently ignored.

Timing: after initialisation the outputs are the reference at the start time t0 of setupExperiment;
``doStep(t, h)`` sets them to the reference at t + h (the end of the step). No output depends on an
input (there are none); the initial outputs depend on the parameters of the kind.
"""

from __future__ import annotations

from . import _ports, _trajectory
from ._ports import OUTPUT, DefaultExperiment
from ._trajectory import ACC_UNITS, POS_UNITS, VEL_UNITS

__all__ = ["Reference"]


class Reference(_ports.PortSlave):
    """Reference trajectory generator as an FMI 2.0 co-simulation slave (see the module docstring)."""

    preview_in_initialization = True

    description = "Reference trajectory: setpoint, straight line, waypoints, helix (uuv-cosim DESIGN.md section 5)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._pos = self.add_vector("pos", 4, OUTPUT, POS_UNITS,
                                    "Reference {i} of (x, y, z, psi) at the end of the step")
        self._vel = self.add_vector("vel", 4, OUTPUT, VEL_UNITS, "Time derivative of reference {i} of (x, y, z, psi)")
        self._acc = self.add_vector("acc", 4, OUTPUT, ACC_UNITS,
                                    "Second time derivative of reference {i} of (x, y, z, psi)")
        self._out = slice(self._pos.start, self._acc.stop)
        _trajectory.declare_trajectory_parameters(self)
        kind_params = [p.name for p in self.ports if p.causality == _ports.PARAMETER and p.name != "kind"]
        for group in ("pos", "vel", "acc"):
            for i in range(1, 5):
                self.depends(f"{group}[{i}]", initial=("kind", *kind_params))
        self.seal_ports()
        self._y = self.real_values[self._out]
        rows = self._y.reshape(3, 4)
        self._rows = (rows[0], rows[1], rows[2])  # pos, vel, acc: views, one copy each per step
        self.reference = None

    def initialize(self) -> None:
        self.reference = _trajectory.trajectory_of(self, "Reference")

    def initial_outputs(self) -> None:
        # the reference at the start time t0 of setupExperiment
        self._write(self.start_time)

    def _write(self, t: float) -> None:
        pos, vel, acc = self._rows
        pos[...], vel[...], acc[...] = self.reference.evaluate(t)  # [...] =: numpy's fastest copy into a view

    def step(self, current_time: float, step_size: float) -> None:
        # outputs at the end of the step
        self._write(current_time + step_size)
