"""Fixed-step Runge-Kutta integration and a small stateful plant simulator.

The simulator integrates :func:`components.plant.state_derivative` over one communication step
with the inputs held (zero-order hold), in ``n = ceil(h / max_step)`` equal RK4 sub-steps. The
error is O(max_step^4) and does not depend on the communication step beyond the input hold.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .params import HydroParams, VehicleParams
from .plant import pack_input, saturate_omega, state_derivative

__all__ = ["PlantSimulator", "integrate_fixed", "rk4_step"]

Dynamics = Callable[[float, NDArray[np.float64]], NDArray[np.float64]]


def rk4_step(f: Dynamics, t: float, x: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """One classical RK4 step of x' = f(t, x) from t to t + h."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = f(t + h, x + h * k3)
    # x_{k+1} = x_k + h/6 (k1 + 2 k2 + 2 k3 + k4)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate_fixed(f: Dynamics, t0: float, x0: NDArray[np.float64], h: float, max_step: float) -> NDArray[np.float64]:
    """Integrate x' = f(t, x) from t0 to t0 + h in ceil(h / max_step) equal RK4 sub-steps."""
    n = max(1, math.ceil(h / max_step - 1e-9))
    dt = h / n
    x = np.array(x0, dtype=float)
    for i in range(n):
        x = rk4_step(f, t0 + i * dt, x, dt)
    return x


class PlantSimulator:
    """The UUV plant with its state, stepped with held inputs.

    Parameters
    ----------
    params : VehicleParams
    hydro : HydroParams, optional
    x0 : (12,) initial state (DESIGN.md state order), default hover at the origin.
    max_step : float
        Largest internal RK4 step, s (default 1 ms).
    saturate : bool
        Clip rotor speeds to ±omega_max before applying them (default True).
    """

    def __init__(
        self,
        params: VehicleParams,
        hydro: HydroParams | None = None,
        x0: NDArray[np.float64] | None = None,
        max_step: float = 1e-3,
        saturate: bool = True,
    ) -> None:
        if not (math.isfinite(max_step) and max_step > 0.0):
            raise InputError(f"PlantSimulator: max_step must be finite and > 0, got {max_step!r}")
        self.params = params
        self.hydro = hydro
        self.max_step = float(max_step)
        self.saturate = saturate
        self.t = 0.0
        self.x = np.zeros(12) if x0 is None else np.array(x0, dtype=float)
        if self.x.shape != (12,) or not np.all(np.isfinite(self.x)):
            raise InputError(f"PlantSimulator: x0 must be 12 finite values, got {x0!r}")
        self.omega_applied = np.zeros(4)

    def step(
        self,
        h: float,
        omega: NDArray[np.float64],
        force: NDArray[np.float64] | None = None,
        torque: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Advance by ``h`` seconds with the inputs held; returns the new state (a copy)."""
        u = pack_input(omega, force, torque)
        if not np.all(np.isfinite(u)):
            bad = [name for name, v in zip(("omega",) * 4 + ("force",) * 3 + ("torque",) * 3, u, strict=True)
                   if not math.isfinite(v)]
            raise InputError(f"PlantSimulator: non-finite input {sorted(set(bad))}: {u.tolist()}")
        if self.saturate:
            u[0:4] = saturate_omega(u[0:4], self.params)
        self.omega_applied = u[0:4].copy()
        params, hydro = self.params, self.hydro
        def f(t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
            return state_derivative(t, x, u, params, hydro)

        self.x = integrate_fixed(f, self.t, self.x, h, self.max_step)
        self.t += h
        return self.x.copy()
