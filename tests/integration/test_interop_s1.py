"""S1 (DESIGN.md section 6) exported to SSP runs in libcosim (libcosimpy) and ecos (ecospy) like our Jacobi run.

The closed loop of the paper: plant, disturbance, reference, extended-state observer and MPC, 40 s at
h = 10 ms, every component at the base step (the MPC re-solves every Ts / h = 5 calls by itself, so
the loop does not depend on how a master schedules multi-rate components, which differs between
libcosim and us: see docs/interop.md). The scenario is exported once (``export_ssp``), run by each
tool in its own process with the preflight's environment, and compared with the orchestrator's Jacobi
run of the same scenario.

Tolerance and why: the masters have the same Jacobi semantics (docs/interop.md), so the same FMU code
computes the same numbers up to the rounding of the communication times (libcosim: integer ns;
ecos: ``t += h``), a few ulp, which the closed loop carries along without amplifying them beyond
~1e-10 over the run (measured: states <= 1e-13, rotor commands <= 6e-11 rad/s). Discrete events
must be identical: the number of OSQP iterations of every MPC solve is compared exactly (a change of
one iteration would move the command by the solver tolerance, ~1e-4). ATOL = 1e-9 (m, rad, m/s,
rad/s, m/s2) is far below any change of semantics: the Gauss-Seidel run of the same scenario
differs by more than 1e-3.

Initial point: the reference approaches the target smoothly from the start point (minimum-jerk,
``approach_duration``), so the MPC's first command, computed when the FMUs leave initialisation, is
the same whatever the master does during initialisation. With a step setpoint it is not: our FMUs
compute their outputs on ``exitInitializationMode``; libcosim and ecos transfer values in
initialisation mode (where the reference still shows its start values) and do not re-read the MPC
after setting its inputs before the first step, while our master does (docs/interop.md).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from orchestration import load_scenario, run
from orchestration.preflight import preflight
from orchestration.ssp import export_ssp

pytestmark = [pytest.mark.integration, pytest.mark.slow]

RUNNERS = Path(__file__).resolve().parent / "interop_runners"
ATOL = 1e-9
H, STOP = 0.01, 40.0
STATES = [f"plant.{s}" for s in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")]
SIGNALS = STATES + [f"controller.omega[{i}]" for i in range(1, 5)] + \
    [f"observer.dhat[{i}]" for i in range(1, 7)] + ["controller.iterations"]

S1 = """
name = "s1_setpoint"
description = "S1: from rest at the origin to (1, 2, -3) m under time-varying disturbances (DESIGN.md 6)"
[simulation]
stop = {stop}
step = {step}
algorithm = "jacobi"
[components.plant]
fmu = "{fmus[UUVPlant]}"
[components.disturbance]
fmu = "{fmus[Disturbance]}"
[components.disturbance.start_values]
# heave 0.3 sin(0.5 t) N; torques J alpha, alpha = 0.5 sin(0.8 t), 0.5 cos(0.7 t), 0.5 sin(0.5 t) rad/s2
force3_sine_amplitude = 0.3
force3_sine_frequency = 0.5
torque1_sine_amplitude = 0.019
torque1_sine_frequency = 0.8
torque2_sine_amplitude = 0.023
torque2_sine_frequency = 0.7
torque2_sine_phase = 1.5707963267948966
torque3_sine_amplitude = 0.049
torque3_sine_frequency = 0.5
[components.reference]
fmu = "{fmus[Reference]}"
start_values = {{ kind = "setpoint", "target[1:3]" = [1.0, 2.0, -3.0], approach_duration = 8.0 }}
[components.observer]
fmu = "{fmus[Observer]}"
start_values = {{ channels = 4 }}
[components.controller]
fmu = "{fmus[MPC]}"
[[connections]]
from = ["plant.x", "plant.y", "plant.z", "plant.phi", "plant.theta", "plant.psi"]
to = ["observer.x", "observer.y", "observer.z", "observer.phi", "observer.theta", "observer.psi"]
[[connections]]
from = "plant.omega_applied[1:4]"
to = "observer.omega[1:4]"
[[connections]]
from = "disturbance.force[1:3]"
to = "plant.force[1:3]"
[[connections]]
from = "disturbance.torque[1:3]"
to = "plant.torque[1:3]"
[[connections]]
from = ["observer.xhat[1:12]", "observer.dhat[1:6]"]
to = ["controller.xhat[1:12]", "controller.dhat[1:6]"]
[[connections]]
from = ["reference.pos[1:4]", "reference.vel[1:4]", "reference.acc[1:4]"]
to = ["controller.ref_pos[1:4]", "controller.ref_vel[1:4]", "controller.ref_acc[1:4]"]
[[connections]]
from = "controller.omega[1:4]"
to = "plant.omega[1:4]"
[variants.baseline]
description = "observer without disturbance states"
start_values = {{ observer = {{ extended = false }} }}
"""


@pytest.fixture(scope="module")
def s1(fmu_path, tmp_path_factory: pytest.TempPathFactory):
    d = tmp_path_factory.mktemp("s1")
    names = ("UUVPlant", "Disturbance", "Reference", "Observer", "MPC")
    toml = d / "s1_setpoint.toml"
    toml.write_text(S1.format(stop=STOP, step=H, fmus={n: fmu_path(n) for n in names}))
    sc = load_scenario(toml)
    ssp = export_ssp(sc, d / "s1.ssp")
    env = preflight(fmu_path("MPC")).host_environment()
    ours = run(sc, raise_on_fault=True)
    return SimpleNamespace(toml=toml, sc=sc, ssp=ssp, env=env, dir=d, ours=ours)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    return {name: np.asarray(data[name]) for name in data.dtype.names}


def _check(ours, theirs: dict[str, np.ndarray], tool: str) -> None:
    assert len(theirs["time"]) == len(ours.time)
    np.testing.assert_allclose(theirs["time"], ours.time, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(theirs["controller.iterations"], ours["controller.iterations"])
    worst = {name: float(np.max(np.abs(theirs[name] - ours[name]))) for name in SIGNALS}
    print(f"{tool} vs orchestrator, S1 Jacobi h={H}: max |difference| states {max(worst[s] for s in STATES):.2g}, "
          f"all {max(worst.values()):.2g}")
    bad = {k: v for k, v in worst.items() if v > ATOL}
    assert not bad, f"{tool}: differences above {ATOL:g}: {bad}"


def test_s1_is_a_real_closed_loop_and_semantics_matter(s1):
    ours = s1.ours
    error = np.hypot(np.hypot(ours["plant.x"] - 1.0, ours["plant.y"] - 2.0), ours["plant.z"] + 3.0)
    assert error[0] > 3.7 and error[-1] < 0.1  # it reaches the target
    assert np.max(np.abs(ours["observer.dhat[3]"])) > 0.1  # the heave disturbance is estimated
    gs = run(load_scenario(s1.toml, algorithm="gauss-seidel"), raise_on_fault=True)
    assert max(np.max(np.abs(gs[s] - ours[s])) for s in STATES) > 1e-3


def test_s1_ssp_runs_in_libcosim_like_our_jacobi_run(s1):
    out = s1.dir / "libcosim.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_libcosim.py"), str(s1.ssp.path), repr(H), repr(STOP),
                          str(out), *SIGNALS], capture_output=True, text=True, env=s1.env, timeout=900)
    assert res.returncode == 0, res.stderr
    _check(s1.ours, _read_csv(out), "libcosim")


def test_s1_ssp_runs_in_ecos_like_our_jacobi_run(s1):
    out = s1.dir / "ecos.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_ecos.py"), str(s1.ssp.path), repr(H), repr(STOP),
                          s1.ssp.parameter_set, str(out), *SIGNALS], capture_output=True, text=True, env=s1.env,
                         timeout=900)
    assert res.returncode == 0, res.stderr
    _check(s1.ours, _read_csv(out), "ecos")


def test_s1_baseline_variant_exported_runs_in_libcosim(s1):
    """The variant (observer without disturbance states) is applied before export: libcosim runs the baseline."""
    sc = load_scenario(s1.toml, "baseline", stop=10.0)
    ssp = export_ssp(sc, s1.dir / "s1_baseline.ssp")
    ours = run(sc, raise_on_fault=True)
    # the variant matters: without disturbance states the estimate of the heave disturbance stays zero
    assert np.max(np.abs(ours["observer.dhat[3]"])) == 0.0
    assert np.max(np.abs(ours["plant.z"] - s1.ours["plant.z"][:len(ours.time)])) > 1e-3
    out = s1.dir / "libcosim_baseline.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_libcosim.py"), str(ssp.path), repr(H), "10.0",
                          str(out), *SIGNALS], capture_output=True, text=True, env=s1.env, timeout=900)
    assert res.returncode == 0, res.stderr
    _check(ours, _read_csv(out), "libcosim (baseline)")
