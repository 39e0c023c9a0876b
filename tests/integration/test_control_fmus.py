"""Observer, Reference, MPC and PID FMUs through fmpy reproduce their components called directly.

Equivalence: each FMU is driven by a recorded (seeded) input sequence with the timing documented in its
adapter (inputs set before ``doStep(t, h)`` are the values at t + h for the observer and the
controllers); the component is called with the same values in the same order. Both run the same
arithmetic in the same order, so they agree to rounding (bound 1e-9, relative to 1 + |value|).

The closed-loop smoke test wires UUVPlant, Disturbance, Observer, Reference and MPC by hand and compares
the run with :func:`components.closed_loop.simulate` (same bound): this pins the timing semantics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from hand_loop import close, step_by_hand
from helpers import CONTROLLER_INPUTS, DHAT, MEASUREMENT, OMEGA, REF, STATE, XHAT

from components.closed_loop import simulate
from components.disturbance import ChannelSpec, DisturbanceGenerator
from components.mpc import Mpc, MpcSettings, MpcStatus
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
from components.pid import CascadedPid, PidGains
from components.reference import Helix, Setpoint, StraightLine, Waypoints

pytestmark = pytest.mark.integration

BOUND = 1e-9
FMI2_ERROR = 3


# ---------------------------------------------------------------- observer
def recorded_measurements(n: int, h: float, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """(n + 1, 6) measurements y_k at t_k = k h and (n, 4) rotor speeds applied over [t_k, t_k+1]."""
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) * h
    # a smooth manoeuvre (position drifts, attitude oscillates) plus measurement noise
    y = np.column_stack([0.3 * t, -0.2 * t, -1.0 - 0.1 * t * t, 0.05 * np.sin(3 * t), 0.04 * np.cos(2 * t),
                         0.2 + 0.1 * t]) + rng.normal(0.0, 1e-3, (n + 1, 6))
    omega = vehicle_params().hover_omega + rng.uniform(-2.0, 2.0, (n, 4))
    return y, omega


OBSERVER_CASES = {
    "eso4-bandwidth-10ms": (0.01, {"channels": 4}, {"bandwidth_position[2]": 5.0, "bandwidth_attitude[3]": 15.0,
                                                    "spread": 0.1}),
    "eso6-kalman-20ms": (0.02, {"channels": 6, "method": "kalman"}, {"measurement_std[1]": 2e-3,
                                                                         "process_noise[14]": 3.0}),
    "baseline-10ms": (0.01, {"extended": False}, {"psi0": 0.2}),
}


def _observer_component(config: dict, real: dict) -> ExtendedStateObserver:
    bw_pos, bw_att, std = np.array([6.0, 6.0, 6.0]), np.array([18.0, 18.0, 18.0]), np.full(6, 1e-3)
    k = config.get("channels", 4) if config.get("extended", True) else 0
    process = np.array([1e-8] * 6 + [1e-4] * 3 + [1e-3] * 3 + [1.0] * k)
    for name, value in real.items():
        if name.startswith("bandwidth_position"):
            bw_pos[int(name[-2]) - 1] = value
        elif name.startswith("bandwidth_attitude"):
            bw_att[int(name[-2]) - 1] = value
        elif name.startswith("measurement_std"):
            std[int(name[-2]) - 1] = value
        elif name.startswith("process_noise"):
            process[int(name[len("process_noise["):-1]) - 1] = value
    return ExtendedStateObserver(
        vehicle_params("paper_literal", m=1.15), channels=config.get("channels", 4),
        extended=config.get("extended", True), method=config.get("method", "bandwidth"),
        bandwidth_position=bw_pos, bandwidth_attitude=bw_att, spread=real.get("spread", 0.0),
        measurement_noise=std**2, process_noise=process, psi0=real.get("psi0", 0.0))


@pytest.mark.parametrize("case", list(OBSERVER_CASES))
def test_observer_fmu_reproduces_the_component(open_fmu, case: str) -> None:
    h, config, real = OBSERVER_CASES[case]
    n = 60
    y, omega = recorded_measurements(n, h)
    obs = open_fmu("Observer")
    obs.initialize(real={**real, "m": 1.15, **dict(zip(MEASUREMENT, y[0], strict=True))},
                   integer={k: v for k, v in config.items() if k == "channels"},
                   boolean={k: v for k, v in config.items() if k == "extended"},
                   string={"parameter_set": "paper_literal", **{k: v for k, v in config.items() if k == "method"}})
    in_vrs, out_vrs = obs.vrs(MEASUREMENT + OMEGA), obs.vrs(XHAT + DHAT)
    fmu_out = np.empty((n + 1, 18))
    fmu_out[0] = obs.fmu.getReal(out_vrs)
    for k in range(n):
        # the measurement at the end of the step and the rotor speeds applied during it
        obs.fmu.setReal(in_vrs, [*y[k + 1], *omega[k]])
        obs.fmu.doStep(k * h, h)
        fmu_out[k + 1] = obs.fmu.getReal(out_vrs)

    component = _observer_component(config, real)
    direct = np.empty((n + 1, 18))
    direct[0] = np.concatenate(component.step(y[0], omega[0], h))
    for k in range(n):
        direct[k + 1] = np.concatenate(component.step(y[k + 1], omega[k], h))
    assert close(fmu_out, direct) <= BOUND
    # the initial output is [y0, 0]; the estimate then moves off the measurement and estimates velocity
    np.testing.assert_array_equal(fmu_out[0], np.concatenate([y[0], np.zeros(12)]))
    assert np.max(np.abs(fmu_out[-1, 6:9])) > 0.1
    if config.get("extended", True):
        assert np.max(np.abs(direct[:, 12:])) > 1e-3
    else:
        assert np.all(fmu_out[:, 12:] == 0.0)


def test_observer_gains_follow_the_step_size(open_fmu) -> None:
    """Driven at 10 ms then 25 ms, the FMU equals the component stepped with the same step sizes."""
    steps = [0.01] * 10 + [0.025] * 10
    y, omega = recorded_measurements(len(steps), 0.01, seed=11)
    obs = open_fmu("Observer")
    obs.initialize(real=dict(zip(MEASUREMENT, y[0], strict=True)))
    in_vrs, out_vrs = obs.vrs(MEASUREMENT + OMEGA), obs.vrs(XHAT + DHAT)
    component = ExtendedStateObserver(vehicle_params())
    frozen = ExtendedStateObserver(vehicle_params())  # wrongly keeps the 10 ms gains
    component.step(y[0], omega[0], 0.01)
    frozen.step(y[0], omega[0], 0.01)
    t = 0.0
    for k, h in enumerate(steps):
        obs.fmu.setReal(in_vrs, [*y[k + 1], *omega[k]])
        obs.fmu.doStep(t, h)
        t += h
        expected = np.concatenate(component.step(y[k + 1], omega[k], h))
        stale = np.concatenate(frozen.step(y[k + 1], omega[k], 0.01))
    out = np.array(obs.fmu.getReal(out_vrs))
    assert close(out, expected) <= BOUND
    assert close(out, stale) > 1e-4


# ---------------------------------------------------------------- reference
REFERENCE_CASES = {
    "setpoint-approach": (
        {"real": {"target[1]": 1.0, "target[2]": 2.0, "target[3]": -3.0, "approach_start[3]": -0.5,
                  "approach_duration": 4.0, "start_time": 0.5}, "string": {"kind": "setpoint"}},
        Setpoint(target=[1.0, 2.0, -3.0, 0.0], start=[0.0, 0.0, -0.5, 0.0], t0=0.5, duration=4.0)),
    "straight-line": (
        {"real": {"line_start[3]": -1.0, "line_end[1]": 2.0, "line_end[3]": -2.0, "line_end[4]": 0.5,
                  "line_speed": 0.5, "start_time": 1.0}, "string": {"kind": "straight_line"}},
        StraightLine(start=[0, 0, -1.0, 0], end=[2.0, 0, -2.0, 0.5], speed=0.5, t0=1.0)),
    "waypoints": (
        {"real": {"waypoint_time[1]": 0.0, "waypoint_time[2]": 2.0, "waypoint_time[3]": 3.5, "waypoint_time[4]": 6.0,
                  "waypoint_x[2]": 1.0, "waypoint_x[3]": 1.5, "waypoint_y[3]": 1.0, "waypoint_y[4]": 2.0,
                  "waypoint_z[4]": -3.0, "waypoint_psi[4]": 0.3},
         "integer": {"waypoint_count": 4}, "string": {"kind": "waypoints"}},
        Waypoints(times=[0.0, 2.0, 3.5, 6.0],
                  points=[[0, 0, 0, 0], [1.0, 0, 0, 0], [1.5, 1.0, 0, 0], [0, 2.0, -3.0, 0.3]])),
    "helix-s2": ({"string": {"kind": "helix"}}, Helix()),
    "helix-custom": (
        {"real": {"helix_radius": 0.5, "helix_period": 20.0, "helix_vertical_speed": 0.1, "helix_offset[3]": -2.0,
                  "helix_offset[4]": 0.7}, "string": {"kind": "helix"}},
        Helix(radius=0.5, omega=2.0 * math.pi / 20.0, climb=0.1, offset=[0, 0, -2.0, 0.7])),
}


@pytest.mark.parametrize("case", list(REFERENCE_CASES))
def test_reference_fmu_reproduces_the_component(open_fmu, case: str) -> None:
    starts, component = REFERENCE_CASES[case]
    t0, h, n = 0.25, 0.05, 150
    ref = open_fmu("Reference")
    ref.initialize(start_time=t0, **starts)
    vrs = ref.vrs(REF)
    out = np.empty((n + 1, 12))
    out[0] = ref.fmu.getReal(vrs)
    for k in range(n):
        ref.fmu.doStep(t0 + k * h, h)
        out[k + 1] = ref.fmu.getReal(vrs)
    direct = np.array([np.concatenate(component.evaluate(t0 + k * h)) for k in range(n + 1)])
    assert close(out, direct) <= BOUND
    assert np.ptp(direct[:, 0:3], axis=0).max() > 0.4  # the reference moves
    assert ref.errors() == [] and not [m for s, m in ref.messages if s == 1]  # no warning either


def test_reference_warns_about_parameters_of_another_kind(open_fmu) -> None:
    ref = open_fmu("Reference")
    ref.initialize(real={"helix_radius": 2.0, "target[1]": 1.0}, string={"kind": "setpoint"})
    warnings = [m for s, m in ref.messages if s == 1]
    assert len(warnings) == 1 and "'helix_radius'" in warnings[0] and "setpoint" in warnings[0]
    assert ref.get(["pos[1]"]) == [1.0]


# ---------------------------------------------------------------- controllers
def recorded_controller_inputs(n: int, seed: int = 5) -> np.ndarray:
    """(n + 1, 30) controller inputs: an estimate drifting towards a setpoint, a disturbance estimate."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    xhat = (1.0 - s) * rng.uniform(-0.3, 0.3, 12) * np.array([3, 3, 3, 0.3, 0.3, 1, 1, 1, 1, 1, 1, 1]) + \
        rng.normal(0.0, 0.01, (n + 1, 12))
    dhat = np.tile(rng.uniform(-0.5, 0.5, 6), (n + 1, 1))
    ref = np.tile([1.0, 2.0, -3.0, 0.1, 0.05, 0.0, -0.02, 0.0, 0.0, 0.0, 0.0, 0.0], (n + 1, 1))
    return np.hstack([xhat, dhat, ref])


def _split(u: np.ndarray) -> tuple[np.ndarray, ...]:
    return u[0:12], u[12:18], u[18:22], u[22:26], u[26:30]


def run_controller_fmu(instance, inputs: np.ndarray, steps: list[float], *, real=None, integer=None, string=None,
                       boolean=None) -> tuple[np.ndarray, np.ndarray]:
    """(omega (n+1, 4), [status, iterations] (n+1, 2)): row 0 after initialisation, row k+1 after step k."""
    instance.initialize(real={**(real or {}), **dict(zip(CONTROLLER_INPUTS, inputs[0], strict=True))},
                        integer=integer, string=string, boolean=boolean)
    fmu = instance.fmu
    in_vrs, out_vrs, int_vrs = instance.vrs(CONTROLLER_INPUTS), instance.vrs(OMEGA), instance.vrs(["status",
                                                                                                    "iterations"])
    omega = np.empty((len(steps) + 1, 4))
    codes = np.empty((len(steps) + 1, 2), dtype=int)
    omega[0], codes[0] = fmu.getReal(out_vrs), fmu.getInteger(int_vrs)
    t = 0.0
    for k, h in enumerate(steps):
        fmu.setReal(in_vrs, inputs[k + 1].tolist())
        fmu.doStep(t, h)
        t += h
        omega[k + 1], codes[k + 1] = fmu.getReal(out_vrs), fmu.getInteger(int_vrs)
    return omega, codes


def run_controller_direct(controller, inputs: np.ndarray, steps: list[float], first_h: float,
                          multiple: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    kw = {} if multiple is None else {"multiple": multiple}
    results = [controller.step(first_h, *_split(inputs[0]), **kw)]
    results += [controller.step(h, *_split(inputs[k + 1]), **kw) for k, h in enumerate(steps)]
    return (np.array([r.omega for r in results]),
            np.array([[int(r.status), int(r.iterations)] for r in results]))


MPC_REAL = {"m": 1.15, "Q[1]": 6.0, "R[2]": 3e-4, "tilt_limit": 0.3, "osqp_eps_abs": 1e-4}
MPC_SETTINGS = dict(Q=(6.0, 4.0, 4.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.2, 0.2, 0.2), R=(2e-4, 3e-4, 2e-4, 2e-4),
                    tilt_limit=0.3, eps_abs=1e-4)


@pytest.mark.parametrize("mode", ["model", "feedforward", "none"])
def test_mpc_fmu_reproduces_the_component(open_fmu, mode: str) -> None:
    """Called every 10 ms with Ts = 50 ms: solves every 5th call (call 0 at initialisation), holds between."""
    steps = [0.01] * 24
    inputs = recorded_controller_inputs(len(steps))
    omega, codes = run_controller_fmu(open_fmu("MPC"), inputs, steps, real=MPC_REAL, string={"mode": mode},
                                      integer={"horizon": 20})
    mpc = Mpc(vehicle_params(m=1.15), MpcSettings(mode=mode, horizon=20, **MPC_SETTINGS))
    direct, direct_codes = run_controller_direct(mpc, inputs, steps, 0.01)
    assert close(omega, direct) <= BOUND
    np.testing.assert_array_equal(codes, direct_codes)
    assert np.all(codes[:, 0] == MpcStatus.SOLVED)
    # held between solves (calls 0, 5, 10, ...), changing at the solves
    for k in range(len(steps) + 1):
        if k % 5:
            np.testing.assert_array_equal(omega[k], omega[k - 1])
        elif k:
            assert np.any(omega[k] != omega[k - 1])


def test_mpc_solve_every_holds_the_command(open_fmu) -> None:
    """solve_every = 3 at h = 20 ms (Ts = 60 ms) equals Mpc.step(..., multiple=3)."""
    steps = [0.02] * 12
    inputs = recorded_controller_inputs(len(steps), seed=9)
    omega, codes = run_controller_fmu(open_fmu("MPC"), inputs, steps, real={"Ts": 0.06}, integer={"solve_every": 3})
    direct, direct_codes = run_controller_direct(Mpc(vehicle_params(), MpcSettings(Ts=0.06)), inputs, steps, 0.02,
                                                 multiple=3)
    assert close(omega, direct) <= BOUND
    np.testing.assert_array_equal(codes, direct_codes)
    changes = [k for k in range(1, len(steps) + 1) if np.any(omega[k] != omega[k - 1])]
    assert changes == [3, 6, 9, 12]


def test_mpc_at_a_step_multiple_uses_the_qp_of_that_step(open_fmu) -> None:
    """Called with h = 50 ms (a master step multiple of 5 x 10 ms), Ts = 50 ms: one solve per call, QP at 50 ms."""
    steps = [0.05] * 6
    inputs = recorded_controller_inputs(len(steps), seed=3)
    instance = open_fmu("MPC")
    omega, codes = run_controller_fmu(instance, inputs, steps, real={"Ts": 0.05})
    assert not [m for s, m in instance.messages if s == 1]  # Ts = n h: no warning about the first command
    # the component constructed at 0.05 s, solving every call
    at50 = Mpc(vehicle_params(), MpcSettings(Ts=0.05))
    direct = np.array([at50.solve(*_split(u)).omega for u in inputs])
    assert close(omega, direct) <= BOUND
    assert np.all(codes[1:, 0] == MpcStatus.SOLVED) and len({tuple(w) for w in omega}) == len(steps) + 1
    # ... and not the QP of the 10 ms default step
    at10 = Mpc(vehicle_params(), MpcSettings(Ts=0.01))
    assert close(omega, np.array([at10.solve(*_split(u)).omega for u in inputs])) > 1e-3


def test_mpc_recomputes_the_qp_when_the_step_size_changes(open_fmu) -> None:
    """Ts = 20 ms, the master steps 20 ms, then 50 ms: the solves after the change use the 50 ms QP."""
    steps = [0.02] * 4 + [0.05] * 4
    inputs = recorded_controller_inputs(len(steps), seed=4)
    omega, _ = run_controller_fmu(open_fmu("MPC"), inputs, steps, real={"Ts": 0.02})
    direct, _ = run_controller_direct(Mpc(vehicle_params(), MpcSettings(Ts=0.02)), inputs, steps, 0.02)
    assert close(omega, direct) <= BOUND
    # an MPC that kept the 20 ms QP after the change gives other commands from there on
    kept = Mpc(vehicle_params(), MpcSettings(Ts=0.02))
    stale = np.array([kept.solve(*_split(u), Ts=0.02).omega for u in inputs])
    assert close(omega[:5], stale[:5]) <= BOUND
    assert close(omega[5:], stale[5:]) > 1e-3


def test_mpc_solver_failure_gives_a_status_not_a_failed_step(open_fmu) -> None:
    """osqp_max_iter = 1: every solve stops at the limit; doStep succeeds, status 2, safe command (hover)."""
    steps = [0.05] * 4
    inputs = recorded_controller_inputs(len(steps))
    instance = open_fmu("MPC")
    omega, codes = run_controller_fmu(instance, inputs, steps, real={"Ts": 0.05}, integer={"osqp_max_iter": 1})
    assert np.all(codes[:, 0] == MpcStatus.MAX_ITER) and np.all(codes[:, 1] == 1)
    # no plan was ever accepted: the safe command is hover
    np.testing.assert_allclose(omega, vehicle_params().hover_omega, rtol=0, atol=1e-12)
    assert instance.errors() == []


@pytest.mark.parametrize("compensate", [False, True])
def test_pid_fmu_reproduces_the_component(open_fmu, compensate: bool) -> None:
    """Every call a new command; the integral follows the step sizes given (10 ms, then 20 ms)."""
    steps = [0.01] * 10 + [0.02] * 10
    inputs = recorded_controller_inputs(len(steps), seed=13)
    instance = open_fmu("PID")
    omega, codes = run_controller_fmu(instance, inputs, steps, real={"kp_pos[1]": 0.8, "ki_pos[3]": 0.3, "Ts": 0.01},
                                      boolean={"compensate": compensate})
    g = PidGains()
    pid = CascadedPid(vehicle_params(), PidGains(kp_pos=(0.8, *g.kp_pos[1:]), ki_pos=(*g.ki_pos[:2], 0.3)),
                      compensate=compensate)
    direct, direct_codes = run_controller_direct(pid, inputs, steps, 0.01)
    assert close(omega, direct) <= BOUND
    np.testing.assert_array_equal(codes, direct_codes)
    assert np.all(codes == 0) and instance.errors() == []
    assert len({tuple(w) for w in omega}) == len(steps) + 1


BAD_PARAMETERS = [
    ("MPC", {"integer": {"horizon": -3}}, ["'horizon'", "-3"]),
    ("MPC", {"string": {"mode": "modle"}}, ["'mode'", "'modle'", "did you mean 'model'"]),
    ("MPC", {"real": {"osqp_rho": -1.0}}, ["'osqp_rho'", "-1.0"]),
    ("MPC", {"real": {"R[3]": 0.0}}, ["'R[3]'", "0.0"]),
    ("MPC", {"integer": {"solve_every": -1}}, ["'solve_every'", "-1"]),
    ("MPC", {"real": {"Ts": 0.0}}, ["'Ts'", "0.0"]),
    ("PID", {"real": {"kd_att[2]": -1.0}}, ["'kd_att[2]'", "-1.0"]),
    ("PID", {"real": {"tilt_limit": 2.0}}, ["'tilt_limit'", "2.0"]),
    ("Observer", {"real": {"bandwidth_position[2]": 0.0}}, ["'bandwidth_position[2]'", "0.0"]),
    ("Observer", {"real": {"bandwidth_attitude[1]": -5.0}}, ["'bandwidth_attitude[1]'", "-5.0"]),
    ("Observer", {"real": {"process_noise[3]": -1.0}}, ["'process_noise[3]'", "-1.0"]),
    ("Observer", {"integer": {"channels": 5}}, ["'channels'", "5"]),
    ("Observer", {"string": {"method": "kalmann"}}, ["'method'", "did you mean 'kalman'"]),
    ("Observer", {"string": {"parameter_set": "table2"}}, ["'table2'", "did you mean 'table1'"]),
    ("Reference", {"string": {"kind": "helics"}}, ["'helics'", "did you mean helix"]),
    ("Reference", {"string": {"kind": "helix"}, "real": {"helix_period": 0.0}}, ["'helix_period'", "0.0"]),
    ("Reference", {"string": {"kind": "straight_line"}, "real": {"line_speed": -0.1}}, ["'line_speed'", "-0.1"]),
    ("Reference", {"string": {"kind": "waypoints"}, "real": {"waypoint_time[2]": 0.0}}, ["'waypoint_time[2]'"]),
    ("Reference", {"string": {"kind": "waypoints"}, "integer": {"waypoint_count": 17}}, ["'waypoint_count'", "17"]),
]


@pytest.mark.parametrize(("name", "values", "expected"), BAD_PARAMETERS,
                         ids=[f"{n}-{'-'.join(k for g in v.values() for k in g)}" for n, v, _ in BAD_PARAMETERS])
def test_bad_parameter_fails_initialisation_naming_it(open_fmu, name: str, values: dict, expected: list[str]) -> None:
    instance = open_fmu(name)
    with pytest.raises(FMICallException) as failure:
        instance.initialize(**values)
    assert failure.value.status >= FMI2_ERROR
    errors = [text for status, text in instance.messages if status == FMI2_ERROR]
    assert len(errors) == 1, instance.messages
    for text in expected:
        assert text in errors[0], errors[0]


# ---------------------------------------------------------------- closed loop
def test_closed_loop_of_five_fmus_equals_the_component_loop(open_fmu) -> None:
    """5 s from rest near the origin to (1, 2, -3) m under S1-like disturbances, Gauss-Seidel by hand.

    The order of closed_loop.simulate (hand_loop.step_by_hand: the Disturbance stepped after the plant).
    """
    h, duration = 0.01, 5.0
    n = round(duration / h)
    params = vehicle_params()
    x0 = np.array([0.1, -0.1, -0.2, 0.0, 0.0, 0.05] + [0.0] * 6)
    J = (params.Jxx, params.Jyy, params.Jzz)
    channels = {"force3": ChannelSpec(sine_amplitude=0.3, sine_frequency=0.5),
                "torque1": ChannelSpec(sine_amplitude=0.5 * J[0], sine_frequency=0.8),
                "torque2": ChannelSpec(sine_amplitude=0.5 * J[1], sine_frequency=0.7, sine_phase=math.pi / 2)}

    plant = open_fmu("UUVPlant", "plant")
    plant.initialize(real={f"x0[{i + 1}]": float(v) for i, v in enumerate(x0)})
    dist = open_fmu("Disturbance", "disturbance")
    dist.initialize(real={"force3_sine_amplitude": 0.3, "force3_sine_frequency": 0.5,
                          "torque1_sine_amplitude": 0.5 * J[0], "torque1_sine_frequency": 0.8,
                          "torque2_sine_amplitude": 0.5 * J[1], "torque2_sine_frequency": 0.7,
                          "torque2_sine_phase": math.pi / 2})
    ref = open_fmu("Reference", "reference")
    ref.initialize(real={"target[1]": 1.0, "target[2]": 2.0, "target[3]": -3.0}, string={"kind": "setpoint"})
    obs = open_fmu("Observer", "observer")
    obs.initialize(real=dict(zip(MEASUREMENT, plant.get(MEASUREMENT), strict=True)), integer={"channels": 4})
    mpc = open_fmu("MPC", "mpc")
    mpc.initialize(real=dict(zip(CONTROLLER_INPUTS, obs.get(XHAT + DHAT) + ref.get(REF), strict=True)))

    loop = step_by_hand(plant, dist, obs, ref, mpc, n, h)
    x, est, applied = loop.x, loop.estimate, loop.applied

    result = simulate(params, Mpc(params), ExtendedStateObserver(params), Setpoint(target=[1.0, 2.0, -3.0, 0.0]),
                      DisturbanceGenerator(channels), duration, h=h, x0=x0)
    assert close(x, result.x) <= BOUND
    assert close(est, np.hstack([result.xhat, result.dhat])) <= BOUND
    assert close(applied, result.omega[:-1]) <= BOUND
    # it is a real closed loop: the vehicle heads for the target and the disturbance estimate moves
    error = np.linalg.norm(x[:, 0:3] - [1.0, 2.0, -3.0], axis=1)
    assert error[-1] < 0.6 * error[0]
    assert np.max(np.abs(est[:, 12:])) > 0.05


ORCHESTRATED = """
[simulation]
stop = 3.0
step = 0.01
algorithm = "gauss-seidel"

[components.plant]
fmu = "{UUVPlant}"
start_values = {{ "x0[1]" = 0.1, "x0[2]" = -0.1, "x0[3]" = -0.2, "x0[6]" = 0.05 }}
[components.observer]
fmu = "{Observer}"
[components.reference]
fmu = "{Reference}"
start_values = {{ "target[1]" = 1.0, "target[2]" = 2.0, "target[3]" = -3.0 }}
[components.controller]
fmu = "{MPC}"
{connections}
"""
WIRING = [*((f"plant.{n}", f"observer.{n}") for n in MEASUREMENT), ("plant.omega_applied[1:4]", "observer.omega[1:4]"),
          ("observer.xhat[1:12]", "controller.xhat[1:12]"), ("observer.dhat[1:6]", "controller.dhat[1:6]"),
          *((f"reference.{g}[1:4]", f"controller.ref_{g}[1:4]") for g in ("pos", "vel", "acc")),
          ("controller.omega[1:4]", "plant.omega[1:4]")]


def test_orchestrator_orders_by_the_declared_dependencies_and_equals_the_component_loop(fmu_path, tmp_path) -> None:
    """The orchestrator's Gauss-Seidel master, reading ModelStructure, reproduces closed_loop.simulate.

    Plant, Observer, Reference and MPC (no Disturbance: the master steps an input-less FMU first, see the
    smoke test above). The plant starts off the origin, so the initial estimate must come from the
    measurement at t0 although the master sets the observer's inputs more than once during initialisation.
    """
    from orchestration import build_system, load_scenario, run

    connections = "".join(f'[[connections]]\nfrom = "{a}"\nto = "{b}"\n' for a, b in WIRING)
    text = ORCHESTRATED.format(connections=connections,
                               **{n: fmu_path(n).as_posix() for n in ("UUVPlant", "Observer", "Reference", "MPC")})
    (tmp_path / "loop.toml").write_text(text)
    scenario = load_scenario(str(tmp_path / "loop.toml"))
    with pytest.warns(UserWarning, match="unconnected"):  # the plant's force and torque inputs
        system = build_system(scenario)
    # the observer and the controller feed through: plant -> observer -> controller, no delay on those links
    assert system.order.index("plant") < system.order.index("observer") < system.order.index("controller")
    assert system.order.index("reference") < system.order.index("controller")
    assert {(c.src.component, c.dst.component) for c in system.delayed} == {("controller", "plant")}
    with pytest.warns(UserWarning, match="unconnected"):
        result = run(scenario, out_dir=tmp_path / "out")
    assert result.status == "ok"
    x = np.column_stack([result.signals[f"plant.{n}"] for n in STATE])
    xhat = np.column_stack([result.signals[f"observer.{n}"] for n in XHAT])

    params = vehicle_params()
    x0 = np.array([0.1, -0.1, -0.2, 0.0, 0.0, 0.05] + [0.0] * 6)
    direct = simulate(params, Mpc(params), ExtendedStateObserver(params), Setpoint(target=[1.0, 2.0, -3.0, 0.0]),
                      DisturbanceGenerator({}), 3.0, h=0.01, x0=x0)
    assert x.shape == direct.x.shape
    assert close(x, direct.x) <= BOUND
    assert close(xhat, direct.xhat) <= BOUND
    assert np.linalg.norm(x[-1, 0:3] - [1.0, 2.0, -3.0]) < 0.8 * np.linalg.norm(x0[0:3] - [1.0, 2.0, -3.0])


def test_orchestrated_mpc_at_a_step_multiple_solves_every_call_at_that_step(fmu_path, tmp_path) -> None:
    """step_multiple = 5 for the MPC (h = 50 ms, Ts = 50 ms) under Gauss-Seidel, against a component loop.

    Documented timing: call 0 (initialisation) on the estimate at t0, then at the base steps k = 0, 5, 10, ...
    the MPC steps with h = 5 h_base on the estimate and reference at t_k+1 (the observer and the reference
    have just stepped) and its command is applied from t_k+1 until the next solve's command.
    """
    from orchestration import load_scenario, run

    connections = "".join(f'[[connections]]\nfrom = "{a}"\nto = "{b}"\n' for a, b in WIRING)
    text = ORCHESTRATED.format(connections=connections,
                               **{n: fmu_path(n).as_posix() for n in ("UUVPlant", "Observer", "Reference", "MPC")})
    text = text.replace('fmu = "{}"\n'.format(fmu_path("MPC").as_posix()),
                        'fmu = "{}"\nstep_multiple = 5\n'.format(fmu_path("MPC").as_posix()))
    (tmp_path / "multirate.toml").write_text(text)
    with pytest.warns(UserWarning, match="unconnected"):
        result = run(load_scenario(str(tmp_path / "multirate.toml")), out_dir=tmp_path / "out")
    assert result.status == "ok"
    x = np.column_stack([result.signals[f"plant.{n}"] for n in STATE])
    commands = np.column_stack([result.signals[f"controller.omega[{i}]"] for i in range(1, 5)])

    from components.integrators import PlantSimulator

    params = vehicle_params()
    h, n = 0.01, 300
    x0 = np.array([0.1, -0.1, -0.2, 0.0, 0.0, 0.05] + [0.0] * 6)
    plant = PlantSimulator(params, None, x0=x0, max_step=1e-3)
    obs, mpc, target = ExtendedStateObserver(params), Mpc(params), Setpoint(target=[1.0, 2.0, -3.0, 0.0])
    xhat, dhat = obs.step(x0[0:6], np.zeros(4), h)
    omega = mpc.step(0.05, xhat, dhat, *target.evaluate(0.0), multiple=1).omega
    direct = np.empty((n + 1, 12))
    direct[0] = x0
    for k in range(n):
        direct[k + 1] = plant.step(h, omega)
        xhat, dhat = obs.step(direct[k + 1, 0:6], plant.omega_applied, h)
        if k % 5 == 0:
            omega = mpc.step(0.05, xhat, dhat, *target.evaluate((k + 1) * h)).omega
    assert close(x, direct) <= BOUND
    # the command changes only after the MPC's steps: at the recorded points t_k+1, k = 0, 5, 10, ...
    changed = [k for k in range(1, n + 1) if np.any(commands[k] != commands[k - 1])]
    assert changed == list(range(1, n, 5))


def test_parameter_only_fmus_show_their_initial_point_in_initialization_mode(open_fmu) -> None:
    """Hosts that propagate values in initialisation mode (libcosim, ecos) read the initial point, not zeros."""
    plant = open_fmu("UUVPlant", "plant_preview")
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    x0 = [0.5, -1.0, -2.0, 0.0, 0.0, 0.3] + [0.0] * 6
    plant.fmu.setReal(plant.vrs([f"x0[{i}]" for i in range(1, 13)]), x0)
    assert plant.get(["x", "y", "z", "psi"]) == [0.5, -1.0, -2.0, 0.3]
    plant.fmu.setReal(plant.vrs(["x0[1]"]), [0.7])  # still in initialisation mode: the preview follows
    assert plant.get(["x"]) == [0.7]
    plant.fmu.exitInitializationMode()
    assert plant.get(["x"]) == [0.7]

    ref = open_fmu("Reference", "reference_preview")
    ref.fmu.setupExperiment(startTime=0.0)
    ref.fmu.enterInitializationMode()
    ref.fmu.setString(ref.vrs(["kind"]), ["setpoint"])
    ref.fmu.setReal(ref.vrs([f"target[{i}]" for i in range(1, 5)]), [1.0, 2.0, -3.0, 0.0])
    assert ref.get([f"pos[{i}]" for i in range(1, 5)]) == [1.0, 2.0, -3.0, 0.0]
    # a bad value read in initialisation mode is not an error yet: exitInitializationMode reports it once
    ref.fmu.setString(ref.vrs(["kind"]), ["helics"])
    ref.get(["pos[1]"])
    assert ref.errors() == []
    with pytest.raises(FMICallException):
        ref.fmu.exitInitializationMode()
    assert any("helix" in e for e in ref.errors())
