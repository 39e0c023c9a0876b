"""The CSV's last rows appended by a process of its own (orchestration.results_io.RowWriter, ``run --no-plots``;
issue 13): the file is the one the recorder writes alone, byte for byte; a writer that fails is replaced by the
run's own writing; one that is gone takes nothing; the worker is always reaped."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from orchestration import observers, results_io
from orchestration.observers import Recorder


class _Ref:
    def __init__(self, name: str, unit: str) -> None:
        self.name = name
        self.variable = type("V", (), {"unit": unit})()


def _recorded(csv: Path, rows: int = 301, flush_at: int | None = None) -> Recorder:
    """A recorder streaming to ``csv`` with ``rows`` rows of awkward doubles and an integer column (flushed once
    at row ``flush_at``)."""
    refs = [_Ref(f"c.y[{i}]", "m") for i in range(1, 6)] + [_Ref("c.k", "")]
    dtypes = [np.float64] * 5 + [np.int64]
    rec = Recorder(refs, np.arange(6), rows - 1, 0.0, 0.01, dtypes=dtypes)
    rec.stream_to(csv)
    rng = np.random.default_rng(3)
    for k in range(rows):
        out = np.empty(6)
        out[:5] = rng.standard_normal(5) * 10.0 ** rng.integers(-8, 8, 5)
        out[5:] = np.array([k * 7919 - 10**12], dtype=np.int64).view(np.float64)
        rec.record(k, out)
        if flush_at is not None and k + 1 == flush_at:
            rec.flush()
    return rec


def _alone(tmp_path: Path, **kw: int) -> bytes:
    rec = _recorded(tmp_path / "alone.csv", **kw)
    rec.write_csv(tmp_path / "alone.csv")
    return (tmp_path / "alone.csv").read_bytes()


def _pid_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("flush_at", [None, 120])
def test_rows_written_by_the_worker_equal_the_recorders_own(tmp_path: Path, flush_at: int | None) -> None:
    expected = _alone(tmp_path, flush_at=flush_at)
    with results_io.row_writer() as writer:
        assert writer is not None
        rec = _recorded(tmp_path / "signals.csv", flush_at=flush_at)
        with observers.hand_rows_to(writer):
            rec.write_csv(tmp_path / "signals.csv")
        assert rec.flushed == rec.rows and writer._fallback is not None    # handed off, not written here
        fallback, used = writer._fallback, []
        writer._fallback = lambda: (used.append(1), fallback())
        assert writer.wait() is None and not used                           # the worker wrote them
        pid = writer.pid
    assert (tmp_path / "signals.csv").read_bytes() == expected
    assert _pid_gone(pid)


def test_a_failing_worker_is_replaced_by_the_runs_own_writing(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    expected = _alone(tmp_path, flush_at=50)

    def broken(jobs_fd: int, reply_fd: int) -> None:      # the forked worker: appends garbage, never answers
        from orchestration.plot_worker import _receive

        path, _, _ = _receive(jobs_fd)
        with open(path, "ab") as f:
            f.write(b"1,2,3\n" * 1000)

    monkeypatch.setattr(results_io, "_serve_rows", broken)
    with results_io.row_writer() as writer:
        assert writer is not None
        rec = _recorded(tmp_path / "signals.csv", flush_at=50)
        with observers.hand_rows_to(writer):
            rec.write_csv(tmp_path / "signals.csv")
        assert writer.wait() is None
    assert (tmp_path / "signals.csv").read_bytes() == expected


def test_a_dead_worker_takes_nothing(tmp_path: Path) -> None:
    expected = _alone(tmp_path)
    with results_io.row_writer() as writer:
        assert writer is not None
        writer.close()                                      # killed and reaped before the run ends
        rec = _recorded(tmp_path / "signals.csv")
        with observers.hand_rows_to(writer):
            rec.write_csv(tmp_path / "signals.csv")
        assert writer._fallback is None and writer.wait() is None
    assert (tmp_path / "signals.csv").read_bytes() == expected


def test_without_a_writer_nothing_is_handed_off(tmp_path: Path) -> None:
    expected = _alone(tmp_path)
    rec = _recorded(tmp_path / "signals.csv")
    with observers.hand_rows_to(None):
        rec.write_csv(tmp_path / "signals.csv")
    assert (tmp_path / "signals.csv").read_bytes() == expected


def test_rows_formatted_in_two_halves_equal_one_call() -> None:
    rng = np.random.default_rng(11)
    n = 5001
    t = np.arange(n) * 0.01
    text = np.array([f's{k},"q"' for k in range(n)], dtype=object)
    binary = np.array([bytes([k % 256, 7]) for k in range(n)], dtype=object)
    columns = [rng.standard_normal(n) * 10.0 ** rng.integers(-9, 9, n), np.arange(n, dtype=np.int64) - 2**40,
               np.arange(n, dtype=np.uint64) * np.uint64(2**40), text, binary]
    assert results_io._format_in_halves(t, columns) == results_io.format_rows(t, columns)
    short = [c[:100] for c in columns]
    assert results_io._format_in_halves(t[:100], short) == results_io.format_rows(t[:100], short)


def test_a_long_run_handed_off_equals_the_recorders_own(tmp_path: Path) -> None:
    expected = _alone(tmp_path, rows=4001)
    with results_io.row_writer() as writer:
        assert writer is not None
        rec = _recorded(tmp_path / "signals.csv", rows=4001)
        with observers.hand_rows_to(writer):
            rec.write_csv(tmp_path / "signals.csv")
        assert writer.wait() is None
    assert (tmp_path / "signals.csv").read_bytes() == expected
