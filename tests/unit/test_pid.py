"""Cascaded PID: hover equilibrium, exact cancellation of matched disturbances, closed loop PID+ESO vs PID."""

from __future__ import annotations

import numpy as np
import pytest

from components.closed_loop import scenario, simulate
from components.errors import InputError, ParameterError
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
from components.pid import CascadedPid, PidGains
from components.plant import hover_state, pack_input, state_derivative

ZERO4 = np.zeros(4)


@pytest.mark.parametrize("name", ("table1", "paper_literal"))
@pytest.mark.parametrize("compensate", (False, True))
def test_hover_is_an_equilibrium(name, compensate):
    params = vehicle_params(name)
    pid = CascadedPid(params, compensate=compensate)
    x = hover_state(0.6, (1.0, 2.0, -3.0))
    out = pid.step(0.01, x, np.zeros(6), np.array([1.0, 2.0, -3.0, 0.6]), ZERO4, ZERO4)
    np.testing.assert_allclose(out.omega, params.hover_omega, rtol=1e-12)
    np.testing.assert_allclose(state_derivative(0.0, x, pack_input(out.omega), params), 0.0, atol=1e-12)
    assert not out.saturated and out.status == 0


def test_compensation_cancels_matched_disturbances_at_hover():
    """dhat on w' p' q' r' subtracted: the plant under F = m d (heave) and M = J d stays in equilibrium."""
    params = vehicle_params("table1")
    J = np.array([params.Jxx, params.Jyy, params.Jzz])
    d = np.array([0.0, 0.0, 0.3, 0.4, -0.2, 0.5])
    x = hover_state(0.0, (0.0, 0.0, -1.0))
    ref = np.array([0.0, 0.0, -1.0, 0.0])
    force, torque = np.array([0.0, 0.0, params.m * d[2]]), J * d[3:6]
    comp = CascadedPid(params, compensate=True).step(0.01, x, d, ref, ZERO4, ZERO4)
    dx = state_derivative(0.0, x, pack_input(comp.omega, force, torque), params)
    np.testing.assert_allclose(dx, 0.0, atol=1e-12)
    # without compensation the same disturbance accelerates the vehicle
    plain = CascadedPid(params, compensate=False).step(0.01, x, d, ref, ZERO4, ZERO4)
    dx = state_derivative(0.0, x, pack_input(plain.omega, force, torque), params)
    np.testing.assert_allclose(dx[8:12], d[2:6], atol=1e-12)


@pytest.mark.parametrize(("psi", "axis"), [(0.0, 10), (np.pi / 2, 9)])
def test_position_error_tilts_towards_the_target(psi, axis):
    """+x error: pitch up (q' > 0) at psi = 0, roll (p' > 0) at psi = 90° (u' = g_app (sψ phi + cψ theta))."""
    params = vehicle_params("table1")
    x = hover_state(psi)
    out = CascadedPid(params).step(0.01, x, np.zeros(6), np.array([0.5, 0.0, 0.0, psi]), ZERO4, ZERO4)
    dx = state_derivative(0.0, x, pack_input(out.omega), params)
    assert dx[axis] > 1.0
    other = 9 if axis == 10 else 10
    assert abs(dx[other]) < 1e-9 * abs(dx[axis]) + 1e-12


def test_rotor_limits_and_bad_inputs():
    params = vehicle_params("table1")
    pid = CascadedPid(params)
    out = pid.step(0.01, hover_state(), np.zeros(6), np.array([0.0, 0.0, -50.0, 0.0]), ZERO4, ZERO4)
    assert out.saturated and np.all(np.abs(out.omega) <= params.omega_max)
    with pytest.raises(InputError, match="'ref_acc'"):
        pid.step(0.01, hover_state(), np.zeros(6), ZERO4, ZERO4, np.zeros(3))
    with pytest.raises(ParameterError, match="tilt_limit"):
        PidGains(tilt_limit=2.0)


@pytest.mark.slow
def test_pid_with_eso_beats_pid_alone_on_s1():
    """S1 on the nonlinear plant: PID + ESO (compensating) against PID with the baseline observer."""
    params = vehicle_params("table1")
    results = {}
    for label, compensate, extended in (("pid+eso", True, True), ("pid", False, False)):
        sc = scenario("s1", params)
        observer = ExtendedStateObserver(params, channels=4, extended=extended)
        results[label] = simulate(params, CascadedPid(params, compensate=compensate), observer, sc.reference,
                                  sc.disturbance, sc.duration)
    eso, plain = results["pid+eso"].rms(last=10.0), results["pid"].rms(last=10.0)
    assert eso < 0.10
    assert plain >= 2.0 * eso
