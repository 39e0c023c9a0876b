"""The orchestrator with real FMUs (small pythonfmu slaves built once per session) through fmpy.

FMUs (sources in ``orch_fmus/``): OrchGain ``y = k u`` (feedthrough, dependencies not
declared), OrchIntegrator ``x <- a x + b h u`` (no feedthrough, declared), OrchSource
``y = amp sin(w t) + slope t``, OrchFaulty (fails at ``fail_time`` in a chosen way).
"""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import orchestration
from orchestration.cli import main as cli_main
from orchestration.errors import FMUCallError, NonFiniteOutputError, ScenarioError
from orchestration.slave import live_instances

pytestmark = pytest.mark.integration

SOURCES = Path(__file__).parent / "orch_fmus"
MODELS = {"OrchGain": "orch_gain.py", "OrchIntegrator": "orch_integrator.py", "OrchSource": "orch_source.py",
          "OrchFaulty": "orch_faulty.py", "OrchTyped": "orch_typed.py"}


@pytest.fixture(scope="session")
def orch_fmus(pythonfmu_fmu) -> dict[str, Path]:
    """The test FMUs, built once per session (conftest's ``pythonfmu_fmu``): name -> path."""
    return {model: pythonfmu_fmu(SOURCES / script) for model, script in MODELS.items()}


def write_scenario(path: Path, fmus: dict[str, Path], body: str, *, stop=1.0, step=0.1, algorithm="gauss-seidel",
                   extra_sim="") -> Path:
    text = f'[simulation]\nstop = {stop}\nstep = {step}\nalgorithm = "{algorithm}"\n{extra_sim}\n'
    for name, p in fmus.items():
        body = body.replace("{" + name + "}", str(p))
    path.write_text(text + body)
    return path


CHAIN = """
[components.g2]
fmu = "{OrchGain}"
start_values = { k = 3.0 }
[components.g1]
fmu = "{OrchGain}"
start_values = { k = -2.0 }
[components.src]
fmu = "{OrchSource}"
start_values = { amp = 1.5, w = 2.0, slope = 0.25 }
[[connections]]
from = "src.y"
to = "g1.u"
[[connections]]
from = "g1.y"
to = "g2.u"
"""

LOOP = """
[components.gain]
fmu = "{OrchGain}"
start_values = { k = 2.0 }
[components.integ]
fmu = "{OrchIntegrator}"
start_values = { x0 = 1.0, a = 1.0, b = -1.0 }
[[connections]]
from = "integ.x"
to = "gain.u"
[[connections]]
from = "gain.y"
to = "integ.u"
"""


def source(t):
    return 1.5 * np.sin(2.0 * t) + 0.25 * t


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_feedthrough_chain_delay(tmp_path, orch_fmus, algorithm):
    sc = orchestration.load_scenario(write_scenario(tmp_path / "chain.toml", orch_fmus, CHAIN, stop=2.0,
                                                    algorithm=algorithm))
    result = orchestration.run(sc)
    assert result.ok, result.fault
    assert result.system.order == ["src", "g1", "g2"]
    t = result.time
    np.testing.assert_allclose(result["src.y"], source(t), rtol=0, atol=1e-13)
    k = np.arange(t.size)
    lag = 0 if algorithm == "gauss-seidel" else 1
    # zero delay under Gauss-Seidel; exactly one base step per link under Jacobi
    f1 = source(t[np.maximum(k - lag, 0)])
    f2 = source(t[np.maximum(k - 2 * lag, 0)])
    np.testing.assert_allclose(result["g1.y"], -2.0 * f1, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(result["g2.y"], -6.0 * f2, rtol=1e-14, atol=1e-14)
    if lag:
        # and it is not zero delay: the lagged and unlagged signals differ
        assert np.max(np.abs(result["g2.y"] + 6.0 * source(t))) > 0.1


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_closed_loop_equals_analytic_discrete_solution(tmp_path, orch_fmus, algorithm):
    # integ: x_{k+1} = x_k - h u_k, gain: u = K x, K = 2, h = 0.1  ->  hK = 0.2
    sc = orchestration.load_scenario(write_scenario(tmp_path / "loop.toml", orch_fmus, LOOP, stop=3.0,
                                                    algorithm=algorithm))
    result = orchestration.run(sc)
    assert result.ok, result.fault
    assert result.system.order == ["integ", "gain"]
    k = np.arange(31)
    hk = 0.1 * 2.0
    if algorithm == "gauss-seidel":
        # x_{k+1} = (1 - hK) x_k  ->  x_k = (1 - hK)^k
        exact = (1.0 - hk) ** k
    else:
        # Jacobi: x_{k+1} = x_k - hK x_{k-1}, x_1 = (1 - hK) x_0 (inputs consistent at t0);
        # roots of r^2 - r + hK = 0, x_k = A r1^k + B r2^k with x_0 = 1, x_1 = 1 - hK
        r1, r2 = (1 + np.sqrt(1 - 4 * hk)) / 2, (1 - np.sqrt(1 - 4 * hk)) / 2
        a = ((1 - hk) - r2) / (r1 - r2)
        exact = a * r1 ** k + (1 - a) * r2 ** k
    np.testing.assert_allclose(result["integ.x"], exact, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["gain.y"], 2.0 * result["integ.x"] if algorithm == "gauss-seidel"
                               else 2.0 * exact[np.maximum(k - 1, 0)], rtol=0, atol=1e-12)


def test_multirate_with_real_fmus(tmp_path, orch_fmus):
    body = LOOP.replace('fmu = "{OrchIntegrator}"', 'fmu = "{OrchIntegrator}"\nstep_multiple = 4')
    sc = orchestration.load_scenario(write_scenario(tmp_path / "mr.toml", orch_fmus, body, stop=1.0))
    result = orchestration.run(sc)
    assert result.ok, result.fault
    steps = result["integ.steps"]
    # steps at k = 0, 4, 8 (of 10 base steps); last one shortened to 2 base steps
    np.testing.assert_array_equal(steps, [0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3])
    np.testing.assert_allclose(result["integ.last_h"][[1, 5, 9]], [0.4, 0.4, 0.2], rtol=1e-14)
    # x held between steps: x_{j+1} = x_j (1 - hK m) with the macro step m h
    x = result["integ.x"]
    np.testing.assert_allclose(x[[1, 5, 9]], [0.2, 0.2 ** 2, 0.2 ** 2 * 0.6], rtol=1e-13)


def test_integer_and_boolean_connections(tmp_path, orch_fmus):
    # a.count (Integer) -> b.n_in, a.odd (Boolean) -> b.b_in; both without feedthrough
    body = """
[components.a]
fmu = "{OrchTyped}"
[components.b]
fmu = "{OrchTyped}"
[[connections]]
from = ["a.count", "a.odd"]
to = ["b.n_in", "b.b_in"]
[recording]
signals = ["a.count", "a.odd", "b.n_out", "b.b_out"]
"""
    p = write_scenario(tmp_path / "typed.toml", orch_fmus, body, stop=0.6)
    with pytest.warns(orchestration.ScenarioWarning, match="component 'a': inputs left unconnected"):
        sc = orchestration.load_scenario(p)
        result = orchestration.run(sc)
    assert result.ok, result.fault
    count = np.arange(7.0)
    np.testing.assert_array_equal(result["a.count"], count)
    np.testing.assert_array_equal(result["a.odd"], count % 2)
    # Gauss-Seidel order a, b: b steps with a's values at t_{k+1}
    np.testing.assert_array_equal(result["b.n_out"][1:], count[1:] + 1)
    np.testing.assert_array_equal(result["b.b_out"][1:], 1 - count[1:] % 2)


def test_results_written_csv_units_manifest_metrics_plot(tmp_path, orch_fmus):
    body = CHAIN + """
[recording]
signals = ["src.*", "g2.y"]
[[metrics]]
name = "final_g2"
kind = "final"
expr = "g2.y"
[[metrics]]
name = "rms_src_late"
kind = "rms"
expr = "src.y - 0.25 * t"
window = [1.0, 2.0]
[[plots]]
file = "chain.png"
signals = ["src.y", "g1.y"]
"""
    p = write_scenario(tmp_path / "res.toml", orch_fmus, body, stop=2.0, extra_sim="seed = 42")
    out = tmp_path / "out"
    result = orchestration.run(orchestration.load_scenario(p), out)
    assert result.ok
    with open(out / "signals.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "src.y", "g2.y", "g1.y"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (21, 4)
    np.testing.assert_array_equal(data[:, 1], result["src.y"])  # %.17g round-trips exactly
    units = json.loads((out / "signals.units.json").read_text())
    assert units["time"] == "s" and set(units) == {"time", "src.y", "g2.y", "g1.y"}
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    t = result.time
    assert metrics["final_g2"]["value"] == pytest.approx(-6 * source(2.0), rel=1e-13)
    late = t >= 1.0 - 1e-9
    assert metrics["rms_src_late"]["value"] == pytest.approx(np.sqrt(np.mean((1.5 * np.sin(2 * t[late])) ** 2)),
                                                             rel=1e-12)
    manifest = json.loads((out / "manifest.json").read_text())
    fmu = orch_fmus["OrchGain"]
    from fmpy import read_model_description
    assert manifest["components"]["g1"]["sha256"] == hashlib.sha256(fmu.read_bytes()).hexdigest()
    assert manifest["components"]["g1"]["guid"] == read_model_description(str(fmu)).guid
    assert manifest["simulation"]["seed"] == 42 and manifest["status"] == "ok"
    assert manifest["packages"]["fmpy"] and manifest["wall_time_s"] > 0
    png = (out / "chain.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_substituted_component_with_mismatched_interface_is_refused_before_run(tmp_path, orch_fmus):
    p = write_scenario(tmp_path / "sub.toml", orch_fmus, LOOP)
    out = tmp_path / "never"
    # OrchSource has no input 'u': the connection integ.x -> gain.u cannot be made
    with pytest.raises(ScenarioError) as info:
        sc = orchestration.load_scenario(p, replace={"gain": orch_fmus["OrchSource"]})
        orchestration.run(sc, out)
    e = info.value
    assert e.component == "gain" and e.variable == "u" and "OrchSource" in str(e)
    assert not out.exists() and live_instances() == []
    # the CLI refuses it too, with exit status 2
    assert cli_main(["run", str(p), "--replace", f"gain={orch_fmus['OrchSource']}", "--out", str(out)]) == 2
    assert not out.exists()


def test_substituted_component_with_matching_interface_runs(tmp_path, orch_fmus):
    # OrchFaulty (mode 0) has input u and output y: y = number of steps, independent of u
    p = write_scenario(tmp_path / "sub.toml", orch_fmus, LOOP)
    result = orchestration.run(orchestration.load_scenario(p, replace={"gain": orch_fmus["OrchFaulty"]}))
    assert result.ok
    np.testing.assert_array_equal(result["gain.y"], np.arange(11.0))
    assert result.manifest["components"]["gain"]["replaced_from"].endswith("OrchGain.fmu")


FAULTY = """
[components.src]
fmu = "{OrchSource}"
[components.bad]
fmu = "{OrchFaulty}"
start_values = { fail_time = 0.35, mode = MODE }
[components.integ]
fmu = "{OrchIntegrator}"
[[connections]]
from = "src.y"
to = "bad.u"
[[connections]]
from = "bad.y"
to = "integ.u"
"""


@pytest.mark.parametrize(("mode", "error", "call"), [
    (1, FMUCallError, "fmi2DoStep"),        # do_step returns False -> fmi2Discard
    (2, FMUCallError, "fmi2DoStep"),        # raises -> fmi2Fatal
    (3, NonFiniteOutputError, "fmi2Get"),   # NaN output
    (4, NonFiniteOutputError, "fmi2Get"),   # +Inf output
])
def test_injected_failure_leaves_csv_up_to_it_and_no_live_instance(tmp_path, orch_fmus, mode, error, call):
    p = write_scenario(tmp_path / "fault.toml", orch_fmus, FAULTY.replace("MODE", str(mode)))
    out = tmp_path / "out"
    result = orchestration.run(orchestration.load_scenario(p), out)
    assert result.status == "fault"
    f = result.fault
    assert isinstance(f, error) and f.component == "bad" and f.call.startswith(call)
    text = str(f)
    assert "component 'bad'" in text and call in text
    if mode in (1, 2):
        # the step from t = 0.3 failed; the FMU's own log is quoted
        assert f.time == pytest.approx(0.3, abs=1e-12) and "t=0.3 s" in text
        assert "injected failure mode" in text
    else:
        # the bad value was read after the step ending at 0.4
        assert f.time == pytest.approx(0.4, abs=1e-12) and "bad.y" not in text and "'y'" not in text
        assert "of y" in text
    assert live_instances() == []
    rows = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    # every communication point before the failed step: t = 0, 0.1, 0.2, 0.3
    np.testing.assert_allclose(rows[:, 0], [0.0, 0.1, 0.2, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rows[:, header.index("bad.n")], [0, 1, 2, 3])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "fault" and manifest["simulation"]["steps_done"] == 3
    assert "component 'bad'" in manifest["fault"]


def test_cli_fault_exit_status_and_inspect_validate(tmp_path, orch_fmus, capsys):
    p = write_scenario(tmp_path / "fault.toml", orch_fmus, FAULTY.replace("MODE", "1"))
    assert cli_main(["run", str(p), "--out", str(tmp_path / "o"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "component 'bad'" in err and "fmi2DoStep" in err and "injected failure" in err
    ok = write_scenario(tmp_path / "ok.toml", orch_fmus, LOOP)
    assert cli_main(["run", str(ok), "--out", str(tmp_path / "o2"), "--step", "0.05", "--algorithm", "jacobi",
                     "--set", "gain.k=1.0", "--stop", "0.5"]) == 0
    manifest = json.loads((tmp_path / "o2" / "manifest.json").read_text())
    assert manifest["simulation"]["step"] == 0.05 and manifest["simulation"]["n_steps"] == 10
    assert manifest["simulation"]["algorithm"] == "jacobi"
    assert manifest["components"]["gain"]["start_values"]["k"] == 1.0
    capsys.readouterr()
    assert cli_main(["inspect", str(orch_fmus["OrchIntegrator"])]) == 0
    table = capsys.readouterr().out
    assert "x0" in table and "parameter" in table and "last_h" in table
    assert cli_main(["validate", str(ok)]) == 0
    assert "Gauss-Seidel order: integ -> gain" in capsys.readouterr().out
    bad = write_scenario(tmp_path / "bad.toml", orch_fmus, LOOP.replace('to = "gain.u"', 'to = "gain.uu"'))
    assert cli_main(["validate", str(bad)]) == 2
    assert "did you mean 'u'" in capsys.readouterr().err
