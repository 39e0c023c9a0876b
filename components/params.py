"""Frozen, validated parameter sets of the vehicle (DESIGN.md section 3).

Two named sets: ``table1`` (the corrected reading of the paper's Table 1, the default) and
``paper_literal`` (keeps the printed yaw-moment constant Km = 8.6e-2). Every result states which
set it used; :func:`vehicle_params` returns a set by name.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

from .errors import ParameterError

__all__ = [
    "PARAMETER_SETS",
    "HydroParams",
    "VehicleParams",
    "vehicle_params",
]


def _check_finite(owner: str, name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ParameterError(f"{owner}: parameter '{name}' must be finite, got {value!r}")


def _check_positive(owner: str, name: str, value: float) -> None:
    _check_finite(owner, name, value)
    if value <= 0.0:
        raise ParameterError(f"{owner}: parameter '{name}' must be > 0, got {value!r}")


def _check_nonnegative(owner: str, name: str, value: float) -> None:
    _check_finite(owner, name, value)
    if value < 0.0:
        raise ParameterError(f"{owner}: parameter '{name}' must be >= 0, got {value!r}")


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body, rotor and buoyancy parameters of the quadrotor-like UUV (SI units)."""

    m: float = 1.12
    """Mass, kg."""
    l: float = 0.141
    """Arm length from the centre of gravity to each rotor, m."""
    g: float = 9.81
    """Gravitational acceleration, m/s²."""
    Jxx: float = 0.038
    """Moment of inertia about x_b, kg·m²."""
    Jyy: float = 0.046
    """Moment of inertia about y_b, kg·m²."""
    Jzz: float = 0.098
    """Moment of inertia about z_b, kg·m²."""
    Jrw: float = 8.6e-4
    """Moment of inertia of one rotor about its axis, kg·m²."""
    Kf: float = 1.6e-2
    """Thrust constant: thrust of one rotor = Kf·Ω|Ω|, N·s²/rad²."""
    Km: float = 8.6e-4
    """Drag-moment constant: reaction moment of one rotor = Km·Ω|Ω|, N·m·s²/rad²."""
    rho: float = 1000.0
    """Water density, kg/m³."""
    V: float = 9.83e-4
    """Displaced volume, m³."""
    x_b: float = 0.0
    """Centre of buoyancy along x_b (body frame, from the centre of gravity), m."""
    y_b: float = 0.0
    """Centre of buoyancy along y_b, m."""
    z_b: float = 0.01
    """Centre of buoyancy along z_b, m (positive: above the centre of gravity)."""
    omega_max: float = 15.0
    """Rotor speed limit, rad/s; reversible rotors: Ω in [-omega_max, omega_max]."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for f in fields(self):
            _check_finite(owner, f.name, float(getattr(self, f.name)))
        for name in ("m", "l", "g", "Jxx", "Jyy", "Jzz", "Kf", "Km", "rho", "omega_max"):
            _check_positive(owner, name, getattr(self, name))
        for name in ("Jrw", "V"):
            _check_nonnegative(owner, name, getattr(self, name))

    @property
    def buoyancy(self) -> float:
        """Buoyancy force B = rho g V, N."""
        return self.rho * self.g * self.V

    @property
    def hover_thrust(self) -> float:
        """Total thrust that balances weight less buoyancy, T0 = m g - rho g V, N."""
        return self.m * self.g - self.buoyancy

    @property
    def apparent_gravity(self) -> float:
        """g_app = T0 / m, m/s² (1.200 for ``table1``)."""
        return self.hover_thrust / self.m

    @property
    def hover_nu(self) -> float:
        """Per-rotor nu0 = Ω0|Ω0| at hover, rad²/s²."""
        return self.hover_thrust / (4.0 * self.Kf)

    @property
    def hover_omega(self) -> float:
        """Per-rotor hover speed Ω0 (signed like nu0), rad/s; 4.58 for ``table1``."""
        return math.copysign(math.sqrt(abs(self.hover_nu)), self.hover_nu)

    def replace(self, **changes: float) -> VehicleParams:
        """A copy with some fields changed (validated); unknown names raise ParameterError."""
        _reject_unknown(self, changes)
        return dataclasses.replace(self, **changes)


def _triple(values: tuple[float, ...], owner: str, name: str, n: int) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if len(values) != n:
        raise ParameterError(f"{owner}: parameter '{name}' needs {n} values, got {len(values)}")
    return values


@dataclass(frozen=True)
class HydroParams:
    """Hydrodynamic model: diagonal added mass, linear and quadratic damping, uniform current.

    Body-frame coefficients in the order (surge, sway, heave, roll, pitch, yaw). The current is
    inertial and constant. ``enabled = False`` turns the whole model off (a plain rigid body).
    """

    enabled: bool = False
    """Whether hydrodynamics act at all."""
    added_mass: tuple[float, ...] = (0.6, 0.6, 1.5, 0.01, 0.01, 0.003)
    """Added mass (kg) and added inertia (kg·m²), body axes."""
    linear_damping: tuple[float, ...] = (1.0, 1.0, 2.0, 0.01, 0.01, 0.005)
    """Linear damping, N·s/m and N·m·s."""
    quadratic_damping: tuple[float, ...] = (5.0, 5.0, 12.0, 0.05, 0.05, 0.02)
    """Quadratic damping, N·s²/m² and N·m·s²."""
    current: tuple[float, ...] = (0.0, 0.0, 0.0)
    """Uniform current velocity, inertial frame, m/s."""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        for name, n in (("added_mass", 6), ("linear_damping", 6), ("quadratic_damping", 6), ("current", 3)):
            values = _triple(getattr(self, name), owner, name, n)
            object.__setattr__(self, name, values)
            for i, v in enumerate(values):
                _check_finite(owner, f"{name}[{i + 1}]", v)
                if name != "current" and v < 0.0:
                    raise ParameterError(f"{owner}: parameter '{name}[{i + 1}]' must be >= 0, got {v!r}")

    def replace(self, **changes: object) -> HydroParams:
        """A copy with some fields changed (validated)."""
        _reject_unknown(self, changes)
        return dataclasses.replace(self, **changes)


def _reject_unknown(obj: object, changes: dict) -> None:
    import difflib

    valid = [f.name for f in fields(obj)]
    for key in changes:
        if key not in valid:
            near = difflib.get_close_matches(key, valid, n=3)
            hint = f"; did you mean {', '.join(near)}?" if near else f"; valid names: {', '.join(valid)}"
            raise ParameterError(f"{type(obj).__name__}: unknown parameter '{key}'{hint}")


PARAMETER_SETS: dict[str, VehicleParams] = {
    "table1": VehicleParams(),
    "paper_literal": VehicleParams(Km=8.6e-2),
}
"""The named parameter sets of DESIGN.md section 3."""


def vehicle_params(name: str = "table1", **overrides: float) -> VehicleParams:
    """The parameter set ``name`` ('table1' or 'paper_literal') with optional field overrides."""
    if name not in PARAMETER_SETS:
        import difflib

        near = difflib.get_close_matches(name, PARAMETER_SETS, n=1)
        hint = f"; did you mean '{near[0]}'?" if near else ""
        raise ParameterError(f"unknown parameter set '{name}'{hint} (valid: {', '.join(PARAMETER_SETS)})")
    base = PARAMETER_SETS[name]
    return base.replace(**overrides) if overrides else base


