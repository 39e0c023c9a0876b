"""Execution with fake slaves: SIGINT, scheduled events, recorder, result files."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import numpy as np
import pytest
from test_orch_algorithm import ITF, MODELS, Accumulator, FakeSlave, build

from orchestration.execution import Execution
from orchestration.observers import Recorder
from orchestration.scenario import parse_scenario
from orchestration.system import build_system


class Interrupting(Accumulator):
    """Sends SIGINT to the process during its 5th step (as a user's Ctrl-C would)."""

    def __init__(self):
        super().__init__()
        self.n = 0

    def do_step(self, t, h):
        super().do_step(t, h)
        self.n += 1
        if self.n == 5:
            signal.raise_signal(signal.SIGINT)


def factory_for(kinds, slaves, models=MODELS):
    def factory(name, inst, fmu):
        slaves[name] = FakeSlave(name, models[kinds[name]](), [])
        return slaves[name]
    return factory


def test_sigint_stops_the_run_writes_results_and_closes_everything(tmp_path):
    system, kinds = build({"src": ("src", {}, 1), "acc": ("acc", {}, 1)}, [("src.y", "acc.u")], stop=10.0)
    kinds["acc"] = "interrupting"
    slaves = {}
    previous = signal.getsignal(signal.SIGINT)
    result = Execution(system, slave_factory=factory_for(kinds, slaves, {**MODELS, "interrupting": Interrupting})
                       ).run(tmp_path)
    assert result.status == "interrupted" and "SIGINT" in str(result.fault)
    # the interrupt arrived during step k = 4; that step completed, then the run stopped
    assert result.steps_done == 5 and result.n_steps == 100
    np.testing.assert_allclose(result.time, 0.1 * np.arange(6), rtol=0, atol=1e-15)
    assert all(s.closed for s in slaves.values())
    assert signal.getsignal(signal.SIGINT) is previous  # handler restored
    rows = (tmp_path / "signals.csv").read_text().splitlines()
    assert len(rows) == 1 + 6
    assert json.loads((tmp_path / "manifest.json").read_text())["status"] == "interrupted"


def test_scheduled_event_changes_an_unconnected_input_at_the_first_point_after_it():
    data = {"simulation": {"stop": 1.0, "step": 0.1},
            "components": {"acc": {"fmu": "/x/acc.fmu", "start_values": {"u": 0.0}}},
            "events": [{"time": 0.25, "variable": "acc.u", "value": 2.0}]}
    system = build_system(parse_scenario(data, Path("/tmp/e.toml")), {"acc": ITF["acc"]}, emit_warnings=False)
    slaves = {}
    result = Execution(system, slave_factory=factory_for({"acc": "acc"}, slaves)).run()
    assert result.ok
    # u = 2 from t_3 = 0.3 (first point >= 0.25): x = 0 up to t_3, then x_{k+1} = x_k + 0.1 * 2
    expected = np.concatenate([np.zeros(4), 0.2 * np.arange(1, 8)])
    np.testing.assert_allclose(result.signals["acc.x"], expected, rtol=0, atol=1e-14)


def test_event_on_connected_input_is_refused():
    from orchestration.errors import ScenarioError
    data = {"simulation": {"stop": 1.0, "step": 0.1},
            "components": {"src": {"fmu": "/x/s.fmu"}, "acc": {"fmu": "/x/acc.fmu"}},
            "connections": [{"from": "src.y", "to": "acc.u"}],
            "events": [{"time": 0.25, "variable": "acc.u", "value": 2.0}]}
    with pytest.raises(ScenarioError, match="is connected"):
        build_system(parse_scenario(data, Path("/tmp/e.toml")), {"src": ITF["src"], "acc": ITF["acc"]},
                     emit_warnings=False)


def test_recorder_is_preallocated_and_round_trips_csv(tmp_path):
    system, _ = build({"src": ("src", {}, 1)}, [], stop=0.5)
    rec = Recorder(system.recorded, np.array([0]), 5, 0.0, 0.1)
    buffer_id = id(rec.data)
    out = np.zeros(1)
    for k in range(6):
        out[0] = np.pi * k + 1e-17 * k
        rec.record(k, out)
    assert id(rec.data) == buffer_id and rec.data.shape == (6, 1)
    csv_path, units_path = rec.write_csv(tmp_path / "s.csv")
    back = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(back[:, 1], np.pi * np.arange(6) + 1e-17 * np.arange(6))
    assert json.loads(units_path.read_text()) == {"time": "s", "src.y": ""}


def test_progress_bar_on_request_and_not_by_default(capsys):
    system, kinds = build({"src": ("src", {}, 1)}, [], stop=20.0)  # 200 steps
    Execution(system, slave_factory=factory_for(kinds, {})).run()
    assert "step" not in capsys.readouterr().err
    Execution(system, slave_factory=factory_for(kinds, {}), progress=True).run()
    err = capsys.readouterr().err
    assert "step" in err and "200" in err


class BadInit(Accumulator):
    def exit_init(self):
        raise ValueError("x0 out of range")


def test_fault_during_initialisation_closes_everything_and_writes_an_empty_table(tmp_path):
    system, kinds = build({"src": ("src", {}, 1), "acc": ("acc", {}, 1)}, [("src.y", "acc.u")])
    kinds["acc"] = "badinit"
    slaves = {}
    result = Execution(system, slave_factory=factory_for(kinds, slaves, {**MODELS, "badinit": BadInit})).run(tmp_path)
    assert result.status == "fault" and result.fault.component == "acc"
    assert "initialisation failed" in str(result.fault) and "x0 out of range" in str(result.fault)
    assert result.steps_done == 0 and result.time.size == 0
    assert all(s.closed for s in slaves.values())
    assert (tmp_path / "signals.csv").read_text().splitlines() == ["time,src.y,acc.x"]


# --------------------------------------------------------------------------- results on disk as the run goes

class Watching(Accumulator):
    """Reads the output folder during its steps: the manifest and the rows of the CSV so far."""

    out: Path | None = None

    def __init__(self):
        super().__init__()
        self.seen: list[tuple[int, str, int]] = []   # (steps done, manifest status, CSV data rows)

    def do_step(self, t, h):
        super().do_step(t, h)
        manifest = json.loads((self.out / "manifest.json").read_text())["status"]
        rows = len((self.out / "signals.csv").read_text().splitlines()) - 1
        self.seen.append((len(self.seen) + 1, manifest, rows))


def test_manifest_says_running_and_the_csv_grows_during_the_run(tmp_path, monkeypatch):
    import orchestration.execution as execution

    ticks = iter(np.arange(0.0, 1e4, 0.4))   # each clock reading 0.4 s later: a flush every 3 steps
    monkeypatch.setattr(execution._time, "perf_counter", lambda: float(next(ticks)))
    system, kinds = build({"src": ("src", {}, 1), "acc": ("acc", {}, 1)}, [("src.y", "acc.u")], stop=3.0)
    kinds["acc"] = "watching"
    Watching.out = tmp_path
    slaves = {}
    result = Execution(system, slave_factory=factory_for(kinds, slaves, {**MODELS, "watching": Watching})
                       ).run(tmp_path)
    monkeypatch.undo()
    assert result.ok
    seen = slaves["acc"].model.seen
    assert {status for _, status, _ in seen} == {"running"}
    # during step k the file holds the rows of every flush so far: at most ~1 s (3 steps) behind
    assert all(k - rows <= 4 for k, _, rows in seen), seen
    assert seen[-1][2] > 20
    assert json.loads((tmp_path / "manifest.json").read_text())["status"] == "ok"
    table = np.loadtxt(tmp_path / "signals.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 0], result.time)


def test_long_runs_stream_with_bounded_memory_and_equal_results(tmp_path):
    from orchestration.observers import StreamingRecorder

    system, kinds = build({"src": ("src", {}, 1), "acc": ("acc", {}, 1)}, [("src.y", "acc.u")], stop=50.0,
                          step=0.01)
    results = {}
    for label, limit in (("memory", 256 << 20), ("stream", 4096)):
        ex = Execution(system, slave_factory=factory_for(kinds, {}), record_memory=limit)
        results[label] = ex.run(tmp_path / label)
        assert isinstance(ex.recorder, StreamingRecorder) == (label == "stream")
    rec = ex.recorder
    # 5001 rows of 2 signals (80 kB) held in 4 kB: 256 rows in memory at a time
    assert rec.data.shape == (256, 2) and rec.rows == 5001
    a, b = results["memory"], results["stream"]
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.time, b.time)
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name])
    assert a.metrics.keys() == b.metrics.keys()
    assert (tmp_path / "memory" / "signals.csv").read_bytes() == (tmp_path / "stream" / "signals.csv").read_bytes()
    assert not list((tmp_path / "stream").glob("*.partial"))


def test_progress_bar_by_default_only_on_a_terminal(capsys, monkeypatch):
    """A run predicted long shows its bar on a terminal only: never carriage returns into a log or a CI log."""
    from orchestration import execution

    system, kinds = build({"src": ("src", {}, 1)}, [], stop=20.0)  # 200 steps
    Execution(system, slave_factory=factory_for(kinds, {}), progress=None, progress_after=0.0).run()
    assert "step" not in capsys.readouterr().err  # capsys: not a terminal
    monkeypatch.setattr(execution, "stderr_is_terminal", lambda: True)
    Execution(system, slave_factory=factory_for(kinds, {}), progress=None, progress_after=0.0).run()
    assert "200" in capsys.readouterr().err
