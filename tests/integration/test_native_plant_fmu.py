"""The Python-free plant FMUs (fmus/native_plant): UUVPlantC (FMI 2.0) and UUVPlantC3 (FMI 3.0) in C.

Against the Python UUVPlant FMU, all through fmpy:

- both pass ``fmpy validate``; their libraries need only libc and libm (ELF NEEDED, no undefined Python
  symbols), where the pythonfmu FMU's library does leave the Python C API undefined;
- same variables: names, value references, causalities, variabilities, units, descriptions, start values and
  declared ``min``/``max`` (what the up-front checks of a run read);
- same outputs under the same inputs, to 1e-12: the rotor commands and disturbances recorded in an S1 run
  replayed into all three, with S1's parameters and with hydrodynamics, a current and parameter overrides.
  The C model runs the same C kernel the Python plant runs through ctypes (or, without it, Python code with
  the same IEEE operations in the same order), so the agreement is to the last bit here; 1e-12 is the
  tolerance the issue asks for;
- S1 with ``--replace plant=UUVPlantC.fmu`` on the command line meets the S1 claims (last 10 s RMS < 3 cm
  with ESO + MPC; the baseline at least three times worse), and its closed loop equals S1 with the Python
  plant to 1e-12 in every recorded signal;
- UUVPlantC runs in the C host of the tests (native_host/fmi2_host.c) with no LD_PRELOAD or PYTHONPATH and
  gives exactly fmpy's numbers;
- bad values give one clear error naming the variable.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from helpers import STATE, read_csv, run_cli

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("gcc", "libc6-dev")]

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
INPUTS = [f"omega[{i}]" for i in range(1, 5)] + [f"force[{i}]" for i in range(1, 4)] + \
    [f"torque[{i}]" for i in range(1, 4)]
OUTPUTS = STATE + [f"omega_applied[{i}]" for i in range(1, 5)]
H = 0.01
TOL = 1e-12
HYDRO_CASE = {"real": {"m": 1.15, "current[1]": 0.1, "current[2]": -0.05, "added_mass[3]": 1.2, "max_step": 2e-3,
                       "x0[3]": -1.0, "x0[6]": 0.4},
              "boolean": {"hydro": True}, "string": {"parameter_set": "paper_literal"}}


@pytest.fixture(scope="module")
def native_fmus(fmu_build_dir: Path) -> dict[str, Path]:
    """UUVPlantC.fmu and UUVPlantC3.fmu built into the session's FMU folder (the Makefile's command)."""
    res = subprocess.run([sys.executable, "-m", "fmus.native_plant.build", "--out", str(fmu_build_dir)],
                         cwd=ROOT, capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    paths = [Path(line) for line in res.stdout.split()]
    return {p.stem: p for p in paths}


class Runner:
    """One FMU instance through fmpy (FMI 2.0 or 3.0), start values by name, log messages captured."""

    def __init__(self, path: Path, unzip: Path, name: str = "run") -> None:
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.messages: list[str] = []
        ident = self.md.coSimulation.modelIdentifier
        if self.fmi3:
            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=str(unzip), modelIdentifier=ident,
                                 instanceName=name)
            self.fmu.instantiate(loggingOn=True,
                                 logMessage=lambda env, status, cat, msg: self.messages.append(msg.decode()))
            self.set_real, self.get_real = self.fmu.setFloat64, self.fmu.getFloat64
        else:
            self._logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.messages.append(
                msg.decode()))
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = self._logger
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip), modelIdentifier=ident,
                                 instanceName=name)
            self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
            self.set_real, self.get_real = self.fmu.setReal, self.fmu.getReal
        self.freed = False

    def vrs(self, names: list[str]) -> list[int]:
        return [self.vr[n] for n in names]

    def initialize(self, real: dict | None = None, boolean: dict | None = None, string: dict | None = None) -> None:
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        if real:
            self.set_real(self.vrs(list(real)), list(real.values()))
        if boolean:
            self.fmu.setBoolean(self.vrs(list(boolean)), list(boolean.values()))
        if string:
            self.fmu.setString(self.vrs(list(string)), list(string.values()))
        self.fmu.exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def replay(self, inputs: np.ndarray) -> np.ndarray:
        """(n + 1, 16) outputs at every communication point, inputs[k] held over step k."""
        vin, vout = self.vrs(INPUTS), self.vrs(OUTPUTS)
        rows = [self.get_real(vout)]
        for k, u in enumerate(inputs.tolist()):
            self.set_real(vin, u)
            self.step(k * H, H)
            rows.append(self.get_real(vout))
        return np.asarray(rows)

    def free(self) -> None:
        if not self.freed:
            self.freed = True
            self.fmu.terminate()
            self.fmu.freeInstance()


@pytest.fixture(scope="module")
def runner(native_fmus: dict[str, Path], fmu_path: Callable[[str], Path],
           tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., Runner]]:
    """Factory ``runner(name)`` for UUVPlant, UUVPlantC and UUVPlantC3; every instance freed at the end."""
    unzipped: dict[str, Path] = {}
    made: list[Runner] = []

    def make(name: str, instance: str = "run") -> Runner:
        path = native_fmus[name] if name in native_fmus else fmu_path(name)
        if name not in unzipped:
            unzipped[name] = Path(extract(str(path), str(tmp_path_factory.mktemp(f"unzip-{name}"))))
        made.append(Runner(path, unzipped[name], instance))
        return made[-1]

    yield make
    for r in made:
        if not r.freed:
            r.freed = True
            r.fmu.freeInstance()


@pytest.mark.parametrize("name", ["UUVPlantC", "UUVPlantC3"])
def test_fmpy_validate_passes(native_fmus: dict[str, Path], name: str) -> None:
    assert validate_fmu(str(native_fmus[name])) == []


def _dynamic_section(library: Path) -> tuple[set[str], set[str]]:
    """(NEEDED libraries, undefined dynamic symbols) of an ELF shared library, by readelf and nm."""
    dyn = subprocess.run(["readelf", "-d", str(library)], capture_output=True, text=True, check=True).stdout
    needed = {line.split("[")[1].rstrip("]") for line in dyn.splitlines() if "(NEEDED)" in line}
    nm = subprocess.run(["nm", "-D", "--undefined-only", str(library)], capture_output=True, text=True,
                        check=True).stdout
    return needed, {line.split()[-1].split("@")[0] for line in nm.splitlines() if line.strip()}


def test_binaries_need_no_python(native_fmus: dict[str, Path], fmu_path: Callable[[str], Path],
                                 tmp_path: Path) -> None:
    for name, platform in (("UUVPlantC", "linux64"), ("UUVPlantC3", "x86_64-linux")):
        unzip = Path(extract(str(native_fmus[name]), str(tmp_path / name)))
        needed, undefined = _dynamic_section(unzip / "binaries" / platform / f"{name}.so")
        assert needed <= {"libc.so.6", "libm.so.6"}, needed
        assert not [s for s in undefined if s.startswith(("Py", "_Py"))], undefined
    # the check can fail: the pythonfmu FMU's library leaves the Python C API to the host
    unzip = Path(extract(str(fmu_path("UUVPlant")), str(tmp_path / "python")))
    _, undefined = _dynamic_section(unzip / "binaries" / "linux64" / "UUVPlant.so")
    assert {"Py_Initialize", "PyObject_CallMethod"} & undefined


def _bound(text: object) -> float | None:
    """A declared min or max as a number (fmpy keeps the attribute's text), None when absent."""
    return None if text is None else float(text)


def test_same_variables_as_the_python_plant(native_fmus: dict[str, Path], fmu_path: Callable[[str], Path]) -> None:
    python = read_model_description(str(fmu_path("UUVPlant")))
    assert len(python.modelVariables) == 77
    for name in ("UUVPlantC", "UUVPlantC3"):
        md = read_model_description(str(native_fmus[name]))
        variables = {v.name: v for v in md.modelVariables}
        if name == "UUVPlantC3":
            assert variables.pop("time").causality == "independent"
        assert list(variables) == [v.name for v in python.modelVariables]
        for p in python.modelVariables:
            c = variables[p.name]
            assert (c.valueReference, c.causality, c.variability, c.description, c.unit) == \
                (p.valueReference, p.causality, p.variability, p.description, p.unit), p.name
            fmi3_type = {"Real": "Float64"}.get(p.type, p.type)
            assert c.type == (fmi3_type if name == "UUVPlantC3" else p.type), p.name
            if p.type == "Real" and p.start is not None:
                assert float(c.start) == float(p.start), p.name
            else:
                assert str(c.start).lower() == str(p.start).lower(), p.name
            assert (_bound(c.min), _bound(c.max)) == (_bound(p.min), _bound(p.max)), p.name
        bounded = {n: (_bound(v.min), _bound(v.max)) for n, v in variables.items() if (v.min, v.max) != (None, None)}
        assert len(bounded) == 30 and bounded["m"] == (0.0, None) and bounded["V"] == (0.0, None), bounded
        assert [u.name for u in md.unitDefinitions] == [u.name for u in python.unitDefinitions]
        assert [v.variable.name for v in md.outputs] == [v.variable.name for v in python.outputs]


def _cli_run(scenario: Path, out: Path, *args: str) -> tuple[dict[str, float], np.ndarray, list[str]]:
    """``uuv-cosim run``; its metrics, and the recorded signals (rows) with their names."""
    res = run_cli(["run", str(scenario), "--out", str(out), *args], cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    metrics = {k: v["value"] for k, v in json.loads((out / "metrics.json").read_text())["metrics"].items()}
    names, rows = read_csv(out / "signals.csv")
    return metrics, rows, names


@pytest.fixture(scope="module")
def s1_with_c_plant(s1_file: Path, native_fmus: dict[str, Path],
                    tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, float], np.ndarray, list[str]]:
    return _cli_run(s1_file, tmp_path_factory.mktemp("s1c"), "--replace", f"plant={native_fmus['UUVPlantC']}")


def test_s1_with_the_c_plant_meets_the_s1_claims(s1_with_c_plant, s1_file: Path, native_fmus: dict[str, Path],
                                                 tmp_path: Path) -> None:
    metrics, signals, names = s1_with_c_plant
    time = signals[:, names.index("time")]
    last = time >= 30.0 - 1e-9
    error = np.sqrt(sum((signals[:, names.index(f"plant.{a}")] - signals[:, names.index(f"reference.pos[{i}]")]) ** 2
                        for i, a in ((1, "x"), (2, "y"), (3, "z"))))
    # the metric the CLI wrote, evaluated again from the recorded signals
    assert metrics["rms_position_error_last10"] == pytest.approx(np.sqrt(np.mean(error[last] ** 2)), rel=1e-9)
    assert metrics["rms_position_error_last10"] < 0.03
    baseline, _, _ = _cli_run(s1_file, tmp_path / "baseline", "--variant", "baseline",
                              "--replace", f"plant={native_fmus['UUVPlantC']}")
    assert baseline["rms_position_error_last10"] >= 3.0 * metrics["rms_position_error_last10"]


def test_s1_closed_loop_with_the_c_plant_equals_s1_with_the_python_plant(s1_with_c_plant, s1_file: Path,
                                                                           tmp_path: Path) -> None:
    """The whole loop (observer, MPC, disturbance) sees the same plant: every recorded signal but the MPC's
    wall-clock solve_time agrees; a 1e-16 difference could grow through the loop, so this holds because the
    plants agree to the last bit (1e-12 allowed, as for the open-loop replay)."""
    _, c_signals, names = s1_with_c_plant
    _, py_signals, py_names = _cli_run(s1_file, tmp_path / "python")
    assert py_names == names
    keep = [i for i, n in enumerate(names) if n != "controller.solve_time"]
    assert len(keep) > 50
    np.testing.assert_allclose(c_signals[:, keep], py_signals[:, keep], rtol=0, atol=TOL)


@pytest.mark.parametrize("case", ["s1", "hydro"])
def test_equals_the_python_plant_under_s1_inputs(s1_with_c_plant, runner, case: str) -> None:
    _, signals, names = s1_with_c_plant
    columns = [f"controller.omega[{i}]" for i in range(1, 5)] + [f"disturbance.force[{i}]" for i in range(1, 4)] + \
        [f"disturbance.torque[{i}]" for i in range(1, 4)]
    inputs = signals[:, [names.index(c) for c in columns]]
    assert inputs.shape == (4001, 10) and np.ptp(inputs[:, 0]) > 1.0  # S1's commands, not a constant
    start = HYDRO_CASE if case == "hydro" else {"real": {"max_step": 1e-3}, "string": {"parameter_set": "table1"}}
    results = {}
    for name in ("UUVPlant", "UUVPlantC", "UUVPlantC3"):
        r = runner(name, f"{name}-{case}")
        r.initialize(**start)
        results[name] = r.replay(inputs)
        r.free()
    reference = results["UUVPlant"]
    assert np.ptp(reference[:, STATE.index("z")]) > 0.5 and np.ptp(reference[:, STATE.index("psi")]) > 1e-3
    for name in ("UUVPlantC", "UUVPlantC3"):
        np.testing.assert_allclose(results[name], reference, rtol=0, atol=TOL, err_msg=name)


def test_parameters_read_back_and_fixed_after_initialisation(runner) -> None:
    for name in ("UUVPlant", "UUVPlantC", "UUVPlantC3"):
        r = runner(name, f"{name}-params")
        r.initialize(**HYDRO_CASE)
        km, m, z = r.get_real(r.vrs(["Km", "m", "z"]))
        assert (km, m, z) == (8.6e-2, 1.15, -1.0), name  # paper_literal's Km, the override, x0
        r.set_real(r.vrs(["m"]), [2.0])  # a fixed parameter after initialisation: ignored with a warning
        assert r.get_real(r.vrs(["m"])) == [1.15], name
        assert any("fixed after initialisation" in m for m in r.messages), (name, r.messages)
        r.free()


@pytest.mark.parametrize("name", ["UUVPlantC", "UUVPlantC3"])
def test_bad_values_give_one_clear_error(runner, name: str) -> None:
    r = runner(name, "bad-m")
    with pytest.raises(FMICallException):
        r.initialize(real={"m": -1.0})
    assert any(f"{name}: initialisation failed: parameter 'm' must be > 0, got -1" in m for m in r.messages)

    r = runner(name, "bad-set")
    with pytest.raises(FMICallException):
        r.initialize(string={"parameter_set": "table2"})
    assert any("unknown parameter set 'table2'" in m and "table1" in m for m in r.messages), r.messages

    r = runner(name, "bad-input")
    r.initialize()
    r.set_real(r.vrs(["force[2]"]), [float("nan")])
    before = r.get_real(r.vrs(STATE))
    with pytest.raises(FMICallException):
        r.step(0.0, H)
    assert any("input force[2] = nan at t = 0 s is not finite; step refused, state kept" in m for m in r.messages)
    assert r.get_real(r.vrs(STATE)) == before
    with pytest.raises(FMICallException):
        r.set_real(r.vrs(["x"]), [1.0])
    assert any("'x' is an output and cannot be set" in m for m in r.messages)


def test_runs_in_the_c_host_without_ld_preload(native_fmus: dict[str, Path], runner, tmp_path: Path) -> None:
    import fmpy

    host = tmp_path / "fmi2_host"
    res = subprocess.run(["gcc", "-Wall", "-Werror", "-O2", "-I", str(Path(fmpy.__file__).parent / "c-code"),
                          "-o", str(host), str(HERE / "native_host" / "fmi2_host.c"), "-ldl"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    unzip = Path(extract(str(native_fmus["UUVPlantC"]), str(tmp_path / "unzip")))
    md = read_model_description(str(unzip))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = 200
    t = np.arange(n) * H
    u = np.zeros((n, 10))
    u[:, 0:4] = 4.6 + 0.4 * np.sin(np.outer(t, [1.3, 0.7, 2.1, 0.5]))
    u[:, 4:7] = 0.05 * np.sin(np.outer(t, [0.5, 0.9, 1.7]))
    u[:, 7:10] = 0.01 * np.cos(np.outer(t, [0.8, 0.7, 0.5]))
    lines = [f"step {H!r}", f"steps {n}", "param {} {!r}".format(vr["m"], 1.15),
             "bparam {} 1".format(vr["hydro"]), "sparam {} paper_literal".format(vr["parameter_set"]),
             "inputs 10 " + " ".join(str(vr[k]) for k in INPUTS),
             f"outputs {len(OUTPUTS)} " + " ".join(str(vr[k]) for k in OUTPUTS)]
    lines += [" ".join(repr(float(x)) for x in row) for row in u]
    plan = tmp_path / "plan.txt"
    plan.write_text("\n".join(lines) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    res = subprocess.run([str(host), str(unzip), md.coSimulation.modelIdentifier, md.guid, str(plan)],
                         capture_output=True, text=True, env=env, timeout=60, check=False)
    assert res.returncode == 0, res.stderr
    native = np.loadtxt(res.stdout.splitlines())
    assert native.shape == (n + 1, 1 + len(OUTPUTS))
    np.testing.assert_array_equal(native[:, 0], np.arange(n + 1) * H)

    start = {"real": {"m": 1.15}, "boolean": {"hydro": True}, "string": {"parameter_set": "paper_literal"}}
    for name in ("UUVPlantC", "UUVPlant"):
        r = runner(name, f"{name}-host")
        r.initialize(**start)
        expected = r.replay(u)
        r.free()
        assert np.ptp(expected[:, STATE.index("phi")]) > 1e-3
        np.testing.assert_allclose(native[:, 1:], expected, rtol=0, atol=0 if name == "UUVPlantC" else TOL)


def test_the_python_plant_fmu_runs_its_bundled_kernel(runner) -> None:
    """UUVPlant.fmu bundles the compiled kernel with its sources, and its private components.native loads it."""
    r = runner("UUVPlant", "bundled-kernel")
    r.initialize()
    r.step(0.0, H)
    unzip = Path(r.fmu.unzipDirectory).resolve()
    # the private alias of this FMU's bundle (its name and source digest, fmus/build.py). An earlier test of the
    # session that loaded the same FMU from another extraction keeps the copy loaded first, by design: the module
    # may lie in that extraction, which must then hold the same files as this one
    entry = next((unzip / "resources").glob("uuvcosim_*.py")).read_text()
    prefix = next(line.split('"')[1] for line in entry.splitlines() if line.startswith("_PREFIX = "))
    native = sys.modules[prefix + "_components.native"]
    module, library = Path(native.__file__).resolve(), Path(native.LIBRARY)
    assert not module.is_relative_to(ROOT / "components") and "uuvcosim-bundle" in module.parts, module
    extraction = Path(*module.parts[:module.parts.index("resources")])
    assert (unzip / module.relative_to(extraction)).is_file()
    assert (unzip / library.relative_to(extraction)).is_file() and native.kernel() is not None
    # the kernel the FMU loaded is the library in its resources, not the source tree's
    assert native.kernel().lib._name == str(library)
    r.free()


def test_an_unknown_variable_of_the_python_plant_stops_the_build() -> None:
    from dataclasses import replace

    from fmus.native_plant import generate

    iface = generate.python_interface()
    extra = replace(iface.variables[-1], name="buoyancy_trim", vr=iface.time_vr)
    with pytest.raises(ValueError, match="buoyancy_trim"):
        generate._check_roles(replace(iface, variables=(*iface.variables, extra)))
    missing = tuple(v for v in iface.variables if v.name != "Km")
    with pytest.raises(KeyError, match="'Km'"):
        generate._check_roles(replace(iface, variables=missing))
