"""Sweeps on a local Dask cluster with the real plant and disturbance FMUs."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import processes_with, run_cli, start_cli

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


def test_a_value_outside_the_declared_bounds_anywhere_in_the_design_refuses_the_sweep_up_front(
        sweep_file: Path, tmp_path: Path) -> None:
    """The plant FMU declares V >= 0: a negative sample refuses the sweep before any worker starts, whichever
    run it falls in (the first run of each variant is built; the others are checked against the bounds)."""
    from orchestration.errors import ScenarioError

    sweep_file.write_text(SWEEP.replace('kind = "uniform"\nlow = 9.0e-4\nhigh = 1.05e-3',
                                        'kind = "list"\nvalues = [1.0e-3, 9.5e-4, -1.0e-3]'))
    spec = load_sweep(sweep_file)
    runs = expand_runs(spec)
    negative = [r for r in runs if r.values["plant.V"] < 0]
    assert [r.index for r in negative] == [2, 5]  # never a variant's first run (the one built up front)
    first = negative[0]
    with pytest.raises(ScenarioError) as info:
        run_sweep(spec, tmp_path / "out", workers=2, progress=False)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{sweep_file}, component 'plant', variable 'V': run {first.index} "
                              f"(variant '{first.variant}'): start value "), message
    assert "outside the range the FMU declares for it: [0, +inf)" in message, message
    assert not (tmp_path / "out").exists()  # refused before anything was written or started

    proc = run_cli(["sweep", str(sweep_file), "--out", str(tmp_path / "out"), "--no-progress", "--workers", "2"],
                   timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "variable 'V': run " in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()


def test_failed_runs_are_rows_and_only_missing_runs_run_again(sweep_file: Path, tmp_path: Path) -> None:
    # m = 0 is inside the declared min = 0 (FMI bounds are inclusive; m > 0 cannot be declared): it passes the
    # up-front checks, the plant FMU refuses it at initialisation with its own message: those runs fail, the
    # rest complete. It is the first value of the list, so each variant's first run (built up front) has it.
    sweep_file.write_text(SWEEP.replace('name = "plant.V"\nkind = "uniform"\nlow = 9.0e-4\nhigh = 1.05e-3',
                                        'name = "plant.m"\nkind = "list"\nvalues = [0.0, 1.0, 1.1]'))
    spec = load_sweep(sweep_file)
    assert [r.values["plant.m"] for r in expand_runs(spec)] == [0.0, 1.0, 1.1] * 2
    out = tmp_path / "out"
    frame = run_sweep(spec, out, workers=2, progress=False)
    failed = frame[frame["status"] == "failed"]
    ok = frame[frame["status"] == "ok"]
    assert len(failed) == 2 and len(ok) == 4
    assert (failed["param:plant.m"] == 0).all() and (ok["param:plant.m"] > 0).all()
    for error in failed["error"]:
        first = error.splitlines()[0]
        assert "plant" in first and "'m'" in first, error  # the FMU's own message names the component and parameter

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
    rerun = [json.loads(line)["run_id"] for line in journal.read_text().splitlines()[-2:]]
    assert sorted(rerun) == sorted(json.loads(line)["run_id"] for line in dropped)  # exactly the missing two


# ------------------------------------------------------------------ fault containment (issue 12)

FAULT_SCENARIO = """
[simulation]
stop = 2.0
step = 0.01
[components.plant]
fmu = "{plant}"
[components.controller]
fmu = "{controller}"
start_values = {{ fail_time = 0.5 }}
[[connections]]
from = "controller.omega[1:4]"
to = "plant.omega[1:4]"
[[metrics]]
name = "final_depth"
kind = "final"
expr = "plant.z"
"""

FAULT_SWEEP = """
[sweep]
name = "faults"
scenario = "scenario.toml"
run_timeout = {timeout}
[[parameters]]
name = "controller.fault"
kind = "list"
values = {values}
[[parameters]]
name = "controller.fail_time"
kind = "list"
values = {fail_times}
"""


@pytest.fixture(scope="module")
def fault_controller(pythonfmu_fmu) -> Path:
    """FaultController.fmu (tests/integration/fault_fmus), built once per session."""
    return pythonfmu_fmu(Path(__file__).parent / "fault_fmus" / "fault_controller.py")


def _fault_sweep(folder: Path, fmu_path: Callable[[str], Path], controller: Path, values: list[str],
                 timeout: float = 20.0, fail_times: tuple[float, ...] = (0.5,)) -> Path:
    (folder / "scenario.toml").write_text(FAULT_SCENARIO.format(plant=fmu_path("UUVPlant"), controller=controller))
    path = folder / "sweep.toml"
    path.write_text(FAULT_SWEEP.format(timeout=timeout, values=json.dumps(values), fail_times=list(fail_times)))
    return path


def test_hung_and_crashed_runs_are_failed_rows_with_their_reason_and_the_sweep_goes_on(
        tmp_path: Path, fmu_path: Callable[[str], Path], fault_controller: Path) -> None:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    sweep = _fault_sweep(tmp_path, fmu_path, fault_controller, ["none", "hang", "exit", "signal", "raise"],
                         timeout=15.0)
    proc = start_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress", "--workers", "2"], tmp)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err  # some runs failed
    rows = {json.loads(line)["param:controller.fault"]: json.loads(line)
            for line in (tmp_path / "out" / "runs.jsonl").read_text().splitlines()}
    assert set(rows) == {"none", "hang", "exit", "signal", "raise"}
    assert rows["none"]["status"] == "ok" and rows["none"]["metric:final_depth"] < 0  # it sank: no thrust change
    assert rows["hang"]["error"].startswith("RunTimeout: the run exceeded its time limit of 15 s")
    assert rows["exit"]["error"].startswith("RunCrashed: the run's process ended with exit status 3")
    assert rows["signal"]["error"].startswith("RunCrashed: the run's process was killed by signal 11 (SIGSEGV)")
    assert "component 'controller': fmi2DoStep" in rows["raise"]["error"]
    assert all(r["status"] == "failed" for k, r in rows.items() if k != "none")
    # the workers never load an FMU: no pythonfmu teardown message, no traceback; nothing left behind
    assert "corrupted" not in err and "free()" not in err and "Traceback" not in err, err
    assert list(tmp.iterdir()) == [] and processes_with(str(tmp)) == []


def test_bad_variants_and_parameter_names_are_refused_before_any_worker_starts(
        tmp_path: Path, sweep_file: Path) -> None:
    from orchestration.errors import ScenarioError

    sweep_file.write_text(SWEEP.replace('variants = ["heavy", "light"]', 'variants = ["heavy", "lihgt"]'))
    with pytest.raises(ScenarioError, match="lihgt"):
        run_sweep(load_sweep(sweep_file), tmp_path / "out", progress=False)
    sweep_file.write_text(SWEEP.replace('name = "plant.V"', 'name = "plant.Vol"'))
    with pytest.raises(ScenarioError, match=r"has no variable 'Vol'; did you mean .*'V'"):
        run_sweep(load_sweep(sweep_file), tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # refused before anything was written or started


@pytest.mark.parametrize("signum", [2, 15])
def test_an_interrupted_sweep_stops_cleanly_with_its_journal_intact(
        tmp_path: Path, fmu_path: Callable[[str], Path], fault_controller: Path, signum: int) -> None:
    """Three quick runs, then three that hang until their (long) time limit: the interrupt lands during those.

    SIGINT goes to the whole process group (a Ctrl-C at a terminal), SIGTERM to the command alone (``timeout``).
    """
    import os
    import time

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    sweep = _fault_sweep(tmp_path, fmu_path, fault_controller, ["none", "hang"], timeout=600.0,
                         fail_times=(0.5, 0.6, 0.7))
    journal = tmp_path / "out" / "runs.jsonl"
    args = ["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress", "--workers", "2"]
    proc = start_cli(args, tmp, start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (journal.is_file() and len(journal.read_text().splitlines()) >= 3):
        time.sleep(0.2)
    time.sleep(1.0)
    if signum == 2:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    assert "sweep interrupted: 3 of 6 runs recorded" in err and "Traceback" not in err, err
    lines = journal.read_text().splitlines()
    assert [json.loads(line)["status"] for line in lines] == ["ok"] * 3
    assert list(tmp.iterdir()) == [] and processes_with(str(tmp)) == []
