"""Nonlinear 6-DOF dynamics of the quadrotor-like UUV (DESIGN.md sections 1-2), as pure functions.

State ``x`` (12,), in this order: ``x y z phi theta psi u v w p q r``: inertial position (m, z up),
ZXY Euler angles (rad), **inertial** velocity (m/s), body angular rates (rad/s).

Input ``u`` (10,) of :func:`state_derivative`: ``omega[0:4]`` rotor speeds (rad/s, already
saturated by the caller if wanted), ``force[4:7]`` external force (N, inertial frame),
``torque[7:10]`` external moment (N·m, body frame).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .params import HydroParams, VehicleParams
from .rotation import euler_rates, rotation_matrix

__all__ = [
    "INPUT_NAMES",
    "STATE_NAMES",
    "buoyancy_moment",
    "gyro_moment",
    "hover_state",
    "mixer",
    "mixer_matrix",
    "nu_from_omega",
    "omega_from_nu",
    "pack_input",
    "saturate_omega",
    "state_derivative",
]

STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
"""State order of DESIGN.md section 1."""
INPUT_NAMES: tuple[str, ...] = (
    "omega1", "omega2", "omega3", "omega4", "Fx", "Fy", "Fz", "Mx", "My", "Mz",
)
"""Input order of :func:`state_derivative`."""

_E3 = np.array([0.0, 0.0, 1.0])


def pack_input(
    omega: NDArray[np.float64],
    force: NDArray[np.float64] | None = None,
    torque: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Concatenate rotor speeds (4, rad/s), inertial force (3, N) and body torque (3, N·m)."""
    u = np.zeros(10)
    u[0:4] = omega
    if force is not None:
        u[4:7] = force
    if torque is not None:
        u[7:10] = torque
    return u


def nu_from_omega(omega: NDArray[np.float64]) -> NDArray[np.float64]:
    """nu_i = Ω_i |Ω_i| (reversible thrusters), rad²/s²."""
    omega = np.asarray(omega, dtype=float)
    return omega * np.abs(omega)


def omega_from_nu(nu: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of :func:`nu_from_omega`: Ω_i = sign(nu_i) sqrt(|nu_i|), rad/s."""
    nu = np.asarray(nu, dtype=float)
    return np.sign(nu) * np.sqrt(np.abs(nu))


def saturate_omega(omega: NDArray[np.float64], params: VehicleParams) -> NDArray[np.float64]:
    """Clip rotor speeds to [-omega_max, omega_max], rad/s."""
    return np.clip(omega, -params.omega_max, params.omega_max)


def mixer_matrix(params: VehicleParams) -> NDArray[np.float64]:
    """M (4x4) with [T, tau_x, tau_y, tau_z] = M nu ('+' frame, rotors 1,3 spin about +z_b)."""
    kf, km, arm = params.Kf, params.Km, params.l
    # T = Kf Σ nu_i;  tau_x = l Kf (nu2 - nu4);  tau_y = l Kf (nu3 - nu1);  tau_z = Km (-nu1 + nu2 - nu3 + nu4)
    return np.array(
        [
            [kf, kf, kf, kf],
            [0.0, arm * kf, 0.0, -arm * kf],
            [-arm * kf, 0.0, arm * kf, 0.0],
            [-km, km, -km, km],
        ]
    )


def mixer(omega: NDArray[np.float64], params: VehicleParams) -> tuple[float, NDArray[np.float64]]:
    """Thrust T (N, along +z_b) and rotor torques tau (3, N·m, body) from rotor speeds (rad/s)."""
    wrench = mixer_matrix(params) @ nu_from_omega(omega)
    return float(wrench[0]), wrench[1:4]


def gyro_moment(omega_b: NDArray[np.float64], omega: NDArray[np.float64], params: VehicleParams) -> NDArray[np.float64]:
    """Rotor gyroscopic moment, body frame, N·m."""
    p, q = omega_b[0], omega_b[1]
    # Omega_r = Ω1 - Ω2 + Ω3 - Ω4;  M_gyro = Jrw Omega_r [-q, p, 0]
    omega_r = omega[0] - omega[1] + omega[2] - omega[3]
    return params.Jrw * omega_r * np.array([-q, p, 0.0])


def buoyancy_moment(phi: float, theta: float, params: VehicleParams) -> NDArray[np.float64]:
    """Moment of buoyancy about the centre of gravity, body frame, N·m (ZXY form).

    M_B = r_B x (R^T B e3) with r_B = (x_b, y_b, z_b) fixed in the body.
    """
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    xb, yb, zb = params.x_b, params.y_b, params.z_b
    b = params.buoyancy
    # M_B = B [y_b cφcθ - z_b sφ;  -z_b cφsθ - x_b cφcθ;  x_b sφ + y_b cφsθ]
    return b * np.array([yb * cf * ct - zb * sf, -zb * cf * st - xb * cf * ct, xb * sf + yb * cf * st])


def hover_state(psi: float = 0.0, position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
    """Hover state at yaw ``psi`` (rad) and a position (m): level, at rest."""
    x = np.zeros(12)
    x[0:3] = position
    x[5] = psi
    return x


def state_derivative(
    t: float,
    x: NDArray[np.float64],
    u: NDArray[np.float64],
    params: VehicleParams,
    hydro: HydroParams | None = None,
) -> NDArray[np.float64]:
    """x' = f(t, x, u) of the UUV (DESIGN.md section 2).

    Parameters
    ----------
    t : float
        Time, s (the dynamics are autonomous; kept for the f(t, x, u, params) signature).
    x : (12,) state, see the module docstring.
    u : (10,) input, see :func:`pack_input`. Rotor speeds are used as given (no saturation).
    params : VehicleParams
    hydro : HydroParams, optional
        Hydrodynamics (added mass, damping, current); ``None`` or disabled gives the rigid body.

    Returns
    -------
    (12,) time derivative of ``x`` in the same units per second.
    """
    del t
    phi, theta, psi = x[3], x[4], x[5]
    vel = x[6:9]
    omega_b = x[9:12]
    omega = u[0:4]
    force_ext = u[4:7]
    torque_ext = u[7:10]

    R = rotation_matrix(phi, theta, psi)
    thrust, tau = mixer(omega, params)
    moments = tau + gyro_moment(omega_b, omega, params) + buoyancy_moment(phi, theta, params) + torque_ext
    J = np.array([params.Jxx, params.Jyy, params.Jzz])

    dx = np.empty(12)
    dx[0:3] = vel
    dx[3:6] = euler_rates(phi, theta, omega_b)

    if hydro is None or not hydro.enabled:
        # m v' = (rho g V - m g) e3 + R T e3 + F_ext
        dx[6:9] = ((params.buoyancy - params.m * params.g) * _E3 + thrust * R[:, 2] + force_ext) / params.m
        # J omega' = -omega x (J omega) + tau + M_gyro + M_B + M_ext
        dx[9:12] = (-np.cross(omega_b, J * omega_b) + moments) / J
        return dx

    dx[6:12] = _hydro_accelerations(R, vel, omega_b, thrust, moments, force_ext, J, params, hydro)
    return dx


def _hydro_accelerations(
    R: NDArray[np.float64],
    vel: NDArray[np.float64],
    omega_b: NDArray[np.float64],
    thrust: float,
    moments: NDArray[np.float64],
    force_ext: NDArray[np.float64],
    J: NDArray[np.float64],
    params: VehicleParams,
    hydro: HydroParams,
) -> NDArray[np.float64]:
    """Accelerations (inertial u' v' w', body p' q' r') with added mass, damping and current.

    Body-frame Kirchhoff form with relative velocity v_r = R^T (v - v_c) and constant current:
      (m + A_t) v_b' = -m ω x v_b - ω x (A_t v_r) - A_t (ω x v_cb) - D_t(v_r) + F_b
      (J + A_r) ω'   = -ω x (J ω) - ω x (A_r ω) - v_r x (A_t v_r) - D_r(ω) + moments
    where v_b = R^T v, v_cb = R^T v_c, F_b = R^T[(B - m g) e3 + F_ext] + T e3. The term -v_r x (A_t v_r)
    is the Munk moment. With D = 0 and v_c = 0 kinetic energy and the Kirchhoff impulses are conserved.
    """
    added = np.asarray(hydro.added_mass)
    lin = np.asarray(hydro.linear_damping)
    quad = np.asarray(hydro.quadratic_damping)
    a_t, a_r = added[0:3], added[3:6]

    v_b = R.T @ vel
    v_cb = R.T @ np.asarray(hydro.current)
    v_r = v_b - v_cb

    # D(ν_r) ν_r = (D_lin + D_quad |ν_r|) ν_r, per axis
    damp_t = (lin[0:3] + quad[0:3] * np.abs(v_r)) * v_r
    damp_r = (lin[3:6] + quad[3:6] * np.abs(omega_b)) * omega_b

    f_b = R.T @ ((params.buoyancy - params.m * params.g) * _E3 + force_ext) + thrust * _E3
    # (m + A_t) v_b' = -m ω x v_b - ω x (A_t v_r) - A_t (ω x v_cb) - D_t + F_b
    vb_dot = (
        -params.m * np.cross(omega_b, v_b) - np.cross(omega_b, a_t * v_r) - a_t * np.cross(omega_b, v_cb) - damp_t + f_b
    ) / (params.m + a_t)
    # (J + A_r) ω' = -ω x (J ω) - ω x (A_r ω) - v_r x (A_t v_r) - D_r + moments
    w_dot = (
        -np.cross(omega_b, J * omega_b) - np.cross(omega_b, a_r * omega_b) - np.cross(v_r, a_t * v_r) - damp_r + moments
    ) / (J + a_r)

    acc = np.empty(6)
    # v = R v_b  =>  v' = R (v_b' + ω x v_b)
    acc[0:3] = R @ (vb_dot + np.cross(omega_b, v_b))
    acc[3:6] = w_dot
    return acc
