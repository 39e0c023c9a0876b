"""Extended-state observer: observability, pole placement, convergence on the linear and nonlinear plant."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from components.errors import InputError, ParameterError
from components.integrators import PlantSimulator
from components.linearization import DISTURBANCE_ROWS, discretize, extended_model, hover_linearization
from components.observer import ExtendedStateObserver
from components.params import vehicle_params
from components.plant import hover_state, omega_from_nu, pack_input, state_derivative

PARAMS = vehicle_params("table1")


@pytest.mark.parametrize("channels", (4, 6))
@pytest.mark.parametrize("psi0", (0.0, 1.3))
def test_extended_model_is_observable(channels, psi0):
    model = hover_linearization(PARAMS, psi0=psi0, channels=channels)
    Ae, _, Ce = extended_model(model)
    n = 12 + channels
    assert np.linalg.matrix_rank(control.obsv(Ae, Ce)) == n
    # the discrete current-estimator pair (Ad, C Ad) as well
    Ad, _ = discretize(Ae, np.zeros((n, 1)), 0.01)
    assert np.linalg.matrix_rank(control.obsv(Ad, Ce @ Ad)) == n
    # measuring the angles only loses the positions: the rank test can fail
    assert np.linalg.matrix_rank(control.obsv(Ae, Ce[3:6])) < n


@pytest.mark.parametrize(("channels", "extended"), [(4, True), (6, True), (4, False)])
@pytest.mark.parametrize("spread", (0.0, 0.1))
@pytest.mark.parametrize("order", (1, 2))
def test_placed_poles_are_where_asked(channels, extended, spread, order):
    obs = ExtendedStateObserver(PARAMS, channels=channels, extended=extended, bandwidth_position=(5, 6, 7),
                                bandwidth_attitude=(15, 18, 20), spread=spread, disturbance_order=order)
    for h in (0.01, 0.02):
        g = obs.gains(h, psi0=0.8)
        n = 12 + (order * channels if extended else 0)
        assert g.L.shape == (n, 6)
        # asked: exp(-λ h) with λ = ω (1 + spread j) per chain
        lam = -np.log(g.poles.real) / h
        assert np.all(np.abs(g.poles.imag) == 0)
        expected = []
        rows = DISTURBANCE_ROWS[channels] if extended else ()
        for w, row in zip((15, 18, 20, 5, 6, 7), (9, 10, 11, 6, 7, 8), strict=True):
            nc = 2 + order if row in rows else 2
            expected += [w * (1 + spread * (j - (nc - 1) / 2)) for j in range(nc)]
        np.testing.assert_allclose(np.sort(lam), np.sort(expected), rtol=1e-12)
        err = g.Ad - g.L @ g.C @ g.Ad
        # characteristic polynomial (well conditioned even for repeated poles)
        np.testing.assert_allclose(np.poly(err), np.poly(g.poles), atol=1e-9)
        if spread > 0:
            eig = np.sort_complex(np.linalg.eigvals(err))
            np.testing.assert_allclose(eig, np.sort_complex(g.poles.astype(complex)), atol=1e-9)


def test_gains_follow_the_step_size_and_are_cached():
    obs = ExtendedStateObserver(PARAMS, channels=6)
    g1 = obs.gains(0.01)
    g2 = obs.gains(0.02)
    assert obs.gains(0.01) is g1
    assert not np.allclose(g1.L, g2.L)
    y = np.zeros(6)
    omega = np.full(4, PARAMS.hover_omega)
    obs.step(y, omega, 0.01)
    obs.step(y, omega, 0.02)
    assert (0.02, 0.0) in obs._cache


def test_kalman_gain_solves_the_riccati_equation():
    obs = ExtendedStateObserver(PARAMS, channels=6, method="kalman")
    g = obs.gains(0.01)
    Qd = np.diag(obs.process_noise) * 0.01
    Rm = np.diag(obs.measurement_noise)
    P = scipy.linalg.solve_discrete_are(g.Ad.T, g.C.T, Qd, Rm)
    L = P @ g.C.T @ np.linalg.inv(g.C @ P @ g.C.T + Rm)
    np.testing.assert_allclose(g.L, L, rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(np.linalg.eigvals(g.Ad - g.L @ g.C @ g.Ad))) < 1.0


@pytest.mark.parametrize("channels", (4, 6))
@pytest.mark.parametrize("method", ("bandwidth", "kalman"))
def test_converges_on_the_linear_plant_with_constant_disturbance(channels, method):
    """Linear plant discretised independently (scipy expm of [[Ae, Be], [0, 0]]), random inputs."""
    psi0, h = 0.7, 0.01
    model = hover_linearization(PARAMS, psi0=psi0, channels=channels)
    Ae, Be, _ = extended_model(model)
    n = Ae.shape[0]
    M = np.zeros((n + 4, n + 4))
    M[:n, :n], M[:n, n:] = Ae, Be
    E = scipy.linalg.expm(M * h)
    Phi, Gam = E[:n, :n], E[:n, n:]
    rng = np.random.default_rng(11)
    d = rng.normal(scale=0.3, size=channels)
    z = np.concatenate([hover_state(psi0, (1.0, -2.0, -3.0)), d])
    z[6:12] = rng.normal(scale=0.2, size=6)
    obs = ExtendedStateObserver(PARAMS, channels=channels, method=method, psi0=psi0, track_yaw=False)
    dnu = np.zeros(4)
    for _ in range(600):
        # y_k from the plant, the input applied over the last step
        obs.step(z[0:6], omega_from_nu(PARAMS.hover_nu + dnu), h)
        dnu = rng.normal(scale=2.0, size=4)
        z = Phi @ z + Gam @ dnu
    xhat, dhat = obs.step(z[0:6], omega_from_nu(PARAMS.hover_nu + dnu), h)
    np.testing.assert_allclose(xhat, z[0:12], atol=1e-6)
    d6 = np.zeros(6)
    d6[np.array(DISTURBANCE_ROWS[channels]) - 6] = d
    np.testing.assert_allclose(dhat, d6, atol=1e-6)


def test_converges_to_the_lumped_disturbance_on_the_nonlinear_plant():
    """Nonlinear plant held near hover by LQR on the true state under constant force and torque.

    At the closed-loop steady state the observer's only fixed point has dhat equal to the lumped
    disturbance d = [f(x, u, F, M) - A x - B dnu]_(accelerations) of its own linear model.
    """
    h = 0.01
    model = hover_linearization(PARAMS, psi0=0.0, channels=6)
    Ad, Bd = discretize(model.A, model.B, h)
    K, _, _ = control.dlqr(Ad, Bd, np.diag([4, 4, 4, 2, 2, 2, 2, 2, 2, .2, .2, .2]), 2e-4 * np.eye(4))
    force, torque = np.array([0.1, -0.08, 0.3]), np.array([0.01, -0.008, 0.02])
    obs = ExtendedStateObserver(PARAMS, channels=6)
    sim = PlantSimulator(PARAMS, x0=hover_state(0.0, (0.2, -0.1, 0.1)))
    omega = np.full(4, PARAMS.hover_omega)
    for _ in range(2500):
        xhat, dhat = obs.step(sim.x[0:6], sim.omega_applied, h)
        omega = omega_from_nu(PARAMS.hover_nu - K @ sim.x)
        sim.step(h, omega, force, torque)
    xhat, dhat = obs.step(sim.x[0:6], sim.omega_applied, h)
    x = sim.x
    lin = hover_linearization(PARAMS, psi0=obs.linearization_yaw, channels=6)
    f = state_derivative(0.0, x, pack_input(sim.omega_applied, force, torque), PARAMS)
    dnu = sim.omega_applied * np.abs(sim.omega_applied) - PARAMS.hover_nu
    d_lumped = (f - lin.A @ x - lin.B @ dnu)[6:12]
    # the lumped disturbance differs from the external one (tilt nonlinearity): the test sees the difference
    assert np.abs(d_lumped[0:3] - force / PARAMS.m).max() > 1e-3
    np.testing.assert_allclose(dhat, d_lumped, atol=1e-6)
    np.testing.assert_allclose(xhat, x, atol=1e-6)


def test_baseline_has_no_disturbance_estimate_and_bad_inputs_are_named():
    obs = ExtendedStateObserver(PARAMS, extended=False)
    obs.step(np.zeros(6), np.zeros(4), 0.01)
    _, dhat = obs.step(np.full(6, 0.1), np.zeros(4), 0.01)
    np.testing.assert_array_equal(dhat, 0.0)
    with pytest.raises(InputError, match="'y'"):
        obs.step(np.zeros(5), np.zeros(4), 0.01)
    with pytest.raises(InputError, match="'omega'"):
        obs.step(np.zeros(6), np.array([0, 0, np.nan, 0]), 0.01)
    with pytest.raises(ParameterError, match="did you mean 'kalman'"):
        ExtendedStateObserver(PARAMS, method="kalmann")


@pytest.mark.parametrize(("y", "omega", "name"), [
    (np.zeros(5), np.zeros(4), "'y' must have 6 values"),
    (None, np.zeros(4), "'y' must have 6 values"),
    (["a"] * 6, np.zeros(4), "'y' must have 6 values"),
    (np.zeros((6, 2)), np.zeros(4), "'y' must have 6 values"),
    (np.zeros(6), np.zeros(3), "'omega' must have 4 values"),
    (np.zeros(6), [[0.0] * 4], "'omega' must have 4 values"),
    (np.zeros(6), 3.0, "'omega' must have 4 values"),
])
def test_an_input_of_the_wrong_shape_is_named_and_leaves_the_estimate_alone(y, omega, name):
    obs = ExtendedStateObserver(PARAMS, channels=4)
    obs.step(np.full(6, 0.1), np.full(4, PARAMS.hover_omega), 0.01)
    before = obs.step(np.full(6, 0.2), np.full(4, PARAMS.hover_omega), 0.01)
    with pytest.raises(InputError, match=name):
        obs.step(y, omega, 0.01)
    twin = ExtendedStateObserver(PARAMS, channels=4)
    twin.step(np.full(6, 0.1), np.full(4, PARAMS.hover_omega), 0.01)
    twin.step(np.full(6, 0.2), np.full(4, PARAMS.hover_omega), 0.01)
    np.testing.assert_array_equal(obs.xhat, before[0])
    for k in range(2):  # the next steps as if the bad call had not been made (a twin that never saw it)
        y_k, omega_k = np.full(6, 0.3 + k), np.full(4, PARAMS.hover_omega * (1 + 0.1 * k))
        for a, b in zip(obs.step(y_k, omega_k, 0.01), twin.step(y_k, omega_k, 0.01), strict=True):
            np.testing.assert_array_equal(a, b)


def test_finite_inputs_whose_sum_overflows_are_taken_and_non_finite_ones_named():
    """The finiteness check sums the inputs: finite values whose sum overflows are not refused (nor raise
    OverflowError), a NaN or an infinity is named, wherever it is."""
    obs = ExtendedStateObserver(PARAMS, channels=4)
    obs.step(np.zeros(6), np.full(4, PARAMS.hover_omega), 0.01)
    xhat, _ = obs.step(np.array([1e308, 1e308, 0, 0, 0, 0]), np.full(4, PARAMS.hover_omega), 0.01)
    assert xhat.shape == (12,)
    for y, omega, name in ((np.array([0, 0, np.inf, 0, 0, 0]), np.zeros(4), "'y'"),
                           (np.zeros(6), np.array([1e308, -np.inf, 0, 0]), "'omega'")):
        with pytest.raises(InputError, match=name):
            obs.step(y, omega, 0.01)


@pytest.mark.parametrize("channels", (4, 6))
def test_fused_update_equals_predict_then_correct_across_the_yaw_wrap(channels):
    """z <- M [z; dnu; y] against z⁻ = Ad z + Bu dnu, z = z⁻ + L (y - C z⁻) with the yaw innovation wrapped."""
    obs = ExtendedStateObserver(PARAMS, channels=channels, track_yaw=False, psi0=np.pi)
    g = obs.gains(0.01, np.pi)
    rng = np.random.default_rng(3)
    y = np.zeros(6)
    y[5] = np.pi - 0.004
    obs.step(y, np.full(4, PARAMS.hover_omega), 0.01)
    z = np.concatenate([y, np.zeros(6 + channels)])
    for k in range(40):
        # the measured yaw crosses +pi and is reported wrapped to (-pi, pi]
        psi = np.pi - 0.004 + 0.0003 * k
        y = np.concatenate([rng.normal(scale=0.01, size=5), [np.arctan2(np.sin(psi), np.cos(psi))]])
        omega = PARAMS.hover_omega + rng.normal(scale=0.3, size=4)
        xhat, dhat = obs.step(y, omega, 0.01)
        z_pred = g.Ad @ z + g.Bu @ (omega * np.abs(omega) - PARAMS.hover_nu)
        innov = y - z_pred[0:6]
        innov[5] = np.arctan2(np.sin(innov[5]), np.cos(innov[5]))
        z = z_pred + g.L @ innov
        np.testing.assert_allclose(xhat, z[0:12], rtol=1e-12, atol=1e-12)
        rows = np.array(DISTURBANCE_ROWS[channels]) - 6
        np.testing.assert_allclose(dhat[rows], z[12:], rtol=1e-12, atol=1e-12)
    # the estimate's yaw is continuous across the wrap (no 2 pi jump)
    assert xhat[5] > np.pi


@pytest.mark.parametrize("channels", (4, 6))
def test_the_rotor_input_is_numpys_product_bit_for_bit(channels):
    """The step's dnu = Ω|Ω| - nu0, computed on Python floats, equals numpy's ufuncs bit for bit: the update
    equals z <- M [z; Ω*|Ω| - nu0; y] with numpy's arithmetic and the same product, for rotor speeds of both
    signs (reversed rotors: Ω|Ω| < 0)."""
    obs = ExtendedStateObserver(PARAMS, channels=channels, track_yaw=False)
    g = obs.gains(0.01, 0.0)
    rng = np.random.default_rng(11)
    y = rng.normal(scale=0.01, size=6)
    obs.step(y, np.full(4, PARAMS.hover_omega), 0.01)
    z = np.concatenate([y, np.zeros(6 + channels)])
    for _ in range(200):
        y = rng.normal(scale=0.01, size=6)
        omega = rng.normal(scale=3.0 * PARAMS.hover_omega, size=4)   # some reversed
        xhat, dhat = obs.step(y, omega, 0.01)
        z = np.dot(g.M, np.concatenate([z, np.multiply(omega, np.abs(omega)) - PARAMS.hover_nu, y]))
        assert np.array_equal(xhat, z[0:12])
        rows = np.array(DISTURBANCE_ROWS[channels]) - 6
        assert np.array_equal(dhat[rows], z[12:])


def _linear_run(obs, d_of_t, row, T=8.0, h=0.01):
    """The linear plant (hover model, exact ZOH) with a lumped disturbance d(t) on state row ``row``,
    held over each step; returns times and the estimate error dhat - d on that channel."""
    model = hover_linearization(PARAMS, channels=6)
    Ad, B = discretize(model.A, np.hstack([model.B, np.eye(12)]), h)
    # rotors held at hover (dnu = 0): only the disturbance moves the state
    Bw = B[:, 4:]
    x = np.zeros(12)
    omega = np.full(4, PARAMS.hover_omega)
    n = round(T / h)
    err = np.empty(n)
    obs.step(x[0:6], omega, h)
    for k in range(n):
        # the disturbance at the middle of the step: the held value whose ZOH matches a ramp exactly
        w = np.zeros(12)
        w[row] = d_of_t((k + 0.5) * h)
        x = Ad @ x + Bw @ w
        _, dhat = obs.step(x[0:6], omega, h)
        err[k] = dhat[row - 6] - d_of_t((k + 1) * h)
    return np.arange(1, n + 1) * h, err


@pytest.mark.parametrize("row", (8, 11))
def test_disturbance_rate_state_removes_the_ramp_lag(row):
    """On a ramp d = ρ t the constant-disturbance ESO lags by 3ρ/ω (chain (s + ω)³); the rate ESO does not."""
    rho, w = 0.5, 15.0
    kw = dict(channels=4, bandwidth_position=w, bandwidth_attitude=w, track_yaw=False)
    t, e1 = _linear_run(ExtendedStateObserver(PARAMS, **kw), lambda t: rho * t, row)
    _, e2 = _linear_run(ExtendedStateObserver(PARAMS, disturbance_order=2, **kw), lambda t: rho * t, row)
    late = t > 4.0
    # continuous-time steady lag -(3 ρ / ω); the discrete observer (ω h = 0.15) within a few per cent
    np.testing.assert_allclose(e1[late], -3.0 * rho / w, rtol=0.05)
    assert np.max(np.abs(e2[late])) < 1e-3 * 3.0 * rho / w


def test_disturbance_rate_state_tracks_a_sine_with_less_lag_and_reports_the_rate():
    amp, f, w = 0.5, 0.8, 18.0
    kw = dict(channels=4, bandwidth_position=6.0, bandwidth_attitude=w, track_yaw=False)
    obs2 = ExtendedStateObserver(PARAMS, disturbance_order=2, **kw)
    t, e1 = _linear_run(ExtendedStateObserver(PARAMS, **kw), lambda t: amp * np.sin(f * t), 9)
    _, e2 = _linear_run(obs2, lambda t: amp * np.sin(f * t), 9)
    late = t > 3.0
    rms1, rms2 = np.sqrt(np.mean(e1[late] ** 2)), np.sqrt(np.mean(e2[late] ** 2))
    # lag of the constant model ≈ amp f 3/ω (first order in f/ω); the rate model's is second order in f/ω
    assert rms1 == pytest.approx(amp * f * 3.0 / w / np.sqrt(2.0), rel=0.1)
    assert rms2 < 0.25 * rms1
    # its rate estimate follows d' = amp f cos(f t) (roll channel: dhat_rate[3])
    rate = obs2.dhat_rate[3]
    assert rate == pytest.approx(amp * f * np.cos(f * t[-1]), abs=0.05 * amp * f)
    assert obs2.gains(0.01).L.shape == (12 + 8, 6)


def test_kalman_variant_tuned_from_the_realistic_sensor_suite():
    """R from the suite's channels (held samples, Gauss-Markov correlation), and gains that follow it."""
    from components.observer import measurement_noise_from_sensors
    from components.sensors import sensor_suite

    suite = sensor_suite("realistic")
    h = 0.01
    R = measurement_noise_from_sensors(suite, h)
    # x: 1 cm Gauss-Markov noise, tau 1 s: 2 tau / h steps;  z: (2 mm)² + (2 mm)²/12 held over 40 ms
    assert R[0] == pytest.approx(0.01**2 * 2.0 / h, rel=1e-12)
    assert R[2] == pytest.approx((0.002**2 + 0.002**2 / 12.0) * 0.04 / h, rel=1e-12)
    assert R[5] == pytest.approx(suite["psi"].noise_std ** 2, rel=1e-12)
    # an exact channel keeps the floor
    assert measurement_noise_from_sensors({}, h)[0] == 1e-12
    obs = ExtendedStateObserver(PARAMS, channels=6, method="kalman", measurement_noise=R)
    g = obs.gains(h)
    assert np.max(np.abs(np.linalg.eigvals(g.Ad - g.L @ g.C @ g.Ad))) < 1.0
    # the noisy, correlated horizontal fixes are trusted less than the depth sensor
    assert g.L[0, 0] < 0.5 * g.L[2, 2]
    with pytest.raises(ParameterError, match="unknown channels"):
        measurement_noise_from_sensors({"depth": suite["z"]}, h)
