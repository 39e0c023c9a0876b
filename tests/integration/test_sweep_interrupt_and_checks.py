"""``uuv-cosim sweep``: interrupts however the command was started, simulation parameters, bad sweep files.

The interrupt tests start the command as a shell's background job does (``setsid uuv-cosim sweep ... &`` in a
script): SIGINT inherited ignored. The sweep went on to its end then (exit 0, every run made): the guard's
forwarded SIGINT and SIGTERM reach the SIGINT handler in place, which was the inherited ``SIG_IGN``. The
existing interrupt test (test_sweep_dask.py) starts it from pytest, where SIGINT is not ignored, which is why it
passed. A signal that lands while the local cluster starts (SIGINT ignored for its processes) was lost too.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import processes_with, run_cli, start_cli

from orchestration.sweep import execute_run, expand_runs, load_sweep

pytestmark = pytest.mark.integration

RUNS = 30
SWEEP = """
[sweep]
name = "interrupt"
scenario = "scenario.toml"
run_seed_to = []
metrics = ["final_depth"]
[[parameters]]
name = "plant.m"
kind = "list"
values = {values}
"""


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # what a non-interactive shell does to a background job


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []


@pytest.fixture
def long_sweep(tmp_path: Path, open_loop_scenario: Callable[[Path], Path]) -> Path:
    open_loop_scenario(tmp_path / "scenario.toml")
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP.format(values=[round(1.0 + i / 100, 2) for i in range(RUNS)]))
    return path


def _interrupt(tmp_path: Path, sweep: Path, signum: int, *, ready: Callable[[Path], bool],
               inherit_ignored: bool) -> tuple[int, str, float]:
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    proc = start_cli(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "2"], tmp,
                     preexec_fn=_ignore_sigint if inherit_ignored else None)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not ready(out):
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    sent = time.monotonic()
    if signum == signal.SIGINT:
        os.killpg(proc.pid, signum)  # a Ctrl-C: the whole process group
    else:
        proc.send_signal(signum)  # kill / timeout: the command alone
    _, err = proc.communicate(timeout=120)
    latency = time.monotonic() - sent
    assert list(tmp.iterdir()) == [] and processes_with(str(tmp)) == []  # workers and temp folders gone
    return proc.returncode, err, latency


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_sweep_started_with_sigint_ignored_stops_on_an_interrupt_with_its_finished_runs(
        tmp_path: Path, long_sweep: Path, signum: int) -> None:
    journal = tmp_path / "out" / "runs.jsonl"
    code, err, latency = _interrupt(tmp_path, long_sweep, signum, inherit_ignored=True,
                                    ready=lambda out: len(_lines(out / "runs.jsonl")) >= 2)
    assert code == 128 + signum, err
    rows = _lines(journal)
    assert 2 <= len(rows) < RUNS and all(r["status"] == "ok" for r in rows), rows
    assert f"sweep interrupted: {len(rows)} of {RUNS} runs recorded" in err and "Traceback" not in err, err
    csv = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(csv) == 1 + len(rows)  # the table written for the runs recorded
    assert latency < 30, latency


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_while_the_cluster_starts_is_not_lost(tmp_path: Path, long_sweep: Path, signum: int) -> None:
    """sweep.json is written just before the local cluster starts: SIGTERM (or SIGHUP: the terminal closed) then
    lands while it starts (SIGINT ignored for its processes, so the handler that the signal is handed to was
    SIG_IGN) or just after."""
    code, err, _ = _interrupt(tmp_path, long_sweep, signum, inherit_ignored=False,
                              ready=lambda out: (out / "sweep.json").is_file())
    assert code == 128 + signum, err
    assert len(_lines(tmp_path / "out" / "runs.jsonl")) < RUNS
    assert "sweep interrupted: " in err and "Traceback" not in err, err


def test_a_simulation_stop_parameter_is_applied_to_its_run(tmp_path: Path, long_sweep: Path) -> None:
    """``simulation.stop`` was reported in results.csv while the run used the scenario's stop."""
    long_sweep.write_text(SWEEP.format(values="[1.1]").replace("[sweep]", "[sweep]\nstop = 1.0")
                          + '[[parameters]]\nname = "simulation.stop"\nkind = "list"\nvalues = [0.5, 2.0]\n')
    proc = run_cli(["sweep", str(long_sweep), "--out", str(tmp_path / "out"), "--no-progress", "--workers", "2"],
                   timeout=120)
    assert proc.returncode == 0, proc.stderr
    rows = {r["param:simulation.stop"]: r for r in _lines(tmp_path / "out" / "runs.jsonl")}
    assert set(rows) == {0.5, 2.0}
    # the same runs with the sweep's own stop (a path that always worked): the same metric, bit for bit
    for stop in (0.5, 2.0):
        plain = tmp_path / f"plain_{stop}.toml"
        plain.write_text(SWEEP.format(values="[1.1]").replace("[sweep]", f"[sweep]\nstop = {stop}"))
        (run,) = expand_runs(load_sweep(plain))
        assert rows[stop]["metric:final_depth"] == execute_run(run)["metric:final_depth"], stop
    assert rows[0.5]["metric:final_depth"] != rows[2.0]["metric:final_depth"]


def test_a_simulation_step_that_breaks_the_time_grid_in_any_run_is_refused_up_front(
        tmp_path: Path, long_sweep: Path) -> None:
    long_sweep.write_text(SWEEP.format(values="[1.1]")
                          + '[[parameters]]\nname = "simulation.step"\nkind = "list"\nvalues = [0.01, 0.03]\n')
    proc = run_cli(["sweep", str(long_sweep), "--out", str(tmp_path / "out"), "--no-progress"], timeout=120)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"error: {long_sweep}, variable 'stop': run 1 (the base scenario) with "), line
    assert "simulation.step = 0.03: (stop - start) = 2 s is not a whole number of steps of 0.03 s" in line, line
    assert not (tmp_path / "out").exists()


BASE = "[simulation]\nstop = 1.0\nstep = 0.1\n"
HEAD = '[sweep]\nscenario = "base.toml"\nrun_seed_to = []\n'
LIST = '[[parameters]]\nname = "d.k"\nkind = "list"\nvalues = [1.0, 2.0]\n'


CASES = [
    ("seed_str", HEAD + 'seed = "abc"\n' + LIST, "variable 'seed': [sweep]: 'seed' must be an integer >= 0, got 'abc'"),
    ("seed_neg", HEAD + "seed = -1\n" + LIST, "variable 'seed': [sweep]: 'seed' must be an integer >= 0, got -1"),
    ("samples_bool", HEAD + 'samples = true\nmethod = "random"\n[[parameters]]\nname = "d.k"\nkind = "uniform"\n'
     "low = 1.0\nhigh = 2.0\n", "variable 'samples': [sweep]: 'samples' must be an integer >= 1, got True"),
    ("values_int", HEAD + '[[parameters]]\nname = "d.k"\nkind = "list"\nvalues = 5\n',
     "variable 'values': [[parameters]] #1 'd.k': 'values' must be a list"),
    ("nominal_str", HEAD + LIST + 'targets = ["d.k"]\nnominal = ["a"]\n',
     "variable 'nominal': [[parameters]] #1 'd.k': 'nominal' must be a list of finite numbers"),
    ("name_slash", HEAD + 'name = "../../../escaped_sweep"\n' + LIST, "variable 'name': [sweep]: 'name' must be a"),
    ("variants_str", HEAD + 'variants = "baseline"\n' + LIST, "'variants' must be a list of strings, got the string"),
    ("grid_huge", HEAD + '[[parameters]]\nname = "d.k"\nkind = "grid"\nlow = 1.0\nhigh = 2.0\nnum = 100000000\n',
     "variable 'num': [[parameters]] #1 'd.k': 'num' = 100000000 exceeds the largest design of 1000000 runs"),
    ("sim_typo", HEAD + '[[parameters]]\nname = "simulation.stepp"\nkind = "list"\nvalues = [0.5]\n',
     "variable 'simulation.stepp': [[parameters]] #1 'simulation.stepp': target 'simulation.stepp' is not an "
     "experiment setting a sweep can vary"),
]


@pytest.mark.parametrize(("case", "body", "expected"), CASES, ids=[c[0] for c in CASES])
def test_a_bad_sweep_file_is_one_line_and_exit_status_2_before_any_worker_starts(
        tmp_path: Path, case: str, body: str, expected: str) -> None:
    """These ended with exit status 2 and no message (an unexpected exception), or hung (grid_huge)."""
    (tmp_path / "base.toml").write_text(BASE)
    sweep = tmp_path / "sub" / "sweep.toml"
    sweep.parent.mkdir()
    sweep.write_text(body.replace('"base.toml"', '"../base.toml"'))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = run_cli(["sweep", str(sweep), "--no-progress"], tmp, cwd=tmp_path / "sub", timeout=60)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"error: {sweep}, ") and expected in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.toml", "sub", "tmp"]  # no escaped_sweep folder
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["sweep.toml"]  # no results/ written
    assert list(tmp.iterdir()) == []


def test_a_local_cluster_of_no_worker_is_refused(tmp_path: Path) -> None:
    """``--workers 0`` waited forever for a worker."""
    (tmp_path / "base.toml").write_text(BASE)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(HEAD + LIST)
    proc = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress", "--workers", "0"], timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        f"error: {sweep}, variable '--workers': --workers must be an integer >= 1, got 0"]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("args", "said"), [
    (["--workers", "100000"], "variable '--workers': --workers must be at most {most} on this machine (8 per CPU, "
                              "{cpus} CPUs), got 100000"),
    (["--scheduler", "nonsense"], "variable '--scheduler': --scheduler 'nonsense' is not a Dask scheduler's address "
                                  "(missing port number in address 'nonsense'); expected tcp://HOST:PORT"),
    (["--scheduler", "tcp://localhost:99999"], "variable '--scheduler': --scheduler 'tcp://localhost:99999' is not a "
                                               "Dask scheduler's address (port 99999 is not in 1-65535); expected "
                                               "tcp://HOST:PORT"),
])
def test_a_cluster_that_cannot_be_is_refused_before_anything_starts(tmp_path: Path, args: list[str], said: str) -> None:
    """``--workers 100000`` started processes until the sweep was killed; a malformed ``--scheduler`` was an
    internal error."""
    (tmp_path / "base.toml").write_text(BASE)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(HEAD + LIST)
    proc = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress", *args], timeout=60)
    assert proc.returncode == 2, proc.stderr
    cpus = os.cpu_count() or 1
    assert proc.stderr.splitlines() == [f"error: {sweep}, " + said.format(most=8 * cpus, cpus=cpus)]
    assert not (tmp_path / "out").exists()


def test_a_scheduler_that_cannot_be_reached_is_one_line(tmp_path: Path,
                                                        open_loop_scenario: Callable[[Path], Path]) -> None:
    """A well-formed address where no scheduler listens: an internal error (a TimeoutError) before."""
    open_loop_scenario(tmp_path / "scenario.toml")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP.format(values=[1.0, 1.1]))
    proc = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--no-progress", "--scheduler",
                    "tcp://127.0.0.1:1"], env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}, timeout=120)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"error: {sweep}, variable '--scheduler': cannot reach the Dask scheduler at "
                           "tcp://127.0.0.1:1 (Timed out trying to connect to tcp://127.0.0.1:1 after 2 s"), line


def test_a_local_cluster_starts_no_more_workers_than_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                          open_loop_scenario: Callable[[Path], Path]) -> None:
    """``--workers 16`` for a sweep of 2 runs: 2 worker processes (each a Python interpreter with numpy)."""
    import dask.distributed

    from orchestration.sweep import run_sweep

    started: list[int] = []

    class RefusedError(Exception):
        pass

    def cluster(*args: object, n_workers: int, **kwargs: object) -> None:
        started.append(n_workers)
        raise RefusedError

    monkeypatch.setattr(dask.distributed, "LocalCluster", cluster)
    open_loop_scenario(tmp_path / "scenario.toml")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP.format(values=[1.0, 1.1]))
    with pytest.raises(RefusedError):
        run_sweep(load_sweep(sweep), tmp_path / "out", workers=min(16, 8 * (os.cpu_count() or 1)), progress=False)
    assert started == [2]
