"""An interrupt after the run, while its figures and report are written (stop 26's battery: SIGTERM then left a
manifest saying "ok" whose report listed 15 figures, 4 of them on disk)."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest
from helpers import processes_with, start_cli

pytestmark = pytest.mark.integration

FIGURES = 40
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def test_sigterm_while_the_figures_are_drawn_leaves_a_manifest_that_lists_only_what_is_there(
        tmp_path: Path, s1_file: Path) -> None:
    text = s1_file.read_text()
    block = text[text.index("[[plots]]"):]
    block = block[:block.index("\n[", block.index("[[plots.panels]]") + 1) + 1]  # the figure and its first panel
    extra = "".join(block.replace('file = "figure3.png"', f'file = "extra{i}.png"') for i in range(FIGURES))
    scenario = tmp_path / "s1_many_figures.toml"
    text = text.replace('"../fmus/', f'"{s1_file.parent.parent}/fmus/')  # S1's FMU paths, from tmp_path
    scenario.write_text(text.replace("[[plots]]", extra + "[[plots]]", 1))
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    tmp.mkdir()
    proc = start_cli(["run", str(scenario), "--out", str(out), "--no-progress", "--stop", "4"], tmp)
    manifest = out / "manifest.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # the run is over once its manifest is complete: the figures are drawn then
        try:
            if json.loads(manifest.read_text()).get("status") == "ok":
                break
        except (OSError, ValueError):
            pass
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err and "internal error" not in err, err
    m = json.loads(manifest.read_text())
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) < FIGURES + 1, "every figure was drawn before the signal: the test did not test"
    assert "outputs_interrupted" in m and f"{len(pngs)} of {FIGURES + 1} figures written" in m["outputs_interrupted"]
    assert f"error: {m['outputs_interrupted']} in {out}" in err
    listed = [f for f in m["files"] if f.endswith(".png")]
    assert sorted(listed) == pngs  # what the manifest lists is there, and only that
    assert all((out / p).read_bytes().endswith(PNG_END) for p in pngs)
    assert not (out / "report.html").exists() and "report.html" not in m["files"]
    assert (out / "signals.csv").is_file() and "signals.csv" in m["files"]  # the run's results stay
    assert list(tmp.iterdir()) == [] and processes_with(str(tmp)) == []
