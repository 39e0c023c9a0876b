"""Oracle tests of the nonlinear plant: equilibria, kinematics, conservation laws."""

from __future__ import annotations

import numpy as np
import pytest

from components.integrators import integrate_fixed
from components.params import PARAMETER_SETS, HydroParams, VehicleParams, vehicle_params
from components.plant import (
    buoyancy_moment,
    hover_state,
    mixer,
    mixer_matrix,
    nu_from_omega,
    omega_from_nu,
    pack_input,
    state_derivative,
)
from components.rotation import euler_rate_matrix, euler_rates, rotation_matrix, skew

YAWS = [0.0, 0.7, -2.1, np.pi]


@pytest.mark.parametrize("set_name", sorted(PARAMETER_SETS))
@pytest.mark.parametrize("psi", YAWS)
def test_hover_is_an_equilibrium(set_name: str, psi: float) -> None:
    params = vehicle_params(set_name)
    x = hover_state(psi, position=(0.3, -1.0, -3.0))
    u = pack_input(np.full(4, params.hover_omega))
    assert np.max(np.abs(state_derivative(0.0, x, u, params))) < 1e-12


def test_hover_speed_matches_design() -> None:
    params = vehicle_params("table1")
    # DESIGN.md section 3: hover Omega0 = 4.58 rad/s, apparent gravity 1.200 m/s²
    assert params.hover_omega == pytest.approx(4.58, abs=5e-3)
    assert params.apparent_gravity == pytest.approx(1.200, abs=1e-3)


def test_mixer_matches_rotor_geometry() -> None:
    """Sum of per-rotor thrusts and of r_i x F_i plus reaction moments ('+' frame)."""
    params = vehicle_params()
    rng = np.random.default_rng(1)
    omega = rng.uniform(-15, 15, 4)
    nu = nu_from_omega(omega)
    arms = params.l * np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    spin = np.array([1.0, -1.0, 1.0, -1.0])  # rotors 1, 3 about +z_b
    thrust = params.Kf * nu.sum()
    torque = np.zeros(3)
    for i in range(4):
        force_i = np.array([0.0, 0.0, params.Kf * nu[i]])
        # a rotor spinning about +z_b drives the body with the reaction -Km nu e3
        torque += np.cross(arms[i], force_i) - spin[i] * params.Km * nu[i] * np.array([0.0, 0.0, 1.0])
    t_mix, tau_mix = mixer(omega, params)
    assert t_mix == pytest.approx(thrust, rel=1e-14)
    np.testing.assert_allclose(tau_mix, torque, atol=1e-14)
    np.testing.assert_allclose(omega_from_nu(nu), omega, rtol=1e-14)
    assert np.linalg.matrix_rank(mixer_matrix(params)) == 4


def test_buoyancy_moment_is_cross_product() -> None:
    params = vehicle_params(x_b=0.003, y_b=-0.004, z_b=0.01)
    rng = np.random.default_rng(2)
    for _ in range(10):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        R = rotation_matrix(phi, theta, psi)
        r_b = np.array([params.x_b, params.y_b, params.z_b])
        expected = np.cross(r_b, R.T @ np.array([0.0, 0.0, params.buoyancy]))
        np.testing.assert_allclose(buoyancy_moment(phi, theta, params), expected, atol=1e-15)


def test_rotation_is_zxy_product_and_orthonormal() -> None:
    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rz(a: float) -> np.ndarray:
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    rng = np.random.default_rng(3)
    for _ in range(10):
        phi, theta, psi = rng.uniform(-3, 3, 3)
        R = rotation_matrix(phi, theta, psi)
        np.testing.assert_allclose(R, rz(psi) @ rx(phi) @ ry(theta), atol=1e-15)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)


def test_euler_rates_agree_with_rotation_derivative() -> None:
    """dR/dt = R skew(omega_b), by central differences along the Euler-rate direction."""
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(20):
        angles = rng.uniform([-1.2, -3, -3], [1.2, 3, 3])
        omega_b = rng.uniform(-2, 2, 3)
        rates = euler_rates(angles[0], angles[1], omega_b)
        dR = (rotation_matrix(*(angles + h * rates)) - rotation_matrix(*(angles - h * rates))) / (2 * h)
        # central difference error ~ h² |R'''| ~ 1e-12 · |rates|³; round-off ~ eps / h ~ 1e-10
        np.testing.assert_allclose(dR, rotation_matrix(*angles) @ skew(omega_b), atol=1e-8)
        np.testing.assert_allclose(euler_rate_matrix(angles[0], angles[1]) @ rates, omega_b, atol=1e-12)


def _rigid(params: VehicleParams, **kw: float) -> VehicleParams:
    return params.replace(**kw)


def _integrate(params: VehicleParams, x0: np.ndarray, u: np.ndarray, t_end: float, dt: float,
               hydro: HydroParams | None = None) -> list[np.ndarray]:
    """States every 0.1 s over [0, t_end] with fixed-step RK4 of step dt."""
    states = [x0.copy()]
    x = x0.copy()
    steps = round(t_end / 0.1)
    for k in range(steps):
        x = integrate_fixed(lambda t, s: state_derivative(t, s, u, params, hydro), 0.1 * k, x, 0.1, dt)
        states.append(x.copy())
    return states


def _random_spin_state(rng: np.random.Generator) -> np.ndarray:
    x = np.zeros(12)
    x[3:6] = rng.uniform(-0.4, 0.4, 3)
    x[9:12] = rng.uniform(-1.5, 1.5, 3)
    return x


def test_free_rotation_conserves_energy_and_angular_momentum() -> None:
    params = _rigid(vehicle_params(), z_b=0.0)
    J = np.diag([params.Jxx, params.Jyy, params.Jzz])
    x0 = _random_spin_state(np.random.default_rng(5))
    states = _integrate(params, x0, np.zeros(10), t_end=3.0, dt=5e-4)
    energy0 = 0.5 * x0[9:12] @ J @ x0[9:12]
    momentum0 = rotation_matrix(*x0[3:6]) @ J @ x0[9:12]
    for x in states:
        energy = 0.5 * x[9:12] @ J @ x[9:12]
        momentum = rotation_matrix(*x[3:6]) @ J @ x[9:12]
        # RK4 with dt = 5e-4 over 3 s: global error ~ (dt·|ω|)^4 ~ 1e-13 relative, far below 1e-9
        assert abs(energy - energy0) <= 1e-9 * energy0
        np.testing.assert_allclose(momentum, momentum0, atol=1e-9 * np.linalg.norm(momentum0))


def test_spinning_rotors_conserve_total_angular_momentum() -> None:
    """R (J omega + h_r), h_r = Jrw Omega_r e3: pins the sign of the gyroscopic moment."""
    params = _rigid(vehicle_params(), z_b=0.0, Jrw=5e-3)  # large rotor inertia: a sharp test of the sign
    J = np.diag([params.Jxx, params.Jyy, params.Jzz])
    omega = np.array([12.0, 3.0, 11.0, 4.0])
    omega_r = omega[0] - omega[1] + omega[2] - omega[3]
    _, tau = mixer(omega, params)
    u = pack_input(omega, torque=-tau)  # cancel the rotor torques: only the gyroscopic moment acts
    h_r = params.Jrw * omega_r * np.array([0.0, 0.0, 1.0])
    x0 = _random_spin_state(np.random.default_rng(6))
    states = _integrate(params, x0, u, t_end=3.0, dt=5e-4)
    total0 = rotation_matrix(*x0[3:6]) @ (J @ x0[9:12] + h_r)
    drift_wrong_sign = 0.0
    for x in states:
        R = rotation_matrix(*x[3:6])
        np.testing.assert_allclose(R @ (J @ x[9:12] + h_r), total0, atol=1e-9 * np.linalg.norm(total0))
        drift_wrong_sign = max(drift_wrong_sign, np.linalg.norm(R @ (J @ x[9:12] - h_r) - rotation_matrix(
            *x0[3:6]) @ (J @ x0[9:12] - h_r)))
    assert drift_wrong_sign > 1e-3  # the opposite sign is not conserved: the test can tell them apart


def test_ideal_fluid_conserves_energy_and_kirchhoff_impulses() -> None:
    """No damping, no current, neutral buoyancy: T, R P and R Π + r x R P are constant."""
    base = vehicle_params()
    params = base.replace(z_b=0.0, V=base.m / base.rho)  # weight = buoyancy, no restoring moment
    hydro = HydroParams(enabled=True, linear_damping=(0.0,) * 6, quadratic_damping=(0.0,) * 6)
    added = np.array(hydro.added_mass)
    m_t = params.m + added[0:3]
    j_t = np.array([params.Jxx, params.Jyy, params.Jzz]) + added[3:6]
    rng = np.random.default_rng(7)
    x0 = _random_spin_state(rng)
    x0[6:9] = rng.uniform(-0.5, 0.5, 3)

    def invariants(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        R = rotation_matrix(*x[3:6])
        v_b = R.T @ x[6:9]
        w = x[9:12]
        P = m_t * v_b
        Pi = j_t * w
        energy = 0.5 * v_b @ P + 0.5 * w @ Pi
        linear = R @ P
        angular = R @ Pi + np.cross(x[0:3], linear)
        return energy, linear, angular

    e0, p0, a0 = invariants(x0)
    for x in _integrate(params, x0, np.zeros(10), t_end=3.0, dt=5e-4, hydro=hydro):
        e, p, a = invariants(x)
        assert abs(e - e0) <= 1e-9 * e0
        np.testing.assert_allclose(p, p0, atol=1e-9 * np.linalg.norm(p0))
        np.testing.assert_allclose(a, a0, atol=1e-9 * (np.linalg.norm(a0) + np.linalg.norm(p0)))


def test_hydrodynamics_with_zero_coefficients_is_the_rigid_body() -> None:
    """Two implementations (inertial form and body Kirchhoff form) agree when A = D = 0."""
    params = vehicle_params()
    hydro = HydroParams(enabled=True, added_mass=(0.0,) * 6, linear_damping=(0.0,) * 6,
                        quadratic_damping=(0.0,) * 6, current=(0.3, -0.2, 0.1))
    rng = np.random.default_rng(8)
    for _ in range(20):
        x = rng.uniform(-1, 1, 12)
        u = pack_input(rng.uniform(-15, 15, 4), rng.uniform(-1, 1, 3), rng.uniform(-0.1, 0.1, 3))
        np.testing.assert_allclose(state_derivative(0, x, u, params, hydro), state_derivative(0, x, u, params),
                                   atol=1e-13)


def test_damping_dissipates_relative_kinetic_energy_in_a_current() -> None:
    """Moving with the current at rest relative to it, damping exerts no force; otherwise it decelerates."""
    params = vehicle_params().replace(z_b=0.0)
    params = params.replace(V=params.m / params.rho)
    current = (0.1, -0.05, 0.0)
    hydro = HydroParams(enabled=True, current=current)
    x = hover_state(0.4)
    x[6:9] = current
    dx = state_derivative(0.0, x, np.zeros(10), params, hydro)
    np.testing.assert_allclose(dx[6:12], 0.0, atol=1e-15)
    x[6:9] = (0.5, 0.0, 0.0)
    dx = state_derivative(0.0, x, np.zeros(10), params, hydro)
    assert dx[6] < 0.0  # drag opposes the relative velocity (0.4 m/s surge)


def _readable_rigid_derivative(x: np.ndarray, u: np.ndarray, params: VehicleParams) -> np.ndarray:
    """DESIGN.md section 2 written with the vector helpers: the second implementation."""
    from components.plant import gyro_moment

    R = rotation_matrix(*x[3:6])
    thrust, tau = mixer(u[0:4], params)
    J = np.array([params.Jxx, params.Jyy, params.Jzz])
    w = x[9:12]
    moments = tau + gyro_moment(w, u[0:4], params) + buoyancy_moment(x[3], x[4], params) + u[7:10]
    dx = np.empty(12)
    dx[0:3] = x[6:9]
    dx[3:6] = euler_rates(x[3], x[4], w)
    dx[6:9] = ((params.buoyancy - params.m * params.g) * np.array([0, 0, 1.0]) + thrust * R @ [0, 0, 1.0]
               + u[4:7]) / params.m
    dx[9:12] = (-np.cross(w, J * w) + moments) / J
    return dx


@pytest.mark.parametrize("set_name", sorted(PARAMETER_SETS))
def test_scalar_derivative_matches_vector_form(set_name: str) -> None:
    params = vehicle_params(set_name, x_b=0.002, y_b=-0.003)
    rng = np.random.default_rng(9)
    for _ in range(50):
        x = rng.uniform(-1.2, 1.2, 12)
        u = pack_input(rng.uniform(-15, 15, 4), rng.uniform(-1, 1, 3), rng.uniform(-0.2, 0.2, 3))
        np.testing.assert_allclose(state_derivative(0.0, x, u, params), _readable_rigid_derivative(x, u, params),
                                   rtol=1e-12, atol=1e-12)


def _vector_hydro_accelerations(x: np.ndarray, u: np.ndarray, params: VehicleParams, hydro: HydroParams) -> np.ndarray:
    """The Kirchhoff form of the plant's docstring written with numpy vectors: the second implementation."""
    from components.plant import gyro_moment

    R = rotation_matrix(*x[3:6])
    thrust, tau = mixer(u[0:4], params)
    e3 = np.array([0.0, 0.0, 1.0])
    J = np.array([params.Jxx, params.Jyy, params.Jzz])
    a = np.array(hydro.added_mass)
    a_t, a_r = a[:3], a[3:]
    lin, quad = np.array(hydro.linear_damping), np.array(hydro.quadratic_damping)
    w = x[9:12]
    v_b = R.T @ x[6:9]
    v_cb = R.T @ np.array(hydro.current)
    v_r = v_b - v_cb
    f_b = R.T @ ((params.buoyancy - params.m * params.g) * e3 + u[4:7]) + thrust * e3
    moments = tau + gyro_moment(w, u[0:4], params) + buoyancy_moment(x[3], x[4], params) + u[7:10]
    vb_dot = (-np.cross(w, params.m * v_b + a_t * v_r) - a_t * np.cross(w, v_cb)
              - (lin[:3] + quad[:3] * np.abs(v_r)) * v_r + f_b) / (params.m + a_t)
    w_dot = (-np.cross(w, (J + a_r) * w) - np.cross(v_r, a_t * v_r) - (lin[3:] + quad[3:] * np.abs(w)) * w
             + moments) / (J + a_r)
    return np.concatenate([R @ (vb_dot + np.cross(w, v_b)), w_dot])


def test_scalar_hydrodynamics_match_vector_form() -> None:
    params = vehicle_params(x_b=0.002, y_b=-0.003)
    hydro = HydroParams(enabled=True, current=(0.1, -0.05, 0.02))
    rng = np.random.default_rng(10)
    for _ in range(50):
        x = rng.uniform(-1.2, 1.2, 12)
        u = pack_input(rng.uniform(-15, 15, 4), rng.uniform(-1, 1, 3), rng.uniform(-0.2, 0.2, 3))
        dx = state_derivative(0.0, x, u, params, hydro)
        np.testing.assert_allclose(dx[6:12], _vector_hydro_accelerations(x, u, params, hydro), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dx[0:6], state_derivative(0.0, x, u, params)[0:6], rtol=1e-15)
