"""Rotations of the ZXY Euler convention (DESIGN.md section 1).

Body-to-inertial rotation R = Rz(psi) Rx(phi) Ry(theta) (active rotations), angles in rad;
body angular rates omega_b = (p, q, r) in rad/s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["euler_rate_matrix", "euler_rates", "rotation_matrix", "skew"]


def skew(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross-product matrix: skew(a) @ b == a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation_matrix(phi: float, theta: float, psi: float) -> NDArray[np.float64]:
    """R = Rz(psi) Rx(phi) Ry(theta): body-frame vectors to inertial (z up)."""
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(psi), np.cos(psi)
    return np.array(
        [
            [ct * cp - sf * st * sp, -cf * sp, st * cp + sf * ct * sp],
            [ct * sp + sf * st * cp, cf * cp, st * sp - sf * ct * cp],
            [-cf * st, sf, cf * ct],
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> NDArray[np.float64]:
    """W(phi, theta) with omega_b = W d/dt[phi theta psi] (erratum of the paper's eq. 7)."""
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    return np.array([[ct, 0.0, -cf * st], [0.0, 1.0, sf], [st, 0.0, cf * ct]])


def euler_rates(phi: float, theta: float, omega_b: NDArray[np.float64]) -> NDArray[np.float64]:
    """d/dt[phi theta psi] = W^-1 omega_b, rad/s; singular at phi = ±90°."""
    p, q, r = omega_b
    st, ct = np.sin(theta), np.cos(theta)
    cf = np.cos(phi)
    tf = np.tan(phi)
    # phi' = cθ p + sθ r;  theta' = q + tφ (sθ p - cθ r);  psi' = (-sθ p + cθ r) / cφ
    return np.array([ct * p + st * r, q + tf * (st * p - ct * r), (-st * p + ct * r) / cf])
