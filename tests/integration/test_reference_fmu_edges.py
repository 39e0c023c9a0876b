"""Edges of the Modelica Reference-FMUs that a tester found the master handling wrongly (this session's battery).

- FMI 1.0 declares ``canHandleVariableCommunicationStepSize`` under ``Implementation/*/Capabilities``, which
  fmpy 0.3 does not read (:mod:`orchestration.fmi1_capabilities`): a run whose last macro step is shortened
  was refused for an FMU that says it can take it.
- FMI 1.0 has no ``initial``: its outputs and states that declare ``start`` take start values before
  ``fmiInitializeSlave`` (fmpy sets them, the FMU honours them).
- An integer connection into a narrower FMI 3.0 type (Int32 -> Int8, UInt64 -> Int64, ...) wrapped its values
  silently; now a value that does not fit stops the run with a fault naming the connection.
- Non-finite Real values (``nan``, ``inf``, ``1e400``) given as start values are refused before any FMU loads.

The independent values: fmpy's ``simulate_fmu`` of the same FMU with the same start values, the same model
built for FMI 2.0, and the values the Feedthrough FMU passes through (its outputs equal its inputs).
"""

from __future__ import annotations

import csv
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import error_lines, run_cli
from helpers import write_file as write

import orchestration
from orchestration import fmi1_capabilities
from orchestration.interface import read_model_description

pytestmark = pytest.mark.integration


def alone(tmp_path: Path, fmu: Path) -> Path:
    """A scenario of ``fmu`` alone (component ``m``) for 1 s at 0.1 s."""
    return write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.m]\nfmu = "{fmu}"\n')


def run(path: Path, out: Path):
    return orchestration.run(orchestration.build_system(orchestration.load_scenario(path), emit_warnings=False), out)


# --------------------------------------------------------------------------- FMI 1.0 capabilities


def with_capability(fmu: Path, out: Path, value: str) -> Path:
    """A copy of the FMI 1.0 FMU ``fmu`` whose model description declares the capability ``value``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'canHandleVariableCommunicationStepSize="true"',
                                    f'canHandleVariableCommunicationStepSize="{value}"'.encode())
            dst.writestr(item, data)
    return out


def test_the_fmi1_capability_is_read_from_the_xml(tmp_path, fmus):
    fmu = fmus[("Dahlquist", "1")]
    md = read_model_description(fmu)
    assert md.fmiVersion == "1.0"
    assert fmi1_capabilities.can_handle_variable_step(md, fmu) is True
    fixed = with_capability(fmu, tmp_path / "Fixed.fmu", "false")
    assert fmi1_capabilities.can_handle_variable_step(read_model_description(fixed), fixed) is False
    assert orchestration.load_interface(fixed).can_handle_variable_step is False
    assert orchestration.load_interface(fmu).can_handle_variable_step is True


def multiple_scenario(tmp_path: Path, fmu: Path, name: str) -> Path:
    return write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.m]\nfmu = "{fmu}"\n'
                           "step_multiple = 3\n", name)


def test_an_fmi1_fmu_that_can_shorten_its_step_runs_a_step_multiple_that_does_not_divide_the_run(tmp_path, fmus):
    v1 = run(multiple_scenario(tmp_path, fmus[("Dahlquist", "1")], "v1.toml"), tmp_path / "v1")
    v2 = run(multiple_scenario(tmp_path, fmus[("Dahlquist", "2")], "v2.toml"), tmp_path / "v2")
    assert v1.ok and v2.ok
    np.testing.assert_array_equal(v1.signals["m.x"], v2.signals["m.x"])  # the same C model, the same calls
    fixed = with_capability(fmus[("Dahlquist", "1")], tmp_path / "Fixed.fmu", "false")
    refused = run_cli(["run", str(multiple_scenario(tmp_path, fixed, "fixed.toml")), "--out", str(tmp_path / "f")])
    assert refused.returncode == 2
    assert "canHandleVariableCommunicationStepSize=false" in error_lines(refused.stderr)[0]


# --------------------------------------------------------------------------- FMI 1.0 start values


@pytest.mark.parametrize(("model", "values", "stop", "step"), [
    ("Dahlquist", {"x": 0.5, "k": -0.3}, 2.0, 0.1),
    ("VanDerPol", {"x0": 1.5, "x1": -0.5, "mu": 2.0}, 2.0, 0.01),
    ("BouncingBall", {"h": 2.0, "v": 1.0}, 2.0, 0.01),
    ("Stair", {"counter": 5}, 2.0, 0.2),
])
def test_fmi1_start_values_on_variables_that_declare_a_start_equal_fmpy(tmp_path, fmus, model, values, stop, step):
    from fmpy import simulate_fmu

    fmu = fmus[(model, "1")]
    given = ", ".join(f"{k} = {v!r}" for k, v in values.items())
    path = write(tmp_path, f'[simulation]\nstop = {stop}\nstep = {step}\nalgorithm = "jacobi"\n'
                           f'[components.m]\nfmu = "{fmu}"\nstart_values = {{ {given} }}\n')
    ours = run(path, tmp_path / "out")
    assert ours.ok
    ref = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=stop, output_interval=step,
                       start_values=values)
    for name in ref.dtype.names[1:]:
        np.testing.assert_array_equal(ours.signals[f"m.{name}"], ref[name], err_msg=name)
    first = next(iter(values))
    assert ours.signals[f"m.{first}"][0] == values[first]  # the FMU took it


def test_an_fmi1_variable_without_a_start_is_refused_in_fmi1_words(tmp_path, fmus):
    path = alone(tmp_path, fmus[("Dahlquist", "1")])
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--set", "m.der(x)=1"])
    assert done.returncode == 2
    (line,) = error_lines(done.stderr)
    assert "component 'm', variable 'der(x)'" in line and "settable in FMI 1.0" in line


# --------------------------------------------------------------------------- non-finite start values


@pytest.mark.parametrize("given", ["nan", "inf", "-inf", "1e400"])
def test_a_non_finite_real_start_value_is_refused_before_any_fmu_loads(tmp_path, fmus, given):
    path = alone(tmp_path, fmus[("Dahlquist", "2")])
    for args in (["--set", f"m.k={given}"], []):
        if not args:
            path.write_text(path.read_text() + f"start_values = {{ k = {given} }}\n")
        done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), *args])
        assert done.returncode == 2, done.stderr
        (line,) = error_lines(done.stderr)
        assert f"{path}, component 'm', variable 'k'" in line and "not a finite number" in line
        assert "Traceback" not in done.stderr
        assert not (tmp_path / "o" / "signals.csv").exists()


# --------------------------------------------------------------------------- narrowing integer connections


def feedthrough_pair(tmp_path: Path, fmus, src: str, dst: str, value: int, *, at: float | None = None) -> Path:
    """Two FMI 3.0 Feedthroughs, ``a.<src>_output -> b.<dst>_input``, ``a``'s input at ``value`` (from ``at`` s on:
    an event; before it 1)."""
    fmu = fmus[("Feedthrough", "3")]
    first = value if at is None else 1
    text = (f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.a]\nfmu = "{fmu}"\n'
            f"start_values = {{ {src}_input = {first} }}\n[components.b]\nfmu = \"{fmu}\"\n"
            f'[[connections]]\nfrom = "a.{src}_output"\nto = "b.{dst}_input"\n')
    if at is not None:
        text += f'[[events]]\ntime = {at}\nvariable = "a.{src}_input"\nvalue = {value}\n'
    return write(tmp_path, text, f"{src}_{dst}.toml")


@pytest.mark.parametrize(("src", "dst", "value"), [
    ("Int32", "Int8", -128), ("Int32", "Int8", 127), ("Int8", "UInt8", 0), ("UInt64", "Int64", 2**63 - 1),
    ("Int64", "Int32", -2**31), ("Int8", "Int32", -5), ("UInt8", "Int64", 255), ("Int64", "Int64", 2**53 + 1),
])
def test_an_integer_that_fits_the_input_type_crosses_a_connection_exactly(tmp_path, fmus, src, dst, value):
    result = run(feedthrough_pair(tmp_path, fmus, src, dst, value), tmp_path / "out")
    assert result.ok
    got = result.signals[f"b.{dst}_output"]
    assert [int(v) for v in got] == [value] * len(got)


@pytest.mark.parametrize(("src", "dst", "value"), [
    ("Int32", "Int8", 300), ("Int32", "Int8", -129), ("Int8", "UInt8", -5), ("Int64", "Int32", 2**53 + 1),
    ("UInt64", "Int64", 2**64 - 1), ("UInt32", "Int32", 2**31), ("Int16", "UInt16", -1),
])
def test_an_integer_beyond_the_input_type_stops_the_run_naming_the_connection(tmp_path, fmus, src, dst, value):
    path = feedthrough_pair(tmp_path, fmus, src, dst, value, at=0.5)
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"])
    assert done.returncode == 1, done.stderr
    (line,) = error_lines(done.stderr)
    assert f"connection a.{src}_output -> b.{dst}_input: value {value} is outside the range of the {dst} input" in line
    assert "at t=0.5 s" in line and "component 'b'" in line
    assert "Warning" not in done.stderr and "Traceback" not in done.stderr
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["status"] == "fault"
    with open(tmp_path / "o" / "signals.csv", newline="") as f:
        rows = list(csv.DictReader(f))  # String and Binary columns too
    assert [float(r["time"]) for r in rows] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])  # up to the fault
    assert {r[f"b.{dst}_output"] for r in rows} == {"1"}  # the wrapped value never reached b


def test_the_same_narrowing_fault_with_the_input_fmu_isolated(tmp_path, fmus):
    path = feedthrough_pair(tmp_path, fmus, "Int32", "Int8", 300, at=0.5)
    inproc = run_cli(["run", str(path), "--out", str(tmp_path / "i"), "--no-plots"])
    isolated = run_cli(["run", str(path), "--out", str(tmp_path / "p"), "--no-plots", "--isolate", "all"])
    assert isolated.returncode == inproc.returncode == 1
    assert error_lines(isolated.stderr) == error_lines(inproc.stderr)
    assert (tmp_path / "p" / "signals.csv").read_bytes() == (tmp_path / "i" / "signals.csv").read_bytes()
    shutil.rmtree(tmp_path / "p")


# --------------------------------------------------------------------------- the manifest


@pytest.mark.parametrize(("algorithm", "delayed"), [
    ("gauss-seidel", ["b.Float64_continuous_output -> a.Float64_continuous_input"]), ("jacobi", [])])
def test_the_manifest_lists_delayed_connections_under_gauss_seidel_only(tmp_path, fmus, algorithm, delayed):
    fmu = fmus[("Feedthrough", "2")]
    path = write(tmp_path, f'[simulation]\nstop = 0.5\nstep = 0.1\nalgorithm = "{algorithm}"\n'
                           f'[components.a]\nfmu = "{fmu}"\n[components.b]\nfmu = "{fmu}"\n'
                           '[[connections]]\nfrom = "a.Float64_continuous_output"\nto = "b.Float64_continuous_input"\n'
                           '[[connections]]\nfrom = "b.Float64_continuous_output"\nto = "a.Float64_continuous_input"\n'
                           "delay = true\n")
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o")])
    assert done.returncode == 0, done.stderr
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["delayed_connections"] == delayed
    assert "report.html" in manifest["files"] and (tmp_path / "o" / "report.html").is_file()


@pytest.mark.parametrize("isolate", [[], ["--isolate", "all"]])
def test_an_error_the_fmu_logs_while_its_calls_return_ok_is_reported(tmp_path, fmus, isolate):
    """The FMI 1.0 Stair logs ``logError(comp, "Variable \\"counter\\" cannot be incremented for values >= 10.")``
    (its model.c) when its counter passes its maximum, and its fmiDoStep still returns fmiOK."""
    fmu = fmus[("Stair", "1")]
    path = write(tmp_path, f'[simulation]\nstop = 10.0\nstep = 1.0\n[components.m]\nfmu = "{fmu}"\n')
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots", *isolate])
    assert done.returncode == 0, done.stderr
    said = 'Variable "counter" cannot be incremented for values >= 10.'
    (line,) = [w for w in done.stderr.splitlines() if w.startswith("warning: component 'm'")]
    assert "logged 1 error message(s) while its calls returned OK" in line and line.endswith(said)
    errors = json.loads((tmp_path / "o" / "manifest.json").read_text())["fmu_logged_errors"]
    assert errors["m"]["count"] == 1 and errors["m"]["first"].endswith(said)


def test_the_manifest_of_an_ssp_run_names_each_fmu_inside_the_archive(tmp_path, fmus):
    fmu = fmus[("Dahlquist", "2")]
    path = alone(tmp_path, fmu)
    ssp = tmp_path / "alone.ssp"
    assert run_cli(["export-ssp", str(path), "--out", str(ssp)]).returncode == 0
    done = run_cli(["run", str(ssp), "--out", str(tmp_path / "o"), "--no-plots"])
    assert done.returncode == 0, done.stderr
    (comp,) = json.loads((tmp_path / "o" / "manifest.json").read_text())["components"].values()
    with zipfile.ZipFile(ssp) as z:
        (member,) = [n for n in z.namelist() if n.endswith(".fmu")]
    assert comp["path"] == f"{ssp}!/{member}"
    from orchestration.observers import file_sha256

    assert comp["sha256"] == file_sha256(fmu)  # the same bytes as the FMU exported


@pytest.mark.parametrize(("value", "ok"), [(3.0e38, True), (-1e300, False), (1e39, False)])
def test_a_float64_beyond_single_precision_stops_the_run_naming_the_connection(tmp_path, fmus, value, ok):
    fmu = fmus[("Feedthrough", "3")]
    path = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.a]\nfmu = "{fmu}"\n'
                           f'[components.b]\nfmu = "{fmu}"\n[[connections]]\nfrom = "a.Float64_continuous_output"\n'
                           'to = "b.Float32_continuous_input"\n'
                           f'[[events]]\ntime = 0.5\nvariable = "a.Float64_continuous_input"\nvalue = {value!r}\n')
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"])
    assert "Warning" not in done.stderr and "Traceback" not in done.stderr
    if ok:
        assert done.returncode == 0, done.stderr
        return
    assert done.returncode == 1, done.stderr
    (line,) = error_lines(done.stderr)
    assert (f"connection a.Float64_continuous_output -> b.Float32_continuous_input: value {value!r} is beyond "
            "the largest Float32") in line and "at t=0.5 s" in line
