"""S1 (scenarios/s1_setpoint.toml) exported to SSP runs in libcosim (libcosimpy) and ecos (ecospy) like our Jacobi run.

The closed loop of the paper: plant, disturbance, reference, extended-state observer (4 channels) and
MPC, 40 s at h = 10 ms, with the change :func:`load_s1` makes: Jacobi, the algorithm of libcosim and
ecos (every component steps at the base step, as in the file: the MPC re-solves every Ts / h = 5 calls
by itself, so the loop does not depend on how a master schedules multi-rate components, which differs
between libcosim and us: see docs/interop.md). The scenario is exported once
(``export_ssp``), run by each tool in its own process with the preflight's environment, and
compared with the orchestrator's Jacobi run of the same scenario.

Tolerance and why: the masters have the same Jacobi semantics (docs/interop.md), so the same FMU code
computes the same numbers up to the rounding of the communication times (libcosim: integer ns;
ecos: ``t += h``), a few ulp, which the closed loop carries along without amplifying them beyond
~1e-10 over the run (measured with the step setpoint: states <= 5.1e-13, every signal <= 2.3e-10). Discrete events
must be identical: the number of OSQP iterations of every MPC solve is compared exactly (a change of
one iteration would move the command by the solver tolerance, ~1e-4). ATOL = 1e-9 (m, rad, m/s,
rad/s, m/s2) is far below any change of semantics: the Gauss-Seidel run of the same scenario
differs by more than 1e-3.

Initial point: the file's step setpoint. libcosim and ecos transfer values in initialisation mode and
do not re-read the MPC after setting its inputs before the first step; the Reference, UUVPlant and
Disturbance FMUs therefore provide their outputs in initialisation mode (computed from the parameters
set so far), so the MPC's first command is the same in every master.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import write_scenarios

from orchestration import Scenario, load_scenario, run
from orchestration.preflight import preflight
from orchestration.ssp import export_ssp

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.system_packages("libatomic1", "libtbb12")]

RUNNERS = Path(__file__).resolve().parent / "interop_runners"
ATOL = 1e-9
H, STOP = 0.01, 40.0
STATES = [f"plant.{s}" for s in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")]
SIGNALS = STATES + [f"controller.omega[{i}]" for i in range(1, 5)] + \
    [f"observer.dhat[{i}]" for i in range(1, 7)] + ["controller.iterations"]


def load_s1(build_dir: Path, tmp: Path, variant: str | None = None, **overrides) -> Scenario:
    """``scenarios/s1_setpoint.toml`` with its FMUs taken from ``build_dir``, for a comparison at the same step.

    The one change to the file's scenario, needed to compare with libcosim and ecos: Jacobi (their
    algorithm) instead of Gauss-Seidel. The controller steps at every base step as in the file (it
    re-solves every Ts / h = 5 calls itself), which the assignment below keeps true if the file changes.
    """
    path = write_scenarios(tmp, build_dir, "s1_setpoint.toml") / "s1_setpoint.toml"
    set_values = dict(overrides.pop("set_values", {}))
    sc = load_scenario(path, variant, algorithm="jacobi", set_values=set_values, **overrides)
    sc.components["controller"].step_multiple = 1
    return sc


@pytest.fixture(scope="module")
def s1(fmu_paths, fmu_build_dir, tmp_path_factory: pytest.TempPathFactory):
    d = tmp_path_factory.mktemp("s1")
    sc = load_s1(fmu_build_dir, d)
    assert sc.simulation.stop == STOP and sc.simulation.step == H
    ssp = export_ssp(sc, d / "s1.ssp")
    env = preflight(fmu_paths["MPC"]).host_environment()
    ours = run(sc, raise_on_fault=True)
    return SimpleNamespace(build=fmu_build_dir, sc=sc, ssp=ssp, env=env, dir=d, ours=ours)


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
    gs_scenario = load_s1(s1.build, s1.dir / "gs")
    gs_scenario.simulation.algorithm = "gauss-seidel"
    gs = run(gs_scenario, raise_on_fault=True)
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
    sc = load_s1(s1.build, s1.dir / "baseline", "baseline", stop=10.0)
    sc.metrics = []  # their windows lie beyond the shortened run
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


def test_s1_as_written_round_trips_through_ssp(s1):
    """The file's S1 unchanged (its algorithm, schedule, seed, metrics): export, import, identical results."""
    from orchestration.ssp_import import import_ssp

    path = write_scenarios(s1.dir / "as_written", s1.build, "s1_setpoint.toml") / "s1_setpoint.toml"
    original = load_scenario(path)
    ssp = export_ssp(original, s1.dir / "as_written" / "s1.ssp")
    imported = import_ssp(ssp.path)
    # delay = true on S1's controller -> observer connection comes back as simulation.delay_inputs
    assert replace(imported.simulation, delay_inputs=[]) == original.simulation
    assert imported.simulation.delay_inputs == [f"observer.omega[{i}]" for i in range(1, 5)]
    assert {n: c.step_multiple for n, c in imported.components.items()} == \
        {n: c.step_multiple for n, c in original.components.items()}
    a, b = run(original, raise_on_fault=True), run(imported, raise_on_fault=True)
    assert list(a.signals) == list(b.signals) and a.metrics.keys() == b.metrics.keys()
    for name, values in a.signals.items():
        if name.endswith(("solve_time", "wall_time")):  # measured wall-clock time, not simulated
            continue
        np.testing.assert_array_equal(b[name], values, err_msg=name)
    assert a.metrics == b.metrics
