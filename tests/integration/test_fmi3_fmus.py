"""The FMI 3.0 versions of the project's FMUs (pythonfmu3, the same adapters as the FMI 2.0 ones).

Each passes fmpy's validator and declares the FMI 2.0 FMU's variables (names, value references,
causalities, units, descriptions, model structure; Real -> Float64, Integer -> Int32) plus the
independent ``time``; S1 through the orchestrator with the five FMI 3.0 FMUs equals S1 with the FMI 2.0
ones (the same Python code runs behind both C wrappers, so to rounding: bound 1e-12); they run in
``fmpy.simulate_fmu`` and reproduce the components called directly; a bad parameter fails
initialisation with a message naming it; 40 instances, half of them failing, do not crash the host
(pythonfmu3 0.3.4's double release on exceptions is compensated: fmus/_pythonfmu_fixes.py).
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import SCENARIOS, STATE, write_scenarios

from components.disturbance import ChannelSpec, DisturbanceGenerator
from components.integrators import PlantSimulator
from components.params import HydroParams, vehicle_params
from components.reference import Helix
from fmus.build import REGISTRY

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
FMI3 = [name for name, spec in REGISTRY.items() if "3.0" in spec.fmi_versions]
S1_COMPONENTS = {"plant": "UUVPlant", "disturbance": "Disturbance", "observer": "Observer",
                 "reference": "Reference", "controller": "MPC"}
"""The components of scenarios/s1_setpoint.toml and their FMUs."""
WALL_CLOCK = ("controller.solve_time", "controller.wall_time")
"""Recorded signals that measure the machine, not the model."""
FMI3_ERROR = 3
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


@pytest.fixture(scope="session")
def fmi3_path(fmu_build_dir: Path) -> Callable[[str], Path]:
    """Factory: path of the FMI 3.0 FMU ``name``; all are built once (``--fmi-version 3.0``, into fmi3/)."""
    result = subprocess.run([sys.executable, "-m", "fmus.build", "--out", str(fmu_build_dir), "--fmi-version", "3.0"],
                            cwd=ROOT, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"building the FMI 3.0 FMUs failed:\n{result.stdout}\n{result.stderr}")
    paths = {Path(line).stem: Path(line) for line in result.stdout.split()}
    assert sorted(paths) == sorted(FMI3) and all(p.parent.name == "fmi3" for p in paths.values())
    return paths.__getitem__


@pytest.mark.parametrize("name", FMI3)
def test_fmi3_fmu_passes_fmpy_validation(fmi3_path, name: str) -> None:
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmi3_path(name))) == []
    md = read_model_description(str(fmi3_path(name)))
    assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name
    assert md.coSimulation.canHandleVariableCommunicationStepSize


@pytest.mark.parametrize("name", FMI3)
def test_fmi3_fmu_declares_the_fmi2_variables(fmi3_path, fmu_path, name: str) -> None:
    from fmpy import read_model_description

    md2, md3 = read_model_description(str(fmu_path(name))), read_model_description(str(fmi3_path(name)))
    *ports, time = md3.modelVariables
    assert (time.name, time.causality, time.unit, time.valueReference) == ("time", "independent", "s", len(ports))
    assert len(ports) == len(md2.modelVariables)
    for v2, v3 in zip(md2.modelVariables, ports, strict=True):
        assert (v3.name, v3.valueReference, v3.causality, v3.variability, v3.description) == \
               (v2.name, v2.valueReference, v2.causality, v2.variability, v2.description)
        assert v3.type == TYPES[v2.type], v2.name
        assert v3.unit == v2.unit, v2.name
        if v2.causality == "parameter" and v2.type == "Real":
            assert float(v3.start) == pytest.approx(float(v2.start), rel=1e-15), v2.name  # 16 digits in FMI 3.0
    for structure in ("outputs", "initialUnknowns"):
        u2, u3 = getattr(md2, structure), getattr(md3, structure)
        assert [u.variable.name for u in u3] == [u.variable.name for u in u2]
        for a, b in zip(u2, u3, strict=True):
            assert [d.name for d in b.dependencies or []] == [d.name for d in a.dependencies or []], a.variable.name


def _s1(build_dir: Path, folder: Path):
    """S1 as written, with its ``../fmus/build/`` FMU paths pointed at ``build_dir`` (a copy in ``folder``)."""
    from orchestration import load_scenario, run

    assert (SCENARIOS / "s1_setpoint.toml").read_text().count('"../fmus/build/') >= len(S1_COMPONENTS)  # and PID
    scenario = load_scenario(write_scenarios(folder, build_dir, "s1_setpoint.toml") / "s1_setpoint.toml")
    return scenario, run(scenario)


def test_s1_with_fmi3_fmus_equals_s1_with_fmi2_fmus(fmi3_path, fmu_path, tmp_path: Path) -> None:
    from orchestration import load_interface

    fmi2_dir, fmi3_dir = fmu_path("UUVPlant").parent, fmi3_path("UUVPlant").parent
    for name in S1_COMPONENTS.values():
        assert fmu_path(name).parent == fmi2_dir and fmi3_path(name).parent == fmi3_dir
    (s2, a), (s3, b) = _s1(fmi2_dir, tmp_path / "fmi2"), _s1(fmi3_dir, tmp_path / "fmi3")
    assert {load_interface(c.fmu).fmi_version for c in s2.components.values()} == {"2.0"}
    assert {load_interface(c.fmu).fmi_version for c in s3.components.values()} == {"3.0"}
    assert a.status == b.status == "ok"
    np.testing.assert_array_equal(a.time, b.time)
    compared = [k for k in a.signals if k not in WALL_CLOCK]
    assert set(a.signals) == set(b.signals) and len(compared) > 40
    for key in compared:
        np.testing.assert_allclose(b.signals[key], a.signals[key], rtol=0, atol=1e-12, err_msg=key)
    # a real closed-loop run: near the setpoint (1, 2, -3) m after 40 s, and the metrics agree too
    final = np.array([a.signals[f"plant.{k}"][-1] for k in ("x", "y", "z")])
    assert np.linalg.norm(final - [1.0, 2.0, -3.0]) < 0.05
    assert a.metrics.keys() == b.metrics.keys() and a.metrics
    for name, value in a.metrics.items():
        assert b.metrics[name] == pytest.approx(value, rel=0, abs=1e-12), name


def test_fmi3_fmus_run_in_fmpy_simulate_fmu(fmi3_path) -> None:
    """fmpy's own loop on the FMI 3.0 plant, reference and disturbance; each against its component."""
    from fmpy import simulate_fmu

    omega = [5.0, 4.0, 5.0, 4.0]
    start = {"x0[3]": -1.0, "parameter_set": "paper_literal", "hydro": True, "max_step": 5e-4,
             **{f"omega[{i + 1}]": w for i, w in enumerate(omega)}}
    result = simulate_fmu(str(fmi3_path("UUVPlant")), start_values=start, stop_time=0.2, output_interval=0.02,
                          output=STATE)
    sim = PlantSimulator(vehicle_params("paper_literal"), HydroParams(enabled=True),
                         x0=np.array([0, 0, -1.0] + [0.0] * 9), max_step=5e-4)
    expected = np.array([sim.x.copy()] + [sim.step(0.02, np.array(omega)).copy() for _ in range(10)])
    np.testing.assert_allclose(np.column_stack([result[n] for n in STATE]), expected, rtol=0, atol=1e-12)
    assert abs(expected[-1, 11]) > 1e-3  # the paper_literal Km spins it up in yaw

    result = simulate_fmu(str(fmi3_path("Reference")), start_values={"kind": "helix"}, stop_time=2.0,
                          output_interval=0.1, output=[f"pos[{i}]" for i in range(1, 5)])
    helix = [Helix().evaluate(t)[0] for t in result["time"]]
    np.testing.assert_allclose(np.column_stack([result[f"pos[{i}]"] for i in range(1, 5)]), helix, rtol=0, atol=1e-12)

    result = simulate_fmu(str(fmi3_path("Disturbance")), stop_time=1.0, output_interval=0.05,
                          start_values={"force3_sine_amplitude": 0.3, "force3_sine_frequency": 0.5,
                                        "torque1_ramp_start": 0.2, "torque1_ramp_duration": 0.5,
                                        "torque1_ramp_peak": 0.04}, output=["force[3]", "torque[1]"])
    channels = [ChannelSpec()] * 6
    channels[2] = ChannelSpec(sine_amplitude=0.3, sine_frequency=0.5)
    channels[3] = ChannelSpec(ramp_start=0.2, ramp_duration=0.5, ramp_peak=0.04)
    generator = DisturbanceGenerator(channels)
    expected = np.array([generator.evaluate(t)[[2, 3]] for t in result["time"]])
    np.testing.assert_allclose(np.column_stack([result["force[3]"], result["torque[1]"]]), expected, rtol=0,
                               atol=1e-15)
    assert np.ptp(expected, axis=0).min() > 0.03


@pytest.mark.parametrize(("name", "parameter", "value"), [("UUVPlant", "m", -1.0), ("UUVPlant", "Kf", math.nan),
                                                          ("Disturbance", "force2_noise_tau", -1.0),
                                                          ("MPC", "osqp_eps_abs", 0.0)])
def test_fmi3_bad_parameter_fails_initialisation_naming_it(fmi3_path, tmp_path: Path, name: str, parameter: str,
                                                           value: float) -> None:
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmi3_path(name)))
    unzip = extract(str(fmi3_path(name)), str(tmp_path / "unzip"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages: list[tuple[int, str]] = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=name, instanceName="bad")
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message:
                    messages.append((int(status), message.decode())))
    try:
        fmu.setFloat64([vr[parameter]], [value])
        fmu.enterInitializationMode(startTime=0.0)
        with pytest.raises(FMICallException) as failure:
            fmu.exitInitializationMode()
        assert failure.value.status >= FMI3_ERROR
        errors = [text for status, text in messages if status == FMI3_ERROR]
        assert len(errors) == 1, messages
        assert f"'{parameter}'" in errors[0] and repr(value) in errors[0], errors[0]
    finally:
        fmu.freeInstance()


def test_fmi3_independent_time_follows_the_steps(fmi3_path, tmp_path: Path) -> None:
    """``time`` is the end of the last step; the start time pythonfmu3 0.3.4 drops is taken from the first step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    from fmus._pythonfmu_fixes import start_time_lost

    md = read_model_description(str(fmi3_path("Reference")))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages: list[tuple[int, str]] = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmi3_path("Reference")), str(tmp_path / "unzip")),
                    modelIdentifier="Reference", instanceName="time")
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message:
                    messages.append((int(status), message.decode())))
    try:
        fmu.setString([vr["kind"]], ["helix"])
        fmu.enterInitializationMode(startTime=1.5)
        fmu.exitInitializationMode()
        seen = [fmu.getFloat64([vr["time"], vr["pos[1]"]])]
        for k in range(3):
            fmu.doStep(1.5 + k * 0.25, 0.25)
            seen.append(fmu.getFloat64([vr["time"], vr["pos[1]"]]))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    t0 = 0.0 if start_time_lost() else 1.5  # what the model was told before its first step
    assert [t for t, _ in seen] == [t0, 1.75, 2.0, 2.25]
    np.testing.assert_allclose([x for _, x in seen], [Helix().evaluate(t)[0][0] for t in (t0, 1.75, 2.0, 2.25)],
                               rtol=0, atol=1e-15)
    warnings = [text for status, text in messages if status == 1]
    assert len(warnings) == (1 if start_time_lost() else 0), messages
    assert all("t = 1.5 s" in w and "t = 0.0 s" in w for w in warnings)


HOST_PROBE = textwrap.dedent(
    """
    import gc, os, sys
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave
    unzip = sys.argv[1]
    md = read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    def run(i, m):
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="UUVPlant", instanceName=f"i{i}")
        fmu.instantiate(logMessage=lambda *args: None)
        fmu.setFloat64([vr["m"]], [m])
        fmu.enterInitializationMode(startTime=0.0)
        try:
            fmu.exitInitializationMode()
            fmu.doStep(0.0, 0.01)
            result = fmu.getFloat64([vr["w"]])[0]
            fmu.terminate()
        except Exception as exc:
            result = f"failed {type(exc).__name__}"
        fmu.freeInstance()
        gc.collect()
        return result
    for i in range(40):
        print(run(i, -1.0 if i % 2 else 1.12))
    # the claim is about the 40 cycles: end through the project's exit policy (orchestration.process_exit)
    from orchestration.process_exit import exit_process
    exit_process(0)
    """
)


def test_fmi3_many_instances_and_failures_do_not_crash_the_host(fmi3_path, tmp_path: Path) -> None:
    """40 instantiate/initialise/free cycles, every second one failing (unmitigated: a segfault)."""
    from fmpy import extract

    unzip = extract(str(fmi3_path("UUVPlant")), str(tmp_path / "unzip"))
    result = subprocess.run([sys.executable, "-c", HOST_PROBE, unzip], capture_output=True, text=True, timeout=300,
                            check=False)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 40
    assert all(line == "failed FMICallException" for line in lines[1::2])
    # healthy runs: w(0.01 s) with the rotors off, w' = -(m g - rho g V) / m (table1)
    assert len(set(lines[0::2])) == 1
    assert float(lines[0]) == pytest.approx(-(1.12 * 9.81 - 1000 * 9.81 * 9.83e-4) / 1.12 * 0.01, rel=1e-12)
