"""``uuv-cosim run --no-plots``: the CSV's last rows are appended by the command's row writer (its own process,
orchestration.results_io.RowWriter; issue 13): the run's process never imports pyarrow, and signals.csv holds
what the Python API's run (the recorder writing alone) writes, every column but the MPC's wall-clock
``solve_time``."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from orchestration import load_scenario, run

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import sys
from orchestration.cli import main
status = main(sys.argv[1:])
print("PYARROW", "pyarrow" in sys.modules)
from orchestration.process_exit import exit_process
exit_process(status)
"""


def _columns(path: Path) -> dict[str, list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: [r[j] for r in rows[1:]] for j, name in enumerate(rows[0])}


def test_rows_from_the_row_writer_equal_the_recorders(s1_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    proc = subprocess.run([sys.executable, "-c", PROBE, "run", str(s1_file), "--stop", "2", "--out", str(out),
                           "--no-progress", "--no-plots"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "PYARROW False" in proc.stdout                       # the rows were formatted elsewhere
    result = run(load_scenario(s1_file, stop=2.0), out_dir=tmp_path / "api")
    assert result.ok
    ours, theirs = _columns(out / "signals.csv"), _columns(tmp_path / "api" / "signals.csv")
    assert list(ours) == list(theirs) and len(ours["time"]) == 201
    for name in ours:
        if name != "controller.solve_time":
            assert ours[name] == theirs[name], name
    raw = (out / "signals.csv").read_bytes()
    assert raw.endswith(b"\n") and raw.count(b"\n") == 202
