"""Disturbance.fmu through fmpy reproduces DisturbanceGenerator called directly; two different FMUs
(plant and disturbance) work side by side in one process, each on its own bundled components.

Timing contract: after initialisation the outputs are d(t0); after doStep(t, h) they are d(t + h).
The FMU and the generator run the same arithmetic, so they agree to rounding (bound 1e-9).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from components.disturbance import ChannelSpec, DisturbanceGenerator
from components.integrators import PlantSimulator
from components.params import vehicle_params

pytestmark = pytest.mark.integration

OUTPUTS = ["force[1]", "force[2]", "force[3]", "torque[1]", "torque[2]", "torque[3]"]
DURATION = 2.0
CHANNELS = {
    "force1": ChannelSpec(step_time=0.55, step_value=-0.4, constant=0.05),
    "force2": ChannelSpec(noise_sigma=0.2, noise_tau=0.3),
    "force3": ChannelSpec(sine_amplitude=0.3, sine_frequency=0.5, sine_phase=0.2, sine_offset=0.01),
    "torque1": ChannelSpec(ramp_start=0.3, ramp_duration=0.8, ramp_peak=0.076),
    "torque2": ChannelSpec(sine_amplitude=0.023, sine_frequency=0.8, noise_sigma=0.005, noise_tau=0.1),
    "torque3": ChannelSpec(ramp_start=0.2, ramp_duration=0.0, ramp_peak=-0.03),
}
SEED, NOISE_DT = 17, 0.01


def fmi_parameters() -> dict[str, float]:
    """The channel specs above as FMI start values (every field, defaults included)."""
    return {f"{channel}_{field}": float(getattr(spec, field))
            for channel, spec in CHANNELS.items() for field in spec.__dataclass_fields__} | {"noise_dt": NOISE_DT}


def run_fmu(instance, h: float, start_time: float = 0.0) -> np.ndarray:
    instance.initialize(start_time=start_time, real=fmi_parameters(), integer={"seed": SEED})
    vrs = instance.vrs(OUTPUTS)
    n = round(DURATION / h)
    out = np.empty((n + 1, 6))
    out[0] = instance.fmu.getReal(vrs)
    for k in range(n):
        instance.fmu.doStep(start_time + k * h, h)
        out[k + 1] = instance.fmu.getReal(vrs)
    return out


def run_direct(h: float, start_time: float = 0.0) -> np.ndarray:
    generator = DisturbanceGenerator(CHANNELS, seed=SEED, noise_dt=NOISE_DT)
    n = round(DURATION / h)
    return np.array([generator.evaluate(start_time)] +
                    [generator.evaluate(start_time + k * h + h) for k in range(n)])


@pytest.mark.parametrize("h", [0.001, 0.01, 0.05])
def test_fmu_reproduces_the_component(open_fmu, h: float) -> None:
    fmu, direct = run_fmu(open_fmu("Disturbance"), h), run_direct(h)
    assert np.max(np.abs(fmu - direct)) <= 1e-9
    # every shape is present: the step, the ramp's plateau, the sine's swing and noise
    assert fmu[-1, 0] == pytest.approx(0.05 - 0.4) and fmu[0, 0] == pytest.approx(0.05)
    assert fmu[-1, 3] == pytest.approx(0.076)
    assert np.ptp(fmu[:, 2]) > 0.1 and np.std(np.diff(fmu[:, 1])) > 0.0


def test_outputs_after_initialisation_are_at_the_start_time(open_fmu) -> None:
    fmu = run_fmu(open_fmu("Disturbance"), 0.05, start_time=0.5)
    np.testing.assert_allclose(fmu, run_direct(0.05, start_time=0.5), rtol=0, atol=1e-12)
    # force3 at t0 = 0.5 s: 0.3 sin(0.5 · 0.5 + 0.2) + 0.01
    assert fmu[0, 2] == pytest.approx(0.3 * math.sin(0.45) + 0.01, rel=1e-14)


def test_seed_is_a_parameter(open_fmu) -> None:
    runs = []
    for i, seed in enumerate((SEED, SEED, SEED + 1)):
        instance = open_fmu("Disturbance", f"seed{i}")
        instance.initialize(real=fmi_parameters(), integer={"seed": seed})
        runs.append([instance.get(["force[2]"])[0]] + [
            (instance.fmu.doStep(k * 0.01, 0.01), instance.get(["force[2]"])[0])[1] for k in range(20)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_plant_and_disturbance_fmus_in_one_process(open_fmu) -> None:
    """Disturbance outputs drive the plant's force/torque inputs, as the co-simulation will do."""
    plant, dist = open_fmu("UUVPlant", "plant"), open_fmu("Disturbance", "disturbance")
    plant.initialize(real={"x0[3]": -1.0})
    dist.initialize(real=fmi_parameters(), integer={"seed": SEED})
    plant_in = plant.vrs([f"omega[{i}]" for i in range(1, 5)] + [f"force[{i}]" for i in range(1, 4)]
                         + [f"torque[{i}]" for i in range(1, 4)])
    plant_out = plant.vrs(["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"])
    dist_out = dist.vrs(OUTPUTS)

    params = vehicle_params()
    omega = [params.hover_omega] * 4
    sim = PlantSimulator(params, None, x0=np.array([0, 0, -1.0] + [0.0] * 9), max_step=1e-3)
    generator = DisturbanceGenerator(CHANNELS, seed=SEED, noise_dt=NOISE_DT)
    h = 0.01
    for k in range(50):
        d = dist.fmu.getReal(dist_out)
        plant.fmu.setReal(plant_in, omega + d)
        plant.fmu.doStep(k * h, h)
        dist.fmu.doStep(k * h, h)
        expected = sim.step(h, np.array(omega), *np.split(generator.evaluate(k * h), 2))
    np.testing.assert_allclose(plant.fmu.getReal(plant_out), expected, rtol=0, atol=1e-12)
    assert np.max(np.abs(expected[3:6])) > 1e-4  # the torques did act

    # two distinct private copies of components, one per FMU, each loaded from the resources of an extracted
    # copy of its FMU (an earlier test may have loaded the same build from another folder, since removed:
    # same digest, same alias), never the host's
    bundled = {name: module for name, module in sys.modules.items()
               if name.startswith("_uuvcosim_") and name.endswith("_components")}
    owners = {name.split("_")[2] for name in bundled}  # _uuvcosim_<adapter>_<digest>_components
    assert {"plant", "disturbance"} <= owners
    for module in bundled.values():
        assert Path(module.__file__).parts[-4:-2] == ("resources", "uuvcosim-bundle")
    assert all(module is not sys.modules["components"] for module in bundled.values())
