"""FMI 1.0 and 3.0 co-simulation FMUs (small C models compiled here) run by the master through fmpy.

``orch_fmus/c/cgain{1,3}.c``: ``y = k u`` (direct feedthrough) and ``x(t+h) = x(t) + h u(t)``;
``doStep`` returns error after ``fail_time``, after logging a message. They are mixed with
FMI 2.0 pythonfmu FMUs in one system.
"""

from __future__ import annotations

from pathlib import Path

import c_fmus
import numpy as np
import pytest

import orchestration
from orchestration.errors import FMUCallError
from orchestration.slave import live_instances

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("gcc", "libc6-dev")]

HERE = Path(__file__).parent / "orch_fmus"


def build_c_fmu(version: str, identifier: str, out: Path) -> Path:
    """Compile orch_fmus/c/cgain<version>.c (plus stubs for the rest of the API) into an FMU."""
    src = HERE / "c" / f"cgain{version}.c"
    return c_fmus.build_c_fmu(out, identifier, version, src, src.with_suffix(".xml").read_text())


@pytest.fixture(scope="session")
def fmi_fmus(tmp_path_factory, pythonfmu_fmu) -> dict[str, Path]:
    out = tmp_path_factory.getbasetemp() / "orch_fmus"
    out.mkdir(exist_ok=True)
    paths = {"CGain3": build_c_fmu("3", "CGain3", out), "CGain1": build_c_fmu("1", "CGain1", out)}
    for model, script in (("OrchSource", "orch_source.py"), ("OrchGain", "orch_gain.py")):
        paths[model] = pythonfmu_fmu(HERE / script)
    return paths


def scenario(tmp_path: Path, fmus: dict[str, Path], cgain: str, algorithm: str, fail_time: float = 1e300) -> Path:
    text = f"""
[simulation]
stop = 1.0
step = 0.1
algorithm = "{algorithm}"
[components.g]
fmu = "{fmus['OrchGain']}"
start_values = {{ k = 3.0 }}
[components.c]
fmu = "{fmus[cgain]}"
start_values = {{ k = 2.0, fail_time = {fail_time} }}
[components.src]
fmu = "{fmus['OrchSource']}"
start_values = {{ amp = 1.0, w = 2.0, slope = 0.5 }}
[[connections]]
from = "src.y"
to = "c.u"
[[connections]]
from = "c.y"
to = "g.u"
"""
    p = tmp_path / "mixed.toml"
    p.write_text(text)
    return p


def f(t):
    return np.sin(2.0 * t) + 0.5 * t


@pytest.mark.parametrize("cgain", ["CGain3", "CGain1"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_fmi1_and_fmi3_fmus_in_a_mixed_chain(tmp_path, fmi_fmus, cgain, algorithm):
    sc = orchestration.load_scenario(scenario(tmp_path, fmi_fmus, cgain, algorithm))
    system = orchestration.build_system(sc, emit_warnings=False)
    assert system.instances["c"].interface.fmi_version == ("3.0" if cgain == "CGain3" else "1.0")
    result = orchestration.run(system)
    assert result.ok, result.fault
    assert system.order == ["src", "c", "g"]
    t = result.time
    k = np.arange(t.size)
    lag = 0 if algorithm == "gauss-seidel" else 1
    u = f(t[np.maximum(k - lag, 0)])  # what c received when it stepped to t_k
    np.testing.assert_allclose(result["c.y"], 2.0 * u, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(result["g.y"], 6.0 * f(t[np.maximum(k - 2 * lag, 0)]), rtol=1e-14, atol=1e-14)
    # x_k = sum_{j<k} h u_j, u_j the input held over [t_j, t_{j+1}]: the source's value at
    # t_{j+1} under Gauss-Seidel (it stepped first), at t_j under Jacobi
    held = f(t[1:]) if lag == 0 else f(t[:-1])
    np.testing.assert_allclose(result["c.x"], np.concatenate([[0.0], np.cumsum(0.1 * held)]), rtol=1e-13,
                               atol=1e-14)


@pytest.mark.parametrize(("cgain", "call"), [("CGain3", "fmi3DoStep"), ("CGain1", "fmi1DoStep")])
def test_fmi1_and_fmi3_failure_is_reported_with_log_and_cleaned_up(tmp_path, fmi_fmus, cgain, call):
    out = tmp_path / "out"
    result = orchestration.run(orchestration.load_scenario(scenario(tmp_path, fmi_fmus, cgain, "gauss-seidel",
                                                                    fail_time=0.35)), out)
    assert result.status == "fault"
    err = result.fault
    assert isinstance(err, FMUCallError) and err.component == "c" and err.call.startswith(call)
    assert err.status == 3 and err.time == pytest.approx(0.3, abs=1e-12)
    # the FMU's own message, formatted (FMI 1.0 passes printf arguments through the logger)
    assert f"{cgain.lower()}: injected failure at t=0.4" in str(err)
    assert live_instances() == []
    rows = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], [0.0, 0.1, 0.2, 0.3], rtol=0, atol=1e-15)
