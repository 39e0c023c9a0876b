"""UUVPlant.fmu through fmpy reproduces PlantSimulator called directly, and runs its own bundled code.

Equivalence: a recorded (seeded) input sequence, piecewise constant over 50 ms, drives the FMU at
communication steps of 1, 10 and 50 ms; PlantSimulator with the same parameters is stepped with the
same steps and inputs. Both run the same arithmetic, so they agree to rounding (bound 1e-9).
Independently, with max_step = 1 ms the RK4 sub-step grids of the three step sizes coincide and the
inputs change only on 50 ms boundaries, so the three FMU runs must agree with each other to rounding.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers import STATE

from components.integrators import PlantSimulator
from components.params import HydroParams, vehicle_params

pytestmark = pytest.mark.integration

INPUTS = [f"omega[{i}]" for i in range(1, 5)] + [f"force[{i}]" for i in range(1, 4)] + \
         [f"torque[{i}]" for i in range(1, 4)]
OUTPUTS = STATE + [f"omega_applied[{i}]" for i in range(1, 5)]
DURATION = 1.0
HOLD = 0.05

# non-default values in every parameter group (paper_literal set, an explicit m, hydrodynamics and current)
X0 = np.array([0.1, -0.2, -3.0, 0.05, -0.04, 0.3, 0.02, 0.0, -0.01, 0.1, -0.05, 0.2])
REAL_PARAMETERS = {"m": 1.15, "z_b": 0.02, "max_step": 1e-3, "current[1]": 0.1, "current[2]": -0.05,
                   "linear_damping[3]": 2.5, **{f"x0[{i + 1}]": float(v) for i, v in enumerate(X0)}}


def _reference_parameters() -> tuple:
    params = vehicle_params("paper_literal", m=1.15, z_b=0.02)
    hydro = HydroParams(enabled=True, current=(0.1, -0.05, 0.0), linear_damping=(1.0, 1.0, 2.5, 0.01, 0.01, 0.005))
    return params, hydro


def recorded_inputs(seed: int = 2024) -> np.ndarray:
    """(DURATION / HOLD, 10) input rows, each held for 50 ms; some rotor commands beyond ±omega_max."""
    rng = np.random.default_rng(seed)
    n = round(DURATION / HOLD)
    params = vehicle_params("paper_literal")
    omega = params.hover_omega + rng.uniform(-3.0, 3.0, (n, 4))
    omega[rng.random((n, 4)) < 0.1] = 17.0  # saturates at 15 rad/s
    return np.hstack([omega, rng.uniform(-0.3, 0.3, (n, 3)), rng.uniform(-0.02, 0.02, (n, 3))])


def _input_at(table: np.ndarray, k: int, h: float) -> np.ndarray:
    # row of the 50 ms hold interval containing t_k = k h (integer arithmetic, no float floor)
    return table[(k * round(h * 1000)) // round(HOLD * 1000)]


def run_fmu(instance, h: float, table: np.ndarray) -> np.ndarray:
    """(n + 1, 16) outputs at t_k = k h through fmpy, batched setReal/doStep/getReal."""
    instance.initialize(real=REAL_PARAMETERS, string={"parameter_set": "paper_literal"},
                        boolean={"hydro": True})
    fmu = instance.fmu
    in_vrs, out_vrs = instance.vrs(INPUTS), instance.vrs(OUTPUTS)
    n = round(DURATION / h)
    out = np.empty((n + 1, len(OUTPUTS)))
    out[0] = fmu.getReal(out_vrs)
    for k in range(n):
        fmu.setReal(in_vrs, _input_at(table, k, h).tolist())
        fmu.doStep(k * h, h)
        out[k + 1] = fmu.getReal(out_vrs)
    return out


def run_direct(h: float, table: np.ndarray) -> np.ndarray:
    params, hydro = _reference_parameters()
    sim = PlantSimulator(params, hydro, x0=X0, max_step=1e-3)
    n = round(DURATION / h)
    out = np.empty((n + 1, 12))
    out[0] = X0
    for k in range(n):
        u = _input_at(table, k, h)
        out[k + 1] = sim.step(h, u[0:4], u[4:7], u[7:10])
    return out


@pytest.fixture(scope="module")
def fmu_runs(open_fmu_module) -> dict[float, np.ndarray]:
    table = recorded_inputs()
    return {h: run_fmu(open_fmu_module("UUVPlant", f"plant_{h}"), h, table) for h in (0.001, 0.01, 0.05)}


@pytest.mark.parametrize("h", [0.001, 0.01, 0.05])
def test_fmu_reproduces_the_component(fmu_runs: dict[float, np.ndarray], h: float) -> None:
    table = recorded_inputs()
    fmu, direct = fmu_runs[h], run_direct(h, table)
    scale = 1.0 + np.abs(direct)
    assert np.max(np.abs(fmu[:, :12] - direct) / scale) <= 1e-9
    # the manoeuvre is not trivial: it moves, tilts and saturates
    assert np.ptp(direct[:, 2]) > 0.05 and np.max(np.abs(direct[:, 3:5])) > 0.05
    n = round(DURATION / h)
    commanded = np.array([_input_at(table, k, h)[0:4] for k in range(n)])
    np.testing.assert_array_equal(fmu[1:, 12:16], np.clip(commanded, -15.0, 15.0))
    assert np.any(commanded > 15.0)


def test_result_does_not_depend_on_the_communication_step(fmu_runs: dict[float, np.ndarray]) -> None:
    at_50ms = {h: run[:: round(0.05 / h), :12] for h, run in fmu_runs.items()}
    scale = 1.0 + np.abs(at_50ms[0.05])
    for h in (0.001, 0.01):
        assert np.max(np.abs(at_50ms[h] - at_50ms[0.05]) / scale) <= 1e-9


def test_initial_outputs_are_x0_and_saturated_inputs(open_fmu) -> None:
    plant = open_fmu("UUVPlant")
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.setReal(plant.vrs(["x0[3]", "x0[6]", "omega[1]", "omega[2]"]), [-3.0, 0.4, 20.0, -4.0])
    plant.fmu.enterInitializationMode()
    plant.fmu.exitInitializationMode()
    state = plant.get(STATE)
    assert state == [0.0, 0.0, -3.0, 0.0, 0.0, 0.4] + [0.0] * 6
    assert plant.get(["omega_applied[1]", "omega_applied[2]", "omega_applied[3]"]) == [15.0, -4.0, 0.0]


def test_parameter_set_selects_km_unless_set(open_fmu) -> None:
    literal = open_fmu("UUVPlant", "literal")
    literal.initialize(string={"parameter_set": "paper_literal"})
    explicit = open_fmu("UUVPlant", "explicit")
    explicit.initialize(string={"parameter_set": "paper_literal"}, real={"Km": 8.6e-4})
    assert literal.get(["Km", "Kf"]) == [8.6e-2, 1.6e-2]
    assert explicit.get(["Km"]) == [8.6e-4]


SHADOW_PROBE = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, sys.argv[1])                      # the shadow 'components' comes first
    import components.plant                              # ... and is imported before the FMU
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    poisoned = components.plant.state_derivative(0.0, [0.0] * 12, [0.0] * 10, None)[0]
    unzip = sys.argv[2]
    md = read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="UUVPlant", instanceName="probe")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["x0[3]"]], [-1.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr[f"omega[{i}]"] for i in range(1, 5)], [5.0, 5.0, 5.0, 5.0])
    for k in range(10):
        fmu.doStep(k * 0.01, 0.01)
    state = fmu.getReal([vr[n] for n in "x y z phi theta psi u v w p q r".split()])
    files = {name: getattr(module, "__file__", None) for name, module in sys.modules.items()
             if name.startswith("_uuvcosim_") and getattr(module, "__file__", None)}
    fmu.terminate()
    fmu.freeInstance()
    print(json.dumps({"poisoned": poisoned, "state": state, "files": files,
                      "host_components": components.__file__}))
    """
)


def test_fmu_uses_its_bundled_components_not_the_hosts(fmu_unzip_dir, tmp_path: Path) -> None:
    """A host with a different (poisoned) 'components' first on sys.path and in sys.modules."""
    shadow = tmp_path / "shadow"
    shutil.copytree(Path(__file__).resolve().parents[2] / "components", shadow / "components",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (shadow / "components" / "plant.py").write_text(
        "import numpy as np\n\n"
        "def state_derivative(t, x, u, params, hydro=None):\n"
        "    return np.full(12, 1000.0)\n\n"
        "def __getattr__(name):\n"
        "    raise AttributeError(name)\n"
    )
    unzip = fmu_unzip_dir("UUVPlant")
    result = subprocess.run([sys.executable, "-c", SHADOW_PROBE, str(shadow), str(unzip)],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    # the probe really had the poisoned package as its 'components'
    assert report["poisoned"] == 1000.0
    assert Path(report["host_components"]).is_relative_to(shadow)
    # the FMU ran the real dynamics: compare with the real component in this process
    sim = PlantSimulator(vehicle_params(), None, x0=np.array([0, 0, -1.0] + [0] * 9, dtype=float), max_step=1e-3)
    for _ in range(10):
        expected = sim.step(0.01, np.full(4, 5.0))
    np.testing.assert_allclose(report["state"], expected, rtol=0, atol=1e-12)
    # ... from modules that live inside the FMU's extracted resources
    files = report["files"]
    assert any(name.endswith("_components.plant") for name in files)
    assert any(name.endswith("_fmus._ports") for name in files)
    for name, file in files.items():
        assert Path(file).resolve().is_relative_to(Path(unzip).resolve() / "resources"), (name, file)


def test_fmpy_simulate_fmu_with_start_values(fmu_path) -> None:
    """The plain fmpy loop: parameters and (held) inputs given as start values only."""
    from fmpy import simulate_fmu

    omega = [5.0, 4.0, 5.0, 4.0]
    start = {"x0[3]": -1.0, "parameter_set": "paper_literal", "hydro": True, "max_step": 5e-4,
             **{f"omega[{i + 1}]": w for i, w in enumerate(omega)}}
    result = simulate_fmu(str(fmu_path("UUVPlant")), start_values=start, stop_time=0.2, output_interval=0.02,
                          output=STATE)
    sim = PlantSimulator(vehicle_params("paper_literal"), HydroParams(enabled=True),
                         x0=np.array([0, 0, -1.0] + [0.0] * 9), max_step=5e-4)
    for _ in range(10):
        expected = sim.step(0.02, np.array(omega))
    assert result["time"][-1] == pytest.approx(0.2)
    np.testing.assert_allclose([result[n][-1] for n in STATE], expected, rtol=0, atol=1e-12)
    assert abs(expected[11]) > 1e-3  # the paper_literal Km spins it up in yaw


BLOCKED_PROBE = textwrap.dedent(
    """
    import json, sys
    class Block:  # the packages the plant FMU must not need: importing any of them fails
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("osqp", "scipy", "control"):
                raise ImportError(f"{name} is blocked")
    sys.meta_path.insert(0, Block())
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    unzip = sys.argv[1]
    md = read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="UUVPlant", instanceName="blocked")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr[f"omega[{i}]"] for i in range(1, 5)], [5.0, 5.0, 5.0, 5.0])
    for k in range(10):
        fmu.doStep(k * 0.01, 0.01)
    state = fmu.getReal([vr[n] for n in "x y z phi theta psi u v w p q r".split()])
    loaded = sorted({m.split(".")[0] for m in sys.modules} & {"osqp", "scipy", "control"})
    fmu.terminate()
    fmu.freeInstance()
    print(json.dumps({"state": state, "loaded": loaded}))
    """
)


def test_plant_fmu_needs_neither_osqp_nor_scipy(fmu_unzip_dir) -> None:
    """The plant FMU bundles and requires only what it uses: it runs where osqp and scipy cannot be imported."""
    unzip = fmu_unzip_dir("UUVPlant")
    requirements = (Path(unzip) / "resources" / "requirements.txt").read_text()
    assert "osqp" not in requirements and "scipy" not in requirements
    bundled = {p.name for p in (Path(unzip) / "resources" / "uuvcosim-bundle" / "components").rglob("*.py")}
    assert "mpc.py" not in bundled and "observer.py" not in bundled
    result = subprocess.run([sys.executable, "-c", BLOCKED_PROBE, str(unzip)],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["loaded"] == []
    sim = PlantSimulator(vehicle_params(), None, x0=np.zeros(12), max_step=1e-3)
    for _ in range(10):
        expected = sim.step(0.01, np.full(4, 5.0))
    np.testing.assert_allclose(report["state"], expected, rtol=0, atol=1e-12)
