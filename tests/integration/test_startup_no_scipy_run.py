"""A run of S1 from the command line imports neither scipy.sparse nor osqp's Python interface (nor jinja2): the
MPC FMU drives osqp's compiled module itself (components.mpc._Osqp; issue 13, ~0.14 s of every run's start). A run
whose FMU interfaces are kept from an earlier run imports none of fmpy's description, simulation and plotting
modules (orchestration.fmpy_lean, orchestration.fmu_cache.kept)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import sys
from orchestration.cli import main
status = main(sys.argv[1:])
print("HEAVY", sorted(set(sys.modules) & {"scipy.sparse", "osqp.interface", "jinja2", "control", "matplotlib"}))
print("OSQP", "osqp.ext_builtin" in sys.modules)
print("FMPY", sorted(set(sys.modules) & {"fmpy.model_description", "fmpy.simulation", "fmpy.util", "lxml", "attr"}))
from orchestration.process_exit import exit_process
exit_process(status)
"""


def test_s1_run_imports_no_scipy_sparse(s1_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", PROBE, "run", str(s1_file), "--stop", "2", "--out", str(out),
                           "--no-progress", "--no-plots"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "HEAVY []" in proc.stdout, proc.stdout
    assert "OSQP True" in proc.stdout          # the MPC solved through osqp's compiled module
    assert "status" in (out / "metrics.json").read_text()


def test_a_second_run_imports_none_of_fmpys_eager_modules(s1_file: Path, tmp_path: Path) -> None:
    env = {**os.environ, "UUV_COSIM_FMU_CACHE": str(tmp_path / "cache")}
    seen = []
    for run in ("first", "second"):
        proc = subprocess.run([sys.executable, "-c", PROBE, "run", str(s1_file), "--stop", "0.5", "--out",
                               str(tmp_path / run), "--no-progress", "--no-plots"], cwd=ROOT, capture_output=True,
                              text=True, timeout=300, env=env)
        assert proc.returncode == 0, proc.stderr
        seen.append(next(line for line in proc.stdout.splitlines() if line.startswith("FMPY")))
    assert "fmpy.model_description" in seen[0]     # the first run reads the descriptions (and keeps them)
    assert seen[1] == "FMPY []"
