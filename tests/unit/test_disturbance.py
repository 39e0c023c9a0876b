"""Disturbance channels: shapes add, ramps hold, noise is seeded Gauss-Markov."""

from __future__ import annotations

import math

import numpy as np
import pytest

from components.disturbance import ChannelSpec, DisturbanceGenerator, GaussMarkov
from components.errors import ParameterError


def test_shapes_add() -> None:
    spec = ChannelSpec(constant=0.1, step_time=2.0, step_value=0.5, ramp_start=1.0, ramp_duration=4.0,
                       ramp_peak=2.0, sine_amplitude=0.3, sine_frequency=0.5, sine_phase=0.2, sine_offset=-0.05)
    for t in (0.0, 1.5, 2.0, 3.0, 5.0, 9.0):
        ramp = 2.0 * min(1.0, max(0.0, (t - 1.0) / 4.0))
        step = 0.5 if t >= 2.0 else 0.0
        expected = 0.1 + step + ramp + 0.3 * math.sin(0.5 * t + 0.2) - 0.05
        assert spec.deterministic(t) == pytest.approx(expected, abs=1e-15)


def test_s2_ramp_is_held_after_it_ends() -> None:
    spec = ChannelSpec(ramp_start=5.0, ramp_duration=20.0, ramp_peak=-1.0)
    assert spec.deterministic(4.99) == 0.0
    assert spec.deterministic(15.0) == pytest.approx(-0.5)
    assert spec.deterministic(25.0) == spec.deterministic(60.0) == -1.0


def test_generator_channels_by_name_and_order() -> None:
    gen = DisturbanceGenerator({"force3": ChannelSpec(constant=0.3), "torque2": ChannelSpec(constant=-0.1)})
    np.testing.assert_array_equal(gen.evaluate(1.0), [0, 0, 0.3, 0, -0.1, 0])
    with pytest.raises(ParameterError, match="did you mean"):
        DisturbanceGenerator({"forse3": ChannelSpec()})


def test_gauss_markov_statistics() -> None:
    """Stationary variance sigma² and lag-one correlation a = exp(-dt/tau), within sampling error."""
    sigma, tau, dt, n = 0.4, 0.5, 0.01, 200_000
    gm = GaussMarkov(sigma, tau, dt, np.random.default_rng(3))
    x = np.array([gm.value(k * dt) for k in range(n)])
    a = math.exp(-dt / tau)
    # effective sample count of an AR(1) series: n (1 - a) / (1 + a); std of the variance estimate ~ sqrt(2/n_eff)
    n_eff = n * (1 - a) / (1 + a)
    assert np.var(x) == pytest.approx(sigma**2, rel=5 * math.sqrt(2 / n_eff))
    lag1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert lag1 == pytest.approx(a, abs=5 * (1 - a * a) / math.sqrt(n))


def test_noise_is_seeded_and_independent_of_query_rate() -> None:
    spec = {"torque1": ChannelSpec(noise_sigma=0.2, noise_tau=0.3)}
    coarse = DisturbanceGenerator(spec, seed=7)
    fine = DisturbanceGenerator(spec, seed=7)
    other = DisturbanceGenerator(spec, seed=8)
    fine_values = {round(k * 0.01, 10): fine.evaluate(k * 0.01)[3] for k in range(0, 501)}
    coarse_values = [coarse.evaluate(k * 0.05)[3] for k in range(0, 101)]
    np.testing.assert_array_equal(coarse_values, [fine_values[round(k * 0.05, 10)] for k in range(0, 101)])
    assert other.evaluate(0.0)[3] != coarse_values[0]


def test_bad_channel_parameters() -> None:
    with pytest.raises(ParameterError, match="noise_tau"):
        ChannelSpec(noise_tau=0.0)
    with pytest.raises(ParameterError, match="ramp_duration"):
        ChannelSpec(ramp_duration=-1.0)
    with pytest.raises(ParameterError, match="sine_amplitude"):
        ChannelSpec(sine_amplitude=math.nan)


def test_noise_streams_are_the_seed_sequence_spawns() -> None:
    """Channel i's noise is GaussMarkov on default_rng(SeedSequence(seed).spawn(6)[i]), whichever channels are noisy."""
    spec = {"force2": ChannelSpec(noise_sigma=0.2, noise_tau=0.3),
            "torque3": ChannelSpec(noise_sigma=0.1, noise_tau=1.0)}
    gen = DisturbanceGenerator(spec, seed=11, noise_dt=0.01)
    streams = np.random.SeedSequence(11).spawn(6)
    expected = {i: GaussMarkov(s.noise_sigma, s.noise_tau, 0.01, np.random.default_rng(streams[i]))
                for i, s in ((1, spec["force2"]), (5, spec["torque3"]))}
    for k in range(300):
        t = k * 0.01
        out = gen.evaluate(t)
        assert out[1] == expected[1].value(t) and out[5] == expected[5].value(t)
        assert out[0] == out[2] == out[3] == out[4] == 0.0


def test_no_noise_no_random_module_and_seed_still_checked() -> None:
    """Without a noisy channel numpy.random is never imported (an FMU's start, issue 13); a negative seed is refused
    either way, as numpy's SeedSequence refuses it."""
    import subprocess
    import sys

    code = ("import sys; from components.disturbance import ChannelSpec, DisturbanceGenerator; "
            "g = DisturbanceGenerator({'force3': ChannelSpec(sine_amplitude=0.3, sine_frequency=0.5)}, seed=1); "
            "v = g.evaluate(1.0); assert abs(v[2] - 0.3 * __import__('math').sin(0.5)) < 1e-15, v; "
            "print('numpy.random' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    for spec in ({}, {"torque1": ChannelSpec(noise_sigma=0.2, noise_tau=0.3)}):
        with pytest.raises(ParameterError, match="seed"):
            DisturbanceGenerator(spec, seed=-1)
