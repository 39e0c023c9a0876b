"""The MPC FMU's reference preview (``preview`` and the trajectory description, fmus/mpc.py) through fmpy.

- With ``preview`` on, the five FMUs wired by hand (Gauss-Seidel, the order of
  test_control_fmus.py's closed-loop test) equal :func:`components.closed_loop.simulate` with
  ``Mpc(reference=...)``: the same arithmetic in the same order, so they agree to rounding (bound 1e-9
  relative to 1 + |value|, the bound of test_control_fmus.py); the run without preview differs, so the
  preview is what is compared.
- With ``preview`` off, the trajectory parameters have no effect: the FMU with a helix description set
  and the FMU with the defaults give the same commands bit for bit, equal to the component without a
  reference (the component is what the FMU ran before the preview existed), with a warning naming them.
- Given reference inputs that differ from its description, the MPC warns once, naming the input.
- The shipped ``preview`` variants give the controller the Reference's trajectory values, and on S1's
  10 s minimum-jerk approach (scenarios/s1_setpoint_tuned.toml) preview lowers the whole-run RMS error
  (docs/control.md: the component study, 0.81 -> 0.53 cm with its settings).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from hand_loop import close, step_by_hand
from helpers import CONTROLLER_INPUTS, DHAT, MEASUREMENT, OMEGA, REF, XHAT

from components.closed_loop import simulate
from components.disturbance import ChannelSpec, DisturbanceGenerator
from components.mpc import Mpc, MpcSettings
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
from components.reference import Reference, Setpoint, Waypoints

pytestmark = pytest.mark.integration

BOUND = 1e-9
SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


# the same trajectory as FMU start values and as the component. The FMUs evaluate it at t + h (doStep(t, h)),
# the component loop at (k + 1) h: these differ by an ulp, which matters only where the description jumps.
# The spline's acceleration jumps to zero at its last waypoint, so that time is off the MPC's sample grid
# (t + k 50 ms): at 4.5 s, one sample an ulp before the end and one at it made 1e-3 of difference.
TRAJECTORIES: dict[str, tuple[dict, Reference]] = {
    "smooth-approach": (
        {"real": {"target[1]": 1.0, "target[2]": 2.0, "target[3]": -3.0, "approach_start[3]": -0.2,
                  "approach_duration": 3.0, "start_time": 0.5}, "string": {"kind": "setpoint"}},
        Setpoint(target=[1.0, 2.0, -3.0, 0.0], start=[0.0, 0.0, -0.2, 0.0], t0=0.5, duration=3.0)),
    "waypoints": (
        {"real": {"waypoint_time[1]": 0.0, "waypoint_time[2]": 1.5, "waypoint_time[3]": 3.0, "waypoint_time[4]": 4.47,
                  "waypoint_x[2]": 0.6, "waypoint_x[3]": 1.0, "waypoint_y[3]": 0.8, "waypoint_y[4]": 1.2,
                  "waypoint_z[3]": -0.5, "waypoint_z[4]": -1.0, "waypoint_psi[4]": 0.3},
         "integer": {"waypoint_count": 4}, "string": {"kind": "waypoints"}},
        Waypoints(times=[0.0, 1.5, 3.0, 4.47],
                  points=[[0, 0, 0, 0], [0.6, 0, 0, 0], [1.0, 0.8, -0.5, 0], [0, 1.2, -1.0, 0.3]])),
}


def _merge(*groups: dict) -> dict:
    """Start values of several {'real': ..., 'string': ...} groups, merged per type."""
    out: dict[str, dict] = {}
    for g in groups:
        for kind, values in g.items():
            out.setdefault(kind, {}).update(values)
    return out


@pytest.mark.parametrize("case", list(TRAJECTORIES))
def test_five_fmus_with_preview_equal_the_component_loop_with_the_reference(open_fmu, case: str) -> None:
    """5 s under S1-like disturbances, Gauss-Seidel by hand: plant, disturbance, observer, reference, MPC."""
    starts, trajectory = TRAJECTORIES[case]
    h, duration = 0.01, 5.0
    n = round(duration / h)
    params = vehicle_params()
    x0 = np.array([0.05, -0.05, -0.1, 0.0, 0.0, 0.02] + [0.0] * 6)
    J = (params.Jxx, params.Jyy, params.Jzz)
    channels = {"force3": ChannelSpec(sine_amplitude=0.3, sine_frequency=0.5),
                "torque1": ChannelSpec(sine_amplitude=0.5 * J[0], sine_frequency=0.8)}

    plant = open_fmu("UUVPlant", "plant")
    plant.initialize(real={f"x0[{i + 1}]": float(v) for i, v in enumerate(x0)})
    dist = open_fmu("Disturbance", "disturbance")
    dist.initialize(real={"force3_sine_amplitude": 0.3, "force3_sine_frequency": 0.5,
                          "torque1_sine_amplitude": 0.5 * J[0], "torque1_sine_frequency": 0.8})
    ref = open_fmu("Reference", "reference")
    ref.initialize(**starts)
    obs = open_fmu("Observer", "observer")
    obs.initialize(real=dict(zip(MEASUREMENT, plant.get(MEASUREMENT), strict=True)), integer={"channels": 4})
    mpc = open_fmu("MPC", "mpc")
    values = _merge(starts, {"real": dict(zip(CONTROLLER_INPUTS, obs.get(XHAT + DHAT) + ref.get(REF), strict=True)),
                             "boolean": {"preview": True}})
    mpc.initialize(**values)

    loop = step_by_hand(plant, dist, obs, ref, mpc, n, h)
    x, commands = loop.x, loop.command
    # the Reference's outputs are the MPC's description at the same times: no warning
    assert not [m for s, m in mpc.messages if s >= 1], mpc.messages

    def component(mpc_reference: Reference | None):
        return simulate(params, Mpc(params, reference=mpc_reference), ExtendedStateObserver(params), trajectory,
                        DisturbanceGenerator(channels), duration, h=h, x0=x0)

    direct = component(trajectory)
    assert close(x, direct.x) <= BOUND
    assert close(commands[:-1], direct.omega[:-1]) <= BOUND  # the command applied over [t_k, t_k+1]
    # the preview is what is compared: without it the component loop flies differently
    extrapolated = component(None)
    assert close(x, extrapolated.x) > 1e-4
    # a real closed loop: the vehicle follows the path towards its end point
    end = trajectory.evaluate(duration)[0][0:3]
    assert np.linalg.norm(x[-1, 0:3] - end) < 0.5 * np.linalg.norm(x0[0:3] - end)


def recorded_inputs(n: int, seed: int = 5) -> np.ndarray:
    """(n + 1, 30) controller inputs: an estimate drifting towards a setpoint, a held disturbance estimate."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    xhat = (1.0 - s) * rng.uniform(-0.3, 0.3, 12) + rng.normal(0.0, 0.01, (n + 1, 12))
    dhat = np.tile(rng.uniform(-0.5, 0.5, 6), (n + 1, 1))
    ref = np.tile([1.0, 2.0, -3.0, 0.1, 0.05, 0.0, -0.02, 0.0, 0.0, 0.0, 0.0, 0.0], (n + 1, 1))
    return np.hstack([xhat, dhat, ref])


def drive(instance, inputs: np.ndarray, h: float, **starts) -> np.ndarray:
    """The FMU's commands: row 0 after initialisation, row k + 1 after doStep(k h, h) on inputs[k + 1]."""
    starts["real"] = {**starts.get("real", {}), **dict(zip(CONTROLLER_INPUTS, inputs[0], strict=True))}
    instance.initialize(**starts)
    in_vrs, out_vrs = instance.vrs(CONTROLLER_INPUTS), instance.vrs(OMEGA)
    out = [instance.fmu.getReal(out_vrs)]
    for k in range(len(inputs) - 1):
        instance.fmu.setReal(in_vrs, inputs[k + 1].tolist())
        instance.fmu.doStep(k * h, h)
        out.append(instance.fmu.getReal(out_vrs))
    return np.array(out)


def _split(u: np.ndarray) -> tuple[np.ndarray, ...]:
    return u[0:12], u[12:18], u[18:22], u[22:26], u[26:30]


HELIX = {"real": {"helix_radius": 0.5, "helix_period": 20.0, "helix_offset[3]": -2.0}, "string": {"kind": "helix"}}


def test_preview_off_ignores_the_trajectory_parameters_bit_for_bit(open_fmu) -> None:
    """preview = false (the default): a helix description set changes nothing, and a warning names it."""
    h, inputs = 0.01, recorded_inputs(20)
    plain = drive(open_fmu("MPC", "plain"), inputs, h)
    described = open_fmu("MPC", "described")
    with_helix = drive(described, inputs, h, **HELIX)
    np.testing.assert_array_equal(with_helix, plain)
    component = Mpc(vehicle_params())
    direct = [component.step(h, *_split(inputs[0]))] + [component.step(h, *_split(u)) for u in inputs[1:]]
    np.testing.assert_array_equal(plain, np.array([r.omega for r in direct]))
    warnings = [m for s, m in described.messages if s == 1]
    assert len(warnings) == 1 and "preview = false" in warnings[0] and "'helix_radius'" in warnings[0], warnings


def test_preview_on_follows_the_description_and_warns_once_about_other_inputs(open_fmu) -> None:
    """Inputs whose reference is not the description: the FMU still equals Mpc(reference=...), and says so once."""
    h, inputs = 0.01, recorded_inputs(20, seed=8)
    instance = open_fmu("MPC")
    omega = drive(instance, inputs, h, boolean={"preview": True}, **HELIX)
    from components.reference import Helix

    helix = Helix(radius=0.5, omega=2.0 * math.pi / 20.0, offset=[0.0, 0.0, -2.0, 0.0])
    component = Mpc(vehicle_params(), reference=helix)
    # call 0 is the FMU's initial command: the QP of the nominal Ts, previewed from t0 = 0
    direct = [component.step(MpcSettings().Ts, *_split(inputs[0]), multiple=1, t=0.0)]
    direct += [component.step(h, *_split(u), t=(k + 1) * h) for k, u in enumerate(inputs[1:])]
    assert close(omega, np.array([r.omega for r in direct])) <= BOUND
    extrapolating = Mpc(vehicle_params())
    other = [extrapolating.step(MpcSettings().Ts, *_split(inputs[0]), multiple=1)]
    other += [extrapolating.step(h, *_split(u)) for u in inputs[1:]]
    assert close(omega, np.array([r.omega for r in other])) > 1e-4
    warnings = [m for s, m in instance.messages if s == 1]
    assert len(warnings) == 1 and "ref_pos[" in warnings[0] and "differs from the trajectory description" in \
        warnings[0], warnings


# ---------------------------------------------------------------- scenarios
TRAJECTORY_GROUPS = ("kind", "start_time", "target", "approach_start", "approach_duration", "line_start", "line_end",
                     "line_speed", "waypoint_count", "waypoint_time", "waypoint_x", "waypoint_y", "waypoint_z",
                     "waypoint_psi", "helix_radius", "helix_period", "helix_vertical_speed", "helix_offset")


def _expanded(start_values: dict) -> dict[str, object]:
    """Scenario start values with ranges ``"v[a:b]" = [...]`` written out per element."""
    out: dict[str, object] = {}
    for name, value in start_values.items():
        m = re.fullmatch(r"(.+)\[(\d+):(\d+)\]", name)
        if m:
            first, last = int(m.group(2)), int(m.group(3))
            assert len(value) == last - first + 1, name
            out.update({f"{m.group(1)}[{i}]": v for i, v in zip(range(first, last + 1), value, strict=True)})
        else:
            out[name] = value
    return out


def _trajectory_values(start_values: dict, defaults: dict[str, object]) -> dict[str, object]:
    """Every trajectory variable's value: the scenario's start value or the FMU's default."""
    given = _expanded(start_values)
    return {name: type(default)(given.get(name, default)) for name, default in defaults.items()}


PREVIEW_VARIANTS = [("s1_setpoint_tuned", "preview"), ("s1_setpoint_tuned", "smooth_preview"),
                    ("s2_helix_tuned", "preview")]


@pytest.mark.parametrize(("stem", "variant"), PREVIEW_VARIANTS, ids=[f"{s}-{v}" for s, v in PREVIEW_VARIANTS])
def test_shipped_preview_variants_give_the_mpc_the_reference_trajectory(fmu_path, stem: str, variant: str) -> None:
    """The controller's trajectory values (start value or default) are the Reference's, variable by variable."""
    from orchestration import load_scenario

    md = read_model_description(str(fmu_path("Reference")))
    defaults: dict[str, object] = {}
    for v in md.modelVariables:
        if v.causality == "parameter":
            defaults[v.name] = {"Real": float, "Integer": int, "String": str}[v.type](v.start)
    mpc_names = {v.name for v in read_model_description(str(fmu_path("MPC"))).modelVariables}
    assert set(defaults) <= mpc_names  # the MPC declares every trajectory parameter
    scenario = load_scenario(SCENARIOS / f"{stem}.toml", variant)
    components = scenario.components
    assert components["controller"].start_values.get("preview") is True
    reference = _trajectory_values(components["reference"].start_values, defaults)
    controller = _trajectory_values(components["controller"].start_values, defaults)
    assert controller == reference
    # and the comparison can fail: the plain variant's controller keeps the defaults
    plain = load_scenario(SCENARIOS / f"{stem}.toml", "eso_mpc").components
    if _trajectory_values(plain["reference"].start_values, defaults) != defaults:
        assert _trajectory_values(plain["controller"].start_values, defaults) != reference


@pytest.mark.slow
def test_preview_lowers_the_tracking_error_on_the_smooth_approach(scenario_folder, tmp_path) -> None:
    """S1 tuned, 10 s minimum-jerk approach, 40 s, through the orchestrator: with preview and without.

    The component study (docs/control.md) measured 0.81 -> 0.53 cm whole-run RMS (ratio 0.65); the bound
    asks for a reduction of at least 20 %, and the same error once the path is held (last 10 s: the
    preview of a constant is the extrapolation of a constant).
    """
    from orchestration import load_scenario, run

    results = {}
    for variant in ("smooth", "smooth_preview"):
        results[variant] = run(load_scenario(scenario_folder / "s1_setpoint_tuned.toml", variant),
                               out_dir=tmp_path / variant)
        assert results[variant].ok, results[variant].fault
    extrapolated, previewed = results["smooth"], results["smooth_preview"]
    # the reference moved along the path (not the step of the plain S1) and is the same in both runs
    np.testing.assert_array_equal(previewed["reference.pos[1]"], extrapolated["reference.pos[1]"])
    assert previewed["reference.pos[1]"][500] == pytest.approx(0.5, abs=1e-9)  # half-way at t = 5 s
    for r in results.values():
        e = np.hypot(np.hypot(r["plant.x"] - r["reference.pos[1]"], r["plant.y"] - r["reference.pos[2]"]),
                     r["plant.z"] - r["reference.pos[3]"])
        assert r.metrics["rms_position_error"] == pytest.approx(float(np.sqrt(np.mean(e**2))), rel=1e-12)
    rms = {k: r.metrics["rms_position_error"] for k, r in results.items()}
    peak = {k: r.metrics["max_position_error"] for k, r in results.items()}
    assert rms["smooth_preview"] <= 0.8 * rms["smooth"], rms
    assert peak["smooth_preview"] <= 0.8 * peak["smooth"], peak
    last = {k: r.metrics["rms_position_error_last10"] for k, r in results.items()}
    assert last["smooth_preview"] == pytest.approx(last["smooth"], rel=0.05), last


BAD_PREVIEW = [
    ({"string": {"kind": "helics"}}, ["'helics'", "did you mean helix"]),
    ({"string": {"kind": "helix"}, "real": {"helix_period": 0.0}}, ["MPC", "'helix_period'", "0.0"]),
    ({"string": {"kind": "waypoints"}, "real": {"waypoint_time[2]": 0.0}},
     ["MPC", "'waypoint_time[2]' = 0.0 must be greater than 'waypoint_time[1]' = 0.0"]),
]


@pytest.mark.parametrize(("values", "expected"), BAD_PREVIEW, ids=["kind", "helix_period", "waypoint_time"])
def test_bad_trajectory_parameter_with_preview_fails_initialisation_naming_it(open_fmu, values: dict,
                                                                              expected: list[str]) -> None:
    from fmpy.fmi1 import FMICallException

    instance = open_fmu("MPC")
    with pytest.raises(FMICallException):
        instance.initialize(boolean={"preview": True}, **values)
    errors = [text for status, text in instance.messages if status == 3]  # fmi2Error (then pythonfmu's fatal)
    assert len(errors) == 1, instance.messages
    for text in expected:
        assert text in errors[0], errors[0]
    # the same values with preview off are only reported as having no effect
    ignored = open_fmu("MPC", "ignored")
    ignored.initialize(**values)
    assert ignored.errors() == [] and len([m for s, m in ignored.messages if s == 1]) == 1
