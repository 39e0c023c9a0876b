"""Observer FMU adapter: :class:`components.observer.ExtendedStateObserver` behind FMI 2.0 co-simulation.

Interface (DESIGN.md section 5), structured names 1-based:

- inputs ``x y z phi theta psi``, the measured position (m, inertial, z up) and ZXY Euler angles
  (rad), and ``omega[1..4]``, the rotor speeds the plant applied (rad/s; connect the plant's
  ``omega_applied``);
- outputs ``xhat[1..12]`` (state order ``x y z phi theta psi u v w p q r``) and ``dhat[1..6]``
  (lumped accelerations on u' v' w' p' q' r', m/s² and rad/s²; zero on the channels not estimated),
  diagnostic ``linearization_yaw`` (rad, yaw of the model used by the last update);
- parameters: the vehicle parameters of the nominal model (every field of
  :class:`components.params.VehicleParams` under its own name, with ``parameter_set``: the rule of the
  UUVPlant FMU, i.e. the named set gives the base values and each vehicle parameter the host sets
  overrides it), ``channels`` (Integer, 4 or 6), ``extended`` (Boolean; false = baseline observer
  without disturbance states), ``method`` ('bandwidth' or 'kalman'), ``bandwidth_position[1..3]``
  and ``bandwidth_attitude[1..3]`` (rad/s, x y z and phi theta psi chains), ``spread``,
  ``measurement_std[1..6]`` (Kalman method: standard deviations, m and rad), ``process_noise[1..24]``
  (Kalman method: intensities per extended state, the first 12 + disturbance_order * channels used;
  defaults those of the component, 1 for the rates), ``disturbance_order`` (Integer: 1 constant
  disturbances, 2 with their rates), ``psi0``, ``track_yaw``, ``yaw_tolerance``.

Timing (designed for the Gauss-Seidel master, which steps the plant before the observer):

- ``doStep(t, h)`` reads its inputs as the measurement at the *end* of the step, y(t + h), and the
  rotor speeds applied *during* the step, Ω over [t, t + h] (under Gauss-Seidel both are the plant's
  outputs just after the plant's own step from t to t + h). It predicts the estimate from t to t + h
  with Ω, then corrects it with y(t + h) (current-estimator form); the outputs are the corrected
  estimate xhat(t + h | t + h), dhat(t + h). The gains are those of the step h actually given
  (computed on first use of each h, cached).
- Hence every output depends directly on every input (declared in ``ModelStructure/Outputs``): the
  correction uses all six measurements (the Kalman gain couples them, the model yaw follows psi),
  the prediction all four rotor speeds. A Gauss-Seidel master therefore orders the observer after
  the plant and before the controller, and the controller sees the estimate of the newest
  measurement with no delay. A Jacobi master hands it y(t) and Ω over [t - h, t] instead: the
  estimate is then one step late, the one-step-per-connection delay Jacobi has everywhere.
- Initial point: until the first ``doStep`` the observer is the static map xhat = [y, 0], dhat = 0,
  re-evaluated from the current measurement inputs whenever the outputs are read (declared in
  ``InitialUnknowns``: ``xhat[1..6]`` on the matching measurement, the rest on nothing). The first
  ``doStep`` starts from the estimate last read that way (from the inputs at exitInitializationMode
  if it was never read), which is what :meth:`ExtendedStateObserver.step` does on its first call.

The loop of :func:`components.closed_loop.simulate` has exactly this timing.
"""

from __future__ import annotations

import numpy as np

from components import errors, observer, params

from . import _ports, _vehicle
from ._ports import INPUT, OUTPUT, PARAMETER, DefaultExperiment, Status

__all__ = ["Observer"]

MEASUREMENTS = ("x", "y", "z", "phi", "theta", "psi")
MEASUREMENT_UNITS = ("m", "m", "m", "rad", "rad", "rad")
METHODS = ("bandwidth", "kalman")


def positive_elements(owner: str, name: str, values: np.ndarray) -> None:
    """Raise ParameterError naming ``name[i]`` for the first element that is not > 0."""
    for i, v in enumerate(values):
        if not v > 0.0:
            raise errors.ParameterError(owner=owner, parameter=f"{name}[{i + 1}]",
                                        problem=f"must be > 0, got {float(v)!r}")


class Observer(_ports.PortSlave):
    """Extended-state observer of the UUV as an FMI 2.0 co-simulation slave (see the module docstring)."""

    preview_in_initialization = True

    description = "Extended-state observer (ESO) of the UUV, current-estimator form (uuv-cosim DESIGN.md 4-5)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        vehicle = params.VehicleParams()
        defaults = observer.ExtendedStateObserver(vehicle)

        # inputs, contiguous: y (6) then omega (4)
        first = None
        for name, unit in zip(MEASUREMENTS, MEASUREMENT_UNITS, strict=True):
            slot = self.add_real(name, INPUT, unit, f"Measured {name} at the end of the step (state order of DESIGN 1)")
            first = slot if first is None else first
        self._y_in = slice(first, first + 6)
        self._omega_in = self.add_vector("omega", 4, INPUT, "rad/s",
                                         "Speed of rotor {i} applied by the plant during the step (after saturation)")
        # outputs
        self._xhat = self.add_vector("xhat", 12, OUTPUT, _vehicle.STATE_UNITS,
                                     "Estimate of state {i} (x y z phi theta psi u v w p q r) at the end of the step")
        self._dhat = slice(self._xhat.stop, self._xhat.stop + 6)
        for i in range(6):
            self.add_real(f"dhat[{i + 1}]", OUTPUT, _vehicle.DHAT_UNITS[i],
                          f"Lumped disturbance acceleration on {_vehicle.DHAT_NAMES[i]} "
                          "(0 when the channel is not estimated)")
        self._yaw_out = self.add_real("linearization_yaw", OUTPUT, "rad",
                                      "Yaw of the hover model used by the last update")
        # parameters
        _vehicle.add_vehicle_parameters(self, role="Nominal model: ")
        self.add_other("channels", "Integer", PARAMETER,
                       "Disturbance channels: 4 (w' p' q' r') or 6 (u' v' w' p' q' r') (no unit: Integer)", 4)
        self.add_other("extended", "Boolean", PARAMETER,
                       "True: extended-state observer; false: baseline without disturbance states "
                       "(no unit: Boolean)", True)
        self.add_other("method", "String", PARAMETER,
                       "Gain design: 'bandwidth' (one pole cluster per chain) or 'kalman' (steady-state Kalman) "
                       "(no unit: String)", "bandwidth")
        self._bw_pos = self.add_vector("bandwidth_position", 3, PARAMETER, "rad/s",
                                       "Observer bandwidth of the position chain {i} (x, y, z), > 0",
                                       tuple(defaults.bandwidth_position))
        self._bw_att = self.add_vector("bandwidth_attitude", 3, PARAMETER, "rad/s",
                                       "Observer bandwidth of the attitude chain {i} (phi, theta, psi), > 0",
                                       tuple(defaults.bandwidth_attitude))
        self.add_real("spread", PARAMETER, "1", "Relative spread of the poles within a chain's cluster, in [0, 0.5)",
                      defaults.spread)
        self.add_other("disturbance_order", "Integer", PARAMETER,
                       "Disturbance model: 1 constant (d' = 0), 2 ramp (d'' = 0: its rate estimated too) "
                       "(no unit: Integer)", defaults.order)
        self._meas_std = self.add_vector(
            "measurement_std", 6, PARAMETER, MEASUREMENT_UNITS,
            "Kalman method: standard deviation of measurement {i} (x y z phi theta psi), > 0",
            tuple(np.sqrt(defaults.measurement_noise)))
        full = observer.ExtendedStateObserver(vehicle, channels=6)
        self._proc_noise = self.add_vector(
            "process_noise", 24, PARAMETER, "1",
            "Kalman method: continuous process-noise intensity of extended state {i} (x y z phi theta psi u v w "
            "p q r, then the disturbance channels, then their rates), SI units squared per s, >= 0; the first "
            "12 + disturbance_order * channels are used (12 with extended = false)",
            (*full.process_noise, *([1.0] * 6)))
        self.add_real("psi0", PARAMETER, "rad", "Yaw of the initial linearisation", defaults.psi0)
        self.add_other("track_yaw", "Boolean", PARAMETER,
                       "Re-linearise at the measured yaw, quantised to yaw_tolerance (no unit: Boolean)",
                       defaults.track_yaw)
        self.add_real("yaw_tolerance", PARAMETER, "rad", "Quantisation of the linearisation yaw, > 0",
                      defaults.yaw_tolerance)

        inputs = (*MEASUREMENTS, *(f"omega[{i}]" for i in range(1, 5)))
        for i in range(12):
            initial = (MEASUREMENTS[i],) if i < 6 else ()
            self.depends(f"xhat[{i + 1}]", direct=inputs, initial=initial)
        for i in range(6):
            self.depends(f"dhat[{i + 1}]", direct=inputs)
        self.depends("linearization_yaw", direct=inputs, initial=("psi0",))
        self.seal_ports()
        r = self.real_values
        self._y, self._omega = r[self._y_in], r[self._omega_in]
        self._out_xhat, self._out_dhat = r[self._xhat], r[self._dhat]
        self._y0 = np.zeros(6)
        self.observer = None
        self.params = None

    # ---------------------------------------------------------------- FMI
    def initial_outputs(self) -> None:
        """Before the first step: xhat = [y, 0], dhat = 0 from the current measurement inputs."""
        self._y0[:] = self._y
        self._out_xhat[0:6] = self._y0
        self._out_xhat[6:12] = 0.0
        self._out_dhat[:] = 0.0
        self.real_values[self._yaw_out] = self.observer.linearization_yaw

    def initialize(self) -> None:
        owner = "Observer"
        vehicle = _vehicle.vehicle_params_of(self)
        r = self.real_values
        positive_elements(owner, "bandwidth_position", r[self._bw_pos])
        positive_elements(owner, "bandwidth_attitude", r[self._bw_att])
        positive_elements(owner, "measurement_std", r[self._meas_std])
        channels, extended = int(self.value("channels")), bool(self.value("extended"))
        order = int(self.value("disturbance_order"))
        n = 12 + (order * channels if extended and channels in (4, 6) and order in (1, 2) else 0)
        process = r[self._proc_noise]
        for i, v in enumerate(process[:n]):
            if not v >= 0.0:
                raise errors.ParameterError(owner=owner, parameter=f"process_noise[{i + 1}]",
                                            problem=f"must be >= 0, got {v!r}")
        unused = sorted(i + 1 for i in range(n, 24) if self.port[f"process_noise[{i + 1}]"].value_reference
                        in self.host_set)
        if unused:
            self.log(f"{owner}: process_noise{unused} set but only the first {n} are used "
                     f"(channels = {channels}, extended = {extended}"
                     + (f", disturbance_order = {order})" if order != 1 else ")"), status=Status.warning)
        # variances R = diag(std²)
        noise = r[self._meas_std] ** 2
        self.observer = observer.ExtendedStateObserver(
            vehicle,
            channels=channels,
            extended=extended,
            method=str(self.value("method")),
            bandwidth_position=r[self._bw_pos].copy(),
            bandwidth_attitude=r[self._bw_att].copy(),
            spread=float(self.value("spread")),
            disturbance_order=order,
            process_noise=process[:n].copy(),
            measurement_noise=noise,
            psi0=float(self.value("psi0")),
            track_yaw=bool(self.value("track_yaw")),
            yaw_tolerance=float(self.value("yaw_tolerance")),
        )
        self.params = vehicle

    def step(self, current_time: float, step_size: float) -> None:
        obs = self.observer
        if not self.stepped:
            # the estimate at t0 is the one last read: [y0, 0]
            obs.reset(y=self._y0)
        xhat, dhat = obs.step(self._y, self._omega, step_size)
        self._out_xhat[...] = xhat
        self._out_dhat[...] = dhat
        self.real_values[self._yaw_out] = obs.linearization_yaw
