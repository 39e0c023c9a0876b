"""The comparison command runs every variant and reports what each run computed."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from orchestration import load_scenario, run
from orchestration.cli import main
from orchestration.compare import compare_variants
from orchestration.errors import ScenarioError

pytestmark = pytest.mark.integration


def test_report_tabulates_each_variant_as_a_separate_run(tmp_path: Path,
                                                          open_loop_scenario: Callable[[Path], Path]) -> None:
    path = open_loop_scenario(tmp_path / "s.toml")
    c = compare_variants(path, out_dir=tmp_path / "cmp")
    assert list(c.results) == ["heavy", "light"] and c.ok
    alone = run(load_scenario(path, "light"))
    assert c.results["light"].metrics == alone.metrics
    heavy, light = c.results["heavy"].metrics, c.results["light"].metrics
    assert heavy["final_depth"] < light["final_depth"]  # the heavier vehicle sinks further at the same thrust
    report = c.report.read_text()
    assert f"{light['final_depth']:.4g}" in report and f"{heavy['final_depth']:.4g}" in report
    assert "overlay_final_depth.png" in report and (tmp_path / "cmp" / "overlay_final_depth.png").is_file()
    assert (tmp_path / "cmp" / "light" / "manifest.json").is_file()
    assert np.isfinite(heavy["max_roll"])


def test_unknown_variant_is_refused_with_a_suggestion(tmp_path: Path, open_loop_scenario: Callable[[Path], Path]):
    path = open_loop_scenario(tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match="did you mean 'heavy'"):
        compare_variants(path, ["heavvy"], tmp_path / "cmp")


@pytest.mark.parametrize(("variants", "message"), [(["light", "light"], "names 'light' twice"),
                                                  (["light", "", "heavy"], "has an empty name"),
                                                  (["  "], "has an empty name")])
def test_a_variant_named_twice_or_an_empty_name_is_refused_before_anything_runs(
        tmp_path: Path, open_loop_scenario: Callable[[Path], Path], variants: list[str], message: str) -> None:
    """``--variants light,light`` ran 'light' once and reported one run; ``a,,b`` asked for a variant ''."""
    path = open_loop_scenario(tmp_path / "s.toml")
    with pytest.raises(ScenarioError, match=message) as info:
        compare_variants(path, variants, tmp_path / "cmp")
    assert info.value.variable == "--variants" and not (tmp_path / "cmp").exists()


def test_compare_command_line(tmp_path: Path, open_loop_scenario: Callable[[Path], Path]) -> None:
    path = open_loop_scenario(tmp_path / "s.toml")
    assert main(["compare", str(path), "--variants", "light", "--out", str(tmp_path / "c"), "--stop", "1.0"]) == 0
    assert (tmp_path / "c" / "report.md").is_file()
