"""Disturbance FMU adapter: :class:`components.disturbance.DisturbanceGenerator` behind FMI 2.0.

Interface (DESIGN.md section 5): no inputs; outputs ``force[1..3]`` (N, inertial frame) and
``torque[1..3]`` (N·m, body frame). Parameters, per channel ``<channel>_<field>`` with channel in
force1 force2 force3 torque1 torque2 torque3 and field every :class:`components.disturbance.ChannelSpec`
field (e.g. ``force3_sine_amplitude``, ``torque1_ramp_duration``, ``force1_noise_sigma``), plus
``seed`` (Integer, one independent random stream per channel) and ``noise_dt`` (s, sample period of
the Gauss-Markov noise). The shapes of one channel add.

Timing: after initialisation the outputs are the disturbance at the start time t0 of
setupExperiment; ``doStep(t, h)`` sets them to the value at t + h, the end of the step (a master that
holds them over the next step applies a zero-order hold, as it does to every output).
"""

from __future__ import annotations

import dataclasses
import math

from components import disturbance, errors

from . import _ports
from ._ports import OUTPUT, PARAMETER, DefaultExperiment

__all__ = ["Disturbance"]

# Unit of each ChannelSpec field: "value" means the unit of the channel (N or N.m).
FIELD_PORTS: dict[str, tuple[str, str]] = {
    "constant": ("value", "Constant offset"),
    "step_time": ("s", "Time of the step"),
    "step_value": ("value", "Step height (0: no step)"),
    "ramp_start": ("s", "Start time of the ramp"),
    "ramp_duration": ("s", "Rise time of the ramp (0: a step at ramp_start)"),
    "ramp_peak": ("value", "Value the ramp reaches at ramp_start + ramp_duration, then holds"),
    "sine_amplitude": ("value", "Amplitude a of a sin(w t + phase) + offset"),
    "sine_frequency": ("rad/s", "Angular frequency w of the sine"),
    "sine_phase": ("rad", "Phase of the sine"),
    "sine_offset": ("value", "Offset added with the sine"),
    "noise_sigma": ("value", "Stationary standard deviation of the Gauss-Markov noise (0: none)"),
    "noise_tau": ("s", "Correlation time of the Gauss-Markov noise"),
}
CHANNEL_UNITS = {"force": ("N", "External force component {k}, inertial frame"),
                 "torque": ("N.m", "External moment component {k}, body frame")}


class Disturbance(_ports.PortSlave):
    """Six-channel external force/torque generator as an FMI 2.0 co-simulation slave."""

    preview_in_initialization = True

    description = "External force and torque disturbances (uuv-cosim DESIGN.md section 5)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        spec = disturbance.ChannelSpec()
        fields = [f.name for f in dataclasses.fields(spec)]
        missing = set(fields) - set(FIELD_PORTS)
        if missing:
            raise ValueError(f"Disturbance: no unit/description for ChannelSpec fields {sorted(missing)}")
        first = None
        for kind in ("force", "torque"):
            unit, text = CHANNEL_UNITS[kind]
            for k in (1, 2, 3):
                name = f"{kind}[{k}]"
                slot = self.add_real(name, OUTPUT, unit, f"{text.format(k=k)}: sum of the shapes of channel {kind}{k}")
                first = slot if first is None else first
        self._y = slice(first, first + 6)
        self._channel_params: list[dict[str, str]] = []
        for channel in disturbance.CHANNEL_NAMES:
            kind = channel.rstrip("123")
            names = {}
            for field in fields:
                unit, text = FIELD_PORTS[field]
                unit = CHANNEL_UNITS[kind][0] if unit == "value" else unit
                names[field] = f"{channel}_{field}"
                self.add_real(names[field], PARAMETER, unit, f"Channel {channel}: {text}", getattr(spec, field))
            self._channel_params.append(names)
        self.add_other("seed", "Integer", PARAMETER,
                       "Seed of the random noise, >= 0 (no unit: Integer); one stream per channel", 0)
        self.add_real("noise_dt", PARAMETER, "s", "Sample period of the Gauss-Markov noise (held in between)", 0.01)
        for i in range(len(disturbance.CHANNEL_NAMES)):
            output = self.ports[self._y.start + i].name
            self.depends(output, initial=(*self._channel_params[i].values(), "seed", "noise_dt"))
        self.seal_ports()
        self._out = self.real_values[self._y]
        self._generator = None

    def initialize(self) -> None:
        specs = []
        for names in self._channel_params:
            values = {field: float(self.value(name)) for field, name in names.items()}
            try:
                specs.append(disturbance.ChannelSpec(**values))
            except errors.ParameterError as exc:
                # name the FMI variable: ChannelSpec's 'noise_tau' is '<channel>_noise_tau' here
                raise exc.renamed("Disturbance", names) from exc
        seed = int(self.value("seed"))
        if seed < 0:
            raise errors.ParameterError(owner="Disturbance", parameter="seed", problem=f"must be >= 0, got {seed}")
        noise_dt = float(self.value("noise_dt"))
        if not (math.isfinite(noise_dt) and noise_dt > 0.0):
            raise errors.ParameterError(owner="Disturbance", parameter="noise_dt",
                                        problem=f"must be finite and > 0, got {noise_dt!r}")
        self._generator = disturbance.DisturbanceGenerator(specs, seed=seed, noise_dt=noise_dt)

    def initial_outputs(self) -> None:
        # the disturbance at the start time t0 of setupExperiment
        self._out[:] = self._generator.evaluate(self.start_time)

    def step(self, current_time: float, step_size: float) -> None:
        # outputs at the end of the step: d(t + h)
        self._out[...] = self._generator.evaluate(current_time + step_size)
