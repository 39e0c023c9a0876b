"""Metric expressions: safe parsing, evaluation against numpy, reductions over windows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestration.errors import ScenarioError
from orchestration.metrics import compute_metric, evaluate, parse_expression

T = np.linspace(0.0, 4.0, 401)
SIG = {"plant.x": np.sin(T), "plant.y": np.cos(2 * T), "reference.pos[1]": 0.5 * T}


def test_expression_with_indexed_names_matches_numpy():
    p = parse_expression("hypot(plant.x - reference.pos[1], plant.y) + 2 * abs(plant.x) ** 2 - pi / t")
    assert sorted(p.signals.values()) == ["plant.x", "plant.y", "reference.pos[1]"]
    with np.errstate(divide="ignore"):
        expected = np.sqrt((np.sin(T) - 0.5 * T) ** 2 + np.cos(2 * T) ** 2) + 2 * np.abs(np.sin(T)) ** 2 - math.pi / T
    np.testing.assert_allclose(evaluate(p, SIG, T)[1:], expected[1:], rtol=1e-14)


@pytest.mark.parametrize("text", [
    '__import__("os").system("true")', "plant.x if plant.y else 0", "[plant.x]", "lambda: 1", "open('f')",
    "plant.x < 1", "sqrt(x=plant.x)", "abs", "'text'", "plant.x; 1", "max()",
])
def test_unsafe_or_unknown_constructs_are_refused(text):
    with pytest.raises(ScenarioError):
        parse_expression(text)


def test_unknown_function_suggests():
    with pytest.raises(ScenarioError) as info:
        parse_expression("sqr(plant.x)")
    assert "sqrt" in info.value.suggestions


def test_reductions_over_window_against_direct_formulas():
    y = np.sin(T)
    mask = (T >= 1.0) & (T <= 3.0)
    assert compute_metric("rms", y, T, (1.0, 3.0)) == pytest.approx(np.sqrt(np.mean(y[mask] ** 2)), rel=1e-14)
    assert compute_metric("max", y, T, (1.0, 3.0)) == pytest.approx(y[mask].max(), rel=1e-14)
    assert compute_metric("min", y, T) == pytest.approx(y.min(), rel=1e-14)
    assert compute_metric("mean", y, T, (1.0, 3.0)) == pytest.approx(y[mask].mean(), rel=1e-14)
    assert compute_metric("final", y, T, (1.0, 3.0)) == pytest.approx(np.sin(3.0), rel=1e-12)
    # trapezoid of sin over [0, pi]... over [1, 3]: cos 1 - cos 3, error O(dt^2) = (0.01)^2 * 2/12 * max|sin''|
    assert compute_metric("integral", y, T, (1.0, 3.0)) == pytest.approx(math.cos(1) - math.cos(3), abs=2e-5)
    assert math.isnan(compute_metric("rms", y, T, (10.0, 11.0)))


def test_window_bounds_are_inclusive_despite_rounding():
    t = 0.1 * np.arange(11)  # 0.30000000000000004 etc.
    assert compute_metric("final", t, t, (0.0, 0.3)) == pytest.approx(0.3, abs=1e-15)
    assert compute_metric("max", t, t, (0.7, 0.7)) == pytest.approx(0.7, abs=1e-15)
