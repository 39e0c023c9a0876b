"""FMUs written to DESIGN.md section 5 alone replace ours in S1, S2 and S3 and the runs complete.

``contract_fmus/`` holds a plant, an observer and a controller written here from the contract (the
section 5 ports, nothing of ``components/``, none of our diagnostics). Each replaces ours, one at a
time, in the shipped S1, S2 and S3 files: the connections (which name only contract ports) resolve
unchanged, what the scenario records, plots or measures of our diagnostics (``plant.omega_applied``,
``controller.status`` ...) is left out with one warning, and the run reaches its stop time (2 s of
each, to keep the test short). One of the nine goes through ``uuv-cosim run --replace``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli

from orchestration import load_scenario, run

pytestmark = pytest.mark.integration

HERE = Path(__file__).resolve().parent
SOURCES = {"plant": "contract_plant.py", "observer": "contract_observer.py", "controller": "contract_controller.py"}
STOP = 2.0


@pytest.fixture(scope="module")
def contract_fmus(pythonfmu_fmu) -> dict[str, Path]:
    paths = {comp: pythonfmu_fmu(HERE / "contract_fmus" / script) for comp, script in SOURCES.items()}
    for comp, path in paths.items():
        assert path.name == "Contract" + comp.capitalize() + ".fmu"
    return paths


@pytest.mark.parametrize("stem", ["s1_setpoint", "s2_helix", "s3_setpoint_current"])
@pytest.mark.parametrize("component", list(SOURCES))
def test_a_contract_only_fmu_replaces_ours(contract_fmus, scenario_folder: Path, stem: str, component: str) -> None:
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        sc = load_scenario(scenario_folder / f"{stem}.toml", replace={component: contract_fmus[component]}, stop=STOP)
        result = run(sc)
    assert result.ok and result.steps_done == result.n_steps == round(STOP / sc.simulation.step), result.fault
    assert sc.components[component].replaced_from is not None
    texts = [str(w.message) for w in rec]
    left_out = [t for t in texts if "left out because the substitute" in t]
    if component == "plant":
        assert len(left_out) == 1 and "omega_applied" in left_out[0] and "control_effort" in left_out[0]
        assert "control_effort" not in result.metrics
    elif component == "controller":
        assert len(left_out) == 1 and "controller.solve_time" in left_out[0]
    else:
        assert left_out == []  # the observer's outputs are all contract ports
    # the loop is closed: the vehicle moves towards its reference
    z = result["plant.z"]
    assert np.all(np.isfinite(z)) and abs(z[-1] - z[0]) > 1e-3


def test_the_command_line_replace(contract_fmus, scenario_folder: Path, tmp_path: Path) -> None:
    done = run_cli(["run", str(scenario_folder / "s1_setpoint.toml"), "--replace", f"plant={contract_fmus['plant']}",
                    "--stop", repr(STOP), "--out", str(tmp_path / "out"), "--no-progress"], cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "s1_setpoint: ok" in done.stdout and "left out because the substitute of plant" in done.stderr
