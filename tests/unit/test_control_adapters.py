"""The control FMU adapters (Observer, Reference, MPC, PID) instantiated directly: model structure, the timing
of the initial point, warnings and refusals. Equivalence through fmpy is in tests/integration/test_control_fmus.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import CONTROLLER_INPUTS, DHAT, MEASUREMENT, OMEGA, XHAT, set_ports
from pythonfmu.enums import Fmi2Status

from components.mpc import Mpc
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
from components.pid import CascadedPid
from fmus import _ports
from fmus.mpc import MPC
from fmus.observer import Observer
from fmus.pid import PID
from fmus.reference import Reference


def _set_vector(slave: _ports.PortSlave, names: list[str], values: np.ndarray) -> None:
    slave.set_real([slave.port[n].value_reference for n in names], list(values))


def _get(slave: _ports.PortSlave, names: list[str]) -> np.ndarray:
    return np.array(slave.get_real([slave.port[n].value_reference for n in names]))


def _structure(slave: _ports.PortSlave) -> dict[str, dict[str, set[str]]]:
    """{'Outputs'|'InitialUnknowns': {output name: names it depends on}} from the generated model description."""
    root = slave.to_xml()
    names = [v.get("name") for v in root.find("ModelVariables")]
    out = {}
    for tag in ("Outputs", "InitialUnknowns"):
        deps = {}
        for u in root.find(f"ModelStructure/{tag}"):
            listed = u.get("dependencies").split()
            deps[names[int(u.get("index")) - 1]] = {names[int(i) - 1] for i in listed}
        out[tag] = deps
    return out


def _warnings(slave: _ports.PortSlave) -> list[str]:
    return [m.msg for m in slave.log_queue if m.status == Fmi2Status.warning]


def test_observer_outputs_feed_through_from_every_input() -> None:
    s = _structure(Observer(instance_name="u"))
    inputs = set(MEASUREMENT + OMEGA)
    assert set(s["Outputs"]) == set(XHAT + DHAT + ["linearization_yaw"])
    assert all(deps == inputs for deps in s["Outputs"].values())
    # initially xhat = [y, 0]: position and angles on their own measurement, the rest on nothing
    for i, name in enumerate(XHAT):
        assert s["InitialUnknowns"][name] == ({MEASUREMENT[i]} if i < 6 else set())
    assert s["InitialUnknowns"]["linearization_yaw"] == {"psi0"}


def test_controller_outputs_feed_through_and_reference_has_none() -> None:
    for cls in (MPC, PID):
        s = _structure(cls(instance_name="u"))
        for i in range(1, 5):
            assert s["Outputs"][f"omega[{i}]"] == set(CONTROLLER_INPUTS), cls
            assert set(CONTROLLER_INPUTS) <= s["InitialUnknowns"][f"omega[{i}]"]
        assert s["Outputs"]["status"] == set(CONTROLLER_INPUTS)
    pid = _structure(PID(instance_name="u"))
    assert pid["Outputs"]["solve_time"] == set() and pid["Outputs"]["iterations"] == set()
    ref = _structure(Reference(instance_name="u"))
    assert set(ref["Outputs"]) == {f"{g}[{i}]" for g in ("pos", "vel", "acc") for i in range(1, 5)}
    assert all(deps == set() for deps in ref["Outputs"].values())
    assert all({"kind", "target[1]", "helix_radius"} <= deps for deps in ref["InitialUnknowns"].values())


def test_observer_follows_the_measurement_until_the_first_step_and_starts_from_the_last_read() -> None:
    obs = Observer(instance_name="u")
    y_exit, y_read, y_set, y1 = (np.full(6, v) for v in (0.5, -1.0, 3.0, -0.98))
    _set_vector(obs, MEASUREMENT, y_exit)
    obs.setup_experiment(0.0)
    obs.exit_initialization_mode()
    np.testing.assert_array_equal(_get(obs, XHAT + DHAT), np.concatenate([y_exit, np.zeros(12)]))
    _set_vector(obs, MEASUREMENT, y_read)
    np.testing.assert_array_equal(_get(obs, XHAT + DHAT), np.concatenate([y_read, np.zeros(12)]))
    # set but never read: not the initial estimate
    _set_vector(obs, MEASUREMENT, y_set)
    omega = np.full(4, 4.0)
    _set_vector(obs, MEASUREMENT + OMEGA, np.concatenate([y1, omega]))
    assert obs.do_step(0.0, 0.01)

    component = ExtendedStateObserver(vehicle_params())
    component.step(y_read, omega, 0.01)
    expected = np.concatenate(component.step(y1, omega, 0.01))
    np.testing.assert_allclose(_get(obs, XHAT + DHAT), expected, rtol=0, atol=1e-12)
    # after the first step the outputs no longer follow the inputs
    _set_vector(obs, MEASUREMENT, y_set)
    np.testing.assert_allclose(_get(obs, XHAT + DHAT), expected, rtol=0, atol=1e-12)


def _controller_inputs(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = np.concatenate([rng.uniform(-0.2, 0.2, 12), rng.uniform(-0.3, 0.3, 6), [1.0, 2.0, -3.0, 0.0], np.zeros(8)])
    return u


def _split(u: np.ndarray) -> tuple[np.ndarray, ...]:
    return u[0:12], u[12:18], u[18:22], u[22:26], u[26:30]


def test_mpc_first_command_is_recomputed_from_a_fresh_controller_when_the_inputs_change() -> None:
    mpc = MPC(instance_name="u")
    a, b = _controller_inputs(1), _controller_inputs(2)
    _set_vector(mpc, CONTROLLER_INPUTS, a)
    mpc.setup_experiment(0.0)
    mpc.exit_initialization_mode()
    count = mpc.port["solve_count"].value_reference
    first = mpc.controller
    fresh_a = Mpc(vehicle_params()).step(0.05, *_split(a), multiple=1)
    np.testing.assert_array_equal(_get(mpc, OMEGA), fresh_a.omega)
    assert mpc.controller is first and mpc.get_integer([count]) == [1]  # read again, same inputs: no new solve
    _set_vector(mpc, CONTROLLER_INPUTS, b)
    omega_b = _get(mpc, OMEGA)
    # bit for bit the first command of a controller that never saw the inputs a (no warm start from them)
    np.testing.assert_array_equal(omega_b, Mpc(vehicle_params()).step(0.05, *_split(b), multiple=1).omega)
    assert mpc.controller is not first and mpc.get_integer([count]) == [1]
    assert np.any(omega_b != fresh_a.omega)
    assert _warnings(mpc) == []


def test_observer_warns_about_process_noise_beyond_its_states() -> None:
    obs = Observer(instance_name="u")
    set_ports(obs, channels=4, **{"process_noise[17]": 2.0, "process_noise[16]": 2.0})
    obs.setup_experiment(0.0)
    obs.exit_initialization_mode()
    assert _warnings(obs) == ["Observer: process_noise[17] set but only the first 16 are used (channels = 4, "
                              "extended = True)"]
    assert obs.observer.process_noise[15] == 2.0 and obs.observer.process_noise.shape == (16,)


def test_mpc_warns_when_the_first_command_used_another_step_than_the_rest() -> None:
    mpc = MPC(instance_name="u")
    _set_vector(mpc, CONTROLLER_INPUTS, _controller_inputs(3))
    mpc.setup_experiment(0.0)
    mpc.exit_initialization_mode()
    assert mpc.do_step(0.0, 0.03)  # n = round(0.05 / 0.03) = 2: MPC step 0.06 s, not Ts = 0.05 s
    warnings = _warnings(mpc)
    assert len(warnings) == 1 and "Ts = 0.05" in warnings[0] and "0.06" in warnings[0]


def test_pid_warns_when_ts_is_not_the_step_and_reproduces_the_component() -> None:
    pid = PID(instance_name="u")
    u0, u1 = _controller_inputs(4), _controller_inputs(5)
    _set_vector(pid, CONTROLLER_INPUTS, u0)
    set_ports(pid, Ts=0.02)
    pid.setup_experiment(0.0)
    pid.exit_initialization_mode()
    _set_vector(pid, CONTROLLER_INPUTS, u1)
    assert pid.do_step(0.0, 0.01)
    assert len(_warnings(pid)) == 1 and "Ts = 0.02" in _warnings(pid)[0]
    component = CascadedPid(vehicle_params())
    component.step(0.02, *_split(u0))
    np.testing.assert_array_equal(_get(pid, OMEGA), component.step(0.01, *_split(u1)).omega)


def test_mpc_refuses_a_non_finite_input_like_every_fmu() -> None:
    """The FMUs' common rule (fmus/README.md): a non-finite input refuses the step (fmi2Discard), state kept.

    Before the first step the outputs are the first command of the inputs present: with a NaN, the safe
    command (hover, no plan yet) and status 6.
    """
    mpc = MPC(instance_name="u")
    u = _controller_inputs(6)
    _set_vector(mpc, CONTROLLER_INPUTS, u)
    mpc.setup_experiment(0.0)
    mpc.exit_initialization_mode()
    status = mpc.port["status"].value_reference
    set_ports(mpc, **{"xhat[3]": math.nan})
    np.testing.assert_array_equal(_get(mpc, OMEGA), np.full(4, vehicle_params().hover_omega))
    assert mpc.get_integer([status]) == [6]
    _set_vector(mpc, CONTROLLER_INPUTS, u)
    assert mpc.get_integer([status]) == [0]  # read again: the first command of the finite inputs
    assert mpc.do_step(0.0, 0.01)
    before = _get(mpc, OMEGA)
    set_ports(mpc, **{"xhat[3]": math.nan})
    assert not mpc.do_step(0.01, 0.01)
    assert any("xhat[3] = nan" in m.msg for m in mpc.log_queue if m.status == Fmi2Status.error)
    np.testing.assert_array_equal(_get(mpc, OMEGA), before)


@pytest.mark.parametrize(("cls", "values", "text"), [
    (Reference, {"kind": "setpoint", "approach_duration": -1.0}, "'approach_duration'"),
    (Reference, {"kind": "straight_line", "line_speed": 0.0}, "'line_speed'"),
    (Reference, {"kind": "helix", "helix_radius": -1.0}, "'helix_radius'"),
    (MPC, {"osqp_alpha": 2.5}, "'osqp_alpha'"),
    (MPC, {"osqp_time_limit": -1.0}, "'osqp_time_limit'"),
    (MPC, {"Q[7]": -1.0}, "'Q[7]'"),
    (Observer, {"spread": 0.7}, "'spread'"),
    (Observer, {"measurement_std[4]": 0.0}, "'measurement_std[4]'"),
    (PID, {"Ts": -0.01}, "'Ts'"),
    # component errors seen under the FMU's owner and variable names (ParameterError.renamed)
    (Reference, {"kind": "setpoint", "approach_duration": -1.0}, "Reference: parameter 'approach_duration'"),
    (MPC, {"osqp_eps_abs": 0.0}, "MPC: parameter 'osqp_eps_abs'"),
    (PID, {"tilt_limit": 2.0}, "PID: parameter 'tilt_limit'"),
])
def test_bad_parameter_names_the_fmu_variable(cls: type, values: dict, text: str) -> None:
    slave = cls(instance_name="u")
    set_ports(slave, **values)
    slave.setup_experiment(0.0)
    with pytest.raises(_ports.SlaveCallError, match="initialisation failed") as failure:
        slave.exit_initialization_mode()
    assert text in str(failure.value)
