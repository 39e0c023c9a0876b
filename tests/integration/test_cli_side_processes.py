"""``uuv-cosim run``'s side process (issue 13): the plotting process (orchestration.plot_worker).

- the figure the command writes is the same PNG, byte for byte, as the one drawn in the test's process
  from the run's signals.csv (the same drawing code, no matplotlib in the command's own process); a
  prepared figure (built before its data, drawn with stand-in data or not) is the figure drawn afresh;
- a figure that cannot be drawn (here: a matplotlib that cannot be imported) is one error line with exit
  status 1, the other results written and the manifest listing only them;
- bad input after the plotting process was forked, and a Ctrl-C (SIGINT) during the run, leave no process
  and no temporary file; a plotting process that does not answer is killed after the time limit;
- in one process, :class:`~orchestration.plot_worker.PlotWorker` gives the same PNG as the run drawing it
  itself and is reaped.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import error_lines, processes_with, run_cli, start_cli

from orchestration import load_scenario, plot_worker
from orchestration.execution import Execution
from orchestration.plots import PREPARED_TICKS, figure_jobs, render
from orchestration.report import load_run
from orchestration.system import build_system

pytestmark = pytest.mark.integration


def _figure_here(s1_file: Path, out: Path, target: Path) -> Path:
    """S1's figure drawn in this process from the run's folder (signals.csv, its units)."""
    run = load_run(out)
    system = build_system(load_scenario(s1_file, stop=2.0), emit_warnings=False)
    (job,) = figure_jobs(system.plots, target, run.time, run.signals, run.units)
    return render(job)


def test_the_commands_figure_is_the_in_process_drawing_byte_for_byte(s1_file: Path, tmp_path: Path,
                                                                     tmpdir_private: Path) -> None:
    out = tmp_path / "out"
    status, _, err = run_cli(["run", str(s1_file), "--stop", "2", "--out", str(out), "--no-progress"], tmpdir_private)
    assert status == 0, err
    files = json.loads((out / "manifest.json").read_text())["files"]
    assert "figure3.png" in files and (out / "report.html").stat().st_size > 1e6
    here = _figure_here(s1_file, out, tmp_path / "here")
    assert (out / "figure3.png").read_bytes() == here.read_bytes()
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


def test_a_figure_that_cannot_be_drawn_is_one_line_status_1_and_the_rest_is_written(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    broken = tmp_path / "broken"
    (broken / "matplotlib").mkdir(parents=True)
    (broken / "matplotlib" / "__init__.py").write_text("raise ImportError('matplotlib is broken here')\n")
    out = tmp_path / "out"
    status, _, err = run_cli(["run", str(s1_file), "--stop", "2", "--out", str(out), "--no-progress"], tmpdir_private,
                               env={"PYTHONPATH": str(broken)})
    assert status == 1, err
    errors = error_lines(err)
    assert "Traceback" not in err
    assert errors == [f"error: {out / 'figure3.png'}: cannot import or use matplotlib: ImportError: "
                      "matplotlib is broken here"], err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "ok" and "figure3.png" not in manifest["files"]
    assert manifest["figures_error"] == errors[0].removeprefix("error: ")
    assert not (out / "figure3.png").exists()
    for name in ("signals.csv", "metrics.json", "report.html"):
        assert (out / name).is_file(), name
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


def test_bad_input_after_the_fork_leaves_no_process(s1_file: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    status, _, err = run_cli(["run", str(s1_file), "--set", "controller.horizn=3", "--out", str(tmp_path / "o")],
                          tmpdir_private)
    assert status == 2, err
    assert err.count("error:") == 1 and "horizn" in err and "Traceback" not in err
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


def test_sigint_during_the_run_writes_the_figure_of_the_rows_so_far_and_leaves_nothing(
        s1_file: Path, tmp_path: Path, tmpdir_private: Path) -> None:
    out = tmp_path / "out"
    # paced at 5x real time: the run takes 8 s of wall clock, the signal lands during it
    proc = start_cli(["run", str(s1_file), "--out", str(out), "--no-progress", "--real-time", "5"], tmpdir_private)
    csv = out / "signals.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and not (
            csv.is_file() and len(csv.read_text().splitlines()) > 2):
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()[1]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted" and "figure3.png" in manifest["files"]
    assert (out / "figure3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(tmpdir_private.iterdir()) == [] and processes_with(str(tmpdir_private)) == []


@pytest.mark.parametrize("free", [True, False], ids=["core free", "cores busy"])
def test_in_one_process_the_worker_draws_what_the_run_draws_and_is_reaped(
        s1_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, free: bool) -> None:
    def execute(out: Path, figures: plot_worker.PlotWorker | None):
        sc = load_scenario(s1_file, stop=1.0)
        sc.metrics = []
        return Execution(build_system(sc, emit_warnings=False), figures=figures).run(out)

    here = execute(tmp_path / "here", None)
    # busy cores: the worker imports and draws only when the data arrive (the forked worker sees this patch)
    monkeypatch.setattr(plot_worker, "core_free", lambda: free)
    worker = plot_worker.start()
    assert worker is not None
    try:
        there = execute(tmp_path / "there", worker)
        done, problem = worker.wait()
    finally:
        worker.close()
    assert problem is None and done == [tmp_path / "there" / "figure3.png"]
    assert not Path(f"/proc/{worker.pid}").exists()
    assert [f.name for f in there.files] == [f.name for f in here.files]
    assert (tmp_path / "there" / "figure3.png").read_bytes() == (tmp_path / "here" / "figure3.png").read_bytes()
    np.testing.assert_array_equal(there.time, here.time)


def test_a_prepared_figure_is_the_figure_drawn_afresh_and_other_units_are_drawn_afresh(
        s1_file: Path, tmp_path: Path) -> None:
    from orchestration.plot_worker import _draw, _prepare, _stand_in

    system = build_system(load_scenario(s1_file), emit_warnings=False)
    t = np.linspace(0.0, 40.0, 4001)
    names = {r.name for r in system.recorded}
    signals = {n: np.sin((1 + k % 7) * 0.1 * t) * (1 + k) for k, n in enumerate(sorted(names))}
    units = {r.name: r.variable.unit or "" for r in system.recorded}
    (job,) = figure_jobs(system.plots, tmp_path / "a", t, signals, units)
    reference = render(job).read_bytes()
    (announced,) = figure_jobs(system.plots, tmp_path / "a", None, None, units)

    def drawn(prepared: dict) -> bytes:
        job.path.unlink()
        path = Path(_draw(job, prepared))
        assert prepared == {}
        return path.read_bytes()

    # built, drawn once with stand-in data, then filled: the same figure
    prepared = _prepare([announced])
    assert list(prepared) == [str(job.path)]
    _stand_in(prepared)
    assert drawn(prepared) == reference
    # built, no stand-in drawing (a busy machine, or no time left): the same figure, though made with the most
    # ticks any axis can need, more than the drawing uses
    prepared = _prepare([announced])
    ((_, figure),) = prepared.values()
    assert all(len(a.majorTicks) >= PREPARED_TICKS for ax in figure.axes for a in (ax.xaxis, ax.yaxis))
    assert drawn(prepared) == reference
    assert any(len(a.get_majorticklocs()) < PREPARED_TICKS for ax in figure.axes for a in (ax.xaxis, ax.yaxis))
    # the run's figures already waiting: the stand-in drawing is skipped
    prepared = _prepare([announced])
    r, w = os.pipe()
    os.write(w, b"x")
    try:
        _stand_in(prepared, r)
    finally:
        os.close(r)
        os.close(w)
    assert drawn(prepared) == reference
    # prepared with other units (other legend labels): drawn afresh, still the same figure
    prepared = _prepare(figure_jobs(system.plots, tmp_path / "a", None, None, {n: "furlong" for n in units}))
    _stand_in(prepared)
    job.path.unlink()
    assert Path(_draw(job, prepared)).read_bytes() == reference


def test_a_stand_in_drawing_only_with_time_left_on_a_free_core() -> None:
    assert plot_worker.worth_a_stand_in(end=10.5, now=10.0, busy=False)
    assert not plot_worker.worth_a_stand_in(end=10.1, now=10.0, busy=False)  # the run ends before it would
    assert not plot_worker.worth_a_stand_in(end=20.0, now=10.0, busy=True)  # the core is shared


def test_a_worker_that_does_not_answer_is_killed_after_the_time_limit_and_reaped() -> None:
    worker = plot_worker.start()
    assert worker is not None
    try:
        worker.submitted = [Path("never.png")]  # nothing sent: the worker waits for its figures forever
        start = time.monotonic()
        done, problem = worker.wait(timeout=0.5)
        waited = time.monotonic() - start
    finally:
        worker.close()
    assert done == [] and problem == "the plotting process did not finish never.png within 0.5 s and was killed"
    assert 0.5 <= waited < 30
    assert not Path(f"/proc/{worker.pid}").exists()



def test_the_worker_calls_its_core_busy_when_its_work_took_half_again_its_cpu() -> None:
    assert not plot_worker.contended(0.30, 0.27)  # a quiet machine: wall about the CPU
    assert not plot_worker.contended(0.05, 0.02)  # tiny pieces: 20 ms of slack
    assert plot_worker.contended(0.60, 0.27)  # half of a shared core

