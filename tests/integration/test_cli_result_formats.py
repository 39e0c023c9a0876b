"""``uuv-cosim run --format csv,parquet --no-plots`` on S1's FMUs: Parquet equal to the CSV, no figure,
no report, no matplotlib; a bad format is one line and exit status 2 (issue 13)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import sys
from orchestration.cli import main
status = main(sys.argv[1:])
print("MATPLOTLIB", "matplotlib" in sys.modules, "PLOTLY", "plotly" in sys.modules, "CONTROL", "control" in sys.modules)
from orchestration.process_exit import exit_process
exit_process(status)
"""


def test_parquet_next_to_csv_and_no_plots(s1_file: Path, tmp_path: Path) -> None:
    """S1 on the session's FMU build (conftest's ``s1_file``: every FMU built first, whatever ran before)."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", PROBE, "run", str(s1_file), "--stop", "2", "--out", str(out),
                           "--no-progress", "--no-plots", "--format", "csv,parquet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # no figure, no report: neither matplotlib nor plotly was imported; python-control never is on a run
    assert "MATPLOTLIB False PLOTLY False CONTROL False" in proc.stdout
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["manifest.json", "metrics.json", "signals.csv", "signals.parquet", "signals.units.json"]
    assert "signals.parquet" in json.loads((out / "manifest.json").read_text())["files"]
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    assert rows.shape == (201, len(header))
    import pyarrow.parquet

    table = pyarrow.parquet.read_table(out / "signals.parquet")
    assert table.column_names == header
    for j, name in enumerate(header):
        np.testing.assert_array_equal(table.column(name).to_numpy().astype(float), rows[:, j], err_msg=name)
    units = json.loads((out / "signals.units.json").read_text())
    assert json.loads(table.schema.metadata[b"units"]) == units and units["plant.x"] == "m"


def test_unknown_format_is_one_line_and_status_2(s1_file: Path, tmp_path: Path) -> None:
    proc = run_cli(["run", str(s1_file), "--out", str(tmp_path / "o"), "--format", "csv,hdf5"], cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: variable '--format': unknown result format(s) 'hdf5'; valid: csv, parquet"]
    assert not (tmp_path / "o").exists()
