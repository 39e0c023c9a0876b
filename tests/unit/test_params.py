"""Parameter sets are validated and name what is wrong."""

from __future__ import annotations

import math

import pytest

from components.errors import ParameterError
from components.params import HydroParams, VehicleParams, vehicle_params


@pytest.mark.parametrize(
    ("name", "value", "pattern"),
    [("m", 0.0, "'m' must be > 0, got 0.0"), ("m", -1.0, "'m'"), ("V", -1e-3, "'V' must be >= 0"),
     ("omega_max", 0.0, "'omega_max'"), ("Jxx", math.nan, "'Jxx' must be finite"), ("Kf", math.inf, "'Kf'")],
)
def test_non_physical_parameters_are_refused(name: str, value: float, pattern: str) -> None:
    with pytest.raises(ParameterError, match=pattern):
        VehicleParams(**{name: value})


def test_unknown_names_get_suggestions() -> None:
    with pytest.raises(ParameterError, match="did you mean omega_max"):
        vehicle_params(omega_mx=3.0)
    with pytest.raises(ParameterError, match="did you mean 'table1'"):
        vehicle_params("tabel1")


def test_sets_differ_only_in_km() -> None:
    a, b = vehicle_params("table1"), vehicle_params("paper_literal")
    assert a.Km == 8.6e-4 and b.Km == 8.6e-2
    assert a.replace(Km=b.Km) == b


def test_hydro_params_validated() -> None:
    with pytest.raises(ParameterError, match=r"linear_damping\[2\]"):
        HydroParams(linear_damping=(1, -1, 1, 1, 1, 1))
    with pytest.raises(ParameterError, match="needs 3 values"):
        HydroParams(current=(0.1, 0.2))
    assert HydroParams(current=[0.1, 0, 0]).current == (0.1, 0.0, 0.0)
