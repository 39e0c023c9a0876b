"""Disturbance generator (DESIGN.md section 5): six channels of external force and torque.

Channels, in order: ``force[1..3]`` (N, inertial frame) and ``torque[1..3]`` (N·m, body frame).
Each channel is the **sum** of the shapes of its :class:`ChannelSpec`: constant, step, ramp
(start, duration, peak, then held), sine and a seeded first-order Gauss-Markov process.
Frequencies are in rad/s, phases in rad, times in s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from .errors import InputError, ParameterError

__all__ = ["CHANNEL_NAMES", "ChannelSpec", "DisturbanceGenerator", "GaussMarkov"]

CHANNEL_NAMES: tuple[str, ...] = ("force1", "force2", "force3", "torque1", "torque2", "torque3")


@dataclass(frozen=True)
class ChannelSpec:
    """Shapes of one disturbance channel; every shape whose amplitude is zero is absent.

    Units are those of the channel (N or N·m); times in s, angular frequency in rad/s.
    """

    constant: float = 0.0
    """Constant offset."""
    step_time: float = 0.0
    """Time of the step, s."""
    step_value: float = 0.0
    """Step height (0 for no step)."""
    ramp_start: float = 0.0
    """Start time of the ramp, s."""
    ramp_duration: float = 0.0
    """Duration of the rise, s (0 makes the ramp a step at ramp_start)."""
    ramp_peak: float = 0.0
    """Value reached at ramp_start + ramp_duration, then held."""
    sine_amplitude: float = 0.0
    """Amplitude of a·sin(ω t + φ) + offset."""
    sine_frequency: float = 0.0
    """Angular frequency ω, rad/s."""
    sine_phase: float = 0.0
    """Phase φ, rad."""
    sine_offset: float = 0.0
    """Offset added with the sine."""
    noise_sigma: float = 0.0
    """Stationary standard deviation of the Gauss-Markov process (0 for none)."""
    noise_tau: float = 1.0
    """Correlation time of the Gauss-Markov process, s."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = float(getattr(self, f.name))
            if not math.isfinite(value):
                raise ParameterError(f"ChannelSpec: parameter '{f.name}' must be finite, got {value!r}")
        for name in ("ramp_duration", "noise_sigma"):
            if getattr(self, name) < 0.0:
                raise ParameterError(f"ChannelSpec: parameter '{name}' must be >= 0, got {getattr(self, name)!r}")
        if self.noise_tau <= 0.0:
            raise ParameterError(f"ChannelSpec: parameter 'noise_tau' must be > 0, got {self.noise_tau!r}")

    def deterministic(self, t: float) -> float:
        """Sum of the constant, step, ramp and sine shapes at time t (s)."""
        value = self.constant
        if self.step_value != 0.0 and t >= self.step_time:
            value += self.step_value
        if self.ramp_peak != 0.0 and t >= self.ramp_start:
            # ramp: peak · min(1, (t - t0) / T), then held
            frac = 1.0 if self.ramp_duration == 0.0 else min(1.0, (t - self.ramp_start) / self.ramp_duration)
            value += self.ramp_peak * frac
        if self.sine_amplitude != 0.0 or self.sine_offset != 0.0:
            # a sin(ω t + φ) + offset
            value += self.sine_amplitude * math.sin(self.sine_frequency * t + self.sine_phase) + self.sine_offset
        return value

    def replace(self, **changes: float) -> ChannelSpec:
        """A copy with some shapes changed (validated)."""
        return dataclasses.replace(self, **changes)


class GaussMarkov:
    """First-order Gauss-Markov process sampled every ``dt`` seconds and held in between.

    x_{k+1} = a x_k + sigma sqrt(1 - a²) w_k,  a = exp(-dt / tau),  w_k ~ N(0, 1),  x_0 ~ N(0, sigma²).
    The sequence depends only on (seed, dt, sigma, tau), never on how often it is queried.
    """

    def __init__(self, sigma: float, tau: float, dt: float, rng: np.random.Generator) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError(f"GaussMarkov: parameter 'dt' must be finite and > 0, got {dt!r}")
        self.sigma = float(sigma)
        self.dt = float(dt)
        self.a = math.exp(-dt / tau)
        self._rng = rng
        self._k = 0
        self._value = sigma * float(rng.standard_normal())

    def value(self, t: float) -> float:
        """Process value at time t >= 0 (s); queries must not go backwards past a sample."""
        k = math.floor(t / self.dt + 1e-9)
        if k < self._k:
            raise InputError(f"GaussMarkov: time went backwards to t={t} (sample {k} < {self._k})")
        scale = self.sigma * math.sqrt(1.0 - self.a * self.a)
        while self._k < k:
            # x_{k+1} = a x_k + sigma sqrt(1 - a^2) w_k
            self._value = self.a * self._value + scale * float(self._rng.standard_normal())
            self._k += 1
        return self._value


class DisturbanceGenerator:
    """Six-channel external force/torque generator.

    Parameters
    ----------
    channels : sequence of 6 ChannelSpec (or a dict name -> ChannelSpec with names of CHANNEL_NAMES);
        channels not given are zero.
    seed : int
        Seed of the random shapes (one independent stream per channel).
    noise_dt : float
        Sample period of the Gauss-Markov processes, s (held between samples).
    """

    def __init__(
        self,
        channels: dict[str, ChannelSpec] | list[ChannelSpec] | tuple[ChannelSpec, ...] | None = None,
        seed: int = 0,
        noise_dt: float = 0.01,
    ) -> None:
        specs = [ChannelSpec() for _ in CHANNEL_NAMES]
        if isinstance(channels, dict):
            for name, spec in channels.items():
                if name not in CHANNEL_NAMES:
                    import difflib

                    near = difflib.get_close_matches(name, CHANNEL_NAMES, n=2)
                    raise ParameterError(f"DisturbanceGenerator: unknown channel '{name}'; did you mean {near}?")
                specs[CHANNEL_NAMES.index(name)] = spec
        elif channels is not None:
            if len(channels) != 6:
                raise ParameterError(f"DisturbanceGenerator: needs 6 channels, got {len(channels)}")
            specs = list(channels)
        self.channels: tuple[ChannelSpec, ...] = tuple(specs)
        self.seed = int(seed)
        if self.seed < 0:
            raise ParameterError(owner="DisturbanceGenerator", parameter="seed", problem=f"must be >= 0, got {seed}")
        self._noise: list[GaussMarkov | None] = [None] * 6
        if any(s.noise_sigma > 0 for s in self.channels):
            # numpy.random only for noise (~10 ms of an FMU's start to import; issue 13): the same streams
            streams = np.random.SeedSequence(self.seed).spawn(6)
            self._noise = [
                GaussMarkov(s.noise_sigma, s.noise_tau, noise_dt, np.random.default_rng(stream))
                if s.noise_sigma > 0
                else None
                for s, stream in zip(self.channels, streams, strict=True)
            ]

    def evaluate(self, t: float) -> NDArray[np.float64]:
        """(6,) [force (N, inertial), torque (N·m, body)] at time t (s)."""
        out = np.empty(6)
        for i, spec in enumerate(self.channels):
            noise = self._noise[i]
            out[i] = spec.deterministic(t) + (noise.value(t) if noise is not None else 0.0)
        return out
