"""Our FMUs and an exported SSP in other FMI tools: libcosim (libcosimpy), ecos (ecospy and the ecos CLI).

Each tool runs in its own process (``interop_runners/``), started with the environment
:func:`orchestration.preflight.preflight` returns for the FMUs, and writes a CSV that is compared
with the orchestrator's Jacobi run of the same scenario at the same step.

Why the results must agree, and the tolerance: libcosim's ``fixed_step_algorithm`` and ecos's
``fixed_step_algorithm`` are Jacobi masters with the orchestrator's semantics (read in their
sources: every simulator receives the outputs of the previous communication point, all step,
then all outputs are read; after ``exitInitializationMode`` the outputs are transferred to the
inputs before the first step). The same FMU code then computes the same numbers, except for
the communication times passed to ``doStep``: libcosim counts integer nanoseconds, ecos sums
``t += h``, the orchestrator uses ``t0 + k h``. They differ by a few ulp (ecos: up to ``k`` ulp),
which moves the time-dependent disturbances by ~1e-16..1e-13 and the states by less. Tolerance
``ATOL = 1e-12`` (m, rad, m/s, rad/s, N): three orders above that rounding, and many orders
below the effect of any difference in semantics, which the test measures as a control (the
Gauss-Seidel run of the same scenario, one step less delay, differs by more than 1e-5).
The ecos CLI writes its CSV with six decimals, so its tolerance is the rounding, 5e-7.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from orchestration import load_scenario, run
from orchestration.preflight import preflight
from orchestration.ssp import export_ssp

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("libatomic1", "libtbb12")]

RUNNERS = Path(__file__).resolve().parent / "interop_runners"
ATOL = 1e-12
H, STOP = 0.01, 5.0
SIGNALS = [f"plant.{s}" for s in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")] + \
    ["disturbance.force[3]", "disturbance.torque[1]", "disturbance.torque[2]", "disturbance.torque[3]"]

# S1's disturbances (DESIGN.md section 6) on the open-loop vehicle, rotors slightly unbalanced:
# heave 0.3 sin(0.5 t) N; torques J alpha with alpha = 0.5 sin(0.8 t), 0.5 cos(0.7 t), 0.5 sin(0.5 t)
SCENARIO = """
name = "open_loop_s1_disturbances"
[simulation]
stop = {stop}
step = {step}
algorithm = "jacobi"
[components.disturbance]
fmu = "{disturbance}"
[components.disturbance.start_values]
force3_sine_amplitude = 0.3
force3_sine_frequency = 0.5
torque1_sine_amplitude = 0.019
torque1_sine_frequency = 0.8
torque2_sine_amplitude = 0.023
torque2_sine_frequency = 0.7
torque2_sine_phase = 1.5707963267948966
torque3_sine_amplitude = 0.049
torque3_sine_frequency = 0.5
[components.plant]
fmu = "{plant}"
start_values = {{ "omega[1:4]" = [4.60, 4.58, 4.57, 4.59], hydro = true, parameter_set = "table1", m = 1.121 }}
[[connections]]
from = "disturbance.force[1:3]"
to = "plant.force[1:3]"
[[connections]]
from = "disturbance.torque[1:3]"
to = "plant.torque[1:3]"
"""


@pytest.fixture(scope="module")
def exported(fmu_path, tmp_path_factory: pytest.TempPathFactory):
    d = tmp_path_factory.mktemp("tools")
    toml = d / "open_loop.toml"
    toml.write_text(SCENARIO.format(stop=STOP, step=H, disturbance=fmu_path("Disturbance"), plant=fmu_path("UUVPlant")))
    sc = load_scenario(toml)
    ssp = export_ssp(sc, d / "open_loop.ssp")
    env = preflight(fmu_path("UUVPlant")).host_environment()
    return SimpleNamespace(sc=sc, ssp=ssp, env=env, dir=d)


@pytest.fixture(scope="module")
def ours(exported):
    return run(exported.sc, raise_on_fault=True)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="", autostrip=True)
    return {name: np.asarray(data[name]) for name in data.dtype.names}


def _compare(ours, theirs: dict[str, np.ndarray], names: list[str], atol: float) -> float:
    n = len(ours.time)
    np.testing.assert_allclose(theirs["time"][:n], ours.time, rtol=0, atol=1e-9)
    assert len(theirs["time"]) == n
    worst = 0.0
    for name in names:
        diff = np.max(np.abs(theirs[name] - ours[name]))
        worst = max(worst, diff)
        assert diff <= atol, f"{name}: max |difference| {diff:.3g} > {atol:g}"
    return worst


def test_control_a_one_step_change_of_semantics_is_far_above_the_tolerance(exported, ours):
    gs = run(load_scenario(exported.dir / "open_loop.toml", algorithm="gauss-seidel"), raise_on_fault=True)
    assert max(np.max(np.abs(gs[s] - ours[s])) for s in SIGNALS if s.startswith("plant.")) > 1e-5
    # and the trajectory is not trivial: the vehicle rolls and drifts
    assert np.ptp(ours["plant.phi"]) > 0.1 and np.ptp(ours["plant.z"]) > 0.05


def test_exported_ssp_runs_in_libcosim_like_our_jacobi_run(exported, ours):
    ssp, env, d = exported.ssp, exported.env, exported.dir
    out = d / "libcosim.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_libcosim.py"), str(ssp.path), repr(H), repr(STOP),
                          str(out), *SIGNALS], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    worst = _compare(ours, _read_csv(out), SIGNALS, ATOL)
    print(f"libcosim vs orchestrator (Jacobi, h={H}): max |difference| {worst:.3g}")


def test_exported_ssp_runs_in_ecospy_like_our_jacobi_run(exported, ours):
    ssp, env, d = exported.ssp, exported.env, exported.dir
    out = d / "ecos.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_ecos.py"), str(ssp.path), repr(H), repr(STOP),
                          ssp.parameter_set, str(out), *SIGNALS], capture_output=True, text=True, env=env,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    worst = _compare(ours, _read_csv(out), SIGNALS, ATOL)
    print(f"ecos vs orchestrator (Jacobi, h={H}): max |difference| {worst:.3g}")


def test_round_trip_export_then_import_gives_the_same_results(exported, ours):
    from orchestration.ssp_import import import_ssp

    back = run(import_ssp(exported.ssp.path), raise_on_fault=True)
    assert back.system.scenario.simulation == exported.sc.simulation
    assert list(back.signals) == list(ours.signals)
    # same FMUs, same start values (exact doubles through the XML), same master: identical numbers
    for name, values in ours.signals.items():
        np.testing.assert_array_equal(back[name], values, err_msg=name)


def test_osp_system_structure_runs_in_libcosim(exported, ours):
    from orchestration.osp import export_osp

    sc, env, d = exported.sc, exported.env, exported.dir
    xml = export_osp(sc, d / "osp", copy_fmus=True)
    out = d / "osp.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_libcosim.py"), str(xml), repr(H), repr(STOP),
                          str(out), *SIGNALS], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    _compare(ours, _read_csv(out), SIGNALS, ATOL)


def test_ecos_command_line_tool_needs_and_works_with_the_preflight_environment(exported, ours, tmp_path):
    """The ecos CLI is a C++ program: without the preflight's LD_PRELOAD the FMUs cannot run in it."""
    import ecospy

    sc, ssp, env = exported.sc, exported.ssp, exported.env
    # ecospy ships the (self-contained) executable without the execute bit: run a copy
    ecos = tmp_path / "bin" / "ecos"
    ecos.parent.mkdir()
    shutil.copy(Path(ecospy.__file__).parent / "binaries" / "ecos", ecos)
    ecos.chmod(0o755)
    (tmp_path / "run").mkdir()
    tmp_path = tmp_path / "run"
    env = {**env, "TMPDIR": str(tmp_path)}  # ecos unpacks the SSP and its FMUs there, and leaves them
    cmd = [str(ecos), "simulate", "--path", str(ssp.path), "--stopTime", repr(STOP), "--stepSize", repr(H),
           "--parameterSet", ssp.parameter_set, "--noParallel", "--logLevel", "warn"]
    pf = preflight(sc.components["plant"].fmu)
    bare_env = {k: v for k, v in env.items() if k not in pf.env}
    bare = subprocess.run(cmd, capture_output=True, text=True, env=bare_env, cwd=tmp_path, timeout=600)
    assert bare.returncode != 0
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert res.returncode == 0, res.stderr
    csv = next(tmp_path.glob("*.csv"))
    raw = _read_csv(csv)
    # columns "component::variable[TYPE]"; one row per communication point from t = 0, written before
    # each step, so the last point (the stop time) is not in the file
    n = len(raw["time"])
    assert n >= len(ours.time) - 1
    np.testing.assert_allclose(raw["time"], ours.time[:n], rtol=0, atol=1e-9)
    worst = 0.0
    for name in SIGNALS:
        comp, _, var = name.partition(".")
        diff = np.max(np.abs(raw[f"{comp}::{var}[REAL]"] - ours[name][:n]))
        worst = max(worst, diff)
        assert diff <= 5e-7 * (1 + 1e-9), f"{name}: max |difference| {diff:.3g} > 5e-7 (six-decimal CSV)"
    print(f"ecos CLI vs orchestrator: max |difference| {worst:.3g} (CSV with six decimals)")
