"""Bad physical parameters: refused up front from the FMU's declared min/max, or named by the FMU's own message.

Issue 12: a negative mass or a zero inertia used to fail only at ``fmi2ExitInitializationMode``
("returned status 4"), the parameter named further down in the FMU log. Now

- our FMUs declare each vehicle parameter's least value (``components.params`` field metadata) as
  the model description's ``min``; the orchestrator refuses a start value outside a declared range
  before any FMU is instantiated (one line, exit status 2);
- a value the declaration cannot catch (FMI's ``min`` is inclusive: m = 0 against m > 0) reaches
  the FMU, and the FMU's own message is the first line of the error (exit status 1), in-process and
  isolated.

Each command runs as a user runs it (``python -m orchestration.cli``), with a private ``TMPDIR``
that must be empty afterwards.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import pytest
from helpers import error_lines, run_cli

from components import params
from components.errors import ParameterError

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
VEHICLE_FMUS = ("UUVPlant", "Observer", "MPC", "PID")


def _declared_min(fmu: Path, fmi3: bool = False) -> dict[str, str | None]:
    """Variable name -> its ``min`` attribute text in the archive's modelDescription.xml (parsed directly)."""
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    out = {}
    for sv in root.find("ModelVariables"):
        element = sv if fmi3 else sv.find("Real")
        if element is not None and sv.tag in ("Float64", "ScalarVariable"):
            out[sv.get("name")] = element.get("min")
    return out


def _expected_min() -> dict[str, float | None]:
    return {f.name: f.metadata.get("min") for f in dataclasses.fields(params.VehicleParams)}


@pytest.mark.parametrize("name", VEHICLE_FMUS)
def test_vehicle_fmus_declare_the_components_least_values(fmu_path, name: str) -> None:
    declared = _declared_min(fmu_path(name))
    for field, low in _expected_min().items():
        assert declared[field] == (None if low is None else f"{low:.17g}"), field
    if name == "UUVPlant":
        assert {declared[f"added_mass[{i}]"] for i in range(1, 7)} == {"0"}
        assert {declared[f"current[{i}]"] for i in range(1, 4)} == {None}


def test_the_fmi3_plant_declares_them_too(fmu_build_dir: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "fmus.build", "--fmi-version", "3.0", "--out", str(fmu_build_dir),
                           "UUVPlant"], capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    declared = _declared_min(fmu_build_dir / "fmi3" / "UUVPlant.fmu", fmi3=True)
    assert declared["m"] == "0" and declared["Jxx"] == "0" and declared["z_b"] is None


@pytest.mark.parametrize(("field", "low"), [(k, v) for k, v in _expected_min().items() if v is not None])
def test_each_declared_minimum_is_what_the_component_enforces(field: str, low: float) -> None:
    """The declaration is never stricter than the component, and exactly as strict where FMI can say it."""
    _, exclusive = params.field_minimum(params.VehicleParams, field)
    with pytest.raises(ParameterError, match=f"parameter '{field}' must be"):
        params.VehicleParams(**{field: math.nextafter(low, -math.inf)})
    if exclusive:
        with pytest.raises(ParameterError, match=f"parameter '{field}' must be > 0, got 0.0"):
            params.VehicleParams(**{field: low})
    else:
        assert getattr(params.VehicleParams(**{field: low}), field) == low


@pytest.mark.parametrize(("assignment", "words"), [
    ("plant.m=-1", "component 'plant', variable 'm': start value -1 is outside the range the FMU declares for it: "
                   "[0, +inf) kg"),
    ("plant.Jxx=-0.01", "component 'plant', variable 'Jxx': start value -0.01 is outside the range the FMU declares "
                        "for it: [0, +inf) kg.m2"),
    ("plant.added_mass[3]=-1.5", "variable 'added_mass[3]': start value -1.5 is outside the range"),
    ("controller.Kf=-0.016", "component 'controller', variable 'Kf': start value -0.016 is outside the range"),
])
def test_a_value_outside_the_declared_range_is_refused_before_any_fmu_is_loaded(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path, assignment: str, words: str) -> None:
    out = tmp_path / "out"
    status, _, err = run_cli(["run", str(s1_file), "--set", assignment, "--out", str(out), "--no-progress"],
                             tmpdir_private)
    assert status == 2, err
    assert len(error_lines(err)) == 1 and error_lines(err)[0].startswith(f"error: {s1_file}, ") and words in err, err
    assert "Traceback" not in err
    assert not out.exists() and list(tmpdir_private.iterdir()) == []  # nothing extracted, nothing written


@pytest.mark.parametrize("isolate", [[], ["--isolate", "plant"]], ids=["in-process", "isolated"])
@pytest.mark.parametrize("field", ["m", "Jxx"])
def test_a_value_only_the_fmu_refuses_is_named_in_the_first_line(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path, field: str, isolate: list[str]) -> None:
    # FMI's min is inclusive: min = 0 admits 0, which the plant refuses (m > 0, Jxx > 0) at initialisation
    out = tmp_path / "out"
    status, _, err = run_cli(["run", str(s1_file), "--set", f"plant.{field}=0", "--stop", "0.1", "--out", str(out),
                              "--no-progress", "--no-plots", *isolate], tmpdir_private)
    assert status == 1, err
    lines = err[err.index("error: "):].splitlines()
    assert lines[0] == (f"error: component 'plant': UUVPlant: initialisation failed: VehicleParams: parameter "
                        f"'{field}' must be > 0, got 0.0")
    assert lines[1] == "component 'plant': fmi2ExitInitializationMode returned status 4 (fatal) at t=0 s"
    assert "Traceback" not in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "fault" and f"parameter '{field}' must be > 0" in manifest["fault"].splitlines()[0]
    assert list(tmpdir_private.iterdir()) == []


@pytest.fixture(scope="module")
def c_plants(fmu_build_dir: Path) -> dict[str, Path]:
    """UUVPlantC.fmu and UUVPlantC3.fmu (fmus/native_plant): the plant in C, declaring the Python plant's min."""
    done = subprocess.run([sys.executable, "-m", "fmus.native_plant.build", "--out", str(fmu_build_dir)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    return {Path(line).stem: Path(line) for line in done.stdout.split()}


@pytest.mark.parametrize(("name", "call"), [("UUVPlantC", "fmi2ExitInitializationMode"),
                                            ("UUVPlantC3", "fmi3ExitInitializationMode")])
def test_the_c_plant_names_the_parameter_in_the_first_line(
        s1_file: Path, c_plants: dict[str, Path], tmp_path: Path, tmpdir_private: Path, name: str, call: str) -> None:
    fmu = c_plants[name]
    assert _declared_min(fmu, fmi3=name.endswith("3"))["m"] == "0"  # m = -1 is refused up front; m = 0 is not
    out = tmp_path / "out"
    status, _, err = run_cli(["run", str(s1_file), "--replace", f"plant={fmu}", "--set", "plant.m=0", "--stop", "0.1",
                              "--out", str(out), "--no-progress", "--no-plots"], tmpdir_private)
    assert status == 1, err
    lines = err[err.index("error: "):].splitlines()
    assert lines[0] == f"error: component 'plant': {name}: initialisation failed: parameter 'm' must be > 0, got 0"
    assert lines[1].startswith(f"component 'plant': {call} returned status 3 (error) at t=0 s")
    assert "Traceback" not in err and list(tmpdir_private.iterdir()) == []
