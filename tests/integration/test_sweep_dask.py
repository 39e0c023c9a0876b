"""Sweeps on a local Dask cluster with the real plant and disturbance FMUs."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from orchestration.sweep import execute_run, expand_runs, load_sweep, run_sweep

pytestmark = pytest.mark.integration

SWEEP = """
[sweep]
scenario = "scenario.toml"
variants = ["heavy", "light"]
method = "lhs"
samples = 3
seed = 5
run_seed_to = ["simulation.seed"]
[[parameters]]
name = "plant.V"
kind = "uniform"
low = 9.0e-4
high = 1.05e-3
"""


@pytest.fixture
def sweep_file(tmp_path: Path, open_loop_scenario: Callable[[Path], Path]) -> Path:
    open_loop_scenario(tmp_path / "scenario.toml")
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    return path


def test_two_workers_give_the_metrics_of_sequential_runs_and_resume(sweep_file: Path, tmp_path: Path) -> None:
    spec = load_sweep(sweep_file)
    runs = expand_runs(spec)
    assert len(runs) == 6
    frame = run_sweep(spec, tmp_path / "out", workers=2, progress=False)
    assert list(frame["status"]) == ["ok"] * 6, frame["error"].tolist()
    sequential = [execute_run(r) for r in runs]
    for row, seq in zip(frame.to_dict("records"), sequential, strict=True):
        assert row["run_id"] == seq["run_id"]
        for metric in ("metric:final_depth", "metric:max_roll"):
            assert row[metric] == seq[metric]  # the same code on the same inputs: bit for bit
    depths = frame["metric:final_depth"].to_numpy()
    assert np.unique(depths).size == 6  # volumes, masses and seeds all differ
    assert (tmp_path / "out" / "results.parquet").is_file() and (tmp_path / "out" / "results.csv").is_file()

    # a second invocation finds every run done and runs nothing
    again = run_sweep(spec, tmp_path / "out", workers=2, progress=False)
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["already_done"] == 6
    assert again["metric:final_depth"].tolist() == frame["metric:final_depth"].tolist()


def test_failed_runs_are_rows_and_only_missing_runs_run_again(sweep_file: Path, tmp_path: Path) -> None:
    # a negative volume is refused by the plant FMU at initialisation: those runs fail, the rest complete
    sweep_file.write_text(SWEEP.replace("low = 9.0e-4", "low = -1.0e-3").replace("samples = 3", "samples = 4"))
    spec = load_sweep(sweep_file)
    out = tmp_path / "out"
    frame = run_sweep(spec, out, workers=2, progress=False)
    failed = frame[frame["status"] == "failed"]
    ok = frame[frame["status"] == "ok"]
    assert len(failed) > 0 and len(ok) > 0
    assert (frame.loc[frame["status"] == "failed", "param:plant.V"] < 0).all()
    assert (ok["param:plant.V"] >= 0).all()
    for error in failed["error"]:
        assert "plant" in error and "'V'" in error  # names the component and the parameter

    # lose the journal lines of two successful runs: the next invocation runs exactly those two
    journal = out / "runs.jsonl"
    lines = journal.read_text().splitlines()
    ok_ids = set(ok["run_id"])
    dropped = [line for line in lines if json.loads(line)["run_id"] in ok_ids][:2]
    journal.write_text("\n".join(line for line in lines if line not in dropped) + "\n")
    again = run_sweep(spec, out, workers=2, progress=False)
    assert json.loads((out / "sweep.json").read_text())["already_done"] == len(frame) - 2
    assert sorted(again["run_id"]) == sorted(frame["run_id"])
    assert len(journal.read_text().splitlines()) == len(frame)
