"""Real-time runs: the pacer's schedule (fake clock), S1 at ten times real time, a too-slow FMU.

The wall time of the stepping phase is the execution's own measurement (``RunResult.loop_time``,
first step to last), not the pacer's. The slow FMU (``realtime_fmus/rt_slow.py``) sleeps in each
``do_step``, so its lateness has a lower bound known in advance.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from orchestration import load_scenario, run
from orchestration.realtime import RealTimePacer, RealTimeWarning

SOURCES = Path(__file__).parent / "realtime_fmus"


class FakeTime:
    """A clock that advances only by work done and by sleeping (``oversleep`` s late on each wake-up)."""

    def __init__(self, oversleep: float = 1e-4) -> None:
        self.now = 100.0
        self.oversleep = oversleep

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        assert seconds > 0
        self.now += seconds + self.oversleep


def test_deadlines_do_not_drift_and_a_late_step_is_caught_up() -> None:
    ft = FakeTime(oversleep=1e-4)
    pacer = RealTimePacer(2.0, clock=ft.clock, sleep=ft.sleep)
    h, n, period = 0.01, 1000, 0.005
    pacer.start(h, n)
    for k in range(n):
        ft.now += 0.03 if k == 10 else 0.001  # step 10 takes six periods, the others a fifth of one
        pacer.after_step(k)
    s = pacer.summary()
    # drift-free: the end is the last deadline plus one oversleep, not plus n oversleeps
    assert ft.now == pytest.approx(100.0 + n * period + 1e-4, abs=1e-9)
    assert s["stepping_wall_time_s"] == pytest.approx(n * period + 1e-4, abs=1e-9)
    # by hand: step 9 woke at d_9 + 1e-4, so step 10 ends 1e-4 + 0.03 - 0.005 = 0.0251 s late; each next
    # step wins back 0.005 - 0.001 = 0.004 s: lateness 0.0251 - 0.004 j, positive for j = 0..6
    lateness = pacer.lateness
    np.testing.assert_allclose(lateness[10:17], 0.0251 - 0.004 * np.arange(7), atol=1e-9)
    assert s["overruns"] == 7 and s["lateness_max_s"] == pytest.approx(0.0251, abs=1e-9)
    assert s["lateness_median_s"] == pytest.approx(1e-4 + 0.001 - period, abs=1e-9)  # the usual step
    assert s["kept_up"] and not pacer.warnings()  # never 0.5 s behind, and it ended on time


def test_a_run_that_falls_behind_warns_while_running_and_at_the_end() -> None:
    ft = FakeTime()
    pacer = RealTimePacer(1.0, warn_behind=0.5, clock=ft.clock, sleep=ft.sleep)
    pacer.start(0.01, 100)
    with pytest.warns(RealTimeWarning, match="falling behind"):
        for k in range(100):
            ft.now += 0.02  # twice the period: lateness 0.01 (k + 1)
            pacer.after_step(k)
    np.testing.assert_allclose(pacer.lateness, 0.01 * np.arange(1, 101), atol=1e-9)
    manifest: dict = {"warnings": []}
    with pytest.warns(RealTimeWarning, match="not kept up: 100 of 100 steps overran"):
        pacer.finish(manifest)
    rt = manifest["real_time"]
    assert rt["overruns"] == 100 and not rt["kept_up"]
    assert rt["lateness_p99_s"] == pytest.approx(np.percentile(0.01 * np.arange(1, 101), 99), abs=1e-9)
    assert "not kept up" in manifest["warnings"][0]


@pytest.mark.parametrize("factor", [0.0, -1.0, float("nan"), float("inf")])
def test_factor_must_be_positive_and_finite(factor) -> None:
    with pytest.raises(ValueError, match="real-time factor"):
        RealTimePacer(factor)


@pytest.mark.slow
def test_s1_at_factor_10_takes_4_s(s1_file, tmp_path) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RealTimeWarning)
        result = run(load_scenario(s1_file), tmp_path / "out", pacer=RealTimePacer(10.0))
    assert result.ok, result.fault
    rt = result.manifest["real_time"]
    # S1 is 40 s: 4 s at ten times real time, within 5 %, as measured by the execution
    assert result.loop_time == pytest.approx(4.0, rel=0.05), rt
    assert rt["stepping_wall_time_s"] == pytest.approx(result.loop_time, abs=0.01)
    assert rt["steps"] == 4000 and rt["period_s"] == pytest.approx(1e-3)
    # the statistics as the pacer records them (a loaded machine may make steps late: not asserted)
    assert rt["lateness_median_s"] <= rt["lateness_p99_s"] <= rt["lateness_max_s"]
    assert rt["kept_up"] == (not [w for w in caught if issubclass(w.category, RealTimeWarning)])
    on_disk = json.loads((tmp_path / "out" / "manifest.json").read_text())["real_time"]
    assert on_disk["overruns"] == rt["overruns"] and on_disk["lateness_max_s"] == pytest.approx(rt["lateness_max_s"])


@pytest.fixture(scope="module")
def slow_fmu(pythonfmu_fmu) -> Path:
    return pythonfmu_fmu(SOURCES / "rt_slow.py")


def _slow_scenario(tmp_path: Path, fmu: Path, delay: float) -> Path:
    path = tmp_path / "slow.toml"
    path.write_text(f'[simulation]\nstop = 0.6\nstep = 0.01\n\n[components.slow]\nfmu = "{fmu}"\n'
                    f"start_values = {{ delay = {delay} }}\n\n[recording]\nsignals = [\"slow.y\"]\n")
    return path


def test_slow_fmu_is_reported_as_overrunning(slow_fmu, tmp_path) -> None:
    """do_step sleeps 20 ms, the real-time period is 10 ms: step k ends at least 10 (k + 1) ms late."""
    with pytest.warns(RealTimeWarning) as caught:
        result = run(load_scenario(_slow_scenario(tmp_path, slow_fmu, 0.02)), tmp_path / "out",
                     pacer=RealTimePacer(1.0))
    assert result.ok, result.fault
    messages = [str(w.message) for w in caught]
    assert any("falling behind" in m for m in messages)  # while running, once 0.5 s behind
    assert any("not kept up: 60 of 60 steps overran" in m for m in messages)  # at the end
    rt = json.loads((tmp_path / "out" / "manifest.json").read_text())["real_time"]
    assert rt["overruns"] == 60 and rt["overrun_fraction"] == 1.0 and not rt["kept_up"]
    assert rt["lateness_max_s"] >= 0.60 - 1e-6  # 60 steps of >= 20 ms against 60 periods of 10 ms
    assert rt["lateness_median_s"] >= 0.30 - 1e-6
    assert result.loop_time >= 60 * 0.02
    assert any("not kept up" in w for w in result.manifest["warnings"])


def test_fast_fmu_keeps_up_at_real_time(slow_fmu, tmp_path) -> None:
    """The same FMU without its delay: 0.6 s of simulated time take 0.6 s, no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RealTimeWarning)
        result = run(load_scenario(_slow_scenario(tmp_path, slow_fmu, 0.0)), tmp_path / "out",
                     pacer=RealTimePacer(1.0))
    rt = result.manifest["real_time"]
    assert rt["kept_up"] and rt["lateness_median_s"] < 0, rt
    assert result.loop_time == pytest.approx(0.6, abs=0.01)


def test_cli_real_time_option(slow_fmu, tmp_path, capsys) -> None:
    """``uuv-cosim run --real-time 2``: 0.6 s simulated in 0.3 s, statistics in the manifest and the report."""
    from orchestration.cli import main

    out = tmp_path / "out"
    assert main(["run", str(_slow_scenario(tmp_path, slow_fmu, 0.0)), "--real-time", "2", "--out", str(out),
                 "--no-progress"]) == 0
    rt = json.loads((out / "manifest.json").read_text())["real_time"]
    assert rt["factor"] == 2.0 and rt["steps"] == 60 and rt["period_s"] == pytest.approx(0.005)
    assert rt["stepping_wall_time_s"] == pytest.approx(0.3, abs=0.01)
    assert "Real-time pacing" in (out / "report.html").read_text()
    with pytest.raises(SystemExit) as exc:  # argparse: one line, status 2
        main(["run", str(_slow_scenario(tmp_path, slow_fmu, 0.0)), "--real-time", "0", "--out", str(out)])
    assert exc.value.code == 2
    assert "the real-time factor must be a number >= 1e-06" in capsys.readouterr().err


def test_cli_warns_in_one_line_when_not_keeping_up(slow_fmu, tmp_path, capsys) -> None:
    from orchestration.cli import main

    assert main(["run", str(_slow_scenario(tmp_path, slow_fmu, 0.02)), "--real-time", "--out",
                 str(tmp_path / "out"), "--no-progress"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [line for line in err if line.startswith("warning: real-time x1 not kept up: 60 of 60 steps")], err


def test_late_steps_that_caught_up_are_not_said_to_have_taken_longer():
    """The warning read "the stepping took 10.000 s instead of 10.000 s" when late steps caught up."""
    from orchestration.realtime import RealTimePacer

    pacer = RealTimePacer(1.0, warn_behind=0.5, clock=lambda: 0.0)
    pacer.start(0.01, 1000)
    pacer.lateness[:] = 0.0
    pacer.lateness[10] = 0.8  # one step 0.8 s late, the schedule met in the end
    pacer.steps, pacer.t_end = 1000, 10.0
    (line,) = pacer.warnings()
    assert line.endswith("the stepping as a whole kept to its 10.000 s (the late steps caught up)"), line
    pacer.t_end = 12.5
    (line,) = pacer.warnings()
    assert line.endswith("the stepping took 12.500 s instead of 10.000 s"), line
