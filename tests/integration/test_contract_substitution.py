"""Substitution by FMUs that others wrote (issue 11): contract-only FMUs replace ours in S1, S2 and S3.

The three FMUs ``contract_fmus/independent_*.py`` (with their port helper ``contract_ports.py``) were written
from DESIGN.md section 5 (and the physics of sections 1-4) alone, without the project's ``components/`` or
``fmus/``, with the contract's diagnostics (test_contract_substitutes.py uses smaller ones without them):
``IndependentPlant`` (exactly the UUVPlant ports, table1 parameters, optional hydrodynamics, RK4 sub-steps),
``IndependentObserver`` (a six-channel linear ESO about hover, triple pole per chain) and
``IndependentController`` (a cascaded PD with dhat compensation). Each
replaces ours, one at a time, in the shipped scenario files through the command line, as a user would::

    uuv-cosim run s1_setpoint.toml --replace plant=IndependentPlant.fmu --out ...

A replaced component's start values are dropped (they belong to the old FMU); where S3's physics needs
them, the substitute plant gets its own ``hydro`` and ``current`` through ``--set``. What is asserted:

- every run completes (exit 0, status ok, every step recorded, the manifest names the substitute); what
  the substitute plant lacks (our plant's diagnostic ``omega_applied``) is left out with one warning;
- plant: the trajectory equals the one with our plant (same scenario, first 10 s, S1 and S3 with
  hydrodynamics): two independent implementations of DESIGN.md section 2; the substitute holds the S1
  setpoint under our ESO + MPC within the suite's S1 bound (last-10 s RMS <= 5 cm);
- observer: its disturbance estimates match the linear ESO's steady-state response to S1's applied
  sines, and it holds S1 (<= 5 cm) and S2 (whole-run RMS <= 10 cm) with our MPC;
- controller: without compensation its S1 error is the linear closed loop's response to the applied
  sines (an analytic value); with compensation it holds S1 (<= 5 cm, at most half of that) and S2.

The runs are shortened with ``--stop`` where the claim needs no full run (the metric windows beyond the
stop time are then NaN, with a warning), and two run at a time.
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from helpers import STATE, read_signals, write_scenarios

pytestmark = pytest.mark.integration

SOURCES = Path(__file__).parent / "contract_fmus"
MODELS = {"plant": "IndependentPlant", "observer": "IndependentObserver", "controller": "IndependentController"}
OURS = ("UUVPlant", "Disturbance", "Observer", "Reference", "MPC")
S1_TARGET = np.array([1.0, 2.0, -3.0])
# S3 physics for the substitute plant (its own parameter names; the scenario's are dropped on replacement)
S3_PLANT = ("--set", "plant.hydro=true", "--set", "plant.current[1:3]=[0.1, -0.05, 0.0]")
# table1 and S1 (DESIGN.md sections 3 and 6)
M, G_APP = 1.12, 9.81 - 1000.0 * 9.81 * 9.83e-4 / 1.12


@dataclass(frozen=True)
class Case:
    """One ``uuv-cosim run`` of a shipped scenario, with one component replaced (or none)."""

    scenario: str
    component: str | None
    stop: float | None = None
    extra: tuple[str, ...] = field(default=())
    plots: bool = False                 # figures and report.html (1 s of CPU a run: drawn once, S1 plant)


CASES = {
    "s1-plant": Case("s1_setpoint", "plant", plots=True),
    "s1-ours-10s": Case("s1_setpoint", None, 10.0),
    "s1-observer": Case("s1_setpoint", "observer"),
    "s1-controller": Case("s1_setpoint", "controller"),
    "s1-controller-uncompensated": Case("s1_setpoint", "controller", extra=("--set", "controller.compensate=false")),
    "s2-plant": Case("s2_helix", "plant", 30.0),
    "s2-observer": Case("s2_helix", "observer", 30.0),
    "s2-controller": Case("s2_helix", "controller", 30.0),
    "s3-setpoint-plant": Case("s3_setpoint_current", "plant", 10.0, S3_PLANT),
    "s3-setpoint-ours-10s": Case("s3_setpoint_current", None, 10.0),
    "s3-setpoint-observer": Case("s3_setpoint_current", "observer", 10.0),
    "s3-setpoint-controller": Case("s3_setpoint_current", "controller", 10.0),
    "s3-helix-plant": Case("s3_helix_current", "plant", 10.0, S3_PLANT),
    "s3-helix-observer": Case("s3_helix_current", "observer", 10.0),
    "s3-helix-controller": Case("s3_helix_current", "controller", 10.0),
}
SUBSTITUTIONS = [name for name, case in CASES.items() if case.component is not None]


@dataclass
class Run:
    """A finished run: the command line's result and its output folder."""

    case: Case
    proc: subprocess.CompletedProcess
    out: Path

    def signals(self) -> dict[str, np.ndarray]:
        """signals.csv, column name -> array."""
        return read_signals(self.out / "signals.csv")

    def manifest(self) -> dict:
        return json.loads((self.out / "manifest.json").read_text())


def _command(case: Case, scenarios: Path, contract: dict[str, Path], out: Path) -> list[str]:
    cmd = [str(Path(sys.executable).with_name("uuv-cosim")), "run", str(scenarios / f"{case.scenario}.toml"),
           "--out", str(out), "--no-progress"]
    if case.component is not None:
        cmd += ["--replace", f"{case.component}={contract[case.component]}"]
    if case.stop is not None:
        cmd += ["--stop", str(case.stop)]
    if not case.plots:
        cmd.append("--no-plots")
    return cmd + list(case.extra)


@pytest.fixture(scope="module")
def runs(fmu_path, pythonfmu_fmu, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Run]:
    """Every case of CASES, run once per module as a subprocess, two at a time."""
    build_dir = {fmu_path(name).parent for name in OURS}.pop()
    base = tmp_path_factory.mktemp("contract_substitution")
    # each contract FMU with the shared ``contract_ports`` helper
    contract = {comp: pythonfmu_fmu(SOURCES / f"independent_{comp}.py", SOURCES / "contract_ports.py")
                for comp in MODELS}
    scenarios = write_scenarios(base / "scenarios", build_dir)  # all: S3 files extend S1/S2 files

    def one(name: str) -> Run:
        case, out = CASES[name], base / "results" / name
        proc = subprocess.run(_command(case, scenarios, contract, out), capture_output=True, text=True,
                              cwd=base, timeout=600, check=False)
        return Run(case, proc, out)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(CASES, pool.map(one, CASES), strict=True))


def _ok(run: Run) -> Run:
    assert run.proc.returncode == 0, f"exit {run.proc.returncode}\n{run.proc.stdout}\n{run.proc.stderr}"
    return run


def _position_error(sig: dict[str, np.ndarray]) -> np.ndarray:
    return np.sqrt(sum((sig[f"plant.{c}"] - sig[f"reference.pos[{i}]"]) ** 2 for i, c in enumerate("xyz", 1)))


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2)))


@pytest.mark.parametrize("name", SUBSTITUTIONS)
def test_substitute_runs_the_shipped_scenario_to_the_end(runs: dict[str, Run], name: str) -> None:
    run = _ok(runs[name])
    assert ": ok," in run.proc.stdout
    sig = run.signals()
    stop = run.case.stop if run.case.stop is not None else float(sig["time"][-1])
    assert sig["time"][-1] == pytest.approx(stop, abs=1e-9) and sig["time"][0] == 0.0
    assert len(sig["time"]) == round(stop / 0.01) + 1                     # every 10 ms step recorded
    for col in ("plant.x", "plant.y", "plant.z", "observer.xhat[1]", "observer.dhat[3]", "controller.omega[1]"):
        assert np.all(np.isfinite(sig[col])), col
    comp = run.manifest()["components"][run.case.component]
    assert comp["model_name"] == MODELS[run.case.component]
    assert comp["replaced_from"] is not None
    # our plant's diagnostic omega_applied (recorded, plotted, in two metrics) is outside the contract:
    # without it, what names it is left out with one warning that names it
    named = [line for line in run.proc.stderr.splitlines() if line.startswith("warning:") and "omega_applied" in line]
    assert len(named) == (1 if run.case.component == "plant" else 0), run.proc.stderr
    assert ("plant.omega_applied[1]" in sig) == (run.case.component != "plant")
    if run.case.plots:                          # the figure is drawn without the line left out
        assert (run.out / "figure3.png").stat().st_size > 0 and (run.out / "report.html").is_file()


@pytest.mark.parametrize(("substitute", "ours"), [("s1-plant", "s1-ours-10s"),
                                                  ("s3-setpoint-plant", "s3-setpoint-ours-10s")])
def test_contract_plant_equals_ours(runs: dict[str, Run], substitute: str, ours: str) -> None:
    """Two independent implementations of DESIGN.md section 2 (S3: with hydrodynamics and the current).

    Same scenario, same observer and MPC, first 10 s: both plants integrate the same ODE with converged
    RK schemes (sub-steps of 2 ms and 1 ms), so they agree to the integrators' truncation error (measured
    2e-11); a modelling difference moves the states by orders of magnitude more than 1e-6 (tried: the
    gyroscopic moment's sign flipped in IndependentPlant moves theta by 0.018 rad and x by 6 mm in S1).
    """
    a, b = _ok(runs[substitute]).signals(), _ok(runs[ours]).signals()
    n = len(b["time"])
    np.testing.assert_array_equal(a["time"][:n], b["time"])
    for s in STATE:
        np.testing.assert_allclose(a[f"plant.{s}"][:n], b[f"plant.{s}"], rtol=0, atol=1e-6, err_msg=s)
    assert np.max(np.abs(b["plant.x"])) > 0.1        # the vehicle moved: the comparison is not of rest


def test_contract_plant_holds_the_s1_setpoint_with_our_eso_and_mpc(runs: dict[str, Run]) -> None:
    sig = _ok(runs["s1-plant"]).signals()
    last = sig["time"] >= 30.0 - 1e-9
    assert _rms(_position_error(sig)[last]) <= 0.05              # the suite's S1 bound for ESO + MPC
    final = np.array([sig["plant.x"][-1], sig["plant.y"][-1], sig["plant.z"][-1]])
    assert np.linalg.norm(final - S1_TARGET) <= 0.05


# S1's applied disturbances as accelerations (DESIGN.md section 6): channel -> (amplitude, rad/s, phase)
S1_SINES = {3: (0.3 / M, 0.5, 0.0), 4: (0.5, 0.8, 0.0), 5: (0.5, 0.7, np.pi / 2), 6: (0.5, 0.5, 0.0)}
S1_APPLIED = {3: ("disturbance.force[3]", M), 4: ("disturbance.torque[1]", 0.038),
              5: ("disturbance.torque[2]", 0.046), 6: ("disturbance.torque[3]", 0.098)}


def test_contract_observer_estimates_s1_disturbances_as_a_linear_eso_does(runs: dict[str, Run]) -> None:
    """dhat - d in steady state is -(1 - H(jw)) d with H(s) = w0^3 / (s + w0)^3 for each applied sine.

    The ESO's triple pole w0 (6 rad/s on heave, 18 on the angles, its defaults) fixes H. Unmodelled
    couplings (tilt, gyroscopic and Euler-rate terms) and the zero-order hold add little once the
    approach is over (t >= 20 s): measured within 3 % of the predicted RMS per channel; asserted 10 %.
    """
    sig = _ok(runs["s1-observer"]).signals()
    t = sig["time"]
    late = t >= 20.0 - 1e-9
    for ch, (amp, w, phase) in S1_SINES.items():
        w0 = 6.0 if ch <= 3 else 18.0
        h = (w0 / (1j * w + w0)) ** 3
        predicted = -np.imag(amp * (1.0 - h) * np.exp(1j * (w * t + phase)))
        col, scale = S1_APPLIED[ch]
        residual = sig[f"observer.dhat[{ch}]"] - sig[col] / scale
        assert _rms(residual[late]) == pytest.approx(_rms(predicted[late]), rel=0.10), ch
    assert _rms(_position_error(sig)[t >= 30.0 - 1e-9]) <= 0.05


def _pd_closed_loop_error(t: np.ndarray) -> np.ndarray:
    """Position error of IndependentController without compensation under S1's sines (linear, steady state).

    Critically damped loops (its defaults): z at 1.5 rad/s, x and y at 0.8 rad/s, attitude at 6 rad/s.
    z = d_w / (s^2 + 3 s + 2.25); the pitch (roll) disturbance tilts the thrust, u' = g_app theta
    (v' = -g_app phi), through the inner loop A(s) = 1 / (s^2 + 12 s + 36):
    x (s^2 + 36 A(s) (0.64 + 1.6 s)) = g_app A(s) d_theta.
    """
    def attitude(s: complex) -> complex:
        return 1.0 / (s * s + 12.0 * s + 36.0)

    def horizontal(w: float) -> complex:
        s = 1j * w
        return G_APP * attitude(s) / (s * s + 36.0 * attitude(s) * (0.64 + 1.6 * s))

    def response(gain: complex, ch: int) -> np.ndarray:
        amp, w, phase = S1_SINES[ch]
        return np.imag(amp * gain * np.exp(1j * (w * t + phase)))

    ez = response(1.0 / (-0.25 + 1.5j + 2.25), 3)
    ex = response(horizontal(S1_SINES[5][1]), 5)
    ey = -response(horizontal(S1_SINES[4][1]), 4)
    return np.sqrt(ex ** 2 + ey ** 2 + ez ** 2)


def test_contract_controller_without_compensation_matches_the_linear_closed_loop(runs: dict[str, Run]) -> None:
    """Last-10 s RMS error against the analytic steady-state response (ESO lag, hold and nonlinear terms
    neglected: measured within 2 %; asserted 10 %)."""
    sig = _ok(runs["s1-controller-uncompensated"]).signals()
    last = sig["time"] >= 30.0 - 1e-9
    predicted = _rms(_pd_closed_loop_error(sig["time"][last]))
    assert _rms(_position_error(sig)[last]) == pytest.approx(predicted, rel=0.10)


def test_contract_controller_compensation_holds_the_s1_setpoint(runs: dict[str, Run]) -> None:
    """With dhat subtracted the heave error, which dominates, falls with the ESO's residual |1 - H(j0.5)| =
    0.25 at w0 = 6 rad/s: at least a factor 2 better than the analytic uncompensated error, and within S1's
    5 cm."""
    sig = _ok(runs["s1-controller"]).signals()
    last = sig["time"] >= 30.0 - 1e-9
    rms = _rms(_position_error(sig)[last])
    assert rms <= 0.05
    assert rms <= 0.5 * _rms(_pd_closed_loop_error(sig["time"][last]))


@pytest.mark.parametrize("name", ["s2-plant", "s2-observer", "s2-controller"])
def test_substitute_follows_the_s2_helix(runs: dict[str, Run], name: str) -> None:
    """The suite's S2 bound for ESO + MPC (whole-run RMS <= 10 cm), here over the first 30 s (ramps
    from 5 s to 25 s, then held)."""
    sig = _ok(runs[name]).signals()
    assert _rms(_position_error(sig)) <= 0.10
