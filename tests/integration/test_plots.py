"""Plots of a run: panels, patterns and expressions of recorded signals."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from orchestration import load_scenario, run
from orchestration.errors import ScenarioError

pytestmark = pytest.mark.integration

PANELS = """
[[plots]]
file = "panels.png"
title = "two panels"
[[plots.panels]]
signals = ["plant.z", "disturbance.force[3] / 1.12"]
labels = ["depth", "heave disturbance per mass"]
ylabel = "m, m/s²"
[[plots.panels]]
signals = ["plant.omega_applied[1:4]"]
"""


def test_panel_plot_with_expressions_is_written(tmp_path: Path, open_loop_scenario: Callable[[Path], Path]) -> None:
    path = open_loop_scenario(tmp_path / "s.toml")
    path.write_text(path.read_text().split("[variants.heavy]")[0] + PANELS)
    result = run(load_scenario(path), out_dir=tmp_path / "out")
    png = tmp_path / "out" / "panels.png"
    assert png in result.files and png.stat().st_size > 10_000
    # the signals an expression needs are recorded even when the recording list does not name them
    assert "disturbance.force[3]" in result.signals


def test_bad_plot_entries_name_the_problem(tmp_path: Path, open_loop_scenario: Callable[[Path], Path]) -> None:
    path = open_loop_scenario(tmp_path / "s.toml")
    base = path.read_text().split("[variants.heavy]")[0]
    path.write_text(base + PANELS.replace("plant.z", "plant.zz"))
    with pytest.raises(ScenarioError, match=r"variable 'zz'.*did you mean .*'z'"):
        run(load_scenario(path))
    path.write_text(base + PANELS.replace('labels = ["depth", "heave disturbance per mass"]', 'labels = ["one"]'))
    with pytest.raises(ScenarioError, match="one label per signal"):
        load_scenario(path)
