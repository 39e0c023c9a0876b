"""Closed loop of the components alone (no FMI) on the nonlinear plant: scenarios S1 and S2 (DESIGN.md §6).

Wiring of :mod:`components.closed_loop`: plant (RK4, 1 ms internal step) and observer at 10 ms, the
MPC solving every 50 ms and holding its command, parameter set "table1", no hydrodynamics.
"""

from __future__ import annotations

import numpy as np
import pytest

from components.closed_loop import scenario, simulate
from components.mpc import Mpc, MpcStatus
from components.observer import ExtendedStateObserver
from components.params import vehicle_params

PARAMS = vehicle_params("table1")
H = 0.01

pytestmark = pytest.mark.slow


def _run(name: str, extended: bool, mode: str, channels: int = 4, duration: float | None = None,
         bandwidths: tuple[float, float] = (6.0, 18.0)):
    sc = scenario(name, PARAMS, seed=0)
    # observer bandwidths (position chains, attitude chains), rad/s
    observer = ExtendedStateObserver(PARAMS, channels=channels, extended=extended,
                                     bandwidth_position=bandwidths[0], bandwidth_attitude=bandwidths[1])
    return simulate(PARAMS, Mpc(PARAMS, mode=mode), observer, sc.reference, sc.disturbance,
                    duration or sc.duration, h=H)


@pytest.fixture(scope="module")
def s1_eso():
    return _run("s1", True, "model")


@pytest.fixture(scope="module")
def s1_baseline():
    return _run("s1", False, "none")


def test_s1_eso_mpc_reaches_the_setpoint(s1_eso):
    res = s1_eso
    np.testing.assert_allclose(res.ref_pos[-1], [1.0, 2.0, -3.0, 0.0])
    assert res.final_error() < 0.05
    assert res.rms(last=10.0) < 0.05
    # every solve succeeded and the MPC solved every 5th master step
    assert np.all(res.status == MpcStatus.SOLVED)
    assert res.solved.sum() == 801
    # the rotor limits hold and the soft tilt limit is respected up to a small violation
    assert np.abs(res.omega).max() <= PARAMS.omega_max
    assert np.abs(res.x[:, 3:5]).max() < 0.35 * 1.05


def test_s1_baseline_is_at_least_three_times_worse(s1_eso, s1_baseline):
    assert s1_baseline.rms(last=10.0) >= 3.0 * s1_eso.rms(last=10.0)
    np.testing.assert_array_equal(s1_baseline.dhat, 0.0)


def test_s1_eso_tracks_the_matched_disturbances(s1_eso):
    """Over the last 10 s the estimates on w' p' q' r' follow the applied F/m and M/J (lag and tilt aside)."""
    res = s1_eso
    J = np.array([PARAMS.Jxx, PARAMS.Jyy, PARAMS.Jzz])
    applied = np.column_stack([res.disturbance[:, 2] / PARAMS.m, res.disturbance[:, 3:6] / J])
    tail = res.t >= 30.0
    err = np.abs(res.dhat[tail][:, 2:6] - applied[tail])
    # amplitudes 0.27 m/s² and 0.5 rad/s²; the 6/18 rad/s observer lags a 0.5-0.8 rad/s sine a little
    assert err.max() < 0.1


def test_s2_eso_mpc_follows_the_helix():
    res = _run("s2", True, "model")
    assert res.rms() <= 0.10
    assert np.all(res.status == MpcStatus.SOLVED)
    # after the ramps (t >= 25 s) the disturbances are constant: the estimates match them
    J = np.array([PARAMS.Jxx, PARAMS.Jyy, PARAMS.Jzz])
    applied = np.concatenate([[-1.0 / PARAMS.m], np.array([2.0, 3.0, 4.0])])
    np.testing.assert_allclose(res.dhat[-1, 2:6], applied, rtol=0.05)
    np.testing.assert_allclose(res.disturbance[-1, 3:6] / J, [2.0, 3.0, 4.0], rtol=1e-12)


def test_s2_eso6_mpc_stays_stable_under_the_held_disturbances():
    """6 channels, mode 'model', rigid body: the held yaw disturbance makes the gyroscopic coupling
    Jrw Ω_r large; at 6/18 rad/s a slow oscillation grows (8 cm by 60 s), at 10/20 rad/s the error must not grow."""
    res = _run("s2", True, "model", channels=6, duration=90.0, bandwidths=(10.0, 20.0))
    e = np.linalg.norm(res.position_error(), axis=1)
    early = np.sqrt(np.mean(e[(res.t >= 40.0) & (res.t < 50.0)] ** 2))
    late = np.sqrt(np.mean(e[res.t >= 80.0] ** 2))
    assert late <= 0.01
    assert late <= 2.0 * early + 1e-4
