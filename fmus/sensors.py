"""Sensors FMU adapter: :class:`components.sensors.Sensors` behind FMI 2.0 co-simulation.

Interface (DESIGN.md section 5), between the UUVPlant and the Observer:

- inputs ``x y z phi theta psi u v w p q r``, the true state (units of DESIGN.md section 1: m, rad,
  m/s inertial, rad/s body);
- outputs ``x_meas y_meas z_meas phi_meas theta_meas psi_meas`` (connect them to the Observer's
  ``x y z phi theta psi``) and ``u_meas v_meas w_meas p_meas q_meas r_meas``, the measured velocities
  (inertial frame, as a DVL + AHRS navigation solution gives them) and body rates; same units as the
  inputs (an FMU cannot have an input and an output of one name, hence the suffix); and
  ``<channel>_stamp`` (s), the time at which the value held in ``<channel>_meas`` was sampled: a new
  sample shows as a new stamp, and t - stamp is its age (sample-and-hold plus transport delay);
- parameters: ``suite`` (String, a name of :data:`components.sensors.SENSOR_SUITES`: 'ideal' or
  'realistic'), per channel ``<channel>_<field>`` with channel in x y z phi theta psi u v w p q r and
  field every :class:`components.sensors.SensorChannel` field (``noise_std``, ``noise_tau``, ``bias``, ``bias_walk``,
  ``quantum``, ``period``, ``delay``; e.g. ``z_noise_std``, ``x_period``), ``seed`` (Integer, one pair
  of independent streams per channel) and ``tick`` (s, the resolution of the time grid; periods and
  delays must be whole numbers of ticks).

Suite rule (that of ``parameter_set`` in the vehicle FMUs): ``suite`` gives the base values of every
channel parameter, and each channel parameter the host sets before the end of initialisation
overrides it. After initialisation the channel parameters read back the values in use.

Timing (for the Gauss-Seidel master, which steps the plant before the sensors): ``doStep(t, h)`` reads
its inputs as the true state at the *end* of the step, x(t + h), and sets the outputs to the
measurement at t + h (:meth:`components.sensors.Sensors.measure`); each output depends directly on
its own input only (declared in ``ModelStructure/Outputs``), so the master orders the Sensors after
the plant and before the observer. Until the first ``doStep`` the outputs are the measurement at the
start time of the current inputs (sample 0 of every channel), re-evaluated whenever they are read
(in initialisation mode too, from the parameters set so far).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from components import errors as _errors
from components import sensors as _sensors

from . import _ports
from ._ports import INPUT, OUTPUT, PARAMETER, DefaultExperiment

__all__ = ["Sensors"]

# Unit of each SensorChannel field: "value" means the unit of the channel.
FIELD_PORTS: dict[str, tuple[str, str]] = {
    "noise_std": ("value", "standard deviation of the noise of each sample, >= 0"),
    "noise_tau": ("s", "correlation time of the noise (0: white; else first-order Gauss-Markov), >= 0"),
    "bias": ("value", "constant bias added to each sample"),
    "bias_walk": ("walk", "random-walk intensity of the bias (Var = intensity^2 t), >= 0"),
    "quantum": ("value", "quantisation step of the output (0: none), >= 0"),
    "period": ("s", "sample period, a whole number of ticks (0: every tick); held between samples"),
    "delay": ("s", "transport delay from sampling to output, a whole number of ticks"),
}
# Units of the bias random walk, channel unit / sqrt(s). FMI 2.0 BaseUnit exponents are integers, so
# these are declared in UnitDefinitions by name only (an empty exponent table: no BaseUnit element).
WALK_UNITS = {"m": "m/s0.5", "rad": "rad/s0.5", "m/s": "m/s1.5", "rad/s": "rad/s1.5"}
for _unit in WALK_UNITS.values():
    _ports.UNITS.setdefault(_unit, {})
TRUE_DESCRIPTIONS = (
    "True position x, inertial frame", "True position y, inertial frame", "True position z, inertial frame (up)",
    "True roll angle phi (ZXY Euler)", "True pitch angle theta (ZXY Euler)", "True yaw angle psi (ZXY Euler)",
    "True velocity x', inertial frame", "True velocity y', inertial frame", "True velocity z', inertial frame",
    "True body angular rate p", "True body angular rate q", "True body angular rate r",
)


class Sensors(_ports.PortSlave):
    """Twelve sensor channels (noise, bias, random-walk bias, quantisation, sampling, delay) as an FMU."""

    preview_in_initialization = True

    description = "Sensors between the plant and the observer: noise, bias, quantisation, rate, delay (uuv-cosim)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        names, units = _sensors.CHANNELS, _sensors.CHANNEL_UNITS
        for name, unit, text in zip(names, units, TRUE_DESCRIPTIONS, strict=True):
            self.add_real(name, INPUT, unit, f"{text}, at the end of the step")
        first = None
        for name, unit in zip(names, units, strict=True):
            slot = self.add_real(f"{name}_meas", OUTPUT, unit, f"Measured {name} at the end of the step")
            first = slot if first is None else first
        self._y = slice(first, first + len(names))
        first = None
        for name in names:
            slot = self.add_real(f"{name}_stamp", OUTPUT, "s",
                                 f"Time at which the value of {name}_meas was sampled (a new sample: a new stamp)")
            first = slot if first is None else first
        self._stamps = slice(first, first + len(names))
        self.add_other("suite", "String", PARAMETER,
                       f"Named sensor suite giving the base values of the channel parameters "
                       f"({', '.join(_sensors.SENSOR_SUITES)}); channel parameters set explicitly override it "
                       "(no unit: String)", "ideal")
        fields = [f.name for f in dataclasses.fields(_sensors.SensorChannel)]
        missing = set(fields) - set(FIELD_PORTS)
        if missing:
            raise ValueError(f"Sensors: no unit/description for SensorChannel fields {sorted(missing)}")
        self._channel_params: list[dict[str, str]] = []
        for name, unit in zip(names, units, strict=True):
            params = {}
            for field in fields:
                kind, text = FIELD_PORTS[field]
                fmi_unit = unit if kind == "value" else WALK_UNITS[unit] if kind == "walk" else kind
                params[field] = f"{name}_{field}"
                self.add_real(params[field], PARAMETER, fmi_unit, f"Channel {name}: {text} (overrides suite when set)")
            self._channel_params.append(params)
        self.add_other("seed", "Integer", PARAMETER,
                       "Seed of the noise and bias walks, >= 0 (no unit: Integer); two streams per channel", 0)
        self.add_real("tick", PARAMETER, "s", "Resolution of the time grid (periods, delays), > 0", 1e-3)
        for name, params in zip(names, self._channel_params, strict=True):
            self.depends(f"{name}_meas", direct=(name,), initial=(name, "suite", *params.values(), "seed", "tick"))
            self.depends(f"{name}_stamp", initial=("suite", params["period"], params["delay"], "tick"))
        self.seal_ports()
        self._truth = self._inputs  # the true state: the input block of seal_ports
        self._out = self.real_values[self._y]
        self._stamp_out = self.real_values[self._stamps]
        self.sensors = None

    # ---------------------------------------------------------------- parameters
    def _channels(self) -> list:
        """The SensorChannel of each channel by the suite rule; the values used are written back."""
        base = _sensors.sensor_suite(str(self.value("suite")))
        specs = []
        for name, params in zip(_sensors.CHANNELS, self._channel_params, strict=True):
            overrides = {f: float(self.value(p)) for f, p in params.items()
                         if self.port[p].value_reference in self.host_set}
            try:
                spec = base[name].replace(**overrides)
            except _errors.ParameterError as exc:
                # name the FMI variable: SensorChannel's 'period' is '<channel>_period' here
                raise exc.renamed("Sensors", params) from exc
            for f, p in params.items():
                self.real_values[self.port[p].slot] = getattr(spec, f)
            specs.append(spec)
        return specs

    # ---------------------------------------------------------------- FMI
    def initialize(self) -> None:
        seed = int(self.value("seed"))
        if seed < 0:
            raise _errors.ParameterError(owner="Sensors", parameter="seed", problem=f"must be >= 0, got {seed}")
        self.sensors = _sensors.Sensors(self._channels(), seed=seed, tick=float(self.value("tick")))

    def initial_outputs(self) -> None:
        # sample 0 of every channel: the reading at t0 of the current inputs (a non-finite input is
        # refused by the first doStep)
        if np.all(np.isfinite(self._truth)):
            self._out[:] = self.sensors.reset(self._truth, self.start_time)
            self._stamp_out[:] = self.sensors.stamps

    def step(self, current_time: float, step_size: float) -> None:
        # the first step continues from the reading at t0 last made by initial_outputs
        sensors = self.sensors
        self._out[...] = sensors.measure(current_time + step_size, self._truth)  # [...] =: numpy's fastest copy
        self._stamp_out[...] = sensors.stamps
